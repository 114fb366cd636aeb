//! What the server knows about one document: the checker's diagnostics, and an index of the
//! declarations and name uses of the document and of every source it loads (stdlib included),
//! built from the front end's spanned AST. Every function here is total: a half-typed file
//! gives diagnostics and whatever index the parts that parse allow, never a panic.

use crate::check::hir::Hir;
use crate::check::{Loader, check_source_parsed};
use crate::diagnostic::Diagnostic;
use crate::source::{SourceId, SourceMap, Span};
use crate::syntax::ast::*;

/// What a declared name is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DefKind {
    Model,
    ModelParam,
    State,
    Input,
    Disturbance,
    Set,
    SetParam,
    Const,
    Vehicle,
    /// A loaded module (a stdlib module or a `use "file.isl"`): its whole source.
    Module,
}

impl DefKind {
    pub fn word(self) -> &'static str {
        match self {
            DefKind::Model => "model",
            DefKind::ModelParam => "model parameter",
            DefKind::State => "state variable",
            DefKind::Input => "input",
            DefKind::Disturbance => "disturbance",
            DefKind::Set => "set",
            DefKind::SetParam => "set parameter",
            DefKind::Const => "constant",
            DefKind::Vehicle => "vehicle",
            DefKind::Module => "module",
        }
    }
}

/// One declaration.
#[derive(Clone, Debug)]
pub struct Def {
    pub name: String,
    pub kind: DefKind,
    /// The declared name.
    pub span: Span,
    /// The whole declaration.
    pub decl: Span,
    /// The model (of a parameter, state, input, disturbance, vehicle) or set (of a set parameter).
    pub owner: Option<String>,
    /// The type annotation as written (`length [m]`, `m/s`).
    pub ty: Option<Type>,
}

/// Where a name is used, and what it may refer to.
#[derive(Clone, Debug)]
pub struct Use {
    pub ident: Ident,
    /// The enclosing model or set declaration (their own names come first).
    pub scope: Option<String>,
    pub role: Role,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The name of a declaration itself.
    Decl,
    /// A model (of `grid M` or `vehicle V: M`).
    Model,
    /// A vehicle (`priority`, `conflict(...)`).
    Vehicle,
    /// A named argument of the model `scope`.
    ModelArg,
    /// A state of the model `scope` (grid axes, `position`, equations).
    State,
    /// The path of `use std::a::b;` (`scope` is the module's source name).
    Module,
    /// Anything else: sets, constants, state variables, parameters.
    Value,
}

pub struct Analysis {
    pub map: SourceMap,
    pub root: SourceId,
    pub diagnostics: Vec<Diagnostic>,
    pub hir: Option<Hir>,
    pub defs: Vec<Def>,
    /// Uses in the root document.
    pub uses: Vec<Use>,
    /// For every other source, the `use` in the root document that loads it
    /// ([`super::loads::load_sites`]).
    pub sites: std::collections::BTreeMap<SourceId, Span>,
}

impl Analysis {
    pub fn new(name: &str, text: &str, loader: &dyn Loader) -> Analysis {
        let mut map = SourceMap::new();
        let root = map.add(name, text, false);
        // One parse of each source, shared by the checker, the index and the load sites (each
        // parsed every source again: three parses where `islc check` makes one).
        let (hir, mut diags, files) = check_source_parsed(&mut map, root, loader);
        // What `islc check` adds: the middle end's lints (E03xx, W03xx).
        if let Some(h) = &hir {
            diags.extend(crate::driver::lints(h));
        }
        let diagnostics = diags.sorted();
        let mut defs = Vec::new();
        let mut uses = Vec::new();
        let ids: Vec<SourceId> = map.iter().map(|(id, _)| id).collect();
        for &id in &ids {
            if id != root {
                let src = map.get(id);
                let first = src.text.find('\n').unwrap_or(src.text.len());
                defs.push(Def {
                    name: src.name.clone(),
                    kind: DefKind::Module,
                    span: Span::new(id, 0, 0),
                    decl: Span::new(id, 0, first),
                    owner: None,
                    ty: None,
                });
            }
        }
        // `files` holds every source that parses, in source order.
        for (id, file) in &files {
            let mut ix = Indexer { defs: &mut defs, uses: Vec::new() };
            ix.file(file);
            if *id == root {
                uses = ix.uses;
            }
        }
        let sites = super::loads::load_sites(&map, root, &files);
        Analysis { map, root, diagnostics, hir, defs, uses, sites }
    }

    pub fn text(&self) -> &str {
        &self.map.get(self.root).text
    }

    /// The name use at byte `offset` of the root document.
    pub fn use_at(&self, offset: usize) -> Option<&Use> {
        self.uses
            .iter()
            .find(|u| (u.ident.span.start as usize) <= offset && offset <= u.ident.span.end as usize)
    }

    /// The declaration a use refers to.
    pub fn resolve(&self, u: &Use) -> Option<&Def> {
        let name = u.ident.name.as_str();
        let sp = u.ident.span;
        let named = |k: &[DefKind]| self.defs.iter().find(|d| d.name == name && k.contains(&d.kind));
        let in_scope = |k: &[DefKind]| {
            self.defs
                .iter()
                .find(|d| d.name == name && k.contains(&d.kind) && d.owner.is_some() && d.owner == u.scope)
        };
        match u.role {
            Role::Decl => self.defs.iter().find(|d| d.span == sp),
            Role::Model => named(&[DefKind::Model]),
            Role::Vehicle => named(&[DefKind::Vehicle]),
            Role::Module => {
                self.defs.iter().find(|d| d.kind == DefKind::Module && Some(&d.name) == u.scope.as_ref())
            }
            Role::ModelArg => in_scope(&[DefKind::ModelParam]),
            Role::State => in_scope(&[DefKind::State]).or_else(|| named(&[DefKind::State])),
            Role::Value => in_scope(&[
                DefKind::SetParam,
                DefKind::ModelParam,
                DefKind::State,
                DefKind::Input,
                DefKind::Disturbance,
            ])
            .or_else(|| named(&[DefKind::Set, DefKind::Const]))
            .or_else(|| named(&[DefKind::State, DefKind::Input, DefKind::Disturbance]))
            .or_else(|| named(&[DefKind::Model, DefKind::Vehicle])),
        }
    }

    /// The definition under the cursor.
    pub fn def_at(&self, offset: usize) -> Option<&Def> {
        self.use_at(offset).and_then(|u| self.resolve(u))
    }

    /// Hover text (Markdown) for a definition.
    pub fn hover(&self, d: &Def) -> String {
        let src = self.map.get(d.decl.source);
        let mut s = format!("**{}** `{}`", d.kind.word(), d.name);
        if let Some(o) = &d.owner {
            let of = if d.kind == DefKind::SetParam { "set" } else { "model" };
            s.push_str(&format!(" of {of} `{o}`"));
        }
        if d.kind == DefKind::Set
            && let Some(m) = self.set_model(&d.name)
        {
            s.push_str(&format!(" over model `{m}`"));
        }
        match d.ty.as_ref().map(|t| &t.kind) {
            Some(TypeKind::Dimension(dim, Some(u))) => {
                s.push_str(&format!("\n\ndimension `{}`, unit `{}`", dim.name, u.text))
            }
            Some(TypeKind::Dimension(dim, None)) => s.push_str(&format!("\n\ndimension `{}`", dim.name)),
            Some(TypeKind::Unit(u)) => s.push_str(&format!("\n\nunit `{}`", u.text)),
            None => {}
        }
        let decl: String =
            src.text.get(d.decl.range()).unwrap_or("").split_whitespace().collect::<Vec<_>>().join(" ");
        let decl = if decl.chars().count() > 300 {
            format!("{}…", decl.chars().take(300).collect::<String>())
        } else {
            decl
        };
        let (line, _) = src.line_col(d.decl.start as usize);
        s.push_str(&format!("\n\n```isl\n{decl}\n```\ndefined in `{}` line {line}", src.name));
        s
    }

    /// The model a named set is over, from the checked HIR (when the file checks).
    fn set_model(&self, name: &str) -> Option<String> {
        let hir = self.hir.as_ref()?;
        let s = hir.sets.iter().find(|s| s.name == name)?;
        hir.models.get(s.model.0 as usize).map(|m| m.model.name.clone())
    }
}

struct Indexer<'d> {
    defs: &'d mut Vec<Def>,
    uses: Vec<Use>,
}

impl Indexer<'_> {
    fn def(&mut self, i: &Ident, kind: DefKind, decl: Span, owner: Option<&str>, ty: Option<&Type>) {
        self.defs.push(Def {
            name: i.name.clone(),
            kind,
            span: i.span,
            decl,
            owner: owner.map(str::to_string),
            ty: ty.cloned(),
        });
        self.uses.push(Use { ident: i.clone(), scope: owner.map(str::to_string), role: Role::Decl });
    }

    fn use_(&mut self, i: &Ident, scope: Option<&str>, role: Role) {
        self.uses.push(Use { ident: i.clone(), scope: scope.map(str::to_string), role });
    }

    fn file(&mut self, f: &File) {
        for item in &f.items {
            match item {
                Item::Use(u) => {
                    if let UseTarget::Module(path) = &u.target {
                        let segs: Vec<&str> = path.iter().skip(1).map(|i| i.name.as_str()).collect();
                        let name = crate::check::stdlib::display_name(&format!("{}.isl", segs.join("/")));
                        for i in path {
                            self.use_(i, Some(&name), Role::Module);
                        }
                    }
                }
                Item::Model(m) => {
                    let o = Some(m.name.name.as_str());
                    self.def(&m.name, DefKind::Model, m.span, None, None);
                    for p in &m.params {
                        self.def(&p.name, DefKind::ModelParam, p.span, o, Some(&p.ty));
                        for e in p.default.iter().chain(p.bounds.iter().map(|b| &b.value)) {
                            self.expr(e, o);
                        }
                    }
                    for s in &m.states {
                        self.def(&s.name, DefKind::State, s.span, o, Some(&s.ty));
                    }
                    for (list, kind) in [(&m.inputs, DefKind::Input), (&m.disturbances, DefKind::Disturbance)]
                    {
                        for b in list {
                            self.def(&b.name, kind, b.span, o, Some(&b.ty));
                            self.interval(&b.bounds, o);
                        }
                    }
                    for e in &m.equations {
                        self.use_(&e.state, o, Role::State);
                        self.expr(&e.rhs, o);
                    }
                    for p in &m.positions {
                        self.use_(&p.x, o, Role::State);
                        self.use_(&p.y, o, Role::State);
                    }
                }
                Item::Grid(g) => {
                    self.use_(&g.model, None, Role::Model);
                    let o = Some(g.model.name.as_str());
                    for a in &g.axes {
                        self.use_(&a.name, o, Role::State);
                        self.interval(&a.bounds, None);
                    }
                }
                Item::Horizon(h) => {
                    self.expr(&h.horizon, None);
                    self.expr(&h.step, None);
                }
                Item::Const(c) => {
                    self.def(&c.name, DefKind::Const, c.span, None, None);
                    self.expr(&c.value, None);
                }
                Item::Set(s) => {
                    self.def(&s.name, DefKind::Set, s.span, None, None);
                    let o = Some(s.name.name.as_str());
                    for p in &s.params {
                        self.def(&p.name, DefKind::SetParam, p.span, o, Some(&p.ty));
                        for e in p.default.iter().chain(p.bounds.iter().map(|b| &b.value)) {
                            self.expr(e, None);
                        }
                    }
                    self.logic(&s.body, o);
                }
                Item::Vehicle(v) => {
                    self.def(&v.name, DefKind::Vehicle, v.span, Some(&v.model.name), None);
                    self.use_(&v.model, None, Role::Model);
                    for a in &v.args {
                        if let Some(n) = &a.name {
                            self.use_(n, Some(&v.model.name), Role::ModelArg);
                        }
                        self.expr(&a.value, None);
                    }
                    for e in v.entries.iter().chain(&v.exits) {
                        self.logic(&e.set, None);
                        match e.window.as_ref().map(|w| &w.kind) {
                            Some(WindowKind::WithinEarliest { width, .. }) => self.expr(width, None),
                            Some(WindowKind::Explicit(i)) => self.interval(i, None),
                            None => {}
                        }
                    }
                    for s in &v.specs {
                        self.logic(s, None);
                    }
                }
                Item::Priority(p) => {
                    for i in &p.order {
                        self.use_(i, None, Role::Vehicle);
                    }
                }
                Item::Clearance(c) => self.expr(&c.value, None),
            }
        }
    }

    fn interval(&mut self, i: &Interval, scope: Option<&str>) {
        self.expr(&i.lo, scope);
        self.expr(&i.hi, scope);
    }

    fn expr(&mut self, e: &Expr, scope: Option<&str>) {
        match &e.kind {
            ExprKind::Quantity { .. } => {}
            ExprKind::Name(i) => self.use_(i, scope, Role::Value),
            ExprKind::Call { args, .. } => args.iter().for_each(|a| self.expr(a, scope)),
            ExprKind::Neg(a) | ExprKind::WithUnit(a, _) => self.expr(a, scope),
            ExprKind::Binary(_, a, b) => {
                self.expr(a, scope);
                self.expr(b, scope);
            }
        }
    }

    fn logic(&mut self, l: &Logic, scope: Option<&str>) {
        match &l.kind {
            LogicKind::Compare { first, rest } => {
                self.expr(first, scope);
                rest.iter().for_each(|(_, e)| self.expr(e, scope));
            }
            LogicKind::In { expr, interval } => {
                self.expr(expr, scope);
                self.interval(interval, scope);
            }
            LogicKind::TupleIn { vars, shape, .. } => {
                vars.iter().for_each(|v| self.use_(v, scope, Role::Value));
                match shape {
                    Shape::Box(is) => is.iter().for_each(|i| self.interval(i, scope)),
                    Shape::Ball { center, radius } => {
                        center.coords.iter().for_each(|c| self.expr(c, scope));
                        self.expr(radius, scope);
                    }
                    Shape::Polygon(ps) => ps.iter().flat_map(|p| &p.coords).for_each(|c| self.expr(c, scope)),
                }
            }
            LogicKind::SetRef { name, args } => {
                self.use_(name, scope, Role::Value);
                for a in args {
                    self.expr(&a.value, scope);
                }
            }
            LogicKind::Conflict { vehicles, .. } => {
                vehicles.iter().for_each(|v| self.use_(v, None, Role::Vehicle))
            }
            LogicKind::Bool(_) => {}
            LogicKind::Not(a) => self.logic(a, scope),
            LogicKind::Eventually(a, t) | LogicKind::Always(a, t) => {
                self.bound(t, scope);
                self.logic(a, scope);
            }
            LogicKind::And(a, b)
            | LogicKind::Or(a, b)
            | LogicKind::Minus(a, b)
            | LogicKind::Implies(a, b) => {
                self.logic(a, scope);
                self.logic(b, scope);
            }
            LogicKind::Until(a, b, t) => {
                self.logic(a, scope);
                self.bound(t, scope);
                self.logic(b, scope);
            }
        }
    }

    fn bound(&mut self, t: &Option<TimeBound>, scope: Option<&str>) {
        if let Some(t) = t {
            self.expr(&t.lo, scope);
            self.expr(&t.hi, scope);
        }
    }
}

/// The keywords offered by completion, other than the operators.
const WORDS: &[&str] = &[
    "use",
    "model",
    "state",
    "input",
    "disturbance",
    "position",
    "periodic",
    "grid",
    "horizon",
    "every",
    "const",
    "set",
    "vehicle",
    "entry",
    "exit",
    "spec",
    "footprint",
    "radius",
    "depart",
    "arrive",
    "within",
    "of",
    "earliest",
    "min",
    "samples",
    "priority",
    "clearance",
    "in",
    "conflict",
    "higher",
    "true",
    "false",
    "box",
    "ball",
    "polygon",
    "pi",
    "length",
    "time",
    "angle",
    "speed",
    "acceleration",
    "angular_rate",
    "angular_acceleration",
    "dimensionless",
];

/// Every keyword the server completes: [`WORDS`], then the set and temporal operators' words
/// from the operator table ([`crate::syntax::precedence::LOGIC_OPS`]).
pub static KEYWORDS: std::sync::LazyLock<Vec<&'static str>> = std::sync::LazyLock::new(|| {
    let mut k: Vec<&'static str> = WORDS.to_vec();
    k.extend(crate::syntax::precedence::LOGIC_OPS.iter().map(|o| o.word));
    k
});

/// Byte offset of an LSP position (0-based line, UTF-16 column), clamped into the text.
pub fn offset_of(text: &str, line: u32, character: u32) -> usize {
    let mut start = 0;
    for _ in 0..line {
        match text[start..].find('\n') {
            Some(k) => start += k + 1,
            None => return text.len(),
        }
    }
    let end = text[start..].find('\n').map_or(text.len(), |k| start + k);
    let mut units = 0u32;
    for (k, ch) in text[start..end].char_indices() {
        if units >= character {
            return start + k;
        }
        units += ch.len_utf16() as u32;
    }
    end
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::NoLoader;

    #[test]
    fn offsets_count_utf16() {
        let t = "ab\n□ ◇ x 𝐔 y\n";
        let x = t.find('x').unwrap_or(0);
        assert_eq!(offset_of(t, 1, 4), x);
        assert_eq!(offset_of(t, 1, 9), t.find('y').unwrap_or(0)); // 𝐔 is two UTF-16 units
        assert_eq!(offset_of(t, 9, 9), t.len());
        assert_eq!(offset_of(t, 0, 99), 2);
    }

    #[test]
    fn resolves_states_sets_and_models() {
        let src = "model m(k: length = 1 m) { state x: length [m]; x' = k; }\ngrid m { x: [0, 1] m / 3; }\n\
                   set near = x <= 1 m;\nset far = not near;\n";
        let a = Analysis::new("t.isl", src, &NoLoader);
        let at = |needle: &str, nth: usize| {
            let off = src.match_indices(needle).nth(nth).map_or(0, |(k, _)| k);
            a.def_at(off).map(|d| (d.kind, d.span.start as usize))
        };
        let x_decl = src.find("x:").unwrap_or(0);
        assert_eq!(at("x <=", 0), Some((DefKind::State, x_decl)));
        assert_eq!(at("near;", 0), Some((DefKind::Set, src.find("near =").unwrap_or(0))));
        assert_eq!(at("k;", 0), Some((DefKind::ModelParam, src.find("k:").unwrap_or(0))));
        assert_eq!(at("m {", 0), Some((DefKind::Model, src.find("m(").unwrap_or(0))));
        let d = a.def_at(src.find("x <=").unwrap_or(0)).map(|d| a.hover(d)).unwrap_or_default();
        assert!(
            d.contains("**state variable** `x` of model `m`") && d.contains("dimension `length`, unit `m`"),
            "{d}"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// Mutated examples: every query at every offset answers without panicking.
        #[test]
        fn queries_are_total_on_mutated_files(cut in 0.0f64..1.0, len in 0usize..60, tok in 0usize..8) {
            let text = include_str!("../../examples/t_intersection.isl");
            let token = ["", "(", "}", "/*", "□ ◇", "set", ";", "\u{10348}"][tok];
            let mut a = (text.len() as f64 * cut) as usize;
            while !text.is_char_boundary(a) { a -= 1; }
            let mut b = (a + len).min(text.len());
            while !text.is_char_boundary(b) { b -= 1; }
            let src = format!("{}{token}{}", &text[..a], &text[b..]);
            let an = Analysis::new("t.isl", &src, &NoLoader);
            for off in (0..=src.len()).step_by(7) {
                if let Some(d) = an.def_at(off) {
                    proptest::prop_assert!(!an.hover(d).is_empty());
                }
            }
            let lines = src.lines().count() as u32 + 2;
            for l in 0..lines {
                for c in [0, 5, 17, 200] {
                    let o = offset_of(&src, l, c);
                    proptest::prop_assert!(o <= src.len() && src.is_char_boundary(o));
                }
            }
        }
    }

    #[test]
    fn half_typed_files_never_panic() {
        let src = "use std::models::bicycle5d;\nvehicle V: bicycle5d(wheelbase = 0.3 m) { spec always (x <= ";
        for end in 0..=src.len() {
            if !src.is_char_boundary(end) {
                continue;
            }
            let a = Analysis::new("t.isl", &src[..end], &NoLoader);
            for off in 0..=end {
                let _ = a.def_at(off).map(|d| a.hover(d));
            }
        }
    }
}
