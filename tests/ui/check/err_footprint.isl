// A footprint is one non-negative length per vehicle.
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-1, 1] m / 11; }
horizon 4 s every 0.2 s;

set west = (x, y) in box([-1.8, -1.4] m, [-0.4, 0.4] m);
set east = (x, y) in box([1.4, 1.8] m, [-0.4, 0.4] m);
priority A > B > C;
vehicle A: single_integrator {
    entry west; exit east; spec eventually east;
    footprint radius -0.2 m;
}
vehicle B: single_integrator {
    entry east; exit west; spec eventually west;
    footprint radius 0.2 m;
    footprint radius 0.3 m;
}
vehicle C: single_integrator {
    entry east; exit west; spec eventually west;
    footprint radius 2 s;
}
