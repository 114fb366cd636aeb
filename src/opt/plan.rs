//! The plan: the ordered runtime operations that compute every vehicle's satisfaction set and
//! corridor, in priority order (`docs/src/semantics.md`, "The runtime").
//!
//! Each step computes the value function of one TLT node (the step's `node`, which is also the
//! name of its result); its operands are nodes computed by earlier steps, of this vehicle or of
//! a higher-priority one. Within a vehicle the steps come in phases:
//! 1. `sets`: evaluate set leaves as implicit surfaces, and set operations over them;
//! 2. `offline`: danger-free tubes (cacheable, with their content hash) and set operations
//!    over them;
//! 3. `danger`: the danger set from the higher-priority vehicles' corridors (projected onto
//!    the position plane, pointwise minimum, inflated by the clearance), and set operations
//!    over it;
//! 4. `online`: tubes that depend on a danger set (the online segments over `[0, t_b]`);
//! 5. `corridor`: the forward tube from the entry set inside the departure window, the
//!    backward tube to the exit inside the arrival window, their intersection.
//!
//! The plan is self-contained: it carries the models with their grids, every set expression,
//! the horizon and the clearance, so the runtime needs nothing else. It is deterministic: it
//! is built from the arena order and the priority order only.

use super::hash::{CACHE_FORMAT_VERSION, SCHEME_PLACEHOLDER, content_hash};
use crate::check::hir::{ModelId, SetId, VehicleId};
use crate::model::{GridSpec, Model, SetExpr, TimeSpec};
use crate::source::Span;
use crate::tlt::ir::{Approx, NodeId, NodeKind, Origin, TimeVariance, Tlt, TubeWindow};
use serde::Serialize;
use std::fmt::Write as _;

#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    pub cache_format_version: u32,
    /// The scheme id used in the hashes (the runtime substitutes its own).
    pub scheme: String,
    pub time: TimeSpec,
    pub samples: usize,
    /// Metres added around higher-priority corridors when building danger sets.
    pub clearance: f64,
    /// Every model a vehicle uses, with its grid.
    pub models: Vec<PlanModel>,
    /// Highest priority first.
    pub vehicles: Vec<VehiclePlan>,
}

#[derive(Clone, Debug, Serialize)]
pub struct PlanModel {
    pub id: ModelId,
    pub model: Model,
    pub grid: GridSpec,
    /// Where the model and its grid are written (for runtime errors; not part of the plan's
    /// content, so not serialized).
    #[serde(skip)]
    pub source: ModelSource,
}

/// The source of a model: its declaration, its grid and each state's equation.
#[derive(Clone, Debug, Default)]
pub struct ModelSource {
    pub decl: Option<Span>,
    pub grid: Option<Span>,
    /// In state order (empty when unknown).
    pub equations: Vec<Span>,
}

/// The source of a vehicle: its declaration, its `spec` and its model with arguments.
#[derive(Clone, Copy, Debug, Default)]
pub struct VehicleSource {
    pub decl: Option<Span>,
    pub spec: Option<Span>,
    pub model: Option<Span>,
}

#[derive(Clone, Debug, Serialize)]
pub struct VehiclePlan {
    pub name: String,
    pub vehicle: VehicleId,
    /// 1 = highest.
    pub priority: usize,
    pub model: ModelId,
    /// The node whose value is the satisfaction set, and its tags.
    pub satisfaction: NodeId,
    pub approx: Approx,
    pub time: TimeVariance,
    /// Summary of how the satisfaction set is computed.
    pub tube: TubeSummary,
    pub corridor: NodeId,
    /// The entry set (the verdict: feasible iff the satisfaction set meets it inside the
    /// departure window) and the exit.
    pub entry: NodeId,
    pub exit: NodeId,
    pub departure: TubeWindow,
    pub arrival: TubeWindow,
    /// Lower-priority vehicles whose danger sets use this vehicle's corridor.
    pub corridor_used_by: Vec<String>,
    /// Nodes this vehicle uses that an earlier vehicle's steps compute.
    pub reuses: Vec<NodeId>,
    pub steps: Vec<Step>,
    /// Where the vehicle is written (for runtime errors; not serialized).
    #[serde(skip)]
    pub source: VehicleSource,
}

/// How a vehicle's satisfaction set is computed.
#[derive(Clone, Debug, Serialize)]
pub struct TubeSummary {
    /// `reach` (one tube, offline only), `offline+online` (a split tube), or the root's
    /// operator when the specification is not a single tube.
    pub kind: String,
    pub node: NodeId,
    pub approx: Approx,
    pub offline: Option<OfflineRef>,
    pub online: Option<OnlineRef>,
}

#[derive(Clone, Debug, Serialize)]
pub struct OfflineRef {
    pub node: NodeId,
    pub hash: String,
    /// Other vehicles whose plans use this same offline tube.
    pub shared_with: SharedWith,
}

/// The other vehicles whose plans use one offline tube: every user of the tube (one list per
/// tube, shared by all its users' plans) less this vehicle. A tube shared by `n` vehicles
/// costs one list of `n` names, not `n` lists of `n - 1` (issue 31: 6,000 vehicles of one
/// kind took 2 GB). It reads and serializes as the list of the others' names, in vehicle order.
#[derive(Clone, Default)]
pub struct SharedWith {
    all: std::sync::Arc<[String]>,
    /// The index in `all` of the vehicle whose plan this is (absent when it is not a user).
    skip: Option<usize>,
}

impl SharedWith {
    /// The names, in vehicle order.
    pub fn iter(&self) -> impl Iterator<Item = &str> + '_ {
        self.all.iter().enumerate().filter(|(k, _)| Some(*k) != self.skip).map(|(_, n)| n.as_str())
    }

    pub fn len(&self) -> usize {
        self.all.len() - usize::from(self.skip.is_some())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn to_vec(&self) -> Vec<String> {
        self.iter().map(str::to_string).collect()
    }

    pub fn join(&self, sep: &str) -> String {
        self.iter().collect::<Vec<_>>().join(sep)
    }
}

impl std::fmt::Debug for SharedWith {
    /// As the list of names (what a `Vec<String>` printed before).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl Serialize for SharedWith {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(self.iter())
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct OnlineRef {
    pub node: NodeId,
    pub danger_from: Vec<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    Sets,
    Offline,
    Danger,
    Online,
    Corridor,
}

/// One runtime operation. `node` names its result.
#[derive(Clone, Debug, Serialize)]
pub struct Step {
    pub node: NodeId,
    pub phase: Phase,
    #[serde(flatten)]
    pub op: Op,
    /// The source of the TLT node this step computes (for runtime errors; not serialized).
    #[serde(skip)]
    pub origin: Origin,
}

#[derive(Clone, Debug, Serialize)]
#[serde(tag = "op", rename_all = "kebab-case")]
pub enum Op {
    /// Evaluate a set leaf as an implicit surface on the model's grid.
    EvalSet {
        model: ModelId,
        set: Option<SetId>,
        name: String,
        expr: SetExpr,
    },
    Complement {
        of: NodeId,
    },
    Intersection {
        of: Vec<NodeId>,
    },
    Union {
        of: Vec<NodeId>,
    },
    /// A danger-free tube over the whole horizon: load from the cache under `hash`, or
    /// compute and store. `tube` is `reach` (`target` given) or `rci`.
    OfflineTube {
        tube: String,
        target: Option<NodeId>,
        constraint: NodeId,
        window: TubeWindow,
        hash: String,
    },
    /// The danger set from these vehicles' corridors.
    Danger {
        from: Vec<String>,
        vehicles: Vec<VehicleId>,
        corridors: Vec<NodeId>,
        clearance: f64,
        /// This vehicle's footprint radius (metres).
        footprint: f64,
        /// The footprint radius of each vehicle in `vehicles` (metres).
        footprints: Vec<f64>,
    },
    /// A tube that depends on a danger set, computed over the whole horizon (not split).
    Tube {
        tube: String,
        target: Option<NodeId>,
        constraint: NodeId,
        window: TubeWindow,
    },
    /// The online segment: `R(target; constraint)` over `[0, t_b]` with terminal value the
    /// offline tube's value at `t_b`; for `t > t_b` the value is the offline one.
    OnlineTube {
        offline: NodeId,
        target: NodeId,
        constraint: NodeId,
        danger_from: Vec<String>,
        t_b: String,
    },
    /// Forward tube from `source` released inside `window`, staying in `constraint`.
    ForwardTube {
        source: NodeId,
        constraint: NodeId,
        window: TubeWindow,
    },
    /// A vehicle's corridor from its forward and backward tubes, evaluated cell-wise (a grid
    /// cell belongs to it when both tubes may be `≤ 0` in it).
    Corridor {
        forward: NodeId,
        backward: NodeId,
    },
    /// Backward tube to `target` inside `window`, staying in `constraint` (corridor half).
    BackwardTube {
        target: NodeId,
        constraint: NodeId,
        window: TubeWindow,
    },
}

/// The rule for `t_b` the runtime applies.
pub const TB_RULE: &str = "one output sample past the last sample at which the offline tube meets the danger set (0 when they never meet)";

impl Plan {
    /// The plan of an (optimized) TLT.
    pub fn build(tlt: &Tlt) -> Plan {
        let n = tlt.nodes.len();
        // Every step below costs the size of one vehicle's subtree, never the whole arena or
        // the vehicle count, so a plan of many vehicles builds in time linear in its size.
        let mut order: Vec<VehicleId> = tlt.priority.clone();
        let mut in_order = vec![false; tlt.vehicles.len()];
        for v in &order {
            if let Some(f) = in_order.get_mut(v.0 as usize) {
                *f = true;
            }
        }
        for v in 0..tlt.vehicles.len() as u32 {
            if !in_order[v as usize] {
                order.push(VehicleId(v));
            }
        }
        // Per-node facts.
        let has_danger = tlt.danger_flags();
        let owners = tlt.owners();
        let names =
            |vs: &[VehicleId]| -> Vec<String> { vs.iter().map(|v| tlt.vehicle(*v).name.clone()).collect() };
        // For each vehicle, the lower vehicles whose satisfaction set or corridor reads its
        // corridor (through a danger set), in plan order.
        let mut corridor_users: Vec<Vec<String>> = vec![Vec::new(); tlt.vehicles.len()];
        for &lower in &order {
            let t = tlt.vehicle(lower);
            let mut from = tlt.danger_vehicles(t.satisfaction);
            from.extend(tlt.danger_vehicles(t.corridor));
            from.sort_unstable();
            from.dedup();
            for h in from {
                if let Some(u) = corridor_users.get_mut(h.0 as usize) {
                    u.push(t.name.clone());
                }
            }
        }
        let mut emitted = vec![false; n];
        let mut tube_facts: Vec<Option<(std::sync::Arc<[String]>, String)>> = vec![None; n];
        let mut vehicles = Vec::new();
        for (rank, &v) in order.iter().enumerate() {
            let tree = tlt.vehicle(v);
            let in_sat = tlt.reachable(&[tree.satisfaction, tree.entry, tree.exit]);
            let all = tlt.reachable(&[tree.satisfaction, tree.corridor, tree.entry, tree.exit]);
            let phase = |i: usize| {
                let node = &tlt.nodes[i];
                if in_sat.binary_search(&NodeId(i as u32)).is_err() && node.temporal {
                    Phase::Corridor
                } else if !node.temporal {
                    if has_danger[i] { Phase::Danger } else { Phase::Sets }
                } else if has_danger[i] {
                    Phase::Online
                } else {
                    Phase::Offline
                }
            };
            let mut ids: Vec<usize> = all.iter().map(|i| i.index()).filter(|&i| !emitted[i]).collect();
            ids.sort_by_key(|&i| (phase(i), i));
            let reuses: Vec<NodeId> = all.iter().copied().filter(|i| emitted[i.index()]).collect();
            let mut steps = Vec::new();
            for i in ids {
                emitted[i] = true;
                let id = NodeId(i as u32);
                let node = &tlt.nodes[i];
                let ph = phase(i);
                let tube_name =
                    |k: &NodeKind| if matches!(k, NodeKind::Rci { .. }) { "rci" } else { "reach" };
                let op = match &node.kind {
                    NodeKind::Set(l) => Op::EvalSet {
                        model: node.model,
                        set: l.set,
                        name: l.name.clone(),
                        expr: l.expr.clone(),
                    },
                    NodeKind::Danger { vehicles } => Op::Danger {
                        from: names(vehicles),
                        vehicles: vehicles.clone(),
                        corridors: vehicles.iter().map(|h| tlt.vehicle(*h).corridor).collect(),
                        clearance: tlt.clearance,
                        footprint: tree.footprint,
                        footprints: vehicles.iter().map(|h| tlt.vehicle(*h).footprint).collect(),
                    },
                    NodeKind::Corridor { forward, backward } => {
                        Op::Corridor { forward: *forward, backward: *backward }
                    }
                    NodeKind::Complement { of } => Op::Complement { of: *of },
                    NodeKind::Intersection { of } => Op::Intersection { of: of.clone() },
                    NodeKind::Union { of } => Op::Union { of: of.clone() },
                    k @ (NodeKind::Reach { constraint, window, .. }
                    | NodeKind::Rci { constraint, window }) => {
                        let target = match k {
                            NodeKind::Reach { target, .. } => Some(*target),
                            _ => None,
                        };
                        match ph {
                            Phase::Offline => Op::OfflineTube {
                                tube: tube_name(k).into(),
                                target,
                                constraint: *constraint,
                                window: *window,
                                hash: content_hash(tlt, id, SCHEME_PLACEHOLDER),
                            },
                            Phase::Corridor if target.is_some() => Op::BackwardTube {
                                target: target.unwrap_or(id),
                                constraint: *constraint,
                                window: *window,
                            },
                            _ => Op::Tube {
                                tube: tube_name(k).into(),
                                target,
                                constraint: *constraint,
                                window: *window,
                            },
                        }
                    }
                    NodeKind::Forward { source, constraint, window } => {
                        Op::ForwardTube { source: *source, constraint: *constraint, window: *window }
                    }
                    NodeKind::Online { offline, target, constraint, danger } => Op::OnlineTube {
                        offline: *offline,
                        target: *target,
                        constraint: *constraint,
                        danger_from: names(danger),
                        t_b: TB_RULE.into(),
                    },
                };
                steps.push(Step { node: id, phase: ph, op, origin: node.origin });
            }
            let sat = tlt.node(tree.satisfaction);
            // The users' names and the hash of an offline tube, made once per tube (the
            // users of one tube share them; building them per vehicle was quadratic).
            let mut offline_ref = |off: NodeId| {
                let users = &owners[off.index()];
                let (all, hash) = tube_facts[off.index()]
                    .get_or_insert_with(|| {
                        let all: std::sync::Arc<[String]> =
                            users.iter().map(|o| tlt.vehicle(*o).name.clone()).collect();
                        (all, content_hash(tlt, off, SCHEME_PLACEHOLDER))
                    })
                    .clone();
                // `owners` lists each user once, sorted.
                OfflineRef {
                    node: off,
                    hash,
                    shared_with: SharedWith { all, skip: users.binary_search(&v).ok() },
                }
            };
            let tube = match &sat.kind {
                NodeKind::Online { offline, danger, .. } => TubeSummary {
                    kind: "offline+online".into(),
                    node: tree.satisfaction,
                    approx: sat.approx,
                    offline: Some(offline_ref(*offline)),
                    online: Some(OnlineRef { node: tree.satisfaction, danger_from: names(danger) }),
                },
                NodeKind::Reach { .. } if !has_danger[tree.satisfaction.index()] => TubeSummary {
                    kind: "reach".into(),
                    node: tree.satisfaction,
                    approx: sat.approx,
                    offline: Some(offline_ref(tree.satisfaction)),
                    online: None,
                },
                k => TubeSummary {
                    kind: k.op_name().into(),
                    node: tree.satisfaction,
                    approx: sat.approx,
                    offline: None,
                    online: None,
                },
            };
            let corridor_used_by = std::mem::take(&mut corridor_users[v.0 as usize]);
            vehicles.push(VehiclePlan {
                name: tree.name.clone(),
                vehicle: v,
                priority: rank + 1,
                model: tree.model,
                satisfaction: tree.satisfaction,
                approx: sat.approx,
                time: sat.time,
                tube,
                corridor: tree.corridor,
                entry: tree.entry,
                exit: tree.exit,
                departure: tree.departure,
                arrival: tree.arrival,
                corridor_used_by,
                reuses,
                steps,
                source: VehicleSource {
                    decl: Some(tree.span),
                    spec: Some(tree.spec_span),
                    model: Some(tree.model_span),
                },
            });
        }
        let mut model_ids: Vec<ModelId> = tlt.vehicles.iter().map(|v| v.model).collect();
        model_ids.sort_unstable();
        model_ids.dedup();
        let models = model_ids
            .into_iter()
            .map(|id| {
                let d = &tlt.models[id.0 as usize];
                PlanModel {
                    id,
                    model: d.model.clone(),
                    grid: d.grid.clone(),
                    source: ModelSource {
                        decl: Some(d.span),
                        grid: Some(d.grid_head),
                        equations: d.equations.clone(),
                    },
                }
            })
            .collect();
        Plan {
            cache_format_version: CACHE_FORMAT_VERSION,
            scheme: SCHEME_PLACEHOLDER.into(),
            time: tlt.time.clone(),
            samples: tlt.time.num_samples(),
            clearance: tlt.clearance,
            models,
            vehicles,
        }
    }

    pub fn vehicle(&self, name: &str) -> Option<&VehiclePlan> {
        self.vehicles.iter().find(|v| v.name == name)
    }

    /// A stable text form, one line per step.
    pub fn text(&self, only: Option<&str>) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "plan (cache format {}, scheme {}, {} samples)",
            self.cache_format_version, self.scheme, self.samples
        );
        for v in self.vehicles.iter().filter(|v| only.is_none_or(|o| o == v.name)) {
            let tube = &v.tube;
            let _ = writeln!(
                out,
                "{} (priority {}): {} {} [{}]",
                v.name,
                v.priority,
                tube.kind,
                tube.node,
                tube.approx.as_str()
            );
            if let Some(o) = &tube.offline {
                let shared = if o.shared_with.is_empty() {
                    String::new()
                } else {
                    format!(" shared with {}", o.shared_with.join(", "))
                };
                let _ = writeln!(out, "  offline {} key {}{shared}", o.node, o.hash);
            }
            if let Some(o) = &tube.online {
                let _ = writeln!(out, "  online {} danger from {}", o.node, o.danger_from.join(", "));
            }
            if !v.reuses.is_empty() {
                let r: Vec<String> = v.reuses.iter().map(|r| r.to_string()).collect();
                let _ = writeln!(out, "  reuses {}", r.join(", "));
            }
            for s in &v.steps {
                let what = match &s.op {
                    Op::EvalSet { name, .. } => format!("eval-set {name}"),
                    Op::Complement { of } => format!("complement {of}"),
                    Op::Intersection { of } => format!("intersection {}", join(of)),
                    Op::Union { of } => format!("union {}", join(of)),
                    Op::OfflineTube { tube, target, constraint, hash, .. } => {
                        format!("offline-tube {tube}{} constraint {constraint} key {hash}", tgt(target))
                    }
                    Op::Danger { from, corridors, .. } => {
                        format!("danger from {} (corridors {})", from.join(", "), join(corridors))
                    }
                    Op::Tube { tube, target, constraint, .. } => {
                        format!("tube {tube}{} constraint {constraint}", tgt(target))
                    }
                    Op::OnlineTube { offline, target, constraint, danger_from, .. } => format!(
                        "online-tube target {target} constraint {constraint} seeded by {offline} at t_b, danger from {}",
                        danger_from.join(", ")
                    ),
                    Op::ForwardTube { source, constraint, .. } => {
                        format!("forward-tube source {source} constraint {constraint}")
                    }
                    Op::BackwardTube { target, constraint, .. } => {
                        format!("backward-tube target {target} constraint {constraint}")
                    }
                    Op::Corridor { forward, backward } => format!("corridor cells of {forward}, {backward}"),
                };
                let phase = serde_json::to_value(s.phase)
                    .ok()
                    .and_then(|p| p.as_str().map(String::from))
                    .unwrap_or_default();
                let _ = writeln!(out, "  {:<8} {} = {what}", phase, s.node);
            }
        }
        out
    }
}

fn join(ids: &[NodeId]) -> String {
    ids.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(", ")
}

fn tgt(t: &Option<NodeId>) -> String {
    t.map_or_else(String::new, |t| format!(" target {t}"))
}
