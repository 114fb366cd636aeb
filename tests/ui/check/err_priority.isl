use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set goal = x >= 1 m;
priority A > B > A > C;
vehicle A: single_integrator { entry goal; exit goal; spec eventually goal; }
vehicle B: single_integrator { entry goal; exit goal; spec eventually goal; }
vehicle D: single_integrator { entry goal; exit goal; spec eventually goal; }
