//! The one-lane bridge of the soundness families (`tests/soundness.rs`, `tests/front_error.rs`)
//! and the generator the generated families draw from (also `tests/contract.rs`):
//! two single integrators in one lane of a bridge, A (higher priority) west → east and B east →
//! west, as an `.isl` file; and verifying such a file in process.
#![allow(dead_code)]

use islc::check::{FsLoader, check_source};
use islc::hj::Accuracy;
use islc::results::Report;
use islc::source::SourceMap;
use islc::verify::progress::{Progress, ProgressMode};
use islc::verify::{RunOptions, verify};

#[derive(Clone, Debug)]
pub struct Bridge {
    pub half_length: f64,
    pub box_len: f64,
    pub lane: f64,
    pub clearance: f64,
    pub nx: usize,
    pub ny: usize,
    pub speed_a: f64,
    pub speed_b: f64,
    pub horizon: f64,
    pub step: f64,
    pub depart_a: [f64; 2],
    pub arrive_a_by: f64,
    pub depart_b: [f64; 2],
}

impl Bridge {
    pub fn source(&self) -> String {
        let (l, e, w) = (self.half_length, self.box_len, self.lane);
        format!(
            "use std::models::single_integrator;\n\
             grid single_integrator {{ x: [{lo}, {l}] m / {nx}; y: [-0.3, 0.3] m / {ny}; }}\n\
             horizon {t} s every {dt} s;\n\
             clearance {c} m;\n\
             set lane = y in [-{w}, {w}] m;\n\
             set west = x in [{lo}, {we}] m and y in [-{w}, {w}] m;\n\
             set east = x in [{ee}, {l}] m and y in [-{w}, {w}] m;\n\
             priority A > B;\n\
             vehicle A: single_integrator(max_speed = {sa} m/s) {{\n\
               entry west depart in [{a0} s, {a1} s];\n\
               exit east arrive in [0 s, {ha} s];\n\
               spec eventually east and always lane;\n\
             }}\n\
             vehicle B: single_integrator(max_speed = {sb} m/s) {{\n\
               entry east depart in [{b0} s, {b1} s];\n\
               exit west arrive in [0 s, {t} s];\n\
               spec eventually west and always lane and always not conflict(higher);\n\
             }}\n",
            lo = -l,
            we = -l + e,
            ee = l - e,
            nx = self.nx,
            ny = self.ny,
            t = self.horizon,
            dt = self.step,
            c = self.clearance,
            sa = self.speed_a,
            sb = self.speed_b,
            a0 = self.depart_a[0],
            a1 = self.depart_a[1],
            ha = self.arrive_a_by,
            b0 = self.depart_b[0],
            b1 = self.depart_b[1],
        )
    }
}

/// Verify `src` (at high accuracy, without a cache), writing the results to `out` when given.
pub fn run(src: &str, out: Option<&std::path::Path>) -> Report {
    run_at(src, out, Accuracy::High)
}

/// Verify `src` at `accuracy` (without a cache), writing the results to `out` when given.
pub fn run_at(src: &str, out: Option<&std::path::Path>, accuracy: Accuracy) -> Report {
    let mut map = SourceMap::new();
    let id = map.add("bridge.isl", src.to_string(), false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    let hir = hir.unwrap_or_else(|| panic!("bridge checks: {:?}\n{src}", diags.sorted()));
    let opts = RunOptions {
        accuracy,
        cache: None,
        out: out.map(std::path::Path::to_path_buf),
        input: "bridge.isl".into(),
        grid_overridden: false,
    };
    verify(&hir, &opts, &Progress::new(ProgressMode::Quiet)).expect("verify runs").report
}

/// A small deterministic generator (no dependency, reproducible across platforms).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        xs[((self.0 >> 33) as usize) % xs.len()]
    }
}
