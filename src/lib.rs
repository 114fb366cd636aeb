//! islc: the compiler and toolchain for the Intersection Safety Language (`.isl`).
//!
//! ```text
//! source ──syntax::parse──▶ Ast ──check::check──▶ Hir ──tlt::lower──▶ Tlt
//!        ──opt::run(pipeline)──▶ Tlt/Plan ──hj (runtime)──▶ value functions ──verify──▶ report
//! ```
//!
//! Each stage is a plain function from the previous stage's type to its own, plus diagnostics;
//! later stages run only when earlier ones reported no errors. The library does no file I/O
//! except where the CLI asks it to (`cli/`), and never panics on user input.

#![deny(unsafe_code)]
#![cfg_attr(not(test), deny(clippy::unwrap_used))]
#![warn(clippy::todo, clippy::dbg_macro)]

pub mod api;
pub mod check;
pub mod cli;
pub mod control;
pub mod diagnostic;
pub mod exit;
pub mod fmt;
pub mod fsread;
pub mod hj;
pub mod lsp;
pub mod model;
pub mod opt;
pub mod plot;
pub mod results_guard;
pub mod serve;
pub mod sim;
pub mod source;
pub mod syntax;
pub mod tlt;
pub mod verify;
