//! The plan interpreter's state and the steps shared by every phase: set evaluation, set
//! operations, liveness, whole-horizon tubes and the solver call.

use super::error::VerifyError;
use super::field::Field;
use super::hooks::RunHooks;
use super::keys::scheme_id;
use super::options::RunOptions;
use super::progress::Progress;
use super::window::SampleRange;
use crate::cache::{CacheLookup, corrupt_entry_warning};
use crate::check::hir::{ModelId, VehicleId};
use crate::diagnostic::Diagnostic;
use crate::hj::{self, Accuracy, Dynamics, Grid, Problem, SolverSettings, TimeField};
use crate::model::{GridSpec, Model, SetExpr, TimeSpec};
use crate::opt::plan::{Op, Plan, Step, VehiclePlan};
use crate::results::{self, PassKind, PassReport};
use crate::tlt::ir::{NodeId, TubeWindow};
use ndarray::{Array3, ArrayD, Axis, IxDyn};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::{Arc, OnceLock};
use std::time::Instant;

pub(super) struct ModelCtx {
    pub(super) model: Model,
    pub(super) spec: GridSpec,
    pub(super) grid: Grid,
    pub(super) shape: Vec<usize>,
    pub(super) forward: Dynamics<f32>,
    /// The reversed dynamics (`Dynamics::build(.., reversed = true)`), built on first use.
    pub(super) reversed: OnceLock<Dynamics<f32>>,
    pub(super) big: f32,
}

pub(super) type SampleFn<'a> = dyn Fn(usize, &mut [f32]) + Sync + 'a;

/// One solve: `samples` output samples, sample `s` of every field given by the closures.
pub(super) struct SolveSpec<'a> {
    pub(super) vehicle: &'a str,
    pub(super) kind: PassKind,
    pub(super) model: ModelId,
    pub(super) reversed: bool,
    pub(super) samples: usize,
    pub(super) target: Option<&'a SampleFn<'a>>,
    pub(super) constraint: Option<&'a SampleFn<'a>>,
    pub(super) terminal: Option<ndarray::ArrayViewD<'a, f32>>,
}

#[derive(Default)]
pub(super) struct VehicleState {
    pub(super) passes: Vec<PassReport>,
    pub(super) t_a: Option<f64>,
    pub(super) t_b: Option<f64>,
    pub(super) danger: Option<Arc<Array3<f32>>>,
    /// The forward corridor tube that was solved: its constraint node and departure window.
    /// Not its value: that stays in the plan's values only until its last reader (the corridor
    /// node), so it is not held through the rest of the vehicle (0.44 GiB on the reference grid).
    pub(super) forward: Option<(NodeId, Option<SampleRange>)>,
    pub(super) departure: Option<SampleRange>,
    pub(super) arrival: Option<SampleRange>,
    pub(super) corridor_seconds: f64,
    pub(super) corridor_ran: bool,
    /// The corridor came from the cache (its steps were skipped).
    pub(super) corridor_cached: bool,
    /// Per sample: whether the forward tube inside the satisfaction set may meet the exit (the
    /// arrival window is resolved over these).
    pub(super) arrive: Vec<bool>,
    /// The largest margins kept to an admitted higher vehicle.
    pub(super) margins: Option<results::Margins>,
    /// Each admitted higher vehicle's danger set, `[n_times, n_x, n_y]`, by name.
    pub(super) danger_parts: Vec<(String, Arc<Array3<f32>>)>,
    /// The online pass's offline tube and target, when one ran.
    pub(super) online: Option<OnlineInputs>,
    /// Higher vehicles whose corridors were left out (not admitted).
    pub(super) verified_without: Vec<String>,
}

/// A higher-priority corridor a danger step reads.
pub(super) struct HigherCorridor {
    pub(super) node: NodeId,
    pub(super) vehicle: VehicleId,
    pub(super) name: String,
    pub(super) footprint: f64,
}

/// What an online pass reads besides its constraint, kept so that a verdict can re-run it with
/// less danger (to find the vehicles that block).
#[derive(Clone, Copy)]
pub(super) struct OnlineInputs {
    pub(super) offline: NodeId,
    pub(super) target: NodeId,
}

/// What every step of a run reads and none changes: the options, the solver, the models and
/// the plan's clock, and who the vehicles are. Built once, before the first step
/// ([`Context::new`]); a phase that needs only this takes `&Context`.
pub(super) struct Context<'a> {
    pub(super) opts: &'a RunOptions,
    pub(super) progress: &'a Progress,
    pub(super) settings: SolverSettings,
    pub(super) scheme: String,
    /// The preset the run is solved at: the one asked for, raised to `high` where a corridor
    /// is read ([`Context::new`]).
    pub(super) accuracy: Accuracy,
    pub(super) models: BTreeMap<ModelId, ModelCtx>,
    pub(super) samples: usize,
    pub(super) step: f64,
    /// Per model: the planar speed bound of its dynamics.
    pub(super) speeds: BTreeMap<ModelId, f64>,
    /// Each vehicle's model.
    pub(super) vehicle_models: BTreeMap<VehicleId, ModelId>,
    /// A caller's changes to the run ([`super::hooks`]; the manager's routes).
    pub(super) hooks: Option<&'a dyn RunHooks>,
    /// Every step of the plan by node: a vehicle reads nodes that an earlier vehicle's steps
    /// compute (`share`), and messages name them by those steps.
    pub(super) steps_by_node: BTreeMap<NodeId, &'a Step>,
}

/// The plan's node values, and when each is last read: what the steps write and read.
#[derive(Default)]
pub(super) struct Nodes {
    pub(super) values: BTreeMap<NodeId, Field>,
    pub(super) exprs: BTreeMap<NodeId, SetExpr>,
    /// Per node: the global index of the last step or vehicle end reading it ([`Nodes::new`]).
    pub(super) last_use: BTreeMap<NodeId, usize>,
    /// The same, counting only the reads that are not danger steps.
    pub(super) non_danger_use: BTreeMap<NodeId, usize>,
    /// Per corridor node: its x–y cells `[n_times, n_x, n_y]` (see [`super::cells`]).
    pub(super) cells_xy: BTreeMap<NodeId, Arc<Array3<f32>>>,
    /// Cache keys of the online segments, by online node (empty without a cache or in serve).
    pub(super) online_keys: BTreeMap<NodeId, String>,
}

/// The plan interpreter: the run's context, its node values, and what it has found so far.
pub(super) struct Exec<'a> {
    pub(super) cx: Context<'a>,
    pub(super) nodes: Nodes,
    pub(super) warnings: Vec<Diagnostic>,
    /// Per vehicle: whether it was admitted (feasible), once its verdict is known.
    pub(super) admitted: BTreeMap<VehicleId, bool>,
}

pub(super) fn operands(op: &Op) -> Vec<NodeId> {
    match op {
        Op::EvalSet { .. } => vec![],
        Op::Complement { of } => vec![*of],
        Op::Intersection { of } | Op::Union { of } => of.clone(),
        Op::OfflineTube { target, constraint, .. } | Op::Tube { target, constraint, .. } => {
            target.iter().copied().chain([*constraint]).collect()
        }
        Op::Danger { corridors, .. } => corridors.clone(),
        Op::OnlineTube { offline, target, constraint, .. } => vec![*offline, *target, *constraint],
        Op::ForwardTube { source, constraint, .. } => vec![*source, *constraint],
        Op::BackwardTube { target, constraint, .. } => vec![*target, *constraint],
        Op::Corridor { forward, backward } => vec![*forward, *backward],
    }
}

/// Nodes a vehicle's end (verdict and outputs) reads.
pub(super) fn end_reads(v: &VehiclePlan) -> Vec<NodeId> {
    let mut r = vec![v.satisfaction, v.entry, v.exit, v.corridor];
    if let Some(o) = &v.tube.offline {
        r.push(o.node);
    }
    for s in &v.steps {
        // The rules' node (an explanation of an infeasible verdict reads it): the constraint
        // of the offline tube, or of the whole tube when there is no online segment.
        if let Op::OfflineTube { constraint, .. } | Op::Tube { constraint, .. } = &s.op {
            r.push(*constraint);
        }
        if matches!(s.op, Op::Danger { .. }) {
            r.push(s.node);
        }
        // A verdict may re-run the online pass with less danger (which vehicles block).
        if let Op::OnlineTube { offline, target, .. } = &s.op {
            r.extend([*offline, *target]);
        }
    }
    r
}

impl<'a> Context<'a> {
    /// The context of a run of `plan`: every model's grid and dynamics (a grid or dynamics
    /// that cannot be built is a diagnostic on the model, before any solve).
    pub(super) fn new(
        plan: &'a Plan,
        opts: &'a RunOptions,
        progress: &'a Progress,
        hooks: Option<&'a dyn RunHooks>,
        accuracy: Accuracy,
    ) -> Result<Self, VerifyError> {
        // A corridor that a lower vehicle avoids (or that the manager keeps as a reservation)
        // is an over-approximation others trust: never solved below `high`
        // ([`Accuracy::for_corridors`]). Its tube chain starts at the vehicle's own tubes, so
        // the whole run is raised.
        let accuracy = super::keys::run_accuracy(plan, hooks.is_some(), accuracy);
        let settings = SolverSettings::with_accuracy(accuracy);
        let scheme = scheme_id(&settings);
        let mut models = BTreeMap::new();
        let mut speeds = BTreeMap::new();
        for pm in &plan.models {
            let user = plan.vehicles.iter().find(|v| v.model == pm.id);
            let grid = Grid::new(&pm.grid).map_err(|source| VerifyError::Solve {
                vehicle: user.map(|v| v.name.clone()).unwrap_or_default(),
                pass: PassKind::Offline,
                source,
                labels: pm
                    .source
                    .grid
                    .map(|s| (s, format!("the grid of `{}`", pm.model.name)))
                    .into_iter()
                    .collect(),
            })?;
            let forward = Dynamics::new(&pm.model, &grid)
                .map_err(|source| super::error::dynamics_error(plan, &pm.model, &pm.source, pm.id, source))?;
            if let Some(p) = pm.model.position {
                speeds.insert(pm.id, forward.max_planar_speed(p));
            }
            let ctx = ModelCtx {
                model: pm.model.clone(),
                spec: pm.grid.clone(),
                shape: grid.shape().to_vec(),
                big: grid.big() as f32,
                grid,
                forward,
                reversed: OnceLock::new(),
            };
            models.insert(pm.id, ctx);
        }
        Ok(Context {
            opts,
            progress,
            scheme,
            settings,
            accuracy,
            models,
            samples: plan.samples,
            step: plan.time.step,
            speeds,
            vehicle_models: plan.vehicles.iter().map(|v| (v.vehicle, v.model)).collect(),
            hooks,
            steps_by_node: plan.vehicles.iter().flat_map(|v| &v.steps).map(|s| (s.node, s)).collect(),
        })
    }

    pub(super) fn ctx(&self, m: ModelId) -> &ModelCtx {
        &self.models[&m]
    }

    /// The step computing node `n`: `v`'s own, or an earlier vehicle's that `v` shares.
    pub(super) fn step_of<'s>(&'s self, v: &'s VehiclePlan, n: NodeId) -> Option<&'s Step> {
        v.steps.iter().find(|s| s.node == n).or_else(|| self.steps_by_node.get(&n).copied())
    }

    /// The name of a set leaf's `eval-set` step (for messages).
    pub(super) fn set_name(&self, v: &VehiclePlan, n: NodeId) -> String {
        match self.step_of(v, n).map(|s| &s.op) {
            Some(Op::EvalSet { name, .. }) => name.clone(),
            _ => n.to_string(),
        }
    }

    /// The `eval-set` steps of the sets `v` reads: its own and those of earlier vehicles it
    /// shares (through any of its steps).
    pub(super) fn eval_sets_read<'s>(&'s self, v: &'s VehiclePlan) -> Vec<&'s Step> {
        let mut seen: std::collections::BTreeSet<NodeId> = v.steps.iter().map(|s| s.node).collect();
        let mut todo: Vec<NodeId> = v.steps.iter().flat_map(|s| operands(&s.op)).collect();
        todo.extend(end_reads(v));
        let mut out: Vec<&Step> = v.steps.iter().filter(|s| matches!(s.op, Op::EvalSet { .. })).collect();
        while let Some(n) = todo.pop() {
            if !seen.insert(n) {
                continue;
            }
            // Not through another vehicle's danger: the sets of its corridor are its own.
            if let Some(s) = self.steps_by_node.get(&n).copied()
                && !matches!(s.op, Op::Danger { .. } | Op::Corridor { .. })
            {
                if matches!(s.op, Op::EvalSet { .. }) {
                    out.push(s);
                }
                todo.extend(operands(&s.op));
            }
        }
        out
    }

    pub(super) fn periodic(&self, m: ModelId) -> Vec<bool> {
        self.ctx(m).spec.axes.iter().map(|a| a.periodic).collect()
    }

    pub(super) fn solve(&self, s: SolveSpec<'_>) -> Result<(ArrayD<f32>, f64), VerifyError> {
        // Every pass comes here: an embedder's stop is honoured before any of its work.
        if self.progress.interrupted() {
            return Err(VerifyError::Interrupted);
        }
        let err = |source| VerifyError::Solve {
            vehicle: s.vehicle.to_string(),
            pass: s.kind,
            source,
            labels: vec![],
        };
        let ctx = &self.models[&s.model];
        if s.reversed && ctx.reversed.get().is_none() {
            let rev = Dynamics::build(&ctx.model, &ctx.grid, hj::Dissipation::Global, true).map_err(err)?;
            // A run's steps are sequential: nobody else sets it meanwhile.
            let _ = ctx.reversed.set(rev);
        }
        let dy = if s.reversed { ctx.reversed.get().expect("invariant: built above") } else { &ctx.forward };
        let times = TimeSpec { horizon: (s.samples - 1) as f64 * self.step, step: self.step };
        let problem = match (s.target, s.terminal) {
            (None, None) => Problem::Invariance { constraint: tf(s.constraint) },
            (target, terminal) => {
                Problem::ReachAvoid { target: tf(target), constraint: tf(s.constraint), terminal }
            }
        };
        let mut pp = self.progress.pass(s.vehicle, s.kind, s.samples);
        let started = Instant::now();
        let tube = {
            let mut cb = |p: &hj::Progress| pp.update(p.done, p.samples);
            hj::solve(&ctx.grid, dy, &self.settings, &times, &problem, &mut cb).map_err(err)?
        };
        pp.finish();
        Ok((tube.values, started.elapsed().as_secs_f64()))
    }

    /// A tube of the whole horizon from the cache, with its metadata; a corrupt entry or one of
    /// the wrong shape is W0501 and `None` (the caller recomputes it and rewrites the entry).
    pub(super) fn cached(
        &self,
        v: &VehiclePlan,
        key: &str,
        kind: PassKind,
        warnings: &mut Vec<Diagnostic>,
    ) -> Result<Option<(Field, f64, serde_json::Value)>, VerifyError> {
        let Some(cache) = &self.opts.cache else { return Ok(None) };
        let started = Instant::now();
        let mut expected = vec![self.samples];
        expected.extend_from_slice(&self.ctx(v.model).shape);
        match cache.get(key)? {
            CacheLookup::Hit(t) if t.values.shape() == expected.as_slice() => {
                let secs = started.elapsed();
                self.progress.cached(&v.name, kind, secs);
                Ok(Some((Field::Tube(Arc::new(t.values)), secs.as_secs_f64(), t.meta)))
            }
            CacheLookup::Hit(t) => {
                let reason = format!("shape {:?}, expected {expected:?}", t.values.shape());
                warnings.push(corrupt_entry_warning(&cache.entry_path(key)?, &reason));
                Ok(None)
            }
            CacheLookup::Miss => Ok(None),
            CacheLookup::Corrupt(reason) => {
                warnings.push(corrupt_entry_warning(&cache.entry_path(key)?, &reason));
                Ok(None)
            }
        }
    }

    pub(super) fn position(&self, v: &VehiclePlan) -> Result<[usize; 2], VerifyError> {
        let ctx = self.ctx(v.model);
        ctx.model.position.ok_or_else(|| VerifyError::Unsupported {
            vehicle: v.name.clone(),
            what: format!("model `{}` declares no position axes (x, y)", ctx.model.name),
            span: None,
        })
    }

    /// A tube over the whole horizon: `reach` (reach-avoid) or `rci` (invariance), with a
    /// bounded window turning the target (or constraint) on only at the samples inside it.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn whole_tube(
        &self,
        nodes: &Nodes,
        v: &VehiclePlan,
        kind: PassKind,
        tube: &str,
        target: Option<NodeId>,
        constraint: NodeId,
        window: TubeWindow,
    ) -> Result<(ArrayD<f32>, f64), VerifyError> {
        let ctx = self.ctx(v.model);
        let (shape, big) = (ctx.shape.clone(), ctx.big);
        let step = self.step;
        let inside = move |k: usize| match window {
            TubeWindow::Horizon => true,
            TubeWindow::Within { lo, hi } => {
                let t = k as f64 * step;
                t >= lo - 1e-9 && t <= hi + 1e-9
            }
            TubeWindow::WithinEarliest { .. } => true,
        };
        if matches!(window, TubeWindow::WithinEarliest { .. }) {
            return Err(VerifyError::Unsupported {
                vehicle: v.name.clone(),
                what: "a tube other than a corridor has an 'earliest feasible' window".into(),
                span: None,
            });
        }
        let con = nodes.value(v, constraint)?;
        let rci = tube == "rci";
        let tgt = match target {
            Some(t) if !rci => Some(nodes.value(v, t)?),
            _ => None,
        };
        let cst = |k: usize, out: &mut [f32]| {
            if rci && !inside(k) { out.fill(-big) } else { con.fill(k, &shape, out) }
        };
        let tg = |k: usize, out: &mut [f32]| match &tgt {
            Some(t) if inside(k) => t.fill(k, &shape, out),
            _ => out.fill(big),
        };
        self.solve(SolveSpec {
            vehicle: &v.name,
            kind,
            model: v.model,
            reversed: false,
            samples: self.samples,
            target: if rci { None } else { Some(&tg) },
            constraint: Some(&cst),
            terminal: None,
        })
    }
}

impl Nodes {
    /// No values yet, and the liveness of `plan`'s nodes: global indices of steps, with one
    /// extra index per vehicle end.
    pub(super) fn new(plan: &Plan) -> Self {
        let mut nodes = Nodes::default();
        let mut g = 0usize;
        for v in &plan.vehicles {
            for s in &v.steps {
                for n in operands(&s.op) {
                    nodes.last_use.insert(n, g);
                    if !matches!(s.op, Op::Danger { .. }) {
                        nodes.non_danger_use.insert(n, g);
                    }
                }
                g += 1;
            }
            for n in end_reads(v) {
                nodes.last_use.entry(n).and_modify(|e| *e = (*e).max(g)).or_insert(g);
                nodes.non_danger_use.entry(n).and_modify(|e| *e = (*e).max(g)).or_insert(g);
            }
            g += 1;
        }
        nodes
    }

    pub(super) fn value(&self, v: &VehiclePlan, n: NodeId) -> Result<Field, VerifyError> {
        self.values.get(&n).cloned().ok_or_else(|| VerifyError::Unsupported {
            vehicle: v.name.clone(),
            what: format!("{n} is read before it is computed (internal error)"),
            span: None,
        })
    }

    /// Drop values nobody reads after global index `g`; at a vehicle's end, keep a corridor that
    /// only danger steps read as its x–y projection.
    pub(super) fn release(&mut self, g: usize, vehicle_end: bool, position: Option<[usize; 2]>) {
        let dead: Vec<NodeId> =
            self.values.keys().copied().filter(|n| self.last_use.get(n).is_none_or(|&u| u <= g)).collect();
        for n in dead {
            self.values.remove(&n);
        }
        if !vehicle_end {
            return;
        }
        let Some(position) = position else { return };
        let project: Vec<NodeId> = self
            .values
            .iter()
            .filter(|(n, f)| {
                self.non_danger_use.get(n).is_none_or(|&u| u <= g) && matches!(f, Field::Tube(_))
            })
            .map(|(n, _)| *n)
            .collect();
        for n in project {
            if let Some(Field::Tube(t)) = self.values.remove(&n) {
                let xy = results::project_tube_xy(&t.view(), position);
                self.values.insert(n, Field::Xy { xy: Arc::new(xy), axes: position });
            }
        }
    }

    /// Intersection; when every operand is a tube read for the last time, computed in place.
    pub(super) fn intersection(
        &mut self,
        v: &VehiclePlan,
        g: usize,
        of: &[NodeId],
    ) -> Result<Field, VerifyError> {
        let fields: Vec<Field> = of.iter().map(|n| self.value(v, *n)).collect::<Result<_, _>>()?;
        if fields.len() < 2 || !fields.iter().all(|f| matches!(f, Field::Tube(_))) {
            return Ok(Field::intersection(fields));
        }
        drop(fields);
        let mut tubes: Vec<Arc<ArrayD<f32>>> = Vec::new();
        for n in of {
            let dies = self.last_use.get(n).is_some_and(|&u| u <= g);
            let f = if dies { self.values.remove(n) } else { self.values.get(n).cloned() };
            if let Some(Field::Tube(t)) = f {
                tubes.push(t);
            }
        }
        let mut it = tubes.into_iter();
        let mut acc = Arc::unwrap_or_clone(it.next().expect("invariant: at least two operands"));
        for t in it {
            let (a, b) = (acc.as_slice_mut(), t.as_slice());
            match (a, b) {
                (Some(a), Some(b)) => a.par_iter_mut().zip(b.par_iter()).for_each(|(x, &y)| *x = x.max(y)),
                _ => ndarray::Zip::from(&mut acc).and(&*t).for_each(|x, &y| *x = x.max(y)),
            }
        }
        Ok(Field::Tube(Arc::new(acc)))
    }

    /// The x–y projection of a node's value, `[n_times, n_x, n_y]` (`samples` samples of
    /// `shape`: a static set is repeated).
    pub(super) fn xy_of(
        &self,
        v: &VehiclePlan,
        n: NodeId,
        position: [usize; 2],
        (samples, shape): (usize, &[usize]),
    ) -> Result<Arc<Array3<f32>>, VerifyError> {
        Ok(match self.value(v, n)? {
            Field::Xy { xy, axes } if axes == position => xy,
            Field::Tube(t) => Arc::new(results::project_tube_xy(&t.view(), position)),
            f => {
                let t = f.to_tube(samples, shape);
                Arc::new(results::project_tube_xy(&t.view(), position))
            }
        })
    }
}

pub(super) fn tf<'a>(f: Option<&'a SampleFn<'a>>) -> TimeField<'a, f32> {
    match f {
        Some(f) => TimeField::PerSample(f),
        None => TimeField::None,
    }
}

/// A tube that is empty (`+big`) at every sample.
pub(super) fn empty_tube(samples: usize, shape: &[usize], big: f32) -> ArrayD<f32> {
    let mut full = vec![samples];
    full.extend_from_slice(shape);
    ArrayD::from_elem(IxDyn(&full), big)
}

/// A full tube whose sample `k` is `sub`'s sample `map(k)`, and empty where `map` is `None`.
///
/// When `map` places `sub`'s samples in order on one run of samples (`k ↦ k − first` on
/// `first..first + len`, as a backward corridor tube's does), `sub`'s own buffer is grown and
/// its values moved into place: the tube and its embedding are never both in memory (on the
/// reference grid that was up to a second 468 MB tube at a corridor pass's peak; glibc grows
/// a buffer that large by remapping its pages, without a copy).
pub(super) fn embed(
    sub: ArrayD<f32>,
    samples: usize,
    shape: &[usize],
    big: f32,
    map: impl Fn(usize) -> Option<usize>,
) -> ArrayD<f32> {
    let len = sub.len_of(Axis(0));
    let n: usize = shape.iter().product();
    let first = (0..samples).find(|&k| map(k).is_some());
    let run = first.filter(|&f| {
        f + len <= samples && (0..samples).all(|k| map(k) == (f..f + len).contains(&k).then(|| k - f))
    });
    if let Some(f) = run
        && sub.shape()[1..] == *shape
        && sub.is_standard_layout()
    {
        let (mut values, offset) = sub.into_raw_vec_and_offset();
        let offset = offset.unwrap_or(0);
        if offset != 0 || values.len() != len * n {
            values = values[offset..][..len * n].to_vec();
        }
        // Growing at the end keeps the buffer (a large one is remapped, not copied).
        values.resize(samples * n, big);
        values.copy_within(0..len * n, f * n);
        values[..f * n].fill(big);
        let mut full = vec![samples];
        full.extend_from_slice(shape);
        return ArrayD::from_shape_vec(IxDyn(&full), values).expect("invariant: buffer has the tube's size");
    }
    let mut out = empty_tube(samples, shape, big);
    for k in 0..samples {
        if let Some(s) = map(k) {
            out.index_axis_mut(Axis(0), k).assign(&sub.index_axis(Axis(0), s));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::ShapeBuilder;

    /// `embed` as it was before it reused `sub`'s buffer: the reference for every map.
    fn embed_by_copy(
        sub: &ArrayD<f32>,
        samples: usize,
        shape: &[usize],
        big: f32,
        map: impl Fn(usize) -> Option<usize>,
    ) -> ArrayD<f32> {
        let mut out = empty_tube(samples, shape, big);
        for k in 0..samples {
            if let Some(s) = map(k) {
                out.index_axis_mut(Axis(0), k).assign(&sub.index_axis(Axis(0), s));
            }
        }
        out
    }

    #[test]
    fn embedding_in_place_gives_the_copy_bit_for_bit() {
        let shape = [4, 3];
        let big = 7.5f32;
        for len in 1..=6 {
            let sub = ArrayD::from_shape_fn(IxDyn(&[len, 4, 3]), |ix| {
                -((ix[0] * 12 + ix[1] * 3 + ix[2]) as f32) - 0.5
            });
            for start in 0..=(6 - len) {
                let shift = |k: usize| (start..start + len).contains(&k).then(|| k - start);
                let want = embed_by_copy(&sub, 6, &shape, big, shift);
                assert_eq!(embed(sub.clone(), 6, &shape, big, shift), want, "len {len} start {start}");
                // The same run given by a Fortran-order or offset (sliced) buffer.
                let mut f = ArrayD::zeros(IxDyn(&[len, 4, 3]).f());
                f.assign(&sub);
                assert_eq!(embed(f, 6, &shape, big, shift), want);
                let mut wide = ArrayD::from_elem(IxDyn(&[len + 2, 4, 3]), 1.0f32);
                wide.slice_axis_mut(Axis(0), ndarray::Slice::from(1..len + 1)).assign(&sub);
                wide.slice_axis_inplace(Axis(0), ndarray::Slice::from(1..len + 1));
                assert_eq!(embed(wide, 6, &shape, big, shift), want);
            }
        }
        // Maps that are not one run in order take the general path: reversed, with a gap,
        // repeated, cut short, or none at all.
        let sub = ArrayD::from_shape_fn(IxDyn(&[3, 4, 3]), |ix| (ix[0] * 100 + ix[1] * 10 + ix[2]) as f32);
        let maps: [&dyn Fn(usize) -> Option<usize>; 5] = [
            &|k| (k < 3).then(|| 2 - k),
            &|k| match k {
                0 => Some(0),
                2 => Some(1),
                3 => Some(2),
                _ => None,
            },
            &|k| (k < 4).then_some(0),
            &|k| (1..3).contains(&k).then(|| k - 1),
            &|_| None,
        ];
        for (i, map) in maps.iter().enumerate() {
            assert_eq!(
                embed(sub.clone(), 6, &shape, big, map),
                embed_by_copy(&sub, 6, &shape, big, map),
                "map {i}"
            );
        }
    }

    #[test]
    fn reversed_dynamics_negate_every_coefficient() {
        // The corridor's forward tubes are backward tubes of the reversed dynamics: hj's own
        // reversal negates f, G and H exactly, and keeps the dissipation and the time step.
        let m = crate::tlt::testing::bicycle(0.32);
        let grid = hj::Grid::new(&crate::tlt::testing::grid()).expect("grid");
        let fwd = Dynamics::<f32>::new(&m, &grid).expect("dynamics");
        let rev = Dynamics::<f32>::build(&m, &grid, hj::Dissipation::Global, true).expect("dynamics");
        assert!(rev.reversed && !fwd.reversed);
        assert_eq!(rev.cfl_rate, fwd.cfl_rate);
        assert_eq!(rev.alpha, fwd.alpha);
        let neg = |c: &hj::Coef<f32>| match c {
            hj::Coef::Zero => hj::Coef::Zero,
            hj::Coef::Const(x) => hj::Coef::Const(-x),
            hj::Coef::Table { data, strides } => {
                hj::Coef::Table { data: data.iter().map(|x| -x).collect(), strides: strides.clone() }
            }
        };
        for (a, b) in fwd.f.iter().zip(&rev.f) {
            assert_eq!(&neg(a), b);
        }
        for (ca, cb) in fwd.controls.iter().zip(&rev.controls) {
            for (a, b) in ca.coef.iter().zip(&cb.coef) {
                assert_eq!(&neg(a), b);
            }
        }
    }
}
