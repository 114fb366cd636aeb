// Parameter bounds: every value a parameter takes (argument or default) must satisfy the
// bounds its declaration states, and a bound is a constant of the parameter's dimension.
// expect: E0224
// expect: E0203
use std::models::bicycle5d;

grid bicycle5d {
    x: [-2, 2] m / 11;
    y: [-2, 2] m / 11;
    theta: [-pi, pi) / 8;
    delta: [-0.5, 0.5] rad / 5;
    v: [0, 1] m/s / 5;
}

horizon 2 s every 0.5 s;

// The default breaks its own bound; the second bound has the wrong dimension.
set lane(width: length = 0.2 m, >= 0.5 m) = y <= width;
set band(width: length = 1 m, > 2 s) = y <= width;
// A bare 0 is zero in every unit; the argument breaks the upper bound.
set strip(width: length = 1 m, > 0, <= 3 m) = y <= width;

vehicle A: bicycle5d(wheelbase = 0 m) {
    entry (x, y) in box([-1.8, -1.2] m, [-0.3, 0.3] m);
    exit x >= 1 m;
    spec eventually x >= 1 m and always strip(width = 5 m);
}
