//! The errors and run-level warnings of `islc verify`.

use super::cache::CacheError;
use super::output::{OutputError, PassKind};
use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};
use crate::hj::SolveError;

#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    #[error("the specification has errors")]
    Analysis(Vec<Diagnostic>),
    #[error("{vehicle}: the {pass} pass failed: {source}")]
    Solve { vehicle: String, pass: PassKind, source: SolveError },
    #[error(transparent)]
    Cache(#[from] CacheError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{vehicle}: {what}")]
    Unsupported { vehicle: String, what: String },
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
            VerifyError::Solve { vehicle, pass, source } => {
                let code = source.code();
                Diagnostic::error(code, format!("the {pass} pass of `{vehicle}` failed"))
                    .with_note(source.to_string())
                    .with_help(
                        "coarsen the grid with `--grid AXIS=N,...` or `--grid-scale F`, or check the model",
                    )
            }
            VerifyError::Cache(e) => e.into_diagnostic(),
            VerifyError::Output(e) => e.into_diagnostic(),
            VerifyError::Unsupported { vehicle, what } => {
                Diagnostic::error(Code::E0505, format!("`{vehicle}` cannot be executed: {what}"))
                    .with_help("simplify the specification, or run `islc tlt` to see the plan")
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
