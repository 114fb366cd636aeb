//! Stage 1: source text -> spanned AST.
//!
//! The grammar is `grammar/isl.pest` (pest, a PEG); operator precedence of set and temporal
//! operators is one Pratt table in [`precedence`]. pest stops at the first error it cannot
//! recover from; common mistakes (`&&`, `||`, `!`, `->`, a word that is not a unit, an
//! unterminated comment) are parsed by error productions, reported, and parsing continues.
//! After any other error the broken declaration is blanked and the file parsed again, so every
//! broken declaration gets its own error (`parser::recover`).

pub mod ast;
pub mod comments;
pub mod error;
pub mod parser;
pub mod precedence;

use crate::diagnostic::Diagnostic;
use crate::source::{SourceId, SourceMap};

/// The keywords that start a top-level declaration.
pub const DECLARATION_KEYWORDS: &[&str] =
    &["use", "model", "grid", "horizon", "const", "set", "vehicle", "priority", "clearance"];

/// Parse one source of `map`. `None` when the text does not parse (the diagnostics then hold
/// the syntax errors, one per broken declaration).
pub fn parse(map: &SourceMap, id: SourceId) -> (Option<ast::File>, Vec<Diagnostic>) {
    parser::parse_text(id, &map.get(id).text)
}

#[cfg(test)]
mod tests {
    use super::ast::{Item, LogicKind};
    use super::parser::parse_text;
    use crate::source::SourceId;

    /// A compact rendering of a formula's structure, without spans.
    fn shape(l: &super::ast::Logic) -> String {
        match &l.kind {
            LogicKind::SetRef { name, .. } => name.name.clone(),
            LogicKind::Conflict { higher, .. } => format!("conflict({higher})"),
            LogicKind::Bool(b) => b.to_string(),
            LogicKind::Compare { .. } => "cmp".into(),
            LogicKind::In { .. } => "in".into(),
            LogicKind::TupleIn { .. } => "tuple".into(),
            LogicKind::Not(a) => format!("¬{}", shape(a)),
            LogicKind::And(a, b) => format!("({} ∧ {})", shape(a), shape(b)),
            LogicKind::Or(a, b) => format!("({} ∨ {})", shape(a), shape(b)),
            LogicKind::Minus(a, b) => format!("({} ∖ {})", shape(a), shape(b)),
            LogicKind::Implies(a, b) => format!("({} → {})", shape(a), shape(b)),
            LogicKind::Until(a, b, t) => {
                format!("({} U{} {})", shape(a), if t.is_some() { "[]" } else { "" }, shape(b))
            }
            LogicKind::Eventually(a, t) => format!("◇{}{}", if t.is_some() { "[]" } else { "" }, shape(a)),
            LogicKind::Always(a, t) => format!("□{}{}", if t.is_some() { "[]" } else { "" }, shape(a)),
        }
    }

    fn set_body(src: &str) -> String {
        let (file, diags) = parse_text(SourceId(0), src);
        assert!(diags.is_empty(), "{diags:?}");
        match &file.unwrap().items[0] {
            Item::Set(s) => shape(&s.body),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn precedence_of_set_and_temporal_operators() {
        assert_eq!(set_body("set f = eventually g and always c;"), "(◇g ∧ □c)");
        assert_eq!(set_body("set f = not a and b or c;"), "((¬a ∧ b) ∨ c)");
        assert_eq!(set_body("set f = a or b and c minus d;"), "(a ∨ ((b ∧ c) ∖ d))");
        assert_eq!(set_body("set f = a implies b implies c;"), "(a → (b → c))");
        assert_eq!(set_body("set f = a until b and c;"), "((a U b) ∧ c)");
        assert_eq!(set_body("set f = always[0 s, 1 s] not a;"), "□[]¬a");
        assert_eq!(set_body("set f = a until[1 s, 2 s] b;"), "(a U[] b)");
    }

    #[test]
    fn unicode_and_ascii_are_the_same_language() {
        let ascii = "set f = eventually g and always (a or not b) and always not conflict(higher) \
                     and (a until b) and (a minus b) and (a implies b);";
        let uni = "set f = ◇ g ∧ □ (a ∨ ¬b) ∧ □ ¬conflict(higher) ∧ (a U b) ∧ (a ∖ b) ∧ (a → b);";
        assert_eq!(set_body(ascii), set_body(uni));
    }

    #[test]
    fn keywords_need_a_word_boundary() {
        // `nothing` is a name, not `not hing`; `Until2` is a name, not `U ntil2`.
        assert_eq!(set_body("set f = nothing and Until2 or order;"), "((nothing ∧ Until2) ∨ order)");
        assert_eq!(set_body("set f = always notable;"), "□notable");
    }

    #[test]
    fn spans_are_bytes_after_unicode() {
        let src = "set f = ◇ g ∧ □ abc;";
        let (file, _) = parse_text(SourceId(0), src);
        let Item::Set(s) = &file.unwrap().items[0] else { panic!() };
        let LogicKind::And(_, b) = &s.body.kind else { panic!() };
        let LogicKind::Always(c, _) = &b.kind else { panic!() };
        assert_eq!(&src[c.span.range()], "abc");
        assert_eq!(&src[b.op_span.range()], "□");
    }

    #[test]
    fn describe_never_shows_rule_names() {
        for r in [super::parser::Rule::and_op, super::parser::Rule::semi, super::parser::Rule::ident] {
            let d = super::error::describe(r).unwrap();
            assert!(!d.contains('_'), "{d}");
        }
    }
}
