model m() {
    state x: length;
    state y: length;
    state v: speed;
    input a: acceleration in [-1, 1] m/s^2;
    x' = v;
    x' = 2 * v;
    v' = a;
    w' = a;
}
