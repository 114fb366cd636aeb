//! One vehicle's tubes, regions and boxes, handed to the results writer.

use super::error::VerifyError;
use super::exec::{Context, Nodes, VehicleState};
use super::field::Field;
use crate::opt::plan::{Op, VehiclePlan};
use crate::results::{self, BoxKind, RegionKind, ResultsWriter, TubeKind};
use ndarray::Array2;

impl Context<'_> {
    /// Writes the vehicle's satisfaction, offline and corridor tubes, its danger set and
    /// corridor cells, its entry and exit outlines and its constraint region (merged into the
    /// road). Tubes are written on the results writer's thread, overlapping the next vehicle's
    /// passes.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn write_vehicle(
        &self,
        nodes: &Nodes,
        v: &VehiclePlan,
        st: &VehicleState,
        sat: &Field,
        w: &mut ResultsWriter,
        road: &mut Option<Array2<f32>>,
        position: [usize; 2],
    ) -> Result<(), VerifyError> {
        let shape = self.ctx(v.model).shape.clone();
        // Written on the results writer's thread, overlapping the next vehicle's passes.
        w.write_tube_shared(&v.name, TubeKind::Satisfaction, sat.to_tube(self.samples, &shape))?;
        if let Some(o) = &v.tube.offline
            && let Some(f) = nodes.values.get(&o.node)
        {
            w.write_tube_shared(&v.name, TubeKind::Offline, f.to_tube(self.samples, &shape))?;
        }
        if let Some(f) = nodes.values.get(&v.corridor) {
            w.write_tube_shared(&v.name, TubeKind::Corridor, f.to_tube(self.samples, &shape))?;
        }
        if let Some(d) = &st.danger {
            w.write_xy_tube(&v.name, TubeKind::Danger, &d.view())?;
        }
        if let Some(c) = nodes.cells_xy.get(&v.corridor) {
            w.write_xy_tube(&v.name, TubeKind::CorridorCells, &c.view())?;
        }
        let g = &self.ctx(v.model).spec;
        let bounds = [
            [g.axes[position[0]].lo, g.axes[position[0]].hi],
            [g.axes[position[1]].lo, g.axes[position[1]].hi],
        ];
        for (node, kind) in [(v.entry, BoxKind::Entry), (v.exit, BoxKind::Exit)] {
            if let Some(poly) = nodes.exprs.get(&node).and_then(|e| results::xy_outline(e, position, bounds))
            {
                w.add_box(&v.name, kind, poly)?;
            }
        }
        let constraint = v.steps.iter().find_map(|s| match &s.op {
            Op::OfflineTube { constraint, .. } | Op::Tube { constraint, .. } => Some(*constraint),
            _ => None,
        });
        if let Some(Field::Static(c)) = constraint.and_then(|c| nodes.values.get(&c)) {
            let xy = results::project_xy(&c.view(), position);
            w.write_region(Some(&v.name), RegionKind::Constraint, &xy.view())?;
            match road {
                None => *road = Some(xy),
                Some(r) => ndarray::Zip::from(r).and(&xy).for_each(|a, &b| *a = a.min(b)),
            }
        }
        Ok(())
    }
}
