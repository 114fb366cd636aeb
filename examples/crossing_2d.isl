// Two points crossing at a four-way junction: a small, fast scenario (2-D single integrator,
// 41 × 41 grid, 26 samples) for end-to-end tests.
//
//                  │ B ▲ │
//            ──────┘     └──────
//            A ▶     box     ▶ exit_a
//            ──────┐     ┌──────
//                  │     │
//
// A drives west to east along the horizontal road, B south to north along the vertical one.
// A has priority: B must stay out of A's corridor, inflated by the clearance and by the grid and
// sampling margins (README, "What a feasible verdict guarantees"): B waits south of the junction
// until A's reservation has cleared it, then crosses.

use std::models::single_integrator;

grid single_integrator {
    x: [-2, 2] m / 41;
    y: [-2, 2] m / 41;
}

horizon 5 s every 0.2 s;
clearance 0.1 m;

set horizontal = y in [-0.5, 0.5] m;
set vertical = x in [-0.5, 0.5] m;

set entry_a = (x, y) in box([-1.9, -1.5] m, [-0.3, 0.3] m);
set exit_a = (x, y) in box([1.5, 1.9] m, [-0.3, 0.3] m);
set entry_b = (x, y) in box([-0.3, 0.3] m, [-1.9, -1.5] m);
set exit_b = (x, y) in box([-0.3, 0.3] m, [1.5, 1.9] m);

priority A > B;

vehicle A: single_integrator(max_speed = 1.5 m/s) {
    entry entry_a depart within 1 s of earliest (min 3 samples);
    exit exit_a arrive within 1 s of earliest (min 3 samples);
    spec eventually exit_a and always horizontal;
}

vehicle B: single_integrator(max_speed = 1.5 m/s) {
    entry entry_b depart in [0 s, 3 s];
    exit exit_b arrive within 1 s of earliest (min 3 samples);
    spec ◇ exit_b ∧ □ vertical ∧ □ ¬conflict(higher);
}
