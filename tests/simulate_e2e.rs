//! `islc simulate` end to end on the 2-D crossing (21 × 21 grid): trajectories from feasible
//! entry states satisfy the specification; with a horizon too short for B, trajectories from
//! its entry states (all outside its satisfaction set) are flagged as failing.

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

fn verify(file: &Path, out: &Path) -> i32 {
    let (code, stdout, stderr) = islc(&[
        "verify",
        file.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
        "--grid",
        "x=21,y=21",
        "--no-cache",
        "--quiet",
        "--threads",
        "1",
    ]);
    assert!(code == 0 || code == 3, "{stdout}{stderr}");
    code
}

fn simulate(dir: &Path, vehicle: &str, extra: &[&str]) -> (i32, serde_json::Value) {
    let mut a = vec!["simulate", dir.to_str().expect("utf-8"), "--vehicle", vehicle, "--format", "json"];
    a.extend(extra);
    let (code, stdout, stderr) = islc(&a);
    assert!(code == 0 || code == 3, "{stdout}{stderr}");
    let file = dir.join(format!("{vehicle}.trajectories.json"));
    let file = if extra.contains(&"--out") { PathBuf::from(extra[extra.len() - 1]) } else { file };
    let traj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).expect("trajectory file")).expect("json");
    let summary: serde_json::Value = serde_json::from_str(&stdout).expect("summary json");
    assert_eq!(summary, traj["summary"]);
    (code, traj)
}

fn in_box(z: &[f64], x: [f64; 2], y: [f64; 2]) -> bool {
    x[0] - 1e-9 <= z[0] && z[0] <= x[1] + 1e-9 && y[0] - 1e-9 <= z[1] && z[1] <= y[1] + 1e-9
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("f64")).collect()
}

#[test]
fn feasible_starts_satisfy_and_infeasible_starts_are_flagged() {
    let tmp = tempfile::tempdir().expect("tmp");
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join("crossing_2d.isl");
    let out = tmp.path().join("out");
    assert_eq!(verify(&example, &out), 0);
    // (entry x, entry y, exit x, exit y) of the file.
    let boxes = [
        ("A", ([-1.9, -1.5], [-0.3, 0.3]), ([1.5, 1.9], [-0.3, 0.3])),
        ("B", ([-0.3, 0.3], [-1.9, -1.5]), ([-0.3, 0.3], [1.5, 1.9])),
    ];
    for (v, (ex, ey), (gx, gy)) in boxes {
        let (code, traj) = simulate(&out, v, &["--samples", "40", "--seed", "3"]);
        let s = &traj["summary"];
        assert_eq!(code, 0, "{v}: {s}");
        assert_eq!(s["sampled"].as_u64(), Some(40));
        assert_eq!(s["share"].as_f64(), Some(1.0));
        assert!(s["worst_margin"].as_f64().expect("margin") > 0.0);
        for t in traj["trajectories"].as_array().expect("trajectories") {
            let z0 = floats(&t["z0"]);
            assert!(in_box(&z0, ex, ey) && t["value0"].as_f64().expect("v") <= 0.0);
            assert!(t["satisfied"].as_bool().expect("bool") && t["failure"].is_null());
            let zs = t["z"].as_array().expect("z");
            let end = floats(zs.last().expect("end"));
            assert!(in_box(&end, gx, gy), "{v} ends at {end:?}");
            // Stays on its road (|y| ≤ 0.5 for A, |x| ≤ 0.5 for B) all the way.
            let road = if v == "A" { 1 } else { 0 };
            assert!(zs.iter().all(|z| floats(z)[road].abs() <= 0.5 + 1e-9));
            assert!(t["reached_at"].as_f64().expect("t") <= 4.0 + 1e-9);
        }
    }
    // Deterministic for a seed.
    let (_, a1) = simulate(&out, "B", &["--samples", "5", "--seed", "9"]);
    let (_, a2) = simulate(&out, "B", &["--samples", "5", "--seed", "9"]);
    assert_eq!(a1, a2);

    // Horizon 2.6 s: B cannot cross after yielding to A, so its entry states are all outside.
    let text = std::fs::read_to_string(&example).expect("example");
    let short = tmp.path().join("short.isl");
    std::fs::write(&short, text.replace("horizon 4 s every 0.2 s;", "horizon 2.6 s every 0.2 s;"))
        .expect("write");
    let out2 = tmp.path().join("short");
    assert_eq!(verify(&short, &out2), 3);
    let (code, traj) = simulate(&out2, "B", &["--samples", "20"]);
    assert_eq!(code, 3);
    assert_eq!(traj["summary"]["sampled"].as_u64(), Some(0), "no feasible start exists");
    let file = tmp.path().join("inf.json");
    let (code, traj) = simulate(
        &out2,
        "B",
        &["--samples", "20", "--from", "infeasible", "--out", file.to_str().expect("utf-8")],
    );
    assert_eq!(code, 3);
    let ts = traj["trajectories"].as_array().expect("trajectories");
    assert_eq!(ts.len(), 20);
    for t in ts {
        assert!(t["value0"].as_f64().expect("v") > 0.0);
        assert!(!t["satisfied"].as_bool().expect("bool") && t["failure"].is_string(), "{t}");
        assert!(t["margin"].as_f64().expect("m") < 0.0);
    }
    assert!(traj["summary"]["worst_margin"].as_f64().expect("m") < 0.0);
    // Unknown vehicle.
    let (rc, _, stderr) =
        islc(&["simulate", out.to_str().expect("utf-8"), "--vehicle", "Z", "--color", "never"]);
    assert!(rc == 1 && stderr.contains("E0601"), "{stderr}");
}
