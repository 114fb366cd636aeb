use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set start = (x, y) in box([-1.8, -1.2] m, [-0.3, 0.3] m);
set offgrid = (x, y) in box([1.9, 4] m, [0, 1] m);
set goal = (x, y) in box([1.2, 1.8] m, [-0.3, 0.3] m);
set road = y >= 1 m;
set between = (x, y) in box([0.05, 0.15] m, [0, 1] m);
priority A > B > C;
vehicle A: single_integrator { entry start; exit offgrid; spec eventually offgrid; }
vehicle B: single_integrator { entry start; exit goal; spec eventually goal and always road; }
vehicle C: single_integrator { entry start; exit between; spec eventually between; }
