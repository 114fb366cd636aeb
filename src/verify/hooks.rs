//! What a caller changes in a run of one plan, as a trait this module defines and the caller
//! implements (the intersection manager's `serve::admit` does; `verify` never imports it): a
//! placeholder vehicle stands for corridors held outside the plan (the manager's active
//! reservations). Its set steps run (other vehicles may share them), its tubes do not; it counts
//! as admitted and gets no report; the danger step that reads its corridor reads the external
//! corridors' cells instead, through the same [`super::danger`] functions and margins as any
//! admitted higher vehicle (each one a danger part of its own, so that a `blocked` verdict names
//! them). Offline tubes may be kept in memory across runs, and the vehicle's corridor cells (and
//! its tubes, when asked) are handed back.

use crate::check::hir::VehicleId;
use ndarray::{Array3, ArrayD};
use std::sync::Arc;

/// How a plan is run with corridors held outside it (`verify::run::execute_with`; the executor's
/// side is `verify::external`).
pub trait RunHooks: Sync {
    /// The vehicle that stands for the external corridors.
    fn placeholder(&self) -> VehicleId;
    /// What a danger step reads in place of the placeholder's corridor, one per external
    /// corridor.
    fn external(&self) -> &[ExternalCorridor];
    /// The offline tube kept in memory under cache key `key` (read before the cache).
    fn kept_offline(&self, key: &str) -> Option<Arc<ArrayD<f32>>>;
    /// Keep an offline tube in memory (after it is read from the cache or computed).
    fn keep_offline(&self, key: &str, tube: &Arc<ArrayD<f32>>);
    /// Whether to hand back the vehicle's satisfaction and corridor tubes too.
    fn keep_tubes(&self) -> bool;
    /// Whether a `blocked` verdict names the external corridors that block (one more online
    /// pass per corridor) or all of them together.
    fn explain(&self) -> bool;
    /// What the run produced for the vehicle that is not the placeholder, after its verdict.
    fn hand_back(&self, result: HandedBack);
}

/// A reservation's corridor as a danger step reads it.
pub struct ExternalCorridor {
    pub name: String,
    /// Its x–y corridor cells in the newcomer's frame `[n_times, n_x, n_y]` (`≤ 0` marked).
    pub cells: Arc<Array3<f32>>,
    pub footprint: f64,
    /// The planar speed bound of its model.
    pub speed: f64,
}

/// What a run with hooks hands back ([`RunHooks::hand_back`]).
pub struct HandedBack {
    /// Its corridor's x–y cells (when it has a corridor).
    pub cells: Option<Arc<Array3<f32>>>,
    pub satisfaction: Option<Arc<ArrayD<f32>>>,
    pub corridor: Option<Arc<ArrayD<f32>>>,
}
