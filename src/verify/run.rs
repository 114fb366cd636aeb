//! The executor of `islc verify`: runs an optimized [`Plan`] with the HJ runtime, vehicle by
//! vehicle in priority order (ISL.md §3 "Runtime", the paper's §3 "Computational Approaches"
//! and the passes of its public code), and produces the [`Report`] and the results directory.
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

use super::cache::{Cache, CacheError, CacheLookup, corrupt_entry_warning};
use super::field::Field;
use super::output::{
    self, AxisInfo, BoxKind, CacheInfo, Manifest, OutputError, PassKind, PassReport, RegionKind, Report,
    ResultsWriter, RunInfo, SchemeInfo, TimeInfo, TubeKind, VehicleReport,
};
use super::progress::Progress;
use super::window::{self, SampleRange};
use crate::check::hir::{Hir, ModelId};
use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic, Severity};
use crate::hj::{self, Accuracy, Dynamics, Grid, Problem, Scheme, SolveError, SolverSettings, TimeField};
use crate::model::{AffineDynamics, Expr, GridSpec, Model, SetExpr, TimeSpec, UnaryOp};
use crate::opt::plan::{Op, Phase, Plan, Step, VehiclePlan};
use crate::tlt::ir::{NodeId, TubeWindow};
use ndarray::{Array2, Array3, ArrayD, Axis, IxDyn};
use rayon::prelude::*;
use serde_json::json;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// Bumped when the executor's meaning of an offline tube changes (part of the cache key).
pub const EXECUTOR_VERSION: u32 = 1;

/// Bumped when the meaning of a cached corridor changes (part of corridor keys only):
/// 2 = cell-wise corridors, backward tube inside the satisfaction set, swept and inflated
/// danger sets, only admitted vehicles' corridors.
pub const CORRIDOR_RULE_VERSION: u32 = 2;

/// How to run.
#[derive(Debug)]
pub struct RunOptions {
    pub accuracy: Accuracy,
    /// `None`: `--no-cache` (or the cache is unavailable).
    pub cache: Option<Cache>,
    /// The results directory; `None` writes no files.
    pub out: Option<PathBuf>,
    /// The input file as given (recorded in the report).
    pub input: String,
    /// Whether `--grid` / `--grid-scale` changed the file's grid.
    pub grid_overridden: bool,
}

/// A finished run.
#[derive(Debug)]
pub struct Outcome {
    pub report: Report,
    /// Warnings of the middle end (W03xx) and of the run (W05xx), in order.
    pub warnings: Vec<Diagnostic>,
    /// The manifest written, when there is a results directory.
    pub manifest: Option<Manifest>,
}

#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    #[error("the specification has errors")]
    Analysis(Vec<Diagnostic>),
    #[error("{vehicle}: the {pass} pass failed: {source}")]
    Solve { vehicle: String, pass: PassKind, source: SolveError },
    #[error(transparent)]
    Cache(#[from] CacheError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{vehicle}: {what}")]
    Unsupported { vehicle: String, what: String },
}

impl IntoDiagnostic for VerifyError {
    fn into_diagnostic(self) -> Diagnostic {
        match self {
            VerifyError::Analysis(mut ds) => {
                ds.retain(Diagnostic::is_error);
                ds.into_iter()
                    .next()
                    .unwrap_or_else(|| Diagnostic::internal("analysis failed without an error diagnostic"))
            }
            VerifyError::Solve { vehicle, pass, source } => {
                let code = source.code();
                Diagnostic::error(code, format!("the {pass} pass of `{vehicle}` failed"))
                    .with_note(source.to_string())
                    .with_help(
                        "coarsen the grid with `--grid AXIS=N,...` or `--grid-scale F`, or check the model",
                    )
            }
            VerifyError::Cache(e) => e.into_diagnostic(),
            VerifyError::Output(e) => e.into_diagnostic(),
            VerifyError::Unsupported { vehicle, what } => {
                Diagnostic::error(Code::E0505, format!("`{vehicle}` cannot be executed: {what}"))
                    .with_help("simplify the specification, or run `islc tlt` to see the plan")
            }
        }
    }
}

/// `--grid AXIS=N,...` or `--grid-scale F`.
#[derive(Clone, Debug, PartialEq)]
pub enum GridOverride {
    Counts(Vec<(String, usize)>),
    Scale(f64),
}

impl GridOverride {
    /// Parse `x=11,y=11,theta=11`.
    pub fn parse_counts(s: &str) -> Result<GridOverride, String> {
        let mut out = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (name, n) = part
                .split_once('=')
                .ok_or_else(|| format!("`{part}` is not AXIS=N (e.g. `--grid x=11,y=11`)"))?;
            let n: usize =
                n.trim().parse().map_err(|_| format!("`{}` in `{part}` is not a node count", n.trim()))?;
            if n < 2 {
                return Err(format!("axis `{}` needs at least 2 nodes, not {n}", name.trim()));
            }
            out.push((name.trim().to_string(), n));
        }
        if out.is_empty() {
            return Err("`--grid` needs at least one AXIS=N".into());
        }
        Ok(GridOverride::Counts(out))
    }

    /// Apply to every model of `hir`; returns whether anything changed. Unknown axis names are
    /// an error.
    pub fn apply(&self, hir: &mut Hir) -> Result<bool, String> {
        let mut changed = false;
        match self {
            GridOverride::Counts(counts) => {
                for (name, n) in counts {
                    let mut found = false;
                    for m in &mut hir.models {
                        if let Some(i) = m.model.state_index(name) {
                            found = true;
                            changed |= m.grid.axes[i].n != *n;
                            m.grid.axes[i].n = *n;
                        }
                    }
                    if !found {
                        let known: Vec<String> = hir
                            .models
                            .iter()
                            .flat_map(|m| m.model.states.iter().map(|s| s.name.clone()))
                            .collect::<std::collections::BTreeSet<_>>()
                            .into_iter()
                            .collect();
                        return Err(format!("no grid axis `{name}` (axes: {})", known.join(", ")));
                    }
                }
            }
            GridOverride::Scale(f) => {
                if !(f.is_finite() && *f > 0.0) {
                    return Err(format!("grid scale {f} must be a positive number"));
                }
                for m in &mut hir.models {
                    for a in &mut m.grid.axes {
                        let n = ((a.n as f64) * f).round().max(2.0) as usize;
                        changed |= n != a.n;
                        a.n = n;
                    }
                }
            }
        }
        Ok(changed)
    }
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

/// `W0501: message (note; note)`.
pub fn warning_line(d: &Diagnostic) -> String {
    let mut s = format!("{}: {}", d.code, d.message);
    if !d.notes.is_empty() {
        s.push_str(&format!(" ({})", d.notes.join("; ")));
    }
    s
}

/// The scheme id used in cache keys and reports, e.g. `weno3-tvdrk3-global-lf-cfl0.75-f32`.
pub fn scheme_id(s: &SolverSettings) -> String {
    format!(
        "{}-{}-{}-cfl{}-f32",
        scheme_name(s.scheme),
        format!("{:?}", s.integrator).to_lowercase().replace("rk", "tvdrk"),
        match s.dissipation {
            hj::Dissipation::Global => "global-lf",
            hj::Dissipation::Local => "local-lf",
        },
        s.cfl
    )
}

fn scheme_name(s: Scheme) -> &'static str {
    match s {
        Scheme::Upwind1 => "upwind1",
        Scheme::Eno2 => "eno2",
        Scheme::Weno3 => "weno3",
        Scheme::Weno5 => "weno5",
    }
}

/// The cache key of an offline tube: SHA-256 (hex) over the plan's content hash, the scheme
/// id, the precision, the grid actually used and the format versions.
pub fn cache_key(plan_hash: &str, scheme: &str, grid: &GridSpec) -> String {
    let canon = json!({
        "plan_hash": plan_hash,
        "scheme": scheme,
        "precision": "f32",
        "grid": grid,
        "cache_format": super::cache::FORMAT_VERSION,
        "executor": EXECUTOR_VERSION,
    });
    let digest = Sha256::digest(canon.to_string().as_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// The cache key of a vehicle's corridor: SHA-256 (hex) over the corridor's plan node hash
/// ([`crate::opt::hash::plan_node_hashes`], which covers the chain of higher-priority corridors
/// its danger set reads), the scheme id, the precision, the grid and sampling actually used and
/// the format versions.
pub fn corridor_cache_key(node_hash: &str, scheme: &str, grid: &GridSpec, time: &TimeSpec) -> String {
    let canon = json!({
        "kind": "corridor",
        "node_hash": node_hash,
        "scheme": scheme,
        "precision": "f32",
        "grid": grid,
        "time": { "horizon": time.horizon, "step": time.step, "samples": time.num_samples() },
        "cache_format": super::cache::FORMAT_VERSION,
        "executor": EXECUTOR_VERSION,
        "corridor_rule": CORRIDOR_RULE_VERSION,
    });
    let digest = Sha256::digest(canon.to_string().as_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// The cache key of a corridor's x–y cells, derived from the corridor's key.
fn cells_key(corridor_key: &str) -> String {
    let digest = Sha256::digest(format!("{corridor_key}/corridor-cells").as_bytes());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Per vehicle: whether its corridor phase can be replaced by one cached tube, i.e. it has
/// corridor steps, one of them computes the vehicle's corridor, and no other node they compute
/// is read outside them.
fn corridor_replaceable(plan: &Plan) -> Vec<bool> {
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

/// W0503: the vehicle's forward tube never meets its exit for long enough.
fn no_arrival_warning(vehicle: &str) -> Diagnostic {
    Diagnostic::warning(Code::W0503, format!("`{vehicle}` has no arrival window"))
        .with_note("its forward tube never meets the exit for long enough")
        .with_note("it is infeasible and not admitted: lower-priority vehicles are verified without it")
}

struct ModelCtx {
    model: Model,
    spec: GridSpec,
    grid: Grid,
    shape: Vec<usize>,
    forward: Dynamics<f32>,
    /// The time-reversed model's dynamics (built on first use).
    reversed: Option<Dynamics<f32>>,
    big: f32,
}

/// The model with `f`, `G`, `H` negated: its backward tubes are the original's forward tubes.
fn time_reversed(model: &Model) -> Model {
    let neg = |e: &Expr| match e.as_const() {
        Some(c) => Expr::Const(-c),
        None => Expr::Unary(UnaryOp::Neg, Box::new(e.clone())),
    };
    let d = &model.dynamics;
    Model {
        dynamics: AffineDynamics {
            f: d.f.iter().map(neg).collect(),
            g: d.g.iter().map(|r| r.iter().map(neg).collect()).collect(),
            h: d.h.iter().map(|r| r.iter().map(neg).collect()).collect(),
        },
        ..model.clone()
    }
}

type SampleFn<'a> = dyn Fn(usize, &mut [f32]) + Sync + 'a;

/// One solve: `samples` output samples, sample `s` of every field given by the closures.
struct SolveSpec<'a> {
    vehicle: &'a str,
    kind: PassKind,
    model: ModelId,
    reversed: bool,
    samples: usize,
    target: Option<&'a SampleFn<'a>>,
    constraint: Option<&'a SampleFn<'a>>,
    terminal: Option<ndarray::ArrayViewD<'a, f32>>,
}

#[derive(Default)]
struct VehicleState {
    passes: Vec<PassReport>,
    t_a: Option<f64>,
    t_b: Option<f64>,
    danger: Option<Arc<Array3<f32>>>,
    /// The forward corridor tube: (its constraint node, value, departure window).
    forward: Option<(NodeId, Field, Option<SampleRange>)>,
    departure: Option<SampleRange>,
    arrival: Option<SampleRange>,
    corridor_seconds: f64,
    corridor_ran: bool,
    /// The corridor came from the cache (its steps were skipped).
    corridor_cached: bool,
    /// Per sample: whether the forward tube inside the satisfaction set may meet the exit (the
    /// arrival window is resolved over these).
    arrive: Vec<bool>,
    /// The largest margins kept to an admitted higher vehicle.
    margins: Option<output::Margins>,
    /// Higher vehicles whose corridors were left out (not admitted).
    verified_without: Vec<String>,
}

struct Exec<'a> {
    opts: &'a RunOptions,
    progress: &'a Progress,
    settings: SolverSettings,
    scheme: String,
    models: BTreeMap<ModelId, ModelCtx>,
    values: BTreeMap<NodeId, Field>,
    exprs: BTreeMap<NodeId, SetExpr>,
    /// Per node: (global index of the last step or vehicle end reading it, whether every read
    /// after the owner's end is a danger step).
    last_use: BTreeMap<NodeId, usize>,
    non_danger_use: BTreeMap<NodeId, usize>,
    warnings: Vec<Diagnostic>,
    samples: usize,
    step: f64,
    /// Per vehicle (by id): whether it was admitted (feasible), once its verdict is known.
    admitted: BTreeMap<crate::check::hir::VehicleId, bool>,
    /// Per model: the planar speed bound of its dynamics.
    speeds: BTreeMap<ModelId, f64>,
    /// Each vehicle's model.
    vehicle_models: BTreeMap<crate::check::hir::VehicleId, ModelId>,
    /// Per corridor node: its x–y cells `[n_times, n_x, n_y]` (see [`super::cells`]).
    cells_xy: BTreeMap<NodeId, Arc<Array3<f32>>>,
    hooks: Option<&'a ServeHooks>,
}

fn operands(op: &Op) -> Vec<NodeId> {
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
fn end_reads(v: &VehiclePlan) -> Vec<NodeId> {
    let mut r = vec![v.satisfaction, v.entry, v.exit, v.corridor];
    if let Some(o) = &v.tube.offline {
        r.push(o.node);
    }
    for s in &v.steps {
        if let Op::OfflineTube { constraint, .. } = &s.op {
            r.push(*constraint);
        }
        if matches!(s.op, Op::Danger { .. }) {
            r.push(s.node);
        }
    }
    r
}

/// How `islc serve` runs one route's plan (`crate::serve::admit`): the placeholder vehicle
/// stands for the active reservations.
pub struct ServeHooks {
    /// Only its set steps run (the route may share them); it counts as admitted and gets no
    /// report.
    pub placeholder: crate::check::hir::VehicleId,
    /// What a danger step reads in place of the placeholder's corridor, one per reservation.
    pub reservations: Vec<ExternalCorridor>,
    /// Offline tubes kept in memory by cache key (read before the cache, filled after).
    pub offline: Arc<std::sync::Mutex<std::collections::HashMap<String, Arc<ArrayD<f32>>>>>,
    /// Whether to hand back the route's satisfaction and corridor tubes too.
    pub keep_tubes: bool,
    /// Out: what the route's run produced.
    pub result: std::sync::Mutex<Option<ServeResult>>,
}

/// A reservation's corridor as a danger step reads it.
pub struct ExternalCorridor {
    pub name: String,
    /// Its x–y corridor cells in the newcomer's frame `[n_times, n_x, n_y]`.
    pub cells: Arc<Array3<f32>>,
    pub footprint: f64,
    /// The planar speed bound of its model.
    pub speed: f64,
}

/// What one route's run hands back.
pub struct ServeResult {
    /// Its corridor's x–y cells (when it has a corridor).
    pub cells: Option<Arc<Array3<f32>>>,
    pub satisfaction: Option<ArrayD<f32>>,
    pub corridor: Option<ArrayD<f32>>,
}

/// Execute `plan`. Every vehicle must use the same grid (the results directory has one).
pub fn execute(plan: &Plan, opts: &RunOptions, progress: &Progress) -> Result<Outcome, VerifyError> {
    run_plan(plan, opts, progress, None)
}

/// Execute a route's plan for `islc serve` (see [`ServeHooks`]).
pub fn execute_serve(
    plan: &Plan,
    opts: &RunOptions,
    progress: &Progress,
    hooks: &ServeHooks,
) -> Result<Outcome, VerifyError> {
    run_plan(plan, opts, progress, Some(hooks))
}

fn run_plan(
    plan: &Plan,
    opts: &RunOptions,
    progress: &Progress,
    hooks: Option<&ServeHooks>,
) -> Result<Outcome, VerifyError> {
    let started = Instant::now();
    let settings = SolverSettings::with_accuracy(opts.accuracy);
    let mut ex = Exec {
        opts,
        progress,
        scheme: scheme_id(&settings),
        settings,
        models: BTreeMap::new(),
        values: BTreeMap::new(),
        exprs: BTreeMap::new(),
        last_use: BTreeMap::new(),
        non_danger_use: BTreeMap::new(),
        warnings: Vec::new(),
        samples: plan.samples,
        step: plan.time.step,
        admitted: BTreeMap::new(),
        speeds: BTreeMap::new(),
        vehicle_models: plan.vehicles.iter().map(|v| (v.vehicle, v.model)).collect(),
        cells_xy: BTreeMap::new(),
        hooks,
    };
    // Liveness: global indices of steps, with one extra index per vehicle end.
    let mut g = 0usize;
    for v in &plan.vehicles {
        for s in &v.steps {
            for n in operands(&s.op) {
                ex.last_use.insert(n, g);
                if !matches!(s.op, Op::Danger { .. }) {
                    ex.non_danger_use.insert(n, g);
                }
            }
            g += 1;
        }
        for n in end_reads(v) {
            ex.last_use.entry(n).and_modify(|e| *e = (*e).max(g)).or_insert(g);
            ex.non_danger_use.entry(n).and_modify(|e| *e = (*e).max(g)).or_insert(g);
        }
        g += 1;
    }
    for pm in &plan.models {
        let grid = Grid::new(&pm.grid).map_err(|source| VerifyError::Solve {
            vehicle: plan.vehicles.first().map(|v| v.name.clone()).unwrap_or_default(),
            pass: PassKind::Offline,
            source,
        })?;
        let forward = Dynamics::new(&pm.model, &grid).map_err(|source| VerifyError::Solve {
            vehicle: pm.model.name.clone(),
            pass: PassKind::Offline,
            source,
        })?;
        if let Some(p) = pm.model.position {
            ex.speeds.insert(pm.id, forward.max_planar_speed(p));
        }
        ex.models.insert(
            pm.id,
            ModelCtx {
                model: pm.model.clone(),
                spec: pm.grid.clone(),
                shape: grid.shape().to_vec(),
                big: grid.big() as f32,
                grid,
                forward,
                reversed: None,
            },
        );
    }
    let first = plan.vehicles.first().ok_or_else(|| VerifyError::Unsupported {
        vehicle: "-".into(),
        what: "the scenario has no vehicle".into(),
    })?;
    let m0 = &ex.models[&first.model];
    let position = m0.model.position.ok_or_else(|| VerifyError::Unsupported {
        vehicle: first.name.clone(),
        what: format!("model `{}` declares no position axes (x, y)", m0.model.name),
    })?;
    for v in &plan.vehicles {
        let m = &ex.models[&v.model];
        if m.spec != m0.spec || m.model.position != Some(position) {
            return Err(VerifyError::Unsupported {
                vehicle: v.name.clone(),
                what: "every vehicle must use the same grid and position axes".into(),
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
    let replaceable = corridor_replaceable(plan);
    let mut g = 0usize;
    for (vi, v) in plan.vehicles.iter().enumerate() {
        let mut st = VehicleState::default();
        if hooks.is_some_and(|h| h.placeholder == v.vehicle) {
            for s in &v.steps {
                if s.phase == Phase::Sets {
                    ex.step(v, s, g, &mut st)?;
                }
                ex.release(g, false);
                g += 1;
            }
            ex.admitted.insert(v.vehicle, true);
            ex.release(g, true);
            g += 1;
            continue;
        }
        let corridor_key = match (&opts.cache, replaceable[vi], node_hashes.get(&v.corridor)) {
            _ if hooks.is_some() => None,
            (Some(_), true, Some(h)) => {
                Some(corridor_cache_key(h, &ex.scheme, &ex.ctx(v.model).spec, &plan.time))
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
                ex.step(v, s, g, &mut st)?;
            }
            ex.release(g, false);
            g += 1;
        }
        if let Some(key) = &corridor_key
            && st.corridor_ran
            && !st.corridor_cached
        {
            ex.store_corridor(v, key, &st);
        }
        let report = ex.finish_vehicle(v, &mut st, writer.as_mut(), &mut road, position)?;
        if let Some(h) = hooks {
            let shape = ex.ctx(v.model).shape.clone();
            let tube = |n: NodeId| ex.values.get(&n).map(|f| f.to_tube(plan.samples, &shape).as_ref().clone());
            let result = ServeResult {
                cells: ex.cells_xy.get(&v.corridor).cloned(),
                satisfaction: if h.keep_tubes { tube(v.satisfaction) } else { None },
                corridor: if h.keep_tubes { tube(v.corridor) } else { None },
            };
            if let Ok(mut r) = h.result.lock() {
                *r = Some(result);
            }
        }
        ex.admitted.insert(v.vehicle, report.admitted);
        reports.push(report);
        ex.release(g, true);
        g += 1;
    }
    if let (Some(w), Some(r)) = (writer.as_mut(), &road) {
        w.write_region(None, RegionKind::Road, &r.view())?;
    }
    // The run's total includes writing its results.
    if let Some(w) = writer.as_mut() {
        w.wait()?;
    }
    let s = &ex.settings;
    let run = RunInfo {
        input: opts.input.clone(),
        grid: axes,
        grid_overridden: opts.grid_overridden,
        times: TimeInfo { horizon: plan.time.horizon, step: plan.time.step, samples: plan.samples },
        scheme: SchemeInfo {
            space: scheme_name(s.scheme).into(),
            time: format!("{:?}", s.integrator).to_lowercase().replace("rk", "tvd-rk"),
            dissipation: match s.dissipation {
                hj::Dissipation::Global => "global-lax-friedrichs".into(),
                hj::Dissipation::Local => "local-lax-friedrichs".into(),
            },
            cfl: s.cfl,
            precision: "f32".into(),
        },
        threads: rayon::current_num_threads(),
        cache: CacheInfo {
            enabled: opts.cache.is_some(),
            dir: opts.cache.as_ref().map(|c| c.dir().display().to_string()),
        },
    };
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

impl Exec<'_> {
    fn ctx(&self, m: ModelId) -> &ModelCtx {
        &self.models[&m]
    }

    /// The name of a set leaf's `eval-set` step (for messages).
    fn set_name(&self, v: &VehiclePlan, n: NodeId) -> String {
        v.steps
            .iter()
            .find_map(|s| match &s.op {
                Op::EvalSet { name, .. } if s.node == n => Some(name.clone()),
                _ => None,
            })
            .unwrap_or_else(|| n.to_string())
    }

    fn periodic(&self, m: ModelId) -> Vec<bool> {
        self.ctx(m).spec.axes.iter().map(|a| a.periodic).collect()
    }

    fn value(&self, v: &VehiclePlan, n: NodeId) -> Result<Field, VerifyError> {
        self.values.get(&n).cloned().ok_or_else(|| VerifyError::Unsupported {
            vehicle: v.name.clone(),
            what: format!("{n} is read before it is computed (internal error)"),
        })
    }

    /// Drop values nobody reads after global index `g`; at a vehicle's end, keep a corridor that
    /// only danger steps read as its x–y projection.
    fn release(&mut self, g: usize, vehicle_end: bool) {
        let dead: Vec<NodeId> =
            self.values.keys().copied().filter(|n| self.last_use.get(n).is_none_or(|&u| u <= g)).collect();
        for n in dead {
            self.values.remove(&n);
        }
        if !vehicle_end {
            return;
        }
        let Some(position) = self.models.values().next().and_then(|m| m.model.position) else { return };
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
                let xy = output::project_tube_xy(&t.view(), position);
                self.values.insert(n, Field::Xy { xy: Arc::new(xy), axes: position });
            }
        }
    }

    fn solve(&mut self, s: SolveSpec<'_>) -> Result<(ArrayD<f32>, f64), VerifyError> {
        let err = |source| VerifyError::Solve { vehicle: s.vehicle.to_string(), pass: s.kind, source };
        if s.reversed && self.models[&s.model].reversed.is_none() {
            let ctx = &self.models[&s.model];
            let rev = Dynamics::new(&time_reversed(&ctx.model), &ctx.grid).map_err(err)?;
            self.models.get_mut(&s.model).expect("invariant: model exists").reversed = Some(rev);
        }
        let ctx = &self.models[&s.model];
        let dy =
            if s.reversed { ctx.reversed.as_ref().expect("invariant: built above") } else { &ctx.forward };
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

    fn step(
        &mut self,
        v: &VehiclePlan,
        s: &Step,
        g: usize,
        st: &mut VehicleState,
    ) -> Result<(), VerifyError> {
        let ctx = self.ctx(v.model);
        let (shape, big, samples) = (ctx.shape.clone(), ctx.big, self.samples);
        let value = match &s.op {
            Op::EvalSet { model, expr, .. } => {
                let grid = &self.ctx(*model).grid;
                let a = hj::surface::evaluate::<f32>(expr, grid).map_err(|source| VerifyError::Solve {
                    vehicle: v.name.clone(),
                    pass: PassKind::Offline,
                    source,
                })?;
                self.exprs.insert(s.node, expr.clone());
                Field::Static(Arc::new(a))
            }
            Op::Complement { of } => self.value(v, *of)?.complement(),
            Op::Union { of } => Field::union(of.iter().map(|n| self.value(v, *n)).collect::<Result<_, _>>()?),
            Op::Intersection { of } => self.intersection(v, g, of)?,
            Op::OfflineTube { tube, target, constraint, window, hash } => {
                let key = cache_key(hash, &self.scheme, &self.ctx(v.model).spec);
                let memory = self.hooks.map(|h| h.offline.clone());
                let kept = memory.as_ref().and_then(|m| m.lock().ok()?.get(&key).cloned());
                if let Some(t) = kept {
                    st.passes.push(PassReport { kind: PassKind::Offline, seconds: 0.0, cached: true });
                    Field::Tube(t)
                } else if let Some((f, secs, _)) = self.cached(v, &key, PassKind::Offline)? {
                    if let (Some(m), Field::Tube(t)) = (&memory, &f)
                        && let Ok(mut m) = m.lock()
                    {
                        m.insert(key.clone(), t.clone());
                    }
                    st.passes.push(PassReport { kind: PassKind::Offline, seconds: secs, cached: true });
                    f
                } else {
                    let (values, secs) =
                        self.whole_tube(v, PassKind::Offline, tube, *target, *constraint, *window)?;
                    st.passes.push(PassReport { kind: PassKind::Offline, seconds: secs, cached: false });
                    if let Some(cache) = &self.opts.cache {
                        let meta = json!({
                            "kind": "offline", "plan_hash": hash, "scheme": self.scheme, "vehicle": v.name,
                            "grid": self.ctx(v.model).spec,
                        });
                        if let Err(e) = cache.put(&key, &values.view(), &meta) {
                            self.warnings.push(super::cache::cache_unavailable_warning(&e));
                        }
                    }
                    let t = Arc::new(values);
                    if let Some(m) = &memory
                        && let Ok(mut m) = m.lock()
                    {
                        m.insert(key.clone(), t.clone());
                    }
                    Field::Tube(t)
                }
            }
            Op::Tube { tube, target, constraint, window } => {
                let kind = if s.phase == crate::opt::plan::Phase::Corridor {
                    PassKind::Corridor
                } else {
                    PassKind::Online
                };
                let (values, secs) = self.whole_tube(v, kind, tube, *target, *constraint, *window)?;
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
            Op::Corridor { forward, backward } => {
                let ctx = self.ctx(v.model);
                let periodic: Vec<bool> = ctx.spec.axes.iter().map(|a| a.periodic).collect();
                let f = self.value(v, *forward)?.to_tube(samples, &shape);
                let b = self.value(v, *backward)?.to_tube(samples, &shape);
                // What lower vehicles avoid: the x–y cells (sound whatever the corridor's width).
                let cells = super::cells::corridor_cells(&[&f, &b], &periodic, big);
                let position = self.position(v)?;
                self.cells_xy.insert(s.node, Arc::new(output::project_tube_xy(&cells.view(), position)));
                drop(cells);
                // The corridor as a value function (controllers, plots): both tubes at the nodes.
                let mut c = Arc::unwrap_or_clone(b);
                ndarray::Zip::from(&mut c).and(&*f).par_for_each(|x, &y| *x = x.max(y));
                Field::Tube(Arc::new(c))
            }
            Op::OnlineTube { offline, target, constraint, .. } => {
                self.online(v, *offline, *target, *constraint, st)?
            }
            Op::ForwardTube { source, constraint, window } => {
                self.forward_tube(v, *source, *constraint, *window, st)?
            }
            Op::BackwardTube { target, constraint, window } => {
                let tgt0 = self.value(v, *target)?;
                let con = self.value(v, *constraint)?;
                // Inside a corridor: reach the exit inside the arrival window from the departure
                // window's start on, staying in the satisfaction set (not in the forward tube:
                // a forward tube thinner than a cell has no node, and constraining to its nodes
                // would cut admitted trajectories out; the corridor node intersects cell-wise).
                let (fwd, start) = match &st.forward {
                    Some((c, f, Some(w))) if c == constraint => (Some(f.clone()), w.first),
                    Some((c, _, None)) if c == constraint => {
                        self.values.insert(s.node, Field::Tube(Arc::new(empty_tube(samples, &shape, big))));
                        return Ok(());
                    }
                    _ => (None, 0),
                };
                let arrive = Field::intersection(vec![tgt0, con.clone()]);
                let mut buf = vec![0f32; shape.iter().product()];
                let mask: Vec<bool> = (0..samples)
                    .map(|k| {
                        k >= start
                            && match &fwd {
                                Some(_) => st.arrive.get(k).copied().unwrap_or(false),
                                None => arrive.nonempty_at(k, &shape, &mut buf),
                            }
                    })
                    .collect();
                drop(buf);
                let win = window::resolve(*window, &mask, self.step);
                if st.forward.as_ref().is_some_and(|(c, _, _)| c == constraint) {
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
                        let (sub, secs) = self.solve(SolveSpec {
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
                Field::Tube(Arc::new(tube))
            }
        };
        self.values.insert(s.node, value);
        Ok(())
    }

    /// Intersection; when every operand is a tube read for the last time, computed in place.
    fn intersection(&mut self, v: &VehiclePlan, g: usize, of: &[NodeId]) -> Result<Field, VerifyError> {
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

    /// A tube of the whole horizon from the cache, with its metadata; a corrupt entry or one of
    /// the wrong shape is W0501 and `None` (the caller recomputes it and rewrites the entry).
    fn cached(
        &mut self,
        v: &VehiclePlan,
        key: &str,
        kind: PassKind,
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
                self.warnings.push(corrupt_entry_warning(&cache.entry_path(key)?, &reason));
                Ok(None)
            }
            CacheLookup::Miss => Ok(None),
            CacheLookup::Corrupt(reason) => {
                self.warnings.push(corrupt_entry_warning(&cache.entry_path(key)?, &reason));
                Ok(None)
            }
        }
    }
}

impl Exec<'_> {
    /// Looks the vehicle's corridor up in the cache. On a hit its value and arrival window are
    /// set and `st.corridor_cached` is true: the caller skips the corridor steps.
    fn cached_corridor(
        &mut self,
        v: &VehiclePlan,
        key: &str,
        st: &mut VehicleState,
    ) -> Result<(), VerifyError> {
        let Some((f, secs, meta)) = self.cached(v, key, PassKind::Corridor)? else { return Ok(()) };
        // `None`: the key is missing or malformed; `Some(None)`: no window.
        let range = |x: Option<&serde_json::Value>| -> Option<Option<SampleRange>> {
            match x? {
                serde_json::Value::Null => Some(None),
                x => {
                    let a: [usize; 2] = serde_json::from_value(x.clone()).ok()?;
                    (a[0] <= a[1] && a[1] < self.samples)
                        .then_some(Some(SampleRange { first: a[0], last: a[1] }))
                }
            }
        };
        let windows = match meta.get("kind").and_then(|k| k.as_str()) {
            Some("corridor") => (range(meta.get("release")), range(meta.get("arrival"))),
            _ => (None, None),
        };
        let (Some(release), Some(arrival)) = windows else {
            let path = self.opts.cache.as_ref().map(|c| c.entry_path(key)).transpose()?;
            if let Some(path) = path {
                self.warnings
                    .push(corrupt_entry_warning(&path, "it is not a corridor entry with its windows"));
            }
            return Ok(());
        };
        // The corridor's x–y cells are a second entry; without them the corridor is recomputed.
        let position = self.position(v)?;
        let ctx = self.ctx(v.model);
        let want = [self.samples, ctx.shape[position[0]], ctx.shape[position[1]]];
        let Some(cache) = &self.opts.cache else { return Ok(()) };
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
        self.cells_xy.insert(v.corridor, Arc::new(cells));
        self.values.insert(v.corridor, f);
        st.arrival = arrival;
        st.corridor_seconds = secs;
        st.corridor_ran = true;
        st.corridor_cached = true;
        Ok(())
    }

    /// Stores the vehicle's corridor (just computed) with its windows; a failure to write is a
    /// warning (W0502), as for offline tubes.
    fn store_corridor(&mut self, v: &VehiclePlan, key: &str, st: &VehicleState) {
        let (Some(cache), Some(f)) = (&self.opts.cache, self.values.get(&v.corridor)) else { return };
        let range = |r: Option<SampleRange>| r.map(|r| [r.first, r.last]);
        let meta = json!({
            "kind": "corridor",
            "vehicle": v.name,
            "scheme": self.scheme,
            "grid": self.ctx(v.model).spec,
            "release": range(st.forward.as_ref().and_then(|f| f.2)),
            "arrival": range(st.arrival),
        });
        let t = f.to_tube(self.samples, &self.ctx(v.model).shape);
        let mut stored = cache.put(key, &t.view(), &meta);
        if let (Ok(()), Some(c)) = (&stored, self.cells_xy.get(&v.corridor)) {
            let meta = json!({ "kind": "corridor-cells", "vehicle": v.name });
            stored = cache.put(&cells_key(key), &c.view().into_dyn(), &meta);
        }
        if let Err(e) = stored {
            self.warnings.push(super::cache::cache_unavailable_warning(&e));
        }
    }

    /// A tube over the whole horizon: `reach` (reach-avoid) or `rci` (invariance), with a
    /// bounded window turning the target (or constraint) on only at the samples inside it.
    fn whole_tube(
        &mut self,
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
            });
        }
        let con = self.value(v, constraint)?;
        let rci = tube == "rci";
        let tgt = match target {
            Some(t) if !rci => Some(self.value(v, t)?),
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

    /// The forward corridor tube from `source ∩ constraint`, released inside the departure
    /// window, staying in `constraint`: the backward reach-avoid tube of the time-reversed
    /// model with time-reversed fields. It is solved in chunks of [`FORWARD_CHUNK`] samples,
    /// each seeded with the last value of the one before (the recurrence is Markov in `V`, so
    /// this is exactly the one-piece solve), and stops once the arrival window of the corridor's
    /// backward tube (the plan's next corridor step with the same constraint) is decided;
    /// later samples stay empty: the corridor ends with the arrival window.
    fn forward_tube(
        &mut self,
        v: &VehiclePlan,
        source: NodeId,
        constraint: NodeId,
        window: TubeWindow,
        st: &mut VehicleState,
    ) -> Result<Field, VerifyError> {
        let ctx = self.ctx(v.model);
        let (shape, big, samples, step) = (ctx.shape.clone(), ctx.big, self.samples, self.step);
        let src = self.value(v, source)?;
        let con = self.value(v, constraint)?;
        let release = Field::intersection(vec![src, con.clone()]);
        let mut buf = vec![0f32; shape.iter().product()];
        let mask: Vec<bool> = (0..samples).map(|k| release.nonempty_at(k, &shape, &mut buf)).collect();
        let win = window::resolve(window, &mask, step);
        let Some(w) = win else {
            st.forward = Some((constraint, Field::Tube(Arc::new(empty_tube(samples, &shape, big))), None));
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
            Some((t, _)) => Some(Field::intersection(vec![self.value(v, t)?, con.clone()])),
            None => None,
        };
        let periodic = self.periodic(v.model);
        let last = samples - 1;
        let mut full = empty_tube(samples, &shape, big);
        let mut arrive = vec![false; samples];
        let mut k0 = w.first;
        let mut seed: Option<ArrayD<f32>> = None;
        loop {
            let k1 = (k0 + FORWARD_CHUNK).min(last);
            let tgt = |sub: usize, out: &mut [f32]| {
                let k = k1 - sub;
                if w.contains(k) { release.fill(k, &shape, out) } else { out.fill(big) }
            };
            let cst = |sub: usize, out: &mut [f32]| con.fill(k1 - sub, &shape, out);
            let (sub, secs) = self.solve(SolveSpec {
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
            for k in k0..=k1 {
                full.index_axis_mut(Axis(0), k).assign(&sub.index_axis(Axis(0), k1 - k));
            }
            seed = Some(sub.index_axis(Axis(0), 0).to_owned());
            if let Some(exit) = &exit {
                for (k, flag) in arrive.iter_mut().enumerate().take(k1 + 1).skip(k0) {
                    let here = sub.index_axis(Axis(0), k1 - k).to_owned();
                    *flag = arrival_possible(&here, exit, k, &shape, &periodic);
                }
            }
            if k1 == last {
                break;
            }
            // Stop once the arrival window cannot change any more.
            let decided = match (arrival, &exit) {
                (Some((_, rule)), Some(_)) => match rule {
                    TubeWindow::Horizon => false,
                    TubeWindow::Within { hi, .. } => (k1 as f64) * step >= hi - 1e-9,
                    TubeWindow::WithinEarliest { .. } => {
                        window::resolve(rule, &arrive[..=k1], step).is_some_and(|a| a.last < k1)
                    }
                },
                _ => false,
            };
            if decided {
                break;
            }
            k0 = k1;
        }
        let f = Field::Tube(Arc::new(full));
        st.forward = Some((constraint, f.clone(), win));
        st.arrive = arrive;
        Ok(f)
    }

    /// The x–y projection of a node's value, `[n_times, n_x, n_y]`.
    fn xy_of(
        &self,
        v: &VehiclePlan,
        n: NodeId,
        position: [usize; 2],
    ) -> Result<Arc<Array3<f32>>, VerifyError> {
        Ok(match self.value(v, n)? {
            Field::Xy { xy, axes } if axes == position => xy,
            Field::Tube(t) => Arc::new(output::project_tube_xy(&t.view(), position)),
            f => {
                let t = f.to_tube(self.samples, &self.ctx(v.model).shape);
                Arc::new(output::project_tube_xy(&t.view(), position))
            }
        })
    }

    fn position(&self, v: &VehiclePlan) -> Result<[usize; 2], VerifyError> {
        let ctx = self.ctx(v.model);
        ctx.model.position.ok_or_else(|| VerifyError::Unsupported {
            vehicle: v.name.clone(),
            what: format!("model `{}` declares no position axes (x, y)", ctx.model.name),
        })
    }

    /// The danger set from the admitted higher-priority corridors (see [`super::danger`]):
    /// each corridor's cells projected on x–y, swept over each sample interval and inflated by
    /// its margins; the pointwise minimum over vehicles. A vehicle that was not admitted is
    /// left out (and recorded): it will not be let into the intersection.
    fn danger(
        &mut self,
        v: &VehiclePlan,
        higher: &[HigherCorridor],
        clearance: f64,
        footprint: f64,
        st: &mut VehicleState,
    ) -> Result<Field, VerifyError> {
        let position = self.position(v)?;
        let ctx = self.ctx(v.model);
        let spacing = [ctx.grid.spacing[position[0]], ctx.grid.spacing[position[1]]];
        let big = ctx.big;
        let [nx, ny] = [ctx.shape[position[0]], ctx.shape[position[1]]];
        let mut acc = Array3::from_elem((self.samples, nx, ny), big);
        for h in higher {
            if let Some(hooks) = self.hooks.filter(|x| x.placeholder == h.vehicle) {
                // The active reservations, in place of the placeholder's corridor.
                for e in &hooks.reservations {
                    let m = super::danger::margins(clearance, footprint + e.footprint, spacing, e.speed, self.step);
                    st.margins = Some(super::danger::widest(st.margins, m));
                    let d = super::danger::danger_xy(&e.cells, spacing, m.total, big).map_err(|source| {
                        VerifyError::Solve { vehicle: v.name.clone(), pass: PassKind::Online, source }
                    })?;
                    ndarray::Zip::from(&mut acc).and(&d).for_each(|x, &y| *x = x.min(y));
                }
                continue;
            }
            if !self.admitted.get(&h.vehicle).copied().unwrap_or(false) {
                if !st.verified_without.contains(&h.name) {
                    st.verified_without.push(h.name.clone());
                }
                continue;
            }
            let model = self.vehicle_models.get(&h.vehicle).copied().unwrap_or(v.model);
            let speed = self.speeds.get(&model).copied().unwrap_or(0.0);
            let m = super::danger::margins(clearance, footprint + h.footprint, spacing, speed, self.step);
            st.margins = Some(super::danger::widest(st.margins, m));
            let xy = match self.cells_xy.get(&h.node) {
                Some(c) => c.clone(),
                None => self.xy_of(v, h.node, position)?,
            };
            let d = super::danger::danger_xy(&xy, spacing, m.total, big).map_err(|source| {
                VerifyError::Solve { vehicle: v.name.clone(), pass: PassKind::Online, source }
            })?;
            ndarray::Zip::from(&mut acc).and(&d).for_each(|x, &y| *x = x.min(y));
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
    fn online(
        &mut self,
        v: &VehiclePlan,
        offline: NodeId,
        target: NodeId,
        constraint: NodeId,
        st: &mut VehicleState,
    ) -> Result<Field, VerifyError> {
        let position = self.position(v)?;
        let shape = self.ctx(v.model).shape.clone();
        let off = self.value(v, offline)?.to_tube(self.samples, &shape);
        let danger = st.danger.clone().ok_or_else(|| VerifyError::Unsupported {
            vehicle: v.name.clone(),
            what: "an online tube without a danger set".into(),
        })?;
        let off_xy = output::project_tube_xy(&off.view(), position);
        let overlap: Vec<usize> = (0..self.samples)
            .filter(|&k| {
                ndarray::Zip::from(off_xy.index_axis(Axis(0), k))
                    .and(danger.index_axis(Axis(0), k))
                    .fold(false, |acc, &a, &b| acc || a.max(b) <= 0.0)
            })
            .collect();
        let (Some(&ka), Some(&kl)) = (overlap.first(), overlap.last()) else {
            return Ok(Field::Tube(off));
        };
        let kb = (kl + 1).min(self.samples - 1);
        st.t_a = Some(ka as f64 * self.step);
        st.t_b = Some(kb as f64 * self.step);
        let tgt = self.value(v, target)?;
        let con = self.value(v, constraint)?;
        let tg = |k: usize, out: &mut [f32]| tgt.fill(k, &shape, out);
        let cs = |k: usize, out: &mut [f32]| con.fill(k, &shape, out);
        let seed = off.index_axis(Axis(0), kb);
        let (sub, secs) = self.solve(SolveSpec {
            vehicle: &v.name,
            kind: PassKind::Online,
            model: v.model,
            reversed: false,
            samples: kb + 1,
            target: Some(&tg),
            constraint: Some(&cs),
            terminal: Some(seed),
        })?;
        st.passes.push(PassReport { kind: PassKind::Online, seconds: secs, cached: false });
        let mut sat = (*off).clone();
        sat.slice_axis_mut(Axis(0), ndarray::Slice::from(0..kb + 1)).assign(&sub);
        Ok(Field::Tube(Arc::new(sat)))
    }

    /// Verdict, report and outputs of one vehicle.
    fn finish_vehicle(
        &mut self,
        v: &VehiclePlan,
        st: &mut VehicleState,
        writer: Option<&mut ResultsWriter>,
        road: &mut Option<Array2<f32>>,
        position: [usize; 2],
    ) -> Result<VehicleReport, VerifyError> {
        let shape = self.ctx(v.model).shape.clone();
        let sat = self.value(v, v.satisfaction)?;
        let entry = self.value(v, v.entry)?.sample(0, &shape);
        let entry = entry.as_slice().map(<[f32]>::to_vec).unwrap_or_else(|| entry.iter().copied().collect());
        let in_entry = entry.iter().filter(|&&e| e <= 0.0).count();
        let mut buf = vec![0f32; entry.len()];
        let counts: Vec<usize> = (0..self.samples)
            .map(|k| {
                sat.fill(k, &shape, &mut buf);
                buf.par_iter().zip(entry.par_iter()).filter(|(s, e)| **s <= 0.0 && **e <= 0.0).count()
            })
            .collect();
        drop(buf);
        let mask: Vec<bool> = counts.iter().map(|&c| c > 0).collect();
        let dep = window::resolve(v.departure, &mask, self.step);
        let frac = |c: usize| if in_entry == 0 { 0.0 } else { c as f64 / in_entry as f64 };
        let entry_fraction = match dep {
            Some(w) => frac(counts[w.first]),
            None => counts.iter().map(|&c| frac(c)).fold(0.0, f64::max),
        };
        st.departure = dep;
        let exit_nodes = {
            let mut buf = vec![0f32; entry.len()];
            self.value(v, v.exit)?.nonempty_at(0, &shape, &mut buf)
        };
        let needs_arrival = v.steps.iter().any(|s| matches!(s.op, Op::BackwardTube { .. }));
        let corridor_gap = match (dep, st.arrival, self.cells_xy.get(&v.corridor)) {
            (Some(_), Some(_), Some(c)) => {
                let live: Vec<bool> =
                    c.axis_iter(Axis(0)).map(|plane| plane.iter().any(|&x| x <= 0.0)).collect();
                time_gap(&live).map(|(a, b)| [a as f64 * self.step, b as f64 * self.step])
            }
            _ => None,
        };
        let reason = verdict_reason(VerdictFacts {
            entry: self.set_name(v, v.entry),
            exit: self.set_name(v, v.exit),
            entry_nodes: in_entry > 0,
            exit_nodes,
            departure: dep.is_some(),
            arrival: !needs_arrival || st.arrival.is_some(),
            corridor_gap,
        });
        let mut passes = std::mem::take(&mut st.passes);
        if st.corridor_ran {
            passes.push(PassReport {
                kind: PassKind::Corridor,
                seconds: st.corridor_seconds,
                cached: st.corridor_cached,
            });
        }
        if let Some(w) = writer {
            // Written on the results writer's thread, overlapping the next vehicle's passes.
            w.write_tube_shared(&v.name, TubeKind::Satisfaction, sat.to_tube(self.samples, &shape))?;
            if let Some(o) = &v.tube.offline
                && let Some(f) = self.values.get(&o.node)
            {
                w.write_tube_shared(&v.name, TubeKind::Offline, f.to_tube(self.samples, &shape))?;
            }
            if let Some(f) = self.values.get(&v.corridor) {
                w.write_tube_shared(&v.name, TubeKind::Corridor, f.to_tube(self.samples, &shape))?;
            }
            if let Some(d) = &st.danger {
                w.write_xy_tube(&v.name, TubeKind::Danger, &d.view())?;
            }
            if let Some(c) = self.cells_xy.get(&v.corridor) {
                w.write_xy_tube(&v.name, TubeKind::CorridorCells, &c.view())?;
            }
            let g = &self.ctx(v.model).spec;
            let bounds = [
                [g.axes[position[0]].lo, g.axes[position[0]].hi],
                [g.axes[position[1]].lo, g.axes[position[1]].hi],
            ];
            for (node, kind) in [(v.entry, BoxKind::Entry), (v.exit, BoxKind::Exit)] {
                if let Some(poly) =
                    self.exprs.get(&node).and_then(|e| output::xy_outline(e, position, bounds))
                {
                    w.add_box(&v.name, kind, poly)?;
                }
            }
            let constraint = v.steps.iter().find_map(|s| match &s.op {
                Op::OfflineTube { constraint, .. } | Op::Tube { constraint, .. } => Some(*constraint),
                _ => None,
            });
            if let Some(Field::Static(c)) = constraint.and_then(|c| self.values.get(&c)) {
                let xy = output::project_xy(&c.view(), position);
                w.write_region(Some(&v.name), RegionKind::Constraint, &xy.view())?;
                match road {
                    None => *road = Some(xy),
                    Some(r) => ndarray::Zip::from(r).and(&xy).for_each(|a, &b| *a = a.min(b)),
                }
            }
        }
        let feasible = reason.is_none();
        Ok(VehicleReport {
            name: v.name.clone(),
            feasible,
            admitted: feasible,
            verified_without: std::mem::take(&mut st.verified_without),
            margins: st.margins,
            reason,
            entry_fraction,
            t_a: st.t_a,
            t_b: st.t_b,
            departure: dep.map(|w| w.seconds(self.step)),
            arrival: st.arrival.map(|w| w.seconds(self.step)),
            passes,
        })
    }
}

fn tf<'a>(f: Option<&'a SampleFn<'a>>) -> TimeField<'a, f32> {
    match f {
        Some(f) => TimeField::PerSample(f),
        None => TimeField::None,
    }
}

/// What a verdict depends on.
struct VerdictFacts {
    entry: String,
    exit: String,
    entry_nodes: bool,
    exit_nodes: bool,
    departure: bool,
    arrival: bool,
    /// The first run of samples at which the corridor is empty between samples at which it is
    /// not (seconds, inclusive).
    corridor_gap: Option<[f64; 2]>,
}

/// The verdict: `None` (feasible) or the first reason the vehicle is infeasible. A vehicle is
/// feasible only if its entry and exit hold grid nodes (a goal with no node can be "reached"
/// only through the boundary rule's extrapolation), it can depart inside its departure window,
/// and, when it has a corridor, it can arrive inside its arrival window (a vehicle that cannot
/// arrive has no corridor to reserve, so it cannot be admitted).
fn verdict_reason(f: VerdictFacts) -> Option<output::Reason> {
    let reason = |kind: &str, message: String| Some(output::Reason { kind: kind.into(), message });
    if !f.entry_nodes {
        return reason(
            "grid",
            format!("its entry set `{}` holds no grid node: refine the grid or widen the set", f.entry),
        );
    }
    if !f.exit_nodes {
        return reason(
            "grid",
            format!(
                "its exit `{}` holds no grid node (outside the grid or thinner than a cell): the goal cannot be reached on this grid",
                f.exit
            ),
        );
    }
    if !f.departure {
        return reason(
            "no-departure-window",
            "its satisfaction set meets its entry set at no sample of its departure window".into(),
        );
    }
    if !f.arrival {
        return reason(
            "no-arrival-window",
            format!("it cannot reach its exit `{}` inside its arrival window", f.exit),
        );
    }
    // A vehicle in the scene before and after a time is in the scene then: a corridor with a
    // hole in time has lost states to the scheme's dissipation (a set a few cells wide erodes),
    // and danger sets built from it would miss the vehicle. It is not admitted.
    if let Some([a, b]) = f.corridor_gap {
        return reason(
            "grid",
            format!(
                "its corridor has no grid cell from {a:.2} s to {b:.2} s, though it is in the scene before and after: \
                 the grid cannot represent it (a set it must stay in is only a few cells wide); refine the grid"
            ),
        );
    }
    None
}

/// The first run of `false` between two `true`s, as sample indices (inclusive).
fn time_gap(live: &[bool]) -> Option<(usize, usize)> {
    let first = live.iter().position(|&x| x)?;
    let last = live.iter().rposition(|&x| x)?;
    let a = (first..=last).find(|&k| !live[k])?;
    let b = (a..=last).take_while(|&k| !live[k]).last()?;
    Some((a, b))
}

/// A higher-priority corridor a danger step reads.
struct HigherCorridor {
    node: NodeId,
    vehicle: crate::check::hir::VehicleId,
    name: String,
    footprint: f64,
}

/// Whether a vehicle whose forward tube has sample `fwd` (at sample `k`) may arrive in
/// `arrive` then: some grid cell may meet both (the cell test of the corridor, so a forward
/// tube thinner than a cell still arrives).
fn arrival_possible(fwd: &ArrayD<f32>, arrive: &Field, k: usize, shape: &[usize], periodic: &[bool]) -> bool {
    super::cells::cells_meet(fwd, &arrive.sample(k, shape), periodic)
}

/// Samples per forward-tube chunk (the forward tube stops once the arrival window is known).
const FORWARD_CHUNK: usize = 5;

/// A tube that is empty (`+big`) at every sample.
fn empty_tube(samples: usize, shape: &[usize], big: f32) -> ArrayD<f32> {
    let mut full = vec![samples];
    full.extend_from_slice(shape);
    ArrayD::from_elem(IxDyn(&full), big)
}

/// A full tube whose sample `k` is `sub`'s sample `map(k)`, and empty where `map` is `None`.
fn embed(
    sub: ArrayD<f32>,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::GridAxis;

    #[test]
    fn grid_overrides_parse_apply_and_reject_bad_input() {
        let o = GridOverride::parse_counts("x=11, y=9").expect("valid");
        assert_eq!(o, GridOverride::Counts(vec![("x".into(), 11), ("y".into(), 9)]));
        assert!(GridOverride::parse_counts("x").unwrap_err().contains("AXIS=N"));
        assert!(GridOverride::parse_counts("x=1").unwrap_err().contains("at least 2"));
        assert!(GridOverride::parse_counts("x=a").is_err());
        assert!(GridOverride::parse_counts("").is_err());
        let mut hir = crate::tlt::testing::reference_hir();
        assert_eq!(o.apply(&mut hir), Ok(true));
        assert_eq!(hir.models[0].grid.shape(), vec![11, 9, 31, 7, 11]);
        assert_eq!(o.apply(&mut hir), Ok(false), "already that size");
        let e = GridOverride::Counts(vec![("q".into(), 3)]).apply(&mut hir).unwrap_err();
        assert!(e.contains("no grid axis `q`") && e.contains("theta"), "{e}");
        assert_eq!(GridOverride::Scale(0.5).apply(&mut hir), Ok(true));
        assert_eq!(hir.models[0].grid.shape(), vec![6, 5, 16, 4, 6]);
        assert!(GridOverride::Scale(-1.0).apply(&mut hir).is_err());
    }

    #[test]
    fn cache_keys_cover_scheme_and_grid_and_are_plain_hex() {
        let g = crate::tlt::testing::grid();
        let k = cache_key("sha256:abc", "weno3-tvdrk3-global-lf-cfl0.75-f32", &g);
        assert_eq!(k.len(), 64);
        assert!(k.chars().all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase()));
        assert_eq!(k, cache_key("sha256:abc", "weno3-tvdrk3-global-lf-cfl0.75-f32", &g));
        assert_ne!(k, cache_key("sha256:abd", "weno3-tvdrk3-global-lf-cfl0.75-f32", &g));
        assert_ne!(k, cache_key("sha256:abc", "weno5-tvdrk3-global-lf-cfl0.75-f32", &g));
        let mut g2 = g.clone();
        g2.axes[0] = GridAxis { n: 11, ..g2.axes[0] };
        assert_ne!(k, cache_key("sha256:abc", "weno3-tvdrk3-global-lf-cfl0.75-f32", &g2));
        assert_eq!(
            scheme_id(&SolverSettings::with_accuracy(Accuracy::High)),
            "weno3-tvdrk3-global-lf-cfl0.75-f32"
        );
    }

    #[test]
    fn the_time_reversed_model_negates_every_coefficient() {
        let m = crate::tlt::testing::bicycle(0.32);
        let r = time_reversed(&m);
        let z = [0.1, -0.2, 0.7, 0.3, 0.8];
        for i in 0..5 {
            assert_eq!(r.dynamics.f[i].eval(&z), -m.dynamics.f[i].eval(&z));
            for j in 0..2 {
                assert_eq!(r.dynamics.g[i][j].eval(&z), -m.dynamics.g[i][j].eval(&z));
            }
        }
        assert_eq!(r.states, m.states);
    }
}
