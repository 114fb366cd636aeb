//! `islc fmt FILE|DIR... [--check] [--ascii|--unicode]`
//!
//! Directories are searched recursively for `*.isl` files (in sorted order). Without `--check`
//! changed files are rewritten in place; with `--check` nothing is written, every file that
//! would change is listed on stdout and the exit code is 1. A file with errors (syntax or check)
//! is never rewritten: its diagnostics go to stderr and the exit code is 1, also when it is
//! already in the canonical layout. A file is written only
//! when its checked meaning ([`crate::fmt::meaning`]) is the same before and after, and then
//! atomically: a temporary file in the same directory, fsync, rename over the original (a full
//! disk or a kill mid-write leaves the original intact).

use super::{EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use crate::check::FsLoader;
use crate::diagnostic::render;
use crate::fmt::{OpStyle, Options, format_source, meaning};
use crate::source::SourceMap;
use crate::source::read_source;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Replace `path`'s contents with `text` (or create it) without ever leaving it truncated: write a temporary
/// file next to it (same file system, so the rename is atomic), copy the permissions, fsync,
/// rename, fsync the directory. A symbolic link is followed: its target is replaced.
pub fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    // An existing file keeps its permissions (and a link its target); a new one is made 0644,
    // not the temporary file's private 0600.
    let (target, permissions) = match std::fs::canonicalize(path) {
        Ok(t) => {
            let p = std::fs::metadata(&t)?.permissions();
            (t, Some(p))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => (path.to_path_buf(), None),
        Err(e) => return Err(e),
    };
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::Builder::new().prefix(".islc-fmt-").suffix(".tmp").tempfile_in(dir)?;
    tmp.write_all(text.as_bytes())?;
    match permissions {
        Some(p) => tmp.as_file().set_permissions(p)?,
        #[cfg(unix)]
        None => {
            use std::os::unix::fs::PermissionsExt;
            tmp.as_file().set_permissions(std::fs::Permissions::from_mode(0o644))?
        }
        #[cfg(not(unix))]
        None => {}
    }
    tmp.as_file().sync_all()?;
    tmp.persist(&target).map_err(|e| e.error)?;
    if let Ok(d) = std::fs::File::open(dir) {
        // Best effort: not every platform can fsync a directory.
        let _ = d.sync_all();
    }
    Ok(())
}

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
                eprintln!("islc: error[E0701]: {msg}");
                code = EXIT_USAGE;
                continue;
            }
        };
        let mut map = SourceMap::new();
        let name = path.display().to_string();
        let id = map.add(name.clone(), text, false);
        let color = crate::cli::ColorChoice::Auto.enabled();
        let refuse = |map: &SourceMap, diags: &[crate::diagnostic::Diagnostic], why: &str| {
            eprint!("{}", render::human(map, render::cap(diags).0, color));
            eprintln!("{}: not formatted ({why})", path.display());
        };
        let formatted = match format_source(&map, id, &opts) {
            Ok(f) => f,
            Err(diags) => {
                refuse(&map, &diags, "syntax errors");
                code = code.max(EXIT_ERRORS);
                continue;
            }
        };
        // Only a file that checks is rewritten, and only if the rewrite keeps its meaning; a file
        // already in the canonical layout that has errors fails too (its diagnostics, exit 1).
        let canonical = formatted == map.get(id).text;
        let keep_names = style == OpStyle::Keep;
        let before = match meaning(&mut map, id, &FsLoader, keep_names) {
            Ok(m) => m,
            Err(diags) if canonical => {
                eprint!("{}", render::human(&map, render::cap(&diags).0, color));
                eprintln!("{}: already formatted, but it has errors", path.display());
                code = code.max(EXIT_ERRORS);
                continue;
            }
            Err(diags) => {
                refuse(&map, &diags, "it has errors; fix them first");
                code = code.max(EXIT_ERRORS);
                continue;
            }
        };
        if canonical {
            continue;
        }
        let mut after_map = SourceMap::new();
        let after_id = after_map.add(name.clone(), formatted.clone(), false);
        if meaning(&mut after_map, after_id, &FsLoader, keep_names).ok().as_ref() != Some(&before) {
            let d = crate::diagnostic::Diagnostic::internal(format!(
                "formatting `{name}` would change its meaning; the file was left unchanged"
            ));
            refuse(&map, &[d], "internal error");
            code = code.max(EXIT_ERRORS);
            continue;
        }
        if a.check {
            println!("{}", path.display());
            if code == EXIT_OK {
                code = EXIT_ERRORS;
            }
        } else if let Err(e) = write_atomic(path, &formatted) {
            eprintln!("islc: error: cannot write `{}`: {e}", path.display());
            code = EXIT_USAGE;
        }
    }
    code
}
