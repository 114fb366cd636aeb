//! The built `islc` binary: exit codes, formats, and I/O errors.

use std::path::Path;
use std::process::{Command, Output};

fn islc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_islc"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("NO_COLOR", "1")
        .output()
        .expect("islc runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

const FIVE: &str = "tests/ui/check/err_five_mistakes.isl";

#[test]
fn examples_exit_zero() {
    let mut files: Vec<String> = std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples"))
        .unwrap()
        .map(|e| format!("examples/{}", e.unwrap().file_name().to_string_lossy()))
        .filter(|f| f.ends_with(".isl"))
        .collect();
    files.sort();
    let args: Vec<&str> = std::iter::once("check").chain(files.iter().map(String::as_str)).collect();
    let out = islc(&args);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(out.stdout.is_empty());
}

#[test]
fn five_mistakes_human() {
    let out = islc(&["check", FIVE, "--color", "never"]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    for code in ["E0203", "E0201", "E0215", "E0217", "E0214"] {
        assert!(err.contains(&format!("[{code}]")), "{code} missing:\n{err}");
    }
    assert!(err.contains("did you mean `road`?"));
    assert!(!err.contains('\u{1b}'), "no colour with --color never");
    insta::assert_snapshot!("five_mistakes_human", err);
}

#[test]
fn five_mistakes_short_has_correct_columns_after_unicode() {
    let out = islc(&["check", FIVE, "--format", "short"]);
    assert_eq!(out.status.code(), Some(1));
    let lines: Vec<String> = text(&out.stdout).lines().map(String::from).collect();
    let expected = [
        format!("{FIVE}:11:17: error[E0203]: cannot compare a speed with a time"),
        format!("{FIVE}:12:1: error[E0214]: the priority order does not name `V3`"),
        format!("{FIVE}:16:21: error[E0201]: unknown set `raod`"),
        format!("{FIVE}:16:40: error[E0215]: `V1` may only avoid vehicles of higher priority, not `V2`"),
        format!("{FIVE}:21:12: error[E0217]: `eventually` inside `always` is not supported"),
    ];
    assert_eq!(lines, expected);
    // Column 21 of line 16 is the `r` of `raod`, after `◇`, `∧` and `□` (3 bytes each).
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(FIVE)).unwrap();
    let line16 = src.lines().nth(15).unwrap();
    assert_eq!(line16.chars().skip(20).take(4).collect::<String>(), "raod");
}

#[test]
fn five_mistakes_json() {
    let out = islc(&["check", FIVE, "--format", "json"]);
    assert_eq!(out.status.code(), Some(1));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON document");
    let ds = doc["diagnostics"].as_array().unwrap();
    assert_eq!(ds.len(), 5);
    assert_eq!(doc["errors"], 5);
    let raod = ds.iter().find(|d| d["code"] == "E0201").unwrap();
    assert_eq!(raod["severity"], "error");
    let l = &raod["labels"][0];
    assert_eq!(l["file"], FIVE);
    assert_eq!((l["line"].as_u64(), l["column"].as_u64()), (Some(16), Some(21)));
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(FIVE)).unwrap();
    let (s, e) = (l["start"].as_u64().unwrap() as usize, l["end"].as_u64().unwrap() as usize);
    assert_eq!(&src[s..e], "raod");
    assert_eq!(raod["help"][0], "did you mean `road`?");
    assert!(ds.iter().all(|d| d["notes"].is_array() && d["labels"].is_array()));
}

#[test]
fn warnings_and_deny_warnings() {
    let f = "tests/ui/check/ok_lint_goal.isl";
    let out = islc(&["check", f, "--format", "short"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stdout));
    assert!(text(&out.stdout).contains("warning[W0104]"));
    let out = islc(&["check", f, "--format", "short", "--deny-warnings"]);
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn io_errors_exit_two_with_a_clear_message() {
    let out = islc(&["check", "no/such/file.isl"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("cannot read `no/such/file.isl`"), "{}", text(&out.stderr));

    let out = islc(&["check", "examples"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("is a directory"));

    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("latin1.isl");
    std::fs::write(&bad, b"set a = x <= 3 m; // caf\xe9\n").unwrap();
    let out = islc(&["check", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("not valid UTF-8"), "{}", text(&out.stderr));

    // A good file after a missing one is still checked; the exit code stays 2.
    let out = islc(&["check", "missing.isl", FIVE, "--format", "short"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(text(&out.stdout).lines().count(), 5);
}

#[test]
fn usage_errors_exit_two() {
    assert_eq!(islc(&["check"]).status.code(), Some(2));
    assert_eq!(islc(&["check", FIVE, "--format", "xml"]).status.code(), Some(2));
    assert_eq!(islc(&["frobnicate"]).status.code(), Some(2));
    let help = islc(&["check", "--help"]);
    assert_eq!(help.status.code(), Some(0));
    assert!(text(&help.stdout).contains("--deny-warnings"));
}

#[test]
fn empty_file_is_fine() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("empty.isl");
    std::fs::write(&f, "").unwrap();
    assert_eq!(islc(&["check", f.to_str().unwrap()]).status.code(), Some(0));
}
