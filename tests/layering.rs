//! The layering of ARCHITECTURE.md ("Layering: what may import what"), kept by a test: every
//! `crate::<module>` path in a module's source (outside comments) must be an import its layer
//! allows. A new edge that runs the wrong way fails here, with the file and line.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The layer of each top-level module of `src/`.
const LAYERS: &[(&str, u8)] = &[
    ("exit", 0),
    ("fsread", 0),
    ("model", 0),
    ("source", 1),
    ("diagnostic", 1),
    ("syntax", 2),
    ("check", 2),
    ("fmt", 2),
    ("tlt", 3),
    ("opt", 3),
    ("hj", 4),
    ("mapped", 4),
    ("verify", 5),
    ("results_guard", 5),
    ("driver", 5),
    ("control", 6),
    ("sim", 6),
    ("plot", 6),
    ("serve", 7),
    ("lsp", 7),
    ("api", 7),
    ("import", 7),
    ("cli", 8),
];

/// Imports between modules of one layer that the table allows.
const SAME_LAYER: &[(&str, &str)] = &[
    ("diagnostic", "source"),
    ("check", "syntax"),
    ("fmt", "syntax"),
    ("fmt", "check"),
    ("tlt", "opt"),
    ("opt", "tlt"),
    ("results_guard", "verify"),
    ("driver", "verify"),
    ("sim", "control"),
];

/// The numeric core knows models and grids, not the language: all `hj` and `mapped` may import.
const NUMERIC_CORE: &[&str] = &["model", "diagnostic"];

fn allowed(from: &str, to: &str, layer: &BTreeMap<&str, u8>) -> bool {
    if matches!(from, "hj" | "mapped") {
        return NUMERIC_CORE.contains(&to);
    }
    match (layer.get(from), layer.get(to)) {
        (Some(a), Some(b)) => b < a || (a == b && SAME_LAYER.contains(&(from, to))),
        _ => false,
    }
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("src is readable").flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_module_imports_against_the_layering() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let layer: BTreeMap<&str, u8> = LAYERS.iter().copied().collect();
    let path = regex::Regex::new(r"crate::([a-z_]+)").expect("regex");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut wrong = Vec::new();
    let mut seen = 0;
    for f in &files {
        let rel = f.strip_prefix(&src).expect("under src");
        let top = rel.components().next().expect("a component").as_os_str().to_string_lossy().to_string();
        let from = top.trim_end_matches(".rs").to_string();
        if from == "lib" || from == "main" {
            continue;
        }
        assert!(
            layer.contains_key(from.as_str()),
            "src/{} is a module the layering does not name",
            rel.display()
        );
        let text = std::fs::read_to_string(f).expect("readable");
        for (n, line) in text.lines().enumerate() {
            if line.trim_start().starts_with("//") {
                continue;
            }
            for c in path.captures_iter(line) {
                let to = &c[1];
                if to == from {
                    continue;
                }
                seen += 1;
                if !allowed(&from, to, &layer) {
                    wrong.push(format!("src/{}:{}: `{from}` imports `{to}`", rel.display(), n + 1));
                }
            }
        }
    }
    // The scan must see the crate's imports, or it proves nothing.
    assert!(seen > 100, "only {seen} cross-module paths found");
    assert!(wrong.is_empty(), "imports against ARCHITECTURE.md's layering:\n{}", wrong.join("\n"));
}

#[test]
fn the_rule_refuses_the_edges_it_is_about() {
    let layer: BTreeMap<&str, u8> = LAYERS.iter().copied().collect();
    for (from, to) in
        [("api", "cli"), ("check", "fmt"), ("diagnostic", "lsp"), ("hj", "check"), ("plot", "sim")]
    {
        assert!(!allowed(from, to, &layer), "{from} -> {to}");
    }
    for (from, to) in
        [("cli", "serve"), ("fmt", "check"), ("verify", "hj"), ("hj", "model"), ("plot", "verify")]
    {
        assert!(allowed(from, to, &layer), "{from} -> {to}");
    }
}
