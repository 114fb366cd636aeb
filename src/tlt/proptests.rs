//! Property tests of lowering, the tag rules and the passes on random formulas.

use super::ir::{Approx, Node, NodeId, NodeKind, Origin, SetLeaf, TimeVariance, Tlt, TubeWindow};
use super::testing::reference_hir;
use super::{lower, validate};
use crate::check::hir::{Formula, FormulaKind, Hir, ModelId, SetDef, SetId, VehicleId};
use crate::diagnostic::{Code, Diagnostics};
use crate::model::SetExpr;
use crate::opt::PassManager;
use crate::source::{SourceId, Span};
use proptest::prelude::*;

const SPAN: Span = Span { source: SourceId(0), start: 1, end: 2 };

/// The reference scenario cut to V1 (`◇exit2`) and V2 (random), with extra sets that give
/// the folder work: an empty interval, a full interval, two overlapping intervals.
fn scenario(spec: Formula) -> Hir {
    let mut hir = reference_hir();
    hir.vehicles.truncate(2);
    hir.priority.truncate(2);
    let extra = [
        ("empty", SetExpr::Interval { axis: 0, lo: 1.0, hi: 0.0 }),
        ("full", SetExpr::Interval { axis: 1, lo: f64::NEG_INFINITY, hi: f64::INFINITY }),
        ("left", SetExpr::Interval { axis: 0, lo: -1.2, hi: 0.1 }),
        ("low", SetExpr::HalfSpace { coeffs: vec![(1, 1.0), (0, 0.5)], rhs: 0.2 }),
    ];
    for (name, expr) in extra {
        hir.sets.push(SetDef { name: name.into(), model: ModelId(0), expr, span: SPAN });
    }
    hir.vehicles[1].spec = spec;
    hir
}

fn f(kind: FormulaKind) -> Formula {
    Formula { kind, span: SPAN }
}

/// Atoms: sets 3..=8 (exits, crossing, lanes) and the four extra sets 16..=19.
fn atom() -> impl Strategy<Value = Formula> {
    prop_oneof![3u32..9, 16u32..20].prop_map(|s| f(FormulaKind::Atom(SetId(s))))
}

fn set_formula() -> impl Strategy<Value = Formula> {
    let leaf = prop_oneof![Just(f(FormulaKind::True)), Just(f(FormulaKind::False)), atom(), atom()];
    leaf.prop_recursive(4, 24, 3, |inner| {
        prop_oneof![
            inner.clone().prop_map(|a| f(FormulaKind::Not(Box::new(a)))),
            prop::collection::vec(inner.clone(), 2..4).prop_map(|xs| f(FormulaKind::And(xs))),
            prop::collection::vec(inner.clone(), 2..4).prop_map(|xs| f(FormulaKind::Or(xs))),
            (inner.clone(), inner).prop_map(|(a, b)| f(FormulaKind::Implies(Box::new(a), Box::new(b)))),
        ]
    })
}

fn ltl_formula() -> impl Strategy<Value = Formula> {
    let leaf = prop_oneof![
        Just(f(FormulaKind::True)),
        Just(f(FormulaKind::False)),
        atom(),
        atom(),
        Just(f(FormulaKind::Conflict(vec![VehicleId(0)]))),
    ];
    leaf.prop_recursive(4, 24, 3, |inner| {
        prop_oneof![
            inner.clone().prop_map(|a| f(FormulaKind::Not(Box::new(a)))),
            prop::collection::vec(inner.clone(), 2..4).prop_map(|xs| f(FormulaKind::And(xs))),
            prop::collection::vec(inner.clone(), 2..4).prop_map(|xs| f(FormulaKind::Or(xs))),
            (inner.clone(), inner.clone())
                .prop_map(|(a, b)| f(FormulaKind::Implies(Box::new(a), Box::new(b)))),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| f(FormulaKind::Until(
                Box::new(a),
                Box::new(b),
                None
            ))),
            inner.clone().prop_map(|a| f(FormulaKind::Eventually(Box::new(a), None))),
            inner.prop_map(|a| f(FormulaKind::Always(Box::new(a), None))),
        ]
    })
}

/// The tag rules restated on formulas (after NNF), independently of the arena:
/// returns (approximation, temporal, lowers to the constant `true`).
fn oracle(fm: &Formula, neg: bool) -> (Approx, bool, bool) {
    match &fm.kind {
        FormulaKind::True => (Approx::Exact, false, !neg),
        FormulaKind::False => (Approx::Exact, false, neg),
        FormulaKind::Atom(_) => (Approx::Exact, false, false),
        // A danger set over-approximates the higher vehicles' positions; its complement is an
        // under-approximation of the safe states.
        FormulaKind::Conflict(_) => (if neg { Approx::Under } else { Approx::Over }, false, false),
        FormulaKind::Not(a) => oracle(a, !neg),
        FormulaKind::And(xs) | FormulaKind::Or(xs) => {
            let union = matches!(fm.kind, FormulaKind::Or(_)) != neg;
            combine(union, xs.iter().map(|x| oracle(x, neg)).collect())
        }
        FormulaKind::Implies(a, b) => combine(!neg, vec![oracle(a, !neg), oracle(b, neg)]),
        FormulaKind::Until(a, b, _) => {
            let (ta, pa, _) = oracle(a, false);
            let (tb, _, _) = oracle(b, false);
            // R(b; a ∪ b): the union's temporal parts other than b make it over.
            let mut t = ta.join(tb);
            if pa {
                t = t.join(Approx::Over);
            }
            (t, true, false)
        }
        FormulaKind::Eventually(a, _) | FormulaKind::Always(a, _) => {
            let eventually = matches!(fm.kind, FormulaKind::Eventually(..)) != neg;
            let (t, p, _) = oracle(a, neg);
            // ◇ = R(a; true) is monotone; □ = RCI(a) is over when `a` is temporal.
            let t = if !eventually && p { t.join(Approx::Over) } else { t };
            (t, true, false)
        }
    }
}

fn combine(union: bool, xs: Vec<(Approx, bool, bool)>) -> (Approx, bool, bool) {
    if xs.len() == 1 {
        return xs[0];
    }
    let mut t = Approx::join_all(xs.iter().map(|x| x.0));
    let n_temporal = xs.iter().filter(|x| x.1).count();
    if !union && n_temporal >= 2 {
        t = t.join(Approx::Over);
    }
    (t, n_temporal > 0, false)
}

fn contains_negated_until(fm: &Formula, neg: bool) -> bool {
    match &fm.kind {
        FormulaKind::Until(a, b, _) => {
            neg || contains_negated_until(a, false) || contains_negated_until(b, false)
        }
        FormulaKind::Not(a) => contains_negated_until(a, !neg),
        FormulaKind::And(xs) | FormulaKind::Or(xs) => xs.iter().any(|x| contains_negated_until(x, neg)),
        FormulaKind::Implies(a, b) => contains_negated_until(a, !neg) || contains_negated_until(b, neg),
        FormulaKind::Eventually(a, _) | FormulaKind::Always(a, _) => contains_negated_until(a, neg),
        _ => false,
    }
}

/// Membership of a state in a non-temporal node.
fn eval(t: &Tlt, id: NodeId, z: &[f64]) -> bool {
    let model = &t.models[0].model;
    let period = |a: usize| model.states.get(a).and_then(|s| s.period);
    match t.kind(id) {
        NodeKind::Set(l) => l.expr.contains(z, &period),
        NodeKind::Complement { of } => !eval(t, *of, z),
        NodeKind::Intersection { of } => of.iter().all(|&c| eval(t, c, z)),
        NodeKind::Union { of } => of.iter().any(|&c| eval(t, c, z)),
        k => panic!("not a set node: {k:?}"),
    }
}

/// Membership of a state in a Boolean formula, straight from the HIR.
fn eval_formula(hir: &Hir, fm: &Formula, z: &[f64]) -> bool {
    let model = &hir.models[0].model;
    let period = |a: usize| model.states.get(a).and_then(|s| s.period);
    match &fm.kind {
        FormulaKind::True => true,
        FormulaKind::False => false,
        FormulaKind::Atom(s) => hir.set(*s).expr.contains(z, &period),
        FormulaKind::Not(a) => !eval_formula(hir, a, z),
        FormulaKind::And(xs) => xs.iter().all(|x| eval_formula(hir, x, z)),
        FormulaKind::Or(xs) => xs.iter().any(|x| eval_formula(hir, x, z)),
        FormulaKind::Implies(a, b) => !eval_formula(hir, a, z) || eval_formula(hir, b, z),
        k => panic!("not Boolean: {k:?}"),
    }
}

fn state() -> impl Strategy<Value = Vec<f64>> {
    use std::f64::consts::PI;
    (-1.2f64..1.2, -1.2f64..1.2, -PI..PI, -0.6f64..0.6, 0.0f64..1.0)
        .prop_map(|(a, b, c, d, e)| vec![a, b, c, d, e])
}

/// Run the default pipeline pass by pass, validating after each one.
fn optimize(lowered: &Tlt) -> Tlt {
    let mut t = lowered.clone();
    let mut diags = Diagnostics::new();
    for p in PassManager::pipeline("default").expect("default pipeline").passes() {
        p.run(&mut t, &mut diags);
        if let Err(v) = validate(&t) {
            panic!("invalid after {}: {v:?}", p.name);
        }
    }
    assert!(diags.is_empty(), "{diags:?}");
    t
}

/// A fake node with chosen tags (to test the rules in isolation).
fn fake(t: &mut Tlt, approx: Approx, temporal: bool) -> NodeId {
    let leaf = NodeKind::Set(SetLeaf { set: None, name: "x".into(), expr: SetExpr::Full });
    t.nodes.push(Node {
        kind: leaf,
        model: ModelId(0),
        approx,
        time: TimeVariance::Invariant,
        temporal,
        origin: Origin::Synthetic,
    });
    NodeId(t.nodes.len() as u32 - 1)
}

fn approx() -> impl Strategy<Value = Approx> {
    prop_oneof![Just(Approx::Exact), Just(Approx::Under), Just(Approx::Over), Just(Approx::None)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn lowering_is_valid_and_tags_follow_the_rules(spec in ltl_formula()) {
        let hir = scenario(spec.clone());
        let (t, diags) = lower(&hir);
        if contains_negated_until(&spec, false) {
            prop_assert!(diags.iter().any(|d| d.code == Code::E0001));
            return Ok(());
        }
        prop_assert!(diags.is_empty(), "{:?}", diags);
        prop_assert!(validate(&t).is_ok(), "{:?}", validate(&t));
        let root = t.node(t.vehicles[1].satisfaction);
        let (a, temporal, _) = oracle(&spec, false);
        prop_assert_eq!(root.approx, a);
        prop_assert_eq!(root.temporal, temporal);
    }

    #[test]
    fn passes_keep_the_ir_valid_and_never_lose_exactness(spec in ltl_formula()) {
        prop_assume!(!contains_negated_until(&spec, false));
        let hir = scenario(spec);
        let (lowered, _) = lower(&hir);
        let t = optimize(&lowered);
        for (l, o) in lowered.vehicles.iter().zip(&t.vehicles) {
            let (la, oa) = (lowered.node(l.satisfaction).approx, t.node(o.satisfaction).approx);
            if la == Approx::Exact {
                prop_assert_eq!(oa, Approx::Exact);
            }
            if la != Approx::None {
                prop_assert!(oa != Approx::None);
            }
        }
    }

    #[test]
    fn boolean_formulas_keep_their_meaning(spec in set_formula(), zs in prop::collection::vec(state(), 16)) {
        let hir = scenario(spec.clone());
        let (lowered, diags) = lower(&hir);
        prop_assert!(diags.is_empty());
        let t = optimize(&lowered);
        let (l, o) = (lowered.vehicles[1].satisfaction, t.vehicles[1].satisfaction);
        prop_assert_eq!(t.node(o).approx, Approx::Exact);
        for z in &zs {
            let want = eval_formula(&hir, &spec, z);
            prop_assert_eq!(eval(&lowered, l, z), want, "lowered at {:?}", z);
            prop_assert_eq!(eval(&t, o, z), want, "optimized at {:?}", z);
        }
    }

    #[test]
    fn tag_rules(a in approx(), b in approx(), ta in any::<bool>(), tb in any::<bool>()) {
        let (mut t, _) = lower(&scenario(f(FormulaKind::True)));
        let m = ModelId(0);
        let x = fake(&mut t, a, ta);
        let y = fake(&mut t, b, tb);
        // Complement flips under and over.
        prop_assert_eq!(t.infer(&NodeKind::Complement { of: x }, m).0, a.flip());
        // Intersection joins, and two temporal operands make it over.
        let inter = t.infer(&NodeKind::Intersection { of: vec![x, y] }, m).0;
        let expect = if ta && tb { a.join(b).join(Approx::Over) } else { a.join(b) };
        prop_assert_eq!(inter, expect);
        // Union joins (exact for exact tubes without disturbances).
        prop_assert_eq!(t.infer(&NodeKind::Union { of: vec![x, y] }, m).0, a.join(b));
        // Tubes are monotone: they join target and (non-temporal) constraint.
        if !tb {
            let r = NodeKind::Reach { target: x, constraint: y, window: TubeWindow::Horizon };
            prop_assert_eq!(t.infer(&r, m).0, a.join(b));
        } else {
            let r = NodeKind::Rci { constraint: y, window: TubeWindow::Horizon };
            prop_assert_eq!(t.infer(&r, m).0, b.join(Approx::Over));
        }
        // A mix of under and over gives no guarantee.
        if (a, b) == (Approx::Under, Approx::Over) {
            prop_assert_eq!(t.infer(&NodeKind::Union { of: vec![x, y] }, m).0, Approx::None);
        }
    }
}

#[test]
fn union_of_tubes_under_disturbance_is_under() {
    let (mut t, _) = lower(&scenario(f(FormulaKind::True)));
    t.models[0].model.disturbances.push(crate::model::BoundedVar {
        name: "w".into(),
        dimension: crate::model::Dimension::SPEED,
        unit: "m/s".into(),
        lo: -0.1,
        hi: 0.1,
    });
    let x = fake(&mut t, Approx::Exact, true);
    let y = fake(&mut t, Approx::Exact, true);
    assert_eq!(t.infer(&NodeKind::Union { of: vec![x, y] }, ModelId(0)).0, Approx::Under);
}
