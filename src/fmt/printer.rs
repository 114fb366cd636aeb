//! The printer: AST + source text (for comments, blank lines and operator spellings) -> text.

use super::comments::{self, Comment};
use super::{OpStyle, Options};
use crate::syntax::ast::*;
use crate::syntax::precedence::{Fixity, LogicOp};

const INDENT: &str = "    ";

pub fn print(src: &str, file: &File, opts: &Options) -> String {
    let mut p = Printer {
        src,
        comments: comments::scan(src),
        used: Vec::new(),
        opts: *opts,
        out: Vec::new(),
        param_notes: Vec::new(),
    };
    p.used = vec![false; p.comments.len()];
    let children: Vec<Child<'_>> = file.items.iter().map(Child::Item).collect();
    p.block(0, 0, src.len(), &children);
    // Anything left (there should be nothing) is appended rather than lost.
    for k in 0..p.comments.len() {
        if !p.used[k] {
            let t = p.comments[k].text.clone();
            p.out.push(t);
        }
    }
    let mut s = p.out.join("\n");
    if !s.is_empty() {
        s.push('\n');
    }
    s
}

/// One statement of a block, in source order.
#[derive(Clone, Copy)]
enum Child<'a> {
    Item(&'a Item),
    State(&'a StateDecl),
    Input(&'a BoundedDecl),
    Disturbance(&'a BoundedDecl),
    Equation(&'a Equation),
    Position(&'a PositionDecl),
    Axis(&'a GridAxisDecl),
    Entry(&'a Endpoint),
    Exit(&'a Endpoint),
    Footprint(&'a Footprint),
    /// A `spec` statement: the formula and the statement's byte range.
    Spec(&'a Logic, usize, usize),
}

struct Printer<'a> {
    src: &'a str,
    comments: Vec<Comment>,
    used: Vec<bool>,
    opts: Options,
    out: Vec<String>,
    /// End-of-line comments of the parameters of the declaration being printed.
    param_notes: Vec<Option<String>>,
}

fn blank_between(src: &str, a: usize, b: usize) -> bool {
    src.get(a..b).is_some_and(|s| s.matches('\n').count() >= 2)
}

impl<'a> Printer<'a> {
    // ---- layout of blocks, comments and blank lines ------------------------------------------

    fn range(&self, c: &Child<'a>) -> (usize, usize) {
        let s = |sp: crate::source::Span| (sp.start as usize, sp.end as usize);
        match c {
            Child::Item(i) => s(i.span()),
            Child::State(x) => s(x.span),
            Child::Input(x) | Child::Disturbance(x) => s(x.span),
            Child::Equation(x) => s(x.span),
            Child::Position(x) => s(x.span),
            Child::Axis(x) => s(x.span),
            Child::Entry(x) | Child::Exit(x) => s(x.span),
            Child::Footprint(x) => s(x.span),
            Child::Spec(_, a, b) => (*a, *b),
        }
    }

    fn push_comment(&mut self, indent: usize, k: usize) {
        self.used[k] = true;
        let text = &self.comments[k].text;
        self.out.push(format!("{}{}", INDENT.repeat(indent), text));
    }

    /// Print `children` (sorted by position) of the region `lo..hi` at `indent`.
    fn block(&mut self, indent: usize, lo: usize, hi: usize, children: &[Child<'a>]) {
        let mut prev_end = lo;
        let mut first = true;
        for c in children {
            let (start, end) = self.range(c);
            // Comments on their own before this child.
            for k in 0..self.comments.len() {
                let cm = &self.comments[k];
                if self.used[k] || cm.start < lo || cm.end > start {
                    continue;
                }
                if !first && blank_between(self.src, prev_end, cm.start) {
                    self.out.push(String::new());
                }
                prev_end = cm.end;
                first = false;
                self.push_comment(indent, k);
            }
            if !first && blank_between(self.src, prev_end, start) {
                self.out.push(String::new());
            }
            first = false;
            self.child(indent, c, start, end);
            prev_end = end;
            // A comment after the child on the same line stays there.
            if let Some(k) = self.comments.iter().position(|cm| cm.start >= end) {
                let cm = &self.comments[k];
                let same_line = self.src.get(end..cm.start).is_some_and(|s| !s.contains('\n'));
                if !self.used[k] && same_line && !cm.text.contains('\n') && cm.end <= hi {
                    let t = cm.text.clone();
                    if let Some(last) = self.out.last_mut() {
                        last.push_str("  ");
                        last.push_str(&t);
                    }
                    self.used[k] = true;
                    prev_end = cm.end;
                }
            }
        }
        for k in 0..self.comments.len() {
            let cm = &self.comments[k];
            if self.used[k] || cm.start < lo || cm.end > hi {
                continue;
            }
            if !first && blank_between(self.src, prev_end, cm.start) {
                self.out.push(String::new());
            }
            prev_end = cm.end;
            first = false;
            self.push_comment(indent, k);
        }
    }

    /// Comments inside `start..end` not yet printed go on their own lines first (moved).
    fn inner_comments(&mut self, indent: usize, start: usize, end: usize) {
        for k in 0..self.comments.len() {
            let cm = &self.comments[k];
            if !self.used[k] && cm.start >= start && cm.end <= end {
                self.push_comment(indent, k);
            }
        }
    }

    /// The byte just after the `{` that opens the block of an item starting at `start`.
    fn open_brace(&self, start: usize, end: usize) -> usize {
        let mut i = start;
        while i < end {
            if let Some(cm) = self.comments.iter().find(|c| c.start == i) {
                i = cm.end;
                continue;
            }
            if self.src.as_bytes().get(i) == Some(&b'{') {
                return i + 1;
            }
            i += 1;
        }
        end
    }

    fn line(&mut self, indent: usize, text: String) {
        self.out.push(format!("{}{}", INDENT.repeat(indent), text));
    }

    /// Take the end-of-line comment after each parameter (`a: length = 1 m,  // note`).
    fn take_param_notes(&mut self, params: &[Param], limit: usize) {
        let mut notes = Vec::new();
        for (k, p) in params.iter().enumerate() {
            // pest's spans may run over trailing comments, so look from the parameter's start.
            let start = p.span.start as usize;
            let next = params.get(k + 1).map_or(limit, |q| q.span.start as usize);
            let found = self.comments.iter().position(|c| c.start > start);
            let note = found.filter(|&i| {
                let c = &self.comments[i];
                let code_end = self.src.get(start..c.start).map_or(start, |t| start + t.trim_end().len());
                !self.used[i]
                    && c.end <= next
                    && !c.text.contains('\n')
                    && self.src.get(code_end..c.start).is_some_and(|s| !s.contains('\n'))
            });
            if let Some(i) = note {
                self.used[i] = true;
            }
            notes.push(note.map(|i| self.comments[i].text.clone()));
        }
        self.param_notes = notes;
    }

    fn child(&mut self, indent: usize, c: &Child<'a>, start: usize, end: usize) {
        self.param_notes.clear();
        match c {
            Child::Item(Item::Model(m)) => {
                let brace = self.open_brace(start, end);
                self.take_param_notes(&m.params, brace);
                self.inner_comments(indent, start, brace);
                let head = format!("model {}", m.name.name);
                let params = self.params_lines(indent, &head, &m.params, " {");
                let mut kids: Vec<Child<'a>> = Vec::new();
                kids.extend(m.states.iter().map(Child::State));
                kids.extend(m.inputs.iter().map(Child::Input));
                kids.extend(m.disturbances.iter().map(Child::Disturbance));
                kids.extend(m.equations.iter().map(Child::Equation));
                kids.extend(m.positions.iter().map(Child::Position));
                self.braced(indent, params, brace, end, kids);
            }
            Child::Item(Item::Grid(g)) => {
                let brace = self.open_brace(start, end);
                self.inner_comments(indent, start, brace);
                let kids: Vec<Child<'a>> = g.axes.iter().map(Child::Axis).collect();
                self.braced(indent, vec![format!("grid {} {{", g.model.name)], brace, end, kids);
            }
            Child::Item(Item::Vehicle(v)) => {
                let brace = self.open_brace(start, end);
                self.inner_comments(indent, start, brace);
                let args = if v.args.is_empty() { String::new() } else { self.args(&v.args) };
                let head = vec![format!("vehicle {}: {}{args} {{", v.name.name, v.model.name)];
                let mut kids: Vec<Child<'a>> = Vec::new();
                kids.extend(v.entries.iter().map(Child::Entry));
                kids.extend(v.exits.iter().map(Child::Exit));
                kids.extend(v.footprints.iter().map(Child::Footprint));
                for s in &v.specs {
                    let (a, b) = self.spec_range(s, start, end);
                    kids.push(Child::Spec(s, a, b));
                }
                self.braced(indent, head, brace, end, kids);
            }
            _ => {
                if let Child::Item(Item::Set(s)) = c {
                    let body = s.body.span.start as usize;
                    self.take_param_notes(&s.params, body);
                }
                self.inner_comments(indent, start, end);
                let lines = self.leaf(indent, c);
                self.out.extend(lines);
            }
        }
    }

    /// `head... {`, the children, `}` (or `head {}` when there is nothing inside).
    fn braced(
        &mut self,
        indent: usize,
        mut head: Vec<String>,
        brace: usize,
        end: usize,
        mut kids: Vec<Child<'a>>,
    ) {
        kids.sort_by_key(|c| self.range(c).0);
        let close = end.saturating_sub(1).max(brace);
        let has_comment =
            self.comments.iter().zip(&self.used).any(|(c, u)| !u && c.start >= brace && c.end <= close);
        if kids.is_empty() && !has_comment {
            if let Some(last) = head.last_mut() {
                last.push('}');
            }
            self.out.extend(head);
            return;
        }
        // A comment right after the `{` on its line stays there.
        if let Some(k) = self.comments.iter().position(|c| c.start >= brace) {
            let cm = &self.comments[k];
            let same_line = self.src.get(brace..cm.start).is_some_and(|s| !s.contains('\n'));
            if !self.used[k] && same_line && !cm.text.contains('\n') && cm.end <= close {
                if let Some(last) = head.last_mut() {
                    last.push_str("  ");
                    last.push_str(&cm.text);
                }
                self.used[k] = true;
            }
        }
        self.out.extend(head);
        self.block(indent + 1, brace, close, &kids);
        self.line(indent, "}".to_string());
    }

    /// The byte range of `spec FORMULA;` around the formula `s` (within its vehicle).
    fn spec_range(&self, s: &Logic, lo: usize, hi: usize) -> (usize, usize) {
        let (a, b) = (s.span.start as usize, s.span.end as usize);
        let start = self.src.get(lo..a).and_then(|t| t.rfind("spec")).map_or(a, |k| lo + k);
        let end = self.src.get(b..hi).and_then(|t| t.find(';')).map_or(b, |k| b + k + 1);
        (start, end)
    }

    // ---- statements ---------------------------------------------------------------------------

    fn leaf(&self, indent: usize, c: &Child<'a>) -> Vec<String> {
        let ind = INDENT.repeat(indent);
        let one = |s: String| vec![format!("{ind}{s}")];
        match c {
            Child::Item(Item::Use(u)) => match &u.target {
                UseTarget::Module(path) => {
                    let p: Vec<&str> = path.iter().map(|i| i.name.as_str()).collect();
                    one(format!("use {};", p.join("::")))
                }
                UseTarget::File(f) => one(format!("use \"{f}\";")),
            },
            Child::Item(Item::Horizon(h)) => {
                one(format!("horizon {} every {};", self.expr(&h.horizon), self.expr(&h.step)))
            }
            Child::Item(Item::Const(k)) => one(format!("const {} = {};", k.name.name, self.expr(&k.value))),
            Child::Item(Item::Set(s)) => {
                let head = format!("set {}", s.name.name);
                let mut lines = self.params_lines(indent, &head, &s.params, " =");
                let last = lines.pop().unwrap_or_default();
                let first = format!("{} ", last.trim_start());
                let mut body = self.logic_stmt(indent, &first, &s.body, ";");
                lines.append(&mut body);
                lines
            }
            Child::Item(Item::Priority(p)) => {
                let names: Vec<&str> = p.order.iter().map(|i| i.name.as_str()).collect();
                one(format!("priority {};", names.join(" > ")))
            }
            Child::Item(Item::Clearance(c)) => one(format!("clearance {};", self.expr(&c.value))),
            Child::Item(_) => Vec::new(), // blocks are printed by `child`
            Child::State(s) => {
                let periodic = if s.periodic.is_some() { " periodic" } else { "" };
                one(format!("state {}: {}{periodic};", s.name.name, self.ty(&s.ty)))
            }
            Child::Input(b) | Child::Disturbance(b) => {
                let kw = if matches!(c, Child::Input(_)) { "input" } else { "disturbance" };
                let inn = self.in_kw(b.ty.span.end, b.bounds.span.start);
                one(format!("{kw} {}: {} {inn} {};", b.name.name, self.ty(&b.ty), self.interval(&b.bounds)))
            }
            Child::Equation(e) => one(format!("{}' = {};", e.state.name, self.expr(&e.rhs))),
            Child::Position(p) => one(format!("position ({}, {});", p.x.name, p.y.name)),
            Child::Axis(a) => one(format!("{}: {} / {};", a.name.name, self.interval(&a.bounds), a.count)),
            Child::Entry(e) | Child::Exit(e) => {
                let (kw, wkw) =
                    if matches!(c, Child::Entry(_)) { ("entry", "depart") } else { ("exit", "arrive") };
                let suffix = match &e.window {
                    None => ";".to_string(),
                    Some(w) => format!(" {wkw} {};", self.window(w)),
                };
                self.logic_stmt(indent, &format!("{kw} "), &e.set, &suffix)
            }
            Child::Footprint(f) => one(format!("footprint radius {};", self.expr(&f.radius))),
            Child::Spec(l, _, _) => self.logic_stmt(indent, "spec ", l, ";"),
        }
    }

    fn window(&self, w: &WindowDecl) -> String {
        match &w.kind {
            WindowKind::WithinEarliest { width, min_samples } => {
                let min = min_samples.as_ref().map_or(String::new(), |(n, _)| format!(" (min {n} samples)"));
                format!("within {} of earliest{min}", self.expr(width))
            }
            WindowKind::Explicit(i) => {
                format!("{} {}", self.in_kw(w.span.start, i.span.start), self.interval(i))
            }
        }
    }

    /// `head(params)` + `tail` on one line if it fits, else one parameter per line.
    fn params_lines(&self, indent: usize, head: &str, params: &[Param], tail: &str) -> Vec<String> {
        let ind = INDENT.repeat(indent);
        if params.is_empty() {
            return vec![format!("{ind}{head}{tail}")];
        }
        let ps: Vec<String> = params.iter().map(|p| self.param(p)).collect();
        let one = format!("{ind}{head}({}){tail}", ps.join(", "));
        let notes = self.param_notes.len() == ps.len() && self.param_notes.iter().any(Option::is_some);
        if one.chars().count() <= self.opts.width && !notes {
            return vec![one];
        }
        let mut lines = vec![format!("{ind}{head}(")];
        for (k, p) in ps.iter().enumerate() {
            match self.param_notes.get(k).cloned().flatten().filter(|_| notes) {
                Some(n) => lines.push(format!("{ind}{INDENT}{p},  {n}")),
                None => lines.push(format!("{ind}{INDENT}{p},")),
            }
        }
        lines.push(format!("{ind}){tail}"));
        lines
    }

    fn param(&self, p: &Param) -> String {
        let d = p.default.as_ref().map_or(String::new(), |e| format!(" = {}", self.expr(e)));
        let mut s = format!("{}: {}{d}", p.name.name, self.ty(&p.ty));
        for b in &p.bounds {
            let uni = self.has_between(b.span.start as usize, b.value.span.start as usize, &['≤', '≥']);
            s.push_str(&format!(", {} {}", self.cmp(uni, b.op), self.expr(&b.value)));
        }
        s
    }

    fn ty(&self, t: &Type) -> String {
        match &t.kind {
            TypeKind::Dimension(d, None) => d.name.clone(),
            TypeKind::Dimension(d, Some(u)) => format!("{} [{}]", d.name, u.text),
            TypeKind::Unit(u) => u.text.clone(),
        }
    }

    fn args(&self, args: &[Arg]) -> String {
        let a: Vec<String> = args
            .iter()
            .map(|a| match &a.name {
                Some(n) => format!("{} = {}", n.name, self.expr(&a.value)),
                None => self.expr(&a.value),
            })
            .collect();
        format!("({})", a.join(", "))
    }

    /// `prefix FORMULA suffix`, broken at the loosest top-level operator when too wide.
    fn logic_stmt(&self, indent: usize, prefix: &str, l: &Logic, suffix: &str) -> Vec<String> {
        let ind = INDENT.repeat(indent);
        let one = format!("{ind}{prefix}{}{suffix}", self.logic(l));
        if one.chars().count() <= self.opts.width {
            return vec![one];
        }
        let mut chain = Vec::new();
        self.chain(l, prec(l), true, &mut chain);
        if chain.len() < 2 {
            return vec![one];
        }
        let mut lines = Vec::new();
        let n = chain.len();
        for (k, (op, operand)) in chain.into_iter().enumerate() {
            let end = if k + 1 == n { suffix } else { "" };
            match op {
                None => lines.push(format!("{ind}{prefix}{operand}{end}")),
                Some(op) => lines.push(format!("{ind}{INDENT}{op} {operand}{end}")),
            }
        }
        lines
    }

    /// Flatten the top-level operators of precedence `level` into `(operator, operand)` pairs.
    fn chain(&self, l: &Logic, level: u8, top: bool, out: &mut Vec<(Option<String>, String)>) {
        let flat = prec(l) == level && (top || !logic_wrapped(l));
        let bin = |a: &Logic, b: &Logic, t: &Option<TimeBound>| (a.clone(), b.clone(), t.clone());
        let parts = match &l.kind {
            LogicKind::And(a, b)
            | LogicKind::Or(a, b)
            | LogicKind::Minus(a, b)
            | LogicKind::Implies(a, b)
                if flat =>
            {
                Some(bin(a, b, &None))
            }
            LogicKind::Until(a, b, t) if flat => Some(bin(a, b, t)),
            _ => None,
        };
        let Some((a, b, t)) = parts else {
            out.push((None, self.operand(l, level, false)));
            return;
        };
        let right_assoc = l.kind.op().is_some_and(|o| o.info().fixity == Fixity::Right);
        let op = self.op_text(l, t.as_ref());
        if right_assoc {
            out.push((None, self.operand(&a, level, true)));
            let mut rest = Vec::new();
            self.chain(&b, level, false, &mut rest);
            if let Some(first) = rest.first_mut() {
                first.0 = Some(op);
            }
            out.extend(rest);
        } else {
            self.chain(&a, level, false, out);
            out.push((Some(op), self.operand(&b, level, true)));
        }
    }

    // ---- formulas -------------------------------------------------------------------------------

    /// A child of a binary node of precedence `level`; `strict`: parenthesise equal precedence.
    fn operand(&self, l: &Logic, level: u8, strict: bool) -> String {
        let p = prec(l);
        let s = self.logic(l);
        if p < level || (strict && p == level) || logic_wrapped(l) { format!("({s})") } else { s }
    }

    /// The spelling of a logic operator (with its time bound).
    fn op_text(&self, l: &Logic, tb: Option<&TimeBound>) -> String {
        let written = self.src.get(l.op_span.range()).unwrap_or("");
        let word: String = if written.starts_with(|c: char| c.is_ascii_alphabetic()) {
            written.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect()
        } else {
            written.chars().next().map(String::from).unwrap_or_default()
        };
        let Some(info) = l.kind.op().map(LogicOp::info) else { return String::new() };
        let (ascii, uni) = (info.word, info.symbol);
        let known = [ascii, uni].into_iter().chain(info.aliases.iter().copied()).any(|k| k == word);
        let mut op = match self.opts.style {
            OpStyle::Ascii => ascii.to_string(),
            OpStyle::Unicode => uni.to_string(),
            OpStyle::Keep if known => word,
            OpStyle::Keep => ascii.to_string(),
        };
        if let Some(t) = tb {
            op.push_str(&format!("[{}, {}]", self.expr(&t.lo), self.expr(&t.hi)));
        }
        op
    }

    /// A comparison operator, in the Unicode spelling where the source used it.
    fn cmp(&self, uni: bool, op: CmpOp) -> &'static str {
        let (a, u) = match op {
            CmpOp::Le => ("<=", "≤"),
            CmpOp::Lt => ("<", "<"),
            CmpOp::Ge => (">=", "≥"),
            CmpOp::Gt => (">", ">"),
        };
        self.pick(uni, a, u)
    }

    fn logic(&self, l: &Logic) -> String {
        match &l.kind {
            LogicKind::Compare { first, rest } => {
                let mut s = self.expr(first);
                let mut prev = first.span.end as usize;
                for (op, e) in rest {
                    let uni = self.has_between(prev, e.span.start as usize, &['≤', '≥']);
                    s.push_str(&format!(" {} {}", self.cmp(uni, *op), self.expr(e)));
                    prev = e.span.end as usize;
                }
                s
            }
            LogicKind::In { expr, interval } => {
                let inn = self.in_kw(expr.span.end, interval.span.start);
                format!("{} {inn} {}", self.expr(expr), self.interval(interval))
            }
            LogicKind::TupleIn { vars, shape, shape_span } => {
                let v: Vec<&str> = vars.iter().map(|i| i.name.as_str()).collect();
                let after = vars.last().map_or(l.span.start, |i| i.span.end);
                let inn = self.in_kw(after, shape_span.start);
                format!("({}) {inn} {}", v.join(", "), self.shape(shape, shape_span))
            }
            LogicKind::SetRef { name, args } => {
                if args.is_empty() {
                    name.name.clone()
                } else {
                    format!("{}{}", name.name, self.args(args))
                }
            }
            LogicKind::Conflict { higher, vehicles } => {
                if *higher {
                    "conflict(higher)".to_string()
                } else {
                    let v: Vec<&str> = vehicles.iter().map(|i| i.name.as_str()).collect();
                    format!("conflict({})", v.join(", "))
                }
            }
            LogicKind::Bool(b) => b.to_string(),
            LogicKind::Not(a) => {
                let op = self.op_text(l, None);
                let sep = if op == "¬" { "" } else { " " };
                format!("{op}{sep}{}", self.operand(a, 5, false))
            }
            LogicKind::Eventually(a, t) | LogicKind::Always(a, t) => {
                format!("{} {}", self.op_text(l, t.as_ref()), self.operand(a, 5, false))
            }
            LogicKind::And(a, b) | LogicKind::Or(a, b) | LogicKind::Minus(a, b) => {
                let p = prec(l);
                format!(
                    "{} {} {}",
                    self.operand(a, p, false),
                    self.op_text(l, None),
                    self.operand(b, p, true)
                )
            }
            LogicKind::Implies(a, b) => {
                format!(
                    "{} {} {}",
                    self.operand(a, 1, true),
                    self.op_text(l, None),
                    self.operand(b, 1, false)
                )
            }
            LogicKind::Until(a, b, t) => format!(
                "{} {} {}",
                self.operand(a, 4, true),
                self.op_text(l, t.as_ref()),
                self.operand(b, 4, false)
            ),
        }
    }

    fn shape(&self, s: &Shape, span: &crate::source::Span) -> String {
        match s {
            Shape::Box(is) => {
                let v: Vec<String> = is.iter().map(|i| self.interval(i)).collect();
                format!("box({})", v.join(", "))
            }
            Shape::Ball { center, radius } => {
                let written = self.src.get(span.range()).unwrap_or("");
                let kw = if written.starts_with("disk") { "disk" } else { "ball" };
                format!("{kw}({}, {})", self.point(center), self.expr(radius))
            }
            Shape::Polygon(ps) => {
                let v: Vec<String> = ps.iter().map(|p| self.point(p)).collect();
                format!("polygon({})", v.join(", "))
            }
        }
    }

    fn point(&self, p: &Point) -> String {
        let c: Vec<String> = p.coords.iter().map(|e| self.expr(e)).collect();
        let u = p.unit.as_ref().map_or(String::new(), |u| format!(" {}", u.text));
        format!("({}){u}", c.join(", "))
    }

    fn interval(&self, i: &Interval) -> String {
        let o = if i.lo_open { "(" } else { "[" };
        let c = if i.hi_open { ")" } else { "]" };
        let u = i.unit.as_ref().map_or(String::new(), |u| format!(" {}", u.text));
        format!("{o}{}, {}{c}{u}", self.expr(&i.lo), self.expr(&i.hi))
    }

    // ---- spellings ------------------------------------------------------------------------------

    /// Whether one of `chars` occurs in `a..b` outside comments.
    fn has_between(&self, a: usize, b: usize, chars: &[char]) -> bool {
        let Some(t) = self.src.get(a..b) else { return false };
        t.char_indices().any(|(k, ch)| {
            chars.contains(&ch) && !self.comments.iter().any(|c| c.start <= a + k && a + k < c.end)
        })
    }

    fn pick(&self, written_unicode: bool, ascii: &'static str, uni: &'static str) -> &'static str {
        match self.opts.style {
            OpStyle::Ascii => ascii,
            OpStyle::Unicode => uni,
            OpStyle::Keep if written_unicode => uni,
            OpStyle::Keep => ascii,
        }
    }

    fn in_kw(&self, a: u32, b: u32) -> &'static str {
        let uni = self.has_between(a as usize, b as usize, &['∈']);
        self.pick(uni, "in", "∈")
    }

    // ---- arithmetic -----------------------------------------------------------------------------

    fn expr(&self, e: &Expr) -> String {
        match &e.kind {
            ExprKind::Quantity { unit, .. } => {
                let n = self.number(e);
                match unit {
                    Some(u) => format!("{n} {}", u.text),
                    None => n,
                }
            }
            ExprKind::Name(i) => i.name.clone(),
            ExprKind::Call { func, args } => {
                let a: Vec<String> = args.iter().map(|x| self.expr(x)).collect();
                format!("{}({})", func.name, a.join(", "))
            }
            ExprKind::Neg(a) => format!("-{}", self.arith_operand(a, 3, false, false)),
            ExprKind::WithUnit(a, u) => format!("({}) {}", self.expr(a), u.text),
            ExprKind::Binary(op, a, b) => {
                let p = arith_prec(e);
                if *op == ArithOp::Pow {
                    format!(
                        "{}^{}",
                        self.arith_operand(a, p, true, true),
                        self.arith_operand(b, p, false, true)
                    )
                } else {
                    let uni = *op == ArithOp::Mul
                        && self.has_between(a.span.end as usize, b.span.start as usize, &['·']);
                    let sym = if *op == ArithOp::Mul { self.pick(uni, "*", "·") } else { op.symbol() };
                    let tight = matches!(op, ArithOp::Mul | ArithOp::Div);
                    format!(
                        "{} {sym} {}",
                        self.arith_operand(a, p, false, false),
                        self.arith_operand(b, p, true, tight)
                    )
                }
            }
        }
    }

    /// An operand of an arithmetic node of precedence `level`; `strict` parenthesises equal
    /// precedence; `unit_parens` parenthesises a quantity that ends with a unit.
    fn arith_operand(&self, e: &Expr, level: u8, strict: bool, unit_parens: bool) -> String {
        let p = arith_prec(e);
        let s = self.expr(e);
        let has_unit = matches!(&e.kind, ExprKind::Quantity { unit: Some(_), .. } | ExprKind::WithUnit(..));
        let parens = p < level || (strict && p == level) || (unit_parens && has_unit) || expr_wrapped(e);
        if parens { format!("({s})") } else { s }
    }

    /// The number (or `pi`) of a quantity as written.
    fn number(&self, e: &Expr) -> String {
        let end = match &e.kind {
            ExprKind::Quantity { unit: Some(u), .. } => u.span.start,
            _ => e.span.end,
        } as usize;
        let t = self.src.get(e.span.start as usize..end).unwrap_or("");
        let t = t.trim_start_matches(|c: char| c == '(' || c.is_whitespace());
        if t.starts_with('π') || t.starts_with("pi") {
            let uni = t.starts_with('π');
            return self.pick(uni, "pi", "π").to_string();
        }
        let b = t.as_bytes();
        let mut i = 0;
        let digits = |i: &mut usize| {
            while *i < b.len() && b[*i].is_ascii_digit() {
                *i += 1;
            }
        };
        digits(&mut i);
        if i < b.len() && b[i] == b'.' && b.get(i + 1).is_some_and(u8::is_ascii_digit) {
            i += 1;
            digits(&mut i);
        }
        if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
            let mut j = i + 1;
            if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
                j += 1;
            }
            if b.get(j).is_some_and(u8::is_ascii_digit) {
                i = j;
                digits(&mut i);
            }
        }
        if i == 0 {
            // Not reachable for parsed input; print the value rather than nothing.
            if let ExprKind::Quantity { value, .. } = &e.kind {
                return value.to_string();
            }
        }
        t[..i].to_string()
    }
}

/// Whether the user wrote parentheses around this operator node (its span, which then covers
/// the parentheses, reaches beyond its operands). Such parentheses are kept.
fn logic_wrapped(l: &Logic) -> bool {
    match &l.kind {
        LogicKind::And(a, b)
        | LogicKind::Or(a, b)
        | LogicKind::Minus(a, b)
        | LogicKind::Implies(a, b)
        | LogicKind::Until(a, b, _) => l.span.start < a.span.start || l.span.end > b.span.end,
        LogicKind::Not(a) | LogicKind::Eventually(a, _) | LogicKind::Always(a, _) => {
            l.span.start < l.op_span.start || l.span.end > a.span.end
        }
        _ => false,
    }
}

fn expr_wrapped(e: &Expr) -> bool {
    match &e.kind {
        ExprKind::Binary(_, a, b) => e.span.start < a.span.start || e.span.end > b.span.end,
        // `(-x)`: the closing parenthesis lies beyond the operand (in `-(x)` it is the operand's).
        ExprKind::Neg(a) => e.span.end > a.span.end,
        _ => false,
    }
}

/// Precedence of a formula node (higher binds tighter): the level in the operator table,
/// [`crate::syntax::precedence::LOGIC_OPS`], which the parser's Pratt table is built from.
fn prec(l: &Logic) -> u8 {
    l.kind.level()
}

fn arith_prec(e: &Expr) -> u8 {
    match &e.kind {
        ExprKind::Binary(op, ..) => op.level(),
        ExprKind::Neg(_) => crate::syntax::precedence::neg_level(),
        ExprKind::Quantity { .. } | ExprKind::Name(_) | ExprKind::Call { .. } | ExprKind::WithUnit(..) => {
            crate::syntax::precedence::ARITH_ATOM_LEVEL
        }
    }
}
