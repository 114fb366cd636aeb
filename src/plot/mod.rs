//! `islc plot DIR`: PNG figures of a results directory, in the manner of the paper's Figure 2.
//!
//! Input: a directory written by [`crate::results::ResultsWriter`] (`manifest.json`,
//! optional `report.json`, `.npy` tubes). Output, in `--out` (default `DIR/plots`):
//!
//! - `<vehicle>.png` for each vehicle: a 2 × 3 grid of x–y panels at six sample times spread
//!   over the horizon. Each panel shows the vehicle's satisfaction tube (the offline tube, or
//!   the corridor, when no satisfaction tube was saved) at that time projected on x–y (minimum
//!   over the other axes, so a point is coloured iff the vehicle can be there with *some*
//!   heading and speed), in the vehicle's colour with its zero level set outlined; the road
//!   (and the vehicle's projected constraint, when saved) in beige with a dark outline; the
//!   danger set (the higher-priority corridors this vehicle must avoid) in grey; the vehicle's
//!   entry box (solid) and exit box (dashed). The title gives the verdict from `report.json`.
//! - `all_vehicles.png`: the same six times with every vehicle's corridor (or satisfaction
//!   tube when no corridor was saved) overlaid, one colour per vehicle, with a legend.
//!
//! Text is drawn with DejaVu Sans embedded from `assets/fonts/` (licence beside it), so figures
//! render identically on machines without system fonts.

mod raster;
mod traj;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ndarray::{Array2, Array3, Axis};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};
use crate::results::{
    self, BoxKind, Manifest, OutputError, RegionKind, Report, TubeEntry, TubeKind, VehicleReport,
};
use raster::{Field, NodeAxis, Raster};

const FONT: &str = "islc-sans";
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// One colour per vehicle in priority order (matplotlib's tab10, which is colour-blind aware).
const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [23, 190, 207],
];
const BACKGROUND: [u8; 3] = [255, 255, 255];
const ROAD_FILL: [u8; 3] = [238, 232, 213];
const ROAD_LINE: [u8; 3] = [90, 90, 90];
const DANGER: [u8; 3] = [110, 110, 110];

const PANEL_ROWS: usize = 2;
const PANEL_COLS: usize = 3;
const PANEL: u32 = 470;
const TITLE_H: u32 = 56;
const LEGEND_H: u32 = 56;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error(transparent)]
    Results(#[from] OutputError),
    #[error("the results directory has no satisfaction, offline or corridor tube for vehicle `{vehicle}`")]
    NoTube { vehicle: String },
    #[error("the manifest has no sample times or no vehicles")]
    Empty,
    #[error("cannot create `{}`: {source}", path.display())]
    Dir { path: PathBuf, source: std::io::Error },
    #[error("cannot render `{}`: {reason}", path.display())]
    Render { path: PathBuf, reason: String },
}

impl IntoDiagnostic for PlotError {
    fn into_diagnostic(self) -> Diagnostic {
        match self {
            PlotError::Results(e) => e.into_diagnostic(),
            PlotError::NoTube { .. } | PlotError::Empty => {
                Diagnostic::error(Code::E0503, "nothing to plot in the results directory")
                    .with_note(self.to_string())
                    .with_help("plot a directory written by `islc verify --out DIR`")
            }
            PlotError::Dir { .. } | PlotError::Render { .. } => {
                Diagnostic::error(Code::E0504, "cannot write the figures")
                    .with_note(self.to_string())
                    .with_help("choose another output directory with `--out DIR`")
            }
        }
    }
}

fn register_font() -> Result<(), PlotError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok =
        *DONE.get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PlotError::Render {
            path: PathBuf::from("assets/fonts/DejaVuSans.ttf"),
            reason: "invalid font".into(),
        })
    }
}

/// Renders every figure of results directory `dir` into `out` (default `dir/plots`, created if
/// needed) and returns the files written, vehicles first (priority order), then
/// `all_vehicles.png`.
pub fn plot_dir(dir: &Path, out: Option<&Path>) -> Result<Vec<PathBuf>, PlotError> {
    register_font()?;
    // Untrusted input: names, files and .npy headers are checked before anything is read.
    let manifest = crate::results::guard::read_manifest(dir)?;
    // The report only adds verdicts to titles; plots of a directory without one still work.
    let report = crate::results::guard::read_report(dir).ok();
    if manifest.times.is_empty() || manifest.vehicles.is_empty() {
        return Err(PlotError::Empty);
    }
    let out = out.map_or_else(|| dir.join("plots"), Path::to_path_buf);
    std::fs::create_dir_all(&out).map_err(|source| PlotError::Dir { path: out.clone(), source })?;

    let scene = Scene::load(dir, &manifest)?;
    let mut files = Vec::new();
    let mut overlays = Vec::new();
    for (rank, vehicle) in manifest.vehicles.iter().enumerate() {
        let colour = PALETTE[rank % PALETTE.len()];
        let sat = manifest
            .tube(vehicle, TubeKind::Satisfaction)
            .or_else(|| manifest.tube(vehicle, TubeKind::Offline))
            .or_else(|| manifest.tube(vehicle, TubeKind::Corridor))
            .ok_or_else(|| PlotError::NoTube { vehicle: vehicle.clone() })?;
        let sat_xy = load_xy(dir, &manifest, sat)?;
        let danger =
            manifest.tube(vehicle, TubeKind::Danger).map(|t| load_xy(dir, &manifest, t)).transpose()?;
        let constraint = manifest
            .region(Some(vehicle), RegionKind::Constraint)
            .map(|r| manifest.load_region(dir, r))
            .transpose()?;
        let verdict = report.as_ref().and_then(|r| r.vehicles.iter().find(|v| &v.name == vehicle));
        let sims = traj::load_vehicle_tracks(dir, vehicle, manifest.position_axes)?;
        let path = out.join(format!("{vehicle}.png"));
        vehicle_figure(
            &path,
            &scene,
            &manifest,
            vehicle,
            colour,
            &sat_xy,
            danger.as_ref(),
            constraint.as_ref(),
            verdict,
            sims.as_deref(),
        )?;
        files.push(path);

        let corridor = match manifest.tube(vehicle, TubeKind::Corridor) {
            Some(t) => (load_xy(dir, &manifest, t)?, "corridor"),
            None => (sat_xy, "satisfaction set"),
        };
        overlays.push((vehicle.clone(), colour, corridor.0, corridor.1));
    }
    let path = out.join("all_vehicles.png");
    overview_figure(&path, &scene, &manifest, &overlays, report.as_ref())?;
    files.push(path);
    if let Some(joint) = traj::load_joint(dir)? {
        let corridors: Vec<(String, [u8; 3], Array3<f32>)> =
            overlays.into_iter().map(|(n, c, t, _)| (n, c, t)).collect();
        files.extend(traj::joint_figures(&out, &scene, &manifest, &joint, &corridors)?);
    }
    Ok(files)
}

/// What every panel shares: axes, the road and the boxes.
struct Scene {
    x: NodeAxis,
    y: NodeAxis,
    x_label: String,
    y_label: String,
    road: Option<Array2<f32>>,
    panels: Vec<usize>,
}

impl Scene {
    fn load(dir: &Path, m: &Manifest) -> Result<Scene, PlotError> {
        let [px, py] = m.position_axes;
        let node_axis = |i: usize| {
            let a = &m.axes[i];
            let g = a.grid_axis();
            NodeAxis { lo: g.lo, step: g.spacing(), n: g.n }
        };
        let label = |i: usize| {
            let a = &m.axes[i];
            if a.unit.is_empty() { a.name.clone() } else { format!("{} [{}]", a.name, a.unit) }
        };
        let road = m.region(None, RegionKind::Road).map(|r| m.load_region(dir, r)).transpose()?;
        Ok(Scene {
            x: node_axis(px),
            y: node_axis(py),
            x_label: label(px),
            y_label: label(py),
            road,
            panels: panel_samples(m.times.len(), PANEL_ROWS * PANEL_COLS),
        })
    }
}

/// `count` sample indices spread evenly over `0..n` (all of them when `n ≤ count`).
fn panel_samples(n: usize, count: usize) -> Vec<usize> {
    if n <= count {
        return (0..n).collect();
    }
    let mut v: Vec<usize> =
        (0..count).map(|k| ((k as f64) * (n - 1) as f64 / (count - 1) as f64).round() as usize).collect();
    v.dedup();
    v
}

/// Loads a tube and projects it on x–y: `[n_times, n_x, n_y]`.
fn load_xy(dir: &Path, m: &Manifest, entry: &TubeEntry) -> Result<Array3<f32>, PlotError> {
    let t = m.load_tube(dir, entry)?;
    if entry.axes == m.position_axes {
        return Ok(t
            .into_dimensionality()
            .map_err(|e| OutputError::Malformed { path: dir.join(&entry.file), reason: e.to_string() })?);
    }
    if entry.axes != (0..m.axes.len()).collect::<Vec<_>>() {
        return Err(PlotError::Results(OutputError::Malformed {
            path: dir.join(&entry.file),
            reason: format!("tube over axes {:?} is neither full nor x-y", entry.axes),
        }));
    }
    Ok(results::project_tube_xy(&t.view(), m.position_axes))
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

fn render_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |reason| PlotError::Render { path: path.to_path_buf(), reason }
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// One layer of a panel.
struct Layer<'a> {
    values: ndarray::ArrayView2<'a, f32>,
    fill: [u8; 3],
    alpha: f64,
    outline: Option<[u8; 3]>,
}

/// A box to outline in a panel.
struct BoxMark<'a> {
    polygon: &'a [[f64; 2]],
    colour: [u8; 3],
    dashed: bool,
    label: String,
}

/// The chart of an x–y panel, for drawing over it in data coordinates.
type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws one x–y panel: axes, caption, the raster of `layers` (bottom first), then boxes;
/// returns its chart.
fn draw_panel<'a, 'b>(
    area: &'a Area<'b>,
    scene: &Scene,
    caption: &str,
    layers: &[Layer],
    boxes: &[BoxMark],
) -> Result<Chart<'a, 'b>, String> {
    let (x0, x1) = (scene.x.lo, scene.x.hi());
    let (y0, y1) = (scene.y.lo, scene.y.hi());
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 22))
        .margin(10)
        .x_label_area_size(46)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(scene.x_label.as_str())
        .y_desc(scene.y_label.as_str())
        .x_labels(7)
        .y_labels(7)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .draw()
        .map_err(|e| e.to_string())?;

    let plot = chart.plotting_area();
    let (w, h) = plot.dim_in_pixel();
    let mut r = Raster::new(w as usize, h as usize, [x0, x1], [y0, y1], BACKGROUND);
    let mut all = Vec::new();
    if let Some(road) = &scene.road {
        all.push(Layer { values: road.view(), fill: ROAD_FILL, alpha: 1.0, outline: Some(ROAD_LINE) });
    }
    all.extend(layers.iter().map(|l| Layer { values: l.values, ..*l }));
    for l in &all {
        let mask = r.mask(&Field { values: l.values, x: scene.x, y: scene.y });
        r.layer(&mask, l.fill, l.alpha, l.outline);
    }
    let pixels = plot.strip_coord_spec();
    for row in 0..r.height {
        for col in 0..r.width {
            let p = r.pixels[row * r.width + col];
            if p != BACKGROUND {
                pixels.draw_pixel((col as i32, row as i32), &rgb(p)).map_err(|e| e.to_string())?;
            }
        }
    }
    for b in boxes {
        let mut pts: Vec<(f64, f64)> = b.polygon.iter().map(|p| (p[0], p[1])).collect();
        pts.push(pts[0]);
        let style = rgb(b.colour).stroke_width(3);
        if b.dashed {
            chart.draw_series(std::iter::once(DashedPathElement::new(pts.clone(), 8, 5, style)))
        } else {
            chart.draw_series(std::iter::once(PathElement::new(pts.clone(), style)))
        }
        .map_err(|e| e.to_string())?;
        // Label just above the box's top-left corner (text hangs down from its anchor), kept
        // inside the plot.
        let (lx, ly) =
            pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.1)));
        let ly = (ly + 0.075 * (y1 - y0)).min(y1 - 0.005 * (y1 - y0));
        let lx = lx.clamp(x0, x1 - 0.2 * (x1 - x0));
        let colour = rgb(b.colour);
        let style = TextStyle::from((FONT, 16).into_font()).color(&colour);
        chart
            .draw_series(std::iter::once(Text::new(b.label.clone(), (lx, ly), style)))
            .map_err(|e| e.to_string())?;
    }
    Ok(chart)
}

/// A legend entry: a swatch (filled or outlined) and its text.
enum Swatch {
    Fill([u8; 3]),
    Line([u8; 3], bool),
}

fn draw_legend(area: &Area, items: &[(Swatch, String)]) -> Result<(), String> {
    let (w, h) = area.dim_in_pixel();
    let font: TextStyle = (FONT, 17).into();
    let widths: Vec<i32> = items
        .iter()
        .map(|(_, t)| area.estimate_text_size(t, &font).map(|(tw, _)| tw as i32 + 60).unwrap_or(200))
        .collect();
    let total: i32 = widths.iter().sum();
    let mut x = ((w as i32 - total) / 2).max(10);
    let y = h as i32 / 2;
    for ((swatch, text), width) in items.iter().zip(widths) {
        match swatch {
            Swatch::Fill(c) => {
                area.draw(&Rectangle::new([(x, y - 10), (x + 34, y + 10)], rgb(*c).filled()))
                    .map_err(|e| e.to_string())?;
                area.draw(&Rectangle::new([(x, y - 10), (x + 34, y + 10)], rgb(ROAD_LINE).stroke_width(1)))
                    .map_err(|e| e.to_string())?;
            }
            Swatch::Line(c, dashed) => {
                let pts = vec![(x, y), (x + 34, y)];
                if *dashed {
                    area.draw(&DashedPathElement::new(pts, 8, 5, rgb(*c).stroke_width(3)))
                } else {
                    area.draw(&PathElement::new(pts, rgb(*c).stroke_width(3)))
                }
                .map_err(|e| e.to_string())?;
            }
        }
        area.draw(&Text::new(text.clone(), (x + 42, y - 9), font.clone())).map_err(|e| e.to_string())?;
        x += width;
    }
    Ok(())
}

/// The colour of an infeasible vehicle's reason region.
pub const REASON: [u8; 3] = [140, 20, 140];

fn verdict_text(v: Option<&VehicleReport>) -> String {
    let Some(v) = v else { return String::new() };
    let t = |t: Option<f64>| t.map_or_else(|| "none".to_string(), |t| format!("{t:.2} s"));
    format!(
        " — {}, {} of the entry set feasible, t_a {}, t_b {}",
        match &v.reason {
            None if v.feasible => "feasible".to_string(),
            None => "INFEASIBLE".to_string(),
            Some(r) => format!("INFEASIBLE ({})", r.kind),
        },
        results::percent(v.entry_fraction),
        t(v.t_a),
        t(v.t_b)
    )
}

fn boxes_of<'a>(m: &'a Manifest, vehicle: &str, colour: [u8; 3], prefix: bool) -> Vec<BoxMark<'a>> {
    m.boxes
        .iter()
        .filter(|b| b.vehicle == vehicle)
        .map(|b| {
            let kind = match b.kind {
                BoxKind::Entry => "entry",
                BoxKind::Exit => "exit",
            };
            BoxMark {
                polygon: &b.polygon,
                colour,
                dashed: b.kind == BoxKind::Exit,
                label: if prefix { format!("{vehicle} {kind}") } else { kind.to_string() },
            }
        })
        .collect()
}

fn figure_size(scene: &Scene) -> (u32, u32) {
    let rows = scene.panels.len().div_ceil(PANEL_COLS).max(1) as u32;
    (PANEL * PANEL_COLS as u32, TITLE_H + rows * PANEL + LEGEND_H)
}

fn split_figure<'a>(root: &Area<'a>, scene: &Scene) -> (Area<'a>, Vec<Area<'a>>, Area<'a>) {
    let (_, h) = root.dim_in_pixel();
    let (title, rest) = root.split_vertically(TITLE_H);
    let (body, legend) = rest.split_vertically(h - TITLE_H - LEGEND_H);
    let rows = scene.panels.len().div_ceil(PANEL_COLS).max(1);
    (title, body.split_evenly((rows, PANEL_COLS)), legend)
}

fn draw_title(area: &Area, text: &str) -> Result<(), String> {
    area.draw(&Text::new(text.to_string(), (16, 14), (FONT, 26).into_font())).map_err(|e| e.to_string())
}

#[allow(clippy::too_many_arguments)]
fn vehicle_figure(
    path: &Path,
    scene: &Scene,
    m: &Manifest,
    vehicle: &str,
    colour: [u8; 3],
    sat: &Array3<f32>,
    danger: Option<&Array3<f32>>,
    constraint: Option<&Array2<f32>>,
    verdict: Option<&VehicleReport>,
    sims: Option<&[traj::SimTrack]>,
) -> Result<(), PlotError> {
    let err = render_err(path);
    let root = BitMapBackend::new(path, figure_size(scene)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (title, panels, legend) = split_figure(&root, scene);
    draw_title(
        &title,
        &format!("{vehicle}: satisfaction set over time (x–y projection){}", verdict_text(verdict)),
    )
    .map_err(&err)?;
    let boxes = boxes_of(m, vehicle, colour, false);
    // An infeasible vehicle's reason: its region, drawn at the times it concerns.
    let reason = verdict.and_then(|v| v.reason.as_ref()).and_then(|r| {
        let g = r.region?;
        let polygon = vec![[g.x[0], g.y[0]], [g.x[1], g.y[0]], [g.x[1], g.y[1]], [g.x[0], g.y[1]]];
        let label = match (r.vehicles.is_empty(), r.times) {
            (false, Some([a, b])) => format!("{} by {} ({a:.1}–{b:.1} s)", r.kind, r.vehicles.join(", ")),
            (false, None) => format!("{} by {}", r.kind, r.vehicles.join(", ")),
            (true, _) => r.kind.clone(),
        };
        Some((polygon, label, r.times))
    });
    for (area, &k) in panels.iter().zip(&scene.panels) {
        let mut boxes: Vec<BoxMark> =
            boxes.iter().map(|b| BoxMark { label: b.label.clone(), ..*b }).collect();
        if let Some((polygon, label, times)) = &reason
            && times.is_none_or(|[a, b]| m.times[k] >= a - 1e-9 && m.times[k] <= b + 1e-9)
        {
            boxes.push(BoxMark { polygon, colour: REASON, dashed: true, label: label.clone() });
        }
        let mut layers = Vec::new();
        if let Some(c) = constraint {
            layers.push(Layer {
                values: c.view(),
                fill: blend3(ROAD_FILL, colour, 0.15),
                alpha: 1.0,
                outline: Some(blend3(ROAD_LINE, colour, 0.4)),
            });
        }
        if let Some(d) = danger {
            layers.push(Layer {
                values: d.index_axis(Axis(0), k),
                fill: DANGER,
                alpha: 0.6,
                outline: Some(DANGER),
            });
        }
        layers.push(Layer {
            values: sat.index_axis(Axis(0), k),
            fill: colour,
            alpha: 0.55,
            outline: Some(colour),
        });
        let mut chart =
            draw_panel(area, scene, &format!("t = {:.2} s", m.times[k]), &layers, &boxes).map_err(&err)?;
        if let Some(s) = sims {
            traj::draw_overlays(&mut chart, s, colour, m.times[k]).map_err(&err)?;
        }
    }
    let mut items =
        vec![(Swatch::Fill(raster::blend(BACKGROUND, colour, 0.55)), format!("{vehicle} satisfaction set"))];
    if danger.is_some() {
        items.push((
            Swatch::Fill(raster::blend(BACKGROUND, DANGER, 0.6)),
            "danger (higher-priority corridors)".into(),
        ));
    }
    if scene.road.is_some() {
        items.push((Swatch::Fill(ROAD_FILL), "road".into()));
    }
    if constraint.is_some() {
        items.push((Swatch::Fill(blend3(ROAD_FILL, colour, 0.15)), format!("{vehicle} constraint")));
    }
    items.push((Swatch::Line(colour, false), "entry box".into()));
    items.push((Swatch::Line(colour, true), "exit box".into()));
    if let Some((_, label, _)) = &reason {
        items.push((Swatch::Line(REASON, true), format!("why infeasible: {label}")));
    }
    if let Some(s) = sims {
        items.extend(traj::overlay_legend(s, colour));
    }
    draw_legend(&legend, &items).map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

fn blend3(a: [u8; 3], b: [u8; 3], alpha: f64) -> [u8; 3] {
    raster::blend(a, b, alpha)
}

fn overview_figure(
    path: &Path,
    scene: &Scene,
    m: &Manifest,
    overlays: &[(String, [u8; 3], Array3<f32>, &str)],
    report: Option<&Report>,
) -> Result<(), PlotError> {
    let err = render_err(path);
    let root = BitMapBackend::new(path, figure_size(scene)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (title, panels, legend) = split_figure(&root, scene);
    let kinds: Vec<&str> = overlays.iter().map(|o| o.3).collect();
    let what =
        if kinds.iter().all(|k| *k == "corridor") { "corridors" } else { "corridors / satisfaction sets" };
    let verdicts = report.map_or_else(String::new, |r| {
        let bad: Vec<&str> = r.vehicles.iter().filter(|v| !v.feasible).map(|v| v.name.as_str()).collect();
        if bad.is_empty() {
            " — all feasible".to_string()
        } else {
            format!(" — infeasible: {}", bad.join(", "))
        }
    });
    draw_title(
        &title,
        &format!("All vehicles: {what} over time, priority {}{verdicts}", m.vehicles.join(" > ")),
    )
    .map_err(&err)?;
    let mut boxes = Vec::new();
    for (name, colour, _, _) in overlays {
        boxes.extend(boxes_of(m, name, *colour, true));
    }
    for (area, &k) in panels.iter().zip(&scene.panels) {
        let layers: Vec<Layer> = overlays
            .iter()
            .map(|(_, c, t, _)| Layer {
                values: t.index_axis(Axis(0), k),
                fill: *c,
                alpha: 0.45,
                outline: Some(*c),
            })
            .collect();
        draw_panel(area, scene, &format!("t = {:.2} s", m.times[k]), &layers, &boxes).map_err(&err)?;
    }
    let mut items: Vec<(Swatch, String)> = overlays
        .iter()
        .map(|(n, c, _, kind)| (Swatch::Fill(raster::blend(BACKGROUND, *c, 0.45)), format!("{n} {kind}")))
        .collect();
    if scene.road.is_some() {
        items.push((Swatch::Fill(ROAD_FILL), "road".into()));
    }
    items.push((Swatch::Line(ROAD_LINE, false), "entry box".into()));
    items.push((Swatch::Line(ROAD_LINE, true), "exit box".into()));
    draw_legend(&legend, &items).map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests;
