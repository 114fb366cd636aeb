//! UI tests: every `tests/ui/{syntax,check}/*.isl` fixture through the front end, snapshotted
//! as its source followed by its rendered diagnostics (no colour, trailing spaces trimmed).
//!
//! `ok_*` fixtures must produce no errors (warnings are allowed), `err_*` fixtures at least one;
//! the outcome is asserted before the snapshot. A final test asserts that every front-end code
//! (E01xx, E02xx, W01xx, W02xx) is produced by at least one fixture.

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

fn snapshot(path: &Path, stage: &str) -> String {
    let (map, diags) = run(path, stage);
    let file = path.file_name().unwrap().to_string_lossy().to_string();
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
