//! `islc verify`: runs an optimized plan with the HJ runtime and writes what it found.
//!
//! One job per file:
//!
//! - [`run`]: the entry points ([`verify`]: lower, optimize, execute; [`execute`]: a plan),
//!   the vehicle loop and the run's report; the module doc describes the passes.
//! - `exec`: the interpreter in parts: its `Context` (options, solver, models, clock, hooks;
//!   read-only once built), its `Nodes` (values and liveness) and `Exec`, which owns both with
//!   the run's warnings and admissions; set operations, whole-horizon tubes and the solver call.
//! - `dispatch`: each plan step to the phase that computes it.
//! - `online`: danger sets from the admitted higher-priority corridors ([`danger`] holds the
//!   geometry: sweeping, inflation, margins) and the online pass over `[0, t_b]`.
//! - `corridor`: departure and arrival windows, forward and backward corridor tubes, the
//!   cell-wise corridor node ([`cells`]), corridors in the cache.
//! - `verdict`: a vehicle's verdict, its reason and its report; `emit`: its files.
//! - [`keys`]: cache keys; [`cache`]: the tube cache (checksums, corrupt entries reported,
//!   never trusted); [`error`]: [`VerifyError`] and run warnings.
//! - the results directory (report, manifest, tubes as `.npy`, projections, the terminal
//!   table) is [`crate::results`]'s, which this module writes through; [`progress`]: per-pass progress; [`field`]: node values; [`window`]:
//!   departure and arrival windows.
//!
//! Exit codes are defined once, in [`crate::exit`], and recorded in every report.

pub mod cells;
mod corridor;
pub mod danger;
mod dispatch;
mod emit;
pub mod error;
mod exec;
mod external;
pub mod field;
pub mod hooks;
pub mod keys;
mod online;
mod options;
pub mod progress;
pub mod run;
mod verdict;
pub mod window;

pub use error::VerifyError;
pub use options::RunOptions;
pub use run::{Outcome, check_memory, execute, verify};
