//! Issue 14, "every bad input a clear error, no hang, no crash": one regression test per
//! reproduced defect, driving the built binary as a user (or an attacker) would. Every command
//! runs under a deadline, so a hang fails the test instead of stalling CI.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_islc");
const CROSSING: &str = "examples/crossing_2d.isl";

/// Run `islc` with a deadline; `None` if it had to be killed.
fn run_with(args: &[&str], env: &[(&str, &str)], stdin: &[u8], deadline: Duration) -> Option<Output> {
    let mut cmd = Command::new(BIN);
    cmd.args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .env("ISLC_CACHE_DIR", std::env::temp_dir().join("islc-reliability-cache"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().expect("islc starts");
    let mut input = child.stdin.take().expect("stdin");
    let bytes = stdin.to_vec();
    let writer = std::thread::spawn(move || {
        let _ = input.write_all(&bytes);
    });
    let mut out = child.stdout.take().expect("stdout");
    let mut err = child.stderr.take().expect("stderr");
    let r_out = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = out.read_to_end(&mut v);
        v
    });
    let r_err = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = err.read_to_end(&mut v);
        v
    });
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break Some(s);
        }
        if start.elapsed() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let _ = writer.join();
    let (stdout, stderr) = (r_out.join().expect("stdout"), r_err.join().expect("stderr"));
    status.map(|status| Output { status, stdout, stderr })
}

fn islc(args: &[&str]) -> Output {
    run_with(args, &[], b"", Duration::from_secs(60)).unwrap_or_else(|| panic!("islc {args:?} hung"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn mkfifo(path: &Path) {
    let ok = Command::new("mkfifo").arg(path).status().expect("mkfifo runs").success();
    assert!(ok, "mkfifo {}", path.display());
}

/// A one-line file with `n` dimension errors (`set sK = v <= K s;` repeated).
fn one_line_errors(n: usize) -> String {
    let mut s = String::from("use std::models::bicycle5d; ");
    for k in 0..n {
        s.push_str(&format!("set s{k} = v <= {k} s; "));
    }
    s.push('\n');
    s
}

fn write(dir: &Path, name: &str, content: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, content).expect("write fixture");
    p
}

// ---- diagnostics on long lines -------------------------------------------------------------

/// 40,000 errors on one 1 MB line: every format finishes fast, prints at most 200 diagnostics
/// and says how many it left out; long lines are cut around the span.
#[test]
fn many_errors_on_one_long_line_render_in_linear_time() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "long.isl", &one_line_errors(40_000));
    let f = f.to_str().unwrap();
    for format in ["human", "json", "short", "github"] {
        let start = Instant::now();
        let out =
            run_with(&["check", f, "--format", format], &[], b"", Duration::from_secs(60)).expect("no hang");
        let secs = start.elapsed().as_secs_f64();
        assert_eq!(out.status.code(), Some(1), "{format}");
        assert!(secs < 20.0, "{format}: {secs:.1} s");
        let all = format!("{}{}", text(&out.stdout), text(&out.stderr));
        assert!(all.len() < 2_000_000, "{format}: {} bytes of output", all.len());
        if format == "json" {
            let v: serde_json::Value = serde_json::from_str(&text(&out.stdout)).unwrap();
            assert_eq!(v["diagnostics"].as_array().unwrap().len(), 200);
            assert_eq!(v["errors"], 40_000);
            assert_eq!(v["omitted"], 39_800);
        } else {
            assert!(
                all.contains("and 39800 more diagnostics"),
                "{format}: {}",
                &all[all.len().saturating_sub(500)..]
            );
        }
        if format == "human" {
            assert_eq!(all.matches("[E0203] Error").count(), 200);
            // The last shown error, far into the line, is cut around its span: `…` on both sides.
            let last = all.rfind("[E0203] Error").unwrap();
            let excerpt = all[last..].lines().find(|l| l.starts_with(" 1 │")).unwrap();
            assert!(
                excerpt.contains("…set s199 = v <= 199 s;") || excerpt.contains("set s199 = v <= 199 s"),
                "{excerpt}"
            );
            assert!(excerpt.starts_with(" 1 │ …") && excerpt.ends_with('…'), "{excerpt}");
            assert!(excerpt.chars().count() < 200, "{excerpt}");
        }
    }
}

/// The header of each report names the true line and column, also far into a long line and
/// for a secondary label in another part of the file.
#[test]
fn headers_name_the_true_position_on_long_lines() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "long.isl", &one_line_errors(300));
    let out = islc(&["check", f.to_str().unwrap(), "--color", "never"]);
    let err = text(&out.stderr);
    let short = islc(&["check", f.to_str().unwrap(), "--format", "short"]);
    let cols: Vec<String> = text(&short.stdout)
        .lines()
        .filter(|l| l.contains("error[E0203]"))
        .map(|l| l.split(':').nth(2).unwrap().to_string())
        .collect();
    let headers: Vec<String> = err
        .lines()
        .filter(|l| l.contains("╭─["))
        .map(|l| l.trim().trim_end_matches(" ]").rsplit(':').next().unwrap().to_string())
        .collect();
    assert_eq!(headers.len(), 200);
    assert_eq!(headers, cols[..200]);
}

/// The language server publishes at most 200 diagnostics, fast, for a 340 KB one-line document,
/// then the command line's note on how many it left out.
#[test]
fn lsp_long_line_document_is_fast_and_capped() {
    let doc = one_line_errors(14_000);
    let mut input = Vec::new();
    input.extend(frame(
        &serde_json::json!({"jsonrpc":"2.0","id":1,"method":"initialize","params":{"capabilities":{}}}),
    ));
    input.extend(frame(&serde_json::json!({"jsonrpc":"2.0","method":"initialized","params":{}})));
    input.extend(frame(
        &serde_json::json!({"jsonrpc":"2.0","method":"textDocument/didOpen","params":{"textDocument":{
        "uri":"file:///tmp/long.isl","languageId":"isl","version":1,"text":doc}}}),
    ));
    input.extend(frame(&serde_json::json!({"jsonrpc":"2.0","id":2,"method":"shutdown"})));
    input.extend(frame(&serde_json::json!({"jsonrpc":"2.0","method":"exit"})));
    let start = Instant::now();
    let out = run_with(&["lsp"], &[], &input, Duration::from_secs(60)).expect("no hang");
    assert!(start.elapsed() < Duration::from_secs(20), "{:?}", start.elapsed());
    assert_eq!(out.status.code(), Some(0));
    let msgs = frames(&out.stdout);
    let publish = msgs.iter().find(|m| m["method"] == "textDocument/publishDiagnostics").expect("published");
    let ds = publish["params"]["diagnostics"].as_array().unwrap();
    assert_eq!(ds.len(), 201);
    assert!(ds[..200].iter().all(|d| d["code"] == "E0203"), "{:?}", &ds[..3]);
    assert_eq!(ds[200]["severity"], 3);
    assert!(
        ds[200]["message"].as_str().unwrap().starts_with("and 13800 more diagnostics in `/tmp/long.isl`")
    );
}

// ---- sources: only regular files, bounded -------------------------------------------------

/// A FIFO or `/dev/zero` as a source is refused at once with E0701 (exit 2), in `check`,
/// `fmt --check DIR`, `tlt`, `verify` and through a `use`; nothing hangs or grows memory.
#[test]
fn fifo_and_devices_are_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.isl");
    mkfifo(&fifo);
    let fifo_s = fifo.to_str().unwrap();
    let deadline = Duration::from_secs(20);
    for args in [
        vec!["check", fifo_s],
        vec!["check", "/dev/zero"],
        vec!["tlt", fifo_s],
        vec!["verify", fifo_s, "--no-cache"],
        vec!["fmt", "--check", dir.path().to_str().unwrap()],
        vec!["fmt", "/dev/zero"],
    ] {
        let out = run_with(&args, &[], b"", deadline).unwrap_or_else(|| panic!("{args:?} hung"));
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("error[E0701]"), "{args:?}: {err}");
        assert!(err.contains("not a regular file"), "{args:?}: {err}");
    }
    // A module that is a FIFO: E0222 with the reason, no hang.
    let zero = dir.path().join("zero.isl");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    let main = write(dir.path(), "main.isl", "use \"pipe.isl\";\nuse \"zero.isl\";\n");
    let out = run_with(&["check", main.to_str().unwrap()], &[], b"", deadline).expect("no hang");
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.matches("[E0222]").count(), 2, "{err}");
    assert!(err.contains("FIFO") && err.contains("character device"), "{err}");
}

#[test]
fn oversized_sources_are_refused_with_the_limit_named() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "big.isl", &" ".repeat(2000));
    let out = run_with(
        &["check", f.to_str().unwrap()],
        &[("ISLC_MAX_SOURCE_BYTES", "1000")],
        b"",
        Duration::from_secs(20),
    )
    .expect("no hang");
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("error[E0701]") && err.contains("1000 bytes") && err.contains("ISLC_MAX_SOURCE_BYTES"),
        "{err}"
    );
}

/// `use` of a file that is not `.isl` never reads it, so nothing of it is quoted.
#[test]
fn use_of_a_non_isl_file_quotes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "secret.txt", "root:SECRET-HASH:0:0\n");
    let main = write(dir.path(), "main.isl", "use \"secret.txt\";\n");
    let out = islc(&["check", main.to_str().unwrap(), "--color", "never"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("[E0222]") && err.contains("not an .isl file"), "{err}");
    assert!(!err.contains("SECRET"), "{err}");
}

// ---- non-finite constants -----------------------------------------------------------------

/// `x <= 0 m/0` used to make the constraint vanish ("every vehicle is feasible"): every
/// non-finite constant is E0224 at its span.
#[test]
fn non_finite_constants_are_errors_with_their_span() {
    let dir = tempfile::tempdir().unwrap();
    for (expr, shown) in
        [("0 m / 0", "NaN"), ("ln(0) * 1 m", "-inf"), ("1e308 m * 10", "inf"), ("1 m / (2 - 2)", "inf")]
    {
        let src = std::fs::read_to_string(CROSSING).unwrap().replace(
            "set horizontal = y in [-0.5, 0.5] m;",
            &format!("set horizontal = y in [-0.5, 0.5] m and x <= {expr};"),
        );
        let f = write(dir.path(), "nan.isl", &src);
        let out = islc(&["check", f.to_str().unwrap(), "--format", "short"]);
        let s = text(&out.stdout);
        assert_eq!(out.status.code(), Some(1), "{expr}: {s}");
        let line = s.lines().find(|l| l.contains("[E0224]")).unwrap_or_else(|| panic!("{expr}: {s}"));
        let col: usize = line.split(':').nth(2).unwrap().parse().unwrap();
        let src_line = src.lines().find(|l| l.starts_with("set horizontal")).unwrap();
        assert_eq!(col, src_line.find(expr).unwrap() + 1, "{expr}: {line}");
        let json = islc(&["check", f.to_str().unwrap(), "--format", "json"]);
        assert!(text(&json.stdout).contains(shown), "{expr}");
    }
}

// ---- memory estimate before allocation; CLI bounds ------------------------------------------

/// Grids that cannot fit are refused with E0406 naming the estimate and the limit, before
/// anything is allocated (these used to abort with exit 134).
#[test]
fn huge_grids_are_refused_before_allocating() {
    for grid in ["x=10000000000", "x=65536,y=65536", "x=100000,y=100000"] {
        let out = run_with(
            &["verify", CROSSING, "--no-cache", "--quiet", "--grid", grid],
            &[],
            b"",
            Duration::from_secs(30),
        )
        .unwrap_or_else(|| panic!("{grid} hung"));
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{grid}: {err}");
        assert!(err.contains("[E0406]") && err.contains("physical memory"), "{grid}: {err}");
    }
    let dir = tempfile::tempdir().unwrap();
    let out = islc(&[
        "verify",
        CROSSING,
        "--no-cache",
        "--quiet",
        "--max-memory",
        "100K",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("[E0406]") && err.contains("100.0 KiB set by --max-memory"), "{err}");
}

#[test]
fn grid_scale_threads_and_samples_are_bounded_usage_errors() {
    for args in [
        vec!["verify", CROSSING, "--grid-scale", "1e300"],
        vec!["verify", CROSSING, "--grid-scale", "0"],
        vec!["verify", CROSSING, "--grid-scale", "NaN"],
        vec!["verify", CROSSING, "--threads", "5000"],
        vec!["verify", CROSSING, "--threads", "0"],
        vec!["verify", CROSSING, "--threads", "18446744073709551615"],
        vec!["verify", CROSSING, "--max-memory", "lots"],
        vec!["simulate", "islc-out/none", "--vehicle", "A", "--samples", "18446744073709551615"],
        vec!["simulate", "islc-out/none", "--joint", "--samples", "0"],
    ] {
        let start = Instant::now();
        let out =
            run_with(&args, &[], b"", Duration::from_secs(20)).unwrap_or_else(|| panic!("{args:?} hung"));
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out.stderr));
        assert!(start.elapsed() < Duration::from_secs(10), "{args:?}");
    }
}

#[test]
fn accuracy_accepts_both_spellings_of_very_high() {
    for spelling in ["very-high", "very_high"] {
        let out = islc(&["verify", CROSSING, "--accuracy", spelling, "--max-memory", "1K", "--no-cache"]);
        // Parsed (not a usage error): the run is then refused by the tiny memory limit.
        assert_eq!(out.status.code(), Some(1), "{spelling}: {}", text(&out.stderr));
    }
}

// ---- fmt ----------------------------------------------------------------------------------

/// A write that fails part-way (here: the file size limit, as on a full disk) leaves the
/// original file intact: fmt writes a temporary file, fsyncs and renames.
#[test]
fn fmt_failing_write_leaves_the_original_intact() {
    let dir = tempfile::tempdir().unwrap();
    // Badly laid out and well over the 4 KiB file size limit once formatted.
    let original = std::fs::read_to_string(CROSSING).unwrap().replace("\n    ", "\n  ")
        + &(0..200).map(|k| format!("set   extra{k} = x in [0,1] m;\n")).collect::<String>();
    let f = write(dir.path(), "big.isl", &original);
    let script = format!("trap '' XFSZ; ulimit -f 4; exec {BIN} fmt {}", f.display());
    let out = Command::new("sh").arg("-c").arg(&script).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert_eq!(std::fs::read_to_string(&f).unwrap(), original, "the source must be untouched");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers.len(), 1, "no temporary file left behind: {leftovers:?}");
    // Without the limit it formats, keeping the permissions.
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o640)).unwrap();
    let out = islc(&["fmt", f.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_ne!(std::fs::read_to_string(&f).unwrap(), original);
    assert_eq!(std::fs::metadata(&f).unwrap().permissions().mode() & 0o777, 0o640);
}

/// fmt refuses a file with check errors (E0103 from an overflowing unit exponent here), and
/// a comment inside a set expression neither becomes part of the set's name nor blocks fmt.
#[test]
fn fmt_refuses_files_with_errors_and_keeps_set_names() {
    let dir = tempfile::tempdir().unwrap();
    let bad =
        std::fs::read_to_string(CROSSING).unwrap().replace("max_speed = 1.5 m/s", "max_speed = 1.5 m/s^999")
            + "set   messy=x in [0,1] m;\n";
    let f = write(dir.path(), "bad.isl", &bad);
    let out = islc(&["fmt", f.to_str().unwrap()]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("[E0103]") && err.contains("not formatted"), "{err}");
    assert_eq!(std::fs::read_to_string(&f).unwrap(), bad);

    let good = std::fs::read_to_string(CROSSING)
        .unwrap()
        .replace(
            "spec eventually exit_a and always horizontal;",
            "spec eventually exit_a /* c */ and always horizontal;",
        )
        .replace("entry entry_b depart", "entry entry_b /* from the south */ depart");
    let f = write(dir.path(), "good.isl", &(good.clone() + "set   messy=x in [0,1] m;\n"));
    let out = islc(&["fmt", f.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let formatted = std::fs::read_to_string(&f).unwrap();
    assert!(formatted.contains("/* c */") && formatted.contains("/* from the south */"), "{formatted}");
    let report = islc(&["tlt", f.to_str().unwrap(), "--format", "json"]);
    assert!(!text(&report.stdout).contains("/*"), "a comment became part of a name");
}

// ---- LSP ----------------------------------------------------------------------------------

fn frame(v: &serde_json::Value) -> Vec<u8> {
    let body = v.to_string();
    format!("Content-Length: {}\r\n\r\n{body}", body.len()).into_bytes()
}

/// Parse every frame the server wrote.
fn frames(mut b: &[u8]) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    while let Some(i) = b.windows(4).position(|w| w == b"\r\n\r\n") {
        let head = String::from_utf8_lossy(&b[..i]).to_string();
        let n: usize = head.trim().trim_start_matches("Content-Length:").trim().parse().expect("length");
        out.push(serde_json::from_slice(&b[i + 4..i + 4 + n]).expect("json"));
        b = &b[i + 4 + n..];
    }
    out
}

/// Every malformed frame is answered with a JSON-RPC error and the server keeps serving: the
/// hover after them is answered and shutdown/exit ends with code 0.
#[test]
fn lsp_survives_malformed_frames() {
    let mut input = frame(
        &serde_json::json!({"jsonrpc":"2.0","id":1,"method":"initialize","params":{"capabilities":{}}}),
    );
    input.extend(frame(&serde_json::json!({"jsonrpc":"2.0","method":"initialized","params":{}})));
    let raw = |s: &str| s.as_bytes().to_vec();
    let body = |s: &str| format!("Content-Length: {}\r\n\r\n{s}", s.len()).into_bytes();
    let bad: Vec<Vec<u8>> = vec![
        raw("Content-Length: abc\r\n\r\n"),
        raw("Content-Length: 99999999999999999999\r\n\r\n"),
        raw("Content-Length: 999999999999\r\n\r\n"),
        raw("Content-Type: application/json\r\n\r\n"),
        raw("no colon here\r\n\r\n"),
        body("{\"jsonrpc\":\"2.0\",\"id\":5,"),
        body("\u{7f}\u{1}garbage"),
        body("{\"jsonrpc\":\"2.0\",\"id\":6}"),
        body("{\"jsonrpc\":\"2.0\",\"id\":{\"x\":1},\"method\":\"textDocument/hover\"}"),
        body("[]"),
        body("{\"jsonrpc\":\"2.0\",\"method\":\"textDocument/didOpen\",\"params\":{\"textDocument\":5}}"),
        body("{\"jsonrpc\":\"2.0\",\"id\":7,\"method\":\"textDocument/hover\",\"params\":[1,2]}"),
    ];
    for b in &bad {
        input.extend(b);
    }
    input.extend(frame(&serde_json::json!({"jsonrpc":"2.0","id":8,"method":"textDocument/hover",
        "params":{"textDocument":{"uri":"file:///x.isl"},"position":{"line":0,"character":0}}})));
    input.extend(frame(&serde_json::json!({"jsonrpc":"2.0","id":9,"method":"shutdown"})));
    input.extend(frame(&serde_json::json!({"jsonrpc":"2.0","method":"exit"})));
    let out = run_with(&["lsp"], &[], &input, Duration::from_secs(30)).expect("no hang");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let msgs = frames(&out.stdout);
    let errors: Vec<_> = msgs.iter().filter(|m| m.get("error").is_some()).collect();
    // Ten malformed frames get an error each; the hover with bad params is answered (null).
    assert_eq!(errors.len(), 10, "{msgs:#?}");
    assert!(errors.iter().all(|e| [-32700, -32600].contains(&e["error"]["code"].as_i64().unwrap())));
    assert!(msgs.iter().any(|m| m["id"] == 7), "{msgs:#?}");
    assert!(msgs.iter().any(|m| m["id"] == 8 && m.get("result").is_some()), "{msgs:#?}");
    assert!(msgs.iter().any(|m| m["id"] == 9), "{msgs:#?}");
}

/// didOpen of a document whose `use` names a FIFO answers with diagnostics, not a hang.
#[test]
fn lsp_did_open_with_a_fifo_module_does_not_hang() {
    let dir = tempfile::tempdir().unwrap();
    mkfifo(&dir.path().join("pipe.isl"));
    let uri = format!("file://{}/main.isl", dir.path().display());
    let mut input = frame(
        &serde_json::json!({"jsonrpc":"2.0","id":1,"method":"initialize","params":{"capabilities":{}}}),
    );
    input.extend(frame(&serde_json::json!({"jsonrpc":"2.0","method":"initialized","params":{}})));
    input.extend(frame(
        &serde_json::json!({"jsonrpc":"2.0","method":"textDocument/didOpen","params":{"textDocument":{
        "uri":uri,"languageId":"isl","version":1,"text":"use \"pipe.isl\";\n"}}}),
    ));
    input.extend(frame(&serde_json::json!({"jsonrpc":"2.0","id":2,"method":"shutdown"})));
    input.extend(frame(&serde_json::json!({"jsonrpc":"2.0","method":"exit"})));
    let out = run_with(&["lsp"], &[], &input, Duration::from_secs(20)).expect("no hang");
    let msgs = frames(&out.stdout);
    let publish = msgs.iter().find(|m| m["method"] == "textDocument/publishDiagnostics").expect("published");
    assert_eq!(publish["params"]["diagnostics"][0]["code"], "E0222", "{publish}");
}

// ---- check scales linearly with the vehicle count ----------------------------------------

fn vehicles(n: usize, priority: bool) -> String {
    let src = std::fs::read_to_string(CROSSING).unwrap();
    let mut out = src[..src.find("priority A > B;").unwrap()].to_string();
    if priority {
        out.push_str(&format!(
            "priority {};\n",
            (0..n).map(|i| format!("V{i}")).collect::<Vec<_>>().join(" > ")
        ));
    }
    for i in 0..n {
        out.push_str(&format!(
            "vehicle V{i}: single_integrator {{ entry entry_b depart in [0 s, 2 s]; \
             exit exit_b arrive within 1 s of earliest; spec ◇ exit_b ∧ □ vertical; }}\n"
        ));
    }
    out
}

/// 6,000 vehicles without a priority line took 49.5 s (the stand-in order was rebuilt per
/// vehicle, quadratically): now the front end is linear.
#[test]
fn check_of_many_vehicles_without_priority_is_fast() {
    let dir = tempfile::tempdir().unwrap();
    let f = write(dir.path(), "many.isl", &vehicles(6000, false));
    let start = Instant::now();
    let out =
        run_with(&["check", f.to_str().unwrap(), "--format", "short"], &[], b"", Duration::from_secs(60))
            .expect("no hang");
    let secs = start.elapsed().as_secs_f64();
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stdout).contains("[E0214]: no priority order"));
    assert!(secs < 10.0, "{secs:.1} s");
}

/// A priority order that leaves out `B` and names an unknown `E` suggests `B`.
#[test]
fn priority_did_you_mean_is_the_vehicle_left_out() {
    let dir = tempfile::tempdir().unwrap();
    let src = std::fs::read_to_string(CROSSING).unwrap().replace("priority A > B;", "priority A > E;");
    let f = write(dir.path(), "p.isl", &src);
    let out = islc(&["check", f.to_str().unwrap(), "--format", "json"]);
    let v: serde_json::Value = serde_json::from_str(&text(&out.stdout)).unwrap();
    let unknown =
        v["diagnostics"].as_array().unwrap().iter().find(|d| d["message"] == "unknown vehicle `E`").unwrap();
    assert_eq!(unknown["help"][0], "did you mean `B`? (the order does not name it)", "{unknown}");
}

// ---- cache and results directory ----------------------------------------------------------

/// A verify that fails at check renames the previous run's report and manifest to `*.stale`;
/// a successful run says how much it wrote, and `islc cache gc` trims the cache to a limit.
#[test]
fn failed_verify_marks_old_results_stale_and_runs_report_their_size() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let cache = dir.path().join("cache");
    let (o, c) = (out.to_str().unwrap(), cache.to_str().unwrap());
    let run = islc(&["verify", CROSSING, "--out", o, "--cache", c, "--quiet"]);
    let stdout = text(&run.stdout);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run.stderr));
    assert!(stdout.contains(&format!("results in {o} (")), "{stdout}");
    assert!(
        stdout.contains(&format!("cache {c}: ")) && stdout.contains("more than before this run"),
        "{stdout}"
    );
    // A stale temporary of a killed run in the results directory is reclaimed by the next run.
    let tmp = out.join(".tmp-killed");
    std::fs::write(&tmp, b"partial").unwrap();
    let old = std::time::SystemTime::now() - Duration::from_secs(3600);
    std::fs::File::options().write(true).open(&tmp).unwrap().set_modified(old).unwrap();

    let bad = write(
        dir.path(),
        "bad.isl",
        &std::fs::read_to_string(CROSSING).unwrap().replace("set vertical", "set vertical = ;\nset v2"),
    );
    let failed = islc(&["verify", bad.to_str().unwrap(), "--out", o, "--cache", c, "--quiet"]);
    assert_eq!(failed.status.code(), Some(1));
    assert!(text(&failed.stderr).contains("out of date"), "{}", text(&failed.stderr));
    assert!(!out.join("report.json").exists() && out.join("report.json.stale").exists());
    assert!(!out.join("manifest.json").exists() && out.join("manifest.json.stale").exists());
    let plot = islc(&["plot", o, "--out", dir.path().join("fig").to_str().unwrap()]);
    assert_eq!(plot.status.code(), Some(1), "stale results are not read as current");

    let again = islc(&["verify", CROSSING, "--out", o, "--cache", c, "--quiet"]);
    assert_eq!(again.status.code(), Some(0));
    assert!(!tmp.exists(), "the killed run's temporary is removed");

    let gc = islc(&["cache", "gc", "--cache", c, "--max", "1K", "--format", "json"]);
    let v: serde_json::Value = serde_json::from_str(&text(&gc.stdout)).unwrap();
    assert!(v["evicted"].as_u64().unwrap() >= 1 && v["kept_bytes"].as_u64().unwrap() <= 1024, "{v}");
    let listed = islc(&["cache", "list", "--cache", c, "--format", "json"]);
    let v: serde_json::Value = serde_json::from_str(&text(&listed.stdout)).unwrap();
    assert_eq!(v["total_bytes"], 0);
}

/// A FIFO in place of a cache entry: verify warns (W0501), recomputes and replaces it.
#[test]
fn verify_with_a_fifo_in_the_cache_does_not_hang() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let c = cache.to_str().unwrap();
    let out = dir.path().join("out");
    let first = islc(&["verify", CROSSING, "--out", out.to_str().unwrap(), "--cache", c, "--quiet"]);
    assert_eq!(first.status.code(), Some(0));
    let entry = std::fs::read_dir(&cache)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "tube"))
        .unwrap();
    std::fs::remove_file(&entry).unwrap();
    mkfifo(&entry);
    let second = run_with(
        &["verify", CROSSING, "--out", out.to_str().unwrap(), "--cache", c, "--quiet"],
        &[],
        b"",
        Duration::from_secs(60),
    )
    .expect("no hang on a FIFO entry");
    assert_eq!(second.status.code(), Some(0), "{}", text(&second.stderr));
    assert!(text(&second.stderr).contains("W0501"), "{}", text(&second.stderr));
    assert!(entry.is_file(), "the FIFO was replaced by an entry");
}

// ---- results directories as untrusted input ------------------------------------------------

fn verified(dir: &Path) -> PathBuf {
    let out = dir.join("res");
    let run = islc(&["verify", CROSSING, "--out", out.to_str().unwrap(), "--no-cache", "--quiet"]);
    assert_eq!(run.status.code(), Some(0), "{}", text(&run.stderr));
    out
}

fn edit_manifest(res: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let p = res.join("manifest.json");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&p, v.to_string()).unwrap();
}

/// A manifest naming a vehicle `../../x` or a tube file outside the directory is refused by
/// plot, query and simulate; nothing is written outside `--out`.
#[test]
fn results_names_cannot_escape_the_directory() {
    let dir = tempfile::tempdir().unwrap();
    let res = verified(dir.path());
    let fig = dir.path().join("a/b/fig");
    let escaped = dir.path().join("a/evil.png");
    let evil = "../../evil";
    edit_manifest(&res, |v| {
        v["vehicles"][0] = serde_json::json!(evil);
        for t in v["tubes"].as_array_mut().unwrap() {
            if t["vehicle"] == "A" {
                t["vehicle"] = serde_json::json!(evil);
            }
        }
    });
    let plot = islc(&["plot", res.to_str().unwrap(), "--out", fig.to_str().unwrap()]);
    let err = text(&plot.stderr);
    assert_eq!(plot.status.code(), Some(1), "{err}");
    assert!(err.contains("not a plain identifier"), "{err}");
    assert!(!escaped.exists());
    let res2 = verified(&dir.path().join("2"));
    edit_manifest(&res2, |v| v["tubes"][0]["file"] = serde_json::json!("../../../../etc/passwd.npy"));
    for args in [
        vec!["plot", res2.to_str().unwrap()],
        vec!["query", res2.to_str().unwrap(), "--vehicle", "A", "--state", "x=0,y=0", "--time", "0s"],
        vec!["simulate", res2.to_str().unwrap(), "--vehicle", "A", "--samples", "2"],
    ] {
        let out = islc(&args);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("not a plain .npy file name"), "{args:?}: {err}");
    }
}

/// An `.npy` whose header claims a huge shape, or a FIFO in place of an `.npy`, is refused at
/// once (these aborted on a 4 PB allocation or hung).
#[test]
fn hostile_npy_files_are_refused_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    let res = verified(dir.path());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("manifest.json")).unwrap()).unwrap();
    let file = v["tubes"][0]["file"].as_str().unwrap().to_string();
    let path = res.join(&file);
    let bytes = std::fs::read(&path).unwrap();
    let header_end = bytes.iter().position(|&b| b == b'\n').unwrap();
    let header = String::from_utf8_lossy(&bytes[..header_end]).to_string();
    let start = header.find("'shape': (").unwrap() + "'shape': (".len();
    let end = start + header[start..].find(')').unwrap();
    let claimed = format!("{}1000000, 1000000, 1000{}", &header[..start], &header[end..]);
    let mut forged = claimed.into_bytes();
    forged.truncate(header_end);
    let mut out = bytes[..10].to_vec();
    out.extend(&forged[10..]);
    while out.len() < header_end {
        out.push(b' ');
    }
    out.extend(&bytes[header_end..]);
    std::fs::write(&path, &out).unwrap();
    let plot =
        run_with(&["plot", res.to_str().unwrap()], &[], b"", Duration::from_secs(30)).expect("no hang");
    let err = text(&plot.stderr);
    assert_eq!(plot.status.code(), Some(1), "{err}");
    assert!(err.contains("does not match"), "{err}");
    std::fs::remove_file(&path).unwrap();
    mkfifo(&path);
    let plot = run_with(&["plot", res.to_str().unwrap()], &[], b"", Duration::from_secs(30))
        .expect("no hang on a FIFO");
    let err = text(&plot.stderr);
    assert_eq!(plot.status.code(), Some(1), "{err}");
    assert!(err.contains("not a regular file"), "{err}");
}

/// `islc ... | head`: a closed stdout is a normal end, not a panic.
#[test]
fn closed_stdout_is_a_normal_end() {
    let dir = tempfile::tempdir().unwrap();
    // `cache list` prints with `println!`: a few thousand (unusable) entries are far more than
    // a pipe buffer holds.
    let cache = dir.path().join("cache");
    std::fs::create_dir(&cache).unwrap();
    for k in 0..3000 {
        std::fs::write(cache.join(format!("{k:064x}.v1.tube")), b"junk").unwrap();
    }
    let f = write(dir.path(), "long.isl", &one_line_errors(3000));
    for args in [
        vec!["cache", "list", "--cache", cache.to_str().unwrap(), "--format", "json"],
        vec!["cache", "list", "--cache", cache.to_str().unwrap()],
        vec!["check", f.to_str().unwrap(), "--format", "short"],
    ] {
        let mut child =
            Command::new(BIN).args(&args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        let mut out = child.stdout.take().unwrap();
        let mut first = [0u8; 16];
        out.read_exact(&mut first).unwrap();
        drop(out); // the reader goes away, as `head -c 16` does
        let mut err = String::new();
        child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
        let status = child.wait().unwrap();
        assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{args:?}: {err}");
        assert!(status.code().is_some(), "{args:?}: killed by a signal");
    }
}

/// `v >= 0.3 mps`: one error, the unknown unit, with the unit meant; no dimension cascade.
#[test]
fn a_misspelt_unit_is_one_error_with_the_unit_meant() {
    let dir = tempfile::tempdir().unwrap();
    let src =
        std::fs::read_to_string(CROSSING).unwrap().replacen("max_speed = 1.5 m/s", "max_speed = 1.5 mps", 1);
    let f = write(dir.path(), "u.isl", &src);
    let out = islc(&["check", f.to_str().unwrap(), "--format", "json"]);
    let v: serde_json::Value = serde_json::from_str(&text(&out.stdout)).unwrap();
    let ds = v["diagnostics"].as_array().unwrap();
    assert_eq!(ds.len(), 1, "{ds:#?}");
    assert_eq!(ds[0]["code"], "E0103");
    assert_eq!(ds[0]["help"][0], "did you mean `m/s`?");
}

/// Forgetting `use std::models::bicycle5d;` gave 27 errors with the fix at the 24th: now one
/// error, with the fix, and a note on what was left out.
#[test]
fn a_forgotten_model_use_is_one_error_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let src: String = std::fs::read_to_string("examples/t_intersection.isl")
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("use std::models"))
        .map(|l| format!("{l}\n"))
        .collect();
    let f = write(dir.path(), "nouse.isl", &src);
    let out = islc(&["check", f.to_str().unwrap(), "--format", "json"]);
    let v: serde_json::Value = serde_json::from_str(&text(&out.stdout)).unwrap();
    let ds = v["diagnostics"].as_array().unwrap();
    assert_eq!(ds.len(), 1, "{ds:#?}");
    assert_eq!(ds[0]["help"][0], "the standard library has it: add `use std::models::bicycle5d;`");
    assert!(ds[0]["notes"][0].as_str().unwrap().contains("follow-on errors"));
    assert_eq!(out.status.code(), Some(1));
}

/// A secondary label above the primary in the same file gets its own header with its own
/// position (ariadne repeated the primary's `17:5` above line 4).
#[test]
fn secondary_label_headers_name_their_own_position() {
    let dir = tempfile::tempdir().unwrap();
    let src = format!(
        "use std::models::single_integrator;\ngrid single_integrator {{ x: [-2, 2] m / 41; y: [-2, 2] m / 41; }}\n\
         horizon 4 s every 0.2 s;\nset a = x >= 0 m;\n{}set a = y >= 0 m;\n",
        "\n".repeat(12)
    );
    let f = write(dir.path(), "dup.isl", &src);
    let out = islc(&["check", f.to_str().unwrap(), "--color", "never"]);
    let err = text(&out.stderr);
    let headers: Vec<&str> = err.lines().filter(|l| l.contains("─[ ")).collect();
    assert_eq!(headers.len(), 2, "{err}");
    assert!(headers[0].contains("dup.isl:17:5 ]") && headers[0].contains('╭'), "{err}");
    assert!(headers[1].contains("dup.isl:4:5 ]") && headers[1].contains('├'), "{err}");
}

/// Run `islc check --format short FILE` to its end (at most 120 s): its wall time and the peak
/// resident memory (`VmHWM`, KiB) last read from `/proc` while it ran (`None` off Linux).
fn timed_check(file: &Path) -> (Output, f64, Option<u64>) {
    let mut child = Command::new(BIN)
        .args(["check", file.to_str().unwrap(), "--format", "short"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("islc starts");
    let start = Instant::now();
    let mut out = child.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = out.read_to_end(&mut v);
        v
    });
    let status_file = format!("/proc/{}/status", child.id());
    let mut peak = None;
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if let Some(kb) = std::fs::read_to_string(&status_file).ok().and_then(|t| {
            t.lines().find_map(|l| l.strip_prefix("VmHWM:")?.trim().strip_suffix("kB")?.trim().parse().ok())
        }) {
            peak = Some(kb);
        }
        assert!(start.elapsed() < Duration::from_secs(120), "islc check {} hung", file.display());
        std::thread::sleep(Duration::from_millis(5));
    };
    let secs = start.elapsed().as_secs_f64();
    let mut stderr = Vec::new();
    let _ = child.stderr.take().expect("stderr").read_to_end(&mut stderr);
    (Output { status, stdout: reader.join().expect("stdout"), stderr }, secs, peak)
}

/// Vehicles named in a `priority` line (issue 31 measured 34.9 s and 2.0 GB for 6,000, growing
/// quadratically: each vehicle's plan listed every other user of their shared offline tube).
/// Now `check` is linear. The test asserts what does not depend on the machine's load: the
/// answer, and the peak memory (linear: 30 MB for 1,500 and 91 MB for 6,000; the quadratic build
/// peaked at 0.15 and 2.0 GB), bounded at 400 MiB, four times the linear peak. The time ratio
/// (linear 4, quadratic 9 to 20) is measured by `cargo bench --bench frontend`, which prints it:
/// a wall-clock ratio asserted here failed on a loaded CI runner (6.4 for a linear build).
#[test]
fn check_of_many_vehicles_in_a_priority_is_linear() {
    let dir = tempfile::tempdir().unwrap();
    let mut best = Vec::new();
    for n in [1500, 6000] {
        let f = write(dir.path(), &format!("many{n}.isl"), &vehicles(n, true));
        let mut runs = Vec::new();
        for _ in 0..3 {
            let (out, secs, peak) = timed_check(&f);
            assert_eq!(out.status.code(), Some(0), "{}", text(&out.stdout));
            assert!(!text(&out.stdout).contains("error["), "{}", text(&out.stdout));
            runs.push((secs, peak));
        }
        let secs = runs.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
        let peak = runs.iter().filter_map(|r| r.1).min();
        best.push((n, secs, peak));
    }
    let [(_, _, m_small), (_, t_large, m_large)] = best[..] else { unreachable!() };
    // A hang guard only (normal: under 1 s); the complexity is asserted through the memory.
    assert!(t_large < 60.0, "{t_large:.1} s");
    assert!(m_large.is_some() || !cfg!(target_os = "linux"), "VmHWM was never read");
    if let (Some(small), Some(large)) = (m_small, m_large) {
        // Linear: about 15 KiB a vehicle above a 10 MiB base. Quadratic was 2 GB.
        assert!(
            large < 400 * 1024,
            "6,000 vehicles peaked at {} MiB (1,500: {} MiB)",
            large / 1024,
            small / 1024
        );
    }
}

// ---- the manager (`islc serve`) refuses what it cannot serve, before it listens -----------

/// A file with no vehicle passes `check`; `serve` said "E0001 … this is a bug in islc". Now:
/// E0801, exit 1, nothing listened.
#[test]
fn serve_refuses_a_file_with_no_vehicle_with_e0801() {
    let dir = tempfile::tempdir().unwrap();
    let src = "use std::models::single_integrator;\n\
               grid single_integrator { x: [-2, 2] m / 11; y: [-2, 2] m / 11; }\n\
               horizon 2 s every 0.2 s;\n";
    let f = write(dir.path(), "empty.isl", src);
    let checked = islc(&["check", f.to_str().unwrap()]);
    assert_eq!(checked.status.code(), Some(0), "{}", text(&checked.stdout));
    let db = dir.path().join("m.db");
    let args =
        ["serve", f.to_str().unwrap(), "--db", db.to_str().unwrap(), "--no-cache", "--listen", "127.0.0.1:0"];
    let out = run_with(&args, &[], b"", Duration::from_secs(60)).expect("it exits, not serves");
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("E0801") && !stderr.contains("bug in islc"), "{stderr}");
    assert!(!text(&out.stdout).contains("listening"), "refused before it listens");
}

/// A database another manager holds, a read-only one and one with `meta.latest = 'NaN'` are
/// refused at start with E0802 (exit 1), before the manager listens.
#[test]
fn serve_refuses_a_database_it_cannot_own_with_e0802() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("m.db");
    let lock = dir.path().join("m.db.lock");
    // Held: another process holds the lock file (`flock` keeps it while `sleep` runs).
    std::fs::write(&lock, "").unwrap();
    let mut holder = Command::new("flock")
        .args(["-x", lock.to_str().unwrap(), "sleep", "30"])
        .spawn()
        .expect("flock runs");
    std::thread::sleep(Duration::from_millis(300));
    let args = ["serve", CROSSING, "--db", db.to_str().unwrap(), "--no-cache", "--listen", "127.0.0.1:0"];
    let out = run_with(&args, &[], b"", Duration::from_secs(120)).expect("it exits, not serves");
    let _ = holder.kill();
    let _ = holder.wait();
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("E0802") && stderr.contains("in use by another manager"), "{stderr}");
    assert!(!text(&out.stdout).contains("listening"), "{}", text(&out.stdout));
}

// ---- the Python package's results reader -------------------------------------------------

use islc::api;

/// The Python package's `open_results` reads through `islc::api::results`: a manifest naming a file
/// outside the directory, a vehicle that is a path, or a FIFO in place of a `.npy` is
/// refused (before, it read `../base/x.npy` and `/etc/passwd`, and hung on the FIFO).
#[cfg(unix)]
#[test]
fn results_reads_a_directory_as_untrusted_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("out");
    let mut r = api::VerifyRequest::new("examples/crossing_2d.isl");
    r.grid = Some("x=11,y=11".into());
    r.accuracy = islc::hj::Accuracy::Low;
    r.cache = api::CacheChoice::Off;
    r.out = Some(out.clone());
    api::verify_path(&r).expect("verified");
    let good = api::results(&out).expect("a clean directory reads");
    assert!(good["manifest"]["tubes"].as_array().is_some_and(|t| !t.is_empty()), "{good}");
    assert_eq!(good["axes"], api::result_axes(&out).expect("axes"));
    let manifest = out.join("manifest.json");
    let text = std::fs::read_to_string(&manifest).expect("manifest");
    let tampered = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut m: serde_json::Value = serde_json::from_str(&text).expect("json");
        f(&mut m);
        std::fs::write(&manifest, m.to_string()).expect("write");
    };
    let refused = |what: &str, needle: &str| {
        for e in [api::results(&out).err(), api::result_axes(&out).err()] {
            assert!(matches!(&e, Some(api::ApiError::Io(m)) if m.contains(needle)), "{what}: {e:?}");
        }
    };
    for file in ["../base/x.npy", "/etc/passwd"] {
        tampered(&|m| m["tubes"][0]["file"] = serde_json::json!(file));
        refused(file, "not a plain .npy file name");
    }
    tampered(&|m| {
        let old = m["vehicles"][0].clone();
        m["vehicles"][0] = serde_json::json!("../../x");
        for list in ["tubes", "regions"] {
            for e in m[list].as_array_mut().into_iter().flatten() {
                if e["vehicle"] == old {
                    e["vehicle"] = serde_json::json!("../../x");
                }
            }
        }
    });
    refused("vehicle", "not a plain identifier");
    std::fs::write(&manifest, &text).expect("restore");
    let npy: serde_json::Value = serde_json::from_str(&text).expect("json");
    let npy = out.join(npy["tubes"][0]["file"].as_str().expect("a file"));
    std::fs::remove_file(&npy).expect("rm");
    assert!(std::process::Command::new("mkfifo").arg(&npy).status().expect("mkfifo").success());
    refused("fifo", "not a regular file");
}
