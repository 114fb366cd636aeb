//! A vehicle's model and satisfaction tube, rebuilt from an `islc verify` results directory.
//!
//! The results hold the tubes and the grid (`manifest.json`) but not the model's dynamics, so
//! the scenario is re-read from the path stored in `report.json`'s `run.input` (as given to
//! `islc verify`, i.e. relative to the directory `islc verify` ran in) and re-checked. The grid
//! is the manifest's (it may differ from the file's after `--grid`); the vehicle's model must
//! have the manifest's state names in the same order, or [`Code::E0602`] is reported.

use super::{ControlError, ValueTube};
use crate::check::hir::Hir;
use crate::check::{FsLoader, check_source};
use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};
use crate::hj::Grid;
use crate::model::{GridSpec, Model};
use crate::results::guard::{read_manifest, read_report};
use crate::results::{Manifest, Report, TubeKind};
use crate::source::SourceMap;
use std::path::Path;

/// What a query or a simulation of one vehicle needs.
#[derive(Debug)]
pub struct VehicleResults {
    pub report: Report,
    pub manifest: Manifest,
    /// The re-checked scenario (grid as in the file, not overridden).
    pub hir: Hir,
    /// Index of the vehicle in `hir.vehicles`.
    pub vehicle: usize,
    pub model: Model,
    /// The satisfaction tube on the manifest's grid.
    pub tube: ValueTube,
}

impl IntoDiagnostic for ControlError {
    fn into_diagnostic(self) -> Diagnostic {
        match self {
            ControlError::OutsideGrid { .. } | ControlError::OutsideHorizon { .. } => {
                Diagnostic::error(Code::E0604, self.to_string())
                    .with_help("query a state inside the grid and a time inside the horizon")
            }
            ControlError::Dimension { .. } => Diagnostic::error(Code::E0603, self.to_string())
                .with_help("give one value per state variable"),
            ControlError::Shape { .. } | ControlError::ModelMismatch { .. } => {
                Diagnostic::error(Code::E0602, self.to_string())
                    .with_help("run `islc verify` again to refresh the results")
            }
        }
    }
}

/// The grid of a manifest.
pub fn manifest_grid(m: &Manifest) -> Result<Grid, Box<Diagnostic>> {
    Grid::new(&GridSpec { axes: m.axes.iter().map(|a| a.grid_axis()).collect() }).map_err(|e| {
        Box::new(
            Diagnostic::error(Code::E0503, "cannot read the results directory")
                .with_note(format!("the manifest's grid is invalid: {e}")),
        )
    })
}

/// Re-check the scenario file a report names.
pub fn recheck(report: &Report) -> Result<Hir, Box<Diagnostic>> {
    let path = Path::new(&report.run.input);
    let fail = |why: String| {
        Box::new(
            Diagnostic::error(Code::E0602, "cannot re-check the scenario of the results directory")
                .with_note(why)
                .with_help("run the command from the directory `islc verify` ran in, or verify again"),
        )
    };
    let text = crate::source::read_source(path).map_err(fail)?;
    let mut map = SourceMap::new();
    let id = map.add(path.display().to_string(), text, false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    hir.ok_or_else(|| fail(format!("`{}` no longer checks ({} errors)", path.display(), diags.error_count())))
}

/// Load `vehicle` of the results directory `dir` with the tube of `kind`.
pub fn load_vehicle(dir: &Path, vehicle: &str, kind: TubeKind) -> Result<VehicleResults, Box<Diagnostic>> {
    let report = read_report(dir).map_err(|e| Box::new(e.into_diagnostic()))?;
    let manifest = read_manifest(dir).map_err(|e| Box::new(e.into_diagnostic()))?;
    if !manifest.vehicles.iter().any(|v| v == vehicle) {
        return Err(Box::new(
            Diagnostic::error(Code::E0601, format!("no vehicle `{vehicle}` in `{}`", dir.display()))
                .with_help(format!("the results hold {}", manifest.vehicles.join(", "))),
        ));
    }
    let hir = recheck(&report)?;
    let mismatch = |why: String| {
        Box::new(
            Diagnostic::error(Code::E0602, "the scenario does not match its results directory")
                .with_note(why)
                .with_help("run `islc verify` again to refresh the results"),
        )
    };
    let vi = hir
        .vehicles
        .iter()
        .position(|v| v.name == vehicle)
        .ok_or_else(|| mismatch(format!("`{}` has no vehicle `{vehicle}`", report.run.input)))?;
    let model = hir.models[hir.vehicles[vi].model.0 as usize].model.clone();
    let names: Vec<&str> = model.states.iter().map(|s| s.name.as_str()).collect();
    let axes: Vec<&str> = manifest.axes.iter().map(|a| a.name.as_str()).collect();
    if names != axes {
        return Err(mismatch(format!("the model's states are {names:?}, the results' axes {axes:?}")));
    }
    let entry = manifest
        .tube(vehicle, kind)
        .ok_or_else(|| mismatch(format!("no {} tube of `{vehicle}` in the manifest", kind.as_str())))?;
    if entry.axes.len() != manifest.axes.len() {
        return Err(mismatch(format!("the {} tube of `{vehicle}` is not over the full grid", kind.as_str())));
    }
    let values = manifest.load_tube(dir, entry).map_err(|e| Box::new(e.into_diagnostic()))?;
    let grid = manifest_grid(&manifest)?;
    let tube =
        ValueTube::new(grid, values, manifest.times.clone()).map_err(|e| Box::new(e.into_diagnostic()))?;
    Ok(VehicleResults { report, manifest, hir, vehicle: vi, model, tube })
}
