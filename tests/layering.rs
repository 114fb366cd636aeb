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
    ("cache", 5),
    ("results", 5),
    ("driver", 5),
    ("control", 6),
    ("sim", 6),
    ("plot", 6),
    ("serve", 7),
    ("view", 7),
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
    ("verify", "results"),
    ("verify", "cache"),
    ("cache", "results"),
    ("driver", "cache"),
    ("driver", "results"),
    ("driver", "verify"),
    ("sim", "control"),
    ("serve", "view"),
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

/// The sibling modules each file of `src/<dir>/` names (`super::m` or `crate::<dir>::m`, outside
/// comments), by file.
fn sibling_imports(dir: &str) -> BTreeMap<String, std::collections::BTreeSet<String>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src").join(dir);
    let names: std::collections::BTreeSet<String> = std::fs::read_dir(&root)
        .expect("the directory is readable")
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            let stem = p.file_stem()?.to_string_lossy().to_string();
            (p.extension().is_some_and(|x| x == "rs") && stem != "mod").then_some(stem)
        })
        .collect();
    let re = regex::Regex::new(&format!(r"(?:\bsuper|crate::{dir})::([a-z_]+)")).expect("regex");
    let mut out = BTreeMap::new();
    for m in &names {
        let text = std::fs::read_to_string(root.join(format!("{m}.rs"))).expect("readable");
        // A file's own unit tests (`mod tests`, at its end) name its items through `super::`.
        let code = text.split("#[cfg(test)]\nmod tests").next().unwrap_or(&text);
        let mut to = std::collections::BTreeSet::new();
        for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for c in re.captures_iter(line) {
                if names.contains(&c[1]) && &c[1] != m {
                    to.insert(c[1].to_string());
                }
            }
        }
        out.insert(m.clone(), to);
    }
    out
}

/// A cycle of the graph, if it has one (the modules along it).
fn a_cycle(graph: &BTreeMap<String, std::collections::BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &BTreeMap<String, std::collections::BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in g.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|s| s == m).unwrap_or(0);
                    let mut c = stack[at..].to_vec();
                    c.push(m.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(m, g, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0
            && let Some(c) = visit(n, graph, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn the_executor_has_no_import_cycle() {
    let g = sibling_imports("verify");
    let edges: usize = g.values().map(|s| s.len()).sum();
    assert!(edges > 3, "src/verify: only {edges} imports between its files found");
    if let Some(c) = a_cycle(&g) {
        panic!("src/verify has an import cycle: {}", c.join(" -> "));
    }
    // The check finds a cycle where there is one.
    let g: BTreeMap<String, std::collections::BTreeSet<String>> = [
        ("a".to_string(), ["b".to_string()].into()),
        ("b".to_string(), ["c".to_string()].into()),
        ("c".to_string(), ["a".to_string()].into()),
    ]
    .into();
    assert_eq!(a_cycle(&g).map(|c| c.len()), Some(4));
}
