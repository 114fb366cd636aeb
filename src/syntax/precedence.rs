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

use super::parser::Rule;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use std::sync::LazyLock;

/// The single precedence table of set and temporal operators.
pub static LOGIC: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    PrattParser::new()
        .op(Op::infix(Rule::implies_op, Assoc::Right))
        .op(Op::infix(Rule::or_op, Assoc::Left))
        .op(Op::infix(Rule::and_op, Assoc::Left) | Op::infix(Rule::minus_op, Assoc::Left))
        .op(Op::infix(Rule::until_op, Assoc::Right))
        .op(Op::prefix(Rule::not_op) | Op::prefix(Rule::eventually_op) | Op::prefix(Rule::always_op))
});

/// The precedence table of arithmetic.
pub static ARITH: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    PrattParser::new()
        .op(Op::infix(Rule::add_op, Assoc::Left) | Op::infix(Rule::sub_op, Assoc::Left))
        .op(Op::infix(Rule::mul_op, Assoc::Left) | Op::infix(Rule::div_op, Assoc::Left))
        .op(Op::prefix(Rule::neg_op))
        .op(Op::infix(Rule::pow_op, Assoc::Right))
});
