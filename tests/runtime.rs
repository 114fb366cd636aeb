//! Numeric tests of the HJ runtime against analytic solutions (not snapshot-based).

mod hj_common;

use hj_common::*;
use islc::hj::{
    self, Accuracy, Dynamics, Grid, Problem, Progress, SolveError, SolverSettings, TimeField, surface,
};
use islc::model::{BinaryOp, Expr, GridSpec, SetExpr, TimeSpec, UnaryOp};
use ndarray::ArrayD;

fn no_progress(_: &Progress) {}

/// ż = u, |u_i| ≤ 1 in `d` dimensions.
fn single_integrator(d: usize) -> islc::model::Model {
    let g = (0..d).map(|i| (0..d).map(|j| c(if i == j { 1.0 } else { 0.0 })).collect()).collect();
    model(
        &vec![None; d],
        (0..d).map(|i| var(&format!("u{i}"), -1.0, 1.0)).collect(),
        vec![],
        vec![c(0.0); d],
        g,
        vec![vec![]; d],
    )
}

#[test]
fn single_integrator_box_target_grows_by_t_per_axis() {
    let spec = GridSpec { axes: vec![axis(-1.0, 1.0, 41, false), axis(-1.0, 1.0, 41, false)] };
    let grid = Grid::new(&spec).expect("grid");
    let target = SetExpr::Box { axes: vec![0, 1], lo: vec![-0.2, -0.2], hi: vec![0.2, 0.2] };
    let l: ArrayD<f64> = surface::evaluate(&target, &grid).expect("surface");
    let dy = Dynamics::<f64>::new(&single_integrator(2), &grid).expect("dynamics");
    let times = TimeSpec { horizon: 0.5, step: 0.25 };
    // Every preset, and the `high` scheme (WENO3) with each SSP integrator at CFL 0.75.
    let mut cases: Vec<(String, SolverSettings)> =
        Accuracy::ALL.iter().map(|&a| (format!("{a:?}"), SolverSettings::with_accuracy(a))).collect();
    for integ in [hj::TimeIntegrator::Ssp43, hj::TimeIntegrator::Ssp104] {
        cases.push((
            format!("High, {integ:?}"),
            SolverSettings::with_accuracy(Accuracy::High).integrator(integ),
        ));
    }
    for (acc, settings) in cases {
        let tube = hj::solve(
            &grid,
            &dy,
            &settings,
            &times,
            &Problem::BackwardReach { target: TimeField::Constant(l.view()) },
            &mut no_progress,
        )
        .expect("solve");
        assert_eq!(tube.values.shape(), &[3, 41, 41]);
        let mut worst: f64 = 0.0;
        for (k, &t) in [0.5, 0.25, 0.0].iter().enumerate() {
            // Exact (Hopf-Lax): V(z, t) = max_i(max(|z_i| − τ, 0)) − 0.2 with τ = T − t.
            let v = tube.at(k);
            for i in 8..33 {
                for j in 8..33 {
                    let (x, y) = (grid.coords[0][i], grid.coords[1][j]);
                    let exact = (x.abs() - t).max(0.0).max((y.abs() - t).max(0.0)) - 0.2;
                    worst = worst.max((v[[i, j]] - exact).abs());
                }
            }
        }
        // Kinks of the max-form give O(dx) errors; dx = 0.05.
        // The max-form has kinks, where Lax-Friedrichs smears by O(dx) (dx = 0.05).
        assert!(worst < 0.1, "{acc}: max error {worst}");
        // The set itself: [-0.7, 0.7]^2 at t = 0, exactly on nodes.
        let v0 = tube.at(0);
        let inside = |x: f64| x.abs() <= 0.7 + 1e-9;
        for i in 0..41 {
            for j in 0..41 {
                let (x, y) = (grid.coords[0][i], grid.coords[1][j]);
                let far = (x.abs() - 0.7).abs() > 0.051 && (y.abs() - 0.7).abs() > 0.051;
                if far {
                    assert_eq!(v0[[i, j]] <= 0.0, inside(x) && inside(y), "{acc} at ({x}, {y})");
                }
            }
        }
    }
}

/// ż = u · z/|z| with u ∈ [−1, 1]: isotropic radial speed 1; the ball grows to radius r + t.
#[test]
fn ball_under_isotropic_speed_grows_to_radius_r_plus_t() {
    let norm =
        un(UnaryOp::Sqrt, bin(BinaryOp::Add, bin(BinaryOp::Mul, s(0), s(0)), bin(BinaryOp::Mul, s(1), s(1))));
    let m = model(
        &[None, None],
        vec![var("u", -1.0, 1.0)],
        vec![],
        vec![c(0.0), c(0.0)],
        vec![vec![bin(BinaryOp::Div, s(0), norm.clone())], vec![bin(BinaryOp::Div, s(1), norm)]],
        vec![vec![], vec![]],
    );
    // Even node counts: the origin (where z/|z| is undefined) is not a node.
    let spec = GridSpec { axes: vec![axis(-1.0, 1.0, 50, false), axis(-1.0, 1.0, 50, false)] };
    let grid = Grid::new(&spec).expect("grid");
    let ball = SetExpr::Ball { axes: vec![0, 1], center: vec![0.0, 0.0], radius: 0.3 };
    let l: ArrayD<f64> = surface::evaluate(&ball, &grid).expect("surface");
    let dy = Dynamics::<f64>::new(&m, &grid).expect("dynamics");
    let tube = hj::solve(
        &grid,
        &dy,
        &SolverSettings::with_accuracy(Accuracy::High),
        &TimeSpec { horizon: 0.4, step: 0.1 },
        &Problem::BackwardReach { target: TimeField::Constant(l.view()) },
        &mut no_progress,
    )
    .expect("solve");
    let v0 = tube.at(0);
    let mut worst: f64 = 0.0;
    for i in 0..50 {
        for j in 0..50 {
            let r = grid.coords[0][i].hypot(grid.coords[1][j]);
            if r < 0.95 {
                worst = worst.max((v0[[i, j]] - ((r - 0.4).max(0.0) - 0.3)).abs());
            }
        }
    }
    assert!(worst < 0.03, "max |V - (|z| - 0.7)| = {worst}");
}

/// Linear advection ẋ = 1 on a periodic domain, no post-processing: V(x, 0) = V_T(x + T).
fn advection_error(n: usize, acc: Accuracy) -> f64 {
    let (v0, _) = advect_sin(n, &SolverSettings::with_accuracy(acc).cfl(0.5));
    let dx = 2.0 * std::f64::consts::PI / n as f64;
    v0.iter().enumerate().map(|(i, v)| (v - (i as f64 * dx + 1.0).sin()).abs()).fold(0.0, f64::max)
}

#[test]
fn error_shrinks_at_the_schemes_order() {
    // (preset, minimal observed order over two refinements).
    for (acc, order) in
        [(Accuracy::Low, 0.85), (Accuracy::Medium, 1.6), (Accuracy::High, 1.8), (Accuracy::VeryHigh, 2.8)]
    {
        let e: Vec<f64> = [40, 80, 160].iter().map(|&n| advection_error(n, acc)).collect();
        let p1 = (e[0] / e[1]).log2();
        let p2 = (e[1] / e[2]).log2();
        assert!(p1 > order && p2 > order, "{acc:?}: errors {e:?}, orders {p1:.2} {p2:.2}");
    }
}

#[test]
fn one_and_many_threads_give_identical_bits() {
    let spec = bicycle_grid(9, 9, 5, 5);
    let grid = Grid::new(&spec).expect("grid");
    let target = SetExpr::Box { axes: vec![0, 1], lo: vec![-0.4, -1.0], hi: vec![-0.1, -0.7] };
    let obstacle = SetExpr::Ball { axes: vec![0, 1], center: vec![0.0, 0.0], radius: 0.3 };
    let l: ArrayD<f32> = surface::evaluate(&target, &grid).expect("surface");
    let g: ArrayD<f32> = surface::evaluate(&SetExpr::Complement(Box::new(obstacle)), &grid).expect("surface");
    let dy = Dynamics::<f32>::new(&bicycle(), &grid).expect("dynamics");
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        pool.install(|| {
            hj::solve(
                &grid,
                &dy,
                &SolverSettings::with_accuracy(Accuracy::High),
                &TimeSpec { horizon: 1.0, step: 0.2 },
                &reach_avoid(&l, &g),
                &mut no_progress,
            )
            .expect("solve")
        })
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.values.shape(), b.values.shape());
    assert!(a.values.iter().zip(b.values.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(a.values.iter().any(|&x| x < 0.0));
}

#[test]
fn cfl_time_steps_match_the_reference_measurements() {
    // hj_reachability 0.7.0's CFL steps on these grids (bench/RESULTS.md, "Agreement with
    // hj_reachability 0.7.0"): 11x11x11x5x5: 0.0343211; 21x21x21x7x11: 0.0190523;
    // 31x31x31x7x11: 0.0153456.
    for ((nxy, nde, nv), want) in
        [((11, 5, 5), 0.0343211), ((21, 7, 11), 0.0190523), ((31, 7, 11), 0.0153456)]
    {
        let grid = Grid::new(&bicycle_grid(nxy, nxy, nde, nv)).expect("grid");
        let dy = Dynamics::<f32>::new(&bicycle(), &grid).expect("dynamics");
        let dt = 0.75 / dy.cfl_rate;
        assert!((dt - want).abs() < 2e-7, "{nxy}: dt {dt} vs {want}");
    }
}

#[test]
fn invariance_keeps_the_viability_kernel_of_a_double_integrator() {
    // ẋ = v, v̇ = u, |u| ≤ 1, C = {|x| ≤ 1}: the kernel is v² ≤ 2(1 − x·sign v).
    let spec = GridSpec { axes: vec![axis(-1.5, 1.5, 61, false), axis(-2.0, 2.0, 61, false)] };
    let grid = Grid::new(&spec).expect("grid");
    let m = model(
        &[None, None],
        vec![var("u", -1.0, 1.0)],
        vec![],
        vec![s(1), c(0.0)],
        vec![vec![c(0.0)], vec![c(1.0)]],
        vec![vec![], vec![]],
    );
    let dy = Dynamics::<f64>::new(&m, &grid).expect("dynamics");
    let cset = SetExpr::Interval { axis: 0, lo: -1.0, hi: 1.0 };
    // g > 0 where the constraint is violated: the implicit surface of C itself.
    let g: ArrayD<f64> = surface::evaluate(&cset, &grid).expect("surface");
    let tube = hj::solve(
        &grid,
        &dy,
        &SolverSettings::with_accuracy(Accuracy::High),
        &TimeSpec { horizon: 3.0, step: 0.5 },
        &Problem::Invariance { constraint: TimeField::Constant(g.view()) },
        &mut no_progress,
    )
    .expect("solve");
    let v0 = tube.at(0);
    let (mut agree, mut total) = (0, 0);
    for i in 0..61 {
        for j in 0..61 {
            let (x, v) = (grid.coords[0][i], grid.coords[1][j]);
            let margin = 2.0 * (1.0 - x * v.signum()) - v * v;
            if x.abs() <= 1.0 && margin.abs() < 0.3 {
                continue; // near the kernel's boundary
            }
            let exact = x.abs() <= 1.0 && margin >= 0.0;
            total += 1;
            agree += usize::from((v0[[i, j]] <= 0.0) == exact);
        }
    }
    assert!(agree as f64 >= 0.99 * total as f64, "{agree}/{total}");
}

#[test]
fn forward_tube_of_a_drifting_box_moves_and_grows() {
    // ż = (1, 0) + u, |u_i| ≤ 0.5: from [-0.1, 0.1]^2 the reachable set at t is
    // [-0.1 + 0.5t, 0.1 + 1.5t] × [-0.1 - 0.5t, 0.1 + 0.5t].
    let spec = GridSpec { axes: vec![axis(-1.0, 2.0, 61, false), axis(-1.5, 1.5, 61, false)] };
    let grid = Grid::new(&spec).expect("grid");
    let m = model(
        &[None, None],
        vec![var("u0", -0.5, 0.5), var("u1", -0.5, 0.5)],
        vec![],
        vec![c(1.0), c(0.0)],
        vec![vec![c(1.0), c(0.0)], vec![c(0.0), c(1.0)]],
        vec![vec![], vec![]],
    );
    // The forward tube is the backward reach tube of the reversed dynamics, read from the
    // last sample: sample `last - k` is the set reachable within `[0, t_k]` (how `verify`
    // computes its forward tubes).
    let dy = Dynamics::<f64>::build(&m, &grid, hj::Dissipation::Global, true).expect("dynamics");
    let x0 = SetExpr::Box { axes: vec![0, 1], lo: vec![-0.1, -0.1], hi: vec![0.1, 0.1] };
    let l: ArrayD<f64> = surface::evaluate(&x0, &grid).expect("surface");
    let tube = hj::solve(
        &grid,
        &dy,
        &SolverSettings::with_accuracy(Accuracy::High),
        &TimeSpec { horizon: 1.0, step: 0.5 },
        &Problem::BackwardReach { target: TimeField::Constant(l.view()) },
        &mut no_progress,
    )
    .expect("solve");
    // The last sample is the initial set; sample 0 (t = 1 forward) the tube up to t = 1.
    assert!(tube.at(2).iter().zip(l.iter()).all(|(a, b)| a == b));
    let v = tube.at(0);
    let probe = |x: f64, y: f64| hj::interpolate(&grid, v.view(), &[x, y]);
    assert!(probe(1.4, 0.0) < 0.0 && probe(1.7, 0.0) > 0.0);
    assert!(probe(0.5, 0.45) < 0.0 && probe(0.5, 0.75) > 0.0);
    assert!(probe(-0.1, 0.0) < 0.0 && probe(-0.35, 0.0) > 0.0);
    // On the forward dynamics the same problem is the backward tube: it moves the other way.
    let fwd = Dynamics::<f64>::new(&m, &grid).expect("dynamics");
    let back = hj::solve(
        &grid,
        &fwd,
        &SolverSettings::with_accuracy(Accuracy::High),
        &TimeSpec { horizon: 1.0, step: 0.5 },
        &Problem::BackwardReach { target: TimeField::Constant(l.view()) },
        &mut no_progress,
    )
    .expect("solve");
    let b = back.at(0);
    let probe = |x: f64, y: f64| hj::interpolate(&grid, b.view(), &[x, y]);
    assert!(probe(-0.5, 0.0) < 0.0 && probe(1.4, 0.0) > 0.0);
}

#[test]
fn online_resolve_with_a_time_varying_constraint_and_progress() {
    // 1-D: ż = u, |u| ≤ 1, target x ∈ [0.8, 1]; a danger interval that sweeps away over time.
    let spec = GridSpec { axes: vec![axis(-1.0, 1.0, 81, false)] };
    let grid = Grid::new(&spec).expect("grid");
    let dy = Dynamics::<f64>::new(&single_integrator(1), &grid).expect("dynamics");
    let l: ArrayD<f64> =
        surface::evaluate(&SetExpr::Interval { axis: 0, lo: 0.8, hi: 1.0 }, &grid).expect("surface");
    let times = TimeSpec { horizon: 1.0, step: 0.25 };
    let danger = |k: usize, out: &mut [f64]| {
        // Danger [0.2, 0.4] for samples 0..=2 (t ≤ 0.5), none afterwards.
        let set = if k <= 2 { SetExpr::Interval { axis: 0, lo: 0.2, hi: 0.4 } } else { SetExpr::Empty };
        let g = surface::evaluate::<f64>(
            &SetExpr::Complement(Box::new(SetExpr::Complement(Box::new(set)))),
            &grid,
        )
        .expect("surface");
        out.iter_mut().zip(g.iter()).for_each(|(o, &v)| *o = -v);
    };
    let seed = l.mapv(|v| v - 0.25); // a terminal value from an offline tube
    let mut seen = Vec::new();
    let tube = hj::solve(
        &grid,
        &dy,
        &SolverSettings::with_accuracy(Accuracy::High),
        &times,
        &Problem::ReachAvoid {
            target: TimeField::Constant(l.view()),
            constraint: TimeField::PerSample(&danger),
            terminal: Some(seed.view()),
        },
        &mut |p: &Progress| seen.push((p.done, p.time)),
    )
    .expect("solve");
    assert_eq!(seen, vec![(1, 1.0), (2, 0.75), (3, 0.5), (4, 0.25), (5, 0.0)]);
    // Terminal: min(seed, l) = seed, no danger at the last sample.
    assert!(tube.at(4).iter().zip(seed.iter()).all(|(a, b)| (a - b).abs() < 1e-12));
    let v0 = tube.at(0);
    let at = |x: f64| hj::interpolate(&grid, v0.view(), &[x]);
    // Inside the danger zone at t = 0: violated.
    assert!(at(0.3) > 0.0);
    // The sub-steps of (t_2, t_3) = (0.5, 0.75) use sample 2's danger, so left of the zone the
    // way is blocked until t = 0.75; the remaining 0.25 s cannot reach the seed's zero level
    // x = 0.55 from x < 0.2. Right of the zone everything reaches it.
    assert!(at(0.1) > 0.0 && at(-0.3) > 0.0);
    assert!(at(0.5) < 0.0 && at(0.95) < 0.0);
    // Without the danger, x ≥ 0.55 − 1 = −0.45 reaches it.
    let free = hj::solve(
        &grid,
        &dy,
        &SolverSettings::with_accuracy(Accuracy::High),
        &times,
        &Problem::ReachAvoid {
            target: TimeField::Constant(l.view()),
            constraint: TimeField::None,
            terminal: Some(seed.view()),
        },
        &mut |_: &Progress| {},
    )
    .expect("solve");
    let f0 = free.at(0);
    let at_free = |x: f64| hj::interpolate(&grid, f0.view(), &[x]);
    assert!(at_free(0.1) < 0.0 && at_free(-0.3) < 0.0 && at_free(-0.6) > 0.0);
}

#[test]
fn guards_report_errors_instead_of_panicking() {
    let spec = GridSpec { axes: vec![axis(-1.0, 1.0, 21, false)] };
    let grid = Grid::new(&spec).expect("grid");
    let dy = Dynamics::<f32>::new(&single_integrator(1), &grid).expect("dynamics");
    let l: ArrayD<f32> =
        surface::evaluate(&SetExpr::Interval { axis: 0, lo: 0.0, hi: 0.2 }, &grid).expect("surface");
    let times = TimeSpec { horizon: 1.0, step: 0.5 };
    let p = Problem::BackwardReach { target: TimeField::Constant(l.view()) };
    let bad_cfl = SolverSettings::default().cfl(1.5);
    assert!(matches!(
        hj::solve(&grid, &dy, &bad_cfl, &times, &p, &mut no_progress),
        Err(SolveError::CflOutOfRange { .. })
    ));
    let tiny = SolverSettings::default().memory_limit(100);
    assert!(matches!(
        hj::solve(&grid, &dy, &tiny, &times, &p, &mut no_progress),
        Err(SolveError::MemoryLimit { .. })
    ));
    let few = SolverSettings { max_steps_per_interval: 3, ..SolverSettings::default() };
    assert!(matches!(
        hj::solve(&grid, &dy, &few, &times, &p, &mut no_progress),
        Err(SolveError::TooManySteps { .. })
    ));
    let mut nan = l.clone();
    nan[[3]] = f32::NAN;
    let pn = Problem::BackwardReach { target: TimeField::Constant(nan.view()) };
    assert!(matches!(
        hj::solve(&grid, &dy, &SolverSettings::default(), &times, &pn, &mut no_progress),
        Err(SolveError::NonFinite { sample: 2, count: 1, .. })
    ));
    let wrong = ArrayD::<f32>::zeros(ndarray::IxDyn(&[20]));
    let pw = Problem::BackwardReach { target: TimeField::Constant(wrong.view()) };
    assert!(matches!(
        hj::solve(&grid, &dy, &SolverSettings::default(), &times, &pw, &mut no_progress),
        Err(SolveError::ShapeMismatch { .. })
    ));
    // Dynamics that blow up on the grid.
    let m =
        model(&[None], vec![], vec![], vec![bin(BinaryOp::Div, c(1.0), s(0))], vec![vec![]], vec![vec![]]);
    assert!(matches!(Dynamics::<f32>::new(&m, &grid), Err(SolveError::NonFiniteDynamics { .. })));
    let _ = Expr::Const(0.0);
}

/// A small bicycle reach-avoid solve (odd plane sizes, so every vector loop has a tail).
fn bicycle_solve<T: hj::Real>(settings: &SolverSettings, threads: usize, horizon: f64) -> hj::Tube<T> {
    let grid = Grid::new(&bicycle_grid(9, 7, 5, 5)).expect("grid");
    let target = SetExpr::Box { axes: vec![0, 1], lo: vec![-0.4, -1.0], hi: vec![-0.1, -0.7] };
    let obstacle = SetExpr::Ball { axes: vec![0, 1], center: vec![0.0, 0.0], radius: 0.3 };
    let l: ArrayD<T> = surface::evaluate(&target, &grid).expect("surface");
    let g: ArrayD<T> = surface::evaluate(&SetExpr::Complement(Box::new(obstacle)), &grid).expect("surface");
    let dy = Dynamics::<T>::new(&bicycle(), &grid).expect("dynamics");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
    pool.install(|| {
        hj::solve(
            &grid,
            &dy,
            settings,
            &TimeSpec { horizon, step: 0.2 },
            &reach_avoid(&l, &g),
            &mut no_progress,
        )
        .expect("solve")
    })
}

fn same_bits<T: hj::Real>(a: &hj::Tube<T>, b: &hj::Tube<T>) -> bool {
    a.values.shape() == b.values.shape()
        && a.values.iter().zip(b.values.iter()).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn dispatched_kernels_give_identical_bits() {
    // Every scheme (each is its own monomorphized kernel), every instruction-set variant this
    // CPU runs, 1 and 2 threads: the same bits as the baseline variant on one thread.
    for acc in Accuracy::ALL {
        let base =
            bicycle_solve::<f32>(&SolverSettings::with_accuracy(acc).isa(Some(hj::Isa::Baseline)), 1, 1.0);
        assert_eq!(base.stats.isa, hj::Isa::Baseline);
        assert!(base.values.iter().any(|&x| x < 0.0) && base.values.iter().any(|&x| x > 0.0));
        for isa in hj::Isa::ALL {
            if !isa.available() {
                eprintln!("{acc:?}: kernel variant `{}` skipped: this CPU cannot run it", isa.name());
                continue;
            }
            for threads in [1, 2] {
                let t =
                    bicycle_solve::<f32>(&SolverSettings::with_accuracy(acc).isa(Some(isa)), threads, 1.0);
                assert_eq!(t.stats.isa, isa);
                assert!(same_bits(&base, &t), "{acc:?}, kernel {}, {threads} threads differ", isa.name());
            }
        }
    }
    // f64 (the precision of the reference comparisons) too.
    let s = |isa| SolverSettings::with_accuracy(Accuracy::High).isa(Some(isa));
    let base = bicycle_solve::<f64>(&s(hj::Isa::Baseline), 1, 1.0);
    for isa in hj::Isa::ALL.into_iter().filter(|i| i.available()) {
        assert!(same_bits(&base, &bicycle_solve::<f64>(&s(isa), 2, 1.0)), "f64, kernel {}", isa.name());
    }
}

#[test]
fn a_fixed_point_stops_the_stepping_with_the_same_bits() {
    // ż = u, |u| ≤ 1 on [-1, 1]: reach [-0.2, 0.2] while staying in [-0.8, 0.8]. The value
    // settles (to the target's minimum inside the allowed set, to the constraint outside it)
    // within a few seconds; over 30 s the solver must stop stepping at the fixed point and give
    // exactly the samples that stepping every interval gives. (With WENO3, `high`, this problem
    // does not settle bit for bit within 30 s: the stop then never fires, which is also exact.)
    let grid = Grid::new(&GridSpec { axes: vec![axis(-1.0, 1.0, 21, false)] }).expect("grid");
    let l: ArrayD<f32> =
        surface::evaluate(&SetExpr::Interval { axis: 0, lo: -0.2, hi: 0.2 }, &grid).expect("surface");
    let g: ArrayD<f32> =
        surface::evaluate(&SetExpr::Interval { axis: 0, lo: -0.8, hi: 0.8 }, &grid).expect("surface");
    let dy = Dynamics::<f32>::new(&single_integrator(1), &grid).expect("dynamics");
    let run = |settings: &SolverSettings| {
        hj::solve(
            &grid,
            &dy,
            settings,
            &TimeSpec { horizon: 30.0, step: 0.2 },
            &reach_avoid(&l, &g),
            &mut no_progress,
        )
        .expect("solve")
    };
    for acc in [Accuracy::Low, Accuracy::Medium] {
        let on = SolverSettings::with_accuracy(acc);
        let stepped = run(&on.clone().fixed_point_stop(false));
        let stopped = run(&on);
        assert_eq!(stepped.stats.skipped_intervals, 0);
        assert!(stopped.stats.skipped_intervals > 0, "{acc:?}: no fixed point reached in 30 s");
        assert!(stopped.stats.steps < stepped.stats.steps);
        assert!(same_bits(&stepped, &stopped), "{acc:?}");
        eprintln!("{acc:?}: {} of 150 intervals skipped", stopped.stats.skipped_intervals);
    }
}

/// Advection ẋ = 1 of `seed` (periodic on [0, 2π), `n` nodes, f64, no post-processing) with
/// `settings` over `times`.
fn advect(n: usize, settings: &SolverSettings, seed: impl Fn(f64) -> f64, times: TimeSpec) -> hj::Tube<f64> {
    use std::f64::consts::PI;
    let spec = GridSpec { axes: vec![axis(0.0, 2.0 * PI, n, true)] };
    let grid = Grid::new(&spec).expect("grid");
    let m = model(&[Some(2.0 * PI)], vec![], vec![], vec![c(1.0)], vec![vec![]], vec![vec![]]);
    let dy = Dynamics::<f64>::new(&m, &grid).expect("dynamics");
    let seed = ArrayD::from_shape_fn(ndarray::IxDyn(&[n]), |ix| seed(grid.coords[0][ix[0]]));
    let problem = Problem::ReachAvoid {
        target: TimeField::None,
        constraint: TimeField::None,
        terminal: Some(seed.view()),
    };
    hj::solve(&grid, &dy, settings, &times, &problem, &mut no_progress).expect("solve")
}

/// [`advect`] of `sin` over 1 s: V(·, 0) at the nodes `2π i / n`, and the stats.
fn advect_sin(n: usize, settings: &SolverSettings) -> (Vec<f64>, hj::SolveStats) {
    let tube = advect(n, settings, f64::sin, TimeSpec { horizon: 1.0, step: 1.0 });
    (tube.at(0).iter().copied().collect(), tube.stats)
}

fn weno5(integrator: hj::TimeIntegrator, cfl: f64) -> SolverSettings {
    SolverSettings::with_accuracy(Accuracy::VeryHigh).integrator(integrator).cfl(cfl)
}

#[test]
fn each_integrator_converges_in_time_at_its_order_and_steps_by_its_ssp_coefficient() {
    use hj::TimeIntegrator as I;
    // The time error alone: the same grid and scheme, against SSPRK(10,4) at a CFL of 0.02
    // (its own error there is below 1e-11, far under the differences measured).
    let n = 64;
    let (reference, _) = advect_sin(n, &weno5(I::Ssp104, 0.02));
    let err = |v: &[f64]| v.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    for integ in I::ALL {
        let (a, sa) = advect_sin(n, &weno5(integ, 0.8));
        let (b, sb) = advect_sin(n, &weno5(integ, 0.4));
        // A step is c · cfl forward-Euler steps: dx = 2π/64 and |ẋ| = 1, so 1 s takes
        // ⌈1 / (c · cfl · dx)⌉ steps.
        let dx = 2.0 * std::f64::consts::PI / n as f64;
        let want = (1.0 / (integ.ssp_coefficient() * 0.8 * dx) - 1e-9).ceil() as u64;
        assert_eq!(sa.steps, want, "{integ:?}: steps at CFL 0.8");
        assert_eq!(sa.stages, want * integ.stages());
        let (ea, eb) = (err(&a), err(&b));
        let order = (ea / eb).log2();
        assert!(
            order > integ.order() as f64 - 0.35,
            "{integ:?}: time errors {ea:.3e} (CFL 0.8), {eb:.3e} (0.4): order {order:.2}, expected {}",
            integ.order()
        );
        eprintln!("{integ:?}: {} stages, time error {ea:.2e} at CFL 0.8, order {order:.2}", sa.stages);
        assert!(sb.steps > sa.steps);
    }
}

#[test]
fn ssp_integrators_keep_the_monotone_schemes_maximum_principle_at_their_largest_step() {
    use hj::TimeIntegrator as I;
    // First-order upwind with forward Euler is monotone for CFL ≤ 1: no new extrema. A method
    // with SSP coefficient c keeps that for steps up to c forward-Euler steps, so SSPRK(4,3)
    // (2 steps) and SSPRK(10,4) (6 steps) at CFL 1 must not overshoot a square wave either.
    use std::f64::consts::PI;
    let n = 100;
    let square = |x: f64| if x < PI { 1.0 } else { -1.0 };
    for integ in I::ALL {
        let settings = SolverSettings::with_accuracy(Accuracy::Low).integrator(integ).cfl(1.0);
        let tube = advect(n, &settings, square, TimeSpec { horizon: 2.0, step: 0.5 });
        let (lo, hi) =
            tube.values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
        assert!(lo >= -1.0 - 1e-12 && hi <= 1.0 + 1e-12, "{integ:?}: values in [{lo}, {hi}]");
        // And the wave moved (the test is not passed by doing nothing).
        let v0 = tube.at(0);
        let moved =
            (0..n).filter(|&i| (v0[[i]] - square(2.0 * PI * i as f64 / n as f64)).abs() > 0.5).count();
        assert!(moved >= 20, "{integ:?}: {moved} nodes changed");
    }
}

#[test]
fn ssp_integrators_are_closer_to_the_converged_reach_avoid_answer_in_fewer_stages() {
    use hj::TimeIntegrator as I;
    // A reach-avoid problem, against the time-converged answer on the same grid (TVD-RK3 at a
    // CFL of 0.02, the reference's own method refined): each SSP method at CFL 0.75, in fewer
    // stages, is at least as close to it as TVD-RK3 at 0.75, in the sign of every node and in
    // the value near the zero level. (TVD-RK3 clamps once per step and loses nodes at the
    // constraint's edge; the SSP methods clamp every stage.)
    let high = || SolverSettings::with_accuracy(Accuracy::High);
    let converged = bicycle_solve::<f64>(&high().cfl(0.02), 2, 1.0);
    let distance = |t: &hj::Tube<f64>| {
        let pairs = || converged.values.iter().zip(t.values.iter());
        let signs = pairs().filter(|(a, b)| (**a <= 0.0) != (**b <= 0.0)).count();
        let near = pairs().filter(|(a, _)| a.abs() < 0.1).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        (signs, near)
    };
    let rk3 = bicycle_solve::<f64>(&high(), 2, 1.0);
    let (rk3_signs, rk3_near) = distance(&rk3);
    assert!(rk3_signs > 0, "the comparison can tell the methods apart");
    for integ in [I::Ssp43, I::Ssp104] {
        let t = bicycle_solve::<f64>(&high().integrator(integ), 2, 1.0);
        let (signs, near) = distance(&t);
        eprintln!(
            "{integ:?}: {} stages, {signs} signs and max |ΔV| {near:.2e} off the converged answer \
             (TVD-RK3: {} stages, {rk3_signs}, {rk3_near:.2e})",
            t.stats.stages, rk3.stats.stages
        );
        assert!(t.stats.stages < rk3.stats.stages, "{integ:?}: {} stages", t.stats.stages);
        assert!(signs <= rk3_signs && near <= rk3_near, "{integ:?}: {signs} signs, {near:.3e} off");
    }
}
