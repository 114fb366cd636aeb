//! Unit tests of the middle end on programmatically built HIR (the paper's scenario and
//! variants), independent of the front end.

use super::*;
use crate::check::hir::{FormulaKind, Interval, VehicleId};
use crate::diagnostic::Code;
use crate::tlt::ir::{Approx, NodeKind, TubeWindow};
use crate::tlt::testing::{F, reference_hir, reference_hir_with, single};
use crate::tlt::{lower, print, validate};

/// Run a pipeline pass by pass, validating after lowering and after every pass.
fn run_validated(hir: &crate::check::hir::Hir, pipeline: &str) -> (Tlt, Tlt, Diagnostics) {
    let (lowered, mut diags) = lower(hir);
    validate(&lowered).unwrap_or_else(|v| panic!("after lowering: {v:?}"));
    let mut t = lowered.clone();
    for p in PassManager::pipeline(pipeline).unwrap().passes() {
        p.run(&mut t, &mut diags);
        validate(&t).unwrap_or_else(|v| panic!("after {}: {v:?}", p.name));
    }
    (lowered, t, diags)
}

fn codes(d: &Diagnostics) -> Vec<Code> {
    d.clone().sorted().iter().map(|d| d.code).collect()
}

#[test]
fn lowered_reference_is_over_approximated_at_the_conjunction() {
    let hir = reference_hir();
    let (t, diags) = lower(&hir);
    assert!(diags.is_empty());
    validate(&t).unwrap();
    for (i, v) in t.vehicles.iter().enumerate() {
        let sat = t.node(v.satisfaction);
        assert!(matches!(sat.kind, NodeKind::Intersection { .. }), "{}", v.name);
        // The conjunction of temporal parts is over; with `□¬conflict` (the complement of an
        // over-approximated danger set: under) there is no guarantee left.
        let want = if i == 0 { Approx::Over } else { Approx::None };
        assert_eq!(sat.approx, want, "{}", v.name);
        // The conjunction itself introduced it, and it points at the specification.
        assert_eq!(culprit(&t, v.satisfaction), v.satisfaction);
        assert_eq!(sat.origin.span(), Some(hir.vehicles[i].spec.span));
    }
    let mut d = Diagnostics::new();
    lint(&t, &mut d);
    assert_eq!(codes(&d), vec![Code::W0301, Code::W0302, Code::W0302]);
}

#[test]
fn default_pipeline_gives_one_exact_tube_per_vehicle() {
    let hir = reference_hir();
    let (_, t, diags) = run_validated(&hir, "default");
    assert!(diags.is_empty(), "{diags:?}");
    let plan = Plan::build(&t);
    let names: Vec<&str> = plan.vehicles.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["V1", "V2", "V3"]);
    for v in &plan.vehicles {
        // V1 has no danger; V2 and V3 avoid over-approximated danger sets: under, so a feasible
        // verdict is sound.
        let want = if v.priority == 1 { Approx::Exact } else { Approx::Under };
        assert_eq!(v.approx, want, "{}", v.name);
        let off = v.tube.offline.as_ref().expect("offline segment");
        assert!(off.hash.len() == 64 && off.hash.chars().all(|c| matches!(c, '0'..='9' | 'a'..='f')));
        assert!(off.shared_with.is_empty(), "{} shares its offline tube", v.name);
        // The offline segment is R(exit; C) with the declared exit as target, no danger.
        let NodeKind::Reach { target, constraint, window: TubeWindow::Horizon } = *t.kind(off.node) else {
            panic!("{}: offline is not a reach tube", v.name)
        };
        assert_eq!(target, t.vehicles[v.vehicle.0 as usize].exit);
        assert!(!t.contains_danger(constraint));
        // Exactly one offline-tube step per vehicle.
        let n_off = v.steps.iter().filter(|s| matches!(s.op, plan::Op::OfflineTube { .. })).count();
        assert_eq!(n_off, 1, "{}", v.name);
    }
    let v1 = plan.vehicle("V1").unwrap();
    assert_eq!(v1.tube.kind, "reach");
    assert!(v1.tube.online.is_none());
    assert!(!v1.steps.iter().any(|s| matches!(s.op, plan::Op::OnlineTube { .. } | plan::Op::Danger { .. })));
    assert_eq!(v1.corridor_used_by, ["V2", "V3"]);
    for (name, from) in [("V2", vec!["V1"]), ("V3", vec!["V1", "V2"])] {
        let v = plan.vehicle(name).unwrap();
        assert_eq!(v.tube.kind, "offline+online");
        assert_eq!(v.tube.online.as_ref().unwrap().danger_from, from);
        let NodeKind::Online { constraint, .. } = t.kind(v.satisfaction) else { panic!() };
        // C ∩ Dᶜ
        let NodeKind::Intersection { of } = t.kind(*constraint) else { panic!("{name}") };
        assert!(of.iter().any(|c| matches!(t.kind(*c), NodeKind::Complement { .. })));
        // Steps in phase order: sets, offline, danger, online, corridor.
        let phases: Vec<plan::Phase> = v.steps.iter().map(|s| s.phase).collect();
        assert!(phases.windows(2).all(|w| w[0] <= w[1]), "{name}: {phases:?}");
        assert!(phases.contains(&plan::Phase::Online) && phases.contains(&plan::Phase::Corridor));
    }
    let mut d = Diagnostics::new();
    lint(&t, &mut d);
    assert!(d.is_empty());
}

#[test]
fn plan_steps_are_topological_and_self_contained() {
    let (_, t, _) = run_validated(&reference_hir(), "default");
    let plan = Plan::build(&t);
    let mut done = std::collections::BTreeSet::new();
    for v in &plan.vehicles {
        for s in &v.steps {
            for c in t.kind(s.node).children() {
                assert!(done.contains(&c), "{}: {} uses {c} before it is computed", v.name, s.node);
            }
            if let plan::Op::Danger { corridors, .. } = &s.op {
                for c in corridors {
                    assert!(done.contains(c), "danger before corridor {c}");
                }
            }
            assert!(done.insert(s.node), "{} computed twice", s.node);
        }
    }
    assert_eq!(plan.models.len(), 1);
    assert_eq!(plan.samples, 51);
    let json = serde_json::to_string(&plan).unwrap();
    assert!(json.contains("\"op\":\"eval-set\"") && json.contains("\"op\":\"online-tube\""));
}

#[test]
fn goal_that_is_not_the_exit_verifies_soundly_via_rci() {
    let hir = reference_hir_with(false);
    let (lowered, t, _) = run_validated(&hir, "default");
    let lowered_tags: Vec<Approx> =
        lowered.vehicles.iter().map(|v| lowered.node(v.satisfaction).approx).collect();
    assert_eq!(lowered_tags, [Approx::Over, Approx::None, Approx::None]);
    for (i, v) in t.vehicles.iter().enumerate() {
        let sat = t.node(v.satisfaction);
        assert_eq!(sat.approx, if i == 0 { Approx::Exact } else { Approx::Under }, "{}", v.name);
        // c U (g ∧ RCI(c)): the target holds an invariance tube.
        let target = match &sat.kind {
            NodeKind::Reach { target, .. } => *target,
            k => panic!("{}: {k:?}", v.name),
        };
        let NodeKind::Intersection { of } = t.kind(target) else {
            panic!("{}: {}", v.name, print::text(&t, None, None))
        };
        assert!(of.iter().any(|c| matches!(t.kind(*c), NodeKind::Rci { .. })));
    }
}

#[test]
fn identical_vehicles_share_one_offline_tube() {
    // V3 gets V2's goal and rules (and V2's entry): the offline tubes coincide.
    let mut hir = reference_hir();
    let v2 = hir.vehicles[1].clone();
    hir.vehicles[2].exit = v2.exit;
    hir.vehicles[2].entry = v2.entry;
    let FormulaKind::And(mut xs) = v2.spec.kind.clone() else { panic!() };
    xs[2] = match &hir.vehicles[2].spec.kind {
        FormulaKind::And(ys) => ys[2].clone(),
        _ => panic!(),
    };
    hir.vehicles[2].spec.kind = FormulaKind::And(xs);
    let (_, t, _) = run_validated(&hir, "default");
    let plan = Plan::build(&t);
    let o2 = plan.vehicle("V2").unwrap().tube.offline.clone().unwrap();
    let o3 = plan.vehicle("V3").unwrap().tube.offline.clone().unwrap();
    assert_eq!(o2.node, o3.node);
    assert_eq!(o2.shared_with.to_vec(), ["V3"]);
    assert_eq!((o3.shared_with.len(), o3.shared_with.join(", ")), (1, "V2".to_string()));
    assert_eq!(serde_json::to_value(&o3.shared_with).unwrap(), serde_json::json!(["V2"]));
    assert!(plan.vehicle("V3").unwrap().reuses.contains(&o2.node));
    // ...but their online segments differ (different danger).
    assert_ne!(plan.vehicle("V2").unwrap().satisfaction, plan.vehicle("V3").unwrap().satisfaction);
    // V1's offline tube is shared with nothing.
    assert!(plan.vehicle("V1").unwrap().tube.offline.as_ref().unwrap().shared_with.is_empty());
}

#[test]
fn content_hash_ignores_names_and_tracks_grid() {
    let (_, t, _) = run_validated(&reference_hir(), "default");
    let p = Plan::build(&t);
    let h = |p: &Plan| p.vehicles[0].tube.offline.clone().unwrap().hash;
    // Deterministic across builds.
    assert_eq!(h(&p), h(&Plan::build(&run_validated(&reference_hir(), "default").1)));
    let mut renamed = reference_hir();
    for s in &mut renamed.sets {
        s.name = format!("renamed_{}", s.name);
    }
    assert_eq!(h(&p), h(&Plan::build(&run_validated(&renamed, "default").1)));
    let mut finer = reference_hir();
    finer.models[0].grid.axes[0].n = 41;
    assert_ne!(h(&p), h(&Plan::build(&run_validated(&finer, "default").1)));
    // Another scheme, another key.
    let off = p.vehicles[0].tube.offline.as_ref().unwrap().node;
    assert_ne!(hash::content_hash(&t, off, "default"), hash::content_hash(&t, off, "weno3-f32"));
}

#[test]
fn each_pass_alone() {
    // merge-always: □a ∧ □b → □(a ∧ b), exact; the conjunction with ◇ stays over.
    let hir = single(|f: &mut F| {
        let (a, b, g) = (f.atom(7), f.atom(6), f.atom(4));
        let (aa, ab, eg) = (f.always(a), f.always(b), f.ev(g));
        f.and(vec![eg, aa, ab])
    });
    let (_, t, _) = run_validated(&hir, "none");
    let mut m = t.clone();
    let mut d = Diagnostics::new();
    PassManager::from_names(&["merge-always"]).unwrap().run(&mut m, &mut d);
    validate(&m).unwrap();
    let NodeKind::Intersection { of } = m.kind(m.vehicles[0].satisfaction) else { panic!() };
    assert_eq!(of.len(), 2);
    assert_eq!(m.node(m.vehicles[0].satisfaction).approx, Approx::Over);
    // reach-avoid on the same: one exact tube c U g (exit2 is V1's exit).
    PassManager::from_names(&["reach-avoid"]).unwrap().run(&mut m, &mut d);
    validate(&m).unwrap();
    let sat = m.node(m.vehicles[0].satisfaction);
    assert_eq!(sat.approx, Approx::Exact);
    let NodeKind::Reach { target, .. } = sat.kind else { panic!() };
    assert_eq!(m.kind(target).as_set().unwrap().set, Some(m.vehicles[0].exit_set));
    assert!(matches!(sat.origin, crate::tlt::Origin::Derived { pass: "reach-avoid", .. }));
}

#[test]
fn fold_sets_folds_constants() {
    // (a ∧ true) ∨ false ∧ □ true → a, and □¬false vanishes.
    let hir = single(|f: &mut F| {
        let a = f.atom(6);
        let t = f.mk_true();
        let fa = f.mk_false();
        let conj = f.and(vec![a, t]);
        let disj = f.or(vec![conj, fa]);
        let nf = f.mk_false();
        let nnf = f.not(nf);
        let alw = f.always(nnf);
        f.and(vec![disj, alw])
    });
    let (_, t, _) = run_validated(&hir, "none");
    let mut m = t.clone();
    PassManager::from_names(&["fold-sets"]).unwrap().run(&mut m, &mut Diagnostics::new());
    validate(&m).unwrap();
    let sat = m.kind(m.vehicles[0].satisfaction);
    assert_eq!(sat.as_set().map(|l| l.name.as_str()), Some("crossing"), "{sat:?}");
}

#[test]
fn split_online_seeds_from_a_danger_free_offline_tube() {
    let (_, t, _) = run_validated(&reference_hir(), "none");
    let mut m = t.clone();
    PassManager::from_names(&["reach-avoid", "split-online"]).unwrap().run(&mut m, &mut Diagnostics::new());
    validate(&m).unwrap();
    assert!(matches!(m.kind(m.vehicles[0].satisfaction), NodeKind::Reach { .. }));
    for v in &m.vehicles[1..] {
        let NodeKind::Online { offline, danger, .. } = m.kind(v.satisfaction) else { panic!("{}", v.name) };
        assert!(!m.contains_danger(*offline));
        assert!(!danger.is_empty());
        assert_eq!(m.node(v.satisfaction).approx, Approx::Under);
    }
}

#[test]
fn outside_the_fragment_lowering_reports_an_internal_error() {
    // The checker rejects these (E0217, E0221; UI fixtures `err_ltl_fragment`, `err_window`);
    // a HIR built without it still never lowers silently.
    let hir = single(|f: &mut F| {
        let (a, b) = (f.atom(6), f.atom(4));
        let u = f.until(a, b);
        f.not(u)
    });
    assert_eq!(codes(&lower(&hir).1), [Code::E0001]);
    let hir = single(|f: &mut F| {
        let g = f.atom(4);
        let mut e = f.ev(g);
        e.kind = match e.kind {
            FormulaKind::Eventually(x, _) => FormulaKind::Eventually(x, Some(Interval { lo: 2.0, hi: 12.0 })),
            k => k,
        };
        e
    });
    assert_eq!(codes(&lower(&hir).1), [Code::E0001]);
    let hir = single(|f: &mut F| {
        let g = f.atom(4);
        let mut e = f.ev(g);
        e.kind = match e.kind {
            FormulaKind::Eventually(x, _) => FormulaKind::Eventually(x, Some(Interval { lo: 2.0, hi: 4.0 })),
            k => k,
        };
        f.always(e)
    });
    assert_eq!(codes(&lower(&hir).1), [Code::E0001]);
    assert!(analyze(&hir, "default").unwrap().diagnostics.has_errors());
}

#[test]
fn bounded_operators_are_time_varying() {
    let hir = single(|f: &mut F| {
        let g = f.atom(4);
        let mut e = f.ev(g);
        if let FormulaKind::Eventually(_, w) = &mut e.kind {
            *w = Some(Interval { lo: 2.0, hi: 4.0 });
        }
        e
    });
    let (t, d) = lower(&hir);
    assert!(d.is_empty());
    let sat = t.node(t.vehicles[0].satisfaction);
    assert_eq!(sat.time, crate::tlt::TimeVariance::Varying);
    assert!(matches!(sat.kind, NodeKind::Reach { window: TubeWindow::Within { lo: 2.0, hi: 4.0 }, .. }));
}

#[test]
fn unknown_pipeline_and_pass_are_usage_errors() {
    assert!(matches!(PassManager::pipeline("fast"), Err(OptError::UnknownPipeline { .. })));
    assert!(matches!(PassManager::from_names(&["nnf"]), Err(OptError::UnknownPass { .. })));
    let names: Vec<&str> = registry().iter().map(|p| p.name).collect();
    for (_, ps) in PIPELINES {
        assert!(ps.iter().all(|p| names.contains(p)));
    }
    for p in registry() {
        assert!(p.name.chars().all(|c| c.is_ascii_lowercase() || c == '-'), "{}", p.name);
        assert!(!p.description.is_empty());
    }
}

#[test]
fn printed_forms_of_the_reference_scenario() {
    let a = analyze(&reference_hir(), "default").unwrap();
    insta::assert_snapshot!("reference_lowered", print::text(&a.lowered, None, None));
    insta::assert_snapshot!("reference_optimized", print::text(&a.optimized, None, None));
    insta::assert_snapshot!("reference_plan", a.plan.text(None));
    let dot = print::dot(&a.optimized, Some(VehicleId(1)));
    assert!(dot.starts_with("digraph tlt {") && dot.contains("\"v_V2\"") && !dot.contains("\"v_V1\""));
    let json = print::json(&a.optimized, None);
    assert_eq!(json["vehicles"][0]["approx"], "exact");
    assert_eq!(json["vehicles"][1]["approx"], "under");
}

#[test]
fn unsatisfiable_specification_is_linted() {
    let hir = single(|f: &mut F| {
        let no = f.mk_false();
        f.ev(no)
    });
    let a = analyze(&hir, "default").unwrap();
    assert!(a.optimized.kind(a.optimized.vehicles[0].satisfaction).is_empty_set());
    assert_eq!(codes(&a.diagnostics), [Code::W0303]);
}

fn bounded(mut f: crate::check::hir::Formula, lo: f64, hi: f64) -> crate::check::hir::Formula {
    match &mut f.kind {
        FormulaKind::Eventually(_, w) | FormulaKind::Always(_, w) | FormulaKind::Until(_, _, w) => {
            *w = Some(Interval { lo, hi })
        }
        _ => panic!("not temporal"),
    }
    f
}

#[test]
fn bounded_until_needs_a_window_from_zero() {
    let late = single(|f: &mut F| {
        let (a, b) = (f.atom(6), f.atom(4));
        bounded(f.until(a, b), 1.0, 3.0)
    });
    assert_eq!(codes(&lower(&late).1), [Code::E0304]);
    let early = single(|f: &mut F| {
        let (a, b) = (f.atom(6), f.atom(4));
        bounded(f.until(a, b), 0.0, 3.0)
    });
    let (t, d) = lower(&early);
    assert!(d.is_empty());
    assert_eq!(t.node(t.vehicles[0].satisfaction).approx, Approx::Exact);
}

#[test]
fn exit_shortcut_only_for_windows_from_zero() {
    for (lo, shortcut) in [(0.0, true), (2.0, false)] {
        let hir = single(|f: &mut F| {
            let (g, c) = (f.atom(4), f.atom(6));
            let (eg, ac) = (f.ev(g), f.always(c));
            let eg = bounded(eg, lo, 6.0);
            f.and(vec![eg, ac])
        });
        let (_, t, _) = run_validated(&hir, "default");
        let sat = t.node(t.vehicles[0].satisfaction);
        assert_eq!(sat.approx, Approx::Exact);
        let NodeKind::Reach { target, window, .. } = sat.kind else { panic!() };
        assert_eq!(window, TubeWindow::Within { lo, hi: 6.0 });
        assert_eq!(t.kind(target).as_set().is_some(), shortcut, "lo = {lo}");
    }
}

#[test]
fn hash_keeps_the_sign_of_infinite_bounds() {
    use crate::model::SetExpr;
    let i = |lo, hi| SetExpr::Interval { axis: 0, lo, hi };
    assert_ne!(hash::set_value(&i(0.0, f64::INFINITY)), hash::set_value(&i(0.0, f64::NEG_INFINITY)));
    assert_eq!(hash::set_value(&i(0.0, f64::INFINITY))["interval"][2], "inf");
}

#[test]
fn corridor_hashes_follow_the_priority_chain_and_nothing_else() {
    use crate::check::hir::Window;
    let corridors = |hir: &crate::check::hir::Hir| -> Vec<String> {
        let plan = Plan::build(&run_validated(hir, "default").1);
        let hashes = hash::plan_node_hashes(&plan);
        // Every step of the plan has a hash (every operand is computed by an earlier step).
        for v in &plan.vehicles {
            for s in &v.steps {
                assert!(hashes.contains_key(&s.node), "{}: {} has no hash", v.name, s.node);
            }
        }
        let mut by_name: Vec<(String, String)> =
            plan.vehicles.iter().map(|v| (v.name.clone(), hashes[&v.corridor].clone())).collect();
        by_name.sort();
        by_name.into_iter().map(|(_, h)| h).collect()
    };
    let base = corridors(&reference_hir());
    assert_eq!(base.len(), 3);
    assert!(base.iter().all(|h| h.len() == 64 && h.chars().all(|c| c.is_ascii_hexdigit())));
    assert!(base[0] != base[1] && base[1] != base[2] && base[0] != base[2]);
    assert_eq!(base, corridors(&reference_hir()), "deterministic");

    // Names do not matter.
    let mut renamed = reference_hir();
    for s in &mut renamed.sets {
        s.name = format!("renamed_{}", s.name);
    }
    for v in &mut renamed.vehicles {
        v.name = format!("{}x", v.name);
    }
    assert_eq!(base, corridors(&renamed));

    // The lowest vehicle's departure window changes only its own corridor.
    let mut v3 = reference_hir();
    v3.vehicles[2].departure = Window::WithinEarliest { width: 1.0, min_samples: 5 };
    let h = corridors(&v3);
    assert_eq!(h[..2], base[..2]);
    assert_ne!(h[2], base[2]);

    // V1's exit changes V1's corridor, hence the danger sets of V2 and V3 and their corridors.
    let mut v1 = reference_hir();
    v1.vehicles[0].arrival = Window::WithinEarliest { width: 1.8, min_samples: 5 };
    let h = corridors(&v1);
    assert!(h.iter().zip(&base).all(|(a, b)| a != b), "the whole chain moves: {h:?}");

    // The clearance enters only the vehicles that have a danger set.
    let mut wide = reference_hir();
    wide.clearance = 0.2;
    let h = corridors(&wide);
    assert_eq!(h[0], base[0]);
    assert!(h[1] != base[1] && h[2] != base[2]);

    // The grid enters through every set.
    let mut finer = reference_hir();
    finer.models[0].grid.axes[0].n = 41;
    assert!(corridors(&finer).iter().zip(&base).all(|(a, b)| a != b));
}
