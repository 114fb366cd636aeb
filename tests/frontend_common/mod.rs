//! Generated scenarios for the front-end scaling test (`tests/scale.rs`) and benchmark
//! (`benches/frontend.rs`).

/// `n` single-integrator vehicles on one road, each with its own entry box, speed and windows,
/// in one priority chain; with `conflict`, each also avoids every higher vehicle
/// (`always not conflict(higher)`), so its danger set names all of them.
#[allow(dead_code)]
pub fn many_vehicles(n: usize, conflict: bool) -> String {
    let mut out = String::from(
        "use std::models::single_integrator;\n\
         grid single_integrator { x: [-2, 2] m / 21; y: [-2, 2] m / 21; }\n\
         horizon 4 s every 0.5 s;\n\
         set road = y in [-1, 1] m;\n",
    );
    for i in 0..n {
        let lo = -1.9 + (i % 10) as f64 * 0.05;
        let speed = 1.0 + (i % 7) as f64 * 0.1;
        let avoid = if conflict { " and always not conflict(higher)" } else { "" };
        out.push_str(&format!(
            "vehicle V{i}: single_integrator(max_speed = {speed:.1} m/s) {{\n    \
             entry (x, y) in box([{lo:.2}, {:.2}] m, [-0.3, 0.3] m) depart within 1 s of earliest (min 2 samples);\n    \
             exit x >= 1.5 m arrive within 1 s of earliest (min 2 samples);\n    \
             spec eventually x >= 1.5 m and always road{avoid};\n}}\n",
            lo + 0.3
        ));
    }
    let names: Vec<String> = (0..n).map(|i| format!("V{i}")).collect();
    out.push_str(&format!("priority {};\n", names.join(" > ")));
    out
}
