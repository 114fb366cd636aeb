use std::models::single_integrator;
set goal = x >= 1 m;
vehicle A: single_integrator { entry goal; exit goal; spec eventually goal; }
