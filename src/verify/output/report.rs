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
