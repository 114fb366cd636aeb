// An angle written as a plain number is in radians: `heading(90)` is 90 rad, more than a full
// turn, most likely meant as 90 deg (W0110). `heading(pi / 2)` and `heading(90 deg)` are fine.
use std::models::dubins3d;
grid dubins3d { x: [-2, 2] m / 21; y: [-2, 2] m / 21; theta: [-pi, pi) / 16; }
horizon 4 s every 0.2 s;

set heading(dir: angle) = theta in [dir - pi / 8, dir + pi / 8];
set north = heading(90);
set east = heading(0 deg);
set west_box = (x, y) in box([-1.8, -1.4] m, [-0.4, 0.4] m);
set east_box = (x, y) in box([1.4, 1.8] m, [-0.4, 0.4] m);
vehicle A: dubins3d {
    entry west_box and east;
    exit east_box;
    spec eventually east_box and always (east or north);
}
