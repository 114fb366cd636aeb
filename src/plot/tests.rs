//! Figures rendered from a synthetic results directory: a T-shaped road, three vehicles whose
//! tubes are disks moving over time on an (x, y, θ) grid, written by the real results writer.
//! Set `ISLC_PLOT_TEST_OUT=DIR` to keep the figures for looking at them.

use super::*;
use crate::results::tests::sample_report;
use crate::results::{AxisInfo, ResultsWriter, project_tube_xy};
use ndarray::{Array, Array2, IxDyn};
use std::collections::BTreeSet;

const N: usize = 41;
const NT: usize = 11;

fn axes() -> Vec<AxisInfo> {
    let ax = |name: &str, unit: &str, lo: f64, hi: f64, count, periodic| AxisInfo {
        name: name.into(),
        unit: unit.into(),
        bounds: [lo, hi],
        count,
        periodic,
    };
    vec![
        ax("x", "m", -1.2, 1.2, N, false),
        ax("y", "m", -1.2, 1.2, N, false),
        ax("theta", "rad", -std::f64::consts::PI, std::f64::consts::PI, 8, true),
    ]
}

fn coord(k: usize) -> f64 {
    -1.2 + 2.4 * k as f64 / (N - 1) as f64
}

/// Signed distance to the T-intersection's roads (west/east arm y ∈ [0.2, 1.1], stem x ∈ [-0.5, 0.5]).
fn road(x: f64, y: f64) -> f32 {
    let horizontal = (0.2 - y).max(y - 1.1);
    let stem = (-0.5 - x).max(x - 0.5).max(y - 0.5);
    horizontal.min(stem) as f32
}

/// A tube of disks of radius `r` whose centre moves along `path(t)`, with a heading-dependent
/// offset so that the x–y projection (min over θ) differs from any single θ slice.
fn disk_tube(path: impl Fn(f64) -> (f64, f64), r: f64) -> ndarray::ArrayD<f32> {
    Array::from_shape_fn(IxDyn(&[NT, N, N, 8]), |ix| {
        let t = ix[0] as f64 / (NT - 1) as f64;
        let (cx, cy) = path(t);
        let (x, y) = (coord(ix[1]), coord(ix[2]));
        let theta = -std::f64::consts::PI + ix[3] as f64 * std::f64::consts::TAU / 8.0;
        let d = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() - r;
        (d + 0.08 * (1.0 + theta.cos())).max(f64::from(road(x, y))) as f32
    })
}

pub(crate) fn write_scene(dir: &Path) {
    let names = vec!["V1".to_string(), "V2".to_string(), "V3".to_string()];
    let times: Vec<f64> = (0..NT).map(|k| k as f64 * 0.5).collect();
    let mut w = ResultsWriter::create(dir, axes(), [0, 1], times, names).unwrap();
    let road_xy = Array2::from_shape_fn((N, N), |(i, j)| road(coord(i), coord(j)));
    w.write_region(None, RegionKind::Road, &road_xy.view()).unwrap();

    // V1's constraint: east arm westbound lane (y ≥ 0.6), the crossing box, the stem's
    // southbound lane (x ≤ 0).
    let v1_lanes = Array2::from_shape_fn((N, N), |(i, j)| {
        let (x, y) = (coord(i), coord(j));
        let east = (0.6 - y).max(y - 1.1).max(-x);
        let crossing = (x.abs() - 0.5).max((0.2 - y).max(y - 1.1));
        let stem = (-0.5 - x).max(x).max(y - 0.5);
        east.min(crossing).min(stem) as f32
    });
    w.write_region(Some("V1"), RegionKind::Constraint, &v1_lanes.view()).unwrap();

    // V1: east arm westbound, left turn into the stem southbound.
    let v1 = |t: f64| if t < 0.5 { (0.9 - 1.8 * t, 0.8) } else { (0.0, 0.8 - 3.2 * (t - 0.5)) };
    // V2: stem northbound, left turn into the west arm.
    let v2 = |t: f64| if t < 0.5 { (0.25, -0.9 + 2.8 * t) } else { (0.25 - 2.2 * (t - 0.5), 0.6) };
    // V3: west arm eastbound, straight.
    let v3 = |t: f64| (-0.85 + 1.7 * t, 0.35);
    let c1 = disk_tube(v1, 0.25);
    let c2 = disk_tube(v2, 0.22);
    let c3 = disk_tube(v3, 0.2);
    for (name, c) in [("V1", &c1), ("V2", &c2), ("V3", &c3)] {
        // The satisfaction set is a larger disk than the corridor.
        let sat =
            Array::from_shape_fn(c.raw_dim(), |ix| (c[&ix] - 0.12).max(road(coord(ix[1]), coord(ix[2]))));
        w.write_tube(name, TubeKind::Satisfaction, &sat.view()).unwrap();
        w.write_tube(name, TubeKind::Corridor, &c.view()).unwrap();
    }
    // Danger sets: projected higher-priority corridors, pointwise min, inflated by 0.1.
    let p1 = project_tube_xy(&c1.view(), [0, 1]);
    let p2 = project_tube_xy(&c2.view(), [0, 1]);
    w.write_xy_tube("V2", TubeKind::Danger, &p1.mapv(|v| v - 0.1).view()).unwrap();
    let d3 = ndarray::Zip::from(&p1).and(&p2).map_collect(|&a, &b| a.min(b) - 0.1);
    w.write_xy_tube("V3", TubeKind::Danger, &d3.view()).unwrap();

    let rect = |x0: f64, x1: f64, y0: f64, y1: f64| vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]];
    for (name, entry, exit) in [
        ("V1", rect(0.7, 1.1, 0.6, 1.0), rect(-0.4, -0.1, -1.0, -0.7)),
        ("V2", rect(0.0, 0.5, -1.2, -0.7), rect(-1.0, -0.7, 0.7, 1.0)),
        ("V3", rect(-1.0, -0.7, 0.2, 0.5), rect(0.7, 1.0, 0.2, 0.5)),
    ] {
        w.add_box(name, BoxKind::Entry, entry).unwrap();
        w.add_box(name, BoxKind::Exit, exit).unwrap();
    }
    let mut report = sample_report([true, true]);
    let mut v3 = report.vehicles[1].clone();
    v3.name = "V3".into();
    v3.feasible = false;
    report.vehicles.push(v3);
    w.finish(&report).unwrap();
}

fn decode(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    let px = buf[..info.buffer_size()].chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    (info.width, info.height, px)
}

#[test]
fn figures_are_written_with_non_trivial_content() {
    let dir = tempfile::tempdir().unwrap();
    write_scene(dir.path());
    let keep = std::env::var_os("ISLC_PLOT_TEST_OUT").map(PathBuf::from);
    let files = plot_dir(dir.path(), keep.as_deref()).unwrap();
    let names: Vec<String> =
        files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["V1.png", "V2.png", "V3.png", "all_vehicles.png"]);
    for (rank, f) in files.iter().enumerate() {
        let (w, h, px) = decode(f);
        assert_eq!((w, h), (3 * PANEL, TITLE_H + 2 * PANEL + LEGEND_H));
        let colours: BTreeSet<[u8; 3]> = px.iter().copied().collect();
        assert!(colours.len() > 50, "{}: only {} colours", f.display(), colours.len());
        let drawn = px.iter().filter(|&&p| p != BACKGROUND).count() as f64 / px.len() as f64;
        assert!((0.15..0.85).contains(&drawn), "{}: {drawn} of the pixels drawn", f.display());
        // Each vehicle's outline colour is present, exactly, on many pixels.
        let vehicles: Vec<usize> = if rank < 3 { vec![rank] } else { vec![0, 1, 2] };
        for v in vehicles {
            let n = px.iter().filter(|&&p| p == PALETTE[v]).count();
            assert!(n > 500, "{}: colour of V{} on {n} pixels", f.display(), v + 1);
        }
        // Road fill is visible.
        assert!(px.iter().filter(|&&p| p == ROAD_FILL).count() > 10_000);
    }
    // Danger (its grey outline) appears in V2's and V3's figures, not in V1's (it has none;
    // the few pixels of that grey there are anti-aliased text).
    let grey = |f: &Path| decode(f).2.iter().filter(|&&p| p == DANGER).count();
    assert!(grey(&files[0]) < 200, "{}", grey(&files[0]));
    assert!(grey(&files[1]) > 2000 && grey(&files[2]) > 2000, "{} {}", grey(&files[1]), grey(&files[2]));
}

#[test]
fn default_output_dir_and_errors() {
    let dir = tempfile::tempdir().unwrap();
    // No manifest: a results error, reported as E0503.
    let e = plot_dir(dir.path(), None).unwrap_err();
    assert_eq!(e.into_diagnostic().code, Code::E0503);
    write_scene(dir.path());
    let files = plot_dir(dir.path(), None).unwrap();
    assert!(files.iter().all(|f| f.starts_with(dir.path().join("plots")) && f.is_file()));
}

#[test]
fn panel_times_spread_over_the_horizon() {
    assert_eq!(panel_samples(51, 6), vec![0, 10, 20, 30, 40, 50]);
    assert_eq!(panel_samples(11, 6), vec![0, 2, 4, 6, 8, 10]);
    assert_eq!(panel_samples(4, 6), vec![0, 1, 2, 3]);
}

/// `(t, x, y)` points along `path` (normalized time `s ∈ [0, 1]` over `[0, 5]` s) from `t0` to `t1`.
fn points(path: impl Fn(f64) -> (f64, f64), t0: f64, t1: f64) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = 101;
    let ts: Vec<f64> = (0..n).map(|k| t0 + (t1 - t0) * k as f64 / (n - 1) as f64).collect();
    let zs = ts
        .iter()
        .map(|&t| {
            let (x, y) = path(t / 5.0);
            vec![x, y, 0.0]
        })
        .collect();
    (ts, zs)
}

fn write_trajectories(dir: &Path, end: f64) {
    use serde_json::json;
    let v1 = |s: f64| if s < 0.5 { (0.9 - 1.8 * s, 0.8) } else { (0.0, 0.8 - 3.2 * (s - 0.5)) };
    let v2 = |s: f64| if s < 0.5 { (0.25, -0.9 + 2.8 * s) } else { (0.25 - 2.2 * (s - 0.5), 0.6) };
    let v3 = |s: f64| (-0.85 + 1.7 * s, 0.35);
    let traj = |(t, z): (Vec<f64>, Vec<Vec<f64>>), satisfied: bool| {
        json!({"t0": t[0], "satisfied": satisfied, "failure": if satisfied { None } else { Some("x") },
               "t": t, "z": z, "u": []})
    };
    // V1 alone: two satisfied trajectories and one that fails (it wanders east).
    let wander = |s: f64| (0.9 + 0.2 * s, 0.8 - 0.5 * s);
    let file = json!({
        "summary": {},
        "trajectories": [traj(points(v1, 0.0, 4.0), true), traj(points(v1, 0.5, 4.5), true),
                         traj(points(wander, 0.0, 5.0), false)],
    });
    std::fs::write(dir.join("V1.trajectories.json"), file.to_string()).unwrap();
    // The joint file: V3 leaves the scene at t = min(3 s, end), the others at `end`.
    let entry = |name: &str, tz| json!({"vehicle": name, "trajectory": traj(tz, true)});
    let scenario = |index: usize, d: f64| {
        json!({"index": index, "passed": true,
               "vehicles": [entry("V1", points(v1, 0.0, end)), entry("V2", points(v2, 0.0, end)),
                            entry("V3", points(v3, 0.0, end.min(3.0)))],
               "pairs": [{"a": "V1", "b": "V2", "min_distance": d, "at": 2.0, "separated": true},
                         {"a": "V1", "b": "V3", "min_distance": null, "at": null, "separated": true},
                         {"a": "V2", "b": "V3", "min_distance": 0.5, "at": 1.0, "separated": true}]})
    };
    let file = json!({
        "summary": {"clearance": 0.1, "sampled": 2, "passed": 2},
        "vehicles": ["V1", "V2", "V3"],
        "position_axes": [0, 1],
        // Scenario 1 has the closest encounter: it is the one drawn.
        "scenarios": [scenario(0, 0.4), scenario(1, 0.3)],
    });
    std::fs::write(dir.join("joint.trajectories.json"), file.to_string()).unwrap();
}

#[test]
fn trajectory_overlays_and_joint_frames_are_drawn() {
    let dir = tempfile::tempdir().unwrap();
    write_scene(dir.path());
    let bare = plot_dir(dir.path(), Some(&dir.path().join("bare"))).unwrap();
    write_trajectories(dir.path(), 5.0);
    let keep = std::env::var_os("ISLC_PLOT_TEST_OUT").map(PathBuf::from);
    let out = keep.unwrap_or_else(|| dir.path().join("plots"));
    let files = plot_dir(dir.path(), Some(&out)).unwrap();
    let names: Vec<String> =
        files.iter().map(|f| f.strip_prefix(&out).unwrap().to_string_lossy().into_owned()).collect();
    // Samples 0..=10 (t = 0..5 s) span the scenario: eleven frames, after the overview.
    let mut expect: Vec<String> =
        ["V1.png", "V2.png", "V3.png", "all_vehicles.png", "joint.png"].map(String::from).to_vec();
    expect.extend((0..11).map(|i| format!("joint/frame_{i:03}.png")));
    assert_eq!(names, expect);

    // V1's figure gains the overlays: its trajectory shade and the failure colour; V2's has none.
    let count = |f: &Path, c: [u8; 3]| decode(f).2.iter().filter(|&&p| p == c).count();
    let shade = raster::blend(PALETTE[0], [0, 0, 0], 0.35);
    assert!(count(&files[0], shade) > 500, "{}", count(&files[0], shade));
    assert!(count(&files[0], traj::FAILURE) > 200, "{}", count(&files[0], traj::FAILURE));
    assert_eq!(count(&bare[0], shade) + count(&bare[0], traj::FAILURE), 0);
    assert_eq!(count(&files[1], traj::FAILURE), 0);

    // Frames: each vehicle in the scene is drawn in its colour (trail, ring, disc).
    let frame = |i: usize| files[5 + i].clone();
    for (v, &colour) in PALETTE.iter().take(3).enumerate() {
        let n = count(&frame(4), colour);
        assert!(n > 150, "V{} on {n} pixels at t = 2 s", v + 1);
    }
    // At t = 0 the trails are empty: far fewer pixels of V1's colour than at t = 4 s.
    assert!(count(&frame(0), PALETTE[0]) * 3 < count(&frame(8), PALETTE[0]));
    // V3 has left at t = 4 s: only its thin trail and the cross remain.
    assert!(count(&frame(8), PALETTE[2]) < count(&frame(4), PALETTE[2]));
    let (w, h, px) = decode(&frame(4));
    assert_eq!((w, h), (640, 688));
    let corridor_tint = px.iter().filter(|&&p| p != BACKGROUND && p != ROAD_FILL).count();
    assert!(corridor_tint > 20_000, "{corridor_tint}");
    // The overview: eight panels with all three colours.
    let (w, _, _) = decode(&files[4]);
    assert_eq!(w, 4 * 440);
    for &colour in PALETTE.iter().take(3) {
        assert!(count(&files[4], colour) > 500);
    }
    // Regenerating with a shorter scenario (t ≤ 2 s: samples 0..=4) removes the stale frames.
    write_trajectories(dir.path(), 2.0);
    let files = plot_dir(dir.path(), Some(&out)).unwrap();
    assert_eq!(files.len(), 5 + 5);
    let left = std::fs::read_dir(out.join("joint")).unwrap().count();
    assert_eq!(left, 5);
    // A malformed joint file is a results error.
    std::fs::write(dir.path().join("joint.trajectories.json"), "{").unwrap();
    let e = plot_dir(dir.path(), Some(&out)).unwrap_err();
    assert_eq!(e.into_diagnostic().code, Code::E0503);
}

#[test]
fn frame_samples_span_the_scenario() {
    let tr = |a: f64, b: f64| crate::results::Track { t: vec![a, b], xy: vec![[0.0, 0.0], [1.0, 1.0]] };
    let scene = traj::JointScene {
        index: 0,
        passed: true,
        scenarios: 1,
        scenarios_passed: 1,
        clearance: 0.1,
        tracks: vec![("A".into(), tr(0.4, 2.1)), ("B".into(), tr(1.0, 1.5))],
        closest: None,
    };
    let times: Vec<f64> = (0..26).map(|k| k as f64 * 0.2).collect();
    // From t = 0.4 to the first sample at or after 2.1 (2.2): samples 2..=11.
    assert_eq!(traj::frame_samples(&times, &scene, 100), (2..=11).collect::<Vec<_>>());
    assert_eq!(traj::frame_samples(&times, &scene, 5), vec![2, 4, 6, 8, 10]);
}
