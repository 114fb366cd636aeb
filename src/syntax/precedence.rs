//! Operator precedence: one Pratt table for set and temporal operators, one for arithmetic.
//!
//! Set / LTL operators, loosest first:
//!
//! | level | operators                                   | associativity |
//! |-------|---------------------------------------------|---------------|
//! | 1     | `implies` `→`                               | right         |
//! | 2     | `or` `∨`                                    | left          |
//! | 3     | `and` `∧`, `minus` `∖`                      | left          |
//! | 4     | `until` `U` (optionally `U[a, b]`)          | right         |
//! | 5     | prefix `not` `¬`, `eventually` `◇`, `always` `□` | prefix   |
//!
//! So `eventually g and always c` is `(◇g) ∧ (□c)`, and `not a and b` is `(¬a) ∧ b`.
//! Arithmetic: `+ -` < `* /` < unary `-` < `^` (right associative), so `-x^2` is `-(x^2)`.

use super::ast::{ArithOp, LogicKind};
use super::parser::Rule;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use std::sync::LazyLock;

/// A set or temporal operator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LogicOp {
    Implies,
    Or,
    And,
    Minus,
    Until,
    Not,
    Eventually,
    Always,
}

/// How an operator combines its operands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fixity {
    Left,
    Right,
    Prefix,
}

/// Everything islc knows about one operator, in one place: the grammar rule that parses it,
/// its precedence level and fixity (the Pratt parser's table), its spellings (the formatter's
/// ASCII and Unicode forms, the LSP's keyword) and the other spellings the grammar accepts.
#[derive(Clone, Copy, Debug)]
pub struct OpInfo {
    pub op: LogicOp,
    pub rule: Rule,
    /// 1 binds loosest.
    pub level: u8,
    pub fixity: Fixity,
    /// The keyword (`islc fmt --ascii`, LSP completion).
    pub word: &'static str,
    /// The Unicode symbol (`islc fmt --unicode`).
    pub symbol: &'static str,
    /// Further spellings the grammar accepts and `islc fmt` keeps as written.
    pub aliases: &'static [&'static str],
}

/// The operator table, loosest first. The grammar (`grammar/isl.pest`) spells the same
/// operators; a test parses every spelling listed here and checks it yields this operator.
pub static LOGIC_OPS: [OpInfo; 8] = [
    OpInfo {
        op: LogicOp::Implies,
        rule: Rule::implies_op,
        level: 1,
        fixity: Fixity::Right,
        word: "implies",
        symbol: "→",
        aliases: &[],
    },
    OpInfo {
        op: LogicOp::Or,
        rule: Rule::or_op,
        level: 2,
        fixity: Fixity::Left,
        word: "or",
        symbol: "∨",
        aliases: &[],
    },
    OpInfo {
        op: LogicOp::And,
        rule: Rule::and_op,
        level: 3,
        fixity: Fixity::Left,
        word: "and",
        symbol: "∧",
        aliases: &[],
    },
    OpInfo {
        op: LogicOp::Minus,
        rule: Rule::minus_op,
        level: 3,
        fixity: Fixity::Left,
        word: "minus",
        symbol: "∖",
        aliases: &["\\"],
    },
    OpInfo {
        op: LogicOp::Until,
        rule: Rule::until_op,
        level: 4,
        fixity: Fixity::Right,
        word: "until",
        symbol: "U",
        aliases: &["𝐔"],
    },
    OpInfo {
        op: LogicOp::Not,
        rule: Rule::not_op,
        level: 5,
        fixity: Fixity::Prefix,
        word: "not",
        symbol: "¬",
        aliases: &[],
    },
    OpInfo {
        op: LogicOp::Eventually,
        rule: Rule::eventually_op,
        level: 5,
        fixity: Fixity::Prefix,
        word: "eventually",
        symbol: "◇",
        aliases: &[],
    },
    OpInfo {
        op: LogicOp::Always,
        rule: Rule::always_op,
        level: 5,
        fixity: Fixity::Prefix,
        word: "always",
        symbol: "□",
        aliases: &[],
    },
];

/// The level of operands that are no operator (atoms, comparisons, parenthesised formulas).
pub const ATOM_LEVEL: u8 = 6;

impl LogicOp {
    /// This operator's row of [`LOGIC_OPS`].
    pub fn info(self) -> &'static OpInfo {
        let i = match self {
            LogicOp::Implies => 0,
            LogicOp::Or => 1,
            LogicOp::And => 2,
            LogicOp::Minus => 3,
            LogicOp::Until => 4,
            LogicOp::Not => 5,
            LogicOp::Eventually => 6,
            LogicOp::Always => 7,
        };
        &LOGIC_OPS[i]
    }

    /// The operator a grammar rule parses, if it parses one.
    pub fn of_rule(rule: Rule) -> Option<LogicOp> {
        LOGIC_OPS.iter().find(|o| o.rule == rule).map(|o| o.op)
    }
}

impl LogicKind {
    /// The operator at the top of this formula; `None` for atoms.
    pub fn op(&self) -> Option<LogicOp> {
        Some(match self {
            LogicKind::Compare { .. }
            | LogicKind::In { .. }
            | LogicKind::TupleIn { .. }
            | LogicKind::SetRef { .. }
            | LogicKind::Conflict { .. }
            | LogicKind::Bool(_) => return None,
            LogicKind::Not(_) => LogicOp::Not,
            LogicKind::And(..) => LogicOp::And,
            LogicKind::Or(..) => LogicOp::Or,
            LogicKind::Minus(..) => LogicOp::Minus,
            LogicKind::Implies(..) => LogicOp::Implies,
            LogicKind::Until(..) => LogicOp::Until,
            LogicKind::Eventually(..) => LogicOp::Eventually,
            LogicKind::Always(..) => LogicOp::Always,
        })
    }

    /// Precedence level of this node (higher binds tighter; [`ATOM_LEVEL`] for atoms).
    pub fn level(&self) -> u8 {
        self.op().map_or(ATOM_LEVEL, |o| o.info().level)
    }
}

/// The Pratt table of set and temporal operators, built from [`LOGIC_OPS`].
pub static LOGIC: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    let mut p = PrattParser::new();
    for level in 1..ATOM_LEVEL {
        let mut ops = LOGIC_OPS.iter().filter(|o| o.level == level).map(|o| match o.fixity {
            Fixity::Left => Op::infix(o.rule, Assoc::Left),
            Fixity::Right => Op::infix(o.rule, Assoc::Right),
            Fixity::Prefix => Op::prefix(o.rule),
        });
        if let Some(first) = ops.next() {
            p = p.op(ops.fold(first, |acc, o| acc | o));
        }
    }
    p
});

/// One row of the arithmetic table: the operator (`None` for prefix `-`), its grammar rule,
/// level (1 binds loosest) and fixity.
#[derive(Clone, Copy, Debug)]
pub struct ArithInfo {
    pub op: Option<ArithOp>,
    pub rule: Rule,
    pub level: u8,
    pub fixity: Fixity,
}

/// Arithmetic, loosest first: `+ -` < `* /` < unary `-` < `^` (right associative), so `-x^2`
/// is `-(x^2)`. The parser's Pratt table and the formatter's parenthesisation read it.
pub static ARITH_OPS: [ArithInfo; 6] = [
    ArithInfo { op: Some(ArithOp::Add), rule: Rule::add_op, level: 1, fixity: Fixity::Left },
    ArithInfo { op: Some(ArithOp::Sub), rule: Rule::sub_op, level: 1, fixity: Fixity::Left },
    ArithInfo { op: Some(ArithOp::Mul), rule: Rule::mul_op, level: 2, fixity: Fixity::Left },
    ArithInfo { op: Some(ArithOp::Div), rule: Rule::div_op, level: 2, fixity: Fixity::Left },
    ArithInfo { op: None, rule: Rule::neg_op, level: 3, fixity: Fixity::Prefix },
    ArithInfo { op: Some(ArithOp::Pow), rule: Rule::pow_op, level: 4, fixity: Fixity::Right },
];

/// The level of arithmetic operands that are no operator.
pub const ARITH_ATOM_LEVEL: u8 = 5;

impl ArithOp {
    /// The binary operator a grammar rule parses, if it parses one.
    pub fn of_rule(rule: Rule) -> Option<ArithOp> {
        ARITH_OPS.iter().find(|o| o.rule == rule).and_then(|o| o.op)
    }

    /// Precedence level (higher binds tighter).
    pub fn level(self) -> u8 {
        ARITH_OPS.iter().find(|o| o.op == Some(self)).map_or(ARITH_ATOM_LEVEL, |o| o.level)
    }
}

/// The level of unary minus.
pub fn neg_level() -> u8 {
    ARITH_OPS.iter().find(|o| o.op.is_none()).map_or(ARITH_ATOM_LEVEL, |o| o.level)
}

/// The precedence table of arithmetic, built from [`ARITH_OPS`].
pub static ARITH: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    let mut p = PrattParser::new();
    for level in 1..ARITH_ATOM_LEVEL {
        let mut ops = ARITH_OPS.iter().filter(|o| o.level == level).map(|o| match o.fixity {
            Fixity::Left => Op::infix(o.rule, Assoc::Left),
            Fixity::Right => Op::infix(o.rule, Assoc::Right),
            Fixity::Prefix => Op::prefix(o.rule),
        });
        if let Some(first) = ops.next() {
            p = p.op(ops.fold(first, |acc, o| acc | o));
        }
    }
    p
});

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::SourceMap;

    /// Every spelling in the table parses, in a spec, to the operator of its row; and the rows
    /// are in the order of [`LogicOp::info`].
    #[test]
    fn every_spelling_in_the_table_parses_to_its_operator() {
        for (i, row) in LOGIC_OPS.iter().enumerate() {
            assert!(std::ptr::eq(row.op.info(), &LOGIC_OPS[i]), "row {i} out of order");
            assert_eq!(LogicOp::of_rule(row.rule), Some(row.op));
            for spelling in [row.word, row.symbol].iter().chain(row.aliases) {
                let formula = match row.fixity {
                    Fixity::Prefix => format!("{spelling} a"),
                    _ => format!("a {spelling} b"),
                };
                let src = format!("set a = x >= 0 m;\nset b = x <= 1 m;\nset c = {formula};\n");
                let mut map = SourceMap::new();
                let id = map.add("ops.isl", src, false);
                let (file, diags) = crate::syntax::parse(&map, id);
                assert!(diags.is_empty(), "{spelling}: {diags:?}");
                let file = file.expect("parses");
                let Some(crate::syntax::ast::Item::Set(set)) = file.items.get(2) else { panic!("set c") };
                assert_eq!(set.body.kind.op(), Some(row.op), "{spelling}");
            }
        }
    }
}
