//! The typed HIR: the checker's output and the input of TLT lowering (`tlt::lower`).
//!
//! Everything is resolved: names are indices, parameterised sets are instantiated, units are
//! converted to SI, dynamics are split into `f + G u + H w`. Every item keeps the span of the
//! source it came from (stdlib items point into `<stdlib/...>` sources), so later stages can map
//! failures back to source. This type has no `Option` fields "filled in later".

use crate::model::{GridSpec, Model, SetExpr, TimeSpec};
use crate::source::Span;
use serde::Serialize;

/// Index into [`Hir::models`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct ModelId(pub u32);

/// Index into [`Hir::sets`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct SetId(pub u32);

/// Index into [`Hir::vehicles`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct VehicleId(pub u32);

/// A checked scenario: one `.isl` file and everything it uses.
#[derive(Clone, Debug, Serialize)]
pub struct Hir {
    /// Concrete models (one per distinct parameter binding that a vehicle uses).
    pub models: Vec<ModelDef>,
    /// Every set that a formula, entry or exit refers to, instantiated and in SI units.
    pub sets: Vec<SetDef>,
    pub vehicles: Vec<Vehicle>,
    /// Highest priority first. Names each vehicle exactly once.
    pub priority: Vec<VehicleId>,
    /// Geometric clearance added around higher-priority corridors (metres, ≥ 0).
    pub clearance: f64,
    /// The output sampling of every tube.
    pub time: TimeSpec,
    /// Span of the `priority` declaration (or of the first vehicle when there is none).
    pub priority_span: Span,
}

/// A model together with the grid its tubes are computed on.
#[derive(Clone, Debug, Serialize)]
pub struct ModelDef {
    pub model: Model,
    pub grid: GridSpec,
    /// The `model` declaration.
    pub span: Span,
    /// The `grid` declaration.
    pub grid_span: Span,
    /// The `grid` declaration's first line, `grid bicycle5d` (for labels; source positions
    /// only, so not serialized).
    #[serde(skip)]
    pub grid_head: Span,
    /// Each state's equation `x' = ...`, in state order (not serialized).
    #[serde(skip)]
    pub equations: Vec<Span>,
}

/// A named (or anonymous) set over one model's state.
#[derive(Clone, Debug, Serialize)]
pub struct SetDef {
    /// Display name: `exit1`, `lane(north)`, or the source text of an anonymous set.
    pub name: String,
    pub model: ModelId,
    pub expr: SetExpr,
    /// Where the set (or its instantiation) is written.
    pub span: Span,
}

/// A time window `[lo, hi]` in seconds, relative to the start of the horizon.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

/// When a vehicle departs from its entry set or arrives at its exit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum Window {
    /// An explicit interval of times.
    Explicit(Interval),
    /// Within `width` seconds of the earliest feasible sample, and at least `min_samples`
    /// output samples long (the paper's rule: 2.2 s, 5 samples).
    WithinEarliest { width: f64, min_samples: u32 },
}

#[derive(Clone, Debug, Serialize)]
pub struct Vehicle {
    pub name: String,
    pub model: ModelId,
    pub entry: SetId,
    pub departure: Window,
    /// The goal the vehicle leaves the scene through (an *exit*: once reached, the vehicle is
    /// gone, so `◇exit ∧ □c` needs only `c U exit`).
    pub exit: SetId,
    pub arrival: Window,
    pub spec: Formula,
    /// Radius (metres, ≥ 0) of the disc around the reference point that covers the vehicle's
    /// body (`footprint radius R;`, default 0: a point).
    pub footprint: f64,
    pub span: Span,
    /// The model with its arguments, `bicycle5d(wheelbase = 0.3 m)` (not serialized).
    #[serde(skip)]
    pub model_span: Span,
}

/// A checked LTL formula over one vehicle's model.
#[derive(Clone, Debug, Serialize)]
pub struct Formula {
    pub kind: FormulaKind,
    pub span: Span,
}

#[derive(Clone, Debug, Serialize)]
pub enum FormulaKind {
    True,
    False,
    /// The state is in this set.
    Atom(SetId),
    /// The state is in the danger set of these higher-priority vehicles (`conflict(higher)`
    /// expands to every vehicle above this one in the priority order). Never empty.
    Conflict(Vec<VehicleId>),
    Not(Box<Formula>),
    And(Vec<Formula>),
    Or(Vec<Formula>),
    Implies(Box<Formula>, Box<Formula>),
    /// `a U b`, optionally bounded: `b` must hold at some time in the window.
    Until(Box<Formula>, Box<Formula>, Option<Interval>),
    Eventually(Box<Formula>, Option<Interval>),
    Always(Box<Formula>, Option<Interval>),
}

impl Hir {
    pub fn model(&self, id: ModelId) -> &ModelDef {
        &self.models[id.0 as usize]
    }

    pub fn set(&self, id: SetId) -> &SetDef {
        &self.sets[id.0 as usize]
    }

    pub fn vehicle(&self, id: VehicleId) -> &Vehicle {
        &self.vehicles[id.0 as usize]
    }

    pub fn vehicle_by_name(&self, name: &str) -> Option<VehicleId> {
        self.vehicles.iter().position(|v| v.name == name).map(|i| VehicleId(i as u32))
    }

    /// Vehicles with a higher priority than `v`, highest first.
    pub fn higher_than(&self, v: VehicleId) -> &[VehicleId] {
        let k = self.priority.iter().position(|&p| p == v).unwrap_or(0);
        &self.priority[..k]
    }
}
