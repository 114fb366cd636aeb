use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set hyperbola = x * y <= 1 m^2;
set circle = x^2 + y^2 <= 1 m^2;
set twice = (x, x) in box([0, 1] m, [0, 1] m);
set short = (x, y) in box([0, 1] m);
