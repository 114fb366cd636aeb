//! Every example and stdlib file checks clean (no errors, no warnings); the small examples
//! have the shape later end-to-end tests rely on; and mutated examples or random bytes never
//! make the front end panic, with every diagnostic span inside its file.

use islc::check::{FsLoader, NoLoader, check_source};
use islc::diagnostic::render;
use islc::source::SourceMap;
use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn isl_files(dir: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![Path::new(env!("CARGO_MANIFEST_DIR")).join(dir)];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "isl") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

fn check_path(p: &Path) -> (SourceMap, Option<islc::check::hir::Hir>, Vec<islc::diagnostic::Diagnostic>) {
    let mut map = SourceMap::new();
    let id = map.add(p.display().to_string(), std::fs::read_to_string(p).unwrap(), false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    (map, hir, diags.sorted())
}

#[test]
fn examples_and_stdlib_check_clean() {
    let files: Vec<PathBuf> = isl_files("examples").into_iter().chain(isl_files("stdlib")).collect();
    assert!(files.len() >= 7, "{files:?}");
    for p in files {
        let (map, hir, diags) = check_path(&p);
        assert!(diags.is_empty(), "{}:\n{}", p.display(), render::human(&map, &diags, false));
        assert!(hir.is_some(), "{}", p.display());
    }
}

#[test]
fn small_examples_are_small_and_have_priorities() {
    for name in ["crossing_2d.isl", "dubins_merge.isl"] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").join(name);
        let (_, hir, _) = check_path(&p);
        let hir = hir.unwrap();
        assert!(hir.vehicles.len() >= 2, "{name}");
        assert_eq!(hir.priority.len(), hir.vehicles.len());
        let nodes: usize = hir.models.iter().map(|m| m.grid.num_nodes()).max().unwrap();
        assert!(nodes <= 40_000, "{name}: {nodes} nodes");
        let lowest = *hir.priority.last().unwrap();
        assert!(!hir.higher_than(lowest).is_empty());
    }
}

#[test]
fn stdlib_models_are_affine_with_the_documented_shapes() {
    let src = "use std::models::bicycle5d; use std::models::dubins3d;\n\
               use std::models::double_integrator; use std::models::single_integrator;";
    let mut map = SourceMap::new();
    let id = map.add("all.isl", src, false);
    let (hir, diags) = check_source(&mut map, id, &NoLoader);
    assert!(diags.is_empty() && hir.is_some());
    for (name, dim, inputs) in [
        ("<stdlib/models/bicycle5d.isl>", 5, 2),
        ("<stdlib/models/dubins3d.isl>", 3, 1),
        ("<stdlib/models/double_integrator.isl>", 4, 2),
        ("<stdlib/models/single_integrator.isl>", 2, 2),
    ] {
        let sid = map.find(name).unwrap_or_else(|| panic!("{name} registered"));
        assert!(map.get(sid).is_stdlib);
        let text = &map.get(sid).text;
        assert_eq!(text.matches("\n    state ").count(), dim, "{name}");
        assert_eq!(text.matches("\n    input ").count(), inputs, "{name}");
    }
}

/// Check `text` and assert the invariants a user relies on: no panic (the harness catches it),
/// every span inside its source on char boundaries, rendering succeeds.
fn robust(text: &str) {
    let mut map = SourceMap::new();
    let id = map.add("fuzz.isl", text, false);
    let (hir, diags) = check_source(&mut map, id, &NoLoader);
    let diags = diags.sorted();
    assert_eq!(hir.is_some(), !diags.iter().any(|d| d.is_error()));
    for d in &diags {
        for l in d.primary.iter().chain(&d.secondary) {
            let t = &map.get(l.span.source).text;
            assert!(l.span.start <= l.span.end && l.span.end as usize <= t.len(), "{d:?}");
            assert!(
                t.is_char_boundary(l.span.start as usize) && t.is_char_boundary(l.span.end as usize),
                "{d:?}"
            );
        }
    }
    // Syntax-error recovery reports each broken declaration once, and a bounded number of them.
    let syntax: Vec<_> = diags.iter().filter(|d| d.code.to_string().starts_with("E01")).collect();
    assert!(syntax.len() <= islc::syntax::parser::MAX_SYNTAX_ERRORS, "{syntax:?}");
    let mut spans: Vec<_> = syntax.iter().filter_map(|d| d.primary.as_ref().map(|l| l.span)).collect();
    let n = spans.len();
    spans.sort_by_key(|s| (s.start, s.end));
    spans.dedup();
    assert_eq!(spans.len(), n, "one error per place: {syntax:?}");
    let _ = render::human(&map, &diags, false);
    let _ = render::short(&map, &diags);
    let _ = render::json(&map, &diags);
}

fn examples() -> Vec<String> {
    isl_files("examples").iter().map(|p| std::fs::read_to_string(p).unwrap()).collect()
}

const TOKENS: &[&str] = &[
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ";",
    ",",
    "and",
    "or",
    "not",
    "□",
    "◇",
    "¬",
    "∧",
    "U",
    "until",
    "->",
    "&&",
    "0",
    "-1e3",
    "1e999",
    "m",
    "km/h",
    "deg",
    "s",
    "pi",
    "x",
    "theta",
    "'",
    "=",
    "<=",
    ">=",
    "in",
    "/*",
    "//",
    "set",
    "vehicle",
    "model",
    "grid",
    "conflict(higher)",
    "eventually[0 s, 1 s]",
    "\"",
    "\n",
    "é",
    "∖",
];

fn floor_boundary(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn truncated_examples_never_panic(which in 0usize..4, cut in 0.0f64..1.0) {
        let ex = examples();
        let t = &ex[which % ex.len()];
        let at = floor_boundary(t, (t.len() as f64 * cut) as usize);
        robust(&t[..at]);
    }

    #[test]
    fn mutated_examples_never_panic(
        which in 0usize..4,
        edits in proptest::collection::vec((0.0f64..1.0, 0.0f64..1.0, 0usize..TOKENS.len(), 0u8..3), 1..6),
    ) {
        let ex = examples();
        let mut t = ex[which % ex.len()].clone();
        for (a, b, tok, kind) in edits {
            let i = floor_boundary(&t, (t.len() as f64 * a) as usize);
            let j = floor_boundary(&t, i + ((t.len() - i) as f64 * b * 0.05) as usize);
            match kind {
                0 => t.replace_range(i..j, ""),
                1 => t.insert_str(i, TOKENS[tok]),
                _ => {
                    let piece = t[i..j].to_string();
                    t.insert_str(j, &piece);
                }
            }
        }
        robust(&t);
    }

    #[test]
    fn shuffled_examples_never_panic(which in 0usize..4, seed in proptest::collection::vec(0usize..1000, 0..400)) {
        let ex = examples();
        let mut lines: Vec<&str> = ex[which % ex.len()].lines().collect();
        for (k, s) in seed.iter().enumerate() {
            let n = lines.len();
            lines.swap(k % n, s % n);
        }
        robust(&lines.join("\n"));
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        robust(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn random_token_soup_never_panics(toks in proptest::collection::vec(0usize..TOKENS.len(), 0..80)) {
        let t: Vec<&str> = toks.iter().map(|&i| TOKENS[i]).collect();
        robust(&t.join(" "));
    }
}

#[test]
fn pathological_inputs_do_not_hang_or_overflow() {
    robust("");
    robust(&"(".repeat(100_000));
    robust(&format!("set a = {};", vec!["x >= 0 m"; 5000].join(" and ")));
    robust(&format!("set a = {}x{};", "not ".repeat(5000), ""));
    robust(&format!("set a = x <= {};", vec!["1 m"; 3000].join(" + ")));
    robust(&"/*".repeat(1000));
    robust("\u{FEFF}set a = x <= 1 m;");
    let chain: String =
        (0..3000).map(|i| format!("set s{i} = s{};\nconst c{i} = c{} + 1 m;\n", i + 1, i + 1)).collect();
    robust(&format!("use std::models::single_integrator;\n{chain}set s3000 = x <= 0 m;\nconst c3000 = 0 m;"));
}
