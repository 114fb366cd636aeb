//! Test helpers: build `Hir` values programmatically (the paper's reference scenario and
//! small variants), independent of the front end.

use crate::check::hir::*;
use crate::model::*;
use crate::source::{SourceId, Span};
use std::f64::consts::PI;

/// Hands out distinct fake spans in source 0.
pub struct Spans(u32);

impl Spans {
    pub fn new() -> Spans {
        Spans(0)
    }

    pub fn next(&mut self) -> Span {
        self.0 += 10;
        Span { source: SourceId(0), start: self.0, end: self.0 + 5 }
    }
}

pub fn bicycle(wheelbase: f64) -> Model {
    let c = Expr::Const;
    let st = |name: &str, dimension, unit: &str, period| StateVar {
        name: name.into(),
        dimension,
        unit: unit.into(),
        period,
    };
    let zero = || c(0.0);
    let v = || Expr::State(4);
    Model {
        name: "bicycle5d".into(),
        params: vec![("wheelbase".into(), wheelbase)],
        states: vec![
            st("x", Dimension::LENGTH, "m", None),
            st("y", Dimension::LENGTH, "m", None),
            st("theta", Dimension::ANGLE, "rad", Some(2.0 * PI)),
            st("delta", Dimension::ANGLE, "rad", None),
            st("v", Dimension::SPEED, "m/s", None),
        ],
        inputs: vec![
            BoundedVar {
                name: "s".into(),
                dimension: Dimension::ANGULAR_RATE,
                unit: "rad/s".into(),
                lo: -PI,
                hi: PI,
            },
            BoundedVar {
                name: "a".into(),
                dimension: Dimension::ACCELERATION,
                unit: "m/s^2".into(),
                lo: -0.5,
                hi: 0.5,
            },
        ],
        disturbances: vec![],
        dynamics: AffineDynamics {
            f: vec![
                Expr::Binary(
                    BinaryOp::Mul,
                    Box::new(v()),
                    Box::new(Expr::Unary(UnaryOp::Cos, Box::new(Expr::State(2)))),
                ),
                Expr::Binary(
                    BinaryOp::Mul,
                    Box::new(v()),
                    Box::new(Expr::Unary(UnaryOp::Sin, Box::new(Expr::State(2)))),
                ),
                Expr::Binary(
                    BinaryOp::Div,
                    Box::new(Expr::Binary(
                        BinaryOp::Mul,
                        Box::new(v()),
                        Box::new(Expr::Unary(UnaryOp::Tan, Box::new(Expr::State(3)))),
                    )),
                    Box::new(c(wheelbase)),
                ),
                zero(),
                zero(),
            ],
            g: vec![
                vec![zero(), zero()],
                vec![zero(), zero()],
                vec![zero(), zero()],
                vec![c(1.0), zero()],
                vec![zero(), c(1.0)],
            ],
            h: vec![vec![]; 5],
        },
        position: Some([0, 1]),
    }
}

pub fn grid() -> GridSpec {
    let ax = |lo, hi, n, periodic| GridAxis { lo, hi, n, periodic };
    GridSpec {
        axes: vec![
            ax(-1.2, 1.2, 31, false),
            ax(-1.2, 1.2, 31, false),
            ax(-PI, PI, 31, true),
            ax(-PI / 5.0, PI / 5.0, 7, false),
            ax(0.0, 1.0, 11, false),
        ],
    }
}

fn xy_box(x: [f64; 2], y: [f64; 2]) -> SetExpr {
    SetExpr::Box { axes: vec![0, 1], lo: vec![x[0], y[0]], hi: vec![x[1], y[1]] }
}

fn heading(lo: f64, hi: f64) -> SetExpr {
    SetExpr::AngleInterval { axis: 2, lo, hi }
}

fn speed(lo: f64) -> SetExpr {
    SetExpr::Interval { axis: 4, lo, hi: f64::INFINITY }
}

/// Formula constructors with fresh spans.
pub struct F<'a>(pub &'a mut Spans);

impl F<'_> {
    fn mk(&mut self, kind: FormulaKind) -> Formula {
        Formula { kind, span: self.0.next() }
    }
    pub fn mk_true(&mut self) -> Formula {
        self.mk(FormulaKind::True)
    }
    pub fn mk_false(&mut self) -> Formula {
        self.mk(FormulaKind::False)
    }
    pub fn atom(&mut self, s: u32) -> Formula {
        self.mk(FormulaKind::Atom(SetId(s)))
    }
    pub fn conflict(&mut self, vs: &[u32]) -> Formula {
        self.mk(FormulaKind::Conflict(vs.iter().map(|&v| VehicleId(v)).collect()))
    }
    pub fn not(&mut self, a: Formula) -> Formula {
        self.mk(FormulaKind::Not(Box::new(a)))
    }
    pub fn and(&mut self, xs: Vec<Formula>) -> Formula {
        self.mk(FormulaKind::And(xs))
    }
    pub fn or(&mut self, xs: Vec<Formula>) -> Formula {
        self.mk(FormulaKind::Or(xs))
    }
    pub fn ev(&mut self, a: Formula) -> Formula {
        self.mk(FormulaKind::Eventually(Box::new(a), None))
    }
    pub fn always(&mut self, a: Formula) -> Formula {
        self.mk(FormulaKind::Always(Box::new(a), None))
    }
    pub fn until(&mut self, a: Formula, b: Formula) -> Formula {
        self.mk(FormulaKind::Until(Box::new(a), Box::new(b), None))
    }
}

/// The paper's T-intersection (`examples/t_intersection.isl`; `docs/src/semantics.md`, "The
/// reference scenario"): three bicycles, priority V1 > V2 > V3, each
/// `◇exit ∧ □(lane ∨ lane ∨ crossing) ∧ □¬conflict(higher)` (V1 without the conflict term).
/// With `goal_is_exit = false`, every goal is a separate set `goalN`: the exit's box at a
/// speed of at least 0.5 m/s, which is not the declared exit.
pub fn reference_hir_with(goal_is_exit: bool) -> Hir {
    let mut sp = Spans::new();
    let model = ModelDef {
        model: bicycle(0.32),
        grid: grid(),
        span: sp.next(),
        grid_span: sp.next(),
        // Labels only: no span of its own, so the other nodes' spans stay as snapshotted.
        grid_head: crate::source::Span::new(crate::source::SourceId(0), 0, 0),
        equations: vec![],
    };
    let north = || heading(PI / 2.0 - PI / 5.0, PI / 2.0 + PI / 5.0);
    let south = || heading(-PI / 2.0 - PI / 5.0, -PI / 2.0 + PI / 5.0);
    let east = || heading(-PI / 5.0, PI / 5.0);
    let west = || heading(4.0 * PI / 5.0, -4.0 * PI / 5.0);
    let inf = f64::INFINITY;
    let west_arm = || xy_box([-inf, 0.0], [0.2, 1.1]);
    let east_arm = || xy_box([0.0, inf], [0.2, 1.1]);
    let south_arm = || xy_box([-0.5, 0.5], [-inf, 0.5]);
    let lane =
        |arm: SetExpr, side: SetExpr, dir: SetExpr| SetExpr::Intersection(vec![arm, side, dir, speed(0.4)]);
    let y_hi = || SetExpr::Interval { axis: 1, lo: 0.6, hi: inf };
    let y_lo = || SetExpr::Interval { axis: 1, lo: -inf, hi: 0.6 };
    let x_hi = || SetExpr::Interval { axis: 0, lo: 0.0, hi: inf };
    let x_lo = || SetExpr::Interval { axis: 0, lo: -inf, hi: 0.0 };
    let exprs: Vec<(&str, SetExpr)> = vec![
        ("entry1", xy_box([-1.0, -0.7], [0.2, 0.5])),  // 0
        ("entry2", xy_box([0.0, 0.5], [-1.2, -0.7])),  // 1
        ("entry3", xy_box([0.7, 1.1], [0.6, 1.0])),    // 2
        ("exit1", xy_box([-1.0, -0.7], [0.7, 1.0])),   // 3
        ("exit2", xy_box([-0.4, -0.1], [-1.0, -0.7])), // 4
        ("exit3", xy_box([0.7, 1.0], [0.2, 0.5])),     // 5
        ("crossing", SetExpr::Intersection(vec![xy_box([-0.5, 0.5], [0.2, 1.1]), speed(0.7)])), // 6
        ("lane(east, west)", lane(east_arm(), y_hi(), west())), // 7
        ("lane(south, south)", lane(south_arm(), x_lo(), south())), // 8
        ("lane(south, north)", lane(south_arm(), x_hi(), north())), // 9
        ("lane(west, west)", lane(west_arm(), y_hi(), west())), // 10
        ("lane(west, east)", lane(west_arm(), y_lo(), east())), // 11
        ("lane(east, east)", lane(east_arm(), y_lo(), east())), // 12
        ("goal1", SetExpr::Intersection(vec![xy_box([-1.0, -0.7], [0.7, 1.0]), speed(0.5)])), // 13
        ("goal2", SetExpr::Intersection(vec![xy_box([-0.4, -0.1], [-1.0, -0.7]), speed(0.5)])), // 14
        ("goal3", SetExpr::Intersection(vec![xy_box([0.7, 1.0], [0.2, 0.5]), speed(0.5)])), // 15
    ];
    let sets: Vec<SetDef> = exprs
        .into_iter()
        .map(|(name, expr)| SetDef { name: name.into(), model: ModelId(0), expr, span: sp.next() })
        .collect();
    // (name, entry, exit, goal-if-not-exit, lanes, higher)
    type Spec<'a> = (&'a str, u32, u32, u32, [u32; 2], &'a [u32]);
    let specs: [Spec; 3] =
        [("V1", 2, 4, 14, [7, 8], &[]), ("V2", 1, 3, 13, [9, 10], &[0]), ("V3", 0, 5, 15, [11, 12], &[0, 1])];
    let mut vehicles = Vec::new();
    for (name, entry, exit, goal, lanes, higher) in specs {
        let mut f = F(&mut sp);
        let g = f.atom(if goal_is_exit { exit } else { goal });
        let ev = f.ev(g);
        let rules = vec![f.atom(lanes[0]), f.atom(lanes[1]), f.atom(6)];
        let c = f.or(rules);
        let alw = f.always(c);
        let mut conj = vec![ev, alw];
        if !higher.is_empty() {
            let d = f.conflict(higher);
            let nd = f.not(d);
            conj.push(f.always(nd));
        }
        let spec = f.and(conj);
        let window = Window::WithinEarliest { width: 2.2, min_samples: 5 };
        vehicles.push(Vehicle {
            name: name.into(),
            model: ModelId(0),
            entry: SetId(entry),
            departure: window,
            exit: SetId(exit),
            arrival: window,
            spec,
            footprint: 0.0,
            span: sp.next(),
            model_span: crate::source::Span::new(crate::source::SourceId(0), 0, 0),
        });
    }
    Hir {
        models: vec![model],
        sets,
        vehicles,
        priority: vec![VehicleId(0), VehicleId(1), VehicleId(2)],
        clearance: 0.1,
        time: TimeSpec { horizon: 10.0, step: 0.2 },
        priority_span: sp.next(),
    }
}

pub fn reference_hir() -> Hir {
    reference_hir_with(true)
}

/// A one-vehicle scenario over the reference model whose specification is `spec`, built from
/// the reference sets (ids as in [`reference_hir_with`]); the vehicle is V1 with exit `exit2`.
pub fn single(spec: impl FnOnce(&mut F) -> Formula) -> Hir {
    let mut hir = reference_hir();
    let mut sp = Spans(10_000);
    let mut f = F(&mut sp);
    hir.vehicles.truncate(1);
    hir.vehicles[0].spec = spec(&mut f);
    hir.priority = vec![VehicleId(0)];
    hir
}
