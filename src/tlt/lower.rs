//! Lowering: typed HIR formulas → TLT nodes.
//!
//! Negation normal form is applied on the way down (a `neg` flag flips `∧`/`∨`, `◇`/`□` and
//! pushes `¬` onto the atoms), so complement nodes only ever sit on set or danger leaves.
//! Then, following the TLT construction (Gao et al. 2022; paper §3 "Computing Temporal
//! Logic Trees"):
//!
//! | formula          | node                                       |
//! |------------------|--------------------------------------------|
//! | `a`, `¬a`        | set leaf, complement of it                 |
//! | `conflict(V..)`  | danger leaf of those vehicles              |
//! | `∧`, `∨`, `→`    | intersection, union (`a → b` = `¬a ∨ b`)   |
//! | `a U[I] b`       | `R(b; a ∪ b)` inside `I` (the double-obstacle tube needs the constraint at the arrival instant too; `∪ b` makes it exact) |
//! | `◇[I] g`         | `R(g; true)` inside `I` (`true U g`)        |
//! | `□[I] c`         | `RCI(c)` on `I`                             |
//!
//! Bounded operators (`I` given) become time-varying tubes whose window is absolute. The
//! checker owns the fragment: a bounded operator below another temporal operator, `¬(a U b)`
//! and a window outside the horizon are its errors (E0217, E0221); lowering meets them only in
//! a HIR that was not checked and reports them as internal errors. Lowering's own error is
//! `a U[lo, hi] b` with `lo > 0` and `a ≠ true` (E0304: no tube computes it exactly).
//! Each vehicle also gets its corridor: the forward tube from its entry set inside its
//! departure window and the backward tube to its exit inside its arrival window, both inside
//! its satisfaction set, intersected.

use super::error::TltError;
use super::ir::{NodeId, NodeKind, Origin, SetLeaf, Tlt, TubeWindow, VehicleTree};
use crate::check::hir::{Formula, FormulaKind, Hir, Interval, ModelId, SetId, Vehicle};
use crate::diagnostic::{Diagnostic, Diagnostics};
use crate::model::SetExpr;
use crate::source::Span;

/// Lower every vehicle of a checked scenario into one arena. Errors (E0304, internal errors)
/// are collected; the
/// offending subformula becomes a poison leaf so lowering can go on.
pub fn lower(hir: &Hir) -> (Tlt, Diagnostics) {
    let canon = canonical_models(hir);
    let mut tlt = Tlt {
        nodes: Vec::new(),
        vehicles: Vec::new(),
        priority: hir.priority.clone(),
        models: hir.models.clone(),
        time: hir.time.clone(),
        clearance: hir.clearance,
    };
    let mut diags = Diagnostics::new();
    for v in &hir.vehicles {
        let model = canon[v.model.0 as usize];
        let mut cx = Lower { hir, canon: &canon, tlt: &mut tlt, diags: &mut diags, model };
        let sat = cx.formula(&v.spec, false, None, None);
        let tree = cx.corridor(v, sat);
        tlt.vehicles.push(tree);
    }
    (tlt, diags)
}

/// `canon[m]`: the first model equal to model `m` (same model, parameters and grid), so that
/// vehicles the checker gave separate but identical models can share tubes.
fn canonical_models(hir: &Hir) -> Vec<ModelId> {
    let key = |i: usize| {
        let m = &hir.models[i];
        serde_json::to_string(&(&m.model, &m.grid)).unwrap_or_default()
    };
    let mut first: std::collections::HashMap<String, u32> = std::collections::HashMap::new();
    (0..hir.models.len()).map(|i| ModelId(*first.entry(key(i)).or_insert(i as u32))).collect()
}

struct Lower<'a> {
    hir: &'a Hir,
    canon: &'a [ModelId],
    tlt: &'a mut Tlt,
    diags: &'a mut Diagnostics,
    model: ModelId,
}

impl Lower<'_> {
    fn add(&mut self, kind: NodeKind, span: Span) -> NodeId {
        self.tlt.add(kind, self.model, Origin::Source(span))
    }

    fn constant(&mut self, full: bool, span: Span) -> NodeId {
        let (name, expr) = if full { ("true", SetExpr::Full) } else { ("false", SetExpr::Empty) };
        self.add(NodeKind::Set(SetLeaf { set: None, name: name.into(), expr }), span)
    }

    fn set_leaf(&mut self, id: SetId, span: Span) -> NodeId {
        let def = self.hir.set(id);
        if self.canon[def.model.0 as usize] != self.model {
            self.diags.push(
                Diagnostic::internal(format!(
                    "set `{}` is over another model than the vehicle that uses it",
                    def.name
                ))
                .with_primary(span, "used here"),
            );
        }
        self.add(
            NodeKind::Set(SetLeaf { set: Some(id), name: def.name.clone(), expr: def.expr.clone() }),
            span,
        )
    }

    fn negate_leaf(&mut self, leaf: NodeId, neg: bool, not_span: Option<Span>, span: Span) -> NodeId {
        if neg { self.add(NodeKind::Complement { of: leaf }, not_span.unwrap_or(span)) } else { leaf }
    }

    /// `n`-ary `∧` (or `∨` when `union`), collapsing the 0- and 1-ary cases.
    fn nary(&mut self, union: bool, of: Vec<NodeId>, span: Span) -> NodeId {
        match of.len() {
            0 => self.constant(!union, span),
            1 => of[0],
            _ if union => self.add(NodeKind::Union { of }, span),
            _ => self.add(NodeKind::Intersection { of }, span),
        }
    }

    /// Check a bounded operator's window; returns the tube window.
    fn window(&mut self, bound: Option<Interval>, span: Span, outer: Option<Span>) -> TubeWindow {
        if let Some(Interval { lo, hi }) = bound {
            let horizon = self.tlt.time.horizon;
            if let Some(outer) = outer {
                self.diags.push(TltError::NestedBounded { span, outer });
            } else if !(0.0 <= lo && lo <= hi && hi <= horizon + 1e-9) {
                self.diags.push(TltError::WindowOutsideHorizon { span, lo, hi, horizon });
            }
        }
        TubeWindow::from_interval(bound)
    }

    /// Lower `f` (negated when `neg`). `outer` is the innermost enclosing temporal operator;
    /// `not_span` the innermost enclosing `not`.
    fn formula(&mut self, f: &Formula, neg: bool, outer: Option<Span>, not_span: Option<Span>) -> NodeId {
        let span = f.span;
        match &f.kind {
            FormulaKind::True => self.constant(!neg, span),
            FormulaKind::False => self.constant(neg, span),
            FormulaKind::Atom(id) => {
                let leaf = self.set_leaf(*id, span);
                self.negate_leaf(leaf, neg, not_span, span)
            }
            FormulaKind::Conflict(vehicles) => {
                let mut vehicles = vehicles.clone();
                vehicles.sort_unstable();
                vehicles.dedup();
                let leaf = self.add(NodeKind::Danger { vehicles }, span);
                self.negate_leaf(leaf, neg, not_span, span)
            }
            FormulaKind::Not(a) => self.formula(a, !neg, outer, Some(span)),
            FormulaKind::And(xs) | FormulaKind::Or(xs) => {
                let union = matches!(f.kind, FormulaKind::Or(_)) != neg;
                let of = xs.iter().map(|x| self.formula(x, neg, outer, not_span)).collect();
                self.nary(union, of, span)
            }
            FormulaKind::Implies(a, b) => {
                // a → b = ¬a ∨ b;  ¬(a → b) = a ∧ ¬b.
                let of =
                    vec![self.formula(a, !neg, outer, Some(span)), self.formula(b, neg, outer, not_span)];
                self.nary(!neg, of, span)
            }
            FormulaKind::Until(a, b, bound) => {
                let window = self.window(*bound, span, outer);
                if neg {
                    self.diags.push(TltError::NegatedUntil { span, not_span });
                    return self.add(
                        NodeKind::Set(SetLeaf { set: None, name: "<error>".into(), expr: SetExpr::Full }),
                        span,
                    );
                }
                let inner = Some(span);
                let constraint = self.formula(a, false, inner, None);
                let target = self.formula(b, false, inner, None);
                let constraint = if self.tlt.kind(constraint).is_full() {
                    constraint
                } else {
                    // `R(b; a ∪ b)` is exact because the first visit to `b` is a witness; with a
                    // window starting at `lo > 0` an earlier visit is not, and `R(b; a)` would
                    // also demand `a` at the arrival: neither is the formula.
                    if let TubeWindow::Within { lo, hi } = window
                        && lo > 0.0
                    {
                        self.diags.push(TltError::LateUntilWindow { span, lo, hi });
                    }
                    self.add(NodeKind::Union { of: vec![constraint, target] }, span)
                };
                self.add(NodeKind::Reach { target, constraint, window }, span)
            }
            FormulaKind::Eventually(a, bound) | FormulaKind::Always(a, bound) => {
                let window = self.window(*bound, span, outer);
                let eventually = matches!(f.kind, FormulaKind::Eventually(..)) != neg;
                let inner = self.formula(a, neg, Some(span), not_span);
                if eventually {
                    let constraint = self.constant(true, span);
                    self.add(NodeKind::Reach { target: inner, constraint, window }, span)
                } else {
                    self.add(NodeKind::Rci { constraint: inner, window }, span)
                }
            }
        }
    }

    fn corridor(&mut self, v: &Vehicle, sat: NodeId) -> VehicleTree {
        let entry = self.set_leaf(v.entry, v.span);
        let exit = self.set_leaf(v.exit, v.span);
        let departure = TubeWindow::from_window(v.departure);
        let arrival = TubeWindow::from_window(v.arrival);
        let fwd = self.add(NodeKind::Forward { source: entry, constraint: sat, window: departure }, v.span);
        let bwd = self.add(NodeKind::Reach { target: exit, constraint: sat, window: arrival }, v.span);
        let corridor = self.add(NodeKind::Corridor { forward: fwd, backward: bwd }, v.span);
        VehicleTree {
            name: v.name.clone(),
            model: self.model,
            satisfaction: sat,
            corridor,
            entry,
            exit,
            exit_set: v.exit,
            departure,
            arrival,
            footprint: v.footprint,
            span: v.span,
            spec_span: v.spec.span,
            model_span: v.model_span,
        }
    }
}
