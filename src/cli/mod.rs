//! The `islc` command line (clap). Exit codes: 0 no errors; 1 errors (or warnings with
//! `--deny-warnings`); 2 usage or I/O error. A closed stdout ends any command quietly (exit 0).
//!
//! Each subcommand lives in its own file; `check` is [`check`].

pub mod batch;
pub mod cache;
pub mod check;
pub mod completions;
pub mod fmt;
pub mod grid;
pub mod import;
pub mod plot;
pub mod query;
pub mod serve;
pub mod simulate;
pub mod tlt;
pub mod traffic;
pub mod verify;
pub mod view;

use clap::{Parser, Subcommand, ValueEnum};

#[derive(Parser, Debug)]
#[command(name = "islc", version, about = "The Intersection Safety Language compiler and toolchain")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Parse, check and lint `.isl` files (no PDE solve).
    Check(check::CheckArgs),
    /// Print the Temporal Logic Tree of a file, before or after optimization.
    Tlt(tlt::TltArgs),
    /// Verify a scenario: solve every vehicle's tubes, write results, print verdicts
    /// (exit 0 all feasible, 3 some infeasible, 1 errors, 2 usage).
    Verify(verify::VerifyArgs),
    /// Join the `--format json` summaries of a sharded `islc verify` into the batch's (exit:
    /// the batch's worst, 1 when a shard is missing).
    MergeSummaries(batch::MergeArgs),
    /// Draw PNG figures of an `islc verify` results directory.
    Plot(plot::PlotArgs),
    /// Open an `islc verify` results directory in the browser (time slider, slices, queries),
    /// or write it as one self-contained HTML file with `--export`.
    View(view::ViewArgs),
    /// Format `.isl` files in the canonical layout (or check that they are).
    Fmt(fmt::FmtArgs),
    /// Run the Language Server Protocol server on stdin/stdout (for editors).
    Lsp,
    /// Value, optimal input and admissible input intervals of a vehicle at a state and time.
    Query(query::QueryArgs),
    /// Closed-loop simulation of a vehicle (or, with `--joint`, of all vehicles together with their
    /// pairwise separation) under optimal controllers, checked against the specifications
    /// (exit 0 all satisfy, 3 some do not, 1 errors, 2 usage).
    Simulate(simulate::SimulateArgs),
    /// Run the intersection manager: admit vehicles over HTTP as they arrive (the guide:
    /// docs/src/commands/serve.md).
    Serve(serve::ServeArgs),
    /// Poisson arrivals against a running manager, then the admitted vehicles replayed in the
    /// joint adversarial simulation (exit 0 no violation, 3 violations or mismatches).
    SimulateTraffic(traffic::TrafficArgs),
    /// List or clear the tube cache of `islc verify` (offline tubes and corridors).
    Cache(cache::CacheArgs),
    /// Import another format as `.isl` files (`islc import commonroad FILE.xml`: one formatted,
    /// checked file per intersection; exit 0 written, 1 errors in the input, 2 usage or I/O).
    Import(import::ImportArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(completions::CompletionsArgs),
    /// Print the manual page `islc.1` (roff), or write one page per subcommand with `--dir`.
    Man(completions::ManArgs),
}

/// How diagnostics are printed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// rustc-style reports with source excerpts (to stderr)
    Human,
    /// one JSON document for editors (to stdout)
    Json,
    /// `file:line:col: severity[code]: message`, one per line (to stdout)
    Short,
    /// GitHub Actions workflow commands (`::error file=...,line=...::message`, to stdout)
    Github,
    /// one SARIF 2.1.0 log for code-scanning services (to stdout)
    Sarif,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ColorChoice {
    Auto,
    Always,
    Never,
}

impl ColorChoice {
    pub fn enabled(self) -> bool {
        use std::io::IsTerminal;
        match self {
            ColorChoice::Always => true,
            ColorChoice::Never => false,
            ColorChoice::Auto => std::env::var_os("NO_COLOR").is_none() && std::io::stderr().is_terminal(),
        }
    }
}

/// Exit status of a command (defined in [`crate::exit`]).
/// Print why [`crate::driver::load`] gave no scenario (the diagnostics, then a usage error's
/// message); the exit code.
pub fn print_load_error(e: &crate::driver::LoadError, color: bool) -> i32 {
    match e {
        crate::driver::LoadError::Read(msg) => eprintln!("islc: error[E0701]: {msg}"),
        crate::driver::LoadError::Rejected { map, diagnostics, usage } => {
            if !diagnostics.is_empty() {
                eprint!("{}", crate::diagnostic::render::human(map, diagnostics, color));
            }
            if let Some(msg) = usage {
                eprintln!("islc: error: {msg}");
            }
        }
    }
    e.exit_code()
}

pub use crate::exit::{ERRORS as EXIT_ERRORS, OK as EXIT_OK, USAGE as EXIT_USAGE};

/// Run the command line and return the process exit code.
pub fn run(args: impl IntoIterator<Item = std::ffi::OsString>) -> i32 {
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_USAGE } else { EXIT_OK };
            let _ = e.print();
            return code;
        }
    };
    match cli.command {
        Command::Check(a) => check::run(&a),
        Command::Tlt(a) => tlt::run(&a),
        Command::Verify(a) => verify::run(&a),
        Command::MergeSummaries(a) => batch::run_merge(&a),
        Command::Plot(a) => plot::run(&a),
        Command::View(a) => view::run(&a),
        Command::Fmt(a) => fmt::run(&a),
        Command::Lsp => crate::lsp::run(),
        Command::Query(a) => query::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Serve(a) => serve::run(&a),
        Command::SimulateTraffic(a) => traffic::run(&a),
        Command::Cache(a) => cache::run(&a),
        Command::Import(a) => import::run(&a),
        Command::Completions(a) => completions::run_completions(&a),
        Command::Man(a) => completions::run_man(&a),
    }
}

/// Whether a panic is `println!`'s on a closed stdout (`islc simulate ... | head`).
fn is_broken_pipe(payload: &(dyn std::any::Any + Send)) -> bool {
    let msg = payload
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| payload.downcast_ref::<&str>().copied())
        .unwrap_or("");
    msg.starts_with("failed printing to std") && msg.contains("Broken pipe")
}

/// The binary's entry point. A closed stdout (the reader went away, as `head` does) is a
/// normal end: exit 0, quietly, instead of `println!`'s panic. (Rust ignores SIGPIPE, so the
/// write fails with EPIPE; resetting the signal would need `unsafe`.)
pub fn main() {
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !is_broken_pipe(info.payload()) {
            default_hook(info);
        }
    }));
    match std::panic::catch_unwind(|| run(std::env::args_os())) {
        Ok(code) => std::process::exit(code),
        Err(p) if is_broken_pipe(&*p) => std::process::exit(EXIT_OK),
        Err(p) => std::panic::resume_unwind(p),
    }
}
