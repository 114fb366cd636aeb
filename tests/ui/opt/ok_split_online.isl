// passes: fold-sets, merge-always, reach-avoid, split-online
// B avoids A: its tube splits into an offline segment R(G; C) and an online one over [0, t_b].
use std::models::single_integrator;

grid single_integrator {
    x: [-1, 1] m / 11;
    y: [-1, 1] m / 11;
}
horizon 2 s every 0.5 s;

set road = x in [-0.5, 0.5] m;
set goal = (x, y) in box([-0.2, 0.2] m, [0.6, 0.9] m);
set start = (x, y) in box([-0.2, 0.2] m, [-0.9, -0.6] m);

priority A > B;

vehicle A: single_integrator {
    entry start;
    exit goal;
    spec eventually goal and always road and always not conflict(higher);
}

vehicle B: single_integrator {
    entry start;
    exit goal;
    spec eventually goal and always road and always not conflict(higher);
}
