use std::models::double_integrator;
grid double_integrator {
    x: [-2, 2] m / 1;
    y: [-2, 2] m / 21;
    vx: [-1, 1] m/s / 11;
    vx: [-1, 1] m/s / 11;
    speed: [0, 1] m/s / 3;
}
