//! The front end's speed (issue 14): `check` of generated files with many vehicles, and the
//! language server's diagnostics latency after a `didChange`.
//!
//! ```text
//! cargo bench --bench frontend -- [--vehicles 1000,2000,4000] [--edits 200] [--runs 30]
//! ```
//! Prints, per vehicle count, the time of check + analysis (what `islc check` runs) with and
//! without `always not conflict(higher)` (one danger set per vehicle naming every higher one),
//! and for identical vehicles that share one offline tube (issue 31); the fastest and median
//! of `--runs` checks of `examples/t_intersection.isl` (its grid lints sample the dynamics) and
//! of `examples/crossing_2d.isl`; the median / 90th percentile / largest time from sending a
//! `didChange` of `examples/crossing_2d.isl` to receiving its `publishDiagnostics`, through the
//! server's real message loop on an in-memory connection; and the time from opening a document
//! with 20,000 errors to its (capped) `publishDiagnostics`.

/// As the `islc` binary: cache entries are mapped from the page cache (`islc::mapped`).
#[cfg(all(target_os = "linux", target_endian = "little"))]
#[global_allocator]
static ALLOCATOR: islc::mapped::Allocator = islc::mapped::Allocator;

#[path = "../tests/frontend_common/mod.rs"]
mod frontend_common;

use islc::check::{NoLoader, check_source};
use islc::source::SourceMap;
use lsp_server::{Connection, Message, Notification, Request, RequestId};
use serde_json::json;
use std::time::{Duration, Instant};

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1).cloned())
}

fn check_time(n: usize, conflict: bool) -> Duration {
    time_check_and_plan(frontend_common::many_vehicles(n, conflict), n)
}

/// Check and plan `src`, a file of `n` vehicles: the seconds it took.
fn time_check_and_plan(src: String, n: usize) -> Duration {
    let start = Instant::now();
    let mut map = SourceMap::new();
    let id = map.add("many.isl", src, false);
    let (hir, diags) = check_source(&mut map, id, &NoLoader);
    assert!(!diags.has_errors());
    let a = islc::opt::analyze(&hir.expect("checks"), "default").expect("default pipeline");
    assert_eq!(a.plan.vehicles.len(), n);
    start.elapsed()
}

/// `n` identical vehicles in one priority chain: one offline tube, shared by all of them.
fn shared_vehicles(n: usize) -> String {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(root.join("examples/crossing_2d.isl")).expect("example");
    let mut out = src[..src.find("priority A > B;").expect("priority line")].to_string();
    let names: Vec<String> = (0..n).map(|i| format!("V{i}")).collect();
    out.push_str(&format!("priority {};\n", names.join(" > ")));
    for name in &names {
        out.push_str(&format!(
            "vehicle {name}: single_integrator {{ entry entry_b depart in [0 s, 2 s]; \
             exit exit_b arrive within 1 s of earliest; spec ◇ exit_b ∧ □ vertical; }}\n"
        ));
    }
    out
}

fn check_shared_time(n: usize) -> Duration {
    time_check_and_plan(shared_vehicles(n), n)
}

/// One `islc check` of an example as the command line runs it (the file read, the standard
/// library, the grid lints, lowering, optimization and the plan), `runs` times: (fastest, median).
fn check_example(name: &str, runs: usize) -> (Duration, Duration) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join(name);
    let mut times: Vec<Duration> = (0..runs.max(1))
        .map(|_| {
            let start = Instant::now();
            let (_, diags) = islc::cli::check::check_file(&path).expect("reads");
            assert!(!diags.iter().any(|d| d.is_error()), "{name} checks");
            start.elapsed()
        })
        .collect();
    times.sort();
    (times[0], times[times.len() / 2])
}

/// A document with 20,000 errors (each an undefined name).
fn many_errors_text() -> String {
    std::iter::once("use std::models::bicycle5d;\n".to_string())
        .chain((0..20_000).map(|k| format!("set s{k} = v <= {k} s;\n")))
        .collect()
}

/// `islc check` of the 20,000-error document, as the command line reads it from disk.
fn check_many_errors() -> Duration {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("many.isl");
    std::fs::write(&path, many_errors_text()).expect("write");
    let start = Instant::now();
    let (_, diags) = islc::cli::check::check_file(&path).expect("reads");
    assert!(diags.iter().any(|d| d.is_error()), "the document has errors");
    start.elapsed()
}

/// From `didOpen` of a document with 20,000 errors to its `publishDiagnostics`.
fn lsp_many_errors() -> (Duration, usize) {
    let text = many_errors_text();
    let (server, client) = Connection::memory();
    let handle = std::thread::spawn(move || islc::lsp::serve(&server).map_err(|e| e.to_string()));
    let send = |m: Message| client.sender.send(m).expect("server alive");
    send(Message::Request(Request::new(
        RequestId::from(1),
        "initialize".into(),
        json!({"capabilities": {}}),
    )));
    while !matches!(client.receiver.recv(), Ok(Message::Response(_))) {}
    send(Message::Notification(Notification::new("initialized".into(), json!({}))));
    let start = Instant::now();
    send(Message::Notification(Notification::new(
        "textDocument/didOpen".into(),
        json!({"textDocument": {"uri": "file:///many.isl", "languageId": "isl", "version": 1, "text": text}}),
    )));
    let shown = loop {
        if let Ok(Message::Notification(n)) = client.receiver.recv()
            && n.method == "textDocument/publishDiagnostics"
        {
            break n.params["diagnostics"].as_array().map_or(0, Vec::len);
        }
    };
    let took = start.elapsed();
    send(Message::Request(Request::new(RequestId::from(2), "shutdown".into(), json!(null))));
    while !matches!(client.receiver.recv(), Ok(Message::Response(_))) {}
    send(Message::Notification(Notification::new("exit".into(), json!(null))));
    handle.join().expect("server thread").expect("clean exit");
    (took, shown)
}

fn lsp_latency(edits: usize) -> Vec<Duration> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("examples/crossing_2d.isl")).expect("example");
    let uri = format!("file://{}", root.join("examples/crossing_2d.isl").display());
    let (server, client) = Connection::memory();
    let handle = std::thread::spawn(move || islc::lsp::serve(&server).map_err(|e| e.to_string()));
    let send = |m: Message| client.sender.send(m).expect("server alive");
    let diagnostics = || loop {
        match client.receiver.recv().expect("server alive") {
            Message::Notification(n)
                if n.method == "textDocument/publishDiagnostics" && n.params["uri"] == uri.as_str() =>
            {
                return;
            }
            _ => {}
        }
    };
    send(Message::Request(Request::new(
        RequestId::from(1),
        "initialize".into(),
        json!({"capabilities": {}}),
    )));
    while !matches!(client.receiver.recv(), Ok(Message::Response(_))) {}
    send(Message::Notification(Notification::new("initialized".into(), json!({}))));
    send(Message::Notification(Notification::new(
        "textDocument/didOpen".into(),
        json!({"textDocument": {"uri": uri, "languageId": "isl", "version": 1, "text": text}}),
    )));
    diagnostics();
    // Edit the clearance back and forth (`0.1` ↔ `0.2`): a one-character ranged change.
    let line = text.lines().position(|l| l.starts_with("clearance")).expect("clearance line") as u32;
    let mut out = Vec::new();
    for k in 0..edits {
        let digit = if k % 2 == 0 { "2" } else { "1" };
        let change = json!({"range": {"start": {"line": line, "character": 12}, "end": {"line": line, "character": 13}}, "text": digit});
        let start = Instant::now();
        send(Message::Notification(Notification::new(
            "textDocument/didChange".into(),
            json!({"textDocument": {"uri": uri, "version": k + 2}, "contentChanges": [change]}),
        )));
        diagnostics();
        out.push(start.elapsed());
    }
    send(Message::Request(Request::new(RequestId::from(2), "shutdown".into(), json!(null))));
    while !matches!(client.receiver.recv(), Ok(Message::Response(_))) {}
    send(Message::Notification(Notification::new("exit".into(), json!(null))));
    handle.join().expect("server thread").expect("clean exit");
    out
}

fn main() {
    let counts: Vec<usize> = arg("--vehicles")
        .unwrap_or_else(|| "1000,2000,4000".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    for &n in &counts {
        let plain = check_time(n, false);
        println!("check {n:>6} vehicles: {:>8.3} s", plain.as_secs_f64());
    }
    for &n in &counts {
        let n = n / 4;
        let conflict = check_time(n, true);
        println!("check {n:>6} vehicles, each avoiding all higher: {:>8.3} s", conflict.as_secs_f64());
    }
    // Side by side, the fastest of three each: 4 times the vehicles should take about 4 times
    // as long (the quadratic build this guards against took 9 to 20 times).
    let shared: Vec<Duration> = [1500, 6000]
        .iter()
        .map(|&n| (0..3).map(|_| check_shared_time(n)).min().expect("three runs"))
        .collect();
    for (n, t) in [1500, 6000].iter().zip(&shared) {
        println!("check {n:>6} identical vehicles (one shared offline tube): {:>8.3} s", t.as_secs_f64());
    }
    println!("  ratio 6,000 / 1,500: {:.2} (linear: 4)", shared[1].as_secs_f64() / shared[0].as_secs_f64());
    let runs: usize = arg("--runs").and_then(|s| s.parse().ok()).unwrap_or(30);
    for example in ["t_intersection.isl", "crossing_2d.isl"] {
        let (fastest, median) = check_example(example, runs);
        println!(
            "check examples/{example} ({runs} runs): fastest {:.2} ms, median {:.2} ms",
            fastest.as_secs_f64() * 1e3,
            median.as_secs_f64() * 1e3
        );
    }
    // Side by side, the fastest of three each: the editor should publish as fast as the
    // command line checks the same document.
    let check = (0..3).map(|_| check_many_errors()).min().expect("three runs");
    let (took, shown) = (0..3).map(|_| lsp_many_errors()).min().expect("three runs");
    println!(
        "lsp didOpen -> publishDiagnostics (20,000 errors): {:.3} s, {shown} published; \
         check of the same document {:.3} s (ratio {:.2})",
        took.as_secs_f64(),
        check.as_secs_f64(),
        took.as_secs_f64() / check.as_secs_f64()
    );
    let edits: usize = arg("--edits").and_then(|s| s.parse().ok()).unwrap_or(200);
    let mut lat = lsp_latency(edits);
    lat.sort();
    let at = |q: f64| lat[((lat.len() - 1) as f64 * q).round() as usize];
    println!(
        "lsp didChange -> publishDiagnostics (crossing_2d, {edits} edits): median {:.2} ms, p90 {:.2} ms, max {:.2} ms",
        at(0.5).as_secs_f64() * 1e3,
        at(0.9).as_secs_f64() * 1e3,
        lat[lat.len() - 1].as_secs_f64() * 1e3
    );
}
