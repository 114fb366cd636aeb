//! `report.json`: what a run found, per vehicle.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::*;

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
    /// `islc verify --refine`: the same run on a finer grid, and whether each verdict held.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refine: Option<RefineReport>,
}

/// The check of `--refine`: the run again at 1.5× the nodes per axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefineReport {
    /// The finer grid, `AXIS=N,...` (as `--grid` takes it).
    pub grid: String,
    pub vehicles: Vec<RefineVehicle>,
    /// Whether every vehicle's verdict and entry fraction held.
    pub stable: bool,
    /// Wall-clock seconds of the finer run.
    #[serde(default)]
    pub seconds: f64,
}

/// One vehicle on the finer grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RefineVehicle {
    pub name: String,
    pub feasible: bool,
    pub entry_fraction: f64,
    /// The verdict is the same, and the entry fraction within [`RefineVehicle::TOLERANCE`].
    pub stable: bool,
}

impl RefineVehicle {
    /// Entry fractions agree when they differ by at most a quarter of the larger, or by at
    /// most one percentage point.
    pub const TOLERANCE: (f64, f64) = (0.25, 0.01);

    pub fn agrees(coarse: &VehicleReport, fine: &VehicleReport) -> bool {
        let (a, b) = (coarse.entry_fraction, fine.entry_fraction);
        let (rel, abs) = Self::TOLERANCE;
        coarse.feasible == fine.feasible && ((a - b).abs() <= abs || (a - b).abs() <= rel * a.max(b))
    }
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
    /// The preset asked for, where the run was solved at another: `low` and `medium` are
    /// raised to `high` when a corridor is read (W0506; `hj::Accuracy::for_corridors`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accuracy_asked: Option<String>,
}

/// Where offline tubes were looked up.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CacheInfo {
    pub enabled: bool,
    /// The cache directory, when enabled.
    pub dir: Option<String>,
    /// The shared remote cache behind it (`islc verify --cache s3://...`) and what was
    /// transferred.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remote: Option<RemoteInfo>,
}

/// What a run transferred to and from a shared remote cache.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RemoteInfo {
    pub url: String,
    /// Entries downloaded (local misses the remote had), and their compressed bytes.
    pub hits: u64,
    /// Bytes downloaded (compressed), also of entries fetched ahead and then not read.
    pub downloaded_bytes: u64,
    /// Hits that were downloaded ahead of their read, while the run worked.
    #[serde(default)]
    pub prefetched: u64,
    /// Local misses the remote did not have either.
    pub misses: u64,
    /// Entries uploaded, their compressed bytes and their bytes before compression.
    pub uploads: u64,
    pub uploaded_bytes: u64,
    pub uploaded_raw_bytes: u64,
    /// Entries another writer had already uploaded.
    pub already_there: u64,
    /// Whether the remote failed during the run (W0507: the rest of it went without).
    pub unavailable: bool,
}

impl RemoteInfo {
    /// The summary's line.
    pub fn line(&self) -> String {
        let ratio = if self.uploaded_bytes > 0 {
            format!(", {:.2}x compressed", self.uploaded_raw_bytes as f64 / self.uploaded_bytes as f64)
        } else {
            String::new()
        };
        format!(
            "remote {}: {} hits ({} prefetched, {} down), {} misses, {} uploads ({} up{ratio}), {} already there{}",
            self.url,
            self.hits,
            self.prefetched,
            super::human_bytes(self.downloaded_bytes),
            self.misses,
            self.uploads,
            super::human_bytes(self.uploaded_bytes),
            self.already_there,
            if self.unavailable { "; unavailable (W0507)" } else { "" }
        )
    }
}

/// One vehicle's verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleReport {
    pub name: String,
    /// Feasible iff the satisfaction set meets the entry set inside the departure window.
    pub feasible: bool,
    /// Fraction (0 to 1) of the entry set's grid nodes that are feasible: the largest over the
    /// departure window's samples (without a window, over all samples).
    pub entry_fraction: f64,
    /// The fraction at each sample of the departure window, `[t, fraction]` (empty without a
    /// window).
    #[serde(default)]
    pub entry_fractions: Vec<[f64; 2]>,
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
    /// The level-set solver's front error: how far the higher vehicle may truly be outside its
    /// corridor cells ([`crate::verify::danger::FRONT_CELLS`] x–y cells; absent in reports
    /// written before it was kept, where it was 0).
    #[serde(default)]
    pub numerics: f64,
    pub total: f64,
}

/// Why a vehicle is infeasible: the first of the reasons in [`ReasonKind`]'s order that holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reason {
    /// One of [`ReasonKind::ALL`], as its `kebab-case` name.
    pub kind: String,
    pub message: String,
    /// The higher-priority vehicles (the manager: reservations) that block it (`blocked`) or
    /// delay its arrival past its window (`no-arrival-window`); empty otherwise.
    #[serde(default)]
    pub vehicles: Vec<String>,
    /// The times concerned, `[from, to]` seconds: when the blockers' danger sets cover the
    /// vehicle's way (`blocked`), the earliest feasible time and the window's end (window
    /// reasons), or the hole in the corridor (`grid`); `null` when there are none.
    #[serde(default)]
    pub times: Option<[f64; 2]>,
    /// The x–y region concerned (`x: [lo, hi]`, `y: [lo, hi]`): where the blockers' danger sets
    /// cover the vehicle's way, or the entry set's box (`entry-outside-rules`).
    #[serde(default)]
    pub region: Option<XyRegion>,
    /// Resolution facts that may cause the verdict (sets a couple of cells wide, cells wider than
    /// the safety distance): each names the lint that says more.
    #[serde(default)]
    pub grid: Vec<String>,
}

/// The kinds of [`Reason`], in the order they are looked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReasonKind {
    /// The entry or the exit holds no grid node, or the corridor has a hole in time.
    Grid,
    /// No grid node of the entry set satisfies the vehicle's `always` rules.
    EntryOutsideRules,
    /// Even alone (no danger), the goal cannot be reached from the entry inside the horizon.
    GoalUnreachable,
    /// Feasible alone, but the danger sets of higher-priority vehicles remove every departure.
    Blocked,
    /// It can depart, but not inside its departure window.
    NoDepartureWindow,
    /// It cannot arrive inside its arrival window.
    NoArrivalWindow,
}

impl ReasonKind {
    pub const ALL: [ReasonKind; 6] = [
        ReasonKind::Grid,
        ReasonKind::EntryOutsideRules,
        ReasonKind::GoalUnreachable,
        ReasonKind::Blocked,
        ReasonKind::NoDepartureWindow,
        ReasonKind::NoArrivalWindow,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            ReasonKind::Grid => "grid",
            ReasonKind::EntryOutsideRules => "entry-outside-rules",
            ReasonKind::GoalUnreachable => "goal-unreachable",
            ReasonKind::Blocked => "blocked",
            ReasonKind::NoDepartureWindow => "no-departure-window",
            ReasonKind::NoArrivalWindow => "no-arrival-window",
        }
    }
}

impl Reason {
    pub fn new(kind: ReasonKind, message: impl Into<String>) -> Reason {
        Reason {
            kind: kind.as_str().into(),
            message: message.into(),
            vehicles: Vec::new(),
            times: None,
            region: None,
            grid: Vec::new(),
        }
    }
}

/// A box on the position plane (metres).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct XyRegion {
    pub x: [f64; 2],
    pub y: [f64; 2],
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
            refine: None,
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
