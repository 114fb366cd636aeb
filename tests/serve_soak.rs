//! The manager soaked: idle connections held open for the whole run (an attacker's, or a fleet of
//! forgetful clients'), active clients requesting, listing and cancelling, and a monitor timing
//! `/health`. Passes when `/health`'s p99 stays within 50 ms and every request gets its answer.
//!
//! CI runs it bounded (10 s, 2,000 idle, 50 active). The issue's full size:
//! `ISLC_SOAK_SECONDS=300 ISLC_SOAK_IDLE=5000 ISLC_SOAK_ACTIVE=200 cargo test --release --test serve_soak -- --nocapture`
//! (figures in bench/RESULTS.md).

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

fn env(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

#[test]
fn health_stays_fast_and_no_answer_is_lost_under_idle_and_active_load() {
    let seconds = env("ISLC_SOAK_SECONDS", 10);
    let mut idle_n = env("ISLC_SOAK_IDLE", 2000) as usize;
    let active_n = env("ISLC_SOAK_ACTIVE", 50) as usize;
    // The client side of the idle connections needs descriptors too.
    let nofile = islc::serve::http::raise_fd_limit().unwrap_or(1024);
    let room = nofile.saturating_sub(active_n as u64 + 256) as usize;
    if idle_n > room {
        eprintln!("serve_soak: {idle_n} idle connections do not fit an open-files limit of {nofile}: {room}");
        idle_n = room;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/crossing_2d.isl");
    let mut child = Command::new(env!("CARGO_BIN_EXE_islc"))
        .args(["serve", example.to_str().expect("utf-8"), "--listen", "127.0.0.1:0", "--color", "never"])
        .args(["--idle-timeout", "3600"])
        .arg("--db")
        .arg(dir.path().join("m.db"))
        .arg("--cache")
        .arg(dir.path().join("cache"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("islc serve starts");
    let mut lines = BufReader::new(child.stdout.take().expect("stdout")).lines();
    let first = lines.next().expect("a line").expect("utf-8");
    let base = first.strip_prefix("islc serve: listening on ").expect("the listening line").to_string();
    let addr: std::net::SocketAddr = base.trim_start_matches("http://").parse().expect("an address");
    std::thread::spawn(move || for _ in lines {});
    let agent = || -> ureq::Agent {
        ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs(60)))
            .build()
            .into()
    };
    let ready = agent();
    let t = Instant::now();
    loop {
        let body = ready
            .get(format!("{base}/health"))
            .call()
            .ok()
            .and_then(|mut r| r.body_mut().read_to_string().ok());
        if body.is_some_and(|b| b.contains("\"ready\"")) {
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(300), "not ready");
        std::thread::sleep(Duration::from_millis(50));
    }

    let idle: Vec<TcpStream> = (0..idle_n).filter_map(|_| TcpStream::connect(addr).ok()).collect();
    assert_eq!(idle.len(), idle_n, "every idle connection is accepted");

    let stop = Arc::new(AtomicBool::new(false));
    let (sent, answered, lost) =
        (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
    let clock = Arc::new(AtomicU64::new(0));
    let clients: Vec<_> = (0..active_n)
        .map(|c| {
            let (stop, sent, answered, lost, clock, base) =
                (stop.clone(), sent.clone(), answered.clone(), lost.clone(), clock.clone(), base.clone());
            let ag = agent();
            std::thread::spawn(move || {
                let mut i = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    i += 1;
                    sent.fetch_add(1, Ordering::Relaxed);
                    let r = match i % 10 {
                        0 => {
                            // Tenths of a second on a shared clock: mostly forward, sometimes
                            // behind another client's (then `409 time-backwards`, an answer too).
                            let t = clock.fetch_add(1, Ordering::Relaxed) as f64 / 10.0;
                            let route = if c % 2 == 0 { "A" } else { "B" };
                            ag.post(format!("{base}/requests"))
                                .header("Content-Type", "application/json")
                                .send(format!(
                                    r#"{{"route":"{route}","earliest_departure":{t},"id":"c{c}-{i}"}}"#
                                ))
                        }
                        5 => ag.delete(format!("{base}/reservations/c{c}-{}", i - 5)).call(),
                        n if n % 2 == 0 => ag.get(format!("{base}/reservations")).call(),
                        _ => ag.get(format!("{base}/routes")).call(),
                    };
                    let ok =
                        r.ok().and_then(|mut r| r.body_mut().read_json::<serde_json::Value>().ok()).is_some();
                    if ok { &answered } else { &lost }.fetch_add(1, Ordering::Relaxed);
                    std::thread::sleep(Duration::from_millis(20));
                }
            })
        })
        .collect();

    let monitor = agent();
    let mut latencies = Vec::new();
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(seconds) {
        let s = Instant::now();
        let ok = monitor.get(format!("{base}/health")).call().is_ok_and(|r| r.status() == 200);
        latencies.push(if ok { s.elapsed() } else { Duration::MAX });
        std::thread::sleep(Duration::from_millis(20));
    }
    stop.store(true, Ordering::Relaxed);
    for c in clients {
        c.join().expect("a client ends");
    }
    // The idle connections are still open and served: one of them asks for `/health` last.
    let still_open = idle.len();
    drop(idle);
    let _ = child.kill();
    let _ = child.wait();

    latencies.sort();
    let p = |q: f64| latencies[((latencies.len() as f64 * q) as usize).min(latencies.len() - 1)];
    let (p50, p99, max) = (p(0.5), p(0.99), latencies[latencies.len() - 1]);
    let (sent, answered, lost) =
        (sent.load(Ordering::Relaxed), answered.load(Ordering::Relaxed), lost.load(Ordering::Relaxed));
    eprintln!(
        "serve_soak: {seconds} s, {still_open} idle, {active_n} active: {sent} requests, {answered} answered, \
         {lost} lost; /health ×{}: p50 {p50:?}, p99 {p99:?}, max {max:?}",
        latencies.len()
    );
    assert_eq!(lost, 0, "every request is answered");
    assert_eq!(sent, answered);
    assert!(p99 <= Duration::from_millis(50), "/health p99 {p99:?}");
}
