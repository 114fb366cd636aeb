//! `islc verify` end to end on coarse grids: the examples checked by the front end, optimized,
//! executed with the HJ runtime, written, read back and plotted; the offline cache across
//! runs (hits, a priority change, a corrupt entry); the command line's exit codes.

use islc::cache::Cache;
use islc::check::hir::Hir;
use islc::check::{FsLoader, check_source};
use islc::cli::grid::GridOverride;
use islc::diagnostic::Code;
use islc::hj::Accuracy;
use islc::results::{self, Manifest, PassKind, Report, TubeKind};
use islc::source::SourceMap;
use islc::verify::progress::{Progress, ProgressMode};
use islc::verify::{Outcome, RunOptions, verify};
use ndarray::{ArrayD, Axis};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A coarse override of the reference grid (31 × 31 × 31 × 7 × 11 in the file).
const T_GRID: &str = "x=11,y=11,theta=11,delta=5,v=5";

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join(name)
}

fn load(name: &str, grid: Option<&str>) -> Hir {
    load_edited(name, grid, |t| t)
}

/// An example with its text changed by `edit`.
fn load_edited(name: &str, grid: Option<&str>, edit: impl FnOnce(String) -> String) -> Hir {
    let path = example(name);
    let text = edit(std::fs::read_to_string(&path).expect("example exists"));
    let mut map = SourceMap::new();
    let id = map.add(path.display().to_string(), text, false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    let mut hir = hir.unwrap_or_else(|| panic!("{name} checks: {:?}", diags.sorted()));
    if let Some(g) = grid {
        GridOverride::parse_counts(g).expect("valid override").apply(&mut hir).expect("axes exist");
    }
    hir
}

fn run(hir: &Hir, cache: Option<&Path>, out: Option<&Path>) -> Outcome {
    let opts = RunOptions {
        accuracy: Accuracy::High,
        cache: cache.map(|c| Cache::open(c).expect("cache opens")),
        out: out.map(Path::to_path_buf),
        input: "test.isl".into(),
        grid_overridden: false,
    };
    verify(hir, &opts, &Progress::new(ProgressMode::Quiet)).expect("verify runs")
}

fn passes(r: &Report, vehicle: &str, kind: PassKind) -> Vec<bool> {
    let v = r.vehicles.iter().find(|v| v.name == vehicle).expect("vehicle reported");
    v.passes.iter().filter(|p| p.kind == kind).map(|p| p.cached).collect()
}

fn tube(m: &Manifest, dir: &Path, vehicle: &str, kind: TubeKind) -> ArrayD<f32> {
    let e = m.tube(vehicle, kind).unwrap_or_else(|| panic!("{vehicle} {kind:?} saved"));
    m.load_tube(dir, e).expect("tube loads")
}

fn nonempty(t: &ArrayD<f32>, k: usize) -> bool {
    t.index_axis(Axis(0), k).iter().any(|&x| x <= 0.0)
}

#[test]
fn crossing_example_verdicts_results_and_plots() {
    let hir = load("crossing_2d.isl", None);
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("out");
    let o = run(&hir, None, Some(&out));
    let r = &o.report;
    // A has the road to itself; B waits for A's corridor to clear the junction.
    let names: Vec<&str> = r.vehicles.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["A", "B"]);
    assert!(r.vehicles.iter().all(|v| v.feasible), "{r:?}");
    assert_eq!(r.exit_code, 0);
    let (a, b) = (&r.vehicles[0], &r.vehicles[1]);
    assert_eq!((a.t_a, a.t_b), (None, None), "A has no higher-priority vehicle");
    assert_eq!(passes(r, "A", PassKind::Online), Vec::<bool>::new());
    let (ta, tb) = (b.t_a.expect("B meets A's corridor"), b.t_b.expect("t_b"));
    assert!(0.0 <= ta && ta < tb && tb <= 5.0 + 1e-9, "{ta} {tb}");
    assert_eq!(passes(r, "B", PassKind::Online), [false]);
    for v in &r.vehicles {
        assert!(v.entry_fraction > 0.0 && v.entry_fraction <= 1.0, "{v:?}");
        let d = v.departure.expect("departure window");
        assert!(d[0] <= d[1]);
        assert_eq!(passes(r, &v.name, PassKind::Offline), [false]);
        assert_eq!(passes(r, &v.name, PassKind::Corridor), [false]);
    }
    // B departs in its explicit window [0 s, 3 s].
    let d = b.departure.expect("window");
    assert!(d[0] >= 0.0 && d[1] <= 3.0 + 1e-9, "{d:?}");

    // report.json and manifest.json read back; shapes of every saved tube.
    let back = results::read_report(&out).expect("report");
    assert_eq!((back.exit_code, &back.warnings, back.vehicles.len()), (r.exit_code, &r.warnings, 2));
    for (x, y) in back.vehicles.iter().zip(&r.vehicles) {
        assert_eq!(
            (&x.name, x.feasible, x.t_a.is_some(), x.passes.len()),
            (&y.name, y.feasible, y.t_a.is_some(), y.passes.len())
        );
    }
    let m = results::read_manifest(&out).expect("manifest");
    let written = o.manifest.as_ref().expect("manifest returned");
    assert_eq!(
        (&m.tubes, &m.regions, &m.boxes, &m.axes),
        (&written.tubes, &written.regions, &written.boxes, &written.axes)
    );
    assert!(m.times.iter().zip(&written.times).all(|(a, b)| (a - b).abs() < 1e-12));
    assert_eq!(m.axes.iter().map(|a| (a.name.as_str(), a.count)).collect::<Vec<_>>(), [("x", 41), ("y", 41)]);
    assert_eq!(m.times.len(), 26);
    let kinds: BTreeSet<(String, TubeKind)> = m.tubes.iter().map(|t| (t.vehicle.clone(), t.kind)).collect();
    for v in ["A", "B"] {
        for k in [TubeKind::Satisfaction, TubeKind::Offline, TubeKind::Corridor] {
            assert!(kinds.contains(&(v.into(), k)), "{v} {k:?}");
        }
    }
    assert!(
        kinds.contains(&("B".into(), TubeKind::Danger)) && !kinds.contains(&("A".into(), TubeKind::Danger))
    );

    // Semantics visible in the arrays. B's satisfaction tube is the offline one from t_b on.
    let kb = (tb / 0.2).round() as usize;
    let (sat_b, off_b) =
        (tube(&m, &out, "B", TubeKind::Satisfaction), tube(&m, &out, "B", TubeKind::Offline));
    assert_eq!(sat_b.shape(), [26, 41, 41]);
    for k in kb..26 {
        assert_eq!(sat_b.index_axis(Axis(0), k), off_b.index_axis(Axis(0), k), "sample {k}");
    }
    assert_ne!(sat_b, off_b, "the online pass changed B's tube before t_b");
    // A's corridor is kept cell-wise: each of its nodes is a corner of a cell that meets A's
    // satisfaction set (so it lies within one cell of it), and it is empty after its arrival
    // window.
    let (cor_a, sat_a) =
        (tube(&m, &out, "A", TubeKind::Corridor), tube(&m, &out, "A", TubeKind::Satisfaction));
    for ((k, i, j), &c) in cor_a.view().into_dimensionality::<ndarray::Ix3>().expect("3-d").indexed_iter() {
        if c <= 0.0 {
            let near = (i.saturating_sub(1)..=(i + 1).min(40))
                .any(|p| (j.saturating_sub(1)..=(j + 1).min(40)).any(|q| sat_a[[k, p, q]] <= 0.0));
            assert!(near, "corridor node ({k}, {i}, {j}) is more than a cell from the satisfaction set");
        }
    }
    // B's horizon is short: it reaches its exit only at the last samples, so it may have no
    // arrival window; the run says so (W0503).
    let w0503 = o.warnings.iter().any(|d| d.code == Code::W0503);
    assert_eq!(w0503, b.arrival.is_none(), "{:?}", o.warnings);
    let arr = a.arrival.expect("A arrives");
    let end = (arr[1] / 0.2).round() as usize;
    assert!(nonempty(&cor_a, end) && (end + 1..26).all(|k| !nonempty(&cor_a, k)));
    // B's danger set covers A's corridor (inflated by the clearance) at every sample.
    let e = m.tube("B", TubeKind::Danger).expect("danger saved");
    assert_eq!(e.shape, [26, 41, 41]);
    let danger = m.load_tube(&out, e).expect("danger loads");
    ndarray::Zip::from(&cor_a).and(&danger).for_each(|&c, &d| assert!(c > 0.0 || d <= 0.0));
    assert!(danger.iter().filter(|&&d| d <= 0.0).count() > cor_a.iter().filter(|&&c| c <= 0.0).count());

    // Figures with content.
    let files = islc::plot::plot_dir(&out, None).expect("plots");
    assert_eq!(files.len(), 3);
    for f in &files {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(f).expect("png")));
        let mut reader = dec.read_info().expect("png header");
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).expect("png frame");
        let colours: BTreeSet<&[u8]> = buf[..info.buffer_size()].chunks_exact(3).collect();
        assert!(colours.len() > 20, "{}: {} colours", f.display(), colours.len());
    }
}

#[test]
fn second_run_is_a_cache_hit_and_a_corrupt_entry_is_recomputed() {
    let hir = load("crossing_2d.isl", None);
    let tmp = tempfile::tempdir().expect("tmp");
    let (cache, out) = (tmp.path().join("cache"), tmp.path().join("out"));
    let first = run(&hir, Some(&cache), Some(&out));
    let sat1 = tube(first.manifest.as_ref().expect("m"), &out, "B", TubeKind::Satisfaction);
    let cor1: Vec<ArrayD<f32>> = ["A", "B"]
        .iter()
        .map(|v| tube(first.manifest.as_ref().expect("m"), &out, v, TubeKind::Corridor))
        .collect();
    let second = run(&hir, Some(&cache), Some(&out));
    for v in ["A", "B"] {
        assert_eq!(passes(&first.report, v, PassKind::Offline), [false]);
        assert_eq!(passes(&first.report, v, PassKind::Corridor), [false]);
        assert_eq!(
            passes(&second.report, v, PassKind::Offline),
            [true],
            "{v}: no offline pass the second time"
        );
        assert_eq!(passes(&second.report, v, PassKind::Corridor), [true], "{v}: no corridor solve either");
    }
    // B's online segment depends on A's corridor, and its node hash covers that chain: the
    // second run reads it too, and solves nothing.
    assert_eq!(passes(&first.report, "B", PassKind::Online), [false]);
    assert_eq!(passes(&second.report, "B", PassKind::Online), [true], "B: no online solve either");
    let sat2 = tube(second.manifest.as_ref().expect("m"), &out, "B", TubeKind::Satisfaction);
    assert_eq!(sat1, sat2, "cached tubes give the same result");
    for (v, c1) in ["A", "B"].iter().zip(&cor1) {
        assert_eq!(c1, &tube(second.manifest.as_ref().expect("m"), &out, v, TubeKind::Corridor), "{v}");
    }
    for (a, b) in first.report.vehicles.iter().zip(&second.report.vehicles) {
        assert_eq!((a.t_a, a.t_b, a.departure, a.arrival), (b.t_a, b.t_b, b.departure, b.arrival));
        assert_eq!((a.feasible, a.entry_fraction), (b.feasible, b.entry_fraction));
    }
    assert!(second.warnings.iter().all(|d| d.code != Code::W0501), "{:?}", second.warnings);

    // Corrupt every entry in the middle of its payload.
    let entries: Vec<PathBuf> = std::fs::read_dir(&cache)
        .expect("cache dir")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "tube"))
        .collect();
    assert_eq!(
        entries.len(),
        7,
        "two offline tubes, B's online segment, two corridors and their x–y cells: {entries:?}"
    );
    for p in &entries {
        let mut bytes = std::fs::read(p).expect("read");
        let i = bytes.len() / 2;
        bytes[i] ^= 0x55;
        std::fs::write(p, bytes).expect("write");
    }
    let third = run(&hir, Some(&cache), Some(&out));
    let w: Vec<Code> = third.warnings.iter().map(|d| d.code).filter(|&c| c == Code::W0501).collect();
    assert_eq!(w, [Code::W0501; 5]);
    assert_eq!(third.report.warnings.iter().filter(|l| l.starts_with("W0501")).count(), 5);
    for v in ["A", "B"] {
        assert_eq!(passes(&third.report, v, PassKind::Offline), [false], "{v} recomputed");
        assert_eq!(passes(&third.report, v, PassKind::Corridor), [false], "{v} recomputed");
    }
    assert_eq!(passes(&third.report, "B", PassKind::Online), [false], "B's online segment recomputed");
    let sat3 = tube(third.manifest.as_ref().expect("m"), &out, "B", TubeKind::Satisfaction);
    assert_eq!(sat1, sat3);
    // The entries were rewritten: the fourth run hits again.
    let fourth = run(&hir, Some(&cache), None);
    assert!(fourth.warnings.iter().all(|d| d.code != Code::W0501) && fourth.manifest.is_none());
    assert_eq!(passes(&fourth.report, "B", PassKind::Offline), [true]);
    assert_eq!(passes(&fourth.report, "B", PassKind::Corridor), [true]);
    assert_eq!(passes(&fourth.report, "B", PassKind::Online), [true]);

    // A corridor entry whose checksum is right but whose windows are missing is not trusted
    // either: W0501, and the corridor is solved again (and its entry rewritten).
    let c = Cache::open(&cache).expect("cache opens");
    let entry = Cache::list(&cache)
        .expect("list")
        .into_iter()
        .find(|e| e.meta["kind"] == "corridor" && e.meta["vehicle"] == "A")
        .expect("A's corridor is cached");
    let islc::cache::CacheLookup::Hit(hit) = c.get(&entry.key).expect("get") else {
        panic!("the entry reads back");
    };
    c.put(&entry.key, &hit.values.view(), &serde_json::json!({"kind": "corridor", "vehicle": "A"}))
        .expect("put");
    let fifth = run(&hir, Some(&cache), None);
    assert_eq!(fifth.warnings.iter().filter(|d| d.code == Code::W0501).count(), 1, "{:?}", fifth.warnings);
    assert_eq!(passes(&fifth.report, "A", PassKind::Corridor), [false]);
    assert_eq!(passes(&fifth.report, "B", PassKind::Corridor), [true]);
    assert_eq!(passes(&run(&hir, Some(&cache), None).report, "A", PassKind::Corridor), [true]);
}

#[test]
fn t_intersection_on_a_coarse_grid_and_priority_changes_reuse_the_cache() {
    let hir = load("t_intersection.isl", Some(T_GRID));
    let tmp = tempfile::tempdir().expect("tmp");
    let cache = tmp.path().join("cache");
    let o = run(&hir, Some(&cache), None);
    let r = &o.report;
    let names: Vec<&str> = r.vehicles.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["V1", "V2", "V3"]);
    assert_eq!(r.run.grid.iter().map(|a| a.count).collect::<Vec<_>>(), [11, 11, 11, 5, 5]);
    assert_eq!(r.run.times.samples, 51);
    assert_eq!(r.run.scheme.space, "weno3");
    let v1 = &r.vehicles[0];
    assert!(v1.feasible, "V1 alone in the scene can make its left turn: {v1:?}");
    assert_eq!((v1.t_a, v1.t_b), (None, None));
    for v in &r.vehicles {
        assert_eq!(passes(r, &v.name, PassKind::Offline), [false]);
        if let (Some(a), Some(b)) = (v.t_a, v.t_b) {
            assert!(a < b && b <= 10.0 + 1e-9);
            assert_eq!(passes(r, &v.name, PassKind::Online), [false]);
        }
        if v.feasible {
            assert!(v.departure.is_some() && v.entry_fraction > 0.0);
        }
    }
    assert_eq!(r.exit_code, if r.all_feasible() { 0 } else { 3 });

    // Another priority order changes danger sets, not offline tubes: all three are reused.
    let swapped = load_edited("t_intersection.isl", Some(T_GRID), |t| {
        assert!(t.contains("priority V1 > V2 > V3;"));
        t.replace("priority V1 > V2 > V3;", "priority V2 > V1 > V3;")
    });
    let s = run(&swapped, Some(&cache), None);
    assert_eq!(s.report.vehicles[0].name, "V2");
    for v in ["V1", "V2", "V3"] {
        assert_eq!(passes(&s.report, v, PassKind::Offline), [true], "{v}");
    }
    // V2 now goes first: no online pass; V1 must avoid V2.
    assert_eq!(passes(&s.report, "V2", PassKind::Online), Vec::<bool>::new());
    // Corridors depend on the order: none is reused (a feasible vehicle's is solved; an
    // infeasible one may have none), and neither is an online segment (their danger sets come
    // from other corridors now).
    for v in &s.report.vehicles {
        let corridor = passes(&s.report, &v.name, PassKind::Corridor);
        if v.feasible {
            assert_eq!(corridor, [false], "{}", v.name);
        } else {
            assert!(!corridor.contains(&true), "{}", v.name);
        }
        assert!(!passes(&s.report, &v.name, PassKind::Online).contains(&true), "{}", v.name);
    }

    // A change to the lowest vehicle alone: V1's and V2's corridors come from the cache (the
    // chain above V3 is unchanged), V3's is solved again, and V3's danger set is the same.
    let later = load_edited("t_intersection.isl", Some(T_GRID), |t| {
        let from = "    entry entry1 depart within 2.2 s of earliest (min 5 samples);";
        assert!(t.contains(from));
        t.replace(from, "    entry entry1 depart within 1.6 s of earliest (min 5 samples);")
    });
    let l = run(&later, Some(&cache), None);
    for v in ["V1", "V2", "V3"] {
        assert_eq!(passes(&l.report, v, PassKind::Offline), [true], "{v}");
    }
    assert_eq!(passes(&l.report, "V1", PassKind::Corridor), [true]);
    assert_eq!(passes(&l.report, "V2", PassKind::Corridor), [true]);
    // V3's corridor is solved again when it has one (on this grid V3 may be blocked).
    assert!(!passes(&l.report, "V3", PassKind::Corridor).contains(&true));
    assert_eq!(
        passes(&l.report, "V3", PassKind::Corridor).is_empty(),
        passes(r, "V3", PassKind::Corridor).is_empty() && !l.report.vehicles[2].feasible
    );
    // V3's online segment reads V1's and V2's corridors and its own offline tube, not its
    // departure window: it is read from the cache, as V2's is.
    for (v, first) in [("V2", &r.vehicles[1]), ("V3", &r.vehicles[2])] {
        let expected: Vec<bool> = first.t_b.map(|_| true).into_iter().collect();
        assert_eq!(passes(&l.report, v, PassKind::Online), expected, "{v}");
    }
    for (a, b) in r.vehicles.iter().zip(&l.report.vehicles).take(2) {
        assert_eq!(
            (a.t_a, a.t_b, a.departure, a.arrival),
            (b.t_a, b.t_b, b.departure, b.arrival),
            "{}",
            a.name
        );
    }
    assert_eq!((r.vehicles[2].t_a, r.vehicles[2].t_b), (l.report.vehicles[2].t_a, l.report.vehicles[2].t_b));
}

#[test]
fn dubins_merge_with_a_bounded_goal_runs() {
    let hir = load("dubins_merge.isl", Some("x=21,y=21,theta=15"));
    let o = run(&hir, None, None);
    let r = &o.report;
    assert_eq!(r.vehicles.len(), 3);
    assert!(r.vehicles[0].feasible, "M departs on the main road with no one ahead: {:?}", r.vehicles[0]);
    for v in &r.vehicles {
        assert!(!v.passes.is_empty());
        assert!(v.passes.iter().all(|p| p.seconds >= 0.0 && !p.cached));
    }
}

fn islc(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_islc")).args(args).output().expect("islc runs");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn command_line_verify_and_plot() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (out, cache) = (tmp.path().join("out"), tmp.path().join("cache"));
    let file = example("crossing_2d.isl");
    let args = |extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["verify", file.to_str().expect("utf-8"), "--out"]
            .iter()
            .map(|s| s.to_string())
            .chain([out.display().to_string(), "--cache".into(), cache.display().to_string()])
            .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let a = args(&["--format", "json", "--quiet", "--grid", "x=31,y=31", "--threads", "1"]);
    let (code, stdout, stderr) = islc(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let report: Report = serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout} {stderr}"));
    assert_eq!(code, report.exit_code);
    assert!(report.run.grid_overridden && report.run.threads == 1);
    assert_eq!(report.run.grid[0].count, 31);
    assert!(!stderr.contains("samples"), "--quiet prints no progress: {stderr}");
    let back = results::read_report(&out).expect("report.json");
    assert_eq!(
        back.vehicles.iter().map(|v| v.feasible).collect::<Vec<_>>(),
        report.vehicles.iter().map(|v| v.feasible).collect::<Vec<_>>()
    );
    // Human summary, second run from the cache.
    let a = args(&["--grid", "x=31,y=31"]);
    let (code2, stdout, _) = islc(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code2, code);
    assert!(stdout.contains("(cached)") && stdout.contains("vehicle"), "{stdout}");
    let (code, stdout, stderr) = islc(&["plot", out.to_str().expect("utf-8")]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("all_vehicles.png"));
    // The cache holds both vehicles' offline tubes and corridors; `islc cache clear` empties it.
    let c = cache.to_str().expect("utf-8");
    let (code, stdout, stderr) = islc(&["cache", "--cache", c, "--format", "json"]);
    assert_eq!(code, 0, "{stderr}");
    let doc: serde_json::Value = serde_json::from_str(&stdout).expect("json listing");
    let mut kinds: Vec<String> = doc["entries"]
        .as_array()
        .expect("entries")
        .iter()
        .map(|e| {
            format!(
                "{} {}",
                e["meta"]["vehicle"].as_str().unwrap_or("?"),
                e["meta"]["kind"].as_str().unwrap_or("offline")
            )
        })
        .collect();
    kinds.sort();
    assert_eq!(
        kinds,
        [
            "A corridor",
            "A corridor-cells",
            "A offline",
            "B corridor",
            "B corridor-cells",
            "B offline",
            "B online"
        ],
        "{stdout}"
    );
    let (code, stdout, _) = islc(&["cache", "list", "--cache", c]);
    assert_eq!(code, 0);
    assert!(stdout.contains("7 entries") && stdout.contains("corridor"), "{stdout}");
    let (code, stdout, _) = islc(&["cache", "clear", "--cache", c]);
    assert_eq!(code, 0);
    assert!(stdout.starts_with("removed 7 files"), "{stdout}");
    let (_, stdout, _) = islc(&["cache", "--cache", c]);
    assert!(stdout.contains("0 entries"), "{stdout}");
    // Usage errors: exit 2.
    let (code, _, stderr) = islc(&["verify", "no/such/file.isl"]);
    assert_eq!(code, 2, "{stderr}");
    let a = args(&["--grid", "q=3"]);
    let (code, _, stderr) = islc(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, 2);
    assert!(stderr.contains("no grid axis `q`"), "{stderr}");
    // Errors in the file: exit 1.
    let bad = tmp.path().join("bad.isl");
    std::fs::write(&bad, "vehicle V1: nothing {}").expect("write");
    let (code, _, _) = islc(&["verify", bad.to_str().expect("utf-8"), "--no-cache", "--quiet"]);
    assert_eq!(code, 1);
}

/// The executor solves forward corridor tubes in chunks, each seeded with the last value of the
/// one before; that must be exactly the one-piece solve (the reach-avoid recurrence is Markov in
/// the value function, and every output interval is stepped on its own).
#[test]
fn chunked_reach_avoid_solves_equal_the_one_piece_solve() {
    use islc::hj::{Dynamics, Grid, Problem, SolverSettings, TimeField, solve, surface};
    use islc::model::{SetExpr, TimeSpec};
    let hir = load("crossing_2d.isl", Some("x=25,y=25"));
    let def = &hir.models[0];
    let grid = Grid::new(&def.grid).expect("grid");
    let dy = Dynamics::<f32>::new(&def.model, &grid).expect("dynamics");
    let settings = SolverSettings::with_accuracy(Accuracy::High);
    let ball = SetExpr::Ball { axes: vec![0, 1], center: vec![0.5, 0.0], radius: 0.4 };
    let road = SetExpr::Interval { axis: 1, lo: -0.6, hi: 0.6 };
    let l = surface::evaluate::<f32>(&ball, &grid).expect("target");
    let g = surface::evaluate::<f32>(&road, &grid).expect("constraint");
    // A target that moves with the sample, as a released departure set does.
    let shift = |k: usize, out: &mut [f32]| {
        for (o, &v) in out.iter_mut().zip(l.iter()) {
            *o = v + 0.05 * k as f32;
        }
    };
    let whole_field = |s: usize, out: &mut [f32]| shift(s, out);
    let times = |n: usize| TimeSpec { horizon: (n - 1) as f64 * 0.2, step: 0.2 };
    let whole = solve(
        &grid,
        &dy,
        &settings,
        &times(11),
        &Problem::ReachAvoid {
            target: TimeField::PerSample(&whole_field),
            constraint: TimeField::Constant(g.view()),
            terminal: None,
        },
        &mut |_| {},
    )
    .expect("solves");
    // Samples 5..=10 first, then 0..=5 seeded with the value at sample 5.
    let late = |s: usize, out: &mut [f32]| shift(s + 5, out);
    let second = solve(
        &grid,
        &dy,
        &settings,
        &times(6),
        &Problem::ReachAvoid {
            target: TimeField::PerSample(&late),
            constraint: TimeField::Constant(g.view()),
            terminal: None,
        },
        &mut |_| {},
    )
    .expect("solves");
    let seed = second.values.index_axis(Axis(0), 0).to_owned();
    let first = solve(
        &grid,
        &dy,
        &settings,
        &times(6),
        &Problem::ReachAvoid {
            target: TimeField::PerSample(&whole_field),
            constraint: TimeField::Constant(g.view()),
            terminal: Some(seed.view()),
        },
        &mut |_| {},
    )
    .expect("solves");
    for k in 0..=10 {
        let part = if k <= 5 {
            first.values.index_axis(Axis(0), k)
        } else {
            second.values.index_axis(Axis(0), k - 5)
        };
        assert_eq!(part, whole.values.index_axis(Axis(0), k), "sample {k}");
    }
}

/// Without a terminal, progress is plain lines: each pass's with its ETA, and after each
/// vehicle but the last the run's as a whole, with what is left at its pace.
#[test]
fn progress_lines_give_an_overall_eta_after_each_vehicle_but_the_last() {
    let tmp = tempfile::tempdir().expect("tmp");
    let file = example("crossing_2d.isl");
    let out = tmp.path().join("out");
    let (code, _, stderr) = islc(&[
        "verify",
        file.to_str().expect("utf-8"),
        "--no-cache",
        "--out",
        out.to_str().expect("utf-8"),
        "--grid",
        "x=21,y=21",
    ]);
    assert!(code == 0 || code == 3, "a verdict, feasible or not: {stderr}");
    let overall: Vec<&str> = stderr.lines().filter(|l| l.starts_with("overall: ")).collect();
    assert_eq!(overall.len(), 1, "one line for A, none after B (the summary follows):\n{stderr}");
    assert!(
        overall[0].starts_with("overall: A done (1/2 vehicles), ") && overall[0].ends_with(" s left"),
        "{}",
        overall[0]
    );
}
