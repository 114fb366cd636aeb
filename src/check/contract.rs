//! What the reservation contract needs of a scenario, checked before any solve.
//!
//! An admitted vehicle is promised to lower vehicles as everything its model and its rules allow
//! inside its reported windows; its corridor is computed on the grid, inside its satisfaction
//! set. Two kinds of spec would make that corridor smaller than the behaviour the spec allows:
//!
//! - **E0227, a state bounded only by the grid.** A grid axis ends somewhere; a vehicle whose
//!   model and `always` rules do not keep the state inside those ends can truly go past them
//!   (faster than the velocity axis's last node, say), where no tube follows it. Every bounded
//!   (non-periodic) axis that is not a position axis must be bounded inside the grid by the
//!   vehicle's unconditional `always` rules. (The position axes' grid is the modelled area: a
//!   vehicle is in the scene from its entry to its exit, so its rules bound its position.)
//! - **E0228, a goal that is not the exit, on a vehicle others avoid.** The satisfaction set of
//!   `a until g` or `eventually g` holds the states from which `g` is still ahead. Once the
//!   vehicle has reached `g` it may still drive on (the spec no longer constrains it towards the
//!   exit), outside that set and so outside its corridor. Where `g` is inside the exit the
//!   vehicle has left the scene there; any other goal on a vehicle that lower vehicles avoid
//!   would under-reserve.
//!
//! Both are decided on the HIR alone, conservatively: a bound counts only when the bounding box
//! of the rules (see [`super::lints::bbox`]) proves it; a goal counts as inside the exit only
//! when it is the exit set, or an `and` with the exit set as one side.

use super::hir::{Formula, FormulaKind, Hir, SetId, VehicleId};
use super::lints::{bbox, conflicts, road_constraint};
use super::sets::fmt;
use crate::diagnostic::{Code, Diagnostic};
use crate::source::Span;

/// Relative tolerance when comparing a rule's bound with the grid's end.
const TOL: f64 = 1e-9;

/// The errors E0227 and E0228 of every vehicle of `hir`.
pub fn contract_errors(hir: &Hir, head: &dyn Fn(Span) -> Span) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    for v in &hir.vehicles {
        out.extend(grid_only_bounds(hir, v, head));
    }
    // Which vehicles some lower vehicle avoids (`always not conflict(...)` names them).
    let mut avoided: Vec<(VehicleId, &str)> = Vec::new();
    for v in &hir.vehicles {
        for id in conflicts(&v.spec) {
            if !avoided.iter().any(|(a, _)| *a == id) {
                avoided.push((id, v.name.as_str()));
            }
        }
    }
    for (id, by) in avoided {
        let v = hir.vehicle(id);
        for (goal, op) in goals(&v.spec) {
            if !inside_exit(hir, goal, v.exit) {
                out.push(
                    Diagnostic::error(
                        Code::E0228,
                        format!("vehicle `{}` is avoided by lower vehicles, but its goal is not its exit", v.name),
                    )
                    .with_primary(goal.span, "this goal")
                    .with_secondary(op, format!("after reaching it, `{}` may still drive on", v.name))
                    .with_secondary(hir.set(v.exit).span, "its exit")
                    .with_note(format!(
                        "`{by}` keeps away from `{}`'s corridor, which holds only the states from which its goals are \
                         still ahead: what its spec allows after this goal would not be reserved",
                        v.name
                    ))
                    .with_help(format!(
                        "make the exit the goal (`eventually {exit}`, or `... until {exit}`) and put the rest in \
                         `always` rules, or give the goal as `{exit} and ...`",
                        exit = hir.set(v.exit).name
                    )),
                );
            }
        }
    }
    out
}

/// E0227 for each state axis of `v`'s model that only the grid bounds.
fn grid_only_bounds(hir: &Hir, v: &super::hir::Vehicle, head: &dyn Fn(Span) -> Span) -> Vec<Diagnostic> {
    let md = hir.model(v.model);
    let world: Vec<(f64, f64)> = md.grid.axes.iter().map(|_| (f64::NEG_INFINITY, f64::INFINITY)).collect();
    let rules = road_constraint(hir, &v.spec);
    let b = match &rules {
        Some(r) => bbox(r, &world),
        None => world.clone(),
    };
    let position = md.model.position.unwrap_or([usize::MAX; 2]);
    let mut out = Vec::new();
    for (i, a) in md.grid.axes.iter().enumerate() {
        if a.periodic || position.contains(&i) {
            continue;
        }
        let tol = TOL * (a.hi - a.lo).abs().max(1.0);
        let (lo, hi) = b[i];
        // An empty box is an empty rule set: W0101 says so; nothing to bound.
        if lo > hi {
            continue;
        }
        let (below, above) = (lo < a.lo - tol, hi > a.hi + tol);
        if !below && !above {
            continue;
        }
        let st = &md.model.states[i];
        let unit = st.dimension.si_unit();
        let side = match (below, above) {
            (true, true) => format!("below {} {unit} or above {} {unit}", fmt(a.lo), fmt(a.hi)),
            (true, false) => format!("below {} {unit}", fmt(a.lo)),
            _ => format!("above {} {unit}", fmt(a.hi)),
        };
        let allowed = |x: f64| {
            if x.is_finite() {
                format!("{} {unit}", fmt(x))
            } else if x > 0.0 {
                "∞".into()
            } else {
                "-∞".into()
            }
        };
        out.push(
            Diagnostic::error(
                Code::E0227,
                format!("the grid is the only bound on `{}` of vehicle `{}`", st.name, v.name),
            )
            .with_primary(v.spec.span, match &rules {
                Some(_) => format!("its `always` rules allow `{}` from {} to {}", st.name, allowed(lo), allowed(hi)),
                None => format!("no `always` rule bounds `{}`", st.name),
            })
            .with_secondary(head(md.grid_span), format!("the grid ends at `{}` in [{}, {}] {unit}", st.name, fmt(a.lo), fmt(a.hi)))
            .with_note(format!(
                "nothing in model `{}` or in the rules keeps `{}` from going {side}: the vehicle may go there, where no tube \
                 follows it, and lower vehicles would not be kept away from where it truly is",
                md.model.name, st.name
            ))
            .with_help(format!(
                "add the limit the vehicle obeys to its spec: `and always {} in [{}, {}] {unit}` (or widen the grid)",
                st.name,
                fmt(a.lo.max(lo)),
                fmt(a.hi.min(hi)),
            )),
        );
    }
    out
}

/// The goals of the `eventually` and `until` operators of `f`, with the operator's span.
fn goals(f: &Formula) -> Vec<(&Formula, Span)> {
    let mut out = Vec::new();
    let mut stack = vec![f];
    while let Some(f) = stack.pop() {
        match &f.kind {
            FormulaKind::Eventually(g, _) | FormulaKind::Until(_, g, _) => out.push((&**g, f.span)),
            FormulaKind::Not(a) | FormulaKind::Always(a, _) => stack.push(a),
            FormulaKind::Implies(a, b) => stack.extend([&**a, &**b]),
            FormulaKind::And(xs) | FormulaKind::Or(xs) => stack.extend(xs),
            FormulaKind::True | FormulaKind::False | FormulaKind::Atom(_) | FormulaKind::Conflict(_) => {}
        }
    }
    out
}

/// Whether the goal `g` is provably inside the exit set: the exit itself, or a conjunction
/// with such a side.
fn inside_exit(hir: &Hir, g: &Formula, exit: SetId) -> bool {
    match &g.kind {
        FormulaKind::Atom(id) => *id == exit || hir.set(*id).expr == hir.set(exit).expr,
        FormulaKind::And(xs) => xs.iter().any(|x| inside_exit(hir, x, exit)),
        FormulaKind::False => true,
        _ => false,
    }
}
