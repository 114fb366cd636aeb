// The planar single integrator: a point that picks its velocity within bounds.
//
// State z = (x, y). Inputs: velocities vx, vy.
model single_integrator(max_speed: speed [m/s] = 1 m/s, >= 0) {
    state x: length [m];
    state y: length [m];

    input vx: speed [m/s] in [-max_speed, max_speed];
    input vy: speed [m/s] in [-max_speed, max_speed];

    x' = vx;
    y' = vy;

    position (x, y);
}
