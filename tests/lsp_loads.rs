//! `islc lsp` over stdio: ranged (incremental) `didChange`s in UTF-16 columns, and diagnostics of
//! a loaded file published to that file at their real range and shown in the document at the
//! `use` that loads it (not at 0:0). The same behaviour under a real client is tested by
//! `tests/python/test_lsp.py` (pytest-lsp).

use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

struct Server {
    child: Child,
    stdin: ChildStdin,
    rx: Receiver<Value>,
}

fn read_message(r: &mut impl BufRead) -> Option<Value> {
    let mut len = None;
    loop {
        let mut line = String::new();
        if r.read_line(&mut line).ok()? == 0 {
            return None;
        }
        match line.trim_end() {
            "" => break,
            l => len = l.strip_prefix("Content-Length: ").and_then(|v| v.parse::<usize>().ok()).or(len),
        }
    }
    let mut buf = vec![0; len?];
    r.read_exact(&mut buf).ok()?;
    serde_json::from_slice(&buf).ok()
}

impl Server {
    fn start() -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_islc"))
            .arg("lsp")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("islc lsp starts");
        let stdin = child.stdin.take().expect("stdin");
        let mut stdout = BufReader::new(child.stdout.take().expect("stdout"));
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            while let Some(m) = read_message(&mut stdout) {
                if tx.send(m).is_err() {
                    break;
                }
            }
        });
        let mut s = Server { child, stdin, rx };
        s.send(json!({"jsonrpc": "2.0", "id": 1, "method": "initialize", "params": {"capabilities": {}}}));
        let init = s.recv();
        assert_eq!(init["result"]["capabilities"]["textDocumentSync"]["change"], 2, "incremental: {init}");
        s.notify("initialized", json!({}));
        s
    }

    fn send(&mut self, v: Value) {
        let body = v.to_string();
        write!(self.stdin, "Content-Length: {}\r\n\r\n{body}", body.len()).expect("write");
        self.stdin.flush().expect("flush");
    }

    fn notify(&mut self, method: &str, params: Value) {
        self.send(json!({"jsonrpc": "2.0", "method": method, "params": params}));
    }

    fn recv(&self) -> Value {
        self.rx.recv_timeout(Duration::from_secs(30)).expect("the server answers within 30 s")
    }

    /// The next `publishDiagnostics`: (uri, diagnostics).
    fn published(&self) -> (String, Vec<Value>) {
        loop {
            let m = self.recv();
            if m["method"] == "textDocument/publishDiagnostics" {
                let uri = m["params"]["uri"].as_str().unwrap_or_default().to_string();
                return (uri, m["params"]["diagnostics"].as_array().cloned().unwrap_or_default());
            }
        }
    }

    fn stop(mut self) {
        self.send(json!({"jsonrpc": "2.0", "id": 99, "method": "shutdown"}));
        while self.recv().get("id") != Some(&json!(99)) {}
        self.notify("exit", Value::Null);
        assert!(self.child.wait().expect("exits").success());
    }
}

fn range(l0: usize, c0: usize, l1: usize, c1: usize) -> Value {
    json!({"start": {"line": l0, "character": c0}, "end": {"line": l1, "character": c1}})
}

#[test]
fn ranged_changes_count_utf16_columns() {
    let dir = tempfile::tempdir().expect("tempdir");
    let uri = format!("file://{}", dir.path().join("a.isl").display());
    let mut s = Server::start();
    // `𝐔` is two UTF-16 units, `□` one: `crosing` starts at UTF-16 column 16 of line 1.
    let text = "// 𝐔 □\nconst k = 1 m; // 𝐔 □ crosing\nconst j = k;\n";
    s.notify(
        "textDocument/didOpen",
        json!({"textDocument": {"uri": uri, "languageId": "isl", "version": 1, "text": text}}),
    );
    assert_eq!(s.published(), (uri.clone(), Vec::new()));
    // Replace `1 m` on line 1 (columns 10..13) by `1 m + 1 s`: a dimension mismatch.
    s.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 2},
               "contentChanges": [{"range": range(1, 10, 1, 13), "text": "1 m + 1 s"}]}),
    );
    let (u, ds) = s.published();
    assert_eq!(u, uri);
    assert_eq!(ds.len(), 1, "{ds:?}");
    assert_eq!(ds[0]["code"], "E0203", "{ds:?}");
    assert_eq!(ds[0]["range"]["start"]["line"], 1, "{ds:?}");
    // Two changes in one notification, the second at a column past the astral `𝐔` of line 0:
    // delete ` + 1 s` (columns 13..19 of line 1), then append ` x` after `□` (UTF-16 column 7 of line 0: `𝐔` counts two).
    s.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": 3},
               "contentChanges": [{"range": range(1, 13, 1, 19), "text": ""},
                                  {"range": range(0, 7, 0, 7), "text": " x"}]}),
    );
    assert_eq!(s.published(), (uri.clone(), Vec::new()));
    // The server's text is now `// 𝐔 □ x\nconst k = 1 m; ...`; formatting shows it.
    s.send(json!({"jsonrpc": "2.0", "id": 2, "method": "textDocument/formatting",
                  "params": {"textDocument": {"uri": uri}, "options": {"tabSize": 4, "insertSpaces": true}}}));
    let edits = loop {
        let m = s.recv();
        if m.get("id") == Some(&json!(2)) {
            break m["result"].clone();
        }
    };
    // (The formatter puts two spaces before a trailing comment, so there is an edit.)
    let server_text = edits[0]["newText"].as_str().expect("one whole-document edit").to_string();
    assert!(server_text.starts_with("// 𝐔 □ x\n"), "{edits}");
    assert!(server_text.contains("const k = 1 m;") && !server_text.contains("1 s"), "{edits}");
    s.stop();
}

#[test]
fn loaded_file_diagnostics_are_at_their_real_place() {
    let dir = tempfile::tempdir().expect("tempdir");
    let lanes = dir.path().join("lanes.isl");
    std::fs::write(&lanes, "// lanes\n\nconst w = 1 m + 2 s;\n").expect("write");
    let main = dir.path().join("main.isl");
    let text = "// main\nuse \"lanes.isl\";\nconst k = w;\n";
    let uri = format!("file://{}", main.display());
    let lanes_uri = format!("file://{}", lanes.display());
    let mut s = Server::start();
    s.notify(
        "textDocument/didOpen",
        json!({"textDocument": {"uri": uri, "languageId": "isl", "version": 1, "text": text}}),
    );
    let mut got = std::collections::BTreeMap::new();
    while got.len() < 2 {
        let (u, ds) = s.published();
        got.insert(u, ds);
    }
    // In the loaded file: at `1 m + 2 s`, line 2.
    let theirs = &got[&lanes_uri];
    assert!(!theirs.is_empty() && theirs.iter().all(|d| d["range"]["start"]["line"] == 2), "{theirs:?}");
    assert!(theirs.iter().any(|d| d["code"] == "E0203"), "{theirs:?}");
    // In the document: at the `use "lanes.isl"` path (line 1, columns 4..15), naming the place.
    let mine = &got[&uri];
    assert!(!mine.is_empty(), "{got:?}");
    for d in mine {
        assert_eq!(d["range"], range(1, 4, 1, 15), "{d}");
        assert!(d["message"].as_str().is_some_and(|m| m.contains("lanes.isl:3:")), "{d}");
        assert_eq!(d["relatedInformation"][0]["location"]["uri"], json!(lanes_uri), "{d}");
        assert_eq!(d["relatedInformation"][0]["location"]["range"]["start"]["line"], 2, "{d}");
    }
    // Fixed on disk and saved: both are cleared.
    std::fs::write(&lanes, "// lanes\n\nconst w = 1 m + 2 m;\n").expect("write");
    s.notify("textDocument/didSave", json!({"textDocument": {"uri": uri}}));
    let mut cleared = std::collections::BTreeMap::new();
    while cleared.len() < 2 {
        let (u, ds) = s.published();
        cleared.insert(u, ds);
    }
    assert_eq!(cleared[&uri], Vec::<Value>::new());
    assert_eq!(cleared[&lanes_uri], Vec::<Value>::new());
    s.stop();
}
