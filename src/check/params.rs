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
