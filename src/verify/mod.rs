//! The parts of `islc verify` that surround the numeric runtime: the tube cache, the
//! results directory (report, manifest, tubes as `.npy`), and progress reporting.
//!
//! The executor (which runs a plan vehicle by vehicle with `hj`) is written against these:
//!
//! - [`cache`]: [`cache::Cache`] stores offline tubes under the optimizer's content key;
//!   lookups verify a checksum and report corrupt entries instead of trusting them.
//! - [`output`]: [`output::ResultsWriter`] writes tubes, 2-D outlines and boxes, then
//!   `manifest.json` and `report.json`; [`output::read_report`] / [`output::read_manifest`] read
//!   them back for `islc plot` and later `islc query`; [`output::human_summary`] formats the
//!   terminal table.
//! - [`progress`]: per-pass progress (bar on a terminal, plain lines otherwise, nothing when
//!   quiet) behind a `FnMut(done, total)` callback the runtime calls per output sample.
//!
//! Exit codes of `islc verify` ([`output::EXIT_FEASIBLE`], [`output::EXIT_INFEASIBLE`],
//! [`output::EXIT_ERROR`]) are defined in [`output`] and recorded in every report.

pub mod cache;
pub mod cells;
pub mod danger;
pub mod field;
pub mod output;
pub mod progress;
pub mod run;
pub mod window;
