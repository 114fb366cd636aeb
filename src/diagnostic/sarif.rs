//! SARIF 2.1.0 output (`islc check --format sarif`) for code-scanning services.
//!
//! One log with one run: the tool's driver lists every diagnostic code as a rule (id, title,
//! default level), and each diagnostic is a result with its rule, level, message (notes and help
//! appended as lines), its primary place as the location and its secondary labels as related
//! locations. Regions are 1-based with `columnKind: unicodeCodePoints`, the columns `islc check`
//! prints elsewhere; `endColumn` is the column just past the span, as SARIF counts it.
//!
//! Artifact URIs: a relative path is relative to `%SRCROOT%` (the working directory of the run,
//! given in `originalUriBaseIds`), an absolute path is a `file:` URI, and a stdlib module
//! `<stdlib/models/x.isl>` is `models/x.isl` relative to `ISLC_STDLIB`. The log is validated
//! against the OASIS schema (vendored in `tests/fixtures/sarif/`) by `tests/python/test_sarif.py`.

use super::{Code, Diagnostic, Label, Severity};
use crate::source::SourceMap;
use serde_json::{Value, json};

/// The `$schema` written into every log.
pub const SCHEMA_URI: &str = "https://json.schemastore.org/sarif-2.1.0.json";

/// The URI base of relative paths.
pub const SRCROOT: &str = "%SRCROOT%";

/// The URI base of stdlib modules.
pub const STDLIB_BASE: &str = "ISLC_STDLIB";

fn level(s: Severity) -> &'static str {
    match s {
        Severity::Error => "error",
        Severity::Warning => "warning",
    }
}

/// Percent-encode a relative path as a URI reference (unreserved bytes and `/` kept; `\` as `/`).
fn encode_path(p: &str) -> String {
    let mut out = String::with_capacity(p.len());
    for &c in p.as_bytes() {
        match c {
            b'\\' => out.push('/'),
            c if c.is_ascii_alphanumeric() || b"-._~/".contains(&c) => out.push(c as char),
            c => out.push_str(&format!("%{c:02X}")),
        }
    }
    out
}

/// The `artifactLocation` of a source name.
fn artifact_location(name: &str, is_stdlib: bool) -> Value {
    if is_stdlib {
        let rel = name.trim_start_matches("<stdlib/").trim_end_matches('>');
        return json!({"uri": encode_path(rel), "uriBaseId": STDLIB_BASE});
    }
    let p = std::path::Path::new(name);
    if p.is_absolute() {
        json!({"uri": super::uri::from_path(p)})
    } else {
        json!({"uri": encode_path(name.trim_start_matches("./")), "uriBaseId": SRCROOT})
    }
}

fn physical_location(map: &SourceMap, l: &Label) -> Value {
    let src = map.get(l.span.source);
    let (start_line, start_column) = src.line_col(l.span.start as usize);
    let (end_line, end_column) = src.line_col(l.span.end as usize);
    json!({
        "artifactLocation": artifact_location(&src.name, src.is_stdlib),
        "region": {
            "startLine": start_line,
            "startColumn": start_column,
            "endLine": end_line,
            "endColumn": end_column,
        },
    })
}

/// One SARIF `result` for a diagnostic.
pub fn result(map: &SourceMap, d: &Diagnostic) -> Value {
    let mut text = d.message.clone();
    for n in &d.notes {
        text.push_str(&format!("\nnote: {n}"));
    }
    for h in &d.help {
        text.push_str(&format!("\nhelp: {h}"));
    }
    let rule_index = Code::ALL.iter().position(|c| *c == d.code).unwrap_or(0);
    let mut r = json!({
        "ruleId": d.code.as_str(),
        "ruleIndex": rule_index,
        "level": level(d.severity),
        "message": {"text": text},
    });
    if let Some(p) = &d.primary {
        let mut loc = json!({"physicalLocation": physical_location(map, p)});
        if !p.message.is_empty() {
            loc["message"] = json!({"text": p.message});
        }
        r["locations"] = json!([loc]);
    }
    if !d.secondary.is_empty() {
        let related: Vec<Value> = d
            .secondary
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let mut loc = json!({"id": i, "physicalLocation": physical_location(map, l)});
                if !l.message.is_empty() {
                    loc["message"] = json!({"text": l.message});
                }
                loc
            })
            .collect();
        r["relatedLocations"] = Value::Array(related);
    }
    r
}

/// Every diagnostic code as a SARIF reporting descriptor, in [`Code::ALL`] order (the
/// `ruleIndex` of a result is its position here).
pub fn rules() -> Vec<Value> {
    Code::ALL
        .iter()
        .map(|c| {
            let default = if c.as_str().starts_with('W') { "warning" } else { "error" };
            json!({
                "id": c.as_str(),
                "shortDescription": {"text": c.title()},
                "defaultConfiguration": {"level": default},
            })
        })
        .collect()
}

/// The whole log for already rendered `results`; `srcroot` is the directory relative paths
/// start from (the working directory), as a `file:` URI ending in `/`.
pub fn log(results: Vec<Value>, srcroot: Option<&str>) -> Value {
    let mut bases = serde_json::Map::new();
    if let Some(root) = srcroot {
        bases.insert(SRCROOT.to_string(), json!({"uri": root}));
    }
    bases.insert(
        STDLIB_BASE.to_string(),
        json!({"description": {"text": "the standard library embedded in islc (`use std::...`)"}}),
    );
    json!({
        "$schema": SCHEMA_URI,
        "version": "2.1.0",
        "runs": [{
            "tool": {"driver": {
                "name": "islc",
                "version": env!("CARGO_PKG_VERSION"),
                "rules": rules(),
            }},
            "originalUriBaseIds": bases,
            "columnKind": "unicodeCodePoints",
            "results": results,
        }],
    })
}

/// The `file:` URI of the working directory, ending in `/` (the `%SRCROOT%` of a log).
pub fn cwd_uri() -> Option<String> {
    let cwd = std::env::current_dir().ok()?;
    let mut u = super::uri::from_path(&cwd);
    if !u.ends_with('/') {
        u.push('/');
    }
    Some(u)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::Span;

    #[test]
    fn results_carry_rule_level_region_and_related_locations() {
        let mut map = SourceMap::new();
        let id = map.add("dir/a b.isl", "set f = □ ◇ x;\nset g = y;\n", false);
        let std = map.add("<stdlib/models/dubins3d.isl>", "model Dubins3D {}\n", true);
        let x = map.get(id).text.find('x').unwrap_or(0);
        let y = map.get(id).text.find('y').unwrap_or(0);
        let d = Diagnostic::error(Code::E0201, "unknown set `x`")
            .with_primary(Span::new(id, x, x + 1), "not defined")
            .with_secondary(Span::new(std, 6, 14), "a model")
            .with_secondary(Span::new(id, y, y + 1), "")
            .with_note("a note")
            .with_help("write y");
        let r = result(&map, &d);
        assert_eq!(r["ruleId"], "E0201");
        assert_eq!(Code::ALL[r["ruleIndex"].as_u64().unwrap_or(0) as usize], Code::E0201);
        assert_eq!(r["level"], "error");
        assert_eq!(r["message"]["text"], "unknown set `x`\nnote: a note\nhelp: write y");
        let loc = &r["locations"][0];
        assert_eq!(loc["message"]["text"], "not defined");
        let pl = &loc["physicalLocation"];
        assert_eq!(pl["artifactLocation"], json!({"uri": "dir/a%20b.isl", "uriBaseId": "%SRCROOT%"}));
        // `□ ◇ x`: columns count characters, so `x` is column 13 and the region ends at 14.
        assert_eq!(pl["region"], json!({"startLine": 1, "startColumn": 13, "endLine": 1, "endColumn": 14}));
        let rel = r["relatedLocations"].as_array().cloned().unwrap_or_default();
        assert_eq!(rel.len(), 2);
        assert_eq!(
            rel[0]["physicalLocation"]["artifactLocation"],
            json!({"uri": "models/dubins3d.isl", "uriBaseId": "ISLC_STDLIB"})
        );
        assert_eq!(rel[0]["physicalLocation"]["region"]["startColumn"], 7);
        assert_eq!(rel[0]["message"]["text"], "a model");
        assert_eq!(rel[1]["id"], 1);
        assert!(rel[1].get("message").is_none());
        assert_eq!(rel[1]["physicalLocation"]["region"]["startLine"], 2);

        let w = Diagnostic::warning(Code::E0001, "no place");
        let r = result(&map, &w);
        assert_eq!(r["level"], "warning");
        assert!(r.get("locations").is_none());
    }

    #[test]
    fn log_lists_every_code_as_a_rule_with_its_default_level() {
        let doc = log(Vec::new(), Some("file:///work/"));
        assert_eq!(doc["version"], "2.1.0");
        let run = &doc["runs"][0];
        let rules = run["tool"]["driver"]["rules"].as_array().cloned().unwrap_or_default();
        assert_eq!(rules.len(), Code::ALL.len());
        for (r, c) in rules.iter().zip(Code::ALL) {
            assert_eq!(r["id"], c.as_str());
            assert_eq!(r["shortDescription"]["text"], c.title());
            let want = if c.as_str().starts_with('W') { "warning" } else { "error" };
            assert_eq!(r["defaultConfiguration"]["level"], want);
        }
        assert_eq!(run["originalUriBaseIds"]["%SRCROOT%"]["uri"], "file:///work/");
        assert_eq!(run["columnKind"], "unicodeCodePoints");
    }

    #[test]
    fn absolute_paths_are_file_uris() {
        assert_eq!(artifact_location("/tmp/x y.isl", false), json!({"uri": "file:///tmp/x%20y.isl"}));
        assert_eq!(
            artifact_location("./a\\b.isl", false),
            json!({"uri": "a/b.isl", "uriBaseId": "%SRCROOT%"})
        );
    }
}
