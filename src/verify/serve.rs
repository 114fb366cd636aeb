//! What `islc serve` changes in a run of one route's plan (`crate::serve::admit`): a
//! placeholder vehicle stands for the active reservations. Its set steps run (the route may
//! share them), its tubes do not; it counts as admitted and gets no report; the danger step
//! that reads its corridor reads the reservations' shifted corridor cells instead, through the
//! same [`super::danger`] functions and margins as any admitted higher vehicle (each one a
//! danger part of its own, so that a `blocked` verdict names reservations). Offline tubes
//! are kept in memory across runs, and the route's corridor cells (and, for replays, its
//! tubes) are handed back.

use super::error::VerifyError;
use super::exec::{Exec, VehicleState, end_reads, operands};
use super::output::PassKind;
use crate::check::hir::VehicleId;
use crate::opt::plan::{Op, Plan, VehiclePlan};
use crate::tlt::ir::NodeId;
use ndarray::{Array3, ArrayD, Zip};
use std::collections::{BTreeSet, HashMap};
use std::sync::{Arc, Mutex};

/// How a route's plan is run for `islc serve`.
pub struct ServeHooks {
    /// The vehicle that stands for the active reservations.
    pub placeholder: VehicleId,
    /// What a danger step reads in place of the placeholder's corridor, one per reservation.
    pub reservations: Vec<ExternalCorridor>,
    /// Offline tubes kept in memory by cache key (read before the cache, filled after).
    pub offline: Arc<Mutex<HashMap<String, Arc<ArrayD<f32>>>>>,
    /// Whether to hand back the route's satisfaction and corridor tubes too.
    pub keep_tubes: bool,
    /// Whether a `blocked` verdict names the reservations that block (one more online pass per
    /// reservation) or all of them together.
    pub explain: bool,
    /// Out: what the route's run produced.
    pub result: Mutex<Option<ServeResult>>,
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

/// What one route's run hands back.
pub struct ServeResult {
    /// Its corridor's x–y cells (when it has a corridor).
    pub cells: Option<Arc<Array3<f32>>>,
    pub satisfaction: Option<Arc<ArrayD<f32>>>,
    pub corridor: Option<Arc<ArrayD<f32>>>,
}

/// The nodes of the placeholder `p`'s steps that the other vehicles of `plan` read, directly
/// or through other steps of `p`, other than through a danger step (which reads the
/// reservations in place of `p`'s corridor).
pub(super) fn placeholder_steps_read(plan: &Plan, p: &VehiclePlan) -> BTreeSet<NodeId> {
    let mut needed = BTreeSet::new();
    for v in plan.vehicles.iter().filter(|v| v.vehicle != p.vehicle) {
        for s in v.steps.iter().filter(|s| !matches!(s.op, Op::Danger { .. })) {
            needed.extend(operands(&s.op));
        }
        needed.extend(end_reads(v));
    }
    // Steps come after their operands: one pass from the end closes the set.
    for s in p.steps.iter().rev() {
        if needed.contains(&s.node) {
            needed.extend(operands(&s.op));
        }
    }
    let own: BTreeSet<NodeId> = p.steps.iter().map(|s| s.node).collect();
    needed.retain(|n| own.contains(n));
    needed
}

impl Exec<'_> {
    /// The offline tube kept in memory under `key`.
    pub(super) fn kept_offline(&self, key: &str) -> Option<Arc<ArrayD<f32>>> {
        self.hooks?.offline.lock().ok()?.get(key).cloned()
    }

    /// Keep an offline tube in memory (serve runs only).
    pub(super) fn keep_offline(&self, key: &str, t: &Arc<ArrayD<f32>>) {
        if let Some(mut m) = self.hooks.and_then(|h| h.offline.lock().ok()) {
            m.insert(key.to_string(), t.clone());
        }
    }

    /// Whether `h` is the placeholder: then `acc` gets the reservations' danger (the minimum
    /// with each one's, with its margins) and the caller skips `h`.
    pub(super) fn reservations_danger(
        &self,
        v: &VehiclePlan,
        h: VehicleId,
        (clearance, footprint, spacing): (f64, f64, [f64; 2]),
        acc: &mut Array3<f32>,
        st: &mut VehicleState,
    ) -> Result<bool, VerifyError> {
        let Some(hooks) = self.hooks.filter(|x| x.placeholder == h) else { return Ok(false) };
        let big = self.ctx(v.model).big;
        for e in &hooks.reservations {
            let m = super::danger::margins(clearance, footprint + e.footprint, spacing, e.speed, self.step);
            st.margins = Some(super::danger::widest(st.margins, m));
            let d = super::danger::danger_xy(&e.cells, spacing, m.total, big).map_err(|source| {
                VerifyError::Solve { vehicle: v.name.clone(), pass: PassKind::Online, source, labels: vec![] }
            })?;
            Zip::from(&mut *acc).and(&d).for_each(|x, &y| *x = x.min(y));
            // Kept per reservation: a `blocked` verdict names the ones that block.
            st.danger_parts.push((e.name.clone(), Arc::new(d)));
        }
        Ok(true)
    }

    /// Hand back the route's corridor cells (and tubes) after its verdict.
    pub(super) fn hand_back(&self, v: &VehiclePlan) {
        let Some(h) = self.hooks else { return };
        let shape = self.ctx(v.model).shape.clone();
        let tube = |n| self.values.get(&n).map(|f| f.to_tube(self.samples, &shape));
        let result = ServeResult {
            cells: self.cells_xy.get(&v.corridor).cloned(),
            satisfaction: if h.keep_tubes { tube(v.satisfaction) } else { None },
            corridor: if h.keep_tubes { tube(v.corridor) } else { None },
        };
        if let Ok(mut r) = h.result.lock() {
            *r = Some(result);
        }
    }
}
