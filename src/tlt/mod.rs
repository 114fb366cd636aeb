//! Stage 3: typed HIR → Temporal Logic Tree.
//!
//! Input: a checked [`Hir`](crate::check::hir::Hir). Output: one [`Tlt`] arena holding every
//! vehicle's satisfaction set and corridor, plus E03xx diagnostics for formulas the HJ
//! backend cannot compute. The optimizer (`opt/`) rewrites the arena and derives the runtime
//! [`Plan`](crate::opt::plan::Plan).
//!
//! The construction follows the temporal logic trees of Gao, Jiang, Hu, Dimarogonas,
//! Johansson, "Temporal logic trees for model checking and control synthesis of uncertain
//! discrete-time systems" (IEEE TAC 2022) as used for intersections in the paper (§3,
//! "Connecting LTL to Reachability Analysis"): leaves are sets, Boolean operators are set
//! operations, `U` is a reach-avoid tube `R(G; C)` and `□` a robust control invariant set
//! `RCI(C)`, computed by HJ reachability. Every node carries a sound approximation tag
//! ([`Approx`]); see [`ir`] for the rules and [`validate`](validate::validate) for the invariants.

pub mod error;
pub mod ir;
pub mod lower;
pub mod print;
pub mod validate;

#[cfg(test)]
mod proptests;
#[cfg(test)]
pub(crate) mod testing;

pub use error::TltError;
pub use ir::{Approx, Node, NodeId, NodeKind, Origin, SetLeaf, TimeVariance, Tlt, TubeWindow, VehicleTree};
pub use lower::lower;
pub use validate::validate;
