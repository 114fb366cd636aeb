//! `islc fmt`: the canonical layout of `.isl` files, printed from the front end's spanned AST
//! (no second parser).
//!
//! The layout: four-space indentation; one declaration per line; blocks (`model`, `grid`,
//! `vehicle`) open on the declaration's line and close on their own line; single spaces around
//! binary operators (`^` and units such as `m/s^2` stay tight); the minimal parentheses the
//! precedence tables need (plus parentheses around a quantity with a unit on the right of `*`,
//! `/` or either side of `^`, which `2 m^2` would otherwise misread). A formula or parameter
//! list that does not fit in [`Options::width`] columns is broken at its loosest top-level
//! operator (one operand per continuation line, indented four more) or one parameter per line.
//! Source order is kept everywhere; one blank line separates items that were separated by
//! blank lines.
//!
//! Comments are collected by [`comments::scan`] and re-attached by byte position: a comment on
//! its own line stays before the item it precedes, a comment after an item on the same line
//! stays there; a comment *inside* a one-line declaration (e.g. between two operands of a
//! multi-line `spec`) moves to its own line just before that declaration. No comment is ever
//! dropped (a unit test and the integration tests count them).
//!
//! Operators are printed as written by default ([`OpStyle::Keep`]), or all as ASCII words
//! (`and`, `always`, `<=`, `in`, `pi`, `*`) or all as Unicode symbols (`∧`, `□`, `≤`, `∈`,
//! `π`, `·`; `until` prints as `U`).

/// The comment scanner lives with the grammar (`check` needs it too); re-exported here.
pub use crate::syntax::comments;
mod printer;

use crate::diagnostic::{Diagnostic, Severity};
use crate::source::{SourceId, SourceMap};
use crate::syntax;

/// How set, temporal, comparison and arithmetic operators are spelled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum OpStyle {
    /// Each operator as the user wrote it.
    #[default]
    Keep,
    /// `and or not implies minus eventually always until <= >= in pi *`
    Ascii,
    /// `∧ ∨ ¬ → ∖ ◇ □ U ≤ ≥ ∈ π ·`
    Unicode,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Options {
    pub style: OpStyle,
    /// The line width beyond which formulas and parameter lists are broken.
    pub width: usize,
}

impl Default for Options {
    fn default() -> Options {
        Options { style: OpStyle::Keep, width: 100 }
    }
}

/// Format source `id` of `map`. `Err` holds the syntax errors when the text does not parse
/// cleanly: such a file is never reformatted (nothing may be lost).
pub fn format_source(map: &SourceMap, id: SourceId, opts: &Options) -> Result<String, Vec<Diagnostic>> {
    let text = &map.get(id).text;
    let (file, diags) = syntax::parse(map, id);
    let errors: Vec<Diagnostic> = diags.into_iter().filter(|d| d.severity == Severity::Error).collect();
    match file {
        Some(file) if errors.is_empty() => Ok(printer::print(text, &file, opts)),
        _ => Err(errors),
    }
}

/// Format a text on its own (diagnostics then refer to a source named `name`).
pub fn format_text(name: &str, text: &str, opts: &Options) -> Result<String, (SourceMap, Vec<Diagnostic>)> {
    let mut map = SourceMap::new();
    let id = map.add(name, text, false);
    format_source(&map, id, opts).map_err(|d| (map, d))
}

/// The meaning of a file that checks: its HIR as JSON without spans (names with whitespace
/// removed, or, with `keep_names == false`, blanked: anonymous sets are named by their source
/// text, which `--ascii`/`--unicode` respell). `Err` holds the errors of a file that does not
/// check. `islc fmt` writes a file only when this is the same before and after formatting.
pub fn meaning(
    map: &mut SourceMap,
    id: SourceId,
    loader: &dyn crate::check::Loader,
    keep_names: bool,
) -> Result<serde_json::Value, Vec<Diagnostic>> {
    let (hir, diags) = crate::check::check_source(map, id, loader);
    let Some(hir) = hir else {
        return Err(diags.sorted().into_iter().filter(Diagnostic::is_error).collect());
    };
    let mut v = serde_json::to_value(hir)
        .map_err(|e| vec![Diagnostic::internal(format!("HIR not serializable: {e}"))])?;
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
    Ok(v)
}

#[cfg(test)]
mod tests;
