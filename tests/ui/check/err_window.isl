use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set goal = x >= 1 m;
priority A > B > C;
vehicle A: single_integrator { entry goal depart in [0 s, 5 s]; exit goal; spec eventually goal; }
vehicle B: single_integrator { entry goal depart within 2 s of earliest (min 500 samples); exit goal; spec eventually goal; }
vehicle C: single_integrator { entry goal; exit goal; spec eventually[3 s, 8 s] goal; }
