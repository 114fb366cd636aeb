// A constant that no expression reads gets W0202 (as an unused set gets W0201); a constant
// read only by another constant is used when that one is: `half` and `lane` are used,
// `forgotten`, `twice` and `step` (read only by `twice`) are not.
// expect: W0202
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

const half = 0.3 m;
const lane = 2 * half;
const forgotten = 5 s;
const step = 0.2 s;
const twice = 2 * step;

set start = x >= -1.8 m and x <= -1.2 m and y >= -half and y <= half;
set goal = x >= 1.2 m and x <= 1.8 m and y >= -lane / 2 and y <= lane / 2;
vehicle A: single_integrator { entry start; exit goal; spec eventually goal; }
