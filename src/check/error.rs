//! Checker errors as data: every problem the checker finds is a [`CheckError`] fact (spans,
//! names, candidates, dimensions, values), and [`IntoDiagnostic`] below is the one place that
//! words them, as `syntax/error.rs` does for syntax errors. The checker's passes only decide
//! *what* is wrong; what the user reads is written here.
//!
//! "Did you mean" has one finder ([`suggest`]) and one wording ([`did_you_mean`]).
//!
//! The W01xx lints keep their own wording in [`super::lints`].

use super::expr::{describe, dim_unit};
use super::sets::fmt;
use super::units::example_unit;
use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};
use crate::model::Dimension;
use crate::source::Span;

/// The best did-you-mean candidate for `name`, if any is close enough.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<String> {
    let mut best: Option<(f64, &str)> = None;
    for c in candidates {
        if c == name {
            continue;
        }
        let d = strsim::damerau_levenshtein(&name.to_lowercase(), &c.to_lowercase());
        let limit = (name.chars().count().max(3) / 3).max(1);
        if d <= limit {
            let score = d as f64 - strsim::jaro_winkler(name, c) * 0.5;
            if best.is_none_or(|(b, _)| score < b) {
                best = Some((score, c));
            }
        }
    }
    best.map(|(_, c)| c.to_string())
}

/// The one wording of a suggestion.
pub fn did_you_mean(candidate: &str) -> String {
    format!("did you mean `{candidate}`?")
}

/// `d` with the did-you-mean help line, when there is a candidate.
fn with_suggestion(d: Diagnostic, suggestion: &Option<String>) -> Diagnostic {
    match suggestion {
        Some(s) => d.with_help(did_you_mean(s)),
        None => d,
    }
}

/// `a`, `b` as "`a`, `b`" (inside a pair of backticks the caller writes).
fn joined(names: &[String]) -> String {
    names.join("`, `")
}

/// A vehicle item that must appear exactly once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VehicleItem {
    Entry,
    Exit,
    Spec,
    Footprint,
}

impl VehicleItem {
    fn word(self) -> &'static str {
        match self {
            VehicleItem::Entry => "entry",
            VehicleItem::Exit => "exit",
            VehicleItem::Spec => "spec",
            VehicleItem::Footprint => "footprint",
        }
    }
}

/// A temporal operator, as the fragment check names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Temporal {
    Until,
    Eventually,
    Always,
}

impl Temporal {
    pub fn word(self) -> &'static str {
        match self {
            Temporal::Until => "until",
            Temporal::Eventually => "eventually",
            Temporal::Always => "always",
        }
    }
}

/// Everything the checker reports (E02xx, E0103 for unit powers, W0201).
#[derive(Clone, Debug, PartialEq)]
pub enum CheckError {
    // ---- modules and declarations ---------------------------------------------------------
    ModuleNotFound {
        span: Span,
        written: String,
        stdlib: Vec<String>,
        suggestion: Option<String>,
        std: bool,
    },
    NotAnIslFile {
        span: Span,
        rel: String,
    },
    ModuleUnreadable {
        span: Span,
        rel: String,
        reason: String,
        looked_for: String,
    },
    /// Models, sets and constants share one namespace.
    DefinedTwice {
        name: String,
        span: Span,
        first: Span,
    },
    GridTwice {
        model: String,
        span: Span,
        first: Span,
    },
    VehicleTwice {
        name: String,
        span: Span,
        first: Span,
    },
    /// `horizon`, `priority` or `clearance` declared twice.
    DeclaredTwice {
        what: &'static str,
        span: Span,
        first: Span,
    },
    NotImportable {
        span: Span,
    },

    // ---- calls ------------------------------------------------------------------------------
    UnknownParameter {
        callee_kind: &'static str,
        callee: String,
        name: String,
        span: Span,
        decl_span: Span,
        suggestion: Option<String>,
        params: Vec<String>,
    },
    TooManyArguments {
        callee_kind: &'static str,
        callee: String,
        takes: usize,
        given: usize,
        span: Span,
        decl_span: Span,
    },
    ParameterTwice {
        param: String,
        span: Span,
    },
    MissingArgument {
        callee_kind: &'static str,
        callee: String,
        param: String,
        span: Span,
        param_span: Span,
    },
    /// A parameter's value (an argument, or its default) violates one of its declared bounds.
    ParamOutOfBounds {
        callee_kind: &'static str,
        callee: String,
        param: String,
        /// The value as written.
        value: String,
        /// The violated bound as written (`> 0`).
        bound: String,
        span: Span,
        bound_span: Span,
        default: bool,
    },
    /// A model's equation divides by a constant that is zero with these parameter values.
    DynamicsDivideByZero {
        model: String,
        state: String,
        equation: Span,
        denominator: Span,
        denominator_text: String,
        /// The parameters the denominator is made of.
        params: Vec<String>,
        /// Where those parameters' values are written (arguments or defaults): span,
        /// parameter, value as written.
        arguments: Vec<(Span, String, String)>,
    },

    // ---- constants and expressions ----------------------------------------------------------
    ConstantsTooDeep {
        span: Span,
        depth: usize,
    },
    ConstantCycle {
        name: String,
        span: Span,
        cycle: String,
    },
    NumberOutOfRange {
        span: Span,
    },
    Forbidden {
        what: &'static str,
        name: String,
        context: &'static str,
        span: Span,
    },
    SetAsNumber {
        name: String,
        span: Span,
        context: &'static str,
    },
    UnknownName {
        name: String,
        span: Span,
        context: &'static str,
        suggestion: Option<String>,
    },
    /// A state of another model inside a set over `model`.
    StateOfOtherModel {
        name: String,
        span: Span,
        owners: Vec<String>,
        model: String,
    },
    Arity {
        func: String,
        takes: usize,
        given: usize,
        span: Span,
    },
    /// `what` must be of dimension `expected` but is `found`.
    Mismatch {
        span: Span,
        what: String,
        expected: Dimension,
        found: Dimension,
        secondary: Option<(Span, String)>,
        note: Option<String>,
    },
    SqrtOfOddPower {
        span: Span,
        dim: Dimension,
    },
    UnknownFunction {
        name: String,
        span: Span,
        suggestion: Option<String>,
        is_set: bool,
    },
    NonFiniteConstant {
        span: Span,
        value: f64,
    },
    AddDimensions {
        subtract: bool,
        symbol: &'static str,
        left: (Span, Dimension),
        right: (Span, Dimension),
    },
    ExponentNotConstant {
        span: Span,
    },
    ExponentNotWhole {
        span: Span,
        exponent: f64,
    },
    UnitPowerOutOfRange {
        span: Span,
        text: String,
    },
    NotConstant {
        what: String,
        span: Span,
    },
    NotFinite {
        what: String,
        span: Span,
        value: f64,
    },

    // ---- sets ---------------------------------------------------------------------------------
    TemporalInSet {
        op: Temporal,
        span: Span,
    },
    ConflictInSet {
        span: Span,
    },
    CompareDimensions {
        left: (Span, Dimension),
        right: (Span, Dimension),
    },
    NotLinear {
        span: Span,
        text: String,
    },
    IntervalOutOfOrder {
        span: Span,
        lo: f64,
        hi: f64,
    },
    StateRepeatedInTuple {
        name: String,
        span: Span,
    },
    NotAStateOfModel {
        name: String,
        span: Span,
        model: String,
        suggestion: Option<String>,
        states: Vec<String>,
    },
    PointArity {
        expected: usize,
        found: usize,
        span: Span,
    },
    BoxArity {
        vars: usize,
        found: usize,
        span: Span,
    },
    BoxOutOfOrder {
        span: Span,
        lo: f64,
        hi: f64,
    },
    BallMixedDimensions {
        span: Span,
    },
    BallRadius {
        span: Span,
        radius: f64,
    },
    PolygonNotPlanar {
        span: Span,
        vars: usize,
    },
    PolygonFewVertices {
        span: Span,
        vertices: usize,
    },
    PolygonNoArea {
        span: Span,
    },
    PolygonNotConvex {
        span: Span,
    },
    PolygonSelfCrossing {
        span: Span,
    },
    NumberNotSet {
        name: String,
        span: Span,
    },
    StateNotSet {
        name: String,
        span: Span,
    },
    NotASet {
        name: String,
        span: Span,
    },
    UnknownSet {
        name: String,
        span: Span,
        suggestion: Option<String>,
    },
    SetsTooDeep {
        span: Span,
        depth: usize,
    },
    SetCycle {
        name: String,
        span: Span,
        cycle: String,
    },
    SetOverOtherModel {
        set: String,
        home: String,
        model: String,
        span: Span,
        decl_span: Span,
    },
    /// A set naming states of two models; `other` is the state of the first model, when the
    /// two are a pair no model has together.
    SetMixesModels {
        set: String,
        first: Vec<String>,
        second: Vec<String>,
        state: (String, Span),
        other: Option<(String, Span)>,
    },
    /// W0110: an angle beyond a full turn written as a plain number (radians).
    AngleWithoutUnit {
        what: String,
        span: Span,
        value: f64,
    },
    UnusedSet {
        name: String,
        span: Span,
    },
    /// W0202.
    UnusedConst {
        name: String,
        span: Span,
    },

    // ---- specifications -----------------------------------------------------------------------
    NegatedTemporal {
        op: Temporal,
        span: Span,
    },
    NestedTemporal {
        op: Temporal,
        span: Span,
        outer: Temporal,
        outer_span: Span,
    },
    ConflictNotAvoided {
        span: Span,
    },
    TimeBoundsOutOfOrder {
        span: Span,
        lo: f64,
        hi: f64,
    },
    TimeBoundOutsideHorizon {
        span: Span,
        horizon: f64,
    },
    ConflictWithLower {
        vehicle: String,
        other: String,
        span: Span,
        higher: Vec<String>,
    },
    UnknownVehicle {
        name: String,
        span: Span,
        suggestion: Option<String>,
        not_in_order: bool,
    },

    // ---- vehicles, time, priority -------------------------------------------------------------
    NoHorizon {
        span: Span,
    },
    HorizonNotPositive {
        span: Span,
        value: f64,
    },
    HorizonNotMultiple {
        span: Span,
        horizon: f64,
        step: f64,
    },
    TooManySamples {
        span: Span,
        samples: f64,
    },
    WindowWidthOutsideHorizon {
        span: Span,
        horizon: f64,
    },
    MinSamplesOutOfRange {
        span: Span,
        max: usize,
    },
    WindowOutOfOrder {
        span: Span,
        lo: f64,
        hi: f64,
    },
    WindowOutsideHorizon {
        span: Span,
        horizon: f64,
    },
    NoPriority {
        span: Span,
        names: Vec<String>,
    },
    PriorityTwice {
        name: String,
        span: Span,
        first: Span,
    },
    PriorityIncomplete {
        span: Span,
        missing: Vec<String>,
    },
    NegativeClearance {
        span: Span,
        value: f64,
    },
    MissingVehicleItem {
        vehicle: String,
        item: VehicleItem,
        span: Span,
    },
    VehicleItemTwice {
        vehicle: String,
        item: VehicleItem,
        span: Span,
        first: Span,
    },
    BadFootprint {
        span: Span,
        radius: f64,
    },

    // ---- models and grids ---------------------------------------------------------------------
    UnitNotOfDimension {
        unit: String,
        dim: Dimension,
        found: Dimension,
        span: Span,
    },
    DeclaredTwiceInModel {
        name: String,
        model: String,
        span: Span,
        first: Span,
    },
    PeriodicNotAngle {
        state: String,
        dim: Dimension,
        span: Span,
    },
    VariableBoundsOutOfOrder {
        what: String,
        name: String,
        span: Span,
        lo: f64,
        hi: f64,
    },
    EquationForNonState {
        name: String,
        model: String,
        span: Span,
        suggestion: Option<String>,
    },
    TwoEquations {
        state: String,
        span: Span,
        first: Span,
    },
    NotAffine {
        state: String,
        span: Span,
        text: String,
    },
    NoEquation {
        state: String,
        model: String,
        span: Span,
    },
    PositionTwice {
        span: Span,
        first: Span,
    },
    PositionNotState {
        name: String,
        span: Span,
        suggestion: Option<String>,
    },
    NoUsableEquation {
        state: String,
        span: Span,
    },
    GridAxisNotState {
        name: String,
        model: String,
        span: Span,
        states: Vec<String>,
        suggestion: Option<String>,
    },
    GridAxisTwice {
        state: String,
        span: Span,
        first: Span,
    },
    AxisCount {
        state: String,
        count: String,
        span: Span,
    },
    AxisOutOfOrder {
        state: String,
        span: Span,
        lo: f64,
        hi: f64,
    },
    AxisOpenLower {
        span: Span,
    },
    PeriodicAxisClosed {
        state: String,
        span: Span,
    },
    AxisPeriodicStateNot {
        state: String,
        span: Span,
    },
    PeriodicAxisSpan {
        state: String,
        span: Span,
        width: f64,
    },
    GridMissingAxis {
        model: String,
        state: String,
        span: Span,
    },
    /// A grid or a vehicle naming a model that is not declared (`grid` says which).
    UnknownModel {
        name: String,
        span: Span,
        suggestion: Option<String>,
        in_stdlib: bool,
        grid: bool,
    },
    NoGrid {
        model: String,
        span: Span,
    },
}

impl CheckError {
    /// A dimension mismatch with a second place (the other operand, the interval's unit).
    pub fn with_other(self, span: Span, label: &str) -> CheckError {
        match self {
            CheckError::Mismatch { span: s, what, expected, found, note, .. } => CheckError::Mismatch {
                span: s,
                what,
                expected,
                found,
                secondary: Some((span, label.into())),
                note,
            },
            other => other,
        }
    }

    /// A dimension mismatch with a note on why the dimension is expected.
    pub fn with_reason(self, reason: String) -> CheckError {
        match self {
            CheckError::Mismatch { span, what, expected, found, secondary, .. } => {
                CheckError::Mismatch { span, what, expected, found, secondary, note: Some(reason) }
            }
            other => other,
        }
    }
}

impl IntoDiagnostic for CheckError {
    fn into_diagnostic(self) -> Diagnostic {
        use CheckError as E;
        match self {
            // ---- modules and declarations -----------------------------------------------------
            E::ModuleNotFound { span, written, stdlib, suggestion, std } => {
                let d = Diagnostic::error(Code::E0222, format!("module `{written}` not found"))
                    .with_primary(span, "no such module")
                    .with_note(format!("the standard library has: {}", stdlib.join(", ")));
                let d = with_suggestion(d, &suggestion);
                if std { d } else { d.with_help("to use a file, write its path in quotes: `use \"lanes.isl\";`") }
            }
            E::NotAnIslFile { span, rel } => {
                Diagnostic::error(Code::E0222, format!("cannot use `{rel}`: not an .isl file"))
                    .with_primary(span, "only `.isl` files can be used")
                    .with_help("name a module file ending in `.isl`, e.g. `use \"lanes.isl\";`")
            }
            E::ModuleUnreadable { span, rel, reason, looked_for } => {
                Diagnostic::error(Code::E0222, format!("cannot read module `{rel}`"))
                    .with_primary(span, reason)
                    .with_note(format!("looked for `{looked_for}`"))
                    .with_help("paths are relative to the file that contains the `use`")
            }
            E::DefinedTwice { name, span, first } => {
                Diagnostic::error(Code::E0202, format!("`{name}` is defined twice"))
                    .with_primary(span, "defined again here")
                    .with_secondary(first, "first defined here")
                    .with_help("models, sets and constants share one namespace; rename one of them")
            }
            E::GridTwice { model, span, first } => {
                Diagnostic::error(Code::E0202, format!("two grids for model `{model}`"))
                    .with_primary(span, "second grid")
                    .with_secondary(first, "first grid")
            }
            E::VehicleTwice { name, span, first } => {
                Diagnostic::error(Code::E0202, format!("vehicle `{name}` is defined twice"))
                    .with_primary(span, "defined again here")
                    .with_secondary(first, "first defined here")
            }
            E::DeclaredTwice { what, span, first } => {
                Diagnostic::error(Code::E0202, format!("`{what}` is declared twice"))
                    .with_primary(span, "second declaration")
                    .with_secondary(first, "first declaration")
            }
            E::NotImportable { span } => {
                Diagnostic::error(Code::E0225, "only models, grids, constants and sets can be imported")
                    .with_primary(span, "not allowed in a module")
                    .with_help("move vehicles, priority, horizon and clearance to the main file")
            }

            // ---- calls --------------------------------------------------------------------------
            E::UnknownParameter { callee_kind, callee, name, span, decl_span, suggestion, params } => {
                let d = Diagnostic::error(
                    Code::E0207,
                    format!("{callee_kind} `{callee}` has no parameter `{name}`"),
                )
                .with_primary(span, "unknown parameter")
                .with_secondary(decl_span, format!("{callee_kind} declared here"));
                match suggestion {
                    Some(s) => d.with_help(did_you_mean(&s)),
                    None if !params.is_empty() => d.with_note(format!("parameters: {}", params.join(", "))),
                    None => d,
                }
            }
            E::TooManyArguments { callee_kind, callee, takes, given, span, decl_span } => Diagnostic::error(
                Code::E0207,
                format!(
                    "{callee_kind} `{callee}` takes {takes} argument{}, but {given} were given",
                    if takes == 1 { "" } else { "s" }
                ),
            )
            .with_primary(span, "extra argument")
            .with_secondary(decl_span, format!("{callee_kind} declared here")),
            E::ParameterTwice { param, span } => {
                Diagnostic::error(Code::E0207, format!("parameter `{param}` is given twice"))
                    .with_primary(span, "given again here")
            }
            E::MissingArgument { callee_kind, callee, param, span, param_span } => Diagnostic::error(
                Code::E0207,
                format!("missing argument `{param}` of {callee_kind} `{callee}`"),
            )
            .with_primary(span, format!("`{param}` has no default"))
            .with_secondary(param_span, "parameter declared here"),
            E::ParamOutOfBounds { callee_kind, callee, param, value, bound, span, bound_span, default } => {
                let head = if default {
                    format!("the default of `{param}` is outside its bounds")
                } else {
                    format!("argument `{param}` of {callee_kind} `{callee}` is outside its bounds")
                };
                Diagnostic::error(Code::E0224, head)
                    .with_primary(span, format!("`{value}` is not `{bound}`"))
                    .with_secondary(bound_span, format!("`{param}` must be `{bound}`"))
                    .with_help(format!("give `{param}` a value `{bound}`"))
            }
            E::DynamicsDivideByZero {
                model,
                state,
                equation,
                denominator,
                denominator_text,
                params,
                arguments,
            } => {
                let mut d = Diagnostic::error(
                    Code::E0226,
                    format!("the dynamics of model `{model}` are not finite: `{state}'` divides by zero"),
                )
                .with_primary(denominator, format!("`{denominator_text}` is 0 here"))
                .with_secondary(equation, format!("in the equation of `{state}'`"));
                for (span, param, value) in arguments {
                    d = d.with_secondary(span, format!("`{param}` is `{value}`"));
                }
                match params.as_slice() {
                    [p] if *p == denominator_text => d.with_help(format!(
                        "give `{p}` a value that is not 0, and let the model rule zero out: declare \
                         `{p}: ..., > 0` in its parameter list"
                    )),
                    [] => d.with_help("make the denominator non-zero"),
                    ps => d.with_help(format!(
                        "choose values of {} for which `{denominator_text}` is not 0; a parameter can \
                         declare bounds that rule such values out (`name: type = value, > 0`)",
                        ps.iter().map(|p| format!("`{p}`")).collect::<Vec<_>>().join(", ")
                    )),
                }
            }

            // ---- constants and expressions ----------------------------------------------------
            E::ConstantsTooDeep { span, depth } => Diagnostic::error(
                Code::E0223,
                format!("constants refer to constants more than {depth} levels deep"),
            )
            .with_primary(span, "too deep here")
            .with_help("flatten the chain of constant definitions"),
            E::ConstantCycle { name, span, cycle } => {
                Diagnostic::error(Code::E0223, format!("constant `{name}` is defined in terms of itself"))
                    .with_primary(span, "cyclic definition")
                    .with_note(format!("cycle: {cycle} -> {name}"))
            }
            E::NumberOutOfRange { span } => {
                Diagnostic::error(Code::E0224, "number out of range").with_primary(span, "too large to represent")
            }
            E::Forbidden { what, name, context, span } => {
                Diagnostic::error(Code::E0204, format!("{what} `{name}` cannot appear in {context}"))
                    .with_primary(span, format!("{what} is not allowed here"))
            }
            E::SetAsNumber { name, span, context } => {
                Diagnostic::error(Code::E0204, format!("`{name}` is a set, not a number"))
                    .with_primary(span, format!("a number is expected in {context}"))
                    .with_help(format!("to combine sets write `and`, `or`: e.g. `... and {name}`"))
            }
            E::UnknownName { name, span, context, suggestion } => with_suggestion(
                Diagnostic::error(Code::E0201, format!("unknown name `{name}`"))
                    .with_primary(span, format!("not found in {context}")),
                &suggestion,
            ),
            E::StateOfOtherModel { name, span, owners, model } => Diagnostic::error(
                Code::E0208,
                format!("`{name}` is a state of model `{}`, not of model `{model}`", joined(&owners)),
            )
            .with_primary(span, format!("a state of `{}`", joined(&owners)))
            .with_note(format!("this set is over `{model}`; a set lives in the state space of exactly one model")),
            E::Arity { func, takes, given, span } => Diagnostic::error(
                Code::E0207,
                format!(
                    "`{func}` takes {takes} argument{}, but {given} {} given",
                    if takes == 1 { "" } else { "s" },
                    if given == 1 { "was" } else { "were" }
                ),
            )
            .with_primary(span, format!("expected {takes}")),
            E::Mismatch { span, what, expected, found, secondary, note } => {
                let mut d = Diagnostic::error(
                    Code::E0203,
                    format!("{what} must be {}, but this is {}", describe(expected), describe(found)),
                )
                .with_primary(span, format!("this is {}", dim_unit(found)))
                .with_note(format!("expected {}, found {}", dim_unit(expected), dim_unit(found)))
                .with_help(if found == Dimension::NONE {
                    format!("write a unit, e.g. `{}`", example_unit(expected))
                } else {
                    format!("use a quantity in {}", example_unit(expected))
                });
                if let Some((s, m)) = secondary {
                    d = d.with_secondary(s, m);
                }
                if let Some(n) = note {
                    d = d.with_note(n);
                }
                d
            }
            E::SqrtOfOddPower { span, dim } => {
                Diagnostic::error(Code::E0203, format!("cannot take the square root of {}", describe(dim)))
                    .with_primary(span, format!("this is {}", dim_unit(dim)))
            }
            E::UnknownFunction { name, span, suggestion, is_set } => {
                let d = Diagnostic::error(Code::E0201, format!("unknown function `{name}`"))
                    .with_primary(span, "not a function")
                    .with_note("functions: sin, cos, tan, exp, ln, sqrt, abs, atan, tanh, min, max, atan2");
                let d = with_suggestion(d, &suggestion);
                if is_set { d.with_note(format!("`{name}` is a set; a number is expected here")) } else { d }
            }
            E::NonFiniteConstant { span, value } => {
                let what = if value.is_nan() { "not a number (NaN)".to_string() } else { format!("{value}") };
                Diagnostic::error(Code::E0224, "constant expression is not a finite number")
                    .with_primary(span, format!("this evaluates to {what}"))
                    .with_help("look for a division by zero, a logarithm of zero or a negative number, or an overflow")
            }
            E::AddDimensions { subtract, symbol, left, right } => Diagnostic::error(
                Code::E0203,
                format!(
                    "cannot {} {} and {}",
                    if subtract { "subtract" } else { "add" },
                    describe(left.1),
                    describe(right.1)
                ),
            )
            .with_primary(right.0, format!("this is {}", dim_unit(right.1)))
            .with_secondary(left.0, format!("this is {}", dim_unit(left.1)))
            .with_note(format!("both sides of `{symbol}` must have the same dimension")),
            E::ExponentNotConstant { span } => Diagnostic::error(Code::E0224, "an exponent must be a constant")
                .with_primary(span, "depends on the state"),
            E::ExponentNotWhole { span, exponent } => {
                Diagnostic::error(Code::E0224, "a quantity with a unit needs a whole exponent")
                    .with_primary(span, format!("`{exponent}` is not a whole number from -8 to 8"))
            }
            E::UnitPowerOutOfRange { span, text } => Diagnostic::error(Code::E0103, format!("unknown unit `{text}`"))
                .with_primary(span, "not a unit")
                .with_note("powers must be whole numbers from -127 to 127"),
            E::NotConstant { what, span } => Diagnostic::error(Code::E0224, format!("{what} must be a constant"))
                .with_primary(span, "depends on a variable"),
            E::NotFinite { what, span, value } => {
                Diagnostic::error(Code::E0224, format!("{what} is not a finite number"))
                    .with_primary(span, format!("evaluates to {value}"))
            }

            // ---- sets -----------------------------------------------------------------------------
            E::TemporalInSet { op, span } => {
                Diagnostic::error(Code::E0217, format!("temporal operator `{}` inside a set", op.word()))
                    .with_primary(span, "a set describes states, not behaviours over time")
                    .with_help("use temporal operators in a vehicle's `spec`, over named sets")
            }
            E::ConflictInSet { span } => Diagnostic::error(Code::E0218, "`conflict(...)` inside a set")
                .with_primary(span, "the danger set exists only while the vehicles are solved")
                .with_help("write `always not conflict(higher)` in the vehicle's `spec`"),
            E::CompareDimensions { left, right } => Diagnostic::error(
                Code::E0203,
                format!("cannot compare {} with {}", describe(left.1), describe(right.1)),
            )
            .with_primary(right.0, format!("this is {}", dim_unit(right.1)))
            .with_secondary(left.0, format!("this is {}", dim_unit(left.1)))
            .with_help(if right.1 == Dimension::NONE || left.1 == Dimension::NONE {
                format!("write a unit, e.g. `{}`", example_unit(if left.1 == Dimension::NONE { right.1 } else { left.1 }))
            } else {
                "both sides of a comparison must have the same dimension".to_string()
            }),
            E::NotLinear { span, text } => {
                Diagnostic::error(Code::E0219, format!("`{text}` is not linear in the state"))
                    .with_primary(span, "nonlinear term")
                    .with_note("a comparison must be a half-space `a*x + b*y <= c`")
                    .with_help("for a disk write `(x, y) in ball((cx, cy) m, r m)`")
            }
            E::IntervalOutOfOrder { span, lo, hi } => Diagnostic::error(Code::E0212, "interval bounds are out of order")
                .with_primary(span, format!("lower bound {} is above upper bound {}", fmt(lo), fmt(hi)))
                .with_help("write the lower bound first (only intervals of a periodic angle may wrap)"),
            E::StateRepeatedInTuple { name, span } => {
                Diagnostic::error(Code::E0219, format!("state `{name}` appears twice in the tuple"))
                    .with_primary(span, "repeated")
            }
            E::NotAStateOfModel { name, span, model, suggestion, states } => {
                let d = Diagnostic::error(Code::E0201, format!("`{name}` is not a state of model `{model}`"))
                    .with_primary(span, "not a state");
                match suggestion {
                    Some(s) => d.with_help(did_you_mean(&s)),
                    None => d.with_note(format!("the states are {}", states.join(", "))),
                }
            }
            E::PointArity { expected, found, span } => Diagnostic::error(
                Code::E0219,
                format!("a point here has {expected} coordinates, but this one has {found}"),
            )
            .with_primary(span, "wrong number of coordinates"),
            E::BoxArity { vars, found, span } => Diagnostic::error(
                Code::E0219,
                format!("a box over {vars} variables needs {vars} intervals, found {found}"),
            )
            .with_primary(span, format!("{found} intervals")),
            E::BoxOutOfOrder { span, lo, hi } => Diagnostic::error(Code::E0212, "box bounds are out of order")
                .with_primary(span, format!("lower bound {} is above upper bound {}", fmt(lo), fmt(hi)))
                .with_help("write the lower bound first"),
            E::BallMixedDimensions { span } => {
                Diagnostic::error(Code::E0203, "a ball needs variables of one dimension")
                    .with_primary(span, "mixed dimensions")
            }
            E::BallRadius { span, radius } => Diagnostic::error(Code::E0212, "the radius of a ball must be positive")
                .with_primary(span, format!("radius {}", fmt(radius))),
            E::PolygonNotPlanar { span, vars } => {
                Diagnostic::error(Code::E0219, "a polygon lies in the plane of two variables")
                    .with_primary(span, format!("{vars} variables given"))
            }
            E::PolygonFewVertices { span, vertices } => {
                Diagnostic::error(Code::E0213, "a polygon needs at least three vertices")
                    .with_primary(span, format!("{vertices} vertices"))
            }
            E::PolygonNoArea { span } => Diagnostic::error(Code::E0213, "the polygon has no area")
                .with_primary(span, "its vertices are on one line"),
            E::PolygonNotConvex { span } => Diagnostic::error(Code::E0213, "the polygon is not convex")
                .with_primary(span, "the boundary turns the other way at this vertex")
                .with_note("islc computes polygons as an intersection of half-planes, which needs convexity")
                .with_help("split it into convex polygons joined with `or`"),
            E::PolygonSelfCrossing { span } => Diagnostic::error(Code::E0213, "the polygon crosses itself")
                .with_primary(span, "its boundary winds more than once")
                .with_help("list the vertices in order around the polygon"),
            E::NumberNotSet { name, span } => {
                Diagnostic::error(Code::E0204, format!("`{name}` is a number, not a set"))
                    .with_primary(span, "expected a set")
                    .with_help(format!("compare it with a state, e.g. `theta >= {name}`"))
            }
            E::StateNotSet { name, span } => {
                Diagnostic::error(Code::E0204, format!("`{name}` is a state variable, not a set"))
                    .with_primary(span, "expected a set")
                    .with_help(format!("compare it: `{name} >= ...` or `{name} in [lo, hi]`"))
            }
            E::NotASet { name, span } => {
                Diagnostic::error(Code::E0204, format!("`{name}` is not a set")).with_primary(span, "expected a set")
            }
            E::UnknownSet { name, span, suggestion } => {
                let d = with_suggestion(
                    Diagnostic::error(Code::E0201, format!("unknown set `{name}`"))
                        .with_primary(span, "no set of this name"),
                    &suggestion,
                );
                // LTL's `F(goal)` / `G(lane)` parse as a set called with an argument (E0107 is
                // the parser's, where the letter stands before a formula or a time bound).
                match name.as_str() {
                    "F" => d.with_help("LTL's `F` is spelled `eventually` (or `◇`) here: `eventually goal`"),
                    "G" => d.with_help("LTL's `G` is spelled `always` (or `□`) here: `always lane`"),
                    _ => d,
                }
            }
            E::SetsTooDeep { span, depth } => {
                Diagnostic::error(Code::E0223, format!("sets refer to sets more than {depth} levels deep"))
                    .with_primary(span, "too deep here")
                    .with_help("flatten the chain of set definitions")
            }
            E::SetCycle { name, span, cycle } => {
                Diagnostic::error(Code::E0223, format!("set `{name}` is defined in terms of itself"))
                    .with_primary(span, "used inside its own definition")
                    .with_note(format!("cycle: {cycle} -> {name}"))
            }
            E::SetOverOtherModel { set, home, model, span, decl_span } => Diagnostic::error(
                Code::E0208,
                format!("set `{set}` is over model `{home}`, but it is used with model `{model}`"),
            )
            .with_primary(span, format!("used with `{model}` here"))
            .with_secondary(decl_span, format!("names states of `{home}`")),
            E::SetMixesModels { set, first, second, state, other } => {
                let d = Diagnostic::error(
                    Code::E0208,
                    format!("set `{set}` mixes state variables of models `{}` and `{}`", joined(&first), joined(&second)),
                )
                .with_primary(state.1, format!("`{}` is a state of `{}`", state.0, joined(&second)));
                let d = match other {
                    Some((n, s)) => d.with_secondary(s, format!("`{n}` is a state of `{}`", joined(&first))),
                    None => d,
                };
                d.with_note("a set lives in the state space of exactly one model")
            }
            E::AngleWithoutUnit { what, span, value } => Diagnostic::warning(
                Code::W0110,
                format!("{what} is {} rad, more than a full turn", super::sets::fmt(value)),
            )
            .with_primary(span, "a plain number is an angle in radians")
            .with_help(format!(
                "did you mean `{} deg` ({} rad)? Write the unit to silence this",
                super::sets::fmt(value),
                super::sets::fmt(value.to_radians())
            )),
            E::UnusedSet { name, span } => Diagnostic::warning(Code::W0201, format!("set `{name}` is never used"))
                .with_primary(span, "declared here")
                .with_help("use it in a vehicle's entry, exit or spec, or remove it"),
            E::UnusedConst { name, span } => {
                Diagnostic::warning(Code::W0202, format!("constant `{name}` is never used"))
                    .with_primary(span, "declared here")
                    .with_help("use it, or remove it")
            }

            // ---- specifications ---------------------------------------------------------------
            E::NegatedTemporal { op, span } => {
                let (headline, help) = match op {
                    Temporal::Eventually => {
                        ("negated `eventually` is not supported", "write `always not ...` instead: ¬◇a is □¬a")
                    }
                    Temporal::Always => {
                        ("negated `always` is not supported", "write `eventually not ...` instead: ¬□a is ◇¬a")
                    }
                    Temporal::Until => (
                        "negated `until` is not supported",
                        "¬(a U b) has no reach-avoid tube; state what must hold instead, e.g. `always not b`",
                    ),
                };
                Diagnostic::error(Code::E0217, headline)
                    .with_primary(span, format!("this `{}` is under a negation", op.word()))
                    .with_note("negation is pushed to the sets (negation normal form); it cannot pass a temporal operator here")
                    .with_help(help)
            }
            E::NestedTemporal { op, span, outer, outer_span } => {
                let (name, o) = (op.word(), outer.word());
                Diagnostic::error(Code::E0217, format!("`{name}` inside `{o}` is not supported"))
                    .with_primary(span, format!("nested `{name}`"))
                    .with_secondary(outer_span, format!("inside this `{o}`"))
                    .with_note("the backend computes each temporal operator as one tube whose target and constraint are sets")
                    .with_help("combine temporal operators with `and`/`or` at the top level, e.g. `eventually g and always c`")
            }
            E::ConflictNotAvoided { span } => {
                Diagnostic::error(Code::E0218, "`conflict(...)` must appear as `always not conflict(...)`")
                    .with_primary(span, "the danger set can only be avoided")
                    .with_help("write `always not conflict(higher)`")
            }
            E::TimeBoundsOutOfOrder { span, lo, hi } => Diagnostic::error(Code::E0212, "time bounds are out of order")
                .with_primary(span, format!("{} s is after {} s", fmt(lo), fmt(hi))),
            E::TimeBoundOutsideHorizon { span, horizon } => {
                Diagnostic::error(Code::E0221, "time bound outside the horizon")
                    .with_primary(span, format!("the horizon is [0 s, {} s]", fmt(horizon)))
            }
            E::ConflictWithLower { vehicle, other, span, higher } => {
                let why = if other == vehicle {
                    "a vehicle cannot conflict with itself".to_string()
                } else {
                    format!("`{other}` comes after `{vehicle}` in the priority order")
                };
                Diagnostic::error(
                    Code::E0215,
                    format!("`{vehicle}` may only avoid vehicles of higher priority, not `{other}`"),
                )
                .with_primary(span, why)
                .with_note("lower-priority vehicles avoid higher ones; the reverse would make the order cyclic")
                .with_help(if higher.is_empty() {
                    format!("`{vehicle}` has the highest priority: remove this conflict")
                } else {
                    format!("vehicles above `{vehicle}`: {}", higher.join(", "))
                })
            }
            E::UnknownVehicle { name, span, suggestion, not_in_order } => {
                let d = Diagnostic::error(Code::E0201, format!("unknown vehicle `{name}`"))
                    .with_primary(span, "no vehicle of this name");
                match suggestion {
                    Some(s) if not_in_order => d.with_help(format!("{} (the order does not name it)", did_you_mean(&s))),
                    Some(s) => d.with_help(did_you_mean(&s)),
                    None => d,
                }
            }

            // ---- vehicles, time, priority -----------------------------------------------------
            E::NoHorizon { span } => Diagnostic::error(Code::E0220, "no `horizon` declared")
                .with_primary(span, "vehicles need a time horizon")
                .with_help("add e.g. `horizon 10 s every 0.2 s;`"),
            E::HorizonNotPositive { span, value } => {
                Diagnostic::error(Code::E0211, "the horizon and the sampling step must be positive")
                    .with_primary(span, format!("{} s", fmt(value)))
            }
            E::HorizonNotMultiple { span, horizon, step } => {
                let n = (horizon / step).round().max(1.0);
                Diagnostic::error(Code::E0211, "the horizon is not a whole number of sampling steps")
                    .with_primary(span, format!("{} s does not divide {} s", fmt(step), fmt(horizon)))
                    .with_help(format!(
                        "use a step of {} s ({} samples) or a horizon of {} s",
                        fmt(horizon / n),
                        n as u64 + 1,
                        fmt(step * n)
                    ))
            }
            E::TooManySamples { span, samples } => Diagnostic::error(Code::E0211, "too many output samples")
                .with_primary(span, format!("{samples} samples; at most 100001")),
            E::WindowWidthOutsideHorizon { span, horizon } => {
                Diagnostic::error(Code::E0221, "window width outside the horizon")
                    .with_primary(span, format!("the horizon is {} s", fmt(horizon)))
            }
            E::MinSamplesOutOfRange { span, max } => {
                Diagnostic::error(Code::E0221, "minimum window length out of range")
                    .with_primary(span, format!("must be 1 to {max} samples"))
            }
            E::WindowOutOfOrder { span, lo, hi } => Diagnostic::error(Code::E0212, "window bounds are out of order")
                .with_primary(span, format!("{} s is after {} s", fmt(lo), fmt(hi))),
            E::WindowOutsideHorizon { span, horizon } => Diagnostic::error(Code::E0221, "window outside the horizon")
                .with_primary(span, format!("the horizon is [0 s, {} s]", fmt(horizon))),
            E::NoPriority { span, names } => Diagnostic::error(Code::E0214, "no priority order for the vehicles")
                .with_primary(span, "a second vehicle needs an order")
                .with_help(format!("add `priority {};`", names.join(" > "))),
            E::PriorityTwice { name, span, first } => {
                Diagnostic::error(Code::E0214, format!("vehicle `{name}` appears twice in the priority order"))
                    .with_primary(span, "named again here")
                    .with_secondary(first, "first named here")
            }
            E::PriorityIncomplete { span, missing } => Diagnostic::error(
                Code::E0214,
                format!(
                    "the priority order does not name {}",
                    missing.iter().map(|m| format!("`{m}`")).collect::<Vec<_>>().join(", ")
                ),
            )
            .with_primary(span, "incomplete priority order")
            .with_help("every vehicle appears exactly once: `priority V1 > V2 > V3;`"),
            E::NegativeClearance { span, value } => {
                Diagnostic::error(Code::E0224, "the clearance must not be negative")
                    .with_primary(span, format!("{} m", fmt(value)))
            }
            E::MissingVehicleItem { vehicle, item, span } => {
                let what = item.word();
                Diagnostic::error(Code::E0216, format!("vehicle `{vehicle}` has no `{what}`"))
                    .with_primary(span, format!("missing `{what}`"))
                    .with_help(match item {
                        VehicleItem::Entry => "add `entry SET depart within 2.2 s of earliest;`",
                        VehicleItem::Exit => "add `exit SET arrive within 2.2 s of earliest;`",
                        VehicleItem::Spec | VehicleItem::Footprint => {
                            "add `spec eventually EXIT and always ROADS and always not conflict(higher);`"
                        }
                    })
            }
            E::VehicleItemTwice { vehicle, item, span, first } => {
                let what = item.word();
                Diagnostic::error(Code::E0216, format!("vehicle `{vehicle}` has more than one `{what}`"))
                    .with_primary(span, format!("second `{what}`"))
                    .with_secondary(first, "first one")
                    .with_help(match item {
                        VehicleItem::Spec => "join the specs with `and`",
                        VehicleItem::Footprint => "keep one disc that covers the whole vehicle",
                        VehicleItem::Entry | VehicleItem::Exit => "use `or` to allow several sets",
                    })
            }
            E::BadFootprint { span, radius } => {
                Diagnostic::error(Code::E0224, "the footprint radius must be a length of at least 0 m")
                    .with_primary(span, format!("{} m", fmt(radius)))
                    .with_help("the footprint is a disc around the reference point that covers the vehicle")
            }

            // ---- models and grids -------------------------------------------------------------
            E::UnitNotOfDimension { unit, dim, found, span } => {
                Diagnostic::error(Code::E0203, format!("unit `{unit}` is not a unit of {}", dim.describe()))
                    .with_primary(span, format!("this is {}", dim_unit(found)))
                    .with_help(format!("write `[{}]`", example_unit(dim)))
            }
            E::DeclaredTwiceInModel { name, model, span, first } => {
                Diagnostic::error(Code::E0202, format!("`{name}` is declared twice in model `{model}`"))
                    .with_primary(span, "declared again here")
                    .with_secondary(first, "first declared here")
            }
            E::PeriodicNotAngle { state, dim, span } => {
                Diagnostic::error(Code::E0210, format!("state `{state}` is periodic but not an angle"))
                    .with_primary(span, format!("`{state}` is {}", dim.describe()))
                    .with_help("only angles (period 2π) can be periodic")
            }
            E::VariableBoundsOutOfOrder { what, name, span, lo, hi } => {
                Diagnostic::error(Code::E0212, format!("bounds of {what} `{name}` are out of order"))
                    .with_primary(span, format!("lower bound {lo} is above upper bound {hi}"))
                    .with_help("write the lower bound first")
            }
            E::EquationForNonState { name, model, span, suggestion } => {
                let d = Diagnostic::error(Code::E0201, format!("`{name}` is not a state of model `{model}`"))
                    .with_primary(span, "not a state");
                match suggestion {
                    Some(s) => d.with_help(did_you_mean(&s)),
                    None => d.with_help(format!("declare it: `state {name}: length [m];`")),
                }
            }
            E::TwoEquations { state, span, first } => {
                Diagnostic::error(Code::E0206, format!("state `{state}` has two equations"))
                    .with_primary(span, "second equation")
                    .with_secondary(first, "first equation")
                    .with_help("every state has exactly one equation `x' = ...`")
            }
            E::NotAffine { state, span, text } => Diagnostic::error(
                Code::E0205,
                format!("the dynamics of `{state}'` are not affine in the inputs and disturbances"),
            )
            .with_primary(span, format!("`{text}` is not affine in the inputs"))
            .with_note("islc needs ż = f(z) + G(z)·u + H(z)·w: an input or disturbance may only be multiplied by a function of the state")
            .with_help("make the nonlinear quantity a state and its rate the input (as `delta' = s` does for steering)"),
            E::NoEquation { state, model, span } => {
                Diagnostic::error(Code::E0206, format!("state `{state}` has no equation"))
                    .with_primary(span, "declared here without dynamics")
                    .with_help(format!("add `{state}' = ...;` to model `{model}`"))
            }
            E::PositionTwice { span, first } => Diagnostic::error(Code::E0202, "`position` is declared twice")
                .with_primary(span, "second declaration")
                .with_secondary(first, "first declaration"),
            E::PositionNotState { name, span, suggestion } => with_suggestion(
                Diagnostic::error(Code::E0201, format!("`{name}` is not a state"))
                    .with_primary(span, "not a state of this model"),
                &suggestion,
            ),
            E::NoUsableEquation { state, span } => {
                Diagnostic::error(Code::E0206, format!("state `{state}` has no usable equation"))
                    .with_primary(span, "its dynamics could not be checked")
                    .with_help(format!("give `{state}' = ...;` a right-hand side in the model's states and inputs"))
            }
            E::GridAxisNotState { name, model, span, states, suggestion } => with_suggestion(
                Diagnostic::error(Code::E0201, format!("`{name}` is not a state of model `{model}`"))
                    .with_primary(span, "no such state")
                    .with_note(format!("the states of `{model}` are {}", states.join(", "))),
                &suggestion,
            ),
            E::GridAxisTwice { state, span, first } => {
                Diagnostic::error(Code::E0202, format!("two grid axes for state `{state}`"))
                    .with_primary(span, "second axis")
                    .with_secondary(first, "first axis")
            }
            E::AxisCount { state, count, span } => {
                Diagnostic::error(Code::E0209, format!("axis `{state}` needs 2 to 1000000 nodes"))
                    .with_primary(
                        span,
                        if count == "1" || count == "0" { format!("only {count} node") } else { format!("{count} nodes") },
                    )
                    .with_help("a grid axis needs at least two nodes")
            }
            E::AxisOutOfOrder { state, span, lo, hi } => {
                Diagnostic::error(Code::E0212, format!("bounds of axis `{state}` are out of order"))
                    .with_primary(span, format!("lower bound {lo} is not below upper bound {hi}"))
                    .with_help("write the lower bound first")
            }
            E::AxisOpenLower { span } => Diagnostic::error(Code::E0209, "a grid axis starts at a node")
                .with_primary(span, "open lower end")
                .with_help("write `[lo, hi]`, or `[lo, hi)` for a periodic axis"),
            E::PeriodicAxisClosed { state, span } => {
                Diagnostic::error(Code::E0210, format!("state `{state}` is periodic, but its axis is closed"))
                    .with_primary(span, "closed at both ends")
                    .with_help("a periodic axis excludes its endpoint: write `[-pi, pi)`")
            }
            E::AxisPeriodicStateNot { state, span } => {
                Diagnostic::error(Code::E0210, format!("axis `{state}` is periodic, but the state is not"))
                    .with_primary(span, "`)` makes the axis periodic")
                    .with_help(format!("write `]`, or declare `state {state}: ... periodic;`"))
            }
            E::PeriodicAxisSpan { state, span, width } => {
                Diagnostic::error(Code::E0210, format!("periodic axis `{state}` must span one period"))
                    .with_primary(span, format!("spans {width:.6} rad, the period is 2π"))
                    .with_help("write `[-pi, pi)`")
            }
            E::GridMissingAxis { model, state, span } => Diagnostic::error(
                Code::E0209,
                format!("the grid of `{model}` has no axis for state `{state}`"),
            )
            .with_primary(span, "incomplete grid")
            .with_help(format!("add `{state}: [lo, hi] / count;`")),
            E::UnknownModel { name, span, suggestion, in_stdlib, grid } => {
                let fix = format!("the standard library has it: add `use std::models::{name};`");
                if grid {
                    // A grid: the standard library's fix replaces the suggestion.
                    let d = Diagnostic::error(Code::E0201, format!("grid for unknown model `{name}`"))
                        .with_primary(span, "no model of this name");
                    if in_stdlib { d.with_help(fix) } else { with_suggestion(d, &suggestion) }
                } else {
                    let d = with_suggestion(
                        Diagnostic::error(Code::E0201, format!("unknown model `{name}`"))
                            .with_primary(span, "no model of this name"),
                        &suggestion,
                    );
                    if in_stdlib { d.with_help(fix) } else { d }
                }
            }
            E::NoGrid { model, span } => Diagnostic::error(Code::E0220, format!("model `{model}` has no grid"))
                .with_primary(span, "used here")
                .with_help(format!("add `grid {model} {{ ... }}` with one axis per state")),
        }
    }
}
