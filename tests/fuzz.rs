//! Fuzzing (issue 14): mutated sources through `check` (and the LSP's analysis), the `fmt`
//! round trip, and random byte streams through the LSP's frame reader, in-process.
//!
//! Properties, per input:
//! - nothing panics; every diagnostic's span lies inside its source; rendering every format
//!   works;
//! - a file that formats and checks keeps its checked HIR (spans aside) and formats to a fixed
//!   point (`fmt(fmt(x)) == fmt(x)`);
//! - the LSP frame reader answers or forwards every frame and never panics;
//! - no stage (one check, one format, one analysis, one frame stream, one editor session)
//!   takes longer than [`SLOW`] of CPU time. CPU time, not wall time: on a shared machine a
//!   process can wait a second for a core, and a stage's own cost is what a slow input shows.
//!   The largest wall time is reported too. An editor session's time is the client thread's
//!   plus the server thread's.
//!
//! CI runs a bounded share (`FUZZ_CASES` inputs per property, a tenth of them for editor
//! sessions; seconds in the test profile). A long run:
//! `ISLC_FUZZ_CASES=100000 cargo test --test fuzz -- --nocapture --test-threads 1` prints the
//! number of inputs, the failures and the slowest input's CPU and wall time.

use islc::check::{NoLoader, check_source};
use islc::diagnostic::render;
use islc::fmt::{Options, format_text, meaning};
use islc::lsp::transport;
use islc::source::SourceMap;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::path::Path;
use std::time::{Duration, Instant};

/// Inputs per property when `ISLC_FUZZ_CASES` is unset.
const FUZZ_CASES: u32 = 10_000;
/// Slowest acceptable input.
const SLOW: Duration = Duration::from_secs(1);

fn cases() -> u32 {
    std::env::var("ISLC_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(FUZZ_CASES)
}

fn corpus() -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in ["examples", "tests/ui/check", "tests/ui/syntax", "tests/ui/fmt", "stdlib/models"] {
        let Ok(rd) = std::fs::read_dir(root.join(dir)) else { continue };
        let mut paths: Vec<_> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        paths.sort();
        for p in paths {
            if p.extension().is_some_and(|x| x == "isl")
                && let Ok(t) = std::fs::read_to_string(&p)
            {
                files.push(t);
            }
        }
    }
    assert!(files.len() > 10, "the corpus is the repository's .isl files");
    files
}

const TOKENS: &[&str] = &[
    "",
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ";",
    ",",
    ":",
    "=",
    "/*",
    "*/",
    "//",
    "\"",
    "\n",
    " and ",
    " or ",
    "not ",
    "□",
    "◇",
    "∧",
    "∨",
    "¬",
    " until ",
    "always ",
    "eventually ",
    "<=",
    ">=",
    "in",
    " m",
    " s",
    " m/s",
    " rad",
    "^",
    "^999",
    "/ 0",
    "* 1e308",
    "ln(0)",
    "sqrt(-1)",
    "1e400",
    "-",
    "0",
    "2.5",
    "pi",
    "x",
    "y",
    "theta",
    "v",
    "set a = ",
    "vehicle V: ",
    "priority ",
    "horizon ",
    "grid ",
    "use ",
    "conflict(higher)",
    "entry ",
    "exit ",
    "spec ",
    "depart within 1 s of earliest",
    "\u{0}",
    "é",
    "😀",
    "\r\n",
    "\t",
];

/// A mutation of a corpus file: up to three edits (delete a range, insert a token, duplicate
/// a range).
fn mutant() -> impl Strategy<Value = (usize, Vec<(u8, f64, usize, usize)>)> {
    (any::<usize>(), prop::collection::vec((0u8..3, 0.0f64..1.0, 0usize..60, any::<usize>()), 1..4))
}

fn apply(text: &str, edits: &[(u8, f64, usize, usize)]) -> String {
    let mut s = text.to_string();
    for &(kind, at, len, tok) in edits {
        let mut a = ((s.len() as f64) * at) as usize;
        while !s.is_char_boundary(a) {
            a -= 1;
        }
        let mut b = (a + len).min(s.len());
        while !s.is_char_boundary(b) {
            b -= 1;
        }
        s = match kind {
            0 => format!("{}{}", &s[..a], &s[b..]),
            1 => format!("{}{}{}", &s[..a], TOKENS[tok % TOKENS.len()], &s[a..]),
            _ => format!("{}{}{}", &s[..b], &s[a..b], &s[b..]),
        };
    }
    s
}

struct Stats {
    inputs: u64,
    /// The slowest single stage in CPU time (one check, one format, one analysis, one frame
    /// stream, one session).
    slowest: Duration,
    slowest_stage: &'static str,
    /// The largest wall time of any stage.
    slowest_wall: Duration,
}

/// CPU time this thread has run (Linux: `/proc/thread-self/schedstat`); `None` elsewhere,
/// where stages are timed by the wall clock.
fn thread_cpu() -> Option<Duration> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse::<u64>().ok().map(Duration::from_nanos)
}

type Shared = std::cell::RefCell<Stats>;

fn new_stats() -> Shared {
    std::cell::RefCell::new(Stats {
        inputs: 0,
        slowest: Duration::ZERO,
        slowest_stage: "-",
        slowest_wall: Duration::ZERO,
    })
}

/// Run one stage of the pipeline on an input, timed: each stage must finish within [`SLOW`]
/// of CPU time.
fn stage<T>(
    stats: &Shared,
    name: &'static str,
    input: &str,
    f: impl FnOnce() -> T,
) -> Result<T, TestCaseError> {
    timed(stats, name, input, || (f(), Duration::ZERO))
}

/// [`stage`] for work that also runs on another thread: `f` returns that thread's CPU time.
fn timed<T>(
    stats: &Shared,
    name: &'static str,
    input: &str,
    f: impl FnOnce() -> (T, Duration),
) -> Result<T, TestCaseError> {
    let (start, cpu0) = (Instant::now(), thread_cpu());
    let (out, elsewhere) = f();
    let wall = start.elapsed();
    let took = match (cpu0, thread_cpu()) {
        (Some(a), Some(b)) => b.saturating_sub(a) + elsewhere,
        _ => wall,
    };
    let mut st = stats.borrow_mut();
    if took > st.slowest {
        st.slowest = took;
        st.slowest_stage = name;
    }
    st.slowest_wall = st.slowest_wall.max(wall);
    prop_assert!(took < SLOW, "{name} took {took:?} of CPU time ({wall:?} wall) on {input:?}");
    Ok(out)
}

fn check_and_fmt(stats: &Shared, src: &str) -> Result<(), TestCaseError> {
    stats.borrow_mut().inputs += 1;
    let mut map = SourceMap::new();
    let id = map.add("fuzz.isl", src, false);
    let diags = stage(stats, "check", src, || check_source(&mut map, id, &NoLoader).1.sorted())?;
    for d in &diags {
        for l in d.primary.iter().chain(&d.secondary) {
            let len = map.get(l.span.source).text.len() as u32;
            prop_assert!(
                l.span.start <= l.span.end && l.span.end <= len,
                "span {:?} outside its source: {d:?}",
                l.span
            );
        }
    }
    stage(stats, "render", src, || {
        let (shown, _) = render::cap(&diags);
        let _ = render::human(&map, shown, false);
        let _ = render::json(&map, shown);
        let _ = render::short(&map, shown);
    })?;
    // The LSP's analysis of the same text (hover/definition indexes) must be total too.
    stage(stats, "lsp analysis", src, || islc::lsp::analysis::Analysis::new("fuzz.isl", src, &NoLoader))?;
    let Ok(once) = stage(stats, "fmt", src, || format_text("fuzz.isl", src, &Options::default()))? else {
        return Ok(());
    };
    let twice = stage(stats, "fmt", src, || format_text("fuzz.isl", &once, &Options::default()))?;
    prop_assert_eq!(twice.as_deref().ok(), Some(once.as_str()), "fmt is not idempotent");
    if diags.iter().any(|d| d.is_error()) {
        return Ok(());
    }
    let before = stage(stats, "check", src, || meaning(&mut map, id, &NoLoader, true).ok())?;
    let mut after = SourceMap::new();
    let aid = after.add("fuzz.isl", once.as_str(), false);
    let after = stage(stats, "check", src, || meaning(&mut after, aid, &NoLoader, true).ok())?;
    prop_assert_eq!(after, before, "fmt changed the HIR of {:?}", src);
    Ok(())
}

fn report(what: &str, stats: &Shared) {
    let st = stats.borrow();
    println!(
        "fuzz {what}: {} inputs, slowest stage {:?} of CPU time ({}), largest wall time {:?}",
        st.inputs, st.slowest, st.slowest_stage, st.slowest_wall
    );
}

#[test]
fn fuzz_check_and_fmt_round_trip() {
    let corpus = corpus();
    let stats = new_stats();
    let mut runner =
        TestRunner::new(Config { cases: cases(), failure_persistence: None, ..Config::default() });
    let result = runner
        .run(&mutant(), |(file, edits)| check_and_fmt(&stats, &apply(&corpus[file % corpus.len()], &edits)));
    report("check+fmt", &stats);
    result.unwrap();
}

fn lsp_stream() -> impl Strategy<Value = Vec<u8>> {
    let frame = prop_oneof![
        prop::collection::vec(any::<u8>(), 0..200),
        "[ -~]{0,80}".prop_map(|s| format!("Content-Length: {}\r\n\r\n{s}", s.len()).into_bytes()),
        ("[0-9a-z-]{0,25}", "[ -~]{0,60}")
            .prop_map(|(n, s)| format!("Content-Length: {n}\r\n\r\n{s}").into_bytes()),
        (any::<i64>(), "[a-zA-Z/]{0,30}").prop_map(|(id, m)| {
            let b = format!(r#"{{"jsonrpc":"2.0","id":{id},"method":"{m}","params":{{}}}}"#);
            format!("Content-Length: {}\r\n\r\n{b}", b.len()).into_bytes()
        }),
    ];
    prop::collection::vec(frame, 1..8).prop_map(|fs| fs.concat())
}

#[test]
fn fuzz_lsp_frames() {
    let stats = new_stats();
    let mut runner =
        TestRunner::new(Config { cases: cases(), failure_persistence: None, ..Config::default() });
    let result = runner.run(&lsp_stream(), |bytes| {
        stats.borrow_mut().inputs += 1;
        let shown = String::from_utf8_lossy(&bytes).into_owned();
        stage(&stats, "lsp frames", &shown, || {
            transport::read_loop(&mut std::io::Cursor::new(bytes.clone()), &mut |_| true, &mut |v| {
                assert!(v["error"]["code"].is_i64());
                Ok(())
            })
        })?
        .map_err(|e| TestCaseError::fail(e.to_string()))
    });
    report("lsp", &stats);
    result.unwrap();
}

/// Found by this fuzz target in CI: `x' = 0vx;` (an unknown unit, reported by the parser) left
/// the state without an equation and no checker error, and building the model panicked.
#[test]
fn an_equation_with_an_unknown_unit_is_an_error_not_a_panic() {
    let src = "// The planar s// The planar single integrator: a point that picks its velocity within bounds.\n//\n// State z = (x, y). Inputs: velocities vx, vy.\nmodel single_integrator(max_speed: speed [m/s] = 1 m/s) {\n    state x: length [m];\n    state y: length [m];\n\n    input vx: speed [m/s] in [-max_speed, max_speed];\n    input vy: speed [m/s] in [-max_speed, max_speed];\n\n    x' = 0vx;\n    y' = vy;\n\n    position (x, y);\n}\n";
    let mut map = SourceMap::new();
    let id = map.add("bad.isl", src, false);
    let (hir, diags) = check_source(&mut map, id, &NoLoader);
    let diags = diags.sorted();
    assert!(hir.is_none());
    assert!(diags.iter().any(|d| d.is_error() && d.code.as_str() == "E0103"), "{diags:?}");
}

/// A mutation of a corpus file: which file, and its edits (see [`mutant`]).
type Mutant = (usize, Vec<(u8, f64, usize, usize)>);
/// One editor action: (kind, line, character, length, token).
type Action = (u8, u32, u32, u32, usize);

/// One editor session against the server's real message loop (`islc::lsp::serve` on an
/// in-memory connection): open a mutated corpus file, then random ranged and whole-text edits,
/// saves and requests (hover, definition, completion, symbols, formatting) at random places,
/// some outside the document, then shutdown and exit.
fn lsp_session() -> impl Strategy<Value = (Mutant, Vec<Action>)> {
    (mutant(), prop::collection::vec((0u8..8, 0u32..80, 0u32..120, 0u32..40, any::<usize>()), 1..10))
}

fn lsp_session_case(
    stats: &Shared,
    text: &str,
    actions: &[(u8, u32, u32, u32, usize)],
) -> Result<(), TestCaseError> {
    use lsp_server::{Connection, Message, Notification, Request, RequestId};
    use serde_json::json;
    stats.borrow_mut().inputs += 1;
    let uri = "file:///islc-fuzz/doc.isl";
    let (server, client) = Connection::memory();
    let handle = std::thread::spawn(move || {
        let cpu0 = thread_cpu();
        let served = islc::lsp::serve(&server).map_err(|e| e.to_string());
        let cpu = match (cpu0, thread_cpu()) {
            (Some(a), Some(b)) => b.saturating_sub(a),
            _ => Duration::ZERO,
        };
        (served, cpu)
    });
    let shown = format!("{text:?} {actions:?}");
    let text = text.to_string();
    let actions = actions.to_vec();
    // Owns the client: when the session ends, early or not, the connection closes and the
    // server's loop ends.
    let session = move || -> Result<(), TestCaseError> {
        let send_req = |id: i32, method: &str, params: serde_json::Value| {
            client
                .sender
                .send(Message::Request(Request::new(RequestId::from(id), method.into(), params)))
                .unwrap();
        };
        let send_note = |method: &str, params: serde_json::Value| {
            client.sender.send(Message::Notification(Notification::new(method.into(), params))).unwrap();
        };
        // Wait for the response to request `id`, skipping notifications.
        let wait = |id: i32| -> Result<lsp_server::Response, TestCaseError> {
            loop {
                match client.receiver.recv_timeout(Duration::from_secs(30)) {
                    Ok(Message::Response(r)) if r.id == RequestId::from(id) => return Ok(r),
                    Ok(_) => {}
                    Err(e) => return Err(TestCaseError::fail(format!("no response to request {id}: {e}"))),
                }
            }
        };
        send_req(1, "initialize", json!({"capabilities": {}}));
        wait(1)?;
        send_note("initialized", json!({}));
        send_note(
            "textDocument/didOpen",
            json!({"textDocument": {"uri": uri, "languageId": "isl", "version": 1, "text": text}}),
        );
        let mut id = 2;
        for &(kind, line, character, len, tok) in &actions {
            let pos = json!({"line": line, "character": character});
            let end = json!({"line": line + len / 8, "character": character + len});
            let method = match kind {
                0 | 1 => {
                    let change = if kind == 0 {
                        json!({"range": {"start": pos, "end": end}, "text": TOKENS[tok % TOKENS.len()]})
                    } else {
                        json!({"text": TOKENS[tok % TOKENS.len()].repeat(1 + tok % 3)})
                    };
                    send_note(
                        "textDocument/didChange",
                        json!({"textDocument": {"uri": uri, "version": id}, "contentChanges": [change]}),
                    );
                    continue;
                }
                2 => "textDocument/hover",
                3 => "textDocument/definition",
                4 => "textDocument/completion",
                5 => "textDocument/documentSymbol",
                6 => "textDocument/formatting",
                _ => {
                    send_note("textDocument/didSave", json!({"textDocument": {"uri": uri}}));
                    continue;
                }
            };
            send_req(
                id,
                method,
                json!({"textDocument": {"uri": uri}, "position": pos, "options": {"tabSize": 4, "insertSpaces": true}}),
            );
            let r = wait(id)?;
            prop_assert!(r.response_result.is_ok(), "{method} answered an error: {:?}", r.response_result);
            id += 1;
        }
        send_req(id, "shutdown", serde_json::Value::Null);
        wait(id)?;
        send_note("exit", serde_json::Value::Null);
        Ok(())
    };
    let mut joined = None;
    timed(stats, "lsp session", &shown, || {
        let r = session();
        let j = handle.join();
        let cpu = j.as_ref().map_or(Duration::ZERO, |(_, c)| *c);
        joined = Some(j);
        (r, cpu)
    })??;
    let (served, _) =
        joined.expect("the session ran").map_err(|_| TestCaseError::fail("the server thread panicked"))?;
    prop_assert!(served.is_ok(), "the message loop ended with {served:?}");
    Ok(())
}

#[test]
fn fuzz_lsp_message_loop() {
    let corpus = corpus();
    let stats = new_stats();
    // A session costs a thread and several analyses: a tenth of the inputs of the other targets.
    let cases = (cases() / 10).max(1);
    let mut runner = TestRunner::new(Config { cases, failure_persistence: None, ..Config::default() });
    let result = runner.run(&lsp_session(), |((file, edits), actions)| {
        lsp_session_case(&stats, &apply(&corpus[file % corpus.len()], &edits), &actions)
    });
    report("lsp message loop", &stats);
    result.unwrap();
}
