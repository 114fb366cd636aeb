use std::models::double_integrator;
use std::models::dubins3d;
grid double_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; vx: [-1, 1] m/s / 11; vy: [-1, 1] m/s / 11; }
grid dubins3d { x: [-2, 2] m / 21; y: [-2, 2] m / 21; theta: [-pi, pi) / 16; }
horizon 4 s every 0.2 s;

set heading_east = theta in [-30 deg, 30 deg];
set mixed = vx >= 0 m/s and theta <= 1 rad;
set goal = x >= 1 m;
vehicle A: double_integrator {
    entry goal;
    exit goal;
    spec eventually goal and always heading_east;
}
