// Lints are warnings: the file still checks.
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set nothing = x >= 1 m and x <= 0 m;
set sliver = x in [0.01, 0.05] m;
set far = x >= 5 m;
set start = (x, y) in box([-1.8, -1.2] m, [-0.3, 0.3] m);
set goal = (x, y) in box([1.2, 1.8] m, [-0.3, 0.3] m);
set unused = y >= 0 m;
vehicle A: single_integrator {
    entry start;
    exit goal;
    spec eventually goal and always not nothing and always not sliver and always not far;
}
