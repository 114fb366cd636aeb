use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set huge = x <= 1e999 m;
set power = x ^ y <= 1 m;
set half = x ^ 0.5 <= 1 m;
