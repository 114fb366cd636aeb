//! Model builders shared by the HJ integration tests.
#![allow(dead_code)]

use islc::model::{
    AffineDynamics, BinaryOp, BoundedVar, Dimension, Expr, GridAxis, GridSpec, Model, StateVar, UnaryOp,
};

pub fn c(x: f64) -> Expr {
    Expr::Const(x)
}
pub fn s(i: usize) -> Expr {
    Expr::State(i)
}
pub fn bin(op: BinaryOp, a: Expr, b: Expr) -> Expr {
    Expr::Binary(op, Box::new(a), Box::new(b))
}
pub fn un(op: UnaryOp, a: Expr) -> Expr {
    Expr::Unary(op, Box::new(a))
}

pub fn var(name: &str, lo: f64, hi: f64) -> BoundedVar {
    BoundedVar { name: name.into(), dimension: Dimension::NONE, unit: String::new(), lo, hi }
}

pub fn model(
    periods: &[Option<f64>],
    inputs: Vec<BoundedVar>,
    disturbances: Vec<BoundedVar>,
    f: Vec<Expr>,
    g: Vec<Vec<Expr>>,
    h: Vec<Vec<Expr>>,
) -> Model {
    Model {
        name: "test".into(),
        params: vec![],
        states: periods
            .iter()
            .enumerate()
            .map(|(i, p)| StateVar {
                name: format!("z{i}"),
                dimension: Dimension::NONE,
                unit: String::new(),
                period: *p,
            })
            .collect(),
        inputs,
        disturbances,
        dynamics: AffineDynamics { f, g, h },
        position: None,
    }
}

pub fn axis(lo: f64, hi: f64, n: usize, periodic: bool) -> GridAxis {
    GridAxis { lo, hi, n, periodic }
}

/// The 5-D kinematic bicycle of the reference scenario.
pub fn bicycle() -> Model {
    use std::f64::consts::PI;
    let tau = Some(2.0 * PI);
    model(
        &[None, None, tau, None, None],
        vec![var("s", -PI, PI), var("a", -0.5, 0.5)],
        vec![],
        vec![
            bin(BinaryOp::Mul, s(4), un(UnaryOp::Cos, s(2))),
            bin(BinaryOp::Mul, s(4), un(UnaryOp::Sin, s(2))),
            bin(BinaryOp::Div, bin(BinaryOp::Mul, s(4), un(UnaryOp::Tan, s(3))), c(0.32)),
            c(0.0),
            c(0.0),
        ],
        vec![
            vec![c(0.0), c(0.0)],
            vec![c(0.0), c(0.0)],
            vec![c(0.0), c(0.0)],
            vec![c(1.0), c(0.0)],
            vec![c(0.0), c(1.0)],
        ],
        vec![vec![]; 5],
    )
}

pub fn bicycle_grid(nxy: usize, nth: usize, nde: usize, nv: usize) -> GridSpec {
    use std::f64::consts::PI;
    GridSpec {
        axes: vec![
            axis(-1.2, 1.2, nxy, false),
            axis(-1.2, 1.2, nxy, false),
            axis(-PI, PI, nth, true),
            axis(-PI / 5.0, PI / 5.0, nde, false),
            axis(0.0, 1.0, nv, false),
        ],
    }
}

/// The 3-D Dubins car of the reference fixtures: u in [-1, 0.8], w in [-0.25, 0.25].
pub fn dubins() -> Model {
    model(
        &[None, None, Some(2.0 * std::f64::consts::PI)],
        vec![var("u", -1.0, 0.8)],
        vec![var("w", -0.25, 0.25)],
        vec![un(UnaryOp::Cos, s(2)), un(UnaryOp::Sin, s(2)), c(0.0)],
        vec![vec![c(0.0)], vec![c(0.0)], vec![c(1.0)]],
        vec![vec![c(0.0)], vec![c(0.0)], vec![c(1.0)]],
    )
}

/// The reach-avoid problem `R(l; g)` with a fixed target and constraint, from `l` at the horizon.
pub fn reach_avoid<'a, T>(l: &'a ndarray::ArrayD<T>, g: &'a ndarray::ArrayD<T>) -> islc::hj::Problem<'a, T> {
    islc::hj::Problem::ReachAvoid {
        target: islc::hj::TimeField::Constant(l.view()),
        constraint: islc::hj::TimeField::Constant(g.view()),
        terminal: None,
    }
}

pub fn iv(axis: usize, lo: f64, hi: f64) -> islc::model::SetExpr {
    islc::model::SetExpr::Interval { axis, lo, hi }
}

/// The V1 road rules of `examples/t_intersection.isl` (x = 0, y = 1, θ = 2, v = 4).
pub fn v1_rules() -> islc::model::SetExpr {
    use islc::model::SetExpr;
    use std::f64::consts::PI;
    let west = SetExpr::AngleInterval { axis: 2, lo: 4.0 * PI / 5.0, hi: -4.0 * PI / 5.0 };
    let south = SetExpr::AngleInterval { axis: 2, lo: -PI / 2.0 - PI / 5.0, hi: -PI / 2.0 + PI / 5.0 };
    let inf = f64::INFINITY;
    let east_westbound = SetExpr::Intersection(vec![iv(0, 0.0, inf), iv(1, 0.6, 1.1), iv(4, 0.4, inf), west]);
    let stem_southbound =
        SetExpr::Intersection(vec![iv(0, -0.5, 0.0), iv(1, -inf, 0.5), iv(4, 0.4, inf), south]);
    let crossing = SetExpr::Intersection(vec![iv(0, -0.5, 0.5), iv(1, 0.2, 1.1), iv(4, 0.7, inf)]);
    SetExpr::Union(vec![east_westbound, stem_southbound, crossing])
}

/// The V1 offline problem of the reference scenario on `grid`: the target box exit2 and the
/// road rules as the constraint (`g > 0` where a rule is broken), as `benches/offline.rs` solves.
pub fn v1_surfaces<T: islc::hj::Real>(grid: &islc::hj::Grid) -> (ndarray::ArrayD<T>, ndarray::ArrayD<T>) {
    use islc::model::SetExpr;
    let target = SetExpr::Box { axes: vec![0, 1], lo: vec![-0.4, -1.0], hi: vec![-0.1, -0.7] };
    let l = islc::hj::surface::evaluate(&target, grid).expect("target");
    let g = islc::hj::surface::evaluate(&v1_rules(), grid).expect("constraint");
    (l, g)
}
