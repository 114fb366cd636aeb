//! The library's front door: every command that reads a scenario, the Python API, the manager
//! and the language server go through here, so that they agree on what a file means and on what
//! is refused before work starts.
//!
//! - [`check_file`] is `islc check`: the front end, then lowering and optimization with their
//!   lints ([`lints`], which the language server adds to its own analysis too).
//! - [`load`] is what every solve starts with (`verify`, `serve`, `query`'s re-run, Python's
//!   `verify`): read, check, apply the user's grid override (the grid lints then describe the
//!   grid that is solved), and refuse a run that cannot fit in memory (E0406), in that order.
//! - [`grid_override`] reads `--grid`/`--grid-scale` (or their Python arguments) once;
//!   [`CacheChoice::open`] opens the tube cache as every command does; [`with_threads`] runs a
//!   solve on a pool of the user's size.

pub mod batch;
pub mod grid;

use crate::cache::{Cache, cache_unavailable_warning};
use crate::check::hir::Hir;
use crate::check::{FsLoader, check_source};
use crate::diagnostic::{Diagnostic, IntoDiagnostic};
use crate::source::{SourceMap, read_source};
use grid::GridOverride;
use std::path::{Path, PathBuf};

/// Largest `--grid-scale` factor (a scale of 100 already multiplies a 3-D grid by a million).
pub const MAX_GRID_SCALE: f64 = 100.0;

/// Check one file as `islc check` does (the front end, then lowering, optimization and their
/// lints, E03xx and W03xx): its source map and sorted diagnostics. `Err` is the read error
/// (E0701's message).
pub fn check_file(path: &Path) -> Result<(SourceMap, Vec<Diagnostic>), String> {
    Ok(check_text(&path.display().to_string(), read_source(path)?))
}

/// [`check_file`] of a text that is not (yet) a file: `name` is how diagnostics name it, and
/// its `use`s are read relative to the current directory.
pub fn check_text(name: &str, text: String) -> (SourceMap, Vec<Diagnostic>) {
    let mut map = SourceMap::new();
    let id = map.add(name, text, false);
    let (hir, mut diags) = check_source(&mut map, id, &FsLoader);
    if let Some(h) = &hir {
        diags.extend(lints(h));
    }
    (map, diags.sorted())
}

/// The middle end's diagnostics for a checked scenario (lowering and optimization: E03xx and
/// W03xx), sorted. What `islc check` adds to the front end's, and the language server with it.
pub fn lints(hir: &Hir) -> Vec<Diagnostic> {
    // The pipeline name is a constant that exists.
    match crate::opt::analyze(hir, "default") {
        Ok(a) => a.diagnostics.sorted(),
        Err(_) => Vec::new(),
    }
}

/// `--grid AXIS=N,...` and `--grid-scale F` as the user gave them (the counts win when both are
/// given): `Err` is the usage error's message, naming the flag.
pub fn grid_override(grid: Option<&str>, scale: Option<f64>) -> Result<Option<GridOverride>, String> {
    match (grid, scale) {
        (Some(g), _) => GridOverride::parse_counts(g).map(Some).map_err(|m| format!("invalid --grid: {m}")),
        (None, Some(f)) if !(f.is_finite() && f > 0.0 && f <= MAX_GRID_SCALE) => {
            Err(format!("invalid --grid-scale {f}: give a factor in (0, {MAX_GRID_SCALE}]"))
        }
        (None, Some(f)) => Ok(Some(GridOverride::Scale(f))),
        (None, None) => Ok(None),
    }
}

/// What a solve needs of a file beyond its path.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoadOptions {
    /// The user's grid (`--grid`/`--grid-scale`, through [`grid_override`]).
    pub grid: Option<GridOverride>,
    /// Refuse a run whose memory estimate exceeds this many bytes [default: the physical memory].
    pub max_memory: Option<u64>,
}

/// A scenario ready to solve: checked without errors, on the grid the user asked for, within
/// the memory budget.
#[derive(Debug)]
pub struct Scenario {
    pub map: SourceMap,
    pub hir: Hir,
    /// The check's warnings (the grid lints for the grid that is solved).
    pub warnings: Vec<Diagnostic>,
    /// Whether the user's override changed the file's grid.
    pub grid_overridden: bool,
}

/// Why [`load`] gave no scenario.
#[derive(Debug)]
pub enum LoadError {
    /// The file cannot be read (E0701's message).
    Read(String),
    /// The file has errors, or the run would not fit in memory (E0406), or (with `usage`) the
    /// grid override names an axis the file does not have: every diagnostic, warnings first.
    Rejected { map: SourceMap, diagnostics: Vec<Diagnostic>, usage: Option<String> },
}

impl LoadError {
    /// The process exit code a command gives it: 2 for a read or usage error, 1 for errors.
    pub fn exit_code(&self) -> i32 {
        match self {
            LoadError::Read(_) | LoadError::Rejected { usage: Some(_), .. } => crate::exit::USAGE,
            LoadError::Rejected { usage: None, .. } => crate::exit::ERRORS,
        }
    }
}

/// Read and check `path`, apply `opts.grid`, and check the memory budget: what every solve
/// starts with. Nothing is allocated for the grid before the budget is checked.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Scenario, LoadError> {
    let text = read_source(path).map_err(LoadError::Read)?;
    let mut map = SourceMap::new();
    let id = map.add(path.display().to_string(), text, false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    let mut diags = diags.sorted();
    let Some(mut hir) = hir else {
        return Err(LoadError::Rejected { map, diagnostics: diags, usage: None });
    };
    let mut grid_overridden = false;
    if let Some(o) = &opts.grid {
        // The grid lints are for the grid that is solved: the file's grid's go.
        let head = |s| crate::check::lints::decl_head(&map, s);
        let file_grid = crate::check::lints::grid_lints(&hir, &head);
        match o.apply(&mut hir) {
            Ok(true) => {
                grid_overridden = true;
                diags.retain(|d| !file_grid.contains(d));
                diags.extend(crate::check::lints::grid_lints(&hir, &head));
            }
            Ok(false) => {}
            Err(msg) => {
                return Err(LoadError::Rejected {
                    map,
                    diagnostics: diags,
                    usage: Some(format!("invalid --grid: {msg}")),
                });
            }
        }
    }
    // Before the cache is opened or anything is allocated: a run that cannot fit is refused.
    if let Err(e) = crate::verify::check_memory(&hir, opts.max_memory) {
        diags.push(e.into_diagnostic());
        return Err(LoadError::Rejected { map, diagnostics: diags, usage: None });
    }
    Ok(Scenario { map, hir, warnings: diags, grid_overridden })
}

/// Where a run reads and writes offline tubes.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum CacheChoice {
    /// `$ISLC_CACHE_DIR`, `$XDG_CACHE_HOME/islc` or `~/.cache/islc` (skipped with a warning
    /// when it cannot be opened).
    #[default]
    Default,
    /// This directory (an error when it cannot be opened).
    Dir(PathBuf),
    /// A shared remote cache (`s3://bucket/prefix`, `gs://`, `az://`, `file://`, …) read through
    /// the default local directory, which bounds what is kept on this machine.
    Remote(String),
    /// No cache.
    Off,
}

impl CacheChoice {
    /// `--no-cache` and `--cache DIR|URL` as the user gave them; without either, the URL in
    /// `ISLC_CACHE_URL` when it is set.
    pub fn from_flags(no_cache: bool, dir: Option<&Path>) -> CacheChoice {
        Self::from_flags_env(no_cache, dir, std::env::var(crate::cache::store::URL_ENV).ok())
    }

    fn from_flags_env(no_cache: bool, dir: Option<&Path>, env_url: Option<String>) -> CacheChoice {
        use crate::cache::store::is_url;
        match (no_cache, dir) {
            (true, _) => CacheChoice::Off,
            (false, Some(d)) if is_url(&d.to_string_lossy()) => {
                CacheChoice::Remote(d.to_string_lossy().into_owned())
            }
            (false, Some(d)) => CacheChoice::Dir(d.to_path_buf()),
            (false, None) => match env_url.filter(|u| !u.is_empty()) {
                Some(u) => CacheChoice::Remote(u),
                None => CacheChoice::Default,
            },
        }
    }

    /// Open the cache: the default directory that cannot be opened is a warning (W0502) and no
    /// cache; a directory the user named is an error; a remote that cannot be set up is a
    /// warning (W0507) and the local directory alone.
    pub fn open(&self) -> Result<(Option<Cache>, Option<Diagnostic>), Box<Diagnostic>> {
        match self {
            CacheChoice::Off => Ok((None, None)),
            CacheChoice::Dir(d) => {
                Cache::open(d).map(|c| (Some(c), None)).map_err(|e| Box::new(e.into_diagnostic()))
            }
            CacheChoice::Default => match Cache::open(Cache::default_dir()) {
                Ok(c) => Ok((Some(c), None)),
                Err(e) => Ok((None, Some(cache_unavailable_warning(&e)))),
            },
            CacheChoice::Remote(url) => {
                let local = Cache::open(Cache::default_dir()).map_err(|e| Box::new(e.into_diagnostic()))?;
                Ok(open_remote(local, url))
            }
        }
    }
}

#[cfg(feature = "remote-cache")]
fn open_remote(local: Cache, url: &str) -> (Option<Cache>, Option<Diagnostic>) {
    match crate::cache::remote::open(url, local.dir()) {
        Ok(tier) => (Some(local.with_remote(tier)), None),
        Err(w) => (Some(local), Some(*w)),
    }
}

#[cfg(not(feature = "remote-cache"))]
fn open_remote(local: Cache, url: &str) -> (Option<Cache>, Option<Diagnostic>) {
    let w = Diagnostic::warning(
        crate::diagnostic::Code::W0507,
        "remote tube cache unavailable; continuing with the local cache",
    )
    .with_note(format!("`{url}`: this build of islc has no remote cache (the `remote-cache` feature)"));
    (Some(local), Some(w))
}

/// Run `f` on a pool of `threads` workers (the global pool when `None`). `Err` is the usage
/// error's message (zero threads, or a pool that cannot start).
pub fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T, String> {
    match threads {
        None => Ok(f()),
        Some(0) => Err("threads must be at least 1".into()),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map(|pool| pool.install(f))
            .map_err(|e| format!("cannot start {n} threads: {e}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnostic::Code;

    fn file(dir: &Path, text: &str) -> PathBuf {
        let p = dir.join("s.isl");
        std::fs::write(&p, text).expect("write");
        p
    }

    #[test]
    fn grid_override_reads_both_flags_and_bounds_the_scale() {
        assert_eq!(grid_override(None, None), Ok(None));
        assert_eq!(grid_override(None, Some(0.5)), Ok(Some(GridOverride::Scale(0.5))));
        assert_eq!(
            grid_override(Some("x=3"), Some(0.5)),
            Ok(Some(GridOverride::Counts(vec![("x".into(), 3)])))
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, MAX_GRID_SCALE * 2.0] {
            assert!(grid_override(None, Some(bad)).unwrap_err().starts_with("invalid --grid-scale"), "{bad}");
        }
        assert!(grid_override(Some("x"), None).unwrap_err().starts_with("invalid --grid:"));
    }

    #[test]
    fn load_refuses_in_order_and_says_how_to_exit() {
        let dir = tempfile::tempdir().expect("tempdir");
        let e = load(&dir.path().join("missing.isl"), &LoadOptions::default()).unwrap_err();
        assert!(matches!(e, LoadError::Read(_)) && e.exit_code() == 2, "{e:?}");

        let bad = file(dir.path(), "vehicle V: nosuch {}\n");
        let e = load(&bad, &LoadOptions::default()).unwrap_err();
        assert!(
            matches!(&e, LoadError::Rejected { diagnostics, usage: None, .. }
            if diagnostics.iter().any(Diagnostic::is_error)),
            "{e:?}"
        );
        assert_eq!(e.exit_code(), 1);

        let example = Path::new("examples/crossing_2d.isl");
        let axis = LoadOptions { grid: Some(GridOverride::Counts(vec![("q".into(), 3)])), max_memory: None };
        let e = load(example, &axis).unwrap_err();
        assert!(
            matches!(&e, LoadError::Rejected { usage: Some(m), .. } if m.contains("no grid axis `q`")),
            "{e:?}"
        );
        assert_eq!(e.exit_code(), 2);

        let tiny = LoadOptions { grid: None, max_memory: Some(1024) };
        let e = load(example, &tiny).unwrap_err();
        assert!(
            matches!(&e, LoadError::Rejected { diagnostics, usage: None, .. }
            if diagnostics.last().is_some_and(|d| d.code == Code::E0406)),
            "{e:?}"
        );

        let s = load(example, &LoadOptions::default()).expect("the example loads");
        assert!(!s.grid_overridden && s.warnings.iter().all(|d| !d.is_error()));
        let same = LoadOptions { grid: Some(GridOverride::Scale(1.0)), max_memory: None };
        assert!(!load(example, &same).expect("loads").grid_overridden);
        let coarse = LoadOptions { grid: Some(GridOverride::Scale(0.5)), max_memory: None };
        assert!(load(example, &coarse).expect("loads").grid_overridden);
    }

    #[test]
    fn the_grid_lints_describe_the_grid_that_is_solved() {
        // On a 3 × 3 grid the example's sets are narrower than a cell (W0102): linted for the
        // solved grid, and the file's own grid lints are gone.
        let example = Path::new("examples/crossing_2d.isl");
        let fine = load(example, &LoadOptions::default()).expect("loads");
        let counts = GridOverride::Counts(vec![("x".into(), 3), ("y".into(), 3)]);
        let c = load(example, &LoadOptions { grid: Some(counts), max_memory: None }).expect("loads");
        assert!(c.grid_overridden);
        let narrow = |ds: &[Diagnostic]| ds.iter().filter(|d| d.code == Code::W0102).count();
        assert_eq!(narrow(&fine.warnings), 0, "{:?}", fine.warnings);
        assert!(narrow(&c.warnings) > 0, "{:?}", c.warnings);
        let head = |s| crate::check::lints::decl_head(&c.map, s);
        let solved = crate::check::lints::grid_lints(&c.hir, &head);
        let of_file =
            crate::check::lints::grid_lints(&fine.hir, &|s| crate::check::lints::decl_head(&fine.map, s));
        for d in &c.warnings {
            assert!(!of_file.contains(d) || solved.contains(d), "a lint of the file's grid is left: {d:?}");
        }
        assert!(solved.iter().all(|d| c.warnings.contains(d)));
    }

    #[test]
    fn the_cache_choice_warns_for_the_default_and_fails_for_a_named_directory() {
        let dir = tempfile::tempdir().expect("tempdir");
        let plain = dir.path().join("plain");
        std::fs::write(&plain, "").expect("write");
        assert!(CacheChoice::Dir(plain.clone()).open().is_err());
        let (c, w) = CacheChoice::Dir(dir.path().join("c")).open().expect("opens");
        assert!(c.is_some() && w.is_none());
        assert!(matches!(CacheChoice::Off.open(), Ok((None, None))));
        assert_eq!(CacheChoice::from_flags(true, Some(&plain)), CacheChoice::Off);
        assert_eq!(CacheChoice::from_flags_env(false, Some(&plain), None), CacheChoice::Dir(plain.clone()));
        // A URL is a remote cache, from the flag or from ISLC_CACHE_URL; the flag wins.
        let s3 = Path::new("s3://bucket/prefix");
        assert_eq!(
            CacheChoice::from_flags_env(false, Some(s3), None),
            CacheChoice::Remote("s3://bucket/prefix".into())
        );
        assert_eq!(
            CacheChoice::from_flags_env(false, None, Some("gs://b/p".into())),
            CacheChoice::Remote("gs://b/p".into())
        );
        assert_eq!(
            CacheChoice::from_flags_env(false, Some(&plain), Some("gs://b".into())),
            CacheChoice::Dir(plain)
        );
        assert_eq!(CacheChoice::from_flags_env(false, None, Some(String::new())), CacheChoice::Default);
        assert_eq!(CacheChoice::from_flags_env(true, None, Some("gs://b".into())), CacheChoice::Off);
    }

    #[test]
    fn with_threads_refuses_zero_and_runs_on_the_pool() {
        assert!(with_threads(Some(0), || ()).is_err());
        assert_eq!(with_threads(Some(2), rayon::current_num_threads), Ok(2));
        assert_eq!(with_threads(None, || 7), Ok(7));
    }
}
