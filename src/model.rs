//! The checked, unit-free semantic core shared by every stage after the checker.
//!
//! The checker (`check/`) turns source text into these types; the TLT (`tlt/`), the optimizer
//! (`opt/`) and the HJ runtime (`hj/`) consume them. Everything here is in SI base units
//! (metres, seconds, radians): units and dimensions exist only in the front end, which converts
//! `50 km/h` to `13.888… m/s` and `144 deg` to radians before building these values.
//!
//! All types derive `Serialize` so that the optimizer can compute stable content hashes
//! (`serde_json` writes f64 deterministically) for the offline cache.

use serde::{Deserialize, Serialize};

/// Physical dimension as exponents of (length, time, angle). Angle is kept as its own
/// dimension (unlike SI) so that `theta <= 3 m` is caught.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct Dimension {
    pub length: i8,
    pub time: i8,
    pub angle: i8,
}

impl Dimension {
    pub const NONE: Dimension = Dimension { length: 0, time: 0, angle: 0 };
    pub const LENGTH: Dimension = Dimension { length: 1, time: 0, angle: 0 };
    pub const TIME: Dimension = Dimension { length: 0, time: 1, angle: 0 };
    pub const ANGLE: Dimension = Dimension { length: 0, time: 0, angle: 1 };
    pub const SPEED: Dimension = Dimension { length: 1, time: -1, angle: 0 };
    pub const ACCELERATION: Dimension = Dimension { length: 1, time: -2, angle: 0 };
    pub const ANGULAR_RATE: Dimension = Dimension { length: 0, time: -1, angle: 1 };

    #[allow(clippy::should_implement_trait)]
    pub fn mul(self, o: Dimension) -> Dimension {
        Dimension { length: self.length + o.length, time: self.time + o.time, angle: self.angle + o.angle }
    }

    #[allow(clippy::should_implement_trait)]
    pub fn div(self, o: Dimension) -> Dimension {
        Dimension { length: self.length - o.length, time: self.time - o.time, angle: self.angle - o.angle }
    }

    pub fn powi(self, n: i8) -> Dimension {
        Dimension { length: self.length * n, time: self.time * n, angle: self.angle * n }
    }

    /// The time derivative's dimension (`x'` of a length is a speed).
    pub fn per_time(self) -> Dimension {
        self.div(Dimension::TIME)
    }

    /// A human name: "length", "speed", "angle", or the SI form `m^2/s`.
    pub fn describe(self) -> String {
        match self {
            Dimension::NONE => "dimensionless".into(),
            Dimension::LENGTH => "length".into(),
            Dimension::TIME => "time".into(),
            Dimension::ANGLE => "angle".into(),
            Dimension::SPEED => "speed".into(),
            Dimension::ACCELERATION => "acceleration".into(),
            Dimension::ANGULAR_RATE => "angular rate".into(),
            d => d.si_unit(),
        }
    }

    /// The SI base unit of this dimension, e.g. `m/s^2`, `rad/s`, `1`.
    pub fn si_unit(self) -> String {
        let mut num = Vec::new();
        let mut den = Vec::new();
        for (sym, e) in [("m", self.length), ("rad", self.angle), ("s", self.time)] {
            let part = |e: i8| if e == 1 { sym.to_string() } else { format!("{sym}^{e}") };
            if e > 0 {
                num.push(part(e));
            } else if e < 0 {
                den.push(part(-e));
            }
        }
        let num = if num.is_empty() { "1".to_string() } else { num.join("*") };
        if den.is_empty() { num } else { format!("{num}/{}", den.join("*")) }
    }
}

/// A scalar expression over one model's state vector. Parameters are already folded to
/// constants; inputs and disturbances never appear (the dynamics are stored split into
/// `f + G u + H w`, see [`AffineDynamics`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Expr {
    Const(f64),
    /// The state variable with this index (axis order of the model).
    State(usize),
    Unary(UnaryOp, Box<Expr>),
    Binary(BinaryOp, Box<Expr>, Box<Expr>),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum UnaryOp {
    Neg,
    Sin,
    Cos,
    Tan,
    Exp,
    Ln,
    Sqrt,
    Abs,
    Atan,
    Tanh,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    /// `a ^ b`; the checker only allows a constant exponent.
    Pow,
    Min,
    Max,
    Atan2,
}

impl Expr {
    /// Evaluate at a state `z` (one entry per state variable, SI units).
    pub fn eval(&self, z: &[f64]) -> f64 {
        match self {
            Expr::Const(c) => *c,
            Expr::State(i) => z[*i],
            Expr::Unary(op, a) => {
                let a = a.eval(z);
                match op {
                    UnaryOp::Neg => -a,
                    UnaryOp::Sin => a.sin(),
                    UnaryOp::Cos => a.cos(),
                    UnaryOp::Tan => a.tan(),
                    UnaryOp::Exp => a.exp(),
                    UnaryOp::Ln => a.ln(),
                    UnaryOp::Sqrt => a.sqrt(),
                    UnaryOp::Abs => a.abs(),
                    UnaryOp::Atan => a.atan(),
                    UnaryOp::Tanh => a.tanh(),
                }
            }
            Expr::Binary(op, a, b) => {
                let (a, b) = (a.eval(z), b.eval(z));
                match op {
                    BinaryOp::Add => a + b,
                    BinaryOp::Sub => a - b,
                    BinaryOp::Mul => a * b,
                    BinaryOp::Div => a / b,
                    BinaryOp::Pow => a.powf(b),
                    BinaryOp::Min => a.min(b),
                    BinaryOp::Max => a.max(b),
                    BinaryOp::Atan2 => a.atan2(b),
                }
            }
        }
    }

    /// Why the expression is not finite at `z`: the innermost operation whose operands are
    /// finite but whose result is not (`"a division by zero"`, …). `None` when it is finite.
    pub fn non_finite_cause(&self, z: &[f64]) -> Option<String> {
        if self.eval(z).is_finite() {
            return None;
        }
        let operands: Vec<&Expr> = match self {
            Expr::Const(_) | Expr::State(_) => vec![],
            Expr::Unary(_, a) => vec![a],
            Expr::Binary(_, a, b) => vec![a, b],
        };
        if let Some(c) = operands.iter().find_map(|e| e.non_finite_cause(z)) {
            return Some(c);
        }
        let vals: Vec<f64> = operands.iter().map(|e| e.eval(z)).collect();
        Some(match self {
            Expr::Const(c) => format!("the constant {c}"),
            Expr::State(i) => format!("state {i} is {}", z.get(*i).copied().unwrap_or(f64::NAN)),
            Expr::Binary(BinaryOp::Div, ..) if vals[1] == 0.0 => "a division by zero".into(),
            Expr::Unary(UnaryOp::Ln, _) => format!("the logarithm of {}", vals[0]),
            Expr::Unary(UnaryOp::Sqrt, _) => format!("the square root of {}", vals[0]),
            Expr::Binary(BinaryOp::Pow, ..) if vals[0] == 0.0 => format!("0 raised to the power {}", vals[1]),
            Expr::Binary(BinaryOp::Pow, ..) if vals[0] < 0.0 => {
                format!("the negative number {} raised to the power {}", vals[0], vals[1])
            }
            Expr::Binary(BinaryOp::Mul, ..) => "a product that overflows".into(),
            _ => "an overflow".into(),
        })
    }

    /// `Some(c)` when the expression does not depend on the state.
    pub fn as_const(&self) -> Option<f64> {
        if self.depends_on_state() { None } else { Some(self.eval(&[])) }
    }

    pub fn depends_on_state(&self) -> bool {
        match self {
            Expr::Const(_) => false,
            Expr::State(_) => true,
            Expr::Unary(_, a) => a.depends_on_state(),
            Expr::Binary(_, a, b) => a.depends_on_state() || b.depends_on_state(),
        }
    }

    /// Indices of the state variables this expression reads, sorted and deduplicated.
    pub fn states(&self) -> Vec<usize> {
        fn walk(e: &Expr, out: &mut Vec<usize>) {
            match e {
                Expr::Const(_) => {}
                Expr::State(i) => out.push(*i),
                Expr::Unary(_, a) => walk(a, out),
                Expr::Binary(_, a, b) => {
                    walk(a, out);
                    walk(b, out)
                }
            }
        }
        let mut out = Vec::new();
        walk(self, &mut out);
        out.sort_unstable();
        out.dedup();
        out
    }
}

/// A state variable of a model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateVar {
    pub name: String,
    pub dimension: Dimension,
    /// The unit the user wrote for display (values are still SI), e.g. `"m"`, `"rad"`.
    pub unit: String,
    /// Periodic with this period (in SI units), e.g. `2π` for a heading.
    pub period: Option<f64>,
}

/// An input or disturbance with box bounds `lo ≤ u ≤ hi` (SI units).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundedVar {
    pub name: String,
    pub dimension: Dimension,
    pub unit: String,
    pub lo: f64,
    pub hi: f64,
}

/// Control- and disturbance-affine dynamics `ż = f(z) + G(z) u + H(z) w`.
///
/// `f[i]` is the drift of state `i`; `g[i][j]` the coefficient of input `j` in `ż_i`;
/// `h[i][k]` the coefficient of disturbance `k`. Zero entries are `Expr::Const(0.0)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AffineDynamics {
    pub f: Vec<Expr>,
    pub g: Vec<Vec<Expr>>,
    pub h: Vec<Vec<Expr>>,
}

/// A concrete model: a `model` declaration with every parameter bound to a value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// The declared name, e.g. `bicycle5d`.
    pub name: String,
    /// Parameter bindings after defaults, in declaration order (SI units), e.g. `wheelbase = 0.32`.
    pub params: Vec<(String, f64)>,
    pub states: Vec<StateVar>,
    pub inputs: Vec<BoundedVar>,
    pub disturbances: Vec<BoundedVar>,
    pub dynamics: AffineDynamics,
    /// The two state axes that are the vehicle's position in the plane (for danger sets and
    /// plots), when the model declares them.
    pub position: Option<[usize; 2]>,
}

impl Model {
    pub fn dim(&self) -> usize {
        self.states.len()
    }

    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.states.iter().position(|s| s.name == name)
    }
}

/// One axis of a grid. A periodic axis has `n` nodes `lo + k (hi - lo)/n`, `k = 0..n` (the
/// endpoint `hi` is not a node, as in the reference solver); other axes have `n` nodes from
/// `lo` to `hi` inclusive.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridAxis {
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
    pub periodic: bool,
}

impl GridAxis {
    pub fn spacing(&self) -> f64 {
        if self.periodic {
            (self.hi - self.lo) / self.n as f64
        } else {
            (self.hi - self.lo) / (self.n as f64 - 1.0)
        }
    }

    /// Node coordinate `k`, computed in f64.
    pub fn coord(&self, k: usize) -> f64 {
        self.lo + k as f64 * self.spacing()
    }
}

/// The grid of one model's state space: one axis per state variable, in state order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridSpec {
    pub axes: Vec<GridAxis>,
}

impl GridSpec {
    pub fn num_nodes(&self) -> usize {
        self.axes.iter().map(|a| a.n).product()
    }

    pub fn shape(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.n).collect()
    }
}

/// The front error kept for a higher vehicle's corridor, in x–y cells (of the larger x–y
/// spacing): how far outside its corridor cells a position it can truly take may lie.
///
/// The level-set solver's numerical dissipation rounds the kinks of a value function, and a
/// kink near the zero level (a narrow lane's interior is only half a lane deep) moves the zero
/// level: a forward tube's front lags the true reachable set. Measured against the exact
/// reachable sets of family (d) (`tests/front_error.rs`: single integrators in lanes 2 to 8
/// cells wide, 10 to 80 cells along, output steps 0.05 to 0.2 s), the true positions lie up to
/// 2.0 cells outside the corridor cells (1.0–1.4 in lanes 4 cells wide or more, 2.0 in lanes 2
/// cells wide); the worst excursion of the bicycle controllers of `examples/four_way.isl` in
/// 2,000 joint simulations is 2.35 of its cells. 2.5 keeps a quarter above the worst measured
/// lag. It is a measured bound of this scheme on these families, not a proof (the guide's
/// guarantee chapter says so).
pub const FRONT_CELLS: f64 = 2.5;

/// The front error, in metres, of a vehicle solved on x–y spacings `spacing`: [`FRONT_CELLS`]
/// cells of the larger spacing (the `numerics` term of the margins).
pub fn front_error(spacing: [f64; 2]) -> f64 {
    FRONT_CELLS * spacing[0].max(spacing[1])
}

/// Horizon `[0, horizon]` sampled every `step`: `horizon / step + 1` output samples.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeSpec {
    pub horizon: f64,
    pub step: f64,
}

impl TimeSpec {
    pub fn num_samples(&self) -> usize {
        (self.horizon / self.step).round() as usize + 1
    }

    pub fn sample(&self, k: usize) -> f64 {
        k as f64 * self.step
    }
}

/// A set over one model's state space, in the form the runtime evaluates as an implicit surface
/// (a function `V` with `V ≤ 0` exactly on the set). Coordinates are SI. Box-like and interval
/// sets are closed; complements are therefore open, as in the level-set method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SetExpr {
    /// The empty set.
    Empty,
    /// The whole state space.
    Full,
    /// `lo ≤ z[axis] ≤ hi`; either bound may be infinite (`v >= 0.4` has `hi = +∞`).
    Interval {
        axis: usize,
        lo: f64,
        hi: f64,
    },
    /// Angles on a periodic axis from `lo` counter-clockwise to `hi`, wrapping through the
    /// period's seam when `lo > hi` (`theta in [144 deg, -144 deg]` is the westward heading).
    /// Both in `[-period/2, period/2]` after normalisation by the checker.
    AngleInterval {
        axis: usize,
        lo: f64,
        hi: f64,
    },
    /// `Σ coeffs[k].1 · z[coeffs[k].0] ≤ rhs`.
    HalfSpace {
        coeffs: Vec<(usize, f64)>,
        rhs: f64,
    },
    /// An axis-aligned box over some axes: `lo[k] ≤ z[axes[k]] ≤ hi[k]`.
    Box {
        axes: Vec<usize>,
        lo: Vec<f64>,
        hi: Vec<f64>,
    },
    /// A closed Euclidean ball in the sub-space of `axes`.
    Ball {
        axes: Vec<usize>,
        center: Vec<f64>,
        radius: f64,
    },
    /// A convex polygon in the plane of two axes, vertices counter-clockwise.
    Polygon {
        axes: [usize; 2],
        vertices: Vec<[f64; 2]>,
    },
    Union(Vec<SetExpr>),
    Intersection(Vec<SetExpr>),
    Complement(Box<SetExpr>),
}

impl SetExpr {
    /// Whether a state lies in the set (for tests and simulation; periodic axes must already be
    /// wrapped into the grid's range). `period(axis)` gives the period of a periodic axis.
    pub fn contains(&self, z: &[f64], period: &dyn Fn(usize) -> Option<f64>) -> bool {
        match self {
            SetExpr::Empty => false,
            SetExpr::Full => true,
            SetExpr::Interval { axis, lo, hi } => *lo <= z[*axis] && z[*axis] <= *hi,
            SetExpr::AngleInterval { axis, lo, hi } => {
                let p = period(*axis).unwrap_or(std::f64::consts::TAU);
                let wrap = |a: f64| a.rem_euclid(p);
                // Offset from lo, counter-clockwise, compared with the arc length.
                wrap(z[*axis] - lo) <= wrap(hi - lo) + 1e-12
            }
            SetExpr::HalfSpace { coeffs, rhs } => coeffs.iter().map(|(i, c)| c * z[*i]).sum::<f64>() <= *rhs,
            SetExpr::Box { axes, lo, hi } => {
                axes.iter().zip(lo.iter().zip(hi)).all(|(&i, (&l, &h))| l <= z[i] && z[i] <= h)
            }
            SetExpr::Ball { axes, center, radius } => {
                axes.iter().zip(center).map(|(&i, c)| (z[i] - c).powi(2)).sum::<f64>() <= radius * radius
            }
            SetExpr::Polygon { axes, vertices } => {
                let (px, py) = (z[axes[0]], z[axes[1]]);
                let n = vertices.len();
                (0..n).all(|k| {
                    let [ax, ay] = vertices[k];
                    let [bx, by] = vertices[(k + 1) % n];
                    (bx - ax) * (py - ay) - (by - ay) * (px - ax) >= 0.0
                })
            }
            SetExpr::Union(xs) => xs.iter().any(|s| s.contains(z, period)),
            SetExpr::Intersection(xs) => xs.iter().all(|s| s.contains(z, period)),
            SetExpr::Complement(s) => !s.contains(z, period),
        }
    }

    /// Indices of the state axes this set constrains, sorted and deduplicated.
    pub fn axes(&self) -> Vec<usize> {
        let mut out = Vec::new();
        self.collect_axes(&mut out);
        out.sort_unstable();
        out.dedup();
        out
    }

    fn collect_axes(&self, out: &mut Vec<usize>) {
        match self {
            SetExpr::Empty | SetExpr::Full => {}
            SetExpr::Interval { axis, .. } | SetExpr::AngleInterval { axis, .. } => out.push(*axis),
            SetExpr::HalfSpace { coeffs, .. } => out.extend(coeffs.iter().map(|c| c.0)),
            SetExpr::Box { axes, .. } | SetExpr::Ball { axes, .. } => out.extend(axes),
            SetExpr::Polygon { axes, .. } => out.extend(axes),
            SetExpr::Union(xs) | SetExpr::Intersection(xs) => xs.iter().for_each(|s| s.collect_axes(out)),
            SetExpr::Complement(s) => s.collect_axes(out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn angle_interval_wraps_through_the_seam() {
        let west = SetExpr::AngleInterval { axis: 0, lo: 0.8 * PI, hi: -0.8 * PI };
        let per = |_| Some(2.0 * PI);
        assert!(west.contains(&[PI - 0.01], &per));
        assert!(west.contains(&[-PI + 0.01], &per));
        assert!(!west.contains(&[0.0], &per));
        let east = SetExpr::AngleInterval { axis: 0, lo: -0.2 * PI, hi: 0.2 * PI };
        assert!(east.contains(&[0.0], &per));
        assert!(!east.contains(&[PI], &per));
    }

    #[test]
    fn non_finite_causes_name_the_innermost_failing_operation() {
        let x = || Box::new(Expr::State(0));
        let c = |v| Box::new(Expr::Const(v));
        let div = Expr::Binary(BinaryOp::Add, c(1.0), Box::new(Expr::Binary(BinaryOp::Div, c(2.0), x())));
        assert_eq!(div.non_finite_cause(&[0.0]).as_deref(), Some("a division by zero"));
        assert_eq!(div.non_finite_cause(&[0.5]), None);
        let ln = Expr::Binary(BinaryOp::Mul, c(3.0), Box::new(Expr::Unary(UnaryOp::Ln, x())));
        assert_eq!(ln.non_finite_cause(&[-1.0]).as_deref(), Some("the logarithm of -1"));
        assert_eq!(ln.non_finite_cause(&[0.0]).as_deref(), Some("the logarithm of 0"));
        let sqrt = Expr::Unary(UnaryOp::Sqrt, x());
        assert_eq!(sqrt.non_finite_cause(&[-4.0]).as_deref(), Some("the square root of -4"));
        let big = Expr::Binary(BinaryOp::Mul, x(), x());
        assert_eq!(big.non_finite_cause(&[1e200]).as_deref(), Some("a product that overflows"));
        // The innermost cause wins: ln(1/x) at 0 is the division, not the logarithm.
        let nested = Expr::Unary(UnaryOp::Ln, Box::new(Expr::Binary(BinaryOp::Div, c(1.0), x())));
        assert_eq!(nested.non_finite_cause(&[0.0]).as_deref(), Some("a division by zero"));
    }

    #[test]
    fn dimensions_print_si_units() {
        assert_eq!(Dimension::ACCELERATION.si_unit(), "m/s^2");
        assert_eq!(Dimension::ANGULAR_RATE.si_unit(), "rad/s");
        assert_eq!(Dimension::NONE.si_unit(), "1");
        assert_eq!(Dimension::SPEED.describe(), "speed");
    }

    #[test]
    fn periodic_axis_excludes_endpoint() {
        let a = GridAxis { lo: -PI, hi: PI, n: 31, periodic: true };
        assert!((a.coord(30) - (PI - 2.0 * PI / 31.0)).abs() < 1e-12);
        let b = GridAxis { lo: 0.0, hi: 1.0, n: 11, periodic: false };
        assert!((b.coord(10) - 1.0).abs() < 1e-12);
        assert!((b.coord(7) - 0.7).abs() < 1e-12);
    }
}
