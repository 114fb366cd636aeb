// A four-way junction with four kinematic bicycles going straight through, one per arm.
//
//                         │ ▲ exit_n │
//                         │ S   N    │
//            ─────────────┘          └──────────────
//            exit_w ◀──   W ◀──────────── entry_w
//            entry_e ─────────▶ E         ──▶ exit_e
//            ─────────────┐          ┌──────────────
//                         │ S   N    │
//                         │ exit_s ▼ │ ▲ entry_n
//
// Right-hand traffic: each road has one lane per direction. N (north-bound) and S (south-bound)
// have priority over E and W, whose paths they cross; E and W wait until the crossing is clear
// (they may depart any time in the first 8 s). Every vehicle is a disc of radius 0.05 m around
// its rear axle, and keeps a clearance of 0.1 m to the vehicles above it.
//
//     φ_j = ◇ exit_j  ∧  □ (lane_j ∨ crossing)  ∧  □ limits  ∧  □ ¬ conflict(higher)

use std::models::bicycle5d;

// 25 × 25 × 21 × 5 × 9 = 590,625 nodes: cells of 0.1 m on the position plane.
grid bicycle5d {
    x: [-1.2, 1.2] m / 25;
    y: [-1.2, 1.2] m / 25;
    theta: [-pi, pi) / 21;
    delta: [-pi / 5, pi / 5] / 5;
    v: [0, 1] m/s / 9;
}

horizon 12 s every 0.2 s;
clearance 0.1 m;

set heading(dir: angle) = theta in [dir - pi / 5, dir + pi / 5];

// Roads (at least 0.4 m/s) and the crossing box (at least 0.6 m/s, any heading).
set horizontal = y in [-0.5, 0.5] m and v >= 0.4 m/s;
set vertical = x in [-0.5, 0.5] m and v >= 0.4 m/s;
set crossing = (x, y) in box([-0.5, 0.5] m, [-0.5, 0.5] m) and v >= 0.6 m/s;

// The vehicles' limits: at most 1 m/s, steering at most pi / 5 either way. The model saturates
// neither, so the rules say it (check refuses a state that only the grid bounds, E0227).
set limits = v <= 1 m/s and delta in [-pi / 5, pi / 5];

set northbound = vertical and x >= 0 m and heading(pi / 2);
set southbound = vertical and x <= 0 m and heading(-pi / 2);
set eastbound = horizontal and y <= 0 m and heading(0);
set westbound = horizontal and y >= 0 m and heading(pi);

set entry_n = (x, y) in box([0.1, 0.4] m, [-1.1, -0.8] m);
set exit_n = (x, y) in box([0.1, 0.4] m, [0.8, 1.1] m);
set entry_s = (x, y) in box([-0.4, -0.1] m, [0.8, 1.1] m);
set exit_s = (x, y) in box([-0.4, -0.1] m, [-1.1, -0.8] m);
set entry_e = (x, y) in box([-1.1, -0.8] m, [-0.4, -0.1] m);
set exit_e = (x, y) in box([0.8, 1.1] m, [-0.4, -0.1] m);
set entry_w = (x, y) in box([0.8, 1.1] m, [0.1, 0.4] m);
set exit_w = (x, y) in box([-1.1, -0.8] m, [0.1, 0.4] m);

priority N > S > E > W;

vehicle N: bicycle5d {
    entry entry_n depart within 2.2 s of earliest (min 5 samples);
    exit exit_n arrive within 2.2 s of earliest (min 5 samples);
    spec eventually exit_n
        and always (northbound or crossing)
        and always limits
        and always not conflict(higher);
    footprint radius 0.05 m;
}

vehicle S: bicycle5d {
    entry entry_s depart within 2.2 s of earliest (min 5 samples);
    exit exit_s arrive within 2.2 s of earliest (min 5 samples);
    spec eventually exit_s
        and always (southbound or crossing)
        and always limits
        and always not conflict(higher);
    footprint radius 0.05 m;
}

vehicle E: bicycle5d {
    entry entry_e depart in [0 s, 8 s];
    exit exit_e arrive within 2.2 s of earliest (min 5 samples);
    spec eventually exit_e
        and always (eastbound or crossing)
        and always limits
        and always not conflict(higher);
    footprint radius 0.05 m;
}

vehicle W: bicycle5d {
    entry entry_w depart in [0 s, 8 s];
    exit exit_w arrive within 2.2 s of earliest (min 5 samples);
    spec eventually exit_w
        and always (westbound or crossing)
        and always limits
        and always not conflict(higher);
    footprint radius 0.05 m;
}
