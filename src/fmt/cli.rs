//! `islc fmt FILE|DIR... [--check] [--ascii|--unicode]`
//!
//! Directories are searched recursively for `*.isl` files (in sorted order). Without `--check`
//! changed files are rewritten in place; with `--check` nothing is written, every file that
//! would change is listed on stdout and the exit code is 1. A file with syntax errors is never
//! rewritten: its diagnostics go to stderr and the exit code is 1.

use super::{OpStyle, Options, format_source};
use crate::cli::check::read_source;
use crate::cli::{EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use crate::diagnostic::render;
use crate::source::SourceMap;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct FmtArgs {
    /// The `.isl` files (or directories searched for them) to format
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Write nothing; list the files that would change and exit 1 if there are any
    #[arg(long)]
    pub check: bool,
    /// Print every operator as an ASCII word (`and`, `always`, `<=`, `in`, `pi`)
    #[arg(long, conflicts_with = "unicode")]
    pub ascii: bool,
    /// Print every operator as a Unicode symbol (`∧`, `□`, `≤`, `∈`, `π`)
    #[arg(long)]
    pub unicode: bool,
    /// Line width beyond which formulas and parameter lists are broken
    #[arg(long, default_value_t = 100)]
    pub width: usize,
}

fn collect(path: &Path, out: &mut Vec<PathBuf>) -> Result<(), String> {
    if !path.is_dir() {
        out.push(path.to_path_buf());
        return Ok(());
    }
    let rd = std::fs::read_dir(path).map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect(&p, out)?;
        } else if p.extension().is_some_and(|x| x == "isl") {
            out.push(p);
        }
    }
    Ok(())
}

pub fn run(a: &FmtArgs) -> i32 {
    let style = if a.ascii {
        OpStyle::Ascii
    } else if a.unicode {
        OpStyle::Unicode
    } else {
        OpStyle::Keep
    };
    let opts = Options { style, width: a.width.max(20) };
    let mut files = Vec::new();
    let mut code = EXIT_OK;
    for p in &a.files {
        if let Err(msg) = collect(p, &mut files) {
            eprintln!("islc: error: {msg}");
            code = EXIT_USAGE;
        }
    }
    for path in &files {
        let text = match read_source(path) {
            Ok(t) => t,
            Err(msg) => {
                eprintln!("islc: error: {msg}");
                code = EXIT_USAGE;
                continue;
            }
        };
        let mut map = SourceMap::new();
        let id = map.add(path.display().to_string(), text, false);
        let formatted = match format_source(&map, id, &opts) {
            Ok(f) => f,
            Err(diags) => {
                eprint!("{}", render::human(&map, &diags, crate::cli::ColorChoice::Auto.enabled()));
                eprintln!("{}: not formatted (syntax errors)", path.display());
                if code == EXIT_OK {
                    code = EXIT_ERRORS;
                }
                continue;
            }
        };
        if formatted == map.get(id).text {
            continue;
        }
        if a.check {
            println!("{}", path.display());
            if code == EXIT_OK {
                code = EXIT_ERRORS;
            }
        } else if let Err(e) = std::fs::write(path, &formatted) {
            eprintln!("islc: error: cannot write `{}`: {e}", path.display());
            code = EXIT_USAGE;
        }
    }
    code
}
