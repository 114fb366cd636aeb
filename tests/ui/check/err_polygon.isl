use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set dart = (x, y) in polygon((0, 0) m, (2, 0) m, (0.5, 0.5) m, (0, 2) m);
set flat = (x, y) in polygon((0, 0) m, (1, 1) m, (2, 2) m);
set two = (x, y) in polygon((0, 0) m, (1, 1) m);
set star = (x, y) in polygon((0, 1) m, (0.59, -0.81) m, (-0.95, 0.31) m, (0.95, 0.31) m, (-0.59, -0.81) m);
