//! A vehicle's verdict, the reason an infeasible one is infeasible, and its report.
//!
//! The reasons are looked for in a fixed order ([`ReasonKind::ALL`]), and the first that holds is
//! reported, so that a user fixes the most basic problem first:
//!
//! 1. `grid`: the entry or the exit holds no grid node (nothing else can be decided then);
//! 2. `entry-outside-rules`: no grid node of the entry satisfies the `always` rules (the
//!    reason names the rules that exclude every node);
//! 3. `goal-unreachable`: even alone (the offline tube, no danger), the exit cannot be reached
//!    from the entry within the horizon;
//! 4. `blocked`: feasible alone inside the departure window, but not with the danger sets of
//!    the admitted higher-priority vehicles. Which vehicles block is found by re-running the
//!    online pass with each one's danger set left out in turn (the offline tube is at hand, so
//!    this costs one online pass per higher vehicle); the times and the x–y region are where the
//!    blockers' danger sets meet the vehicle's offline tube;
//! 5. `no-departure-window` / `no-arrival-window`: it can depart (arrive), but not inside its
//!    window: the reason gives the earliest feasible time; where alone it would arrive earlier
//!    than it can with the higher vehicles' danger sets, the arrival reason names them;
//! 6. `grid`: its corridor has a hole in time (a set a few cells wide eroded).
//!
//! Every reason other than `grid` also lists the resolution facts that may cause it (sets
//! under two cells wide, position cells wider than the clearance and footprints), so a user
//! knows when to refine the grid (`islc verify --refine` checks).

use super::error::VerifyError;
use super::exec::{Context, Nodes, VehicleState};
use super::field::Field;
use super::window::{self, SampleRange};
use crate::opt::plan::{Op, VehiclePlan};
use crate::results::{PassKind, PassReport, Reason, ReasonKind, ResultsWriter, VehicleReport, XyRegion};
use crate::tlt::ir::{NodeId, TubeWindow};
use ndarray::{Array2, Array3, Axis};
use rayon::prelude::*;
use std::sync::Arc;

impl Context<'_> {
    /// Verdict, report and outputs of one vehicle.
    pub(super) fn finish_vehicle(
        &self,
        nodes: &Nodes,
        v: &VehiclePlan,
        st: &mut VehicleState,
        writer: Option<&mut ResultsWriter>,
        road: &mut Option<Array2<f32>>,
        position: [usize; 2],
    ) -> Result<VehicleReport, VerifyError> {
        let shape = self.ctx(v.model).shape.clone();
        let sat = nodes.value(v, v.satisfaction)?;
        let entry = nodes.value(v, v.entry)?.sample(0, &shape);
        let entry = entry.as_slice().map(<[f32]>::to_vec).unwrap_or_else(|| entry.iter().copied().collect());
        let in_entry = entry.iter().filter(|&&e| e <= 0.0).count();
        let sat_counts = self.entry_counts(&sat, &entry, &shape);
        let mask: Vec<bool> = sat_counts.iter().map(|&c| c > 0).collect();
        let needs_arrival = v.steps.iter().any(|s| matches!(s.op, Op::BackwardTube { .. }));
        // The departure window by its rule over the satisfaction set, then narrowed to what the
        // vehicle may be told (the reservation contract): every reported sample has entry
        // states in its corridor (the corridor holds the states from which the arrival window
        // can still be met), so a vehicle that departs late inside the window it was given is
        // still inside what lower vehicles avoid. The entry states reported are the corridor's.
        let by_rule = window::resolve(v.departure, &mask, self.step);
        let (dep, counts) = match (by_rule, st.arrival) {
            (Some(w), Some(_)) if needs_arrival => {
                let corridor = nodes.value(v, v.corridor)?;
                let counts = self.entry_counts(&corridor, &entry, &shape);
                (window::narrow(v.departure, w, |k| counts[k] > 0), counts)
            }
            _ => (by_rule, sat_counts),
        };
        let frac = |c: usize| if in_entry == 0 { 0.0 } else { c as f64 / in_entry as f64 };
        // The largest fraction over the window (at its first sample a late-departing vehicle
        // may hold only a sliver of its entry set), and every sample's.
        let entry_fractions: Vec<[f64; 2]> = dep
            .map(|w| (w.first..=w.last).map(|k| [k as f64 * self.step, frac(counts[k])]).collect())
            .unwrap_or_default();
        let entry_fraction = match dep {
            Some(_) => entry_fractions.iter().map(|p| p[1]).fold(0.0, f64::max),
            None => counts.iter().map(|&c| frac(c)).fold(0.0, f64::max),
        };
        st.departure = dep;
        let exit_nodes = {
            let mut buf = vec![0f32; entry.len()];
            nodes.value(v, v.exit)?.nonempty_at(0, &shape, &mut buf)
        };
        let corridor_gap = match (dep, st.arrival, nodes.cells_xy.get(&v.corridor)) {
            (Some(_), Some(_), Some(c)) => {
                let live: Vec<bool> =
                    c.axis_iter(Axis(0)).map(|plane| plane.iter().any(|&x| x <= 0.0)).collect();
                time_gap(&live).map(|(a, b)| [a as f64 * self.step, b as f64 * self.step])
            }
            _ => None,
        };
        let facts = VerdictFacts {
            entry: self.set_name(v, v.entry),
            exit: self.set_name(v, v.exit),
            entry_nodes: in_entry > 0,
            exit_nodes,
            departure: dep.is_some(),
            arrival: !needs_arrival || st.arrival.is_some(),
            corridor_gap,
        };
        let mut reason = verdict_reason(&facts);
        if let Some(r) = &mut reason
            && r.kind != ReasonKind::Grid.as_str()
        {
            // The basic reasons first: the rules, the goal, blocking, the windows. A window that
            // its rule gives but that narrowing to the corridor emptied is its own reason (the
            // rules and the goal hold then, and the danger is already in the corridor).
            if let (Some(w), None) = (by_rule, dep) {
                *r = self.cut_by_arrival(&facts, w, st.arrival, &counts);
            } else if let Some(better) = self.explain(nodes, v, st, &facts, &entry, &shape, dep)? {
                *r = better;
            }
            r.grid = self.grid_suspects(v, st);
            if !r.grid.is_empty() {
                let shown: Vec<&str> = r.grid.iter().take(3).map(String::as_str).collect();
                let more = match r.grid.len().saturating_sub(3) {
                    0 => String::new(),
                    n => format!(" and {n} more"),
                };
                r.message.push_str(&format!(
                    "; the grid may be the cause ({}{more}): check with `--refine`",
                    shown.join("; ")
                ));
            }
        }
        let mut passes = std::mem::take(&mut st.passes);
        if st.corridor_ran {
            passes.push(PassReport {
                kind: PassKind::Corridor,
                seconds: st.corridor_seconds,
                cached: st.corridor_cached,
            });
        }
        if let Some(w) = writer {
            self.write_vehicle(nodes, v, st, &sat, w, road, position)?;
        }
        let feasible = reason.is_none();
        Ok(VehicleReport {
            name: v.name.clone(),
            feasible,
            admitted: feasible,
            verified_without: std::mem::take(&mut st.verified_without),
            margins: st.margins,
            reason,
            entry_fraction,
            entry_fractions,
            t_a: st.t_a,
            t_b: st.t_b,
            departure: dep.map(|w| w.seconds(self.step)),
            arrival: st.arrival.map(|w| w.seconds(self.step)),
            passes,
        })
    }

    /// `no-departure-window` for a vehicle whose rule gives the window `w` but whose corridor
    /// holds entry states (those that can still meet the arrival window) at no sample of it, or
    /// at too few in a row for the rule (`counts`: the corridor's entry nodes per sample).
    fn cut_by_arrival(
        &self,
        facts: &VerdictFacts,
        w: SampleRange,
        arrival: Option<SampleRange>,
        counts: &[usize],
    ) -> Reason {
        let [a, b] = w.seconds(self.step);
        let held: Vec<usize> = (w.first..=w.last).filter(|&k| counts[k] > 0).collect();
        let which = match (held.first(), held.last()) {
            (Some(&f), Some(&l)) => format!(
                "only at samples from {:.2} s to {:.2} s, fewer in a row than that rule needs",
                f as f64 * self.step,
                l as f64 * self.step
            ),
            _ => "at none of them".to_string(),
        };
        let arrival = match arrival {
            Some(x) => {
                let [c, d] = x.seconds(self.step);
                format!("inside its arrival window [{c:.2} s, {d:.2} s]")
            }
            None => "inside its arrival window".to_string(),
        };
        let mut r = Reason::new(
            ReasonKind::NoDepartureWindow,
            format!(
                "its departure rule gives [{a:.2} s, {b:.2} s], but its corridor (the states from which it can still \
                 reach `{}` {arrival}) holds states of its entry `{}` {which}",
                facts.exit, facts.entry,
            ),
        );
        r.times = Some([a, b]);
        r
    }

    /// Per sample: the number of entry nodes inside `field`.
    fn entry_counts(&self, field: &Field, entry: &[f32], shape: &[usize]) -> Vec<usize> {
        let mut buf = vec![0f32; entry.len()];
        (0..self.samples)
            .map(|k| {
                field.fill(k, shape, &mut buf);
                buf.par_iter().zip(entry.par_iter()).filter(|(s, e)| **s <= 0.0 && **e <= 0.0).count()
            })
            .collect()
    }

    /// The first reason of the order in the module doc that holds for an infeasible vehicle
    /// whose entry and exit hold grid nodes; `None` keeps the reason [`verdict_reason`] gave.
    #[allow(clippy::too_many_arguments)]
    fn explain(
        &self,
        nodes: &Nodes,
        v: &VehiclePlan,
        st: &mut VehicleState,
        facts: &VerdictFacts,
        entry: &[f32],
        shape: &[usize],
        dep: Option<SampleRange>,
    ) -> Result<Option<Reason>, VerifyError> {
        let horizon = (self.samples - 1) as f64 * self.step;
        // 2. The rules: no entry node satisfies the `always` constraint.
        if let Some(c) = rules_node(v) {
            let rules = nodes.value(v, c)?;
            if self.entry_counts(&rules, entry, shape)[0] == 0 {
                let excluding: Vec<String> = self
                    .conjuncts(v, c)
                    .into_iter()
                    .filter_map(|n| {
                        let f = nodes.value(v, n).ok()?;
                        (self.entry_counts(&f, entry, shape)[0] == 0)
                            .then(|| format!("`{}`", self.label(v, n)))
                    })
                    .collect();
                let which = if excluding.is_empty() {
                    format!("its `always` rules `{}` together", self.label(v, c))
                } else {
                    format!("{} (an `always` rule)", excluding.join(", "))
                };
                let mut r = Reason::new(
                    ReasonKind::EntryOutsideRules,
                    format!(
                        "no state of its entry `{}` obeys its rules: {which} excludes every one",
                        facts.entry
                    ),
                );
                r.region = self.xy_box(v, |i| entry[i] <= 0.0);
                return Ok(Some(r));
            }
        }
        // 3. Alone: the offline tube (no danger) against the entry.
        let alone = match v.tube.offline.as_ref() {
            Some(o) => Some(nodes.value(v, o.node)?),
            None => None,
        };
        let alone_mask: Option<Vec<bool>> =
            alone.as_ref().map(|f| self.entry_counts(f, entry, shape).iter().map(|&c| c > 0).collect());
        if let Some(m) = &alone_mask {
            let Some(last) = m.iter().rposition(|&x| x) else {
                return Ok(Some(Reason::new(
                    ReasonKind::GoalUnreachable,
                    format!(
                        "even alone, its exit `{}` cannot be reached from its entry `{}` within the {horizon} s horizon under its `always` rules",
                        facts.exit, facts.entry
                    ),
                )));
            };
            let need = horizon - last as f64 * self.step;
            let alone_dep = window::resolve(v.departure, m, self.step);
            // 4. Blocked: it could depart alone inside its window, but not with the danger.
            if dep.is_none() && alone_dep.is_some() && !st.danger_parts.is_empty() {
                return self.blocked(nodes, v, st, entry, shape, alone.as_ref(), need).map(Some);
            }
            // 5. The departure window: alone it cannot depart inside it.
            if dep.is_none() {
                let first = m.iter().position(|&x| x).unwrap_or(0);
                let mut r = Reason::new(
                    ReasonKind::NoDepartureWindow,
                    format!(
                        "even alone it can depart only from {:.2} s to {:.2} s (it needs {need:.2} s to reach `{}`), {}",
                        first as f64 * self.step,
                        last as f64 * self.step,
                        facts.exit,
                        window_text(v.departure)
                    ),
                );
                r.times = Some([first as f64 * self.step, last as f64 * self.step]);
                return Ok(Some(r));
            }
        }
        // 5. The arrival window: the earliest arrival is the first departure plus the shortest
        // time the offline tube needs (a lower bound: danger can only delay it).
        if !facts.arrival {
            let need = alone_mask
                .as_ref()
                .and_then(|m| m.iter().rposition(|&x| x))
                .map(|k| horizon - k as f64 * self.step);
            // With danger, the earliest sample at which the corridor may meet the exit.
            let corridor_earliest = st.arrive.iter().position(|&x| x).map(|k| k as f64 * self.step);
            let earliest = match (dep, need) {
                (Some(d), Some(n)) => Some(d.first as f64 * self.step + n),
                _ => corridor_earliest,
            };
            // Alone (the offline tube and the departure rule, no danger), the earliest arrival,
            // when it is inside the window and earlier than the corridor with danger allows: the
            // higher vehicles delay it, and the reason names them, so the user does not widen a
            // window that the reservations, not the rules, close.
            let window_end = match v.arrival {
                TubeWindow::Within { hi, .. } => hi,
                _ => horizon,
            };
            let delayed_alone = alone_mask
                .as_ref()
                .and_then(|m| {
                    Some(window::resolve(v.departure, m, self.step)?.first as f64 * self.step + need?)
                })
                .filter(|&a| {
                    !st.danger_parts.is_empty()
                        && a <= window_end + 1e-9
                        && corridor_earliest.is_none_or(|c| a < c - 1e-9)
                });
            let (message, vehicles) = match (delayed_alone, earliest) {
                (Some(alone_t), _) => {
                    let names: Vec<String> = st.danger_parts.iter().map(|p| p.0.clone()).collect();
                    let who = names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ");
                    // The forward tube stops at the sample that decides the arrival window, so
                    // without a sample there it says only that the window is missed.
                    let with = match corridor_earliest {
                        Some(c) => format!("its corridor meets the exit first at {c:.2} s"),
                        None => "its corridor does not meet the exit inside its arrival window".into(),
                    };
                    let message = format!(
                        "alone it could reach its exit `{}` at {alone_t:.2} s, but with the danger set{} of {who} {with}, {}",
                        facts.exit,
                        if names.len() == 1 { "" } else { "s" },
                        window_text(v.arrival)
                    );
                    (message, names)
                }
                (None, Some(t)) => (
                    format!(
                        "it can reach its exit `{}` at {t:.2} s at the earliest, {}",
                        facts.exit,
                        window_text(v.arrival)
                    ),
                    Vec::new(),
                ),
                (None, None) => (
                    format!(
                        "its corridor never reaches its exit `{}` within the horizon, {}",
                        facts.exit,
                        window_text(v.arrival)
                    ),
                    Vec::new(),
                ),
            };
            let mut r = Reason::new(ReasonKind::NoArrivalWindow, message);
            r.vehicles = vehicles;
            r.times = earliest.map(|t| [t, horizon]);
            return Ok(Some(r));
        }
        Ok(None)
    }

    /// A yes/no answer cached under `key` (a one-element entry); `None` when absent or unusable
    /// (then recomputed and stored again).
    fn cached_flag(&self, key: &str) -> Option<bool> {
        match self.opts.cache.as_ref()?.get(key) {
            Ok(crate::cache::CacheLookup::Hit(t)) if t.values.len() == 1 => {
                Some(t.values.iter().all(|&x| x > 0.5))
            }
            _ => None,
        }
    }

    /// Store a yes/no answer of the blocker search (best effort: a failed write only costs
    /// the next run the search).
    fn store_flag(&self, key: &str, flag: bool, vehicle: &str, without: &str) {
        if let Some(cache) = &self.opts.cache {
            let v = ndarray::arr1(&[if flag { 1.0f32 } else { 0.0 }]).into_dyn();
            let meta = serde_json::json!({ "kind": "blocker-search", "vehicle": vehicle, "without": without, "freed": flag });
            let _ = cache.put(key, &v.view(), &meta);
        }
    }

    /// `blocked`: which higher vehicles' danger sets remove every departure inside the window
    /// (each left out in turn; if no single one is enough, all of them together), when and where.
    #[allow(clippy::too_many_arguments)]
    fn blocked(
        &self,
        nodes: &Nodes,
        v: &VehiclePlan,
        st: &mut VehicleState,
        entry: &[f32],
        shape: &[usize],
        alone: Option<&Field>,
        need: f64,
    ) -> Result<Reason, VerifyError> {
        let parts = st.danger_parts.clone();
        let mut blockers: Vec<usize> = Vec::new();
        let explain = self.hooks.is_none_or(|h| h.explain());
        if let (true, Some(inputs), Some(c)) = (explain, st.online, rules_node(v)) {
            let off = nodes.value(v, inputs.offline)?.to_tube(self.samples, shape);
            let target = nodes.value(v, inputs.target)?;
            let rules = nodes.value(v, c)?;
            let position = self.position(v)?;
            // Each leave-one-out answer is cached beside the online segment it varies (with the
            // window and entry it reads): a second run of a refused vehicle solves nothing.
            let online_key = v
                .steps
                .iter()
                .find(|s| matches!(s.op, Op::OnlineTube { .. }))
                .and_then(|s| nodes.online_keys.get(&s.node));
            for i in 0..parts.len() {
                let key = online_key.map(|k| super::keys::blocker_key(k, &parts[i].0, &v.departure, entry));
                if let Some(freed) = key.as_deref().and_then(|k| self.cached_flag(k)) {
                    if freed {
                        blockers.push(i);
                    }
                    continue;
                }
                let rest: Vec<&Arc<Array3<f32>>> =
                    parts.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, p)| &p.1).collect();
                let freed = match rest.split_first() {
                    None => true,
                    Some((first, more)) => {
                        let mut d = (***first).clone();
                        for p in more {
                            ndarray::Zip::from(&mut d).and(&***p).for_each(|x, &y| *x = x.min(y));
                        }
                        let d = Arc::new(d);
                        let con = Field::intersection(vec![
                            rules.clone(),
                            Field::Xy { xy: d.clone(), axes: position }.complement(),
                        ]);
                        let sat = match self.online_pass(v, &off, &target, &con, &d)? {
                            Some(p) => Field::Tube(p.sat),
                            None => Field::Tube(off.clone()),
                        };
                        let mask: Vec<bool> =
                            self.entry_counts(&sat, entry, shape).iter().map(|&c| c > 0).collect();
                        window::resolve(v.departure, &mask, self.step).is_some()
                    }
                };
                if let Some(k) = &key {
                    self.store_flag(k, freed, &v.name, &parts[i].0);
                }
                if freed {
                    blockers.push(i);
                }
            }
        }
        let together = blockers.is_empty();
        if together {
            blockers = (0..parts.len()).collect();
        }
        let names: Vec<String> = blockers.iter().map(|&i| parts[i].0.clone()).collect();
        // When and where the blockers' danger sets meet the vehicle's way (its offline tube).
        let (times, region) = match alone {
            Some(a) => self.overlap(v, a, blockers.iter().map(|&i| &*parts[i].1))?,
            None => (None, None),
        };
        let who = names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ");
        let when = match times {
            Some([a, b]) => format!(" from {a:.2} s to {b:.2} s"),
            None => String::new(),
        };
        let where_ = match region {
            Some(r) => {
                format!(" in x ∈ [{:.2}, {:.2}] m, y ∈ [{:.2}, {:.2}] m", r.x[0], r.x[1], r.y[0], r.y[1])
            }
            None => String::new(),
        };
        let message = format!(
            "feasible alone (it needs {need:.2} s), but the danger set{} of {who}{} cover{} its way{when}{where_}, {}",
            if names.len() == 1 { "" } else { "s" },
            if together { " together" } else { "" },
            if names.len() == 1 { "s" } else { "" },
            window_text(v.departure),
        );
        let mut r = Reason::new(ReasonKind::Blocked, message);
        r.vehicles = names;
        r.times = times;
        r.region = region;
        Ok(r)
    }

    /// The samples (as times) and the x–y box where the danger sets meet the offline tube.
    fn overlap<'d>(
        &self,
        v: &VehiclePlan,
        alone: &Field,
        dangers: impl Iterator<Item = &'d Array3<f32>>,
    ) -> Result<(Option<[f64; 2]>, Option<XyRegion>), VerifyError> {
        let position = self.position(v)?;
        let shape = &self.ctx(v.model).shape;
        let off = alone.to_tube(self.samples, shape);
        let off_xy = crate::results::project_tube_xy(&off.view(), position);
        let (nx, ny) = (off_xy.shape()[1], off_xy.shape()[2]);
        let mut hit = Array3::from_elem((self.samples, nx, ny), false);
        for d in dangers {
            ndarray::Zip::from(&mut hit).and(&off_xy).and(d).for_each(|h, &o, &x| *h |= o.max(x) <= 0.0);
        }
        let ks: Vec<usize> =
            (0..self.samples).filter(|&k| hit.index_axis(Axis(0), k).iter().any(|&h| h)).collect();
        let times = match (ks.first(), ks.last()) {
            (Some(&a), Some(&b)) => Some([a as f64 * self.step, b as f64 * self.step]),
            _ => None,
        };
        let spec = &self.ctx(v.model).spec;
        let (ax, ay) = (&spec.axes[position[0]], &spec.axes[position[1]]);
        let mut region: Option<XyRegion> = None;
        for ((_, i, j), &h) in hit.indexed_iter() {
            if h {
                let (x, y) = (ax.coord(i), ay.coord(j));
                region = Some(match region {
                    None => XyRegion { x: [x, x], y: [y, y] },
                    Some(r) => {
                        XyRegion { x: [r.x[0].min(x), r.x[1].max(x)], y: [r.y[0].min(y), r.y[1].max(y)] }
                    }
                });
            }
        }
        Ok((times, region))
    }

    /// The x–y box of the grid nodes `inside` selects (flat row-major node indices).
    fn xy_box(&self, v: &VehiclePlan, inside: impl Fn(usize) -> bool) -> Option<XyRegion> {
        let ctx = self.ctx(v.model);
        let [px, py] = ctx.model.position?;
        let shape = &ctx.shape;
        let stride = |a: usize| shape[a + 1..].iter().product::<usize>();
        let (sx, sy) = (stride(px), stride(py));
        let (ax, ay) = (&ctx.spec.axes[px], &ctx.spec.axes[py]);
        let total: usize = shape.iter().product();
        let mut region: Option<XyRegion> = None;
        for i in (0..total).filter(|&i| inside(i)) {
            let (x, y) = (ax.coord((i / sx) % shape[px]), ay.coord((i / sy) % shape[py]));
            region = Some(match region {
                None => XyRegion { x: [x, x], y: [y, y] },
                Some(r) => XyRegion { x: [r.x[0].min(x), r.x[1].max(x)], y: [r.y[0].min(y), r.y[1].max(y)] },
            });
        }
        region
    }

    /// The operands of an intersection node (the conjuncts of an `always` rule); the node itself
    /// otherwise.
    fn conjuncts(&self, v: &VehiclePlan, n: NodeId) -> Vec<NodeId> {
        match self.step_of(v, n).map(|s| &s.op) {
            Some(Op::Intersection { of }) => of.iter().flat_map(|&m| self.conjuncts(v, m)).collect(),
            _ => vec![n],
        }
    }

    /// A set node as the user wrote it: set names joined by `and`, `or`, `not`.
    fn label(&self, v: &VehiclePlan, n: NodeId) -> String {
        let join = |of: &[NodeId], op: &str| {
            let parts: Vec<String> = of
                .iter()
                .map(|&m| {
                    let l = self.label(v, m);
                    if l.contains(' ') { format!("({l})") } else { l }
                })
                .collect();
            parts.join(op)
        };
        match self.step_of(v, n).map(|s| &s.op) {
            Some(Op::EvalSet { name, .. }) => name.clone(),
            Some(Op::Union { of }) => join(of, " or "),
            Some(Op::Intersection { of }) => join(of, " and "),
            Some(Op::Complement { of }) => format!("not {}", self.label(v, *of)),
            _ => n.to_string(),
        }
    }

    /// Resolution facts that may decide an infeasible verdict: the vehicle's sets under two
    /// cells wide on an axis (W0102, W0107) and position cells wider than the clearance and
    /// footprints it keeps (W0106).
    fn grid_suspects(&self, v: &VehiclePlan, st: &VehicleState) -> Vec<String> {
        let ctx = self.ctx(v.model);
        let mut narrow: Vec<(f64, String)> = Vec::new();
        for s in self.eval_sets_read(v) {
            if let Op::EvalSet { name, expr, .. } = &s.op
                && let Some((axis, _, cells)) = crate::check::lints::narrowest_axis(expr, &ctx.spec)
                && cells < 2.0 - 1e-9
            {
                let code = if cells < 1.0 - 1e-9 { "W0102" } else { "W0107" };
                let line = format!(
                    "`{name}` is {cells:.1} cells wide on `{}` ({code})",
                    ctx.model.states[axis].name
                );
                if !narrow.iter().any(|(_, l)| *l == line) {
                    narrow.push((cells, line));
                }
            }
        }
        // The narrowest first.
        narrow.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut out: Vec<String> = narrow.into_iter().map(|(_, l)| l).collect();
        if let Some(m) = st.margins
            && let Some([px, py]) = ctx.model.position
        {
            let h = ctx.spec.axes[px].spacing().max(ctx.spec.axes[py].spacing());
            let physical = m.clearance + m.footprints;
            if physical > 0.0 && h > physical * (1.0 + 1e-9) {
                out.push(format!(
                    "position cells of {h:.3} m are wider than the clearance and footprints, {physical:.3} m (W0106)"
                ));
            }
        }
        out
    }
}

/// The node of a vehicle's `always` rules: the constraint of its offline tube (or of its whole
/// tube when it has no online segment).
fn rules_node(v: &VehiclePlan) -> Option<NodeId> {
    v.steps.iter().find_map(|s| match &s.op {
        Op::OfflineTube { constraint, .. } | Op::Tube { constraint, .. } => Some(*constraint),
        _ => None,
    })
}

/// `outside its departure window [0.00 s, 1.00 s]`, or the rule's words.
fn window_text(w: TubeWindow) -> String {
    match w {
        TubeWindow::Horizon => "within the horizon".into(),
        TubeWindow::Within { lo, hi } => format!("and its window is [{lo:.2} s, {hi:.2} s]"),
        TubeWindow::WithinEarliest { width, min_samples } => {
            format!(
                "and its window needs {min_samples} consecutive feasible samples (within {width} s of the earliest)"
            )
        }
    }
}

/// What a verdict depends on.
pub(super) struct VerdictFacts {
    pub(super) entry: String,
    pub(super) exit: String,
    pub(super) entry_nodes: bool,
    pub(super) exit_nodes: bool,
    pub(super) departure: bool,
    pub(super) arrival: bool,
    /// The first run of samples at which the corridor is empty between samples at which it is
    /// not (seconds, inclusive).
    pub(super) corridor_gap: Option<[f64; 2]>,
}

/// The verdict: `None` (feasible) or a first reason the vehicle is infeasible (refined by
/// [`Context::explain`]). A vehicle is feasible only if its entry and exit hold grid nodes (a
/// goal with no node can be "reached" only through the boundary rule's extrapolation), it can
/// depart inside its departure window, and, when it has a corridor, it can arrive inside its
/// arrival window (a vehicle that cannot arrive has no corridor to reserve, so it cannot be
/// admitted), and its corridor has no hole in time.
pub(super) fn verdict_reason(f: &VerdictFacts) -> Option<Reason> {
    if !f.entry_nodes {
        return Some(Reason::new(
            ReasonKind::Grid,
            format!("its entry set `{}` holds no grid node: refine the grid or widen the set", f.entry),
        ));
    }
    if !f.exit_nodes {
        return Some(Reason::new(
            ReasonKind::Grid,
            format!(
                "its exit `{}` holds no grid node (outside the grid or thinner than a cell): the goal cannot be reached on this grid",
                f.exit
            ),
        ));
    }
    if !f.departure {
        return Some(Reason::new(
            ReasonKind::NoDepartureWindow,
            "its satisfaction set meets its entry set at no sample of its departure window",
        ));
    }
    if !f.arrival {
        return Some(Reason::new(
            ReasonKind::NoArrivalWindow,
            format!("it cannot reach its exit `{}` inside its arrival window", f.exit),
        ));
    }
    // A vehicle in the scene before and after a time is in the scene then: a corridor with a
    // hole in time has lost states to the scheme's dissipation (a set a few cells wide erodes),
    // and danger sets built from it would miss the vehicle. It is not admitted.
    if let Some([a, b]) = f.corridor_gap {
        let mut r = Reason::new(
            ReasonKind::Grid,
            format!(
                "its corridor has no grid cell from {a:.2} s to {b:.2} s, though it is in the scene before and after: \
                 the grid cannot represent it (a set it must stay in is only a few cells wide); refine the grid"
            ),
        );
        r.times = Some([a, b]);
        return Some(r);
    }
    None
}

/// The first run of `false` between two `true`s, as sample indices (inclusive).
pub(super) fn time_gap(live: &[bool]) -> Option<(usize, usize)> {
    let first = live.iter().position(|&x| x)?;
    let last = live.iter().rposition(|&x| x)?;
    let a = (first..=last).find(|&k| !live[k])?;
    let b = (a..=last).take_while(|&k| !live[k]).last()?;
    Some((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts() -> VerdictFacts {
        VerdictFacts {
            entry: "e".into(),
            exit: "x".into(),
            entry_nodes: true,
            exit_nodes: true,
            departure: true,
            arrival: true,
            corridor_gap: None,
        }
    }

    #[test]
    fn reasons_come_in_their_order() {
        assert_eq!(verdict_reason(&facts()), None);
        let r = verdict_reason(&VerdictFacts { entry_nodes: false, departure: false, ..facts() });
        assert_eq!(r.map(|r| r.kind), Some("grid".to_string()), "no entry node comes first");
        let r = verdict_reason(&VerdictFacts { departure: false, arrival: false, ..facts() });
        assert_eq!(r.map(|r| r.kind), Some("no-departure-window".to_string()));
        let r = verdict_reason(&VerdictFacts { arrival: false, corridor_gap: Some([1.0, 2.0]), ..facts() });
        assert_eq!(r.map(|r| r.kind), Some("no-arrival-window".to_string()));
        let r = verdict_reason(&VerdictFacts { corridor_gap: Some([1.0, 2.0]), ..facts() }).expect("a hole");
        assert_eq!((r.kind.as_str(), r.times), ("grid", Some([1.0, 2.0])));
    }

    #[test]
    fn a_hole_in_time_is_found_between_live_samples_only() {
        assert_eq!(time_gap(&[false, true, true, false]), None);
        assert_eq!(time_gap(&[true, false, false, true, false, true]), Some((1, 2)));
        assert_eq!(time_gap(&[]), None);
    }
}
