// Bounded operators become time-varying tubes with an absolute window.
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
    entry start depart in [0, 0.5] s;
    exit goal arrive in [1, 2] s;
    spec (road until[0 s, 1.5 s] goal) and always[0 s, 1 s] slow and eventually[0.5 s, 2 s] goal;
}
