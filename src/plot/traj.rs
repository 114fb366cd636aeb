//! Simulated trajectories on the figures: the per-vehicle overlays of `islc simulate --vehicle`
//! (`<V>.trajectories.json`) and the joint frames of `islc simulate --joint`
//! (`joint.trajectories.json`).
//!
//! - **Overlays** (on `<V>.png`): in the panel at time `t`, every trajectory that has departed by
//!   `t` is drawn up to `t` as an x–y polyline (a darker shade of the vehicle's colour; failing
//!   trajectories dashed, in magenta), with an open circle at its start and a filled dot at its
//!   position at `t` (a cross where it ended, when it ended before `t`). At most
//!   [`MAX_OVERLAID`] satisfied trajectories are drawn (the first ones of the file) and every
//!   failing one.
//! - **Joint frames** (`joint/frame_NNN.png`, one per output sample, every `k`-th when there are
//!   more than [`MAX_FRAMES`]) and the overview `joint.png` (eight panels at increasing times)
//!   of one scenario: the one with the closest encounter of any pair (the first scenario when
//!   no pair is ever in the scene together). Each panel shows the road, every vehicle's corridor
//!   x–y slice at that time lightly shaded, and for each vehicle in the scene its trail so far,
//!   a filled disc at its position and a circle of radius clearance/2 around it (two circles
//!   overlap iff the pair is closer than the clearance). A vehicle that has left keeps its trail,
//!   thinner, and a cross at its exit point.

use std::path::Path;

use ndarray::{Array3, Axis};
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::raster::blend;
use super::{
    Area, BACKGROUND, Chart, FONT, Layer, PlotError, ROAD_FILL, ROAD_LINE, Scene, Swatch, draw_legend,
    draw_panel, draw_title, render_err, rgb,
};
use crate::results::Manifest;
use crate::results::Track;
pub use crate::results::{JointScene, load_joint};

/// Satisfied trajectories drawn per vehicle figure, at most.
pub const MAX_OVERLAID: usize = 40;
/// Joint frames written, at most.
pub const MAX_FRAMES: usize = 120;
/// The style of failing trajectories.
pub const FAILURE: [u8; 3] = [170, 0, 170];

/// A trajectory as read back: its x–y track and verdict.
#[derive(Clone, Debug)]
pub struct SimTrack {
    pub track: Track,
    pub satisfied: bool,
    /// Drawn (every failure, the first [`MAX_OVERLAID`] satisfied ones).
    pub shown: bool,
}

/// The trajectories of `dir/<vehicle>.trajectories.json` (`None` when there is no such file).
pub fn load_vehicle_tracks(
    dir: &Path,
    vehicle: &str,
    position: [usize; 2],
) -> Result<Option<Vec<SimTrack>>, PlotError> {
    let Some(file) = crate::results::load_vehicle_trajectories(dir, vehicle, position)? else {
        return Ok(None);
    };
    let mut drawn = 0;
    let out = file
        .into_iter()
        .map(|(track, satisfied)| {
            let shown = !satisfied || drawn < MAX_OVERLAID;
            drawn += usize::from(satisfied && shown);
            SimTrack { track, satisfied, shown }
        })
        .collect();
    Ok(Some(out))
}

/// The track up to time `now` (with the interpolated point at `now`); empty before departure.
fn until(track: &Track, now: f64) -> Vec<(f64, f64)> {
    let Some([t0, t1]) = track.span() else { return vec![] };
    if now < t0 - 1e-9 {
        return vec![];
    }
    let mut pts: Vec<(f64, f64)> =
        track.t.iter().zip(&track.xy).take_while(|(t, _)| **t <= now).map(|(_, p)| (p[0], p[1])).collect();
    if now < t1 {
        let p = track.at(now);
        pts.push((p[0], p[1]));
    }
    pts
}

/// Draws simulated trajectories at panel time `now` (see the module docs).
pub fn draw_overlays(
    chart: &mut Chart,
    tracks: &[SimTrack],
    colour: [u8; 3],
    now: f64,
) -> Result<(), String> {
    let shade = blend(colour, [0, 0, 0], 0.35);
    // Satisfied first, failures on top.
    for pass in [true, false] {
        for s in tracks.iter().filter(|s| s.satisfied == pass && s.shown) {
            let pts = until(&s.track, now);
            let (Some(&first), Some(&last)) = (pts.first(), pts.last()) else { continue };
            let c = if s.satisfied { shade } else { FAILURE };
            let style = rgb(c).stroke_width(if s.satisfied { 1 } else { 2 });
            if s.satisfied {
                chart.draw_series(std::iter::once(PathElement::new(pts.clone(), style)))
            } else {
                chart.draw_series(std::iter::once(DashedPathElement::new(pts.clone(), 6, 4, style)))
            }
            .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Circle::new(first, 4, rgb(c).stroke_width(2))))
                .map_err(|e| e.to_string())?;
            let ended = s.track.span().is_some_and(|[_, t1]| t1 <= now);
            if ended {
                chart.draw_series(std::iter::once(Cross::new(last, 5, rgb(c).stroke_width(2))))
            } else {
                chart.draw_series(std::iter::once(Circle::new(last, 3, rgb(c).filled())))
            }
            .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// The legend items of the overlays.
pub fn overlay_legend(tracks: &[SimTrack], colour: [u8; 3]) -> Vec<(Swatch, String)> {
    let ok = tracks.iter().filter(|s| s.satisfied).count();
    let drawn = tracks.iter().filter(|s| s.satisfied && s.shown).count();
    let bad = tracks.len() - ok;
    let text =
        if drawn < ok { format!("satisfy ({drawn} of {ok} drawn)") } else { format!("satisfy ({ok})") };
    let mut items = vec![(Swatch::Line(blend(colour, [0, 0, 0], 0.35), false), text)];
    if bad > 0 {
        items.push((Swatch::Line(FAILURE, true), format!("fails ({bad})")));
    }
    items
}

/// Output samples (indices) the joint scenario spans, every `k`-th to keep at most `max`.
pub fn frame_samples(times: &[f64], scene: &JointScene, max: usize) -> Vec<usize> {
    let spans: Vec<[f64; 2]> = scene.tracks.iter().filter_map(|t| t.1.span()).collect();
    let lo = spans.iter().map(|s| s[0]).fold(f64::INFINITY, f64::min);
    let hi = spans.iter().map(|s| s[1]).fold(f64::NEG_INFINITY, f64::max);
    let mut ks: Vec<usize> = (0..times.len()).filter(|&k| times[k] >= lo - 1e-9).collect();
    // Up to the first sample at or after the last exit.
    if let Some(end) = ks.iter().position(|&k| times[k] >= hi - 1e-9) {
        ks.truncate(end + 1);
    }
    let step = ks.len().div_ceil(max.max(1)).max(1);
    ks.into_iter().step_by(step).collect()
}

/// `(vehicle, colour, corridor x–y tube)` of the scene, priority order.
pub type Corridors = [(String, [u8; 3], Array3<f32>)];

/// Draws one joint panel at output sample `k`.
fn joint_panel(
    area: &Area,
    scene: &Scene,
    m: &Manifest,
    joint: &JointScene,
    corridors: &Corridors,
    k: usize,
    font: u32,
) -> Result<(), String> {
    let now = m.times[k];
    let layers: Vec<Layer> = corridors
        .iter()
        .map(|(_, c, t)| Layer {
            values: t.index_axis(Axis(0), k),
            fill: *c,
            alpha: 0.2,
            outline: Some(blend(*c, BACKGROUND, 0.45)),
        })
        .collect();
    let mut chart = draw_panel(area, scene, &format!("t = {now:.2} s"), &layers, &[])?;
    let r = joint.clearance / 2.0;
    let positions: Vec<Option<(f64, f64)>> = joint
        .tracks
        .iter()
        .map(|(_, t)| {
            let in_scene = t.span().is_some_and(|[t0, t1]| t0 <= now + 1e-9 && now <= t1 + 1e-9);
            in_scene.then(|| {
                let p = t.at(now);
                (p[0], p[1])
            })
        })
        .collect();
    for (i, (name, track)) in joint.tracks.iter().enumerate() {
        let colour = corridors.iter().find(|c| &c.0 == name).map_or(ROAD_LINE, |c| c.1);
        let pts = until(track, now);
        let Some(&pos) = pts.last() else { continue };
        let Some(pos) = positions[i] else {
            // It has left: a thin trail and a cross at its exit point.
            chart
                .draw_series(std::iter::once(PathElement::new(pts, rgb(colour).stroke_width(1))))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Cross::new(pos, 5, rgb(colour).stroke_width(2))))
                .map_err(|e| e.to_string())?;
            continue;
        };
        let heading = pts.len().checked_sub(4).map_or((1.0, 0.0), |j| (pos.0 - pts[j].0, pos.1 - pts[j].1));
        chart
            .draw_series(std::iter::once(PathElement::new(pts, rgb(colour).stroke_width(3))))
            .map_err(|e| e.to_string())?;
        let ring: Vec<(f64, f64)> = (0..=48)
            .map(|i| {
                let a = std::f64::consts::TAU * f64::from(i) / 48.0;
                (pos.0 + r * a.cos(), pos.1 + r * a.sin())
            })
            .collect();
        chart
            .draw_series(std::iter::once(PathElement::new(ring, rgb(colour).stroke_width(2))))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(std::iter::once(Circle::new(pos, 3, rgb(colour).filled())))
            .map_err(|e| e.to_string())?;
        // The label beside the vehicle, perpendicular to its motion, on the side away from the
        // nearest other vehicle in the scene (so that neither trail nor neighbour hides it).
        let norm = heading.0.hypot(heading.1);
        let (hx, hy) = if norm > 1e-12 { (heading.0 / norm, heading.1 / norm) } else { (1.0, 0.0) };
        let mut n = (-hy, hx);
        let nearest = positions
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .filter_map(|(_, p)| *p)
            .min_by(|a, b| (a.0 - pos.0).hypot(a.1 - pos.1).total_cmp(&(b.0 - pos.0).hypot(b.1 - pos.1)));
        if let Some(q) = nearest
            && n.0 * (q.0 - pos.0) + n.1 * (q.1 - pos.1) > 0.0
        {
            n = (-n.0, -n.1);
        }
        let off = r + 0.06 * (scene.x.hi() - scene.x.lo);
        let text_colour = rgb(colour);
        let style = TextStyle::from((FONT, font).into_font())
            .color(&text_colour)
            .pos(Pos::new(HPos::Center, VPos::Center));
        chart
            .draw_series(std::iter::once(Text::new(
                name.clone(),
                (pos.0 + off * n.0, pos.1 + off * n.1),
                style,
            )))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn joint_legend(corridors: &Corridors, joint: &JointScene) -> Vec<(Swatch, String)> {
    let mut items: Vec<(Swatch, String)> = corridors
        .iter()
        .map(|(n, c, _)| {
            (Swatch::Fill(blend(BACKGROUND, *c, 0.45)), format!("{n} corridor, trail, position"))
        })
        .collect();
    items.push((Swatch::Fill(ROAD_FILL), "road".into()));
    items
        .push((Swatch::Line(ROAD_LINE, false), format!("circle: clearance/2 = {} m", joint.clearance / 2.0)));
    items
}

fn joint_title(joint: &JointScene) -> String {
    let closest = joint.closest.as_ref().map_or_else(
        || "no pair in the scene together".to_string(),
        |(a, b, d, t)| format!("closest {a}–{b} {d:.3} m at {t:.2} s"),
    );
    format!(
        "Joint scenario {} ({}; {} of {} scenarios pass): {closest}",
        joint.index,
        if joint.passed { "passes" } else { "FAILS" },
        joint.scenarios_passed,
        joint.scenarios
    )
}

fn frame_title(joint: &JointScene) -> String {
    let closest = joint.closest.as_ref().map_or_else(
        || "no pair together".to_string(),
        |(a, b, d, t)| format!("closest {a}–{b} {d:.3} m at {t:.2} s"),
    );
    format!("Joint scenario {}: {closest}", joint.index)
}

const FRAME_W: u32 = 640;
const FRAME_H: u32 = 44 + 600 + 44;

/// Writes the frames into `out/joint/` and the overview `out/joint.png`; returns the files,
/// overview first.
pub fn joint_figures(
    out: &Path,
    scene: &Scene,
    m: &Manifest,
    joint: &JointScene,
    corridors: &Corridors,
) -> Result<Vec<std::path::PathBuf>, PlotError> {
    let frames_dir = out.join("joint");
    std::fs::create_dir_all(&frames_dir)
        .map_err(|source| PlotError::Dir { path: frames_dir.clone(), source })?;
    // Stale frames of an earlier, longer scenario would mix in.
    if let Ok(rd) = std::fs::read_dir(&frames_dir) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with("frame_") && name.ends_with(".png") {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    let ks = frame_samples(&m.times, joint, MAX_FRAMES);
    let mut files = Vec::new();

    // The overview: eight panels spread over the frames.
    let path = out.join("joint.png");
    {
        let err = render_err(&path);
        let picks: Vec<usize> = super::panel_samples(ks.len(), 8).into_iter().map(|i| ks[i]).collect();
        let cols = 4usize;
        let rows = picks.len().div_ceil(cols).max(1);
        let panel = 440u32;
        let (w, h) = (panel * cols as u32, 56 + rows as u32 * panel + 56);
        let root = BitMapBackend::new(&path, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let (title, rest) = root.split_vertically(56);
        let (body, legend) = rest.split_vertically(h - 112);
        draw_title(&title, &joint_title(joint)).map_err(&err)?;
        for (area, &k) in body.split_evenly((rows, cols)).iter().zip(&picks) {
            joint_panel(area, scene, m, joint, corridors, k, 15).map_err(&err)?;
        }
        draw_legend(&legend, &joint_legend(corridors, joint)).map_err(&err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    files.push(path);

    for (i, &k) in ks.iter().enumerate() {
        let path = frames_dir.join(format!("frame_{i:03}.png"));
        frame(&path, scene, m, joint, corridors, k)?;
        files.push(path);
    }
    Ok(files)
}

fn frame(
    path: &Path,
    scene: &Scene,
    m: &Manifest,
    joint: &JointScene,
    corridors: &Corridors,
    k: usize,
) -> Result<(), PlotError> {
    {
        let err = render_err(path);
        let root = BitMapBackend::new(path, (FRAME_W, FRAME_H)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let (title, rest) = root.split_vertically(44);
        let (body, legend) = rest.split_vertically(600);
        title
            .draw(&Text::new(frame_title(joint), (12, 10), (FONT, 22).into_font()))
            .map_err(|e| err(e.to_string()))?;
        joint_panel(&body, scene, m, joint, corridors, k, 16).map_err(&err)?;
        let items: Vec<(Swatch, String)> = corridors
            .iter()
            .map(|(n, c, _)| (Swatch::Fill(blend(BACKGROUND, *c, 0.45)), n.clone()))
            .collect();
        draw_legend(&legend, &items).map_err(&err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(())
}
