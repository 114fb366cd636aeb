//! pest parser and the `Pairs -> AST` builder.

use super::ast::*;
use super::error;
use super::precedence::{ARITH, LOGIC, LogicOp};
use crate::diagnostic::Diagnostic;
use crate::source::{SourceId, Span};
use pest::Parser as _;
use pest::iterators::Pair;
use std::cell::RefCell;

#[derive(pest_derive::Parser)]
#[grammar = "grammar/isl.pest"]
pub struct IslParser;

/// Most nested brackets a file may have; deeper input is rejected before parsing, so neither the
/// parser nor the recursive checker can exhaust the stack.
pub const MAX_NESTING: usize = 64;
/// Most operators in one formula or arithmetic expression.
pub const MAX_OPERATORS: usize = 1000;
/// pest's budget of rule calls for one file (a guard against pathological backtracking).
const CALL_LIMIT: usize = 20_000_000;

/// Parse one source text into an AST. Returns `None` when the text does not parse; the
/// diagnostics then hold one syntax error per broken declaration (see [`recover`]). Error
/// productions (`bad_*` rules) are reported but still produce an AST.
pub fn parse_text(source: SourceId, text: &str) -> (Option<File>, Vec<Diagnostic>) {
    if let Some(d) = error::check_nesting(source, text) {
        return (None, vec![d]);
    }
    pest::set_call_limit(std::num::NonZeroUsize::new(CALL_LIMIT));
    match IslParser::parse(Rule::file, text) {
        Ok(mut pairs) => {
            let b = Builder { source, diags: RefCell::new(Vec::new()) };
            let file = match pairs.next() {
                Some(p) => b.file(p),
                None => File { items: Vec::new(), span: Span::new(source, 0, text.len()) },
            };
            (Some(file), b.diags.into_inner())
        }
        Err(e) => (None, recover(source, text, &e)),
    }
}

/// Most syntax errors reported for one file.
pub const MAX_SYNTAX_ERRORS: usize = 20;

fn error_pos(e: &pest::error::Error<Rule>) -> usize {
    match e.location {
        pest::error::InputLocation::Pos(p) => p,
        pest::error::InputLocation::Span((s, _)) => s,
    }
}

/// Error recovery at declaration granularity. pest stops at the first error; to report the
/// errors of the other declarations too, the declaration the error is in is blanked (every
/// byte but newlines becomes a space, so every later offset stays the same) and the text is
/// parsed again, until it parses, an error does not move past the blanked part, or
/// [`MAX_SYNTAX_ERRORS`] are found. Declarations are found lexically: a line whose first word
/// is a declaration keyword ([`super::DECLARATION_KEYWORDS`]) starts one. An error right at
/// the start of a declaration belongs to the one before (a missing `;`, an unclosed `{`).
/// Error productions of the declarations that parse are reported too. Nothing after an
/// unterminated comment, or past an error at the end of the text, is examined.
fn recover(source: SourceId, text: &str, first: &pest::error::Error<Rule>) -> Vec<Diagnostic> {
    let mut diags = vec![error::from_pest(source, text, first)];
    let mut work = text.as_bytes().to_vec();
    let mut pos = error_pos(first);
    let mut floor = 0;
    while diags.len() < MAX_SYNTAX_ERRORS {
        if diags.last().is_some_and(|d| d.code == crate::diagnostic::Code::E0105) {
            break;
        }
        let Ok(current) = std::str::from_utf8(&work) else { break };
        let (start, resume) = broken_declaration(current, pos);
        if resume >= work.len() || resume <= floor {
            break;
        }
        for b in &mut work[start.max(floor)..resume] {
            if *b != b'\n' {
                *b = b' ';
            }
        }
        floor = resume;
        // Blanking whole lines keeps the text valid UTF-8.
        let Ok(current) = std::str::from_utf8(&work) else { break };
        match IslParser::parse(Rule::file, current) {
            Ok(mut pairs) => {
                let b = Builder { source, diags: RefCell::new(Vec::new()) };
                if let Some(p) = pairs.next() {
                    let _ = b.file(p);
                }
                diags.extend(b.diags.into_inner());
                break;
            }
            Err(e) => {
                let p = error_pos(&e);
                if p < resume {
                    break;
                }
                diags.push(error::from_pest(source, current, &e));
                pos = p;
            }
        }
    }
    // One error per place: an error production of a re-parse can land where a pest error
    // already is (the blanked text reads differently there); the first one stays.
    let mut seen = std::collections::BTreeSet::new();
    diags.retain(|d| d.primary.as_ref().is_none_or(|l| seen.insert((l.span.start, l.span.end))));
    diags
}

/// The byte range `[start, resume)` of the declaration a syntax error at `pos` belongs to.
fn broken_declaration(text: &str, pos: usize) -> (usize, usize) {
    let pos = pos.min(text.len());
    let is_decl = |line_start: usize| {
        let rest = text[line_start..].trim_start_matches([' ', '\t']);
        super::DECLARATION_KEYWORDS.iter().any(|k| {
            rest.strip_prefix(k)
                .is_some_and(|r| !r.starts_with(|c: char| c.is_ascii_alphanumeric() || c == '_'))
        })
    };
    let line_starts: Vec<usize> = std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i + 1))
        .filter(|&i| i <= text.len())
        .collect();
    let here = text[..pos].rfind('\n').map_or(0, |i| i + 1);
    let at_decl_start = is_decl(here) && text[here..pos].trim().is_empty();
    let (start, resume) = if at_decl_start {
        let start = line_starts.iter().rev().copied().find(|&l| l < here && is_decl(l)).unwrap_or(0);
        (start, here)
    } else {
        let start = line_starts.iter().rev().copied().find(|&l| l <= pos && is_decl(l)).unwrap_or(0);
        let resume = line_starts.iter().copied().find(|&l| l > pos && is_decl(l)).unwrap_or(text.len());
        (start, resume)
    };
    (start, resume)
}

struct Builder {
    source: SourceId,
    diags: RefCell<Vec<Diagnostic>>,
}

/// Keyword tokens carry no information beyond their position in a rule.
fn is_keyword(r: Rule) -> bool {
    matches!(
        r,
        Rule::kw_use
            | Rule::kw_model
            | Rule::kw_state
            | Rule::kw_input
            | Rule::kw_disturbance
            | Rule::kw_position
            | Rule::kw_grid
            | Rule::kw_horizon
            | Rule::kw_every
            | Rule::kw_const
            | Rule::kw_set
            | Rule::kw_vehicle
            | Rule::kw_entry
            | Rule::kw_exit
            | Rule::kw_spec
            | Rule::kw_footprint
            | Rule::kw_radius
            | Rule::kw_depart
            | Rule::kw_arrive
            | Rule::kw_within
            | Rule::kw_of
            | Rule::kw_earliest
            | Rule::kw_min
            | Rule::kw_samples
            | Rule::kw_priority
            | Rule::kw_clearance
            | Rule::kw_in
            | Rule::kw_conflict
            | Rule::kw_box
            | Rule::kw_ball
            | Rule::kw_polygon
            | Rule::semi
    )
}

type P<'i> = Pair<'i, Rule>;

/// The comparison operator spelled `s` (ASCII or Unicode).
fn cmp_op(s: &str) -> CmpOp {
    match s {
        "<=" | "≤" => CmpOp::Le,
        "<" => CmpOp::Lt,
        ">=" | "≥" => CmpOp::Ge,
        _ => CmpOp::Gt,
    }
}

fn kids<'i>(p: P<'i>) -> impl Iterator<Item = P<'i>> {
    p.into_inner().filter(|c| !is_keyword(c.as_rule()))
}

impl Builder {
    /// The pair's span without the trailing whitespace pest keeps after a failed optional
    /// (`2.2 ` in `within 2.2 of earliest`).
    fn span(&self, p: &P<'_>) -> Span {
        let s = p.as_span();
        let trimmed = s.as_str().trim_end_matches([' ', '\t', '\r', '\n', '\u{FEFF}']).len();
        Span::new(self.source, s.start(), s.start() + trimmed)
    }

    fn push(&self, d: Diagnostic) {
        self.diags.borrow_mut().push(d);
    }

    fn ident(&self, p: P<'_>) -> Ident {
        Ident { name: p.as_str().to_string(), span: self.span(&p) }
    }

    fn unit(&self, p: P<'_>) -> Unit {
        Unit { text: p.as_str().to_string(), span: self.span(&p) }
    }

    fn file(&self, p: P<'_>) -> File {
        let span = self.span(&p);
        let mut items = Vec::new();
        for c in p.into_inner() {
            let item = match c.as_rule() {
                Rule::use_decl => self.use_decl(c),
                Rule::model_decl => Item::Model(self.model(c)),
                Rule::grid_decl => Item::Grid(self.grid(c)),
                Rule::horizon_decl => {
                    let span = self.span(&c);
                    let mut k = kids(c);
                    let (Some(h), Some(s)) = (k.next(), k.next()) else { continue };
                    Item::Horizon(HorizonDecl { horizon: self.expr(h), step: self.expr(s), span })
                }
                Rule::const_decl => {
                    let span = self.span(&c);
                    let mut k = kids(c);
                    let (Some(n), Some(v)) = (k.next(), k.next()) else { continue };
                    Item::Const(ConstDecl { name: self.ident(n), value: self.expr(v), span })
                }
                Rule::set_decl => Item::Set(self.set_decl(c)),
                Rule::vehicle_decl => Item::Vehicle(self.vehicle(c)),
                Rule::priority_decl => {
                    let span = self.span(&c);
                    Item::Priority(PriorityDecl { order: kids(c).map(|i| self.ident(i)).collect(), span })
                }
                Rule::clearance_decl => {
                    let span = self.span(&c);
                    let Some(v) = kids(c).next() else { continue };
                    Item::Clearance(ClearanceDecl { value: self.expr(v), span })
                }
                Rule::bad_comment => {
                    let s = self.span(&c);
                    self.push(error::unterminated_comment(Span { end: s.start + 2, ..s }));
                    continue;
                }
                _ => continue, // EOI
            };
            items.push(item);
        }
        File { items, span }
    }

    fn use_decl(&self, p: P<'_>) -> Item {
        let span = self.span(&p);
        let t = kids(p).next().expect("invariant: use has a target");
        let target_span = self.span(&t);
        let target = match t.as_rule() {
            Rule::module_path => UseTarget::Module(t.into_inner().map(|i| self.ident(i)).collect()),
            _ => UseTarget::File(t.into_inner().next().map(|s| s.as_str().to_string()).unwrap_or_default()),
        };
        Item::Use(UseDecl { target, target_span, span })
    }

    fn params(&self, p: P<'_>) -> Vec<Param> {
        kids(p)
            .map(|q| {
                let span = self.span(&q);
                let mut k = kids(q);
                let name = self.ident(k.next().expect("invariant: param has a name"));
                let ty = self.ty(k.next().expect("invariant: param has a type"));
                let mut default = None;
                let mut bounds = Vec::new();
                for c in k {
                    if c.as_rule() == Rule::param_bound {
                        let mut b = kids(c);
                        let op = b.next().expect("invariant: a bound has an operator");
                        let value = self.expr(b.next().expect("invariant: a bound has a value"));
                        // The bound is `> 0`, without the comma before it.
                        let span = self.span(&op).to(value.span);
                        bounds.push(ParamBound { op: cmp_op(op.as_str()), value, span });
                    } else {
                        default = Some(self.expr(c));
                    }
                }
                Param { name, ty, default, bounds, span }
            })
            .collect()
    }

    fn ty(&self, p: P<'_>) -> Type {
        let span = self.span(&p);
        let mut k = kids(p);
        let first = k.next().expect("invariant: a type has a token");
        let kind = match first.as_rule() {
            Rule::dim_name => TypeKind::Dimension(self.ident(first), k.next().map(|u| self.unit(u))),
            _ => TypeKind::Unit(self.unit(first)),
        };
        Type { kind, span }
    }

    fn model(&self, p: P<'_>) -> ModelDecl {
        let span = self.span(&p);
        let mut m = ModelDecl {
            name: Ident { name: String::new(), span },
            params: Vec::new(),
            states: Vec::new(),
            inputs: Vec::new(),
            disturbances: Vec::new(),
            equations: Vec::new(),
            positions: Vec::new(),
            span,
        };
        for c in kids(p) {
            let cs = self.span(&c);
            match c.as_rule() {
                Rule::ident => m.name = self.ident(c),
                Rule::params => m.params = self.params(c),
                Rule::state_decl => {
                    let mut name = None;
                    let mut ty = None;
                    let mut periodic = None;
                    for k in c.into_inner() {
                        match k.as_rule() {
                            Rule::ident => name = Some(self.ident(k)),
                            Rule::ty => ty = Some(self.ty(k)),
                            Rule::kw_periodic => periodic = Some(self.span(&k)),
                            _ => {}
                        }
                    }
                    let (Some(name), Some(ty)) = (name, ty) else { continue };
                    m.states.push(StateDecl { name, ty, periodic, span: cs });
                }
                Rule::input_decl | Rule::disturbance_decl => {
                    let is_input = c.as_rule() == Rule::input_decl;
                    let mut k = kids(c);
                    let (Some(n), Some(t), Some(b)) = (k.next(), k.next(), k.next()) else { continue };
                    let d = BoundedDecl {
                        name: self.ident(n),
                        ty: self.ty(t),
                        bounds: self.interval(b),
                        span: cs,
                    };
                    if is_input { m.inputs.push(d) } else { m.disturbances.push(d) }
                }
                Rule::position_decl => {
                    let mut k = kids(c);
                    let (Some(x), Some(y)) = (k.next(), k.next()) else { continue };
                    m.positions.push(PositionDecl { x: self.ident(x), y: self.ident(y), span: cs });
                }
                Rule::equation => {
                    let mut k = kids(c);
                    let (Some(s), Some(e)) = (k.next(), k.next()) else { continue };
                    m.equations.push(Equation { state: self.ident(s), rhs: self.expr(e), span: cs });
                }
                _ => {}
            }
        }
        m
    }

    fn grid(&self, p: P<'_>) -> GridDecl {
        let span = self.span(&p);
        let mut k = kids(p);
        let model = self.ident(k.next().expect("invariant: grid names a model"));
        let axes = k
            .map(|a| {
                let span = self.span(&a);
                let mut k = kids(a);
                let name = self.ident(k.next().expect("invariant: axis name"));
                let bounds = self.interval(k.next().expect("invariant: axis bounds"));
                let c = k.next().expect("invariant: axis count");
                GridAxisDecl { name, bounds, count: c.as_str().to_string(), count_span: self.span(&c), span }
            })
            .collect();
        GridDecl { model, axes, span }
    }

    fn set_decl(&self, p: P<'_>) -> SetDecl {
        let span = self.span(&p);
        let mut name = None;
        let mut params = Vec::new();
        let mut body = None;
        for c in kids(p) {
            match c.as_rule() {
                Rule::ident => name = Some(self.ident(c)),
                Rule::params => params = self.params(c),
                Rule::logic => body = Some(self.logic(c)),
                _ => {}
            }
        }
        SetDecl {
            name: name.expect("invariant: set has a name"),
            params,
            body: body.expect("invariant: set has a body"),
            span,
        }
    }

    fn args(&self, p: P<'_>) -> Vec<Arg> {
        kids(p)
            .map(|a| {
                let span = self.span(&a);
                let mut k: Vec<P<'_>> = kids(a).collect();
                if k.len() == 2 {
                    let v = k.pop().expect("invariant: two children");
                    let n = k.pop().expect("invariant: two children");
                    Arg { name: Some(self.ident(n)), value: self.expr(v), span }
                } else {
                    let v = k.pop().expect("invariant: an argument has a value");
                    Arg { name: None, value: self.expr(v), span }
                }
            })
            .collect()
    }

    fn vehicle(&self, p: P<'_>) -> VehicleDecl {
        let span = self.span(&p);
        let mut k = kids(p);
        let name = self.ident(k.next().expect("invariant: vehicle name"));
        let model = self.ident(k.next().expect("invariant: vehicle model"));
        let mut v = VehicleDecl {
            name,
            model,
            args: Vec::new(),
            entries: Vec::new(),
            exits: Vec::new(),
            specs: Vec::new(),
            footprints: Vec::new(),
            span,
        };
        for c in k {
            match c.as_rule() {
                Rule::args => v.args = self.args(c),
                Rule::entry_decl | Rule::exit_decl => {
                    let is_entry = c.as_rule() == Rule::entry_decl;
                    let cs = self.span(&c);
                    let mut k = kids(c);
                    let Some(set) = k.next() else { continue };
                    let window = k.next().map(|w| self.window(w));
                    let e = Endpoint { set: self.logic(set), window, span: cs };
                    if is_entry { v.entries.push(e) } else { v.exits.push(e) }
                }
                Rule::spec_decl => {
                    if let Some(l) = kids(c).next() {
                        v.specs.push(self.logic(l));
                    }
                }
                Rule::footprint_decl => {
                    let span = self.span(&c);
                    if let Some(e) = kids(c).find(|k| k.as_rule() == Rule::expr) {
                        v.footprints.push(Footprint { radius: self.expr(e), span });
                    }
                }
                _ => {}
            }
        }
        v
    }

    fn window(&self, p: P<'_>) -> WindowDecl {
        let span = self.span(&p);
        let inner = kids(p).next().expect("invariant: window has a body");
        let kind = match inner.as_rule() {
            Rule::within_window => {
                let mut k = kids(inner);
                let width = self.expr(k.next().expect("invariant: window width"));
                let min_samples = k.next().map(|n| (n.as_str().to_string(), self.span(&n)));
                WindowKind::WithinEarliest { width, min_samples }
            }
            _ => WindowKind::Explicit(self.interval(inner)),
        };
        WindowDecl { kind, span }
    }

    fn interval(&self, p: P<'_>) -> Interval {
        let span = self.span(&p);
        let mut k = p.into_inner();
        let open = k.next().expect("invariant: interval opens");
        let lo = self.expr(k.next().expect("invariant: interval lo"));
        let hi = self.expr(k.next().expect("invariant: interval hi"));
        let close = k.next().expect("invariant: interval closes");
        let unit = k.next().map(|u| self.unit(u));
        Interval { lo, hi, lo_open: open.as_str() == "(", hi_open: close.as_str() == ")", unit, span }
    }

    fn point(&self, p: P<'_>) -> Point {
        let span = self.span(&p);
        let mut coords = Vec::new();
        let mut unit = None;
        for c in p.into_inner() {
            match c.as_rule() {
                Rule::unit => unit = Some(self.unit(c)),
                _ => coords.push(self.expr(c)),
            }
        }
        Point { coords, unit, span }
    }

    fn too_long(&self, p: &P<'_>) -> bool {
        let n = p.clone().into_inner().count();
        if n > 2 * MAX_OPERATORS {
            self.push(error::too_long(self.span(p)));
            return true;
        }
        false
    }

    // ---- arithmetic ---------------------------------------------------------------------

    fn expr(&self, p: P<'_>) -> Expr {
        let span = self.span(&p);
        if self.too_long(&p) {
            return Expr { kind: ExprKind::Quantity { value: 0.0, unit: None }, span };
        }
        ARITH
            .map_primary(|q| self.operand(q))
            .map_prefix(|op, rhs| {
                let span = self.span(&op).to(rhs.span);
                Expr { kind: ExprKind::Neg(Box::new(rhs)), span }
            })
            .map_infix(|lhs, op, rhs| {
                let o = ArithOp::of_rule(op.as_rule()).unwrap_or_else(|| {
                    unreachable!("invariant: the Pratt table has no infix {:?}", op.as_rule())
                });
                let span = lhs.span.to(rhs.span);
                Expr { kind: ExprKind::Binary(o, Box::new(lhs), Box::new(rhs)), span }
            })
            .parse(p.into_inner())
    }

    fn operand(&self, p: P<'_>) -> Expr {
        let span = self.span(&p);
        let kind = match p.as_rule() {
            Rule::quantity => {
                let mut k = p.into_inner();
                let n = k.next().expect("invariant: quantity has a number");
                let value = match n.as_rule() {
                    Rule::kw_pi => std::f64::consts::PI,
                    _ => n.as_str().parse::<f64>().unwrap_or(f64::INFINITY),
                };
                let unit = match k.next() {
                    Some(u) if u.as_rule() == Rule::bad_unit => {
                        self.push(error::unknown_unit(self.span(&u), u.as_str()));
                        // Kept, so the checker treats the quantity as already wrong (no
                        // dimension errors on top of this one).
                        Some(self.unit(u))
                    }
                    Some(u) => Some(self.unit(u)),
                    None => None,
                };
                ExprKind::Quantity { value, unit }
            }
            Rule::call => {
                let mut k = p.into_inner();
                let func = self.ident(k.next().expect("invariant: call has a name"));
                ExprKind::Call { func, args: k.map(|a| self.expr(a)).collect() }
            }
            Rule::paren_expr => {
                let mut k = p.into_inner();
                let inner = self.expr(k.next().expect("invariant: parenthesised expression"));
                match k.next() {
                    Some(u) => ExprKind::WithUnit(Box::new(inner), self.unit(u)),
                    None => return Expr { kind: inner.kind, span },
                }
            }
            _ => ExprKind::Name(self.ident(p)),
        };
        Expr { kind, span }
    }

    // ---- sets and formulas --------------------------------------------------------------

    fn time_bound(&self, op: P<'_>) -> Option<TimeBound> {
        let tb = op.into_inner().find(|c| c.as_rule() == Rule::time_bound)?;
        let span = self.span(&tb);
        let mut k = tb.into_inner();
        let lo = self.expr(k.next()?);
        let hi = self.expr(k.next()?);
        Some(TimeBound { lo, hi, span })
    }

    fn logic(&self, p: P<'_>) -> Logic {
        let span = self.span(&p);
        if self.too_long(&p) {
            return Logic { kind: LogicKind::Bool(true), span, op_span: span };
        }
        LOGIC
            .map_primary(|q| self.logic_primary(q))
            .map_prefix(|op, rhs| {
                let op_span = self.span(&op);
                let span = op_span.to(rhs.span);
                let kind = match LogicOp::of_rule(op.as_rule()) {
                    Some(LogicOp::Not) => {
                        if op.clone().into_inner().any(|c| c.as_rule() == Rule::bad_not) {
                            self.push(error::c_operator(op_span, "!", "not", "¬"));
                        }
                        LogicKind::Not(Box::new(rhs))
                    }
                    Some(LogicOp::Eventually) => {
                        if op.clone().into_inner().any(|c| c.as_rule() == Rule::bad_eventually) {
                            self.push(error::ltl_letter(op_span, "F", "eventually", "◇"));
                        }
                        LogicKind::Eventually(Box::new(rhs), self.time_bound(op))
                    }
                    Some(LogicOp::Always) => {
                        if op.clone().into_inner().any(|c| c.as_rule() == Rule::bad_always) {
                            self.push(error::ltl_letter(op_span, "G", "always", "□"));
                        }
                        LogicKind::Always(Box::new(rhs), self.time_bound(op))
                    }
                    other => unreachable!("invariant: the Pratt table has no prefix operator {other:?}"),
                };
                Logic { kind, span, op_span }
            })
            .map_infix(|lhs, op, rhs| {
                let op_span = self.span(&op);
                let span = lhs.span.to(rhs.span);
                let bad = op.clone().into_inner().next().map(|c| c.as_rule());
                let (l, r) = (Box::new(lhs), Box::new(rhs));
                let kind = match LogicOp::of_rule(op.as_rule()) {
                    Some(LogicOp::And) => {
                        if bad == Some(Rule::bad_and) {
                            self.push(error::c_operator(op_span, op.as_str(), "and", "∧"));
                        }
                        LogicKind::And(l, r)
                    }
                    Some(LogicOp::Or) => {
                        if bad == Some(Rule::bad_or) {
                            self.push(error::c_operator(op_span, op.as_str(), "or", "∨"));
                        }
                        LogicKind::Or(l, r)
                    }
                    Some(LogicOp::Minus) => LogicKind::Minus(l, r),
                    Some(LogicOp::Implies) => {
                        if bad == Some(Rule::bad_implies) {
                            self.push(error::c_operator(op_span, op.as_str(), "implies", "→"));
                        }
                        LogicKind::Implies(l, r)
                    }
                    Some(LogicOp::Until) => LogicKind::Until(l, r, self.time_bound(op)),
                    other => unreachable!("invariant: the Pratt table has no infix operator {other:?}"),
                };
                Logic { kind, span, op_span }
            })
            .parse(p.into_inner())
    }

    fn logic_primary(&self, p: P<'_>) -> Logic {
        let span = self.span(&p);
        let kind = match p.as_rule() {
            Rule::paren_logic => {
                let inner = self.logic(p.into_inner().next().expect("invariant: parenthesised formula"));
                return Logic { span, ..inner };
            }
            Rule::bool_lit => LogicKind::Bool(p.as_str().trim() == "true"),
            Rule::conflict => {
                let mut higher = false;
                let mut vehicles = Vec::new();
                for c in p.into_inner() {
                    match c.as_rule() {
                        Rule::kw_higher => higher = true,
                        Rule::ident => vehicles.push(self.ident(c)),
                        _ => {}
                    }
                }
                LogicKind::Conflict { higher, vehicles }
            }
            Rule::comparison => {
                let mut k = p.into_inner();
                let first = self.expr(k.next().expect("invariant: comparison lhs"));
                let mut rest = Vec::new();
                while let (Some(op), Some(e)) = (k.next(), k.next()) {
                    rest.push((cmp_op(op.as_str()), self.expr(e)));
                }
                LogicKind::Compare { first, rest }
            }
            Rule::in_interval => {
                let mut k = kids(p);
                let expr = self.expr(k.next().expect("invariant: in lhs"));
                let interval = self.interval(k.next().expect("invariant: in interval"));
                LogicKind::In { expr, interval }
            }
            Rule::tuple_in => {
                let mut vars = Vec::new();
                let mut shape = None;
                for c in kids(p) {
                    match c.as_rule() {
                        Rule::ident => vars.push(self.ident(c)),
                        _ => shape = Some(c),
                    }
                }
                let s = shape.expect("invariant: tuple_in has a shape");
                let shape_span = self.span(&s);
                let shape = match s.as_rule() {
                    Rule::box_shape => Shape::Box(kids(s).map(|i| self.interval(i)).collect()),
                    Rule::ball_shape => {
                        let mut k = kids(s);
                        let center = self.point(k.next().expect("invariant: ball centre"));
                        let radius = self.expr(k.next().expect("invariant: ball radius"));
                        Shape::Ball { center, radius }
                    }
                    _ => Shape::Polygon(kids(s).map(|q| self.point(q)).collect()),
                };
                LogicKind::TupleIn { vars, shape, shape_span }
            }
            _ => {
                let mut k = p.into_inner();
                let name = self.ident(k.next().expect("invariant: set name"));
                let args = k.next().map(|a| self.args(a)).unwrap_or_default();
                LogicKind::SetRef { name, args }
            }
        };
        Logic { kind, span, op_span: span }
    }
}
