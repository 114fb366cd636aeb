// Resolution lints (W0107, W0109), given by `islc check` for the file's grid and by `islc verify`
// again for the grid it solves. Cells are 0.2 m: the lane is 1.5 cells wide (W0107); at 1.5 m/s a
// vehicle moves 0.3 m between samples 0.2 s apart, but half of that is less than what the grid
// adds to B's safety distance (half a cell diagonal and the front error, 0.64 m), so there is no
// W0108 (`ok_lint_sampling.isl` has one); B's entry lies beside its lane (W0109).
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set lane = y in [-0.15, 0.15] m;
set west = (x, y) in box([-1.8, -1.4] m, [-0.1, 0.1] m);
set east = (x, y) in box([1.4, 1.8] m, [-0.1, 0.1] m);
set beside = (x, y) in box([1.4, 1.8] m, [0.6, 1.0] m);
priority A > B;
vehicle A: single_integrator(max_speed = 1.5 m/s) {
    entry west;
    exit east;
    spec eventually east and always lane;
}
vehicle B: single_integrator(max_speed = 1.5 m/s) {
    entry beside;
    exit west;
    spec eventually west and always lane and always not conflict(higher);
}
