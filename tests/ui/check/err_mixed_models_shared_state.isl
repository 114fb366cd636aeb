// A new user's mistake: states of two models in one set, with `y` in both models.
// expect: E0208
use std::models::double_integrator;
use std::models::dubins3d;
grid double_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; vx: [-1, 1] m/s / 11; vy: [-1, 1] m/s / 11; }
grid dubins3d { x: [-2, 2] m / 21; y: [-2, 2] m / 21; theta: [-pi, pi) / 16; }
horizon 4 s every 0.2 s;

set lane = y in [-0.5, 0.5] m and theta in [-30 deg, 30 deg] and vx >= 0 m/s;
set goal = x >= 1 m;

vehicle A: double_integrator {
    entry x <= -1 m and theta in [-10 deg, 10 deg];
    exit goal;
    spec eventually goal and always lane;
}

vehicle B: dubins3d {
    entry (x, vy) in box([-1.5, -1] m, [-0.2, 0.2] m/s);
    exit goal;
    spec eventually goal;
}

priority A > B;
