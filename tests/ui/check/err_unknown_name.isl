use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set start = (x, y) in box([-1.8, -1.2] m, [-0.3, 0.3] m);
set goal = (x, y) in box([1.2, 1.8] m, [-0.3, 0.3] m);
set road = y in [-0.5, 0.5] m and z <= 1 m;

priority A > B;
vehicle A: single_integrater { entry start; exit goal; spec eventually goal; }
vehicle B: single_integrator {
    entry strat;
    exit goal;
    spec eventually goal and always raod;
}
