// Formulas the HJ backend cannot compute are rejected with a help line.
use std::models::single_integrator;
grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }
horizon 4 s every 0.2 s;

set goal = x >= 1 m;
set road = y in [-1, 1] m;
priority A > B > C > D > E;
vehicle A: single_integrator { entry goal; exit goal; spec not (road until goal); }
vehicle B: single_integrator { entry goal; exit goal; spec always eventually goal; }
vehicle C: single_integrator { entry goal; exit goal; spec ◇ □ road; }
vehicle D: single_integrator { entry goal; exit goal; spec ¬◇ goal ∧ ¬□ road; }
vehicle E: single_integrator { entry goal; exit goal; spec eventually goal implies always road; }
