//! Vehicles, priority, horizon and clearance -> the [`Hir`].

use super::Cx;
use super::error::{CheckError, VehicleItem};
use super::formula::VehicleScope;
use super::hir::{Hir, Interval, Vehicle, VehicleId, Window};
use super::sets::SetEnv;
use crate::diagnostic::Code;
use crate::model::{Dimension, TimeSpec};
use crate::source::Span;
use crate::syntax::ast;

impl Cx<'_> {
    fn time_spec(&mut self) -> Option<TimeSpec> {
        let Some(h) = self.horizons.first().copied() else {
            if let Some(v) = self.vehicles.first() {
                self.diags.push(CheckError::NoHorizon { span: v.name.span });
            }
            return None;
        };
        let scope = self.const_scope("the horizon");
        let t = self.constant(&h.horizon, &scope, "the horizon", Dimension::TIME);
        let s = self.constant(&h.step, &scope, "the sampling step", Dimension::TIME);
        let (t, s) = (t?, s?);
        if t <= 0.0 || s <= 0.0 {
            let span = if t <= 0.0 { h.horizon.span } else { h.step.span };
            self.diags.push(CheckError::HorizonNotPositive { span, value: if t <= 0.0 { t } else { s } });
            return None;
        }
        let ratio = t / s;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio.max(1.0) || ratio.round() < 1.0 {
            self.diags.push(CheckError::HorizonNotMultiple { span: h.step.span, horizon: t, step: s });
            return None;
        }
        if ratio.round() > 100_000.0 {
            self.diags.push(CheckError::TooManySamples { span: h.step.span, samples: ratio.round() + 1.0 });
            return None;
        }
        Some(TimeSpec { horizon: t, step: s })
    }

    fn window(&mut self, w: &Option<ast::WindowDecl>, time: &TimeSpec) -> Option<Window> {
        let Some(w) = w else { return Some(Window::Explicit(Interval { lo: 0.0, hi: time.horizon })) };
        let scope = self.const_scope("a time window");
        match &w.kind {
            ast::WindowKind::WithinEarliest { width, min_samples } => {
                let width_v = self.constant(width, &scope, "the window width", Dimension::TIME)?;
                if width_v < 0.0 || width_v > time.horizon + 1e-9 {
                    self.diags.push(CheckError::WindowWidthOutsideHorizon {
                        span: width.span,
                        horizon: time.horizon,
                    });
                    return None;
                }
                let n = match min_samples {
                    None => 1,
                    Some((text, span)) => match text.parse::<u32>() {
                        Ok(n) if n >= 1 && n as usize <= time.num_samples() => n,
                        _ => {
                            self.diags.push(CheckError::MinSamplesOutOfRange {
                                span: *span,
                                max: time.num_samples(),
                            });
                            return None;
                        }
                    },
                };
                Some(Window::WithinEarliest { width: width_v, min_samples: n })
            }
            ast::WindowKind::Explicit(iv) => {
                let (lo, hi) = self.constant_interval(iv, &scope, "a window bound", Dimension::TIME)?;
                if lo > hi {
                    self.diags.push(CheckError::WindowOutOfOrder { span: iv.span, lo, hi });
                    return None;
                }
                if lo < 0.0 || hi > time.horizon + 1e-9 {
                    self.diags
                        .push(CheckError::WindowOutsideHorizon { span: iv.span, horizon: time.horizon });
                    return None;
                }
                Some(Window::Explicit(Interval { lo, hi }))
            }
        }
    }

    /// Index of every vehicle by name (the first one of a name defined twice).
    fn vehicle_index(&self) -> std::collections::HashMap<&str, usize> {
        let mut m = std::collections::HashMap::new();
        for (i, v) in self.vehicles.iter().enumerate() {
            m.entry(v.name.name.as_str()).or_insert(i);
        }
        m
    }

    /// The checked priority order. Linear in the number of vehicles (hash lookups, no scans).
    fn priority(&mut self) -> Option<(Vec<VehicleId>, Span)> {
        let names: Vec<String> = self.vehicles.iter().map(|v| v.name.name.clone()).collect();
        let Some(p) = self.priorities.first().copied() else {
            return match self.vehicles.len() {
                0 => Some((Vec::new(), Span::new(self.root, 0, 0))),
                1 => Some((vec![VehicleId(0)], self.vehicles[0].name.span)),
                _ => {
                    self.diags.push(CheckError::NoPriority { span: self.vehicles[1].name.span, names });
                    None
                }
            };
        };
        let index = self.vehicle_index();
        // Vehicles the order does not name at all: the likely meaning of a misspelt name.
        let named: std::collections::HashSet<&str> = p.order.iter().map(|i| i.name.as_str()).collect();
        let unnamed: Vec<&str> = names.iter().map(String::as_str).filter(|n| !named.contains(n)).collect();
        let mut order: Vec<VehicleId> = Vec::new();
        let mut seen: Vec<Option<Span>> = vec![None; names.len()];
        let mut ok = true;
        let mut diags = Vec::new();
        for id in &p.order {
            match index.get(id.name.as_str()).copied() {
                Some(i) => {
                    if let Some(prev) = seen[i] {
                        diags.push(CheckError::PriorityTwice {
                            name: id.name.clone(),
                            span: id.span,
                            first: prev,
                        });
                        ok = false;
                    } else {
                        seen[i] = Some(id.span);
                        order.push(VehicleId(i as u32));
                    }
                }
                None => {
                    let guess = super::suggest(&id.name, unnamed.iter().copied())
                        .or_else(|| (unnamed.len() == 1).then(|| unnamed[0].to_string()))
                        .or_else(|| super::suggest(&id.name, names.iter().map(String::as_str)));
                    let not_in_order = guess.as_ref().is_some_and(|s| unnamed.contains(&s.as_str()));
                    diags.push(CheckError::UnknownVehicle {
                        name: id.name.clone(),
                        span: id.span,
                        suggestion: guess,
                        not_in_order,
                    });
                    ok = false;
                }
            }
        }
        let missing: Vec<&str> =
            names.iter().zip(&seen).filter(|(_, s)| s.is_none()).map(|(n, _)| n.as_str()).collect();
        if !missing.is_empty() {
            let missing = missing.into_iter().map(str::to_string).collect();
            diags.push(CheckError::PriorityIncomplete { span: p.span, missing });
            ok = false;
        }
        for d in diags {
            self.diags.push(d);
        }
        ok.then_some((order, p.span))
    }

    /// The priority order as far as it is valid, then the vehicles it misses (for checking
    /// `conflict(...)` after a priority error).
    fn partial_order(&self) -> Vec<VehicleId> {
        let index = self.vehicle_index();
        let mut taken = vec![false; self.vehicles.len()];
        let mut order = Vec::with_capacity(self.vehicles.len());
        if let Some(p) = self.priorities.first() {
            for id in &p.order {
                if let Some(&i) = index.get(id.name.as_str())
                    && !std::mem::replace(&mut taken[i], true)
                {
                    order.push(VehicleId(i as u32));
                }
            }
        }
        for (i, t) in taken.iter().enumerate() {
            if !t {
                order.push(VehicleId(i as u32));
            }
        }
        order
    }

    /// Vehicles, priority, time and clearance; `None` when something failed.
    pub fn vehicles_and_priority(&mut self) -> Option<Hir> {
        let time = self.time_spec();
        let clearance = match self.clearances.first().copied() {
            None => Some(0.0),
            Some(c) => {
                let scope = self.const_scope("the clearance");
                match self.constant(&c.value, &scope, "the clearance", Dimension::LENGTH) {
                    Some(v) if v < 0.0 => {
                        self.diags.push(CheckError::NegativeClearance { span: c.value.span, value: v });
                        None
                    }
                    v => v,
                }
            }
        };
        let priority = self.priority();
        let names: Vec<String> = self.vehicles.iter().map(|v| v.name.name.clone()).collect();
        // The order (or, after a priority error, its stand-in) and each vehicle's rank in it,
        // computed once: per vehicle they would make checking quadratic in the vehicle count.
        let order = priority.clone().map_or_else(|| self.partial_order(), |p| p.0);
        let mut rank = vec![0; names.len()];
        for (k, id) in order.iter().enumerate() {
            rank[id.0 as usize] = k;
        }
        let mut vehicles = Vec::new();
        let mut ok = true;
        for (vi, v) in self.vehicles.clone().into_iter().enumerate() {
            let me = VehicleId(vi as u32);
            let model_span = v.model.span.to(v.args.last().map_or(v.model.span, |a| a.span));
            let model_id = self.instance(&v.model, &v.args, model_span);
            let count = |cx: &mut Self, item: VehicleItem, spans: &[Span]| -> bool {
                let vehicle = v.name.name.clone();
                match spans {
                    [] => cx.diags.push(CheckError::MissingVehicleItem { vehicle, item, span: v.name.span }),
                    [first, second, ..] => cx.diags.push(CheckError::VehicleItemTwice {
                        vehicle,
                        item,
                        span: *second,
                        first: *first,
                    }),
                    [_] => return true,
                }
                false
            };
            let e_ok = count(self, VehicleItem::Entry, &v.entries.iter().map(|e| e.span).collect::<Vec<_>>());
            let x_ok = count(self, VehicleItem::Exit, &v.exits.iter().map(|e| e.span).collect::<Vec<_>>());
            let s_ok = count(self, VehicleItem::Spec, &v.specs.iter().map(|e| e.span).collect::<Vec<_>>());
            let fragment_from = self.diags.len();
            for s in &v.specs {
                self.fragment(s, false, None);
            }
            let footprint = self.footprint(v);
            // Keep checking with stand-ins after an error elsewhere, so that one mistake does not
            // hide the next; the HIR is only built when everything succeeded.
            if model_id.is_none() || time.is_none() || priority.is_none() || !(e_ok && x_ok && s_ok) {
                ok = false;
            }
            let time = time.clone().unwrap_or(TimeSpec { horizon: 1e9, step: 1.0 });
            let (model_id, model) = match model_id {
                Some(id) => (id, self.instances[id.0 as usize].def.model.clone()),
                None => match self.decl_models.get(&v.model.name).cloned().flatten() {
                    Some(m) => (crate::check::hir::ModelId(u32::MAX), m),
                    None => continue,
                },
            };
            if v.entries.is_empty() || v.exits.is_empty() || v.specs.is_empty() {
                continue;
            }
            let k = rank[me.0 as usize];
            let scope = VehicleScope {
                name: &v.name.name,
                model_id,
                model: model.clone(),
                higher: &order[..k],
                names: &names,
                horizon: time.horizon,
            };
            let endpoint = |cx: &mut Self, e: &ast::Endpoint| -> Option<(crate::check::hir::SetId, Window)> {
                let w = cx.window(&e.window, &time);
                let s = cx.set_expr(&e.set, &model, &SetEnv::default());
                let (w, s) = (w?, s?);
                let id = cx.register_set(cx.set_name(e.set.span), model_id, s, e.set.span);
                Some((id, w))
            };
            let entry = endpoint(self, &v.entries[0]);
            let exit = endpoint(self, &v.exits[0]);
            let spec = if !self.spec_has_fragment_error(&v.specs[0], fragment_from) {
                self.formula(&v.specs[0], &scope)
            } else {
                None
            };
            match (entry, exit, spec) {
                (Some((entry, departure)), Some((exit, arrival)), Some(spec)) => vehicles.push(Vehicle {
                    name: v.name.name.clone(),
                    model: model_id,
                    entry,
                    departure,
                    exit,
                    arrival,
                    spec,
                    footprint: footprint.unwrap_or(0.0),
                    span: v.span,
                    model_span,
                }),
                _ => ok = false,
            }
            if footprint.is_none() {
                ok = false;
            }
        }
        let (time, clearance, (priority, priority_span)) = (
            time.or_else(|| self.vehicles.is_empty().then_some(TimeSpec { horizon: 0.0, step: 1.0 }))?,
            clearance?,
            priority?,
        );
        if !ok {
            return None;
        }
        Some(Hir {
            models: self.instances.iter().map(|i| i.def.clone()).collect(),
            sets: self.hir_sets.clone(),
            vehicles,
            priority,
            clearance,
            time,
            priority_span,
        })
    }

    /// The radius of `footprint radius R;` (metres, 0 when absent); `None` after an error.
    fn footprint(&mut self, v: &ast::VehicleDecl) -> Option<f64> {
        if let [first, second, ..] = v.footprints.as_slice() {
            self.diags.push(CheckError::VehicleItemTwice {
                vehicle: v.name.name.clone(),
                item: VehicleItem::Footprint,
                span: second.span,
                first: first.span,
            });
            return None;
        }
        let Some(f) = v.footprints.first() else { return Some(0.0) };
        let scope = self.const_scope("a footprint");
        let r = self.constant(&f.radius, &scope, "the footprint radius", Dimension::LENGTH)?;
        if !(r.is_finite() && r >= 0.0) {
            self.diags.push(CheckError::BadFootprint { span: f.radius.span, radius: r });
            return None;
        }
        Some(r)
    }

    /// Whether the fragment check reported an error inside this spec (then it is not converted);
    /// only the diagnostics from index `from` on (this vehicle's fragment check) are looked at.
    fn spec_has_fragment_error(&self, spec: &ast::Logic, from: usize) -> bool {
        self.diags.iter().skip(from).any(|d| {
            matches!(d.code, Code::E0217 | Code::E0218)
                && d.primary.as_ref().is_some_and(|p| {
                    p.span.source == spec.span.source
                        && p.span.start >= spec.span.start
                        && p.span.end <= spec.span.end
                })
        })
    }
}
