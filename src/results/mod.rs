//! The results directory of `islc verify --out DIR`, and its one owner: the types of the report
//! and the manifest, the writer `verify` uses, and the reader ([`guard`]) through which `plot`,
//! `query`, `simulate`, the manager's replay and the Python package read it, as untrusted input.
//!
//! ```text
//! DIR/report.json      verdicts, entry fractions, t_a, t_b, pass times and cache hits, the run's
//!                      settings (input, grid, scheme, threads, cache) and the exit code's meaning
//! DIR/manifest.json    axes (name, unit, bounds, count, periodic), sample times, one entry per
//!                      saved array (tubes, x–y outlines) and the entry/exit boxes as polygons
//! DIR/<vehicle>.<kind>.npy      tubes: f32, shape [n_times, n_1, ..., n_d], C order
//! DIR/<vehicle>.<kind>_xy.npy   x–y arrays: [n_times, n_x, n_y] tubes or [n_x, n_y] outlines
//! DIR/<vehicle>.trajectories.json, DIR/joint.trajectories.json   written by `islc simulate`
//! ```
//!
//! Every array is an implicit surface: a value `≤ 0` means "inside". Axis order in the arrays is
//! state order (the manifest's `axes`), after the leading time axis for tubes; x–y arrays are
//! indexed `[.., i_x, i_y]` with `x`, `y` the manifest's `position_axes`. All files are written
//! to a temporary name in `DIR` and renamed, and `manifest.json` and `report.json` last, so a
//! reader never sees a manifest naming an incomplete file. Only the files the manifest lists
//! belong to the run; files of an earlier run in the same directory are not removed.
//!
//! Exit codes of `islc verify`, also recorded in each report: [`EXIT_FEASIBLE`] (0) when every
//! vehicle is feasible, [`EXIT_INFEASIBLE`] (3) when the run completed and some vehicle is not,
//! [`EXIT_ERROR`] (1) on errors (no report is written then).

/// The exit codes of `islc verify` (defined in [`crate::exit`]).
pub use crate::exit::{ERRORS as EXIT_ERROR, INFEASIBLE as EXIT_INFEASIBLE, OK as EXIT_FEASIBLE};

/// Name of the report file in a results directory.
pub const REPORT_FILE: &str = "report.json";
/// Name of the manifest file in a results directory.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Version of the report and manifest layout; bumped on incompatible changes.
pub const RESULTS_FORMAT_VERSION: u32 = 1;
/// numpy's dtype string of every saved array (little-endian f32).
pub const DTYPE: &str = "<f4";

mod error;
pub mod guard;
mod human;
mod manifest;
mod project;
mod report;
#[cfg(test)]
pub(crate) mod tests;
mod track;
mod trajectories;
mod writer;

pub use error::*;
/// The readers: every reader of a results directory goes through the guard.
pub use guard::{read_manifest, read_report};
pub use human::*;
pub use manifest::*;
pub use project::*;
pub use report::*;
pub use track::Track;
pub use trajectories::*;
pub use writer::*;
