// Every kind of set, units converted, and a relative import.
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

use "modules/lanes.isl";

set chain = -1 m <= x <= 150 cm;
set plane = x + 2 * y <= 1 m;
set disk = (x, y) in ball((0, 0) m, 50 cm);
// Given clockwise: stored counter-clockwise.
set tri = (x, y) in polygon((0, 0) m, (0, 1) m, (1, 0) m);
set combos = (chain and not disk) or (tri minus plane) or (left_half implies right_half);
set start = (x, y) in box([-1.8, -1.2] m, [-0.3, 0.3] m);
set goal = (x, y) in box([1.2, 1.8] m, [-0.3, 0.3] m);

vehicle A: single_integrator(max_speed = 3.6 km/h) {
    entry start depart in [0 s, 1 s];
    exit goal arrive within 1 s of earliest;
    spec eventually[0 s, 4 s] goal and always (combos or chain) and (chain until goal);
}
