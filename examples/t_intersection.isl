// The T-intersection of "Safe intersections" (the paper's scenario, from its public code).
//
//            exit1 ◀── west arm ──┬── crossing ──┬── east arm ──▶ exit3
//            entry1 ──▶           │     box      │        ◀── entry3
//                                 └──┐        ┌──┘
//                                    │  stem  │
//                              exit2 ▼        ▲ entry2
//
// Coordinates: x to the right, y up, metres. Three vehicles with the kinematic bicycle model
// enter the scene; the manager lets them through in the order V1, V2, V3. Each vehicle must
// reach its exit, always stay in its lanes or the crossing box (within its speed and steering
// limits), and never enter the danger set of a vehicle of higher priority:
//
//     φ_j = ◇ exit_j  ∧  □ (lanes_j ∨ crossing)  ∧  □ ¬ conflict(higher)

use std::models::bicycle5d;

// ---- state space and time ----------------------------------------------------------------

// 31 × 31 × 31 × 7 × 11 = 2,293,907 nodes. The heading axis is periodic: [-pi, pi) excludes
// its endpoint. A plain number on an angle axis is in radians.
grid bicycle5d {
    x: [-1.2, 1.2] m / 31;
    y: [-1.2, 1.2] m / 31;
    theta: [-pi, pi) / 31;
    delta: [-pi / 5, pi / 5] / 7;
    v: [0, 1] m/s / 11;
}

// 10 s, sampled every 0.2 s: 51 output samples.
horizon 10 s every 0.2 s;

// The paper's code shifts the projected danger value by 0.1 instead of inflating it.
clearance 0.1 m;

// ---- headings: ± pi/5 around a compass direction -------------------------------------------

set heading(dir: angle) = theta in [dir - pi / 5, dir + pi / 5];
set north = heading(pi / 2);
set south = heading(-pi / 2);
set east = heading(0);
// [4pi/5, 6pi/5] wraps through the seam at ±pi: theta >= 4pi/5 or theta <= -4pi/5.
set west = heading(pi);

// ---- roads: where a vehicle may drive, at least 0.4 m/s and within its limits -----------------

// The vehicles' limits: at most 1 m/s, steering at most pi / 5 either way. The model saturates
// neither, so the rules must say it (check refuses a state that only the grid bounds, E0227).
set limits = v <= 1 m/s and delta in [-pi / 5, pi / 5];

set west_arm = x <= 0 m and y in [0.2, 1.1] m and v >= 0.4 m/s and limits;
set south_arm = x in [-0.5, 0.5] m and y <= 0.5 m and v >= 0.4 m/s and limits;
set east_arm = x >= 0 m and y in [0.2, 1.1] m and v >= 0.4 m/s and limits;

// Inside the crossing box a vehicle keeps moving: at least 0.7 m/s, any heading.
set crossing = x in [-0.5, 0.5] m and y in [0.2, 1.1] m and v >= 0.7 m/s and limits;

// ---- lanes: the horizontal road is westbound above y = 0.6 m and eastbound below; the stem is
// northbound right of x = 0 and southbound left of it ------------------------------------------

set west_arm_westbound = west_arm and y >= 0.6 m and west;
set west_arm_eastbound = west_arm and y <= 0.6 m and east;
set east_arm_westbound = east_arm and y >= 0.6 m and west;
set east_arm_eastbound = east_arm and y <= 0.6 m and east;
set stem_northbound = south_arm and x >= 0 m and north;
set stem_southbound = south_arm and x <= 0 m and south;

// ---- entries and exits (boxes in x and y; any heading, steering angle and speed) -------------

set entry1 = (x, y) in box([-1.0, -0.7] m, [0.2, 0.5] m);
set entry2 = (x, y) in box([0, 0.5] m, [-1.2, -0.7] m);
set entry3 = (x, y) in box([0.7, 1.1] m, [0.6, 1.0] m);
set exit1 = (x, y) in box([-1.0, -0.7] m, [0.7, 1.0] m);
set exit2 = (x, y) in box([-0.4, -0.1] m, [-1.0, -0.7] m);
set exit3 = (x, y) in box([0.7, 1.0] m, [0.2, 0.5] m);

// ---- vehicles --------------------------------------------------------------------------------

// The manager lets V1 through first, then V2, then V3.
priority V1 > V2 > V3;

// East arm westbound, left turn, down the stem southbound.
vehicle V1: bicycle5d(wheelbase = 0.32 m) {
    entry entry3 depart within 2.2 s of earliest (min 5 samples);
    exit exit2 arrive within 2.2 s of earliest (min 5 samples);
    spec eventually exit2
        and always (east_arm_westbound or stem_southbound or crossing)
        and always not conflict(higher);
}

// Up the stem northbound, left turn, west arm westbound.
vehicle V2: bicycle5d(wheelbase = 0.32 m) {
    entry entry2 depart within 2.2 s of earliest (min 5 samples);
    exit exit1 arrive within 2.2 s of earliest (min 5 samples);
    spec ◇ exit1 ∧ □ (stem_northbound ∨ west_arm_westbound ∨ crossing) ∧ □ ¬conflict(higher);
}

// West arm eastbound, straight through to the east arm.
vehicle V3: bicycle5d(wheelbase = 0.32 m) {
    entry entry1 depart within 2.2 s of earliest (min 5 samples);
    exit exit3 arrive within 2.2 s of earliest (min 5 samples);
    spec eventually exit3
        and always (west_arm_eastbound or east_arm_eastbound or crossing)
        and always not conflict(higher);
}
