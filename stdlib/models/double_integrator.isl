// The planar double integrator: a point mass with bounded acceleration on each axis.
//
// State z = (x, y, vx, vy). Inputs: accelerations ax, ay.
model double_integrator(max_accel: acceleration [m/s^2] = 1 m/s^2, >= 0) {
    state x: length [m];
    state y: length [m];
    state vx: speed [m/s];
    state vy: speed [m/s];

    input ax: acceleration [m/s^2] in [-max_accel, max_accel];
    input ay: acceleration [m/s^2] in [-max_accel, max_accel];

    x' = vx;
    y' = vy;
    vx' = ax;
    vy' = ay;

    position (x, y);
}
