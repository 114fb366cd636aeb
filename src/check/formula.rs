//! Specifications: LTL formulas over sets -> [`hir::Formula`], and the fragment check.
//!
//! # The supported fragment
//! The runtime computes temporal operators as reach-avoid tubes over *sets*, so:
//! - `eventually[a, b] φ`, `always[a, b] φ` and `φ until[a, b] ψ` are accepted when `φ`, `ψ`
//!   are state formulas (sets and `and`/`or`/`not`/`minus`/`implies` of sets);
//! - temporal operators may be combined with `and` and `or` (and appear on the right of
//!   `implies`), at the top of the formula;
//! - a temporal operator under another one (`□◇a`, `◇□a`, `◇(a U b)`) is rejected: its tube's
//!   target or constraint would itself be temporal;
//! - a negated temporal operator (`¬◇a`, `¬□a`, `¬(a U b)`, also on the left of `implies`) is
//!   rejected: negation is pushed to the sets (negation normal form) and there is no dual
//!   operator for `U` in the backend; for `¬◇a` and `¬□a` the help line gives the equivalent
//!   `□¬a` / `◇¬a`;
//! - `conflict(...)` may appear only negated inside `always` (`□¬conflict(higher)`): the
//!   danger set of higher-priority vehicles is avoided, never sought.

use super::Cx;
use super::error::{CheckError, Temporal};
use super::hir::{Formula, FormulaKind, Interval, ModelId, VehicleId};
use super::sets::SetEnv;
use crate::model::{Dimension, Model};
use crate::source::Span;
use crate::syntax::ast::{Logic, LogicKind, TimeBound};

/// What a formula of one vehicle may refer to.
pub struct VehicleScope<'v> {
    pub name: &'v str,
    pub model_id: ModelId,
    pub model: Model,
    /// Vehicles above this one, highest first.
    pub higher: &'v [VehicleId],
    /// Every vehicle's name, by id, for `conflict(V)` resolution.
    pub names: &'v [String],
    pub horizon: f64,
}

/// The temporal operator at the top of `k` (`always` for the others; only called on the three).
fn temporal(k: &LogicKind) -> Temporal {
    match k {
        LogicKind::Until(..) => Temporal::Until,
        LogicKind::Eventually(..) => Temporal::Eventually,
        _ => Temporal::Always,
    }
}

impl Cx<'_> {
    /// Check that a spec lies in the fragment the backend computes (see the module docs).
    pub fn fragment(&mut self, l: &Logic, negated: bool, outer: Option<(Temporal, Span)>) {
        match &l.kind {
            LogicKind::Not(a) => self.fragment(a, !negated, outer),
            LogicKind::And(a, b) | LogicKind::Or(a, b) => {
                self.fragment(a, negated, outer);
                self.fragment(b, negated, outer);
            }
            LogicKind::Minus(a, b) => {
                self.fragment(a, negated, outer);
                self.fragment(b, !negated, outer);
            }
            LogicKind::Implies(a, b) => {
                self.fragment(a, !negated, outer);
                self.fragment(b, negated, outer);
            }
            LogicKind::Until(..) | LogicKind::Eventually(..) | LogicKind::Always(..) => {
                let name = temporal(&l.kind);
                if negated {
                    self.diags.push(CheckError::NegatedTemporal { op: name, span: l.op_span });
                    return;
                }
                if let Some((o, s)) = outer {
                    self.diags.push(CheckError::NestedTemporal {
                        op: name,
                        span: l.op_span,
                        outer: o,
                        outer_span: s,
                    });
                    return;
                }
                let here = Some((name, l.op_span));
                match &l.kind {
                    LogicKind::Until(a, b, _) => {
                        self.fragment(a, false, here);
                        self.fragment(b, false, here);
                    }
                    LogicKind::Eventually(a, _) | LogicKind::Always(a, _) => self.fragment(a, false, here),
                    _ => {}
                }
            }
            LogicKind::Conflict { .. } if !(negated && matches!(outer, Some((Temporal::Always, _)))) => {
                self.diags.push(CheckError::ConflictNotAvoided { span: l.span });
            }
            _ => {}
        }
    }

    fn time_bound(&mut self, tb: &Option<TimeBound>, horizon: f64) -> Option<Option<Interval>> {
        let Some(tb) = tb else { return Some(None) };
        let scope = self.const_scope("a time bound");
        let lo = self.constant(&tb.lo, &scope, "a time bound", Dimension::TIME);
        let hi = self.constant(&tb.hi, &scope, "a time bound", Dimension::TIME);
        let (lo, hi) = (lo?, hi?);
        if lo > hi {
            self.diags.push(CheckError::TimeBoundsOutOfOrder { span: tb.span, lo, hi });
            return None;
        }
        if lo < 0.0 || hi > horizon + 1e-9 {
            self.diags.push(CheckError::TimeBoundOutsideHorizon { span: tb.span, horizon });
            return None;
        }
        Some(Some(Interval { lo, hi }))
    }

    /// Convert a (fragment-checked) spec to the HIR.
    pub fn formula(&mut self, l: &Logic, v: &VehicleScope<'_>) -> Option<Formula> {
        let span = l.span;
        let kind = match &l.kind {
            LogicKind::Bool(true) => FormulaKind::True,
            LogicKind::Bool(false) => FormulaKind::False,
            LogicKind::Not(a) => FormulaKind::Not(Box::new(self.formula(a, v)?)),
            LogicKind::And(a, b) | LogicKind::Minus(a, b) => {
                let fa = self.formula(a, v);
                let fb = self.formula(b, v);
                let (fa, fb) = (fa?, fb?);
                let fb = if matches!(l.kind, LogicKind::Minus(..)) {
                    Formula { span: fb.span, kind: FormulaKind::Not(Box::new(fb)) }
                } else {
                    fb
                };
                let mut xs = Vec::new();
                for f in [fa, fb] {
                    match f.kind {
                        FormulaKind::And(ys) => xs.extend(ys),
                        k => xs.push(Formula { kind: k, span: f.span }),
                    }
                }
                FormulaKind::And(xs)
            }
            LogicKind::Or(a, b) => {
                let fa = self.formula(a, v);
                let fb = self.formula(b, v);
                let mut xs = Vec::new();
                for f in [fa?, fb?] {
                    match f.kind {
                        FormulaKind::Or(ys) => xs.extend(ys),
                        k => xs.push(Formula { kind: k, span: f.span }),
                    }
                }
                FormulaKind::Or(xs)
            }
            LogicKind::Implies(a, b) => {
                let fa = self.formula(a, v);
                let fb = self.formula(b, v);
                FormulaKind::Implies(Box::new(fa?), Box::new(fb?))
            }
            LogicKind::Until(a, b, tb) => {
                let fa = self.formula(a, v);
                let fb = self.formula(b, v);
                let t = self.time_bound(tb, v.horizon);
                FormulaKind::Until(Box::new(fa?), Box::new(fb?), t?)
            }
            LogicKind::Eventually(a, tb) => {
                let fa = self.formula(a, v);
                let t = self.time_bound(tb, v.horizon);
                FormulaKind::Eventually(Box::new(fa?), t?)
            }
            LogicKind::Always(a, tb) => {
                let fa = self.formula(a, v);
                let t = self.time_bound(tb, v.horizon);
                FormulaKind::Always(Box::new(fa?), t?)
            }
            LogicKind::Conflict { higher, vehicles } => {
                if *higher {
                    if v.higher.is_empty() {
                        // The highest-priority vehicle has no danger set: `conflict(higher)` is false.
                        FormulaKind::False
                    } else {
                        FormulaKind::Conflict(v.higher.to_vec())
                    }
                } else {
                    let mut ids = Vec::new();
                    let mut ok = true;
                    for n in vehicles {
                        if let Some(id) = v.higher.iter().find(|id| v.names[id.0 as usize] == n.name) {
                            if !ids.contains(id) {
                                ids.push(*id);
                            }
                        } else if v.names.contains(&n.name) {
                            self.diags.push(CheckError::ConflictWithLower {
                                vehicle: v.name.to_string(),
                                other: n.name.clone(),
                                span: n.span,
                                higher: v.higher.iter().map(|id| v.names[id.0 as usize].clone()).collect(),
                            });
                            ok = false;
                        } else {
                            self.diags.push(CheckError::UnknownVehicle {
                                name: n.name.clone(),
                                span: n.span,
                                suggestion: super::suggest(&n.name, v.names.iter().map(String::as_str)),
                                not_in_order: false,
                            });
                            ok = false;
                        }
                    }
                    if !ok {
                        return None;
                    }
                    FormulaKind::Conflict(ids)
                }
            }
            LogicKind::Compare { .. }
            | LogicKind::In { .. }
            | LogicKind::TupleIn { .. }
            | LogicKind::SetRef { .. } => {
                let e = self.set_expr(l, &v.model, &SetEnv::default())?;
                let id = self.register_set(self.set_name(l.span), v.model_id, e, l.span);
                FormulaKind::Atom(id)
            }
        };
        Some(Formula { kind, span })
    }
}
