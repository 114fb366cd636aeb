//! UI tests: every `tests/ui/{syntax,check}/*.isl` fixture through the front end, snapshotted
//! as its source followed by its rendered diagnostics (no colour, trailing spaces trimmed).
//!
//! `ok_*` fixtures must produce no errors (warnings are allowed), `err_*` fixtures at least one;
//! the outcome is asserted before the snapshot. A fixture may name the codes it is about in
//! `// expect: E0208` lines (several codes may share a line, separated by commas or spaces):
//! each named code must be produced, and every error code produced must be named. A final test
//! asserts that every front-end code (E01xx, E02xx, W01xx, W02xx) is produced by at least one
//! fixture.
//!
//! `tests/ui/known_bad/*.isl` are mistakes islc does not diagnose yet: each names the code it
//! should give (`// expect:`) and says why it is not given (`// known bad:`). They must check
//! without a panic and must *not* yet produce the expected code; when one starts to, the test
//! fails and says to move the fixture to `tests/ui/check/` with a snapshot.

use islc::check::{FsLoader, check_source};
use islc::diagnostic::{Code, Diagnostic, render};
use islc::source::SourceMap;
use islc::syntax;
use std::collections::BTreeSet;
use std::path::Path;

/// Run one fixture through its stage; the map and sorted diagnostics.
fn run(path: &Path, stage: &str) -> (SourceMap, Vec<Diagnostic>) {
    let text = std::fs::read_to_string(path).expect("fixture is readable");
    let name = format!("tests/ui/{stage}/{}", path.file_name().unwrap().to_string_lossy());
    let mut map = SourceMap::new();
    let id = map.add(name, text, false);
    match stage {
        "syntax" => {
            let (_, diags) = syntax::parse(&map, id);
            let mut d = islc::diagnostic::Diagnostics::new();
            d.extend(diags);
            (map, d.sorted())
        }
        _ => {
            let (hir, diags) = check_source(&mut map, id, &FsLoader);
            let diags = diags.sorted();
            assert_eq!(hir.is_some(), !diags.iter().any(|d| d.is_error()), "Some(hir) iff no errors");
            (map, diags)
        }
    }
}

/// The codes named by `// expect: ...` lines.
fn expected_codes(text: &str) -> BTreeSet<String> {
    text.lines()
        .filter_map(|l| l.trim_start().strip_prefix("// expect:"))
        .flat_map(|rest| rest.split([',', ' ']).map(str::trim).filter(|c| !c.is_empty()).map(str::to_string))
        .collect()
}

fn check_expectations(file: &str, text: &str, diags: &[Diagnostic]) {
    let expected = expected_codes(text);
    if expected.is_empty() {
        return;
    }
    for c in &expected {
        assert!(Code::ALL.iter().any(|k| k.as_str() == c), "{file}: `// expect: {c}` is not a code");
    }
    let produced: BTreeSet<String> = diags.iter().map(|d| d.code.as_str().to_string()).collect();
    let missing: Vec<&String> = expected.iter().filter(|c| !produced.contains(*c)).collect();
    assert!(missing.is_empty(), "{file}: expected codes not produced: {missing:?} (produced {produced:?})");
    let unexpected: BTreeSet<&str> = diags
        .iter()
        .filter(|d| d.is_error() && !expected.contains(d.code.as_str()))
        .map(|d| d.code.as_str())
        .collect();
    assert!(unexpected.is_empty(), "{file}: errors not named by `// expect:`: {unexpected:?}");
}

fn snapshot(path: &Path, stage: &str) -> String {
    let (map, diags) = run(path, stage);
    let file = path.file_name().unwrap().to_string_lossy().to_string();
    check_expectations(&file, &map.get(islc::source::SourceId(0)).text, &diags);
    let errors = diags.iter().filter(|d| d.is_error()).count();
    if file.starts_with("ok_") {
        assert_eq!(errors, 0, "{file} must check without errors:\n{}", render::human(&map, &diags, false));
    } else {
        assert!(file.starts_with("err_"), "fixture names start with ok_ or err_: {file}");
        assert!(errors > 0, "{file} must produce an error");
    }
    for d in &diags {
        if let Some(p) = &d.primary {
            let len = map.get(p.span.source).text.len() as u32;
            assert!(p.span.start <= p.span.end && p.span.end <= len, "{file}: span out of range");
        }
    }
    let text = &map.get(islc::source::SourceId(0)).text;
    format!("----- SOURCE\n{text}----- DIAGNOSTICS\n{}", render::human(&map, &diags, false))
}

#[test]
fn syntax_fixtures() {
    insta::glob!("ui/syntax/*.isl", |path| {
        insta::assert_snapshot!(snapshot(path, "syntax"));
    });
}

#[test]
fn check_fixtures() {
    insta::glob!("ui/check/*.isl", |path| {
        insta::assert_snapshot!(snapshot(path, "check"));
    });
}

#[test]
fn every_front_end_code_has_a_fixture() {
    let mut seen = BTreeSet::new();
    for stage in ["syntax", "check"] {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ui").join(stage);
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "isl") {
                let (_, diags) = run(&path, stage);
                seen.extend(diags.iter().map(|d| d.code));
            }
        }
    }
    let missing: Vec<&str> = Code::ALL
        .iter()
        .filter(|c| {
            let s = c.as_str();
            ["E01", "E02", "W01", "W02"].iter().any(|p| s.starts_with(p))
        })
        .filter(|c| !seen.contains(c))
        .map(|c| c.as_str())
        .collect();
    assert!(missing.is_empty(), "codes without a fixture: {missing:?}");
}

#[test]
fn expect_directives_are_read() {
    let codes =
        expected_codes("set a = x;\n// expect: E0208, E0201\n  // expect: W0102\n// expected: E0999\n");
    let want: BTreeSet<String> = ["E0201", "E0208", "W0102"].into_iter().map(String::from).collect();
    assert_eq!(codes, want);
}

#[test]
fn known_bad_fixtures_are_still_bad() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/ui/known_bad");
    let mut paths: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    paths.retain(|p| p.extension().is_some_and(|e| e == "isl"));
    paths.sort();
    assert!(!paths.is_empty(), "tests/ui/known_bad holds at least one fixture");
    for path in paths {
        let file = path.file_name().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(&path).unwrap();
        let expected = expected_codes(&text);
        assert!(!expected.is_empty(), "{file}: a known-bad fixture names the code it should give");
        assert!(text.contains("// known bad:"), "{file}: a known-bad fixture says why in `// known bad:`");
        let (_, diags) = run(&path, "check");
        let produced: BTreeSet<&str> = diags.iter().map(|d| d.code.as_str()).collect();
        let now: Vec<&String> = expected.iter().filter(|c| produced.contains(c.as_str())).collect();
        assert!(
            now.is_empty(),
            "{file} now gives {now:?}: the case is handled; move it to tests/ui/check/ with a snapshot"
        );
    }
}
