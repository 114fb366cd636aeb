use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

const a = b + 1 m;
const b = a;
set loop1 = loop2 and x >= 0 m;
set loop2 = loop1;
