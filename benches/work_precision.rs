//! Work against precision of the time integrators: error against a converged answer versus
//! work, for every integrator × CFL, on the reference scenario's V1 offline tube and on two
//! problems with analytic answers. This is how the presets are chosen (`docs/src/numerics.md`).
//!
//! ```text
//! cargo bench --bench work_precision -- [--grid 11|21|31] [--reference-cfl 0.05] [--out DIR]
//! ```
//!
//! - **v1**: the 5-D bicycle reach-avoid tube of `benches/offline.rs` (WENO3, global LF, f32) on
//!   `--grid` (21 by default: 21×21×21×7×11). Its reference is the same grid and scheme with
//!   TVD-RK3 at `--reference-cfl` (the reference solver's method, with its steps refined until
//!   the time error is negligible): what is measured is the error each integrator adds in time.
//!   Errors: nodes of the whole tube whose sign differs from the reference (split into *gained*,
//!   inside here and outside there, the optimistic direction for a satisfaction set, and *lost*),
//!   and max |ΔV| where |V_ref| < 2 Δx (near the zero level).
//! - **advection**: ẋ = 1 of sin on a periodic 64-node axis over 1 s (WENO5, f64): max |V − exact|.
//! - **box**: ż = u, |u_i| ≤ 1, the box [-0.2, 0.2]² grown for 0.5 s on 41×41 (WENO3, f64):
//!   max |V − exact| inside, and sign errors away from the kinks (Hopf-Lax).
//!
//! Writes `DIR/work_precision.csv` and `DIR/work_precision.png` (default DIR: `target/bench`)
//! and prints a Markdown table with the seconds of each solve (v1: the faster of two runs). The
//! plot's work axis is the stage count, which the seconds follow on v1 (about 3 ms a stage on
//! the 21 grid on 2 cores) and which, unlike sub-millisecond timings, does not drift.

#[cfg(all(target_os = "linux", target_endian = "little"))]
#[global_allocator]
static ALLOCATOR: islc::mapped::Allocator = islc::mapped::Allocator;

#[path = "../tests/hj_common/mod.rs"]
mod hj_common;

use hj_common::{axis, bicycle, bicycle_grid, c, model, v1_surfaces, var};
use islc::hj::{self, Accuracy, Dynamics, Grid, Problem, SolverSettings, TimeField, TimeIntegrator, surface};
use islc::model::{GridSpec, SetExpr, TimeSpec};
use ndarray::{ArrayD, IxDyn};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

const FONT: &str = "islc-sans";
static FONT_BYTES: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

const INTEGRATORS: [TimeIntegrator; 3] = [TimeIntegrator::Rk3, TimeIntegrator::Ssp43, TimeIntegrator::Ssp104];
const CFLS: [f64; 4] = [0.5, 0.75, 0.9, 1.0];

struct Row {
    case: &'static str,
    integrator: TimeIntegrator,
    cfl: f64,
    seconds: f64,
    stages: u64,
    /// The case's main error (max |ΔV| near the zero level, or max |V − exact|).
    error: f64,
    /// v1: mean |ΔV| near the zero level.
    mean: f64,
    gained: usize,
    lost: usize,
}

fn no_progress(_: &hj::Progress) {}

fn settings(acc: Accuracy, integrator: TimeIntegrator, cfl: f64) -> SolverSettings {
    SolverSettings::with_accuracy(acc).integrator(integrator).cfl(cfl)
}

/// Repeat a small solve until it has run for 0.3 s: the seconds of one solve.
fn timed<R>(mut f: impl FnMut() -> R) -> (R, f64) {
    let start = Instant::now();
    let mut runs = 0u32;
    loop {
        let r = f();
        runs += 1;
        let s = start.elapsed().as_secs_f64();
        if s > 0.3 {
            return (r, s / runs as f64);
        }
    }
}

fn v1(n: usize, reference_cfl: f64, rows: &mut Vec<Row>) {
    let (nde, nv) = if n <= 11 { (5, 5) } else { (7, 11) };
    let grid = Grid::new(&bicycle_grid(n, n, nde, nv)).expect("grid");
    let (l, g) = v1_surfaces::<f32>(&grid);
    let dy = Dynamics::<f32>::new(&bicycle(), &grid).expect("dynamics");
    let times = TimeSpec { horizon: 10.0, step: 0.2 };
    let problem = Problem::ReachAvoid {
        target: TimeField::Constant(l.view()),
        constraint: TimeField::Constant(g.view()),
        terminal: None,
    };
    let solve =
        |s: &SolverSettings| hj::solve(&grid, &dy, s, &times, &problem, &mut no_progress).expect("solve");
    eprintln!("v1 {:?}: reference (TVD-RK3 at CFL {reference_cfl}) ...", grid.shape());
    let reference = solve(&settings(Accuracy::High, TimeIntegrator::Rk3, reference_cfl));
    eprintln!("  {:.1} s, {} stages", reference.stats.wall_s, reference.stats.stages);
    let band = 2.0 * 2.4 / (n - 1) as f32;
    let compare = |t: &hj::Tube<f32>| {
        let pairs = || reference.values.iter().zip(t.values.iter());
        let gained = pairs().filter(|(r, v)| **r > 0.0 && **v <= 0.0).count();
        let lost = pairs().filter(|(r, v)| **r <= 0.0 && **v > 0.0).count();
        let (mut max, mut sum, mut count) = (0.0f64, 0.0f64, 0usize);
        for (r, v) in pairs().filter(|(r, _)| r.abs() < band) {
            let d = (r - v).abs() as f64;
            max = max.max(d);
            sum += d;
            count += 1;
        }
        (gained, lost, max, sum / count.max(1) as f64)
    };
    // How converged the reference is: a second one, SSPRK(4,3) at the same CFL.
    let other = solve(&settings(Accuracy::High, TimeIntegrator::Ssp43, reference_cfl));
    let (gained, lost, error, mean) = compare(&other);
    eprintln!("  the two references differ: {gained} + {lost} signs, max |ΔV| {error:.2e}, mean {mean:.2e}");
    rows.push(Row {
        case: "v1-reference",
        integrator: TimeIntegrator::Ssp43,
        cfl: reference_cfl,
        seconds: other.stats.wall_s,
        stages: other.stats.stages,
        error,
        mean,
        gained,
        lost,
    });
    for integrator in INTEGRATORS {
        for cfl in CFLS {
            // The faster of two runs (the first pays for fresh pages).
            let t = solve(&settings(Accuracy::High, integrator, cfl));
            let again = solve(&settings(Accuracy::High, integrator, cfl)).stats.wall_s;
            let seconds = t.stats.wall_s.min(again);
            let (gained, lost, error, mean) = compare(&t);
            eprintln!("  {} CFL {cfl}: {seconds:.2} s", integrator.name());
            rows.push(Row {
                case: "v1",
                integrator,
                cfl,
                seconds,
                stages: t.stats.stages,
                error,
                mean,
                gained,
                lost,
            });
        }
    }
}

fn advection(rows: &mut Vec<Row>) {
    use std::f64::consts::PI;
    let n = 64;
    let grid = Grid::new(&GridSpec { axes: vec![axis(0.0, 2.0 * PI, n, true)] }).expect("grid");
    let m = model(&[Some(2.0 * PI)], vec![], vec![], vec![c(1.0)], vec![vec![]], vec![vec![]]);
    let dy = Dynamics::<f64>::new(&m, &grid).expect("dynamics");
    let seed = ArrayD::from_shape_fn(IxDyn(&[n]), |ix| grid.coords[0][ix[0]].sin());
    let problem = Problem::ReachAvoid {
        target: TimeField::None,
        constraint: TimeField::None,
        terminal: Some(seed.view()),
    };
    let times = TimeSpec { horizon: 1.0, step: 1.0 };
    sweep(rows, "advection", Accuracy::VeryHigh, &grid, &dy, &times, &problem, |v0| {
        let error = (0..n).map(|i| (v0[[i]] - (grid.coords[0][i] + 1.0).sin()).abs()).fold(0.0, f64::max);
        (error, 0, 0)
    });
}

fn box_growth(rows: &mut Vec<Row>) {
    let n = 41;
    let grid = Grid::new(&GridSpec { axes: vec![axis(-1.0, 1.0, n, false), axis(-1.0, 1.0, n, false)] })
        .expect("grid");
    let m = model(
        &[None, None],
        vec![var("u0", -1.0, 1.0), var("u1", -1.0, 1.0)],
        vec![],
        vec![c(0.0), c(0.0)],
        vec![vec![c(1.0), c(0.0)], vec![c(0.0), c(1.0)]],
        vec![vec![], vec![]],
    );
    let dy = Dynamics::<f64>::new(&m, &grid).expect("dynamics");
    let target = SetExpr::Box { axes: vec![0, 1], lo: vec![-0.2, -0.2], hi: vec![0.2, 0.2] };
    let l: ArrayD<f64> = surface::evaluate(&target, &grid).expect("surface");
    let problem = Problem::BackwardReach { target: TimeField::Constant(l.view()) };
    let times = TimeSpec { horizon: 0.5, step: 0.25 };
    sweep(rows, "box", Accuracy::High, &grid, &dy, &times, &problem, |v0| {
        let (mut error, mut gained, mut lost) = (0.0f64, 0, 0);
        for i in 0..n {
            for j in 0..n {
                let (x, y) = (grid.coords[0][i], grid.coords[1][j]);
                let exact = (x.abs() - 0.5).max(0.0).max((y.abs() - 0.5).max(0.0)) - 0.2;
                if (8..33).contains(&i) && (8..33).contains(&j) {
                    error = error.max((v0[[i, j]] - exact).abs());
                }
                match (v0[[i, j]] <= 0.0, exact <= 0.0) {
                    (true, false) => gained += 1,
                    (false, true) => lost += 1,
                    _ => {}
                }
            }
        }
        (error, gained, lost)
    });
}

/// Every integrator × CFL on a small f64 problem with an exact answer: `judge` gives the error
/// of V(·, 0) and the nodes gained and lost.
#[allow(clippy::too_many_arguments)]
fn sweep(
    rows: &mut Vec<Row>,
    case: &'static str,
    scheme: Accuracy,
    grid: &Grid,
    dy: &Dynamics<f64>,
    times: &TimeSpec,
    problem: &Problem<'_, f64>,
    judge: impl Fn(ndarray::ArrayViewD<'_, f64>) -> (f64, usize, usize),
) {
    for integrator in INTEGRATORS {
        for cfl in CFLS {
            let s = settings(scheme, integrator, cfl);
            let (t, seconds) =
                timed(|| hj::solve(grid, dy, &s, times, problem, &mut no_progress).expect("solve"));
            let (error, gained, lost) = judge(t.at(0));
            rows.push(Row {
                case,
                integrator,
                cfl,
                seconds,
                stages: t.stats.stages,
                error,
                mean: f64::NAN,
                gained,
                lost,
            });
        }
    }
}

fn plot(rows: &[Row], path: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).map_err(|_| "invalid font")?;
    let cases = ["v1", "advection", "box"];
    let root = BitMapBackend::new(path, (1300, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let colours = [RGBColor(31, 119, 180), RGBColor(255, 127, 14), RGBColor(44, 160, 44)];
    for (area, case) in root.split_evenly((1, cases.len())).iter().zip(cases) {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.case == case).collect();
        // v1: the nodes of the tube whose sign differs from the reference; else max |V − exact|.
        let metric =
            |r: &Row| if case == "v1" { (r.gained + r.lost).max(1) as f64 } else { r.error.max(1e-12) };
        let ylabel = if case == "v1" { "nodes of the tube with the wrong sign" } else { "max |V - exact|" };
        let x = |r: &Row| r.stages as f64;
        let (s0, s1) = rs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| (a.min(x(r)), b.max(x(r))));
        let floor = rows
            .iter()
            .find(|r| r.case == "v1-reference" && case == "v1")
            .map(|r| (r.gained + r.lost) as f64);
        let e0 = floor.unwrap_or(f64::INFINITY);
        let (e0, e1) = rs.iter().fold((e0, 0.0f64), |(a, b), r| (a.min(metric(r)), b.max(metric(r))));
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{case}: error against work, CFL 0.5 - 1.0"), (FONT, 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d((s0 * 0.8..s1 * 1.25).log_scale(), (e0 * 0.5..e1 * 2.0).log_scale())?;
        chart
            .configure_mesh()
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .x_desc("stages (evaluations of the spatial operator)")
            .y_desc(ylabel)
            .light_line_style(WHITE)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        for (k, integrator) in INTEGRATORS.iter().enumerate() {
            let pts: Vec<(f64, f64)> =
                rs.iter().filter(|r| r.integrator == *integrator).map(|r| (x(r), metric(r))).collect();
            let colour = colours[k];
            chart
                .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))?
                .label(integrator.display_name())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))?;
        }
        if let Some(f) = floor {
            let dashed = BLACK.mix(0.6).stroke_width(1);
            chart
                .draw_series(DashedLineSeries::new(vec![(s0 * 0.8, f), (s1 * 1.25, f)], 6, 4, dashed))?
                .label("two converged references differ by")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], dashed));
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 12))
            .border_style(BLACK)
            .background_style(WHITE.mix(0.85))
            .draw()?;
    }
    root.present()?;
    Ok(())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let opt = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let n: usize = opt("--grid").and_then(|s| s.parse().ok()).unwrap_or(21);
    let reference_cfl: f64 = opt("--reference-cfl").and_then(|s| s.parse().ok()).unwrap_or(0.05);
    let out = PathBuf::from(opt("--out").unwrap_or_else(|| "target/bench".into()));
    std::fs::create_dir_all(&out).expect("output directory");
    let mut rows = Vec::new();
    advection(&mut rows);
    box_growth(&mut rows);
    v1(n, reference_cfl, &mut rows);
    let mut csv =
        String::from("case,integrator,cfl,seconds,stages,max_error,mean_error_near_zero,gained,lost\n");
    println!(
        "{} threads; v1 on the {n} grid against TVD-RK3 at CFL {reference_cfl}\n",
        rayon::current_num_threads()
    );
    println!("| case | integrator | CFL | seconds | stages | max error | mean near 0 | gained | lost |");
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for r in &rows {
        let _ = writeln!(
            csv,
            "{},{},{},{:.6},{},{:.6e},{:.6e},{},{}",
            r.case,
            r.integrator.name(),
            r.cfl,
            r.seconds,
            r.stages,
            r.error,
            r.mean,
            r.gained,
            r.lost
        );
        let secs = if r.seconds < 0.1 {
            format!("{:.2} ms", 1e3 * r.seconds)
        } else {
            format!("{:.2} s", r.seconds)
        };
        let mean = if r.mean.is_nan() { "—".to_string() } else { format!("{:.2e}", r.mean) };
        println!(
            "| {} | {} | {} | {secs} | {} | {:.2e} | {mean} | {} | {} |",
            r.case,
            r.integrator.display_name(),
            r.cfl,
            r.stages,
            r.error,
            r.gained,
            r.lost
        );
    }
    std::fs::write(out.join("work_precision.csv"), csv).expect("write csv");
    plot(&rows, &out.join("work_precision.png")).expect("plot");
    println!(
        "\nwrote {} and {}",
        out.join("work_precision.csv").display(),
        out.join("work_precision.png").display()
    );
}
