// The dynamics must be affine in the inputs: f(z) + G(z) u + H(z) w.
model bad() {
    state x: length;
    state theta: angle periodic;
    input u: speed in [-1, 1] m/s;
    input s: angular_rate in [-1, 1] rad/s;
    x' = u * u / (1 m/s);
    theta' = sin(s * (1 s)) * (1 rad/s);
}
