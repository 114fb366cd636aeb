//! The executor of `islc verify`: runs an optimized [`Plan`] with the HJ runtime, vehicle by
//! vehicle in priority order (`docs/src/semantics.md`, "The runtime"; the paper's §3
//! "Computational Approaches" and the passes of its public code), and produces the [`Report`]
//! and the results directory.
//!
//! Per vehicle, the plan's steps are interpreted in order; node values are [`Field`]s:
//! 1. **sets**: implicit surfaces on the model's grid; fixed set operations fold at once.
//! 2. **offline**: `R(G; C)` over the whole horizon (`ReachAvoid`, constant target and
//!    constraint), looked up in the [`Cache`] under a key that extends the plan's content hash
//!    with the runtime's scheme, precision and the grid actually used (`--grid` changes it); a
//!    miss is solved and stored; a corrupt entry is reported (W0501) and recomputed.
//! 3. **danger**: every *admitted* higher-priority corridor's x–y cells, swept over each sample
//!    interval and inflated by the safety distance (clearance, footprints, half the x–y cell
//!    diagonal, the higher vehicle's speed × half the step; [`super::danger`]), the pointwise
//!    minimum over vehicles. It stays an x–y field (`[n_times, n_x, n_y]`) broadcast lazily per
//!    sample. Vehicles that were not admitted are left out and reported (`verified_without`).
//! 4. **online**: `t_a` is the first sample at which `{V_off ≤ 0}` meets the danger set, `t_b`
//!    one sample past the last (capped at the horizon). `ReachAvoid` over `[0, t_b]` with target
//!    `G`, constraint `C ∩ Dᶜ` given per sample, and terminal value `V_off(t_b)`; the
//!    satisfaction tube is the online one for `t ≤ t_b` and the offline one after. No overlap:
//!    no online pass, `t_a = t_b = null`.
//! 5. **corridor** (the paper's passes 3 and 4): departure target `sat ∩ entry`; departure
//!    window by [`window::resolve`]; forward tube from the departure target, released only
//!    inside the window, constrained to the satisfaction tube (solved as a backward
//!    reach-avoid problem of the time-reversed model, with every field time-reversed); arrival
//!    window where a grid cell may meet both the forward tube and `exit ∩ sat`; backward
//!    reach-avoid tube to `exit ∩ sat` inside the arrival window, constrained to the
//!    satisfaction tube (not to the forward tube's nodes, which a thin forward tube lacks), from
//!    the departure start to the arrival end. The corridor node keeps both: its x–y **cells**
//!    ([`super::cells`]: every corner of every cell in which both tubes may be `≤ 0`), which
//!    danger sets are built from, and its value `max(forward, backward)` at the nodes, which
//!    controllers and plots use; `+big` (empty) outside `[departure start, arrival end]`. The
//!    corridor with its windows and cells is cached under [`corridor_cache_key`]: the Merkle
//!    hash of its plan node ([`crate::opt::hash::plan_node_hashes`]) covers its own sets,
//!    windows and satisfaction tube and, through its danger set, the clearance, footprints and
//!    the chain of higher-priority corridors, so a hit is exactly the corridor this run would
//!    compute (the runtime is deterministic). On a hit the corridor steps are skipped; the
//!    online pass that precedes them still runs (it is the satisfaction set the verdict and the
//!    results need), so a second run of an unchanged file costs its online passes alone.
//! 6. **verdict** ([`verdict_reason`]): feasible iff the entry and the exit hold grid nodes,
//!    `sat ∩ entry` is non-empty on a departure window, the vehicle has an arrival window, and
//!    its corridor cells have no hole in time. `entry_fraction` is the fraction of the entry
//!    set's grid nodes inside the satisfaction set at the window's first sample; without a
//!    window, the largest such fraction over all samples. A feasible vehicle is admitted: only
//!    admitted corridors are danger for lower vehicles.
//!
//! Memory: a value is dropped after the last step that reads it; a corridor that only later
//! danger sets read is kept as its x–y projection. On the reference grid (2.29 M nodes, one
//! 51-sample f32 tube = 468 MB) at most about five tubes are alive at once.

use super::corridor::corridor_replaceable;
use super::error::{VerifyError, warning_line};
use super::exec::{Context, Exec, Nodes, VehicleState};
use super::hooks::RunHooks;
use super::keys::{corridor_cache_key, scheme_name};
pub use super::options::RunOptions;
use super::progress::Progress;
use crate::check::hir::Hir;
use crate::diagnostic::{Diagnostic, Severity};
use crate::hj;
use crate::opt::plan::{Op, Phase, Plan};
use crate::results::{
    AxisInfo, CacheInfo, Manifest, RegionKind, Report, ResultsWriter, RunInfo, SchemeInfo, TimeInfo,
};
use ndarray::Array2;
use std::collections::BTreeMap;
use std::time::Instant;

/// A finished run.
#[derive(Debug)]
pub struct Outcome {
    pub report: Report,
    /// Warnings of the middle end (W03xx) and of the run (W05xx), in order.
    pub warnings: Vec<Diagnostic>,
    /// The manifest written, when there is a results directory.
    pub manifest: Option<Manifest>,
}

/// Lower and optimize `hir` (the default pipeline), then execute the plan.
pub fn verify(hir: &Hir, opts: &RunOptions, progress: &Progress) -> Result<Outcome, VerifyError> {
    let analysis = crate::opt::analyze(hir, "default")
        .map_err(|e| VerifyError::Analysis(vec![Diagnostic::internal(e.to_string())]))?;
    let diags = analysis.diagnostics.sorted();
    if diags.iter().any(Diagnostic::is_error) {
        return Err(VerifyError::Analysis(diags));
    }
    let mut outcome = execute(&analysis.plan, opts, progress)?;
    let mut warnings: Vec<Diagnostic> =
        diags.into_iter().filter(|d| d.severity == Severity::Warning).collect();
    let mut lines: Vec<String> = warnings.iter().map(warning_line).collect();
    lines.append(&mut outcome.report.warnings);
    outcome.report.warnings = lines;
    warnings.append(&mut outcome.warnings);
    outcome.warnings = warnings;
    Ok(outcome)
}

/// Execute `plan`. Every vehicle must use the same grid (the results directory has one).
pub fn execute(plan: &Plan, opts: &RunOptions, progress: &Progress) -> Result<Outcome, VerifyError> {
    run_plan(plan, opts, progress, None)
}

/// Execute `plan` with corridors held outside it ([`super::hooks`]; the manager's routes).
pub fn execute_with(
    plan: &Plan,
    opts: &RunOptions,
    progress: &Progress,
    hooks: &dyn RunHooks,
) -> Result<Outcome, VerifyError> {
    run_plan(plan, opts, progress, Some(hooks))
}

fn run_plan(
    plan: &Plan,
    opts: &RunOptions,
    progress: &Progress,
    hooks: Option<&dyn RunHooks>,
) -> Result<Outcome, VerifyError> {
    let started = Instant::now();
    let mut ex = Exec {
        cx: Context::new(plan, opts, progress, hooks, opts.accuracy)?,
        nodes: Nodes::new(plan),
        warnings: Vec::new(),
        admitted: BTreeMap::new(),
    };
    if ex.cx.accuracy != opts.accuracy {
        // Whose corridors are read, in priority order (none named for the manager's reservations).
        let mut avoided: Vec<String> = Vec::new();
        if hooks.is_none() {
            for s in plan.vehicles.iter().flat_map(|v| &v.steps) {
                if let Op::Danger { from, .. } = &s.op {
                    for f in from {
                        if !avoided.contains(f) {
                            avoided.push(f.clone());
                        }
                    }
                }
            }
        }
        ex.warnings.push(super::error::accuracy_raised_warning(opts.accuracy, &avoided));
    }
    let first = plan.vehicles.first().ok_or_else(|| VerifyError::Unsupported {
        vehicle: "-".into(),
        what: "the scenario has no vehicle".into(),
        span: None,
    })?;
    let m0 = &ex.cx.models[&first.model];
    let position = m0.model.position.ok_or_else(|| VerifyError::Unsupported {
        vehicle: first.name.clone(),
        what: format!("model `{}` declares no position axes (x, y)", m0.model.name),
        span: first.source.model,
    })?;
    for v in &plan.vehicles {
        let m = &ex.cx.models[&v.model];
        if m.spec != m0.spec || m.model.position != Some(position) {
            return Err(VerifyError::Unsupported {
                vehicle: v.name.clone(),
                what: "every vehicle must use the same grid and position axes".into(),
                span: v.source.model,
            });
        }
    }
    let axes: Vec<AxisInfo> =
        m0.model.states.iter().zip(&m0.spec.axes).map(|(s, a)| AxisInfo::new(s, a)).collect();
    let times: Vec<f64> = (0..plan.samples).map(|k| plan.time.sample(k)).collect();
    let mut writer = match &opts.out {
        Some(dir) => Some(ResultsWriter::create(
            dir,
            axes.clone(),
            position,
            times,
            plan.vehicles.iter().map(|v| v.name.clone()).collect(),
        )?),
        None => None,
    };
    // Room for the results, checked before any solve.
    if let Some(w) = &writer {
        let nodes: u64 = m0.shape.iter().map(|&n| n as u64).product();
        let tube = 4 * nodes * plan.samples as u64 + 128;
        let xy = 4 * (m0.shape[position[0]] * m0.shape[position[1]]) as u64 * plan.samples as u64 + 128;
        let mut planned = Vec::new();
        for v in &plan.vehicles {
            planned.push((format!("{}.satisfaction.npy", v.name), tube));
            planned.push((format!("{}.corridor.npy", v.name), tube));
            if v.tube.offline.is_some() {
                planned.push((format!("{}.offline.npy", v.name), tube));
            }
            planned.push((format!("{}.danger_xy.npy", v.name), xy));
        }
        w.ensure_space(&planned)?;
    }
    let mut road: Option<Array2<f32>> = None;
    let mut reports = Vec::new();
    let node_hashes = crate::opt::hash::plan_node_hashes(plan);
    // Online segments are cached by their node's hash; a serve run's danger comes from the
    // reservations, which the hash cannot name.
    if opts.cache.is_some() && hooks.is_none() {
        for v in &plan.vehicles {
            for s in v.steps.iter().filter(|s| matches!(s.op, Op::OnlineTube { .. })) {
                if let Some(h) = node_hashes.get(&s.node) {
                    let key =
                        super::keys::online_cache_key(h, &ex.cx.scheme, &ex.cx.ctx(v.model).spec, &plan.time);
                    ex.nodes.online_keys.insert(s.node, key);
                }
            }
        }
    }
    let replaceable = corridor_replaceable(plan);
    // Every entry the run may read, in the order it reads them (all are named by the plan's
    // content): a remote tier downloads those missing locally while the run works.
    if let Some(cache) = opts.cache.as_ref().filter(|_| hooks.is_none()) {
        let mut keys = Vec::new();
        for (vi, v) in plan.vehicles.iter().enumerate() {
            let grid = &ex.cx.ctx(v.model).spec;
            for s in &v.steps {
                match &s.op {
                    Op::OfflineTube { hash, .. } => {
                        keys.push(super::keys::cache_key(hash, &ex.cx.scheme, grid))
                    }
                    Op::OnlineTube { .. } => keys.extend(ex.nodes.online_keys.get(&s.node).cloned()),
                    _ => {}
                }
            }
            if let (true, Some(h)) = (replaceable[vi], node_hashes.get(&v.corridor)) {
                let corridor = corridor_cache_key(h, &ex.cx.scheme, grid, &plan.time);
                let cells = super::keys::cells_key(&corridor);
                keys.extend([corridor, cells]);
            }
        }
        cache.prefetch(&keys);
    }
    // The overall ETA's weights: each vehicle's planned tube passes, one per sample each (a
    // corridor counts as one pass), so a vehicle with online and corridor passes weighs more
    // than one whose tube is only offline.
    let weight = |v: &crate::opt::plan::VehiclePlan| -> usize {
        let tubes = v
            .steps
            .iter()
            .filter(|s| {
                matches!(
                    s.op,
                    Op::OfflineTube { .. }
                        | Op::Tube { .. }
                        | Op::OnlineTube { .. }
                        | Op::ForwardTube { .. }
                        | Op::BackwardTube { .. }
                        | Op::Corridor { .. }
                )
            })
            .count();
        tubes.max(1)
    };
    let weights: Vec<usize> = plan
        .vehicles
        .iter()
        .map(|v| if hooks.is_some_and(|h| h.placeholder() == v.vehicle) { 0 } else { weight(v) })
        .collect();
    let (total_weight, mut done_weight) = (weights.iter().sum::<usize>(), 0usize);
    let counted = weights.iter().filter(|&&w| w > 0).count();
    let mut finished = 0usize;
    let mut g = 0usize;
    for (vi, v) in plan.vehicles.iter().enumerate() {
        let mut st = VehicleState::default();
        if hooks.is_some_and(|h| h.placeholder() == v.vehicle) {
            // The reservations: their sets (the route may share them) and any other step the
            // route reads (`share` merges a route's offline tube with the placeholder's
            // backward tube when its rules fold away), never their corridor; admitted, no report.
            let needed = super::external::placeholder_steps_read(plan, v);
            for s in &v.steps {
                if s.phase == Phase::Sets || needed.contains(&s.node) {
                    ex.step(v, s, g, &mut st).map_err(|e| e.at_step(plan, v, s))?;
                }
                ex.nodes.release(g, false, Some(position));
                g += 1;
            }
            ex.admitted.insert(v.vehicle, true);
            ex.nodes.release(g, true, Some(position));
            g += 1;
            continue;
        }
        // A run with hooks: its corridor depends on the external corridors, which its plan hash cannot name.
        let corridor_key = match (&opts.cache, replaceable[vi], node_hashes.get(&v.corridor)) {
            _ if hooks.is_some() => None,
            (Some(_), true, Some(h)) => {
                Some(corridor_cache_key(h, &ex.cx.scheme, &ex.cx.ctx(v.model).spec, &plan.time))
            }
            _ => None,
        };
        let mut corridor_looked_up = false;
        for s in &v.steps {
            if s.phase == Phase::Corridor && !corridor_looked_up {
                corridor_looked_up = true;
                if let Some(key) = &corridor_key {
                    ex.cached_corridor(v, key, &mut st)?;
                }
            }
            if !(s.phase == Phase::Corridor && st.corridor_cached) {
                ex.step(v, s, g, &mut st).map_err(|e| e.at_step(plan, v, s))?;
            }
            ex.nodes.release(g, false, Some(position));
            g += 1;
        }
        if let Some(key) = &corridor_key
            && st.corridor_ran
            && !st.corridor_cached
        {
            ex.store_corridor(v, key, &st);
        }
        let report = ex.cx.finish_vehicle(&ex.nodes, v, &mut st, writer.as_mut(), &mut road, position)?;
        ex.cx.hand_back(&ex.nodes, v);
        ex.admitted.insert(v.vehicle, report.admitted);
        reports.push(report);
        finished += 1;
        done_weight += weights[vi];
        progress.overall(&v.name, [finished, counted], done_weight, total_weight, started.elapsed());
        ex.nodes.release(g, true, Some(position));
        g += 1;
    }
    if let (Some(w), Some(r)) = (writer.as_mut(), &road) {
        w.write_region(None, RegionKind::Road, &r.view())?;
    }
    // The run's total includes writing its results.
    if let Some(w) = writer.as_mut() {
        w.wait()?;
    }
    // The uploads of this run's entries end before its report counts them (a manager's
    // admissions do not wait: what a stopped manager had not uploaded is pending, `cache::tier`).
    if let Some(c) = opts.cache.as_ref().filter(|_| hooks.is_none()) {
        c.flush();
    }
    let s = &ex.cx.settings;
    let run = RunInfo {
        input: opts.input.clone(),
        grid: axes,
        grid_overridden: opts.grid_overridden,
        times: TimeInfo { horizon: plan.time.horizon, step: plan.time.step, samples: plan.samples },
        scheme: SchemeInfo {
            space: scheme_name(s.scheme).into(),
            time: s.integrator.display_name().into(),
            dissipation: match s.dissipation {
                hj::Dissipation::Global => "global-lax-friedrichs".into(),
                hj::Dissipation::Local => "local-lax-friedrichs".into(),
            },
            cfl: s.cfl,
            precision: "f32".into(),
            accuracy_asked: (ex.cx.accuracy != opts.accuracy).then(|| opts.accuracy.name().to_string()),
        },
        threads: rayon::current_num_threads(),
        cache: CacheInfo {
            enabled: opts.cache.is_some(),
            dir: opts.cache.as_ref().map(|c| c.dir().display().to_string()),
            remote: opts.cache.as_ref().and_then(|c| c.remote()).map(|r| r.info()),
        },
    };
    // The remote tier's warnings (W0507, W0508) are the run's.
    if let Some(c) = &opts.cache {
        ex.warnings.extend(c.take_warnings());
    }
    let warnings = std::mem::take(&mut ex.warnings);
    let report = Report::new(
        run,
        reports,
        started.elapsed().as_secs_f64(),
        warnings.iter().map(warning_line).collect(),
    );
    let manifest = match writer {
        Some(w) => Some(w.finish(&report)?),
        None => None,
    };
    Ok(Outcome { report, warnings, manifest })
}

/// Refuse a run of `hir` whose largest solve would not fit in memory (`--max-memory`, else the
/// physical memory), before any grid is allocated: one solve per vehicle, on its model's grid.
pub fn check_memory(hir: &Hir, max_memory: Option<u64>) -> Result<(), crate::hj::memory::OverBudget> {
    let solves = hir.vehicles.iter().map(|v| {
        let md = hir.model(v.model);
        crate::hj::memory::Solve {
            model: &md.model.name,
            grid: &md.grid,
            inputs: md.model.inputs.len() + md.model.disturbances.len(),
        }
    });
    crate::hj::memory::check_run(solves, hir.time.num_samples() as u64, max_memory)
}
