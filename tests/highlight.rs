//! The TextMate grammar `editors/vscode/syntaxes/isl.tmLanguage.json`, run by a small
//! TextMate-style tokenizer (leftmost match wins, ties go to the earlier pattern; `match` with
//! `captures`; `begin`/`end` across lines) with the `regex` crate: every non-whitespace
//! character of every example, stdlib module and UI fixture gets a scope, and sample tokens
//! get the scope they should.

use regex::Regex;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

enum Pattern {
    Match { re: Regex, name: Option<String>, captures: BTreeMap<usize, String> },
    Block { begin: Regex, end: Regex, name: String },
}

fn flatten(v: &Value, repo: &Value, out: &mut Vec<Pattern>, depth: usize) {
    assert!(depth < 16, "include cycle");
    if let Some(inc) = v.get("include").and_then(Value::as_str) {
        let key = inc.strip_prefix('#').expect("only #repository includes");
        return flatten(&repo[key], repo, out, depth + 1);
    }
    if let Some(ps) = v.get("patterns").and_then(Value::as_array) {
        for p in ps {
            flatten(p, repo, out, depth + 1);
        }
        return;
    }
    let name = v.get("name").and_then(Value::as_str).map(str::to_string);
    let compile =
        |s: &str| Regex::new(s).unwrap_or_else(|e| panic!("regex {s:?} is not regex-crate compatible: {e}"));
    if let Some(m) = v.get("match").and_then(Value::as_str) {
        let mut captures = BTreeMap::new();
        if let Some(c) = v.get("captures").and_then(Value::as_object) {
            for (k, x) in c {
                captures
                    .insert(k.parse().expect("group number"), x["name"].as_str().expect("name").to_string());
            }
        }
        assert!(name.is_some() || !captures.is_empty(), "a pattern without scopes: {m}");
        out.push(Pattern::Match { re: compile(m), name, captures });
    } else {
        let begin = compile(v["begin"].as_str().expect("begin"));
        let end = compile(v["end"].as_str().expect("end"));
        out.push(Pattern::Block { begin, end, name: name.expect("a block has a name") });
    }
}

fn grammar() -> Vec<Pattern> {
    let text = std::fs::read_to_string("editors/vscode/syntaxes/isl.tmLanguage.json").expect("grammar");
    let g: Value = serde_json::from_str(&text).expect("grammar is JSON");
    assert_eq!(g["scopeName"], "source.isl");
    let mut out = Vec::new();
    flatten(&g, &g["repository"], &mut out, 0);
    out
}

/// The scope of every byte of `text` (`None`: no pattern covered it).
fn tokenize(pats: &[Pattern], text: &str) -> Vec<Option<String>> {
    let mut scopes = vec![None; text.len()];
    let mut open: Option<(&Regex, &str)> = None;
    let mut line_start = 0;
    for line in text.split('\n') {
        let mut set = |a: usize, b: usize, s: &str| {
            for x in &mut scopes[line_start + a..line_start + b] {
                *x = Some(s.to_string());
            }
        };
        let mut i = 0;
        while i <= line.len() {
            if let Some((end, name)) = open {
                match end.find_at(line, i) {
                    Some(m) => {
                        set(i, m.end(), name);
                        i = m.end();
                        open = None;
                        continue;
                    }
                    None => {
                        set(i, line.len(), name);
                        break;
                    }
                }
            }
            // Leftmost match; ties go to the earlier pattern.
            let mut best: Option<(usize, usize, usize)> = None; // (start, end, pattern)
            for (k, p) in pats.iter().enumerate() {
                let re = match p {
                    Pattern::Match { re, .. } => re,
                    Pattern::Block { begin, .. } => begin,
                };
                if let Some(m) = re.find_at(line, i)
                    && m.end() > m.start()
                    && best.is_none_or(|b| m.start() < b.0)
                {
                    best = Some((m.start(), m.end(), k));
                }
            }
            let Some((start, end, k)) = best else { break };
            match &pats[k] {
                Pattern::Match { re, name, captures } => {
                    if let Some(n) = name {
                        set(start, end, n);
                    }
                    let c = re.captures_at(line, i).expect("matched");
                    for (g, n) in captures {
                        if let Some(m) = c.get(*g) {
                            set(m.start(), m.end(), n);
                        }
                    }
                }
                Pattern::Block { end: e, name, .. } => {
                    set(start, end, name);
                    open = Some((e, name));
                }
            }
            i = end;
        }
        line_start += line.len() + 1;
    }
    scopes
}

/// Non-whitespace characters without a scope: `(line, column, char)`.
fn uncovered(text: &str, scopes: &[Option<String>]) -> Vec<(usize, usize, char)> {
    let mut out = Vec::new();
    for (k, ch) in text.char_indices() {
        if !ch.is_whitespace() && scopes[k].is_none() {
            let line = text[..k].matches('\n').count() + 1;
            let col = text[..k].rfind('\n').map_or(k, |n| k - n - 1) + 1;
            out.push((line, col, ch));
        }
    }
    out
}

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> =
        std::fs::read_dir(dir).expect("dir").map(|e| e.expect("entry").path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "isl") {
            out.push(p);
        }
    }
}

#[test]
fn every_token_of_the_examples_gets_a_scope() {
    let pats = grammar();
    let mut all = Vec::new();
    for d in ["examples", "stdlib", "tests/ui/syntax", "tests/ui/check", "tests/ui/fmt"] {
        files(Path::new(d), &mut all);
    }
    assert!(all.len() >= 20);
    for path in &all {
        let text = std::fs::read_to_string(path).expect("readable");
        let scopes = tokenize(&pats, &text);
        let name = path.display().to_string();
        let missing = uncovered(&text, &scopes);
        assert!(missing.is_empty(), "{name}: characters without a scope: {missing:?}");
    }
}

fn scope_of(pats: &[Pattern], text: &str, needle: &str) -> String {
    let scopes = tokenize(pats, text);
    let at = text.find(needle).expect("needle");
    scopes[at].clone().unwrap_or_default()
}

#[test]
fn tokens_get_the_right_scopes() {
    let p = grammar();
    let src = "// c ◇\nuse std::models::bicycle5d;\nmodel car(len: length [m] = 2 m) {\n    state v: m/s;\n    v' = a;\n}\n\
               set near = x in [0, 1] m and ◇ □ ¬ (v ≤ 0.5 m/s) or always y >= (pi / 5) rad;\n/* two\nlines */ const k = 1e-3 km;\n";
    assert_eq!(scope_of(&p, src, "// c"), "comment.line.double-slash.isl");
    assert_eq!(scope_of(&p, src, "use"), "keyword.control.import.isl");
    assert_eq!(scope_of(&p, src, "std::"), "entity.name.namespace.isl");
    assert_eq!(scope_of(&p, src, "model car"), "storage.type.isl");
    assert_eq!(scope_of(&p, src, "car"), "entity.name.type.isl");
    assert_eq!(scope_of(&p, src, "length"), "support.type.dimension.isl");
    assert_eq!(scope_of(&p, src, "m]"), "keyword.other.unit.isl");
    assert_eq!(scope_of(&p, src, "m/s;"), "keyword.other.unit.isl");
    assert_eq!(scope_of(&p, src, "2 m"), "constant.numeric.isl");
    assert_eq!(scope_of(&p, src, "'"), "keyword.operator.derivative.isl");
    assert_eq!(scope_of(&p, src, "in ["), "keyword.operator.in.isl");
    assert_eq!(scope_of(&p, src, "m and"), "keyword.other.unit.isl");
    assert_eq!(scope_of(&p, src, "and ◇"), "keyword.operator.logical.isl");
    assert_eq!(scope_of(&p, src, "◇ □"), "keyword.operator.temporal.isl");
    assert_eq!(scope_of(&p, src, "¬"), "keyword.operator.logical.isl");
    assert_eq!(scope_of(&p, src, "≤"), "keyword.operator.comparison.isl");
    assert_eq!(scope_of(&p, src, "always"), "keyword.operator.temporal.isl");
    assert_eq!(scope_of(&p, src, "pi"), "constant.language.pi.isl");
    assert_eq!(scope_of(&p, src, "rad"), "keyword.other.unit.isl");
    assert_eq!(scope_of(&p, src, "lines */"), "comment.block.isl");
    assert_eq!(scope_of(&p, src, "const"), "storage.type.isl");
    assert_eq!(scope_of(&p, src, "1e-3"), "constant.numeric.isl");
    assert_eq!(scope_of(&p, src, "km"), "keyword.other.unit.isl");
    assert_eq!(scope_of(&p, src, "x in"), "variable.other.isl");
    // The check can fail: a character no pattern knows stays unscoped; C operators are invalid.
    let bad = "set a = b @ c && d;";
    assert_eq!(uncovered(bad, &tokenize(&p, bad)), vec![(1, 11, '@')]);
    assert_eq!(scope_of(&p, bad, "&&"), "invalid.illegal.operator.isl");
}
