//! `islc check FILE... [--format human|json|short|github|sarif] [--deny-warnings] [--color auto|always|never]`

use super::{ColorChoice, EXIT_ERRORS, EXIT_OK, EXIT_USAGE, Format};
use crate::diagnostic::{render, sarif};
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    /// The `.isl` files to check
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output format of the diagnostics
    #[arg(long, value_enum, default_value = "human")]
    pub format: Format,
    /// Treat warnings as errors (exit 1 when there are any)
    #[arg(long)]
    pub deny_warnings: bool,
    /// Colour of human output
    #[arg(long, value_enum, default_value = "auto")]
    pub color: ColorChoice,
}

/// Kept for `cli::verify`, which reads its file through this path; the function lives in
/// [`crate::source`].
pub use crate::source::read_source;

pub use crate::driver::check_file;

pub fn run(a: &CheckArgs) -> i32 {
    let mut code = EXIT_OK;
    let mut json_docs = Vec::new();
    let color = a.color.enabled();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut totals = (0usize, 0usize);
    let mut omitted_total = 0usize;
    for path in &a.files {
        let (map, diags) = match check_file(path) {
            Ok(x) => x,
            Err(msg) => {
                eprintln!("islc: error[E0701]: {msg}");
                code = EXIT_USAGE;
                continue;
            }
        };
        let errors = diags.iter().filter(|d| d.is_error()).count();
        let warnings = diags.len() - errors;
        totals.0 += errors;
        totals.1 += warnings;
        if (errors > 0 || (a.deny_warnings && warnings > 0)) && code == EXIT_OK {
            code = EXIT_ERRORS;
        }
        let (shown, omitted) = render::cap(&diags);
        let file = path.display().to_string();
        match a.format {
            Format::Human => {
                eprint!("{}", render::human(&map, shown, color));
                if omitted > 0 {
                    eprintln!("note: {}", render::omitted_note(&file, omitted));
                }
                if errors + warnings > 0 {
                    eprintln!("{}: {}", path.display(), summary(errors, warnings));
                }
            }
            Format::Short => {
                let _ = write!(out, "{}", render::short(&map, shown));
                if omitted > 0 {
                    let _ = writeln!(out, "{file}: note: {}", render::omitted_note(&file, omitted));
                }
            }
            Format::Github => {
                let _ = write!(out, "{}", render::github(&map, shown));
                if omitted > 0 {
                    let _ = writeln!(
                        out,
                        "::notice file={}::{}",
                        render::github_property(&file),
                        render::omitted_note(&file, omitted)
                    );
                }
            }
            Format::Json => {
                json_docs.extend(shown.iter().map(|d| render::json_value(&map, d)));
                omitted_total += omitted;
            }
            Format::Sarif => json_docs.extend(shown.iter().map(|d| sarif::result(&map, d))),
        }
    }
    if a.format == Format::Json {
        // `errors` and `warnings` count every diagnostic; `omitted` those beyond the per-file cap.
        let doc = serde_json::json!({
            "diagnostics": json_docs, "errors": totals.0, "warnings": totals.1, "omitted": omitted_total
        });
        let _ = writeln!(out, "{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
    }
    if a.format == Format::Sarif {
        let doc = sarif::log(json_docs, sarif::cwd_uri().as_deref());
        let _ = writeln!(out, "{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
    }
    code
}

fn summary(errors: usize, warnings: usize) -> String {
    let plural = |n: usize, w: &str| format!("{n} {w}{}", if n == 1 { "" } else { "s" });
    match (errors, warnings) {
        (0, w) => plural(w, "warning"),
        (e, 0) => plural(e, "error"),
        (e, w) => format!("{}, {}", plural(e, "error"), plural(w, "warning")),
    }
}
