//! `manifest.json`: the axes, sample times and every saved array of a results directory.

use std::path::Path;

use ndarray::{Array2, ArrayD};
use serde::{Deserialize, Serialize};

use super::*;
use crate::model::{GridAxis, StateVar};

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
