//! `islc verify FILE... [--shard I/N | auto] [--out DIR] [--grid AXIS=N,... | --grid-scale F] [--threads N]
//! [--max-memory SIZE] [--cache DIR | --no-cache] [--accuracy low|medium|high|very-high]
//! [--format human|json]
//! [--quiet] [--color auto|always|never]`
//!
//! One file is verified here; several, or a shard of them, are a batch ([`super::batch`]).
//!
//! Exit codes: 0 every vehicle feasible; 3 the run completed and some vehicle is infeasible;
//! 1 errors in the file or in the run; 2 usage or I/O errors (unreadable file, bad `--grid`).

use super::{ColorChoice, EXIT_ERRORS, EXIT_USAGE};
use crate::cache::Cache;
use crate::check::hir::Hir;
use crate::cli::grid::GridOverride;
use crate::diagnostic::Code;
use crate::diagnostic::{Diagnostic, IntoDiagnostic, render};
use crate::driver::{CacheChoice, LoadError, LoadOptions};
use crate::hj::Accuracy;
use crate::results::{RefineReport, RefineVehicle, percent};
use crate::results::{human_bytes, human_summary};
use crate::verify::progress::{Progress, ProgressMode};
use crate::verify::{RunOptions, VerifyError, verify};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AccuracyArg {
    Low,
    Medium,
    High,
    /// (also accepted as `very_high`, hj_reachability's spelling)
    #[value(alias = "very_high")]
    VeryHigh,
}

/// Most worker threads `--threads` accepts: more than this is never useful and, spinning, can
/// bring a machine to a halt.
pub fn max_threads() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    (cores * 4).max(64)
}

pub use crate::driver::MAX_GRID_SCALE;

/// clap's value (for help and completions) to the accuracy, through its one reader.
impl From<AccuracyArg> for Accuracy {
    fn from(a: AccuracyArg) -> Accuracy {
        use clap::ValueEnum;
        let name = a.to_possible_value().map(|v| v.get_name().to_string()).unwrap_or_default();
        Accuracy::from_name(&name).expect("invariant: every --accuracy value is an accuracy name")
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ReportFormat {
    /// a table per vehicle (stdout)
    Human,
    /// the report as JSON (stdout)
    Json,
}

#[derive(clap::Args, Debug)]
pub struct VerifyArgs {
    /// The `.isl` files to verify (paths or quoted globs such as `'rules/**/*.isl'`); with more
    /// than one, or with `--shard`, a batch (docs/src/commands/verify.md)
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Results directory [default: `islc-out/<file stem>`]; of a batch, the directory that holds
    /// one `<file stem>` directory per file [default: `islc-out`]
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Verify only shard I of N of the files (`2/4`), or `auto`: the index the scheduler sets
    /// (ISLC_SHARD, JOB_COMPLETION_INDEX with ISLC_SHARD_COUNT, SLURM_ARRAY_TASK_ID,
    /// CI_NODE_INDEX, BUILDKITE_PARALLEL_JOB); files that share an offline tube stay on one shard
    #[arg(long)]
    pub shard: Option<String>,
    /// Override grid node counts, e.g. `x=11,y=11,theta=11,delta=5,v=5`
    #[arg(long, conflicts_with = "grid_scale")]
    pub grid: Option<String>,
    /// Scale every axis' node count by F (rounded, at least 2; 0 < F <= 100)
    #[arg(long)]
    pub grid_scale: Option<f64>,
    /// Worker threads, from 1 to 4 × the cores (at least 64) [default: all cores]
    #[arg(long)]
    pub threads: Option<usize>,
    /// Refuse a run whose memory estimate exceeds this size (e.g. `4G`, `512M`)
    /// [default: the physical memory]
    #[arg(long, value_parser = crate::hj::memory::parse_bytes)]
    pub max_memory: Option<u64>,
    /// Offline-tube cache directory, or a shared remote cache (`s3://bucket/prefix`, `gs://`, `az://`,
    /// `file://`) read through the default local directory [default: $ISLC_CACHE_URL, else
    /// $ISLC_CACHE_DIR, $XDG_CACHE_HOME/islc or ~/.cache/islc]
    #[arg(long, conflicts_with = "no_cache")]
    pub cache: Option<PathBuf>,
    /// Do not read or write the tube cache (offline tubes and corridors)
    #[arg(long)]
    pub no_cache: bool,
    /// Numerical scheme preset (hj_reachability's `with_accuracy`); `low` and `medium` are
    /// raised to `high` where a vehicle avoids another's corridor (W0506)
    #[arg(long, value_enum, default_value = "high")]
    pub accuracy: AccuracyArg,
    /// Output format of the summary
    #[arg(long, value_enum, default_value = "human")]
    pub format: ReportFormat,
    /// No progress output
    #[arg(long)]
    pub quiet: bool,

    /// Run once more at 1.5× the nodes per axis (memory checked first) and report whether each
    /// vehicle's verdict and entry fraction hold
    #[arg(long)]
    pub refine: bool,
    /// Colour of diagnostics
    #[arg(long, value_enum, default_value = "auto")]
    pub color: ColorChoice,
}

/// After a run that failed before the executor started (the file does not check, a bad
/// `--grid`, a refused memory estimate), the previous run's `report.json` and `manifest.json`
/// in the results directory would look current: rename them to `*.stale`. Returns the files
/// renamed.
pub fn mark_stale(dir: &Path) -> Vec<PathBuf> {
    use crate::results::{MANIFEST_FILE, REPORT_FILE};
    let mut renamed = Vec::new();
    for f in [REPORT_FILE, MANIFEST_FILE] {
        let p = dir.join(f);
        if p.is_file() {
            let stale = dir.join(format!("{f}.stale"));
            if std::fs::rename(&p, &stale).is_ok() {
                renamed.push(stale);
            }
        }
    }
    renamed
}

/// Bytes of the regular files under `dir` (recursively; links are not followed).
pub fn tree_bytes(dir: &Path) -> u64 {
    let Ok(rd) = std::fs::read_dir(dir) else { return 0 };
    rd.filter_map(Result::ok)
        .map(|e| match std::fs::symlink_metadata(e.path()) {
            Ok(md) if md.is_dir() => tree_bytes(&e.path()),
            Ok(md) if md.is_file() => md.len(),
            _ => 0,
        })
        .sum()
}

/// Remove `.tmp-*` files of killed runs (not modified for 15 minutes) from a results directory.
fn remove_stale_temporaries(dir: &Path) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    for e in rd.filter_map(Result::ok) {
        if !e.file_name().to_string_lossy().starts_with(".tmp-") {
            continue;
        }
        let old = std::fs::symlink_metadata(e.path())
            .ok()
            .filter(|md| md.is_file())
            .and_then(|md| md.modified().ok())
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age.as_secs() >= crate::cache::STALE_TMP_SECS);
        if old {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The results directory's name for `file` (its stem) under `islc-out` or a batch's `--out`.
pub(super) fn file_stem(file: &Path) -> String {
    file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into())
}

fn default_out(file: &Path) -> PathBuf {
    PathBuf::from("islc-out").join(file_stem(file))
}

pub fn run(a: &VerifyArgs) -> i32 {
    match (a.files.as_slice(), &a.shard) {
        ([file], None) if !super::batch::is_pattern(file) => {
            let out = a.out.clone().unwrap_or_else(|| default_out(file));
            run_file(a, file, &out, Some(a.format)).0
        }
        _ => super::batch::run(a),
    }
}

/// `islc verify FILE` with the results in `out_dir`: the exit code, and the report when the
/// run completed. `format` is what goes to stdout (`None`: nothing; a batch's summary).
pub(super) fn run_file(
    a: &VerifyArgs,
    file: &Path,
    out_dir: &Path,
    format: Option<ReportFormat>,
) -> (i32, Option<crate::results::Report>) {
    let started = Instant::now();
    let color = a.color.enabled();
    if let Some(n) = a.threads
        && !(1..=max_threads()).contains(&n)
    {
        eprintln!("islc: error: invalid --threads {n}: give 1 to {} worker threads", max_threads());
        return (EXIT_USAGE, None);
    }
    let grid = match crate::driver::grid_override(a.grid.as_deref(), a.grid_scale) {
        Ok(g) => g,
        Err(msg) => {
            eprintln!("islc: error: {msg}");
            return (EXIT_USAGE, None);
        }
    };
    let out_dir = out_dir.to_path_buf();
    let stale = |code: i32| {
        for p in mark_stale(&out_dir) {
            eprintln!("islc: note: the previous run's results are out of date: renamed to `{}`", p.display());
        }
        code
    };
    let scenario = match crate::driver::load(file, &LoadOptions { grid, max_memory: a.max_memory }) {
        Ok(s) => s,
        Err(e) => {
            let code = super::print_load_error(&e, color);
            return (if matches!(e, LoadError::Read(_)) { code } else { stale(code) }, None);
        }
    };
    let (map, hir) = (&scenario.map, &scenario.hir);
    let print = |ds: &[Diagnostic]| {
        if !ds.is_empty() {
            eprint!("{}", render::human(map, ds, color));
        }
    };
    print(&scenario.warnings);
    remove_stale_temporaries(&out_dir);
    let cache = match CacheChoice::from_flags(a.no_cache, a.cache.as_deref()).open() {
        Ok((cache, warning)) => {
            print(warning.as_slice());
            cache
        }
        Err(d) => {
            print(&[*d]);
            return (EXIT_ERRORS, None);
        }
    };
    let opts = RunOptions {
        accuracy: a.accuracy.into(),
        cache,
        out: Some(out_dir.clone()),
        input: file.display().to_string(),
        grid_overridden: scenario.grid_overridden,
    };
    let cache_bytes = |c: &Option<Cache>| {
        c.as_ref().and_then(|c| Cache::list(c.dir()).ok()).map(|es| es.iter().map(|e| e.bytes).sum::<u64>())
    };
    let cache_before = cache_bytes(&opts.cache);
    let progress = Progress::new(ProgressMode::auto(a.quiet));
    let result = match crate::driver::with_threads(a.threads, || verify(hir, &opts, &progress)) {
        Ok(r) => r,
        Err(msg) => {
            eprintln!("islc: error: {msg}");
            return (EXIT_USAGE, None);
        }
    };
    let mut outcome = match result {
        Ok(o) => o,
        Err(VerifyError::Analysis(ds)) => {
            print(&ds);
            return (EXIT_ERRORS, None);
        }
        Err(e) => {
            print(&[e.into_diagnostic()]);
            return (EXIT_ERRORS, None);
        }
    };
    // Middle-end warnings carry spans; runtime warnings (W05xx) have none.
    print(&outcome.warnings);
    if a.refine {
        let run = |hir: &Hir, opts: &RunOptions| {
            crate::driver::with_threads(a.threads, || verify(hir, opts, &progress)).unwrap_or_else(|what| {
                Err(VerifyError::Unsupported { vehicle: "-".into(), what, span: None })
            })
        };
        match refine(hir, &opts, &outcome.report, a.max_memory, run) {
            Ok((r, warnings)) => {
                print(&warnings);
                outcome.report.warnings.extend(warnings.iter().map(crate::verify::error::warning_line));
                outcome.report.refine = Some(r);
            }
            Err(d) => {
                outcome.report.warnings.push(crate::verify::error::warning_line(&d));
                print(&[*d]);
            }
        }
    }
    outcome.report.total_seconds = started.elapsed().as_secs_f64();
    if let Some(dir) = &opts.out {
        // Rewrite the report with the total including parsing and checking.
        let path = dir.join(crate::results::REPORT_FILE);
        if let Err(e) = std::fs::write(&path, outcome.report.to_json()) {
            eprintln!("islc: error: cannot write `{}`: {e}", path.display());
            return (EXIT_ERRORS, None);
        }
    }
    match format {
        None => {}
        Some(ReportFormat::Human) => {
            print!("{}", human_summary(&outcome.report));
            if let Some(dir) = &opts.out {
                println!("results in {} ({})", dir.display(), human_bytes(tree_bytes(dir)));
            }
            if let (Some(c), Some(before), Some(after)) =
                (&opts.cache, cache_before, cache_bytes(&opts.cache))
            {
                println!(
                    "cache {}: {} now, {} more than before this run (limit {}, ISLC_CACHE_MAX)",
                    c.dir().display(),
                    human_bytes(after),
                    human_bytes(after.saturating_sub(before)),
                    human_bytes(c.max_bytes())
                );
            }
            if let Some(r) = &outcome.report.run.cache.remote {
                println!("{}", r.line());
            }
        }
        Some(ReportFormat::Json) => println!("{}", outcome.report.to_json()),
    }
    (outcome.report.exit_code, Some(outcome.report))
}

/// `--refine`: the run again at 1.5× the nodes per axis, without results files, compared
/// vehicle by vehicle (W0504 for each verdict or entry fraction that does not hold). A finer
/// grid that does not fit in memory is W0505 and no comparison.
fn refine(
    hir: &Hir,
    opts: &RunOptions,
    coarse: &crate::results::Report,
    max_memory: Option<u64>,
    run: impl Fn(&Hir, &RunOptions) -> Result<crate::verify::Outcome, VerifyError>,
) -> Result<(RefineReport, Vec<Diagnostic>), Box<Diagnostic>> {
    let mut fine = hir.clone();
    let skipped =
        |why: String| Box::new(Diagnostic::warning(Code::W0505, "`--refine` was skipped").with_note(why));
    GridOverride::Scale(REFINE_FACTOR).apply(&mut fine).map_err(skipped)?;
    crate::verify::check_memory(&fine, max_memory).map_err(|e| skipped(e.into_diagnostic().message))?;
    let grid: String = fine
        .models
        .first()
        .map(|m| {
            m.model
                .states
                .iter()
                .zip(&m.grid.axes)
                .map(|(s, a)| format!("{}={}", s.name, a.n))
                .collect::<Vec<_>>()
                .join(",")
        })
        .unwrap_or_default();
    let fine_opts = RunOptions {
        accuracy: opts.accuracy,
        cache: opts.cache.clone(),
        out: None,
        input: opts.input.clone(),
        grid_overridden: true,
    };
    let started = std::time::Instant::now();
    let outcome = run(&fine, &fine_opts).map_err(|e| skipped(e.into_diagnostic().message))?;
    let seconds = started.elapsed().as_secs_f64();
    let mut warnings = Vec::new();
    let mut vehicles = Vec::new();
    for (c, f) in coarse.vehicles.iter().zip(&outcome.report.vehicles) {
        let stable = RefineVehicle::agrees(c, f);
        if !stable {
            let verdict = |v: &crate::results::VehicleReport| {
                format!(
                    "{} ({})",
                    if v.feasible { "feasible" } else { "infeasible" },
                    percent(v.entry_fraction)
                )
            };
            let what = if c.feasible == f.feasible { "entry fraction" } else { "verdict" };
            warnings.push(
                Diagnostic::warning(
                    Code::W0504,
                    format!("the {what} of `{}` does not hold on a finer grid", c.name),
                )
                .with_note(format!("{} on this grid, {} on {grid}", verdict(c), verdict(f)))
                .with_help(format!("verify with `--grid {grid}` (or finer) before trusting it")),
            );
        }
        vehicles.push(RefineVehicle {
            name: f.name.clone(),
            feasible: f.feasible,
            entry_fraction: f.entry_fraction,
            stable,
        });
    }
    let stable = vehicles.iter().all(|v| v.stable);
    Ok((RefineReport { grid, vehicles, stable, seconds }, warnings))
}

/// Node-count factor of `--refine`.
const REFINE_FACTOR: f64 = 1.5;

#[cfg(test)]
mod tests {
    use super::AccuracyArg;
    use crate::hj::Accuracy;
    use clap::ValueEnum;

    #[test]
    fn every_accuracy_flag_value_is_an_accuracy() {
        let read: Vec<Accuracy> = AccuracyArg::value_variants().iter().map(|&a| a.into()).collect();
        assert_eq!(read, Accuracy::ALL);
    }
}
