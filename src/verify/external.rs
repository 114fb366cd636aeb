//! The executor's side of [`super::hooks::RunHooks`]: which of the placeholder's steps run, the
//! danger the external corridors make, the offline tubes kept in memory, what is handed back.

use super::error::VerifyError;
use super::exec::{Context, Nodes, VehicleState, end_reads, operands};
use super::hooks::HandedBack;
use crate::check::hir::VehicleId;
use crate::opt::plan::{Op, Plan, VehiclePlan};
use crate::results::PassKind;
use crate::tlt::ir::NodeId;
use ndarray::{Array3, ArrayD, Zip};
use std::collections::BTreeSet;
use std::sync::Arc;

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

impl Context<'_> {
    /// The offline tube kept in memory under `key`.
    pub(super) fn kept_offline(&self, key: &str) -> Option<Arc<ArrayD<f32>>> {
        self.hooks?.kept_offline(key)
    }

    /// Keep an offline tube in memory (runs with hooks only).
    pub(super) fn keep_offline(&self, key: &str, t: &Arc<ArrayD<f32>>) {
        if let Some(h) = self.hooks {
            h.keep_offline(key, t);
        }
    }
    /// Whether `h` is the placeholder: then `acc` gets the external corridors' danger (the minimum
    /// with each one's, with its margins) and the caller skips `h`.
    pub(super) fn reservations_danger(
        &self,
        v: &VehiclePlan,
        h: VehicleId,
        (clearance, footprint, spacing): (f64, f64, [f64; 2]),
        acc: &mut Array3<f32>,
        st: &mut VehicleState,
    ) -> Result<bool, VerifyError> {
        let Some(hooks) = self.hooks.filter(|x| x.placeholder() == h) else { return Ok(false) };
        let big = self.ctx(v.model).big;
        for e in hooks.external() {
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

    /// Hand back the vehicle's corridor cells (and tubes) after its verdict.
    pub(super) fn hand_back(&self, nodes: &Nodes, v: &VehiclePlan) {
        let Some(h) = self.hooks else { return };
        let shape = self.ctx(v.model).shape.clone();
        let tube = |n| nodes.values.get(&n).map(|f| f.to_tube(self.samples, &shape));
        h.hand_back(HandedBack {
            cells: nodes.cells_xy.get(&v.corridor).cloned(),
            satisfaction: if h.keep_tubes() { tube(v.satisfaction) } else { None },
            corridor: if h.keep_tubes() { tube(v.corridor) } else { None },
        });
    }
}
