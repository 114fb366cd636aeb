// passes: reach-avoid
// The goal is not the exit: ◇g ∧ □c becomes c U (g ∧ RCI(c)), still exact.
use std::models::single_integrator;

grid single_integrator {
    x: [-1, 1] m / 11;
    y: [-1, 1] m / 11;
}
horizon 2 s every 0.5 s;

set road = x in [-0.5, 0.5] m;
set goal = (x, y) in box([-0.2, 0.2] m, [0.6, 0.9] m);
set start = (x, y) in box([-0.2, 0.2] m, [-0.9, -0.6] m);

set top = y >= 0.95 m;

vehicle A: single_integrator {
    entry start;
    exit top;
    spec eventually goal and always road;
}
