//! End to end: `islc verify examples/t_intersection.isl` twice on an empty cache (first run,
//! then the cache-hit run), with every pass's time, the cache reads and peak RSS.
//!
//! ```text
//! cargo bench --bench verify -- [--grid-scale F] [--threads N] [--islc PATH] [--keep DIR]
//! ```
//! `--islc` runs another islc binary the same way (e.g. a baseline build, for a side-by-side
//! ratio in one run); the default is the binary `cargo bench` just built. The cache and the
//! results go to a temporary directory (`--keep DIR` uses DIR and leaves it). Peak RSS comes
//! from `/usr/bin/time -f %M` when that exists.

/// As the `islc` binary: cache entries are mapped from the page cache (`islc::mapped`).
#[cfg(all(target_os = "linux", target_endian = "little"))]
#[global_allocator]
static ALLOCATOR: islc::mapped::Allocator = islc::mapped::Allocator;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

struct Run {
    wall: f64,
    report: Value,
    peak_rss_kib: Option<u64>,
}

fn run(islc: &Path, dir: &Path, extra: &[String]) -> Run {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/t_intersection.isl");
    let out = dir.join("out");
    let mut args: Vec<String> = vec![
        "verify".into(),
        file.to_string_lossy().into_owned(),
        "--quiet".into(),
        "--format".into(),
        "json".into(),
        "--cache".into(),
        dir.join("cache").to_string_lossy().into_owned(),
        "--out".into(),
        out.to_string_lossy().into_owned(),
    ];
    args.extend_from_slice(extra);
    let time = Path::new("/usr/bin/time");
    let rss_file = dir.join("rss.txt");
    let mut cmd = if time.exists() {
        let mut c = Command::new(time);
        c.arg("-f").arg("%M").arg("-o").arg(&rss_file).arg(islc);
        c
    } else {
        Command::new(islc)
    };
    let started = Instant::now();
    let output = cmd.args(&args).output().expect("run islc");
    let wall = started.elapsed().as_secs_f64();
    assert!(
        output.status.code().is_some_and(|c| c == 0 || c == 3),
        "islc failed: {}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    let report: Value = serde_json::from_slice(&output.stdout).expect("report JSON on stdout");
    let peak_rss_kib = std::fs::read_to_string(&rss_file).ok().and_then(|s| s.trim().parse().ok());
    Run { wall, report, peak_rss_kib }
}

fn print(label: &str, r: &Run) {
    let rss = r.peak_rss_kib.map_or("?".to_string(), |k| format!("{:.2} GiB", k as f64 / (1 << 20) as f64));
    println!(
        "{label}: wall {:.1} s (report total {:.1} s), peak RSS {rss}",
        r.wall,
        r.report["total_seconds"].as_f64().unwrap_or(f64::NAN)
    );
    let mut cached_s = 0.0;
    for v in r.report["vehicles"].as_array().into_iter().flatten() {
        let mut parts = Vec::new();
        for p in v["passes"].as_array().into_iter().flatten() {
            let s = p["seconds"].as_f64().unwrap_or(f64::NAN);
            let cached = p["cached"].as_bool().unwrap_or(false);
            if cached {
                cached_s += s;
            }
            parts.push(format!(
                "{} {s:.1} s{}",
                p["kind"].as_str().unwrap_or("?"),
                if cached { " (cached)" } else { "" }
            ));
        }
        println!(
            "  {}: {}, feasible {}, entry {:.3} %",
            v["name"].as_str().unwrap_or("?"),
            parts.join(", "),
            v["feasible"],
            100.0 * v["entry_fraction"].as_f64().unwrap_or(f64::NAN)
        );
    }
    println!("  cache reads (cached passes) {cached_s:.2} s");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let opt = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let islc = opt("--islc").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_islc")));
    let mut extra = Vec::new();
    for flag in ["--grid-scale", "--threads"] {
        if let Some(v) = opt(flag) {
            extra.extend([flag.to_string(), v]);
        }
    }
    let tmp = tempfile::tempdir().expect("temporary directory");
    let dir = opt("--keep").map(PathBuf::from).unwrap_or_else(|| tmp.path().to_path_buf());
    let _ = std::fs::remove_dir_all(dir.join("cache"));
    std::fs::create_dir_all(&dir).expect("bench directory");
    println!("islc {} {}", islc.display(), extra.join(" "));
    let first = run(&islc, &dir, &extra);
    print("first run (empty cache)", &first);
    let second = run(&islc, &dir, &extra);
    print("second run (cache hit)", &second);
    let verdicts = |r: &Run| -> Vec<(Value, Value)> {
        r.report["vehicles"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|v| (v["feasible"].clone(), v["entry_fraction"].clone()))
            .collect()
    };
    assert_eq!(verdicts(&first), verdicts(&second), "the cache-hit run changed a verdict");
}
