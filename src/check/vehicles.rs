//! Vehicles, priority, horizon and clearance -> the [`Hir`].

use super::Cx;
use super::formula::VehicleScope;
use super::hir::{Hir, Interval, Vehicle, VehicleId, Window};
use super::sets::{SetEnv, fmt};
use crate::diagnostic::{Code, Diagnostic};
use crate::model::{Dimension, TimeSpec};
use crate::source::Span;
use crate::syntax::ast;

impl Cx<'_> {
    fn time_spec(&mut self) -> Option<TimeSpec> {
        let Some(h) = self.horizons.first().copied() else {
            if let Some(v) = self.vehicles.first() {
                self.diags.push(
                    Diagnostic::error(Code::E0220, "no `horizon` declared")
                        .with_primary(v.name.span, "vehicles need a time horizon")
                        .with_help("add e.g. `horizon 10 s every 0.2 s;`"),
                );
            }
            return None;
        };
        let scope = self.const_scope("the horizon");
        let t = self.constant(&h.horizon, &scope, "the horizon", Dimension::TIME);
        let s = self.constant(&h.step, &scope, "the sampling step", Dimension::TIME);
        let (t, s) = (t?, s?);
        if t <= 0.0 || s <= 0.0 {
            let span = if t <= 0.0 { h.horizon.span } else { h.step.span };
            self.diags.push(
                Diagnostic::error(Code::E0211, "the horizon and the sampling step must be positive")
                    .with_primary(span, format!("{} s", fmt(if t <= 0.0 { t } else { s }))),
            );
            return None;
        }
        let ratio = t / s;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio.max(1.0) || ratio.round() < 1.0 {
            self.diags.push(
                Diagnostic::error(Code::E0211, "the horizon is not a whole number of sampling steps")
                    .with_primary(h.step.span, format!("{} s does not divide {} s", fmt(s), fmt(t)))
                    .with_help(format!(
                        "use a step of {} s ({} samples) or a horizon of {} s",
                        fmt(t / ratio.round().max(1.0)),
                        ratio.round().max(1.0) as u64 + 1,
                        fmt(s * ratio.round().max(1.0))
                    )),
            );
            return None;
        }
        if ratio.round() > 100_000.0 {
            self.diags.push(
                Diagnostic::error(Code::E0211, "too many output samples")
                    .with_primary(h.step.span, format!("{} samples; at most 100001", ratio.round() + 1.0)),
            );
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
                    self.diags.push(
                        Diagnostic::error(Code::E0221, "window width outside the horizon")
                            .with_primary(width.span, format!("the horizon is {} s", fmt(time.horizon))),
                    );
                    return None;
                }
                let n = match min_samples {
                    None => 1,
                    Some((text, span)) => match text.parse::<u32>() {
                        Ok(n) if n >= 1 && n as usize <= time.num_samples() => n,
                        _ => {
                            self.diags.push(
                                Diagnostic::error(Code::E0221, "minimum window length out of range")
                                    .with_primary(
                                        *span,
                                        format!("must be 1 to {} samples", time.num_samples()),
                                    ),
                            );
                            return None;
                        }
                    },
                };
                Some(Window::WithinEarliest { width: width_v, min_samples: n })
            }
            ast::WindowKind::Explicit(iv) => {
                let (lo, hi) = self.constant_interval(iv, &scope, "a window bound", Dimension::TIME)?;
                if lo > hi {
                    self.diags.push(
                        Diagnostic::error(Code::E0212, "window bounds are out of order")
                            .with_primary(iv.span, format!("{} s is after {} s", fmt(lo), fmt(hi))),
                    );
                    return None;
                }
                if lo < 0.0 || hi > time.horizon + 1e-9 {
                    self.diags.push(
                        Diagnostic::error(Code::E0221, "window outside the horizon")
                            .with_primary(iv.span, format!("the horizon is [0 s, {} s]", fmt(time.horizon))),
                    );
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
                    self.diags.push(
                        Diagnostic::error(Code::E0214, "no priority order for the vehicles")
                            .with_primary(self.vehicles[1].name.span, "a second vehicle needs an order")
                            .with_help(format!("add `priority {};`", names.join(" > "))),
                    );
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
                        diags.push(
                            Diagnostic::error(
                                Code::E0214,
                                format!("vehicle `{}` appears twice in the priority order", id.name),
                            )
                            .with_primary(id.span, "named again here")
                            .with_secondary(prev, "first named here"),
                        );
                        ok = false;
                    } else {
                        seen[i] = Some(id.span);
                        order.push(VehicleId(i as u32));
                    }
                }
                None => {
                    let mut d = Diagnostic::error(Code::E0201, format!("unknown vehicle `{}`", id.name))
                        .with_primary(id.span, "no vehicle of this name");
                    let guess = super::suggest(&id.name, unnamed.iter().copied())
                        .or_else(|| (unnamed.len() == 1).then(|| unnamed[0].to_string()))
                        .or_else(|| super::suggest(&id.name, names.iter().map(String::as_str)));
                    if let Some(s) = guess {
                        d = d.with_help(if unnamed.contains(&s.as_str()) {
                            format!("did you mean `{s}`? (the order does not name it)")
                        } else {
                            format!("did you mean `{s}`?")
                        });
                    }
                    diags.push(d);
                    ok = false;
                }
            }
        }
        let missing: Vec<&str> =
            names.iter().zip(&seen).filter(|(_, s)| s.is_none()).map(|(n, _)| n.as_str()).collect();
        if !missing.is_empty() {
            diags.push(
                Diagnostic::error(
                    Code::E0214,
                    format!(
                        "the priority order does not name {}",
                        missing.iter().map(|m| format!("`{m}`")).collect::<Vec<_>>().join(", ")
                    ),
                )
                .with_primary(p.span, "incomplete priority order")
                .with_help("every vehicle appears exactly once: `priority V1 > V2 > V3;`"),
            );
            ok = false;
        }
        self.diags.extend(diags);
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
                        self.diags.push(
                            Diagnostic::error(Code::E0224, "the clearance must not be negative")
                                .with_primary(c.value.span, format!("{} m", fmt(v))),
                        );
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
            let model_id = self.instance(
                &v.model,
                &v.args,
                v.model.span.to(v.args.last().map_or(v.model.span, |a| a.span)),
            );
            let count = |cx: &mut Self, n: usize, what: &str, extra: &[Span]| -> bool {
                if n == 0 {
                    cx.diags.push(
                        Diagnostic::error(Code::E0216, format!("vehicle `{}` has no `{what}`", v.name.name))
                            .with_primary(v.name.span, format!("missing `{what}`"))
                            .with_help(match what {
                                "entry" => "add `entry SET depart within 2.2 s of earliest;`",
                                "exit" => "add `exit SET arrive within 2.2 s of earliest;`",
                                _ => "add `spec eventually EXIT and always ROADS and always not conflict(higher);`",
                            }),
                    );
                    false
                } else if n > 1 {
                    cx.diags.push(
                        Diagnostic::error(
                            Code::E0216,
                            format!("vehicle `{}` has more than one `{what}`", v.name.name),
                        )
                        .with_primary(extra[1], format!("second `{what}`"))
                        .with_secondary(extra[0], "first one")
                        .with_help(if what == "spec" {
                            "join the specs with `and`"
                        } else {
                            "use `or` to allow several sets"
                        }),
                    );
                    false
                } else {
                    true
                }
            };
            let e_ok =
                count(self, v.entries.len(), "entry", &v.entries.iter().map(|e| e.span).collect::<Vec<_>>());
            let x_ok =
                count(self, v.exits.len(), "exit", &v.exits.iter().map(|e| e.span).collect::<Vec<_>>());
            let s_ok =
                count(self, v.specs.len(), "spec", &v.specs.iter().map(|e| e.span).collect::<Vec<_>>());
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
            self.diags.push(
                Diagnostic::error(
                    Code::E0216,
                    format!("vehicle `{}` has more than one `footprint`", v.name.name),
                )
                .with_primary(second.span, "second `footprint`")
                .with_secondary(first.span, "first one")
                .with_help("keep one disc that covers the whole vehicle"),
            );
            return None;
        }
        let Some(f) = v.footprints.first() else { return Some(0.0) };
        let scope = self.const_scope("a footprint");
        let r = self.constant(&f.radius, &scope, "the footprint radius", Dimension::LENGTH)?;
        if !(r.is_finite() && r >= 0.0) {
            self.diags.push(
                Diagnostic::error(Code::E0224, "the footprint radius must be a length of at least 0 m")
                    .with_primary(f.radius.span, format!("{} m", fmt(r)))
                    .with_help("the footprint is a disc around the reference point that covers the vehicle"),
            );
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
