//! The documentation cannot lie: every ` ```isl ` block of `README.md` and of the guide
//! (`docs/src/**/*.md`) is checked by `islc check`, and the guide's table of error codes is
//! generated from the code registry (`src/diagnostic/code.rs`).
//!
//! A block's info string says what the block must do (the annotations are documented in
//! `docs/src/development.md`):
//! - ` ```isl ` — a whole file: `islc check` reports no error and no warning;
//! - ` ```isl warns=W0201,W0102 ` — a whole file with no error and exactly these warnings;
//! - ` ```isl fails=E0203 ` — a whole file whose error codes are exactly these (each must be
//!   reported, and every error reported must be listed; warnings may be listed with `warns=`);
//! - ` ```isl fragment ` — part of a file (a declaration or two that need a context): it must
//!   parse without a syntax error, nothing more.
//!
//! Any other word after `isl` fails the test, so a misspelt annotation never skips a block.
//! The table between the `<!-- BEGIN GENERATED` and `<!-- END GENERATED` lines of
//! `docs/src/errors.md` must be exactly the one rendered from [`Code::ALL`]; run the test with
//! `ISLC_BLESS=1` to rewrite it after adding a code.

use islc::diagnostic::Code;
use islc::source::SourceMap;
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `README.md` and every Markdown file under `docs/src`, sorted.
fn markdown_files() -> Vec<PathBuf> {
    let mut out = vec![root().join("README.md")];
    let mut stack = vec![root().join("docs/src")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("docs/src is readable") {
            let p = e.expect("a directory entry").path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn rel(p: &Path) -> String {
    p.strip_prefix(root()).unwrap_or(p).display().to_string()
}

/// One fenced code block: where it starts (1-based line of its opening fence), its info string
/// and its text.
#[derive(Debug)]
struct Block {
    line: usize,
    info: String,
    text: String,
}

/// The fenced code blocks of a Markdown text (backtick or tilde fences, at most three spaces of
/// indentation, closed by a fence of the same character at least as long).
fn fenced_blocks(md: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut open: Option<(char, usize, usize, String, Vec<&str>)> = None;
    for (i, line) in md.lines().enumerate() {
        let trimmed = line.trim_start_matches(' ');
        let indent = line.len() - trimmed.len();
        let fence = |c: char| trimmed.chars().take_while(|&x| x == c).count();
        match &mut open {
            None => {
                for c in ['`', '~'] {
                    let n = fence(c);
                    if indent <= 3 && n >= 3 {
                        open = Some((c, n, i + 1, trimmed[n..].trim().to_string(), Vec::new()));
                        break;
                    }
                }
            }
            Some((c, n, start, info, body)) => {
                let m = fence(*c);
                if indent <= 3 && m >= *n && trimmed[m..].trim().is_empty() {
                    out.push(Block {
                        line: *start,
                        info: std::mem::take(info),
                        text: body.join("\n") + "\n",
                    });
                    open = None;
                } else {
                    body.push(line);
                }
            }
        }
    }
    assert!(open.is_none(), "an unclosed code fence");
    out
}

#[derive(Debug, PartialEq)]
enum Expect {
    /// A whole file: no errors, exactly these warnings.
    Checks { warns: BTreeSet<String> },
    /// A whole file: exactly these errors (and these warnings when any are listed).
    Fails { errors: BTreeSet<String>, warns: BTreeSet<String> },
    /// Part of a file: it parses.
    Fragment,
}

fn is_code(c: &str) -> bool {
    Code::ALL.iter().any(|k| k.as_str() == c)
}

/// The expectation of an `isl` block's info string, `None` for blocks in another language.
fn expectation(info: &str) -> Option<Result<Expect, String>> {
    let mut words = info.split_whitespace();
    if words.next() != Some("isl") {
        return None;
    }
    let (mut errors, mut warns, mut fragment) = (BTreeSet::new(), BTreeSet::new(), false);
    for w in words {
        let (set, list) = if w == "fragment" {
            fragment = true;
            continue;
        } else if let Some(l) = w.strip_prefix("fails=") {
            (&mut errors, l)
        } else if let Some(l) = w.strip_prefix("warns=") {
            (&mut warns, l)
        } else {
            return Some(Err(format!("unknown annotation `{w}`")));
        };
        for c in list.split(',').filter(|c| !c.is_empty()) {
            if !is_code(c) {
                return Some(Err(format!("`{c}` is not a code of the registry")));
            }
            set.insert(c.to_string());
        }
    }
    Some(Ok(match (fragment, errors.is_empty()) {
        (true, true) if warns.is_empty() => Expect::Fragment,
        (true, _) => return Some(Err("`fragment` takes no codes".into())),
        (false, true) => Expect::Checks { warns },
        (false, false) => {
            if errors.iter().any(|c| !c.starts_with('E')) || warns.iter().any(|c| !c.starts_with('W')) {
                return Some(Err("`fails=` lists errors (E…), `warns=` warnings (W…)".into()));
            }
            Expect::Fails { errors, warns }
        }
    }))
}

/// `islc check --format json` of one text written to a file: the exit code and the
/// (severity, code) of every diagnostic.
fn islc_check(dir: &Path, text: &str) -> (i32, Vec<(String, String)>) {
    let path = dir.join("block.isl");
    std::fs::write(&path, text).expect("a temporary file");
    let out = Command::new(env!("CARGO_BIN_EXE_islc"))
        .args(["check", "--format", "json", "--color", "never"])
        .arg(&path)
        .output()
        .expect("islc runs");
    let doc: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("islc check printed no JSON ({e}): {}", String::from_utf8_lossy(&out.stderr))
    });
    let diags = doc["diagnostics"]
        .as_array()
        .expect("a diagnostics array")
        .iter()
        .map(|d| {
            (d["severity"].as_str().unwrap_or("").to_string(), d["code"].as_str().unwrap_or("").to_string())
        })
        .collect();
    (out.status.code().unwrap_or(-1), diags)
}

/// What is wrong with one block, if anything.
fn judge(dir: &Path, expect: &Expect, text: &str) -> Option<String> {
    if *expect == Expect::Fragment {
        let mut map = SourceMap::new();
        let id = map.add("fragment.isl".to_string(), text.to_string(), false);
        let (_, diags) = islc::syntax::parse(&map, id);
        let errors: Vec<String> =
            diags.iter().filter(|d| d.is_error()).map(|d| format!("{}: {}", d.code, d.message)).collect();
        return (!errors.is_empty()).then(|| format!("the fragment does not parse: {errors:?}"));
    }
    let (status, diags) = islc_check(dir, text);
    let of = |sev: &str| -> BTreeSet<String> {
        diags.iter().filter(|(s, _)| s == sev).map(|(_, c)| c.clone()).collect()
    };
    let (got_errors, got_warns) = (of("error"), of("warning"));
    let (want_errors, want_warns, want_status) = match expect {
        Expect::Checks { warns } => (BTreeSet::new(), warns.clone(), 0),
        Expect::Fails { errors, warns } => (errors.clone(), warns.clone(), 1),
        Expect::Fragment => unreachable!("handled above"),
    };
    // A failing block need not list its warnings; a block that lists some must list them all.
    let warns_ok =
        got_warns == want_warns || (matches!(expect, Expect::Fails { .. }) && want_warns.is_empty());
    if got_errors != want_errors || !warns_ok || status != want_status {
        return Some(format!(
            "islc check exits {status} with errors {got_errors:?} and warnings {got_warns:?}; \
             the block's annotation wants exit {want_status}, errors {want_errors:?}, warnings {want_warns:?}"
        ));
    }
    None
}

#[test]
fn every_isl_block_checks_as_annotated() {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let mut problems = Vec::new();
    let mut counted = (0usize, 0usize, 0usize);
    for file in markdown_files() {
        let md = std::fs::read_to_string(&file).expect("a readable Markdown file");
        for b in fenced_blocks(&md) {
            let at = format!("{}:{}", rel(&file), b.line);
            match expectation(&b.info) {
                None => {}
                Some(Err(e)) => problems.push(format!("{at}: ```{}: {e}", b.info)),
                Some(Ok(expect)) => {
                    match expect {
                        Expect::Checks { .. } => counted.0 += 1,
                        Expect::Fails { .. } => counted.1 += 1,
                        Expect::Fragment => counted.2 += 1,
                    }
                    if let Some(e) = judge(dir.path(), &expect, &b.text) {
                        problems.push(format!("{at}: ```{}: {e}", b.info));
                    }
                }
            }
        }
    }
    assert!(problems.is_empty(), "isl blocks that do not do what they say:\n{}", problems.join("\n"));
    // The guide has whole files, failing files and fragments; a parser that found none of
    // them would make this test pass vacuously.
    assert!(counted.0 >= 5 && counted.1 >= 5 && counted.2 >= 1, "too few isl blocks found: {counted:?}");
}

const BEGIN: &str = "<!-- BEGIN GENERATED";
const END: &str = "<!-- END GENERATED";

/// The table of every code, rendered from the registry.
fn code_table() -> String {
    let mut t = String::from("| code | kind | title |\n|---|---|---|\n");
    for c in Code::ALL {
        let s = c.as_str();
        let kind = if s.starts_with('E') { "error" } else { "warning" };
        t.push_str(&format!(
            "| <span id=\"{}\">{s}</span> | {kind} | {} |\n",
            s.to_lowercase(),
            c.title().replace('|', "\\|")
        ));
    }
    t
}

#[test]
fn the_error_table_is_the_registry() {
    let path = root().join("docs/src/errors.md");
    let text = std::fs::read_to_string(&path).expect("docs/src/errors.md");
    let begin = text.find(BEGIN).expect("docs/src/errors.md has a BEGIN GENERATED line");
    let body = begin + text[begin..].find('\n').expect("a line end after BEGIN") + 1;
    let end = body + text[body..].find(END).expect("docs/src/errors.md has an END GENERATED line");
    let want = code_table();
    if text[body..end] != want {
        if std::env::var_os("ISLC_BLESS").is_some() {
            std::fs::write(&path, format!("{}{want}{}", &text[..body], &text[end..]))
                .expect("rewrite errors.md");
            return;
        }
        panic!(
            "docs/src/errors.md's table differs from src/diagnostic/code.rs; rewrite it with \
             `ISLC_BLESS=1 cargo test --locked --test docs the_error_table_is_the_registry` \
             (docs/src/development.md, \"Adding an error code\")"
        );
    }
}

/// Every code named anywhere in the README and the guide is a code of the registry, except the
/// retired ones (never reused; `src/diagnostic/code.rs` says why).
#[test]
fn every_code_named_in_the_docs_exists() {
    const RETIRED: &[&str] = &["E0301", "E0302", "E0303"];
    let mut unknown = Vec::new();
    for file in markdown_files() {
        let md = std::fs::read_to_string(&file).expect("a readable Markdown file");
        for (i, line) in md.lines().enumerate() {
            let b = line.as_bytes();
            let boundary = |k: usize| k >= b.len() || !b[k].is_ascii_alphanumeric();
            for s in 0..b.len().saturating_sub(4) {
                let code_like = matches!(b[s], b'E' | b'W') && b[s + 1..s + 5].iter().all(u8::is_ascii_digit);
                if !code_like || !(s == 0 || boundary(s - 1)) || !boundary(s + 5) {
                    continue;
                }
                let word = &line[s..s + 5]; // ASCII: on character boundaries
                if !is_code(word) && !RETIRED.contains(&word) {
                    unknown.push(format!("{}:{}: {word}", rel(&file), i + 1));
                }
            }
        }
    }
    assert!(unknown.is_empty(), "codes the registry does not have:\n{}", unknown.join("\n"));
}

/// The README links into the guide, and every chapter file the README or `SUMMARY.md` links to
/// exists (mdBook itself fails on a missing chapter only when it is in `SUMMARY.md`).
#[test]
fn links_to_the_guide_resolve() {
    let mut missing = Vec::new();
    for (file, base) in [("README.md", root()), ("docs/src/SUMMARY.md", root().join("docs/src"))] {
        let md = std::fs::read_to_string(root().join(file)).expect(file);
        for part in md.split("](").skip(1) {
            let target = part.split([')', '#']).next().unwrap_or("");
            if target.is_empty() || target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            if !base.join(target).exists() {
                missing.push(format!("{file}: {target}"));
            }
        }
    }
    assert!(missing.is_empty(), "links to files that do not exist:\n{}", missing.join("\n"));
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    assert!(readme.contains("docs/src/errors.md") && readme.contains("docs/src/guarantee.md"));
    assert!(readme.lines().count() <= 300, "README.md is a user's page: at most 300 lines");
}

#[test]
fn fences_and_annotations_are_read_as_documented() {
    let md = "text\n```isl fails=E0203\nset a = x <= 3 s;\n```\n````md\n```isl\nnot a block\n```\n````\n~~~isl fragment\nset b = true;\n~~~\n";
    let bs = fenced_blocks(md);
    assert_eq!(bs.len(), 3, "{bs:?}");
    assert_eq!(
        (bs[0].line, bs[0].info.as_str(), bs[0].text.as_str()),
        (2, "isl fails=E0203", "set a = x <= 3 s;\n")
    );
    assert_eq!(bs[1].info, "md");
    assert_eq!(bs[2].info, "isl fragment");
    assert_eq!(expectation("rust"), None);
    assert_eq!(expectation("isl"), Some(Ok(Expect::Checks { warns: BTreeSet::new() })));
    assert_eq!(expectation("isl fragment"), Some(Ok(Expect::Fragment)));
    assert!(matches!(expectation("isl fails=E0203 warns=W0201"), Some(Ok(Expect::Fails { .. }))));
    assert!(matches!(expectation("isl fails=E9999"), Some(Err(_))));
    assert!(matches!(expectation("isl fail=E0203"), Some(Err(_))));
    assert!(matches!(expectation("isl fails=W0201"), Some(Err(_))));
    assert!(matches!(expectation("isl fragment fails=E0203"), Some(Err(_))));
    // The checker's verdicts reach the judge: a dimension error fails a plain block and passes
    // one annotated with its code; a syntax error fails a fragment.
    let dir = tempfile::tempdir().expect("a temporary directory");
    let bad = "use std::models::single_integrator;\nset a = x <= 3 s;\n";
    assert!(judge(dir.path(), &Expect::Checks { warns: BTreeSet::new() }, bad).is_some());
    let e0203 = Expect::Fails { errors: ["E0203".to_string()].into(), warns: BTreeSet::new() };
    assert_eq!(judge(dir.path(), &e0203, bad), None);
    assert!(judge(dir.path(), &Expect::Fragment, "set a = ;\n").is_some());
    assert_eq!(judge(dir.path(), &Expect::Fragment, "set a = x <= 1 m;\n"), None);
}
