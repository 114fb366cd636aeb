//! The verify/plot building blocks used together through the public API, the way the
//! `islc verify` executor uses them: offline tube looked up in the cache (miss, compute, put;
//! then hit), a corrupt entry detected and recomputed, results written on a 5-D
//! (x, y, θ, δ, v) grid like the reference scenario's, read back, summarised and plotted.

use std::path::Path;
use std::time::Instant;

use islc::cache::{Cache, CacheLookup, corrupt_entry_warning};
use islc::diagnostic::Code;
use islc::plot::plot_dir;
use islc::results::{
    self, AxisInfo, BoxKind, CacheInfo, PassKind, PassReport, RegionKind, Report, ResultsWriter, RunInfo,
    SchemeInfo, TimeInfo, TubeKind, VehicleReport,
};
use islc::verify::progress::{Progress, ProgressMode};
use ndarray::{Array, Array2, ArrayD, IxDyn};

fn axis(name: &str, unit: &str, lo: f64, hi: f64, count: usize, periodic: bool) -> AxisInfo {
    AxisInfo { name: name.into(), unit: unit.into(), bounds: [lo, hi], count, periodic }
}

fn grid() -> Vec<AxisInfo> {
    use std::f64::consts::PI;
    vec![
        axis("x", "m", -1.2, 1.2, 25, false),
        axis("y", "m", -1.2, 1.2, 25, false),
        axis("theta", "rad", -PI, PI, 6, true),
        axis("delta", "rad", -PI / 5.0, PI / 5.0, 3, false),
        axis("v", "m/s", 0.0, 1.0, 4, false),
    ]
}

const TIMES: usize = 6;

/// A stand-in for the runtime: a ball in (x, y) around a centre moving with time, shifted by
/// heading, steering and speed so the projection is a min over several slices. Reports each
/// finished sample to `progress`.
fn fake_solve(
    g: &[AxisInfo],
    centre: impl Fn(f64) -> (f64, f64),
    progress: &mut dyn FnMut(usize, usize),
) -> ArrayD<f32> {
    let mut shape = vec![TIMES];
    shape.extend(g.iter().map(|a| a.count));
    let tube = Array::from_shape_fn(IxDyn(&shape), |ix| {
        let t = ix[0] as f64 / (TIMES - 1) as f64;
        let (cx, cy) = centre(t);
        let (x, y) = (g[0].coord(ix[1]), g[1].coord(ix[2]));
        let extra = 0.05 * (ix[3] + ix[4] + ix[5]) as f64;
        (((x - cx).powi(2) + (y - cy).powi(2)).sqrt() - 0.3 + extra) as f32
    });
    for k in 1..=TIMES {
        progress(k, TIMES);
    }
    tube
}

fn run_info(cache: &Path) -> RunInfo {
    RunInfo {
        input: "examples/t_intersection.isl".into(),
        grid: grid(),
        grid_overridden: true,
        times: TimeInfo { horizon: 1.0, step: 0.2, samples: TIMES },
        scheme: SchemeInfo {
            space: "weno3".into(),
            time: "tvd-rk3".into(),
            dissipation: "global-lax-friedrichs".into(),
            cfl: 0.75,
            precision: "f32".into(),
            accuracy_asked: None,
        },
        threads: 1,
        cache: CacheInfo { enabled: true, dir: Some(cache.display().to_string()), remote: None },
    }
}

/// One "verify" run; returns whether the offline pass came from the cache.
fn verify_once(cache: &Cache, out: &Path) -> (Report, bool) {
    let started = Instant::now();
    let g = grid();
    let key = "5e1f00d0c0ffee";
    let progress = Progress::with_sink(ProgressMode::Lines, Box::new(std::io::sink()));
    let t0 = Instant::now();
    let (offline, cached) = match cache.get(key).unwrap() {
        CacheLookup::Hit(hit) => {
            assert_eq!(hit.meta["model"], "bicycle");
            (hit.values, true)
        }
        miss_or_corrupt => {
            if let CacheLookup::Corrupt(reason) = &miss_or_corrupt {
                let w = corrupt_entry_warning(&cache.entry_path(key).unwrap(), reason);
                assert_eq!(w.code, Code::W0501);
            }
            let mut pass = progress.pass("V1", PassKind::Offline, TIMES);
            let tube = fake_solve(&g, |t| (0.9 - 1.6 * t, 0.8), &mut pass.callback());
            pass.finish();
            cache.put(key, &tube.view(), &serde_json::json!({"model": "bicycle"})).unwrap();
            (tube, false)
        }
    };
    let offline_s = t0.elapsed().as_secs_f64();

    let times: Vec<f64> = (0..TIMES).map(|k| k as f64 * 0.2).collect();
    let mut w = ResultsWriter::create(out, g.clone(), [0, 1], times, vec!["V1".into(), "V2".into()]).unwrap();
    w.write_tube("V1", TubeKind::Satisfaction, &offline.view()).unwrap();
    w.write_tube("V1", TubeKind::Corridor, &offline.view()).unwrap();
    let danger = results::project_tube_xy(&offline.view(), [0, 1]).mapv(|v| v - 0.1);
    let mut noop = |_: usize, _: usize| {};
    let v2 = fake_solve(&g, |t| (0.25, -0.9 + 1.5 * t), &mut noop);
    w.write_tube("V2", TubeKind::Satisfaction, &v2.view()).unwrap();
    w.write_xy_tube("V2", TubeKind::Danger, &danger.view()).unwrap();
    let road = Array2::from_shape_fn((25, 25), |(i, j)| {
        let (x, y) = (g[0].coord(i), g[1].coord(j));
        ((0.2 - y).max(y - 1.1)).min((x.abs() - 0.5).max(y - 0.5)) as f32
    });
    w.write_region(None, RegionKind::Road, &road.view()).unwrap();
    w.add_box("V1", BoxKind::Entry, vec![[0.7, 0.6], [1.1, 0.6], [1.1, 1.0], [0.7, 1.0]]).unwrap();
    w.add_box("V2", BoxKind::Exit, vec![[-1.0, 0.7], [-0.7, 0.7], [-0.7, 1.0], [-1.0, 1.0]]).unwrap();

    let vehicles = vec![
        VehicleReport {
            name: "V1".into(),
            feasible: true,
            entry_fraction: 1.0,
            entry_fractions: vec![],
            t_a: None,
            t_b: None,
            departure: None,
            arrival: None,
            passes: vec![PassReport { kind: PassKind::Offline, seconds: offline_s, cached }],
            admitted: true,
            verified_without: vec![],
            margins: None,
            reason: None,
        },
        VehicleReport {
            name: "V2".into(),
            feasible: false,
            entry_fraction: 0.0,
            entry_fractions: vec![],
            t_a: Some(0.2),
            t_b: Some(0.8),
            departure: Some([0.0, 0.8]),
            arrival: None,
            passes: vec![PassReport { kind: PassKind::Online, seconds: 0.01, cached: false }],
            admitted: false,
            verified_without: vec![],
            margins: None,
            reason: None,
        },
    ];
    let report = Report::new(run_info(cache.dir()), vehicles, started.elapsed().as_secs_f64(), vec![]);
    w.finish(&report).unwrap();
    (report, cached)
}

#[test]
fn verify_like_runs_cache_write_read_and_plot() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = Cache::open(tmp.path().join("cache")).unwrap();
    let out = tmp.path().join("results");

    let (first, cached) = verify_once(&cache, &out);
    assert!(!cached, "first run computes the offline tube");
    assert_eq!(first.exit_code, results::EXIT_INFEASIBLE);
    let (_, cached) = verify_once(&cache, &out);
    assert!(cached, "second run reuses it");

    // A damaged entry is detected, recomputed and rewritten.
    let entry = cache.entry_path("5e1f00d0c0ffee").unwrap();
    let mut bytes = std::fs::read(&entry).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&entry, &bytes).unwrap();
    let (_, cached) = verify_once(&cache, &out);
    assert!(!cached, "a corrupt entry is never trusted");
    assert!(matches!(cache.get("5e1f00d0c0ffee").unwrap(), CacheLookup::Hit(_)));

    // Readers see what was written.
    let report = results::read_report(&out).unwrap();
    assert_eq!(report.vehicles.len(), 2);
    assert_eq!(report.vehicles[1].t_b, Some(0.8));
    let manifest = results::read_manifest(&out).unwrap();
    assert_eq!(manifest.tube_shape(), vec![TIMES, 25, 25, 6, 3, 4]);
    let sat = manifest.load_tube(&out, manifest.tube("V1", TubeKind::Satisfaction).unwrap()).unwrap();
    assert_eq!(sat.shape(), &[TIMES, 25, 25, 6, 3, 4]);
    let summary = results::human_summary(&report);
    assert!(summary.contains("V2") && summary.contains("NO") && summary.contains("exit code 3"), "{summary}");

    // And the plotter renders it.
    let files = plot_dir(&out, Some(&tmp.path().join("png"))).unwrap();
    assert_eq!(files.len(), 3);
    for f in &files {
        let len = std::fs::metadata(f).unwrap().len();
        assert!(len > 20_000, "{}: {len} bytes", f.display());
    }
}

/// Throughput of the cache at the reference grid's size (51 × 31 × 31 × 31 × 7 × 11 f32,
/// 468 MB). Run with `cargo test --test verify_results -- --ignored --nocapture`.
#[test]
#[ignore]
fn cache_throughput_at_reference_size() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = Cache::open(tmp.path()).unwrap();
    let tube = Array::from_shape_fn(IxDyn(&[51, 31, 31, 31, 7, 11]), |ix| (ix[1] as f32) - (ix[2] as f32));
    let t = Instant::now();
    cache.put("abc", &tube.view(), &serde_json::json!({})).unwrap();
    let put = t.elapsed();
    let t = Instant::now();
    let CacheLookup::Hit(hit) = cache.get("abc").unwrap() else { panic!("expected a hit") };
    let get = t.elapsed();
    assert_eq!(hit.values.shape(), tube.shape());
    let t = Instant::now();
    let xy = results::project_tube_xy(&tube.view(), [0, 1]);
    let proj = t.elapsed();
    assert_eq!(xy.shape(), &[51, 31, 31]);
    println!("put {put:?}, get {get:?}, x-y projection {proj:?} for {} MB", tube.len() * 4 / 1_000_000);
}

/// numpy loads the saved tubes directly, with the manifest's shape and dtype. Runs where a
/// `python3` with numpy exists (`python3` on PATH, then `/usr/bin/python3`); elsewhere it says
/// so on stderr and checks nothing more than the Rust-side round trip above.
#[test]
fn numpy_loads_the_tubes() {
    let Some(python) = ["python3", "/usr/bin/python3"].into_iter().find(|p| {
        std::process::Command::new(p).args(["-c", "import numpy"]).output().is_ok_and(|o| o.status.success())
    }) else {
        eprintln!("numpy_loads_the_tubes: no python3 with numpy here; skipped");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let cache = Cache::open(tmp.path().join("cache")).unwrap();
    let out = tmp.path().join("results");
    verify_once(&cache, &out);
    let manifest = results::read_manifest(&out).unwrap();
    let script = r#"
import json, sys, numpy as np
d = sys.argv[1]
m = json.load(open(d + "/manifest.json"))
for t in m["tubes"]:
    a = np.load(d + "/" + t["file"])
    assert a.dtype == np.float32, (t["file"], a.dtype)
    assert list(a.shape) == t["shape"], (t["file"], a.shape, t["shape"])
    assert a.dtype.str == t["dtype"], (a.dtype.str, t["dtype"])
    print(t["file"], repr(float(a.astype(np.float64).sum())), repr(float(a.flat[12345 % a.size])))
"#;
    let o = std::process::Command::new(python).args(["-c", script]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8(o.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), manifest.tubes.len());
    for (line, entry) in lines.iter().zip(&manifest.tubes) {
        let a = manifest.load_tube(&out, entry).unwrap();
        let sum: f64 = a.iter().map(|&v| f64::from(v)).sum();
        let probe = f64::from(a.iter().nth(12345 % a.len()).copied().unwrap());
        let fields: Vec<&str> = line.split(' ').collect();
        assert_eq!(fields[0], entry.file);
        let py_sum: f64 = fields[1].parse().unwrap();
        assert!((py_sum - sum).abs() <= 1e-6 * sum.abs().max(1.0), "{line} vs {sum}");
        assert_eq!(fields[2].parse::<f64>().unwrap(), probe, "{line}");
    }
}
