// A state that only the grid bounds: nothing keeps `vx` or `vy` inside [-1, 1] m/s, so the
// vehicle may drive faster than any tube follows (the reservation contract, E0227).
// expect: E0227
use std::models::double_integrator;
grid double_integrator {
    x: [-2, 2] m / 21;
    y: [-1, 1] m / 11;
    vx: [-1, 1] m/s / 9;
    vy: [-1, 1] m/s / 9;
}
horizon 4 s every 0.2 s;

set lane = y in [-0.5, 0.5] m;
set start = (x, y) in box([-1.8, -1.4] m, [-0.3, 0.3] m);
set goal = (x, y) in box([1.4, 1.8] m, [-0.3, 0.3] m);

// `vx` is bounded above only; `vy` not at all.
vehicle A: double_integrator { entry start; exit goal; spec eventually goal and always (lane and vx <= 0.8 m/s); }
