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
    verify_on(file, out, "x=21,y=21")
}

/// `islc verify` on the grid `grid`, single-threaded, no cache; exit code 0 or 3.
fn verify_on(file: &Path, out: &Path, grid: &str) -> i32 {
    let (code, stdout, stderr) = islc(&[
        "verify",
        file.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
        "--grid",
        grid,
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
            assert!(t["reached_at"].as_f64().expect("t") <= 5.0 + 1e-9);
        }
    }
    // Deterministic for a seed.
    let (_, a1) = simulate(&out, "B", &["--samples", "5", "--seed", "9"]);
    let (_, a2) = simulate(&out, "B", &["--samples", "5", "--seed", "9"]);
    assert_eq!(a1, a2);

    // Horizon 2.6 s: B cannot cross after yielding to A, so its entry states are all outside.
    let text = std::fs::read_to_string(&example).expect("example");
    let short = tmp.path().join("short.isl");
    assert!(text.contains("horizon 5 s every 0.2 s;"));
    let text = text.replace("depart in [0 s, 3 s];", "depart in [0 s, 2 s];");
    std::fs::write(&short, text.replace("horizon 5 s every 0.2 s;", "horizon 2.6 s every 0.2 s;"))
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

/// Linear interpolation of a saved trajectory's `(x, y)` at `t` (inside its span).
fn xy_at(ts: &[f64], zs: &[Vec<f64>], t: f64) -> [f64; 2] {
    let k = ts.partition_point(|&s| s <= t).saturating_sub(1).min(ts.len().saturating_sub(2));
    if ts.len() == 1 {
        return [zs[0][0], zs[0][1]];
    }
    let w = ((t - ts[k]) / (ts[k + 1] - ts[k])).clamp(0.0, 1.0);
    [zs[k][0] + w * (zs[k + 1][0] - zs[k][0]), zs[k][1] + w * (zs[k + 1][1] - zs[k][1])]
}

/// The joint trajectory file is consistent: starts in the departure windows and inside the
/// corridors, verdicts as their parts, and every pair's minimum distance as recomputed here from
/// the saved trajectories (distances at every recorded time of either vehicle and midway between,
/// while both are in the scene). Returns the summary.
fn check_joint(file: &serde_json::Value, report: &serde_json::Value, names: &[&str]) -> serde_json::Value {
    let s = &file["summary"];
    let clearance = s["clearance"].as_f64().expect("clearance");
    assert_eq!(file["vehicles"], serde_json::json!(names));
    assert_eq!(file["position_axes"], serde_json::json!([0, 1]));
    let scenarios = file["scenarios"].as_array().expect("scenarios");
    assert_eq!(scenarios.len() as u64, s["sampled"].as_u64().expect("sampled"));
    let window = |v: &str, w: &str| {
        let r = report["vehicles"].as_array().expect("vehicles").iter().find(|r| r["name"] == v).expect("v");
        floats(&r[w])
    };
    let mut passed = 0;
    let mut overall = f64::INFINITY;
    let mut worst = f64::INFINITY;
    let mut excursions = vec![f64::NEG_INFINITY; names.len()];
    for (k, sc) in scenarios.iter().enumerate() {
        assert_eq!(sc["index"].as_u64(), Some(k as u64));
        let vs = sc["vehicles"].as_array().expect("vehicles");
        assert_eq!(vs.len(), names.len());
        let mut tracks = Vec::new();
        for (i, (v, name)) in vs.iter().zip(names).enumerate() {
            assert_eq!(v["vehicle"], *name);
            assert_eq!(s["vehicles"][i]["vehicle"], *name);
            let from_corridor = s["vehicles"][i]["start_set"] == "corridor";
            let tr = &v["trajectory"];
            let t0 = tr["t0"].as_f64().expect("t0");
            let dep = window(name, "departure");
            assert!(dep[0] - 1e-9 <= t0 && t0 <= dep[1] + 1e-9, "{name} departs at {t0}");
            if from_corridor {
                assert!(v["corridor0"].as_f64().expect("c0") <= 0.0, "{name} starts outside its corridor");
            } else {
                assert_eq!(s["vehicles"][i]["start_set"], "satisfaction");
            }
            assert!(tr["value0"].as_f64().expect("v0") <= 0.0, "{name} starts outside its satisfaction set");
            let ts = floats(&tr["t"]);
            let zs: Vec<Vec<f64>> = tr["z"].as_array().expect("z").iter().map(floats).collect();
            assert_eq!(ts[0], t0);
            assert!(ts.windows(2).all(|w| w[1] > w[0]));
            if tr["satisfied"].as_bool().expect("bool") {
                assert_eq!(tr["reached_at"].as_f64(), ts.last().copied(), "the scene ends at the exit");
            }
            let in_corridor = v["in_corridor"].as_bool().expect("bool");
            assert_eq!(in_corridor, v["left_corridor_at"].is_null());
            if let Some(m) = v["corridor_margin"].as_f64() {
                assert_eq!(in_corridor, m >= 0.0);
            }
            // The excursion from its corridor cells: measured (≥ 0) unless it was still in the
            // scene when its cells ended; the summary's worst is the largest measured.
            let after = v["after_reservation"].as_bool().expect("bool");
            match v["excursion"].as_f64() {
                Some(e) => assert!(e >= 0.0 && !after, "{name}: {e}"),
                None => assert!(after || s["vehicles"][i]["kept_reservation"].is_null(), "{name}"),
            }
            excursions[i] = excursions[i].max(v["excursion"].as_f64().unwrap_or(f64::NEG_INFINITY));
            worst = worst.min(tr["margin"].as_f64().expect("margin"));
            tracks.push((ts, zs, tr["satisfied"].as_bool().expect("bool")));
        }
        let pairs = sc["pairs"].as_array().expect("pairs");
        assert_eq!(pairs.len(), names.len() * (names.len() - 1) / 2);
        let mut p = pairs.iter();
        let mut separated = true;
        for i in 0..names.len() {
            for j in i + 1..names.len() {
                let pr = p.next().expect("pair");
                assert_eq!((pr["a"].as_str(), pr["b"].as_str()), (Some(names[i]), Some(names[j])));
                let (a, b) = (&tracks[i], &tracks[j]);
                let lo = a.0[0].max(b.0[0]);
                let hi = a.0.last().expect("t").min(*b.0.last().expect("t"));
                if lo > hi {
                    assert!(pr["min_distance"].is_null() && pr["separated"] == true, "{pr}");
                    continue;
                }
                let mut ts: Vec<f64> =
                    a.0.iter().chain(&b.0).copied().filter(|&t| t >= lo && t <= hi).collect();
                ts.extend([lo, hi]);
                ts.sort_by(f64::total_cmp);
                let mids: Vec<f64> = ts.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
                ts.extend(mids);
                let d = ts
                    .iter()
                    .map(|&t| {
                        let (p, q) = (xy_at(&a.0, &a.1, t), xy_at(&b.0, &b.1, t));
                        (p[0] - q[0]).hypot(p[1] - q[1])
                    })
                    .fold(f64::INFINITY, f64::min);
                let reported = pr["min_distance"].as_f64().expect("distance");
                // The reported minimum is exact for the linear interpolants: at most ours, and
                // close to it (a few millimetres between samples 1/100 s apart).
                assert!(reported <= d + 1e-9 && d - reported < 5e-3, "{pr}: recomputed {d}");
                assert_eq!(pr["separated"].as_bool(), Some(reported >= clearance));
                separated &= reported >= clearance;
                overall = overall.min(reported);
            }
        }
        let ok = separated && tracks.iter().all(|t| t.2);
        assert_eq!(sc["passed"].as_bool(), Some(ok));
        passed += usize::from(ok);
    }
    assert_eq!(s["passed"].as_u64(), Some(passed as u64));
    if overall.is_finite() {
        assert_eq!(s["min_distance"].as_f64(), Some(overall));
    }
    assert_eq!(s["worst_margin"].as_f64(), Some(worst));
    for (i, e) in excursions.iter().enumerate() {
        let reported = &s["vehicles"][i]["worst_excursion"];
        assert_eq!(reported.as_f64(), e.is_finite().then_some(*e), "{}", names[i]);
        if let Some(kept) = s["vehicles"][i]["kept_reservation"].as_u64() {
            assert!(kept <= s["sampled"].as_u64().expect("n"));
        }
    }
    s.clone()
}

fn joint(dir: &Path, extra: &[&str]) -> (i32, serde_json::Value, serde_json::Value) {
    let mut a = vec!["simulate", dir.to_str().expect("utf-8"), "--joint", "--format", "json"];
    a.extend(extra);
    let (code, stdout, stderr) = islc(&a);
    assert!(code == 0 || code == 3, "{stdout}{stderr}");
    let file: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("joint.trajectories.json")).expect("joint file"),
    )
    .expect("json");
    let summary: serde_json::Value = serde_json::from_str(&stdout).expect("summary json");
    assert_eq!(summary, file["summary"]);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).expect("report"))
            .expect("json");
    (code, file, report)
}

#[test]
fn joint_simulation_keeps_the_crossing_vehicles_apart() {
    let tmp = tempfile::tempdir().expect("tmp");
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join("crossing_2d.isl");
    let out = tmp.path().join("out");
    assert_eq!(verify(&example, &out), 0);
    let (code, file, report) =
        joint(&out, &["--samples", "20", "--seed", "3", "--controller", "satisfaction"]);
    let s = check_joint(&file, &report, &["A", "B"]);
    assert_eq!(code, 0, "{s}");
    assert_eq!((s["sampled"].as_u64(), s["passed"].as_u64()), (Some(20), Some(20)));
    assert_eq!(s["clearance"].as_f64(), Some(0.1));
    // B yields to A: they are in the scene together, and apart by more than the clearance.
    assert!(s["pairs"][0]["together"].as_u64().expect("n") > 0);
    assert!(s["min_distance"].as_f64().expect("d") >= 0.1);
    // Both corridors hold starts (B waits for A, then crosses inside its arrival window).
    assert_eq!(s["vehicles"][0]["start_set"], "corridor");
    assert_eq!(s["vehicles"][1]["start_set"], "corridor");
    // Deterministic for a seed.
    let (_, again, _) = joint(&out, &["--samples", "20", "--seed", "3", "--controller", "satisfaction"]);
    assert_eq!(file, again);
    assert_eq!(s["controller"], "satisfaction");
    // Driven by its corridor tube, A reaches its exit inside its arrival window; the same starts.
    // (the default controller)
    let (code, by_corridor, report) = joint(&out, &["--samples", "20", "--seed", "3"]);
    let c = check_joint(&by_corridor, &report, &["A", "B"]);
    assert_eq!((code, &c["controller"]), (0, &serde_json::json!("corridor")));
    assert_eq!(c["vehicles"][0]["in_arrival_window"].as_u64(), Some(20));
    // Every scenario passes, and A (which B avoids) keeps its reservation: never farther from its
    // corridor cells than the slack B keeps for it. B has no vehicle below it.
    assert_eq!(c["passed"].as_u64(), Some(20), "{c}");
    let a = &c["vehicles"][0];
    let slack = a["slack"].as_f64().expect("B keeps a slack for A");
    let b = report["vehicles"].as_array().expect("vehicles").iter().find(|r| r["name"] == "B").expect("B");
    let m = &b["margins"];
    assert_eq!(
        Some(slack),
        Some(
            m["grid"].as_f64().expect("grid")
                + m["sampling"].as_f64().expect("sampling")
                + m["numerics"].as_f64().expect("numerics")
        )
    );
    assert!(a["worst_excursion"].as_f64().expect("A's cells are saved") <= slack);
    assert_eq!(a["kept_reservation"].as_u64(), Some(20));
    assert!(c["vehicles"][1]["slack"].is_null());
    for (x, y) in
        file["scenarios"].as_array().expect("s").iter().zip(by_corridor["scenarios"].as_array().expect("s"))
    {
        assert_eq!(x["vehicles"][0]["trajectory"]["z0"], y["vehicles"][0]["trajectory"]["z0"]);
    }

    // Usage: exactly one of --vehicle and --joint; --from is for one vehicle.
    let dir = out.to_str().expect("utf-8");
    for bad in [
        vec!["simulate", dir],
        vec!["simulate", dir, "--joint", "--vehicle", "A"],
        vec!["simulate", dir, "--joint", "--from", "infeasible"],
        vec!["simulate", dir, "--vehicle", "A", "--controller", "corridor"],
    ] {
        let (rc, _, stderr) = islc(&bad);
        assert_eq!(rc, 2, "{bad:?}: {stderr}");
    }
    // A results directory without a corridor tube for B.
    let path = out.join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("manifest")).expect("json");
    m["tubes"].as_array_mut().expect("tubes").retain(|t| !(t["vehicle"] == "B" && t["kind"] == "corridor"));
    std::fs::write(&path, m.to_string()).expect("write");
    let (rc, _, stderr) = islc(&["simulate", dir, "--joint", "--color", "never"]);
    assert!(rc == 1 && stderr.contains("E0607") && stderr.contains("`B`"), "{stderr}");
}

#[test]
fn joint_simulation_of_the_reference_scenario_on_a_coarse_grid() {
    let tmp = tempfile::tempdir().expect("tmp");
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join("t_intersection.isl");
    let out = tmp.path().join("out");
    // On 11 × 11 × 11 × 5 × 5, V2's corridor is too thin to represent (it is refused, reason
    // `grid`); 15 × 15 × 15 × 5 × 7 admits V1 and V2, and V3 is blocked by them (with the
    // margins' front-error term; it was admitted with 0.257 m of safety distance).
    assert_eq!(verify_on(&example, &out, "x=15,y=15,theta=15,delta=5,v=7"), 3);
    // A vehicle that is not admitted never enters the scene: the joint simulation leaves V3
    // out and says so.
    let (_, _, stderr) = islc(&["simulate", out.to_str().expect("utf-8"), "--joint", "--samples", "1"]);
    assert!(stderr.contains("`V3` not admitted (infeasible): left out of the joint simulation"), "{stderr}");
    let (code, file, report) = joint(&out, &["--samples", "12", "--seed", "2"]);
    let s = check_joint(&file, &report, &["V1", "V2"]);
    assert_eq!(s["sampled"].as_u64(), Some(12));
    // The exit code is the verdict: 0 iff every scenario passes.
    assert_eq!(code == 0, s["passed"] == s["sampled"], "{s}");
    let failures: usize =
        s["vehicles"].as_array().expect("v").iter().map(|v| v["failures"].as_array().expect("f").len()).sum();
    let violations: u64 =
        s["pairs"].as_array().expect("p").iter().map(|p| p["violations"].as_u64().expect("n")).sum();
    assert_eq!(failures == 0 && violations == 0, code == 0);
    for v in s["vehicles"].as_array().expect("v") {
        for f in v["failures"].as_array().expect("f") {
            assert!(!f["reason"].as_str().expect("reason").is_empty());
        }
    }
    // The arrival-window count is informative and bounded by the scenarios.
    assert!(s["vehicles"][0]["in_arrival_window"].as_u64().expect("n") <= 12);

    // `islc plot` draws the joint frames and the overview from it.
    let plots = tmp.path().join("plots");
    let (code, stdout, stderr) =
        islc(&["plot", out.to_str().expect("utf-8"), "--out", plots.to_str().expect("utf-8")]);
    assert_eq!(code, 0, "{stderr}");
    assert!(plots.join("joint.png").is_file() && plots.join("joint").join("frame_000.png").is_file());
    let frames = std::fs::read_dir(plots.join("joint")).expect("frames").count();
    assert!(frames >= 5, "{frames} frames");
    assert_eq!(stdout.lines().count(), 4 + 1 + frames, "{stdout}");
}

/// The falsifier on the crossing: A, the adversary, departs at any sample of its reported
/// window, holds random inputs that keep its spec satisfiable and keep it where B's danger sets
/// cover it, and leaves at a time drawn in its arrival window; B drives its satisfaction tube.
/// No pair comes closer than the clearance, and adversaries are not trapped at their
/// corridor's edge (it used to be 39 of 200 on this example; a trapped adversary's track ends
/// early and explores less).
#[test]
fn the_falsifier_finds_no_violation_on_the_crossing_and_is_rarely_trapped() {
    let tmp = tempfile::tempdir().expect("tmp");
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join("crossing_2d.isl");
    let out = tmp.path().join("out");
    assert_eq!(verify(&example, &out), 0);
    let dir = out.to_str().expect("utf-8");
    let (code, stdout, stderr) = islc(&[
        "simulate",
        dir,
        "--joint",
        "--adversarial",
        "--samples",
        "100",
        "--seed",
        "1",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let s: serde_json::Value = serde_json::from_str(&stdout).expect("json");
    assert_eq!(s["scenarios"].as_u64(), Some(100));
    assert_eq!(s["violations"].as_array().map(Vec::len), Some(0), "{s}");
    assert!(s["trapped"].as_u64().expect("n") <= 5, "trapped in more than 5 %: {s}");
    // The adversary and B meet: the falsifier tests something.
    assert!(s["min_distance"].as_f64().expect("together at least once") >= 0.1, "{s}");
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("joint.adversarial.json")).expect("written"))
            .expect("json");
    assert_eq!(file["summary"], s);
}
