use std::models::dubins3d;
model drum() {
    state x: length periodic;
    input u: speed in [-1, 1] m/s;
    x' = u;
}
grid dubins3d {
    x: [-2, 2) m / 21;
    y: [-2, 2] m / 21;
    theta: [-pi, pi] / 16;
}
model wheel() {
    state phi: angle periodic;
    input w: angular_rate in [-1, 1] rad/s;
    phi' = w;
}
grid wheel { phi: [0, pi) / 8; }
