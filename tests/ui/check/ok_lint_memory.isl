use std::models::bicycle5d;
grid bicycle5d {
    x: [-1.2, 1.2] m / 61;
    y: [-1.2, 1.2] m / 61;
    theta: [-pi, pi) / 61;
    delta: [-pi/5, pi/5] / 15;
    v: [0, 1] m/s / 21;
}
horizon 10 s every 0.1 s;
set goal = x >= 1 m;
set limits = v in [0, 1] m/s and delta in [-pi / 5, pi / 5];
vehicle A: bicycle5d { entry goal; exit goal; spec eventually goal and always limits; }
