//! Analytic cases: single integrators with a value function that is linear where queried, so
//! interpolation and differences are exact and the admissible set is known in closed form.

use super::*;
use crate::model::{AffineDynamics, BoundedVar, Dimension, Expr, GridAxis, GridSpec, StateVar};
use ndarray::IxDyn;

fn state(name: &str) -> StateVar {
    StateVar { name: name.into(), dimension: Dimension::LENGTH, unit: "m".into(), period: None }
}

fn input(name: &str, lo: f64, hi: f64) -> BoundedVar {
    BoundedVar { name: name.into(), dimension: Dimension::SPEED, unit: "m/s".into(), lo, hi }
}

/// `ẋ_i = drift_i + u_i + (dist_i) w`, `u_i ∈ [-1, 1]`, `w ∈ [-wmax, wmax]` (if `wmax > 0`).
fn integrator(d: usize, drift: &[f64], dist: &[f64], wmax: f64) -> Model {
    let names = ["x", "y"];
    Model {
        name: "si".into(),
        params: vec![],
        states: (0..d).map(|i| state(names[i])).collect(),
        inputs: (0..d).map(|i| input(&format!("u{i}"), -1.0, 1.0)).collect(),
        disturbances: if wmax > 0.0 { vec![input("w", -wmax, wmax)] } else { vec![] },
        dynamics: AffineDynamics {
            f: drift.iter().map(|&c| Expr::Const(c)).collect(),
            g: (0..d)
                .map(|i| (0..d).map(|j| Expr::Const(if i == j { 1.0 } else { 0.0 })).collect())
                .collect(),
            h: (0..d).map(|i| if wmax > 0.0 { vec![Expr::Const(dist[i])] } else { vec![] }).collect(),
        },
        position: None,
    }
}

/// A tube of `v(z, t)` on `[-2, 2]^d` with 41 nodes per axis, times `0, 0.1, …, 2`.
fn tube(d: usize, v: impl Fn(&[f64], f64) -> f64) -> ValueTube {
    let grid = Grid::new(&GridSpec { axes: vec![GridAxis { lo: -2.0, hi: 2.0, n: 41, periodic: false }; d] })
        .expect("valid grid");
    let times: Vec<f64> = (0..21).map(|k| k as f64 * 0.1).collect();
    let mut shape = vec![times.len()];
    shape.extend(grid.shape());
    let values = ArrayD::from_shape_fn(IxDyn(&shape), |ix| {
        let z: Vec<f64> = (0..d).map(|i| grid.coords[i][ix[i + 1]]).collect();
        v(&z, times[ix[0]]) as f32
    });
    ValueTube::new(grid, values, times).expect("consistent")
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-4
}

/// 1-D reach of `|x| ≤ 1` by horizon `T = 2`: `V = |x| − 1 − (T − t)` away from the kink.
#[test]
fn one_dimensional_integrator_matches_the_closed_form() {
    let m = integrator(1, &[0.0], &[], 0.0);
    let tb = tube(1, |z, t| z[0].abs() - 1.0 - (2.0 - t));
    let q = query(&m, &tb, &[1.23], 0.55, 0.0).expect("inside the grid");
    assert!(close(q.value, 1.23 - 1.0 - 1.45), "{}", q.value);
    assert!(q.inside);
    assert!(close(q.gradient[0], 1.0) && close(q.time_derivative, 1.0));
    assert_eq!(q.optimal, vec![-1.0]);
    // 1 + u ≤ 0 within [-1, 1]: only u = -1.
    assert!(close(q.margin, 0.0));
    let [lo, hi] = q.intervals[0].expect("non-empty");
    assert!(close(lo, -1.0) && close(hi, -1.0));
    // On the left the sign flips.
    let q = query(&m, &tb, &[-0.77], 1.5, 0.0).expect("inside the grid");
    assert!(q.inside && close(q.gradient[0], -1.0));
    assert_eq!(q.optimal, vec![1.0]);
    // With γ = 2 and V = 0.77 − 1 − 0.5 = −0.73: 1 − u ≤ 1.46, so u ≥ −0.46.
    let q = query(&m, &tb, &[-0.77], 1.5, 2.0).expect("inside the grid");
    let [lo, hi] = q.intervals[0].expect("non-empty");
    assert!(close(lo, -0.46) && close(hi, 1.0), "{lo} {hi}");
    assert!(close(q.margin, 1.0 - 1.0 - 1.46));
}

/// 2-D with drift and a disturbance: `V = x + 2y − 1 + t` (linear: everything is exact).
#[test]
fn two_dimensional_half_space_with_drift_and_disturbance() {
    let m = integrator(2, &[0.3, -0.1], &[1.0, 0.5], 0.2);
    let tb = tube(2, |z, t| z[0] + 2.0 * z[1] - 1.0 + t);
    let (z, t) = ([0.4, -0.3], 1.0);
    let q = query(&m, &tb, &z, t, 0.0).expect("inside the grid");
    assert!(close(q.value, 0.4 - 0.6 - 1.0 + 1.0));
    assert!(close(q.gradient[0], 1.0) && close(q.gradient[1], 2.0));
    assert!(close(q.normal[0], 1.0) && close(q.normal[1], 2.0));
    assert_eq!(q.optimal, vec![-1.0, -1.0]);
    // ∇V·H = 1 + 1 = 2 > 0: the disturbance takes its upper bound.
    assert_eq!(q.disturbance, vec![0.2]);
    // a = ∂V/∂t + ∇V·f + ∇V·H w* = 1 + (0.3 − 0.2) + 0.4 = 1.5.
    assert!(close(q.offset, 1.5), "{}", q.offset);
    assert!(close(q.margin, 1.5 - 3.0));
    // u_0 with u_1 = −1: 1.5 − 2 + u_0 ≤ 0 ⇒ u_0 ≤ 0.5; u_1 with u_0 = −1: 0.5 + 2 u_1 ≤ 0 ⇒ u_1 ≤ −0.25.
    let [l0, h0] = q.intervals[0].expect("non-empty");
    let [l1, h1] = q.intervals[1].expect("non-empty");
    assert!(close(l0, -1.0) && close(h0, 0.5), "{l0} {h0}");
    assert!(close(l1, -1.0) && close(h1, -0.25), "{l1} {h1}");
    // Every input in the reported intervals satisfies the condition (others at optimum).
    let dy = eval_dynamics(&m, &z);
    for u0 in [l0, 0.5 * (l0 + h0), h0] {
        let zdot = dy.rate(&[u0, -1.0], &q.disturbance);
        assert!(q.time_derivative + q.gradient[0] * zdot[0] + q.gradient[1] * zdot[1] <= 1e-4);
    }
    // A stronger disturbance empties the set: 1 + 0.1 + 2·1.5 − 3 > 0.
    let m = integrator(2, &[0.3, -0.1], &[1.0, 0.5], 1.5);
    let q = query(&m, &tb, &z, t, 0.0).expect("inside the grid");
    assert!(q.margin > 0.0 && q.intervals.iter().all(Option::is_none));
}

#[test]
fn queries_outside_the_grid_or_horizon_are_errors_and_edges_are_one_sided() {
    let m = integrator(1, &[0.0], &[], 0.0);
    let tb = tube(1, |z, t| 3.0 * z[0] - t);
    assert!(matches!(query(&m, &tb, &[2.5], 1.0, 0.0), Err(ControlError::OutsideGrid { axis: 0, .. })));
    assert!(matches!(query(&m, &tb, &[0.0], 2.5, 0.0), Err(ControlError::OutsideHorizon { .. })));
    assert!(matches!(query(&m, &tb, &[0.0, 1.0], 1.0, 0.0), Err(ControlError::Dimension { .. })));
    let q = query(&m, &tb, &[2.0], 2.0, 0.0).expect("on the edge");
    assert!(close(q.gradient[0], 3.0) && close(q.time_derivative, -1.0));
    assert_eq!(q.optimal, vec![-1.0]);
    assert_eq!(optimal_input(&m, &tb, &[-2.0], 0.0), vec![-1.0]);
}

#[test]
fn ties_go_to_the_upper_bound_as_in_the_solver() {
    assert_eq!(bang_bang(&[0.0, 1.0, -1.0], &[(-1.0, 2.0); 3]), vec![2.0, -1.0, 2.0]);
}
