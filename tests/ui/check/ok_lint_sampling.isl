// Points at up to 3 m/s on each axis, sampled every 0.2 s on cells of 0.05 m: A sweeps 0.42 m
// between two samples, more than the rest of B's safety distance (clearance 0.1 m, half a cell
// diagonal 0.035 m, the front error of 2.5 cells, 0.125 m): the sampling sets most of it (W0108),
// and the help names the step at which it would move at most a cell.
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 81; y: [-1, 1] m / 41; }
horizon 2 s every 0.2 s;
clearance 0.1 m;

set west = (x, y) in box([-1.8, -1.4] m, [-0.4, 0.4] m);
set east = (x, y) in box([1.4, 1.8] m, [-0.4, 0.4] m);
set lane = y in [-0.5, 0.5] m;
priority A > B;
vehicle A: single_integrator(max_speed = 3 m/s) {
    entry west;
    exit east;
    spec eventually east and always lane;
}
vehicle B: single_integrator(max_speed = 3 m/s) {
    entry east;
    exit west;
    spec eventually west and always lane and always not conflict(higher);
}
