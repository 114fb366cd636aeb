//! The results directory of `islc verify --out DIR`: what a run found, in files a user, numpy,
//! `islc plot` and (later) `islc query` can read.
//!
//! ```text
//! DIR/report.json      verdicts, entry fractions, t_a, t_b, pass times and cache hits, the run's
//!                      settings (input, grid, scheme, threads, cache) and the exit code's meaning
//! DIR/manifest.json    axes (name, unit, bounds, count, periodic), sample times, one entry per
//!                      saved array (tubes, x–y outlines) and the entry/exit boxes as polygons
//! DIR/<vehicle>.<kind>.npy      tubes: f32, shape [n_times, n_1, ..., n_d], C order
//! DIR/<vehicle>.<kind>_xy.npy   x–y arrays: [n_times, n_x, n_y] tubes or [n_x, n_y] outlines
//! ```
//!
//! Every array is an implicit surface: a value `≤ 0` means "inside". Axis order in the arrays is
//! state order (the manifest's `axes`), after the leading time axis for tubes; x–y arrays are
//! indexed `[.., i_x, i_y]` with `x`, `y` the manifest's `position_axes`. All files are written
//! to a temporary name in `DIR` and renamed, and `manifest.json` and `report.json` last, so a
//! reader never sees a manifest naming an incomplete file. Only the files the manifest lists
//! belong to the run; files of an earlier run in the same directory are not removed.
//!
//! Exit codes of `islc verify`, also recorded in each report: [`EXIT_FEASIBLE`] (0) when every
//! vehicle is feasible, [`EXIT_INFEASIBLE`] (3) when the run completed and some vehicle is not,
//! [`EXIT_ERROR`] (1) on errors (no report is written then).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::io::{self, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ndarray::{Array2, Array3, ArrayD, ArrayView2, ArrayView3, ArrayViewD, Axis, Ix2, Ix3};
use ndarray_npy::{ReadNpyExt, WriteNpyExt};
use serde::{Deserialize, Serialize};

use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};
use crate::model::{GridAxis, SetExpr, StateVar};

/// Every vehicle's specification is feasible.
pub const EXIT_FEASIBLE: i32 = 0;
/// An error stopped the run (bad input, I/O, numerics); no report is written.
pub const EXIT_ERROR: i32 = 1;
/// The run completed and at least one vehicle's specification is infeasible.
pub const EXIT_INFEASIBLE: i32 = 3;

/// Name of the report file in a results directory.
pub const REPORT_FILE: &str = "report.json";
/// Name of the manifest file in a results directory.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Version of the report and manifest layout; bumped on incompatible changes.
pub const RESULTS_FORMAT_VERSION: u32 = 1;
/// numpy's dtype string of every saved array (little-endian f32).
pub const DTYPE: &str = "<f4";

// ---- report ------------------------------------------------------------------------------

/// `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub format_version: u32,
    /// islc's version (`CARGO_PKG_VERSION`).
    pub islc_version: String,
    /// The run's settings.
    #[serde(flatten)]
    pub run: RunInfo,
    /// One entry per vehicle, in priority order (highest first).
    pub vehicles: Vec<VehicleReport>,
    /// Wall-clock seconds of the whole run (parsing to writing results).
    pub total_seconds: f64,
    /// The process exit code of this run (see [`EXIT_FEASIBLE`], [`EXIT_INFEASIBLE`]).
    pub exit_code: i32,
    /// What each exit code means, so a reader of the file needs no documentation.
    pub exit_codes: BTreeMap<String, String>,
    /// Warnings of the run, one line each (`W0501: ...`).
    pub warnings: Vec<String>,
}

/// The settings a run used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The input file as given on the command line.
    pub input: String,
    /// The grid used, after any `--grid` override.
    pub grid: Vec<AxisInfo>,
    /// Whether `--grid` changed the file's grid.
    pub grid_overridden: bool,
    pub times: TimeInfo,
    pub scheme: SchemeInfo,
    /// Worker threads of the runtime.
    pub threads: usize,
    pub cache: CacheInfo,
}

/// Horizon and sampling of the tubes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimeInfo {
    /// Seconds.
    pub horizon: f64,
    /// Seconds between output samples.
    pub step: f64,
    pub samples: usize,
}

/// The numerical scheme, as names (e.g. `"weno3"`, `"tvd-rk3"`, `"global-lax-friedrichs"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SchemeInfo {
    pub space: String,
    pub time: String,
    pub dissipation: String,
    pub cfl: f64,
    /// `"f32"` or `"f64"`: the precision values are stored in.
    pub precision: String,
}

/// Where offline tubes were looked up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CacheInfo {
    pub enabled: bool,
    /// The cache directory, when enabled.
    pub dir: Option<String>,
}

/// One vehicle's verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleReport {
    pub name: String,
    /// Feasible iff the satisfaction set meets the entry set inside the departure window.
    pub feasible: bool,
    /// Fraction (0 to 1) of the entry set's grid nodes that are feasible.
    pub entry_fraction: f64,
    /// First sample time (s) at which the offline tube overlaps the danger set; `null` when it
    /// never does (no higher-priority vehicle, or no overlap).
    pub t_a: Option<f64>,
    /// One sample past the last overlap (s): the online pass covers `[0, t_b]`; `null` as `t_a`.
    pub t_b: Option<f64>,
    /// Departure window used, `[from, to]` seconds, when the file or the rule gave one.
    pub departure: Option<[f64; 2]>,
    /// Arrival window used, `[from, to]` seconds.
    pub arrival: Option<[f64; 2]>,
    /// The passes run for this vehicle, in execution order.
    pub passes: Vec<PassReport>,
    /// Whether the vehicle is admitted (it is feasible): only admitted vehicles' corridors are
    /// danger for lower ones.
    #[serde(default)]
    pub admitted: bool,
    /// Higher-priority vehicles that were not admitted, so this vehicle was verified without
    /// them.
    #[serde(default)]
    pub verified_without: Vec<String>,
    /// The safety distance applied around admitted higher-priority corridors and its parts
    /// (the largest over those vehicles); `null` when no admitted vehicle is above this one.
    #[serde(default)]
    pub margins: Option<Margins>,
    /// Why an infeasible vehicle is infeasible; `null` when feasible.
    #[serde(default)]
    pub reason: Option<Reason>,
}

/// The parts of the distance kept between a vehicle's reference point and the corridor cells
/// of a higher-priority vehicle (metres): the danger set is those cells inflated by `total`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    /// The scenario's `clearance`.
    pub clearance: f64,
    /// Both vehicles' footprint radii.
    pub footprints: f64,
    /// Half the x–y cell diagonal: the lower vehicle's position between nodes.
    pub grid: f64,
    /// The higher vehicle's largest planar speed × half the sampling step: its motion between
    /// two output samples.
    pub sampling: f64,
    pub total: f64,
}

/// Why a vehicle is infeasible.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reason {
    /// `grid`, `no-departure-window` or `no-arrival-window`.
    pub kind: String,
    pub message: String,
}

/// One pass of the runtime.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PassReport {
    pub kind: PassKind,
    /// Wall-clock seconds (loading from the cache, for a cached pass).
    pub seconds: f64,
    /// Whether the result came from the offline cache.
    pub cached: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PassKind {
    Offline,
    Online,
    Corridor,
}

impl PassKind {
    pub const ALL: [PassKind; 3] = [PassKind::Offline, PassKind::Online, PassKind::Corridor];

    pub fn as_str(self) -> &'static str {
        match self {
            PassKind::Offline => "offline",
            PassKind::Online => "online",
            PassKind::Corridor => "corridor",
        }
    }
}

impl std::fmt::Display for PassKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Report {
    /// A report of a completed run; the exit code follows from the verdicts.
    pub fn new(
        run: RunInfo,
        vehicles: Vec<VehicleReport>,
        total_seconds: f64,
        warnings: Vec<String>,
    ) -> Report {
        let exit_code = if vehicles.iter().all(|v| v.feasible) { EXIT_FEASIBLE } else { EXIT_INFEASIBLE };
        let exit_codes = [
            (EXIT_FEASIBLE, "every vehicle's specification is feasible"),
            (EXIT_ERROR, "an error stopped the run (no report is written then)"),
            (EXIT_INFEASIBLE, "the run completed and at least one vehicle's specification is infeasible"),
        ]
        .into_iter()
        .map(|(c, m)| (c.to_string(), m.to_string()))
        .collect();
        Report {
            format_version: RESULTS_FORMAT_VERSION,
            islc_version: env!("CARGO_PKG_VERSION").to_string(),
            run,
            vehicles,
            total_seconds,
            exit_code,
            exit_codes,
            warnings,
        }
    }

    pub fn all_feasible(&self) -> bool {
        self.vehicles.iter().all(|v| v.feasible)
    }

    /// The report as pretty JSON (what `--format json` prints and `report.json` holds).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("invariant: a report always serializes")
    }
}

// ---- manifest ----------------------------------------------------------------------------

/// One grid axis, as recorded in reports and manifests.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisInfo {
    /// The state variable's name (`x`, `theta`).
    pub name: String,
    /// Its SI unit (`m`, `rad`, `m/s`).
    pub unit: String,
    /// `[lo, hi]`; on a periodic axis `hi` is not a node.
    pub bounds: [f64; 2],
    /// Number of nodes.
    pub count: usize,
    pub periodic: bool,
}

impl AxisInfo {
    pub fn new(state: &StateVar, axis: &GridAxis) -> AxisInfo {
        AxisInfo {
            name: state.name.clone(),
            unit: state.unit.clone(),
            bounds: [axis.lo, axis.hi],
            count: axis.n,
            periodic: axis.periodic,
        }
    }

    pub fn grid_axis(&self) -> GridAxis {
        GridAxis { lo: self.bounds[0], hi: self.bounds[1], n: self.count, periodic: self.periodic }
    }

    /// Coordinate of node `k` (f64, as the runtime computes it).
    pub fn coord(&self, k: usize) -> f64 {
        self.grid_axis().coord(k)
    }
}

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format_version: u32,
    pub islc_version: String,
    /// The state grid every tube is sampled on, in state order.
    pub axes: Vec<AxisInfo>,
    /// Indices into `axes` of the position coordinates `x`, `y` (the plane of x–y arrays).
    pub position_axes: [usize; 2],
    /// Sample times (s), one per tube row.
    pub times: Vec<f64>,
    /// Vehicle names in priority order (highest first).
    pub vehicles: Vec<String>,
    /// Saved tubes and x–y tubes.
    pub tubes: Vec<TubeEntry>,
    /// Saved 2-D x–y implicit surfaces (road and constraint outlines).
    pub regions: Vec<RegionEntry>,
    /// Entry and exit boxes projected on x–y, as closed polygons.
    pub boxes: Vec<BoxEntry>,
}

/// What a saved tube holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TubeKind {
    /// The vehicle's satisfaction set over time (offline tube, replaced on `[0, t_b]` by the
    /// online one): what the verdict is read from.
    Satisfaction,
    /// The offline reach-avoid tube `R(G; C)` over the whole horizon.
    Offline,
    /// The online re-solve over `[0, t_b]` against the danger set.
    Online,
    /// The vehicle's corridor: what lower-priority vehicles must avoid.
    Corridor,
    /// The danger set this vehicle avoided (projected, inflated higher-priority corridors).
    Danger,
    /// The x–y cells of the vehicle's corridor (`≤ 0` at every corner of every cell its
    /// admitted states may occupy): what danger sets of lower vehicles are measured from.
    CorridorCells,
}

impl TubeKind {
    pub fn as_str(self) -> &'static str {
        match self {
            TubeKind::Satisfaction => "satisfaction",
            TubeKind::Offline => "offline",
            TubeKind::Online => "online",
            TubeKind::Corridor => "corridor",
            TubeKind::Danger => "danger",
            TubeKind::CorridorCells => "corridor_cells",
        }
    }
}

/// One saved tube.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TubeEntry {
    pub vehicle: String,
    pub kind: TubeKind,
    /// File name relative to the results directory.
    pub file: String,
    /// `[n_times, ...]`: the full grid, or `[n_times, n_x, n_y]` for an x–y tube.
    pub shape: Vec<usize>,
    pub dtype: String,
    /// Which state axes the dimensions after time are: all of them in order, or
    /// `position_axes` for an x–y tube.
    pub axes: Vec<usize>,
}

/// What a saved 2-D region is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RegionKind {
    /// The drivable area of the scene (shared by all vehicles, `vehicle` null).
    Road,
    /// A vehicle's constraint set projected on x–y (min over the other axes).
    Constraint,
}

/// One saved x–y region, shape `[n_x, n_y]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegionEntry {
    pub vehicle: Option<String>,
    pub kind: RegionKind,
    pub file: String,
    pub shape: Vec<usize>,
    pub dtype: String,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoxKind {
    Entry,
    Exit,
}

/// An entry or exit box of a vehicle, as a polygon in the x–y plane (vertices in order, not
/// repeated at the end).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxEntry {
    pub vehicle: String,
    pub kind: BoxKind,
    pub polygon: Vec<[f64; 2]>,
}

impl Manifest {
    /// Shape of a full tube: `[n_times, n_1, ..., n_d]`.
    pub fn tube_shape(&self) -> Vec<usize> {
        std::iter::once(self.times.len()).chain(self.axes.iter().map(|a| a.count)).collect()
    }

    /// `[n_x, n_y]`.
    pub fn xy_shape(&self) -> [usize; 2] {
        [self.axes[self.position_axes[0]].count, self.axes[self.position_axes[1]].count]
    }

    /// The first tube of `vehicle` of `kind`.
    pub fn tube(&self, vehicle: &str, kind: TubeKind) -> Option<&TubeEntry> {
        self.tubes.iter().find(|t| t.vehicle == vehicle && t.kind == kind)
    }

    /// The region of `kind` for `vehicle` (`None`: scene-wide).
    pub fn region(&self, vehicle: Option<&str>, kind: RegionKind) -> Option<&RegionEntry> {
        self.regions.iter().find(|r| r.vehicle.as_deref() == vehicle && r.kind == kind)
    }

    /// Loads a tube listed in this manifest from `dir`, checking its shape.
    pub fn load_tube(&self, dir: &Path, entry: &TubeEntry) -> Result<ArrayD<f32>, OutputError> {
        let a = read_npy_file::<ArrayD<f32>>(&dir.join(&entry.file))?;
        check_loaded_shape(&dir.join(&entry.file), a.shape(), &entry.shape)?;
        Ok(a)
    }

    /// Loads a region listed in this manifest from `dir`, checking its shape.
    pub fn load_region(&self, dir: &Path, entry: &RegionEntry) -> Result<Array2<f32>, OutputError> {
        let a = read_npy_file::<Array2<f32>>(&dir.join(&entry.file))?;
        check_loaded_shape(&dir.join(&entry.file), a.shape(), &entry.shape)?;
        Ok(a)
    }

    /// Checks internal consistency (what a reader relies on); returns the first problem.
    pub fn validate(&self) -> Result<(), String> {
        if self.format_version != RESULTS_FORMAT_VERSION {
            return Err(format!(
                "format version {} (this islc reads {RESULTS_FORMAT_VERSION})",
                self.format_version
            ));
        }
        let d = self.axes.len();
        let [px, py] = self.position_axes;
        if px >= d || py >= d || px == py {
            return Err(format!("position axes {:?} invalid for {d} axes", self.position_axes));
        }
        if let Some(a) = self
            .axes
            .iter()
            .find(|a| a.count < 2 || a.bounds[0].partial_cmp(&a.bounds[1]) != Some(std::cmp::Ordering::Less))
        {
            return Err(format!("axis `{}` has {} nodes on {:?}", a.name, a.count, a.bounds));
        }
        let known = |v: &str| self.vehicles.iter().any(|n| n == v);
        for t in &self.tubes {
            if !known(&t.vehicle) {
                return Err(format!("tube `{}` of unknown vehicle `{}`", t.file, t.vehicle));
            }
            let expect: Vec<usize> = std::iter::once(self.times.len())
                .chain(t.axes.iter().map(|&i| self.axes.get(i).map_or(0, |a| a.count)))
                .collect();
            if t.shape != expect {
                return Err(format!("tube `{}` has shape {:?}, expected {:?}", t.file, t.shape, expect));
            }
        }
        for r in &self.regions {
            if r.shape != self.xy_shape() {
                return Err(format!(
                    "region `{}` has shape {:?}, expected {:?}",
                    r.file,
                    r.shape,
                    self.xy_shape()
                ));
            }
        }
        Ok(())
    }
}

// ---- errors ------------------------------------------------------------------------------

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("cannot write `{}`: {source}", path.display())]
    Write { path: PathBuf, source: io::Error },
    #[error("cannot read `{}`: {source}", path.display())]
    Read { path: PathBuf, source: io::Error },
    #[error("`{}` is not a valid islc results file: {reason}", path.display())]
    Malformed { path: PathBuf, reason: String },
    #[error("unknown vehicle `{vehicle}` (the manifest lists {known:?})")]
    UnknownVehicle { vehicle: String, known: Vec<String> },
    #[error("array for `{what}` has shape {found:?}, expected {expected:?}")]
    Shape { what: String, found: Vec<usize>, expected: Vec<usize> },
    #[error("invalid results layout: {reason}")]
    Layout { reason: String },
    #[error("the results need about {} and `{}` has {} free", human_bytes(*need), dir.display(), human_bytes(*free))]
    NoSpace { dir: PathBuf, need: u64, free: u64 },
}

/// `4.2 GB`, `468 MB`, `12 kB`, `512 B` (decimal units).
pub fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.0} MB", b / 1e6)
    } else if b >= 1e3 {
        format!("{:.0} kB", b / 1e3)
    } else {
        format!("{bytes} B")
    }
}

/// The bytes a results directory still needs for `planned` files (name, size), given the sizes
/// of files already there that they replace: the new sizes, less what the replaced files free,
/// plus the largest file (it is written beside the one it replaces before the rename).
pub fn space_needed(planned: &[(String, u64)], existing: impl Fn(&str) -> u64) -> u64 {
    let new: u64 = planned.iter().map(|(_, n)| n).sum();
    let freed: u64 = planned.iter().map(|(f, _)| existing(f)).sum();
    let largest = planned.iter().map(|(_, n)| *n).max().unwrap_or(0);
    let need = new.saturating_sub(freed);
    if freed > 0 { need + largest } else { need }
}

impl IntoDiagnostic for OutputError {
    fn into_diagnostic(self) -> Diagnostic {
        match self {
            OutputError::Write { .. } => Diagnostic::error(Code::E0502, "cannot write the results directory")
                .with_note(self.to_string())
                .with_help("choose another directory with `--out DIR`"),
            OutputError::NoSpace { .. } => {
                Diagnostic::error(Code::E0502, "not enough free space for the results directory")
                    .with_note(self.to_string())
                    .with_note("checked before solving, so no work is lost")
                    .with_help(
                        "free some space, choose another directory with `--out DIR`, or coarsen the grid",
                    )
            }
            OutputError::Read { .. } | OutputError::Malformed { .. } => {
                Diagnostic::error(Code::E0503, "cannot read the results directory")
                    .with_note(self.to_string())
                    .with_help("give a directory written by `islc verify --out DIR`, or run it again")
            }
            OutputError::UnknownVehicle { .. } | OutputError::Shape { .. } | OutputError::Layout { .. } => {
                Diagnostic::internal(format!("results writer misused: {self}"))
            }
        }
    }
}

// ---- writer ------------------------------------------------------------------------------

/// Writes a results directory: arrays as they are computed, then manifest and report.
#[derive(Debug)]
pub struct ResultsWriter {
    dir: PathBuf,
    manifest: Manifest,
    /// The background writer of [`ResultsWriter::write_tube_shared`], when started.
    background: Option<Background>,
}

/// A thread writing queued tubes, so that writing results overlaps the next vehicle's passes.
#[derive(Debug)]
struct Background {
    tx: std::sync::mpsc::SyncSender<(String, Arc<ArrayD<f32>>)>,
    handle: std::thread::JoinHandle<Result<(), OutputError>>,
}

/// Tubes queued for the background writer beyond the one being written (bounds the memory the
/// queue holds: on the reference grid a tube is 468 MB).
const WRITE_QUEUE: usize = 2;

impl ResultsWriter {
    /// Creates `dir` (and parents) and removes a `manifest.json` and `report.json` left by an
    /// earlier run, so a run that fails half-way never leaves a manifest naming this run's files.
    pub fn create(
        dir: &Path,
        axes: Vec<AxisInfo>,
        position_axes: [usize; 2],
        times: Vec<f64>,
        vehicles: Vec<String>,
    ) -> Result<ResultsWriter, OutputError> {
        let manifest = Manifest {
            format_version: RESULTS_FORMAT_VERSION,
            islc_version: env!("CARGO_PKG_VERSION").to_string(),
            axes,
            position_axes,
            times,
            vehicles,
            tubes: Vec::new(),
            regions: Vec::new(),
            boxes: Vec::new(),
        };
        manifest.validate().map_err(|reason| OutputError::Layout { reason })?;
        if let Some(v) = manifest.vehicles.iter().find(|v| !is_file_safe(v)) {
            return Err(OutputError::Layout {
                reason: format!("vehicle name `{v}` is not a plain identifier"),
            });
        }
        fs::create_dir_all(dir).map_err(|source| OutputError::Write { path: dir.to_path_buf(), source })?;
        for f in [MANIFEST_FILE, REPORT_FILE] {
            let p = dir.join(f);
            match fs::remove_file(&p) {
                Ok(()) => {}
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(source) => return Err(OutputError::Write { path: p, source }),
            }
        }
        Ok(ResultsWriter { dir: dir.to_path_buf(), manifest, background: None })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Checks, before any work, that the directory's file system has room for the `planned`
    /// files (name, bytes); files of those names already there count as freed. When the free
    /// space cannot be determined, nothing is checked.
    pub fn ensure_space(&self, planned: &[(String, u64)]) -> Result<(), OutputError> {
        let existing = |f: &str| fs::metadata(self.dir.join(f)).map(|m| m.len()).unwrap_or(0);
        let need = space_needed(planned, existing);
        match fs4::available_space(&self.dir) {
            Ok(free) if free < need => Err(OutputError::NoSpace { dir: self.dir.clone(), need, free }),
            _ => Ok(()),
        }
    }

    /// The manifest so far.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// Saves a full tube (shape `[n_times, n_1, ..., n_d]`) as `<vehicle>.<kind>.npy`,
    /// replacing an earlier tube of the same vehicle and kind.
    pub fn write_tube(
        &mut self,
        vehicle: &str,
        kind: TubeKind,
        values: &ArrayViewD<f32>,
    ) -> Result<PathBuf, OutputError> {
        let entry = self.tube_entry(vehicle, kind, values.shape())?;
        let path = write_npy_atomic(&self.dir, &entry.file, values)?;
        self.push_tube(entry);
        Ok(path)
    }

    /// The manifest entry of a full tube of `vehicle`, after checking the vehicle and the shape.
    fn tube_entry(&self, vehicle: &str, kind: TubeKind, shape: &[usize]) -> Result<TubeEntry, OutputError> {
        self.check_vehicle(vehicle)?;
        let expected = self.manifest.tube_shape();
        check_shape(&format!("{vehicle} {}", kind.as_str()), shape, &expected)?;
        Ok(TubeEntry {
            vehicle: vehicle.into(),
            kind,
            file: format!("{vehicle}.{}.npy", kind.as_str()),
            shape: expected,
            dtype: DTYPE.into(),
            axes: (0..self.manifest.axes.len()).collect(),
        })
    }

    /// As [`ResultsWriter::write_tube`], on a background thread: the call returns once the
    /// tube is queued (it blocks while [`WRITE_QUEUE`] tubes are waiting). Errors of the write
    /// are returned by [`ResultsWriter::wait`] (or by a later call, once the writer stopped).
    pub fn write_tube_shared(
        &mut self,
        vehicle: &str,
        kind: TubeKind,
        values: Arc<ArrayD<f32>>,
    ) -> Result<(), OutputError> {
        let entry = self.tube_entry(vehicle, kind, values.shape())?;
        if self.background.is_none() {
            let (tx, rx) = std::sync::mpsc::sync_channel::<(String, Arc<ArrayD<f32>>)>(WRITE_QUEUE);
            let dir = self.dir.clone();
            let handle = std::thread::Builder::new()
                .name("islc-results".into())
                .spawn(move || {
                    for (file, values) in rx {
                        write_npy_atomic(&dir, &file, &*values)?;
                    }
                    Ok(())
                })
                .map_err(|source| OutputError::Write { path: self.dir.clone(), source })?;
            self.background = Some(Background { tx, handle });
        }
        let bg = self.background.as_ref().expect("invariant: started above");
        if bg.tx.send((entry.file.clone(), values)).is_err() {
            // The writer stopped on an error: report it.
            self.wait()?;
        }
        self.push_tube(entry);
        Ok(())
    }

    /// Waits until every tube queued by [`ResultsWriter::write_tube_shared`] is written.
    pub fn wait(&mut self) -> Result<(), OutputError> {
        let Some(Background { tx, handle }) = self.background.take() else { return Ok(()) };
        drop(tx);
        match handle.join() {
            Ok(r) => r,
            Err(_) => Err(OutputError::Write {
                path: self.dir.clone(),
                source: io::Error::other("the results writer thread panicked"),
            }),
        }
    }

    /// Saves an x–y tube (shape `[n_times, n_x, n_y]`, e.g. a danger set before broadcasting)
    /// as `<vehicle>.<kind>_xy.npy`.
    pub fn write_xy_tube(
        &mut self,
        vehicle: &str,
        kind: TubeKind,
        values: &ArrayView3<f32>,
    ) -> Result<PathBuf, OutputError> {
        self.check_vehicle(vehicle)?;
        let [nx, ny] = self.manifest.xy_shape();
        let expected = vec![self.manifest.times.len(), nx, ny];
        check_shape(&format!("{vehicle} {} (x-y)", kind.as_str()), values.shape(), &expected)?;
        let file = format!("{vehicle}.{}_xy.npy", kind.as_str());
        let path = write_npy_atomic(&self.dir, &file, values)?;
        let axes = self.manifest.position_axes.to_vec();
        self.push_tube(TubeEntry {
            vehicle: vehicle.into(),
            kind,
            file,
            shape: expected,
            dtype: DTYPE.into(),
            axes,
        });
        Ok(path)
    }

    /// Saves an x–y region (shape `[n_x, n_y]`): the road (`vehicle` `None`) or a vehicle's
    /// projected constraint.
    pub fn write_region(
        &mut self,
        vehicle: Option<&str>,
        kind: RegionKind,
        values: &ArrayView2<f32>,
    ) -> Result<PathBuf, OutputError> {
        if let Some(v) = vehicle {
            self.check_vehicle(v)?;
        }
        let expected = self.manifest.xy_shape().to_vec();
        let kind_name = match kind {
            RegionKind::Road => "road",
            RegionKind::Constraint => "constraint",
        };
        check_shape(kind_name, values.shape(), &expected)?;
        let file = match vehicle {
            Some(v) => format!("{v}.{kind_name}_xy.npy"),
            None => format!("{kind_name}_xy.npy"),
        };
        let path = write_npy_atomic(&self.dir, &file, values)?;
        self.manifest.regions.retain(|r| !(r.vehicle.as_deref() == vehicle && r.kind == kind));
        self.manifest.regions.push(RegionEntry {
            vehicle: vehicle.map(str::to_string),
            kind,
            file,
            shape: expected,
            dtype: DTYPE.into(),
        });
        Ok(path)
    }

    /// Records an entry or exit box as an x–y polygon (at least 3 vertices).
    pub fn add_box(
        &mut self,
        vehicle: &str,
        kind: BoxKind,
        polygon: Vec<[f64; 2]>,
    ) -> Result<(), OutputError> {
        self.check_vehicle(vehicle)?;
        if polygon.len() < 3 || polygon.iter().flatten().any(|c| !c.is_finite()) {
            return Err(OutputError::Layout {
                reason: format!("box polygon {polygon:?} needs 3 finite vertices"),
            });
        }
        self.manifest.boxes.retain(|b| !(b.vehicle == vehicle && b.kind == kind));
        self.manifest.boxes.push(BoxEntry { vehicle: vehicle.into(), kind, polygon });
        Ok(())
    }

    /// Writes `manifest.json`, then `report.json`, and returns the manifest.
    pub fn finish(mut self, report: &Report) -> Result<Manifest, OutputError> {
        self.wait()?;
        let mut manifest = self.manifest;
        manifest.tubes.sort_by_key(|t| (vehicle_rank(&manifest.vehicles, &t.vehicle), t.kind));
        let m = serde_json::to_string_pretty(&manifest).expect("invariant: a manifest always serializes");
        write_atomic(&self.dir, MANIFEST_FILE, |w| w.write_all(m.as_bytes()))?;
        write_atomic(&self.dir, REPORT_FILE, |w| w.write_all(report.to_json().as_bytes()))?;
        Ok(manifest)
    }

    fn check_vehicle(&self, vehicle: &str) -> Result<(), OutputError> {
        if self.manifest.vehicles.iter().any(|v| v == vehicle) {
            Ok(())
        } else {
            Err(OutputError::UnknownVehicle {
                vehicle: vehicle.into(),
                known: self.manifest.vehicles.clone(),
            })
        }
    }

    fn push_tube(&mut self, entry: TubeEntry) {
        self.manifest.tubes.retain(|t| t.file != entry.file);
        self.manifest.tubes.push(entry);
    }
}

fn vehicle_rank(vehicles: &[String], v: &str) -> usize {
    vehicles.iter().position(|n| n == v).unwrap_or(usize::MAX)
}

fn is_file_safe(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

fn check_shape(what: &str, found: &[usize], expected: &[usize]) -> Result<(), OutputError> {
    if found == expected {
        Ok(())
    } else {
        Err(OutputError::Shape { what: what.into(), found: found.to_vec(), expected: expected.to_vec() })
    }
}

fn check_loaded_shape(path: &Path, found: &[usize], expected: &[usize]) -> Result<(), OutputError> {
    if found == expected {
        Ok(())
    } else {
        Err(OutputError::Malformed {
            path: path.to_path_buf(),
            reason: format!("shape {found:?}, the manifest says {expected:?}"),
        })
    }
}

/// Writes `name` in `dir` through a temporary file and a rename.
fn write_atomic(
    dir: &Path,
    name: &str,
    f: impl FnOnce(&mut BufWriter<&mut fs::File>) -> io::Result<()>,
) -> Result<PathBuf, OutputError> {
    let path = dir.join(name);
    let err = |source| OutputError::Write { path: path.clone(), source };
    let mut tmp = tempfile::Builder::new().prefix(".tmp-").tempfile_in(dir).map_err(err)?;
    {
        let mut w = BufWriter::with_capacity(1 << 20, tmp.as_file_mut());
        f(&mut w).map_err(err)?;
        w.flush().map_err(err)?;
    }
    // Temporary files are private (0600); results are for everyone who can read the directory.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file().set_permissions(fs::Permissions::from_mode(0o644)).map_err(err)?;
    }
    tmp.persist(&path).map_err(|e| err(e.error))?;
    Ok(path)
}

fn write_npy_atomic<A: WriteNpyExt>(dir: &Path, name: &str, array: &A) -> Result<PathBuf, OutputError> {
    write_atomic(dir, name, |w| array.write_npy(w).map_err(io::Error::other))
}

fn read_npy_file<A: ReadNpyExt>(path: &Path) -> Result<A, OutputError> {
    let f = fs::File::open(path).map_err(|source| OutputError::Read { path: path.to_path_buf(), source })?;
    A::read_npy(BufReader::new(f))
        .map_err(|e| OutputError::Malformed { path: path.to_path_buf(), reason: e.to_string() })
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, OutputError> {
    let text =
        fs::read_to_string(path).map_err(|source| OutputError::Read { path: path.to_path_buf(), source })?;
    serde_json::from_str(&text)
        .map_err(|e| OutputError::Malformed { path: path.to_path_buf(), reason: e.to_string() })
}

/// Reads `DIR/report.json`.
pub fn read_report(dir: &Path) -> Result<Report, OutputError> {
    let path = dir.join(REPORT_FILE);
    let r: Report = read_json(&path)?;
    if r.format_version != RESULTS_FORMAT_VERSION {
        return Err(OutputError::Malformed {
            path,
            reason: format!("format version {} (this islc reads {RESULTS_FORMAT_VERSION})", r.format_version),
        });
    }
    Ok(r)
}

/// Reads and validates `DIR/manifest.json`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, OutputError> {
    let path = dir.join(MANIFEST_FILE);
    let m: Manifest = read_json(&path)?;
    m.validate().map_err(|reason| OutputError::Malformed { path, reason })?;
    Ok(m)
}

// ---- projections -------------------------------------------------------------------------

/// Minimum over every axis not in `keep` (indices into `values`' axes): the projection of an
/// implicit surface onto the kept axes (a point is in the projection iff some point above it
/// is in the set). The kept axes stay in their original order. NaNs are ignored.
///
/// Memory: the first fold reads `values` in place (no copy of the full tube); each fold's result
/// is smaller than its input.
pub fn project_min(values: &ArrayViewD<f32>, keep: &[usize]) -> ArrayD<f32> {
    let min = |&acc: &f32, &x: &f32| acc.min(x);
    // Fold the outermost dropped axis first: its sub-views keep the inner axes contiguous.
    // After each fold the later axes' indices shift down by one.
    let mut dropped = (0..values.ndim()).filter(|a| !keep.contains(a)).enumerate().map(|(k, a)| a - k);
    let Some(first) = dropped.next() else { return values.to_owned() };
    let mut out = values.fold_axis(Axis(first), f32::INFINITY, min);
    for ax in dropped {
        out = out.fold_axis(Axis(ax), f32::INFINITY, min);
    }
    out
}

/// Projection of a full tube `[n_times, n_1, ..., n_d]` onto x–y: `[n_times, n_x, n_y]`.
pub fn project_tube_xy(tube: &ArrayViewD<f32>, position_axes: [usize; 2]) -> Array3<f32> {
    let [px, py] = position_axes;
    let p = project_min(tube, &[0, 1 + px, 1 + py]);
    let p = if px < py { p } else { p.permuted_axes(ndarray::IxDyn(&[0, 2, 1])) };
    p.into_dimensionality::<Ix3>().expect("invariant: three kept axes").as_standard_layout().to_owned()
}

/// Projection of a state-space array `[n_1, ..., n_d]` onto x–y: `[n_x, n_y]`.
pub fn project_xy(values: &ArrayViewD<f32>, position_axes: [usize; 2]) -> Array2<f32> {
    let [px, py] = position_axes;
    let p = project_min(values, &[px, py]);
    let p = if px < py { p } else { p.reversed_axes() };
    p.into_dimensionality::<Ix2>().expect("invariant: two kept axes").as_standard_layout().to_owned()
}

/// The x–y outline of a box-like set, for [`ResultsWriter::add_box`]: the set's projection on
/// the position axes `[px, py]` as a polygon (counter-clockwise), clipped to `bounds`
/// (`[[x_lo, x_hi], [y_lo, y_hi]]`, e.g. the grid's). Handles [`SetExpr::Box`],
/// [`SetExpr::Interval`], [`SetExpr::Full`], a [`SetExpr::Polygon`] in the x–y plane, and
/// intersections of axis-aligned ones; constraints on the other axes (heading, speed) do not
/// change the projection and are ignored. Returns `None` for any other set (unions, balls,
/// complements, ...), or an empty projection; plot those from an x–y region array instead.
pub fn xy_outline(set: &SetExpr, position_axes: [usize; 2], bounds: [[f64; 2]; 2]) -> Option<Vec<[f64; 2]>> {
    if let SetExpr::Polygon { axes, vertices } = set {
        return if *axes == position_axes {
            Some(vertices.clone())
        } else if *axes == [position_axes[1], position_axes[0]] {
            // Swapping the coordinates mirrors the polygon: reverse to stay counter-clockwise.
            Some(vertices.iter().rev().map(|&[a, b]| [b, a]).collect())
        } else {
            None
        };
    }
    let [[x0, x1], [y0, y1]] = xy_rect(set, position_axes, bounds)?;
    if x0 >= x1 || y0 >= y1 {
        return None;
    }
    Some(vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
}

/// The axis-aligned rectangle of an axis-aligned set's projection, or `None`.
fn xy_rect(set: &SetExpr, [px, py]: [usize; 2], bounds: [[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let clip = |r: [[f64; 2]; 2], axis: usize, lo: f64, hi: f64| {
        let mut r = r;
        for (k, p) in [px, py].into_iter().enumerate() {
            if axis == p {
                r[k] = [r[k][0].max(lo), r[k][1].min(hi)];
            }
        }
        r
    };
    match set {
        SetExpr::Full => Some(bounds),
        SetExpr::Interval { axis, lo, hi } => Some(clip(bounds, *axis, *lo, *hi)),
        SetExpr::AngleInterval { axis, .. } if *axis != px && *axis != py => Some(bounds),
        SetExpr::Box { axes, lo, hi } => {
            Some(axes.iter().zip(lo.iter().zip(hi)).fold(bounds, |r, (&a, (&l, &h))| clip(r, a, l, h)))
        }
        SetExpr::Intersection(parts) => parts.iter().try_fold(bounds, |r, part| {
            let p = xy_rect(part, [px, py], bounds)?;
            Some([[r[0][0].max(p[0][0]), r[0][1].min(p[0][1])], [r[1][0].max(p[1][0]), r[1][1].min(p[1][1])]])
        }),
        _ => None,
    }
}

// ---- human summary -----------------------------------------------------------------------

fn secs(s: f64) -> String {
    // `+ 0.0` turns the `-0.0` of an empty f64 sum into `0.0` (never print "-0.00 s").
    format!("{:.2} s", s + 0.0)
}

/// A fraction as a percentage with one decimal, or three significant digits below 0.1 % (so a
/// tiny but non-empty feasible part never reads as `0.0%`).
pub fn percent(f: f64) -> String {
    let p = 100.0 * f;
    if p > 0.0 && p < 0.05 { format!("{p:.2e}%") } else { format!("{p:.1}%") }
}

fn opt_time(t: Option<f64>) -> String {
    t.map_or_else(|| "-".to_string(), |t| format!("{t:.2} s"))
}

/// The terminal summary of a report: the run's settings, one table row per vehicle (verdict,
/// entry fraction, `t_a`, `t_b`, and each pass's time with `(cached)` for cache hits), totals
/// and the exit code.
pub fn human_summary(report: &Report) -> String {
    let run = &report.run;
    let mut s = String::new();
    let grid = run.grid.iter().map(|a| format!("{}={}", a.name, a.count)).collect::<Vec<_>>().join(" ");
    let nodes: usize = run.grid.iter().map(|a| a.count).product();
    let _ = writeln!(s, "islc {} verify {}", report.islc_version, run.input);
    let _ = writeln!(
        s,
        "grid {grid} ({nodes} nodes{}), {} samples over {} s, {} {} {} CFL {}, {}, {} thread{}",
        if run.grid_overridden { ", overridden" } else { "" },
        run.times.samples,
        run.times.horizon,
        run.scheme.space,
        run.scheme.time,
        run.scheme.dissipation,
        run.scheme.cfl,
        run.scheme.precision,
        run.threads,
        if run.threads == 1 { "" } else { "s" },
    );
    let _ = writeln!(
        s,
        "cache {}",
        match (&run.cache.enabled, &run.cache.dir) {
            (true, Some(d)) => d.as_str(),
            _ => "disabled",
        }
    );
    s.push('\n');

    let header: Vec<String> = ["vehicle", "feasible", "entry", "t_a", "t_b", "offline", "online", "corridor"]
        .iter()
        .map(|h| h.to_string())
        .collect();
    let mut rows = vec![header];
    for v in &report.vehicles {
        let mut row = vec![
            v.name.clone(),
            if v.feasible { "yes".into() } else { "NO".into() },
            percent(v.entry_fraction),
            opt_time(v.t_a),
            opt_time(v.t_b),
        ];
        for kind in PassKind::ALL {
            let passes: Vec<&PassReport> = v.passes.iter().filter(|p| p.kind == kind).collect();
            row.push(if passes.is_empty() {
                "-".into()
            } else {
                let t: f64 = passes.iter().map(|p| p.seconds).sum();
                let cached = passes.iter().all(|p| p.cached);
                format!("{}{}", secs(t), if cached { " (cached)" } else { "" })
            });
        }
        rows.push(row);
    }
    let widths: Vec<usize> =
        (0..rows[0].len()).map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0)).collect();
    for (i, row) in rows.iter().enumerate() {
        let line: Vec<String> = row
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(c, (cell, &w))| if c == 0 { format!("{cell:<w$}") } else { format!("{cell:>w$}") })
            .collect();
        let _ = writeln!(s, "{}", line.join("  ").trim_end());
        if i == 0 {
            let _ = writeln!(s, "{}", "-".repeat(widths.iter().sum::<usize>() + 2 * (widths.len() - 1)));
        }
    }
    s.push('\n');
    let by_kind = |k: PassKind| -> f64 {
        report.vehicles.iter().flat_map(|v| &v.passes).filter(|p| p.kind == k).map(|p| p.seconds).sum()
    };
    let _ = writeln!(
        s,
        "total {} (offline {}, online {}, corridor {})",
        secs(report.total_seconds),
        secs(by_kind(PassKind::Offline)),
        secs(by_kind(PassKind::Online)),
        secs(by_kind(PassKind::Corridor)),
    );
    for v in &report.vehicles {
        if let Some(r) = &v.reason {
            let _ = writeln!(s, "{}: infeasible ({}): {}", v.name, r.kind, r.message);
        }
        if !v.verified_without.is_empty() {
            let _ =
                writeln!(s, "{}: verified without {} (not admitted)", v.name, v.verified_without.join(", "));
        }
        if let Some(m) = &v.margins {
            let _ = writeln!(
                s,
                "{}: safety distance {:.3} m = clearance {:.3} + footprints {:.3} + grid {:.3} + sampling {:.3}",
                v.name, m.total, m.clearance, m.footprints, m.grid, m.sampling
            );
        }
    }
    let infeasible: Vec<&str> =
        report.vehicles.iter().filter(|v| !v.feasible).map(|v| v.name.as_str()).collect();
    if infeasible.is_empty() {
        let _ = writeln!(s, "every vehicle is feasible (exit code {})", report.exit_code);
    } else {
        let _ = writeln!(s, "infeasible: {} (exit code {})", infeasible.join(", "), report.exit_code);
    }
    for w in &report.warnings {
        let _ = writeln!(s, "warning {w}");
    }
    s
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use ndarray::{Array, Array2, IxDyn};

    pub(crate) fn axes() -> Vec<AxisInfo> {
        let ax = |name: &str, unit: &str, lo: f64, hi: f64, count, periodic| AxisInfo {
            name: name.into(),
            unit: unit.into(),
            bounds: [lo, hi],
            count,
            periodic,
        };
        vec![
            ax("x", "m", -1.2, 1.2, 9, false),
            ax("y", "m", -1.2, 1.2, 8, false),
            ax("theta", "rad", -std::f64::consts::PI, std::f64::consts::PI, 5, true),
        ]
    }

    pub(crate) fn sample_report(feasible: [bool; 2]) -> Report {
        let run = RunInfo {
            input: "examples/t_intersection.isl".into(),
            grid: axes(),
            grid_overridden: true,
            times: TimeInfo { horizon: 1.0, step: 0.25, samples: 5 },
            scheme: SchemeInfo {
                space: "weno3".into(),
                time: "tvd-rk3".into(),
                dissipation: "global-lax-friedrichs".into(),
                cfl: 0.75,
                precision: "f32".into(),
            },
            threads: 2,
            cache: CacheInfo { enabled: true, dir: Some("/tmp/cache".into()) },
        };
        let v1 = VehicleReport {
            name: "V1".into(),
            feasible: feasible[0],
            entry_fraction: 0.875,
            t_a: None,
            t_b: None,
            departure: Some([0.0, 0.8]),
            arrival: Some([2.0, 2.8]),
            passes: vec![
                PassReport { kind: PassKind::Offline, seconds: 16.11, cached: true },
                PassReport { kind: PassKind::Corridor, seconds: 1.5, cached: false },
            ],
            admitted: feasible[0],
            verified_without: vec![],
            margins: None,
            reason: None,
        };
        let v2 = VehicleReport {
            name: "V2".into(),
            feasible: feasible[1],
            entry_fraction: if feasible[1] { 0.5 } else { 0.0 },
            t_a: Some(0.4),
            t_b: Some(2.6),
            departure: None,
            arrival: None,
            passes: vec![
                PassReport { kind: PassKind::Offline, seconds: 13.68, cached: false },
                PassReport { kind: PassKind::Online, seconds: 6.71, cached: false },
                PassReport { kind: PassKind::Corridor, seconds: 2.0, cached: false },
            ],
            admitted: feasible[1],
            verified_without: vec![],
            margins: None,
            reason: None,
        };
        Report::new(run, vec![v1, v2], 40.0, vec!["W0501: corrupt cache entry ignored".into()])
    }

    fn writer(dir: &Path) -> ResultsWriter {
        ResultsWriter::create(
            dir,
            axes(),
            [0, 1],
            vec![0.0, 0.25, 0.5, 0.75, 1.0],
            vec!["V1".into(), "V2".into()],
        )
        .unwrap()
    }

    #[test]
    fn percentages_never_round_a_non_empty_part_to_zero() {
        assert_eq!(percent(0.875), "87.5%");
        assert_eq!(percent(0.0), "0.0%");
        assert_eq!(percent(7.856e-5), "7.86e-3%");
        assert_eq!(percent(1.0), "100.0%");
    }

    #[test]
    fn exit_code_follows_verdicts() {
        assert_eq!(sample_report([true, true]).exit_code, EXIT_FEASIBLE);
        assert_eq!(sample_report([true, false]).exit_code, EXIT_INFEASIBLE);
        assert!(!sample_report([false, true]).all_feasible());
    }

    #[test]
    fn report_json_has_the_documented_keys() {
        let r = sample_report([true, false]);
        let v: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
        for key in
            ["vehicles", "total_seconds", "islc_version", "input", "grid", "scheme", "threads", "exit_code"]
        {
            assert!(v.get(key).is_some(), "missing {key}");
        }
        let v1 = &v["vehicles"][0];
        for key in ["name", "feasible", "entry_fraction", "t_a", "t_b", "passes"] {
            assert!(v1.get(key).is_some(), "missing vehicles[0].{key}");
        }
        assert_eq!(v1["t_a"], serde_json::Value::Null);
        assert_eq!(v["vehicles"][1]["t_b"], 2.6);
        assert_eq!(v1["passes"][0], serde_json::json!({"kind": "offline", "seconds": 16.11, "cached": true}));
        assert_eq!(v["grid"][2]["periodic"], true);
        assert!(v["exit_codes"]["3"].as_str().unwrap().contains("infeasible"));
    }

    #[test]
    fn results_round_trip_through_the_directory() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = writer(dir.path());
        let tube = Array::from_shape_fn(IxDyn(&[5, 9, 8, 5]), |ix| {
            ix[0] as f32 + 10.0 * ix[1] as f32 - ix[2] as f32 + 0.1 * ix[3] as f32
        });
        w.write_tube("V1", TubeKind::Satisfaction, &tube.view()).unwrap();
        w.write_tube("V2", TubeKind::Offline, &tube.view()).unwrap();
        let danger = project_tube_xy(&tube.view(), [0, 1]);
        w.write_xy_tube("V2", TubeKind::Danger, &danger.view()).unwrap();
        let road = Array2::from_shape_fn((9, 8), |(i, j)| i as f32 - j as f32);
        w.write_region(None, RegionKind::Road, &road.view()).unwrap();
        w.write_region(Some("V1"), RegionKind::Constraint, &road.view()).unwrap();
        w.add_box("V1", BoxKind::Entry, vec![[0.7, 0.6], [1.1, 0.6], [1.1, 1.0], [0.7, 1.0]]).unwrap();
        let report = sample_report([true, true]);
        let written = w.finish(&report).unwrap();

        assert_eq!(read_report(dir.path()).unwrap(), report);
        let m = read_manifest(dir.path()).unwrap();
        assert_eq!(m, written);
        assert_eq!(m.tubes.len(), 3);
        assert_eq!(m.tubes[0].file, "V1.satisfaction.npy");
        assert_eq!(m.tubes[0].shape, vec![5, 9, 8, 5]);
        let back = m.load_tube(dir.path(), m.tube("V2", TubeKind::Offline).unwrap()).unwrap();
        assert_eq!(back, tube);
        let d = m.load_tube(dir.path(), m.tube("V2", TubeKind::Danger).unwrap()).unwrap();
        assert_eq!(d.shape(), &[5, 9, 8]);
        assert_eq!(d, danger.into_dyn());
        assert_eq!(m.load_region(dir.path(), m.region(None, RegionKind::Road).unwrap()).unwrap(), road);
        assert_eq!(m.boxes[0].kind, BoxKind::Entry);
        // The manifest's JSON uses the documented names.
        let raw: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(dir.path().join(MANIFEST_FILE)).unwrap()).unwrap();
        assert_eq!(raw["axes"][0]["bounds"], serde_json::json!([-1.2, 1.2]));
        assert_eq!(raw["tubes"][0]["kind"], "satisfaction");
        assert_eq!(raw["tubes"][0]["dtype"], "<f4");
        // No temporary files remain.
        assert!(
            fs::read_dir(dir.path()).unwrap().all(|e| !e
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with('.'))
        );
    }

    #[test]
    fn background_writes_land_before_finish_and_their_errors_surface() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = writer(dir.path());
        let tube = Arc::new(Array::from_shape_fn(IxDyn(&[5, 9, 8, 5]), |ix| ix[0] as f32 - ix[3] as f32));
        // More tubes than the queue holds: the call blocks instead of queueing without bound.
        for v in ["V1", "V2"] {
            for kind in [TubeKind::Satisfaction, TubeKind::Offline, TubeKind::Corridor] {
                w.write_tube_shared(v, kind, tube.clone()).unwrap();
            }
        }
        let bad = Arc::new(Array::<f32, _>::zeros(IxDyn(&[4, 9, 8, 5])));
        assert!(matches!(w.write_tube_shared("V1", TubeKind::Offline, bad), Err(OutputError::Shape { .. })));
        w.wait().unwrap();
        assert_eq!(
            ndarray_npy::read_npy::<_, ArrayD<f32>>(dir.path().join("V2.corridor.npy")).unwrap(),
            *tube
        );
        let m = w.finish(&sample_report([true, true])).unwrap();
        assert_eq!(m.tubes.len(), 6);
        assert_eq!(m.load_tube(dir.path(), m.tube("V1", TubeKind::Offline).unwrap()).unwrap(), *tube);

        // The directory disappears under the writer: the error comes back, not a silent loss.
        let gone = tempfile::tempdir().unwrap();
        let mut w = writer(&gone.path().join("out"));
        fs::remove_dir_all(gone.path().join("out")).unwrap();
        w.write_tube_shared("V1", TubeKind::Satisfaction, tube.clone()).unwrap();
        assert!(matches!(w.wait(), Err(OutputError::Write { .. })));
    }

    #[test]
    fn space_is_checked_before_writing() {
        let planned = vec![("V1.satisfaction.npy".to_string(), 400), ("V1.corridor.npy".to_string(), 100)];
        assert_eq!(space_needed(&planned, |_| 0), 500, "a new directory needs every byte");
        // Replacing an earlier run's files frees their space, but each is written beside the
        // old one before the rename.
        assert_eq!(space_needed(&planned, |f| if f.contains("satisfaction") { 400 } else { 0 }), 100 + 400);
        assert_eq!(space_needed(&planned, |_| 1000), 400);
        assert_eq!(space_needed(&[], |_| 0), 0);
        let dir = tempfile::tempdir().unwrap();
        let w = writer(dir.path());
        assert!(w.ensure_space(&planned).is_ok());
        match w.ensure_space(&[("V1.satisfaction.npy".into(), u64::MAX / 2)]) {
            Err(e @ OutputError::NoSpace { .. }) => {
                let d = e.into_diagnostic();
                assert_eq!(d.code, Code::E0502);
                assert!(d.notes[0].contains("free"), "{d:?}");
            }
            other => panic!("expected NoSpace, got {other:?}"),
        }
        assert_eq!(human_bytes(4_200_000_000), "4.2 GB");
    }

    #[test]
    fn npy_files_have_numpy_headers() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = writer(dir.path());
        let tube = Array::<f32, _>::zeros(IxDyn(&[5, 9, 8, 5]));
        let path = w.write_tube("V1", TubeKind::Corridor, &tube.view()).unwrap();
        let bytes = fs::read(path).unwrap();
        assert_eq!(&bytes[..6], b"\x93NUMPY");
        let header = String::from_utf8_lossy(&bytes[10..128]);
        assert!(header.contains("'descr': '<f4'"), "{header}");
        assert!(header.contains("'fortran_order': False"), "{header}");
        assert!(header.contains("'shape': (5, 9, 8, 5)"), "{header}");
    }

    #[test]
    fn writer_rejects_wrong_shapes_and_unknown_vehicles() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = writer(dir.path());
        let bad = Array::<f32, _>::zeros(IxDyn(&[4, 9, 8, 5]));
        assert!(matches!(w.write_tube("V1", TubeKind::Offline, &bad.view()), Err(OutputError::Shape { .. })));
        let ok = Array::<f32, _>::zeros(IxDyn(&[5, 9, 8, 5]));
        assert!(matches!(
            w.write_tube("V9", TubeKind::Offline, &ok.view()),
            Err(OutputError::UnknownVehicle { .. })
        ));
        assert!(w.add_box("V1", BoxKind::Exit, vec![[0.0, 0.0], [1.0, 0.0]]).is_err());
        assert!(
            ResultsWriter::create(dir.path(), axes(), [0, 0], vec![0.0], vec!["V1".into()]).is_err(),
            "equal position axes"
        );
        assert!(ResultsWriter::create(dir.path(), axes(), [0, 1], vec![0.0], vec!["../x".into()]).is_err());
    }

    #[test]
    fn a_new_run_removes_the_old_manifest_first() {
        let dir = tempfile::tempdir().unwrap();
        writer(dir.path()).finish(&sample_report([true, true])).unwrap();
        assert!(dir.path().join(MANIFEST_FILE).exists());
        let _w = writer(dir.path());
        assert!(!dir.path().join(MANIFEST_FILE).exists());
        assert!(!dir.path().join(REPORT_FILE).exists());
    }

    #[test]
    fn readers_report_missing_and_malformed_files() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(read_report(dir.path()), Err(OutputError::Read { .. })));
        fs::write(dir.path().join(MANIFEST_FILE), "{\"axes\": 3}").unwrap();
        let e = read_manifest(dir.path()).unwrap_err();
        assert!(matches!(e, OutputError::Malformed { .. }));
        assert_eq!(e.into_diagnostic().code, Code::E0503);
        // A manifest naming a tube with the wrong shape on disk.
        let mut w = writer(dir.path());
        let tube = Array::<f32, _>::zeros(IxDyn(&[5, 9, 8, 5]));
        w.write_tube("V1", TubeKind::Offline, &tube.view()).unwrap();
        let m = w.finish(&sample_report([true, true])).unwrap();
        ndarray_npy::write_npy(dir.path().join("V1.offline.npy"), &Array2::<f32>::zeros((2, 2))).unwrap();
        assert!(m.load_tube(dir.path(), &m.tubes[0]).is_err());
    }

    #[test]
    fn projection_is_the_min_over_other_axes() {
        let a = Array::from_shape_fn(IxDyn(&[2, 3, 4]), |ix| (ix[0] * 100 + ix[1] * 10 + ix[2]) as f32);
        let p = project_min(&a.view(), &[1]);
        assert_eq!(p.into_raw_vec_and_offset().0, vec![0.0, 10.0, 20.0]);
        // Position axes in either order give [t, x, y].
        let t = Array::from_shape_fn(IxDyn(&[2, 3, 4, 5]), |ix| (ix[1] * 10 + ix[2] * 100 + ix[3]) as f32);
        let xy = project_tube_xy(&t.view(), [0, 1]);
        assert_eq!(xy.shape(), &[2, 3, 4]);
        assert_eq!(xy[[1, 2, 3]], 320.0);
        let yx = project_tube_xy(&t.view(), [1, 0]);
        assert_eq!(yx.shape(), &[2, 4, 3]);
        assert_eq!(yx[[1, 3, 2]], 320.0);
        let s = project_xy(&t.index_axis(Axis(0), 0).into_dyn(), [2, 0]);
        assert_eq!(s.shape(), &[5, 3]);
        assert_eq!(s[[4, 2]], 24.0);
    }

    #[test]
    fn outlines_of_box_like_sets() {
        let b = [[-1.2, 1.2], [-1.2, 1.2]];
        // entry1 of the reference scenario, with a heading and a speed constraint.
        let entry = SetExpr::Intersection(vec![
            SetExpr::Box { axes: vec![0, 1], lo: vec![-1.0, 0.2], hi: vec![-0.7, 0.5] },
            SetExpr::AngleInterval { axis: 2, lo: -0.6, hi: 0.6 },
            SetExpr::Interval { axis: 4, lo: 0.4, hi: f64::INFINITY },
        ]);
        assert_eq!(
            xy_outline(&entry, [0, 1], b),
            Some(vec![[-1.0, 0.2], [-0.7, 0.2], [-0.7, 0.5], [-1.0, 0.5]])
        );
        // Half-infinite intervals are clipped to the grid; swapped position axes swap the box.
        let arm = SetExpr::Intersection(vec![
            SetExpr::Interval { axis: 0, lo: f64::NEG_INFINITY, hi: 0.0 },
            SetExpr::Interval { axis: 1, lo: 0.2, hi: 1.1 },
        ]);
        assert_eq!(xy_outline(&arm, [0, 1], b), Some(vec![[-1.2, 0.2], [0.0, 0.2], [0.0, 1.1], [-1.2, 1.1]]));
        assert_eq!(xy_outline(&arm, [1, 0], b), Some(vec![[0.2, -1.2], [1.1, -1.2], [1.1, 0.0], [0.2, 0.0]]));
        // Polygons in the plane pass through (swapped: still counter-clockwise).
        let tri = SetExpr::Polygon { axes: [0, 1], vertices: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]] };
        assert_eq!(xy_outline(&tri, [0, 1], b), Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]));
        let swapped = xy_outline(&tri, [1, 0], b).unwrap();
        let area2: f64 = (0..3)
            .map(|k| {
                let ([ax, ay], [bx, by]) = (swapped[k], swapped[(k + 1) % 3]);
                ax * by - bx * ay
            })
            .sum();
        assert!(area2 > 0.0, "{swapped:?}");
        // Disjoint boxes, unions and balls have no box outline.
        let disjoint = SetExpr::Intersection(vec![
            SetExpr::Interval { axis: 0, lo: -1.0, hi: -0.5 },
            SetExpr::Interval { axis: 0, lo: 0.5, hi: 1.0 },
        ]);
        assert_eq!(xy_outline(&disjoint, [0, 1], b), None);
        assert_eq!(xy_outline(&SetExpr::Union(vec![entry.clone(), arm]), [0, 1], b), None);
        let ball = SetExpr::Ball { axes: vec![0, 1], center: vec![0.0, 0.0], radius: 0.3 };
        assert_eq!(xy_outline(&ball, [0, 1], b), None);
        // A heading interval on a position axis is not axis-aligned in x–y terms.
        assert_eq!(xy_outline(&SetExpr::AngleInterval { axis: 0, lo: 0.0, hi: 1.0 }, [0, 1], b), None);
    }

    #[test]
    fn zero_seconds_never_print_negative() {
        let empty: f64 = std::iter::empty::<f64>().sum();
        assert_eq!(secs(empty), "0.00 s");
    }

    #[test]
    fn human_summary_table() {
        insta::assert_snapshot!(human_summary(&sample_report([true, false])));
    }
}
