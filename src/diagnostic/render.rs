//! Rendering of diagnostics: `human` (ariadne), `short` (one line each) and `json`.
//! This is the only module that imports ariadne.
//!
//! Spans are byte offsets, so ariadne is configured with `IndexType::Byte` (its default counts
//! chars, which would shift every caret after a `∧`, `□` or `◇`). Trailing spaces ariadne
//! leaves on blank margin lines are trimmed so snapshots are stable.

use super::{Diagnostic, Severity};
use crate::source::SourceMap;
use ariadne::{Color, Config, IndexType, Label, Report, ReportKind};
use serde_json::json;

fn trim_lines(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for line in s.lines() {
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

/// Render diagnostics for a terminal, rustc style.
pub fn human(map: &SourceMap, diags: &[Diagnostic], color: bool) -> String {
    let mut cache = ariadne::sources(map.iter().map(|(_, s)| (s.name.clone(), s.text.clone())));
    let mut out = String::new();
    for d in diags {
        let kind = match d.severity {
            Severity::Error => ReportKind::Error,
            Severity::Warning => ReportKind::Warning,
        };
        let Some(primary) = &d.primary else {
            let sev = match d.severity {
                Severity::Error => "error",
                Severity::Warning => "warning",
            };
            out.push_str(&format!("[{}] {sev}: {}\n", d.code, d.message));
            for n in &d.notes {
                out.push_str(&format!("  = note: {n}\n"));
            }
            for h in &d.help {
                out.push_str(&format!("  = help: {h}\n"));
            }
            continue;
        };
        let name = |s: crate::source::SourceId| map.get(s).name.clone();
        let main_color = if d.is_error() { Color::Red } else { Color::Yellow };
        let config = Config::default().with_index_type(IndexType::Byte).with_color(color);
        let mut b = Report::build(kind, (name(primary.span.source), primary.span.range()))
            .with_config(config)
            .with_code(d.code)
            .with_message(&d.message)
            .with_label(
                Label::new((name(primary.span.source), primary.span.range()))
                    .with_message(&primary.message)
                    .with_color(main_color)
                    .with_order(0),
            );
        for (k, l) in d.secondary.iter().enumerate() {
            b = b.with_label(
                Label::new((name(l.span.source), l.span.range()))
                    .with_message(&l.message)
                    .with_color(Color::Blue)
                    .with_order(k as i32 + 1),
            );
        }
        for n in &d.notes {
            b = b.with_note(n);
        }
        for h in &d.help {
            b = b.with_help(h);
        }
        let mut buf = Vec::new();
        if b.finish().write(&mut cache, &mut buf).is_err() {
            out.push_str(&format!("[{}] {}\n", d.code, d.message));
            continue;
        }
        out.push_str(&trim_lines(&String::from_utf8_lossy(&buf)));
    }
    out
}

fn severity(s: Severity) -> &'static str {
    match s {
        Severity::Error => "error",
        Severity::Warning => "warning",
    }
}

/// `file:line:col: severity[code]: message`, one line per diagnostic.
pub fn short(map: &SourceMap, diags: &[Diagnostic]) -> String {
    let mut out = String::new();
    for d in diags {
        match &d.primary {
            Some(p) => {
                let src = map.get(p.span.source);
                let (line, col) = src.line_col(p.span.start as usize);
                out.push_str(&format!(
                    "{}:{line}:{col}: {}[{}]: {}\n",
                    src.name,
                    severity(d.severity),
                    d.code,
                    d.message
                ));
            }
            None => out.push_str(&format!("islc: {}[{}]: {}\n", severity(d.severity), d.code, d.message)),
        }
    }
    out
}

/// One JSON object per diagnostic (byte offsets; 1-based lines and columns, columns counting
/// Unicode scalar values; `utf16` gives the 0-based LSP position of the start).
pub fn json_value(map: &SourceMap, d: &Diagnostic) -> serde_json::Value {
    let label = |l: &super::Label, primary: bool| {
        let src = map.get(l.span.source);
        let (line, column) = src.line_col(l.span.start as usize);
        let (end_line, end_column) = src.line_col(l.span.end as usize);
        let (u_line, u_col) = src.line_col_utf16(l.span.start as usize);
        json!({
            "file": src.name,
            "start": l.span.start,
            "end": l.span.end,
            "line": line,
            "column": column,
            "end_line": end_line,
            "end_column": end_column,
            "utf16": {"line": u_line, "character": u_col},
            "primary": primary,
            "message": l.message,
        })
    };
    let mut labels = Vec::new();
    if let Some(p) = &d.primary {
        labels.push(label(p, true));
    }
    labels.extend(d.secondary.iter().map(|l| label(l, false)));
    json!({
        "code": d.code.as_str(),
        "severity": severity(d.severity),
        "title": d.code.title(),
        "message": d.message,
        "labels": labels,
        "notes": d.notes,
        "help": d.help,
    })
}

/// The JSON document for editors: `{"diagnostics": [...]}`.
pub fn json(map: &SourceMap, diags: &[Diagnostic]) -> String {
    let ds: Vec<_> = diags.iter().map(|d| json_value(map, d)).collect();
    let errors = diags.iter().filter(|d| d.is_error()).count();
    let doc = json!({"diagnostics": ds, "errors": errors, "warnings": diags.len() - errors});
    serde_json::to_string_pretty(&doc).unwrap_or_default()
}

/// Escape the message of a GitHub Actions workflow command.
fn github_data(s: &str) -> String {
    s.replace('%', "%25").replace('\r', "%0D").replace('\n', "%0A")
}

/// Escape a property value of a GitHub Actions workflow command (also `:` and `,`).
fn github_property(s: &str) -> String {
    github_data(s).replace(':', "%3A").replace(',', "%2C")
}

/// GitHub Actions workflow commands, one per diagnostic:
/// `::error file=F,line=L,col=C,endLine=L2,endColumn=C2,title=E0203::message` (warnings as
/// `::warning`). Lines and columns are 1-based, columns count Unicode scalar values; help lines
/// follow the message on their own (escaped) lines.
pub fn github(map: &SourceMap, diags: &[Diagnostic]) -> String {
    let mut out = String::new();
    for d in diags {
        let mut msg = d.message.clone();
        for h in &d.help {
            msg.push_str(&format!("\nhelp: {h}"));
        }
        let mut props = Vec::new();
        if let Some(p) = &d.primary {
            let src = map.get(p.span.source);
            let (line, col) = src.line_col(p.span.start as usize);
            let (end_line, end_col) = src.line_col(p.span.end as usize);
            props.push(format!("file={}", github_property(&src.name)));
            props.push(format!("line={line},col={col},endLine={end_line},endColumn={end_col}"));
        }
        props.push(format!("title={}", github_property(d.code.as_str())));
        out.push_str(&format!("::{} {}::{}\n", severity(d.severity), props.join(","), github_data(&msg)));
    }
    out
}

#[cfg(test)]
mod github_tests {
    use super::*;
    use crate::diagnostic::Code;
    use crate::source::Span;

    #[test]
    fn github_commands_escape_data_and_properties() {
        let mut map = SourceMap::new();
        let id = map.add("dir,a:b%.isl", "set f = □ ◇ x;\n", false);
        let x = map.get(id).text.find('x').unwrap_or(0);
        let d = Diagnostic::error(Code::E0001, "100% wrong\r\nreally")
            .with_primary(Span::new(id, x, x + 1), "here")
            .with_help("write y");
        let w = Diagnostic::warning(Code::E0001, "no place");
        let out = github(&map, &[d, w]);
        assert_eq!(
            out,
            "::error file=dir%2Ca%3Ab%25.isl,line=1,col=13,endLine=1,endColumn=14,title=E0001::100%25 wrong%0D%0Areally%0Ahelp: write y\n\
             ::warning title=E0001::no place\n"
        );
    }
}
