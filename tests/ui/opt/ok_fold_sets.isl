// passes: fold-sets
// Constants fold away: true/false operands, □true, x and not x.
use std::models::single_integrator;

grid single_integrator {
    x: [-1, 1] m / 11;
    y: [-1, 1] m / 11;
}
horizon 2 s every 0.5 s;

set road = x in [-0.5, 0.5] m;
set slow = y <= 0.8 m;
set goal = (x, y) in box([-0.2, 0.2] m, [0.6, 0.9] m);
set start = (x, y) in box([-0.2, 0.2] m, [-0.9, -0.6] m);

vehicle A: single_integrator {
    entry start;
    exit goal;
    spec eventually (goal and true) and always (road or false) and always not false and (slow or not slow);
}
