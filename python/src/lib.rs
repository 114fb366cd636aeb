//! `islc._islc`: the extension module of the Python package (`python/python/islc/` wraps it).
//! Every function calls islc's library entry points ([`islc::api`]) and returns JSON text that
//! the Python side decodes; long calls release the GIL.

/// As the `islc` binary: cache entries are mapped from the page cache (`islc::mapped`); the
/// library leaves the choice of allocator to the program, and the extension makes it here.
#[cfg(all(target_os = "linux", target_endian = "little"))]
#[global_allocator]
static ALLOCATOR: islc::mapped::Allocator = islc::mapped::Allocator;

use islc::api::{self, ApiError, CacheChoice, VerifyRequest};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt, PyOSError, PyValueError};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

create_exception!(
    _islc,
    DiagnosticsError,
    PyException,
    "The file or the run has errors: (message, diagnostics JSON)."
);

fn to_py(e: ApiError) -> PyErr {
    match e {
        ApiError::Io(m) => PyOSError::new_err(m),
        ApiError::Usage(m) => PyValueError::new_err(m),
        ApiError::Interrupted => PyKeyboardInterrupt::new_err("the run was interrupted"),
        ApiError::Diagnostics(ds) => {
            let msg = ApiError::Diagnostics(ds.clone()).to_string();
            DiagnosticsError::new_err((msg, serde_json::Value::Array(ds).to_string()))
        }
    }
}

/// `islc check --format json` of one file, as JSON text.
#[pyfunction]
fn check_json(py: Python<'_>, path: PathBuf) -> PyResult<String> {
    py.detach(|| api::check_path(&path)).map(|v| v.to_string()).map_err(to_py)
}

/// Verify a scenario; JSON text `{"report": ..., "out": DIR, "warnings": [...]}`.
/// `cache`: `None` the default directory, `False` no cache, a path that directory.
#[pyfunction]
#[pyo3(signature = (path, grid=None, grid_scale=None, accuracy="high", out=None, cache=None, no_cache=false, threads=None, max_memory=None))]
#[allow(clippy::too_many_arguments)]
fn verify_json(
    py: Python<'_>,
    path: PathBuf,
    grid: Option<String>,
    grid_scale: Option<f64>,
    accuracy: &str,
    out: Option<PathBuf>,
    cache: Option<PathBuf>,
    no_cache: bool,
    threads: Option<usize>,
    max_memory: Option<String>,
) -> PyResult<String> {
    let mut req = VerifyRequest::new(path);
    req.grid = grid;
    req.grid_scale = grid_scale;
    req.accuracy = api::parse_accuracy(accuracy).map_err(to_py)?;
    req.out = out;
    req.cache = match (no_cache, cache) {
        (true, _) => CacheChoice::Off,
        (false, Some(d)) => CacheChoice::Dir(d),
        (false, None) => CacheChoice::Default,
    };
    req.threads = threads;
    req.max_memory = match max_memory {
        Some(m) => Some(
            islc::hj::memory::parse_bytes(&m)
                .map_err(|e| PyValueError::new_err(format!("invalid max_memory {m:?}: {e}")))?,
        ),
        None => None,
    };
    // The run goes on another thread while this one, the caller's (Python's main thread, where
    // signal handlers run), checks for Ctrl-C every 50 ms without holding the GIL in between.
    // On KeyboardInterrupt (or any exception a handler raises) the run is asked to stop before
    // its next pass, and that exception is raised once it has.
    let stop = Arc::new(AtomicBool::new(false));
    req.interrupt = Some(stop.clone());
    let (result, raised) = py.detach(|| {
        std::thread::scope(|scope| {
            let run = scope.spawn(|| api::verify_path(&req));
            let mut raised: Option<PyErr> = None;
            while !run.is_finished() {
                std::thread::sleep(Duration::from_millis(50));
                if raised.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    stop.store(true, Ordering::Relaxed);
                    raised = Some(e);
                }
            }
            let result = run.join().unwrap_or_else(|_| Err(ApiError::Io("the run panicked".into())));
            (result, raised)
        })
    });
    if let Some(e) = raised {
        return Err(e);
    }
    let v = result.map_err(to_py)?;
    // The report's own text (exact floats), not a re-serialization of the parsed value.
    let out = serde_json::Value::String(v.out.display().to_string());
    Ok(format!(
        r#"{{"report": {}, "out": {out}, "warnings": {}}}"#,
        v.report_json,
        serde_json::Value::Array(v.warnings)
    ))
}

/// The coordinates of a results directory's grid, from its manifest: JSON text
/// `[{"name", "unit", "periodic", "values": [...]}, ...]` in state order.
#[pyfunction]
fn axes_json(py: Python<'_>, dir: PathBuf) -> PyResult<String> {
    py.detach(|| api::result_axes(&dir)).map(|v| v.to_string()).map_err(to_py)
}

/// A results directory read as untrusted input (names, files and shapes checked, no FIFO,
/// device or link opened): JSON text `{"manifest": ..., "axes": [...]}`.
#[pyfunction]
fn results_json(py: Python<'_>, dir: PathBuf) -> PyResult<String> {
    py.detach(|| api::results(&dir)).map(|v| v.to_string()).map_err(to_py)
}

#[pymodule]
fn _islc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(check_json, m)?)?;
    m.add_function(wrap_pyfunction!(verify_json, m)?)?;
    m.add_function(wrap_pyfunction!(axes_json, m)?)?;
    m.add_function(wrap_pyfunction!(results_json, m)?)?;
    m.add("DiagnosticsError", m.py().get_type::<DiagnosticsError>())?;
    m.add("__islc_version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
