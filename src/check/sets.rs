//! Sets: set expressions over one model's state -> [`SetExpr`] in SI units.
//!
//! A set lives in exactly one model's state space. For a named set that model is inferred from
//! the state variables it names (transitively through the sets it uses); naming states of two
//! different models is an error (E0208). A set is elaborated against the model of each vehicle
//! that uses it, with its parameters bound (`heading(pi/2)`), so the same definition can serve
//! several parameterisations of a model.
//!
//! Shapes: `e <= f` and chains `a <= e <= b` (intervals and half-planes; `e - f` must be
//! linear in the state), `e in [lo, hi]` (a wrapping angle interval on a periodic state),
//! `(x, y) in box(...)`, `ball(centre, r)`, `polygon(p1, p2, ...)` (convex, either orientation;
//! stored counter-clockwise), and `and or not minus implies` (also `∧ ∨ ¬ ∖ →`).

use super::error::{CheckError, Temporal};
use super::expr::{self, Binding, Scope, Term, Var};
use super::units::compatible;
use super::{Cx, names_in_expr, suggest};
use crate::diagnostic::{Code, Diagnostics};
use crate::model::{Dimension, Model, SetExpr};
use crate::source::Span;
use crate::syntax::ast::{self, Logic, LogicKind};
use std::f64::consts::{PI, TAU};

/// Parameters bound for one elaboration, plus the chain of sets being expanded (for cycles).
#[derive(Clone, Debug, Default)]
pub struct SetEnv {
    pub locals: Vec<(String, f64, Dimension)>,
    pub stack: Vec<String>,
}

/// Deepest chain of sets defined in terms of other sets (and of constants), so that the
/// recursive checker cannot exhaust the stack.
pub const MAX_DEPTH: usize = 128;

/// Wrap an angle into `[-π, π)`.
pub fn wrap_angle(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

fn flatten_into(out: &mut Vec<SetExpr>, e: SetExpr, inter: bool) {
    match e {
        SetExpr::Intersection(xs) if inter => xs.into_iter().for_each(|x| flatten_into(out, x, inter)),
        SetExpr::Union(xs) if !inter => xs.into_iter().for_each(|x| flatten_into(out, x, inter)),
        e => out.push(e),
    }
}

fn inter(a: SetExpr, b: SetExpr) -> SetExpr {
    let mut v = Vec::new();
    flatten_into(&mut v, a, true);
    flatten_into(&mut v, b, true);
    SetExpr::Intersection(v)
}

fn union(a: SetExpr, b: SetExpr) -> SetExpr {
    let mut v = Vec::new();
    flatten_into(&mut v, a, false);
    flatten_into(&mut v, b, false);
    SetExpr::Union(v)
}

impl Cx<'_> {
    /// The scope of an expression inside a set over `model`.
    pub fn set_scope(&self, model: &Model, env: &SetEnv) -> Scope {
        let mut s = Scope::new("a set");
        s.model = Some(model.name.clone());
        for (n, v, d) in &env.locals {
            s.bind(n, Binding::Value(*v, *d));
        }
        for (i, st) in model.states.iter().enumerate() {
            s.bind(&st.name, Binding::Var(Var::State(i), st.dimension));
        }
        for u in &model.inputs {
            s.bind(&u.name, Binding::Forbidden("input"));
        }
        for w in &model.disturbances {
            s.bind(&w.name, Binding::Forbidden("disturbance"));
        }
        for (n, _) in &model.params {
            s.bind(n, Binding::Forbidden("model parameter"));
        }
        s
    }

    /// Elaborate a set expression over `model`. `None` after an error.
    pub fn set_expr(&mut self, l: &Logic, model: &Model, env: &SetEnv) -> Option<SetExpr> {
        Some(match &l.kind {
            LogicKind::Bool(true) => SetExpr::Full,
            LogicKind::Bool(false) => SetExpr::Empty,
            LogicKind::Not(a) => SetExpr::Complement(Box::new(self.set_expr(a, model, env)?)),
            LogicKind::And(a, b) => {
                let (a, b) = (self.set_expr(a, model, env), self.set_expr(b, model, env));
                inter(a?, b?)
            }
            LogicKind::Or(a, b) => {
                let (a, b) = (self.set_expr(a, model, env), self.set_expr(b, model, env));
                union(a?, b?)
            }
            LogicKind::Minus(a, b) => {
                let (a, b) = (self.set_expr(a, model, env), self.set_expr(b, model, env));
                inter(a?, SetExpr::Complement(Box::new(b?)))
            }
            LogicKind::Implies(a, b) => {
                let (a, b) = (self.set_expr(a, model, env), self.set_expr(b, model, env));
                union(SetExpr::Complement(Box::new(a?)), b?)
            }
            LogicKind::Until(..) => return self.temporal_in_set(Temporal::Until, l.op_span),
            LogicKind::Eventually(..) => return self.temporal_in_set(Temporal::Eventually, l.op_span),
            LogicKind::Always(..) => return self.temporal_in_set(Temporal::Always, l.op_span),
            LogicKind::Conflict { .. } => {
                self.diags.push(CheckError::ConflictInSet { span: l.span });
                return None;
            }
            LogicKind::Compare { first, rest } => self.compare(first, rest, model, env)?,
            LogicKind::In { expr, interval } => self.in_interval(expr, interval, model, env)?,
            LogicKind::TupleIn { vars, shape, shape_span } => {
                self.tuple_in(vars, shape, *shape_span, model, env)?
            }
            LogicKind::SetRef { name, args } => self.set_ref(name, args, l.span, model, env)?,
        })
    }

    fn temporal_in_set(&mut self, op: Temporal, span: Span) -> Option<SetExpr> {
        self.diags.push(CheckError::TemporalInSet { op, span });
        None
    }

    fn compare(
        &mut self,
        first: &ast::Expr,
        rest: &[(ast::CmpOp, ast::Expr)],
        model: &Model,
        env: &SetEnv,
    ) -> Option<SetExpr> {
        let scope = self.set_scope(model, env);
        let mut terms = vec![self.term(first, &scope)];
        for (_, e) in rest {
            terms.push(self.term(e, &scope));
        }
        let terms: Vec<Term> = terms.into_iter().collect::<Option<_>>()?;
        let mut parts = Vec::new();
        for (k, (op, _)) in rest.iter().enumerate() {
            let (a, b) = (&terms[k], &terms[k + 1]);
            if !compatible(a.dim, b.dim) {
                self.diags
                    .push(CheckError::CompareDimensions { left: (a.span, a.dim), right: (b.span, b.dim) });
                return None;
            }
            // a <= b  <=>  a - b <= 0 ;  a >= b  <=>  b - a <= 0
            let (lhs, rhs) = match op {
                ast::CmpOp::Le | ast::CmpOp::Lt => (a, b),
                _ => (b, a),
            };
            let span = a.span.to(b.span);
            let d = Term {
                kind: expr::TermKind::Binary(
                    crate::model::BinaryOp::Sub,
                    Box::new(lhs.clone()),
                    Box::new(rhs.clone()),
                ),
                dim: a.dim,
                span,
            };
            let (coeffs, k) = self.linear_or_report(&d)?;
            parts.push(halfspace(coeffs, -k));
        }
        Some(if parts.len() == 1 { parts.remove(0) } else { SetExpr::Intersection(parts) })
    }

    fn linear_or_report(&mut self, t: &Term) -> Option<(Vec<(usize, f64)>, f64)> {
        match expr::linear(t) {
            Ok((m, k)) => Some((m.into_iter().filter(|(_, c)| *c != 0.0).collect(), k)),
            Err(span) => {
                let text = self.text(span);
                self.diags.push(CheckError::NotLinear { span, text });
                None
            }
        }
    }

    fn in_interval(
        &mut self,
        e: &ast::Expr,
        iv: &ast::Interval,
        model: &Model,
        env: &SetEnv,
    ) -> Option<SetExpr> {
        let scope = self.set_scope(model, env);
        let t = self.term(e, &scope);
        let ends = self.interval_terms(iv, &scope);
        let (t, (lo_t, hi_t)) = (t?, ends?);
        let what = format!("a bound of `{}`", self.text(e.span));
        let lo = self.constant_of(&lo_t, &what, t.dim);
        let hi = self.constant_of(&hi_t, &what, t.dim);
        let (lo, hi) = (lo?, hi?);
        let (coeffs, k) = self.linear_or_report(&t)?;
        if let [(axis, c)] = coeffs[..]
            && c == 1.0
            && k == 0.0
            && let Some(p) = model.states[axis].period
        {
            // A wrapping angle interval: from lo counter-clockwise to hi.
            if hi - lo >= p - 1e-12 {
                return Some(SetExpr::Full);
            }
            return Some(SetExpr::AngleInterval { axis, lo: wrap_angle(lo), hi: wrap_angle(hi) });
        }
        if lo > hi {
            self.diags.push(CheckError::IntervalOutOfOrder { span: iv.span, lo, hi });
            return None;
        }
        if let [(axis, c)] = coeffs[..] {
            let (a, b) = ((lo - k) / c, (hi - k) / c);
            return Some(SetExpr::Interval { axis, lo: a.min(b), hi: a.max(b) });
        }
        let neg: Vec<(usize, f64)> = coeffs.iter().map(|(i, c)| (*i, -c)).collect();
        Some(SetExpr::Intersection(vec![halfspace(coeffs, hi - k), halfspace(neg, k - lo)]))
    }

    fn tuple_vars(&mut self, vars: &[ast::Ident], model: &Model) -> Option<Vec<usize>> {
        let mut axes = Vec::new();
        let mut ok = true;
        for v in vars {
            match model.state_index(&v.name) {
                Some(i) if axes.contains(&i) => {
                    self.diags.push(CheckError::StateRepeatedInTuple { name: v.name.clone(), span: v.span });
                    ok = false;
                }
                Some(i) => axes.push(i),
                None if !model.states.is_empty() && !self.models_with_state(&v.name).is_empty() => {
                    self.diags.push(CheckError::StateOfOtherModel {
                        name: v.name.clone(),
                        span: v.span,
                        owners: self.models_with_state(&v.name),
                        model: model.name.clone(),
                    });
                    ok = false;
                }
                None => {
                    let states: Vec<String> = model.states.iter().map(|s| s.name.clone()).collect();
                    self.diags.push(CheckError::NotAStateOfModel {
                        name: v.name.clone(),
                        span: v.span,
                        model: model.name.clone(),
                        suggestion: suggest(&v.name, states.iter().map(String::as_str)),
                        states,
                    });
                    ok = false;
                }
            }
        }
        ok.then_some(axes)
    }

    fn point(&mut self, p: &ast::Point, dims: &[Dimension], scope: &Scope) -> Option<Vec<f64>> {
        if p.coords.len() != dims.len() {
            self.diags.push(CheckError::PointArity {
                expected: dims.len(),
                found: p.coords.len(),
                span: p.span,
            });
            return None;
        }
        let unit = match &p.unit {
            Some(u) => Some(self.unit(u)?),
            None => None,
        };
        let mut out = Vec::new();
        let mut ok = true;
        for (c, d) in p.coords.iter().zip(dims) {
            let Some(t) = self.term(c, scope) else {
                ok = false;
                continue;
            };
            let t = match unit {
                Some(u) if t.dim == Dimension::NONE => {
                    let span = t.span;
                    let f = Term { kind: expr::TermKind::Const(u.factor), dim: u.dim, span };
                    Term {
                        kind: expr::TermKind::Binary(crate::model::BinaryOp::Mul, Box::new(t), Box::new(f)),
                        dim: u.dim,
                        span,
                    }
                }
                _ => t,
            };
            match self.constant_of(&t, "a coordinate", *d) {
                Some(v) => out.push(v),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn tuple_in(
        &mut self,
        vars: &[ast::Ident],
        shape: &ast::Shape,
        shape_span: Span,
        model: &Model,
        env: &SetEnv,
    ) -> Option<SetExpr> {
        let axes = self.tuple_vars(vars, model)?;
        let dims: Vec<Dimension> = axes.iter().map(|&i| model.states[i].dimension).collect();
        let scope = self.set_scope(model, env);
        match shape {
            ast::Shape::Box(ivs) => {
                if ivs.len() != axes.len() {
                    self.diags.push(CheckError::BoxArity {
                        vars: axes.len(),
                        found: ivs.len(),
                        span: shape_span,
                    });
                    return None;
                }
                let (mut lo, mut hi) = (Vec::new(), Vec::new());
                let mut ok = true;
                for ((iv, d), v) in ivs.iter().zip(&dims).zip(vars) {
                    let what = format!("a bound of `{}`", v.name);
                    match self.constant_interval(iv, &scope, &what, *d) {
                        Some((a, b)) if a <= b => {
                            lo.push(a);
                            hi.push(b);
                        }
                        Some((a, b)) => {
                            self.diags.push(CheckError::BoxOutOfOrder { span: iv.span, lo: a, hi: b });
                            ok = false;
                        }
                        None => ok = false,
                    }
                }
                ok.then_some(SetExpr::Box { axes, lo, hi })
            }
            ast::Shape::Ball { center, radius } => {
                if dims.iter().any(|d| *d != dims[0]) {
                    let span = vars[0].span.to(vars[vars.len() - 1].span);
                    self.diags.push(CheckError::BallMixedDimensions { span });
                    return None;
                }
                let c = self.point(center, &dims, &scope);
                let r = self.constant(radius, &scope, "the radius", dims[0]);
                let (c, r) = (c?, r?);
                if r <= 0.0 {
                    self.diags.push(CheckError::BallRadius { span: radius.span, radius: r });
                    return None;
                }
                Some(SetExpr::Ball { axes, center: c, radius: r })
            }
            ast::Shape::Polygon(points) => {
                if axes.len() != 2 {
                    self.diags.push(CheckError::PolygonNotPlanar { span: shape_span, vars: axes.len() });
                    return None;
                }
                let mut vs = Vec::new();
                for p in points {
                    if let Some(v) = self.point(p, &dims, &scope) {
                        vs.push(([v[0], v[1]], p.span));
                    } else {
                        return None;
                    }
                }
                let vertices = self.convex_ccw(&vs, shape_span)?;
                Some(SetExpr::Polygon { axes: [axes[0], axes[1]], vertices })
            }
        }
    }

    /// Check that the vertices form a convex polygon; return them counter-clockwise.
    fn convex_ccw(&mut self, vs: &[([f64; 2], Span)], span: Span) -> Option<Vec<[f64; 2]>> {
        let n = vs.len();
        if n < 3 {
            self.diags.push(CheckError::PolygonFewVertices { span, vertices: n });
            return None;
        }
        let cross = |k: usize| {
            let [ax, ay] = vs[k].0;
            let [bx, by] = vs[(k + 1) % n].0;
            let [cx, cy] = vs[(k + 2) % n].0;
            (bx - ax) * (cy - by) - (by - ay) * (cx - bx)
        };
        let area: f64 = (0..n)
            .map(|k| {
                let [ax, ay] = vs[k].0;
                let [bx, by] = vs[(k + 1) % n].0;
                ax * by - bx * ay
            })
            .sum::<f64>()
            / 2.0;
        let scale = vs.iter().map(|(p, _)| p[0].abs().max(p[1].abs())).fold(1e-12, f64::max);
        if area.abs() <= 1e-12 * scale * scale {
            self.diags.push(CheckError::PolygonNoArea { span });
            return None;
        }
        let sign = area.signum();
        let mut turning = 0.0;
        for k in 0..n {
            let c = cross(k);
            if c * sign < -1e-12 * scale * scale {
                self.diags.push(CheckError::PolygonNotConvex { span: vs[(k + 1) % n].1 });
                return None;
            }
            let [ax, ay] = vs[k].0;
            let [bx, by] = vs[(k + 1) % n].0;
            let [cx, cy] = vs[(k + 2) % n].0;
            let (ux, uy, wx, wy) = (bx - ax, by - ay, cx - bx, cy - by);
            turning += (ux * wy - uy * wx).atan2(ux * wx + uy * wy);
        }
        if (turning.abs() - TAU).abs() > 1e-6 {
            self.diags.push(CheckError::PolygonSelfCrossing { span });
            return None;
        }
        let mut out: Vec<[f64; 2]> = vs.iter().map(|(p, _)| *p).collect();
        if sign < 0.0 {
            out.reverse();
        }
        Some(out)
    }

    fn set_ref(
        &mut self,
        name: &ast::Ident,
        args: &[ast::Arg],
        span: Span,
        model: &Model,
        env: &SetEnv,
    ) -> Option<SetExpr> {
        let (n, span_n) = (name.name.clone(), name.span);
        if env.locals.iter().any(|(l, _, _)| *l == name.name) || self.consts.contains_key(&name.name) {
            self.diags.push(CheckError::NumberNotSet { name: n, span: span_n });
            return None;
        }
        let Some(decl) = self.sets.get(&name.name).copied() else {
            let e = if model.state_index(&name.name).is_some() {
                CheckError::StateNotSet { name: n, span: span_n }
            } else if self.models.contains_key(&name.name)
                || self.vehicles.iter().any(|v| v.name.name == name.name)
            {
                CheckError::NotASet { name: n, span: span_n }
            } else {
                let suggestion = suggest(&name.name, self.sets.keys().map(String::as_str));
                CheckError::UnknownSet { name: n, span: span_n, suggestion }
            };
            self.diags.push(e);
            return None;
        };
        if env.stack.len() >= MAX_DEPTH {
            self.diags.push(CheckError::SetsTooDeep { span: span_n, depth: MAX_DEPTH });
            return None;
        }
        if let Some(k) = env.stack.iter().position(|s| *s == name.name) {
            let cycle = env.stack[k..].join(" -> ");
            self.diags.push(CheckError::SetCycle { name: n, span: span_n, cycle });
            return None;
        }
        // A set that mixes two models' states was reported at its definition (E0208).
        if self.mixed_sets.contains(&name.name) {
            return None;
        }
        // The set must live in this model's state space.
        let homes = self.home_models(&name.name);
        if let Some(homes) = &homes
            && !homes.is_empty()
            && !homes.contains(&model.name)
        {
            self.diags.push(CheckError::SetOverOtherModel {
                set: name.name.clone(),
                home: homes[0].clone(),
                model: model.name.clone(),
                span,
                decl_span: decl.name.span,
            });
            return None;
        }
        self.used_sets.insert(name.name.clone());
        self.visit_log.push(name.name.clone());
        let key = (decl.params.is_empty() && args.is_empty()).then(|| {
            (name.name.clone(), model.name.clone(), model.params.iter().map(|p| p.1.to_bits()).collect())
        });
        if let Some(k) = &key
            && let Some((e, deps)) = self.set_cache.get(k)
        {
            let (e, deps) = (e.clone(), deps.clone());
            self.used_sets.extend(deps);
            return Some(e);
        }
        let start = self.visit_log.len();
        let locals = self.bind_set_args(decl, args, span, model, env)?;
        let mut inner = SetEnv { locals, stack: env.stack.clone() };
        inner.stack.push(name.name.clone());
        let e = self.set_expr(&decl.body, model, &inner)?;
        if let Some(k) = key {
            let deps = self.visit_log[start..].to_vec();
            self.set_cache.insert(k, (e.clone(), deps));
        }
        Some(e)
    }

    fn bind_set_args(
        &mut self,
        decl: &ast::SetDecl,
        args: &[ast::Arg],
        span: Span,
        model: &Model,
        env: &SetEnv,
    ) -> Option<Vec<(String, f64, Dimension)>> {
        let mut scope = Scope::new("a set argument");
        for (n, v, d) in &env.locals {
            scope.bind(n, Binding::Value(*v, *d));
        }
        for st in &model.states {
            scope.bind(&st.name, Binding::Forbidden("state variable"));
        }
        let mut values: Vec<Option<f64>> = vec![None; decl.params.len()];
        let callee = super::Callee {
            kind: "set",
            name: &decl.name.name,
            decl_span: decl.name.span,
            params: &decl.params,
        };
        let (matched, mut ok) = super::match_args(&callee, args, &mut self.diags);
        for (idx, a) in matched {
            let p = &decl.params[idx];
            let Some((dim, _)) = self.ty(&p.ty) else {
                ok = false;
                continue;
            };
            let what = format!("argument `{}`", p.name.name);
            match self.constant(&a.value, &scope, &what, dim) {
                Some(v) if self.check_param_value("set", &decl.name.name, p, dim, v, a.value.span, false) => {
                    values[idx] = Some(v)
                }
                _ => ok = false,
            }
        }
        let mut out = Vec::new();
        for (p, v) in decl.params.iter().zip(values) {
            let Some((dim, _)) = self.ty(&p.ty) else {
                ok = false;
                continue;
            };
            let v = match (v, &p.default) {
                (Some(v), _) => Some(v),
                (None, Some(e)) => {
                    let sc = self.const_scope("a parameter default");
                    let what = format!("the default of `{}`", p.name.name);
                    self.constant(e, &sc, &what, dim)
                }
                (None, None) => {
                    self.diags.push(CheckError::MissingArgument {
                        callee_kind: "set",
                        callee: decl.name.name.clone(),
                        param: p.name.name.clone(),
                        span,
                        param_span: p.span,
                    });
                    None
                }
            };
            match v {
                Some(v) => out.push((p.name.name.clone(), v, dim)),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    /// The models whose states include every state variable the set names (transitively).
    /// `None` when the set is unknown or cyclic.
    pub fn home_models(&mut self, set: &str) -> Option<Vec<String>> {
        if let Some(h) = self.home_cache.get(set) {
            return h.clone();
        }
        let h = self.compute_home_models(set);
        self.home_cache.insert(set.to_string(), h.clone());
        h
    }

    /// The declared models that have a state called `name`, in declaration order.
    pub fn models_with_state(&self, name: &str) -> Vec<String> {
        self.models
            .iter()
            .filter(|(_, m)| m.states.iter().any(|s| s.name.name == name))
            .map(|(k, _)| k.clone())
            .collect()
    }

    fn compute_home_models(&self, set: &str) -> Option<Vec<String>> {
        let mut names = Vec::new();
        let mut stack = Vec::new();
        self.free_state_names(set, &mut names, &mut stack)?;
        let homes = self
            .models
            .iter()
            .filter(|(_, m)| names.iter().all(|(n, _)| m.states.iter().any(|s| s.name.name == *n)))
            .map(|(k, _)| k.clone())
            .collect();
        Some(homes)
    }

    /// State-variable names (those some model declares) used by a set, with their spans.
    fn free_state_names(
        &self,
        set: &str,
        out: &mut Vec<(String, Span)>,
        stack: &mut Vec<String>,
    ) -> Option<()> {
        let decl = self.sets.get(set)?;
        if stack.iter().any(|s| s == set) || stack.len() >= MAX_DEPTH {
            return None;
        }
        stack.push(set.to_string());
        let params: Vec<&str> = decl.params.iter().map(|p| p.name.name.as_str()).collect();
        let mut idents = Vec::new();
        let mut refs = Vec::new();
        logic_names(&decl.body, &mut idents, &mut refs);
        for i in idents {
            if params.contains(&i.name.as_str()) || self.const_decls.contains_key(&i.name) {
                continue;
            }
            if self.models.values().any(|m| m.states.iter().any(|s| s.name.name == i.name))
                && !out.iter().any(|(n, _)| *n == i.name)
            {
                out.push((i.name.clone(), i.span));
            }
        }
        for r in refs {
            if self.sets.contains_key(&r.name) {
                self.free_state_names(&r.name, out, stack)?;
            }
        }
        stack.pop();
        Some(())
    }

    /// Check every set definition once: one model's state space, and the body elaborates.
    pub fn check_set_definitions(&mut self) {
        let names: Vec<String> = self.sets.keys().cloned().collect();
        for name in names {
            let decl = self.sets[&name];
            let mut states = Vec::new();
            if self.free_state_names(&name, &mut states, &mut Vec::new()).is_none() {
                // A cycle: elaborate to report it.
                if let Some(m) = self.decl_models.values().flatten().next().cloned() {
                    let env = SetEnv { locals: Vec::new(), stack: vec![name.clone()] };
                    let mut scratch = self.scratch(|cx| cx.set_expr(&decl.body, &m, &env));
                    scratch.retain(|d| d.code == Code::E0223);
                    self.diags.extend(scratch);
                }
                continue;
            }
            let homes = self.home_models(&name).unwrap_or_default();
            if homes.is_empty() && !states.is_empty() {
                // Two names no single model has together (a name both models share, such as
                // `y`, pairs with neither): the first such pair in source order.
                let owners: Vec<Vec<String>> =
                    states.iter().map(|(n, _)| self.models_with_state(n)).collect();
                let pair = (0..states.len()).find_map(|i| {
                    (i + 1..states.len())
                        .find(|&j| !owners[i].iter().any(|m| owners[j].contains(m)))
                        .map(|j| (i, j))
                });
                if let Some((i, j)) = pair {
                    self.diags.push(CheckError::SetMixesModels {
                        set: name.clone(),
                        first: owners[i].clone(),
                        second: owners[j].clone(),
                        state: states[j].clone(),
                        other: Some(states[i].clone()),
                    });
                } else {
                    // Every pair shares a model, but no model has all of them (`x`, `theta`, `vx`
                    // over dubins3d and double_integrator, with `x` in both): name the first
                    // state that leaves the models of the ones before it.
                    let mut common = owners[0].clone();
                    let mut k = 1;
                    while k < states.len() {
                        let next: Vec<String> =
                            common.iter().filter(|m| owners[k].contains(m)).cloned().collect();
                        if next.is_empty() {
                            break;
                        }
                        common = next;
                        k += 1;
                    }
                    let k = k.min(states.len() - 1);
                    self.diags.push(CheckError::SetMixesModels {
                        set: name.clone(),
                        first: common,
                        second: owners[k].clone(),
                        state: states[k].clone(),
                        other: None,
                    });
                }
                self.mixed_sets.insert(name.clone());
                continue;
            }
            // Elaborate once against the first home model with its defaults; with placeholder
            // values for parameters without defaults only errors of names and dimensions count.
            // With no model at all, an empty state space still reports unknown names.
            let m = match homes.first() {
                Some(_) => match homes.iter().find_map(|h| self.decl_models.get(h).cloned().flatten()) {
                    Some(m) => m,
                    None => continue,
                },
                None => match self.decl_models.values().flatten().next() {
                    Some(m) if !states.is_empty() => m.clone(),
                    _ => empty_model(),
                },
            };
            let mut locals = Vec::new();
            let mut placeholder = false;
            for p in &decl.params {
                let Some((dim, _)) = self.ty(&p.ty) else { continue };
                let v = match &p.default {
                    Some(e) => {
                        let sc = self.const_scope("a parameter default");
                        let what = format!("the default of `{}`", p.name.name);
                        self.constant(e, &sc, &what, dim).filter(|&v| {
                            self.check_param_value("set", &decl.name.name, p, dim, v, e.span, true)
                        })
                    }
                    None => {
                        // Report errors in the bounds themselves.
                        let _ = self.param_bounds(p, dim);
                        None
                    }
                };
                if v.is_none() {
                    placeholder = true;
                }
                locals.push((p.name.name.clone(), v.unwrap_or(0.0), dim));
            }
            let env = SetEnv { locals, stack: vec![name.clone()] };
            let mut scratch = self.scratch(|cx| cx.set_expr(&decl.body, &m, &env));
            if placeholder {
                scratch.retain(|d| !matches!(d.code, Code::E0212 | Code::E0213 | Code::E0224));
            }
            self.diags.extend(scratch);
        }
    }

    /// Run `f` with a fresh diagnostics sink and return what it reported.
    pub fn scratch<T>(&mut self, f: impl FnOnce(&mut Self) -> T) -> Vec<crate::diagnostic::Diagnostic> {
        let saved = std::mem::replace(&mut self.diags, Diagnostics::new());
        let used = self.used_sets.clone();
        let _ = f(self);
        self.used_sets = used;
        std::mem::replace(&mut self.diags, saved).sorted()
    }

    /// Warn about sets of the main file that no vehicle uses (only when it has vehicles).
    pub fn unused_sets(&mut self) {
        if self.vehicles.is_empty() || self.diags.has_errors() {
            return;
        }
        let unused: Vec<(String, Span)> = self
            .sets
            .iter()
            .filter(|(n, d)| d.span.source == self.root && !self.used_sets.contains(*n))
            .map(|(n, d)| (n.clone(), d.name.span))
            .collect();
        for (name, span) in unused {
            self.diags.push(CheckError::UnusedSet { name, span });
        }
    }
}

impl Cx<'_> {
    /// Warn about constants of the main file that no expression reads, directly or through
    /// used constants (only when it has vehicles and no errors, as [`Cx::unused_sets`]).
    pub fn unused_consts(&mut self) {
        if self.vehicles.is_empty() || self.diags.has_errors() {
            return;
        }
        let mut used = self.used_consts.clone();
        let mut todo: Vec<String> = used.iter().cloned().collect();
        while let Some(n) = todo.pop() {
            for d in self.const_deps.get(&n).into_iter().flatten() {
                if used.insert(d.clone()) {
                    todo.push(d.clone());
                }
            }
        }
        let unused: Vec<(String, Span)> = self
            .const_decls
            .iter()
            .filter(|(n, d)| d.name.span.source == self.root && !used.contains(*n))
            .map(|(n, d)| (n.clone(), d.name.span))
            .collect();
        for (name, span) in unused {
            self.diags.push(CheckError::UnusedConst { name, span });
        }
    }
}

/// A number for a message: at most six decimals, trailing zeros dropped; a nonzero value that
/// would print as `0` (below about 5e-7), or one of 1e15 and more, in scientific notation
/// (`1e-300`).
pub fn fmt(x: f64) -> String {
    if x.is_finite() && x.abs() >= 1e15 {
        return format!("{x:e}");
    }
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    match s {
        "0" | "-0" if x != 0.0 => format!("{x:e}"),
        "-0" => "0".into(),
        _ => s.to_string(),
    }
}

/// A model without states, to check sets that name no state variable.
fn empty_model() -> Model {
    Model {
        name: "(no model)".into(),
        params: Vec::new(),
        states: Vec::new(),
        inputs: Vec::new(),
        disturbances: Vec::new(),
        dynamics: crate::model::AffineDynamics { f: Vec::new(), g: Vec::new(), h: Vec::new() },
        position: None,
    }
}

/// `Σ c_i z_i <= rhs` in its simplest form.
fn halfspace(coeffs: Vec<(usize, f64)>, rhs: f64) -> SetExpr {
    match coeffs[..] {
        [] => {
            if rhs >= 0.0 {
                SetExpr::Full
            } else {
                SetExpr::Empty
            }
        }
        [(axis, c)] if c > 0.0 => SetExpr::Interval { axis, lo: f64::NEG_INFINITY, hi: rhs / c },
        [(axis, c)] => SetExpr::Interval { axis, lo: rhs / c, hi: f64::INFINITY },
        _ => SetExpr::HalfSpace { coeffs, rhs },
    }
}

/// Names read in value positions, and names of sets referenced.
pub fn logic_names<'e>(l: &'e Logic, idents: &mut Vec<&'e ast::Ident>, refs: &mut Vec<&'e ast::Ident>) {
    match &l.kind {
        LogicKind::Compare { first, rest } => {
            names_in_expr(first, idents);
            rest.iter().for_each(|(_, e)| names_in_expr(e, idents));
        }
        LogicKind::In { expr, interval } => {
            names_in_expr(expr, idents);
            names_in_expr(&interval.lo, idents);
            names_in_expr(&interval.hi, idents);
        }
        LogicKind::TupleIn { vars, .. } => idents.extend(vars.iter()),
        LogicKind::SetRef { name, args } => {
            refs.push(name);
            args.iter().for_each(|a| names_in_expr(&a.value, idents));
        }
        LogicKind::Conflict { .. } | LogicKind::Bool(_) => {}
        LogicKind::Not(a) | LogicKind::Eventually(a, _) | LogicKind::Always(a, _) => {
            logic_names(a, idents, refs)
        }
        LogicKind::And(a, b)
        | LogicKind::Or(a, b)
        | LogicKind::Minus(a, b)
        | LogicKind::Implies(a, b)
        | LogicKind::Until(a, b, _) => {
            logic_names(a, idents, refs);
            logic_names(b, idents, refs);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fmt;

    #[test]
    fn numbers_in_messages_keep_six_decimals_and_never_print_a_nonzero_as_zero() {
        assert_eq!(fmt(0.0), "0");
        assert_eq!(fmt(-0.0), "0");
        assert_eq!(fmt(0.257), "0.257");
        assert_eq!(fmt(-1.5), "-1.5");
        assert_eq!(fmt(2.0), "2");
        assert_eq!(fmt(1e-6), "0.000001");
        assert_eq!(fmt(6e-7), "0.000001");
        assert_eq!(fmt(4e-7), "4e-7");
        assert_eq!(fmt(-4e-7), "-4e-7");
        assert_eq!(fmt(1e-300), "1e-300");
        assert_eq!(fmt(-1e-300), "-1e-300");
        assert_eq!(fmt(123456.5), "123456.5");
        assert_eq!(fmt(1e15), "1e15");
        assert_eq!(fmt(f64::MAX), "1.7976931348623157e308");
        assert_eq!(fmt(f64::INFINITY), "inf");
    }
}
