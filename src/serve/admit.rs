//! The real admission: one route's plan run by `verify`'s executor against the active
//! reservations, exactly as a batch `islc verify` runs a vehicle against admitted higher ones.
//!
//! **The plan of a route.** For route `R` (a `vehicle` of the file) the manager builds a
//! two-vehicle scenario: a placeholder `P` ("reservations", highest priority) and `R` below it,
//! whose specification names `P` wherever the file's names higher vehicles
//! (`conflict(higher)`), and gets `□ ¬conflict(P)` added when it has no such conjunct: every
//! newcomer keeps out of every reservation, whatever its specification says about priorities.
//! The plan is lowered and optimized by the default pipeline, so `R`'s offline tube is the
//! very node (and cache key) a batch run computes.
//!
//! **Running it** ([`crate::verify::run::execute_with`], with [`ServeHooks`], this module's
//! [`crate::verify::hooks::RunHooks`]): `P`'s tube and corridor steps are not
//! run (only set steps, which `R` may share); `P` counts as admitted, and the danger step that
//! reads `P`'s corridor is built from the reservations instead: each reservation's x–y corridor
//! cells, shifted into the newcomer's frame ([`super::engine::shift_cells`]), through the same
//! `verify::danger` functions and margins (clearance, both footprints, the grid term, the
//! reservation's speed × Δt / 2, the front error) as a batch run, the pointwise minimum over reservations. The
//! online pass, corridor and verdict are the executor's own. Offline tubes are read from (or
//! written to) the tube cache once and then kept in memory; corridors against reservations are
//! not cached on disk (their plan hash cannot name the reservations), the manager's situation
//! cache does that. Each route's decision against no reservation (the fast path's corridor) is:
//! a restarted manager reads it instead of solving it.

use super::engine::{Admission, Blocker, Decision, Frame, Path, RouteInfo, shift_cells};
use crate::cache::{Cache, CacheLookup};
use crate::check::hir::{Formula, FormulaKind, Hir, Vehicle, VehicleId, Window};
use crate::diagnostic::{Code, Diagnostic};
use crate::hj::{Accuracy, Dynamics, Grid};
use crate::opt::plan::{Op, Plan};
use crate::results::Reason;
use crate::verify::hooks::{ExternalCorridor, HandedBack, RunHooks};
use crate::verify::progress::{Progress, ProgressMode};
use crate::verify::run::{RunOptions, execute_with};
use crate::verify::{VerifyError, danger};
use ndarray::{Array3, ArrayD};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// How a route's plan is run against the active reservations: [`PLACEHOLDER`] stands for them.
struct ServeHooks {
    /// What the danger step reads in place of the placeholder's corridor, one per reservation.
    reservations: Vec<ExternalCorridor>,
    /// Offline tubes kept in memory by cache key, shared by every run of the manager.
    offline: Offline,
    keep_tubes: bool,
    explain: bool,
    /// Out: what the route's run produced.
    result: Mutex<Option<HandedBack>>,
}

impl RunHooks for ServeHooks {
    fn placeholder(&self) -> VehicleId {
        PLACEHOLDER
    }
    fn external(&self) -> &[ExternalCorridor] {
        &self.reservations
    }
    fn kept_offline(&self, key: &str) -> Option<Arc<ArrayD<f32>>> {
        self.offline.lock().ok()?.get(key).cloned()
    }
    fn keep_offline(&self, key: &str, tube: &Arc<ArrayD<f32>>) {
        if let Ok(mut m) = self.offline.lock() {
            m.insert(key.to_string(), tube.clone());
        }
    }
    fn keep_tubes(&self) -> bool {
        self.keep_tubes
    }
    fn explain(&self) -> bool {
        self.explain
    }
    fn hand_back(&self, result: HandedBack) {
        if let Ok(mut r) = self.result.lock() {
            *r = Some(result);
        }
    }
}

/// The placeholder vehicle's id in every route's scenario (the route itself is 0).
const PLACEHOLDER: VehicleId = VehicleId(1);

/// The most departure sub-windows per route that the fast path keeps a corridor of.
pub const MAX_SUB_WINDOWS: usize = 8;

/// Offline tubes kept in memory, by cache key.
pub type Offline = Arc<Mutex<HashMap<String, Arc<ArrayD<f32>>>>>;

/// Every route of a file, ready to be admitted.
pub struct Routes {
    infos: Vec<RouteInfo>,
    plans: Vec<Arc<Plan>>,
    frame: Frame,
    big: f32,
    /// Per route: the planar speed bound of its model, its footprint radius.
    speeds: Vec<f64>,
    footprints: Vec<f64>,
    accuracy: Accuracy,
    cache: Option<Cache>,
    offline: Offline,
    key: String,
    /// Per route: its decision against no reservation (computed by [`Routes::load`], or on
    /// first use), whose corridor the fast path tries first.
    base: Vec<Option<Decision>>,
    /// Each route's hold ([`Routes::hold`]), once known.
    holds: Vec<Option<Decision>>,
    /// Per route: its decisions against no reservation with the departure window narrowed to
    /// each sub-window of the base one (earliest first; see [`Routes::sub_windows`]), which the
    /// fast path tries when the whole corridor is not clear.
    subs: Vec<Option<Vec<Sub>>>,
    /// The checked file (sub-window plans are built from it).
    hir: Hir,
    /// The x–y spacing every route shares, and the scenario's clearance.
    spacing: [f64; 2],
    clearance: f64,
    /// Whether requests try the fast path before the solve (`--no-fast-path` turns it off).
    pub fast_path: bool,
    /// Whether the fast path also tries the departure sub-windows (`--no-sub-windows` turns it
    /// off: then only each route's whole window is tried).
    pub sub_windows: bool,
    /// Whether the sub-window corridors are computed when first needed (at load); else they are
    /// only read from the tube cache once another [`Routes`] (a [`Routes::twin`] in the
    /// background) has put them there.
    subs_inline: bool,
    solves: usize,
}

/// A route's decision against no reservation with its departure rule narrowed to `rule` (an
/// explicit window, seconds relative to the request).
#[derive(Clone)]
struct Sub {
    rule: [f64; 2],
    decision: Decision,
}

/// A fast-path admission and the sub-window rule that gave it (`None`: the whole window).
type FastChoice = (Decision, Option<[f64; 2]>);

/// What one admission computed, with the tubes when asked for (the traffic replay).
pub struct Admitted {
    pub decision: Decision,
    pub tubes: Option<HandedBack>,
}

fn describe(w: &Window) -> String {
    match w {
        Window::Explicit(i) => format!("in [{} s, {} s]", i.lo, i.hi),
        Window::WithinEarliest { width, min_samples } => {
            format!("within {width} s of earliest (min {min_samples} samples)")
        }
    }
}

/// `spec` with every `conflict(...)` naming the placeholder, and `□ ¬conflict(P)` as a conjunct.
fn guarded(spec: &Formula) -> Formula {
    fn rename(f: &Formula) -> Formula {
        let b = |x: &Formula| Box::new(rename(x));
        let kind = match &f.kind {
            FormulaKind::Conflict(_) => FormulaKind::Conflict(vec![PLACEHOLDER]),
            FormulaKind::Not(a) => FormulaKind::Not(b(a)),
            FormulaKind::And(xs) => FormulaKind::And(xs.iter().map(rename).collect()),
            FormulaKind::Or(xs) => FormulaKind::Or(xs.iter().map(rename).collect()),
            FormulaKind::Implies(a, c) => FormulaKind::Implies(b(a), b(c)),
            FormulaKind::Until(a, c, w) => FormulaKind::Until(b(a), b(c), *w),
            FormulaKind::Eventually(a, w) => FormulaKind::Eventually(b(a), *w),
            FormulaKind::Always(a, w) => FormulaKind::Always(b(a), *w),
            k => k.clone(),
        };
        Formula { kind, span: f.span }
    }
    let is_guard = |f: &Formula| match &f.kind {
        FormulaKind::Always(a, None) => {
            matches!(&a.kind, FormulaKind::Not(c) if matches!(c.kind, FormulaKind::Conflict(_)))
        }
        _ => false,
    };
    let spec = rename(spec);
    let span = spec.span;
    let guard = Formula {
        kind: FormulaKind::Always(
            Box::new(Formula {
                kind: FormulaKind::Not(Box::new(Formula {
                    kind: FormulaKind::Conflict(vec![PLACEHOLDER]),
                    span,
                })),
                span,
            }),
            None,
        ),
        span,
    };
    match spec.kind {
        FormulaKind::And(xs) if xs.iter().any(is_guard) => Formula { kind: FormulaKind::And(xs), span },
        FormulaKind::And(mut xs) => {
            xs.push(guard);
            Formula { kind: FormulaKind::And(xs), span }
        }
        _ if is_guard(&spec) => spec,
        _ => Formula { kind: FormulaKind::And(vec![spec, guard]), span },
    }
}

/// Route `r`'s two-vehicle scenario (see the module documentation).
pub fn route_scenario(hir: &Hir, r: usize) -> Hir {
    let v = &hir.vehicles[r];
    let mut h = hir.clone();
    let route = Vehicle { spec: guarded(&v.spec), ..v.clone() };
    let name =
        if v.name == "reservations" { "reservations_".to_string() } else { "reservations".to_string() };
    let placeholder = Vehicle {
        name,
        spec: Formula { kind: FormulaKind::True, span: v.spec.span },
        footprint: 0.0,
        ..v.clone()
    };
    h.vehicles = vec![route, placeholder];
    h.priority = vec![PLACEHOLDER, VehicleId(0)];
    h
}

impl Routes {
    /// Plan every route of `hir` (checked, with any grid override applied).
    ///
    /// Every route's corridor is a reservation that later requests avoid, so `low` and
    /// `medium` are solved at `high` ([`Accuracy::for_corridors`]; the CLI says so, W0506).
    pub fn new(hir: &Hir, accuracy: Accuracy, cache: Option<Cache>) -> Result<Routes, Vec<Diagnostic>> {
        let accuracy = accuracy.for_corridors();
        let internal = |m: String| vec![Diagnostic::internal(m)];
        if hir.vehicles.is_empty() {
            return Err(vec![
                Diagnostic::error(Code::E0801, "the file declares no vehicle: there is no route to serve")
                    .with_help("every `vehicle` of the file is a route of the manager: declare at least one"),
            ]);
        }
        let mut plans = Vec::new();
        let mut infos = Vec::new();
        let mut speeds = Vec::new();
        let mut footprints = Vec::new();
        let mut key = Sha256::new();
        let mut big = f32::MAX;
        for (r, v) in hir.vehicles.iter().enumerate() {
            let scenario = route_scenario(hir, r);
            let analysis = crate::opt::analyze(&scenario, "default").map_err(|e| internal(e.to_string()))?;
            let errors: Vec<Diagnostic> =
                analysis.diagnostics.sorted().into_iter().filter(Diagnostic::is_error).collect();
            if !errors.is_empty() {
                return Err(errors);
            }
            let plan = analysis.plan;
            let rp = plan.vehicles.iter().find(|p| p.vehicle == VehicleId(0));
            let reads_reservations = rp.is_some_and(|p| {
                p.steps
                    .iter()
                    .any(|s| matches!(&s.op, Op::Danger { vehicles, .. } if vehicles == &[PLACEHOLDER]))
            });
            if !reads_reservations {
                return Err(internal(format!(
                    "route {}: its plan has no danger set of the reservations",
                    v.name
                )));
            }
            let md = hir.model(v.model);
            let grid = Grid::new(&md.grid).map_err(|e| internal(format!("route {}: {e}", v.name)))?;
            let position = md.model.position.ok_or_else(|| {
                internal(format!(
                    "route {}: model `{}` declares no position axes (x, y)",
                    v.name, md.model.name
                ))
            })?;
            let dynamics = Dynamics::<f32>::new(&md.model, &grid)
                .map_err(|e| internal(format!("route {}: {e}", v.name)))?;
            speeds.push(dynamics.max_planar_speed(position));
            footprints.push(v.footprint);
            big = big.min(grid.big() as f32);
            let hashes = crate::opt::hash::plan_node_hashes(&plan);
            let corridor = rp.and_then(|p| hashes.get(&p.corridor)).cloned().unwrap_or_default();
            key.update(format!("{}\n{corridor}\n", v.name));
            infos.push(RouteInfo {
                name: v.name.clone(),
                model: md.model.name.clone(),
                footprint: v.footprint,
                departure: describe(&v.departure),
                arrival: describe(&v.arrival),
            });
            plans.push(Arc::new(plan));
        }
        let first = &hir.model(hir.vehicles[0].model).grid;
        if let Some(v) = hir.vehicles.iter().find(|v| &hir.model(v.model).grid != first) {
            let name = &hir.vehicles[0].name;
            return Err(vec![
                Diagnostic::error(
                    Code::E0801,
                    format!("route `{}` is on another grid than route `{name}`", v.name),
                )
                .with_primary(v.model_span, "a model with another grid")
                .with_help("the manager shifts corridors between routes cell by cell: give every vehicle's model the same grid"),
            ]);
        }
        let frame = Frame { samples: hir.time.num_samples(), step: hir.time.step };
        let spacing = {
            let md = hir.model(hir.vehicles[0].model);
            let grid = Grid::new(&md.grid).map_err(|e| internal(e.to_string()))?;
            let [px, py] = md.model.position.unwrap_or([0, 1]);
            [grid.spacing[px], grid.spacing[py]]
        };
        key.update(
            serde_json::json!({
                "grid": first, "time": hir.time, "accuracy": format!("{accuracy:?}"),
                "clearance": hir.clearance, "serve": 1,
                // The rule that built the reservations' danger sets: a database whose
                // reservations were admitted under other margins is another scenario.
                "corridor_rule": crate::verify::keys::CORRIDOR_RULE_VERSION,
                "front_cells": crate::verify::danger::FRONT_CELLS,
            })
            .to_string(),
        );
        let key = key.finalize().iter().map(|b| format!("{b:02x}")).collect();
        Ok(Routes {
            infos,
            plans,
            frame,
            big,
            speeds,
            footprints,
            accuracy,
            cache,
            offline: Arc::new(Mutex::new(HashMap::new())),
            key,
            base: vec![None; hir.vehicles.len()],
            holds: vec![None; hir.vehicles.len()],
            subs: vec![None; hir.vehicles.len()],
            hir: hir.clone(),
            spacing,
            clearance: hir.clearance,
            fast_path: true,
            sub_windows: true,
            subs_inline: true,
            solves: 0,
        })
    }

    /// What the manager's page draws under the reservations: the x–y axes of the grid every
    /// route shares and, per route, its lane: the cells its corridor against no reservation
    /// covers at some sample ([`crate::view::data::pack_mask`], base64; `null` for a route
    /// that is not feasible alone).
    pub fn map(&mut self) -> Result<serde_json::Value, VerifyError> {
        let md = self.hir.model(self.hir.vehicles[0].model);
        let [px, py] = md.model.position.unwrap_or([0, 1]);
        let axis = |i: usize| {
            let (a, s) = (&md.grid.axes[i], &md.model.states[i]);
            serde_json::json!({"name": s.name, "unit": s.unit, "lo": a.lo, "hi": a.hi, "n": a.n})
        };
        let (x, y) = (axis(px), axis(py));
        let mut lanes = Vec::new();
        for r in 0..self.infos.len() {
            let d = self.base(r)?;
            let lane = d.cells.map(|c| {
                let lane = c.fold_axis(ndarray::Axis(0), f32::INFINITY, |a, b| a.min(*b));
                crate::view::data::base64(&crate::view::data::pack_mask(&lane.view()))
            });
            lanes.push(serde_json::json!({"route": self.infos[r].name, "lane": lane}));
        }
        Ok(serde_json::json!({
            "mode": "manager",
            "x": x,
            "y": y,
            "step": self.frame.step,
            "samples": self.frame.samples,
            "clearance": self.clearance,
            "routes": lanes,
        }))
    }

    pub fn infos(&self) -> Vec<RouteInfo> {
        self.infos.clone()
    }

    pub fn frame(&self) -> Frame {
        self.frame
    }

    /// The value marking an empty sample.
    pub fn big(&self) -> f32 {
        self.big
    }

    /// Names the routes, grid, sampling and scheme (the database is tied to it).
    pub fn scenario_key(&self) -> String {
        self.key.clone()
    }

    /// Load or compute every route's offline tube (deciding each route alone), reporting
    /// `(done, total, route)` before each and `(total, total, "")` at the end.
    pub fn load(&mut self, mut progress: impl FnMut(usize, usize, &str)) -> Result<(), VerifyError> {
        let n = self.infos.len();
        for r in 0..n {
            let name = self.infos[r].name.clone();
            progress(r, n, &name);
            self.base(r)?;
            if self.fast_path {
                self.hold(r)?;
            }
            if self.fast_path && self.sub_windows && self.subs_inline {
                self.subs(r)?;
            }
        }
        progress(n, n, "");
        Ok(())
    }

    /// Run route `r`'s plan against `higher`; `explain`: a `blocked` reason names the
    /// reservations that block (one more online pass each) rather than all of them.
    pub fn run(
        &mut self,
        r: usize,
        higher: &[Blocker<'_>],
        keep_tubes: bool,
        explain: bool,
    ) -> Result<Admitted, VerifyError> {
        let plan = self.plans[r].clone();
        self.execute(&plan, r, higher, keep_tubes, explain)
    }

    /// [`Routes::run`] with the plan given (route `r`'s, or one of its sub-window plans).
    fn execute(
        &mut self,
        plan: &Plan,
        r: usize,
        higher: &[Blocker<'_>],
        keep_tubes: bool,
        explain: bool,
    ) -> Result<Admitted, VerifyError> {
        let reservations: Vec<ExternalCorridor> = higher
            .iter()
            .map(|b| ExternalCorridor {
                name: b.id.to_string(),
                cells: Arc::new(shift_cells(b.cells, b.shift, self.big)),
                footprint: self.footprints[b.route],
                speed: self.speeds[b.route],
            })
            .collect();
        let hooks = ServeHooks {
            reservations,
            offline: self.offline.clone(),
            keep_tubes,
            explain,
            result: Mutex::new(None),
        };
        let opts = RunOptions {
            accuracy: self.accuracy,
            cache: self.cache.clone(),
            out: None,
            input: self.infos[r].name.clone(),
            grid_overridden: false,
        };
        self.solves += 1;
        let outcome = execute_with(plan, &opts, &Progress::new(ProgressMode::Quiet), &hooks)?;
        let report =
            outcome.report.vehicles.iter().find(|v| v.name == self.infos[r].name).ok_or_else(|| {
                VerifyError::Unsupported {
                    vehicle: self.infos[r].name.clone(),
                    what: "no report for the route".into(),
                    span: None,
                }
            })?;
        let result = hooks.result.into_inner().unwrap_or(None);
        let cells: Option<Arc<Array3<f32>>> = result.as_ref().and_then(|r| r.cells.clone());
        let decision = Decision {
            admitted: report.admitted,
            departure: report.departure,
            arrival: report.arrival,
            reason: report.reason.clone(),
            cells: if report.admitted { cells } else { None },
            path: Path::Slow,
        };
        Ok(Admitted { decision, tubes: if keep_tubes { result } else { None } })
    }

    /// Solves run so far (online passes and corridors, each against some reservations).
    pub fn solves(&self) -> usize {
        self.solves
    }

    /// The tube cache's key of route `r`'s decision against no reservation: the scenario key
    /// (every route's corridor hash, the grid, sampling, accuracy, clearance, corridor rule and
    /// front error) and the route.
    fn base_key(&self, r: usize) -> String {
        self.route_key("serve-base-v1", r)
    }

    fn route_key(&self, what: &str, r: usize) -> String {
        let mut h = Sha256::new();
        h.update(format!("{what}\n{}\n{}\n", self.key, self.infos[r].name));
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }

    /// The tube cache's key of route `r`'s sub-window decisions (the list of them).
    fn subs_key(&self, r: usize) -> String {
        let mut h = Sha256::new();
        h.update(format!("serve-subs-v1\n{}\n{}\n{MAX_SUB_WINDOWS}\n", self.key, self.infos[r].name));
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }

    /// The sub-windows of route `r`'s departure window `[a, b]` (its decision against no
    /// reservation; seconds relative to the request): runs of `w` consecutive output samples
    /// inside it, earliest first, where `w` is the route's `min` samples (1 for an explicit
    /// window), starting at every sample, or at [`MAX_SUB_WINDOWS`] starts spread evenly from the
    /// first to the last when there are more (each costs a corridor pass at start-up). The whole
    /// window itself is left out (it is the base decision).
    pub fn sub_windows(&self, r: usize, window: [f64; 2]) -> Vec<[f64; 2]> {
        let step = self.frame.step;
        let w = match self.hir.vehicles[r].departure {
            Window::WithinEarliest { min_samples, .. } => (min_samples as usize).max(1),
            Window::Explicit(_) => 1,
        };
        let (ka, kb) = ((window[0] / step).round() as usize, (window[1] / step).round() as usize);
        if kb + 1 < ka + w {
            return Vec::new();
        }
        let starts = kb + 2 - w - ka;
        let mut ks: Vec<usize> = if starts <= MAX_SUB_WINDOWS {
            (ka..ka + starts).collect()
        } else {
            (0..MAX_SUB_WINDOWS)
                .map(|i| ka + (i * (starts - 1) + (MAX_SUB_WINDOWS - 1) / 2) / (MAX_SUB_WINDOWS - 1))
                .collect()
        };
        ks.dedup();
        ks.into_iter()
            .map(|k| [k as f64 * step, (k + w - 1) as f64 * step])
            .filter(|sub| !(sub[0] <= window[0] + 1e-9 && sub[1] >= window[1] - 1e-9))
            .collect()
    }

    /// Route `r`'s decisions against no reservation with its departure narrowed to each of its
    /// [`Routes::sub_windows`] (only the admitted ones): kept, else from the tube cache, else
    /// solved (one corridor pass each; the offline tube is the route's own) and cached.
    fn subs(&mut self, r: usize) -> Result<Vec<Sub>, VerifyError> {
        if let Some(d) = &self.subs[r] {
            return Ok(d.clone());
        }
        if let Some(d) = self.cached_subs(r) {
            self.subs[r] = Some(d.clone());
            return Ok(d);
        }
        let base = self.base(r)?;
        let mut out = Vec::new();
        if let (true, Some(window)) = (base.admitted, base.departure) {
            for rule in self.sub_windows(r, window) {
                let d = self.run_sub(r, rule, false)?.decision;
                if d.admitted && d.cells.is_some() {
                    out.push(Sub { rule, decision: d });
                }
            }
        }
        self.store_subs(r, &out);
        self.subs[r] = Some(out.clone());
        Ok(out)
    }

    /// Route `r`'s sub-window decisions if they are kept or in the tube cache; none otherwise
    /// (nothing is solved).
    fn subs_if_ready(&mut self, r: usize) -> Vec<Sub> {
        if let Some(d) = &self.subs[r] {
            return d.clone();
        }
        match self.cached_subs(r) {
            Some(d) => {
                self.subs[r] = Some(d.clone());
                d
            }
            None => Vec::new(),
        }
    }

    /// Route `r`'s sub-window decisions that are ready (kept, or in the tube cache), without
    /// solving anything; with their rules (`in [lo s, hi s]`).
    pub fn ready_sub_windows(&mut self, r: usize) -> Vec<([f64; 2], Decision)> {
        self.subs_if_ready(r).into_iter().map(|s| (s.rule, s.decision)).collect()
    }

    /// Compute the sub-window corridors elsewhere: from now on this one only reads them from
    /// the tube cache (see [`Routes::twin`]). Without a cache it keeps computing them itself.
    pub fn defer_sub_windows(&mut self) {
        self.subs_inline = self.cache.is_none();
    }

    /// A copy that shares this one's offline tubes in memory and its cache, to compute the
    /// sub-window corridors on another thread ([`Routes::compute_sub_windows`]) while this one
    /// serves.
    pub fn twin(&self) -> Routes {
        Routes {
            infos: self.infos.clone(),
            plans: self.plans.clone(),
            frame: self.frame,
            big: self.big,
            speeds: self.speeds.clone(),
            footprints: self.footprints.clone(),
            accuracy: self.accuracy,
            cache: self.cache.clone(),
            offline: self.offline.clone(),
            key: self.key.clone(),
            base: self.base.clone(),
            holds: self.holds.clone(),
            subs: self.subs.clone(),
            hir: self.hir.clone(),
            spacing: self.spacing,
            clearance: self.clearance,
            fast_path: self.fast_path,
            sub_windows: self.sub_windows,
            subs_inline: true,
            solves: 0,
        }
    }

    /// Compute (or read) every route's sub-window corridors and put them in the cache,
    /// reporting each route's name and how many it has.
    pub fn compute_sub_windows(&mut self, mut done: impl FnMut(&str, usize)) -> Result<(), VerifyError> {
        for r in 0..self.infos.len() {
            let n = self.subs(r)?.len();
            done(&self.infos[r].name, n);
        }
        Ok(())
    }

    /// Route `r` against no reservation with its departure rule `in [lo s, hi s]`.
    fn run_sub(&mut self, r: usize, [lo, hi]: [f64; 2], keep_tubes: bool) -> Result<Admitted, VerifyError> {
        let mut hir = self.hir.clone();
        hir.vehicles[r].departure = Window::Explicit(crate::check::hir::Interval { lo, hi });
        let scenario = route_scenario(&hir, r);
        let analysis = crate::opt::analyze(&scenario, "default").map_err(|e| VerifyError::Unsupported {
            vehicle: self.infos[r].name.clone(),
            what: format!("the plan of a departure sub-window: {e}"),
            span: None,
        })?;
        self.execute(&analysis.plan, r, &[], keep_tubes, false)
    }

    /// Route `r`'s sub-window decisions from the tube cache (one entry: the cells of all of
    /// them stacked, their windows in the metadata); `None` when missing or unsound.
    fn cached_subs(&self, r: usize) -> Option<Vec<Sub>> {
        let cache = self.cache.as_ref()?;
        let CacheLookup::Hit(hit) = cache.get(&self.subs_key(r)).ok()? else { return None };
        let windows: Vec<([f64; 2], [f64; 2], [f64; 2])> =
            serde_json::from_value(hit.meta.get("windows")?.clone()).ok()?;
        if windows.is_empty() {
            return Some(Vec::new());
        }
        let cells = hit.values.into_dimensionality::<ndarray::Ix4>().ok()?;
        if cells.len_of(ndarray::Axis(0)) != windows.len()
            || cells.len_of(ndarray::Axis(1)) != self.frame.samples
        {
            return None;
        }
        Some(
            windows
                .iter()
                .enumerate()
                .map(|(i, (rule, dep, arr))| Sub {
                    rule: *rule,
                    decision: Decision {
                        admitted: true,
                        departure: Some(*dep),
                        arrival: Some(*arr),
                        reason: None,
                        cells: Some(Arc::new(cells.index_axis(ndarray::Axis(0), i).to_owned())),
                        path: Path::Slow,
                    },
                })
                .collect(),
        )
    }

    fn store_subs(&self, r: usize, subs: &[Sub]) {
        let Some(cache) = &self.cache else { return };
        let windows: Vec<([f64; 2], [f64; 2], [f64; 2])> =
            subs.iter().filter_map(|s| Some((s.rule, s.decision.departure?, s.decision.arrival?))).collect();
        if windows.len() != subs.len() {
            return;
        }
        let meta = serde_json::json!({
            "what": "islc serve: a route's decisions against no reservation on its departure sub-windows",
            "route": self.infos[r].name,
            "windows": windows,
        });
        let views: Vec<ndarray::ArrayView3<f32>> =
            subs.iter().filter_map(|s| s.decision.cells.as_deref().map(|c| c.view())).collect();
        let values = match views.is_empty() {
            true => ArrayD::<f32>::zeros(ndarray::IxDyn(&[1])),
            false => match ndarray::stack(ndarray::Axis(0), &views) {
                Ok(v) => v.into_dyn(),
                Err(_) => return,
            },
        };
        let _ = cache.put(&self.subs_key(r), &values.view(), &meta);
    }

    /// Route `r`'s decision against no reservation: kept, else from the tube cache, else solved
    /// (and put in the cache).
    fn base(&mut self, r: usize) -> Result<Decision, VerifyError> {
        if let Some(d) = &self.base[r] {
            return Ok(d.clone());
        }
        let d = match self.cached_decision(&self.base_key(r)) {
            Some(d) => d,
            None => {
                let d = self.run(r, &[], false, false)?.decision;
                self.store_decision(&self.base_key(r), r, "a route's decision against no reservation", &d);
                d
            }
        };
        self.base[r] = Some(d.clone());
        Ok(d)
    }

    /// Route `r`'s hold: its corridor against no reservation with its departure and arrival
    /// windows widened to the whole horizon (kept, else from the tube cache, else solved and put
    /// in the cache). It contains every corridor a solve against reservations can give the
    /// route: danger only removes states, and whatever windows the solve finds (a rule "within
    /// `w` of earliest" moves with the danger) lie in the horizon. While a request of the route
    /// waits for its solve, the manager reserves this for it ([`Admission::hold`]).
    pub fn hold(&mut self, r: usize) -> Result<Decision, VerifyError> {
        if let Some(d) = &self.holds[r] {
            return Ok(d.clone());
        }
        let key = self.route_key("serve-hold-v1", r);
        let d = match self.cached_decision(&key) {
            Some(d) => d,
            None => {
                let horizon = self.frame.horizon();
                let mut hir = self.hir.clone();
                let whole = Window::Explicit(crate::check::hir::Interval { lo: 0.0, hi: horizon });
                hir.vehicles[r].departure = whole;
                hir.vehicles[r].arrival = whole;
                let scenario = route_scenario(&hir, r);
                let analysis =
                    crate::opt::analyze(&scenario, "default").map_err(|e| VerifyError::Unsupported {
                        vehicle: self.infos[r].name.clone(),
                        what: format!("the plan of a route's hold: {e}"),
                        span: None,
                    })?;
                let d = self.execute(&analysis.plan, r, &[], false, false)?.decision;
                self.store_decision(
                    &key,
                    r,
                    "a route's hold (its corridor alone over the whole horizon)",
                    &d,
                );
                d
            }
        };
        self.holds[r] = Some(d.clone());
        Ok(d)
    }

    /// Route `r`'s decision against no reservation, from the tube cache when it holds a sound
    /// entry for it (a missing, damaged or mismatched entry is recomputed, and rewritten).
    fn cached_decision(&self, key: &str) -> Option<Decision> {
        let cache = self.cache.as_ref()?;
        let CacheLookup::Hit(hit) = cache.get(key).ok()? else { return None };
        let m = &hit.meta;
        let admitted = m.get("admitted")?.as_bool()?;
        let window = |k: &str| serde_json::from_value::<Option<[f64; 2]>>(m.get(k)?.clone()).ok();
        let (departure, arrival) = (window("departure")?, window("arrival")?);
        let reason = serde_json::from_value::<Option<Reason>>(m.get("reason")?.clone()).ok()?;
        let cells = match admitted {
            true => {
                let c = hit.values.into_dimensionality::<ndarray::Ix3>().ok()?;
                if c.len_of(ndarray::Axis(0)) != self.frame.samples
                    || departure.is_none()
                    || arrival.is_none()
                {
                    return None;
                }
                Some(Arc::new(c))
            }
            false => None,
        };
        Some(Decision { admitted, departure, arrival, reason, cells, path: Path::Slow })
    }

    /// Keep route `r`'s decision against no reservation in the tube cache (a restarted manager
    /// is ready without solving it again). A cache that cannot be written costs only that.
    fn store_decision(&self, key: &str, r: usize, what: &str, d: &Decision) {
        let Some(cache) = &self.cache else { return };
        let meta = serde_json::json!({
            "what": format!("islc serve: {what}"),
            "route": self.infos[r].name,
            "admitted": d.admitted,
            "departure": d.departure,
            "arrival": d.arrival,
            "reason": d.reason,
        });
        let none = ArrayD::<f32>::zeros(ndarray::IxDyn(&[1]));
        let values = match &d.cells {
            Some(c) => c.view().into_dyn(),
            None => none.view(),
        };
        let _ = cache.put(key, &values, &meta);
    }

    /// The fast path: route `r`'s decision against no reservation, when its corridor is clear
    /// of every reservation in `higher` (see [`clear_of`]); `None` sends the request to the
    /// solve. Its reservation is that corridor, a superset of the one the solve would give.
    pub fn fast(&mut self, r: usize, higher: &[Blocker<'_>]) -> Result<Option<Decision>, VerifyError> {
        Ok(self.fast_rule(r, higher)?.map(|(d, _)| d))
    }

    /// [`Routes::fast`] and the admission's tubes when `keep_tubes` (its run against no
    /// reservation, computed again: the manager keeps only the decision).
    pub fn fast_admit(
        &mut self,
        r: usize,
        higher: &[Blocker<'_>],
        keep_tubes: bool,
    ) -> Result<Option<Admitted>, VerifyError> {
        let Some((decision, rule)) = self.fast_rule(r, higher)? else { return Ok(None) };
        let tubes = match (keep_tubes, rule) {
            (false, _) => None,
            (true, None) => self.run(r, &[], true, false)?.tubes,
            (true, Some(rule)) => self.run_sub(r, rule, true)?.tubes,
        };
        Ok(Some(Admitted { decision, tubes }))
    }

    /// The danger set of each reservation in `higher` for a newcomer of route `r` (as a solve
    /// builds it: the same shifted cells, functions and margins), and the newcomer's reach.
    fn dangers(&self, r: usize, higher: &[Blocker<'_>]) -> Result<(Vec<Array3<f32>>, f64), VerifyError> {
        let step = self.frame.step;
        let spacing = self.spacing;
        // How far the newcomer may truly be from a marked node of its corridor cells during a
        // sample interval: half a cell diagonal (a point of a marked rectangle to its nearest
        // corner), half a step's travel (a time of the interval to its nearer sample) and the
        // front error of its own corridor.
        let reach = 0.5 * spacing[0].hypot(spacing[1])
            + 0.5 * self.speeds[r] * step
            + crate::model::front_error(spacing);
        let mut dangers = Vec::with_capacity(higher.len());
        for b in higher {
            let shifted = shift_cells(b.cells, b.shift, self.big);
            let m = danger::margins(
                self.clearance,
                self.footprints[r] + self.footprints[b.route],
                spacing,
                self.speeds[b.route],
                step,
            );
            let d = danger::danger_xy(&shifted, spacing, m.total, self.big).map_err(|source| {
                VerifyError::Solve {
                    vehicle: self.infos[r].name.clone(),
                    pass: crate::results::PassKind::Online,
                    source,
                    labels: vec![],
                }
            })?;
            dangers.push(d);
        }
        Ok((dangers, reach))
    }

    /// Whether a vehicle of route `r` with corridor cells `cells` keeps out of the danger set
    /// of every reservation in `higher` ([`clear_of`], the fast path's test).
    pub fn clear(&self, r: usize, cells: &Array3<f32>, higher: &[Blocker<'_>]) -> Result<bool, VerifyError> {
        let (dangers, reach) = self.dangers(r, higher)?;
        Ok(dangers.iter().all(|d| clear_of(cells, d, reach)))
    }

    /// [`Routes::fast`] with the sub-window rule that gave it (`None`: the whole window).
    fn fast_rule(&mut self, r: usize, higher: &[Blocker<'_>]) -> Result<Option<FastChoice>, VerifyError> {
        let base = self.base(r)?;
        let (true, Some(cells)) = (base.admitted, &base.cells) else { return Ok(None) };
        let (dangers, reach) = self.dangers(r, higher)?;
        let clear = |cells: &Array3<f32>| dangers.iter().all(|d| clear_of(cells, d, reach));
        if clear(cells) {
            return Ok(Some((Decision { path: Path::Fast, ..base }, None)));
        }
        // The whole window is not clear: the earliest sub-window whose corridor is. Its
        // departure window is narrower (later), its reservation smaller.
        let subs = match (self.sub_windows, self.subs_inline) {
            (false, _) => Vec::new(),
            (true, true) => self.subs(r)?,
            (true, false) => self.subs_if_ready(r),
        };
        Ok(subs
            .into_iter()
            .find(|s| s.decision.cells.as_deref().is_some_and(clear))
            .map(|s| (Decision { path: Path::Fast, ..s.decision }, Some(s.rule))))
    }

    /// Decide route `r` against `higher` as the manager does: the fast path, then the solve.
    /// With `keep_tubes`, a fast admission hands back the tubes of its run against no
    /// reservation (computed again: the manager keeps only the decision).
    pub fn admit(
        &mut self,
        r: usize,
        higher: &[Blocker<'_>],
        keep_tubes: bool,
        explain: bool,
    ) -> Result<Admitted, VerifyError> {
        if self.fast_path
            && let Some(a) = self.fast_admit(r, higher, keep_tubes)?
        {
            return Ok(a);
        }
        self.run(r, higher, keep_tubes, explain)
    }
}

/// Whether a newcomer whose corridor cells are `cells` keeps out of the danger set `danger`
/// (both `[n_times, n_x, n_y]` on one x–y lattice, the danger as `verify::danger::danger_xy`
/// builds it) when it may be `reach` metres from a marked node: at every sample interval `k`,
/// every node its cells mark at sample `k` or `k + 1` has a danger value of at least `reach`.
///
/// Why that keeps the batch guarantee: the danger value of interval `k` is
/// `dist(p, marked rectangles of the reservation) − R` at the nodes, a 1-Lipschitz function of
/// position, with `R` the margins a solve would keep (clearance, footprints, grid, the
/// reservation's sampling and front error). A newcomer at any time of `[t_k, t_{k+1}]` is
/// within `reach` of a node marked at `k` or `k + 1`, so its distance to the reservation's
/// rectangles is at least `R`, and the reservation itself is within its sampling and front
/// terms of them: they stay `clearance + footprints` (and the grid term) apart.
pub fn clear_of(cells: &Array3<f32>, danger: &Array3<f32>, reach: f64) -> bool {
    let n = cells.len_of(ndarray::Axis(0));
    (0..n).all(|k| {
        let next = (k + 1).min(n - 1);
        let d = danger.index_axis(ndarray::Axis(0), k);
        let (a, b) = (cells.index_axis(ndarray::Axis(0), k), cells.index_axis(ndarray::Axis(0), next));
        ndarray::Zip::from(&a).and(&b).and(&d).all(|&a, &b, &d| (a > 0.0 && b > 0.0) || f64::from(d) >= reach)
    })
}

impl Admission for Routes {
    fn decide(&mut self, route: usize, higher: &[Blocker<'_>], explain: bool) -> Result<Decision, String> {
        self.admit(route, higher, false, explain).map(|a| a.decision).map_err(|e| e.to_string())
    }

    fn fast(
        &mut self,
        route: usize,
        higher: &[Blocker<'_>],
        sub_windows: bool,
    ) -> Result<Option<Decision>, String> {
        if !self.fast_path {
            return Ok(None);
        }
        let keep = self.sub_windows;
        self.sub_windows = keep && sub_windows;
        let d = self.fast(route, higher);
        self.sub_windows = keep;
        d.map_err(|e| e.to_string())
    }

    fn hold(&mut self, route: usize) -> Result<Option<Decision>, String> {
        Routes::hold(self, route).map(Some).map_err(|e| e.to_string())
    }

    fn clear(&mut self, route: usize, cells: &Array3<f32>, higher: &[Blocker<'_>]) -> Result<bool, String> {
        Routes::clear(self, route, cells, higher).map_err(|e| e.to_string())
    }

    /// The solver thread's copy: it reads the sub-window corridors from the cache as this one
    /// does (without a cache it tries none, rather than solving them before its first answer).
    fn twin(&self) -> Option<Box<dyn Admission>> {
        let mut t = Routes::twin(self);
        t.subs_inline = self.subs_inline;
        if self.cache.is_none() {
            t.sub_windows = false;
        }
        Some(Box::new(t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::hir::SetId;
    use crate::source::Span;

    fn f(kind: FormulaKind) -> Formula {
        Formula { kind, span: Span::new(crate::source::SourceId(0), 0, 0) }
    }

    fn always_not_conflict(vs: Vec<VehicleId>) -> Formula {
        f(FormulaKind::Always(Box::new(f(FormulaKind::Not(Box::new(f(FormulaKind::Conflict(vs)))))), None))
    }

    fn conflicts(x: &Formula, out: &mut Vec<Vec<VehicleId>>) {
        match &x.kind {
            FormulaKind::Conflict(v) => out.push(v.clone()),
            FormulaKind::Not(a) | FormulaKind::Eventually(a, _) | FormulaKind::Always(a, _) => {
                conflicts(a, out)
            }
            FormulaKind::And(xs) | FormulaKind::Or(xs) => xs.iter().for_each(|y| conflicts(y, out)),
            FormulaKind::Implies(a, b) | FormulaKind::Until(a, b, _) => {
                conflicts(a, out);
                conflicts(b, out);
            }
            _ => {}
        }
    }

    #[test]
    fn a_route_without_conflict_gets_the_guard_and_one_with_it_names_the_reservations() {
        let goal = f(FormulaKind::Eventually(Box::new(f(FormulaKind::Atom(SetId(0)))), None));
        let g = guarded(&goal);
        let mut c = Vec::new();
        conflicts(&g, &mut c);
        assert_eq!(c, vec![vec![PLACEHOLDER]]);
        assert!(matches!(&g.kind, FormulaKind::And(xs) if xs.len() == 2));
        // `◇ exit ∧ □ ¬conflict(A, B)`: renamed, no second guard.
        let spec =
            f(FormulaKind::And(vec![goal.clone(), always_not_conflict(vec![VehicleId(3), VehicleId(4)])]));
        let g = guarded(&spec);
        let mut c = Vec::new();
        conflicts(&g, &mut c);
        assert_eq!(c, vec![vec![PLACEHOLDER]]);
        // A conflict under a disjunction is renamed and the guard is added besides.
        let odd = f(FormulaKind::And(vec![
            goal,
            f(FormulaKind::Always(
                Box::new(f(FormulaKind::Or(vec![
                    f(FormulaKind::Atom(SetId(1))),
                    f(FormulaKind::Not(Box::new(f(FormulaKind::Conflict(vec![VehicleId(2)]))))),
                ]))),
                None,
            )),
        ]));
        let mut c = Vec::new();
        conflicts(&guarded(&odd), &mut c);
        assert_eq!(c, vec![vec![PLACEHOLDER], vec![PLACEHOLDER]]);
    }
}
