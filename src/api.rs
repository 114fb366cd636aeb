//! Entry points for embedding islc (the Python package `python/` calls these): check a file or
//! verify a scenario and get the same JSON values `islc check --format json` and
//! `islc verify --format json` print, without a process or a terminal.
//!
//! Each is a thin sequence of the library's own stages, the same ones the CLI runs
//! ([`crate::driver::check_file`], [`crate::driver::load`], [`crate::verify::run::verify`]);
//! errors come back as [`ApiError`] values, never as exits.

use crate::diagnostic::{Diagnostic, IntoDiagnostic, render};
use crate::hj::Accuracy;
use crate::source::SourceMap;
use crate::verify::progress::{Progress, ProgressMode};
use crate::verify::{RunOptions, VerifyError, verify};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Why a call did not produce its result.
#[derive(Debug, Clone, PartialEq)]
pub enum ApiError {
    /// The file cannot be read (missing, a directory, not UTF-8).
    Io(String),
    /// An argument is invalid (a bad grid override, an unknown accuracy, zero threads).
    Usage(String),
    /// The file or the run has errors: the diagnostics (as in `islc check --format json`).
    Diagnostics(Vec<Value>),
    /// The run stopped because [`VerifyRequest::interrupt`] was set.
    Interrupted,
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ApiError::Io(m) | ApiError::Usage(m) => f.write_str(m),
            ApiError::Interrupted => f.write_str("the run was interrupted"),
            ApiError::Diagnostics(ds) => {
                let first = ds.first().map_or(String::new(), |d| {
                    let at = d["labels"][0]["file"].as_str().map_or(String::new(), |file| {
                        format!(" at {file}:{}:{}", d["labels"][0]["line"], d["labels"][0]["column"])
                    });
                    format!(
                        ": {}[{}]{at}: {}",
                        d["severity"].as_str().unwrap_or("error"),
                        d["code"].as_str().unwrap_or(""),
                        d["message"].as_str().unwrap_or("")
                    )
                });
                write!(f, "{} diagnostic(s){first}", ds.len())
            }
        }
    }
}

impl std::error::Error for ApiError {}

/// `islc check --format json` of one file: `{"diagnostics": [...], "errors": n, "warnings": n}`.
pub fn check_path(path: &Path) -> Result<Value, ApiError> {
    let (map, diags) = crate::driver::check_file(path).map_err(ApiError::Io)?;
    let errors = diags.iter().filter(|d| d.is_error()).count();
    let ds: Vec<Value> = diags.iter().map(|d| render::json_value(&map, d)).collect();
    Ok(json!({"diagnostics": ds, "errors": errors, "warnings": diags.len() - errors}))
}

pub use crate::driver::CacheChoice;

/// The options of `islc verify` that make sense in a library call.
#[derive(Clone, Debug)]
pub struct VerifyRequest {
    pub path: PathBuf,
    /// Node counts per axis, e.g. `"x=21,y=21"` (as `--grid`).
    pub grid: Option<String>,
    /// Scale every axis' node count (as `--grid-scale`; ignored when `grid` is given).
    pub grid_scale: Option<f64>,
    pub accuracy: Accuracy,
    /// Results directory [default: `islc-out/<file stem>`].
    pub out: Option<PathBuf>,
    pub cache: CacheChoice,
    /// Worker threads [default: all cores].
    pub threads: Option<usize>,
    /// Refuse a run whose memory estimate exceeds this many bytes, as `--max-memory` does
    /// [default: the physical memory].
    pub max_memory: Option<u64>,
    /// Set it (from another thread, e.g. on Ctrl-C) to stop the run before its next pass:
    /// [`verify_path`] then returns [`ApiError::Interrupted`].
    pub interrupt: Option<Arc<AtomicBool>>,
}

impl VerifyRequest {
    pub fn new(path: impl Into<PathBuf>) -> VerifyRequest {
        VerifyRequest {
            path: path.into(),
            grid: None,
            grid_scale: None,
            accuracy: Accuracy::High,
            out: None,
            cache: CacheChoice::Default,
            threads: None,
            max_memory: None,
            interrupt: None,
        }
    }
}

/// An accuracy preset by its CLI name: `low`, `medium`, `high`, `very_high` (or `very-high`).
pub fn parse_accuracy(s: &str) -> Result<Accuracy, ApiError> {
    Accuracy::from_name(s).ok_or_else(|| {
        ApiError::Usage(format!("unknown accuracy `{s}` (expected low, medium, high or very_high)"))
    })
}

/// The outcome of [`verify_path`]: the report (as `report.json` holds it), the results
/// directory, and the warnings of the check and of the run (as JSON diagnostics).
#[derive(Clone, Debug)]
pub struct Verified {
    pub report: Value,
    /// The report as `report.json` holds it, byte for byte (`report` went through serde_json's
    /// float parser, which does not round-trip every `f64` exactly).
    pub report_json: String,
    pub out: PathBuf,
    pub warnings: Vec<Value>,
}

/// `islc verify --format json --quiet`: solve, write the results directory, return the report.
pub fn verify_path(req: &VerifyRequest) -> Result<Verified, ApiError> {
    use crate::driver::{LoadError, LoadOptions};
    let grid = crate::driver::grid_override(req.grid.as_deref(), req.grid_scale).map_err(ApiError::Usage)?;
    let as_json =
        |map: &SourceMap, ds: &[Diagnostic]| ds.iter().map(|d| render::json_value(map, d)).collect();
    let scenario = match crate::driver::load(&req.path, &LoadOptions { grid, max_memory: req.max_memory }) {
        Ok(s) => s,
        Err(LoadError::Read(m)) => return Err(ApiError::Io(m)),
        Err(LoadError::Rejected { usage: Some(m), .. }) => return Err(ApiError::Usage(m)),
        Err(LoadError::Rejected { map, diagnostics, usage: None }) => {
            return Err(ApiError::Diagnostics(as_json(&map, &diagnostics)));
        }
    };
    let map = &scenario.map;
    let mut warnings: Vec<Value> = as_json(map, &scenario.warnings);
    let (cache, cache_warning) = req.cache.open().map_err(|d| ApiError::Diagnostics(as_json(map, &[*d])))?;
    warnings.extend(as_json(map, cache_warning.as_slice()));
    let out = req.out.clone().unwrap_or_else(|| {
        let stem = req.path.file_stem().map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("islc-out").join(stem)
    });
    let opts = RunOptions {
        accuracy: req.accuracy,
        cache,
        out: Some(out.clone()),
        input: req.path.display().to_string(),
        grid_overridden: scenario.grid_overridden,
    };
    let mut progress = Progress::new(ProgressMode::Quiet);
    if let Some(flag) = &req.interrupt {
        progress = progress.with_interrupt(flag.clone());
    }
    let result = crate::driver::with_threads(req.threads, || verify(&scenario.hir, &opts, &progress))
        .map_err(ApiError::Usage)?;
    let outcome = match result {
        Ok(o) => o,
        Err(VerifyError::Analysis(ds)) => return Err(ApiError::Diagnostics(as_json(map, &ds))),
        Err(VerifyError::Interrupted) => return Err(ApiError::Interrupted),
        Err(e) => return Err(ApiError::Diagnostics(as_json(map, &[e.into_diagnostic()]))),
    };
    warnings.extend(as_json(map, &outcome.warnings));
    let report_json = outcome.report.to_json();
    let report = serde_json::from_str(&report_json)
        .map_err(|e| ApiError::Io(format!("the report is not JSON: {e}")))?;
    Ok(Verified { report, report_json, out, warnings })
}

/// The grid of a results directory (from its validated `manifest.json`), axis by axis in state
/// order: `[{"name", "unit", "periodic", "values": [node coordinates]}]`; the coordinates are
/// the runtime's own ([`crate::results::AxisInfo::coord`]).
pub fn result_axes(dir: &Path) -> Result<Value, ApiError> {
    let m = crate::results::guard::read_manifest(dir).map_err(|e| ApiError::Io(e.to_string()))?;
    Ok(axes_of(&m))
}

/// A results directory read as untrusted input ([`crate::results::guard::read_manifest`]: plain
/// vehicle names, plain `.npy` file names of regular files inside it, shapes checked; no FIFO,
/// device or link is opened): `{"manifest": ..., "axes": ...}` (the axes as [`result_axes`]).
/// What the Python package's `open_results` reads, so that no path of a manifest is joined
/// unchecked.
pub fn results(dir: &Path) -> Result<Value, ApiError> {
    let m = crate::results::guard::read_manifest(dir).map_err(|e| ApiError::Io(e.to_string()))?;
    let manifest =
        serde_json::to_value(&m).map_err(|e| ApiError::Io(format!("the manifest is not JSON: {e}")))?;
    Ok(json!({"manifest": manifest, "axes": axes_of(&m)}))
}

fn axes_of(m: &crate::results::Manifest) -> Value {
    let axes: Vec<Value> = m
        .axes
        .iter()
        .map(|a| {
            let values: Vec<f64> = (0..a.count).map(|k| a.coord(k)).collect();
            json!({"name": a.name, "unit": a.unit, "periodic": a.periodic, "bounds": a.bounds, "values": values})
        })
        .collect();
    Value::Array(axes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_path_reports_diagnostics_and_io_errors() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("bad.isl");
        std::fs::write(&p, "const k = 1 m + 1 s;\n").expect("write");
        let v = check_path(&p).expect("checked");
        assert!(v["errors"].as_u64().unwrap_or(0) >= 1, "{v}");
        assert!(v["diagnostics"][0]["code"].as_str().is_some_and(|c| c.starts_with("E0")), "{v}");
        assert!(matches!(check_path(&dir.path().join("missing.isl")), Err(ApiError::Io(_))));
        let ok = check_path(Path::new("examples/crossing_2d.isl")).expect("example");
        assert_eq!(ok["errors"], 0, "{ok}");
    }

    #[test]
    fn verify_path_rejects_bad_arguments_and_files() {
        assert!(matches!(parse_accuracy("fast"), Err(ApiError::Usage(_))));
        assert_eq!(parse_accuracy("Very-High"), Ok(Accuracy::VeryHigh));
        let mut r = VerifyRequest::new("examples/crossing_2d.isl");
        r.grid = Some("q=3".into());
        r.cache = CacheChoice::Off;
        assert!(matches!(verify_path(&r), Err(ApiError::Usage(m)) if m.contains("grid")));
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("bad.isl");
        std::fs::write(&p, "vehicle V: nosuch {}\n").expect("write");
        let e = verify_path(&VerifyRequest { cache: CacheChoice::Off, ..VerifyRequest::new(&p) });
        assert!(matches!(&e, Err(ApiError::Diagnostics(ds)) if !ds.is_empty()), "{e:?}");
    }
}
