//! Syntax errors: pest's errors rewritten into words a user knows, in one place.
//!
//! [`from_pest`] is the only function that looks at a `pest::error::Error`; [`describe`] is
//! the only place that names grammar rules, so users never see `Rule::and_op`.

use super::parser::{MAX_NESTING, MAX_OPERATORS, Rule};
use crate::diagnostic::{Code, Diagnostic};
use crate::source::{SourceId, Span};
use pest::error::{ErrorVariant, InputLocation};

/// What a user would call the thing a rule parses. `None` hides the rule from "expected …".
pub fn describe(rule: Rule) -> Option<&'static str> {
    Some(match rule {
        Rule::EOI => "a declaration (`use`, `model`, `grid`, `horizon`, `set`, `vehicle`, `priority`, ...)",
        Rule::use_decl => "`use`",
        Rule::model_decl => "`model`",
        Rule::grid_decl => "`grid`",
        Rule::horizon_decl => "`horizon`",
        Rule::const_decl => "`const`",
        Rule::set_decl => "`set`",
        Rule::vehicle_decl => "`vehicle`",
        Rule::priority_decl => "`priority`",
        Rule::clearance_decl => "`clearance`",
        Rule::ident | Rule::module_path => "a name",
        Rule::number | Rule::quantity | Rule::kw_pi => "a number",
        Rule::integer => "a whole number",
        Rule::string | Rule::string_body => "a quoted file name",
        Rule::unit | Rule::unit_factor | Rule::unit_base => "a unit",
        Rule::semi => "`;`",
        Rule::params | Rule::args => "`(`",
        Rule::param => "a parameter `name: type`",
        Rule::arg => "an argument",
        Rule::ty | Rule::dim_name => "a type (a dimension such as `length` or a unit such as `m/s`)",
        Rule::state_decl => "`state`",
        Rule::input_decl => "`input`",
        Rule::disturbance_decl => "`disturbance`",
        Rule::position_decl => "`position`",
        Rule::equation => "an equation `x' = ...`",
        Rule::kw_periodic => "`periodic`",
        Rule::grid_axis => "a grid axis `name: [lo, hi] / count`",
        Rule::kw_every => "`every`",
        Rule::entry_decl => "`entry`",
        Rule::exit_decl => "`exit`",
        Rule::spec_decl => "`spec`",
        Rule::footprint_decl => "`footprint radius R;`",
        Rule::kw_radius => "`radius`",
        Rule::kw_depart => "`depart`",
        Rule::kw_arrive => "`arrive`",
        Rule::window | Rule::within_window => "a time window (`within … of earliest` or `in [a, b]`)",
        Rule::kw_within => "`within`",
        Rule::kw_of => "`of`",
        Rule::kw_earliest => "`earliest`",
        Rule::kw_min => "`min`",
        Rule::kw_samples => "`samples`",
        Rule::kw_in => "`in`",
        Rule::kw_higher => "`higher`",
        Rule::expr | Rule::operand | Rule::call | Rule::paren_expr | Rule::neg_op => "an expression",
        Rule::add_op | Rule::sub_op | Rule::mul_op | Rule::div_op | Rule::pow_op => "an arithmetic operator",
        Rule::interval | Rule::open_bracket => "an interval `[lo, hi]`",
        Rule::close_bracket => "`]` or `)`",
        Rule::logic
        | Rule::paren_logic
        | Rule::bool_lit
        | Rule::comparison
        | Rule::in_interval
        | Rule::set_ref
        | Rule::tuple_in
        | Rule::conflict
        | Rule::kw_conflict
        | Rule::kw_true
        | Rule::kw_false => "a set expression",
        Rule::not_op | Rule::eventually_op | Rule::always_op => "a set expression",
        Rule::and_op | Rule::or_op | Rule::minus_op | Rule::implies_op | Rule::until_op => {
            "an operator (`and`, `or`, `minus`, `implies`, `until`)"
        }
        Rule::cmp_op => "a comparison (`<=`, `>=`)",
        Rule::time_bound => "a time bound `[a, b]`",
        Rule::box_shape | Rule::ball_shape | Rule::polygon_shape => "`box`, `ball` or `polygon`",
        Rule::kw_box | Rule::kw_ball | Rule::kw_polygon => "`box`, `ball` or `polygon`",
        Rule::point => "a point `(a, b)`",
        _ => return None,
    })
}

fn found_at(text: &str, pos: usize) -> (usize, String) {
    let rest = text.get(pos..).unwrap_or("");
    let Some(c) = rest.chars().next() else { return (0, "end of file".into()) };
    let len = if c.is_alphanumeric() || c == '_' {
        rest.char_indices().find(|(_, c)| !(c.is_alphanumeric() || *c == '_')).map_or(rest.len(), |(i, _)| i)
    } else {
        c.len_utf8()
    };
    (len, format!("`{}`", &rest[..len]))
}

/// The start of an unterminated `/*` comment, if any.
fn unterminated_comment_start(text: &str) -> Option<usize> {
    let b = text.as_bytes();
    let mut i = 0;
    while i + 1 < b.len() {
        match (b[i], b[i + 1]) {
            (b'/', b'/') => {
                i = text[i..].find('\n').map_or(b.len(), |k| i + k);
            }
            (b'/', b'*') => match text[i + 2..].find("*/") {
                Some(k) => i = i + 2 + k + 2,
                None => return Some(i),
            },
            (b'"', _) => {
                i = text[i + 1..].find(['"', '\n']).map_or(b.len(), |k| i + 1 + k + 1);
            }
            _ => i += 1,
        }
    }
    None
}

/// Rewrite a pest error into an islc diagnostic.
pub fn from_pest(source: SourceId, text: &str, e: &pest::error::Error<Rule>) -> Diagnostic {
    let pos = match e.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    };
    if let Some(start) = unterminated_comment_start(text).filter(|&s| s <= pos) {
        return unterminated_comment(Span::new(source, start, start + 2));
    }
    let (len, found) = found_at(text, pos);
    let span = Span::new(source, pos, pos + len);
    match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => {
            let mut words: Vec<&str> = Vec::new();
            for w in positives.iter().filter_map(|r| describe(*r)) {
                if !words.contains(&w) {
                    words.push(w);
                }
            }
            if text[pos..].starts_with("==") {
                return Diagnostic::error(Code::E0101, "`==` is not an operator of this language")
                    .with_primary(Span::new(source, pos, pos + 2), "not a comparison")
                    .with_help("comparisons are `<=` and `>=`; for a single value write `x in [a, a]`");
            }
            if positives.contains(&Rule::semi) {
                // Point just after the previous token: that is where the `;` belongs.
                let before = text[..pos].trim_end().len();
                let at = Span::new(source, before, before);
                let mut d = Diagnostic::error(Code::E0102, "missing `;`")
                    .with_primary(at, "expected `;` here")
                    .with_secondary(span, format!("found {found}"))
                    .with_help("every declaration and vehicle item ends with `;`");
                if words.len() > 1 {
                    d = d.with_note(format!("expected one of {}", list(&words)));
                }
                return d;
            }
            let message = if words.is_empty() {
                format!("unexpected {found}")
            } else {
                format!("expected {}, found {found}", list(&words))
            };
            let mut d =
                Diagnostic::error(Code::E0101, message).with_primary(span, format!("unexpected {found}"));
            if pos >= text.len() {
                d = d.with_note("the file ends in the middle of a declaration");
            }
            d
        }
        ErrorVariant::CustomError { message } => {
            let d = Diagnostic::error(Code::E0106, "the file is too complex to parse")
                .with_primary(span, "the parser gave up here");
            d.with_note(format!("pest: {message}"))
        }
    }
}

fn list(words: &[&str]) -> String {
    match words {
        [] => String::new(),
        [one] => one.to_string(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    }
}

pub fn unterminated_comment(span: Span) -> Diagnostic {
    Diagnostic::error(Code::E0105, "unterminated block comment")
        .with_primary(span, "this `/*` has no matching `*/`")
        .with_help("close the comment with `*/`")
}

/// The unit a common misspelling means (`mps` for `m/s`, `kmh` for `km/h`, ...).
pub fn unit_meant(word: &str) -> Option<&'static str> {
    Some(match word.to_ascii_lowercase().as_str() {
        "mps" | "meters_per_second" => "m/s",
        "kmh" | "kph" | "kmph" => "km/h",
        "mps2" | "mpss" => "m/s^2",
        "sec" | "secs" | "second" | "seconds" => "s",
        "meter" | "meters" | "metre" | "metres" => "m",
        "degree" | "degrees" | "degs" => "deg",
        "radian" | "radians" | "rads" => "rad",
        "rps" | "radps" => "rad/s",
        "hr" | "hrs" | "hour" | "hours" => "h",
        "msec" => "ms",
        _ => return None,
    })
}

pub fn unknown_unit(span: Span, word: &str) -> Diagnostic {
    let d = Diagnostic::error(Code::E0103, format!("unknown unit `{word}`"));
    let d = match unit_meant(word) {
        Some(u) => d.with_help(format!("did you mean `{u}`?")),
        None => d,
    };
    d.with_primary(span, "not a unit")
        .with_note(
            "units are m, cm, mm, km, s, ms, h, rad, deg, combined with `/` and `^` (e.g. km/h, m/s^2)",
        )
        .with_help("a name directly after a number is read as a unit; write `*` to multiply by a variable")
}

pub fn c_operator(span: Span, found: &str, word: &str, symbol: &str) -> Diagnostic {
    Diagnostic::error(Code::E0104, format!("`{found}` is not an operator of this language"))
        .with_primary(span, format!("use `{word}` or `{symbol}`"))
        .with_help(format!("replace `{found}` with `{word}`"))
}

/// LTL's one-letter `F`/`G` where the language spells `eventually`/`always` (the span is the
/// letter; with a time bound, the whole operator).
pub fn ltl_letter(span: Span, letter: &str, word: &str, symbol: &str) -> Diagnostic {
    let letter_span = Span { end: span.start + 1, ..span };
    Diagnostic::error(Code::E0107, format!("`{letter}` is not a temporal operator of this language"))
        .with_primary(letter_span, format!("write `{word}` or `{symbol}`"))
        .with_note(format!(
            "LTL's `{letter}` is spelled `{word}` here; `{letter}` is an ordinary name (a set may be called `{letter}`)"
        ))
        .with_help(format!("replace `{letter}` with `{word}`"))
}

pub fn too_long(span: Span) -> Diagnostic {
    Diagnostic::error(Code::E0106, "expression too long")
        .with_primary(span, format!("more than {MAX_OPERATORS} operators"))
        .with_help("split it into named sets")
}

/// Reject input nested deeper than [`MAX_NESTING`] brackets before parsing.
pub fn check_nesting(source: SourceId, text: &str) -> Option<Diagnostic> {
    let mut depth = 0usize;
    for (i, c) in text.char_indices() {
        match c {
            '(' | '[' | '{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    let span = Span::new(source, i, i + 1);
                    return Some(
                        Diagnostic::error(Code::E0106, "brackets nested too deeply")
                            .with_primary(span, format!("more than {MAX_NESTING} levels deep"))
                            .with_help("split the expression into named sets or constants"),
                    );
                }
            }
            ')' | ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    None
}
