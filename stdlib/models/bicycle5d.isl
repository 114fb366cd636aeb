// The 5-D kinematic bicycle of the T-intersection paper.
//
// State z = (x, y, theta, delta, v): position of the rear axle, heading, steering angle,
// speed. Inputs: steering rate s and acceleration a. The wheelbase and the input bounds are
// parameters; their defaults are the paper's vehicle (0.32 m, |s| <= pi rad/s,
// |a| <= 0.5 m/s^2).
model bicycle5d(
    wheelbase: length [m] = 0.32 m, > 0,
    max_steer_rate: angular_rate [rad/s] = pi rad/s, >= 0,
    max_accel: acceleration [m/s^2] = 0.5 m/s^2, >= 0,
) {
    state x: length [m];
    state y: length [m];
    state theta: angle [rad] periodic;
    state delta: angle [rad];
    state v: speed [m/s];

    input s: angular_rate [rad/s] in [-max_steer_rate, max_steer_rate];
    input a: acceleration [m/s^2] in [-max_accel, max_accel];

    x' = v * cos(theta);
    y' = v * sin(theta);
    theta' = v / wheelbase * tan(delta);
    delta' = s;
    v' = a;

    position (x, y);
}
