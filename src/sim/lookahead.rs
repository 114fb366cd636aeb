//! The sampled-data controller of `islc simulate`, `islc query` and the manager's clients: the
//! input held over the next control period is chosen by looking ahead on the interpolated value
//! function and on the exact sets the trajectory is checked against.
//!
//! # Why not the bang-bang input alone
//! The optimal input of the HJ theory, `u* = argmin_u ∇V·G u`, keeps `V ≤ 0` for the *true* value
//! function and a continuously updated input. A vehicle has neither: its input is held over a
//! control period (one RK4 step of `simulate`), and `V` is the solver's approximation,
//! interpolated between nodes. Near the edge of a set the two errors add up: the bang-bang input
//! chatters along the interpolated zero level, which can lie a little outside the set the
//! specification names (a lane edge, a heading limit, a danger set), and a vehicle following it
//! breaks its rule by a few millimetres or leaves the corridor its lower vehicles were verified
//! against.
//!
//! # What is computed
//! The **merit** of a state `z` at time `t` is the largest of
//! - `V(z, t)`, the value of the tube that drives the vehicle (its corridor or its satisfaction
//!   tube), interpolated as [`crate::control::ValueTube::value`];
//! - `c(z)` for every `always` rule and `until` constraint, the exact implicit surface of the set
//!   as written (positive outside);
//! - `−d(z, t)`, the danger value of the higher-priority corridors (positive inside), when the
//!   specification avoids them;
//!
//! and `+∞` off the grid. A look ahead stops where the trajectory would end: in the goal, inside
//! the goal's window. `merit ≤ 0` means every rule holds and the tube still says the goal is
//! ahead. Each **candidate** input (the bang-bang input `u*` first, then every combination of
//! `levels` evenly spaced values per input component, its bounds included) is held for
//! `steps` control periods from `(z, t)` and integrated with the vehicle's RK4 step; its score
//! is the largest merit at the end of each period. Each candidate must also keep the rules (and,
//! for a vehicle that drives by its corridor, its **reservation**: the corridor's x–y cells of
//! the sample interval, [`Marks::excursion`] `= 0`) over a longer **safety horizon** of
//! `safety` periods with the same input held. The candidate with the least score is applied
//! for the next period; between scores equal to within 1e-9 the lower tube value at the end of
//! the lookahead wins (more progress towards the goal), and `u*` is replaced only by a candidate
//! that is strictly better, so where every candidate scores alike the controller is the
//! bang-bang one.
//!
//! This is a one-step rollout of constant-input plans with the merit as cost: the merit it
//! secures over the lookahead is never worse than holding `u*` would have secured, and where the
//! value function is exact it is the bang-bang controller. It guarantees nothing beyond what it
//! measures: `islc simulate --joint` reports how far each vehicle leaves its corridor cells
//! (the excursion) against the slack the lower vehicles keep.

use super::{Danger, rk4, wrap_state};
use crate::control::{ValueTube, optimal_input};
use crate::hj::surface;
use crate::model::{Model, SetExpr};

/// How far and how finely the controller looks ahead.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Lookahead {
    /// Control periods over which a candidate's merit is scored (0: the bang-bang input alone).
    pub steps: usize,
    /// Control periods over which it must keep the rules (the safety horizon).
    pub safety: usize,
    /// Values per input component (at least 2: the bounds).
    pub levels: usize,
}

impl Default for Lookahead {
    fn default() -> Self {
        Lookahead { steps: 10, safety: 60, levels: 3 }
    }
}

impl Lookahead {
    /// The bang-bang controller (no lookahead).
    pub const BANG_BANG: Lookahead = Lookahead { steps: 0, safety: 0, levels: 2 };
}

/// What the controller keeps the vehicle inside: its tube and the exact sets of its rules.
#[derive(Clone, Copy, Debug)]
pub struct Guard<'a> {
    pub model: &'a Model,
    /// The tube whose value drives the vehicle.
    pub tube: &'a ValueTube,
    /// The tube that drives it from a time on (a corridor ends with its arrival window; a
    /// vehicle still on the road then drives by its satisfaction tube).
    pub then: Option<(&'a ValueTube, f64)>,
    /// The sets of its `always` rules and `until` constraints.
    pub constraints: &'a [SetExpr],
    /// The danger value of the higher corridors, when the vehicle avoids them.
    pub danger: Option<&'a Danger>,
    /// Its own reservation, when it drives by its corridor: the corridor's x–y cells as an x–y
    /// tube (`≤ 0` at the marked nodes, growing smoothly towards their edge, `+big` once the
    /// arrival window has ended), a rule like the others.
    pub reservation: Option<&'a Danger>,
    /// Its goal and the goal's window: a look ahead ends where the trajectory would.
    pub goal: Option<(&'a SetExpr, [f64; 2])>,
    /// The disturbance the vehicle is simulated under.
    pub disturbance: &'a [f64],
}

impl Guard<'_> {
    /// The merit at `(z, t)` (see the module docs): `≤ 0` inside every rule and the tube.
    pub fn merit(&self, z: &[f64], t: f64) -> f64 {
        let v = self.value(z, t);
        if v.is_nan() {
            return f64::INFINITY;
        }
        v.max(self.rules(z, t))
    }

    /// The tube that drives the vehicle at `t`.
    pub fn tube_at(&self, t: f64) -> &ValueTube {
        match self.then {
            Some((tube, from)) if t > from + 1e-9 => tube,
            _ => self.tube,
        }
    }

    /// The driving tube's value (NaN off the grid; the last sample past the horizon).
    fn value(&self, z: &[f64], t: f64) -> f64 {
        let tube = self.tube_at(t);
        let n = tube.times.len();
        tube.value(z, t.min(tube.times[n - 1]))
    }

    /// The largest of the rules' exact implicit surfaces and the danger term at `(z, t)`
    /// (`+∞` off the grid).
    pub fn rules(&self, z: &[f64], t: f64) -> f64 {
        let grid = &self.tube.grid;
        if self.tube.check(z, self.tube.times[0]).is_err() {
            return f64::INFINITY;
        }
        let big = grid.big();
        let mut m = f64::NEG_INFINITY;
        for c in self.constraints {
            m = m.max(surface::value_at(c, z, grid, big));
        }
        if let Some(d) = self.danger {
            let dv = d.value(z, t);
            if dv.is_finite() {
                m = m.max(-dv);
            }
        }
        if let Some(r) = self.reservation {
            // Once the cells have ended (`+big` everywhere) the vehicle is past its
            // reservation: it drives on by its tube and rules alone.
            let rv = r.value(z, t);
            if rv.is_nan() {
                m = f64::INFINITY;
            } else if rv < 0.5 * big {
                m = m.max(rv);
            }
        }
        m
    }

    /// The input to hold over the next control period `dt` from `(z, t)`.
    pub fn input(&self, z: &[f64], t: f64, dt: f64, la: Lookahead) -> Vec<f64> {
        let star = optimal_input(self.model, self.tube_at(t), z, t);
        if la.steps == 0 || self.model.inputs.is_empty() {
            return star;
        }
        // Every candidate's merit over the short horizon; then, best first, the safety
        // horizon of each until one keeps the rules (the others cannot beat it).
        let mut all: Vec<(Score, Vec<f64>, Vec<f64>)> = std::iter::once(star.clone())
            .chain(candidates(self.model, la.levels).into_iter().filter(|u| *u != star))
            .map(|u| {
                let (s, zend) = self.score(&u, z, t, dt, la.steps);
                (s, u, zend)
            })
            .collect();
        // A stable sort keeps `u*` first among equals.
        all.sort_by(|a, b| order(a.0, b.0));
        if la.safety <= la.steps {
            return all.swap_remove(0).1;
        }
        // The first candidate (best merit first) that keeps the rules over the whole safety
        // horizon; failing that, over its first half; failing that, the one that breaks them
        // least over that half.
        let t_end = t + dt * la.steps as f64;
        let half = la.steps.max(la.safety / 2);
        let mut firsts: Vec<(f64, usize)> = Vec::with_capacity(all.len());
        for (i, (s, u, zend)) in all.iter().enumerate() {
            let [near, far] = self.rules_ahead(u, zend, t_end, dt, [half - la.steps, la.safety - la.steps]);
            let (near, far) = (s.rules.max(near), s.rules.max(near).max(far));
            if far <= 0.0 {
                return u.clone();
            }
            firsts.push((near, i));
        }
        let pick = match firsts.iter().find(|f| f.0 <= 0.0) {
            Some(f) => f.1,
            None => firsts.iter().fold((f64::INFINITY, 0), |b, f| if f.0 < b.0 - TIE { *f } else { b }).1,
        };
        all.swap_remove(pick).1
    }

    /// With `u` held for `steps` periods from `(z, t)`: its score, and the state at the end.
    fn score(&self, u: &[f64], z: &[f64], t: f64, dt: f64, steps: usize) -> (Score, Vec<f64>) {
        let grid = &self.tube.grid;
        let (mut z, mut t) = (z.to_vec(), t);
        let mut s = Score { rules: f64::NEG_INFINITY, merit: f64::NEG_INFINITY, end: f64::INFINITY };
        for _ in 0..steps {
            z = rk4(self.model, &z, u, self.disturbance, dt);
            wrap_state(self.model, grid, &mut z);
            t += dt;
            let r = self.rules(&z, t);
            let v = self.value(&z, t);
            if r == f64::INFINITY || v.is_nan() {
                return (Score { rules: f64::INFINITY, merit: f64::INFINITY, end: f64::INFINITY }, z);
            }
            s.rules = s.rules.max(self.rules(&z, t));
            s.merit = s.merit.max(v.max(r));
            s.end = v;
            if self.done(&z, t) {
                s.end = f64::NEG_INFINITY;
                break;
            }
        }
        (s, z)
    }

    /// The largest rule value with `u` held from `(z, t)` over the next `checks[0]` periods and
    /// over those from there to `checks[1]` (integrated [`SAFETY_STRIDE`] periods at a time).
    fn rules_ahead(&self, u: &[f64], z: &[f64], t: f64, dt: f64, checks: [usize; 2]) -> [f64; 2] {
        let grid = &self.tube.grid;
        let (mut z, mut t) = (z.to_vec(), t);
        let mut worst = [f64::NEG_INFINITY; 2];
        let h = dt * SAFETY_STRIDE as f64;
        for k in 0..checks[1].div_ceil(SAFETY_STRIDE) {
            z = rk4(self.model, &z, u, self.disturbance, h);
            wrap_state(self.model, grid, &mut z);
            t += h;
            let slot = usize::from(k * SAFETY_STRIDE >= checks[0]);
            let r = self.rules(&z, t);
            worst[slot] = worst[slot].max(r);
            if r == f64::INFINITY || self.done(&z, t) {
                break;
            }
        }
        worst
    }

    /// Whether a trajectory at `(z, t)` has reached its goal inside the goal's window.
    fn done(&self, z: &[f64], t: f64) -> bool {
        self.goal.is_some_and(|(g, [lo, hi])| {
            t >= lo - 1e-9
                && t <= hi + 1e-9
                && surface::value_at(g, z, &self.tube.grid, self.tube.grid.big()) <= 0.0
        })
    }
}

/// A candidate's lookahead over the short horizon (see [`Guard::score`]).
#[derive(Clone, Copy, Debug)]
struct Score {
    rules: f64,
    merit: f64,
    end: f64,
}

/// Periods per RK4 step beyond the short horizon: the safety horizon costs a fifth of its
/// periods in steps (the rules are sets of positions, headings and speeds, which a step of five
/// control periods still resolves).
const SAFETY_STRIDE: usize = 5;

/// Scores closer than this are equal.
const TIE: f64 = 1e-9;

/// The order of candidates over the short horizon: a lower worst merit first, then (between
/// merits equal to within [`TIE`]) a lower tube value at the end.
fn order(a: Score, b: Score) -> std::cmp::Ordering {
    use std::cmp::Ordering;
    if a.merit < b.merit - TIE {
        Ordering::Less
    } else if a.merit > b.merit + TIE {
        Ordering::Greater
    } else if a.end < b.end - TIE {
        Ordering::Less
    } else if a.end > b.end + TIE {
        Ordering::Greater
    } else {
        Ordering::Equal
    }
}

/// Every combination of `levels` evenly spaced values per input (bounds included), in order.
pub fn candidates(model: &Model, levels: usize) -> Vec<Vec<f64>> {
    let levels = levels.max(2);
    let values: Vec<Vec<f64>> = model
        .inputs
        .iter()
        .map(|u| (0..levels).map(|i| u.lo + (u.hi - u.lo) * i as f64 / (levels - 1) as f64).collect())
        .collect();
    let mut out = vec![vec![]];
    for vs in &values {
        out = out.iter().flat_map(|p| vs.iter().map(move |&x| [p.as_slice(), &[x]].concat())).collect();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hj::Grid;
    use crate::model::{AffineDynamics, BoundedVar, Dimension, Expr, GridAxis, GridSpec, StateVar};
    use ndarray::{ArrayD, IxDyn};

    fn var(name: &str, lo: f64, hi: f64) -> BoundedVar {
        BoundedVar { name: name.into(), dimension: Dimension::SPEED, unit: "m/s".into(), lo, hi }
    }

    /// `ẋ = u₁`, `ẏ = u₂`, `|uᵢ| ≤ 1`.
    fn plane() -> Model {
        let state = |n: &str| StateVar {
            name: n.into(),
            dimension: Dimension::LENGTH,
            unit: "m".into(),
            period: None,
        };
        Model {
            name: "plane".into(),
            params: vec![],
            states: vec![state("x"), state("y")],
            inputs: vec![var("u1", -1.0, 1.0), var("u2", -1.0, 1.0)],
            disturbances: vec![],
            dynamics: AffineDynamics {
                f: vec![Expr::Const(0.0), Expr::Const(0.0)],
                g: vec![vec![Expr::Const(1.0), Expr::Const(0.0)], vec![Expr::Const(0.0), Expr::Const(1.0)]],
                h: vec![vec![], vec![]],
            },
            position: Some([0, 1]),
        }
    }

    #[test]
    fn candidates_cover_the_input_box() {
        let c = candidates(&plane(), 3);
        assert_eq!(c.len(), 9);
        assert_eq!(c[0], vec![-1.0, -1.0]);
        assert_eq!(c[4], vec![0.0, 0.0]);
        assert_eq!(c[8], vec![1.0, 1.0]);
        assert_eq!(candidates(&plane(), 1).len(), 4, "at least the bounds");
    }

    #[test]
    fn the_lookahead_keeps_off_a_lane_edge_the_value_function_misplaces() {
        // The tube says: reach x ≥ 1.5 (its value decreases eastward, and is flat in y), but the
        // lane is y ≤ 0.05 and the vehicle starts at y = 0.04 heading nowhere. The bang-bang input
        // of a y-flat value ties in y and takes the upper bound (u₂ = +1): it leaves the lane at
        // once. The lookahead sees the lane's exact edge and does not.
        let m = plane();
        let grid = Grid::new(&GridSpec {
            axes: vec![
                GridAxis { lo: -1.0, hi: 2.0, n: 31, periodic: false },
                GridAxis { lo: -1.0, hi: 1.0, n: 21, periodic: false },
            ],
        })
        .expect("valid");
        let times: Vec<f64> = (0..11).map(|k| k as f64 * 0.2).collect();
        let values = ArrayD::from_shape_fn(IxDyn(&[11, 31, 21]), |ix| {
            (1.5 - grid.coords[0][ix[1]] - (2.0 - times[ix[0]])) as f32
        });
        let tube = ValueTube::new(grid, values, times).expect("consistent");
        let lane = [SetExpr::Interval { axis: 1, lo: -1.0, hi: 0.05 }];
        let guard = Guard {
            model: &m,
            tube: &tube,
            then: None,
            constraints: &lane,
            danger: None,
            reservation: None,
            goal: None,
            disturbance: &[],
        };
        let z = [0.0, 0.04];
        let star = guard.input(&z, 0.0, 0.01, Lookahead::BANG_BANG);
        assert_eq!(star, vec![1.0, 1.0]);
        let u = guard.input(&z, 0.0, 0.01, Lookahead::default());
        assert_eq!(u[0], 1.0, "still full speed towards the goal: {u:?}");
        assert!(u[1] < 0.0, "away from the lane edge: {u:?}");
        // Closed loop for 1 s: the lookahead stays in the lane, the bang-bang input does not.
        let run = |la: Lookahead| {
            let (mut z, mut t, mut worst) = (z.to_vec(), 0.0, f64::NEG_INFINITY);
            for _ in 0..100 {
                let u = guard.input(&z, t, 0.01, la);
                z = rk4(&m, &z, &u, &[], 0.01);
                t += 0.01;
                worst = worst.max(z[1] - 0.05);
            }
            (worst, z[0])
        };
        let (out_bb, _) = run(Lookahead::BANG_BANG);
        let (out_la, x_la) = run(Lookahead::default());
        assert!(out_bb > 0.5, "{out_bb}");
        assert!(out_la <= 0.0, "{out_la}");
        assert!((x_la - 1.0).abs() < 1e-9, "it kept full speed east: {x_la}");
    }
}
