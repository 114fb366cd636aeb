//! Joint simulation: every vehicle of a results directory together, at its scheduled departure,
//! with pairwise separation checked against the clearance.
//!
//! # Semantics
//! - **Scenario**: one start `(t₀, z₀)` per vehicle. `t₀` is drawn uniformly among the output
//!   samples inside the vehicle's departure window (`report.json`), `z₀` uniformly in its entry
//!   set with `C(z₀, t₀) ≤ 0`, where `C` is the vehicle's **corridor** tube (`V.corridor.npy`,
//!   inside its satisfaction set and its entry set at departure). Lower-priority vehicles avoid
//!   only the higher corridors (inflated by the clearance), so a higher vehicle must start
//!   inside its corridor for their guarantee to apply. The draws of the vehicles are
//!   independent (rejection sampling as [`super::sample_initial`], one seeded generator used
//!   vehicle after vehicle): scenario `k` combines the `k`-th start of every vehicle. A vehicle
//!   whose corridor has no grid node inside at any sample of its departure window (an empty
//!   corridor: no arrival window, W0503; lower-priority vehicles then see no danger from it)
//!   starts in its satisfaction set instead ([`StartSet::Satisfaction`], reported).
//! - **Dynamics**: each vehicle follows its own optimal controller (its satisfaction tube),
//!   exactly as [`super::simulate`] does (or, with [`Controller::Corridor`], the bang-bang
//!   optimal controller of its corridor tube, which steers towards the exit inside the arrival
//!   window; the specification is checked the same way; a vehicle with an empty corridor keeps
//!   its satisfaction tube's), recording every RK4 step (`dt = step / substeps`,
//!   the same for all vehicles since they share the output samples). Vehicles do not react to
//!   each other (the guarantee comes from the corridors), so each is integrated on its own and
//!   the trajectories are compared afterwards on their common time span.
//! - **Scene interval** of a vehicle: from its departure `t₀` to the end of its trajectory,
//!   i.e. until it reaches its exit (then it has left the scene), or until it fails.
//! - **Separation**: for every pair and every time both are in the scene, the Euclidean
//!   distance of their `(x, y)` positions must be `≥` the clearance. Positions are linear
//!   between recorded points, so on each piece between consecutive recorded times of either
//!   vehicle the relative position is linear and the closest approach is computed exactly
//!   ([`closest_approach`]).
//! - **Corridor**: per vehicle, whether it stayed inside its own corridor (`C(z, t) ≤ 0`) at
//!   every recorded point until its exit (the property the lower vehicles rely on), and the
//!   corridor margin `min_t −C(z(t), t)` (negative: how far out it went). Informative: it is
//!   not part of the verdict. Also whether the exit was reached inside the vehicle's arrival
//!   window (the corridor ends with it).
//! - **Verdict**: a scenario passes iff every vehicle satisfies its own specification (as
//!   `islc simulate --vehicle` checks it) and every pair stays separated.

use super::{Danger, Drive, Rng, SimSettings, Spec, Trajectory, simulate_with};
use crate::control::ValueTube;
use crate::model::{Model, SetExpr};
use serde::Serialize;

/// One vehicle of the scene, with what its simulation needs.
#[derive(Clone, Debug)]
pub struct JointVehicle {
    pub name: String,
    pub model: Model,
    /// The satisfaction tube (its optimal controller drives the vehicle).
    pub satisfaction: ValueTube,
    pub corridor: ValueTube,
    pub spec: Spec,
    pub danger: Option<Danger>,
    pub entry: SetExpr,
    pub departure: [f64; 2],
    pub arrival: Option<[f64; 2]>,
    /// The position axes `(x, y)` of its state.
    pub position: [usize; 2],
    /// Its footprint radius (metres): pairs must keep the clearance plus both radii.
    pub footprint: f64,
    /// Its corridor's x–y cells `[n_times, n_x, n_y]` (`V.corridor_cells_xy.npy`), when saved.
    pub cells_xy: Option<ndarray::Array3<f32>>,
    /// How far (metres) it may leave its corridor cells before a lower vehicle's margins no
    /// longer cover it: the grid, sampling and numerics terms of the lower vehicles' margins (the least of
    /// them); `None` when no vehicle is below it.
    pub slack: Option<f64>,
    /// Its margins to the vehicles above it (`report.json`), when it has any.
    pub margins: Option<crate::results::Margins>,
}

/// The slack a vehicle's lower vehicles keep for it: the least `grid + sampling + numerics`
/// of their margins (`None` when none has margins).
pub fn slack_below(lower: &[Option<crate::results::Margins>]) -> Option<f64> {
    lower.iter().flatten().map(|m| m.grid + m.sampling + m.numerics).reduce(f64::min)
}

impl JointVehicle {
    /// Its corridor's x–y cells as an x–y tube (`≤ 0` at the marked nodes), when saved.
    pub fn reserved_xy(&self) -> Option<Danger> {
        let cells = self.cells_xy.as_ref()?;
        let g = &self.corridor.grid;
        let axes = vec![g.axes[self.position[0]].clone(), g.axes[self.position[1]].clone()];
        let grid = crate::hj::Grid::new(&crate::model::GridSpec { axes }).ok()?;
        (cells.dim() == (self.corridor.times.len(), grid.shape()[0], grid.shape()[1])).then(|| Danger {
            grid,
            values: cells.clone().into_dyn(),
            times: self.corridor.times.clone(),
            position: self.position,
            between: super::Between::Union,
        })
    }
}

/// A vehicle's part of a scenario.
#[derive(Clone, Debug, Serialize)]
pub struct JointTrajectory {
    pub vehicle: String,
    /// `C(z₀, t₀)` of the corridor.
    pub corridor0: f64,
    /// Whether it stayed inside its corridor at every recorded point until its exit.
    pub in_corridor: bool,
    /// `min_t −C(z(t), t)` over the recorded points (positive: inside; `−∞`, `null` in JSON,
    /// when a point is off the grid or past the horizon).
    pub corridor_margin: f64,
    /// First recorded time outside the corridor.
    pub left_corridor_at: Option<f64>,
    /// Whether the exit was reached inside the arrival window (`None`: not reached, or no
    /// arrival window in the report).
    pub in_arrival_window: Option<bool>,
    /// The largest distance (metres) from its position to its corridor's x–y cells of the
    /// sample interval it is in ([`crate::sim::adversarial::Marks::excursion`]), over its scene
    /// interval; `None` without saved cells or when it was still in the scene after its
    /// reservation ended (then `after_reservation`).
    pub excursion: Option<f64>,
    /// When that largest distance was attained.
    pub excursion_at: Option<f64>,
    /// Whether it was still in the scene when its corridor cells had ended.
    pub after_reservation: bool,
    pub trajectory: Trajectory,
}

/// The closest approach of a pair in a scenario.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PairResult {
    pub a: String,
    pub b: String,
    /// Minimum distance while both are in the scene (`None`: never in the scene together).
    pub min_distance: Option<f64>,
    /// When it is attained.
    pub at: Option<f64>,
    /// `min_distance ≥ clearance` (true when never together).
    pub separated: bool,
}

/// One joint scenario.
#[derive(Clone, Debug, Serialize)]
pub struct Scenario {
    pub index: usize,
    pub passed: bool,
    pub vehicles: Vec<JointTrajectory>,
    pub pairs: Vec<PairResult>,
}

pub use crate::results::Track;

impl Track {
    pub fn of(tr: &Trajectory, position: [usize; 2]) -> Track {
        Track { t: tr.t.clone(), xy: tr.z.iter().map(|z| [z[position[0]], z[position[1]]]).collect() }
    }
}

/// The minimum distance of two tracks over the time both are in the scene, and when:
/// exact for the piecewise linear interpolants (closest approach of a linear relative motion
/// on every piece between consecutive recorded times of either track). `None` when their scene
/// intervals do not overlap.
pub fn closest_approach(a: &Track, b: &Track) -> Option<(f64, f64)> {
    let ([a0, a1], [b0, b1]) = (a.span()?, b.span()?);
    let (lo, hi) = (a0.max(b0), a1.min(b1));
    if lo > hi {
        return None;
    }
    let mut ts: Vec<f64> = a.t.iter().chain(&b.t).copied().filter(|&t| t > lo && t < hi).collect();
    ts.push(lo);
    ts.push(hi);
    ts.sort_by(f64::total_cmp);
    ts.dedup();
    let rel = |t: f64| {
        let (p, q) = (a.at(t), b.at(t));
        [p[0] - q[0], p[1] - q[1]]
    };
    let norm = |d: [f64; 2]| d[0].hypot(d[1]);
    let mut best = (norm(rel(ts[0])), ts[0]);
    for w in ts.windows(2) {
        let (s0, s1) = (w[0], w[1]);
        let (d0, d1) = (rel(s0), rel(s1));
        let e = [d1[0] - d0[0], d1[1] - d0[1]];
        let ee = e[0] * e[0] + e[1] * e[1];
        let tau = if ee > 0.0 { (-(d0[0] * e[0] + d0[1] * e[1]) / ee).clamp(0.0, 1.0) } else { 0.0 };
        let d = norm([d0[0] + tau * e[0], d0[1] + tau * e[1]]);
        if d < best.0 {
            best = (d, s0 + tau * (s1 - s0));
        }
    }
    Some(best)
}

/// The pairwise results of tracks `tracks[i] = (name, track, footprint radius)`, pairs
/// `(i, j)`, `i < j`, in order: separated iff at least `clearance` plus both radii apart.
pub fn pairs(tracks: &[(&str, Track, f64)], clearance: f64) -> Vec<PairResult> {
    pairs_where(tracks, clearance, |_, _| true)
}

/// [`pairs`] of the pairs `(i, j)` that `keep` accepts.
pub fn pairs_where(
    tracks: &[(&str, Track, f64)],
    clearance: f64,
    keep: impl Fn(usize, usize) -> bool,
) -> Vec<PairResult> {
    let mut out = Vec::new();
    for i in 0..tracks.len() {
        for j in i + 1..tracks.len() {
            if !keep(i, j) {
                continue;
            }
            let required = clearance + tracks[i].2 + tracks[j].2;
            let c = closest_approach(&tracks[i].1, &tracks[j].1);
            out.push(PairResult {
                a: tracks[i].0.to_string(),
                b: tracks[j].0.to_string(),
                min_distance: c.map(|c| c.0),
                at: c.map(|c| c.1),
                separated: c.is_none_or(|c| c.0 >= required),
            });
        }
    }
    out
}

/// Where a vehicle's starts are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum StartSet {
    /// Its corridor (∩ entry), the normal case.
    Corridor,
    /// Its satisfaction set (∩ entry): its corridor is empty in its departure window.
    Satisfaction,
}

/// Whether `tube` has no grid node `≤ 0` at any output sample inside `window`.
pub fn empty_in(tube: &ValueTube, window: [f64; 2]) -> bool {
    tube.times
        .iter()
        .enumerate()
        .filter(|(_, t)| **t >= window[0] - 1e-9 && **t <= window[1] + 1e-9)
        .all(|(k, _)| tube.values.index_axis(ndarray::Axis(0), k).iter().all(|&v| v > 0.0))
}

/// Draw up to `n` starts per vehicle (in order, one generator), in its corridor or, when that
/// is empty in its departure window, its satisfaction set; `max_tries` per vehicle bounds the
/// rejections.
pub fn draw_starts(
    vehicles: &[JointVehicle],
    n: usize,
    rng: &mut Rng,
    max_tries: usize,
) -> Vec<(StartSet, Starts)> {
    vehicles
        .iter()
        .map(|v| {
            let (set, tube) = if empty_in(&v.corridor, v.departure) {
                (StartSet::Satisfaction, &v.satisfaction)
            } else {
                (StartSet::Corridor, &v.corridor)
            };
            // A corridor is kept cell-wise, so it can reach a cell beyond the satisfaction
            // set: starts are drawn where both hold.
            let sat = &v.satisfaction;
            let accept = |z: &[f64], t: f64| tube.value(z, t) <= 0.0 && sat.value(z, t) <= 0.0;
            let starts = super::sample_initial_where(tube, &v.entry, v.departure, n, rng, max_tries, accept);
            (set, starts)
        })
        .collect()
}

/// The starts `(t₀, z₀)` of one vehicle.
pub type Starts = Vec<(f64, Vec<f64>)>;

/// Whose optimal controller drives a vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Controller {
    /// Its satisfaction tube's (as `islc simulate --vehicle`).
    Satisfaction,
    /// Its corridor tube's.
    Corridor,
}

/// The higher vehicles' reservations, against which a vehicle's `always not conflict(..)` is
/// judged in a joint simulation: their corridor cells and footprints.
pub type Higher<'a> = [(&'a super::adversarial::Marks, f64)];

/// How far (metres) vehicle `v` at `(z, t)` is clear of what the reservations `higher` allow:
/// the least, over them, of its distance to their marked cells of the sample interval less
/// `clearance + footprints + sampling + numerics` (its margins without the grid term, which is its own
/// solver's allowance). Where its interpolated danger value is at least half the longer x–y
/// spacing, that value is returned instead (it is a lower bound: the interpolation of a
/// 1-Lipschitz distance errs by at most the grid term, and a cell edge is at most half a spacing
/// from a marked corner).
pub fn conflict_clearance(v: &JointVehicle, higher: &Higher<'_>, clearance: f64, z: &[f64], t: f64) -> f64 {
    let p = [z[v.position[0]], z[v.position[1]]];
    let g = &v.corridor.grid;
    let half = 0.5 * g.spacing[v.position[0]].max(g.spacing[v.position[1]]);
    if let Some(d) = &v.danger {
        let dv = d.value(z, t);
        if dv.is_finite() && dv >= half {
            return dv;
        }
    }
    // What the margins keep beyond the clearance and the bodies, the grid term aside.
    let kept = v.margins.map_or(0.0, |m| m.sampling + m.numerics);
    higher
        .iter()
        .map(|(m, r)| m.excursion(t, p) - (clearance + v.footprint + r + kept))
        .fold(f64::INFINITY, f64::min)
}

/// Simulate one vehicle from `(t0, z0)` and check its corridor and arrival window; with
/// `higher`, its `always not conflict(..)` is judged against their reservations
/// ([`conflict_clearance`]), otherwise against its danger set.
pub fn simulate_vehicle(
    v: &JointVehicle,
    (set, t0, z0): (StartSet, f64, &[f64]),
    controller: Controller,
    settings: SimSettings,
    higher: Option<(&Higher<'_>, f64)>,
) -> JointTrajectory {
    let settings = SimSettings { record_every: 1, ..settings };
    // The corridor controller looks ahead on the satisfaction tube (smooth where the corridor
    // tube is a few nodes thin) and keeps the reservation, the corridor's x–y cells, as a rule;
    // without saved cells, or without lookahead (the bang-bang controller), it drives by the
    // corridor tube itself, and by the satisfaction tube once the corridor has ended.
    let reservation = v.reserved_xy();
    let drive = match (controller, set, &reservation) {
        (Controller::Corridor, StartSet::Corridor, Some(r)) if settings.lookahead.steps > 0 => {
            Drive { tube: &v.satisfaction, then: None, reservation: Some(r), conflict: None }
        }
        (Controller::Corridor, StartSet::Corridor, _) => Drive {
            tube: &v.corridor,
            then: v.arrival.map(|[_, hi]| (&v.satisfaction, hi)),
            reservation: None,
            conflict: None,
        },
        _ => Drive { tube: &v.satisfaction, then: None, reservation: None, conflict: None },
    };
    let judge =
        higher.map(|(h, clearance)| move |z: &[f64], t: f64| conflict_clearance(v, h, clearance, z, t));
    let drive = Drive { conflict: judge.as_ref().map(|f| f as &super::Conflict<'_>), ..drive };
    let mut tr = simulate_with(&v.model, drive, &v.spec, v.danger.as_ref(), t0, z0, settings);
    tr.value0 = v.satisfaction.value(z0, t0);
    let mut margin = f64::INFINITY;
    let mut left = None;
    for (t, z) in tr.t.iter().zip(&tr.z) {
        // NaN off the grid or after the horizon: outside.
        let c = v.corridor.value(z, *t);
        let m = if c.is_nan() { f64::NEG_INFINITY } else { -c };
        margin = margin.min(m);
        if m < 0.0 && left.is_none() {
            left = Some(*t);
        }
    }
    let in_arrival_window = match (tr.reached_at, v.arrival) {
        (Some(t), Some([lo, hi])) => Some(t >= lo - 1e-9 && t <= hi + 1e-9),
        _ => None,
    };
    let (mut excursion, mut excursion_at, mut after_reservation) = (None, None, false);
    if let Some(cells) = &v.cells_xy {
        let marks = super::adversarial::Marks::from_xy(cells, &v.corridor, v.position);
        let mut worst = (0.0f64, tr.t.first().copied().unwrap_or(t0));
        for (t, z) in tr.t.iter().zip(&tr.z) {
            let e = marks.excursion(*t, [z[v.position[0]], z[v.position[1]]]);
            if e == f64::INFINITY {
                after_reservation = true;
                break;
            }
            if e > worst.0 {
                worst = (e, *t);
            }
        }
        if !after_reservation {
            (excursion, excursion_at) = (Some(worst.0), Some(worst.1));
        }
    }
    JointTrajectory {
        vehicle: v.name.clone(),
        corridor0: v.corridor.value(z0, t0),
        in_corridor: left.is_none(),
        corridor_margin: margin,
        left_corridor_at: left,
        in_arrival_window,
        excursion,
        excursion_at,
        after_reservation,
        trajectory: tr,
    }
}

/// Settings of a joint batch.
#[derive(Clone, Copy, Debug)]
pub struct JointSettings {
    pub clearance: f64,
    pub controller: Controller,
    pub sim: SimSettings,
}

/// Simulate scenario `index` (`starts[i]` is vehicle `i`'s start, drawn in `sets[i]`) and judge it.
pub fn run_scenario(
    vehicles: &[JointVehicle],
    sets: &[StartSet],
    starts: &[(f64, Vec<f64>)],
    index: usize,
    js: JointSettings,
) -> Scenario {
    let JointSettings { clearance, controller, sim: settings } = js;
    // Each vehicle's `always not conflict(..)` is judged against the reservations of the
    // vehicles above it, when every one of them saved its cells.
    let marks: Vec<Option<super::adversarial::Marks>> = vehicles
        .iter()
        .map(|v| v.cells_xy.as_ref().map(|c| super::adversarial::Marks::from_xy(c, &v.corridor, v.position)))
        .collect();
    let runs: Vec<JointTrajectory> = vehicles
        .iter()
        .zip(starts)
        .zip(sets)
        .enumerate()
        .map(|(i, ((v, (t0, z0)), &set))| {
            let higher: Option<Vec<(&super::adversarial::Marks, f64)>> =
                (0..i).map(|h| marks[h].as_ref().map(|m| (m, vehicles[h].footprint))).collect();
            let higher = higher.filter(|_| v.margins.is_some());
            simulate_vehicle(
                v,
                (set, *t0, z0),
                controller,
                settings,
                higher.as_deref().map(|h| (h, clearance)),
            )
        })
        .collect();
    let tracks: Vec<(&str, Track, f64)> = vehicles
        .iter()
        .zip(&runs)
        .map(|(v, r)| (v.name.as_str(), Track::of(&r.trajectory, v.position), v.footprint))
        .collect();
    let pairs = pairs(&tracks, clearance);
    let passed = runs.iter().all(|r| r.trajectory.satisfied) && pairs.iter().all(|p| p.separated);
    Scenario { index, passed, vehicles: runs, pairs }
}

/// A pair over all scenarios.
#[derive(Clone, Debug, Serialize)]
pub struct PairSummary {
    pub a: String,
    pub b: String,
    /// The minimum over scenarios (`None`: never in the scene together).
    pub min_distance: Option<f64>,
    /// Scenario and time of that minimum.
    pub scenario: Option<usize>,
    pub at: Option<f64>,
    /// Scenarios in which the pair comes closer than the clearance.
    pub violations: usize,
    /// Scenarios in which both are in the scene together at some time.
    pub together: usize,
}

/// A vehicle's failure in a scenario.
#[derive(Clone, Debug, Serialize)]
pub struct VehicleFailure {
    pub scenario: usize,
    pub reason: String,
}

/// A vehicle over all scenarios.
#[derive(Clone, Debug, Serialize)]
pub struct VehicleSummary {
    pub vehicle: String,
    /// Where its starts were drawn.
    pub start_set: StartSet,
    /// Starts drawn (the scenarios are limited by the fewest).
    pub starts: usize,
    pub satisfied: usize,
    pub worst_margin: Option<f64>,
    /// Scenarios in which it stayed in its corridor until its exit.
    pub in_corridor: usize,
    pub worst_corridor_margin: Option<f64>,
    /// Scenarios in which it reached its exit inside its arrival window (`None`: no window).
    pub in_arrival_window: Option<usize>,
    /// Its largest excursion from its corridor cells over the scenarios where it left the
    /// scene before its cells ended (metres; `None` without saved cells), and the scenario.
    pub worst_excursion: Option<f64>,
    pub worst_excursion_scenario: Option<usize>,
    /// Scenarios in which it was still in the scene when its corridor cells had ended.
    pub after_reservation: usize,
    /// The slack its lower vehicles keep for it (`None`: no vehicle below it).
    pub slack: Option<f64>,
    /// Scenarios in which it kept its reservation: never farther from its cells than the slack
    /// (0 without lower vehicles) and out of the scene before its cells ended.
    pub kept_reservation: Option<usize>,
    /// Its specification failures (every one, in scenario order).
    pub failures: Vec<VehicleFailure>,
}

/// The summary of a joint batch.
#[derive(Clone, Debug, Serialize)]
pub struct JointSummary {
    pub controller: Controller,
    pub requested: usize,
    pub sampled: usize,
    pub passed: usize,
    /// `passed / sampled` (`None` when nothing was sampled).
    pub share: Option<f64>,
    pub clearance: f64,
    /// The minimum pairwise distance over all pairs and scenarios.
    pub min_distance: Option<f64>,
    /// The worst specification margin over all vehicles and scenarios.
    pub worst_margin: Option<f64>,
    pub pairs: Vec<PairSummary>,
    pub vehicles: Vec<VehicleSummary>,
    pub dt: f64,
    pub seed: u64,
}

/// Summarize `scenarios` of `vehicles`.
pub fn summarize(
    vehicles: &[JointVehicle],
    scenarios: &[Scenario],
    requested: usize,
    starts: &[(StartSet, usize)],
    js: JointSettings,
    dt: f64,
    seed: u64,
) -> JointSummary {
    let min = |xs: &mut dyn Iterator<Item = f64>| xs.reduce(f64::min);
    let mut pair_sums: Vec<PairSummary> = Vec::new();
    for (k, s) in scenarios.iter().enumerate() {
        for (i, p) in s.pairs.iter().enumerate() {
            if k == 0 {
                pair_sums.push(PairSummary {
                    a: p.a.clone(),
                    b: p.b.clone(),
                    min_distance: None,
                    scenario: None,
                    at: None,
                    violations: 0,
                    together: 0,
                });
            }
            let ps = &mut pair_sums[i];
            if let Some(d) = p.min_distance {
                ps.together += 1;
                if ps.min_distance.is_none_or(|m| d < m) {
                    ps.min_distance = Some(d);
                    ps.scenario = Some(s.index);
                    ps.at = p.at;
                }
            }
            ps.violations += usize::from(!p.separated);
        }
    }
    let vehicle_sums = vehicles
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let runs: Vec<(usize, &JointTrajectory)> =
                scenarios.iter().map(|s| (s.index, &s.vehicles[i])).collect();
            let worst_excursion = runs
                .iter()
                .filter_map(|r| r.1.excursion.map(|e| (e, r.0)))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            VehicleSummary {
                vehicle: v.name.clone(),
                start_set: starts.get(i).map_or(StartSet::Corridor, |s| s.0),
                starts: starts.get(i).map_or(0, |s| s.1),
                satisfied: runs.iter().filter(|r| r.1.trajectory.satisfied).count(),
                worst_margin: min(&mut runs.iter().map(|r| r.1.trajectory.margin)),
                in_corridor: runs.iter().filter(|r| r.1.in_corridor).count(),
                worst_corridor_margin: min(&mut runs.iter().map(|r| r.1.corridor_margin)),
                in_arrival_window: v
                    .arrival
                    .map(|_| runs.iter().filter(|r| r.1.in_arrival_window == Some(true)).count()),
                worst_excursion: worst_excursion.map(|w| w.0),
                worst_excursion_scenario: worst_excursion.map(|w| w.1),
                after_reservation: runs.iter().filter(|r| r.1.after_reservation).count(),
                slack: v.slack,
                kept_reservation: v.cells_xy.as_ref().map(|_| {
                    let slack = v.slack.unwrap_or(0.0);
                    runs.iter()
                        .filter(|r| {
                            !r.1.after_reservation && r.1.excursion.is_some_and(|e| e <= slack + 1e-9)
                        })
                        .count()
                }),
                failures: runs
                    .iter()
                    .filter(|r| !r.1.trajectory.satisfied)
                    .map(|r| VehicleFailure {
                        scenario: r.0,
                        reason: r.1.trajectory.failure.clone().unwrap_or_default(),
                    })
                    .collect(),
            }
        })
        .collect::<Vec<_>>();
    let passed = scenarios.iter().filter(|s| s.passed).count();
    let JointSettings { clearance, controller, .. } = js;
    JointSummary {
        controller,
        requested,
        sampled: scenarios.len(),
        passed,
        share: (!scenarios.is_empty()).then(|| passed as f64 / scenarios.len() as f64),
        clearance,
        min_distance: min(&mut pair_sums.iter().filter_map(|p| p.min_distance)),
        worst_margin: min(&mut vehicle_sums.iter().filter_map(|v| v.worst_margin)),
        pairs: pair_sums,
        vehicles: vehicle_sums,
        dt,
        seed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(points: &[(f64, f64, f64)]) -> Track {
        Track { t: points.iter().map(|p| p.0).collect(), xy: points.iter().map(|p| [p.1, p.2]).collect() }
    }

    #[test]
    fn a_pair_closer_than_the_clearance_is_flagged() {
        // A drives east along y = 0, B west along y = 0.05: they pass 0.05 m apart at t = 1.
        let a = track(&[(0.0, -1.0, 0.0), (2.0, 1.0, 0.0)]);
        let b = track(&[(0.0, 1.0, 0.05), (0.5, 0.5, 0.05), (2.0, -1.0, 0.05)]);
        let (d, at) = closest_approach(&a, &b).expect("together");
        assert!((d - 0.05).abs() < 1e-12 && (at - 1.0).abs() < 1e-12, "{d} at {at}");
        let p = pairs(&[("A", a.clone(), 0.0), ("B", b.clone(), 0.0)], 0.1);
        assert_eq!(p.len(), 1);
        assert!(!p[0].separated && p[0].a == "A" && p[0].b == "B");
        // With a clearance below 0.05 m the same pair is separated.
        assert!(pairs(&[("A", a, 0.0), ("B", b, 0.0)], 0.04)[0].separated);
        // The exact minimum lies between recorded points: sampling only at them sees 0.5 m.
        let a = track(&[(0.0, -1.0, 0.0), (1.0, 1.0, 0.0)]);
        let b = track(&[(0.0, 0.0, -1.0), (1.0, 0.0, 1.0)]);
        let (d, at) = closest_approach(&a, &b).expect("together");
        assert!(d < 1e-12 && (at - 0.5).abs() < 1e-12);
    }

    #[test]
    fn the_same_place_at_different_scene_times_is_not_a_conflict() {
        // A crosses the origin at t = 1 and leaves the scene at t = 1.5; B enters at t = 2 and
        // crosses the origin at t = 3. Their paths intersect, their scene intervals do not.
        let a = track(&[(0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (1.5, 0.5, 0.0)]);
        let b = track(&[(2.0, 0.0, -1.0), (3.0, 0.0, 0.0), (4.0, 0.0, 1.0)]);
        assert_eq!(closest_approach(&a, &b), None);
        let p = pairs(&[("A", a.clone(), 0.0), ("B", b, 0.0)], 0.1);
        assert!(p[0].separated && p[0].min_distance.is_none());
        // Overlapping scene intervals: only the common part counts. C enters at t = 1.2 at the
        // origin, which A left at t = 1: the distance is A's 0.2 m lead then.
        let c = track(&[(1.2, 0.0, 0.0), (3.0, 0.0, 1.0)]);
        let (d, at) = closest_approach(&a, &c).expect("together");
        assert!((at - 1.2).abs() < 1e-12 && (d - 0.2).abs() < 1e-9, "{d} at {at}");
        assert!(pairs(&[("A", a, 0.0), ("C", c, 0.0)], 0.1)[0].separated);
    }

    use crate::hj::Grid;
    use crate::model::{AffineDynamics, BoundedVar, Dimension, Expr, GridAxis, GridSpec, StateVar};
    use ndarray::{ArrayD, IxDyn};

    /// `ẋ = u`, `ẏ = 0`, `|u| ≤ 1` on `[-1, 4] × [-1, 1]`, 21 samples over 4 s.
    fn vehicle(name: &str) -> JointVehicle {
        let state = |n: &str| StateVar {
            name: n.into(),
            dimension: Dimension::LENGTH,
            unit: "m".into(),
            period: None,
        };
        let model = Model {
            name: "slide".into(),
            params: vec![],
            states: vec![state("x"), state("y")],
            inputs: vec![BoundedVar {
                name: "u".into(),
                dimension: Dimension::SPEED,
                unit: "m/s".into(),
                lo: -1.0,
                hi: 1.0,
            }],
            disturbances: vec![],
            dynamics: AffineDynamics {
                f: vec![Expr::Const(0.0), Expr::Const(0.0)],
                g: vec![vec![Expr::Const(1.0)], vec![Expr::Const(0.0)]],
                h: vec![vec![], vec![]],
            },
            position: Some([0, 1]),
        };
        let axes = vec![
            GridAxis { lo: -1.0, hi: 4.0, n: 51, periodic: false },
            GridAxis { lo: -1.0, hi: 1.0, n: 21, periodic: false },
        ];
        let grid = Grid::new(&GridSpec { axes }).expect("valid");
        let times: Vec<f64> = (0..21).map(|k| k as f64 * 0.2).collect();
        let tube = |f: &dyn Fn(f64, f64, f64) -> f64| {
            let v = ArrayD::from_shape_fn(IxDyn(&[21, 51, 21]), |ix| {
                f(times[ix[0]], grid.coords[0][ix[1]], grid.coords[1][ix[2]]) as f32
            });
            ValueTube::new(grid.clone(), v, times.clone()).expect("consistent")
        };
        // Reach x ≥ 2 by 4 s: full speed ahead. The corridor: a disc of radius 0.5 whose centre
        // moves at half that speed, from x = 0.4.
        let satisfaction = tube(&|t, x, _| 2.0 - x - (4.0 - t));
        let corridor = tube(&|t, x, y| (x - 0.5 * t - 0.4).hypot(y) - 0.5);
        JointVehicle {
            name: name.into(),
            model,
            satisfaction,
            corridor,
            spec: Spec {
                goal: SetExpr::Interval { axis: 0, lo: 2.0, hi: 4.0 },
                goal_window: None,
                constraints: vec![],
                constraint_rules: vec![],
                initial: vec![],
                avoid_danger: false,
            },
            danger: None,
            entry: SetExpr::Interval { axis: 0, lo: -0.1, hi: 0.1 },
            departure: [0.0, 0.0],
            arrival: Some([2.8, 3.6]),
            position: [0, 1],
            footprint: 0.0,
            cells_xy: None,
            slack: None,
            margins: None,
        }
    }

    #[test]
    fn corridor_departures_arrival_windows_and_pairs_of_simulated_vehicles() {
        let (a, b) = (vehicle("A"), vehicle("B"));
        let sim = SimSettings::default();
        let js = JointSettings { clearance: 0.1, controller: Controller::Satisfaction, sim };
        let starts = [(0.0, vec![0.0, 0.0]), (0.0, vec![0.0, 0.05])];
        let sets = [StartSet::Corridor; 2];
        let s = run_scenario(&[a.clone(), b.clone()], &sets, &starts, 7, js);
        let r = &s.vehicles[0];
        // Full speed: the exit (x = 2) at t = 2, before the arrival window, out of the corridor
        // once 0.5 t − 0.4 > 0.5, i.e. after t = 1.8, by 0.1 at the exit.
        assert!(r.trajectory.satisfied);
        assert!((r.trajectory.reached_at.expect("reached") - 2.0).abs() < 0.011);
        assert!((r.corridor0 + 0.1).abs() < 1e-3, "{}", r.corridor0);
        assert!(!r.in_corridor && (r.left_corridor_at.expect("left") - 1.8).abs() < 0.02, "{r:?}");
        assert!((r.corridor_margin + 0.1).abs() < 0.01, "{}", r.corridor_margin);
        assert_eq!(r.in_arrival_window, Some(false));
        // Every RK4 step is recorded.
        assert!(r.trajectory.t.windows(2).all(|w| (w[1] - w[0] - 0.01).abs() < 1e-9));
        // B runs 0.05 m beside A the whole way: flagged, and the scenario fails.
        assert_eq!(s.pairs.len(), 1);
        let p = &s.pairs[0];
        assert!(!p.separated && (p.min_distance.expect("together") - 0.05).abs() < 1e-9);
        assert!(!s.passed && s.index == 7);

        // Driven by its corridor tube (no cells saved), A tracks the disc's centre, stays inside
        // and arrives at about t = 3.2 s, inside the window.
        let js = JointSettings { controller: Controller::Corridor, ..js };
        let c = run_scenario(&[a.clone(), b], &sets, &starts, 0, js);
        let r = &c.vehicles[0];
        assert!(r.trajectory.satisfied && r.in_corridor && r.corridor_margin > 0.0, "{r:?}");
        // (The look ahead ends at the exit, so it takes the exit a little before the centre.)
        let reached = r.trajectory.reached_at.expect("reached");
        assert!((3.1..=3.2).contains(&reached), "reached at {reached}");
        assert_eq!(r.in_arrival_window, Some(true));
        // value0 stays the satisfaction tube's.
        assert!((r.trajectory.value0 + 2.0).abs() < 1e-6);

        // The summary of both.
        let sum =
            summarize(&[a.clone(), vehicle("B")], &[s, c], 2, &[(StartSet::Corridor, 1); 2], js, 0.01, 5);
        assert_eq!((sum.sampled, sum.passed, sum.share), (2, 0, Some(0.0)));
        assert_eq!(sum.pairs[0].violations, 2);
        assert!((sum.min_distance.expect("d") - 0.05).abs() < 1e-9);
        assert_eq!(sum.vehicles[0].in_corridor, 1);
        assert_eq!(sum.vehicles[0].in_arrival_window, Some(1));
        assert!(sum.vehicles[0].failures.is_empty());
        // An empty corridor in the departure window: starts come from the satisfaction set.
        let mut empty = a;
        empty.corridor = vehicle("E").satisfaction.clone();
        empty.corridor.values.fill(1.0);
        assert!(empty_in(&empty.corridor, [0.0, 0.0]));
        let drawn = draw_starts(&[empty], 3, &mut Rng::new(1), 10_000);
        assert_eq!(drawn[0].0, StartSet::Satisfaction);
        assert_eq!(drawn[0].1.len(), 3);
    }

    #[test]
    fn conflict_is_judged_against_the_higher_cells_and_the_excursion_against_the_own() {
        // H reserves the x–y cell [1.0, 1.1] × [-0.1, 0.0] at every sample; L, at y = 0.5, is
        // 0.5 m from it. With clearance 0.1, footprints 0.05 each and sampling 0.1, L must keep
        // 0.3 m: it is 0.2 m clear. Its danger tube is absent, so the exact distance is used.
        let mut h = vehicle("H");
        let mut cells = ndarray::Array3::from_elem((21, 51, 21), 1.0f32);
        for (i, j) in [(20, 9), (21, 9), (20, 10), (21, 10)] {
            cells.index_axis_mut(ndarray::Axis(1), i).index_axis_mut(ndarray::Axis(1), j).fill(-1.0);
        }
        h.cells_xy = Some(cells.clone());
        h.footprint = 0.05;
        let marks = crate::sim::adversarial::Marks::from_xy(&cells, &h.corridor, h.position);
        let mut l = vehicle("L");
        l.footprint = 0.05;
        l.margins = Some(crate::results::Margins {
            clearance: 0.1,
            footprints: 0.1,
            grid: 0.07,
            sampling: 0.1,
            numerics: 0.0,
            total: 0.37,
        });
        let higher = [(&marks, h.footprint)];
        let c = conflict_clearance(&l, &higher, 0.1, &[1.05, 0.5], 1.0);
        assert!((c - 0.2).abs() < 1e-9, "{c}");
        let c = conflict_clearance(&l, &higher, 0.1, &[1.05, 0.2], 1.0);
        assert!((c + 0.1).abs() < 1e-9, "0.1 m too close: {c}");
        // H itself, 0.3 m east of its cell at t = 1 s: an excursion of 0.3 m; past the last
        // sample its cells have ended.
        assert!((marks.excursion(1.0, [1.4, -0.05]) - 0.3).abs() < 1e-9);
        assert_eq!(marks.excursion(4.2, [1.05, -0.05]), f64::INFINITY);
    }

    #[test]
    fn tracks_interpolate_linearly() {
        let a = track(&[(0.0, 0.0, 0.0), (1.0, 2.0, 0.0), (3.0, 2.0, 4.0)]);
        assert_eq!(a.at(0.5), [1.0, 0.0]);
        assert_eq!(a.at(2.0), [2.0, 2.0]);
        assert_eq!(a.at(-1.0), [0.0, 0.0]);
        assert_eq!(a.at(9.0), [2.0, 4.0]);
        assert_eq!(a.span(), Some([0.0, 3.0]));
    }
}
