//! Agreement with the reference solver `hj_reachability` 0.7.0 (float64 runs), on fixtures made
//! by `bench/reference/make_fixtures.py`. islc solves in f64 from the same f32-rounded inputs.
//! Required per preset: the sign of V equal on ≥ 99.5% of nodes and max |ΔV| ≤ 2% of the
//! reference's value range (where the reference is finite).

mod hj_common;

use hj_common::*;
use islc::hj::{
    self, Accuracy, Dynamics, Grid, Problem, Progress, Scheme, SolverSettings, TimeField, surface,
};
use islc::model::{GridSpec, SetExpr, TimeSpec};
use ndarray::{ArrayD, IxDyn};
use ndarray_npy::read_npy;
use std::path::PathBuf;

fn fixture(name: &str) -> ArrayD<f32> {
    let p: PathBuf =
        [env!("CARGO_MANIFEST_DIR"), "tests", "fixtures", "hj", &format!("{name}.npy")].iter().collect();
    read_npy(&p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()))
}

fn f64s(a: &ArrayD<f32>) -> ArrayD<f64> {
    a.mapv(f64::from)
}

/// (fraction of nodes with equal sign, max |ΔV| / value range).
fn agreement(ours: ndarray::ArrayViewD<'_, f64>, reference: &ArrayD<f32>) -> (f64, f64) {
    assert_eq!(ours.shape(), reference.shape());
    let (mut same, mut total, mut worst) = (0usize, 0usize, 0.0f64);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &r in reference.iter().filter(|r| r.is_finite()) {
        lo = lo.min(r as f64);
        hi = hi.max(r as f64);
    }
    for (&o, &r) in ours.iter().zip(reference.iter()) {
        if !r.is_finite() {
            continue;
        }
        let r = r as f64;
        total += 1;
        same += usize::from((o <= 0.0) == (r <= 0.0));
        worst = worst.max((o - r).abs());
    }
    (same as f64 / total as f64, worst / (hi - lo))
}

fn require(name: &str, ours: ndarray::ArrayViewD<'_, f64>, reference: &ArrayD<f32>) {
    let (sign, dv) = agreement(ours, reference);
    eprintln!("{name}: sign agreement {:.4}%, max |dV| = {:.3e} of the range", 100.0 * sign, dv);
    assert!(sign >= 0.995, "{name}: sign agreement {sign}");
    assert!(dv <= 0.02, "{name}: max |dV| / range = {dv}");
}

#[test]
fn upwind_derivatives_match_the_reference_schemes() {
    let v = f64s(&fixture("upwind_values"));
    let v: Vec<f64> = v.iter().copied().collect();
    for (name, scheme) in [
        ("upwind1", Scheme::Upwind1),
        ("eno2", Scheme::Eno2),
        ("weno3", Scheme::Weno3),
        ("weno5", Scheme::Weno5),
    ] {
        for (bc, periodic) in [("extrapolate", false), ("periodic", true)] {
            let (l, r) = hj::upwind_1d(scheme, &v, 0.1, periodic);
            for (side, ours) in [("left", &l), ("right", &r)] {
                let want = fixture(&format!("upwind_{name}_{bc}_{side}"));
                for (k, (&o, &w)) in ours.iter().zip(want.iter()).enumerate() {
                    // The fixture is the f64 result rounded to f32.
                    assert!(
                        (o - w as f64).abs() <= 1e-6 * (1.0 + o.abs()),
                        "{name} {bc} {side}[{k}]: {o} vs {w}"
                    );
                }
            }
        }
    }
}

#[test]
fn dubins_car_backward_reachable_tube_matches_per_preset() {
    use std::f64::consts::PI;
    let spec = GridSpec {
        axes: vec![axis(-2.0, 2.0, 31, false), axis(-2.0, 2.0, 31, false), axis(-PI, PI, 25, true)],
    };
    let grid = Grid::new(&spec).expect("grid");
    let target = fixture("dubins_target");
    // islc's own surface of the same cylinder agrees with the fixture's input.
    let ours_l: ArrayD<f64> =
        surface::evaluate(&SetExpr::Ball { axes: vec![0, 1], center: vec![0.0, 0.0], radius: 0.5 }, &grid)
            .expect("surface");
    assert!(ours_l.iter().zip(target.iter()).all(|(a, &b)| (a - b as f64).abs() < 1e-6));
    let l = f64s(&target);
    let dy = Dynamics::<f64>::new(&dubins(), &grid).expect("dynamics");
    for acc in Accuracy::ALL {
        let tube = hj::solve(
            &grid,
            &dy,
            &SolverSettings::with_accuracy(acc),
            &TimeSpec { horizon: 1.0, step: 0.25 },
            &Problem::BackwardReach { target: TimeField::Constant(l.view()) },
            &mut |_: &Progress| {},
        )
        .expect("solve");
        require(
            &format!("dubins {}", acc.name()),
            tube.at(0),
            &fixture(&format!("dubins_{}_t0", acc.name())),
        );
    }
}

#[test]
fn bicycle_reach_avoid_matches_per_preset() {
    let grid = Grid::new(&bicycle_grid(11, 11, 5, 5)).expect("grid");
    let target = fixture("bicycle_target");
    let constraint = fixture("bicycle_constraint");
    let ours_l: ArrayD<f32> = surface::evaluate(
        &SetExpr::Box { axes: vec![0, 1, 4], lo: vec![-0.5, -1.0, 0.0], hi: vec![0.1, -0.5, 1.0] },
        &grid,
    )
    .expect("surface");
    let obstacle = SetExpr::Box { axes: vec![0, 1], lo: vec![-0.3, -0.3], hi: vec![0.3, 0.3] };
    let ours_g: ArrayD<f32> =
        surface::evaluate(&SetExpr::Complement(Box::new(obstacle)), &grid).expect("surface");
    assert_eq!(ours_l, target);
    assert_eq!(ours_g, constraint);
    let (l, g) = (f64s(&target), f64s(&constraint));
    let dy = Dynamics::<f64>::new(&bicycle(), &grid).expect("dynamics");
    for acc in Accuracy::ALL {
        let tube = hj::solve(
            &grid,
            &dy,
            &SolverSettings::with_accuracy(acc),
            &TimeSpec { horizon: 2.0, step: 0.2 },
            &reach_avoid(&l, &g),
            &mut |_: &Progress| {},
        )
        .expect("solve");
        assert_eq!(tube.values.shape(), &[11, 11, 11, 11, 5, 5]);
        // 6 CFL sub-steps of 0.0343211 s per 0.2 s sample, as the reference takes.
        assert_eq!(tube.stats.steps, 60);
        require(
            &format!("bicycle {} t=0", acc.name()),
            tube.at(0),
            &fixture(&format!("bicycle_{}_t0", acc.name())),
        );
        require(
            &format!("bicycle {} t=1", acc.name()),
            tube.at(5),
            &fixture(&format!("bicycle_{}_t1", acc.name())),
        );
    }
    let _ = IxDyn(&[1]);
}
