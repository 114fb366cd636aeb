//! Family (d) of the reservation contract: a higher vehicle in a narrow lane with fine sampling,
//! on grids from coarser than the lane to fine, where the positions it can truly take are known
//! without the solver and are compared with its corridor's x–y cells and the margins.
//!
//! A single integrator A (each velocity in `[−v, v]`) in the lane `|y| ≤ w` of a bridge
//! `x ∈ [−L, L]`, from the entry box `x ≤ −L + e` to the exit box `x ≥ L − e`. Its axes are
//! independent, so once A is told its windows (departure `[d₀, d₁]`, arrival by `r₁`) the
//! positions it may take at time `t ∈ [d₀, r₁]` are exactly
//! `x ∈ [max(−L, L − e − v (r₁ − t)), min(L, −L + e + v (t − d₀))]`, `|y| ≤ w`:
//! reachable from the entry by `t` and able to reach the exit by `r₁`. The front of that set
//! is where a forward level-set solve lags.

mod bridge_common;

use bridge_common::Bridge;
use islc::hj::Accuracy;
use ndarray::Array3;

/// The distance from `p` to what the marked nodes of one sample represent: the x–y rectangles
/// all of whose corners are marked, and the marked nodes themselves.
fn distance(marked: &ndarray::ArrayView2<f32>, lo: [f64; 2], h: [f64; 2], p: [f64; 2]) -> f64 {
    let (nx, ny) = marked.dim();
    let m = |i: usize, j: usize| marked[[i, j]] <= 0.0;
    let gap = |q: f64, a: f64, b: f64| (a - q).max(q - b).max(0.0);
    let mut best = f64::INFINITY;
    for i in 0..nx {
        for j in 0..ny {
            if !m(i, j) {
                continue;
            }
            let (x0, y0) = (lo[0] + i as f64 * h[0], lo[1] + j as f64 * h[1]);
            best = best.min((p[0] - x0).hypot(p[1] - y0));
            if i + 1 < nx && j + 1 < ny && m(i + 1, j) && m(i, j + 1) && m(i + 1, j + 1) {
                best = best.min(gap(p[0], x0, x0 + h[0]).hypot(gap(p[1], y0, y0 + h[1])));
            }
        }
    }
    best
}

/// The family: lanes 2, 4 and 8 cells wide, 10 to 80 cells along, output steps 0.05 and
/// 0.2 s, speeds 0.5 and 1 m/s (112 cases).
fn family() -> Vec<Bridge> {
    let mut cases = Vec::new();
    for &(ny, nodes) in &[(7usize, 3usize), (7, 5), (13, 3), (13, 5), (13, 9), (25, 5), (25, 9)] {
        for &nx in &[11usize, 21, 41, 81] {
            for &step in &[0.05, 0.2] {
                for &speed in &[0.5, 1.0] {
                    let hy = 0.6 / (ny - 1) as f64;
                    let lane = (nodes - 1) as f64 / 2.0 * hy;
                    cases.push(Bridge {
                        half_length: 1.0,
                        box_len: 0.3,
                        lane,
                        // B (below A) cannot pass A in the lane; it is there for its margins.
                        clearance: 2.0 * lane + 0.02,
                        nx,
                        ny,
                        speed_a: speed,
                        speed_b: speed,
                        horizon: 6.0,
                        step,
                        depart_a: [0.0, 1.0],
                        arrive_a_by: 6.0,
                        depart_b: [0.0, 6.0],
                    });
                }
            }
        }
    }
    cases
}

/// Every position A can truly take at an output sample lies within the margins' `numerics`
/// term of its corridor's x–y cells (the sampling term covers the motion between samples). The
/// lag is reported per lane width in cells (the price of the term is the difference).
#[test]
fn true_positions_lie_within_the_numerics_term_of_the_corridor_cells() {
    front_within_the_numerics_term(Accuracy::High);
}

// The other presets: the term is one number for all of them. `low` (and `medium`, by the same
// rule) is raised to `high` in a run whose corridors are read (W0506): at `low` itself the
// front lagged 15 cells here, and at `medium` exactly the 2.5 the term keeps.
#[test]
fn true_positions_lie_within_the_numerics_term_at_low_accuracy() {
    front_within_the_numerics_term(Accuracy::Low);
}

#[test]
fn true_positions_lie_within_the_numerics_term_at_very_high_accuracy() {
    front_within_the_numerics_term(Accuracy::VeryHigh);
}

fn front_within_the_numerics_term(accuracy: Accuracy) {
    let cases = family();
    let mut failures = Vec::new();
    let mut refused = Vec::new();
    let mut worst: std::collections::BTreeMap<usize, f64> = Default::default();
    for (i, c) in cases.iter().enumerate() {
        let dir = tempfile::tempdir().expect("tempdir");
        let src = c.source();
        let r = bridge_common::run_at(&src, Some(dir.path()), accuracy);
        let a = &r.vehicles[0];
        // A crosses in well under the horizon; a dissipative preset may still call it infeasible
        // where the lane is a few cells wide (conservative: there is then no corridor to check).
        if !a.feasible && accuracy != Accuracy::High {
            refused.push(i);
            continue;
        }
        assert!(a.feasible, "case {i}: A alone crosses in well under the horizon\n{src}");
        let (dep, arr) = (a.departure.expect("window"), a.arrival.expect("window"));
        let numerics = r.vehicles[1].margins.expect("B keeps margins to A").numerics;
        let cells: Array3<f32> =
            ndarray_npy::read_npy(dir.path().join("A.corridor_cells_xy.npy")).expect("cells");
        let (l, e, w, v) = (c.half_length, c.box_len, c.lane, c.speed_a);
        let h = [2.0 * l / (c.nx - 1) as f64, 0.6 / (c.ny - 1) as f64];
        assert!((numerics - islc::verify::danger::FRONT_CELLS * h[0].max(h[1])).abs() < 1e-12);
        let lo = [-l, -0.3];
        let (mut lag, mut at) = (0.0f64, String::new());
        for k in 0..cells.dim().0 {
            let t = k as f64 * c.step;
            if t < dep[0] - 1e-9 || t > arr[1] + 1e-9 {
                continue;
            }
            let front = (-l + e + v * (t - dep[0])).min(l);
            let back = (l - e - v * (arr[1] - t)).max(-l);
            assert!(back <= front + 1e-9, "case {i}: A can be somewhere at {t} s");
            let sample = cells.index_axis(ndarray::Axis(0), k);
            for (name, x) in [("front", front), ("back", back), ("middle", 0.5 * (front + back))] {
                for y in [-w, 0.0, w] {
                    let d = distance(&sample, lo, h, [x, y]);
                    if d > lag {
                        (lag, at) = (d, format!("{name} ({x:.3}, {y:.3}) m at {t:.2} s"));
                    }
                }
            }
        }
        let width = (2.0 * w / h[1]).round() as usize;
        let cells_lag = lag / h[0].max(h[1]);
        worst.entry(width).and_modify(|x| *x = x.max(cells_lag)).or_insert(cells_lag);
        if lag > numerics + 1e-9 {
            failures.push(format!(
                "case {i}: the true {at} is {lag:.3} m from A's cells, more than the numerics term {numerics:.3} m\n{src}"
            ));
        }
    }
    eprintln!(
        "front error at {accuracy:?}: {} cases; worst distance of a true position from the cells, in cells of the larger spacing, by lane width in cells: {worst:?} (the term keeps {})",
        cases.len(),
        islc::verify::danger::FRONT_CELLS
    );
    assert!(
        failures.is_empty(),
        "{accuracy:?}: {} of {}:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    // The family must show the lag it is about, or it proves nothing: narrow lanes lag most
    // (at `high`, more than a cell; the other presets lag less or refuse the narrowest lanes).
    eprintln!("{accuracy:?}: A refused in cases {refused:?}");
    assert!(refused.len() * 4 <= cases.len(), "{accuracy:?}: A refused in {} cases", refused.len());
    let lag = if accuracy == Accuracy::High { 1.0 } else { 0.5 };
    assert!(worst[&2] > lag && worst[&2] >= worst[&8], "{accuracy:?}: {worst:?}");
}
