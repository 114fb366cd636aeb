// LTL's `F(goal)` and `G(lane)` (no space) parse as sets called with an argument: the unknown
// set says how the operator is spelled here.
// expect: E0201
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set start = x >= -1.8 m and x <= -1.2 m and y >= -0.3 m and y <= 0.3 m;
set goal = x >= 1.2 m and x <= 1.8 m and y >= -0.3 m and y <= 0.3 m;
set lane = y >= -0.5 m and y <= 0.5 m;
vehicle A: single_integrator { entry start; exit goal; spec F(goal) and G(lane); }
