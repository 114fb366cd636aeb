//! The errors and run-level warnings of `islc verify`.

use crate::cache::CacheError;
use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};
use crate::hj::Accuracy;
use crate::hj::{DynTerm, SolveError};
use crate::model::{Expr, Model};
use crate::opt::plan::{ModelSource, Plan, Step, VehiclePlan};
use crate::results::{OutputError, PassKind};
use crate::source::Span;

#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    #[error("the specification has errors")]
    Analysis(Vec<Diagnostic>),
    #[error("{vehicle}: the {pass} pass failed: {source}")]
    Solve {
        vehicle: String,
        pass: PassKind,
        source: SolveError,
        /// Where in the source the failing step comes from (the first is the primary label);
        /// empty until [`VerifyError::at_step`] or the caller attaches them.
        labels: Vec<(Span, String)>,
    },
    /// A model's dynamics are not finite at a grid node (a division by zero, …).
    #[error("the dynamics of model `{}` are not finite", .0.model)]
    Dynamics(Box<DynamicsFailure>),
    #[error(transparent)]
    Cache(#[from] CacheError),
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Stopped from outside before a pass ([`super::progress::Progress::with_interrupt`]).
    #[error("the run was interrupted")]
    Interrupted,
    #[error("{vehicle}: {what}")]
    Unsupported {
        vehicle: String,
        what: String,
        /// Where the vehicle names the model at fault, when it is a user's choice.
        span: Option<Span>,
    },
}

impl IntoDiagnostic for VerifyError {
    fn into_diagnostic(self) -> Diagnostic {
        match self {
            VerifyError::Analysis(mut ds) => {
                ds.retain(Diagnostic::is_error);
                ds.into_iter()
                    .next()
                    .unwrap_or_else(|| Diagnostic::internal("analysis failed without an error diagnostic"))
            }
            VerifyError::Solve { vehicle, pass, source, labels } => {
                let code = source.code();
                let help = match &source {
                    SolveError::TooManySteps { .. } | SolveError::MemoryLimit { .. } => {
                        "coarsen the grid with `--grid AXIS=N,...` or `--grid-scale F`, or lower the model's speeds"
                    }
                    SolveError::NonFinite { .. } => {
                        "check the sets and the model for values that overflow; run with a coarser grid to see \
                         whether the failure depends on it"
                    }
                    _ => "coarsen the grid with `--grid AXIS=N,...` or `--grid-scale F`, or check the model",
                };
                let mut d = Diagnostic::error(code, format!("the {pass} pass of `{vehicle}` failed"))
                    .with_note(source.to_string())
                    .with_help(help);
                let mut labels = labels.into_iter();
                if let Some((span, msg)) = labels.next() {
                    d = d.with_primary(span, msg);
                }
                for (span, msg) in labels {
                    d = d.with_secondary(span, msg);
                }
                d
            }
            VerifyError::Dynamics(f) => f.into_diagnostic(),
            VerifyError::Cache(e) => e.into_diagnostic(),
            VerifyError::Output(e) => e.into_diagnostic(),
            VerifyError::Interrupted => Diagnostic::error(Code::E0409, "the run was interrupted")
                .with_note("it was asked to stop (Ctrl-C) and stopped before its next pass"),
            VerifyError::Unsupported { vehicle, what, span } => {
                let d = Diagnostic::error(Code::E0505, format!("`{vehicle}` cannot be executed: {what}"));
                match span {
                    Some(span) => d.with_primary(span, "this model").with_help(
                        "give every vehicle a model with the same grid and position axes `position (x, y);`",
                    ),
                    None => d.with_help("simplify the specification, or run `islc tlt` to see the plan"),
                }
            }
        }
    }
}

/// `W0501: message (note; note)`.
pub fn warning_line(d: &Diagnostic) -> String {
    let mut s = format!("{}: {}", d.code, d.message);
    if !d.notes.is_empty() {
        s.push_str(&format!(" ({})", d.notes.join("; ")));
    }
    s
}

/// W0503: the vehicle's forward tube never meets its exit for long enough.
pub(super) fn no_arrival_warning(vehicle: &str) -> Diagnostic {
    Diagnostic::warning(Code::W0503, format!("`{vehicle}` has no arrival window"))
        .with_note("its forward tube never meets the exit for long enough")
        .with_note("it is infeasible and not admitted: lower-priority vehicles are verified without it")
}

/// W0506: `--accuracy low` or `medium` on a run in which some vehicle avoids another's
/// corridor (or the manager's reservations): the whole run is solved at `high`.
pub fn accuracy_raised_warning(asked: Accuracy, avoided: &[String]) -> Diagnostic {
    let whose = if avoided.is_empty() {
        "the manager's reservations".to_string()
    } else {
        format!(
            "the corridors of {}",
            avoided.iter().map(|v| format!("`{v}`")).collect::<Vec<_>>().join(", ")
        )
    };
    Diagnostic::warning(Code::W0506, format!("accuracy `{}` raised to `high`", asked.name()))
        .with_note(format!("lower vehicles avoid {whose}, and a corridor must cover every position its vehicle may truly take"))
        .with_note("at `low` and `medium` the forward front lags more than the danger margins keep (first-order upwind by up to 15 cells in a lane two cells wide), so a corridor solved there would admit lower vehicles where a higher one can be")
        .with_help("for a quicker look, coarsen the grid instead (`--grid-scale 0.5`): every grid keeps the guarantee")
}

impl VerifyError {
    /// Attach the source of the step that failed: the part of the specification the step
    /// computes, the vehicle's model and the model's grid. A non-finite dynamics error
    /// becomes [`VerifyError::Dynamics`], labelled at the equation.
    pub(super) fn at_step(self, plan: &Plan, v: &VehiclePlan, step: &Step) -> VerifyError {
        match self {
            VerifyError::Solve { vehicle, pass, source, labels } if labels.is_empty() => {
                let Some(pm) = plan.models.iter().find(|m| m.id == v.model) else {
                    return VerifyError::Solve { vehicle, pass, source, labels };
                };
                if matches!(source, SolveError::NonFiniteDynamics { .. }) {
                    return dynamics_error(plan, &pm.model, &pm.source, v.model, source);
                }
                let origin = step.origin.span();
                let grid = pm.source.grid;
                let what = format!("`{vehicle}`'s {pass} pass computes this");
                let grid_label = format!("the grid of `{}`", pm.model.name);
                let mut labels = Vec::new();
                let grid_first = matches!(
                    source,
                    SolveError::TooManySteps { .. }
                        | SolveError::MemoryLimit { .. }
                        | SolveError::AxisTooSmall { .. }
                        | SolveError::BadAxisBounds { .. }
                );
                let (a, b) = ((origin, what), (grid, grid_label));
                let (first, second) = if grid_first { (b, a) } else { (a, b) };
                for (span, msg) in [first, second] {
                    if let Some(span) = span {
                        labels.push((span, msg));
                    }
                }
                if let Some(span) = v.source.model {
                    labels.push((span, format!("`{vehicle}` uses this model")));
                }
                VerifyError::Solve { vehicle, pass, source, labels }
            }
            e => e,
        }
    }
}

/// A model's dynamics, not finite at a grid node: the facts for the diagnostic.
#[derive(Debug)]
pub struct DynamicsFailure {
    pub model: String,
    /// The state whose equation fails, e.g. `theta`.
    pub state: String,
    pub term: DynTerm,
    /// The grid node, on the axes the failing coefficient depends on: `y = 0 m`.
    pub at: Vec<String>,
    /// What makes it non-finite (`a division by zero`), when it can be told.
    pub cause: Option<String>,
    pub equation: Option<Span>,
    /// The vehicles that use the model, with where they name it.
    pub users: Vec<(String, Option<Span>)>,
}

/// Turn a [`SolveError::NonFiniteDynamics`] of `model` into a [`VerifyError::Dynamics`].
pub(super) fn dynamics_error(
    plan: &Plan,
    model: &Model,
    src: &ModelSource,
    id: crate::check::hir::ModelId,
    e: SolveError,
) -> VerifyError {
    let SolveError::NonFiniteDynamics { row, term, state, axes } = &e else {
        return VerifyError::Solve {
            vehicle: model.name.clone(),
            pass: PassKind::Offline,
            source: e,
            labels: vec![],
        };
    };
    let dy = &model.dynamics;
    let exprs: Vec<&Expr> = match term {
        DynTerm::Drift => dy.f.get(*row).into_iter().collect(),
        DynTerm::Control(j) => dy.g.get(*row).and_then(|r| r.get(*j)).into_iter().collect(),
        DynTerm::Disturbance(k) => dy.h.get(*row).and_then(|r| r.get(*k)).into_iter().collect(),
        DynTerm::Dissipation => {
            dy.f.get(*row)
                .into_iter()
                .chain(dy.g.get(*row).into_iter().flatten())
                .chain(dy.h.get(*row).into_iter().flatten())
                .collect()
        }
    };
    let z: Vec<f64> = if state.len() == model.dim() { state.clone() } else { vec![0.0; model.dim()] };
    let cause = exprs.iter().find_map(|e| e.non_finite_cause(&z));
    let at = axes
        .iter()
        .filter_map(|&a| {
            let s = model.states.get(a)?;
            let factor = crate::check::units::parse_unit(&s.unit).map_or(1.0, |u| u.factor);
            Some(format!("{} = {} {}", s.name, crate::check::sets::fmt(z[a] / factor), s.unit))
        })
        .collect();
    VerifyError::Dynamics(Box::new(DynamicsFailure {
        model: model.name.clone(),
        state: model.states.get(*row).map_or_else(|| format!("state {row}"), |s| s.name.clone()),
        term: *term,
        at,
        cause,
        equation: src.equations.get(*row).copied(),
        users: plan
            .vehicles
            .iter()
            .filter(|v| v.model == id)
            .map(|v| (v.name.clone(), v.source.model))
            .collect(),
    }))
}

impl IntoDiagnostic for DynamicsFailure {
    fn into_diagnostic(self) -> Diagnostic {
        let who = match self.users.as_slice() {
            [(v, _)] => format!("vehicle `{v}`"),
            [] => format!("model `{}`", self.model),
            vs => format!(
                "vehicles {}",
                vs.iter().map(|(v, _)| format!("`{v}`")).collect::<Vec<_>>().join(", ")
            ),
        };
        let at =
            if self.at.is_empty() { "everywhere".to_string() } else { format!("at {}", self.at.join(", ")) };
        let what = match self.term {
            DynTerm::Drift | DynTerm::Dissipation => format!("`{}'`", self.state),
            DynTerm::Control(_) | DynTerm::Disturbance(_) => {
                format!("an input's coefficient in `{}'`", self.state)
            }
        };
        let cause = self
            .cause
            .as_ref()
            .map_or_else(|| format!("{what} is not finite"), |c| format!("{what} has {c}"));
        let mut d =
            Diagnostic::error(Code::E0403, format!("the dynamics of {who} are not finite {at}: {cause}"));
        if let Some(span) = self.equation {
            d = d.with_primary(span, format!("not finite {at}"));
        }
        for (v, span) in self.users {
            if let Some(span) = span {
                d = d.with_secondary(span, format!("`{v}` uses model `{}`", self.model));
            }
        }
        d.with_note("the solver evaluates the dynamics at every grid node")
            .with_help("make the right-hand side finite on the whole grid, e.g. by moving the grid's bounds off the singularity")
    }
}
