// The 3-D Dubins car: constant forward speed, bounded turn rate, optional bounded
// disturbance on the turn rate.
//
// State z = (x, y, theta). Input: turn rate w. Disturbance: turn-rate noise d.
model dubins3d(
    speed: speed [m/s] = 0.5 m/s,
    max_turn_rate: angular_rate [rad/s] = 1 rad/s, >= 0,
    max_disturbance: angular_rate [rad/s] = 0 rad/s, >= 0,
) {
    state x: length [m];
    state y: length [m];
    state theta: angle [rad] periodic;

    input w: angular_rate [rad/s] in [-max_turn_rate, max_turn_rate];
    disturbance d: angular_rate [rad/s] in [-max_disturbance, max_disturbance];

    x' = speed * cos(theta);
    y' = speed * sin(theta);
    theta' = w + d;

    position (x, y);
}
