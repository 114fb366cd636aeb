// known bad: a drift that divides by a state passes `check` although `y'` is infinite at the
// grid nodes with x = 0; only `verify` finds it (E0403 at the equation, see
// tests/fixtures/runtime/). `check` could evaluate the dynamics on the grid nodes as the solver
// does and report it without a solve.
// expect: E0403
model drifty(k: speed [m/s] = 0.1 m/s) {
    state x: length [m];
    state y: length [m];
    input ux: speed [m/s] in [-1 m/s, 1 m/s];
    input uy: speed [m/s] in [-1 m/s, 1 m/s];
    x' = ux;
    y' = uy + k * 1 m / x;
    position (x, y);
}

grid drifty {
    x: [-1, 1] m / 21;
    y: [-1, 1] m / 21;
}

horizon 2 s every 0.5 s;

vehicle A: drifty(k = 0.2 m/s) {
    entry (x, y) in box([-0.9, -0.7] m, [-0.3, 0.3] m);
    exit x >= 0.6 m;
    spec eventually x >= 0.6 m;
}
