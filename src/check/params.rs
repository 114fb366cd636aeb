//! Parameter bounds: `wheelbase: length [m] = 0.32 m, > 0`.
//!
//! A parameter of a model or a set may declare bounds (`> e`, `>= e`, `< e`, `<= e`, one or
//! more, all of which must hold). Each bound is a constant of the parameter's dimension; a bare
//! `0` is zero in every unit, so `> 0` needs none. Bounds are checked once per declaration (the
//! result is memoized by the parameter's span, so an error in a bound is reported once), and
//! every value the parameter takes is checked against them: its default at the declaration and
//! each argument at its use. A value outside a bound is E0224 at the value, with the bound as a
//! secondary label, so a model that divides by a parameter can rule out zero at check time
//! instead of failing in the solver.

use super::Cx;
use super::error::CheckError;
use super::expr::TermKind;
use crate::model::Dimension;
use crate::source::Span;
use crate::syntax::ast::{self, CmpOp};

/// A checked bound `op value` (SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct CheckedBound {
    pub op: CmpOp,
    pub value: f64,
    pub span: Span,
    /// The bound as written, e.g. `> 0`.
    pub text: String,
}

impl CheckedBound {
    pub fn holds(&self, v: f64) -> bool {
        match self.op {
            CmpOp::Lt => v < self.value,
            CmpOp::Le => v <= self.value,
            CmpOp::Gt => v > self.value,
            CmpOp::Ge => v >= self.value,
        }
    }
}

/// A value for a parameter without a default, used only to check its model's declaration: 1
/// when the bounds allow it, else a value inside them (the midpoint of the tightest lower and
/// upper bound, or one unit beyond the only one).
pub fn inside(bounds: &[CheckedBound]) -> f64 {
    if bounds.iter().all(|b| b.holds(1.0)) {
        return 1.0;
    }
    let lo =
        bounds.iter().filter(|b| matches!(b.op, CmpOp::Gt | CmpOp::Ge)).map(|b| b.value).reduce(f64::max);
    let hi =
        bounds.iter().filter(|b| matches!(b.op, CmpOp::Lt | CmpOp::Le)).map(|b| b.value).reduce(f64::min);
    match (lo, hi) {
        (Some(lo), Some(hi)) => (lo + hi) / 2.0,
        (Some(lo), None) => lo + 1.0,
        (None, Some(hi)) => hi - 1.0,
        (None, None) => 1.0,
    }
}

impl Cx<'_> {
    /// The bounds of parameter `p` of dimension `dim`; `None` when a bound has an error
    /// (reported the first time only).
    pub fn param_bounds(&mut self, p: &ast::Param, dim: Dimension) -> Option<Vec<CheckedBound>> {
        if let Some(b) = self.param_bound_cache.get(&p.span) {
            return b.clone();
        }
        let scope = self.const_scope("a parameter bound");
        let mut out = Some(Vec::new());
        for b in &p.bounds {
            let Some(t) = self.term(&b.value, &scope) else {
                out = None;
                continue;
            };
            let zero = t.dim == Dimension::NONE && matches!(t.kind, TermKind::Const(c) if c == 0.0);
            let what = format!("a bound of `{}`", p.name.name);
            let v = if zero { Some(0.0) } else { self.constant_of(&t, &what, dim) };
            match (v, out.as_mut()) {
                (Some(value), Some(o)) => {
                    o.push(CheckedBound { op: b.op, value, span: b.span, text: self.text(b.span) })
                }
                (None, _) => out = None,
                _ => {}
            }
        }
        self.param_bound_cache.insert(p.span, out.clone());
        out
    }

    /// Check one value (SI) of `p` against its bounds; `at` is where the value is written
    /// (an argument, or the default). Reports E0224 and returns `false` on a violation.
    #[allow(clippy::too_many_arguments)]
    pub fn check_param_value(
        &mut self,
        callee_kind: &'static str,
        callee: &str,
        p: &ast::Param,
        dim: Dimension,
        value: f64,
        at: Span,
        default: bool,
    ) -> bool {
        let Some(bounds) = self.param_bounds(p, dim) else { return false };
        let Some(b) = bounds.iter().find(|b| !b.holds(value)) else { return true };
        let text = self.text(at);
        self.diags.push(CheckError::ParamOutOfBounds {
            callee_kind,
            callee: callee.to_string(),
            param: p.name.name.clone(),
            value: text,
            bound: b.text.clone(),
            span: at,
            bound_span: b.span,
            default,
        });
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::SourceId;

    fn b(op: CmpOp, value: f64) -> CheckedBound {
        CheckedBound { op, value, span: Span::new(SourceId(0), 0, 0), text: String::new() }
    }

    #[test]
    fn a_value_inside_the_bounds_stands_in_for_a_missing_default() {
        assert_eq!(inside(&[]), 1.0);
        assert_eq!(inside(&[b(CmpOp::Gt, 0.0)]), 1.0);
        assert_eq!(inside(&[b(CmpOp::Gt, 5.0)]), 6.0);
        assert_eq!(inside(&[b(CmpOp::Le, -2.0)]), -3.0);
        let two = [b(CmpOp::Gt, 0.0), b(CmpOp::Lt, 0.5)];
        assert!(two.iter().all(|x| x.holds(inside(&two))));
        let three = [b(CmpOp::Ge, 2.0), b(CmpOp::Gt, 3.0), b(CmpOp::Le, 4.0)];
        assert_eq!(inside(&three), 3.5);
    }
}
