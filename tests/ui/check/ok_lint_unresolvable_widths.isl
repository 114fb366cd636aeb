// A clearance and a set far below any grid's resolution. W0106's help used to suggest a node count
// that overflowed (the fuzzer's find); it now says what to change instead. The hair-thin set's
// width is printed as 1e-12 m, where it used to read 0 m.
// expect: W0106, W0102
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-1, 1] m / 11; }
horizon 4 s every 0.2 s;
clearance 1e-300 m;

set west = (x, y) in box([-1.8, -1.4] m, [-0.4, 0.4] m);
set east = (x, y) in box([1.4, 1.8] m, [-0.4, 0.4] m);
set lane = y in [-0.5, 0.5] m;
set hair = y in [0, 1e-12] m;
priority A > B;
vehicle A: single_integrator {
    entry west;
    exit east;
    spec eventually east and always lane and always not hair;
}
vehicle B: single_integrator {
    entry east;
    exit west;
    spec eventually west and always (lane or hair) and always not conflict(higher);
}
