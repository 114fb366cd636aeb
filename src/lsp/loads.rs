//! Where the root document loads each other source, and how edits apply to a document.
//!
//! A diagnostic whose place is in a loaded file or a stdlib module is published to that file at
//! its real range (see [`super`]) and, in the root document, at the `use` that brought the
//! source in (directly, or through a file it loads) rather than at the top of the file.

use crate::check::stdlib;
use crate::source::{SourceId, SourceMap, Span};
use crate::syntax::ast;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The name under which `check` registers the target of `use` in source `from` (the same rule as
/// [`crate::check::check_source`]: stdlib display names; files relative to the including file).
fn target_name(map: &SourceMap, from: SourceId, u: &ast::UseDecl) -> Option<String> {
    match &u.target {
        ast::UseTarget::Module(path) => {
            let segs: Vec<&str> = path.iter().skip(1).map(|i| i.name.as_str()).collect();
            (path.first().map(|i| i.name.as_str()) == Some("std"))
                .then(|| stdlib::display_name(&format!("{}.isl", segs.join("/"))))
        }
        ast::UseTarget::File(rel) => {
            let src = map.get(from);
            let path: PathBuf = if src.is_stdlib {
                PathBuf::from(rel)
            } else {
                Path::new(&src.name).parent().map_or_else(|| PathBuf::from(rel), |d| d.join(rel))
            };
            Some(path.to_string_lossy().into_owned())
        }
    }
}

/// For every source other than `root`, the span (in `root`) of the `use` through which the root
/// loads it: its own `use`, or the root's `use` of the file that loads it.
/// `files` are the sources' syntax trees, sorted by source (a source without one, which did
/// not parse, loads nothing).
pub fn load_sites(
    map: &SourceMap,
    root: SourceId,
    files: &[(SourceId, ast::File)],
) -> BTreeMap<SourceId, Span> {
    // Who loads whom: the first `use` in breadth-first order from the root wins.
    let mut site: BTreeMap<SourceId, Span> = BTreeMap::new();
    let mut queue = std::collections::VecDeque::from([(root, None::<Span>)]);
    let mut seen = std::collections::BTreeSet::from([root]);
    while let Some((id, via)) = queue.pop_front() {
        let Ok(k) = files.binary_search_by_key(&id, |(i, _)| *i) else { continue };
        let file = &files[k].1;
        for item in &file.items {
            let ast::Item::Use(u) = item else { continue };
            let Some(target) = target_name(map, id, u).and_then(|n| map.find(&n)) else { continue };
            if seen.insert(target) {
                let here = via.unwrap_or(u.target_span);
                site.insert(target, here);
                queue.push_back((target, Some(here)));
            }
        }
    }
    site
}

/// Apply one `contentChanges` entry of `textDocument/didChange`: with a range (0-based lines,
/// UTF-16 columns) it replaces that range, without one it is the whole new text.
pub fn apply_change(text: &str, change: &lsp_types::TextDocumentContentChangeEvent) -> String {
    match change.range {
        None => change.text.clone(),
        Some(r) => {
            let start = super::analysis::offset_of(text, r.start.line, r.start.character);
            let end = super::analysis::offset_of(text, r.end.line, r.end.character).max(start);
            let mut out = String::with_capacity(text.len() + change.text.len());
            out.push_str(&text[..start]);
            out.push_str(&change.text);
            out.push_str(&text[end..]);
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lsp_types::{Position, Range, TextDocumentContentChangeEvent as Change};

    fn change(l0: u32, c0: u32, l1: u32, c1: u32, text: &str) -> Change {
        Change {
            range: Some(Range::new(Position::new(l0, c0), Position::new(l1, c1))),
            range_length: None,
            text: text.to_string(),
        }
    }

    #[test]
    fn ranged_changes_count_utf16_columns() {
        let t = "set a = □ x;\nset b = 𝐔 y;\n";
        // `𝐔` is two UTF-16 units: `y` is at column 11 of line 1.
        assert_eq!(apply_change(t, &change(1, 11, 1, 12, "zz")), "set a = □ x;\nset b = 𝐔 zz;\n");
        assert_eq!(apply_change(t, &change(0, 8, 0, 9, "◇")), "set a = ◇ x;\nset b = 𝐔 y;\n");
        // Across lines, and an insertion at the end.
        assert_eq!(apply_change(t, &change(0, 11, 1, 11, "")), "set a = □ xy;\n");
        assert_eq!(apply_change(t, &change(2, 0, 2, 0, "// end\n")), format!("{t}// end\n"));
        let full = Change { range: None, range_length: None, text: "x".into() };
        assert_eq!(apply_change(t, &full), "x");
    }

    #[test]
    fn load_sites_follow_files_and_stdlib_modules_to_the_roots_use() {
        let mut map = SourceMap::new();
        let root = map.add("d/main.isl", "use \"lanes.isl\";\nuse std::models::dubins3d;\n", false);
        let lanes = map.add("d/lanes.isl", "use \"more/x.isl\";\n", false);
        let x = map.add("d/more/x.isl", "const k = 1;\n", false);
        let dubins = map.add("<stdlib/models/dubins3d.isl>", "", true);
        let files: Vec<_> =
            map.iter().filter_map(|(id, _)| crate::syntax::parse(&map, id).0.map(|f| (id, f))).collect();
        let sites = load_sites(&map, root, &files);
        let text = &map.get(root).text;
        let at = |s: &Span| &text[s.start as usize..s.end as usize];
        assert_eq!(at(&sites[&lanes]), "\"lanes.isl\"");
        assert_eq!(at(&sites[&x]), "\"lanes.isl\"");
        assert_eq!(at(&sites[&dubins]), "std::models::dubins3d");
        assert!(!sites.contains_key(&root));
    }
}
