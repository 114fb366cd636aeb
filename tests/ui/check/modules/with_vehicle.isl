use std::models::single_integrator;
set somewhere = x <= 0 m;
horizon 1 s every 0.5 s;
