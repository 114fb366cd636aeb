// A vehicle that lower vehicles avoid must have its exit as its goal: once past `gate`, `A`
// may drive anywhere on the road, outside the corridor `B` keeps away from (E0228).
// expect: E0228
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-1, 1] m / 11; }
horizon 4 s every 0.2 s;

set road = y in [-0.8, 0.8] m;
set lane1 = y in [-0.8, 0] m;
set gate = x >= 0 m and lane1;
set start = (x, y) in box([-1.8, -1.4] m, [-0.6, -0.2] m);
set goal = (x, y) in box([1.4, 1.8] m, [-0.6, -0.2] m);
set other = (x, y) in box([1.4, 1.8] m, [0.2, 0.6] m);

priority A > B;
vehicle A: single_integrator { entry start; exit goal; spec lane1 until gate and always road; }
// `goal and road` is inside the exit, so it is accepted as B's goal; B is avoided by nobody.
vehicle B: single_integrator { entry other; exit goal; spec eventually (goal and road) and always not conflict(A); }
