use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

model m() { state x: length; input u: speed in [1, -1] m/s; x' = u; }
set band = x in [1, -1] m;
set boxed = (x, y) in box([1, 0] m, [0, 1] m);
set disk = (x, y) in ball((0, 0) m, -1 m);
