//! How a plan is run: the options every entry point of [`super::run`] takes.

use crate::cache::Cache;
use crate::hj::Accuracy;
use std::path::PathBuf;

/// How to run.
#[derive(Debug)]
pub struct RunOptions {
    pub accuracy: Accuracy,
    /// `None`: `--no-cache` (or the cache is unavailable).
    pub cache: Option<Cache>,
    /// The results directory; `None` writes no files.
    pub out: Option<PathBuf>,
    /// The input file as given (recorded in the report).
    pub input: String,
    /// Whether `--grid` / `--grid-scale` changed the file's grid.
    pub grid_overridden: bool,
}
