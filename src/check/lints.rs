//! Lints on a checked HIR (warnings): empty sets, sets narrower than a grid cell, goals
//! outside the grid or not reachable by any road region, and the memory estimate of the solve.
//!
//! Emptiness and width use a conservative bounding box of each set (complements and
//! half-planes count as unbounded), so a warning is only given when it is certain on the box.
//! Goal reachability samples the grid nodes inside the goal's bounding box.

use super::Cx;
use super::hir::{FormulaKind, Hir};
use super::sets::fmt;
use crate::diagnostic::{Code, Diagnostic};
use crate::model::{GridSpec, Model, SetExpr};

/// Bytes of tube storage above which W0105 warns (8 GiB).
pub const MEMORY_LIMIT: f64 = 8.0 * 1024.0 * 1024.0 * 1024.0;
/// Tubes stored per vehicle in the estimate: offline backward tube, online backward tube and
/// the forward corridor.
pub const TUBES_PER_VEHICLE: f64 = 3.0;
/// Most grid nodes sampled for one goal.
const MAX_SAMPLES: usize = 4_000_000;

type Bbox = Vec<(f64, f64)>;

/// A box containing the set, starting from `base` (the grid's box or the whole space).
pub fn bbox(s: &SetExpr, base: &Bbox) -> Bbox {
    let clip = |mut b: Bbox, axis: usize, lo: f64, hi: f64| {
        if let Some(x) = b.get_mut(axis) {
            x.0 = x.0.max(lo);
            x.1 = x.1.min(hi);
        }
        b
    };
    match s {
        SetExpr::Empty => base.iter().map(|_| (f64::INFINITY, f64::NEG_INFINITY)).collect(),
        SetExpr::Full | SetExpr::Complement(_) | SetExpr::HalfSpace { .. } => base.clone(),
        SetExpr::Interval { axis, lo, hi } => clip(base.clone(), *axis, *lo, *hi),
        SetExpr::AngleInterval { axis, lo, hi } => {
            if lo <= hi {
                clip(base.clone(), *axis, *lo, *hi)
            } else {
                base.clone()
            }
        }
        SetExpr::Box { axes, lo, hi } => {
            let mut b = base.clone();
            for (k, &a) in axes.iter().enumerate() {
                b = clip(b, a, lo[k], hi[k]);
            }
            b
        }
        SetExpr::Ball { axes, center, radius } => {
            let mut b = base.clone();
            for (k, &a) in axes.iter().enumerate() {
                b = clip(b, a, center[k] - radius, center[k] + radius);
            }
            b
        }
        SetExpr::Polygon { axes, vertices } => {
            let mut b = base.clone();
            for (k, &a) in axes.iter().enumerate() {
                let lo = vertices.iter().map(|v| v[k]).fold(f64::INFINITY, f64::min);
                let hi = vertices.iter().map(|v| v[k]).fold(f64::NEG_INFINITY, f64::max);
                b = clip(b, a, lo, hi);
            }
            b
        }
        SetExpr::Intersection(xs) => {
            let mut b = base.clone();
            for x in xs {
                let c = bbox(x, base);
                for (i, (lo, hi)) in c.into_iter().enumerate() {
                    b[i].0 = b[i].0.max(lo);
                    b[i].1 = b[i].1.min(hi);
                }
            }
            b
        }
        SetExpr::Union(xs) => {
            let mut b: Bbox = base.iter().map(|_| (f64::INFINITY, f64::NEG_INFINITY)).collect();
            for x in xs {
                let c = bbox(x, base);
                if is_empty(&c) {
                    continue;
                }
                for (i, (lo, hi)) in c.into_iter().enumerate() {
                    b[i].0 = b[i].0.min(lo);
                    b[i].1 = b[i].1.max(hi);
                }
            }
            b
        }
    }
}

pub fn is_empty(b: &Bbox) -> bool {
    b.iter().any(|(lo, hi)| lo > hi)
}

fn grid_box(g: &GridSpec) -> Bbox {
    g.axes.iter().map(|a| (a.lo, a.hi)).collect()
}

/// The set of states a vehicle must always stay in (the positive `always` conjuncts of its
/// spec, without the danger set), when the spec has one.
fn road_constraint(hir: &Hir, f: &super::hir::Formula) -> Option<SetExpr> {
    fn state_set(hir: &Hir, f: &super::hir::Formula) -> Option<SetExpr> {
        Some(match &f.kind {
            FormulaKind::True => SetExpr::Full,
            FormulaKind::False => SetExpr::Empty,
            FormulaKind::Atom(id) => hir.set(*id).expr.clone(),
            FormulaKind::Not(a) => match &a.kind {
                // `not conflict(...)`: the danger set is unknown here; ignore it.
                FormulaKind::Conflict(_) | FormulaKind::False => SetExpr::Full,
                _ => SetExpr::Complement(Box::new(state_set(hir, a)?)),
            },
            FormulaKind::And(xs) => {
                SetExpr::Intersection(xs.iter().map(|x| state_set(hir, x)).collect::<Option<_>>()?)
            }
            FormulaKind::Or(xs) => {
                SetExpr::Union(xs.iter().map(|x| state_set(hir, x)).collect::<Option<_>>()?)
            }
            FormulaKind::Implies(a, b) => {
                SetExpr::Union(vec![SetExpr::Complement(Box::new(state_set(hir, a)?)), state_set(hir, b)?])
            }
            // Not a set of states: a behaviour over time, or the danger set (unknown here).
            FormulaKind::Conflict(_)
            | FormulaKind::Until(..)
            | FormulaKind::Eventually(..)
            | FormulaKind::Always(..) => return None,
        })
    }
    let conjuncts: Vec<&super::hir::Formula> = match &f.kind {
        FormulaKind::And(xs) => xs.iter().collect(),
        _ => vec![f],
    };
    let parts: Vec<SetExpr> = conjuncts
        .iter()
        .filter_map(|c| match &c.kind {
            FormulaKind::Always(a, None) => state_set(hir, a),
            _ => None,
        })
        .filter(|s| *s != SetExpr::Full)
        .collect();
    (!parts.is_empty()).then_some(SetExpr::Intersection(parts))
}

/// Visit every grid node inside `b` (at most `MAX_SAMPLES`); `None` when there are more.
fn nodes_in(g: &GridSpec, b: &Bbox, mut f: impl FnMut(&[f64]) -> bool) -> Option<()> {
    let mut ranges = Vec::new();
    let mut total = 1usize;
    for (a, (lo, hi)) in g.axes.iter().zip(b) {
        let tol = 1e-9 * a.spacing();
        let ks: Vec<f64> =
            (0..a.n).map(|k| a.coord(k)).filter(|c| *c >= lo - tol && *c <= hi + tol).collect();
        total = total.saturating_mul(ks.len());
        ranges.push(ks);
    }
    if total > MAX_SAMPLES {
        return None;
    }
    if total == 0 {
        return Some(());
    }
    let mut idx = vec![0usize; ranges.len()];
    let mut z: Vec<f64> = ranges.iter().map(|r| r[0]).collect();
    loop {
        if f(&z) {
            return Some(());
        }
        let mut d = 0;
        loop {
            if d == ranges.len() {
                return Some(());
            }
            idx[d] += 1;
            if idx[d] < ranges[d].len() {
                z[d] = ranges[d][idx[d]];
                break;
            }
            idx[d] = 0;
            z[d] = ranges[d][0];
            d += 1;
        }
    }
}

impl Cx<'_> {
    pub fn lints(&mut self, hir: &Hir) {
        for set in &hir.sets {
            let md = hir.model(set.model);
            let world: Bbox = md.grid.axes.iter().map(|_| (f64::NEG_INFINITY, f64::INFINITY)).collect();
            let gb = grid_box(&md.grid);
            let b = bbox(&set.expr, &world);
            if is_empty(&b) || set.expr == SetExpr::Empty {
                self.diags.push(
                    Diagnostic::warning(Code::W0101, format!("set `{}` is empty", set.name))
                        .with_primary(set.span, "no state satisfies this")
                        .with_note("its bounds contradict each other"),
                );
                continue;
            }
            let b = bbox(&set.expr, &gb);
            if is_empty(&b) {
                self.diags.push(
                    Diagnostic::warning(Code::W0101, format!("set `{}` is empty on the grid", set.name))
                        .with_primary(set.span, "lies outside the grid")
                        .with_secondary(self.head(md.grid_span), "the grid"),
                );
                continue;
            }
            for axis in set.expr.axes() {
                let a = &md.grid.axes[axis];
                let (lo, hi) = b[axis];
                let width = match &set.expr {
                    SetExpr::AngleInterval { lo, hi, .. } if lo > hi => hi - lo + std::f64::consts::TAU,
                    _ => hi - lo,
                };
                if width < a.spacing() * (1.0 - 1e-9) && (lo > a.lo || hi < a.hi) {
                    let st = &md.model.states[axis];
                    self.diags.push(
                        Diagnostic::warning(
                            Code::W0102,
                            format!("set `{}` is narrower than one grid cell", set.name),
                        )
                        .with_primary(
                            set.span,
                            format!("spans {} {} of `{}`", fmt(width), st.dimension.si_unit(), st.name),
                        )
                        .with_secondary(
                            self.head(md.grid_span),
                            format!(
                                "cells of `{}` are {} {}",
                                st.name,
                                fmt(a.spacing()),
                                st.dimension.si_unit()
                            ),
                        )
                        .with_help("widen the set or refine the grid; it may contain no grid node"),
                    );
                    break;
                }
            }
        }
        for v in &hir.vehicles {
            let md = hir.model(v.model);
            let exit = &hir.set(v.exit);
            let gb = grid_box(&md.grid);
            let b = bbox(&exit.expr, &gb);
            let model: &Model = &md.model;
            let period = |i: usize| model.states.get(i).and_then(|s| s.period);
            let mut inside = 0usize;
            let road = road_constraint(hir, &v.spec);
            let mut reached = false;
            let sampled = if is_empty(&b) {
                Some(())
            } else {
                nodes_in(&md.grid, &b, |z| {
                    if exit.expr.contains(z, &period) {
                        inside += 1;
                        if road.as_ref().is_none_or(|r| r.contains(z, &period)) {
                            reached = true;
                            return true;
                        }
                    }
                    false
                })
            };
            if sampled.is_none() {
                continue;
            }
            if inside == 0 {
                self.diags.push(
                    Diagnostic::warning(
                        Code::W0104,
                        format!("the goal `{}` of `{}` contains no grid node", exit.name, v.name),
                    )
                    .with_primary(exit.span, "outside the grid, or narrower than a grid cell")
                    .with_secondary(self.head(md.grid_span), "the grid")
                    .with_help("move the goal inside the grid or refine the grid"),
                );
            } else if !reached {
                self.diags.push(
                    Diagnostic::warning(
                        Code::W0103,
                        format!(
                            "the goal `{}` of `{}` is not reachable by any road region",
                            exit.name, v.name
                        ),
                    )
                    .with_primary(
                        exit.span,
                        "no grid node of the goal satisfies the vehicle's `always` constraint",
                    )
                    .with_secondary(v.spec.span, "the constraint")
                    .with_help("the vehicle can never arrive: check the lanes and headings of its roads"),
                );
            }
        }
        self.diags.extend(resolution_lints(hir));
        let samples = hir.time.num_samples() as f64;
        let bytes: f64 = hir
            .vehicles
            .iter()
            .map(|v| samples * hir.model(v.model).grid.num_nodes() as f64 * 4.0 * TUBES_PER_VEHICLE)
            .sum();
        if bytes > MEMORY_LIMIT
            && let Some(v) = hir.vehicles.first()
        {
            let md = hir.model(v.model);
            self.diags.push(
                Diagnostic::warning(
                    Code::W0105,
                    format!("the solve needs about {:.1} GiB of tube storage", bytes / 1024f64.powi(3)),
                )
                .with_primary(self.head(md.grid_span), format!("{} nodes × {} samples", md.grid.num_nodes(), hir.time.num_samples()))
                .with_note(format!(
                    "estimate: samples × nodes × 4 bytes × {TUBES_PER_VEHICLE} tubes per vehicle; the limit is 8 GiB"
                ))
                .with_help("coarsen the grid or sample less often (`every`)"),
            );
        }
    }
}

/// Lints that depend on the grid's resolution and must be given again for the grid actually
/// solved (`islc verify --grid`): W0106 when a cell on the position plane is wider than the
/// clearance plus the footprints a lower vehicle keeps to a higher one. The verdict stays sound
/// (half the cell diagonal is added to the safety distance), but it is then decided by the
/// grid rather than by the rules: a lower vehicle may be called infeasible only because the
/// grid is coarse.
pub fn resolution_lints(hir: &Hir) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let mut seen = Vec::new();
    for v in &hir.vehicles {
        let higher = conflicts(&v.spec);
        if higher.is_empty() || seen.contains(&v.model) {
            continue;
        }
        let md = hir.model(v.model);
        let Some([px, py]) = md.model.position else { continue };
        let h = md.grid.axes[px].spacing().max(md.grid.axes[py].spacing());
        let footprints =
            higher.iter().map(|&o| hir.vehicle(o).footprint).fold(f64::INFINITY, f64::min) + v.footprint;
        let physical = hir.clearance + footprints;
        // Without a clearance or footprints there is no physical distance to compare with.
        if physical > 0.0 && h > physical * (1.0 + 1e-9) {
            seen.push(v.model);
            let diag = 0.5 * md.grid.axes[px].spacing().hypot(md.grid.axes[py].spacing());
            out.push(
                Diagnostic::warning(
                    Code::W0106,
                    format!(
                        "grid cells of {} m on the position plane are wider than the clearance and footprints ({} m)",
                        fmt(h),
                        fmt(physical)
                    ),
                )
                .with_primary(md.grid_span, format!("`{}` is kept {} m more away (half a cell diagonal)", v.name, fmt(diag)))
                .with_note("verdicts stay sound, but a lower-priority vehicle may be infeasible only because the grid is coarse")
                .with_help(format!(
                    "use at least {} nodes on `{}` and {} on `{}` for cells no wider than {} m",
                    nodes_for(&md.grid.axes[px], physical),
                    md.model.states[px].name,
                    nodes_for(&md.grid.axes[py], physical),
                    md.model.states[py].name,
                    fmt(physical)
                )),
            );
        }
    }
    out
}

/// Nodes an axis needs for a spacing of at most `h`.
fn nodes_for(a: &crate::model::GridAxis, h: f64) -> usize {
    if h <= 0.0 {
        return a.n;
    }
    let cells = ((a.hi - a.lo) / h).ceil() as usize;
    if a.periodic { cells.max(2) } else { cells + 1 }
}

/// The higher-priority vehicles a specification's `conflict(..)` atoms name.
fn conflicts(f: &super::hir::Formula) -> Vec<super::hir::VehicleId> {
    let mut out = Vec::new();
    let mut stack = vec![f];
    while let Some(f) = stack.pop() {
        match &f.kind {
            FormulaKind::Conflict(vs) => out.extend(vs.iter().copied()),
            FormulaKind::Not(a) | FormulaKind::Eventually(a, _) | FormulaKind::Always(a, _) => stack.push(a),
            FormulaKind::Implies(a, b) | FormulaKind::Until(a, b, _) => stack.extend([&**a, &**b]),
            FormulaKind::And(xs) | FormulaKind::Or(xs) => stack.extend(xs),
            FormulaKind::True | FormulaKind::False | FormulaKind::Atom(_) => {}
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}
