//! A results directory as the viewer draws it: every layer's x–y mask at each output sample,
//! sliced or projected, the scene's geometry and verdicts, and `islc query`'s answer at a point.
//!
//! Everything is read once, through the results module's guard ([`crate::results::guard`]),
//! when [`ResultsView::open`] is called; a frame is then a few index operations on memory.
//! Only the satisfaction tubes are kept over the full grid (they are the layer that can be
//! sliced), the corridor cells and danger sets as their saved x–y tubes.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use ndarray::{Array2, Array3, ArrayView2, ArrayViewD, Axis, Ix3};
use serde::Serialize;
use serde_json::{Value, json};

use crate::control::results::{load_vehicle, manifest_grid};
use crate::control::{ValueTube, query};
use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};
use crate::model::Model;
use crate::results::guard::{read_manifest, read_report};
use crate::results::{AxisInfo, Manifest, RegionKind, Report, TubeKind, project_tube_xy};

/// What a layer of the map is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LayerKind {
    /// The x–y cells of the vehicle's corridor (what lower vehicles keep away from).
    Corridor,
    /// The danger set the vehicle avoided (higher vehicles' corridors, inflated).
    Danger,
    /// The satisfaction set: the states from which the specification can still be met.
    Satisfaction,
}

/// One drawn layer: a vehicle's set of one kind, `[n_times, n_x, n_y]` (`≤ 0` inside).
#[derive(Clone, Debug, Serialize)]
pub struct LayerInfo {
    pub vehicle: String,
    pub kind: LayerKind,
}

/// A non-position axis of the satisfaction tubes, which the viewer slices or projects.
#[derive(Clone, Debug, Serialize)]
pub struct SliceAxis {
    /// Index of the axis in the state (the manifest's `axes`).
    pub axis: usize,
    pub name: String,
    pub unit: String,
    /// The grid's node coordinates.
    pub values: Vec<f64>,
}

/// Which value each non-position axis is held at (`None`: projected, the minimum over it).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Slice(pub Vec<Option<usize>>);

struct VehicleView {
    name: String,
    /// The satisfaction tube over the full grid, and the grid and times for queries.
    tube: ValueTube,
    /// Its projection on x–y at every sample.
    projected: Array3<f32>,
    corridor: Option<Array3<f32>>,
    danger: Option<Array3<f32>>,
    /// The model, for queries, or why there is none.
    model: Result<Model, String>,
    footprint: f64,
}

/// A results directory, read for the viewer.
pub struct ResultsView {
    pub dir: PathBuf,
    pub manifest: Manifest,
    pub report: Report,
    vehicles: Vec<VehicleView>,
    road: Option<Array2<f32>>,
    /// The joint scenario to animate (`joint.trajectories.json`), as the page reads it.
    trajectories: Option<Value>,
    layers: Vec<(usize, LayerKind)>,
}

/// Why a frame or a query cannot be answered (an HTTP 400 or 404).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadQuery(pub String);

fn bad(msg: impl Into<String>) -> BadQuery {
    BadQuery(msg.into())
}

/// `cells` packed one bit per cell, `≤ 0` set, in C order (`i_x · n_y + i_y`), least significant
/// bit first: what the page decodes.
pub fn pack_mask(cells: &ArrayView2<f32>) -> Vec<u8> {
    let mut out = vec![0u8; cells.len().div_ceil(8)];
    for (i, v) in cells.iter().enumerate() {
        if *v <= 0.0 {
            out[i / 8] |= 1 << (i % 8);
        }
    }
    out
}

/// `bytes` in standard base64: how masks travel inside JSON.
pub fn base64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

impl ResultsView {
    /// Read `dir` (through the guard). The scenario file is re-checked for the queries' models
    /// (as `islc query` does); when it cannot be, everything but the query is still shown.
    pub fn open(dir: &Path) -> Result<ResultsView, Box<Diagnostic>> {
        let diag = |e: crate::results::OutputError| Box::new(e.into_diagnostic());
        let manifest = read_manifest(dir).map_err(diag)?;
        let report = read_report(dir).map_err(diag)?;
        let grid = manifest_grid(&manifest)?;
        let position = manifest.position_axes;
        let footprints = crate::control::results::recheck(&report)
            .ok()
            .map(|hir| hir.vehicles.iter().map(|v| (v.name.clone(), v.footprint)).collect::<Vec<_>>());
        let mut vehicles = Vec::new();
        for name in &manifest.vehicles {
            let xy = |kind: TubeKind| -> Result<Option<Array3<f32>>, Box<Diagnostic>> {
                let Some(e) = manifest.tube(name, kind) else { return Ok(None) };
                let a = manifest.load_tube(dir, e).map_err(diag)?;
                a.into_dimensionality::<Ix3>().map(Some).map_err(|_| {
                    Box::new(
                        Diagnostic::error(Code::E0503, "cannot read the results directory")
                            .with_note(format!("the {} tube of `{name}` is not an x–y tube", kind.as_str())),
                    )
                })
            };
            let (tube, model) = match load_vehicle(dir, name, TubeKind::Satisfaction) {
                Ok(r) => (r.tube, Ok(r.model)),
                Err(why) => {
                    let Some(e) = manifest.tube(name, TubeKind::Satisfaction) else {
                        return Err(why);
                    };
                    if e.axes.len() != manifest.axes.len() {
                        return Err(why);
                    }
                    let values = manifest.load_tube(dir, e).map_err(diag)?;
                    let tube = ValueTube::new(grid.clone(), values, manifest.times.clone())
                        .map_err(|e| Box::new(e.into_diagnostic()))?;
                    let note = why.notes.first().map(|n| format!(": {n}")).unwrap_or_default();
                    (tube, Err(format!("{}{note}", why.message)))
                }
            };
            let projected = project_tube_xy(&tube.values.view(), position);
            let footprint =
                footprints.as_ref().and_then(|f| f.iter().find(|(n, _)| n == name)).map_or(0.0, |(_, r)| *r);
            vehicles.push(VehicleView {
                name: name.clone(),
                tube,
                projected,
                corridor: xy(TubeKind::CorridorCells)?,
                danger: xy(TubeKind::Danger)?,
                model,
                footprint,
            });
        }
        let road = match manifest.region(None, RegionKind::Road) {
            Some(r) => Some(manifest.load_region(dir, r).map_err(diag)?),
            None => None,
        };
        let trajectories = match crate::results::load_joint(dir) {
            Ok(Some(j)) => Some(json!({
                "index": j.index,
                "passed": j.passed,
                "scenarios": j.scenarios,
                "scenarios_passed": j.scenarios_passed,
                "clearance": j.clearance,
                "closest": j.closest.map(|(a, b, d, t)| json!({"a": a, "b": b, "distance": d, "at": t})),
                "tracks": j.tracks.iter().map(|(v, t)| json!({"vehicle": v, "t": t.t, "xy": t.xy})).collect::<Vec<_>>(),
            })),
            Ok(None) => None,
            Err(e) => {
                eprintln!("islc view: warning: the trajectories are not shown: {e}");
                None
            }
        };
        let mut layers = Vec::new();
        for (i, v) in vehicles.iter().enumerate() {
            if v.corridor.is_some() {
                layers.push((i, LayerKind::Corridor));
            }
            if v.danger.is_some() {
                layers.push((i, LayerKind::Danger));
            }
            layers.push((i, LayerKind::Satisfaction));
        }
        Ok(ResultsView { dir: dir.to_path_buf(), manifest, report, vehicles, road, trajectories, layers })
    }

    /// The layers of every frame, in the order their masks come.
    pub fn layers(&self) -> Vec<LayerInfo> {
        self.layers
            .iter()
            .map(|&(v, kind)| LayerInfo { vehicle: self.vehicles[v].name.clone(), kind })
            .collect()
    }

    /// The axes the satisfaction sets can be sliced along (every non-position axis).
    pub fn slice_axes(&self) -> Vec<SliceAxis> {
        let [px, py] = self.manifest.position_axes;
        self.manifest
            .axes
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != px && *i != py)
            .map(|(i, a)| SliceAxis {
                axis: i,
                name: a.name.clone(),
                unit: a.unit.clone(),
                values: (0..a.count).map(|k| a.coord(k)).collect(),
            })
            .collect()
    }

    /// Bytes of one layer's mask.
    pub fn mask_bytes(&self) -> usize {
        let [nx, ny] = self.manifest.xy_shape();
        (nx * ny).div_ceil(8)
    }

    /// Parse `theta:3,v:2` (axis names or state indices, node indices); every axis not named
    /// is projected.
    pub fn parse_slice(&self, text: &str) -> Result<Slice, BadQuery> {
        let axes = self.slice_axes();
        let mut held = vec![None; axes.len()];
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (name, k) =
                part.split_once(':').ok_or_else(|| bad(format!("`{part}` is not `axis:index`")))?;
            let a = axes
                .iter()
                .position(|a| a.name == name || a.axis.to_string() == name)
                .ok_or_else(|| bad(format!("`{name}` is not an axis that can be sliced")))?;
            let k: usize = k.parse().map_err(|_| bad(format!("`{k}` is not a node index")))?;
            if k >= axes[a].values.len() {
                return Err(bad(format!(
                    "`{name}` has {} nodes: index {k} is past its end",
                    axes[a].values.len()
                )));
            }
            held[a] = Some(k);
        }
        Ok(Slice(held))
    }

    fn sample(&self, t: usize) -> Result<usize, BadQuery> {
        if t < self.manifest.times.len() {
            Ok(t)
        } else {
            Err(bad(format!(
                "sample {t} is past the last one ({})",
                self.manifest.times.len().saturating_sub(1)
            )))
        }
    }

    /// The x–y satisfaction set of vehicle `v` at sample `t`, with `slice`'s axes held.
    fn satisfaction(&self, v: usize, t: usize, slice: &Slice) -> Array2<f32> {
        let veh = &self.vehicles[v];
        if slice.0.iter().all(Option::is_none) {
            return veh.projected.index_axis(Axis(0), t).to_owned();
        }
        let axes = self.slice_axes();
        let mut view: ArrayViewD<f32> = veh.tube.values.index_axis(Axis(0), t);
        let mut position = self.manifest.position_axes;
        // Highest axis first, so the lower axes keep their indices.
        for (a, k) in axes.iter().zip(&slice.0).rev() {
            if let Some(k) = k {
                view = view.index_axis_move(Axis(a.axis), *k);
                for p in position.iter_mut().filter(|p| **p > a.axis) {
                    *p -= 1;
                }
            }
        }
        crate::results::project_xy(&view, position)
    }

    /// Every layer's mask at sample `t` ([`ResultsView::layers`]' order), one after the other.
    pub fn frame(&self, t: usize, slice: &Slice) -> Result<Vec<u8>, BadQuery> {
        let t = self.sample(t)?;
        let mut out = Vec::with_capacity(self.layers.len() * self.mask_bytes());
        for &(v, kind) in &self.layers {
            let veh = &self.vehicles[v];
            let m = match kind {
                LayerKind::Corridor => veh.corridor.as_ref().map(|c| pack_mask(&c.index_axis(Axis(0), t))),
                LayerKind::Danger => veh.danger.as_ref().map(|c| pack_mask(&c.index_axis(Axis(0), t))),
                LayerKind::Satisfaction => Some(pack_mask(&self.satisfaction(v, t, slice).view())),
            };
            out.extend(m.unwrap_or_else(|| vec![0; self.mask_bytes()]));
        }
        Ok(out)
    }

    /// The scene: grid, geometry, verdicts and reasons, the layers and the slice axes.
    pub fn scene(&self) -> Value {
        let m = &self.manifest;
        let [px, py] = m.position_axes;
        let vehicles: Vec<Value> = self
            .vehicles
            .iter()
            .map(|v| {
                let r = self.report.vehicles.iter().find(|r| r.name == v.name);
                json!({
                    "name": v.name,
                    "feasible": r.map(|r| r.feasible),
                    "entry_fraction": r.map(|r| r.entry_fraction),
                    "departure": r.and_then(|r| r.departure),
                    "arrival": r.and_then(|r| r.arrival),
                    "t_a": r.and_then(|r| r.t_a),
                    "t_b": r.and_then(|r| r.t_b),
                    "margins": r.and_then(|r| r.margins),
                    "reason": r.and_then(|r| r.reason.clone()),
                    "footprint": v.footprint,
                    "query": v.model.as_ref().err().map_or(Value::Null, |e| json!(e)),
                })
            })
            .collect();
        json!({
            "mode": "results",
            "title": self.report.run.input,
            "x": axis_json(&m.axes[px]),
            "y": axis_json(&m.axes[py]),
            "times": m.times,
            "vehicles": vehicles,
            "layers": self.layers(),
            "slice_axes": self.slice_axes(),
            "boxes": m.boxes,
            "road": self.road.as_ref().map(|r| base64(&pack_mask(&r.view()))),
            "mask_bytes": self.mask_bytes(),
            "exit_code": self.report.exit_code,
            "warnings": self.report.warnings,
            "clearance": self.trajectories.as_ref().and_then(|t| t.get("clearance").cloned()),
            "trajectories": self.trajectories.is_some(),
        })
    }

    /// The joint scenario of `joint.trajectories.json`, if the directory has one.
    pub fn trajectories(&self) -> Option<&Value> {
        self.trajectories.as_ref()
    }

    /// `islc query`'s answer for `vehicle` at sample `t` and the point `(x, y)`: the other state
    /// coordinates are the slice's held nodes, and on projected axes the node where the value
    /// is least (the state the projection shows at that cell).
    pub fn query(&self, vehicle: &str, t: usize, xy: [f64; 2], slice: &Slice) -> Result<Value, BadQuery> {
        let t = self.sample(t)?;
        let v = self
            .vehicles
            .iter()
            .position(|v| v.name == vehicle)
            .ok_or_else(|| bad(format!("no vehicle `{vehicle}` in the results")))?;
        let veh = &self.vehicles[v];
        let model = veh.model.as_ref().map_err(|e| bad(format!("queries are not available: {e}")))?;
        let m = &self.manifest;
        let [px, py] = m.position_axes;
        let node = |a: &AxisInfo, c: f64| -> Result<usize, BadQuery> {
            let [lo, hi] = a.bounds;
            if !(c.is_finite() && c >= lo && c <= hi) {
                return Err(bad(format!("{} = {c} is outside the grid's [{lo}, {hi}]", a.name)));
            }
            // A one-node axis has no spacing: every point is its node (NaN casts to 0).
            Ok((((c - lo) / a.grid_axis().spacing()).round() as usize).min(a.count - 1))
        };
        let (ix, iy) = (node(&m.axes[px], xy[0])?, node(&m.axes[py], xy[1])?);
        // The nodes of the other axes: held, or the least value's over the projected ones.
        let axes = self.slice_axes();
        let at_t = veh.tube.values.index_axis(Axis(0), t);
        let mut best: Option<(f32, Vec<usize>)> = None;
        let counts: Vec<usize> = axes.iter().map(|a| a.values.len()).collect();
        let mut idx: Vec<usize> = slice.0.iter().map(|k| k.unwrap_or(0)).collect();
        loop {
            let mut full = vec![0usize; m.axes.len()];
            full[px] = ix;
            full[py] = iy;
            for (a, &k) in axes.iter().zip(&idx) {
                full[a.axis] = k;
            }
            let value = at_t[full.as_slice()];
            if best.as_ref().is_none_or(|b| value < b.0) {
                best = Some((value, full));
            }
            // The next combination of the projected axes (held axes stay).
            let mut carry = true;
            for (j, k) in idx.iter_mut().enumerate() {
                if !carry {
                    break;
                }
                if slice.0[j].is_some() {
                    continue;
                }
                *k += 1;
                if *k < counts[j] {
                    carry = false;
                } else {
                    *k = 0;
                }
            }
            if carry {
                break;
            }
        }
        let (_, full) = best.ok_or_else(|| bad("the grid is empty"))?;
        let mut z: Vec<f64> = full.iter().enumerate().map(|(a, &k)| m.axes[a].coord(k)).collect();
        z[px] = xy[0];
        z[py] = xy[1];
        let time = m.times[t];
        let q = query(model, &veh.tube, &z, time, 0.0).map_err(|e| bad(e.into_diagnostic().message))?;
        Ok(json!({
            "vehicle": vehicle,
            "time": time,
            "state": model.states.iter().zip(&z).map(|(s, v)| json!([s.name, v])).collect::<Vec<_>>(),
            "inputs": model.inputs.iter().map(|u| json!({"name": u.name, "unit": u.unit, "lo": u.lo, "hi": u.hi})).collect::<Vec<_>>(),
            "query": q,
        }))
    }

    /// What `--export` embeds: every layer's mask at every sample, projected, and for each
    /// satisfaction layer also held at each node of one axis at a time (the others projected),
    /// in the order [`export_stride`] gives: sample by sample, layer by layer.
    pub fn export_masks(&self) -> Vec<u8> {
        let axes = self.slice_axes();
        let mut out = Vec::new();
        for t in 0..self.manifest.times.len() {
            for &(v, kind) in &self.layers {
                let veh = &self.vehicles[v];
                match kind {
                    LayerKind::Corridor | LayerKind::Danger => {
                        let a = if kind == LayerKind::Corridor { &veh.corridor } else { &veh.danger };
                        if let Some(a) = a {
                            out.extend(pack_mask(&a.index_axis(Axis(0), t)));
                        }
                    }
                    LayerKind::Satisfaction => {
                        out.extend(pack_mask(&veh.projected.index_axis(Axis(0), t)));
                        for (j, a) in axes.iter().enumerate() {
                            for k in 0..a.values.len() {
                                let mut s = Slice(vec![None; axes.len()]);
                                s.0[j] = Some(k);
                                out.extend(pack_mask(&self.satisfaction(v, t, &s).view()));
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// Masks per layer and sample in [`ResultsView::export_masks`]: 1 for corridor and danger
/// layers, `1 + Σ nodes` for satisfaction layers.
pub fn export_stride(kind: LayerKind, slice_axes: &[SliceAxis]) -> usize {
    match kind {
        LayerKind::Satisfaction => 1 + slice_axes.iter().map(|a| a.values.len()).sum::<usize>(),
        _ => 1,
    }
}

fn axis_json(a: &AxisInfo) -> Value {
    json!({"name": a.name, "unit": a.unit, "lo": a.bounds[0], "hi": a.bounds[1], "n": a.count})
}
