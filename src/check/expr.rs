//! Arithmetic: AST expressions -> dimension-checked terms in SI units, and the two
//! decompositions the later stages need: affine in inputs/disturbances (dynamics) and linear in
//! the state (half-planes and intervals).

use super::error::CheckError;
use super::units::{self, compatible, join};
use super::{Cx, suggest};
use crate::model::{BinaryOp, Dimension, Expr, UnaryOp};
use crate::source::Span;
use crate::syntax::ast;
use std::collections::BTreeMap;

/// A variable a term may read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Var {
    State(usize),
    Input(usize),
    Disturbance(usize),
}

#[derive(Clone, Debug, PartialEq)]
pub enum TermKind {
    Const(f64),
    Var(Var),
    Unary(UnaryOp, Box<Term>),
    Binary(BinaryOp, Box<Term>, Box<Term>),
}

/// A dimension-checked expression in SI units.
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    pub kind: TermKind,
    pub dim: Dimension,
    pub span: Span,
}

impl Term {
    pub fn constant(&self) -> Option<f64> {
        fn go(t: &Term) -> Option<f64> {
            Some(match &t.kind {
                TermKind::Const(c) => *c,
                TermKind::Var(_) => return None,
                TermKind::Unary(op, a) => Expr::Unary(*op, Box::new(Expr::Const(go(a)?))).eval(&[]),
                TermKind::Binary(op, a, b) => {
                    Expr::Binary(*op, Box::new(Expr::Const(go(a)?)), Box::new(Expr::Const(go(b)?))).eval(&[])
                }
            })
        }
        go(self)
    }
}

/// What a name stands for inside an expression.
#[derive(Clone, Debug)]
pub enum Binding {
    Value(f64, Dimension),
    Var(Var, Dimension),
    /// A name that exists but may not be used here, with the reason (`"an input"`, ...).
    Forbidden(&'static str),
    /// A name whose definition had an error (already reported): poisons silently.
    Poison,
}

/// Names visible in an expression, innermost first.
#[derive(Clone, Debug, Default)]
pub struct Scope {
    pub names: Vec<(String, Binding)>,
    /// What the expression is, for messages: "a grid bound", "a set", "the dynamics".
    pub context: &'static str,
    /// The model whose state space a set expression is over (`None` outside sets): a name
    /// that is a state of another model is then E0208, not an unknown name.
    pub model: Option<String>,
}

impl Scope {
    pub fn new(context: &'static str) -> Scope {
        Scope { names: Vec::new(), context, model: None }
    }

    pub fn bind(&mut self, name: &str, b: Binding) {
        self.names.push((name.to_string(), b));
    }

    fn lookup(&self, name: &str) -> Option<&Binding> {
        self.names.iter().find(|(n, _)| n == name).map(|(_, b)| b)
    }
}

const FUNCS1: &[(&str, UnaryOp)] = &[
    ("sin", UnaryOp::Sin),
    ("cos", UnaryOp::Cos),
    ("tan", UnaryOp::Tan),
    ("exp", UnaryOp::Exp),
    ("ln", UnaryOp::Ln),
    ("sqrt", UnaryOp::Sqrt),
    ("abs", UnaryOp::Abs),
    ("atan", UnaryOp::Atan),
    ("tanh", UnaryOp::Tanh),
];
const FUNCS2: &[(&str, BinaryOp)] =
    &[("min", BinaryOp::Min), ("max", BinaryOp::Max), ("atan2", BinaryOp::Atan2)];

/// `what` must be of dimension `expected` but is `found` (E0203).
pub fn mismatch(span: Span, what: &str, expected: Dimension, found: Dimension) -> CheckError {
    CheckError::Mismatch { span, what: what.to_string(), expected, found, secondary: None, note: None }
}

/// "a length", "a plain number", "a quantity in m^2/s".
pub fn describe(d: Dimension) -> String {
    let s = d.describe();
    if d == Dimension::NONE {
        "a plain number".into()
    } else if s == d.si_unit() {
        format!("a quantity in {s}")
    } else if s.starts_with(['a', 'e', 'i', 'o', 'u']) {
        format!("an {s}")
    } else {
        format!("a {s}")
    }
}

/// "speed (m/s)", "m^2/s".
pub fn dim_unit(d: Dimension) -> String {
    let s = d.describe();
    if s == d.si_unit() { s } else { format!("{s} ({})", d.si_unit()) }
}

impl Cx<'_> {
    /// Check an expression and convert it to SI. `None` when an error was reported.
    pub fn term(&mut self, e: &ast::Expr, scope: &Scope) -> Option<Term> {
        let span = e.span;
        let t = match &e.kind {
            ast::ExprKind::Quantity { value, unit } => {
                if !value.is_finite() {
                    self.diags.push(CheckError::NumberOutOfRange { span });
                    return None;
                }
                let u = match unit {
                    Some(u) => self.unit(u)?,
                    None => units::UnitValue { factor: 1.0, dim: Dimension::NONE },
                };
                Term { kind: TermKind::Const(value * u.factor), dim: u.dim, span }
            }
            ast::ExprKind::WithUnit(inner, u) => {
                let t = self.term(inner, scope)?;
                let u = self.unit(u)?;
                let dim = t.dim.mul(u.dim);
                let c = Term { kind: TermKind::Const(u.factor), dim: u.dim, span };
                Term { kind: TermKind::Binary(BinaryOp::Mul, Box::new(t), Box::new(c)), dim, span }
            }
            ast::ExprKind::Name(id) => {
                let local = scope.lookup(&id.name).cloned();
                if local.is_none() && self.consts.contains_key(&id.name) {
                    self.used_consts.insert(id.name.clone());
                }
                match local.or_else(|| self.const_binding(&id.name)) {
                    Some(Binding::Value(v, d)) => Term { kind: TermKind::Const(v), dim: d, span },
                    Some(Binding::Var(v, d)) => Term { kind: TermKind::Var(v), dim: d, span },
                    Some(Binding::Poison) => return None,
                    Some(Binding::Forbidden(what)) => {
                        self.diags.push(CheckError::Forbidden {
                            what,
                            name: id.name.clone(),
                            context: scope.context,
                            span: id.span,
                        });
                        return None;
                    }
                    None if self.is_set_name(&id.name) => {
                        self.diags.push(CheckError::SetAsNumber {
                            name: id.name.clone(),
                            span: id.span,
                            context: scope.context,
                        });
                        return None;
                    }
                    None if scope.model.is_some() && !self.models_with_state(&id.name).is_empty() => {
                        self.diags.push(CheckError::StateOfOtherModel {
                            name: id.name.clone(),
                            span: id.span,
                            owners: self.models_with_state(&id.name),
                            model: scope.model.clone().unwrap_or_default(),
                        });
                        return None;
                    }
                    None => {
                        let cands = scope
                            .names
                            .iter()
                            .map(|(n, _)| n.as_str())
                            .chain(self.consts.keys().map(String::as_str));
                        let suggestion = suggest(&id.name, cands);
                        self.diags.push(CheckError::UnknownName {
                            name: id.name.clone(),
                            span: id.span,
                            context: scope.context,
                            suggestion,
                        });
                        return None;
                    }
                }
            }
            ast::ExprKind::Neg(a) => {
                let a = self.term(a, scope)?;
                let dim = a.dim;
                Term { kind: TermKind::Unary(UnaryOp::Neg, Box::new(a)), dim, span }
            }
            ast::ExprKind::Binary(op, a, b) => {
                let (a, b) = (self.term(a, scope), self.term(b, scope));
                let (a, b) = (a?, b?);
                self.binary(*op, a, b, span)?
            }
            ast::ExprKind::Call { func, args } => {
                let ts: Vec<Option<Term>> = args.iter().map(|a| self.term(a, scope)).collect();
                if let Some(&(_, op)) = FUNCS1.iter().find(|(n, _)| *n == func.name) {
                    if ts.len() != 1 {
                        self.diags.push(arity(func, 1, ts.len(), span));
                        return None;
                    }
                    let a = ts.into_iter().next().flatten()?;
                    let dim = match op {
                        UnaryOp::Sin | UnaryOp::Cos | UnaryOp::Tan => {
                            if !compatible(Dimension::ANGLE, a.dim) {
                                self.diags.push(mismatch(
                                    a.span,
                                    "the argument of a trigonometric function",
                                    Dimension::ANGLE,
                                    a.dim,
                                ));
                                return None;
                            }
                            Dimension::NONE
                        }
                        UnaryOp::Abs | UnaryOp::Neg => a.dim,
                        UnaryOp::Sqrt => {
                            let d = a.dim;
                            if d.length % 2 != 0 || d.time % 2 != 0 || d.angle % 2 != 0 {
                                self.diags.push(CheckError::SqrtOfOddPower { span: a.span, dim: d });
                                return None;
                            }
                            Dimension { length: d.length / 2, time: d.time / 2, angle: d.angle / 2 }
                        }
                        UnaryOp::Atan => {
                            if !compatible(Dimension::NONE, a.dim) {
                                self.diags.push(mismatch(
                                    a.span,
                                    "the argument of `atan`",
                                    Dimension::NONE,
                                    a.dim,
                                ));
                                return None;
                            }
                            Dimension::ANGLE
                        }
                        _ => {
                            if !compatible(Dimension::NONE, a.dim) {
                                let what = format!("the argument of `{}`", func.name);
                                self.diags.push(mismatch(a.span, &what, Dimension::NONE, a.dim));
                                return None;
                            }
                            Dimension::NONE
                        }
                    };
                    Term { kind: TermKind::Unary(op, Box::new(a)), dim, span }
                } else if let Some(&(_, op)) = FUNCS2.iter().find(|(n, _)| *n == func.name) {
                    if ts.len() != 2 {
                        self.diags.push(arity(func, 2, ts.len(), span));
                        return None;
                    }
                    let mut it = ts.into_iter();
                    let (a, b) = (it.next().flatten()?, it.next().flatten()?);
                    if !compatible(a.dim, b.dim) {
                        let what = format!("the arguments of `{}`", func.name);
                        self.diags
                            .push(mismatch(b.span, &what, a.dim, b.dim).with_other(a.span, "first argument"));
                        return None;
                    }
                    let dim = if op == BinaryOp::Atan2 { Dimension::ANGLE } else { join(a.dim, b.dim) };
                    Term { kind: TermKind::Binary(op, Box::new(a), Box::new(b)), dim, span }
                } else {
                    let names = FUNCS1.iter().map(|f| f.0).chain(FUNCS2.iter().map(|f| f.0));
                    self.diags.push(CheckError::UnknownFunction {
                        name: func.name.clone(),
                        span: func.span,
                        suggestion: suggest(&func.name, names),
                        is_set: self.is_set_name(&func.name),
                    });
                    return None;
                }
            }
        };
        // A constant part that is NaN or infinite (`1 m / 0`, `ln(0)`, `1e308 * 10`) is an error
        // here, at its own span: passed on, a NaN bound would make a constraint vanish silently
        // (every comparison with NaN is false). Children were checked first, so the innermost
        // non-finite constant is the one reported, once.
        if let Some(v) = t.constant()
            && !v.is_finite()
        {
            self.diags.push(CheckError::NonFiniteConstant { span, value: v });
            return None;
        }
        Some(t)
    }

    fn binary(&mut self, op: ast::ArithOp, a: Term, b: Term, span: Span) -> Option<Term> {
        let (bop, dim) = match op {
            ast::ArithOp::Add | ast::ArithOp::Sub => {
                if !compatible(a.dim, b.dim) {
                    self.diags.push(CheckError::AddDimensions {
                        subtract: op != ast::ArithOp::Add,
                        symbol: op.symbol(),
                        left: (a.span, a.dim),
                        right: (b.span, b.dim),
                    });
                    return None;
                }
                (if op == ast::ArithOp::Add { BinaryOp::Add } else { BinaryOp::Sub }, join(a.dim, b.dim))
            }
            ast::ArithOp::Mul => (BinaryOp::Mul, a.dim.mul(b.dim)),
            ast::ArithOp::Div => (BinaryOp::Div, a.dim.div(b.dim)),
            ast::ArithOp::Pow => {
                let Some(k) = b.constant() else {
                    self.diags.push(CheckError::ExponentNotConstant { span: b.span });
                    return None;
                };
                if !compatible(Dimension::NONE, b.dim) {
                    self.diags.push(mismatch(b.span, "an exponent", Dimension::NONE, b.dim));
                    return None;
                }
                let dim = if a.dim == Dimension::NONE {
                    Dimension::NONE
                } else if k.fract() == 0.0 && k.abs() <= 8.0 {
                    a.dim.powi(k as i8)
                } else {
                    self.diags.push(CheckError::ExponentNotWhole { span: b.span, exponent: k });
                    return None;
                };
                (BinaryOp::Pow, dim)
            }
        };
        Some(Term { kind: TermKind::Binary(bop, Box::new(a), Box::new(b)), dim, span })
    }

    pub fn unit(&mut self, u: &ast::Unit) -> Option<units::UnitValue> {
        let v = units::parse_unit(&u.text);
        // A word the parser already reported as an unknown unit: poison, silently.
        if v.is_none() && !self.bad_units.contains(&u.span) {
            self.diags.push(CheckError::UnitPowerOutOfRange { span: u.span, text: u.text.clone() });
        }
        v
    }

    /// A constant expression of the given dimension, in SI. Reports and returns `None` otherwise.
    pub fn constant(&mut self, e: &ast::Expr, scope: &Scope, what: &str, dim: Dimension) -> Option<f64> {
        let t = self.term(e, scope)?;
        self.constant_of(&t, what, dim)
    }

    pub fn constant_of(&mut self, t: &Term, what: &str, dim: Dimension) -> Option<f64> {
        if !compatible(dim, t.dim) {
            self.diags.push(mismatch(t.span, what, dim, t.dim));
            return None;
        }
        let Some(v) = t.constant() else {
            self.diags.push(CheckError::NotConstant { what: what.to_string(), span: t.span });
            return None;
        };
        if !v.is_finite() {
            self.diags.push(CheckError::NotFinite { what: what.to_string(), span: t.span, value: v });
            return None;
        }
        // An angle written as a plain number is in radians; beyond a full turn it was most
        // likely meant in degrees (`heading(90)`).
        if dim == Dimension::ANGLE && t.dim == Dimension::NONE && v.abs() > std::f64::consts::TAU + 1e-9 {
            self.diags.push(CheckError::AngleWithoutUnit { what: what.to_string(), span: t.span, value: v });
        }
        Some(v)
    }

    /// An interval's two ends, with the interval's unit applied to plain-number ends.
    pub fn interval_terms(&mut self, iv: &ast::Interval, scope: &Scope) -> Option<(Term, Term)> {
        let u = match &iv.unit {
            Some(u) => Some(self.unit(u)?),
            None => None,
        };
        let end = |cx: &mut Self, e: &ast::Expr| -> Option<Term> {
            let t = cx.term(e, scope)?;
            match u {
                Some(u) if t.dim == Dimension::NONE => {
                    let span = t.span;
                    let c = Term { kind: TermKind::Const(u.factor), dim: u.dim, span };
                    Some(Term {
                        kind: TermKind::Binary(BinaryOp::Mul, Box::new(t), Box::new(c)),
                        dim: u.dim,
                        span,
                    })
                }
                Some(u) if !compatible(u.dim, t.dim) => {
                    let unit_span = iv.unit.as_ref().map_or(iv.span, |u| u.span);
                    cx.diags.push(
                        mismatch(t.span, "this end of the interval", u.dim, t.dim)
                            .with_other(unit_span, "the interval's unit"),
                    );
                    None
                }
                _ => Some(t),
            }
        };
        let lo = end(self, &iv.lo);
        let hi = end(self, &iv.hi);
        Some((lo?, hi?))
    }

    /// A constant interval of the given dimension: `(lo, hi)` in SI.
    pub fn constant_interval(
        &mut self,
        iv: &ast::Interval,
        scope: &Scope,
        what: &str,
        dim: Dimension,
    ) -> Option<(f64, f64)> {
        let (lo, hi) = self.interval_terms(iv, scope)?;
        let lo = self.constant_of(&lo, what, dim);
        let hi = self.constant_of(&hi, what, dim);
        Some((lo?, hi?))
    }
}

fn arity(func: &ast::Ident, expected: usize, found: usize, span: Span) -> CheckError {
    CheckError::Arity { func: func.name.clone(), takes: expected, given: found, span }
}

// ---- affine decomposition ---------------------------------------------------------------------

pub fn zero() -> Expr {
    Expr::Const(0.0)
}

fn is_zero(e: &Expr) -> bool {
    matches!(e, Expr::Const(c) if *c == 0.0)
}

fn is_one(e: &Expr) -> bool {
    matches!(e, Expr::Const(c) if *c == 1.0)
}

pub fn add(a: Expr, b: Expr) -> Expr {
    match (&a, &b) {
        (Expr::Const(x), Expr::Const(y)) => Expr::Const(x + y),
        _ if is_zero(&a) => b,
        _ if is_zero(&b) => a,
        _ => Expr::Binary(BinaryOp::Add, Box::new(a), Box::new(b)),
    }
}

pub fn sub(a: Expr, b: Expr) -> Expr {
    match (&a, &b) {
        (Expr::Const(x), Expr::Const(y)) => Expr::Const(x - y),
        _ if is_zero(&b) => a,
        _ if is_zero(&a) => neg(b),
        _ => Expr::Binary(BinaryOp::Sub, Box::new(a), Box::new(b)),
    }
}

pub fn neg(a: Expr) -> Expr {
    match a {
        Expr::Const(x) => Expr::Const(-x),
        Expr::Unary(UnaryOp::Neg, inner) => *inner,
        a => Expr::Unary(UnaryOp::Neg, Box::new(a)),
    }
}

pub fn mul(a: Expr, b: Expr) -> Expr {
    match (&a, &b) {
        (Expr::Const(x), Expr::Const(y)) => Expr::Const(x * y),
        _ if is_zero(&a) || is_zero(&b) => zero(),
        _ if is_one(&a) => b,
        _ if is_one(&b) => a,
        _ => Expr::Binary(BinaryOp::Mul, Box::new(a), Box::new(b)),
    }
}

pub fn div(a: Expr, b: Expr) -> Expr {
    match (&a, &b) {
        (Expr::Const(x), Expr::Const(y)) => Expr::Const(x / y),
        _ if is_zero(&a) => zero(),
        _ if is_one(&b) => a,
        _ => Expr::Binary(BinaryOp::Div, Box::new(a), Box::new(b)),
    }
}

fn fold(e: Expr) -> Expr {
    match e.as_const() {
        Some(c) => Expr::Const(c),
        None => e,
    }
}

/// `f + Σ g_j u_j + Σ h_k w_k` with state-only coefficients.
#[derive(Clone, Debug, PartialEq)]
pub struct Affine {
    pub f: Expr,
    pub g: Vec<Expr>,
    pub h: Vec<Expr>,
}

impl Affine {
    fn constant(f: Expr, ni: usize, nd: usize) -> Affine {
        Affine { f, g: vec![zero(); ni], h: vec![zero(); nd] }
    }

    fn is_drift_only(&self) -> bool {
        self.g.iter().chain(&self.h).all(is_zero)
    }

    fn map(self, k: &dyn Fn(Expr) -> Expr) -> Affine {
        Affine {
            f: k(self.f),
            g: self.g.into_iter().map(k).collect(),
            h: self.h.into_iter().map(k).collect(),
        }
    }

    fn zip(self, o: Affine, k: &dyn Fn(Expr, Expr) -> Expr) -> Affine {
        Affine {
            f: k(self.f, o.f),
            g: self.g.into_iter().zip(o.g).map(|(a, b)| k(a, b)).collect(),
            h: self.h.into_iter().zip(o.h).map(|(a, b)| k(a, b)).collect(),
        }
    }
}

/// Split a term into `f + G u + H w`. `Err(span)` names the smallest term that is not affine
/// in the inputs and disturbances (`a * a`, `sin(s)`).
pub fn affine(t: &Term, ni: usize, nd: usize) -> Result<Affine, Span> {
    Ok(match &t.kind {
        TermKind::Const(c) => Affine::constant(Expr::Const(*c), ni, nd),
        TermKind::Var(Var::State(i)) => Affine::constant(Expr::State(*i), ni, nd),
        TermKind::Var(Var::Input(j)) => {
            let mut a = Affine::constant(zero(), ni, nd);
            a.g[*j] = Expr::Const(1.0);
            a
        }
        TermKind::Var(Var::Disturbance(k)) => {
            let mut a = Affine::constant(zero(), ni, nd);
            a.h[*k] = Expr::Const(1.0);
            a
        }
        TermKind::Unary(UnaryOp::Neg, a) => affine(a, ni, nd)?.map(&neg),
        TermKind::Unary(op, a) => {
            let x = affine(a, ni, nd)?;
            if !x.is_drift_only() {
                return Err(t.span);
            }
            Affine::constant(fold(Expr::Unary(*op, Box::new(x.f))), ni, nd)
        }
        TermKind::Binary(op, a, b) => {
            let (x, y) = (affine(a, ni, nd)?, affine(b, ni, nd)?);
            match op {
                BinaryOp::Add => x.zip(y, &add),
                BinaryOp::Sub => x.zip(y, &sub),
                BinaryOp::Mul if y.is_drift_only() => {
                    let c = y.f;
                    x.map(&|e| mul(e, c.clone()))
                }
                BinaryOp::Mul if x.is_drift_only() => {
                    let c = x.f;
                    y.map(&|e| mul(c.clone(), e))
                }
                BinaryOp::Div if y.is_drift_only() => {
                    let c = y.f;
                    x.map(&|e| div(e, c.clone()))
                }
                _ => {
                    if x.is_drift_only() && y.is_drift_only() {
                        Affine::constant(fold(Expr::Binary(*op, Box::new(x.f), Box::new(y.f))), ni, nd)
                    } else {
                        return Err(t.span);
                    }
                }
            }
        }
    })
}

/// `Σ coeff_i z_i + k` when the term is linear in the state; `Err(span)` names the first
/// nonlinear part.
pub fn linear(t: &Term) -> Result<(BTreeMap<usize, f64>, f64), Span> {
    if let Some(c) = t.constant() {
        return Ok((BTreeMap::new(), c));
    }
    let scale = |(m, k): (BTreeMap<usize, f64>, f64), s: f64| {
        (m.into_iter().map(|(i, c)| (i, c * s)).collect::<BTreeMap<_, _>>(), k * s)
    };
    Ok(match &t.kind {
        TermKind::Var(Var::State(i)) => (BTreeMap::from([(*i, 1.0)]), 0.0),
        TermKind::Unary(UnaryOp::Neg, a) => scale(linear(a)?, -1.0),
        TermKind::Binary(op @ (BinaryOp::Add | BinaryOp::Sub), a, b) => {
            let (mut m, k) = linear(a)?;
            let s = if *op == BinaryOp::Add { 1.0 } else { -1.0 };
            let (n, l) = linear(b)?;
            for (i, c) in n {
                *m.entry(i).or_insert(0.0) += s * c;
            }
            (m, k + s * l)
        }
        TermKind::Binary(BinaryOp::Mul, a, b) => match (a.constant(), b.constant()) {
            (Some(c), _) => scale(linear(b)?, c),
            (_, Some(c)) => scale(linear(a)?, c),
            _ => return Err(t.span),
        },
        TermKind::Binary(BinaryOp::Div, a, b) => match b.constant() {
            Some(c) => scale(linear(a)?, 1.0 / c),
            None => return Err(t.span),
        },
        _ => return Err(t.span),
    })
}
