//! `islc query` end to end: `islc verify` on the 2-D crossing (coarse grid) into a temp dir,
//! then queries checked against the tube read back directly, and the diagnostics of bad input.

use islc::hj::{Grid, interpolate};
use islc::model::GridSpec;
use islc::results::{self, TubeKind};
use ndarray::Axis;
use std::path::{Path, PathBuf};
use std::process::Command;

fn islc(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_islc")).args(args).output().expect("islc runs");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn verified(dir: &Path) {
    let file: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join("crossing_2d.isl");
    let out = dir.display().to_string();
    let (code, stdout, stderr) = islc(&[
        "verify",
        file.to_str().expect("utf-8"),
        "--out",
        &out,
        "--grid",
        "x=21,y=21",
        "--no-cache",
        "--quiet",
        "--threads",
        "1",
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
}

fn query_json(dir: &str, vehicle: &str, time: &str, state: &str, gamma: &str) -> serde_json::Value {
    let (code, stdout, stderr) = islc(&[
        "query",
        dir,
        "--vehicle",
        vehicle,
        "--time",
        time,
        "--state",
        state,
        "--format",
        "json",
        "--gamma",
        gamma,
    ]);
    assert_eq!(code, 0, "{stderr}");
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

#[test]
fn query_answers_from_the_tube_and_rejects_bad_input() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("out");
    verified(&out);
    let dir = out.display().to_string();
    let manifest = results::read_manifest(&out).expect("manifest");
    let entry = manifest.tube("B", TubeKind::Satisfaction).expect("satisfaction tube");
    let tube = manifest.load_tube(&out, entry).expect("tube");
    let grid =
        Grid::new(&GridSpec { axes: manifest.axes.iter().map(|a| a.grid_axis()).collect() }).expect("grid");
    let k = 1; // t = 0.2 s
    let t = manifest.times[k];
    let mut inside = 0;
    let mut outside = 0;
    for (x, y) in [(0.0, -1.7), (0.1, -1.0), (-1.5, 1.5), (1.7, 0.0), (0.05, 0.3)] {
        let q = query_json(&dir, "B", &format!("{t}s"), &format!("x={x},y={y}"), "0");
        let want = interpolate(&grid, tube.index_axis(Axis(0), k), &[x, y]);
        let v = q["value"].as_f64().expect("value");
        assert!((v - want).abs() < 1e-9, "({x},{y}): {v} vs {want}");
        assert_eq!(q["inside"].as_bool(), Some(v <= 0.0));
        if v <= 0.0 {
            inside += 1
        } else {
            outside += 1
        }
        // Bang-bang against the reported normal, within the box [-1.5, 1.5] of B's model.
        let normal: Vec<f64> =
            q["normal"].as_array().expect("normal").iter().map(|n| n.as_f64().expect("f64")).collect();
        let opt: Vec<f64> =
            q["optimal"].as_array().expect("optimal").iter().map(|n| n.as_f64().expect("f64")).collect();
        for (b, u) in normal.iter().zip(&opt) {
            assert_eq!(*u, if *b > 0.0 { -1.5 } else { 1.5 });
        }
        // An interval is reported iff the half-space meets the box, and then holds the optimum.
        let margin = q["margin"].as_f64().expect("margin");
        for (j, iv) in q["intervals"].as_array().expect("intervals").iter().enumerate() {
            if margin <= 0.0 {
                let lo = iv[0].as_f64().expect("lo");
                let hi = iv[1].as_f64().expect("hi");
                assert!((-1.5..=1.5).contains(&lo) && lo <= hi && hi <= 1.5);
                assert!(lo - 1e-12 <= opt[j] && opt[j] <= hi + 1e-12);
            } else {
                assert!(iv.is_null());
            }
        }
    }
    assert!(inside > 0 && outside > 0, "the probes straddle the set: {inside} in, {outside} out");
    // γ > 0 relaxes the condition strictly inside: the interval can only grow.
    let q0 = query_json(&dir, "B", "0.2", "x=0,y=-1.7", "0");
    let q1 = query_json(&dir, "B", "0.2", "x=0,y=-1.7", "5");
    assert!(q1["margin"].as_f64() < q0["margin"].as_f64());
    // The human form names the state's verdict and every input.
    let (code, stdout, _) =
        islc(&["query", &dir, "--vehicle", "A", "--time", "400ms", "--state", "y=0,x=-1.7"]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("satisfaction set") && stdout.contains("vx") && stdout.contains("vy"),
        "{stdout}"
    );

    let bad = |args: &[&str], code: &str| {
        let mut a = vec!["query", dir.as_str(), "--color", "never"];
        a.extend(args);
        let (rc, _, stderr) = islc(&a);
        assert_eq!(rc, 1, "{args:?}: {stderr}");
        assert!(stderr.contains(code), "{args:?}: {stderr}");
    };
    bad(&["--vehicle", "C", "--time", "1", "--state", "x=0,y=0"], "E0601");
    bad(&["--vehicle", "B", "--time", "1", "--state", "x=0,q=0"], "E0603");
    bad(&["--vehicle", "B", "--time", "1", "--state", "x=0"], "E0603");
    bad(&["--vehicle", "B", "--time", "1", "--state", "x=0,x=1,y=0"], "E0603");
    bad(&["--vehicle", "B", "--time", "1", "--state", "x=0,y=abc"], "E0603");
    bad(&["--vehicle", "B", "--time", "1", "--state", "x=3,y=0"], "E0604");
    bad(&["--vehicle", "B", "--time", "9s", "--state", "x=0,y=0"], "E0604");
    bad(&["--vehicle", "B", "--time", "soon", "--state", "x=0,y=0"], "E0605");
    // A results directory whose scenario file is gone.
    let report = std::fs::read_to_string(out.join("report.json")).expect("report");
    let mut r: serde_json::Value = serde_json::from_str(&report).expect("json");
    r["input"] = serde_json::Value::String(tmp.path().join("gone.isl").display().to_string());
    std::fs::write(out.join("report.json"), r.to_string()).expect("write");
    bad(&["--vehicle", "B", "--time", "1", "--state", "x=0,y=0"], "E0602");
    // No results at all.
    let (rc, _, stderr) = islc(&[
        "query",
        tmp.path().to_str().expect("utf-8"),
        "--vehicle",
        "B",
        "--time",
        "1",
        "--state",
        "x=0,y=0",
    ]);
    assert!(rc == 1 && stderr.contains("E0503"), "{stderr}");
}
