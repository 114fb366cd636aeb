//! `islc import commonroad` end to end, on real CommonRoad scenarios vendored from commonroad-io's
//! test scenarios (`tests/fixtures/commonroad/`, BSD-3-Clause, `LICENSE.txt` there): every
//! intersection imports, and its output checks and is formatted; the single junctions'
//! outputs are snapshots; bad input is a diagnostic with its code and exit status.

use std::path::{Path, PathBuf};
use std::process::Command;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/commonroad").join(name)
}

fn islc(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_islc")).args(args).output().expect("islc runs");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Import `file` into a fresh directory; return the written `.isl` files (sorted) and stderr.
fn import_all(file: &str) -> (tempfile::TempDir, Vec<PathBuf>, String) {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("out");
    let path = fixture(file);
    let (code, _, err) = islc(&[
        "import",
        "commonroad",
        path.to_str().expect("utf-8"),
        "--out-dir",
        dir.to_str().expect("utf-8"),
        "--color",
        "never",
    ]);
    assert_eq!(code, 0, "{err}");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("out dir")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "isl"))
        .collect();
    files.sort();
    (tmp, files, err)
}

fn checks_and_is_formatted(files: &[PathBuf]) {
    let mut args: Vec<&str> = vec!["check", "--color", "never"];
    args.extend(files.iter().map(|p| p.to_str().expect("utf-8")));
    let (code, out, err) = islc(&args);
    assert_eq!(code, 0, "{out}{err}");
    assert!(!err.contains("error["), "{err}");
    let mut args: Vec<&str> = vec!["fmt", "--check"];
    args.extend(files.iter().map(|p| p.to_str().expect("utf-8")));
    let (code, out, err) = islc(&args);
    assert_eq!(code, 0, "not formatted: {out}{err}");
}

#[test]
fn a_four_arm_junction_imports_checks_and_is_snapshotted() {
    let (_tmp, files, err) = import_all("FRA_Anglet-1_1_T-1.xml");
    assert_eq!(files.len(), 1);
    checks_and_is_formatted(&files);
    assert!(err.contains("intersection 88248: 12 routes"), "{err}");
    // Every dynamic obstacle and the planning problem are reported as not mapped.
    assert_eq!(err.matches("warning[W0901]").count() + err.matches("[W0901] Warning").count(), 9, "{err}");
    let text = std::fs::read_to_string(&files[0]).expect("read");
    for id in ["30", "31", "39", "310", "313", "316", "320", "330"] {
        assert!(text.contains(&format!("// - dynamic obstacle {id} ")), "obstacle {id} not listed");
    }
    insta::assert_snapshot!("fra_anglet_88248", text);
}

#[test]
fn signs_lights_crossings_and_right_before_left_are_reported() {
    let (_tmp, files, err) = import_all("test_reading_intersection_traffic_sign.xml");
    assert_eq!(files.len(), 1);
    checks_and_is_formatted(&files);
    let text = std::fs::read_to_string(&files[0]).expect("read");
    for what in [
        "traffic light 201",
        "traffic light 204",
        "crossing lanelet 32",
        "the stop line of lanelet 13",
        "traffic sign 105: element 720",
        "planning problem 4000",
    ] {
        assert!(text.contains(what), "`{what}` not listed as unmapped");
        assert!(err.contains(what), "`{what}` not warned about");
    }
    // The signs sit on the lanelets in the junction: priority (306) on those from 303 and 304,
    // yield (205) on those from 302 and 305. So the priority road's straight and right turns go
    // first, then its left turns, then the yielding road's; no right-before-left is needed.
    assert!(!err.contains("W0902"), "{err}");
    assert!(text.contains(
        "priority right_14_30 > straight_14_24 > right_17_27 > straight_17_23 > left_14_28 > left_17_31 > right_13_26 > straight_13_22 > right_18_29 > straight_18_21 > left_13_20 > left_18_25;"
    ), "{text}");
    insta::assert_snapshot!("zam_test_301", text);
}

#[test]
fn every_intersection_of_a_city_network_imports_and_checks() {
    let (_tmp, files, err) = import_all("ARG_Carcarana-4_5_T-1.xml");
    assert_eq!(files.len(), 24, "{err}");
    checks_and_is_formatted(&files);
    let routes: usize = err
        .lines()
        .filter_map(|l| l.strip_prefix("intersection "))
        .filter_map(|l| l.split(": ").nth(1))
        .filter_map(|l| l.split(' ').next())
        .map(|n| n.parse::<usize>().expect("a count"))
        .sum();
    assert!(routes >= 24 * 6, "{routes} routes in all\n{err}");
}

#[test]
fn one_intersection_goes_to_stdout_or_out() {
    let path = fixture("ARG_Carcarana-4_5_T-1.xml");
    let p = path.to_str().expect("utf-8");
    let (code, out, err) = islc(&["import", "commonroad", p, "--intersection", "8998"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with(
        "// Imported from CommonRoad scenario ARG_Carcarana-4_5_T-1 (format 2020a), intersection 8998"
    ));
    let tmp = tempfile::tempdir().expect("tmp");
    let target = tmp.path().join("one.isl");
    let (code, _, err) = islc(&[
        "import",
        "commonroad",
        p,
        "--intersection",
        "8998",
        "--out",
        target.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(std::fs::read_to_string(&target).expect("written"), out);
    // Several intersections and no --out-dir: a usage error.
    let (code, _, err) = islc(&["import", "commonroad", p]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--out-dir"), "{err}");
}

#[test]
fn bad_input_is_a_diagnostic_never_a_panic() {
    let tmp = tempfile::tempdir().expect("tmp");
    let write = |name: &str, text: &str| -> String {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).expect("write");
        p.display().to_string()
    };
    let cases = [
        ("garbage.xml", "this is not XML <", "E0901"),
        ("osm.xml", "<osm version=\"0.6\"/>", "E0901"),
        ("future.xml", "<commonRoad commonRoadVersion=\"2099z\" timeStepSize=\"0.1\"/>", "E0902"),
        (
            "dangling.xml",
            "<commonRoad commonRoadVersion=\"2020a\" timeStepSize=\"0.1\"><lanelet id=\"1\"><leftBound><point><x>0</x><y>1</y></point><point><x>5</x><y>1</y></point></leftBound><rightBound><point><x>0</x><y>-1</y></point><point><x>5</x><y>-1</y></point></rightBound><successor ref=\"9\"/></lanelet></commonRoad>",
            "E0904",
        ),
        (
            "noid.xml",
            "<commonRoad commonRoadVersion=\"2020a\" timeStepSize=\"0.1\"><intersection><incoming id=\"2\"/></intersection></commonRoad>",
            "E0903",
        ),
        ("empty.xml", "<commonRoad commonRoadVersion=\"2018b\" timeStepSize=\"0.1\"/>", "E0905"),
    ];
    for (name, text, code) in cases {
        let p = write(name, text);
        let (status, _, err) = islc(&["import", "commonroad", &p, "--color", "never"]);
        assert_eq!(status, 1, "{name}: {err}");
        assert!(err.contains(code), "{name}: expected {code}\n{err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    // An intersection the file does not have.
    let path = fixture("FRA_Anglet-1_1_T-1.xml");
    let (status, _, err) =
        islc(&["import", "commonroad", path.to_str().expect("utf-8"), "--intersection", "7"]);
    assert_eq!(status, 1, "{err}");
    assert!(err.contains("E0905") && err.contains("88248"), "{err}");
    // A file that does not exist: I/O, exit 2.
    let missing = tmp.path().join("missing.xml");
    let (status, _, err) = islc(&["import", "commonroad", missing.to_str().expect("utf-8")]);
    assert_eq!(status, 2, "{err}");
    assert!(err.contains("E0701"), "{err}");
}
