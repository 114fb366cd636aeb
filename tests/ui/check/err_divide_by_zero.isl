// Models that divide by a parameter, without a bound that rules zero out: the vehicle's
// argument (car) or the default (drag) makes the dynamics infinite, which `check` reports at
// the denominator, the equation and the value (instead of the solver failing in `verify`).
// expect: E0226
model car(wheelbase: length [m] = 0.32 m) {
    state x: length [m];
    state y: length [m];
    state theta: angle [rad] periodic;
    state delta: angle [rad];
    state v: speed [m/s];
    input s: angular_rate [rad/s] in [-1 rad/s, 1 rad/s];
    input a: acceleration [m/s^2] in [-1 m/s^2, 1 m/s^2];
    x' = v * cos(theta);
    y' = v * sin(theta);
    theta' = v / wheelbase * tan(delta);
    delta' = s;
    v' = a;
    position (x, y);
}

model drag(length0: length [m] = 1 m) {
    state x: length [m];
    input u: speed [m/s] in [-1 m/s, 1 m/s];
    x' = u + x / (length0 - 1 m) * 1 m/s;
}

grid car {
    x: [-2, 2] m / 11;
    y: [-2, 2] m / 11;
    theta: [-pi, pi) / 8;
    delta: [-0.5, 0.5] rad / 5;
    v: [0, 1] m/s / 5;
}

horizon 2 s every 0.5 s;

vehicle A: car(wheelbase = 0 m) {
    entry (x, y) in box([-1.8, -1.2] m, [-0.3, 0.3] m);
    exit x >= 1 m;
    spec eventually x >= 1 m;
}
