//! Results do not depend on how a run was scheduled (issue 14, "what held, keep it so"): two
//! verifies running at the same time on one cache, and one thread against two, give
//! bit-identical tubes and identical verdicts. On `examples/crossing_2d.isl` (41 × 41, 26
//! samples: a fraction of a second per run).

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/crossing_2d.isl")
}

/// Start `islc verify` on the crossing example; JSON summary on stdout.
fn start(out: &Path, cache: Option<&Path>, threads: usize) -> Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_islc"));
    c.arg("verify").arg(example()).arg("--out").arg(out);
    match cache {
        Some(dir) => c.arg("--cache").arg(dir),
        None => c.arg("--no-cache"),
    };
    c.args(["--threads", &threads.to_string(), "--quiet", "--format", "json"]);
    c.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("islc runs")
}

/// The run's verdicts: every vehicle's report entry without pass timings and cache flags.
fn finish(child: Child) -> Value {
    let o = child.wait_with_output().expect("islc finishes");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let mut report: Value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("{e}: {stdout}\n{}", String::from_utf8_lossy(&o.stderr)));
    assert_eq!(o.status.code(), report["exit_code"].as_i64().map(|c| c as i32));
    let mut vehicles = report["vehicles"].take();
    for v in vehicles.as_array_mut().expect("vehicles") {
        for p in v["passes"].as_array_mut().expect("passes") {
            let obj = p.as_object_mut().expect("pass");
            obj.remove("seconds");
            obj.remove("cached");
        }
    }
    vehicles
}

/// Every `.npy` file of a results directory, by name, with its bytes.
fn tubes(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir).expect("results directory") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "npy") {
            let name = p.file_name().expect("name").to_string_lossy().into_owned();
            out.insert(name, std::fs::read(&p).expect("readable"));
        }
    }
    assert!(out.len() >= 8, "tubes of both vehicles: {:?}", out.keys().collect::<Vec<_>>());
    out
}

fn assert_same(a: &BTreeMap<String, Vec<u8>>, b: &BTreeMap<String, Vec<u8>>) {
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (name, bytes) in a {
        assert!(bytes == &b[name], "{name} differs between the runs");
    }
}

#[test]
fn concurrent_verifies_on_one_cache_give_identical_results() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cache = tmp.path().join("cache");
    let (out_a, out_b) = (tmp.path().join("a"), tmp.path().join("b"));
    // Three start on an empty cache: each solves and writes the same entries, racing.
    let out_d = tmp.path().join("d");
    let runs =
        [start(&out_a, Some(&cache), 1), start(&out_b, Some(&cache), 2), start(&out_d, Some(&cache), 1)];
    let [va, vb, vd] = runs.map(finish);
    assert_eq!(va, vb, "verdicts differ");
    assert_eq!(va, vd, "verdicts differ");
    assert_same(&tubes(&out_a), &tubes(&out_b));
    assert_same(&tubes(&out_a), &tubes(&out_d));
    // A third run reads what the two left in the cache and agrees with both.
    let out_c = tmp.path().join("c");
    let vc = finish(start(&out_c, Some(&cache), 1));
    assert_eq!(va, vc, "a run from the shared cache gives other verdicts");
    assert_same(&tubes(&out_a), &tubes(&out_c));
}

#[test]
fn one_and_two_threads_give_identical_results() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (out_1, out_2) = (tmp.path().join("t1"), tmp.path().join("t2"));
    let v1 = finish(start(&out_1, None, 1));
    let v2 = finish(start(&out_2, None, 2));
    assert_eq!(v1, v2, "verdicts differ");
    assert!(v1.as_array().is_some_and(|vs| vs.len() == 2));
    assert_same(&tubes(&out_1), &tubes(&out_2));
}
