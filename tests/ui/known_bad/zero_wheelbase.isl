// known bad: a zero wheelbase passes `check` and fails only in `verify` (the dynamics divide by
// it), with no span on the model equation. Model parameters cannot declare bounds yet (issue 15,
// item 2); when they can, this is an error at the argument.
// expect: E0224
use std::models::bicycle5d;

grid bicycle5d {
    x: [-2, 2] m / 11;
    y: [-2, 2] m / 11;
    theta: [-pi, pi) / 8;
    delta: [-0.5, 0.5] rad / 5;
    v: [0, 1] m/s / 5;
}

horizon 2 s every 0.5 s;

vehicle A: bicycle5d(wheelbase = 0 m) {
    entry (x, y) in box([-1.8, -1.2] m, [-0.3, 0.3] m);
    exit x >= 1 m;
    spec eventually x >= 1 m;
}
