//! Models: declarations -> concrete [`Model`]s with affine dynamics, and their grids.
//!
//! A model declaration is checked once with its parameter defaults ([`Cx::validate_model`]);
//! each vehicle then instantiates it with its own arguments ([`Cx::instance`]). Equal
//! bindings share one [`ModelDef`]. The dynamics `x' = rhs` are checked for dimension
//! (`rhs` must have the dimension of the state per second) and split into
//! `ż = f(z) + G(z) u + H(z) w` ([`super::expr::affine`]); the offending term is named otherwise.

use super::error::CheckError;
use super::expr::{self, Binding, Scope, Var};
use super::units::compatible;
use super::{Cx, Instance, suggest};
use crate::diagnostic::Diagnostics;
use crate::model::{AffineDynamics, BoundedVar, Dimension, GridAxis, GridSpec, Model, StateVar};
use crate::source::Span;
use crate::syntax::ast;
use hir::{ModelDef, ModelId};

use super::hir;

impl Cx<'_> {
    /// A type annotation's dimension and display unit.
    pub fn ty(&mut self, t: &ast::Type) -> Option<(Dimension, String)> {
        match &t.kind {
            ast::TypeKind::Dimension(name, unit) => {
                let d = super::units::dimension_named(&name.name)?;
                match unit {
                    Some(u) => {
                        let uv = self.unit(u)?;
                        if !compatible(d, uv.dim) || (d.angle != uv.dim.angle) {
                            self.diags.push(CheckError::UnitNotOfDimension {
                                unit: u.text.clone(),
                                dim: d,
                                found: uv.dim,
                                span: u.span,
                            });
                            return None;
                        }
                        Some((d, u.text.clone()))
                    }
                    None => Some((d, d.si_unit())),
                }
            }
            ast::TypeKind::Unit(u) => {
                let uv = self.unit(u)?;
                Some((uv.dim, u.text.clone()))
            }
        }
    }

    /// Check a model declaration with its defaults (a missing default counts as 1 for this
    /// check only). `None` when the declaration has errors.
    pub fn validate_model(&mut self, decl: &ast::ModelDecl) -> Option<Model> {
        let mut bound = Vec::new();
        let mut ok = true;
        for p in &decl.params {
            let Some((dim, _)) = self.ty(&p.ty) else {
                ok = false;
                continue;
            };
            let v = match &p.default {
                Some(e) => {
                    let scope = self.const_scope("a parameter default");
                    let what = format!("the default of `{}`", p.name.name);
                    self.constant(e, &scope, &what, dim).filter(|&v| {
                        self.check_param_value("model", &decl.name.name, p, dim, v, e.span, true)
                    })
                }
                None => self.param_bounds(p, dim).map(|b| super::params::inside(&b)),
            };
            match v {
                Some(v) => bound.push((p.name.name.clone(), v)),
                None => ok = false,
            }
        }
        let errors = self.diags.error_count();
        let defaults: Vec<(String, Span)> = decl
            .params
            .iter()
            .filter_map(|p| Some((p.name.name.clone(), p.default.as_ref()?.span)))
            .collect();
        let m = self.build_model(decl, &bound, &defaults).map(|(m, _)| m);
        (ok && self.diags.error_count() == errors).then_some(m).flatten()
    }

    /// Build a model with every parameter bound (SI values, declaration order). `given` is
    /// where each parameter's value is written (an argument, or the declaration's default), for
    /// the labels of errors that the values cause.
    fn build_model(
        &mut self,
        decl: &ast::ModelDecl,
        bound: &[(String, f64)],
        given: &[(String, Span)],
    ) -> Option<(Model, Vec<Span>)> {
        let errors = self.diags.error_count();
        let mut seen: Vec<(String, Span)> = Vec::new();
        let mut dup = |cx: &mut Self, id: &ast::Ident| {
            if let Some((_, prev)) = seen.iter().find(|(n, _)| *n == id.name) {
                cx.diags.push(CheckError::DeclaredTwiceInModel {
                    name: id.name.clone(),
                    model: decl.name.name.clone(),
                    span: id.span,
                    first: *prev,
                });
            } else {
                seen.push((id.name.clone(), id.span));
            }
        };
        let mut pscope = Scope::new("a model's input bounds");
        let mut param_dims = Vec::new();
        for p in &decl.params {
            dup(self, &p.name);
            let dim = self.ty(&p.ty).map(|t| t.0);
            if let (Some(dim), Some((_, v))) = (dim, bound.iter().find(|(n, _)| *n == p.name.name)) {
                pscope.bind(&p.name.name, Binding::Value(*v, dim));
                param_dims.push((p.name.name.clone(), dim));
            }
        }

        let mut states = Vec::new();
        for s in &decl.states {
            dup(self, &s.name);
            let Some((dim, unit)) = self.ty(&s.ty) else { continue };
            let period = match s.periodic {
                Some(span) if dim != Dimension::ANGLE => {
                    self.diags.push(CheckError::PeriodicNotAngle { state: s.name.name.clone(), dim, span });
                    None
                }
                Some(_) => Some(std::f64::consts::TAU),
                None => None,
            };
            states.push(StateVar { name: s.name.name.clone(), dimension: dim, unit, period });
        }
        let mut bounded = |cx: &mut Self, ds: &[ast::BoundedDecl], what: &str| -> Vec<BoundedVar> {
            let mut out = Vec::new();
            for b in ds {
                dup(cx, &b.name);
                let Some((dim, unit)) = cx.ty(&b.ty) else { continue };
                let w = format!("a bound of {what} `{}`", b.name.name);
                let Some((lo, hi)) = cx.constant_interval(&b.bounds, &pscope, &w, dim) else { continue };
                if lo > hi {
                    cx.diags.push(CheckError::VariableBoundsOutOfOrder {
                        what: what.to_string(),
                        name: b.name.name.clone(),
                        span: b.bounds.span,
                        lo,
                        hi,
                    });
                    continue;
                }
                out.push(BoundedVar { name: b.name.name.clone(), dimension: dim, unit, lo, hi });
            }
            out
        };
        let inputs = bounded(self, &decl.inputs, "input");
        let disturbances = bounded(self, &decl.disturbances, "disturbance");
        if self.diags.error_count() > errors {
            return None;
        }

        // Dynamics.
        let mut scope = Scope::new("the dynamics");
        for (n, d) in &param_dims {
            if let Some((_, v)) = bound.iter().find(|(m, _)| m == n) {
                scope.bind(n, Binding::Value(*v, *d));
            }
        }
        for (i, s) in states.iter().enumerate() {
            scope.bind(&s.name, Binding::Var(Var::State(i), s.dimension));
        }
        for (j, u) in inputs.iter().enumerate() {
            scope.bind(&u.name, Binding::Var(Var::Input(j), u.dimension));
        }
        for (k, w) in disturbances.iter().enumerate() {
            scope.bind(&w.name, Binding::Var(Var::Disturbance(k), w.dimension));
        }
        let (ni, nd) = (inputs.len(), disturbances.len());
        let mut eqs: Vec<Option<(Span, expr::Affine)>> = vec![None; states.len()];
        let mut seen_eq: Vec<Option<Span>> = vec![None; states.len()];
        for eq in &decl.equations {
            let Some(i) = states.iter().position(|s| s.name == eq.state.name) else {
                self.diags.push(CheckError::EquationForNonState {
                    name: eq.state.name.clone(),
                    model: decl.name.name.clone(),
                    span: eq.state.span,
                    suggestion: suggest(&eq.state.name, states.iter().map(|s| s.name.as_str())),
                });
                continue;
            };
            if let Some(prev) = seen_eq[i] {
                self.diags.push(CheckError::TwoEquations {
                    state: eq.state.name.clone(),
                    span: eq.span,
                    first: prev,
                });
                continue;
            }
            seen_eq[i] = Some(eq.span);
            let Some(t) = self.term(&eq.rhs, &scope) else { continue };
            if let Some((den, params)) = zero_denominator(self, &t, &param_dims) {
                let arguments = given
                    .iter()
                    .filter(|(n, _)| params.contains(n))
                    .map(|(n, s)| (*s, n.clone(), self.text(*s)))
                    .collect();
                self.diags.push(CheckError::DynamicsDivideByZero {
                    model: decl.name.name.clone(),
                    state: eq.state.name.clone(),
                    equation: eq.span,
                    denominator: den,
                    denominator_text: self.text(den),
                    params,
                    arguments,
                });
                continue;
            }
            let want = states[i].dimension.per_time();
            if !compatible(want, t.dim) {
                let what = format!("the right-hand side of `{}'`", eq.state.name);
                self.diags.push(expr::mismatch(t.span, &what, want, t.dim).with_reason(format!(
                    "`{}` is {}, so `{}'` is {} per second",
                    eq.state.name,
                    expr::describe(states[i].dimension),
                    eq.state.name,
                    expr::describe(states[i].dimension)
                )));
                continue;
            }
            match expr::affine(&t, ni, nd) {
                Ok(a) => eqs[i] = Some((eq.span, a)),
                Err(span) => {
                    let text = self.text(span);
                    self.diags.push(CheckError::NotAffine { state: eq.state.name.clone(), span, text });
                }
            }
        }
        for (i, s) in decl.states.iter().enumerate() {
            if seen_eq.get(i).is_some_and(|e| e.is_none()) {
                self.diags.push(CheckError::NoEquation {
                    state: s.name.name.clone(),
                    model: decl.name.name.clone(),
                    span: s.name.span,
                });
            }
        }
        let mut position = None;
        for (k, p) in decl.positions.iter().enumerate() {
            if k > 0 {
                self.diags.push(CheckError::PositionTwice { span: p.span, first: decl.positions[0].span });
                continue;
            }
            let mut ax = [0usize; 2];
            let mut good = true;
            for (slot, id) in [&p.x, &p.y].into_iter().enumerate() {
                match states.iter().position(|s| s.name == id.name) {
                    Some(i) if states[i].dimension == Dimension::LENGTH => ax[slot] = i,
                    Some(i) => {
                        self.diags.push(expr::mismatch(
                            id.span,
                            "a position coordinate",
                            Dimension::LENGTH,
                            states[i].dimension,
                        ));
                        good = false;
                    }
                    None => {
                        self.diags.push(CheckError::PositionNotState {
                            name: id.name.clone(),
                            span: id.span,
                            suggestion: suggest(&id.name, states.iter().map(|s| s.name.as_str())),
                        });
                        good = false;
                    }
                }
            }
            if good {
                position = Some(ax);
            }
        }
        if self.diags.error_count() > errors {
            return None;
        }
        // A state whose equation did not check has an error already; should none have been
        // reported (a cascade the checker suppresses), the state gets one here: never a model
        // with a missing equation, never a panic.
        if let Some(i) = eqs.iter().position(Option::is_none) {
            let name = &states[i].name;
            let span =
                decl.states.iter().find(|d| &d.name.name == name).map_or(decl.name.span, |d| d.name.span);
            self.diags.push(CheckError::NoUsableEquation { state: name.clone(), span });
            return None;
        }
        let mut f = Vec::new();
        let mut g = Vec::new();
        let mut h = Vec::new();
        let mut spans = Vec::new();
        for (span, a) in eqs.into_iter().flatten() {
            f.push(a.f);
            g.push(a.g);
            h.push(a.h);
            spans.push(span);
        }
        let model = Model {
            name: decl.name.name.clone(),
            params: bound.to_vec(),
            states,
            inputs,
            disturbances,
            dynamics: AffineDynamics { f, g, h },
            position,
        };
        Some((model, spans))
    }

    /// The checked grid of a model declaration (memoized). `None` when it is missing or wrong.
    pub fn grid_of(&mut self, model: &str) -> Option<(GridSpec, Span)> {
        if let Some(g) = self.grid_cache.get(model) {
            return g.clone();
        }
        let r = self.build_grid(model);
        self.grid_cache.insert(model.to_string(), r.clone());
        r
    }

    fn build_grid(&mut self, model: &str) -> Option<(GridSpec, Span)> {
        let g = *self.grids.get(model)?;
        let m = self.decl_models.get(model).cloned().flatten()?;
        let errors = self.diags.error_count();
        let mut axes: Vec<Option<(GridAxis, Span)>> = vec![None; m.states.len()];
        let scope = self.const_scope("a grid bound");
        for a in &g.axes {
            let Some(i) = m.state_index(&a.name.name) else {
                let states: Vec<String> = m.states.iter().map(|s| s.name.clone()).collect();
                self.diags.push(CheckError::GridAxisNotState {
                    name: a.name.name.clone(),
                    model: model.to_string(),
                    span: a.name.span,
                    suggestion: suggest(&a.name.name, states.iter().map(String::as_str)),
                    states,
                });
                continue;
            };
            if let Some((_, prev)) = &axes[i] {
                self.diags.push(CheckError::GridAxisTwice {
                    state: a.name.name.clone(),
                    span: a.span,
                    first: *prev,
                });
                continue;
            }
            let st = &m.states[i];
            let what = format!("a bound of axis `{}`", st.name);
            let Some((lo, hi)) = self.constant_interval(&a.bounds, &scope, &what, st.dimension) else {
                continue;
            };
            let n = match a.count.parse::<usize>() {
                Ok(n) if (2..=1_000_000).contains(&n) => n,
                _ => {
                    self.diags.push(CheckError::AxisCount {
                        state: st.name.clone(),
                        count: a.count.clone(),
                        span: a.count_span,
                    });
                    continue;
                }
            };
            if lo >= hi {
                self.diags.push(CheckError::AxisOutOfOrder {
                    state: st.name.clone(),
                    span: a.bounds.span,
                    lo,
                    hi,
                });
                continue;
            }
            if a.bounds.lo_open {
                self.diags.push(CheckError::AxisOpenLower { span: a.bounds.span });
                continue;
            }
            let periodic = a.bounds.hi_open;
            match (st.period, periodic) {
                (Some(_), false) => {
                    self.diags
                        .push(CheckError::PeriodicAxisClosed { state: st.name.clone(), span: a.bounds.span });
                    continue;
                }
                (None, true) => {
                    self.diags.push(CheckError::AxisPeriodicStateNot {
                        state: st.name.clone(),
                        span: a.bounds.span,
                    });
                    continue;
                }
                (Some(p), true) if ((hi - lo) - p).abs() > 1e-9 * p => {
                    self.diags.push(CheckError::PeriodicAxisSpan {
                        state: st.name.clone(),
                        span: a.bounds.span,
                        width: hi - lo,
                    });
                    continue;
                }
                _ => {}
            }
            axes[i] = Some((GridAxis { lo, hi, n, periodic }, a.span));
        }
        if self.diags.error_count() > errors {
            return None;
        }
        let mut out = Vec::new();
        for (i, a) in axes.into_iter().enumerate() {
            match a {
                Some((a, _)) => out.push(a),
                None => {
                    self.diags.push(CheckError::GridMissingAxis {
                        model: model.to_string(),
                        state: m.states[i].name.clone(),
                        span: g.model.span,
                    });
                }
            }
        }
        if out.len() != m.states.len() {
            return None;
        }
        Some((GridSpec { axes: out }, g.span))
    }

    /// The concrete model of `decl_name` bound with a vehicle's arguments (deduplicated).
    pub fn instance(&mut self, model: &ast::Ident, args: &[ast::Arg], use_span: Span) -> Option<ModelId> {
        let Some(decl) = self.models.get(&model.name).copied() else {
            let in_stdlib = super::stdlib::lookup(&["models", &model.name]).is_some();
            if in_stdlib {
                self.missing_std_models.insert(model.name.clone());
            }
            self.diags.push(CheckError::UnknownModel {
                name: model.name.clone(),
                span: model.span,
                suggestion: suggest(&model.name, self.models.keys().map(String::as_str)),
                in_stdlib,
                grid: false,
            });
            return None;
        };
        let validated = self.decl_models.get(&model.name).cloned().flatten();
        // Bind arguments to parameters.
        let mut values: Vec<Option<f64>> = vec![None; decl.params.len()];
        let scope = self.const_scope("a model argument");
        let callee = super::Callee {
            kind: "model",
            name: &model.name,
            decl_span: decl.name.span,
            params: &decl.params,
        };
        let (matched, mut ok) = super::match_args(&callee, args, &mut self.diags);
        let mut arg_spans: Vec<(String, Span)> = Vec::new();
        for (idx, a) in matched {
            let p = &decl.params[idx];
            let Some((dim, _)) = self.ty(&p.ty) else {
                ok = false;
                continue;
            };
            let what = format!("argument `{}`", p.name.name);
            match self.constant(&a.value, &scope, &what, dim) {
                Some(v) if self.check_param_value("model", &model.name, p, dim, v, a.value.span, false) => {
                    values[idx] = Some(v)
                }
                _ => ok = false,
            }
            arg_spans.push((p.name.name.clone(), a.value.span));
        }
        let mut bound = Vec::new();
        for (i, p) in decl.params.iter().enumerate() {
            let v = match values[i] {
                Some(v) => Some(v),
                None => match &p.default {
                    Some(_) => validated.as_ref().and_then(|m| m.params.get(i).map(|x| x.1)),
                    None => {
                        self.diags.push(CheckError::MissingArgument {
                            callee_kind: "model",
                            callee: model.name.clone(),
                            param: p.name.name.clone(),
                            span: use_span,
                            param_span: p.span,
                        });
                        ok = false;
                        None
                    }
                },
            };
            if let Some(v) = v {
                bound.push((p.name.name.clone(), v));
            }
        }
        let validated = validated?;
        if !ok {
            return None;
        }
        let key: Vec<u64> = bound.iter().map(|(_, v)| v.to_bits()).collect();
        if let Some(&i) = self.instance_index.get(&(model.name.clone(), key.clone())) {
            return Some(ModelId(i));
        }
        // Build with the arguments; an error here comes from the values (e.g. bounds out of order).
        let saved = std::mem::replace(&mut self.diags, Diagnostics::new());
        let m = self.build_model(decl, &bound, &arg_spans);
        let scratch = std::mem::replace(&mut self.diags, saved);
        for d in scratch.sorted() {
            self.diags.push(d.with_secondary(use_span, "with these arguments"));
        }
        let (m, equations) = m?;
        let _ = validated;
        let Some((grid, grid_span)) = self.grid_of(&model.name) else {
            if !self.grids.contains_key(&model.name) {
                self.diags.push(CheckError::NoGrid { model: model.name.clone(), span: model.span });
            }
            return None;
        };
        self.instance_index.insert((model.name.clone(), key.clone()), self.instances.len() as u32);
        self.instances.push(Instance {
            decl: model.name.clone(),
            key,
            def: ModelDef {
                model: m,
                grid,
                span: decl.span,
                grid_span,
                grid_head: super::lints::decl_head(self.map, grid_span),
                equations,
            },
        });
        Some(ModelId(self.instances.len() as u32 - 1))
    }
}

/// The first division in `t` whose denominator is a constant equal to zero (with these
/// parameter values), with the parameters it is made of.
fn zero_denominator(
    cx: &Cx<'_>,
    t: &expr::Term,
    params: &[(String, Dimension)],
) -> Option<(Span, Vec<String>)> {
    use crate::model::BinaryOp;
    use expr::TermKind;
    fn names(cx: &Cx<'_>, t: &expr::Term, params: &[(String, Dimension)], out: &mut Vec<String>) {
        match &t.kind {
            TermKind::Const(_) => {
                let text = cx.text(t.span);
                if params.iter().any(|(n, _)| *n == text) && !out.contains(&text) {
                    out.push(text);
                }
            }
            TermKind::Var(_) => {}
            TermKind::Unary(_, a) => names(cx, a, params, out),
            TermKind::Binary(_, a, b) => {
                names(cx, a, params, out);
                names(cx, b, params, out);
            }
        }
    }
    match &t.kind {
        TermKind::Const(_) | TermKind::Var(_) => None,
        TermKind::Unary(_, a) => zero_denominator(cx, a, params),
        TermKind::Binary(op, a, b) => {
            zero_denominator(cx, a, params).or_else(|| zero_denominator(cx, b, params)).or_else(|| {
                (*op == BinaryOp::Div && b.constant() == Some(0.0)).then(|| {
                    let mut out = Vec::new();
                    names(cx, b, params, &mut out);
                    (b.span, out)
                })
            })
        }
    }
}
