// passes: fold-sets, merge-always, reach-avoid, share
// Two vehicles with the same model, goal and rules share one tube.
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
    spec eventually goal and always road;
}

vehicle B: single_integrator {
    entry (x, y) in box([-0.5, -0.3] m, [-0.9, -0.6] m);
    exit goal;
    spec eventually goal and always road;
}
