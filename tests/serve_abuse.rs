//! `islc serve` as a process under abuse: more connections than it has file descriptors, and a
//! SIGTERM while it holds reservations. (The connection layer's unit tests, with a fuzz of
//! request bytes, are in `src/serve/http_tests.rs`; the soak is `tests/serve_soak.rs`.)

use serde_json::Value;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/crossing_2d.isl")
}

struct Served {
    child: Child,
    addr: SocketAddr,
    stderr: PathBuf,
}

/// `islc serve crossing_2d` under `sh -c "ulimit -n N"` when `nofile` is given (soft and hard
/// limit both, so the server cannot raise it), ready.
fn start(dir: &Path, nofile: Option<u32>, extra: &[&str]) -> Served {
    let stderr = dir.join("stderr.txt");
    let mut cmd = Command::new("sh");
    let limit = nofile.map_or(String::new(), |n| format!("ulimit -n {n} && "));
    cmd.arg("-c").arg(format!("{limit}exec \"$0\" \"$@\"")).arg(env!("CARGO_BIN_EXE_islc"));
    cmd.args(["serve", example().to_str().expect("utf-8"), "--listen", "127.0.0.1:0", "--color", "never"])
        .arg("--db")
        .arg(dir.join("m.db"))
        .arg("--cache")
        .arg(dir.join("cache"))
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&stderr).expect("stderr file"));
    let mut child = cmd.spawn().expect("islc serve starts");
    let mut lines = BufReader::new(child.stdout.take().expect("stdout")).lines();
    let first = lines.next().expect("a first line").expect("utf-8");
    let addr = first.strip_prefix("islc serve: listening on http://").expect("the listening line");
    let addr: SocketAddr = addr.parse().expect("an address");
    std::thread::spawn(move || for _ in lines {});
    let s = Served { child, addr, stderr };
    let t = Instant::now();
    while get(s.addr, "/health").1["status"] != "ready" {
        assert!(t.elapsed() < Duration::from_secs(300), "not ready");
        std::thread::sleep(Duration::from_millis(50));
    }
    s
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One request on its own connection: (status, JSON body); (0, null) when no answer came.
fn exchange(addr: SocketAddr, method: &str, path: &str, body: &str) -> (u16, Value) {
    let Ok(mut s) = TcpStream::connect_timeout(&addr, Duration::from_secs(5)) else {
        return (0, Value::Null);
    };
    let _ = s.set_read_timeout(Some(Duration::from_secs(10)));
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    if s.write_all(req.as_bytes()).is_err() {
        return (0, Value::Null);
    }
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    let status = out.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let json =
        out.split_once("\r\n\r\n").and_then(|(_, b)| serde_json::from_str(b).ok()).unwrap_or(Value::Null);
    (status, json)
}

fn get(addr: SocketAddr, path: &str) -> (u16, Value) {
    exchange(addr, "GET", path, "")
}

/// `/health` asked every 50 ms until it answers `status` or `within` passes: the last answer.
fn health_until(addr: SocketAddr, status: u16, within: Duration) -> (u16, Value) {
    let t = Instant::now();
    loop {
        let answer = get(addr, "/health");
        if answer.0 == status || t.elapsed() >= within {
            return answer;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn metric(addr: SocketAddr, name: &str) -> f64 {
    let Ok(mut s) = TcpStream::connect(addr) else { return f64::NAN };
    let _ = s.set_read_timeout(Some(Duration::from_secs(10)));
    let _ = s.write_all(b"GET /metrics HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    out.lines().find_map(|l| l.strip_prefix(name).and_then(|v| v.trim().parse().ok())).unwrap_or(f64::NAN)
}

/// Reported: with `ulimit -n 1024`, ~510 idle connections made `accept()` fail with EMFILE once;
/// tiny_http's accept thread ended, and `/health` never answered again although the process
/// stayed alive and "ready". Here the server may not raise its limit (soft = hard = 96) and is
/// told to take up to 1,000 connections, so accepts do fail; it must answer once the flood ends.
#[test]
fn a_flood_past_the_descriptor_limit_is_survived_and_health_answers_after_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let s = start(dir.path(), Some(96), &["--max-connections", "1000"]);
    islc::serve::http::raise_fd_limit();
    // Until 300, or until the backlog is full and a connect times out.
    let flood: Vec<TcpStream> = (0..300)
        .map_while(|_| TcpStream::connect_timeout(&s.addr, Duration::from_millis(500)).ok())
        .collect();
    assert!(
        flood.len() > 96,
        "only {} connections were made: the flood did not reach the limit",
        flood.len()
    );
    std::thread::sleep(Duration::from_millis(500));
    drop(flood);
    let last = health_until(s.addr, 200, Duration::from_secs(30));
    assert_eq!(last.0, 200, "`/health` after the flood: {last:?}");
    let errors = metric(s.addr, "islc_http_accept_errors_total");
    assert!(errors >= 1.0, "accepts failed and were retried: islc_http_accept_errors_total = {errors}");
    let stderr = std::fs::read_to_string(&s.stderr).unwrap_or_default();
    assert!(stderr.contains("accept failed"), "the first failure is reported once:\n{stderr}");
    // And it still decides requests.
    let (code, a) =
        exchange(s.addr, "POST", "/requests", r#"{"route":"A","earliest_departure":0,"id":"after"}"#);
    assert_eq!((code, &a["id"]), (200, &Value::from("after")), "{a}");
}

/// Without `--max-connections`, the limit follows the descriptors: the connection past it is
/// answered `503 busy` (a JSON error) at once instead of waiting in the backlog.
#[test]
fn past_the_default_connection_limit_a_client_is_told_busy() {
    let dir = tempfile::tempdir().expect("tempdir");
    let s = start(dir.path(), Some(96), &[]);
    let stderr = std::fs::read_to_string(&s.stderr).unwrap_or_default();
    assert!(stderr.contains("at most 32 connections at once"), "{stderr}");
    let held: Vec<TcpStream> = (0..32).filter_map(|_| TcpStream::connect(s.addr).ok()).collect();
    assert_eq!(held.len(), 32);
    let answer = health_until(s.addr, 503, Duration::from_secs(10));
    assert_eq!((answer.0, &answer.1["error"]["code"]), (503, &Value::from("busy")), "{answer:?}");
    drop(held);
    let after = health_until(s.addr, 200, Duration::from_secs(10));
    assert_eq!(after.0, 200, "`/health` once the held connections close: {after:?}");
}

/// SIGTERM: the queue is answered, the process ends with 0 and says so, and its reservations
/// are all there when it starts again on the same database.
#[test]
fn sigterm_stops_the_manager_cleanly_and_loses_no_reservation() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut s = start(dir.path(), None, &[]);
    let (code, a) =
        exchange(s.addr, "POST", "/requests", r#"{"route":"A","earliest_departure":0,"id":"a1"}"#);
    assert_eq!(code, 200, "{a}");
    let admitted = a["admitted"] == Value::Bool(true);
    let pid = s.child.id().to_string();
    // The shell's own `kill` (a fresh machine may have no /bin/kill).
    let kill = Command::new("sh").arg("-c").arg(format!("kill -TERM {pid}")).status().expect("sh runs");
    assert!(kill.success());
    let t = Instant::now();
    let status = loop {
        if let Some(st) = s.child.try_wait().expect("wait") {
            break st;
        }
        assert!(t.elapsed() < Duration::from_secs(30), "still running 30 s after SIGTERM");
        std::thread::sleep(Duration::from_millis(50));
    };
    let stderr = std::fs::read_to_string(&s.stderr).unwrap_or_default();
    assert!(status.success(), "{status:?}\n{stderr}");
    assert!(stderr.contains("islc serve: stopping") && stderr.contains("islc serve: stopped"), "{stderr}");
    drop(s);
    let again = start(dir.path(), None, &[]);
    let (_, list) = get(again.addr, "/reservations");
    let ids: Vec<&str> =
        list["reservations"].as_array().into_iter().flatten().filter_map(|r| r["id"].as_str()).collect();
    assert_eq!(ids, if admitted { vec!["a1"] } else { vec![] }, "{list}");
    let (_, retried) =
        exchange(again.addr, "POST", "/requests", r#"{"route":"A","earliest_departure":0,"id":"a1"}"#);
    assert_eq!(retried["admitted"], a["admitted"], "the retried id gets its answer again");
}
