// Three Dubins cars merging onto one road: a small 3-D scenario (31 × 31 × 21 grid, 26
// samples) for end-to-end tests, with headings, a disk-shaped obstacle, a convex polygon and
// a time-bounded goal.
//
//     ramp ╲
//           ╲______________ exit
//     main  ────────────────▶
//
// The car on the main road (M) has priority over the car on the ramp (R); a slow car (S)
// behind M goes last.

use std::models::dubins3d;

grid dubins3d {
    x: [-3, 3] m / 31;
    y: [-3, 3] m / 31;
    theta: [-pi, pi) / 21;
}

horizon 5 s every 0.2 s;
clearance 0.2 m;

// Headings within 45 degrees of a direction; the east heading does not wrap.
set heading(dir: angle) = theta in [dir - 45 deg, dir + 45 deg];

set main_road = y in [-1, 0] m;
// The ramp: a convex quadrilateral running down-left from the main road.
set ramp = (x, y) in polygon((-2.8, -2.8) m, (-2.0, -2.8) m, (0.5, -1.0) m, (-0.5, -0.5) m);
// A broken-down car next to the road that everybody avoids.
set obstacle = (x, y) in ball((0, 0.8) m, 0.4 m);

set roads = (main_road or ramp) and heading(0) minus obstacle;

set entry_main = (x, y) in box([-2.8, -2.2] m, [-0.8, -0.2] m) and heading(0);
set entry_ramp = (x, y) in box([-2.6, -2.1] m, [-2.6, -2.2] m) and theta in [0 deg, 80 deg];
set goal = x >= 2.2 m and main_road;

priority M > R > S;

vehicle M: dubins3d(speed = 1 m/s) {
    entry entry_main depart in [0 s, 0.4 s];
    exit goal arrive within 1 s of earliest (min 3 samples);
    spec eventually[0 s, 5 s] goal and always roads;
}

vehicle R: dubins3d(speed = 1 m/s, max_turn_rate = 1.5 rad/s) {
    entry entry_ramp depart within 1 s of earliest (min 3 samples);
    exit goal arrive within 1 s of earliest (min 3 samples);
    spec eventually goal and always roads and always not conflict(M);
}

vehicle S: dubins3d(speed = 0.8 m/s) {
    entry entry_main depart within 1 s of earliest (min 3 samples);
    exit goal arrive within 1 s of earliest (min 3 samples);
    spec eventually goal and always roads and always not conflict(higher);
}
