//! `islc lsp` driven as an editor drives it: the real binary over stdio, JSON-RPC with
//! `Content-Length` framing. Checks diagnostics (code, message, UTF-16 range on a line with
//! `◇ ∧ □ ∨`), hover, go to definition (in the document and into the stdlib), document
//! symbols, completion, formatting, robustness on half-typed text, and shutdown/exit.

use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

struct Client {
    child: Child,
    stdin: ChildStdin,
    rx: Receiver<Value>,
    next_id: i64,
}

fn read_message(r: &mut impl BufRead) -> Option<Value> {
    let mut len = None;
    loop {
        let mut line = String::new();
        if r.read_line(&mut line).ok()? == 0 {
            return None;
        }
        let line = line.trim_end();
        if line.is_empty() {
            break;
        }
        if let Some(v) = line.strip_prefix("Content-Length: ") {
            len = v.parse::<usize>().ok();
        }
    }
    let mut buf = vec![0; len?];
    r.read_exact(&mut buf).ok()?;
    serde_json::from_slice(&buf).ok()
}

impl Client {
    fn start() -> Client {
        let mut child = Command::new(env!("CARGO_BIN_EXE_islc"))
            .arg("lsp")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("islc lsp starts");
        let stdin = child.stdin.take().expect("stdin");
        let stdout = child.stdout.take().expect("stdout");
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let mut r = BufReader::new(stdout);
            while let Some(m) = read_message(&mut r) {
                if tx.send(m).is_err() {
                    break;
                }
            }
        });
        Client { child, stdin, rx, next_id: 1 }
    }

    fn send(&mut self, v: Value) {
        let body = serde_json::to_string(&v).expect("json");
        write!(self.stdin, "Content-Length: {}\r\n\r\n{body}", body.len()).expect("write");
        self.stdin.flush().expect("flush");
    }

    fn notify(&mut self, method: &str, params: Value) {
        self.send(json!({"jsonrpc": "2.0", "method": method, "params": params}));
    }

    fn recv(&self) -> Value {
        self.rx.recv_timeout(Duration::from_secs(30)).expect("the server answers within 30 s")
    }

    /// Send a request and return its result (notifications in between are skipped).
    fn request(&mut self, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        self.send(json!({"jsonrpc": "2.0", "id": id, "method": method, "params": params}));
        loop {
            let m = self.recv();
            if m.get("id") == Some(&json!(id)) {
                assert!(m.get("error").is_none(), "{method} failed: {m}");
                return m["result"].clone();
            }
        }
    }

    fn diagnostics(&self, uri: &str) -> Vec<Value> {
        loop {
            let m = self.recv();
            if m["method"] == "textDocument/publishDiagnostics" && m["params"]["uri"] == uri {
                return m["params"]["diagnostics"].as_array().cloned().unwrap_or_default();
            }
        }
    }
}

fn pos(uri: &str, line: usize, character: usize) -> Value {
    json!({"textDocument": {"uri": uri}, "position": {"line": line, "character": character}})
}

#[test]
fn editor_session() {
    let example = std::fs::read_to_string("examples/t_intersection.isl").expect("example");
    let bad_line =
        "    spec ◇ exit1 ∧ □ (stem_northbound ∨ west_arm_westbound ∨ crossing) ∧ □ ¬conflict(higher);";
    assert!(example.contains(bad_line), "the example still has V2's Unicode spec");
    let text = example.replace(bad_line, &bad_line.replace("crossing)", "crosing)"));
    let line = text.lines().position(|l| l.contains("crosing)")).expect("line");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("t.isl");
    std::fs::write(&path, &text).expect("write");
    let uri = format!("file://{}", path.display());

    let mut c = Client::start();
    let init = c.request("initialize", json!({"processId": null, "rootUri": null, "capabilities": {}}));
    let caps = &init["capabilities"];
    for cap in ["hoverProvider", "definitionProvider", "documentSymbolProvider", "documentFormattingProvider"]
    {
        assert_eq!(caps[cap], json!(true), "{cap}: {init}");
    }
    c.notify("initialized", json!({}));
    c.notify(
        "textDocument/didOpen",
        json!({"textDocument": {"uri": uri, "languageId": "isl", "version": 1, "text": text}}),
    );

    // Diagnostics: the unknown name, at UTF-16 column 61 (byte column 71: ◇ ∧ □ ∨ ∨ are 3 bytes).
    let diags = c.diagnostics(&uri);
    assert_eq!(diags.len(), 1, "{diags:?}");
    let d = &diags[0];
    assert_eq!(d["severity"], 1);
    assert!(d["code"].as_str().is_some_and(|s| s.starts_with("E02")), "{d}");
    assert!(d["message"].as_str().is_some_and(|m| m.contains("crosing") && m.contains("crossing")), "{d}");
    assert_eq!(d["range"]["start"], json!({"line": line, "character": 61}), "{d}");
    assert_eq!(d["range"]["end"], json!({"line": line, "character": 68}), "{d}");

    // Hover at UTF-16 column 45 of that line: inside `west_arm_westbound` (a byte offset would
    // land in `stem_northbound`).
    let h = c.request("textDocument/hover", pos(&uri, line, 45));
    let md = h["contents"]["value"].as_str().unwrap_or_default().to_string();
    assert!(md.contains("**set** `west_arm_westbound`"), "{h}");
    assert_eq!(h["range"]["start"], json!({"line": line, "character": 40}), "{h}");

    // Hover on a state variable used in a set: kind, model, dimension and unit.
    let (xl, xc) = find(&text, "set west_arm = x", 15);
    let h = c.request("textDocument/hover", pos(&uri, xl, xc));
    let md = h["contents"]["value"].as_str().unwrap_or_default();
    assert!(md.contains("**state variable** `x` of model `bicycle5d`"), "{md}");
    assert!(md.contains("dimension `length`, unit `m`"), "{md}");
    assert!(md.contains("<stdlib/models/bicycle5d.isl>"), "{md}");

    // A named model argument and a vehicle in the priority order.
    let (wl, wc) = find(&text, "bicycle5d(wheelbase", 12);
    let md = c.request("textDocument/hover", pos(&uri, wl, wc))["contents"]["value"]
        .as_str()
        .unwrap_or_default()
        .to_string();
    assert!(md.contains("**model parameter** `wheelbase` of model `bicycle5d`"), "{md}");
    assert!(md.contains("dimension `length`, unit `m`") && md.contains("0.32 m"), "{md}");
    let (pl, pc) = find(&text, "priority V1 > V2", 15);
    let def = c.request("textDocument/definition", pos(&uri, pl, pc));
    let (v2l, v2c) = find(&text, "vehicle V2", 8);
    assert_eq!(def["range"]["start"], json!({"line": v2l, "character": v2c}), "{def}");

    // Definition in the document.
    let def = c.request("textDocument/definition", pos(&uri, line, 45));
    assert_eq!(def["uri"], json!(uri));
    let (dl, dc) = find(&text, "set west_arm_westbound", 4);
    assert_eq!(def["range"]["start"], json!({"line": dl, "character": dc}), "{def}");

    // Definition into the stdlib: a materialized copy with the model at the returned range.
    let (vl, vc) = find(&text, "vehicle V1: bicycle5d", 13);
    let def = c.request("textDocument/definition", pos(&uri, vl, vc));
    let target = def["uri"].as_str().unwrap_or_default();
    assert!(target.starts_with("file://") && target.ends_with("/models/bicycle5d.isl"), "{def}");
    let copy = std::fs::read_to_string(target.trim_start_matches("file://")).expect("stdlib copy exists");
    let l = def["range"]["start"]["line"].as_u64().unwrap_or(0) as usize;
    let c0 = def["range"]["start"]["character"].as_u64().unwrap_or(0) as usize;
    assert!(copy.lines().nth(l).is_some_and(|s| s[c0..].starts_with("bicycle5d")), "{def}");

    // Definition and hover on the `use` path: the module's source.
    let (ul, uc) = find(&text, "use std::models::bicycle5d;", 18);
    let def = c.request("textDocument/definition", pos(&uri, ul, uc));
    assert_eq!(def["uri"], json!(target), "{def}");
    assert_eq!(def["range"]["start"], json!({"line": 0, "character": 0}), "{def}");
    let h = c.request("textDocument/hover", pos(&uri, ul, uc));
    let md = h["contents"]["value"].as_str().unwrap_or_default();
    assert!(md.contains("**module** `<stdlib/models/bicycle5d.isl>`"), "{md}");

    // Document symbols: models are in the stdlib, so sets and vehicles here.
    let syms = c.request("textDocument/documentSymbol", json!({"textDocument": {"uri": uri}}));
    let names: Vec<&str> =
        syms.as_array().map(|a| a.iter().filter_map(|s| s["name"].as_str()).collect()).unwrap_or_default();
    for n in ["heading", "crossing", "exit3", "V1", "V2", "V3"] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    let heading = syms.as_array().and_then(|a| a.iter().find(|s| s["name"] == "heading")).expect("heading");
    assert_eq!(heading["children"][0]["name"], "dir");

    // Completion: keywords and names in scope (also the stdlib model's states).
    let comp = c.request("textDocument/completion", pos(&uri, line, 10));
    let labels: Vec<&str> = comp["items"]
        .as_array()
        .map(|a| a.iter().filter_map(|i| i["label"].as_str()).collect())
        .unwrap_or_default();
    for n in ["always", "vehicle", "crossing", "V3", "bicycle5d", "theta", "wheelbase"] {
        assert!(labels.contains(&n), "{n} missing from completion");
    }
    // ... and only those: a set's parameter and the model's inputs are not in scope in a spec.
    for n in ["dir", "s", "a"] {
        assert!(!labels.contains(&n), "{n} offered in a vehicle's spec");
    }
    let labels_at = |c: &mut Client, l: usize, ch: usize| -> Vec<String> {
        let comp = c.request("textDocument/completion", pos(&uri, l, ch));
        comp["items"]
            .as_array()
            .map(|a| a.iter().filter_map(|i| i["label"].as_str().map(str::to_string)).collect())
            .unwrap_or_default()
    };
    // Inside a set's body: its parameter, states and sets; no vehicles.
    let (hl, hc) = find(&text, "set heading(dir: angle) = theta in [dir", 37);
    let inside = labels_at(&mut c, hl, hc);
    for n in ["dir", "theta", "crossing", "pi"] {
        assert!(inside.iter().any(|l| l == n), "{n} missing in a set body: {inside:?}");
    }
    assert!(!inside.iter().any(|l| l == "V1" || l == "wheelbase"), "{inside:?}");
    // Between declarations: declaration keywords only.
    let (pl, _) = find(&text, "priority V1 > V2 > V3;", 0);
    let top = labels_at(&mut c, pl, 0);
    assert!(top.iter().any(|l| l == "vehicle") && top.iter().any(|l| l == "priority"), "{top:?}");
    assert!(!top.iter().any(|l| l == "crossing" || l == "always"), "{top:?}");
    // After `priority`: vehicles.
    let after = labels_at(&mut c, pl, 14);
    assert!(after.iter().any(|l| l == "V2") && !after.iter().any(|l| l == "crossing"), "{after:?}");

    // Formatting: one whole-document edit equal to `islc fmt`'s output.
    let edits = c.request(
        "textDocument/formatting",
        json!({"textDocument": {"uri": uri}, "options": {"tabSize": 4, "insertSpaces": true}}),
    );
    let expected = islc::fmt::format_text("t.isl", &text, &islc::fmt::Options::default())
        .map_err(|_| ())
        .expect("formats");
    if expected == text {
        assert_eq!(edits, json!([]));
    } else {
        assert_eq!(edits[0]["newText"], json!(expected), "{edits}");
        assert_eq!(edits[0]["range"]["start"], json!({"line": 0, "character": 0}));
        assert_eq!(edits[0]["range"]["end"]["line"], json!(text.matches('\n').count()));
    }

    // Half-typed edits: diagnostics come back, requests still answer, nothing crashes.
    let mut half = text.clone();
    for (version, cut) in [(2, 0.9), (3, 0.5), (4, 0.13)] {
        let mut k = (text.len() as f64 * cut) as usize;
        while !text.is_char_boundary(k) {
            k -= 1;
        }
        // Cut at a line start so the half-typed statement is code, not the rest of a comment.
        k = text[..k].rfind('\n').map_or(0, |n| n + 1);
        half = format!("{}spec always (x <= ", &text[..k]);
        c.notify(
            "textDocument/didChange",
            json!({"textDocument": {"uri": uri, "version": version}, "contentChanges": [{"text": half}]}),
        );
        let diags = c.diagnostics(&uri);
        assert!(!diags.is_empty(), "a half-typed file has a syntax error");
        for l in 0..half.lines().count() + 1 {
            let _ = c.request("textDocument/hover", pos(&uri, l, 7));
            let _ = c.request("textDocument/definition", pos(&uri, l, 20));
        }
        assert_eq!(
            c.request(
                "textDocument/formatting",
                json!({"textDocument": {"uri": uri}, "options": {"tabSize": 4, "insertSpaces": true}})
            ),
            Value::Null
        );
        let _ = c.request("textDocument/documentSymbol", json!({"textDocument": {"uri": uri}}));
    }
    assert!(half.ends_with("(x <= "));

    // Saving the fixed text clears the diagnostics.
    let fixed = example.clone();
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 9}, "contentChanges": [{"text": fixed}]}),
    );
    let _ = c.diagnostics(&uri);
    c.notify("textDocument/didSave", json!({"textDocument": {"uri": uri}}));
    assert_eq!(c.diagnostics(&uri), Vec::<Value>::new());

    assert_eq!(c.request("shutdown", Value::Null), Value::Null);
    c.notify("exit", Value::Null);
    let status = c.child.wait().expect("exits");
    assert!(status.success(), "{status:?}");
}

/// (0-based line, UTF-16 column) of `needle`'s start plus `delta` characters.
fn find(text: &str, needle: &str, delta: usize) -> (usize, usize) {
    let at = text.find(needle).expect("needle");
    let line_start = text[..at].rfind('\n').map_or(0, |k| k + 1);
    let line = text[..at].matches('\n').count();
    (line, text[line_start..at].encode_utf16().count() + delta)
}

#[test]
fn exit_without_shutdown_is_an_error() {
    let mut c = Client::start();
    let _ = c.request("initialize", json!({"processId": null, "rootUri": null, "capabilities": {}}));
    c.notify("initialized", json!({}));
    // Requests about documents never opened answer null.
    let h = c.request("textDocument/hover", pos("file:///nowhere.isl", 0, 0));
    assert_eq!(h, Value::Null);
    c.notify("exit", Value::Null);
    let status = c.child.wait().expect("exits");
    assert_eq!(status.code(), Some(1));
}

/// `islc check --format github`: one workflow command per diagnostic, for CI annotations.
#[test]
fn check_format_github_for_ci() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("v2,bad.isl");
    let example = std::fs::read_to_string("examples/t_intersection.isl").expect("example");
    let text = example.replace("∨ crossing) ∧ □ ¬conflict", "∨ crosing) ∧ □ ¬conflict");
    assert_ne!(text, example);
    std::fs::write(&path, &text).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_islc"))
        .args(["check", "--format", "github"])
        .arg(&path)
        .output()
        .expect("runs islc");
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 1, "{stdout}");
    let line = text.lines().position(|l| l.contains("crosing)")).expect("line") + 1;
    // 1-based columns counting characters: `crosing` starts at character 62 of its line.
    let file = path.display().to_string().replace(',', "%2C");
    let head = format!("::error file={file},line={line},col=62,endLine={line},endColumn=69,title=E02");
    assert!(lines[0].starts_with(&head), "{}\nexpected prefix {head}", lines[0]);
    assert!(lines[0].contains("::") && lines[0].contains("crosing"), "{}", lines[0]);
    assert!(!lines[0].contains('\n') && !lines[0].contains('\r'));
    // Clean files print nothing and exit 0.
    let out = Command::new(env!("CARGO_BIN_EXE_islc"))
        .args(["check", "--format", "github", "examples/t_intersection.isl"])
        .output()
        .expect("runs islc");
    assert_eq!(out.status.code(), Some(0));
    assert!(out.stdout.is_empty());
}

/// A document with 20,000 errors, and a document that loads a file with 20,000 errors: the
/// server publishes the first 200 of each file and the command line's note on the rest, where
/// the first diagnostic left out would stand. (Before, it converted and published all 20,000
/// diagnostics of a loaded file.) How fast it does so, side by side with `islc check` of the
/// same document, is measured in `cargo bench --bench frontend`, not here: a timed assertion
/// fails on a loaded CI runner.
#[test]
fn twenty_thousand_errors_publish_capped_with_the_command_lines_note() {
    let dir = tempfile::tempdir().expect("tempdir");
    let errors: String = std::iter::once("use std::models::bicycle5d;\n".to_string())
        .chain((0..20_000).map(|k| format!("set s{k} = v <= {k} s;\n")))
        .collect();
    let many = dir.path().join("many.isl");
    let bad = dir.path().join("bad.isl");
    let main = dir.path().join("main.isl");
    std::fs::write(&many, &errors).expect("write");
    std::fs::write(&bad, &errors).expect("write");
    std::fs::write(&main, "use \"bad.isl\";\n").expect("write");
    let mut c = Client::start();
    let _ = c.request("initialize", json!({"processId": null, "rootUri": null, "capabilities": {}}));
    c.notify("initialized", json!({}));
    for (doc, published) in [(&many, vec![&many]), (&main, vec![&main, &bad])] {
        let uri = format!("file://{}", doc.display());
        let text = std::fs::read_to_string(doc).expect("read");
        let mut version = 0;
        let mut last = BTreeMap::new();
        // An open and then an edit with the same text: both publish the same capped lists.
        for _ in 0..2 {
            version += 1;
            if version == 1 {
                let item = json!({"uri": uri, "languageId": "isl", "version": 1, "text": text});
                c.notify("textDocument/didOpen", json!({"textDocument": item}));
            } else {
                c.notify(
                    "textDocument/didChange",
                    json!({"textDocument": {"uri": uri, "version": version}, "contentChanges": [{"text": text}]}),
                );
            }
            last.clear();
            while last.len() < published.len() {
                let m = c.recv();
                if m["method"] == "textDocument/publishDiagnostics" {
                    last.insert(
                        m["params"]["uri"].as_str().unwrap_or("").to_string(),
                        m["params"]["diagnostics"].clone(),
                    );
                }
            }
        }
        for p in published {
            let ds = last[&format!("file://{}", p.display())].as_array().cloned().unwrap_or_default();
            assert_eq!(ds.len(), 201, "{}", p.display());
            assert!(ds[..200].iter().all(|d| d["code"] == "E0203" && d["severity"] == 1), "{:?}", ds[0]);
            let note = &ds[200];
            assert_eq!(note["severity"], 3);
            // In the document itself the note names it (as `islc check DOC` does); in the
            // loaded file, that file.
            let want = format!(
                "and 19800 more diagnostics in `{}` not shown",
                if p == doc { doc } else { p }.display()
            );
            assert!(note["message"].as_str().unwrap_or("").starts_with(&want), "{note}");
            // It stands where the first diagnostic left out would: its line (1 + 200), or in
            // the loading document the `use` that shows them.
            let line = if p == &main { 0 } else { 201 };
            assert_eq!(note["range"]["start"]["line"], line, "{note}");
        }
    }
    let _ = c.request("shutdown", Value::Null);
    c.notify("exit", Value::Null);
    assert_eq!(c.child.wait().expect("exits").code(), Some(0));
}
