//! The trajectory files of a results directory, written by `islc simulate`: the per-vehicle
//! `<V>.trajectories.json` and the joint `joint.trajectories.json`, read as untrusted input
//! (regular files of bounded size, times and states checked against each other) for `islc plot`
//! and `islc view`.

use std::path::Path;

use serde::Deserialize;

use super::{OutputError, Track};

#[derive(Deserialize)]
struct TrajIn {
    satisfied: bool,
    t: Vec<f64>,
    z: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
struct VehicleFileIn {
    trajectories: Vec<TrajIn>,
}

#[derive(Deserialize)]
struct JointVehicleIn {
    vehicle: String,
    trajectory: TrajIn,
}

#[derive(Deserialize)]
struct PairIn {
    a: String,
    b: String,
    min_distance: Option<f64>,
    at: Option<f64>,
}

#[derive(Deserialize)]
struct ScenarioIn {
    index: usize,
    passed: bool,
    vehicles: Vec<JointVehicleIn>,
    pairs: Vec<PairIn>,
}

#[derive(Deserialize)]
struct SummaryIn {
    clearance: f64,
    sampled: usize,
    passed: usize,
}

#[derive(Deserialize)]
struct JointFileIn {
    summary: SummaryIn,
    position_axes: [usize; 2],
    scenarios: Vec<ScenarioIn>,
}

fn malformed(path: &Path, reason: String) -> OutputError {
    OutputError::Malformed { path: path.to_path_buf(), reason }
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Option<T>, OutputError> {
    // A FIFO or a link in place of a trajectory file is refused, never read.
    if super::guard::regular_file(path, super::guard::MAX_JSON_BYTES)?.is_none() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(path).map_err(|e| malformed(path, e.to_string()))?;
    serde_json::from_str(&text).map(Some).map_err(|e| malformed(path, e.to_string()))
}

fn to_track(path: &Path, t: &TrajIn, position: [usize; 2]) -> Result<Track, OutputError> {
    if t.t.len() != t.z.len() || t.t.is_empty() || t.z.iter().any(|z| z.len() <= position[0].max(position[1]))
    {
        return Err(malformed(path, "a trajectory's times and states do not match".into()));
    }
    Ok(Track { t: t.t.clone(), xy: t.z.iter().map(|z| [z[position[0]], z[position[1]]]).collect() })
}

/// One scenario of `joint.trajectories.json`, ready to draw.
pub struct JointScene {
    pub index: usize,
    pub passed: bool,
    pub scenarios: usize,
    pub scenarios_passed: usize,
    pub clearance: f64,
    /// `(vehicle, track)` in priority order.
    pub tracks: Vec<(String, Track)>,
    /// The closest encounter: `(a, b, distance, time)`.
    pub closest: Option<(String, String, f64, f64)>,
}

/// The scenario to draw of `dir/joint.trajectories.json` (`None` when there is no such file).
pub fn load_joint(dir: &Path) -> Result<Option<JointScene>, OutputError> {
    let path = dir.join("joint.trajectories.json");
    let Some(file) = read_json::<JointFileIn>(&path)? else { return Ok(None) };
    let closest_of = |s: &ScenarioIn| {
        s.pairs
            .iter()
            .filter_map(|p| Some((p.a.clone(), p.b.clone(), p.min_distance?, p.at?)))
            .min_by(|a, b| a.2.total_cmp(&b.2))
    };
    let pick = file
        .scenarios
        .iter()
        .filter_map(|s| closest_of(s).map(|c| (s, c.2)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|p| p.0)
        .or(file.scenarios.first());
    let Some(s) = pick else { return Ok(None) };
    let tracks = s
        .vehicles
        .iter()
        .map(|v| Ok((v.vehicle.clone(), to_track(&path, &v.trajectory, file.position_axes)?)))
        .collect::<Result<Vec<_>, OutputError>>()?;
    Ok(Some(JointScene {
        index: s.index,
        passed: s.passed,
        scenarios: file.summary.sampled,
        scenarios_passed: file.summary.passed,
        clearance: file.summary.clearance,
        tracks,
        closest: closest_of(s),
    }))
}

/// The trajectories of `dir/<vehicle>.trajectories.json` as `(x–y track, satisfied)`, in the
/// file's order (`None` when there is no such file).
pub fn load_vehicle_trajectories(
    dir: &Path,
    vehicle: &str,
    position: [usize; 2],
) -> Result<Option<Vec<(Track, bool)>>, OutputError> {
    let path = dir.join(format!("{vehicle}.trajectories.json"));
    let Some(file) = read_json::<VehicleFileIn>(&path)? else { return Ok(None) };
    file.trajectories
        .iter()
        .map(|t| Ok((to_track(&path, t, position)?, t.satisfied)))
        .collect::<Result<_, _>>()
        .map(Some)
}
