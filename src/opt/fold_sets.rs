//! `fold-sets`: constant folding of set expressions and set operations.
//!
//! Invariant established: no set leaf's expression contains a foldable constant (an empty
//! interval or box, a `full`/`empty` operand of a union or intersection, a double complement,
//! a one-element union/intersection); no intersection or union node has a `true`/`false` leaf,
//! a duplicate or a nested node of its own kind as a child; no complement sits on a constant;
//! tubes over an empty target or constraint are the empty leaf, `R(true; C)` over the horizon
//! is `C`, and `RCI(true)` is `true`; no set leaf holds a bound that every node of its model's grid
//! meets (`v <= 1 m/s` on a velocity axis that ends at 1 m/s is `true` there). Every rewrite is an
//! identity on the sets' states inside the grid, the only states a tube is computed on (the
//! checker's E0227 makes such bounds part of a spec, so they must cost nothing numerically).

use super::Pass;
use crate::check::hir::ModelId;
use crate::diagnostic::Diagnostics;
use crate::model::{GridAxis, GridSpec, SetExpr};
use crate::tlt::ir::{NodeId, NodeKind, Origin, SetLeaf, Tlt};

#[derive(Default)]
pub struct FoldSets;

impl Pass for FoldSets {
    const NAME: &'static str = "fold-sets";
    const DESCRIPTION: &'static str =
        "fold constant sets and set operations (∅, full, double complement, flattening)";

    fn run(&mut self, tlt: &mut Tlt, _diags: &mut Diagnostics) {
        let grids: Vec<GridSpec> = tlt.models.iter().map(|m| m.grid.clone()).collect();
        *tlt = tlt.rebuild(|new, _, old, kind| {
            let kind = match (kind, grids.get(old.model.0 as usize)) {
                (NodeKind::Set(leaf), Some(grid)) => {
                    NodeKind::Set(SetLeaf { expr: on_grid(&leaf.expr, &grid.axes), ..leaf })
                }
                (kind, _) => kind,
            };
            make(new, kind, old.model, old.origin, Self::NAME)
        });
    }
}

/// `e` with every bound that all of `axes`' nodes meet replaced by `full`: an interval, a box
/// side or a half-space whose largest value over the grid's (non-periodic) ranges is inside it.
/// Exact comparisons only: a bound a rounding error inside the grid's end is kept.
pub fn on_grid(e: &SetExpr, axes: &[GridAxis]) -> SetExpr {
    let covers = |axis: usize, lo: f64, hi: f64| {
        axes.get(axis).is_some_and(|a| !a.periodic && lo <= a.lo && hi >= a.hi)
    };
    match e {
        SetExpr::Interval { axis, lo, hi } if covers(*axis, *lo, *hi) => SetExpr::Full,
        SetExpr::Box { axes: ax, lo, hi } => {
            let keep: Vec<usize> = (0..ax.len()).filter(|&k| !covers(ax[k], lo[k], hi[k])).collect();
            match keep.len() {
                0 => SetExpr::Full,
                n if n == ax.len() => e.clone(),
                _ => SetExpr::Box {
                    axes: keep.iter().map(|&k| ax[k]).collect(),
                    lo: keep.iter().map(|&k| lo[k]).collect(),
                    hi: keep.iter().map(|&k| hi[k]).collect(),
                },
            }
        }
        SetExpr::HalfSpace { coeffs, rhs } => {
            // The largest value of Σ c·z over the grid's box, where every axis is bounded.
            let mut top = 0.0;
            for &(axis, c) in coeffs {
                match axes.get(axis) {
                    Some(a) if !a.periodic => top += (c * a.lo).max(c * a.hi),
                    _ => return e.clone(),
                }
            }
            if top <= *rhs { SetExpr::Full } else { e.clone() }
        }
        SetExpr::Union(xs) => simplify(&SetExpr::Union(xs.iter().map(|x| on_grid(x, axes)).collect())),
        SetExpr::Intersection(xs) => {
            simplify(&SetExpr::Intersection(xs.iter().map(|x| on_grid(x, axes)).collect()))
        }
        // A complement of a bound the grid meets is empty there, but an empty leaf from a
        // complement is what W0101 warns about at check time; keep it (folding it would only
        // change which warning a user sees, not the tube).
        other => other.clone(),
    }
}

/// A constant leaf (`true` = full, `false` = empty).
pub fn constant(new: &mut Tlt, full: bool, model: ModelId, origin: Origin) -> NodeId {
    let (name, expr) = if full { ("true", SetExpr::Full) } else { ("false", SetExpr::Empty) };
    new.add(NodeKind::Set(SetLeaf { set: None, name: name.into(), expr }), model, origin)
}

/// Add `kind` to `new`, folded. `origin` is the node's origin; nodes the fold makes are
/// derived from it by `pass`.
pub fn make(new: &mut Tlt, kind: NodeKind, model: ModelId, origin: Origin, pass: &'static str) -> NodeId {
    let derived = origin.derived(pass);
    match kind {
        NodeKind::Set(leaf) => {
            let expr = simplify(&leaf.expr);
            if expr == leaf.expr {
                new.add(NodeKind::Set(leaf), model, origin)
            } else {
                new.add(NodeKind::Set(SetLeaf { expr, ..leaf }), model, derived)
            }
        }
        NodeKind::Complement { of } => {
            let k = new.kind(of);
            if k.is_full() || k.is_empty_set() {
                let full = k.is_empty_set();
                constant(new, full, model, derived)
            } else if let NodeKind::Complement { of: inner } = k {
                *inner
            } else {
                new.add(NodeKind::Complement { of }, model, origin)
            }
        }
        NodeKind::Intersection { of } => nary(new, false, of, model, origin, derived),
        NodeKind::Union { of } => nary(new, true, of, model, origin, derived),
        NodeKind::Reach { target, constraint, window } => {
            if new.kind(target).is_empty_set() || new.kind(constraint).is_empty_set() {
                constant(new, false, model, derived)
            } else if window.is_horizon() && new.kind(target).is_full() {
                // R(full; C): the target holds at once, so only C at the current time matters.
                constraint
            } else {
                new.add(NodeKind::Reach { target, constraint, window }, model, origin)
            }
        }
        NodeKind::Rci { constraint, window } => {
            let k = new.kind(constraint);
            if k.is_full() || k.is_empty_set() {
                let full = k.is_full();
                constant(new, full, model, derived)
            } else {
                new.add(NodeKind::Rci { constraint, window }, model, origin)
            }
        }
        NodeKind::Forward { source, constraint, window } => {
            if new.kind(source).is_empty_set() || new.kind(constraint).is_empty_set() {
                constant(new, false, model, derived)
            } else {
                new.add(NodeKind::Forward { source, constraint, window }, model, origin)
            }
        }
        NodeKind::Corridor { forward, backward } => {
            if new.kind(forward).is_empty_set() || new.kind(backward).is_empty_set() {
                constant(new, false, model, derived)
            } else {
                new.add(NodeKind::Corridor { forward, backward }, model, origin)
            }
        }
        k @ (NodeKind::Danger { .. } | NodeKind::Online { .. }) => new.add(k, model, origin),
    }
}

/// Fold an intersection (`union = false`) or union.
fn nary(
    new: &mut Tlt,
    union: bool,
    of: Vec<NodeId>,
    model: ModelId,
    origin: Origin,
    derived: Origin,
) -> NodeId {
    let mut flat = Vec::new();
    for c in of {
        match new.kind(c) {
            NodeKind::Intersection { of: inner } if !union => flat.extend(inner.iter().copied()),
            NodeKind::Union { of: inner } if union => flat.extend(inner.iter().copied()),
            _ => flat.push(c),
        }
    }
    let mut out: Vec<NodeId> = Vec::new();
    for c in flat {
        let k = new.kind(c);
        // The absorbing constant: ∅ for ∩, full for ∪.
        if (union && k.is_full()) || (!union && k.is_empty_set()) {
            return constant(new, union, model, derived);
        }
        // The neutral constant is dropped, as are duplicates.
        if (union && k.is_empty_set()) || (!union && k.is_full()) || out.contains(&c) {
            continue;
        }
        out.push(c);
    }
    // x and not x: ∅ for ∩, full for ∪.
    // (Leaves compare by expression: `slow or not slow` has two `slow` leaves before `share`.)
    let same = |a: NodeId, b: NodeId| {
        a == b
            || matches!((new.kind(a).as_set(), new.kind(b).as_set()), (Some(x), Some(y)) if x.expr == y.expr)
    };
    let complementary = out
        .iter()
        .any(|&c| matches!(new.kind(c), NodeKind::Complement { of } if out.iter().any(|&k| same(k, *of))));
    if complementary {
        return constant(new, union, model, derived);
    }
    match out.len() {
        0 => constant(new, !union, model, derived),
        1 => out[0],
        _ => {
            let kind = if union { NodeKind::Union { of: out } } else { NodeKind::Intersection { of: out } };
            new.add(kind, model, origin)
        }
    }
}

/// Constant-fold a set expression. The result contains the same states.
pub fn simplify(e: &SetExpr) -> SetExpr {
    match e {
        SetExpr::Interval { lo, hi, .. } if lo > hi => SetExpr::Empty,
        SetExpr::Interval { lo, hi, .. } if *lo == f64::NEG_INFINITY && *hi == f64::INFINITY => SetExpr::Full,
        SetExpr::Box { lo, hi, .. } if lo.iter().zip(hi).any(|(l, h)| l > h) => SetExpr::Empty,
        SetExpr::Box { lo, hi, .. }
            if lo.iter().zip(hi).all(|(l, h)| *l == f64::NEG_INFINITY && *h == f64::INFINITY) =>
        {
            SetExpr::Full
        }
        SetExpr::Ball { radius, .. } if *radius < 0.0 => SetExpr::Empty,
        SetExpr::HalfSpace { coeffs, rhs } if coeffs.iter().all(|c| c.1 == 0.0) => {
            if *rhs >= 0.0 {
                SetExpr::Full
            } else {
                SetExpr::Empty
            }
        }
        SetExpr::Union(xs) | SetExpr::Intersection(xs) => {
            let union = matches!(e, SetExpr::Union(_));
            let mut out = Vec::new();
            for x in xs {
                match simplify(x) {
                    SetExpr::Union(inner) if union => inner.into_iter().for_each(|s| {
                        if !out.contains(&s) {
                            out.push(s)
                        }
                    }),
                    SetExpr::Intersection(inner) if !union => inner.into_iter().for_each(|s| {
                        if !out.contains(&s) {
                            out.push(s)
                        }
                    }),
                    SetExpr::Full if union => return SetExpr::Full,
                    SetExpr::Empty if !union => return SetExpr::Empty,
                    SetExpr::Full | SetExpr::Empty => {}
                    s => {
                        if !out.contains(&s) {
                            out.push(s)
                        }
                    }
                }
            }
            match out.len() {
                0 if union => SetExpr::Empty,
                0 => SetExpr::Full,
                1 => out.remove(0),
                _ if union => SetExpr::Union(out),
                _ => SetExpr::Intersection(out),
            }
        }
        SetExpr::Complement(x) => match simplify(x) {
            SetExpr::Full => SetExpr::Empty,
            SetExpr::Empty => SetExpr::Full,
            SetExpr::Complement(inner) => *inner,
            s => SetExpr::Complement(Box::new(s)),
        },
        other => other.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplify_folds_constants_and_flattens() {
        let i = |lo, hi| SetExpr::Interval { axis: 0, lo, hi };
        assert_eq!(simplify(&i(1.0, 0.0)), SetExpr::Empty);
        assert_eq!(simplify(&i(f64::NEG_INFINITY, f64::INFINITY)), SetExpr::Full);
        let a = i(0.0, 1.0);
        assert_eq!(simplify(&SetExpr::Intersection(vec![a.clone(), SetExpr::Full])), a);
        assert_eq!(simplify(&SetExpr::Union(vec![a.clone(), SetExpr::Full])), SetExpr::Full);
        assert_eq!(simplify(&SetExpr::Complement(Box::new(SetExpr::Complement(Box::new(a.clone()))))), a);
        let b = i(2.0, 3.0);
        assert_eq!(
            simplify(&SetExpr::Union(vec![
                a.clone(),
                SetExpr::Union(vec![b.clone(), a.clone()]),
                SetExpr::Empty
            ])),
            SetExpr::Union(vec![a, b])
        );
    }

    #[test]
    fn bounds_every_grid_node_meets_fold_to_full_and_others_stay() {
        let axes = [
            GridAxis { lo: 0.0, hi: 1.0, n: 11, periodic: false },
            GridAxis { lo: -std::f64::consts::PI, hi: std::f64::consts::PI, n: 31, periodic: true },
            GridAxis { lo: -0.5, hi: 0.5, n: 7, periodic: false },
        ];
        let v_le = |hi| SetExpr::Interval { axis: 0, lo: f64::NEG_INFINITY, hi };
        // At the grid's end exactly, and past it: true on the grid.
        assert_eq!(on_grid(&v_le(1.0), &axes), SetExpr::Full);
        assert_eq!(on_grid(&v_le(2.0), &axes), SetExpr::Full);
        // A hair inside: the node at 1.0 is outside the set, so the bound stays.
        let inside = v_le(1.0 - 1e-12);
        assert_eq!(on_grid(&inside, &axes), inside);
        // A periodic axis is never folded (its range is a period, not a bound).
        let theta = SetExpr::Interval { axis: 1, lo: -4.0, hi: 4.0 };
        assert_eq!(on_grid(&theta, &axes), theta);
        // Half-spaces: the largest value over the grid's box decides; a periodic axis keeps it.
        let h = |coeffs: Vec<(usize, f64)>, rhs| SetExpr::HalfSpace { coeffs, rhs };
        assert_eq!(on_grid(&h(vec![(0, 1.0), (2, -1.0)], 1.5), &axes), SetExpr::Full);
        assert_eq!(on_grid(&h(vec![(0, 1.0), (2, -1.0)], 1.4), &axes), h(vec![(0, 1.0), (2, -1.0)], 1.4));
        assert_eq!(on_grid(&h(vec![(1, 1.0)], 10.0), &axes), h(vec![(1, 1.0)], 10.0));
        // A box loses the sides the grid meets; an intersection drops what became full.
        let b = SetExpr::Box { axes: vec![0, 2], lo: vec![0.0, -0.2], hi: vec![1.0, 0.2] };
        assert_eq!(on_grid(&b, &axes), SetExpr::Box { axes: vec![2], lo: vec![-0.2], hi: vec![0.2] });
        let lane = SetExpr::Interval { axis: 2, lo: -0.2, hi: 0.2 };
        assert_eq!(on_grid(&SetExpr::Intersection(vec![v_le(1.0), lane.clone()]), &axes), lane);
        // The complement of a folded bound is not folded (W0101 is the checker's to give).
        let c = SetExpr::Complement(Box::new(v_le(1.0)));
        assert_eq!(on_grid(&c, &axes), c);
    }
}
