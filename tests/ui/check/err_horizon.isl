use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 10 s every 0.3 s;
set goal = x >= 1 m;
vehicle A: single_integrator { entry goal; exit goal; spec eventually goal; }
