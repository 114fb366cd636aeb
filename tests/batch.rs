//! `islc verify FILE... --shard I/N` and `islc merge-summaries` end to end: a generated rule
//! library (variants of `examples/crossing_2d.isl` with other priorities, departure windows and
//! speeds) verified in shards with a cache each, as separate CI runners would; the merged
//! summary has every file once with the verdicts of the unsharded batch, and the shards
//! together solve each distinct offline tube once.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn islc(args: &[&str], envs: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_islc"));
    c.args(args)
        .env_remove("ISLC_SHARD")
        .env_remove("JOB_COMPLETION_INDEX")
        .env_remove("SLURM_ARRAY_TASK_ID");
    c.env_remove("CI_NODE_INDEX").env_remove("BUILDKITE_PARALLEL_JOB");
    for (k, v) in envs {
        c.env(k, v);
    }
    c.output().expect("islc runs")
}

/// Eight variants: priority A > B or B > A, B's departure window, and two speeds (which change
/// the offline tubes; priorities and windows change only the corridors).
fn library(dir: &Path) -> Vec<PathBuf> {
    let base =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/crossing_2d.isl"))
            .expect("example exists");
    let mut files = Vec::new();
    for (speed, s) in [("1.5", "fast"), ("1.2", "slow")] {
        for (order, o) in [("A > B", "ab"), ("B > A", "ba")] {
            for (window, w) in [("3 s", "w3"), ("2 s", "w2")] {
                let text = base
                    .replace("priority A > B;", &format!("priority {order};"))
                    .replace("depart in [0 s, 3 s]", &format!("depart in [0 s, {window}]"))
                    .replace("max_speed = 1.5 m/s", &format!("max_speed = {speed} m/s"));
                let spec = if order == "B > A" {
                    // The lower vehicle avoids the higher one's corridor.
                    text.replace(
                        "spec eventually exit_a and always horizontal;",
                        "spec eventually exit_a and always horizontal and always not conflict(higher);",
                    )
                    .replace(
                        "spec ◇ exit_b ∧ □ vertical ∧ □ ¬conflict(higher);",
                        "spec ◇ exit_b ∧ □ vertical;",
                    )
                } else {
                    text
                };
                let path = dir.join(format!("crossing_{s}_{o}_{w}.isl"));
                std::fs::write(&path, spec).expect("write variant");
                files.push(path);
            }
        }
    }
    files
}

fn json(out: &Output) -> Value {
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("summary is JSON ({e}): {}", String::from_utf8_lossy(&out.stderr)))
}

/// Offline tubes solved (not read from a cache) over every file of a summary.
fn offline_solves(summary: &Value) -> usize {
    summary["files"]
        .as_array()
        .expect("files")
        .iter()
        .flat_map(|f| f["report"]["vehicles"].as_array().cloned().unwrap_or_default())
        .flat_map(|v| v["passes"].as_array().cloned().unwrap_or_default())
        .filter(|p| p["kind"] == "offline" && p["cached"] == false)
        .count()
}

fn verdicts(summary: &Value) -> Vec<(String, i64)> {
    summary["files"]
        .as_array()
        .expect("files")
        .iter()
        .map(|f| (f["input"].as_str().expect("input").to_string(), f["exit_code"].as_i64().expect("code")))
        .collect()
}

#[test]
fn shards_with_their_own_caches_solve_each_tube_once_and_merge_to_the_whole_batch() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let lib = tmp.path().join("lib");
    std::fs::create_dir(&lib).expect("mkdir");
    let files = library(&lib);
    for f in &files {
        let o = islc(&["check", &f.display().to_string()], &[]);
        assert!(o.status.success(), "{} checks: {}", f.display(), String::from_utf8_lossy(&o.stderr));
    }
    let pattern = format!("{}/*.isl", lib.display());

    // The whole batch on one cache: each distinct offline tube solved once.
    let whole_out = tmp.path().join("whole");
    let whole_cache = tmp.path().join("whole-cache");
    let o = islc(
        &[
            "verify",
            &pattern,
            "--out",
            &whole_out.display().to_string(),
            "--cache",
            &whole_cache.display().to_string(),
            "--format",
            "json",
            "--quiet",
        ],
        &[],
    );
    let whole = json(&o);
    assert_eq!(whole["files"].as_array().unwrap().len(), 8);
    assert_eq!(o.status.code().unwrap() as i64, whole["exit_code"].as_i64().unwrap());
    let distinct = offline_solves(&whole);
    assert!(distinct > 0 && distinct < 8 * 2, "files share tubes: {distinct} solves for 8 files");
    for f in &files {
        let stem = f.file_stem().unwrap().to_string_lossy().to_string();
        assert!(whole_out.join(&stem).join("report.json").is_file(), "{stem}'s results directory");
    }

    // Three shards, each with its own cache (three runners), in any order.
    let mut parts = Vec::new();
    let mut solves = 0;
    for i in [3, 1, 2] {
        let out = tmp.path().join("sharded");
        let cache = tmp.path().join(format!("cache-{i}"));
        let summary = tmp.path().join(format!("shard-{i}.json"));
        let o = islc(
            &[
                "verify",
                &pattern,
                "--shard",
                &format!("{i}/3"),
                "--out",
                &out.display().to_string(),
                "--cache",
                &cache.display().to_string(),
                "--format",
                "json",
                "--quiet",
            ],
            &[],
        );
        let s = json(&o);
        assert_eq!(s["shard"]["index"], i);
        assert_eq!(o.status.code().unwrap() as i64, s["exit_code"].as_i64().unwrap());
        solves += offline_solves(&s);
        std::fs::write(&summary, &o.stdout).expect("write summary");
        parts.push(summary);
    }
    assert_eq!(solves, distinct, "the shards solve each distinct tube once, not once per file");

    // The merged summary is the whole batch's: every file once, the same exit codes.
    let args: Vec<String> = parts.iter().map(|p| p.display().to_string()).collect();
    let mut merge_args = vec!["merge-summaries"];
    merge_args.extend(args.iter().map(String::as_str));
    let o = islc(&merge_args, &[]);
    let merged = json(&o);
    assert_eq!(verdicts(&merged), verdicts(&whole));
    assert_eq!(merged["exit_code"], whole["exit_code"]);
    assert_eq!(o.status.code().unwrap() as i64, whole["exit_code"].as_i64().unwrap());

    // A lost shard is an error, not a pass.
    let o = islc(&["merge-summaries", &args[0], &args[1]], &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("missing shard(s)"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    // `--shard auto` reads the scheduler's index only when asked: Kubernetes' 0-based index is shard 1.
    let o = islc(
        &[
            "verify",
            &pattern,
            "--shard",
            "auto",
            "--out",
            &tmp.path().join("k8s").display().to_string(),
            "--cache",
            &whole_cache.display().to_string(),
            "--format",
            "json",
            "--quiet",
        ],
        &[("JOB_COMPLETION_INDEX", "0"), ("ISLC_SHARD_COUNT", "3")],
    );
    let k8s = json(&o);
    assert_eq!(k8s["shard"]["index"], 1);
    let first: Value = serde_json::from_slice(&std::fs::read(&parts[1]).unwrap()).unwrap();
    assert_eq!(verdicts(&k8s), verdicts(&first), "shard 1 is the same files however it is named");
    assert_eq!(offline_solves(&k8s), 0, "a warm cache solves nothing");
}

#[test]
fn batch_usage_errors_are_exit_2_before_any_solve() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/crossing_2d.isl");
    std::fs::copy(&example, a.join("x.isl")).unwrap();
    std::fs::copy(&example, b.join("x.isl")).unwrap();
    let out = tmp.path().join("out").display().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![a.join("x.isl").display().to_string(), b.join("x.isl").display().to_string()],
            "share the results directory",
        ),
        (vec![format!("{}/*.nothing", a.display())], "matches no file"),
        (vec![a.join("x.isl").display().to_string(), "--shard".into(), "3/2".into()], "invalid --shard"),
        (vec![a.join("x.isl").display().to_string(), "--shard".into(), "auto".into()], "no scheduler"),
    ];
    for (args, says) in cases {
        let mut all = vec!["verify".to_string()];
        all.extend(args);
        all.extend(["--out".to_string(), out.clone(), "--no-cache".into()]);
        let refs: Vec<&str> = all.iter().map(String::as_str).collect();
        let o = islc(&refs, &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{all:?}: {err}");
        assert!(err.contains(says), "{all:?} says `{says}`: {err}");
        assert!(!Path::new(&out).exists(), "nothing written before a usage error");
    }
    // A file with errors inside a batch is that file's exit 1; the others still run.
    std::fs::write(b.join("y.isl"), "vehicle A: nothing {}\n").unwrap();
    let o = islc(
        &[
            "verify",
            &a.join("x.isl").display().to_string(),
            &b.join("y.isl").display().to_string(),
            "--out",
            &out,
            "--no-cache",
            "--format",
            "json",
            "--quiet",
        ],
        &[],
    );
    let s = json(&o);
    assert_eq!(o.status.code(), Some(1));
    let codes: Vec<i64> =
        s["files"].as_array().unwrap().iter().map(|f| f["exit_code"].as_i64().unwrap()).collect();
    assert_eq!(codes, [0, 1]);
    assert!(s["files"][1].get("report").is_none());
}
