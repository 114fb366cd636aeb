//! Corridors (the paper's passes 3 and 4): departure and arrival windows, the forward and
//! backward tubes, the cell-wise corridor node, and corridors in the cache.

use super::error::{VerifyError, no_arrival_warning};
use super::exec::{Exec, SolveSpec, VehicleState, embed, empty_tube, end_reads, operands};
use super::field::{Field, held_index};
use super::keys::cells_key;
use super::window::{self, SampleRange};
use crate::cache::{CacheLookup, corrupt_entry_warning};
use crate::opt::plan::{Op, Phase, Plan, VehiclePlan};
use crate::results::{self, PassKind};
use crate::tlt::ir::{NodeId, TubeWindow};
use ndarray::{ArrayD, Axis};
use serde_json::json;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Per vehicle: whether its corridor phase can be replaced by one cached tube, i.e. it has
/// corridor steps, one of them computes the vehicle's corridor, and no other node they compute
/// is read outside them.
pub(super) fn corridor_replaceable(plan: &Plan) -> Vec<bool> {
    let mut readers: BTreeMap<NodeId, Vec<(usize, bool)>> = BTreeMap::new();
    for (vi, v) in plan.vehicles.iter().enumerate() {
        for s in &v.steps {
            for n in operands(&s.op) {
                readers.entry(n).or_default().push((vi, s.phase == Phase::Corridor));
            }
        }
        for n in end_reads(v) {
            readers.entry(n).or_default().push((vi, false));
        }
    }
    plan.vehicles
        .iter()
        .enumerate()
        .map(|(vi, v)| {
            let own: Vec<NodeId> =
                v.steps.iter().filter(|s| s.phase == Phase::Corridor).map(|s| s.node).collect();
            own.contains(&v.corridor)
                && own.iter().filter(|&&n| n != v.corridor).all(|n| {
                    readers.get(n).is_none_or(|r| r.iter().all(|&(ri, corridor)| ri == vi && corridor))
                })
        })
        .collect()
}

impl Exec<'_> {
    /// Looks the vehicle's corridor up in the cache. On a hit its value and arrival window are
    /// set and `st.corridor_cached` is true: the caller skips the corridor steps.
    pub(super) fn cached_corridor(
        &mut self,
        v: &VehiclePlan,
        key: &str,
        st: &mut VehicleState,
    ) -> Result<(), VerifyError> {
        let Some((f, secs, meta)) = self.cx.cached(v, key, PassKind::Corridor, &mut self.warnings)? else {
            return Ok(());
        };
        // `None`: the key is missing or malformed; `Some(None)`: no window.
        let range = |x: Option<&serde_json::Value>| -> Option<Option<SampleRange>> {
            match x? {
                serde_json::Value::Null => Some(None),
                x => {
                    let a: [usize; 2] = serde_json::from_value(x.clone()).ok()?;
                    (a[0] <= a[1] && a[1] < self.cx.samples)
                        .then_some(Some(SampleRange { first: a[0], last: a[1] }))
                }
            }
        };
        let windows = match meta.get("kind").and_then(|k| k.as_str()) {
            Some("corridor") => (range(meta.get("release")), range(meta.get("arrival"))),
            _ => (None, None),
        };
        let (Some(release), Some(arrival)) = windows else {
            let path = self.cx.opts.cache.as_ref().map(|c| c.entry_path(key)).transpose()?;
            if let Some(path) = path {
                self.warnings
                    .push(corrupt_entry_warning(&path, "it is not a corridor entry with its windows"));
            }
            return Ok(());
        };
        // The corridor's x–y cells are a second entry; without them the corridor is recomputed.
        let position = self.cx.position(v)?;
        let ctx = self.cx.ctx(v.model);
        let want = [self.cx.samples, ctx.shape[position[0]], ctx.shape[position[1]]];
        let Some(cache) = &self.cx.opts.cache else { return Ok(()) };
        let ck = cells_key(key);
        let cells = match cache.get(&ck)? {
            CacheLookup::Hit(t) if t.values.shape() == want => {
                t.values.into_dimensionality::<ndarray::Ix3>().ok()
            }
            _ => None,
        };
        let Some(cells) = cells else {
            let path = cache.entry_path(&ck)?;
            self.warnings
                .push(corrupt_entry_warning(&path, "the corridor's x–y cells are missing or malformed"));
            return Ok(());
        };
        if release.is_some() && arrival.is_none() {
            self.warnings.push(no_arrival_warning(&v.name));
        }
        self.nodes.cells_xy.insert(v.corridor, Arc::new(cells));
        self.nodes.values.insert(v.corridor, f);
        st.arrival = arrival;
        st.corridor_seconds = secs;
        st.corridor_ran = true;
        st.corridor_cached = true;
        Ok(())
    }

    /// Stores the vehicle's corridor (just computed) with its windows; a failure to write is a
    /// warning (W0502), as for offline tubes.
    pub(super) fn store_corridor(&mut self, v: &VehiclePlan, key: &str, st: &VehicleState) {
        let (Some(cache), Some(f)) = (&self.cx.opts.cache, self.nodes.values.get(&v.corridor)) else {
            return;
        };
        let range = |r: Option<SampleRange>| r.map(|r| [r.first, r.last]);
        let meta = json!({
            "kind": "corridor",
            "vehicle": v.name,
            "scheme": self.cx.scheme,
            "grid": self.cx.ctx(v.model).spec,
            "release": range(st.forward.as_ref().and_then(|f| f.1)),
            "arrival": range(st.arrival),
        });
        let t = f.to_tube(self.cx.samples, &self.cx.ctx(v.model).shape);
        let mut stored = cache.put(key, &t.view(), &meta);
        if let (Ok(()), Some(c)) = (&stored, self.nodes.cells_xy.get(&v.corridor)) {
            let meta = json!({ "kind": "corridor-cells", "vehicle": v.name });
            stored = cache.put(&cells_key(key), &c.view().into_dyn(), &meta);
        }
        if let Err(e) = stored {
            self.warnings.push(crate::cache::cache_unavailable_warning(&e));
        }
    }

    /// The forward corridor tube from `source ∩ constraint`, released inside the departure
    /// window, staying in `constraint`: the backward reach-avoid tube of the time-reversed
    /// model with time-reversed fields. It is solved in chunks of [`FORWARD_CHUNK`] samples,
    /// each seeded with the last value of the one before (the recurrence is Markov in `V`, so
    /// this is exactly the one-piece solve), and stops once the arrival window of the corridor's
    /// backward tube (the plan's next corridor step with the same constraint) is decided (a
    /// chunk ends at the sample that decides it, once that is known); later samples stay empty:
    /// the corridor ends with the arrival window.
    pub(super) fn forward_tube(
        &mut self,
        v: &VehiclePlan,
        source: NodeId,
        constraint: NodeId,
        window: TubeWindow,
        st: &mut VehicleState,
    ) -> Result<Field, VerifyError> {
        let ctx = self.cx.ctx(v.model);
        let (shape, big, samples, step) = (ctx.shape.clone(), ctx.big, self.cx.samples, self.cx.step);
        let src = self.nodes.value(v, source)?;
        let con = self.nodes.value(v, constraint)?;
        let release = Field::intersection(vec![src, con.clone()]);
        let mut buf = vec![0f32; shape.iter().product()];
        let mask: Vec<bool> = (0..samples).map(|k| release.nonempty_at(k, &shape, &mut buf)).collect();
        let win = window::resolve(window, &mask, step);
        let Some(w) = win else {
            st.forward = Some((constraint, None));
            return Ok(Field::Tube(Arc::new(empty_tube(samples, &shape, big))));
        };
        // The arrival rule, when the plan's backward corridor tube follows.
        let arrival = v.steps.iter().find_map(|s| match &s.op {
            Op::BackwardTube { target, constraint: c, window } if *c == constraint => {
                Some((*target, *window))
            }
            _ => None,
        });
        let exit = match arrival {
            Some((t, _)) => Some(Field::intersection(vec![self.nodes.value(v, t)?, con.clone()])),
            None => None,
        };
        let periodic = self.cx.periodic(v.model);
        let last = samples - 1;
        let n: usize = shape.iter().product();
        // Samples `w.first..` in order, as far as they are computed. The capacity is reserved
        // (address space only: untouched pages take no memory); samples after the last chunk
        // are never held (the tube is a `Field::Window`, empty there).
        let mut held: Vec<f32> = Vec::with_capacity((samples - w.first) * n);
        let mut arrive = vec![false; samples];
        let mut k0 = w.first;
        let mut seed: Option<ArrayD<f32>> = None;
        // The sample by which the arrival window is decided at the latest, once that is known:
        // no chunk runs past it (where the chunks end does not change a value, see above).
        let rule = arrival.filter(|_| exit.is_some()).map(|(_, rule)| rule);
        let mut decided_by = rule.and_then(|r| window::decided_by(r, &[], step));
        loop {
            let mut k1 = (k0 + FORWARD_CHUNK).min(last);
            if let Some(d) = decided_by {
                k1 = k1.min(d.max(k0 + 1)).min(last);
            }
            let tgt = |sub: usize, out: &mut [f32]| {
                let k = k1 - sub;
                if w.contains(k) { release.fill(k, &shape, out) } else { out.fill(big) }
            };
            let cst = |sub: usize, out: &mut [f32]| con.fill(k1 - sub, &shape, out);
            let (sub, secs) = self.cx.solve(SolveSpec {
                vehicle: &v.name,
                kind: PassKind::Corridor,
                model: v.model,
                reversed: true,
                samples: k1 - k0 + 1,
                target: Some(&tgt),
                constraint: Some(&cst),
                terminal: seed.as_ref().map(|a| a.view()),
            })?;
            st.corridor_seconds += secs;
            st.corridor_ran = true;
            // Sample k0 was the previous chunk's last: this chunk's value of it replaces it.
            held.truncate((k0 - w.first) * n);
            for k in k0..=k1 {
                let s = sub.index_axis(Axis(0), k1 - k);
                match s.as_slice() {
                    Some(s) => held.extend_from_slice(s),
                    None => held.extend(s.iter().copied()),
                }
            }
            seed = Some(sub.index_axis(Axis(0), 0).to_owned());
            if let Some(exit) = &exit {
                for (k, flag) in arrive.iter_mut().enumerate().take(k1 + 1).skip(k0) {
                    *flag = arrival_possible(sub.index_axis(Axis(0), k1 - k), exit, k, &shape, &periodic);
                }
            }
            if let Some(r) = rule
                && let Some(d) = window::decided_by(r, &arrive[..=k1], step)
            {
                decided_by = Some(d);
            }
            // Stop at the horizon or once no later sample can change the arrival window (the
            // samples after it are not part of the corridor: the backward tube ends with it).
            if k1 == last || rule.is_some_and(|r| window::decided(r, &arrive[..=k1], step)) {
                break;
            }
            k0 = k1;
        }
        st.forward = Some((constraint, win));
        st.arrive = arrive;
        let mut dims = vec![held.len() / n];
        dims.extend_from_slice(&shape);
        let tube = ArrayD::from_shape_vec(ndarray::IxDyn(&dims), held)
            .expect("invariant: whole samples of the grid's shape");
        Ok(Field::Window { tube: Arc::new(tube), first: w.first, big })
    }
}

/// Whether a vehicle whose forward tube has sample `fwd` (at sample `k`) may arrive in
/// `arrive` then: some grid cell may meet both (the cell test of the corridor, so a forward
/// tube thinner than a cell still arrives).
pub(super) fn arrival_possible(
    fwd: ndarray::ArrayViewD<'_, f32>,
    arrive: &Field,
    k: usize,
    shape: &[usize],
    periodic: &[bool],
) -> bool {
    super::cells::cells_meet(fwd, arrive.sample(k, shape).view(), periodic)
}

/// Samples per forward-tube chunk (the forward tube stops once the arrival window is known).
pub(super) const FORWARD_CHUNK: usize = 5;

impl Exec<'_> {
    /// The corridor node: its x–y cells (every corner of every cell in which both tubes may be
    /// `≤ 0`, see [`super::cells`]), which danger sets are built from, and its value
    /// `max(forward, backward)` at the nodes, which controllers and plots use.
    pub(super) fn corridor_node(
        &mut self,
        v: &VehiclePlan,
        node: NodeId,
        forward: NodeId,
        backward: NodeId,
        g: usize,
    ) -> Result<Field, VerifyError> {
        let ctx = self.cx.ctx(v.model);
        let (shape, big, samples) = (ctx.shape.clone(), ctx.big, self.cx.samples);
        let periodic: Vec<bool> = ctx.spec.axes.iter().map(|a| a.periodic).collect();
        // The forward tube over the samples it holds (`first..first + len`); every other
        // sample of it is empty (`big` at every node).
        let (f, first) = match self.nodes.value(v, forward)? {
            Field::Window { tube, first, big: b } if b == big => (tube, first),
            other => (other.to_tube(samples, &shape), 0),
        };
        let len = f.len_of(Axis(0));
        let b = self.nodes.value(v, backward)?.to_tube(samples, &shape);
        // What lower vehicles avoid: the x–y cells (sound whatever the corridor's width),
        // projected a sample at a time, so no cell-wise tube is ever whole in memory. Where the
        // forward tube is empty, so is the sample's cell-wise intersection: `big` everywhere.
        let position = self.cx.position(v)?;
        let held = b.slice_axis(Axis(0), ndarray::Slice::from(first..first + len));
        let per_sample = super::cells::corridor_cells_projected(&[f.view(), held], &periodic, big, |s| {
            results::project_tube_xy(&s.insert_axis(Axis(0)), position)
        });
        let [nx, ny] = [shape[position[0]], shape[position[1]]];
        let empty = ndarray::Array3::from_elem((1, nx, ny), big);
        let views: Vec<_> = (0..samples)
            .map(|k| match held_index(k, first, len) {
                Some(i) => per_sample[i].view(),
                None => empty.view(),
            })
            .collect();
        let xy = ndarray::concatenate(Axis(0), &views).expect("invariant: samples of one grid's projection");
        drop(per_sample);
        self.nodes.cells_xy.insert(node, Arc::new(xy));
        // The corridor as a value function (controllers, plots): both tubes at the nodes. When
        // this step is the backward tube's last reader, its buffer becomes the corridor's.
        if self.nodes.last_use.get(&backward).is_some_and(|&u| u <= g) {
            self.nodes.values.remove(&backward);
        }
        let mut c = Arc::unwrap_or_clone(b);
        for (k, mut ck) in c.axis_iter_mut(Axis(0)).enumerate() {
            match held_index(k, first, len) {
                Some(i) => ndarray::Zip::from(&mut ck)
                    .and(f.index_axis(Axis(0), i))
                    .par_for_each(|x, &y| *x = x.max(y)),
                None => ck.par_map_inplace(|x| *x = x.max(big)),
            }
        }
        Ok(Field::Tube(Arc::new(c)))
    }

    /// The backward corridor tube to `target ∩ constraint` inside the arrival window, from the
    /// departure window's start on, constrained to `constraint`.
    pub(super) fn backward_tube(
        &mut self,
        v: &VehiclePlan,
        target: NodeId,
        constraint: NodeId,
        window: TubeWindow,
        st: &mut VehicleState,
    ) -> Result<Field, VerifyError> {
        let ctx = self.cx.ctx(v.model);
        let (shape, big, samples) = (ctx.shape.clone(), ctx.big, self.cx.samples);
        let tgt0 = self.nodes.value(v, target)?;
        let con = self.nodes.value(v, constraint)?;
        // Inside a corridor: reach the exit inside the arrival window from the departure
        // window's start on, staying in the satisfaction set (not in the forward tube:
        // a forward tube thinner than a cell has no node, and constraining to its nodes
        // would cut admitted trajectories out; the corridor node intersects cell-wise).
        let (after_forward, start) = match st.forward {
            Some((c, Some(w))) if c == constraint => (true, w.first),
            Some((c, None)) if c == constraint => {
                return Ok(Field::Tube(Arc::new(empty_tube(samples, &shape, big))));
            }
            _ => (false, 0),
        };
        let arrive = Field::intersection(vec![tgt0, con.clone()]);
        let mut buf = vec![0f32; shape.iter().product()];
        let mask: Vec<bool> = (0..samples)
            .map(|k| {
                k >= start
                    && if after_forward {
                        st.arrive.get(k).copied().unwrap_or(false)
                    } else {
                        arrive.nonempty_at(k, &shape, &mut buf)
                    }
            })
            .collect();
        drop(buf);
        let win = window::resolve(window, &mask, self.cx.step);
        if st.forward.is_some_and(|(c, _)| c == constraint) {
            st.arrival = win;
            if win.is_none() {
                self.warnings.push(no_arrival_warning(&v.name));
            }
        }
        let tube = match win {
            None => empty_tube(samples, &shape, big),
            Some(w) => {
                let tgt = |sub: usize, out: &mut [f32]| {
                    let k = start + sub;
                    if w.contains(k) { arrive.fill(k, &shape, out) } else { out.fill(big) }
                };
                let cst = |sub: usize, out: &mut [f32]| con.fill(start + sub, &shape, out);
                let (sub, secs) = self.cx.solve(SolveSpec {
                    vehicle: &v.name,
                    kind: PassKind::Corridor,
                    model: v.model,
                    reversed: false,
                    samples: w.last - start + 1,
                    target: Some(&tgt),
                    constraint: Some(&cst),
                    terminal: None,
                })?;
                st.corridor_seconds += secs;
                st.corridor_ran = true;
                embed(sub, samples, &shape, big, |k| (k >= start && k <= w.last).then(|| k - start))
            }
        };
        Ok(Field::Tube(Arc::new(tube)))
    }
}
