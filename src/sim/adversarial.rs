//! The falsifier of `islc simulate DIR --joint --adversarial`: higher-priority vehicles drive
//! as badly as their reservation allows, lower ones as they were verified to.
//!
//! # Semantics
//! - A lower vehicle was verified against the danger set of each admitted higher vehicle: the
//!   x–y cells of its corridor at every output sample, swept over the sample intervals and
//!   inflated (see `verify::danger`). Every position the higher vehicle can take at a sample
//!   inside an x–y cell whose four corners its corridor marks is covered, whatever it does
//!   in between (its speed is bounded by its dynamics, which the sweep accounts for).
//! - **Adversary**: scenario `k` splits the priority order at `s = 1 + k mod (n − 1)`: the
//!   `s` highest vehicles are adversaries, the others drive their satisfaction tube's optimal
//!   controller (their verdict is about that set). An adversary starts inside its corridor at a
//!   departure sample (as in the joint simulation) and then holds random admissible inputs
//!   (each component at a bound or uniform between, for a random 1 to `substeps` RK4 steps):
//!   a hold is accepted when the vehicle stays on the grid and inside its corridor tube at
//!   every step (at an output sample, inside the tube or in an x–y cell whose corners its
//!   corridor cells all mark); after 12 rejected holds it takes its corridor's optimal input,
//!   then its satisfaction tube's, then the *rescue* ([`drive`]: more inputs, shorter holds, up
//!   to the front-error term out of its cells). If even that fails it is *trapped*: its track
//!   ends there, admissible up to that point, and the scenario is counted. It leaves the scene
//!   on reaching its exit inside its arrival window, off the grid when every input drives it
//!   there, or when the window ends (its reservation ends with it).
//! - **Verdict**: every pair of an adversary and a lower vehicle must keep
//!   `clearance + both footprint radii` while both are in the scene (exact closest approach of
//!   the recorded tracks, [`super::joint::closest_approach`]). Every violation is reported with
//!   its scenario and the seed, which replay it.

use super::joint::{JointSettings, JointVehicle, PairResult, StartSet, Track, pairs_where, simulate_vehicle};
use super::lookahead::{Guard, Lookahead, candidates};
use super::{Rng, SimSettings, Trajectory, rk4, wrap_state};
use crate::control::{ValueTube, optimal_input};
use crate::hj::surface;
use ndarray::{Array3, Axis};
use serde::Serialize;

/// The x–y cells of a corridor: per output sample, which nodes of the position plane it marks
/// (the minimum of the corridor tube over the other axes is `≤ 0`).
#[derive(Clone, Debug)]
pub struct Marks {
    marked: Array3<bool>,
    /// The position axes of the state.
    pub position: [usize; 2],
    lo: [f64; 2],
    h: [f64; 2],
    step: f64,
}

#[cfg(test)]
mod marks_tests {
    use super::*;
    use crate::hj::Grid;
    use crate::model::{GridAxis, GridSpec};
    use ndarray::{ArrayD, IxDyn};

    #[test]
    fn the_excursion_is_the_distance_to_the_marked_cells_of_the_interval() {
        // A 1 m spaced 6 × 4 plane, 3 samples 1 s apart; sample 0 marks the cell [1, 2] × [1, 2]
        // (its four corners), sample 1 the cell [3, 4] × [1, 2], sample 2 nothing.
        let grid = Grid::new(&GridSpec {
            axes: vec![
                GridAxis { lo: 0.0, hi: 5.0, n: 6, periodic: false },
                GridAxis { lo: 0.0, hi: 3.0, n: 4, periodic: false },
            ],
        })
        .expect("valid");
        let tube =
            ValueTube::new(grid, ArrayD::zeros(IxDyn(&[3, 6, 4])), vec![0.0, 1.0, 2.0]).expect("shape");
        let mut cells = Array3::from_elem((3, 6, 4), 1.0f32);
        for (i, j) in [(1, 1), (2, 1), (1, 2), (2, 2)] {
            cells[[0, i, j]] = -1.0;
            cells[[1, i + 2, j]] = -1.0;
        }
        let m = Marks::from_xy(&cells, &tube, [0, 1]);
        assert_eq!(m.distance(0, [1.5, 1.5]), 0.0);
        assert!((m.distance(0, [0.0, 1.5]) - 1.0).abs() < 1e-12);
        assert!((m.distance(0, [3.0, 3.0]) - 2f64.sqrt()).abs() < 1e-12, "to the corner (2, 2)");
        // A marked node alone is no cell: (3, 1)–(4, 2) is marked at sample 1 only.
        assert!((m.distance(0, [3.5, 1.5]) - 1.5).abs() < 1e-12);
        // Between samples 0 and 1 both cells count; at sample 0 only its own.
        assert_eq!(m.excursion(0.5, [3.5, 1.5]), 0.0);
        assert!((m.excursion(0.0, [3.5, 1.5]) - 1.5).abs() < 1e-12);
        // After the last marked sample the reservation has ended.
        assert_eq!(m.excursion(1.5, [3.5, 1.5]), 0.0);
        assert_eq!(m.excursion(2.0, [3.5, 1.5]), f64::INFINITY);
        assert_eq!(m.excursion(7.0, [3.5, 1.5]), f64::INFINITY);
    }
}

impl Marks {
    /// The marks of the corridor's saved x–y cells (`≤ 0` marked), on the corridor tube's grid.
    pub fn from_xy(cells: &Array3<f32>, corridor: &ValueTube, position: [usize; 2]) -> Marks {
        Self::build(cells.mapv(|x| x <= 0.0), corridor, position)
    }

    /// The marks of the corridor tube's own x–y projection (results without saved cells).
    pub fn of(corridor: &ValueTube, position: [usize; 2]) -> Marks {
        let v = &corridor.values;
        let (nx, ny) = (v.shape()[1 + position[0]], v.shape()[1 + position[1]]);
        let samples = v.shape()[0];
        let mut marked = Array3::from_elem((samples, nx, ny), false);
        for k in 0..samples {
            let sample = v.index_axis(Axis(0), k);
            for (idx, &x) in sample.indexed_iter() {
                if x <= 0.0 {
                    marked[[k, idx[position[0]], idx[position[1]]]] = true;
                }
            }
        }
        Self::build(marked, corridor, position)
    }

    fn build(marked: Array3<bool>, corridor: &ValueTube, position: [usize; 2]) -> Marks {
        let axes = &corridor.grid.axes;
        let n = corridor.times.len();
        let step = if n > 1 { (corridor.times[n - 1] - corridor.times[0]) / (n - 1) as f64 } else { 1.0 };
        Marks {
            marked,
            position,
            lo: [axes[position[0]].lo, axes[position[1]].lo],
            h: [corridor.grid.spacing[position[0]], corridor.grid.spacing[position[1]]],
            step,
        }
    }

    /// Whether position `p` at output sample `k` lies in an x–y cell all of whose corners are
    /// marked (a point on a cell edge may use either cell).
    pub fn covers(&self, k: usize, p: [f64; 2]) -> bool {
        let (_, nx, ny) = self.marked.dim();
        if k >= self.marked.len_of(Axis(0)) {
            return false;
        }
        let cells = |q: f64, n: usize| -> Vec<usize> {
            let f = q.floor();
            if !(f >= 0.0 && f <= (n - 1) as f64) {
                return vec![];
            }
            let i = f as usize;
            let mut out = vec![i.min(n - 2)];
            // On a node: the cell on its other side counts too.
            if (q - f).abs() < 1e-9 && i >= 1 {
                out.push(i - 1);
            }
            out
        };
        let qx = (p[0] - self.lo[0]) / self.h[0];
        let qy = (p[1] - self.lo[1]) / self.h[1];
        let m = |i: usize, j: usize| self.marked[[k, i, j]];
        cells(qx, nx)
            .iter()
            .any(|&i| cells(qy, ny).iter().any(|&j| m(i, j) && m(i + 1, j) && m(i, j + 1) && m(i + 1, j + 1)))
    }

    /// The distance from position `p` to the x–y cells all of whose corners are marked at
    /// output sample `k` (0 inside one; `+∞` when none is).
    pub fn distance(&self, k: usize, p: [f64; 2]) -> f64 {
        if self.covers(k, p) {
            return 0.0;
        }
        let (samples, nx, ny) = self.marked.dim();
        if k >= samples {
            return f64::INFINITY;
        }
        let m = |i: usize, j: usize| self.marked[[k, i, j]];
        let gap = |q: f64, lo: f64, hi: f64| {
            if q < lo {
                lo - q
            } else if q > hi {
                q - hi
            } else {
                0.0
            }
        };
        let mut best = f64::INFINITY;
        for i in 0..nx.saturating_sub(1) {
            let x0 = self.lo[0] + i as f64 * self.h[0];
            let dx = gap(p[0], x0, x0 + self.h[0]);
            if dx >= best {
                continue;
            }
            for j in 0..ny.saturating_sub(1) {
                if m(i, j) && m(i + 1, j) && m(i, j + 1) && m(i + 1, j + 1) {
                    let y0 = self.lo[1] + j as f64 * self.h[1];
                    best = best.min(dx.hypot(gap(p[1], y0, y0 + self.h[1])));
                }
            }
        }
        best
    }

    /// How far position `p` at time `t` is outside what the lower vehicles' danger sets cover
    /// for the sample interval `[t_k, t_{k+1}]` containing `t`: its distance to the marked cells
    /// of samples `k` and `k + 1` together (`+∞` when neither has one: the reservation has
    /// ended).
    pub fn excursion(&self, t: f64, p: [f64; 2]) -> f64 {
        let q = (t / self.step).max(0.0);
        let k = (q + 1e-9).floor() as usize;
        let at_sample = (q - q.round()).abs() < 1e-9;
        let d = self.distance(k, p);
        if at_sample || d == 0.0 { d } else { d.min(self.distance(k + 1, p)) }
    }

    /// The output sample at time `t`, when `t` is one.
    fn sample_at(&self, t: f64) -> Option<usize> {
        let q = t / self.step;
        ((q - q.round()).abs() < 1e-6 && q >= -1e-6).then(|| q.round() as usize)
    }
}

/// How deep inside its corridor tube (in cells of the finer position spacing) a random hold
/// must leave the vehicle to be kept: without room to spare, random holds drift to the
/// corridor's edge, where no input keeps it inside. Measured on 200 adversarial scenarios
/// (seed 1, every other hold then following the corridor's optimal input): trapped in 36 → 1
/// (crossing_2d) and 113 → 78 (four_way) with 0.25; 0.5 and 1.0 gave 1 and 85.
const HOLD_DEPTH: f64 = 0.25;

/// Values per input component the rescue tries (bounds included) after the lookahead's input.
const RESCUE_LEVELS: usize = 5;

/// A step the rescue may take: its rank (tier, then the key within it), the state it ends in and
/// the input held.
type Candidate = ((u8, f64), Vec<f64>, Vec<f64>);

/// How many times the rescue halves the period over which an input is held.
const RESCUE_HALVINGS: u32 = 2;

/// How far (in cells of the finer position spacing, in the value's units) the rescue lets a
/// step end above the zero level of the satisfaction tube or of a rule, where no input keeps
/// it at or below: the solver's value near its zero level is not more accurate than that, and
/// the rescued step must still stay within the front error of the corridor's cells, which is
/// what the lower vehicles' danger sets answer for. Measured on 1,000 adversarial scenarios of
/// `examples/four_way.isl` (seed 1): every input of 190 trapped adversaries left the
/// satisfaction tube by 1e-4 to 5e-3 (0.002 to 0.09 cell), with the held period halved up to
/// four times, which rescued 1 of them (two halvings are kept, [`RESCUE_HALVINGS`]); with the
/// grace 102 were trapped.
const GRACE_CELLS: f64 = 0.1;

/// What [`drive`] did with an adversary.
#[derive(Clone, Debug)]
pub struct Drove {
    /// Its trajectory (every RK4 step recorded).
    pub trajectory: Trajectory,
    /// Whether it was trapped (no input kept it where the contract allows).
    pub trapped: bool,
    /// When the rescue kept it going: the farthest (metres) it then was from its corridor's
    /// cells (`0` when every rescued step stayed inside).
    pub rescue: Option<f64>,
    /// Whether a rescued step needed the grace ([`GRACE_CELLS`]).
    pub graced: bool,
    /// Whether a rescued step went beyond its satisfaction tube's grace (keeping its rules and
    /// its reservation).
    pub beyond: bool,
    /// Whether it left the scene off the grid (every input drove it off).
    pub off_grid: bool,
}

/// Drive `v` adversarially from `(t0, z0)` inside its corridor's marked cells.
pub fn drive(
    v: &JointVehicle,
    marks: &Marks,
    t0: f64,
    z0: &[f64],
    rng: &mut Rng,
    settings: SimSettings,
) -> Drove {
    let tube = &v.corridor;
    let grid = &tube.grid;
    let big = grid.big();
    let n = tube.times.len();
    let horizon = tube.times[n - 1];
    let dt = marks.step / settings.substeps.max(1) as f64;
    let [a_lo, a_hi] = v.arrival.unwrap_or([tube.times[0], horizon]);
    let end = a_hi.min(horizon);
    let w: Vec<f64> = v.model.disturbances.iter().map(|w| 0.5 * (w.lo + w.hi)).collect();
    let pos = |z: &[f64]| [z[v.position[0]], z[v.position[1]]];
    let mut tr = Trajectory {
        t0,
        z0: z0.to_vec(),
        value0: tube.value(z0, t0),
        satisfied: false,
        failure: None,
        margin: 0.0,
        reached_at: None,
        t: vec![t0],
        z: vec![z0.to_vec()],
        u: vec![],
    };
    // What the reservation contract allows, checked at every step: the vehicle keeps its spec
    // satisfiable (its satisfaction tube is `≤ 0`: its goal is still ahead under its rules) and
    // stays where its lower vehicles' danger sets cover it: inside its corridor tube (both of
    // the corridor's tubes are `≤ 0`, so it can still arrive inside its window) or, at an
    // output sample, in an x–y cell whose corners are all marked. (Allowing the cells of
    // either neighbouring sample between samples, as the danger set of the interval does, was
    // measured: it lets random holds wander where the next sample's cells cannot be reached,
    // and 184 of 200 crossing_2d adversaries were trapped, against 36.)
    let sat = &v.satisfaction;
    let depth = HOLD_DEPTH * grid.spacing[v.position[0]].min(grid.spacing[v.position[1]]);
    // A random hold must end inside with room to spare, or random holds drift to the
    // corridor's edge, where no input keeps the vehicle in and it is trapped.
    let deep = |z: &[f64], t: f64| tube.value(z, t.min(horizon)) <= -depth;
    let inside = |z: &[f64], t: f64| {
        let t = t.min(horizon);
        tube.check(z, t).is_ok()
            && sat.value(z, t) <= 0.0
            && match marks.sample_at(t) {
                Some(k) => tube.at_sample(z, k) <= 0.0 || marks.covers(k, pos(z)),
                None => tube.value(z, t) <= 0.0,
            }
    };
    if !inside(z0, t0) {
        tr.failure = Some("starts outside its corridor's cells".into());
        tr.u.push(vec![]);
        return Drove {
            trajectory: tr,
            trapped: true,
            rescue: None,
            graced: false,
            beyond: false,
            off_grid: false,
        };
    }
    let (mut z, mut t) = (z0.to_vec(), t0);
    let mut trapped = false;
    // The rescue's reservation (built on first use), how far the vehicle may leave its cells
    // there, whether it was used and the farthest it went.
    let mut reserved: Option<Option<super::Danger>> = None;
    let spacing = [grid.spacing[v.position[0]], grid.spacing[v.position[1]]];
    let front = crate::model::front_error(spacing);
    let grace = GRACE_CELLS * spacing[0].min(spacing[1]);
    let (mut graced, mut beyond, mut off_grid) = (false, false, false);
    let (mut rescued, mut rescue) = (false, 0.0f64);
    // It may arrive (and leave the scene) at any time of its arrival window, the latest too:
    // it leaves once in its goal at a time drawn in the window (or when it can no longer stay).
    let leave_at = a_lo.max(t0) + rng.unit() * (end - a_lo.max(t0)).max(0.0);
    let in_goal =
        |z: &[f64], t: f64| surface::value_at(&v.spec.goal, z, grid, big) <= 0.0 && t >= a_lo - 1e-9;
    while t < end - 1e-9 {
        if in_goal(&z, t) && t >= leave_at - 1e-9 {
            tr.satisfied = true;
            tr.reached_at = Some(t);
            break;
        }
        let hold = 1 + (rng.next_u64() % settings.substeps.max(1) as u64) as usize;
        // Random holds first, every time: since a random hold must end with room to spare
        // ([`HOLD_DEPTH`]), they no longer drift to the corridor's edge. (Following the corridor's
        // optimal input on every other hold, as before, trapped more: four_way 85 and 114
        // scenarios of 200 and 300 against 67 and 99.)
        let tries = 12;
        let mut accepted = None;
        // After the random holds: the corridor tube's optimal input, then the satisfaction
        // tube's (which keeps the spec satisfiable where the corridor's no longer can).
        for attempt in 0..=tries + 1 {
            let fixed: Option<Vec<f64>> = (attempt < tries).then(|| {
                v.model
                    .inputs
                    .iter()
                    .map(|u| match rng.next_u64() % 10 {
                        0..=2 => u.lo,
                        3..=5 => u.hi,
                        _ => u.lo + rng.unit() * (u.hi - u.lo),
                    })
                    .collect()
            });
            let (mut zz, mut tt) = (z.clone(), t);
            let mut seg = Vec::with_capacity(hold);
            let mut ok = true;
            for _ in 0..hold {
                if tt >= end - 1e-9 {
                    break;
                }
                let u = fixed.clone().unwrap_or_else(|| {
                    optimal_input(&v.model, if attempt == tries { tube } else { sat }, &zz, tt)
                });
                let h = dt.min(end - tt);
                zz = rk4(&v.model, &zz, &u, &w, h);
                wrap_state(&v.model, grid, &mut zz);
                tt += h;
                if !inside(&zz, tt) {
                    ok = false;
                    break;
                }
                seg.push((tt, zz.clone(), u));
            }
            if ok && !seg.is_empty() && (fixed.is_none() || seg.last().is_some_and(|(t, z, _)| deep(z, *t))) {
                accepted = Some(seg);
                break;
            }
        }
        let mut refused: Option<(f64, String)> = None;
        // Whether some input of the rescue keeps it on the grid (the random holds and the
        // optimal inputs that failed may have too: then it is trapped, not gone).
        let mut on_grid_somewhere = accepted.is_some();
        if accepted.is_none() {
            // The rescue. A rescued step may leave the corridor's cells by at most the
            // front-error term: the corridor is the solver's front, and the behaviours the
            // vehicle truly has reach up to that far beyond it (the numerics term every lower
            // vehicle's danger set keeps).
            let reservation = reserved.get_or_insert_with(|| v.reserved_xy());
            let guard = Guard {
                model: &v.model,
                tube: sat,
                then: None,
                constraints: &v.spec.constraints,
                danger: v.danger.as_ref(),
                reservation: reservation.as_ref(),
                goal: Some((&v.spec.goal, [a_lo, end])),
                disturbance: &w,
            };
            // The lookahead's input first, then every input of a finer lattice, one period
            // each: the one that stays nearest to the cells. Where none does over a whole
            // period, the same over a half, a quarter, ... of it (a vehicle may change its input
            // more often: the contract allows any input its model does).
            let plain = Guard { reservation: None, ..guard };
            let lookahead = guard.input(&z, t, dt, Lookahead::default());
            let inputs: Vec<Vec<f64>> =
                std::iter::once(lookahead).chain(candidates(&v.model, RESCUE_LEVELS)).collect();
            'refine: for halvings in 0..=RESCUE_HALVINGS {
                let h = (dt / f64::from(1u32 << halvings)).min(end - t);
                let tt = t + h;
                let mut best: Option<Candidate> = None;
                for u in &inputs {
                    let mut zz = rk4(&v.model, &z, u, &w, h);
                    wrap_state(&v.model, grid, &mut zz);
                    if inside(&zz, tt) {
                        best = Some(((0, 0.0), zz, u.clone()));
                        break;
                    }
                    let out_by = marks.excursion(tt, pos(&zz));
                    let on_grid = tube.check(&zz, tt.min(horizon)).is_ok();
                    on_grid_somewhere |= on_grid;
                    // Its satisfaction value and rules (`+∞` off the grid): kept in the spec
                    // first (the nearest to the cells), then within the grace (the least over),
                    // then, where its satisfaction tube cannot be kept even so, inside its
                    // reservation and its rules (the lowest satisfaction value).
                    let (sv, rules) = match on_grid {
                        true => (sat.value(&zz, tt.min(horizon)), plain.rules(&zz, tt.min(horizon))),
                        false => (f64::INFINITY, f64::INFINITY),
                    };
                    let merit = if sv.is_nan() { f64::INFINITY } else { sv.max(rules) };
                    let tier = if merit <= 0.0 {
                        Some((1, out_by))
                    } else if merit <= grace {
                        Some((2, merit))
                    } else if rules <= grace && sv.is_finite() {
                        Some((3, sv))
                    } else {
                        None
                    };
                    match tier {
                        Some(key) if out_by <= front && best.as_ref().is_none_or(|b| key < b.0) => {
                            best = Some((key, zz, u.clone()));
                        }
                        _ if best.is_none() && refused.as_ref().is_none_or(|r| out_by < r.0) => {
                            // The refused input nearest to the cells, for the trap's message.
                            let why = if !on_grid {
                                "it leaves the grid".to_string()
                            } else if rules > grace {
                                format!("it breaks a rule by {rules:.2e}")
                            } else {
                                format!("it is {out_by:.4} m out of its cells (at most {front:.4})")
                            };
                            refused = Some((out_by, why));
                        }
                        _ => {}
                    }
                }
                if let Some((key, zz, u)) = best {
                    rescue = rescue.max(marks.excursion(tt, pos(&zz)));
                    rescued = true;
                    graced |= key.0 == 2;
                    beyond |= key.0 == 3;
                    accepted = Some(vec![(tt, zz, u)]);
                    break 'refine;
                }
            }
        }
        let Some(seg) = accepted else {
            if in_goal(&z, t) {
                // In its goal inside its window: it leaves now rather than later.
                tr.satisfied = true;
                tr.reached_at = Some(t);
                break;
            }
            if !on_grid_somewhere {
                // Every input drives it off the grid (at the end of its road, past its exit, once
                // beyond its satisfaction tube): it leaves the scene, where no lower vehicle is.
                off_grid = true;
                tr.failure = Some(format!("drove off the grid at t = {t:.3} s (left the scene)"));
                break;
            }
            trapped = true;
            let why = refused.take().map_or(String::new(), |r| format!(" (the nearest input: {})", r.1));
            tr.failure = Some(format!("cannot stay in its corridor's cells after t = {t:.3} s{why}"));
            break;
        };
        for (tt, zz, u) in seg {
            tr.u.push(u);
            tr.t.push(tt);
            tr.z.push(zz.clone());
            (t, z) = (tt, zz);
        }
    }
    tr.u.push(vec![]);
    if !tr.satisfied && tr.failure.is_none() {
        tr.failure = Some("its arrival window ended before it reached its exit".into());
    }
    Drove { trajectory: tr, trapped, rescue: rescued.then_some(rescue), graced, beyond, off_grid }
}

impl Drove {
    /// Add this adversary to a scenario's lists of trapped and rescued vehicles.
    pub fn record(
        &self,
        name: &str,
        trapped: &mut Vec<String>,
        why: &mut Vec<String>,
        rescued: &mut Vec<Rescued>,
    ) {
        if self.trapped {
            trapped.push(name.to_string());
            why.push(format!("{name}: {}", self.trajectory.failure.clone().unwrap_or_default()));
        }
        if let Some(e) = self.rescue.or(self.off_grid.then_some(0.0)) {
            rescued.push(Rescued {
                vehicle: name.to_string(),
                excursion: e,
                graced: self.graced,
                beyond: self.beyond,
                off_grid: self.off_grid,
            });
        }
    }
}

/// An adversary the rescue kept going.
#[derive(Clone, Debug, Serialize)]
pub struct Rescued {
    pub vehicle: String,
    /// The farthest (metres) it then was from its corridor's cells.
    pub excursion: f64,
    /// Whether it needed the grace ([`GRACE_CELLS`]).
    pub graced: bool,
    /// Whether it went on beyond its satisfaction tube (inside its rules and reservation).
    pub beyond: bool,
    /// Whether it then left the scene off the grid.
    pub off_grid: bool,
}

/// One adversarial scenario.
#[derive(Clone, Debug, Serialize)]
pub struct AdversarialScenario {
    pub index: usize,
    /// The number of adversaries (the highest vehicles).
    pub adversaries: usize,
    /// Names of the adversaries that were trapped (their tracks end early).
    pub trapped: Vec<String>,
    /// Why each trapped adversary's track ends.
    pub trapped_why: Vec<String>,
    /// Adversaries the rescue kept going.
    #[serde(default)]
    pub rescued: Vec<Rescued>,
    /// Pairs of an adversary and a lower vehicle.
    pub pairs: Vec<PairResult>,
}

/// Run scenario `index`: vehicles `[0, split)` adversarial, the rest on their satisfaction
/// controllers; `starts[i]` drawn in `sets[i]`.
pub fn run_adversarial(
    vehicles: &[JointVehicle],
    marks: &[Marks],
    sets: &[StartSet],
    starts: &[(f64, Vec<f64>)],
    index: usize,
    js: JointSettings,
    rng: &mut Rng,
) -> AdversarialScenario {
    let JointSettings { clearance, sim: settings, .. } = js;
    let split = 1 + index % (vehicles.len() - 1).max(1);
    let mut tracks = Vec::new();
    let mut trapped = Vec::new();
    let mut trapped_why = Vec::new();
    let mut rescued = Vec::new();
    for (i, v) in vehicles.iter().enumerate() {
        let (t0, z0) = &starts[i];
        let tr = if i < split {
            let d = drive(v, &marks[i], *t0, z0, rng, settings);
            d.record(&v.name, &mut trapped, &mut trapped_why, &mut rescued);
            d.trajectory
        } else {
            let settings = SimSettings { record_every: 1, ..settings };
            simulate_vehicle(v, (sets[i], *t0, z0), super::joint::Controller::Satisfaction, settings, None)
                .trajectory
        };
        tracks.push((v.name.as_str(), Track::of(&tr, v.position), v.footprint));
    }
    let pairs = pairs_where(&tracks, clearance, |i, j| i < split && j >= split);
    AdversarialScenario { index, adversaries: split, trapped, trapped_why, rescued, pairs }
}

/// A violation: an adversary and a lower vehicle closer than they must be.
#[derive(Clone, Debug, Serialize)]
pub struct Violation {
    pub scenario: usize,
    pub seed: u64,
    pub higher: String,
    pub lower: String,
    pub distance: f64,
    pub required: f64,
    pub at: f64,
}

/// The summary of an adversarial batch.
#[derive(Clone, Debug, Serialize)]
pub struct AdversarialSummary {
    pub seed: u64,
    pub scenarios: usize,
    /// Scenarios with a trapped adversary (its track, admissible up to the trap, still counts).
    pub trapped: usize,
    /// Scenarios in which the rescue kept an adversary going.
    #[serde(default)]
    pub rescued: usize,
    /// The farthest a rescued adversary was from its corridor's cells (metres; at most the
    /// front-error term).
    #[serde(default)]
    pub rescue_excursion: f64,
    /// Scenarios in which a rescued adversary needed the grace ([`GRACE_CELLS`]).
    #[serde(default)]
    pub graced: usize,
    /// Scenarios in which a rescued adversary went on beyond its satisfaction tube.
    #[serde(default)]
    pub beyond: usize,
    /// Scenarios in which a rescued adversary left the scene off the grid.
    #[serde(default)]
    pub off_grid: usize,
    /// Minimum distance of an adversary–lower pair over the scenarios.
    pub min_distance: Option<f64>,
    pub min_pair: Option<(String, String, usize)>,
    pub violations: Vec<Violation>,
}

pub fn summarize(
    vehicles: &[JointVehicle],
    scenarios: &[AdversarialScenario],
    clearance: f64,
    seed: u64,
) -> AdversarialSummary {
    let footprint = |n: &str| vehicles.iter().find(|v| v.name == n).map_or(0.0, |v| v.footprint);
    let mut s = AdversarialSummary {
        seed,
        scenarios: scenarios.len(),
        trapped: scenarios.iter().filter(|s| !s.trapped.is_empty()).count(),
        rescued: scenarios.iter().filter(|s| !s.rescued.is_empty()).count(),
        rescue_excursion: scenarios
            .iter()
            .flat_map(|s| s.rescued.iter().map(|r| r.excursion))
            .fold(0.0, f64::max),
        graced: scenarios.iter().filter(|s| s.rescued.iter().any(|r| r.graced)).count(),
        beyond: scenarios.iter().filter(|s| s.rescued.iter().any(|r| r.beyond)).count(),
        off_grid: scenarios.iter().filter(|s| s.rescued.iter().any(|r| r.off_grid)).count(),
        min_distance: None,
        min_pair: None,
        violations: Vec::new(),
    };
    for sc in scenarios {
        for p in &sc.pairs {
            let Some(d) = p.min_distance else { continue };
            if s.min_distance.is_none_or(|m| d < m) {
                s.min_distance = Some(d);
                s.min_pair = Some((p.a.clone(), p.b.clone(), sc.index));
            }
            if !p.separated {
                s.violations.push(Violation {
                    scenario: sc.index,
                    seed,
                    higher: p.a.clone(),
                    lower: p.b.clone(),
                    distance: d,
                    required: clearance + footprint(&p.a) + footprint(&p.b),
                    at: p.at.unwrap_or(0.0),
                });
            }
        }
    }
    s
}
