// Unicode operators come first: the carets of the five mistakes below must not shift.
use std::models::bicycle5d;
grid bicycle5d {
    x: [-1.2, 1.2] m / 31; y: [-1.2, 1.2] m / 31; theta: [-pi, pi) / 31;
    delta: [-pi/5, pi/5] / 7; v: [0, 1] m/s / 11;
}
horizon 10 s every 0.2 s;
set road = ¬(x ≥ 0.5 m) ∧ y ≤ 1.1 m ∨ v ≥ 0.4 m/s;
set start = (x, y) in box([0.7, 1.1] m, [0.6, 1.0] m);
set goal = (x, y) in box([-0.4, -0.1] m, [-1.0, -0.7] m);
set slow = v <= 3 s;
priority V1 > V2;
vehicle V1: bicycle5d(wheelbase = 0.32 m) {
    entry start;
    exit goal;
    spec ◇ goal ∧ □ raod ∧ □ ¬conflict(V2);
}
vehicle V2: bicycle5d {
    entry start;
    exit goal;
    spec □ ◇ goal ∧ □ road;
}
vehicle V3: bicycle5d { entry start; exit goal; spec ◇ goal; }
