// An entry or an exit wholly outside the grid is an error: no grid node can ever be in it.
// expect: E0229
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set start = (x, y) in box([-1.8, -1.2] m, [-0.3, 0.3] m);
set beyond = (x, y) in box([3, 4] m, [0, 1] m);
set below = (x, y) in box([-1, 1] m, [-9, -8] m);
set goal = (x, y) in box([1.2, 1.8] m, [-0.3, 0.3] m);
priority A > B;
vehicle A: single_integrator { entry start; exit beyond; spec eventually beyond; }
vehicle B: single_integrator { entry below; exit goal; spec eventually goal; }
