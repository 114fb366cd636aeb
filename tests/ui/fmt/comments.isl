// A file header comment.
//
// Second paragraph of the header.

use std::models::double_integrator;   // trailing comment on a use



/* a block comment
   spanning lines */
grid double_integrator {   // after the brace
  // before an axis
  x: [-2, 2] m / 21;
  v: [-1, 1] m/s / 11;  /* trailing block */
  // last line of the block
}
horizon 4 s every 0.5 s; // the horizon
set slow = v <= 0.5 m/s // inside a formula
   and x >= 0 m;
vehicle A: double_integrator {
    entry x <= -1 m; exit x >= 1 m; // two on one line
    spec eventually x >= 1 m /* goal */ and always slow;
}
// the end
