//! `islc plot DIR [--out DIR]`: PNG figures of a results directory written by `islc verify`.
//! Exit codes: 0 figures written; 1 the directory cannot be read or a figure cannot be drawn.

use super::{ColorChoice, EXIT_ERRORS, EXIT_OK};
use crate::diagnostic::{IntoDiagnostic, render};
use crate::source::SourceMap;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// A results directory of `islc verify`
    pub dir: PathBuf,
    /// Where to write the figures [default: DIR/plots]
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Colour of diagnostics
    #[arg(long, value_enum, default_value = "auto")]
    pub color: ColorChoice,
}

pub fn run(a: &PlotArgs) -> i32 {
    match crate::plot::plot_dir(&a.dir, a.out.as_deref()) {
        Ok(files) => {
            for f in files {
                println!("{}", f.display());
            }
            EXIT_OK
        }
        Err(e) => {
            let map = SourceMap::new();
            eprint!("{}", render::human(&map, &[e.into_diagnostic()], a.color.enabled()));
            EXIT_ERRORS
        }
    }
}
