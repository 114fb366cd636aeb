use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set lane(dir: angle) = x <= 1 m;
set goal = x >= 1 m;
set l1 = lane();
set l2 = lane(1 rad, 2 rad);
set l3 = lane(width = 1 rad);
vehicle A: single_integrator(top_speed = 2 m/s) { entry goal; exit goal; spec eventually goal; }
