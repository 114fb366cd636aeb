//! `islc verify FILE... [--shard I/N | --shard auto]` (a batch: several files, or one shard of
//! them) and `islc merge-summaries SUMMARY...` (the shards' `--format json` documents joined).
//! The partition and the summary are [`crate::driver::batch`]'s.

use super::verify::{ReportFormat, VerifyArgs, file_stem, run_file};
use super::{EXIT_ERRORS, EXIT_USAGE};
use crate::driver::batch::{self, FileResult, Shard, Summary, Tubes};
use crate::driver::{LoadOptions, grid::GridOverride};
use crate::hj::Accuracy;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Whether an argument is a glob to expand: it names no existing path and holds `*`, `?` or `[`.
pub fn is_pattern(arg: &Path) -> bool {
    !arg.exists() && arg.to_string_lossy().contains(['*', '?', '['])
}

/// The inputs of a batch: each argument that names no existing path and holds a glob
/// character (`*`, `?`, `[`) is expanded (`**` crosses directories); the list is sorted and
/// without repeats, so the partition does not depend on the order of the arguments. `Err` is
/// the usage error's message (a bad pattern, or one that matches no file).
pub fn expand_inputs(args: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for a in args {
        if !is_pattern(a) {
            out.push(a.clone());
            continue;
        }
        let text = a.to_string_lossy();
        let paths = glob::glob(&text).map_err(|e| format!("invalid pattern `{text}`: {e}"))?;
        let before = out.len();
        for p in paths {
            let p = p.map_err(|e| {
                format!("cannot read `{}` while matching `{text}`: {}", e.path().display(), e.error())
            })?;
            if p.is_file() {
                out.push(p);
            }
        }
        if out.len() == before {
            return Err(format!("the pattern `{text}` matches no file"));
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// The offline tubes `path` would read or solve (none when it does not load or analyse: it
/// then gets its own group, and its run reports why).
fn tubes_of(path: &Path, grid: &Option<GridOverride>, max_memory: Option<u64>, accuracy: Accuracy) -> Tubes {
    let Ok(s) = crate::driver::load(path, &LoadOptions { grid: grid.clone(), max_memory }) else {
        return Vec::new();
    };
    let Ok(a) = crate::opt::analyze(&s.hir, "default") else { return Vec::new() };
    if a.diagnostics.sorted().iter().any(crate::diagnostic::Diagnostic::is_error) {
        return Vec::new();
    }
    crate::verify::keys::offline_keys(&a.plan, accuracy)
}

/// A batch: check the arguments once, partition, verify this shard's files one after the other
/// (each as `islc verify FILE --out DIR/<stem>` would), then the summary.
pub fn run(a: &VerifyArgs) -> i32 {
    let usage = |msg: String| {
        eprintln!("islc: error: {msg}");
        EXIT_USAGE
    };
    let grid = match crate::driver::grid_override(a.grid.as_deref(), a.grid_scale) {
        Ok(g) => g,
        Err(msg) => return usage(msg),
    };
    if a.refine {
        return usage("--refine takes one file: run it on the file whose verdict you want to confirm".into());
    }
    let inputs = match expand_inputs(&a.files) {
        Ok(i) => i,
        Err(msg) => return usage(msg),
    };
    let shard = match a.shard.as_deref().map(|s| Shard::parse(s, &|k| std::env::var(k).ok())).transpose() {
        Ok(s) => s,
        Err(msg) => return usage(msg),
    };
    let root = a.out.clone().unwrap_or_else(|| PathBuf::from("islc-out"));
    let mut by_stem: BTreeMap<String, &Path> = BTreeMap::new();
    for p in &inputs {
        if let Some(other) = by_stem.insert(file_stem(p), p) {
            return usage(format!(
                "`{}` and `{}` would share the results directory `{}`: rename one, or verify them in separate batches",
                other.display(),
                p.display(),
                root.join(file_stem(p)).display()
            ));
        }
    }
    let count = shard.as_ref().map_or(1, |s| s.count);
    let accuracy: Accuracy = a.accuracy.into();
    let tubes: Vec<Tubes> = inputs.iter().map(|p| tubes_of(p, &grid, a.max_memory, accuracy)).collect();
    let partition: Vec<usize> = batch::partition(&tubes, count).into_iter().map(|s| s + 1).collect();
    let this = shard.as_ref().map_or(1, |s| s.index);
    let mine: Vec<usize> = (0..inputs.len()).filter(|&i| partition[i] == this).collect();
    let human = a.format == ReportFormat::Human;
    if !a.quiet {
        let distinct = |ix: &[usize]| {
            let mut keys: Vec<&str> =
                ix.iter().flat_map(|&i| tubes[i].iter().map(|t| t.0.as_str())).collect();
            keys.sort();
            keys.dedup();
            keys.len()
        };
        let all: Vec<usize> = (0..inputs.len()).collect();
        eprintln!(
            "islc: {}: {} of {} files, {} of the batch's {} distinct offline tubes",
            shard
                .as_ref()
                .map_or("batch".to_string(), |s| format!("shard {}/{} ({})", s.index, s.count, s.source)),
            mine.len(),
            inputs.len(),
            distinct(&mine),
            distinct(&all)
        );
    }
    let mut files = Vec::new();
    for (k, &i) in mine.iter().enumerate() {
        let input = &inputs[i];
        let out = root.join(file_stem(input));
        if human {
            println!("── {} ({}/{}) → {}", input.display(), k + 1, mine.len(), out.display());
        }
        let (exit_code, report) = run_file(a, input, &out, human.then_some(ReportFormat::Human));
        files.push(FileResult {
            input: input.display().to_string(),
            shard: this,
            out: out.display().to_string(),
            exit_code,
            report: report.and_then(|r| serde_json::to_value(&r).ok()),
        });
    }
    let summary =
        Summary::new(shard, inputs.iter().map(|p| p.display().to_string()).collect(), partition, files);
    print_summary(&summary, a.format);
    summary.exit_code
}

fn print_summary(s: &Summary, format: ReportFormat) {
    match format {
        ReportFormat::Json => {
            println!("{}", serde_json::to_string_pretty(s).expect("invariant: a summary serializes"))
        }
        ReportFormat::Human => print!("{}", table(s)),
    }
}

/// One line per file (its outcome, vehicles feasible, input), then the totals.
fn table(s: &Summary) -> String {
    let mut out = String::from("\nfile results:\n");
    let mut counts = [0usize; 4];
    for f in &s.files {
        let (word, slot) = match f.exit_code {
            crate::exit::OK => ("feasible", 0),
            crate::exit::INFEASIBLE => ("infeasible", 1),
            crate::exit::ERRORS => ("error", 2),
            _ => ("usage/io", 3),
        };
        counts[slot] += 1;
        let vehicles = f
            .report
            .as_ref()
            .and_then(|r| r.get("vehicles"))
            .and_then(|v| v.as_array())
            .map(|vs| {
                let ok =
                    vs.iter().filter(|v| v.get("feasible").and_then(|b| b.as_bool()) == Some(true)).count();
                format!("{ok}/{} vehicles feasible", vs.len())
            })
            .unwrap_or_else(|| "no report".into());
        out.push_str(&format!("  {word:<10} {vehicles:<22} {}  (shard {})\n", f.input, f.shard));
    }
    out.push_str(&format!(
        "{} files: {} feasible, {} infeasible, {} errors, {} usage/io; exit {}\n",
        s.files.len(),
        counts[0],
        counts[1],
        counts[2],
        counts[3],
        s.exit_code
    ));
    out
}

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// Shard summaries (`islc verify FILE... --shard I/N --format json` of each shard)
    #[arg(required = true)]
    pub summaries: Vec<PathBuf>,
    /// Output format of the merged summary
    #[arg(long, value_enum, default_value = "json")]
    pub format: ReportFormat,
}

/// `islc merge-summaries`: the batch's summary on stdout and its exit code; 1 when a shard is
/// missing, an input has two results or the summaries are of different batches; 2 when one
/// cannot be read.
pub fn run_merge(a: &MergeArgs) -> i32 {
    let mut parts = Vec::new();
    for p in &a.summaries {
        let text = match std::fs::read_to_string(p) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("islc: error: cannot read `{}`: {e}", p.display());
                return EXIT_USAGE;
            }
        };
        match serde_json::from_str::<Summary>(&text) {
            Ok(s) => parts.push(s),
            Err(e) => {
                eprintln!(
                    "islc: error: `{}` is not a batch summary of `islc verify --format json`: {e}",
                    p.display()
                );
                return EXIT_USAGE;
            }
        }
    }
    match batch::merge(&parts) {
        Ok(m) => {
            print_summary(&m, a.format);
            m.exit_code
        }
        Err(msg) => {
            eprintln!("islc: error: cannot merge the summaries: {msg}");
            EXIT_ERRORS
        }
    }
}
