//! Closed-loop simulation of one vehicle under the optimal controller of its satisfaction tube,
//! with each trajectory checked against the vehicle's specification; [`joint`] simulates all
//! vehicles together and checks their pairwise separation.
//!
//! # What is simulated
//! - **Initial states** ([`sample_initial`]): a departure time drawn uniformly among the output
//!   samples inside the vehicle's departure window (from `report.json`), and a state drawn
//!   uniformly in the grid box (narrowed to the entry set's interval/box faces), accepted when it
//!   is in the entry set and `V(z, t₀) ≤ 0` ([`Origin::Feasible`]) or `V(z, t₀) > 0`
//!   ([`Origin::Infeasible`], to show that such starts are flagged). Rejection sampling with a
//!   deterministic generator (SplitMix64, `--seed`).
//! - **Dynamics**: the model's `ż = f(z) + G(z)u + H(z)w`, classic RK4 with `dt = step / 20`, the
//!   input held over each RK4 step (zero-order hold: one step is one control period) and chosen
//!   at the start of every step by looking ahead on the tube and the rules ([`lookahead`]; with
//!   [`lookahead::Lookahead::BANG_BANG`], the tube's bang-bang input
//!   [`crate::control::optimal_input`]); disturbances at the midpoint of their box. Periodic states wrap; when the model declares its position axes, every other bounded
//!   state (steering angle, speed) saturates at the grid's bounds, as a physical limit would
//!   (the grid is the only bound the model gives them); leaving the grid in position fails.
//! - **Check** ([`Spec`]): the spec must be a conjunction of `always A` (constraint), `always not
//!   conflict(..)` (danger), `eventually G` / `C until G` (goal, optional absolute time window)
//!   and plain atoms (must hold at `t₀`). Exit semantics: the trajectory ends when it first
//!   enters the goal inside the goal's window; constraints and danger are checked up to then. A
//!   trajectory fails if it leaves the grid, leaves a constraint, enters the danger set (the
//!   vehicle's saved `danger` x–y tube: higher-priority corridors, inflated by the clearance)
//!   or does not reach the goal by the window's end (or the horizon). A broken rule is named
//!   as written (``breaks `always lane` at t = 1.240 s: 0.052 outside its set``, with the
//!   state there), and by how much: the set's implicit-surface value, which is the margin.
//! - **Margin** of a trajectory: on success, the minimum over the steps until the goal of
//!   `−c(z)` for every constraint implicit surface `c` and of the danger value `d(x, y, t)`
//!   (positive = clear); on failure, the negative of how badly it failed (the violated value,
//!   or `−min_t g(z(t))` when the goal was never reached).

pub mod adversarial;
pub mod joint;
pub mod lookahead;

use crate::check::hir::{Formula, FormulaKind, Hir, Interval};
use crate::control::{ValueTube, eval_dynamics};
use crate::diagnostic::{Code, Diagnostic};
use crate::hj::{Grid, interpolate, surface};
use crate::model::{Model, SetExpr};
use ndarray::{ArrayD, Axis};
use serde::Serialize;

/// What a trajectory must do.
#[derive(Clone, Debug)]
pub struct Spec {
    pub goal: SetExpr,
    /// Absolute time window of the goal (`None`: up to the horizon).
    pub goal_window: Option<[f64; 2]>,
    pub constraints: Vec<SetExpr>,
    /// Per constraint: the rule as written (`always lane and speed_ok`, `lane until exit`),
    /// which a failure names.
    pub constraint_rules: Vec<String>,
    /// Sets that must hold at the start.
    pub initial: Vec<SetExpr>,
    /// Whether `always not conflict(..)` is part of the spec.
    pub avoid_danger: bool,
}

fn unsupported(f: &Formula) -> Box<Diagnostic> {
    Box::new(
        Diagnostic::error(Code::E0606, "specification outside the fragment `islc simulate` checks")
            .with_primary(f.span, "this part")
            .with_help(
                "use a conjunction of `always A`, `always not conflict(..)`, `eventually G` or `C until G`",
            ),
    )
}

impl Spec {
    /// The spec of vehicle `v` of `hir`.
    pub fn of(hir: &Hir, v: usize) -> Result<Spec, Box<Diagnostic>> {
        let set = |id: crate::check::hir::SetId| hir.sets[id.0 as usize].expr.clone();
        let mut spec = Spec {
            goal: SetExpr::Empty,
            goal_window: None,
            constraints: vec![],
            constraint_rules: vec![],
            initial: vec![],
            avoid_danger: false,
        };
        let mut goal = None;
        let mut stack = vec![&hir.vehicles[v].spec];
        let window = |b: &Option<Interval>| b.as_ref().map(|i| [i.lo, i.hi]);
        while let Some(f) = stack.pop() {
            match &f.kind {
                FormulaKind::True => {}
                FormulaKind::And(xs) => stack.extend(xs.iter()),
                FormulaKind::Atom(s) => spec.initial.push(set(*s)),
                FormulaKind::Always(a, None) => match &a.kind {
                    FormulaKind::Not(c) if matches!(c.kind, FormulaKind::Conflict(_)) => {
                        spec.avoid_danger = true
                    }
                    _ => {
                        spec.constraints.push(state_set(hir, a).ok_or_else(|| unsupported(f))?);
                        spec.constraint_rules.push(format!("always {}", rule_text(hir, a, false)));
                    }
                },
                FormulaKind::Eventually(g, b) if goal.is_none() => {
                    goal = Some((state_set(hir, g).ok_or_else(|| unsupported(f))?, window(b)));
                }
                FormulaKind::Until(c, g, b) if goal.is_none() => {
                    spec.constraints.push(state_set(hir, c).ok_or_else(|| unsupported(f))?);
                    spec.constraint_rules.push(format!(
                        "{} until {}",
                        rule_text(hir, c, true),
                        rule_text(hir, g, true)
                    ));
                    goal = Some((state_set(hir, g).ok_or_else(|| unsupported(f))?, window(b)));
                }
                _ => return Err(unsupported(f)),
            }
        }
        let Some((g, w)) = goal else {
            return Err(unsupported(&hir.vehicles[v].spec));
        };
        spec.goal = g;
        spec.goal_window = w;
        Ok(spec)
    }
}

/// A state formula as the user wrote it, with the sets' names (`lane and not crossing`);
/// `nested`: in parentheses when it has an operator.
fn rule_text(hir: &Hir, f: &Formula, nested: bool) -> String {
    let join =
        |xs: &[Formula], op: &str| xs.iter().map(|x| rule_text(hir, x, true)).collect::<Vec<_>>().join(op);
    let text = match &f.kind {
        FormulaKind::True => return "true".into(),
        FormulaKind::False => return "false".into(),
        FormulaKind::Atom(s) => return hir.sets[s.0 as usize].name.clone(),
        FormulaKind::Not(a) => format!("not {}", rule_text(hir, a, true)),
        FormulaKind::And(xs) => join(xs, " and "),
        FormulaKind::Or(xs) => join(xs, " or "),
        FormulaKind::Implies(a, b) => {
            format!("{} implies {}", rule_text(hir, a, true), rule_text(hir, b, true))
        }
        FormulaKind::Conflict(_) => return "conflict(..)".into(),
        FormulaKind::Until(..) | FormulaKind::Eventually(..) | FormulaKind::Always(..) => {
            "a temporal formula".into()
        }
    };
    if nested { format!("({text})") } else { text }
}

/// A state formula (atoms under `and`, `or`, `not`, `implies`) as one set; `None` for
/// temporal operators and `conflict`.
fn state_set(hir: &Hir, f: &Formula) -> Option<SetExpr> {
    let all = |xs: &[Formula]| xs.iter().map(|x| state_set(hir, x)).collect::<Option<Vec<_>>>();
    Some(match &f.kind {
        FormulaKind::True => SetExpr::Full,
        FormulaKind::False => SetExpr::Empty,
        FormulaKind::Atom(s) => hir.sets[s.0 as usize].expr.clone(),
        FormulaKind::Not(a) => SetExpr::Complement(Box::new(state_set(hir, a)?)),
        FormulaKind::And(xs) => SetExpr::Intersection(all(xs)?),
        FormulaKind::Or(xs) => SetExpr::Union(all(xs)?),
        FormulaKind::Implies(a, b) => {
            SetExpr::Union(vec![SetExpr::Complement(Box::new(state_set(hir, a)?)), state_set(hir, b)?])
        }
        FormulaKind::Conflict(_)
        | FormulaKind::Until(..)
        | FormulaKind::Eventually(..)
        | FormulaKind::Always(..) => return None,
    })
}

/// A deterministic generator (SplitMix64).
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Per-axis bounds of `set` within `bounds` (narrowed by intervals and boxes, intersections).
fn narrow(set: &SetExpr, bounds: &mut [[f64; 2]]) {
    let cut = |b: &mut [f64; 2], lo: f64, hi: f64| {
        b[0] = b[0].max(lo);
        b[1] = b[1].min(hi);
    };
    match set {
        SetExpr::Interval { axis, lo, hi } => cut(&mut bounds[*axis], *lo, *hi),
        SetExpr::Box { axes, lo, hi } => {
            for (k, &a) in axes.iter().enumerate() {
                cut(&mut bounds[a], lo[k], hi[k]);
            }
        }
        SetExpr::Intersection(xs) => xs.iter().for_each(|x| narrow(x, bounds)),
        _ => {}
    }
}

/// Which initial states to draw.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Origin {
    /// In the entry set and the satisfaction set.
    Feasible,
    /// In the entry set, outside the satisfaction set.
    Infeasible,
}

/// Draw up to `n` initial `(t₀, z₀)` (see the module docs); `max_tries` bounds the rejections.
pub fn sample_initial(
    tube: &ValueTube,
    entry: &SetExpr,
    departure: [f64; 2],
    origin: Origin,
    n: usize,
    rng: &mut Rng,
    max_tries: usize,
) -> Vec<(f64, Vec<f64>)> {
    let accept = |z: &[f64], t: f64| {
        let v = tube.value(z, t);
        match origin {
            Origin::Feasible => v <= 0.0,
            Origin::Infeasible => v > 0.0,
        }
    };
    sample_initial_where(tube, entry, departure, n, rng, max_tries, accept)
}

/// As [`sample_initial`], keeping the entry states `accept` takes (`tube` gives the grid and
/// the output samples).
pub fn sample_initial_where(
    tube: &ValueTube,
    entry: &SetExpr,
    departure: [f64; 2],
    n: usize,
    rng: &mut Rng,
    max_tries: usize,
    accept: impl Fn(&[f64], f64) -> bool,
) -> Vec<(f64, Vec<f64>)> {
    let grid = &tube.grid;
    let times: Vec<f64> = tube
        .times
        .iter()
        .copied()
        .filter(|&t| t >= departure[0] - 1e-9 && t <= departure[1] + 1e-9)
        .collect();
    let mut bounds: Vec<[f64; 2]> = grid.axes.iter().map(|a| [a.lo, a.hi]).collect();
    narrow(entry, &mut bounds);
    let mut out = Vec::new();
    if times.is_empty() || bounds.iter().any(|b| b[0].partial_cmp(&b[1]).is_none_or(|o| o.is_gt())) {
        return out;
    }
    let period = |i: usize| grid.period(i);
    for _ in 0..max_tries {
        if out.len() >= n {
            break;
        }
        let t = times[(rng.next_u64() % times.len() as u64) as usize];
        let z: Vec<f64> = bounds.iter().map(|b| b[0] + rng.unit() * (b[1] - b[0])).collect();
        if !entry.contains(&z, &period) {
            continue;
        }
        if accept(&z, t) {
            out.push((t, z));
        }
    }
    out
}

/// One simulated trajectory.
#[derive(Clone, Debug, Serialize)]
pub struct Trajectory {
    pub t0: f64,
    pub z0: Vec<f64>,
    /// `V(z₀, t₀)`.
    pub value0: f64,
    pub satisfied: bool,
    /// Why it failed (`None` when satisfied).
    pub failure: Option<String>,
    pub margin: f64,
    /// When the goal was reached.
    pub reached_at: Option<f64>,
    /// Recorded points `(t, z, u)` every `record_every` steps and at the end.
    pub t: Vec<f64>,
    pub z: Vec<Vec<f64>>,
    pub u: Vec<Vec<f64>>,
}

/// An x–y tube over the position axes, `[n_times, n_x, n_y]`: the danger of the vehicle (the
/// higher corridors, inflated), or its own reservation (its corridor's x–y cells).
#[derive(Clone, Debug)]
pub struct Danger {
    pub grid: Grid,
    pub values: ArrayD<f32>,
    pub times: Vec<f64>,
    pub position: [usize; 2],
    /// What it holds between output samples.
    pub between: Between,
}

/// What an x–y tube holds between output samples `t_k < t < t_{k+1}`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Between {
    /// Sample `k`'s values: a danger tube, whose sample `k` is the constraint the solver
    /// applies on `[t_k, t_{k+1}]` (it already covers both ends of the interval).
    Held,
    /// The least of samples `k` and `k + 1`: a reservation, which covers the cells of both
    /// ends of the interval.
    Union,
}

impl Danger {
    /// Bilinear in `(x, y)`, in time as [`Between`] says; NaN off the grid.
    pub fn value(&self, z: &[f64], t: f64) -> f64 {
        let p = [z[self.position[0]], z[self.position[1]]];
        let at = |k: usize| interpolate(&self.grid, self.values.index_axis(Axis(0), k), &p);
        let n = self.times.len();
        if n == 1 {
            return at(0);
        }
        let (k, w) = crate::hj::sample_interval(&self.times, t);
        // At a sample (to rounding) only its own values count.
        if w < 1e-9 {
            return at(k);
        }
        if w > 1.0 - 1e-9 {
            return at(k + 1);
        }
        match self.between {
            Between::Held => at(k),
            Between::Union => at(k).min(at(k + 1)),
        }
    }
}

/// Settings of [`simulate`].
#[derive(Clone, Copy, Debug)]
pub struct SimSettings {
    /// RK4 steps per output sample (one RK4 step is one control period: the input is held
    /// over it).
    pub substeps: usize,
    pub record_every: usize,
    /// How the held input is chosen ([`lookahead`]).
    pub lookahead: lookahead::Lookahead,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings { substeps: 20, record_every: 5, lookahead: lookahead::Lookahead::default() }
    }
}

pub(crate) fn rk4(model: &Model, z: &[f64], u: &[f64], w: &[f64], dt: f64) -> Vec<f64> {
    let rate = |z: &[f64]| eval_dynamics(model, z).rate(u, w);
    let add = |a: &[f64], k: &[f64], s: f64| a.iter().zip(k).map(|(a, k)| a + s * k).collect::<Vec<f64>>();
    let k1 = rate(z);
    let k2 = rate(&add(z, &k1, dt / 2.0));
    let k3 = rate(&add(z, &k2, dt / 2.0));
    let k4 = rate(&add(z, &k3, dt));
    (0..z.len()).map(|i| z[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])).collect()
}

/// Periodic states wrap into their period; a bounded non-position state (steering angle,
/// speed) saturates at the grid.
pub(crate) fn wrap_state(model: &Model, grid: &Grid, z: &mut [f64]) {
    for (i, a) in grid.axes.iter().enumerate() {
        if a.periodic {
            z[i] = a.lo + (z[i] - a.lo).rem_euclid(a.hi - a.lo);
        } else if model.position.is_some_and(|p| !p.contains(&i)) {
            z[i] = z[i].clamp(a.lo, a.hi);
        }
    }
}

/// Simulate from `(t0, z0)` under the tube's controller and check `spec`.
pub fn simulate(
    model: &Model,
    tube: &ValueTube,
    spec: &Spec,
    danger: Option<&Danger>,
    t0: f64,
    z0: &[f64],
    settings: SimSettings,
) -> Trajectory {
    simulate_with(
        model,
        Drive { tube, then: None, reservation: None, conflict: None },
        spec,
        danger,
        t0,
        z0,
        settings,
    )
}

/// What drives a simulated vehicle.
#[derive(Clone, Copy)]
pub struct Drive<'a> {
    pub tube: &'a ValueTube,
    /// The tube that drives it after the given time.
    pub then: Option<(&'a ValueTube, f64)>,
    /// The reservation it keeps (see [`lookahead::Guard`]).
    pub reservation: Option<&'a Danger>,
    /// How `always not conflict(..)` is judged, when not by the danger set: the distance
    /// (metres) by which the vehicle at `(z, t)` is clear of what the higher vehicles' reservations
    /// allow (negative: a breach).
    pub conflict: Option<&'a Conflict<'a>>,
}

/// See [`Drive::conflict`].
pub type Conflict<'a> = dyn Fn(&[f64], f64) -> f64 + Sync + 'a;

/// The closed loop's control period (one RK4 step), the goal's window (up to the horizon) and the
/// disturbance it is simulated under (the midpoint of its box).
fn loop_settings(
    model: &Model,
    tube: &ValueTube,
    spec: &Spec,
    settings: SimSettings,
) -> (f64, [f64; 2], Vec<f64>) {
    let n = tube.times.len();
    let horizon = tube.times[n - 1];
    let step = if n > 1 { (horizon - tube.times[0]) / (n - 1) as f64 } else { horizon.max(1.0) };
    let [g_lo, g_hi] = spec.goal_window.unwrap_or([tube.times[0], horizon]);
    let w = model.disturbances.iter().map(|w| 0.5 * (w.lo + w.hi)).collect();
    (step / settings.substeps.max(1) as f64, [g_lo, g_hi.min(horizon)], w)
}

/// The lookahead controller of a closed loop driven as `drive` says.
fn guard<'a>(
    model: &'a Model,
    drive: Drive<'a>,
    spec: &'a Spec,
    danger: Option<&'a Danger>,
    w: &'a [f64],
) -> lookahead::Guard<'a> {
    let (_, goal_window, _) = loop_settings(model, drive.tube, spec, SimSettings::default());
    lookahead::Guard {
        model,
        tube: drive.tube,
        then: drive.then,
        constraints: &spec.constraints,
        danger: danger.filter(|_| spec.avoid_danger),
        reservation: drive.reservation,
        goal: Some((&spec.goal, goal_window)),
        disturbance: w,
    }
}

/// The input [`simulate`] holds over its first control period from `(z, t)`: what `islc query`
/// reports as the held input.
pub fn held_input(
    model: &Model,
    tube: &ValueTube,
    spec: &Spec,
    danger: Option<&Danger>,
    (z, t): (&[f64], f64),
    settings: SimSettings,
) -> Vec<f64> {
    let drive = Drive { tube, then: None, reservation: None, conflict: None };
    let (dt, _, w) = loop_settings(model, tube, spec, settings);
    guard(model, drive, spec, danger, &w).input(z, t, dt, settings.lookahead)
}

/// [`simulate`] driven as `drive` says.
pub fn simulate_with(
    model: &Model,
    drive: Drive<'_>,
    spec: &Spec,
    danger: Option<&Danger>,
    t0: f64,
    z0: &[f64],
    settings: SimSettings,
) -> Trajectory {
    let Drive { tube, conflict, .. } = drive;
    let grid = &tube.grid;
    let big = grid.big();
    let horizon = tube.times[tube.times.len() - 1];
    let (dt, [g_lo, g_hi], w) = loop_settings(model, tube, spec, settings);
    let wrap = |z: &mut Vec<f64>| wrap_state(model, grid, z);
    let guard = guard(model, drive, spec, danger, &w);
    let mut tr = Trajectory {
        t0,
        z0: z0.to_vec(),
        value0: tube.value(z0, t0),
        satisfied: false,
        failure: None,
        margin: f64::INFINITY,
        reached_at: None,
        t: vec![],
        z: vec![],
        u: vec![],
    };
    let fail = |tr: &mut Trajectory, why: String, by: f64| {
        tr.failure = Some(why);
        tr.margin = -by.abs();
    };
    for s in &spec.initial {
        let c = surface::value_at(s, z0, grid, big);
        if c > 0.0 {
            fail(&mut tr, "does not start in a required set".into(), c);
            return tr;
        }
    }
    let mut z = z0.to_vec();
    let mut t = t0;
    let mut best_goal = f64::INFINITY;
    let mut k = 0usize;
    loop {
        if tube.check(&z, t.min(horizon)).is_err() {
            fail(&mut tr, format!("leaves the grid at t = {t:.3} s"), 0.0);
            break;
        }
        let gv = surface::value_at(&spec.goal, &z, grid, big);
        best_goal = best_goal.min(gv);
        if gv <= 0.0 && t >= g_lo - 1e-9 && t <= g_hi + 1e-9 {
            tr.satisfied = true;
            tr.reached_at = Some(t);
            break;
        }
        let mut violated = None;
        for (i, c) in spec.constraints.iter().enumerate() {
            let cv = surface::value_at(c, &z, grid, big);
            tr.margin = tr.margin.min(-cv);
            if cv > 0.0 && violated.is_none() {
                let rule = spec.constraint_rules.get(i).map_or("a constraint".into(), |r| format!("`{r}`"));
                violated = Some((
                    format!(
                        "breaks {rule} at t = {t:.3} s: {cv:.3} outside its set (the set's implicit-surface value there; {})",
                        state_text(model, &z)
                    ),
                    cv,
                ));
            }
        }
        if let (true, Some(c)) = (spec.avoid_danger, conflict) {
            let cv = c(&z, t);
            tr.margin = tr.margin.min(cv);
            if cv < 0.0 && violated.is_none() {
                violated = Some((
                    format!(
                        "breaks `always not conflict(..)` at t = {t:.3} s: {:.3} m closer to a higher vehicle's reservation than clearance, footprints and its sampling sweep allow ({})",
                        -cv,
                        state_text(model, &z)
                    ),
                    cv,
                ));
            }
        } else if let (true, Some(d)) = (spec.avoid_danger, danger) {
            let dv = d.value(&z, t);
            if dv.is_finite() {
                tr.margin = tr.margin.min(dv);
                if dv <= 0.0 && violated.is_none() {
                    violated = Some((
                        format!(
                            "breaks `always not conflict(..)` at t = {t:.3} s: {:.3} inside a higher-priority corridor's danger set ({})",
                            -dv,
                            state_text(model, &z)
                        ),
                        dv,
                    ));
                }
            }
        }
        if let Some((why, by)) = violated {
            fail(&mut tr, why, by);
            break;
        }
        if t >= g_hi - 1e-9 {
            fail(&mut tr, "does not reach the goal in time".into(), best_goal);
            break;
        }
        let h = dt.min(g_hi - t);
        let u = guard.input(&z, t, h, settings.lookahead);
        if k.is_multiple_of(settings.record_every.max(1)) {
            tr.t.push(t);
            tr.z.push(z.clone());
            tr.u.push(u.clone());
        }
        z = rk4(model, &z, &u, &w, h);
        wrap(&mut z);
        t += h;
        k += 1;
    }
    tr.t.push(t);
    tr.z.push(z.clone());
    tr.u.push(vec![]);
    if tr.satisfied && !tr.margin.is_finite() {
        tr.margin = 0.0;
    }
    tr
}

/// `x = 1.200, y = -0.300` (the state where a rule broke).
fn state_text(model: &Model, z: &[f64]) -> String {
    model.states.iter().zip(z).map(|(s, v)| format!("{} = {v:.3}", s.name)).collect::<Vec<_>>().join(", ")
}

/// The summary of a batch.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub vehicle: String,
    pub origin: Origin,
    pub requested: usize,
    pub sampled: usize,
    pub satisfied: usize,
    /// `satisfied / sampled` (NaN serialized as null when nothing was sampled).
    pub share: Option<f64>,
    pub worst_margin: Option<f64>,
    pub dt: f64,
    pub seed: u64,
}

#[cfg(test)]
mod tests;
