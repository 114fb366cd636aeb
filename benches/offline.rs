//! The reference scenario's V1 offline tube (`examples/t_intersection.isl`): 5-D bicycle, 31×31×31×7×11,
//! 10 s horizon every 0.2 s (51 samples), `high` preset (WENO3 + TVD-RK3 + global LF, CFL 0.75),
//! f32; target exit2, constraint = east arm westbound lane ∪ stem southbound lane ∪ crossing box.
//!
//! ```text
//! cargo bench --bench offline -- [--grid 31|21|11 | --shape NXY,NTH,NDE,NV] [--preset high] [--threads N] [--isa avx2] [--dump V.npy]
//! ```
//! Prints wall time, steps, per-step time and node-updates per second (`nodes × stages / s`).
//! `--dump` writes V(z, 0) for `bench/reference/side_by_side.py`.

/// As the `islc` binary: cache entries are mapped from the page cache (`islc::mapped`).
#[cfg(all(target_os = "linux", target_endian = "little"))]
#[global_allocator]
static ALLOCATOR: islc::mapped::Allocator = islc::mapped::Allocator;

#[path = "../tests/hj_common/mod.rs"]
mod hj_common;

use hj_common::{bicycle, bicycle_grid, v1_surfaces};
use islc::hj::{self, Accuracy, Dynamics, Grid, Isa, Problem, Progress, SolverSettings, TimeField};
use islc::model::TimeSpec;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let opt = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let n: usize = opt("--grid").and_then(|s| s.parse().ok()).unwrap_or(31);
    let preset = opt("--preset").and_then(|s| Accuracy::from_name(&s)).unwrap_or(Accuracy::High);
    if let Some(t) = opt("--threads").and_then(|s| s.parse().ok()) {
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global().expect("thread pool");
    }
    let (nde, nv) = if n <= 11 { (5, 5) } else { (7, 11) };
    // `--shape NXY,NTH,NDE,NV` instead of `--grid`: any grid of the same problem, e.g. to see
    // how the node rate depends on the plane's length (NDE × NV).
    let [nxy, nth, nde, nv] = match opt("--shape") {
        Some(s) => s
            .split(',')
            .map(|x| x.parse::<usize>().ok())
            .collect::<Option<Vec<_>>>()
            .and_then(|v| <[usize; 4]>::try_from(v).ok())
            .expect("--shape NXY,NTH,NDE,NV"),
        None => [n, n, nde, nv],
    };
    let setup = Instant::now();
    let grid = Grid::new(&bicycle_grid(nxy, nth, nde, nv)).expect("grid");
    // g > 0 where the rules are violated: the implicit surface of the allowed set itself.
    let (l, g) = v1_surfaces::<f32>(&grid);
    let dy = Dynamics::<f32>::new(&bicycle(), &grid).expect("dynamics");
    let isa = opt("--isa").map(|s| Isa::from_name(&s).expect("--isa baseline|avx2|avx512"));
    let settings = SolverSettings::with_accuracy(preset).isa(isa);
    let times = TimeSpec { horizon: 10.0, step: 0.2 };
    let setup_s = setup.elapsed().as_secs_f64();
    let mut last_print = Instant::now();
    let tube = hj::solve(
        &grid,
        &dy,
        &settings,
        &times,
        &Problem::ReachAvoid {
            target: TimeField::Constant(l.view()),
            constraint: TimeField::Constant(g.view()),
            terminal: None,
        },
        &mut |p: &Progress| {
            if last_print.elapsed().as_secs_f64() > 5.0 || p.done == p.samples {
                eprintln!("  sample {}/{} (t = {:.1} s), {} steps", p.done, p.samples, p.time, p.steps);
                last_print = Instant::now();
            }
        },
    )
    .expect("solve");
    let st = tube.stats;
    let nodes = grid.num_nodes() as f64;
    println!(
        "grid {:?} ({} nodes), preset {}, f32, {} threads, kernel {}",
        grid.shape(),
        grid.num_nodes(),
        preset.name(),
        rayon::current_num_threads(),
        st.isa.name()
    );
    println!("setup {setup_s:.3} s");
    println!("wall {:.3} s", st.wall_s);
    println!(
        "steps {} (dt {:.7} s), stages {}, intervals skipped at a fixed point {}",
        st.steps, st.dt, st.stages, st.skipped_intervals
    );
    println!(
        "per step {:.2} ms, per stage {:.2} ms",
        1e3 * st.wall_s / st.steps as f64,
        1e3 * st.wall_s / st.stages as f64
    );
    println!("node-updates/s {:.3e} (per stage)", nodes * st.stages as f64 / st.wall_s);
    let v0 = tube.at(0);
    let inside = v0.iter().filter(|&&v| v <= 0.0).count();
    println!(
        "V(0) <= 0 on {inside} nodes ({:.2}%), min {:.4}",
        100.0 * inside as f64 / nodes,
        v0.iter().fold(f32::INFINITY, |a, &b| a.min(b))
    );
    if let Some(path) = opt("--dump") {
        ndarray_npy::write_npy(&path, &v0.to_owned()).expect("write npy");
        println!("dumped V(0) to {path}");
    }
}
