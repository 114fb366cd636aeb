//! Danger sets from the admitted higher-priority corridors, and the online pass over `[0, t_b]`.

use super::error::VerifyError;
use super::exec::{Context, Exec, HigherCorridor, OnlineInputs, SolveSpec, VehicleState};
use super::field::Field;
use crate::cache::CacheLookup;
use crate::diagnostic::Diagnostic;
use crate::opt::plan::VehiclePlan;
use crate::results::{self, PassKind, PassReport};
use crate::tlt::ir::NodeId;
use ndarray::{Array3, ArrayD, Axis};
use std::sync::Arc;

impl Exec<'_> {
    /// The danger set from the admitted higher-priority corridors (see [`super::danger`]):
    /// each corridor's cells projected on x–y, swept over each sample interval and inflated by
    /// its margins; the pointwise minimum over vehicles. A vehicle that was not admitted is
    /// left out (and recorded): it will not be let into the intersection.
    pub(super) fn danger(
        &mut self,
        v: &VehiclePlan,
        higher: &[HigherCorridor],
        clearance: f64,
        footprint: f64,
        st: &mut VehicleState,
    ) -> Result<Field, VerifyError> {
        let position = self.cx.position(v)?;
        let ctx = self.cx.ctx(v.model);
        let spacing = [ctx.grid.spacing[position[0]], ctx.grid.spacing[position[1]]];
        let big = ctx.big;
        let [nx, ny] = [ctx.shape[position[0]], ctx.shape[position[1]]];
        let mut acc = Array3::from_elem((self.cx.samples, nx, ny), big);
        for h in higher {
            if self.cx.reservations_danger(v, h.vehicle, (clearance, footprint, spacing), &mut acc, st)? {
                continue;
            }
            if !self.admitted.get(&h.vehicle).copied().unwrap_or(false) {
                if !st.verified_without.contains(&h.name) {
                    st.verified_without.push(h.name.clone());
                }
                continue;
            }
            let model = self.cx.vehicle_models.get(&h.vehicle).copied().unwrap_or(v.model);
            let speed = self.cx.speeds.get(&model).copied().unwrap_or(0.0);
            let m = super::danger::margins(clearance, footprint + h.footprint, spacing, speed, self.cx.step);
            st.margins = Some(super::danger::widest(st.margins, m));
            let xy = match self.nodes.cells_xy.get(&h.node) {
                Some(c) => c.clone(),
                None => {
                    self.nodes.xy_of(v, h.node, position, (self.cx.samples, &self.cx.ctx(v.model).shape))?
                }
            };
            let d = super::danger::danger_xy(&xy, spacing, m.total, big).map_err(|source| {
                VerifyError::Solve { vehicle: v.name.clone(), pass: PassKind::Online, source, labels: vec![] }
            })?;
            ndarray::Zip::from(&mut acc).and(&d).for_each(|x, &y| *x = x.min(y));
            // Kept per vehicle: an infeasible verdict names the vehicles that block.
            st.danger_parts.push((h.name.clone(), Arc::new(d)));
        }
        let d = Arc::new(acc);
        st.danger = Some(match st.danger.take() {
            None => d.clone(),
            Some(prev) => {
                let mut m = (*prev).clone();
                ndarray::Zip::from(&mut m).and(&*d).for_each(|x, &y| *x = x.min(y));
                Arc::new(m)
            }
        });
        Ok(Field::Xy { xy: d, axes: position })
    }

    /// The online segment: `t_a`, `t_b` from the overlap of the offline tube with the danger
    /// set, then the re-solve over `[0, t_b]` seeded with `V_off(t_b)`.
    pub(super) fn online(
        &mut self,
        v: &VehiclePlan,
        node: NodeId,
        offline: NodeId,
        target: NodeId,
        constraint: NodeId,
        st: &mut VehicleState,
    ) -> Result<Field, VerifyError> {
        let shape = self.cx.ctx(v.model).shape.clone();
        let off = self.nodes.value(v, offline)?.to_tube(self.cx.samples, &shape);
        let danger = st.danger.clone().ok_or_else(|| VerifyError::Unsupported {
            vehicle: v.name.clone(),
            what: "an online tube without a danger set".into(),
            span: None,
        })?;
        let tgt = self.nodes.value(v, target)?;
        let con = self.nodes.value(v, constraint)?;
        st.online = Some(OnlineInputs { offline, target });
        let key = self.nodes.online_keys.get(&node).cloned();
        if let Some(key) = &key
            && let Some(pass) = self.cx.cached_online(v, key, &off, &mut self.warnings)?
        {
            st.t_a = Some(pass.t_a as f64 * self.cx.step);
            st.t_b = Some(pass.t_b as f64 * self.cx.step);
            st.passes.push(PassReport { kind: PassKind::Online, seconds: pass.seconds, cached: true });
            return Ok(Field::Tube(pass.sat));
        }
        let pass = self.cx.online_pass(v, &off, &tgt, &con, &danger)?;
        let Some(pass) = pass else { return Ok(Field::Tube(off)) };
        st.t_a = Some(pass.t_a as f64 * self.cx.step);
        st.t_b = Some(pass.t_b as f64 * self.cx.step);
        st.passes.push(PassReport { kind: PassKind::Online, seconds: pass.seconds, cached: false });
        if let (Some(key), Some(cache)) = (&key, &self.cx.opts.cache) {
            let sub = pass.sat.slice_axis(Axis(0), ndarray::Slice::from(0..pass.t_b + 1));
            let meta = serde_json::json!({
                "kind": "online", "vehicle": v.name, "scheme": self.cx.scheme, "grid": self.cx.ctx(v.model).spec,
                "t_a": pass.t_a, "t_b": pass.t_b,
            });
            if let Err(e) = cache.put(key, &sub, &meta) {
                self.warnings.push(crate::cache::cache_unavailable_warning(&e));
            }
        }
        Ok(Field::Tube(pass.sat))
    }
}

impl Context<'_> {
    /// Looks a vehicle's online segment up in the cache (the re-solved samples `0..=t_b` with
    /// `t_a`, `t_b`) and puts it over the offline tube `off`; `seconds` is the read time. An
    /// entry whose windows or shape do not fit is corrupt (W0501) and recomputed.
    fn cached_online(
        &self,
        v: &VehiclePlan,
        key: &str,
        off: &ArrayD<f32>,
        warnings: &mut Vec<Diagnostic>,
    ) -> Result<Option<OnlinePass>, VerifyError> {
        let Some(cache) = &self.opts.cache else { return Ok(None) };
        let started = std::time::Instant::now();
        let reason = match cache.get(key)? {
            CacheLookup::Miss => return Ok(None),
            CacheLookup::Corrupt(reason) => reason,
            CacheLookup::Hit(t) => {
                let at = |k: &str| t.meta.get(k).and_then(|x| x.as_u64()).map(|x| x as usize);
                let mut expected = vec![0];
                expected.extend_from_slice(&self.ctx(v.model).shape);
                match (t.meta.get("kind").and_then(|k| k.as_str()), at("t_a"), at("t_b")) {
                    (Some("online"), Some(t_a), Some(t_b)) if t_a <= t_b && t_b < self.samples => {
                        expected[0] = t_b + 1;
                        if t.values.shape() == expected.as_slice() {
                            let sat = over_offline(t.values, off);
                            let secs = started.elapsed();
                            self.progress.cached(&v.name, PassKind::Online, secs);
                            let seconds = secs.as_secs_f64();
                            return Ok(Some(OnlinePass { sat: Arc::new(sat), t_a, t_b, seconds }));
                        }
                        format!("shape {:?}, expected {expected:?}", t.values.shape())
                    }
                    _ => "it is not an online entry with its samples t_a, t_b".to_string(),
                }
            }
        };
        let path = cache.entry_path(key)?;
        warnings.push(crate::cache::corrupt_entry_warning(&path, &reason));
        Ok(None)
    }

    /// One online pass against `danger`: `None` when the offline tube never meets it (the
    /// satisfaction tube is then the offline one).
    pub(super) fn online_pass(
        &self,
        v: &VehiclePlan,
        off: &Arc<ArrayD<f32>>,
        target: &Field,
        constraint: &Field,
        danger: &Array3<f32>,
    ) -> Result<Option<OnlinePass>, VerifyError> {
        let position = self.position(v)?;
        let shape = self.ctx(v.model).shape.clone();
        let off_xy = results::project_tube_xy(&off.view(), position);
        let overlap: Vec<usize> = (0..self.samples)
            .filter(|&k| {
                ndarray::Zip::from(off_xy.index_axis(Axis(0), k))
                    .and(danger.index_axis(Axis(0), k))
                    .fold(false, |acc, &a, &b| acc || a.max(b) <= 0.0)
            })
            .collect();
        let (Some(&ka), Some(&kl)) = (overlap.first(), overlap.last()) else {
            return Ok(None);
        };
        let kb = (kl + 1).min(self.samples - 1);
        let tg = |k: usize, out: &mut [f32]| target.fill(k, &shape, out);
        let cs = |k: usize, out: &mut [f32]| constraint.fill(k, &shape, out);
        let seed = off.index_axis(Axis(0), kb);
        let (sub, seconds) = self.solve(SolveSpec {
            vehicle: &v.name,
            kind: PassKind::Online,
            model: v.model,
            reversed: false,
            samples: kb + 1,
            target: Some(&tg),
            constraint: Some(&cs),
            terminal: Some(seed),
        })?;
        let sat = over_offline(sub, off);
        Ok(Some(OnlinePass { sat: Arc::new(sat), t_a: ka, t_b: kb, seconds }))
    }
}

/// The satisfaction tube of a cached online segment: `segment` (samples `0..=t_b`, the
/// offline tube's shape otherwise; the caller checked it) followed by the offline tube's
/// samples after `t_b`: the values of `off` with its first samples replaced. The segment's
/// own buffer is extended in place, so neither the segment nor the whole of `off` is copied
/// a second time (it used to be a clone of `off`, overwritten).
pub(super) fn over_offline(segment: ArrayD<f32>, off: &ArrayD<f32>) -> ArrayD<f32> {
    let head = segment.len();
    let Some(all) = off.as_slice().filter(|a| head <= a.len()) else {
        let mut sat = off.clone();
        sat.slice_axis_mut(Axis(0), ndarray::Slice::from(0..segment.len_of(Axis(0)))).assign(&segment);
        return sat;
    };
    let values = if segment.is_standard_layout() {
        let (values, offset) = segment.into_raw_vec_and_offset();
        if offset.unwrap_or(0) == 0 && values.len() == head {
            values
        } else {
            values[offset.unwrap_or(0)..][..head].to_vec()
        }
    } else {
        segment.iter().copied().collect()
    };
    // Both read from the cache in place (a cache hit of both entries): the segment's pages and
    // the offline entry's tail are put together by mapping, not copying.
    #[cfg(all(target_os = "linux", target_endian = "little"))]
    let mut values = match crate::mapped::stitch(values, all) {
        Ok(v) => {
            return ArrayD::from_shape_vec(off.raw_dim(), v)
                .expect("invariant: the stitched tube has the offline tube's size");
        }
        Err(v) => v,
    };
    #[cfg(not(all(target_os = "linux", target_endian = "little")))]
    let mut values = values;
    values.reserve_exact(all.len() - head);
    values.extend_from_slice(&all[head..]);
    ArrayD::from_shape_vec(off.raw_dim(), values)
        .expect("invariant: the segment has the offline tube's shape but for its first axis")
}

/// The result of [`Context::online_pass`]: the satisfaction tube, the samples `t_a`, `t_b`, and
/// the solve's time.
pub(super) struct OnlinePass {
    pub(super) sat: Arc<ArrayD<f32>>,
    pub(super) t_a: usize,
    pub(super) t_b: usize,
    pub(super) seconds: f64,
}

#[cfg(test)]
mod tests {
    use super::over_offline;
    use ndarray::{Array, ArrayD, Axis, IxDyn, ShapeBuilder, Slice};

    fn reference(segment: &ArrayD<f32>, off: &ArrayD<f32>) -> ArrayD<f32> {
        let mut sat = off.clone();
        sat.slice_axis_mut(Axis(0), Slice::from(0..segment.len_of(Axis(0)))).assign(segment);
        sat
    }

    #[test]
    fn a_segment_over_the_offline_tube_is_the_offline_tube_with_its_first_samples_replaced() {
        let off = Array::from_shape_fn(IxDyn(&[6, 4, 3]), |ix| (ix[0] * 100 + ix[1] * 10 + ix[2]) as f32);
        for head in 1..=6 {
            let segment = Array::from_shape_fn(IxDyn(&[head, 4, 3]), |ix| {
                -1.0 - (ix[0] * 12 + ix[1] * 3 + ix[2]) as f32
            });
            let want = reference(&segment, &off);
            let got = over_offline(segment.clone(), &off);
            assert_eq!(got, want, "head {head}");
            assert!(got.is_standard_layout());
            // A segment in another memory layout (transposed twice) or sliced out of a larger
            // buffer gives the same values.
            let mut f = Array::zeros(IxDyn(&[head, 4, 3]).f());
            f.assign(&segment);
            assert_eq!(over_offline(f, &off), want);
            let mut big = Array::from_elem(IxDyn(&[head + 1, 4, 3]), 7.0f32);
            big.slice_axis_mut(Axis(0), Slice::from(1..)).assign(&segment);
            big.slice_axis_inplace(Axis(0), Slice::from(1..));
            assert_eq!(over_offline(big, &off), want);
        }
        // An offline tube that is not contiguous takes the general path.
        let mut wide = Array::from_elem(IxDyn(&[6, 4, 6]), 0.0f32);
        wide.slice_axis_mut(Axis(2), Slice::from(0..3)).assign(&off);
        let view = wide.slice_axis(Axis(2), Slice::from(0..3)).to_owned();
        let strided = wide.slice_axis(Axis(2), Slice::from(0..3));
        let segment = Array::from_elem(IxDyn(&[2, 4, 3]), -5.0f32);
        let mut off2: ArrayD<f32> = Array::from_elem(IxDyn(&[6, 4, 3]).f(), 0.0);
        off2.assign(&strided);
        assert_eq!(over_offline(segment.clone(), &off2), reference(&segment, &view));
    }

    /// A cache hit of both entries (the segment and the offline tube read in place) gives the
    /// same tube as the copying path, for segments ending on and off a page boundary.
    #[test]
    fn a_cached_segment_over_a_cached_offline_tube_is_put_together_exactly() {
        use crate::cache::{Cache, CacheLookup};
        let dir = tempfile::tempdir().unwrap();
        let cache = Cache::open(dir.path()).unwrap();
        // 9 samples of 1000 × 301 values (1.2 MB, over the smallest mapped payload): a sample
        // is not a whole number of pages.
        let off = Array::from_shape_fn(IxDyn(&[9, 1000, 301]), |ix| {
            (ix[0] * 1_000_000 + ix[1] * 301 + ix[2]) as f32
        });
        cache.put("0ff", &off.view(), &serde_json::json!({})).unwrap();
        let get = |key: &str| match cache.get(key).unwrap() {
            CacheLookup::Hit(h) => h.values,
            other => panic!("expected a hit, got {other:?}"),
        };
        for head in [1, 4, 8, 9] {
            let segment =
                Array::from_shape_fn(IxDyn(&[head, 1000, 301]), |ix| -((ix[1] * 301 + ix[2]) as f32) - 0.5);
            cache.put("5e9", &segment.view(), &serde_json::json!({})).unwrap();
            let off_hit = get("0ff");
            let got = over_offline(get("5e9"), &off_hit);
            assert_eq!(got, reference(&segment, &off), "head {head}");
            #[cfg(all(target_os = "linux", target_endian = "little"))]
            assert!(crate::mapped::is_mapped(got.as_ptr()), "head {head}: put together in place");
            assert_eq!(off_hit, off);
        }
    }
}
