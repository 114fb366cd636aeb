//! A 1-D single integrator `ẋ = u`, `|u| ≤ 1`, reaching `|x| ≤ 1` by `T = 2` s: the exact value
//! is `V(x, t) = max(|x| − (T − t), 0) − 1`, so `|x₀| ≤ 3` at `t = 0` is feasible.

use super::*;
use crate::model::{AffineDynamics, BoundedVar, Dimension, Expr, GridAxis, GridSpec, StateVar};
use ndarray::IxDyn;

fn model() -> Model {
    Model {
        name: "si1".into(),
        params: vec![],
        states: vec![StateVar {
            name: "x".into(),
            dimension: Dimension::LENGTH,
            unit: "m".into(),
            period: None,
        }],
        inputs: vec![BoundedVar {
            name: "u".into(),
            dimension: Dimension::SPEED,
            unit: "m/s".into(),
            lo: -1.0,
            hi: 1.0,
        }],
        disturbances: vec![],
        dynamics: AffineDynamics {
            f: vec![Expr::Const(0.0)],
            g: vec![vec![Expr::Const(1.0)]],
            h: vec![vec![]],
        },
        position: None,
    }
}

fn tube() -> ValueTube {
    let grid = Grid::new(&GridSpec { axes: vec![GridAxis { lo: -4.0, hi: 4.0, n: 81, periodic: false }] })
        .expect("valid");
    let times: Vec<f64> = (0..21).map(|k| k as f64 * 0.1).collect();
    let values = ArrayD::from_shape_fn(IxDyn(&[21, 81]), |ix| {
        let (t, x) = (times[ix[0]], grid.coords[0][ix[1]]);
        ((x.abs() - (2.0 - t)).max(0.0) - 1.0) as f32
    });
    ValueTube::new(grid, values, times).expect("consistent")
}

fn spec() -> Spec {
    Spec {
        goal: SetExpr::Interval { axis: 0, lo: -1.0, hi: 1.0 },
        goal_window: None,
        constraints: vec![SetExpr::Interval { axis: 0, lo: -3.8, hi: 3.8 }],
        constraint_rules: vec!["always road".into()],
        initial: vec![],
        avoid_danger: false,
    }
}

#[test]
fn feasible_starts_reach_the_goal_and_infeasible_ones_are_flagged() {
    let (m, tb, sp) = (model(), tube(), spec());
    let ok = simulate(&m, &tb, &sp, None, 0.0, &[2.5], SimSettings::default());
    assert!(ok.satisfied, "{:?}", ok.failure);
    let reached = ok.reached_at.expect("reached");
    assert!((reached - 1.5).abs() < 0.02, "reached at {reached}");
    assert!(ok.margin > 0.0 && (ok.margin - 1.3).abs() < 1e-6, "margin {}", ok.margin);
    let left = simulate(&m, &tb, &sp, None, 0.0, &[-2.9], SimSettings::default());
    assert!(left.satisfied && left.z.last().expect("end")[0] >= -1.0 - 1e-9);
    let bad = simulate(&m, &tb, &sp, None, 0.0, &[3.5], SimSettings::default());
    assert!(!bad.satisfied && bad.value0 > 0.0);
    assert_eq!(bad.failure.as_deref(), Some("does not reach the goal in time"));
    // It ends 0.5 m short of the goal: the margin says so.
    assert!((bad.margin + 0.5).abs() < 0.02, "margin {}", bad.margin);
    // A constraint it cannot keep: x ≥ 2.6 while heading for the goal.
    let mut tight = spec();
    tight.constraints.push(SetExpr::Interval { axis: 0, lo: 2.6, hi: 4.0 });
    tight.constraint_rules.push("always east and not west".into());
    // The lookahead controller keeps the rule and so misses the goal; the bang-bang controller
    // heads for the goal and breaks the rule.
    let kept = simulate(&m, &tb, &tight, None, 0.0, &[2.9], SimSettings::default());
    assert_eq!(kept.failure.as_deref(), Some("does not reach the goal in time"));
    assert!(kept.z.iter().all(|z| z[0] >= 2.6 - 1e-9), "it never left x ≥ 2.6");
    let bang_bang = SimSettings { lookahead: lookahead::Lookahead::BANG_BANG, ..SimSettings::default() };
    let cut = simulate(&m, &tb, &tight, None, 0.0, &[2.9], bang_bang);
    assert!(!cut.satisfied);
    // The failure names the rule broken, where, and by how much (the margin is that amount).
    let why = cut.failure.as_deref().expect("a failure");
    let rest = why.strip_prefix("breaks `always east and not west` at t = ").expect(why);
    let by: f64 =
        rest.split(": ").nth(1).and_then(|r| r.split(' ').next()).and_then(|v| v.parse().ok()).expect(why);
    assert!(by > 0.0 && (cut.margin + by).abs() < 1e-3, "{why}; margin {}", cut.margin);
    let x = cut.z.last().expect("end")[0];
    assert!(why.contains(&format!("x = {x:.3}")) && x < 2.6, "{why}");
}

#[test]
fn sampling_respects_the_entry_set_the_window_and_the_value_sign() {
    let tb = tube();
    let entry = SetExpr::Interval { axis: 0, lo: 2.0, hi: 3.6 };
    let mut rng = Rng::new(7);
    let feas = sample_initial(&tb, &entry, [0.0, 0.2], Origin::Feasible, 50, &mut rng, 100_000);
    assert_eq!(feas.len(), 50);
    for (t, z) in &feas {
        assert!(*t <= 0.2 + 1e-9 && (2.0..=3.6).contains(&z[0]) && tb.value(z, *t) <= 0.0);
    }
    let inf = sample_initial(&tb, &entry, [0.0, 0.2], Origin::Infeasible, 20, &mut rng, 100_000);
    assert_eq!(inf.len(), 20);
    assert!(inf.iter().all(|(t, z)| tb.value(z, *t) > 0.0 && z[0] > 3.0 - t - 1e-6));
    // Deterministic per seed.
    let again = sample_initial(&tb, &entry, [0.0, 0.2], Origin::Feasible, 50, &mut Rng::new(7), 100_000);
    assert_eq!(feas, again);
    // An empty window draws nothing.
    assert!(sample_initial(&tb, &entry, [5.0, 6.0], Origin::Feasible, 5, &mut rng, 1000).is_empty());
}

#[test]
fn specs_of_the_reference_scenario_are_in_the_checked_fragment() {
    use crate::check::{FsLoader, check_source};
    use crate::source::SourceMap;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join("t_intersection.isl");
    let mut map = SourceMap::new();
    let id = map.add(path.display().to_string(), std::fs::read_to_string(&path).expect("example"), false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    let hir = hir.unwrap_or_else(|| panic!("{:?}", diags.sorted()));
    for (i, v) in hir.vehicles.iter().enumerate() {
        let s = Spec::of(&hir, i).expect("supported");
        // V1 has no higher-priority vehicle: its `always not conflict(higher)` folds to `not false`.
        let real: Vec<&SetExpr> = s
            .constraints
            .iter()
            .filter(|c| !matches!(c, SetExpr::Complement(b) if matches!(**b, SetExpr::Empty)))
            .collect();
        assert_eq!(real.len(), 1, "{}", v.name);
        assert!(matches!(real[0], SetExpr::Union(xs) if xs.len() == 3), "{}", v.name);
        assert_eq!(s.avoid_danger, i > 0, "{}", v.name);
        assert!(s.initial.is_empty() && s.goal_window.is_none());
        assert_eq!(format!("{:?}", s.goal), format!("{:?}", hir.sets[v.exit.0 as usize].expr));
    }
    // A disjunction of temporal formulas is outside the fragment.
    let mut bad = hir.clone();
    let spec = bad.vehicles[0].spec.clone();
    bad.vehicles[0].spec = crate::check::hir::Formula {
        kind: FormulaKind::Or(vec![spec.clone(), spec]),
        span: bad.vehicles[0].spec.span,
    };
    assert_eq!(Spec::of(&bad, 0).expect_err("unsupported").code, Code::E0606);
}
