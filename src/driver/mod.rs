//! The library's front door, as far as it goes today: reading and checking a file the way
//! `islc check` does, and the grid a run solves on as the user overrides it. Every command, the
//! Python API and the manager reach the front end through here (or through [`crate::verify`]).

pub mod grid;

use crate::check::{FsLoader, check_source};
use crate::diagnostic::Diagnostic;
use crate::source::{SourceMap, read_source};

/// Check one file as `islc check` does (the front end, then lowering, optimization and their
/// lints, E03xx and W03xx): its source map and sorted diagnostics. `Err` is the read error
/// (E0701's message).
pub fn check_file(path: &std::path::Path) -> Result<(SourceMap, Vec<Diagnostic>), String> {
    let text = read_source(path)?;
    let mut map = SourceMap::new();
    let id = map.add(path.display().to_string(), text, false);
    let (hir, mut diags) = check_source(&mut map, id, &FsLoader);
    // Lower, optimize and lint (E03xx, W03xx); the pipeline name is a constant that exists.
    if let Some(Ok(a)) = hir.as_ref().map(|h| crate::opt::analyze(h, "default")) {
        diags.extend(a.diagnostics.sorted());
    }
    Ok((map, diags.sorted()))
}
