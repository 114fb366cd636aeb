//! The dispatcher: each step of a plan to the phase that computes it (`exec` for sets and whole
//! tubes, `online` for danger and the online pass, `corridor` for the corridor's tubes).

use super::error::VerifyError;
use super::exec::{Exec, HigherCorridor, VehicleState};
use super::field::Field;
use super::keys::cache_key;
use crate::cache::cache_unavailable_warning;
use crate::hj;
use crate::opt::plan::{Op, Phase, Step, VehiclePlan};
use crate::results::{PassKind, PassReport};
use serde_json::json;
use std::sync::Arc;

impl Exec<'_> {
    /// Runs step `s` (global index `g`) of vehicle `v` and stores its value.
    pub(super) fn step(
        &mut self,
        v: &VehiclePlan,
        s: &Step,
        g: usize,
        st: &mut VehicleState,
    ) -> Result<(), VerifyError> {
        let value = match &s.op {
            Op::EvalSet { model, expr, .. } => {
                let grid = &self.cx.ctx(*model).grid;
                let a = hj::surface::evaluate::<f32>(expr, grid).map_err(|source| VerifyError::Solve {
                    vehicle: v.name.clone(),
                    pass: PassKind::Offline,
                    source,
                    labels: vec![],
                })?;
                self.nodes.exprs.insert(s.node, expr.clone());
                Field::Static(Arc::new(a))
            }
            Op::Complement { of } => self.nodes.value(v, *of)?.complement(),
            Op::Union { of } => {
                Field::union(of.iter().map(|n| self.nodes.value(v, *n)).collect::<Result<_, _>>()?)
            }
            Op::Intersection { of } => self.nodes.intersection(v, g, of)?,
            Op::OfflineTube { tube, target, constraint, window, hash } => {
                let key = cache_key(hash, &self.cx.scheme, &self.cx.ctx(v.model).spec);
                if let Some(t) = self.cx.kept_offline(&key) {
                    st.passes.push(PassReport { kind: PassKind::Offline, seconds: 0.0, cached: true });
                    Field::Tube(t)
                } else if let Some((f, secs, _)) =
                    self.cx.cached(v, &key, PassKind::Offline, &mut self.warnings)?
                {
                    st.passes.push(PassReport { kind: PassKind::Offline, seconds: secs, cached: true });
                    if let Field::Tube(t) = &f {
                        self.cx.keep_offline(&key, t);
                    }
                    f
                } else {
                    let (values, secs) = self.cx.whole_tube(
                        &self.nodes,
                        v,
                        PassKind::Offline,
                        tube,
                        *target,
                        *constraint,
                        *window,
                    )?;
                    st.passes.push(PassReport { kind: PassKind::Offline, seconds: secs, cached: false });
                    if let Some(cache) = &self.cx.opts.cache {
                        let meta = json!({
                            "kind": "offline", "plan_hash": hash, "scheme": self.cx.scheme, "vehicle": v.name,
                            "grid": self.cx.ctx(v.model).spec,
                        });
                        if let Err(e) = cache.put(&key, &values.view(), &meta) {
                            self.warnings.push(cache_unavailable_warning(&e));
                        }
                    }
                    let t = Arc::new(values);
                    self.cx.keep_offline(&key, &t);
                    Field::Tube(t)
                }
            }
            Op::Tube { tube, target, constraint, window } => {
                let kind = if s.phase == Phase::Corridor { PassKind::Corridor } else { PassKind::Online };
                let (values, secs) =
                    self.cx.whole_tube(&self.nodes, v, kind, tube, *target, *constraint, *window)?;
                if kind == PassKind::Corridor {
                    st.corridor_seconds += secs;
                    st.corridor_ran = true;
                } else {
                    st.passes.push(PassReport { kind, seconds: secs, cached: false });
                }
                Field::Tube(Arc::new(values))
            }
            Op::Danger { corridors, vehicles, from, clearance, footprint, footprints } => {
                let higher: Vec<HigherCorridor> = corridors
                    .iter()
                    .zip(vehicles)
                    .zip(from)
                    .zip(footprints)
                    .map(|(((&node, &vehicle), name), &footprint)| HigherCorridor {
                        node,
                        vehicle,
                        name: name.clone(),
                        footprint,
                    })
                    .collect();
                self.danger(v, &higher, *clearance, *footprint, st)?
            }
            Op::Corridor { forward, backward } => self.corridor_node(v, s.node, *forward, *backward, g)?,
            Op::OnlineTube { offline, target, constraint, .. } => {
                self.online(v, s.node, *offline, *target, *constraint, st)?
            }
            Op::ForwardTube { source, constraint, window } => {
                self.forward_tube(v, *source, *constraint, *window, st)?
            }
            Op::BackwardTube { target, constraint, window } => {
                self.backward_tube(v, *target, *constraint, *window, st)?
            }
        };
        self.nodes.values.insert(s.node, value);
        Ok(())
    }
}
