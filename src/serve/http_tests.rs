//! The connection layer under abuse: failing accepts, a flood of idle connections, slow and idle
//! clients, what is not HTTP, and a fuzz of request bytes through the parser and the router.

use super::*;
use proptest::prelude::*;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Instant;

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("a runtime")
}

/// A listener whose first `fail` accepts report EMFILE, as a process out of descriptors sees.
struct Failing {
    inner: TcpAccept,
    fail: usize,
}

impl Accept for Failing {
    type Conn = tokio::net::TcpStream;
    async fn accept(&mut self) -> io::Result<tokio::net::TcpStream> {
        if self.fail > 0 {
            self.fail -= 1;
            return Err(io::Error::from_raw_os_error(24));
        }
        self.inner.accept().await
    }
}

fn server_on(fail: usize, limits: Limits) -> Server {
    let rt = runtime();
    let listener = {
        let _e = rt.enter();
        let std = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
        std.set_nonblocking(true).expect("nonblocking");
        tokio::net::TcpListener::from_std(std).expect("listener")
    };
    let addr = listener.local_addr().expect("addr");
    Server::launch(rt, Failing { inner: TcpAccept(listener), fail }, addr, limits)
}

/// One raw exchange: write `bytes`, read until the server closes or `wait` passes.
fn exchange(addr: SocketAddr, bytes: &[u8], wait: Duration) -> Vec<u8> {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(wait)).expect("timeout");
    s.write_all(bytes).expect("write");
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    out
}

fn status_and_body(resp: &[u8]) -> (u16, String) {
    let text = String::from_utf8_lossy(resp);
    let status = text.split(' ').nth(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let body = text.split_once("\r\n\r\n").map_or("", |(_, b)| b).to_string();
    (status, body)
}

fn code_of(body: &str) -> String {
    let v: Value = serde_json::from_str(body).unwrap_or_else(|e| panic!("not JSON ({e}): {body:?}"));
    v["error"]["code"].as_str().unwrap_or_default().to_string()
}

fn health(addr: SocketAddr) -> u16 {
    let resp = exchange(
        addr,
        b"GET /health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
        Duration::from_secs(5),
    );
    status_and_body(&resp).0
}

#[test]
fn failed_accepts_are_retried_with_back_off_and_the_server_goes_on() {
    // tiny_http's accept thread ended at the first EMFILE: `/health` never answered again.
    let server = server_on(6, Limits::default());
    let t = Instant::now();
    assert_eq!(health(server.addr()), 200);
    // 5 + 10 + 20 + 40 + 80 + 160 ms of back-off before the connection is taken.
    assert!(t.elapsed() >= Duration::from_millis(300), "{:?}", t.elapsed());
    assert_eq!(server.shared().metrics.accept_errors.get(), 6);
    assert_eq!(health(server.addr()), 200);
}

#[test]
fn a_connection_past_the_limit_is_answered_busy_and_the_server_recovers() {
    let limits = Limits { max_connections: 3, explicit: true, ..Limits::default() };
    let server = server_on(0, limits);
    let idle: Vec<TcpStream> = (0..3).map(|_| TcpStream::connect(server.addr()).expect("connect")).collect();
    // The three are taken (and hold their permits) before the fourth arrives.
    let deadline = Instant::now() + Duration::from_secs(5);
    while server.shared().metrics.connections.get() < 3 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    let (status, body) =
        status_and_body(&exchange(server.addr(), b"GET /health HTTP/1.1\r\n\r\n", Duration::from_secs(5)));
    assert_eq!((status, code_of(&body).as_str()), (503, "busy"));
    drop(idle);
    let recovered = (0..200).any(|_| {
        std::thread::sleep(Duration::from_millis(10));
        health(server.addr()) == 200
    });
    assert!(recovered, "`/health` answers once the idle connections are gone");
}

#[test]
fn an_idle_connection_is_closed_after_the_idle_timeout_before_and_after_a_request() {
    let limits = Limits { idle_timeout: Duration::from_millis(300), ..Limits::default() };
    let server = server_on(0, limits);
    // Nothing sent: closed.
    let t = Instant::now();
    let out = exchange(server.addr(), b"", Duration::from_secs(10));
    assert!(out.is_empty() && t.elapsed() < Duration::from_secs(5), "{out:?} after {:?}", t.elapsed());
    // One request on a kept-alive connection, then nothing: answered, then closed.
    let t = Instant::now();
    let out = exchange(server.addr(), b"GET /health HTTP/1.1\r\nHost: x\r\n\r\n", Duration::from_secs(10));
    assert_eq!(status_and_body(&out).0, 200);
    assert!(t.elapsed() < Duration::from_secs(5), "closed after {:?}", t.elapsed());
}

#[test]
fn what_is_not_http_gets_the_json_error_body() {
    let server = server_on(0, Limits::default());
    for bytes in [
        &b"GET /health HTTP/9.9\r\n\r\n"[..],
        b"GET /health HTTP/1.1\r\nNoColonHere\r\n\r\n",
        b"G\x00T /health HTTP/1.1\r\n\r\n",
        b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03",
    ] {
        let (status, body) = status_and_body(&exchange(server.addr(), bytes, Duration::from_secs(5)));
        assert_eq!((status, code_of(&body).as_str()), (400, "bad-http"), "{}", bytes.escape_ascii());
    }
}

/// Every response of `out`, in order: status and body (read by `Content-Length`).
fn responses(out: &[u8]) -> Vec<(u16, String)> {
    let mut all = Vec::new();
    let mut rest = out;
    while !rest.is_empty() {
        let mut headers = [httparse::EMPTY_HEADER; 32];
        let mut resp = httparse::Response::new(&mut headers);
        let Ok(httparse::Status::Complete(n)) = resp.parse(rest) else {
            panic!("not a whole response: {}", rest.escape_ascii())
        };
        let len: usize = resp
            .headers
            .iter()
            .find(|h| h.name.eq_ignore_ascii_case("content-length"))
            .and_then(|h| std::str::from_utf8(h.value).ok()?.parse().ok())
            .unwrap_or(0);
        all.push((resp.code.unwrap_or(0), String::from_utf8_lossy(&rest[n..n + len]).to_string()));
        rest = &rest[n + len..];
    }
    all
}

#[test]
fn what_is_not_http_after_good_requests_gets_their_answers_then_the_json_error_body() {
    let server = server_on(0, Limits::default());
    let post =
        "POST /requests HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 2\r\n\r\n{}";
    for bad in [
        "GET /health HTTP/9.9\r\n\r\n",
        "GET /health HTTP/1.1\r\nNoColonHere\r\n\r\n",
        "G\u{0}T /health HTTP/1.1\r\n\r\n",
        "GET /health HTTP/1.1\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\nab",
    ] {
        // Pipelined: a GET, a POST with a body (whose bytes must not be read as a head), then
        // the bad head.
        let bytes = format!("GET /health HTTP/1.1\r\nHost: x\r\n\r\n{post}{bad}");
        let got = responses(&exchange(server.addr(), bytes.as_bytes(), Duration::from_secs(5)));
        assert_eq!(got.len(), 3, "{bad:?}: {got:?}");
        assert_eq!(got[0].0, 200, "{got:?}");
        // The POST's answer is the router's (no manager here), a JSON error, not a 400 of the guard.
        assert!(
            got[1].0 >= 400 && code_of(&got[1].1) != "bad-http" && !code_of(&got[1].1).is_empty(),
            "{got:?}"
        );
        assert_eq!((got[2].0, code_of(&got[2].1).as_str()), (400, "bad-http"), "{bad:?}: {got:?}");
    }
    // One request at a time on one kept-alive connection: the same.
    let mut s = TcpStream::connect(server.addr()).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(5))).expect("timeout");
    s.write_all(b"GET /health HTTP/1.1\r\nHost: x\r\n\r\n").expect("write");
    let mut first = [0u8; 4096];
    let n = s.read(&mut first).expect("the first answer");
    assert_eq!(responses(&first[..n])[0].0, 200);
    s.write_all(b"GET /health HTTP/9.9\r\n\r\n").expect("write");
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let got = responses(&out);
    assert_eq!(got.len(), 1, "{got:?}");
    assert_eq!((got[0].0, code_of(&got[0].1).as_str()), (400, "bad-http"), "{got:?}");
}

#[test]
fn a_client_that_ends_its_side_after_its_request_gets_the_answer() {
    let server = server_on(0, Limits::default());
    let mut s = TcpStream::connect(server.addr()).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(5))).expect("timeout");
    s.write_all(b"GET /health HTTP/1.1\r\nHost: x\r\n\r\n").expect("write");
    s.shutdown(std::net::Shutdown::Write).expect("half-close");
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    assert_eq!(responses(&out).first().map(|r| r.0), Some(200), "{}", out.escape_ascii());
}

#[test]
fn a_stopped_server_refuses_new_requests_and_ends() {
    let server = server_on(0, Limits { grace: Duration::from_millis(200), ..Limits::default() });
    let addr = server.addr();
    assert_eq!(health(addr), 200);
    server.stopper().stop();
    let refused = (0..200).any(|_| {
        std::thread::sleep(Duration::from_millis(10));
        TcpStream::connect(addr).is_err()
    });
    assert!(refused, "the listener is closed once stopped");
    let t = Instant::now();
    drop(server);
    assert!(t.elapsed() < Duration::from_secs(3), "the server ends within its grace: {:?}", t.elapsed());
}

/// Request bytes: a valid request, then some of its bytes changed, cut or repeated.
fn request_bytes() -> impl Strategy<Value = Vec<u8>> {
    let base = prop_oneof![
        Just(b"GET /health HTTP/1.1\r\nHost: x\r\n\r\n".to_vec()),
        Just(b"GET /reservations HTTP/1.1\r\nHost: x\r\n\r\nGET /routes HTTP/1.1\r\n\r\n".to_vec()),
        Just(
            b"POST /requests HTTP/1.1\r\nContent-Type: application/json\r\nContent-Length: 41\r\n\r\n{\"route\":\"A\",\"earliest_departure\":1.0}"
                .to_vec()
        ),
        Just(b"DELETE /reservations/r1 HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n3\r\nabc\r\n0\r\n\r\n".to_vec()),
        Just(b"PUT /metrics?x=1 HTTP/1.0\r\n\r\n".to_vec()),
    ];
    let edit = prop_oneof![
        (any::<prop::sample::Index>(), any::<u8>()).prop_map(|(i, b)| (0u8, i, b)),
        (any::<prop::sample::Index>(), any::<u8>()).prop_map(|(i, b)| (1u8, i, b)),
        (any::<prop::sample::Index>(), any::<u8>()).prop_map(|(i, b)| (2u8, i, b)),
        (any::<prop::sample::Index>(), any::<u8>()).prop_map(|(i, b)| (3u8, i, b)),
    ];
    (base, prop::collection::vec(edit, 0..6)).prop_map(|(mut bytes, edits)| {
        for (kind, i, b) in edits {
            if bytes.is_empty() {
                break;
            }
            let at = i.index(bytes.len());
            match kind {
                0 => bytes[at] = b,
                1 => bytes.insert(at, b),
                2 => {
                    bytes.remove(at);
                }
                _ => bytes.truncate(at),
            }
        }
        bytes
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 192, ..ProptestConfig::default() })]

    /// Any bytes through the first-head check, hyper's parser and the router: the connection
    /// ends (no hang, no panic), every answer is an HTTP/1.1 response, and an answer to a first
    /// head that is not HTTP is the 400 `bad-http` JSON error.
    #[test]
    fn any_request_bytes_get_a_well_formed_answer_or_a_closed_connection(bytes in request_bytes()) {
        let rt = runtime();
        let shared = Arc::new(Shared::new());
        let app = router(shared);
        let out: Vec<u8> = rt.block_on(async {
            let (mut client, server) = tokio::io::duplex(1 << 16);
            let graceful = GracefulShutdown::new();
            let task = tokio::spawn(serve_connection(server, app, Duration::from_secs(2), graceful.watcher()));
            client.write_all(&bytes).await.expect("write");
            client.shutdown().await.expect("shutdown");
            let mut out = Vec::new();
            let read = tokio::time::timeout(Duration::from_secs(10), client.read_to_end(&mut out)).await;
            assert!(read.is_ok(), "the connection hangs");
            let done = tokio::time::timeout(Duration::from_secs(10), task).await;
            assert!(matches!(done, Ok(Ok(()))), "the connection task panicked or hangs: {done:?}");
            out
        });
        if !out.is_empty() {
            // The first response, read as a client would.
            let mut headers = [httparse::EMPTY_HEADER; 32];
            let mut resp = httparse::Response::new(&mut headers);
            let parsed = resp.parse(&out);
            prop_assert!(matches!(parsed, Ok(httparse::Status::Complete(_))), "{}", out.escape_ascii());
            let Ok(httparse::Status::Complete(n)) = parsed else { unreachable!() };
            let status = resp.code.unwrap_or(0);
            let header = |name: &str| {
                resp.headers.iter().find(|h| h.name.eq_ignore_ascii_case(name)).map(|h| String::from_utf8_lossy(h.value).to_string())
            };
            let len: usize = header("content-length").and_then(|v| v.parse().ok()).unwrap_or(0);
            let body = String::from_utf8_lossy(&out[n..(n + len).min(out.len())]).to_string();
            let mut req_headers = [httparse::EMPTY_HEADER; 128];
            let head_ok = !matches!(httparse::Request::new(&mut req_headers).parse(&bytes), Err(e) if e != httparse::Error::TooManyHeaders);
            if !head_ok {
                prop_assert_eq!((status, code_of(&body)), (400, "bad-http".to_string()));
            } else if header("content-type").as_deref() == Some("application/json") {
                prop_assert!(serde_json::from_str::<Value>(&body).is_ok(), "{}", out.escape_ascii());
                if status >= 400 {
                    prop_assert!(!code_of(&body).is_empty(), "{}", out.escape_ascii());
                }
            } else if header("content-type").is_none() {
                // hyper's own answer to a head httparse reads but HTTP forbids (a bad
                // Content-Length, a conflicting Transfer-Encoding): a 4xx without a body.
                prop_assert!((400..500).contains(&status) && len == 0, "{}", out.escape_ascii());
            }
        }
    }
}
