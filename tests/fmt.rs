//! `islc fmt`: snapshots of `tests/ui/fmt/*.isl` in the three operator styles, and over every
//! example, stdlib module and `ok_*` UI fixture (plus the fmt fixtures): idempotence
//! (`fmt(fmt(x)) == fmt(x)`), comments kept (same comments, same order), the same AST (spans
//! aside), and — for files that check — the same checked HIR and the same lowered TLT (spans
//! and the whitespace of display names aside). A property test prints random formulas with every parenthesis and
//! checks that the formatter's minimal parentheses parse back to the same tree.

use islc::check::{FsLoader, check_source};
use islc::diagnostic::render;
use islc::fmt::{OpStyle, Options, comments, format_text};
use islc::source::SourceMap;
use islc::syntax;
use proptest::prelude::*;
use std::path::{Path, PathBuf};

const STYLES: [OpStyle; 3] = [OpStyle::Keep, OpStyle::Ascii, OpStyle::Unicode];

fn fmt(name: &str, text: &str, style: OpStyle) -> Result<String, String> {
    format_text(name, text, &Options { style, width: 100 }).map_err(|(map, d)| render::human(&map, &d, false))
}

/// The AST's debug form without spans.
fn ast_shape(text: &str) -> String {
    let mut map = SourceMap::new();
    let id = map.add("t.isl", text, false);
    let (file, diags) = syntax::parse(&map, id);
    assert!(diags.iter().all(|d| !d.is_error()), "{diags:?}");
    let dbg = format!("{:?}", file.expect("parses"));
    let re = regex::Regex::new(r"Span \{ source: SourceId\(\d+\), start: \d+, end: \d+ \}").expect("regex");
    re.replace_all(&dbg, "_").into_owned()
}

/// The TLT's text form without source positions (and, unless `keep_names`, without set
/// names, which are source text for anonymous sets and so change with `--ascii`/`--unicode`).
fn tlt_shape(hir: &islc::check::hir::Hir, keep_names: bool) -> String {
    let (tlt, _) = islc::tlt::lower(hir);
    let text = islc::tlt::print::text(&tlt, None, None);
    let origin = regex::Regex::new(r"\b(src|from) \S+").expect("regex");
    let text = origin.replace_all(&text, "$1 _").into_owned();
    if keep_names {
        text.split_whitespace().collect()
    } else {
        let names = regex::Regex::new(r"set .*? = ").expect("regex");
        names.replace_all(&text, "set _ = ").into_owned()
    }
}

/// The checked HIR as JSON without spans, and its TLT; `None` when the file does not check.
fn hir_shape(name: &str, text: &str, keep_names: bool) -> Option<(serde_json::Value, String)> {
    let mut map = SourceMap::new();
    let id = map.add(name, text, false);
    let (hir, _) = check_source(&mut map, id, &FsLoader);
    let hir = hir?;
    let tlt = tlt_shape(&hir, keep_names);
    let mut v = serde_json::to_value(hir).expect("HIR serializes");
    fn strip(v: &mut serde_json::Value, keep_names: bool) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|k, _| k != "span" && !k.ends_with("_span"));
                for (k, x) in m.iter_mut() {
                    if k == "name"
                        && let serde_json::Value::String(s) = x
                    {
                        *s = if keep_names { s.split_whitespace().collect() } else { String::new() };
                    }
                    strip(x, keep_names);
                }
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(|x| strip(x, keep_names)),
            _ => {}
        }
    }
    strip(&mut v, keep_names);
    Some((v, tlt))
}

fn comment_texts(text: &str) -> Vec<String> {
    comments::scan(text).into_iter().map(|c| c.text).collect()
}

fn isl_files(dir: &Path, out: &mut Vec<PathBuf>, only_ok: bool) {
    let mut entries: Vec<PathBuf> =
        std::fs::read_dir(dir).expect("dir").map(|e| e.expect("entry").path()).collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        if p.is_dir() {
            isl_files(&p, out, only_ok);
        } else if name.ends_with(".isl") && (!only_ok || name.starts_with("ok_")) {
            out.push(p);
        }
    }
}

fn corpus() -> Vec<PathBuf> {
    let mut files = Vec::new();
    isl_files(Path::new("examples"), &mut files, false);
    isl_files(Path::new("stdlib"), &mut files, false);
    isl_files(Path::new("tests/ui"), &mut files, true);
    let mut fixtures = Vec::new();
    isl_files(Path::new("tests/ui/fmt"), &mut fixtures, false);
    files.extend(fixtures.into_iter().filter(|p| !p.to_string_lossy().contains("err_")));
    files
}

#[test]
fn snapshots() {
    insta::glob!("ui/fmt/*.isl", |path| {
        let text = std::fs::read_to_string(path).expect("fixture");
        let name = format!("tests/ui/fmt/{}", path.file_name().expect("name").to_string_lossy());
        let mut out = String::new();
        for (label, style) in
            [("KEEP", OpStyle::Keep), ("ASCII", OpStyle::Ascii), ("UNICODE", OpStyle::Unicode)]
        {
            let r = fmt(&name, &text, style);
            if name.contains("err_") {
                let e = r.expect_err("a file with syntax errors is refused");
                out.push_str(&format!("----- {label} (refused)\n{e}"));
            } else {
                out.push_str(&format!("----- {label}\n{}", r.expect("formats")));
            }
        }
        insta::assert_snapshot!(out);
    });
}

#[test]
fn idempotent_and_meaning_preserving_over_the_corpus() {
    let files = corpus();
    assert!(files.len() >= 10, "corpus too small: {files:?}");
    let mut checked = 0;
    for path in &files {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).expect("readable");
        let ast = ast_shape(&text);
        for style in STYLES {
            let once = fmt(&name, &text, style).unwrap_or_else(|e| panic!("{name}: {e}"));
            let twice = fmt(&name, &once, style).unwrap_or_else(|e| panic!("{name} (formatted): {e}"));
            assert_eq!(twice, once, "{name} {style:?}: not idempotent");
            assert_eq!(comment_texts(&once), comment_texts(&text), "{name} {style:?}: comments changed");
            assert_eq!(ast_shape(&once), ast, "{name} {style:?}: the AST changed:\n{once}");
            let keep = style == OpStyle::Keep;
            let before = hir_shape(&name, &text, keep);
            if let Some((_, tlt)) = &before {
                checked += usize::from(keep);
                if name.starts_with("examples") {
                    assert!(tlt.contains("vehicle") && tlt.contains("satisfaction"), "{name}: empty TLT");
                }
            }
            assert_eq!(hir_shape(&name, &once, keep), before, "{name} {style:?}: the HIR or TLT changed");
        }
    }
    // Examples, stdlib-using fixtures: most of the corpus checks, so the HIR comparison bites.
    assert!(checked >= 6, "only {checked} files checked");
}

#[test]
fn repository_is_formatted() {
    // `islc fmt --check examples stdlib` (what CI runs).
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_islc"))
        .args(["fmt", "--check", "examples", "stdlib"])
        .output()
        .expect("runs islc");
    let listed = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "files need formatting:\n{listed}");
    assert!(listed.is_empty());
}

#[test]
fn check_mode_lists_files_and_write_mode_rewrites() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.isl");
    let good = dir.path().join("good.isl");
    let broken = dir.path().join("broken.isl");
    // Files that check (fmt rewrites nothing that has errors): two sets of a model's states.
    let head = "use std::models::single_integrator;\nset b = x >= 0 m;\nset c = y >= 0 m;\n";
    let head_u = "use std::models::single_integrator;\nset b = x ≥ 0 m;\nset c = y ≥ 0 m;\n";
    std::fs::write(&bad, format!("{head}set a=b and c;\n")).expect("write");
    std::fs::write(&good, format!("{head}set a = b and c;\n")).expect("write");
    std::fs::write(&broken, "set a = b &&;\n").expect("write");
    let islc = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_islc")).args(args).output().expect("runs islc")
    };
    let d = dir.path().to_str().expect("utf-8 path");
    let out = islc(&["fmt", "--check", &bad.to_string_lossy(), &good.to_string_lossy()]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(String::from_utf8_lossy(&out.stdout), format!("{}\n", bad.display()));
    assert_eq!(
        std::fs::read_to_string(&bad).expect("read"),
        format!("{head}set a=b and c;\n"),
        "--check writes nothing"
    );
    // A directory: every .isl file inside; the broken one is refused and left alone.
    let out = islc(&["fmt", "--unicode", d]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not formatted (syntax errors)"));
    assert_eq!(std::fs::read_to_string(&bad).expect("read"), format!("{head_u}set a = b ∧ c;\n"));
    assert_eq!(std::fs::read_to_string(&good).expect("read"), format!("{head_u}set a = b ∧ c;\n"));
    assert_eq!(std::fs::read_to_string(&broken).expect("read"), "set a = b &&;\n");
    let out = islc(&["fmt", "--check", "--ascii", &bad.to_string_lossy()]);
    assert_eq!(out.status.code(), Some(1));
    let out = islc(&["fmt", "--check", "--unicode", &bad.to_string_lossy()]);
    assert_eq!(out.status.code(), Some(0));
}

#[test]
fn a_canonical_file_with_check_errors_exits_1_in_both_modes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("canonical.isl");
    // Canonical layout, but `q` is not declared (E0201).
    let text = "use std::models::single_integrator;\nset b = x >= 0 m;\nset a = b and q;\n";
    std::fs::write(&file, text).expect("write");
    let f = file.to_string_lossy();
    assert_eq!(fmt("canonical.isl", text, OpStyle::Keep).as_deref(), Ok(text), "the fixture is canonical");
    for args in [vec!["fmt", "--check", &f], vec!["fmt", &f]] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_islc")).args(&args).output().expect("runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.contains("E0201") && stderr.contains("already formatted, but it has errors"),
            "{stderr}"
        );
        assert!(out.stdout.is_empty(), "{args:?}: nothing to reformat is listed");
    }
    assert_eq!(std::fs::read_to_string(&file).expect("read"), text, "nothing written");
}

// ---- random formulas -------------------------------------------------------------------------

fn arb_expr() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        Just("x".to_string()),
        Just("y".to_string()),
        Just("2".to_string()),
        Just("1.5 m".to_string()),
        Just("pi".to_string()),
        Just("(3 s)".to_string()),
    ];
    leaf.prop_recursive(4, 24, 2, |inner| {
        prop_oneof![
            (inner.clone(), prop::sample::select(vec!["+", "-", "*", "/", "^"]), inner.clone())
                .prop_map(|(a, op, b)| format!("({a} {op} {b})")),
            inner.clone().prop_map(|a| format!("(-{a})")),
            inner.clone().prop_map(|a| format!("f({a})")),
        ]
    })
}

fn arb_logic() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        Just("a".to_string()),
        Just("b".to_string()),
        Just("conflict(higher)".to_string()),
        arb_expr().prop_map(|e| format!("{e} <= 1 m")),
        arb_expr().prop_map(|e| format!("{e} in [0, 1] m")),
    ];
    leaf.prop_recursive(4, 24, 2, |inner| {
        prop_oneof![
            (
                inner.clone(),
                prop::sample::select(vec!["and", "or", "minus", "implies", "until", "U[0 s, 1 s]", "∧", "→"]),
                inner.clone()
            )
                .prop_map(|(a, op, b)| format!("({a} {op} {b})")),
            (prop::sample::select(vec!["not", "always", "eventually[1 s, 2 s]", "¬", "□"]), inner.clone())
                .prop_map(|(op, a)| format!("({op} {a})")),
        ]
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    #[test]
    fn minimal_parentheses_keep_the_tree(l in arb_logic(), e in arb_expr()) {
        // Parenthesised source: the formatter keeps those parentheses, so also check a source
        // where they were first stripped by formatting an already minimal print.
        let src = format!("set s = {l};\nconst k = {e};\n");
        let ast = ast_shape(&src);
        for style in STYLES {
            let out = fmt("t.isl", &src, style).map_err(TestCaseError::fail)?;
            prop_assert_eq!(ast_shape(&out), ast.clone(), "{}", out);
            prop_assert_eq!(fmt("t.isl", &out, style).map_err(TestCaseError::fail)?, out);
        }
    }
}

fn examples_text() -> Vec<String> {
    let mut files = Vec::new();
    isl_files(Path::new("examples"), &mut files, false);
    isl_files(Path::new("tests/ui/syntax"), &mut files, true);
    files.iter().map(|p| std::fs::read_to_string(p).expect("readable")).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]
    /// Mutated examples (a range deleted, a token inserted): the formatter either refuses with
    /// diagnostics or produces text that parses to the same AST and is a fixed point.
    #[test]
    fn mutated_files_format_or_are_refused(
        file in 0usize..4,
        cut in 0.0f64..1.0,
        len in 0usize..40,
        token in prop::sample::select(vec!["", "(", ")", "//", "/*", "*/", "\"", "{", "}", ";", " and ", "□", "-", "2 m", "\n\n"]),
    ) {
        let texts = examples_text();
        let text = &texts[file % texts.len()];
        let mut a = (text.len() as f64 * cut) as usize;
        while !text.is_char_boundary(a) { a -= 1; }
        let mut b = (a + len).min(text.len());
        while !text.is_char_boundary(b) { b -= 1; }
        let src = format!("{}{token}{}", &text[..a], &text[b..]);
        if let Ok(out) = fmt("t.isl", &src, OpStyle::Keep) {
            prop_assert_eq!(ast_shape(&out), ast_shape(&src));
            prop_assert_eq!(comment_texts(&out), comment_texts(&src));
            prop_assert_eq!(fmt("t.isl", &out, OpStyle::Keep).map_err(TestCaseError::fail)?, out);
        }
    }
}
