use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

const half = 0.5 m;
set fast = vx >= 0.5 m/s;
set near = x <= fast;
set odd = half;
set pos = x;
