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

use islc::check::{FsLoader, check_source};
use islc::hj::Accuracy;
use islc::source::SourceMap;
use islc::verify::output::Report;
use islc::verify::progress::{Progress, ProgressMode};
use islc::verify::{RunOptions, verify};
use ndarray::Array3;

struct Case {
    half_length: f64,
    box_len: f64,
    lane: f64,
    nx: usize,
    ny: usize,
    speed: f64,
    horizon: f64,
    step: f64,
    depart: [f64; 2],
}

impl Case {
    fn source(&self) -> String {
        let (l, e, w) = (self.half_length, self.box_len, self.lane);
        let ylo = -0.3;
        format!(
            "use std::models::single_integrator;\n\
             grid single_integrator {{ x: [{lo}, {l}] m / {nx}; y: [{ylo}, {yhi}] m / {ny}; }}\n\
             horizon {t} s every {dt} s;\n\
             clearance {c} m;\n\
             set lane = y in [-{w}, {w}] m;\n\
             set west = x in [{lo}, {we}] m and y in [-{w}, {w}] m;\n\
             set east = x in [{ee}, {l}] m and y in [-{w}, {w}] m;\n\
             priority A > B;\n\
             vehicle A: single_integrator(max_speed = {v} m/s) {{\n\
               entry west depart in [{a0} s, {a1} s];\n\
               exit east arrive in [0 s, {t} s];\n\
               spec eventually east and always lane;\n\
             }}\n\
             vehicle B: single_integrator(max_speed = {v} m/s) {{\n\
               entry east depart in [0 s, {t} s];\n\
               exit west arrive in [0 s, {t} s];\n\
               spec eventually west and always lane and always not conflict(higher);\n\
             }}\n",
            lo = -l,
            we = -l + e,
            ee = l - e,
            yhi = -ylo,
            nx = self.nx,
            ny = self.ny,
            t = self.horizon,
            dt = self.step,
            c = 2.0 * w + 0.02,
            v = self.speed,
            a0 = self.depart[0],
            a1 = self.depart[1],
        )
    }
}

fn run(src: &str, out: &std::path::Path) -> Report {
    let mut map = SourceMap::new();
    let id = map.add("bridge.isl", src.to_string(), false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    let hir = hir.unwrap_or_else(|| panic!("checks: {:?}\n{src}", diags.sorted()));
    let opts = RunOptions {
        accuracy: Accuracy::High,
        cache: None,
        out: Some(out.to_path_buf()),
        input: "bridge.isl".into(),
        grid_overridden: false,
    };
    verify(&hir, &opts, &Progress::new(ProgressMode::Quiet)).expect("verify runs").report
}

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
fn family() -> Vec<Case> {
    let mut cases = Vec::new();
    for &(ny, nodes) in &[(7usize, 3usize), (7, 5), (13, 3), (13, 5), (13, 9), (25, 5), (25, 9)] {
        for &nx in &[11usize, 21, 41, 81] {
            for &step in &[0.05, 0.2] {
                for &speed in &[0.5, 1.0] {
                    let hy = 0.6 / (ny - 1) as f64;
                    cases.push(Case {
                        half_length: 1.0,
                        box_len: 0.3,
                        lane: (nodes - 1) as f64 / 2.0 * hy,
                        nx,
                        ny,
                        speed,
                        horizon: 6.0,
                        step,
                        depart: [0.0, 1.0],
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
    let cases = family();
    let mut failures = Vec::new();
    let mut worst: std::collections::BTreeMap<usize, f64> = Default::default();
    for (i, c) in cases.iter().enumerate() {
        let dir = tempfile::tempdir().expect("tempdir");
        let src = c.source();
        let r = run(&src, dir.path());
        let a = &r.vehicles[0];
        assert!(a.feasible, "case {i}: A alone crosses in well under the horizon\n{src}");
        let (dep, arr) = (a.departure.expect("window"), a.arrival.expect("window"));
        let numerics = r.vehicles[1].margins.expect("B keeps margins to A").numerics;
        let cells: Array3<f32> =
            ndarray_npy::read_npy(dir.path().join("A.corridor_cells_xy.npy")).expect("cells");
        let (l, e, w, v) = (c.half_length, c.box_len, c.lane, c.speed);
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
        "front error: {} cases; worst distance of a true position from the cells, in cells of the larger spacing, by lane width in cells: {worst:?} (the term keeps {})",
        cases.len(),
        islc::verify::danger::FRONT_CELLS
    );
    assert!(failures.is_empty(), "{} of {}:\n{}", failures.len(), cases.len(), failures.join("\n"));
    // The family must show the lag it is about, or it proves nothing: narrow lanes lag most.
    assert!(worst[&2] > 1.0 && worst[&2] >= worst[&8], "{worst:?}");
}
