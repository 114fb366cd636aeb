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
use crate::model::{FRONT_CELLS, GridSpec, Model, SetExpr, front_error};
use crate::source::Span;

/// Bytes of tube storage above which W0105 warns (8 GiB).
pub const MEMORY_LIMIT: f64 = 8.0 * 1024.0 * 1024.0 * 1024.0;
/// Tubes stored per vehicle in the estimate: offline backward tube, online backward tube and
/// the forward corridor.
pub const TUBES_PER_VEHICLE: f64 = 3.0;
/// Most grid nodes sampled for one goal.
const MAX_SAMPLES: usize = 4_000_000;
/// Grid nodes sampled (about) for a vehicle's planar speed (W0108).
const SPEED_SAMPLES: usize = 100_000;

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
pub(super) fn road_constraint(hir: &Hir, f: &super::hir::Formula) -> Option<SetExpr> {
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

/// The coordinates of the grid nodes inside `b`, per axis (at most `MAX_SAMPLES` nodes in
/// all); `None` when there are more.
fn lattice(g: &GridSpec, b: &Bbox) -> Option<Vec<Vec<f64>>> {
    let mut ranges = Vec::new();
    let mut total = 1usize;
    for (a, (lo, hi)) in g.axes.iter().zip(b) {
        // The node indices inside [lo, hi], found arithmetically (an axis may have billions of
        // nodes before the memory check refuses the run).
        let h = a.spacing();
        let tol = 1e-9 * h;
        let first = (((lo - tol - a.lo) / h).ceil().max(0.0)).min(a.n as f64) as usize;
        let last = ((hi + tol - a.lo) / h).floor().min(a.n as f64 - 1.0);
        let count = if last < first as f64 { 0 } else { last as usize + 1 - first };
        total = total.saturating_mul(count);
        if total > MAX_SAMPLES {
            return None;
        }
        if total == 0 {
            return Some(vec![Vec::new()]);
        }
        let ks: Vec<f64> =
            (first..first + count).map(|k| a.coord(k)).filter(|c| *c >= lo - tol && *c <= hi + tol).collect();
        ranges.push(ks);
    }
    Some(ranges)
}

/// Call `f` on every point of the product of `axes` (the first axis varies fastest) until it
/// returns true; whether it did.
fn visit(axes: &[Vec<f64>], mut f: impl FnMut(&[f64]) -> bool) -> bool {
    if axes.iter().any(Vec::is_empty) {
        return false;
    }
    let mut idx = vec![0usize; axes.len()];
    let mut z: Vec<f64> = axes.iter().map(|r| r[0]).collect();
    loop {
        if f(&z) {
            return true;
        }
        let mut d = 0;
        loop {
            if d == axes.len() {
                return false;
            }
            idx[d] += 1;
            if idx[d] < axes[d].len() {
                z[d] = axes[d][idx[d]];
                break;
            }
            idx[d] = 0;
            z[d] = axes[d][0];
            d += 1;
        }
    }
}

/// For every axis, which of its coordinates in `axes` a point of `s` may have: each entry is
/// false only where no point with that coordinate satisfies [`SetExpr::contains`] (the same
/// comparisons on one axis: intervals, angle intervals and boxes bound their axes, unions and
/// intersections combine their parts, the shapes that couple axes bound none). A sampling
/// lint that skips the coordinates marked false skips only points outside `s`, so it finds
/// exactly what visiting every point finds, without evaluating the rest.
fn axis_masks(s: &SetExpr, axes: &[Vec<f64>], period: &dyn Fn(usize) -> Option<f64>) -> Vec<Vec<bool>> {
    let all = |v: bool| axes.iter().map(|a| vec![v; a.len()]).collect::<Vec<_>>();
    let bound = |m: &mut Vec<Vec<bool>>, axis: usize, keep: &dyn Fn(f64) -> bool| {
        if let (Some(m), Some(cs)) = (m.get_mut(axis), axes.get(axis)) {
            for (k, c) in m.iter_mut().zip(cs) {
                *k &= keep(*c);
            }
        }
    };
    match s {
        SetExpr::Empty => all(false),
        SetExpr::Full
        | SetExpr::Complement(_)
        | SetExpr::HalfSpace { .. }
        | SetExpr::Ball { .. }
        | SetExpr::Polygon { .. } => all(true),
        SetExpr::Interval { axis, lo, hi } => {
            let mut m = all(true);
            bound(&mut m, *axis, &|c| *lo <= c && c <= *hi);
            m
        }
        SetExpr::AngleInterval { axis, lo, hi } => {
            let mut m = all(true);
            let p = period(*axis).unwrap_or(std::f64::consts::TAU);
            let wrap = |a: f64| a.rem_euclid(p);
            bound(&mut m, *axis, &|c| wrap(c - lo) <= wrap(hi - lo) + 1e-12);
            m
        }
        SetExpr::Box { axes: bx, lo, hi } => {
            let mut m = all(true);
            for (&i, (&l, &h)) in bx.iter().zip(lo.iter().zip(hi)) {
                bound(&mut m, i, &|c| l <= c && c <= h);
            }
            m
        }
        SetExpr::Intersection(xs) => {
            let mut m = all(true);
            for x in xs {
                combine(&mut m, &axis_masks(x, axes, period), |a, b| a && b);
            }
            m
        }
        SetExpr::Union(xs) => {
            let mut m = all(false);
            for x in xs {
                combine(&mut m, &axis_masks(x, axes, period), |a, b| a || b);
            }
            m
        }
    }
}

fn combine(m: &mut [Vec<bool>], other: &[Vec<bool>], f: impl Fn(bool, bool) -> bool) {
    for (a, b) in m.iter_mut().zip(other) {
        for (x, y) in a.iter_mut().zip(b) {
            *x = f(*x, *y);
        }
    }
}

/// The coordinates of `axes` that `mask` keeps.
fn masked(axes: &[Vec<f64>], mask: &[Vec<bool>]) -> Vec<Vec<f64>> {
    axes.iter()
        .zip(mask)
        .map(|(cs, m)| cs.iter().zip(m).filter(|(_, k)| **k).map(|(c, _)| *c).collect())
        .collect()
}

impl Cx<'_> {
    pub fn lints(&mut self, hir: &Hir) {
        for set in &hir.sets {
            let md = hir.model(set.model);
            let world: Bbox = md.grid.axes.iter().map(|_| (f64::NEG_INFINITY, f64::INFINITY)).collect();
            let b = bbox(&set.expr, &world);
            if is_empty(&b) || set.expr == SetExpr::Empty {
                self.diags.push(
                    Diagnostic::warning(Code::W0101, format!("set `{}` is empty", set.name))
                        .with_primary(set.span, "no state satisfies this")
                        .with_note("its bounds contradict each other"),
                );
                continue;
            }
        }
        let head = |span| self.head(span);
        for d in grid_lints(hir, &head) {
            self.diags.push(d);
        }
    }
}

/// The narrowest axis a set bounds (on the grid's box), as `(axis, width, width in cells)`;
/// `None` when it bounds none below the grid's extent. Resolution lints (W0102, W0107) and
/// the runtime's explanations of infeasible verdicts both read it.
pub fn narrowest_axis(expr: &SetExpr, grid: &GridSpec) -> Option<(usize, f64, f64)> {
    let b = bbox(expr, &grid_box(grid));
    if is_empty(&b) {
        return None;
    }
    expr.axes()
        .into_iter()
        .filter_map(|axis| {
            let a = grid.axes.get(axis)?;
            let (lo, hi) = b[axis];
            let width = match expr {
                SetExpr::AngleInterval { lo, hi, .. } if lo > hi => hi - lo + std::f64::consts::TAU,
                _ => hi - lo,
            };
            ((lo > a.lo || hi < a.hi) && !(a.periodic && width >= a.hi - a.lo)).then_some((
                axis,
                width,
                width / a.spacing(),
            ))
        })
        .min_by(|x, y| x.2.total_cmp(&y.2))
}

/// `span` shortened to its declaration's first line (up to `{` or the line end), as
/// secondary labels on a `grid` declaration show it.
pub fn decl_head(map: &crate::source::SourceMap, span: Span) -> Span {
    let t = map.get(span.source).text.get(span.range()).unwrap_or("");
    let cut = t.find(['{', '\n']).unwrap_or(t.len());
    let len = t[..cut].trim_end().len().max(1).min(t.len());
    Span { end: span.start + len as u32, ..span }
}

/// Lints that depend on the grid (W01xx): given by `islc check` for the file's grid, and again
/// by `islc verify` for the grid actually solved (after `--grid` / `--grid-scale`). Sets empty
/// on the grid (W0101), narrower than one (W0102) or two (W0107) cells, goals (W0103, W0104)
/// and entries (W0109) no road node reaches, the memory estimate (W0105), cells wider than the
/// clearance and footprints (W0106), and vehicles that move more than a cell between samples
/// (W0108). `head` shortens a declaration's span to its first line.
pub fn grid_lints(hir: &Hir, head: &dyn Fn(Span) -> Span) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    // An entry or exit that lies wholly outside the grid is an error (E0229, below: no grid
    // resolution puts a node in it), not the warning W0101 other sets get.
    let ends: std::collections::HashSet<u32> =
        hir.vehicles.iter().flat_map(|v| [v.entry.0, v.exit.0]).collect();
    for (set_index, set) in hir.sets.iter().enumerate() {
        let md = hir.model(set.model);
        let world: Bbox = md.grid.axes.iter().map(|_| (f64::NEG_INFINITY, f64::INFINITY)).collect();
        let gb = grid_box(&md.grid);
        if is_empty(&bbox(&set.expr, &world)) || set.expr == SetExpr::Empty {
            continue;
        }
        let b = bbox(&set.expr, &gb);
        if is_empty(&b) && ends.contains(&(set_index as u32)) {
            continue;
        }
        if is_empty(&b) {
            out.push(
                Diagnostic::warning(Code::W0101, format!("set `{}` is empty on the grid", set.name))
                    .with_primary(set.span, "lies outside the grid")
                    .with_secondary(head(md.grid_span), "the grid"),
            );
            continue;
        }
        // The narrowest bounded axis, in cells: under one cell W0102, under two W0107.
        let narrowest = narrowest_axis(&set.expr, &md.grid);
        let Some((axis, width, cells)) = narrowest else { continue };
        let a = &md.grid.axes[axis];
        let st = &md.model.states[axis];
        let unit = st.dimension.si_unit();
        // A set that the grid's bounds cut: its width on the grid is not the one written.
        let (wlo, whi) = bbox(&set.expr, &world)[axis];
        // (A half-space such as `y >= 0.95 m` at the grid's edge is meant to reach beyond it.)
        let clipped = wlo.is_finite() && whi.is_finite() && (whi - wlo) > width * (1.0 + 1e-9) + 1e-12;
        if cells < 1.0 - 1e-9 {
            let d = Diagnostic::warning(
                Code::W0102,
                format!("set `{}` is narrower than one grid cell", set.name),
            )
            .with_primary(set.span, format!("spans {} {unit} of `{}`", fmt(width), st.name))
            .with_secondary(
                head(md.grid_span),
                format!("cells of `{}` are {} {unit}", st.name, fmt(a.spacing())),
            );
            out.push(if clipped {
                d.with_note(format!(
                    "it reaches beyond the grid, which spans `{}` from {} to {} {unit}: only {} {unit} of it is inside",
                    st.name,
                    fmt(a.lo),
                    fmt(a.hi),
                    fmt(width)
                ))
                .with_help("move the set inside the grid, or widen the grid's bounds; it may contain no grid node")
            } else {
                d.with_help("widen the set or refine the grid; it may contain no grid node")
            });
        } else if cells < 2.0 - 1e-9 {
            // A set one to two cells wide holds one row of nodes, and the scheme's dissipation
            // erodes a tube that must stay in it within a few steps.
            out.push(
                Diagnostic::warning(
                    Code::W0107,
                    format!("set `{}` is narrower than two grid cells", set.name),
                )
                .with_primary(set.span, format!("spans {} {unit} of `{}`", fmt(width), st.name))
                .with_secondary(
                    head(md.grid_span),
                    format!("cells of `{}` are {} {unit}", st.name, fmt(a.spacing())),
                )
                .with_note(
                    "a tube that must stay in it erodes: a verdict may be infeasible because of the grid",
                )
                .with_help(format!(
                    "use at least {} nodes on `{}` (cells of {} {unit} or less), or widen the set",
                    // The set is at least one cell wide here: about twice the axis's nodes.
                    nodes_for(a, width / 2.0).unwrap_or(2 * a.n),
                    st.name,
                    fmt(width / 2.0)
                )),
            );
        }
    }
    for v in &hir.vehicles {
        let md = hir.model(v.model);
        let gb = grid_box(&md.grid);
        let world: Bbox = md.grid.axes.iter().map(|_| (f64::NEG_INFINITY, f64::INFINITY)).collect();
        let mut outside = false;
        for (role, id) in [("entry", v.entry), ("exit", v.exit)] {
            let set = hir.set(id);
            let whole = bbox(&set.expr, &world);
            if is_empty(&whole) || set.expr == SetExpr::Empty || !is_empty(&bbox(&set.expr, &gb)) {
                continue;
            }
            outside = true;
            // The first axis on which the set and the grid do not meet, for the label.
            let apart = md.grid.axes.iter().enumerate().find(|(i, a)| {
                let (lo, hi) = whole[*i];
                !a.periodic && (hi < a.lo || lo > a.hi)
            });
            let label = match apart {
                Some((i, a)) => {
                    let st = &md.model.states[i];
                    let unit = st.dimension.si_unit();
                    format!("the grid spans `{}` from {} to {} {unit}", st.name, fmt(a.lo), fmt(a.hi))
                }
                None => "the grid".to_string(),
            };
            let never = if role == "exit" { "can never leave through it" } else { "can never enter" };
            out.push(
                Diagnostic::error(
                    Code::E0229,
                    format!("the {role} `{}` of `{}` lies outside the grid", set.name, v.name),
                )
                .with_primary(set.span, format!("no state of the grid is in it: `{}` {never}", v.name))
                .with_secondary(head(md.grid_span), label)
                .with_help(format!("move `{}` inside the grid, or widen the grid's bounds", set.name)),
            );
        }
        if outside {
            continue;
        }
        let road = road_constraint(hir, &v.spec);
        let exit = hir.set(v.exit);
        match on_road(hir, v.model, &exit.expr, road.as_ref()) {
            Some(OnRoad::Empty) => out.push(
                Diagnostic::warning(
                    Code::W0104,
                    format!("the goal `{}` of `{}` contains no grid node", exit.name, v.name),
                )
                .with_primary(exit.span, "outside the grid, or narrower than a grid cell")
                .with_secondary(head(md.grid_span), "the grid")
                .with_help("move the goal inside the grid or refine the grid"),
            ),
            Some(OnRoad::Off(_)) => out.push(
                Diagnostic::warning(
                    Code::W0103,
                    format!("the goal `{}` of `{}` is not reachable by any road region", exit.name, v.name),
                )
                .with_primary(
                    exit.span,
                    "no grid node of the goal satisfies the vehicle's `always` constraint",
                )
                .with_secondary(v.spec.span, "the constraint")
                .with_help("the vehicle can never arrive: check the lanes and headings of its roads"),
            ),
            _ => {}
        }
        let entry = hir.set(v.entry);
        if let Some(OnRoad::Off(n)) = on_road(hir, v.model, &entry.expr, road.as_ref()) {
            out.push(
                Diagnostic::warning(
                    Code::W0109,
                    format!("no state of the entry `{}` of `{}` obeys its `always` rules", entry.name, v.name),
                )
                .with_primary(entry.span, format!("none of its {n} grid nodes satisfies the vehicle's `always` constraint"))
                .with_secondary(v.spec.span, "the constraint")
                .with_help("the vehicle breaks its rules the moment it enters: check the entry against its lanes, headings and speeds"),
            );
        }
    }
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
        out.push(
                Diagnostic::warning(
                    Code::W0105,
                    format!("the solve needs about {:.1} GiB of tube storage", bytes / 1024f64.powi(3)),
                )
                .with_primary(head(md.grid_span), format!("{} nodes × {} samples", md.grid.num_nodes(), hir.time.num_samples()))
                .with_note(format!(
                    "estimate: samples × nodes × 4 bytes × {TUBES_PER_VEHICLE} tubes per vehicle; the limit is 8 GiB"
                ))
                .with_help("coarsen the grid or sample less often (`every`)"),
            );
    }
    out.extend(resolution_lints(hir, head));
    out.extend(sampling_lints(hir, head));
    out
}

/// What the grid nodes of a set (within its bounding box) show against a vehicle's road.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum OnRoad {
    /// The set holds no grid node.
    Empty,
    /// The set holds this many grid nodes, none of which satisfies the road.
    Off(usize),
    /// A grid node of the set satisfies the road (counting stops there).
    On,
}

/// The grid nodes of `set` (within its bounding box, at most [`MAX_SAMPLES`]) against `road`;
/// `None` when there are too many to sample. Only nodes whose every coordinate the set and
/// the road may have ([`axis_masks`]) are evaluated; the search stops at the first node on the
/// road, and the set's nodes are counted only when there is none.
fn on_road(hir: &Hir, model: super::hir::ModelId, set: &SetExpr, road: Option<&SetExpr>) -> Option<OnRoad> {
    let md = hir.model(model);
    let b = bbox(set, &grid_box(&md.grid));
    if is_empty(&b) {
        return Some(OnRoad::Empty);
    }
    let m: &Model = &md.model;
    let period = |i: usize| m.states.get(i).and_then(|s| s.period);
    let axes = lattice(&md.grid, &b)?;
    let in_set = axis_masks(set, &axes, &period);
    let mut both = in_set.clone();
    if let Some(r) = road {
        combine(&mut both, &axis_masks(r, &axes, &period), |a, b| a && b);
    }
    let on = |z: &[f64]| set.contains(z, &period) && road.is_none_or(|r| r.contains(z, &period));
    if visit(&masked(&axes, &both), on) {
        return Some(OnRoad::On);
    }
    let mut inside = 0usize;
    visit(&masked(&axes, &in_set), |z| {
        inside += usize::from(set.contains(z, &period));
        false
    });
    Some(if inside == 0 { OnRoad::Empty } else { OnRoad::Off(inside) })
}

/// W0108: a vehicle that lower-priority vehicles avoid, whose speed (inside its `always` rules)
/// carries it further than a cell of the position plane between two samples, so far that half
/// a step's travel (the sweep added to the danger set around it) exceeds the rest of the safety
/// distance (clearance, footprints, half the cell diagonal, the front error): the sampling then sets most of the
/// safety distance, not the rules (as W0106 for the grid). Verdicts stay sound.
fn sampling_lints(hir: &Hir, head: &dyn Fn(Span) -> Span) -> Vec<Diagnostic> {
    let dt = hir.time.step;
    // Vehicles of one model whose rules allow the same speeds share one warning.
    let mut groups: Vec<(super::hir::ModelId, [f64; 3], Vec<String>)> = Vec::new();
    // Per vehicle avoided by a lower one: the smallest footprint of those that avoid it.
    let mut avoided: Vec<Option<f64>> = vec![None; hir.vehicles.len()];
    for v in &hir.vehicles {
        for h in conflicts(&v.spec) {
            if let Some(slot) = avoided.get_mut(h.0 as usize) {
                *slot = Some(slot.map_or(v.footprint, |f: f64| f.min(v.footprint)));
            }
        }
    }
    for (i, v) in hir.vehicles.iter().enumerate() {
        let Some(lower_footprint) = avoided[i] else { continue };
        let md = hir.model(v.model);
        let Some([px, py]) = md.model.position else { continue };
        let road = road_constraint(hir, &v.spec);
        let Some(speed) = planar_speed(&md.model, &md.grid, road.as_ref()) else { continue };
        let (hx, hy) = (md.grid.axes[px].spacing(), md.grid.axes[py].spacing());
        // The rest of the safety distance: clearance, footprints, half the cell diagonal and
        // the solver's front error.
        let rest = hir.clearance + v.footprint + lower_footprint + 0.5 * hx.hypot(hy) + front_error([hx, hy]);
        let sweep = 0.5 * speed[2] * dt;
        if (speed[0] * dt > hx * (1.0 + 1e-9) || speed[1] * dt > hy * (1.0 + 1e-9))
            && sweep > rest * (1.0 + 1e-9)
        {
            match groups.iter_mut().find(|g| g.0 == v.model && g.1 == speed) {
                Some(g) => g.2.push(v.name.clone()),
                None => groups.push((v.model, speed, vec![v.name.clone()])),
            }
        }
    }
    let mut out = Vec::new();
    for (model, [sx, sy, _], names) in groups {
        let md = hir.model(model);
        let Some([px, py]) = md.model.position else { continue };
        let (hx, hy) = (md.grid.axes[px].spacing(), md.grid.axes[py].spacing());
        let (mx, my) = (sx * dt, sy * dt);
        let (nx, ny) = (&md.model.states[px].name, &md.model.states[py].name);
        let who = names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ");
        let verb = if names.len() == 1 { "moves" } else { "move" };
        let every = dt * (hx / mx.max(1e-300)).min(hy / my.max(1e-300));
        out.push(
            Diagnostic::warning(Code::W0108, format!("{who} {verb} more than a grid cell per time step"))
                .with_primary(head(md.grid_span), format!("cells of {} m × {} m on `{nx}`, `{ny}`", fmt(hx), fmt(hy)))
                .with_note(format!(
                    "within the rules, up to {mx:.3} m along `{nx}` and {my:.3} m along `{ny}` in one step of {} s",
                    fmt(dt)
                ))
                .with_note(
                    "verdicts stay sound (danger sets are swept over each step), but lower-priority vehicles keep half a step's travel more away, more than the clearance, footprints, grid and numerics terms together: the sampling sets most of the safety distance",
                )
                .with_help(format!("sample every {every:.3} s or less (`every`)")),
        );
    }
    out
}

/// The largest `|ẋ|`, `|ẏ|` and planar speed over the grid nodes inside `road` (a sub-lattice of at most about
/// [`SPEED_SAMPLES`] nodes; every input and disturbance at its worst bound).
fn planar_speed(model: &Model, grid: &GridSpec, road: Option<&SetExpr>) -> Option<[f64; 3]> {
    let [px, py] = model.position?;
    let d = model.dim();
    let per_axis = (SPEED_SAMPLES as f64).powf(1.0 / d as f64).floor().max(2.0) as usize;
    let picks: Vec<Vec<f64>> = grid
        .axes
        .iter()
        .map(|a| {
            let k = a.n.min(per_axis);
            (0..k).map(|i| a.coord(if k == 1 { 0 } else { i * (a.n - 1) / (k - 1) })).collect()
        })
        .collect();
    let period = |i: usize| model.states.get(i).and_then(|s| s.period);
    let bound = |b: &crate::model::BoundedVar| b.lo.abs().max(b.hi.abs());
    let rate = |i: usize, z: &[f64]| {
        let dy = &model.dynamics;
        dy.f[i].eval(z).abs()
            + dy.g[i].iter().zip(&model.inputs).map(|(g, u)| g.eval(z).abs() * bound(u)).sum::<f64>()
            + dy.h[i].iter().zip(&model.disturbances).map(|(h, w)| h.eval(z).abs() * bound(w)).sum::<f64>()
    };
    // Coordinates the road rules out on their own axis are not sampled ([`axis_masks`]):
    // no node with one of them passes the road test below.
    let picks = match road {
        Some(r) => masked(&picks, &axis_masks(r, &picks, &period)),
        None => picks,
    };
    let mut best: Option<[f64; 3]> = None;
    visit(&picks, |z| {
        if road.is_none_or(|r| r.contains(z, &period)) {
            let (a, b) = (rate(px, z), rate(py, z));
            if a.is_finite() && b.is_finite() {
                let cur = best.unwrap_or([0.0, 0.0, 0.0]);
                best = Some([cur[0].max(a), cur[1].max(b), cur[2].max(a.hypot(b))]);
            }
        }
        false
    });
    best
}

/// Lints that depend on the grid's resolution and must be given again for the grid actually
/// solved (`islc verify --grid`): W0106 when a cell on the position plane is wider than the
/// clearance plus the footprints a lower vehicle keeps to a higher one. The cells then add more
/// to the safety distance than the rules do (the grid term, half a cell diagonal, and the
/// numerics term, the solver's front error of [`FRONT_CELLS`] cells, which the label names). The
/// verdict stays sound, but it is decided by the grid rather than by the rules: a lower vehicle
/// may be called infeasible only because the grid is coarse.
pub fn resolution_lints(hir: &Hir, head: &dyn Fn(Span) -> Span) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let mut seen = Vec::new();
    for v in &hir.vehicles {
        let higher = conflicts(&v.spec);
        if higher.is_empty() || seen.contains(&v.model) {
            continue;
        }
        let md = hir.model(v.model);
        let Some([px, py]) = md.model.position else { continue };
        let (hx, hy) = (md.grid.axes[px].spacing(), md.grid.axes[py].spacing());
        let h = hx.max(hy);
        let footprints =
            higher.iter().map(|&o| hir.vehicle(o).footprint).fold(f64::INFINITY, f64::min) + v.footprint;
        let physical = hir.clearance + footprints;
        let (diag, front) = (0.5 * hx.hypot(hy), front_error([hx, hy]));
        // Without a clearance or footprints there is no physical distance to compare with.
        if physical > 0.0 && h > physical * (1.0 + 1e-9) {
            seen.push(v.model);
            out.push(
                Diagnostic::warning(
                    Code::W0106,
                    format!(
                        "grid cells of {} m on the position plane are wider than the clearance and footprints ({} m)",
                        fmt(h),
                        fmt(physical)
                    ),
                )
                .with_primary(
                    head(md.grid_span),
                    format!(
                        "`{}` is kept {} m more away (half a cell diagonal, {} m, and the solver's front error, {} cells, {} m)",
                        v.name,
                        fmt(diag + front),
                        fmt(diag),
                        fmt(FRONT_CELLS),
                        fmt(front)
                    ),
                )
                .with_note("verdicts stay sound, but a lower-priority vehicle may be infeasible only because the grid is coarse")
                .with_help(match (nodes_for(&md.grid.axes[px], physical), nodes_for(&md.grid.axes[py], physical)) {
                    (Some(nx), Some(ny)) => format!(
                        "use at least {nx} nodes on `{}` and {ny} on `{}` for cells no wider than {} m",
                        md.model.states[px].name,
                        md.model.states[py].name,
                        fmt(physical)
                    ),
                    _ => format!(
                        "cells no wider than {} m would take more than {MAX_SUGGESTED_NODES} nodes on an axis: \
                         the clearance or the footprints are too small to be resolved by any grid",
                        fmt(physical)
                    ),
                }),
            );
        }
    }
    out
}

/// Most nodes on one axis that a help line suggests: beyond it no grid islc can hold in memory
/// would do, and the help says what to change instead.
const MAX_SUGGESTED_NODES: usize = 1 << 20;

/// Nodes an axis needs for a spacing of at most `h`; `None` when that is more than
/// [`MAX_SUGGESTED_NODES`] (a width or distance tiny against the axis, e.g. `1e-300 m`).
fn nodes_for(a: &crate::model::GridAxis, h: f64) -> Option<usize> {
    if h <= 0.0 {
        return Some(a.n);
    }
    let cells = ((a.hi - a.lo) / h).ceil();
    if cells.is_nan() || cells >= MAX_SUGGESTED_NODES as f64 {
        return None;
    }
    let cells = cells as usize;
    Some(if a.periodic { cells.max(2) } else { cells + 1 })
}

/// The higher-priority vehicles a specification's `conflict(..)` atoms name.
pub(super) fn conflicts(f: &super::hir::Formula) -> Vec<super::hir::VehicleId> {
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

#[cfg(test)]
mod tests {
    use super::{MAX_SUGGESTED_NODES, axis_masks, masked, nodes_for, visit};
    use crate::model::{GridAxis, SetExpr};
    use proptest::prelude::*;

    /// Sets over three axes (the third an angle of period 2π), of every kind.
    fn set_expr() -> impl Strategy<Value = SetExpr> {
        let v = || -2.5f64..2.5;
        let leaf = prop_oneof![
            Just(SetExpr::Empty),
            Just(SetExpr::Full),
            (0usize..3, v(), v()).prop_map(|(axis, lo, hi)| SetExpr::Interval { axis, lo, hi }),
            (-4.0f64..4.0, -4.0f64..4.0).prop_map(|(lo, hi)| SetExpr::AngleInterval { axis: 2, lo, hi }),
            (v(), v(), v()).prop_map(|(a, b, rhs)| SetExpr::HalfSpace { coeffs: vec![(0, a), (1, b)], rhs }),
            (v(), v(), 0.0f64..2.0, 0.0f64..2.0).prop_map(|(x, y, w, h)| SetExpr::Box {
                axes: vec![0, 1],
                lo: vec![x, y],
                hi: vec![x + w, y + h]
            }),
            (v(), v(), 0.0f64..2.0).prop_map(|(x, y, radius)| SetExpr::Ball {
                axes: vec![0, 1],
                center: vec![x, y],
                radius
            }),
            (v(), v()).prop_map(|(x, y)| SetExpr::Polygon {
                axes: [0, 1],
                vertices: vec![[x, y], [x + 1.0, y], [x, y + 1.0]]
            }),
        ];
        leaf.prop_recursive(4, 24, 4, |inner| {
            prop_oneof![
                proptest::collection::vec(inner.clone(), 0..4).prop_map(SetExpr::Union),
                proptest::collection::vec(inner.clone(), 0..4).prop_map(SetExpr::Intersection),
                inner.prop_map(|s| SetExpr::Complement(Box::new(s))),
            ]
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]
        /// Every node a set holds keeps all its coordinates in the set's masks, so the sampling
        /// lints, which visit only those, find every node that visiting all of them finds.
        #[test]
        fn axis_masks_keep_every_node_of_the_set(s in set_expr()) {
            let axes: Vec<Vec<f64>> = vec![
                (0..9).map(|k| -2.0 + 0.5 * k as f64).collect(),
                (0..7).map(|k| -1.5 + 0.5 * k as f64).collect(),
                (0..8).map(|k| -std::f64::consts::PI + k as f64 * std::f64::consts::TAU / 8.0).collect(),
            ];
            let period = |i: usize| (i == 2).then_some(std::f64::consts::TAU);
            let masks = axis_masks(&s, &axes, &period);
            let mut all = Vec::new();
            visit(&axes, |z| {
                if s.contains(z, &period) {
                    all.push(z.to_vec());
                }
                false
            });
            let mut kept = Vec::new();
            visit(&masked(&axes, &masks), |z| {
                if s.contains(z, &period) {
                    kept.push(z.to_vec());
                }
                false
            });
            prop_assert_eq!(kept, all);
        }
    }

    #[test]
    fn suggested_node_counts_are_exact_and_bounded() {
        let a = GridAxis { lo: -2.0, hi: 2.0, n: 21, periodic: false };
        assert_eq!(nodes_for(&a, 0.2), Some(21));
        assert_eq!(nodes_for(&a, 0.1), Some(41));
        assert_eq!(nodes_for(&a, 0.15), Some(28));
        assert_eq!(nodes_for(&a, 0.0), Some(21));
        let p = GridAxis { lo: 0.0, hi: std::f64::consts::TAU, n: 11, periodic: true };
        assert_eq!(nodes_for(&p, 1.0), Some(7));
        assert_eq!(nodes_for(&p, 100.0), Some(2));
        // Distances no grid resolves give no count (they used to overflow the addition).
        for h in [4.0 / MAX_SUGGESTED_NODES as f64, 1e-12, 1e-300, f64::MIN_POSITIVE, f64::NAN] {
            assert_eq!(nodes_for(&a, h), None, "{h}");
        }
        assert_eq!(nodes_for(&a, 4.0 / (MAX_SUGGESTED_NODES - 1) as f64), Some(MAX_SUGGESTED_NODES));
    }
}
