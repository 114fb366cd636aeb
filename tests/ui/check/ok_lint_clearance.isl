// Cells of 0.2 m on the position plane, a clearance of 0.1 m and footprints of 0.02 m: the
// safety distance is decided by the grid (W0106), and the help names the grid to use.
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-1, 1] m / 11; }
horizon 4 s every 0.2 s;
clearance 0.1 m;

set west = (x, y) in box([-1.8, -1.4] m, [-0.4, 0.4] m);
set east = (x, y) in box([1.4, 1.8] m, [-0.4, 0.4] m);
set lane = y in [-0.5, 0.5] m;
priority A > B;
vehicle A: single_integrator {
    entry west;
    exit east;
    spec eventually east and always lane;
    footprint radius 0.01 m;
}
vehicle B: single_integrator {
    entry east;
    exit west;
    spec eventually west and always lane and always not conflict(higher);
    footprint radius 0.01 m;
}
