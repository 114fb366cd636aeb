// passes: default
// The whole default pipeline on two vehicles with the same rules: shared offline tube.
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

priority A > B;

vehicle A: single_integrator {
    entry start;
    exit goal;
    spec eventually goal and always road and always slow;
}

vehicle B: single_integrator {
    entry start;
    exit goal;
    spec eventually goal and always (road and slow) and always not conflict(A);
}
