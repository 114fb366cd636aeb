//! Errors of the results directory (E06xx).

use std::io;
use std::path::PathBuf;

use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("cannot write `{}`: {source}", path.display())]
    Write { path: PathBuf, source: io::Error },
    #[error("cannot read `{}`: {source}", path.display())]
    Read { path: PathBuf, source: io::Error },
    #[error("`{}` is not a valid islc results file: {reason}", path.display())]
    Malformed { path: PathBuf, reason: String },
    #[error("unknown vehicle `{vehicle}` (the manifest lists {known:?})")]
    UnknownVehicle { vehicle: String, known: Vec<String> },
    #[error("array for `{what}` has shape {found:?}, expected {expected:?}")]
    Shape { what: String, found: Vec<usize>, expected: Vec<usize> },
    #[error("invalid results layout: {reason}")]
    Layout { reason: String },
    #[error("the results need about {} and `{}` has {} free", human_bytes(*need), dir.display(), human_bytes(*free))]
    NoSpace { dir: PathBuf, need: u64, free: u64 },
}

/// Byte counts for people: one formatter for the whole tool (binary units, as the size flags
/// such as `--max-memory` read them).
pub use crate::hj::memory::human_bytes;

/// The bytes a results directory still needs for `planned` files (name, size), given the sizes
/// of files already there that they replace: the new sizes, less what the replaced files free,
/// plus the largest file (it is written beside the one it replaces before the rename).
pub fn space_needed(planned: &[(String, u64)], existing: impl Fn(&str) -> u64) -> u64 {
    let new: u64 = planned.iter().map(|(_, n)| n).sum();
    let freed: u64 = planned.iter().map(|(f, _)| existing(f)).sum();
    let largest = planned.iter().map(|(_, n)| *n).max().unwrap_or(0);
    let need = new.saturating_sub(freed);
    if freed > 0 { need + largest } else { need }
}

impl IntoDiagnostic for OutputError {
    fn into_diagnostic(self) -> Diagnostic {
        match self {
            OutputError::Write { .. } => Diagnostic::error(Code::E0502, "cannot write the results directory")
                .with_note(self.to_string())
                .with_help("choose another directory with `--out DIR`"),
            OutputError::NoSpace { .. } => {
                Diagnostic::error(Code::E0502, "not enough free space for the results directory")
                    .with_note(self.to_string())
                    .with_note("checked before solving, so no work is lost")
                    .with_help(
                        "free some space, choose another directory with `--out DIR`, or coarsen the grid",
                    )
            }
            OutputError::Read { .. } | OutputError::Malformed { .. } => {
                Diagnostic::error(Code::E0503, "cannot read the results directory")
                    .with_note(self.to_string())
                    .with_help("give a directory written by `islc verify --out DIR`, or run it again")
            }
            OutputError::UnknownVehicle { .. } | OutputError::Shape { .. } | OutputError::Layout { .. } => {
                Diagnostic::internal(format!("results writer misused: {self}"))
            }
        }
    }
}
