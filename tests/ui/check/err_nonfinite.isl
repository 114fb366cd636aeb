// Non-finite constants are errors at their own span (a NaN bound made a constraint vanish).
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 41; y: [-2, 2] m / 41; }
horizon 4 s every 0.2 s;
set nan_bound = x <= 0 m / 0;
set log_zero = y >= ln(0) * 1 m;
set overflow = x <= 1e308 m * 10;
set inside = (x, y) in box([-1, 1] m, [-1 m / (2 - 2), 1 m]);
set fine = x <= 1 m;
vehicle A: single_integrator { entry fine; exit fine; spec eventually fine and always nan_bound; }
