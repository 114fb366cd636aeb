//! Errors of the HJ runtime. Numeric helpers know no source spans: the caller (the verify
//! stage) attaches the `Origin` of the failing TLT node and turns these into diagnostics
//! (codes `E04xx`).

use crate::diagnostic::code::Code;
use thiserror::Error;

#[derive(Clone, Debug, PartialEq, Error)]
pub enum SolveError {
    #[error("grid axis {axis} has {n} nodes; at least 2 are needed")]
    AxisTooSmall { axis: usize, n: usize },
    #[error("grid axis {axis} has bounds [{lo}, {hi}], which is not a non-empty finite interval")]
    BadAxisBounds { axis: usize, lo: f64, hi: f64 },
    #[error("the grid has {grid} axes but the model has {model} states")]
    DimensionMismatch { grid: usize, model: usize },
    #[error("an array has shape {found:?}, but the grid has shape {expected:?}")]
    ShapeMismatch { expected: Vec<usize>, found: Vec<usize> },
    #[error("the set refers to axis {axis}, but the grid has only {dim} axes")]
    SetAxisOutOfRange { axis: usize, dim: usize },
    /// A coefficient of state equation `row` (state order) is not finite at a grid node.
    /// `state` is that node (state order; only the coordinates in `axes`, the axes the
    /// coefficient depends on, matter), or empty for a non-finite constant.
    #[error("the dynamics are not finite: the {term} of state equation {row} at state {state:?}")]
    NonFiniteDynamics { row: usize, term: DynTerm, state: Vec<f64>, axes: Vec<usize> },
    #[error("input `{name}` has bounds [{lo}, {hi}]; they must be finite with lo <= hi")]
    BadInputBounds { name: String, lo: f64, hi: f64 },
    #[error("CFL number {cfl} is outside (0, 1]")]
    CflOutOfRange { cfl: f64 },
    #[error(
        "the CFL condition needs time steps of {dt:.3e} s, {steps} sub-steps for one output interval of \
         {interval} s (limit {limit}); coarsen the grid or lower the speeds"
    )]
    TooManySteps { dt: f64, interval: f64, steps: u64, limit: u64 },
    #[error("the time samples are invalid: horizon {horizon} s, step {step} s")]
    BadTimeSpec { horizon: f64, step: f64 },
    #[error("value function became non-finite at t = {time} s (output sample {sample}); {count} nodes")]
    NonFinite { sample: usize, time: f64, count: usize },
    #[error("the tube needs {needed} bytes of memory, beyond the limit of {limit} bytes")]
    MemoryLimit { needed: u64, limit: u64 },
    #[error("the projection keeps axes {axes:?}, which are not distinct axes of a {dim}-D grid")]
    BadProjection { axes: Vec<usize>, dim: usize },
    #[error("the problem has no {what}")]
    MissingSet { what: &'static str },
    #[error("inflation needs a 2-D set and a finite radius >= 0 (got {dim}-D, radius {radius})")]
    BadInflation { dim: usize, radius: f64 },
}

/// A term of a state equation `ż_i = f_i(z) + Σ_j G_ij(z) u_j + Σ_k H_ik(z) w_k`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DynTerm {
    /// `f_i`.
    Drift,
    /// `G_ij`, the coefficient of input `j`.
    Control(usize),
    /// `H_ik`, the coefficient of disturbance `k`.
    Disturbance(usize),
    /// The Lax-Friedrichs dissipation `α_i` (a bound of `|ż_i|` over the input box).
    Dissipation,
}

impl std::fmt::Display for DynTerm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DynTerm::Drift => write!(f, "drift"),
            DynTerm::Control(j) => write!(f, "coefficient of input {j}"),
            DynTerm::Disturbance(k) => write!(f, "coefficient of disturbance {k}"),
            DynTerm::Dissipation => write!(f, "dissipation bound"),
        }
    }
}

impl SolveError {
    /// The same error with the solver's internal axis order (`perm[k]` = the state axis of
    /// internal axis `k`) mapped back to state order.
    pub fn to_state_order(self, perm: &[usize]) -> SolveError {
        match self {
            SolveError::NonFiniteDynamics { row, term, state, axes } => SolveError::NonFiniteDynamics {
                row: perm.get(row).copied().unwrap_or(row),
                term,
                state: if state.len() == perm.len() {
                    let mut z = vec![0.0; state.len()];
                    for (k, &a) in perm.iter().enumerate() {
                        z[a] = state[k];
                    }
                    z
                } else {
                    state
                },
                axes: axes.iter().map(|&k| perm.get(k).copied().unwrap_or(k)).collect(),
            },
            e => e,
        }
    }

    /// The diagnostic code the CLI reports this error under.
    pub fn code(&self) -> Code {
        use SolveError::*;
        match self {
            AxisTooSmall { .. } | BadAxisBounds { .. } => Code::E0401,
            DimensionMismatch { .. }
            | ShapeMismatch { .. }
            | SetAxisOutOfRange { .. }
            | MissingSet { .. } => Code::E0402,
            NonFiniteDynamics { .. } | BadInputBounds { .. } => Code::E0403,
            CflOutOfRange { .. } | TooManySteps { .. } => Code::E0404,
            NonFinite { .. } => Code::E0405,
            MemoryLimit { .. } => Code::E0406,
            BadTimeSpec { .. } => Code::E0407,
            BadProjection { .. } | BadInflation { .. } => Code::E0408,
        }
    }
}
