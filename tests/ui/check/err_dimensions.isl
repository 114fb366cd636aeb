// Mismatched dimensions name both sides.
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set late = x <= 3 s;
set bare = y >= 1;
set sum = x + 2 s <= 1 m;
