//! islc: the compiler and toolchain for the Intersection Safety Language (`.isl`).
//!
//! ```text
//! source ──syntax::parse──▶ Ast ──check::check_source──▶ Hir ──tlt::lower──▶ Tlt
//!        ──opt::analyze(hir, pipeline)──▶ optimized Tlt + opt::plan::Plan
//!        ──verify::run::verify (hj runtime)──▶ value functions, verdicts, results directory
//! ```
//!
//! The entry points, stage by stage:
//! - [`syntax::parse`]: one source of a [`source::SourceMap`] to an [`syntax::ast::File`];
//! - [`check::check_source`]: the root file and every module it `use`s (through a
//!   [`check::Loader`]) to a typed [`check::hir::Hir`], with every diagnostic sorted;
//! - [`tlt::lower`]: the HIR to the Temporal Logic Tree; [`tlt::validate::validate`] checks its
//!   invariants;
//! - [`opt::analyze`]: lowering, the named pass pipeline ([`opt::registry`]), the W03xx lints
//!   and [`opt::plan::Plan::build`] in one call (what `islc check` and `islc tlt` run);
//! - [`verify::run::verify`]: checks nothing itself; it builds the plan and executes it
//!   ([`verify::run::execute`]) with the `hj` solver, the tube cache ([`cache`]) and
//!   the results directory's writer ([`results`]);
//! - [`driver`]: the front door every command, the Python API, the manager and the language
//!   server go through: [`driver::check_file`] (`islc check`), [`driver::load`] (read, check,
//!   grid override, memory budget: what every solve starts with);
//! - around them: [`fmt::format_source`] (the canonical layout, which never changes the checked
//!   meaning, [`fmt::meaning`]), [`lsp::serve`] (the language server's message loop),
//!   [`control`] and [`sim`] (queries and closed-loop simulation of a results directory, read
//!   through [`results::guard`]),
//!   [`plot`], and [`cli`] (one file per subcommand; every exit code is defined in [`exit`]).
//!
//! Each stage is a plain function from the previous stage's type to its own, plus diagnostics;
//! later stages run only when earlier ones reported no errors. Provenance runs the whole way:
//! every TLT node has an [`tlt::Origin`], every plan step keeps it ([`opt::plan::Step`]), the
//! plan keeps its models' equation and grid spans and its vehicles' ([`opt::plan::ModelSource`],
//! [`opt::plan::VehicleSource`]), and a runtime failure ([`hj::SolveError`]) becomes a
//! [`verify::VerifyError`] labelled at them, so an E04xx points at the user's source. Sources are read in one place,
//! [`source::read_source`] (regular files within a size limit, [`fsread`]); the library does no
//! other file I/O except where a command asks it to (the verifier's cache and results, `fmt`'s
//! atomic rewrite), and never panics on user input.

#![deny(unsafe_code)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]
#![warn(clippy::todo, clippy::dbg_macro)]

pub mod api;
pub mod cache;
pub mod check;
#[cfg(feature = "cli")]
pub mod cli;
pub mod control;
pub mod diagnostic;
pub mod driver;
pub mod exit;
pub mod fmt;
pub mod fsread;
pub mod hj;
#[cfg(feature = "import")]
pub mod import;
#[cfg(feature = "lsp")]
pub mod lsp;
#[cfg(all(target_os = "linux", target_endian = "little"))]
pub mod mapped;
pub mod model;
pub mod opt;
#[cfg(feature = "plot")]
pub mod plot;
pub mod results;
#[cfg(feature = "serve")]
pub mod serve;
pub mod sim;
pub mod source;
pub mod syntax;
pub mod tlt;
pub mod verify;
#[cfg(feature = "serve")]
pub mod view;

/// The library's own unit tests run with the allocator that frees the cache's file-backed tubes
/// ([`mapped`]), as the `islc` binary does; the library itself installs none (an embedder keeps
/// its own, and then cache entries are read rather than mapped).
#[cfg(all(test, target_os = "linux", target_endian = "little"))]
#[global_allocator]
static ALLOCATOR: mapped::Allocator = mapped::Allocator;
