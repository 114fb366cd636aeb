//! The spanned abstract syntax tree of one `.isl` file.
//!
//! Every node carries the byte [`Span`] of the source text it was parsed from. The AST is
//! untyped: names are strings and quantities keep the unit the user wrote; the checker
//! (`check/`) resolves names, converts units and produces the typed HIR.

use crate::source::Span;

/// A name as written, with its span.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

/// A unit as written (`km/h`, `m/s^2`); the checker interprets it.
#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    pub text: String,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct File {
    pub items: Vec<Item>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    Use(UseDecl),
    Model(ModelDecl),
    Grid(GridDecl),
    Horizon(HorizonDecl),
    Const(ConstDecl),
    Set(SetDecl),
    Vehicle(VehicleDecl),
    Priority(PriorityDecl),
    Clearance(ClearanceDecl),
}

impl Item {
    pub fn span(&self) -> Span {
        match self {
            Item::Use(x) => x.span,
            Item::Model(x) => x.span,
            Item::Grid(x) => x.span,
            Item::Horizon(x) => x.span,
            Item::Const(x) => x.span,
            Item::Set(x) => x.span,
            Item::Vehicle(x) => x.span,
            Item::Priority(x) => x.span,
            Item::Clearance(x) => x.span,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum UseTarget {
    /// `use std::models::bicycle5d;`
    Module(Vec<Ident>),
    /// `use "lanes.isl";` (relative to the including file)
    File(String),
}

#[derive(Clone, Debug, PartialEq)]
pub struct UseDecl {
    pub target: UseTarget,
    /// Span of the path or string.
    pub target_span: Span,
    pub span: Span,
}

/// A type annotation: a dimension name (`length`) with optional display unit, or a unit (`m/s`).
#[derive(Clone, Debug, PartialEq)]
pub enum TypeKind {
    Dimension(Ident, Option<Unit>),
    Unit(Unit),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Type {
    pub kind: TypeKind,
    pub span: Span,
}

/// `name: type = default` (model and set parameters).
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: Ident,
    pub ty: Type,
    pub default: Option<Expr>,
    /// `, > 0`: bounds every value of the parameter must satisfy (defaults and arguments).
    pub bounds: Vec<ParamBound>,
    pub span: Span,
}

/// One bound `op value` of a parameter (`> 0`, `<= 10 m`).
#[derive(Clone, Debug, PartialEq)]
pub struct ParamBound {
    pub op: CmpOp,
    pub value: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ModelDecl {
    pub name: Ident,
    pub params: Vec<Param>,
    pub states: Vec<StateDecl>,
    pub inputs: Vec<BoundedDecl>,
    pub disturbances: Vec<BoundedDecl>,
    pub equations: Vec<Equation>,
    pub positions: Vec<PositionDecl>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct StateDecl {
    pub name: Ident,
    pub ty: Type,
    pub periodic: Option<Span>,
    pub span: Span,
}

/// An input or disturbance with its bounds.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundedDecl {
    pub name: Ident,
    pub ty: Type,
    pub bounds: Interval,
    pub span: Span,
}

/// `x' = rhs;`
#[derive(Clone, Debug, PartialEq)]
pub struct Equation {
    pub state: Ident,
    pub rhs: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PositionDecl {
    pub x: Ident,
    pub y: Ident,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct GridDecl {
    pub model: Ident,
    pub axes: Vec<GridAxisDecl>,
    pub span: Span,
}

/// `x: [-1.2, 1.2] m / 31;`
#[derive(Clone, Debug, PartialEq)]
pub struct GridAxisDecl {
    pub name: Ident,
    pub bounds: Interval,
    /// The node count as written (parsed by the checker, which reports overflow).
    pub count: String,
    pub count_span: Span,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct HorizonDecl {
    pub horizon: Expr,
    pub step: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ConstDecl {
    pub name: Ident,
    pub value: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SetDecl {
    pub name: Ident,
    pub params: Vec<Param>,
    pub body: Logic,
    pub span: Span,
}

/// A call argument, positional or named (`wheelbase = 0.32 m`).
#[derive(Clone, Debug, PartialEq)]
pub struct Arg {
    pub name: Option<Ident>,
    pub value: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct VehicleDecl {
    pub name: Ident,
    pub model: Ident,
    pub args: Vec<Arg>,
    pub entries: Vec<Endpoint>,
    pub exits: Vec<Endpoint>,
    pub specs: Vec<Logic>,
    /// `footprint radius R;` (at most one is allowed; the checker says so).
    pub footprints: Vec<Footprint>,
    pub span: Span,
}

/// `footprint radius 0.25 m;`: a disc of this radius around the vehicle's reference point
/// covers its body, whatever its heading.
#[derive(Clone, Debug, PartialEq)]
pub struct Footprint {
    pub radius: Expr,
    pub span: Span,
}

/// `entry SET depart WINDOW;` or `exit SET arrive WINDOW;`
#[derive(Clone, Debug, PartialEq)]
pub struct Endpoint {
    pub set: Logic,
    pub window: Option<WindowDecl>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum WindowKind {
    /// `within 2.2 s of earliest (min 5 samples)`
    WithinEarliest { width: Expr, min_samples: Option<(String, Span)> },
    /// `in [0 s, 2 s]`
    Explicit(Interval),
}

#[derive(Clone, Debug, PartialEq)]
pub struct WindowDecl {
    pub kind: WindowKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct PriorityDecl {
    pub order: Vec<Ident>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ClearanceDecl {
    pub value: Expr,
    pub span: Span,
}

// ---- arithmetic ---------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArithOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

impl ArithOp {
    pub fn symbol(self) -> &'static str {
        match self {
            ArithOp::Add => "+",
            ArithOp::Sub => "-",
            ArithOp::Mul => "*",
            ArithOp::Div => "/",
            ArithOp::Pow => "^",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// A number (or `pi`) with an optional unit.
    Quantity {
        value: f64,
        unit: Option<Unit>,
    },
    Name(Ident),
    Call {
        func: Ident,
        args: Vec<Expr>,
    },
    Neg(Box<Expr>),
    Binary(ArithOp, Box<Expr>, Box<Expr>),
    /// `(expr) unit`: a parenthesised expression scaled by a unit (`(pi / 5) rad`).
    WithUnit(Box<Expr>, Unit),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

/// `[lo, hi]` (either end may be open) with an optional unit applying to unit-less ends.
#[derive(Clone, Debug, PartialEq)]
pub struct Interval {
    pub lo: Expr,
    pub hi: Expr,
    pub lo_open: bool,
    pub hi_open: bool,
    pub unit: Option<Unit>,
    pub span: Span,
}

// ---- sets and formulas --------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CmpOp {
    Le,
    Lt,
    Ge,
    Gt,
}

/// A point `(a, b)` with an optional unit for unit-less coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub coords: Vec<Expr>,
    pub unit: Option<Unit>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Box(Vec<Interval>),
    Ball { center: Point, radius: Expr },
    Polygon(Vec<Point>),
}

/// A time bound `[a, b]` on a temporal operator.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeBound {
    pub lo: Expr,
    pub hi: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum LogicKind {
    /// `a <= b` or the chain `a <= b <= c`.
    Compare {
        first: Expr,
        rest: Vec<(CmpOp, Expr)>,
    },
    /// `expr in [lo, hi]`
    In {
        expr: Expr,
        interval: Interval,
    },
    /// `(x, y) in box(...) / ball(...) / polygon(...)`
    TupleIn {
        vars: Vec<Ident>,
        shape: Shape,
        shape_span: Span,
    },
    /// A (possibly parameterised) named set.
    SetRef {
        name: Ident,
        args: Vec<Arg>,
    },
    /// `conflict(higher)` (vehicles empty, `higher` true) or `conflict(V1, V2)`.
    Conflict {
        higher: bool,
        vehicles: Vec<Ident>,
    },
    Bool(bool),
    Not(Box<Logic>),
    And(Box<Logic>, Box<Logic>),
    Or(Box<Logic>, Box<Logic>),
    Minus(Box<Logic>, Box<Logic>),
    Implies(Box<Logic>, Box<Logic>),
    Until(Box<Logic>, Box<Logic>, Option<TimeBound>),
    Eventually(Box<Logic>, Option<TimeBound>),
    Always(Box<Logic>, Option<TimeBound>),
}

/// A set expression or temporal formula (one syntax; the checker decides which is allowed).
#[derive(Clone, Debug, PartialEq)]
pub struct Logic {
    pub kind: LogicKind,
    pub span: Span,
    /// Span of the operator token for operator nodes (for carets); equals `span` otherwise.
    pub op_span: Span,
}
