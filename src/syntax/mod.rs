//! Stage 1: source text -> spanned AST.
//!
//! The grammar is `grammar/isl.pest` (pest, a PEG); operator precedence of set and temporal
//! operators is one Pratt table in [`precedence`]. pest stops at the first error it cannot
//! recover from; common mistakes (`&&`, `||`, `!`, `->`, a word that is not a unit, an
//! unterminated comment) are parsed by error productions, reported, and parsing continues.

pub mod ast;
pub mod error;
pub mod parser;
pub mod precedence;

use crate::diagnostic::Diagnostic;
use crate::source::{SourceId, SourceMap};

/// Parse one source of `map`. `None` when the text does not parse (the diagnostics then hold
/// the syntax error).
pub fn parse(map: &SourceMap, id: SourceId) -> (Option<ast::File>, Vec<Diagnostic>) {
    parser::parse_text(id, &map.get(id).text)
}
