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

/// Lines longer than this many bytes are shown as windows around the labels' ends.
const LONG_LINE: usize = 240;
/// Bytes kept on each side of a label's end on a long line.
const CONTEXT: usize = 60;
/// Diagnostics printed per file by every format; the rest are counted in a final note
/// ([`cap`]), so a generated file with thousands of mistakes prints in bounded time and space.
pub const MAX_PER_FILE: usize = 200;

/// The diagnostics to print and how many were left out ([`MAX_PER_FILE`]).
pub fn cap(diags: &[Diagnostic]) -> (&[Diagnostic], usize) {
    let n = diags.len().min(MAX_PER_FILE);
    (&diags[..n], diags.len() - n)
}

/// The note printed after the first [`MAX_PER_FILE`] diagnostics of `file`.
pub fn omitted_note(file: &str, omitted: usize) -> String {
    format!(
        "and {omitted} more diagnostic{} in `{file}` not shown (only the first {MAX_PER_FILE} are printed; fix these first)",
        if omitted == 1 { "" } else { "s" }
    )
}

/// Characters ariadne breaks lines at besides `\n`; shown as spaces so its line numbers agree
/// with ours.
fn is_other_line_break(c: char) -> bool {
    matches!(c, '\r' | '\x0B' | '\x0C' | '\u{85}' | '\u{2028}' | '\u{2029}')
}

/// The lines of one source that one report shows, with everything else blanked: lines without
/// a label end are empty (ariadne skips them), long lines are cut to windows around the label
/// ends with `…` between. Building it costs the shown lines plus a byte per line above them,
/// never the text of the file.
struct Excerpt {
    text: String,
    /// Original byte offset of each label end -> byte offset in `text`.
    points: std::collections::HashMap<usize, usize>,
}

/// The line a label end is drawn on: an offset at the very end of a text that ends in a
/// newline belongs to the last line (after its newline, as ariadne draws "unexpected end of
/// file"), not to the empty line after it.
fn line_of(src: &crate::source::Source, offset: usize) -> usize {
    let len = src.text.len();
    if offset >= len && src.text.ends_with('\n') { src.line_index(len - 1) } else { src.line_index(offset) }
}

/// The header's 1-based line and column of a label start (see [`line_of`]).
fn header_line_col(src: &crate::source::Source, offset: usize) -> (usize, usize) {
    let len = src.text.len();
    if offset >= len && src.text.ends_with('\n') {
        let (l, c) = src.line_col(len - 1);
        (l, c + 1)
    } else {
        src.line_col(offset)
    }
}

fn floor_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn ceil_boundary(s: &str, mut i: usize) -> usize {
    while i < s.len() && !s.is_char_boundary(i) {
        i += 1;
    }
    i
}

impl Excerpt {
    fn new(src: &crate::source::Source, points: &[usize]) -> Excerpt {
        use std::collections::{BTreeMap, BTreeSet, HashMap};
        let mut by_line: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
        for &p in points {
            let p = p.min(src.text.len());
            by_line.entry(line_of(src, p)).or_default().insert(p);
        }
        let first_line = by_line.keys().next().copied().unwrap_or(0);
        let last_line = by_line.keys().next_back().copied().unwrap_or(0);
        // Empty lines stand for the lines above, so ariadne numbers the lines right (its margin
        // ignores `with_display_line_offset`); they cost a byte each, never the line's text.
        let mut text = "\n".repeat(first_line);
        let mut map = HashMap::new();
        for l in first_line..=last_line {
            if l > first_line {
                text.push('\n');
            }
            let Some(ps) = by_line.get(&l) else { continue };
            let r = src.line_range(l);
            let line = &src.text[r.clone()];
            let rel: Vec<usize> = ps.iter().map(|&p| p - r.start).collect();
            let mut windows: Vec<(usize, usize)> = Vec::new();
            if line.len() <= LONG_LINE {
                windows.push((0, line.len()));
            } else {
                for &p in &rel {
                    let a = floor_boundary(line, p.saturating_sub(CONTEXT));
                    let b = ceil_boundary(line, (p + CONTEXT).min(line.len()));
                    match windows.last_mut() {
                        Some(w) if a <= w.1 => w.1 = w.1.max(b),
                        _ => windows.push((a, b)),
                    }
                }
            }
            let mut next = rel.iter().peekable();
            let mut copied_to = 0;
            for (a, b) in windows {
                if a > copied_to {
                    text.push('…');
                }
                for (i, ch) in line[a..b].char_indices() {
                    while let Some(&&p) = next.peek() {
                        if p > a + i {
                            break;
                        }
                        map.insert(p + r.start, text.len());
                        next.next();
                    }
                    text.push(if is_other_line_break(ch) { ' ' } else { ch });
                }
                copied_to = b;
            }
            if copied_to < line.len() {
                // Points at the cut end of the line land after the ellipsis.
                text.push('…');
            }
            for &p in next {
                // At the end of the line, or (end of file) just after its newline.
                map.insert(p + r.start, text.len() + usize::from(p > line.len()));
            }
        }
        // The last line keeps its newline: ariadne counts it in a line's length (the arrow of a
        // multi-line label ending there).
        if last_line + 1 < src.line_count() {
            text.push('\n');
        }
        Excerpt { text, points: map }
    }

    fn map(&self, src: &crate::source::Source, offset: usize) -> usize {
        self.points.get(&offset.min(src.text.len())).copied().unwrap_or(0)
    }
}

/// Render one diagnostic with a span through ariadne, on excerpts of its sources.
fn human_one(map: &SourceMap, d: &Diagnostic, primary: &super::Label, color: bool) -> Option<String> {
    use crate::source::SourceId;
    let kind = match d.severity {
        Severity::Error => ReportKind::Error,
        Severity::Warning => ReportKind::Warning,
    };
    // Sources in order of first appearance, primary first; the label ends each one shows.
    let labels: Vec<&super::Label> = std::iter::once(primary).chain(&d.secondary).collect();
    let mut order: Vec<SourceId> = Vec::new();
    for l in &labels {
        if !order.contains(&l.span.source) {
            order.push(l.span.source);
        }
    }
    let ends = |l: &super::Label| {
        let r = l.span.range();
        // The line of the last byte is the one ariadne draws the end on.
        [r.start, r.end, r.end.saturating_sub(1).max(r.start)]
    };
    let mut excerpts = Vec::new();
    for (k, &id) in order.iter().enumerate() {
        let points: Vec<usize> =
            labels.iter().filter(|l| l.span.source == id).flat_map(|l| ends(l)).collect();
        // A token no source text or name contains; replaced by the real `name:line:col` below.
        let token = format!("\u{1}islc-source-{k}\u{1}");
        excerpts.push((id, token, Excerpt::new(map.get(id), &points)));
    }
    let find = |id: SourceId| excerpts.iter().find(|e| e.0 == id).map(|e| (&e.1, &e.2));
    let span_of = |l: &super::Label| {
        let (token, ex) = find(l.span.source)?;
        let (src, r) = (map.get(l.span.source), l.span.range());
        let start = ex.map(src, r.start);
        Some((token.clone(), start..ex.map(src, r.end).max(start)))
    };
    let main_color = if d.is_error() { Color::Red } else { Color::Yellow };
    let config = Config::default().with_index_type(IndexType::Byte).with_color(color);
    let primary_span = span_of(primary)?;
    let mut b = Report::build(kind, primary_span.clone())
        .with_config(config)
        .with_code(d.code)
        .with_message(&d.message)
        .with_label(
            Label::new(primary_span).with_message(&primary.message).with_color(main_color).with_order(0),
        );
    for (k, l) in d.secondary.iter().enumerate() {
        b = b.with_label(
            Label::new(span_of(l)?).with_message(&l.message).with_color(Color::Blue).with_order(k as i32 + 1),
        );
    }
    for n in &d.notes {
        b = b.with_note(n);
    }
    for h in &d.help {
        b = b.with_help(h);
    }
    let sources: std::collections::HashMap<String, ariadne::Source<String>> = excerpts
        .iter()
        .map(|(_, token, ex)| (token.clone(), ariadne::Source::from(ex.text.clone())))
        .collect();
    let missing = |id: &String| Err::<String, String>(format!("no source `{id}`"));
    let mut cache = ariadne::FnCache::new(missing).with_sources(sources);
    let mut buf = Vec::new();
    b.finish().write(&mut cache, &mut buf).ok()?;
    let mut out = String::from_utf8_lossy(&buf).into_owned();
    // Headers, in output order, one per group of labels as ariadne forms them (labels in
    // order; a new group when the source changes or a label lies above the previous one). The
    // first names the primary, each later one its own first label (ariadne would repeat the
    // primary's position above a secondary in the same file), with the true line and column.
    let mut groups: Vec<(SourceId, usize, usize)> = Vec::new(); // (source, last line, header offset)
    for (k, l) in labels.iter().enumerate() {
        let src = map.get(l.span.source);
        let r = l.span.range();
        let line = line_of(src, r.end.saturating_sub(1).max(r.start));
        match groups.last_mut() {
            Some(g) if g.0 == l.span.source && g.1 <= line => g.1 = line,
            _ => {
                groups.push((l.span.source, line, if k == 0 { primary.span.start as usize } else { r.start }))
            }
        }
    }
    let mut from = 0;
    for (id, _, at) in &groups {
        let Some((_, token, _)) = excerpts.iter().find(|e| e.0 == *id) else { continue };
        let Some(found) = out[from..].find(token.as_str()) else { break };
        let pos = from + found;
        let rest = &out[pos + token.len()..];
        let tail = rest
            .char_indices()
            .find(|&(i, c)| !(c.is_ascii_digit() || c == '?' || (c == ':' && i < 16)))
            .map_or(rest.len(), |(i, _)| i);
        let src = map.get(*id);
        let (line, col) = header_line_col(src, *at);
        let real = format!("{}:{line}:{col}", src.name);
        out.replace_range(pos..pos + token.len() + tail, &real);
        from = pos + real.len();
    }
    // Any header not matched above (none expected) still gets its source's name.
    for (id, token, _) in &excerpts {
        out = out.replace(token.as_str(), &map.get(*id).name);
    }
    Some(trim_lines(&out))
}

/// Render diagnostics for a terminal, rustc style. Cost is linear in the shown lines: each
/// report sees only excerpts of its sources ([`Excerpt`]), so long lines are elided around
/// the span and never re-scanned per diagnostic.
pub fn human(map: &SourceMap, diags: &[Diagnostic], color: bool) -> String {
    let mut out = String::new();
    for d in diags {
        let Some(primary) = &d.primary else {
            let sev = severity(d.severity);
            out.push_str(&format!("[{}] {sev}: {}\n", d.code, d.message));
            for n in &d.notes {
                out.push_str(&format!("  = note: {n}\n"));
            }
            for h in &d.help {
                out.push_str(&format!("  = help: {h}\n"));
            }
            continue;
        };
        match human_one(map, d, primary, color) {
            Some(s) => out.push_str(&s),
            None => out.push_str(&format!("[{}] {}\n", d.code, d.message)),
        }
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
pub(crate) fn github_property(s: &str) -> String {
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
