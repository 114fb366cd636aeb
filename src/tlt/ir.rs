//! The TLT arena: nodes with newtype ids, their tags, and the one place tags are computed.
//!
//! Every node lives in [`Tlt::nodes`] and refers to its children by [`NodeId`]. Children are
//! always created before their parents, so node ids are a topological order (the validator
//! checks it). Nodes are never mutated in place: a pass builds a new arena with
//! [`Tlt::rebuild`], which also drops nodes no root reaches, so printed ids stay dense.
//!
//! ## Semantics of a node
//! Every node denotes a *time-state set* `S ⊆ X × [0, T]` over one model's state space `X`:
//! the satisfaction set of the formula it came from (TLT construction, Gao et al., "Temporal
//! logic trees for model checking and control synthesis of uncertain discrete-time systems",
//! IEEE TAC 2022; the paper's §3 for the intersection specification).
//! - a set leaf is `{(z, t) | z ∈ expr}`; a danger leaf is the runtime's danger set `D` built
//!   from the corridors of the named higher-priority vehicles, inflated by the clearance, the
//!   footprints and the grid and sampling margins: tagged as its corridors are (over), never
//!   exact, so a danger set that could be an under-approximation is caught by the validator;
//! - complement, intersection and union are the set operations;
//! - `Reach { target: G, constraint: C }` is the HJ double-obstacle reach-avoid tube
//!   `R(G; C) = {(z, t) | ∃ u, τ ∈ [t, T] ∩ window: ξ(τ) ∈ G(τ), ξ(s) ∈ C(s) ∀ s ∈ [t, τ]}`
//!   (the constraint holds on the closed interval, as in the double-obstacle variational
//!   inequality of the guide's Semantics chapter, `docs/src/semantics.md`);
//! - `Rci { constraint: C }` is the robust control invariant tube: stay in `C` on the window;
//! - `Forward { source, constraint }` is the forward reachable tube from `source` (inside the
//!   window) staying in `constraint`; it is used only for corridors;
//! - `Corridor { forward, backward }` is the states of the trajectories a vehicle is admitted
//!   to drive (in both tubes), evaluated cell-wise: an over-approximation by construction;
//! - `Online { offline, target, constraint }` is `R(G; C)` recomputed over `[0, t_b]` with the
//!   terminal value `V_offline(t_b)` (paper §3, "Full Computation").
//!
//! ## Tags
//! [`Approx`] says how the computed set relates to the true satisfaction set of the formula,
//! [`TimeVariance`] whether the node's inputs depend on time. Both are *inferred* from the
//! node's kind and its children by [`Tlt::add`]; nobody sets them by hand, and the validator
//! recomputes them, so a pass cannot claim a better tag than the rules give.

use crate::check::hir::{Interval, ModelDef, ModelId, SetId, VehicleId, Window};
use crate::model::{SetExpr, TimeSpec};
use crate::source::Span;
use serde::Serialize;

/// Index into [`Tlt::nodes`]. Prints as `node-7`.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(transparent)]
pub struct NodeId(pub u32);

impl NodeId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl std::fmt::Debug for NodeId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "node-{}", self.0)
    }
}

impl std::fmt::Display for NodeId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "node-{}", self.0)
    }
}

/// How the computed set relates to the true satisfaction set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Approx {
    /// Equal (up to the grid).
    Exact,
    /// A subset: a "feasible" verdict is sound, "infeasible" may be pessimistic.
    Under,
    /// A superset: a "feasible" verdict would be unsound.
    Over,
    /// A mix of under- and over-approximations: no guarantee either way.
    None,
}

impl Approx {
    /// Complement swaps under and over.
    pub fn flip(self) -> Approx {
        match self {
            Approx::Under => Approx::Over,
            Approx::Over => Approx::Under,
            a => a,
        }
    }

    /// The tag of a monotone combination of two approximations: exact is neutral, equal
    /// directions stay, opposite directions (or no guarantee) give no guarantee.
    pub fn join(self, other: Approx) -> Approx {
        match (self, other) {
            (Approx::Exact, a) | (a, Approx::Exact) => a,
            (a, b) if a == b => a,
            _ => Approx::None,
        }
    }

    pub fn join_all(it: impl IntoIterator<Item = Approx>) -> Approx {
        it.into_iter().fold(Approx::Exact, Approx::join)
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Approx::Exact => "exact",
            Approx::Under => "under",
            Approx::Over => "over",
            Approx::None => "none",
        }
    }
}

/// Whether a node's inputs (its sets and windows) depend on time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeVariance {
    Invariant,
    Varying,
}

impl TimeVariance {
    pub fn join(self, other: TimeVariance) -> TimeVariance {
        if self == TimeVariance::Varying || other == TimeVariance::Varying {
            TimeVariance::Varying
        } else {
            TimeVariance::Invariant
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            TimeVariance::Invariant => "invariant",
            TimeVariance::Varying => "varying",
        }
    }
}

/// Where a node came from, so that runtime failures map back to source.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Origin {
    /// Written in the source at this span.
    Source(Span),
    /// Made by a pass from the node written at `from`.
    Derived { from: Span, pass: &'static str },
    /// No source at all.
    Synthetic,
}

impl Origin {
    pub fn span(self) -> Option<Span> {
        match self {
            Origin::Source(s) | Origin::Derived { from: s, .. } => Some(s),
            Origin::Synthetic => None,
        }
    }

    /// The origin of a node that `pass` makes out of a node with origin `self`.
    pub fn derived(self, pass: &'static str) -> Origin {
        match self.span() {
            Some(from) => Origin::Derived { from, pass },
            None => Origin::Synthetic,
        }
    }
}

/// The times at which a tube's target (or invariance, or source) applies, in seconds from the
/// start of the horizon.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum TubeWindow {
    /// The whole horizon `[0, T]`.
    Horizon,
    /// `[lo, hi]` (a bounded temporal operator).
    Within { lo: f64, hi: f64 },
    /// Within `width` seconds of the earliest feasible sample, at least `min_samples` long
    /// (a vehicle's departure or arrival window; resolved by the runtime).
    WithinEarliest { width: f64, min_samples: u32 },
}

impl TubeWindow {
    pub fn is_horizon(self) -> bool {
        self == TubeWindow::Horizon
    }

    pub fn from_interval(i: Option<Interval>) -> TubeWindow {
        match i {
            None => TubeWindow::Horizon,
            Some(Interval { lo, hi }) => TubeWindow::Within { lo, hi },
        }
    }

    pub fn from_window(w: Window) -> TubeWindow {
        match w {
            Window::Explicit(Interval { lo, hi }) => TubeWindow::Within { lo, hi },
            Window::WithinEarliest { width, min_samples } => {
                TubeWindow::WithinEarliest { width, min_samples }
            }
        }
    }
}

/// A set leaf: an implicit-surface expression over one model's state.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SetLeaf {
    /// The HIR set it came from (`None` for `true`/`false` and sets a pass made).
    pub set: Option<SetId>,
    /// Display name (`exit1`, `lane(north)`, `true`).
    pub name: String,
    pub expr: SetExpr,
}

/// What a node computes. Children are [`NodeId`]s created before the node.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "op", rename_all = "kebab-case")]
pub enum NodeKind {
    Set(SetLeaf),
    /// The danger set of these higher-priority vehicles (union of their corridors, inflated by
    /// the clearance, computed by the runtime).
    Danger {
        vehicles: Vec<VehicleId>,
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
    /// `R(G; C)`: reach `target` inside `window` while staying in `constraint`.
    Reach {
        target: NodeId,
        constraint: NodeId,
        window: TubeWindow,
    },
    /// `RCI(C)`: stay in `constraint` throughout `window`.
    Rci {
        constraint: NodeId,
        window: TubeWindow,
    },
    /// Forward tube from `source` (released inside `window`) staying in `constraint`.
    Forward {
        source: NodeId,
        constraint: NodeId,
        window: TubeWindow,
    },
    /// A vehicle's corridor: the states of every trajectory it is admitted to drive, i.e. in
    /// both its `forward` tube (from the entry, released inside the departure window) and its
    /// `backward` tube (to the exit inside the arrival window), both inside its *computed*
    /// satisfaction set. The runtime evaluates it cell-wise: a grid cell belongs to it when
    /// both tubes may be `≤ 0` somewhere in the cell (a corner value `≤ 0`), so a corridor
    /// thinner than a cell is kept, never lost between nodes.
    Corridor {
        forward: NodeId,
        backward: NodeId,
    },
    /// The online segment of a split tube: `R(target; constraint)` over `[0, t_b]`, seeded at
    /// `t_b` with the value of `offline` (a danger-free `Reach`). `t_b` is one sample past the
    /// last time the offline tube overlaps the danger set; the runtime computes it.
    Online {
        offline: NodeId,
        target: NodeId,
        constraint: NodeId,
        danger: Vec<VehicleId>,
    },
}

impl NodeKind {
    /// Children in a fixed order (the order they are printed and hashed in).
    pub fn children(&self) -> Vec<NodeId> {
        match self {
            NodeKind::Set(_) | NodeKind::Danger { .. } => Vec::new(),
            NodeKind::Complement { of } => vec![*of],
            NodeKind::Intersection { of } | NodeKind::Union { of } => of.clone(),
            NodeKind::Reach { target, constraint, .. } => vec![*target, *constraint],
            NodeKind::Rci { constraint, .. } => vec![*constraint],
            NodeKind::Forward { source, constraint, .. } => vec![*source, *constraint],
            NodeKind::Corridor { forward, backward } => vec![*forward, *backward],
            NodeKind::Online { offline, target, constraint, .. } => vec![*offline, *target, *constraint],
        }
    }

    /// The same kind with every child id mapped through `f`.
    pub fn map_children(&self, mut f: impl FnMut(NodeId) -> NodeId) -> NodeKind {
        match self {
            NodeKind::Set(_) | NodeKind::Danger { .. } => self.clone(),
            NodeKind::Complement { of } => NodeKind::Complement { of: f(*of) },
            NodeKind::Intersection { of } => {
                NodeKind::Intersection { of: of.iter().map(|&c| f(c)).collect() }
            }
            NodeKind::Union { of } => NodeKind::Union { of: of.iter().map(|&c| f(c)).collect() },
            NodeKind::Reach { target, constraint, window } => {
                NodeKind::Reach { target: f(*target), constraint: f(*constraint), window: *window }
            }
            NodeKind::Rci { constraint, window } => {
                NodeKind::Rci { constraint: f(*constraint), window: *window }
            }
            NodeKind::Forward { source, constraint, window } => {
                NodeKind::Forward { source: f(*source), constraint: f(*constraint), window: *window }
            }
            NodeKind::Corridor { forward, backward } => {
                NodeKind::Corridor { forward: f(*forward), backward: f(*backward) }
            }
            NodeKind::Online { offline, target, constraint, danger } => NodeKind::Online {
                offline: f(*offline),
                target: f(*target),
                constraint: f(*constraint),
                danger: danger.clone(),
            },
        }
    }

    /// Tubes are the temporal nodes (they need an HJ solve); leaves and set operations are not.
    pub fn is_tube(&self) -> bool {
        matches!(
            self,
            NodeKind::Reach { .. }
                | NodeKind::Rci { .. }
                | NodeKind::Forward { .. }
                | NodeKind::Online { .. }
        )
    }

    /// Short operator name used in text, DOT and diagnostics.
    pub fn op_name(&self) -> &'static str {
        match self {
            NodeKind::Set(_) => "set",
            NodeKind::Danger { .. } => "danger",
            NodeKind::Complement { .. } => "complement",
            NodeKind::Intersection { .. } => "intersection",
            NodeKind::Union { .. } => "union",
            NodeKind::Reach { .. } => "reach",
            NodeKind::Rci { .. } => "rci",
            NodeKind::Forward { .. } => "forward",
            NodeKind::Corridor { .. } => "corridor",
            NodeKind::Online { .. } => "online",
        }
    }

    /// The leaf's expression when this is a set leaf.
    pub fn as_set(&self) -> Option<&SetLeaf> {
        match self {
            NodeKind::Set(l) => Some(l),
            _ => None,
        }
    }

    pub fn is_full(&self) -> bool {
        matches!(self, NodeKind::Set(SetLeaf { expr: SetExpr::Full, .. }))
    }

    pub fn is_empty_set(&self) -> bool {
        matches!(self, NodeKind::Set(SetLeaf { expr: SetExpr::Empty, .. }))
    }
}

/// One node of the arena.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Node {
    pub kind: NodeKind,
    /// The model whose state space this node's set lives in.
    pub model: ModelId,
    pub approx: Approx,
    pub time: TimeVariance,
    /// Whether the node is or contains a tube (its satisfaction depends on the future).
    pub temporal: bool,
    pub origin: Origin,
}

/// One vehicle's roots in the arena.
#[derive(Clone, Debug, Serialize)]
pub struct VehicleTree {
    pub name: String,
    pub model: ModelId,
    /// The vehicle's satisfaction set (the lowered, then optimized, specification).
    pub satisfaction: NodeId,
    /// What lower-priority vehicles must avoid: the forward tube from the entry set inside the
    /// departure window intersected with the backward tube to the exit inside the arrival
    /// window, both inside the satisfaction set.
    pub corridor: NodeId,
    /// The entry set's leaf (the verdict checks it against the satisfaction set).
    pub entry: NodeId,
    /// The declared exit's leaf, and its HIR id (reaching it means leaving the scene).
    pub exit: NodeId,
    pub exit_set: SetId,
    pub departure: TubeWindow,
    pub arrival: TubeWindow,
    /// Footprint radius (metres): the disc around the reference point that covers the body.
    pub footprint: f64,
    /// The `vehicle` declaration and its specification.
    pub span: Span,
    pub spec_span: Span,
    /// The model with its arguments (not serialized: the IR's JSON is unchanged).
    #[serde(skip)]
    pub model_span: Span,
}

/// The Temporal Logic Tree of a whole scenario: one arena shared by every vehicle (so that
/// identical subtrees of different vehicles can be one node).
#[derive(Clone, Debug, Serialize)]
pub struct Tlt {
    pub nodes: Vec<Node>,
    /// Indexed by [`VehicleId`], in HIR order.
    pub vehicles: Vec<VehicleTree>,
    /// Highest priority first.
    pub priority: Vec<VehicleId>,
    /// Models by [`ModelId`] (HIR order; duplicates of an earlier model are never referenced).
    pub models: Vec<ModelDef>,
    pub time: TimeSpec,
    pub clearance: f64,
}

thread_local! {
    static VISITS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

fn count_visits(n: usize) {
    VISITS.with(|v| v.set(v.get().saturating_add(n as u64)));
}

/// Nodes touched by reachability queries ([`Tlt::reachable`], [`Tlt::reachable_from`]) on
/// this thread so far: an operation count, so that a test can tell linear work per vehicle
/// from work per vehicle in the size of the whole arena without timing anything.
pub fn reachability_visits() -> u64 {
    VISITS.with(std::cell::Cell::get)
}

impl Tlt {
    /// An arena with this scenario's metadata and no nodes or vehicles.
    pub fn empty_like(&self) -> Tlt {
        Tlt {
            nodes: Vec::new(),
            vehicles: Vec::new(),
            priority: self.priority.clone(),
            models: self.models.clone(),
            time: self.time.clone(),
            clearance: self.clearance,
        }
    }

    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.index()]
    }

    pub fn kind(&self, id: NodeId) -> &NodeKind {
        &self.nodes[id.index()].kind
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn vehicle(&self, id: VehicleId) -> &VehicleTree {
        &self.vehicles[id.0 as usize]
    }

    pub fn vehicle_by_name(&self, name: &str) -> Option<VehicleId> {
        self.vehicles.iter().position(|v| v.name == name).map(|i| VehicleId(i as u32))
    }

    /// Whether a model has disturbances (then a union of tubes is only an under-approximation:
    /// the controller cannot pick the branch before it sees the disturbance).
    pub fn has_disturbance(&self, model: ModelId) -> bool {
        self.models.get(model.0 as usize).is_some_and(|m| !m.model.disturbances.is_empty())
    }

    /// Append a node; its tags are inferred from its kind and children ([`Tlt::infer`]).
    pub fn add(&mut self, kind: NodeKind, model: ModelId, origin: Origin) -> NodeId {
        let (approx, time, temporal) = self.infer(&kind, model);
        let id = NodeId(self.nodes.len() as u32);
        self.nodes.push(Node { kind, model, approx, time, temporal, origin });
        id
    }

    /// Whether a tube's `constraint` makes it an over-approximation: the constraint is a
    /// temporal formula (staying inside another formula's satisfaction set pointwise does not
    /// mean that formula is satisfied along the trajectory). A union that holds the tube's own
    /// target (or the target itself) is harmless (`a U b` is `R(b; a ∪ b)`: once in `b` the
    /// tube has arrived).
    fn temporal_constraint(&self, constraint: NodeId, target: Option<NodeId>) -> bool {
        let c = self.node(constraint);
        if !c.temporal || Some(constraint) == target {
            return false;
        }
        // The target's own parts (folding may have flattened `a ∪ (b₁ ∪ b₂)`).
        let part_of_target = |k: NodeId| match target {
            Some(t) => k == t || matches!(self.kind(t), NodeKind::Union { of } if of.contains(&k)),
            None => false,
        };
        match &c.kind {
            NodeKind::Union { of } if target.is_some() => {
                of.iter().any(|&k| !part_of_target(k) && self.node(k).temporal)
            }
            _ => true,
        }
    }

    /// The sound tag rules. Returns (approximation, time variance, temporal).
    ///
    /// - leaves are exact and time-invariant; danger sets are exact (by definition) and varying;
    /// - complement swaps under and over;
    /// - intersection joins its children and is an over-approximation as soon as two children
    ///   are temporal (conflicting objectives / leaking corners);
    /// - union joins its children; with disturbances, a union of two temporal children is an
    ///   under-approximation (the branch must be chosen before the disturbance is seen);
    /// - tubes are monotone in their arguments, so they join their children; a temporal
    ///   constraint makes them over-approximate; a time window makes them time-varying;
    /// - joining under with over gives no guarantee ([`Approx::None`]).
    pub fn infer(&self, kind: &NodeKind, model: ModelId) -> (Approx, TimeVariance, bool) {
        let tag = |id: NodeId| self.node(id).approx;
        let var = |id: NodeId| self.node(id).time;
        let window_var = |w: &TubeWindow| {
            if w.is_horizon() { TimeVariance::Invariant } else { TimeVariance::Varying }
        };
        let vars = |ids: &[NodeId]| ids.iter().fold(TimeVariance::Invariant, |a, &c| a.join(var(c)));
        match kind {
            NodeKind::Set(_) => (Approx::Exact, TimeVariance::Invariant, false),
            // The danger set is built from the corridors it names (inflated, never shrunk), so
            // it over-approximates the higher vehicles' positions exactly when their corridors
            // over-approximate their admitted states. A vehicle not lowered yet (during
            // lowering or a rebuild) counts as its corridor's construction gives: over.
            NodeKind::Danger { vehicles } => {
                let corridor = |v: &VehicleId| {
                    self.vehicles
                        .get(v.0 as usize)
                        .filter(|t| t.corridor.index() < self.nodes.len())
                        .map_or(Approx::Over, |t| self.node(t.corridor).approx)
                };
                (
                    Approx::join_all(vehicles.iter().map(corridor).chain([Approx::Over])),
                    TimeVariance::Varying,
                    false,
                )
            }
            // Relative to the trajectories the vehicle is admitted to drive (inside its computed
            // satisfaction set, which its tubes' constraint is), the cell-wise corridor is an
            // over-approximation whatever its tubes' own tags, which compare them with the
            // *true* satisfaction set.
            NodeKind::Corridor { forward, backward } => {
                let endpoints = |id: NodeId| match self.kind(id) {
                    NodeKind::Forward { source, .. } => tag(*source),
                    NodeKind::Reach { target, .. } => tag(*target),
                    NodeKind::Set(_) => tag(id),
                    _ => Approx::None,
                };
                (
                    Approx::join_all([endpoints(*forward), endpoints(*backward), Approx::Over]),
                    TimeVariance::Varying,
                    true,
                )
            }
            NodeKind::Complement { of } => (tag(*of).flip(), var(*of), self.node(*of).temporal),
            NodeKind::Intersection { of } => {
                let mut a = Approx::join_all(of.iter().map(|&c| tag(c)));
                let n_temporal = of.iter().filter(|&&c| self.node(c).temporal).count();
                if n_temporal >= 2 {
                    a = a.join(Approx::Over);
                }
                (a, vars(of), n_temporal > 0)
            }
            NodeKind::Union { of } => {
                let mut a = Approx::join_all(of.iter().map(|&c| tag(c)));
                let n_temporal = of.iter().filter(|&&c| self.node(c).temporal).count();
                if n_temporal >= 2 && self.has_disturbance(model) {
                    a = a.join(Approx::Under);
                }
                (a, vars(of), n_temporal > 0)
            }
            NodeKind::Reach { target, constraint, window } => {
                let mut a = tag(*target).join(tag(*constraint));
                if self.temporal_constraint(*constraint, Some(*target)) {
                    a = a.join(Approx::Over);
                }
                (a, vars(&[*target, *constraint]).join(window_var(window)), true)
            }
            NodeKind::Rci { constraint, window } => {
                let mut a = tag(*constraint);
                if self.temporal_constraint(*constraint, None) {
                    a = a.join(Approx::Over);
                }
                (a, var(*constraint).join(window_var(window)), true)
            }
            NodeKind::Forward { source, constraint, window } => {
                let mut a = tag(*source).join(tag(*constraint));
                if self.temporal_constraint(*constraint, None) {
                    a = a.join(Approx::Over);
                }
                (a, vars(&[*source, *constraint]).join(window_var(window)), true)
            }
            NodeKind::Online { offline, target, constraint, .. } => {
                let mut a = Approx::join_all([tag(*offline), tag(*target), tag(*constraint)]);
                if self.temporal_constraint(*constraint, Some(*target)) {
                    a = a.join(Approx::Over);
                }
                (a, TimeVariance::Varying, true)
            }
        }
    }

    /// Each vehicle's 0-based rank in the priority order (`None` if the order misses it; the
    /// first place if it names it twice): O(1) lookups instead of a search of the order.
    pub fn ranks(&self) -> Vec<Option<usize>> {
        let mut ranks: Vec<Option<usize>> = vec![None; self.vehicles.len()];
        for (r, p) in self.priority.iter().enumerate() {
            if let Some(slot) = ranks.get_mut(p.0 as usize) {
                slot.get_or_insert(r);
            }
        }
        ranks
    }

    /// Every root: each vehicle's satisfaction set, corridor, entry and exit leaves.
    pub fn roots(&self) -> Vec<NodeId> {
        self.vehicles.iter().flat_map(|v| [v.satisfaction, v.corridor, v.entry, v.exit]).collect()
    }

    /// `reachable[i]`: whether node `i` is reachable from `roots`. Costs O(arena) for the
    /// answer alone: for one vehicle's subtree use [`Tlt::reachable`], whose cost is the size
    /// of the subtree (calling this once per vehicle makes a pass quadratic in vehicles).
    pub fn reachable_from(&self, roots: &[NodeId]) -> Vec<bool> {
        count_visits(self.nodes.len());
        let mut seen = vec![false; self.nodes.len()];
        for id in self.reachable(roots) {
            seen[id.index()] = true;
        }
        seen
    }

    /// The nodes reachable from `roots`, in id order; time and memory in the size of that
    /// subtree, not of the arena (children that do not exist are skipped).
    pub fn reachable(&self, roots: &[NodeId]) -> Vec<NodeId> {
        let n = self.nodes.len();
        let mut seen: std::collections::HashSet<NodeId> = std::collections::HashSet::new();
        let mut stack: Vec<NodeId> = roots.iter().copied().filter(|r| r.index() < n).collect();
        let mut out = Vec::new();
        while let Some(id) = stack.pop() {
            if !seen.insert(id) {
                continue;
            }
            out.push(id);
            self.for_each_child(id, |c| {
                if c.index() < n && !seen.contains(&c) {
                    stack.push(c);
                }
            });
        }
        count_visits(out.len());
        out.sort_unstable();
        out
    }

    /// `f` on each child of `id`, without allocating.
    fn for_each_child(&self, id: NodeId, mut f: impl FnMut(NodeId)) {
        match self.kind(id) {
            NodeKind::Set(_) | NodeKind::Danger { .. } => {}
            NodeKind::Complement { of } => f(*of),
            NodeKind::Intersection { of } | NodeKind::Union { of } => of.iter().for_each(|&c| f(c)),
            NodeKind::Reach { target, constraint, .. } => {
                f(*target);
                f(*constraint)
            }
            NodeKind::Rci { constraint, .. } => f(*constraint),
            NodeKind::Forward { source, constraint, .. } => {
                f(*source);
                f(*constraint)
            }
            NodeKind::Corridor { forward, backward } => {
                f(*forward);
                f(*backward)
            }
            NodeKind::Online { offline, target, constraint, .. } => {
                f(*offline);
                f(*target);
                f(*constraint)
            }
        }
    }

    /// Whether the subtree at `id` contains a danger leaf (cost: that subtree).
    pub fn contains_danger(&self, id: NodeId) -> bool {
        self.reachable(&[id]).into_iter().any(|i| matches!(self.kind(i), NodeKind::Danger { .. }))
    }

    /// For every node, whether its subtree contains a danger leaf: one pass over the arena
    /// (children precede parents, invariant 1 of [`super::validate`]; a child that does not
    /// precede its parent falls back to [`Tlt::contains_danger`]).
    pub fn danger_flags(&self) -> Vec<bool> {
        let mut flags = vec![false; self.nodes.len()];
        for i in 0..self.nodes.len() {
            let id = NodeId(i as u32);
            let mut f = matches!(self.kind(id), NodeKind::Danger { .. });
            let mut out_of_order = false;
            self.for_each_child(id, |c| {
                if c.index() < i {
                    f |= flags[c.index()];
                } else {
                    out_of_order = true;
                }
            });
            flags[i] = f || (out_of_order && self.contains_danger(id));
        }
        flags
    }

    /// The vehicles whose danger sets the subtree at `id` refers to, sorted, deduplicated
    /// (cost: that subtree).
    pub fn danger_vehicles(&self, id: NodeId) -> Vec<VehicleId> {
        let mut out = Vec::new();
        for i in self.reachable(&[id]) {
            if let NodeKind::Danger { vehicles } = self.kind(i) {
                out.extend(vehicles);
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// For every node, the vehicles whose roots reach it (sorted). Cost: the sum of the
    /// vehicles' subtree sizes, plus the arena once.
    pub fn owners(&self) -> Vec<Vec<VehicleId>> {
        let mut owners = vec![Vec::new(); self.nodes.len()];
        for (v, tree) in self.vehicles.iter().enumerate() {
            let roots = [tree.satisfaction, tree.corridor, tree.entry, tree.exit];
            for i in self.reachable(&roots) {
                owners[i.index()].push(VehicleId(v as u32));
            }
        }
        owners
    }

    /// Build a new arena from this one, bottom-up. For every node reachable from the roots, in
    /// id order, `f` gets the new arena, the old id, the old node and its kind with children
    /// already mapped to new ids, and returns the new id that stands for the old node (usually
    /// `new.add(kind, ..)`, or a rewrite). Vehicle roots are remapped. Unreachable nodes are
    /// dropped, so ids stay dense and printing stays deterministic.
    pub fn rebuild(&self, f: impl FnMut(&mut Tlt, NodeId, &Node, NodeKind) -> NodeId) -> Tlt {
        // `f` may add nodes it ends up not using; a second, plain copy drops them.
        self.rebuild_raw(f).rebuild_raw(|new, _, old, kind| new.add(kind, old.model, old.origin))
    }

    fn rebuild_raw(&self, mut f: impl FnMut(&mut Tlt, NodeId, &Node, NodeKind) -> NodeId) -> Tlt {
        let reachable = self.reachable_from(&self.roots());
        let mut new = self.empty_like();
        let mut map: Vec<Option<NodeId>> = vec![None; self.nodes.len()];
        for (i, node) in self.nodes.iter().enumerate() {
            if !reachable[i] {
                continue;
            }
            let kind =
                node.kind.map_children(|c| map[c.index()].expect("invariant: children precede parents"));
            map[i] = Some(f(&mut new, NodeId(i as u32), node, kind));
        }
        let m = |id: NodeId| map[id.index()].expect("invariant: roots are reachable");
        new.vehicles = self
            .vehicles
            .iter()
            .map(|v| VehicleTree {
                satisfaction: m(v.satisfaction),
                corridor: m(v.corridor),
                entry: m(v.entry),
                exit: m(v.exit),
                ..v.clone()
            })
            .collect();
        new
    }

    /// A copy with unreachable nodes dropped and tags recomputed.
    pub fn compact(&self) -> Tlt {
        self.rebuild(|new, _, old, kind| new.add(kind, old.model, old.origin))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_ids_print_like_prql_cids() {
        assert_eq!(format!("{:?}", NodeId(7)), "node-7");
        assert_eq!(NodeId(12).to_string(), "node-12");
        assert_eq!(serde_json::to_string(&NodeId(3)).unwrap(), "3");
    }

    #[test]
    fn join_is_a_lattice_with_exact_as_unit() {
        use Approx::*;
        for a in [Exact, Under, Over, None] {
            assert_eq!(Exact.join(a), a);
            assert_eq!(a.join(a), a);
            assert_eq!(a.join(None), None);
            assert_eq!(a.flip().flip(), a);
        }
        assert_eq!(Under.join(Over), None);
        assert_eq!(Under.flip(), Over);
        assert_eq!(Exact.flip(), Exact);
    }
}
