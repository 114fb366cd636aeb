//! Tests of the results directory.

use super::*;
use crate::diagnostic::{Code, IntoDiagnostic};
use crate::model::SetExpr;
use ndarray::{Array, Array2, IxDyn};
use ndarray::{ArrayD, Axis};
use std::fs;
use std::path::Path;
use std::sync::Arc;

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
            accuracy_asked: None,
        },
        threads: 2,
        cache: CacheInfo { enabled: true, dir: Some("/tmp/cache".into()), remote: None },
    };
    let v1 = VehicleReport {
        name: "V1".into(),
        feasible: feasible[0],
        entry_fraction: 0.875,
        entry_fractions: vec![[0.0, 0.5], [0.25, 0.875]],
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
        entry_fractions: vec![],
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
    assert_eq!(percent(7.856e-5), "7.9e-3%");
    assert_eq!(percent(1.0), "100.0%");
    // Two significant digits below 1 %: 0.06 % is not shown as 0.1 %.
    assert_eq!(percent(6.0e-4), "0.060%");
    assert_eq!(percent(0.0015), "0.15%");
    assert_eq!(percent(0.019), "1.9%");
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
        fs::read_dir(dir.path()).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().starts_with('.'))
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
    assert_eq!(ndarray_npy::read_npy::<_, ArrayD<f32>>(dir.path().join("V2.corridor.npy")).unwrap(), *tube);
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
    assert_eq!(human_bytes(4_200_000_000), "3.9 GiB");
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
    assert_eq!(xy_outline(&entry, [0, 1], b), Some(vec![[-1.0, 0.2], [-0.7, 0.2], [-0.7, 0.5], [-1.0, 0.5]]));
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
