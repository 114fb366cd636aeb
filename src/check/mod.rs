//! Stage 2: names, types, units, models -> typed HIR.
//!
//! Input: the root source (and every module it `use`s, loaded through a [`Loader`] and
//! registered in the [`SourceMap`]); output: a [`hir::Hir`] when there are no errors, and every
//! diagnostic found, sorted. The checker never stops at the first error: a failed expression
//! becomes `None` (a poison value) and checking goes on with the next item.
//!
//! Passes, in order:
//! 1. load modules (stdlib sources are embedded, [`stdlib`]); parse each ([`crate::syntax`]);
//! 2. collect the global scope (models, sets, constants share one namespace; vehicles another);
//! 3. evaluate constants (cycles are reported), validate every model declaration once with its
//!    defaults ([`models`]: units, one equation per state, affine dynamics `f + G u + H w`);
//! 4. validate every set definition once ([`sets`]: a set lives in one model's state space);
//! 5. vehicles ([`vehicles`]): model instance, grid, entry/exit/windows, spec ([`formula`],
//!    including the LTL-fragment check), priority and `conflict(...)`;
//! 6. lints ([`lints`]) on the finished HIR.
//!
//! Every error is a fact, a [`CheckError`] ([`error`]); its words live in that module's
//! `IntoDiagnostic`, so the passes above decide what is wrong and never how to say it. The
//! W01xx lints word their own warnings ([`lints`]).

pub mod contract;
pub mod error;
pub mod expr;
pub mod formula;
pub mod hir;
pub mod lints;
pub mod models;
pub mod params;
pub mod sets;
pub mod stdlib;
pub mod units;
pub mod vehicles;

use crate::diagnostic::{Code, Diagnostic, Diagnostics};
use crate::model::{Dimension, GridSpec, Model};
use crate::source::{SourceId, SourceMap, Span};
use crate::syntax::{self, ast};
pub use error::{CheckError, suggest};
use expr::{Binding, Scope};
use hir::{Hir, ModelDef, ModelId, SetDef, SetId};
use indexmap::IndexMap;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Where `use "file.isl";` reads files from. The library does no I/O itself.
pub trait Loader {
    fn load(&self, path: &Path) -> std::io::Result<String>;
}

/// Reads modules from disk; paths are already joined to the including file's directory. Only
/// regular files within the source size limit are read ([`crate::fsread`]): a FIFO or
/// `/dev/zero` named by a `use` is an error, not a hang.
pub struct FsLoader;

impl Loader for FsLoader {
    fn load(&self, path: &Path) -> std::io::Result<String> {
        crate::fsread::read_source_text(path).map_err(|e| match e {
            crate::fsread::ReadError::Io { source, .. } => source,
            other => std::io::Error::new(std::io::ErrorKind::InvalidData, other.reason()),
        })
    }
}

/// A loader that finds nothing (for sources without file imports, e.g. tests).
pub struct NoLoader;

impl Loader for NoLoader {
    fn load(&self, path: &Path) -> std::io::Result<String> {
        Err(std::io::Error::new(std::io::ErrorKind::NotFound, format!("{} not available", path.display())))
    }
}

/// Check `root` and everything it uses. `Some(hir)` iff there are no errors. Stdlib modules are
/// registered in `map` under `<stdlib/...>`.
///
/// A file without vehicles (a library of models and sets) needs no horizon; its HIR has no
/// vehicles, no models and the placeholder time `horizon 0 s every 1 s`.
pub fn check_source(map: &mut SourceMap, root: SourceId, loader: &dyn Loader) -> (Option<Hir>, Diagnostics) {
    let (hir, diags, _) = check_source_parsed(map, root, loader);
    (hir, diags)
}

/// [`check_source`], and the syntax tree of every source that parsed (in source order), so a
/// caller that also walks the trees (the language server's index) parses nothing again.
pub fn check_source_parsed(
    map: &mut SourceMap,
    root: SourceId,
    loader: &dyn Loader,
) -> (Option<Hir>, Diagnostics, Vec<(SourceId, ast::File)>) {
    let mut diags = Diagnostics::new();
    let files = load_modules(map, root, loader, &mut diags);
    let map: &SourceMap = map;
    let mut cx = Cx::new(map, root, diags);
    let hir = cx.run(&files);
    let ok = !cx.diags.has_errors();
    let missing = std::mem::take(&mut cx.missing_std_models);
    let diags = if missing.is_empty() { cx.diags } else { without_missing_model_cascade(cx.diags, &missing) };
    (hir.filter(|_| ok), diags, files)
}

/// After a forgotten `use std::models::M;`, every set over M's states and every vehicle of M
/// fails too (27 errors for one missing line, the useful one 24th). Keep the first error
/// naming each such model, with the fix, and drop its consequences: unknown names that are M's
/// own names, "not a state of model (no model)", and the other "unknown model M" errors.
fn without_missing_model_cascade(diags: Diagnostics, missing: &BTreeSet<String>) -> Diagnostics {
    let mut own_names: BTreeSet<String> = BTreeSet::new();
    for m in missing {
        if let Some((_, text)) = stdlib::lookup(&["models", m]) {
            own_names.extend(
                text.split(|c: char| !(c.is_alphanumeric() || c == '_'))
                    .filter(|w| !w.is_empty())
                    .map(str::to_string),
            );
        }
    }
    let backticked = |msg: &str, prefix: &str| -> Option<String> {
        msg.strip_prefix(prefix).and_then(|r| r.split('`').next()).map(str::to_string)
    };
    let all = diags.sorted();
    let mut dropped = 0usize;
    let mut kept_model: BTreeSet<String> = BTreeSet::new();
    let mut out: Vec<Diagnostic> = Vec::new();
    for d in all {
        let consequence = d.code == Code::E0201
            && (d.message.ends_with("is not a state of model `(no model)`")
                || backticked(&d.message, "unknown name `").is_some_and(|n| own_names.contains(&n))
                || {
                    let model = backticked(&d.message, "unknown model `")
                        .or_else(|| backticked(&d.message, "grid for unknown model `"));
                    model.is_some_and(|m| missing.contains(&m) && !kept_model.insert(m))
                });
        if consequence {
            dropped += 1;
        } else {
            out.push(d);
        }
    }
    if dropped > 0
        && let Some(first) = out.iter_mut().find(|d| {
            d.code == Code::E0201
                && d.message.contains("unknown model `")
                && d.help.iter().any(|h| h.contains("use std::models::"))
        })
    {
        // The fix first.
        first.help.sort_by_key(|h| !h.contains("use std::models::"));
        first
            .notes
            .push(format!("{dropped} follow-on errors about this model's states and vehicles are not shown"));
    }
    let mut ds = Diagnostics::new();
    ds.extend(out);
    ds
}

/// Parse the root and, transitively, every module it uses.
fn load_modules(
    map: &mut SourceMap,
    root: SourceId,
    loader: &dyn Loader,
    diags: &mut Diagnostics,
) -> Vec<(SourceId, ast::File)> {
    let mut out = Vec::new();
    let mut queue = vec![root];
    let mut seen = BTreeSet::from([root]);
    while let Some(id) = queue.pop() {
        let (file, ds) = syntax::parse(map, id);
        diags.extend(ds);
        let Some(file) = file else { continue };
        for item in &file.items {
            let ast::Item::Use(u) = item else { continue };
            let target = match &u.target {
                ast::UseTarget::Module(path) => {
                    let segs: Vec<&str> = path.iter().map(|i| i.name.as_str()).collect();
                    let found = (segs.first() == Some(&"std")).then(|| stdlib::lookup(&segs[1..])).flatten();
                    match found {
                        Some((file, text)) => {
                            let name = stdlib::display_name(file);
                            Some(map.find(&name).unwrap_or_else(|| map.add(name, text, true)))
                        }
                        None => {
                            let written = segs.join("::");
                            let stdlib = stdlib::module_paths();
                            let suggestion = suggest(&written, stdlib.iter().map(String::as_str));
                            let std = segs.first() == Some(&"std");
                            diags.push(CheckError::ModuleNotFound {
                                span: u.target_span,
                                written,
                                stdlib,
                                suggestion,
                                std,
                            });
                            None
                        }
                    }
                }
                ast::UseTarget::File(rel) => {
                    let including = &map.get(id).name;
                    let path: PathBuf = if map.get(id).is_stdlib {
                        PathBuf::from(rel)
                    } else {
                        Path::new(including).parent().map_or_else(|| PathBuf::from(rel), |d| d.join(rel))
                    };
                    let name = path.to_string_lossy().into_owned();
                    if !rel.ends_with(".isl") {
                        // Never read (nor quote in a syntax error) a file that is not a module.
                        diags.push(CheckError::NotAnIslFile { span: u.target_span, rel: rel.clone() });
                        continue;
                    }
                    match map.find(&name) {
                        Some(s) => Some(s),
                        None => match loader.load(&path) {
                            Ok(text) => Some(map.add(name, text, false)),
                            Err(e) => {
                                diags.push(CheckError::ModuleUnreadable {
                                    span: u.target_span,
                                    rel: rel.clone(),
                                    reason: e.to_string(),
                                    looked_for: name,
                                });
                                None
                            }
                        },
                    }
                }
            };
            if let Some(t) = target
                && seen.insert(t)
            {
                queue.push(t);
            }
        }
        out.push((id, file));
    }
    out.sort_by_key(|(id, _)| *id);
    out
}

/// What a call binds its arguments to: a model (`bicycle5d(wheelbase = 0.32 m)`) or a
/// parameterised set (`heading(pi/2)`).
pub(crate) struct Callee<'d> {
    /// `"model"` or `"set"`.
    pub kind: &'static str,
    pub name: &'d str,
    pub decl_span: Span,
    pub params: &'d [ast::Param],
}

/// Match each argument of a call to a parameter index: positional arguments in order, named
/// ones by name. Unknown names (with did-you-mean), extra arguments and parameters given twice
/// are E0207 errors; such arguments are dropped and `ok` is false. One mechanism for models and
/// sets, so both get the same checks and wording.
pub(crate) fn match_args<'a>(
    callee: &Callee<'_>,
    args: &'a [ast::Arg],
    diags: &mut Diagnostics,
) -> (Vec<(usize, &'a ast::Arg)>, bool) {
    let n = callee.params.len();
    let mut taken = vec![false; n];
    let mut out = Vec::new();
    let mut ok = true;
    let mut positional = 0;
    for a in args {
        let idx = match &a.name {
            Some(name) => match callee.params.iter().position(|p| p.name.name == name.name) {
                Some(i) => i,
                None => {
                    let params: Vec<String> = callee.params.iter().map(|p| p.name.name.clone()).collect();
                    diags.push(CheckError::UnknownParameter {
                        callee_kind: callee.kind,
                        callee: callee.name.to_string(),
                        name: name.name.clone(),
                        span: name.span,
                        decl_span: callee.decl_span,
                        suggestion: suggest(&name.name, params.iter().map(String::as_str)),
                        params,
                    });
                    ok = false;
                    continue;
                }
            },
            None => {
                positional += 1;
                positional - 1
            }
        };
        if idx >= n {
            diags.push(CheckError::TooManyArguments {
                callee_kind: callee.kind,
                callee: callee.name.to_string(),
                takes: n,
                given: args.len(),
                span: a.span,
                decl_span: callee.decl_span,
            });
            ok = false;
            continue;
        }
        if std::mem::replace(&mut taken[idx], true) {
            diags.push(CheckError::ParameterTwice {
                param: callee.params[idx].name.name.clone(),
                span: a.span,
            });
            ok = false;
            continue;
        }
        out.push((idx, a));
    }
    (out, ok)
}

/// A concrete model (a declaration with every parameter bound) and its grid.
#[derive(Clone, Debug)]
pub struct Instance {
    pub decl: String,
    pub key: Vec<u64>,
    pub def: ModelDef,
}

/// A parameter-free set elaborated over one concrete model: (set, model, parameter bits).
pub type SetKey = (String, String, Vec<u64>);

/// The checker's state.
pub struct Cx<'a> {
    pub map: &'a SourceMap,
    pub root: SourceId,
    pub diags: Diagnostics,
    /// Spans of unknown units the parser reported (E0103): such quantities are poison, so
    /// neither a second E0103 nor a dimension error is reported on them.
    pub bad_units: BTreeSet<Span>,
    /// Models used but not declared that the standard library has (a forgotten `use`): their
    /// follow-on errors are dropped by [`check_source`], leaving one error with the fix.
    pub missing_std_models: BTreeSet<String>,
    pub models: IndexMap<String, &'a ast::ModelDecl>,
    pub sets: IndexMap<String, &'a ast::SetDecl>,
    pub const_decls: IndexMap<String, &'a ast::ConstDecl>,
    /// Evaluated constants (`None` after an error).
    pub consts: IndexMap<String, Option<(f64, Dimension)>>,
    pub grids: IndexMap<String, &'a ast::GridDecl>,
    pub vehicles: Vec<&'a ast::VehicleDecl>,
    pub horizons: Vec<&'a ast::HorizonDecl>,
    pub priorities: Vec<&'a ast::PriorityDecl>,
    pub clearances: Vec<&'a ast::ClearanceDecl>,
    /// Each model declaration built with its defaults (`None` when it has errors).
    pub decl_models: BTreeMap<String, Option<Model>>,
    pub grid_cache: BTreeMap<String, Option<(GridSpec, Span)>>,
    pub instances: Vec<Instance>,
    /// [`Cx::instances`] by (declaration, parameter bits): one lookup per vehicle, not a scan.
    pub instance_index: std::collections::HashMap<(String, Vec<u64>), u32>,
    pub hir_sets: Vec<SetDef>,
    /// [`Cx::hir_sets`] by (name, model).
    pub hir_set_index: std::collections::HashMap<(String, ModelId), u32>,
    /// Named sets used by a vehicle (directly or through other sets).
    pub used_sets: BTreeSet<String>,
    /// Global constants read by an expression other than a constant's definition (a model
    /// argument, a grid, a set, a vehicle); see [`Cx::const_deps`].
    pub used_consts: BTreeSet<String>,
    /// Per constant: the constants its definition reads (used when it is, for W0202).
    pub const_deps: BTreeMap<String, Vec<String>>,
    /// Elaborated parameter-free sets per (set, model, parameter bits), with the sets they use
    /// transitively; only successes are cached (errors are re-derived and reported once).
    pub set_cache: std::collections::HashMap<SetKey, (crate::model::SetExpr, Vec<String>)>,
    /// Every named set expanded so far, in order (to record a cached set's dependencies).
    pub visit_log: Vec<String>,
    /// [`Cx::home_models`] per set.
    pub home_cache: BTreeMap<String, Option<Vec<String>>>,
    /// Sets that name states of two models (E0208 at their definition): uses report nothing more.
    pub mixed_sets: BTreeSet<String>,
    /// Checked parameter bounds by the parameter's span (`None` after an error in a bound).
    pub param_bound_cache: std::collections::HashMap<Span, Option<Vec<params::CheckedBound>>>,
}

impl<'a> Cx<'a> {
    fn new(map: &'a SourceMap, root: SourceId, diags: Diagnostics) -> Cx<'a> {
        let bad_units = diags
            .iter()
            .filter(|d| d.code == Code::E0103)
            .filter_map(|d| d.primary.as_ref().map(|p| p.span))
            .collect();
        Cx {
            map,
            root,
            bad_units,
            missing_std_models: BTreeSet::new(),
            diags,
            models: IndexMap::new(),
            sets: IndexMap::new(),
            const_decls: IndexMap::new(),
            consts: IndexMap::new(),
            grids: IndexMap::new(),
            vehicles: Vec::new(),
            horizons: Vec::new(),
            priorities: Vec::new(),
            clearances: Vec::new(),
            decl_models: BTreeMap::new(),
            grid_cache: BTreeMap::new(),
            instances: Vec::new(),
            instance_index: std::collections::HashMap::new(),
            hir_sets: Vec::new(),
            hir_set_index: std::collections::HashMap::new(),
            used_sets: BTreeSet::new(),
            used_consts: BTreeSet::new(),
            const_deps: BTreeMap::new(),
            set_cache: std::collections::HashMap::new(),
            visit_log: Vec::new(),
            home_cache: BTreeMap::new(),
            mixed_sets: BTreeSet::new(),
            param_bound_cache: std::collections::HashMap::new(),
        }
    }

    /// The source text under a span, without comments and with runs of whitespace collapsed
    /// (for set names: a comment is not part of a name, and `islc fmt` may move it).
    pub fn text(&self, span: Span) -> String {
        let t = self.map.get(span.source).text.get(span.range()).unwrap_or("");
        let mut kept = String::with_capacity(t.len());
        let mut at = 0;
        for c in crate::syntax::comments::scan(t) {
            kept.push_str(&t[at..c.start]);
            kept.push(' ');
            at = c.end;
        }
        kept.push_str(&t[at.min(t.len())..]);
        kept.split_whitespace().collect::<Vec<_>>().join(" ")
    }

    /// The display name of a set written at `span`: its text without enclosing parentheses.
    pub fn set_name(&self, span: Span) -> String {
        let mut t = self.text(span);
        while t.starts_with('(') && t.ends_with(')') {
            let inner = &t[1..t.len() - 1];
            // Only strip when the parentheses enclose everything: `(a) or (b)` keeps them.
            let mut depth = 0i32;
            let balanced = inner.chars().all(|c| {
                match c {
                    '(' => depth += 1,
                    ')' => depth -= 1,
                    _ => {}
                }
                depth >= 0
            });
            if !balanced || depth != 0 {
                break;
            }
            t = inner.trim().to_string();
        }
        t
    }

    /// The first line of a declaration, up to its `{` (for labels on multi-line items).
    pub fn head(&self, span: Span) -> Span {
        let t = self.map.get(span.source).text.get(span.range()).unwrap_or("");
        let cut = t.find(['{', '\n']).unwrap_or(t.len());
        let len = t[..cut].trim_end().len().max(1).min(t.len());
        Span { end: span.start + len as u32, ..span }
    }

    pub fn is_set_name(&self, name: &str) -> bool {
        self.sets.contains_key(name)
    }

    fn run(&mut self, files: &'a [(SourceId, ast::File)]) -> Option<Hir> {
        self.collect(files);
        self.eval_consts();
        let names: Vec<String> = self.models.keys().cloned().collect();
        for name in &names {
            let decl = self.models[name];
            let m = self.validate_model(decl);
            self.decl_models.insert(name.clone(), m);
        }
        for name in self.grids.keys().cloned().collect::<Vec<_>>() {
            let g = self.grids[&name];
            if !self.models.contains_key(&name) {
                let in_stdlib = stdlib::lookup(&["models", &name]).is_some();
                if in_stdlib {
                    self.missing_std_models.insert(name.clone());
                }
                let suggestion = suggest(&name, self.models.keys().map(String::as_str));
                self.diags.push(CheckError::UnknownModel {
                    name,
                    span: g.model.span,
                    suggestion,
                    in_stdlib,
                    grid: true,
                });
            } else {
                self.grid_of(&name);
            }
        }
        self.check_set_definitions();
        let hir = self.vehicles_and_priority();
        if let Some(h) = &hir {
            self.lints(h);
            let errors = contract::contract_errors(h, &|s| self.head(s));
            self.diags.extend(errors);
        }
        self.unused_sets();
        self.unused_consts();
        hir
    }

    fn collect(&mut self, files: &'a [(SourceId, ast::File)]) {
        let mut first: BTreeMap<String, Span> = BTreeMap::new();
        let mut vfirst: BTreeMap<String, Span> = BTreeMap::new();
        for (id, file) in files {
            let is_root = *id == self.root;
            for item in &file.items {
                let name = match item {
                    ast::Item::Model(m) => Some(&m.name),
                    ast::Item::Set(s) => Some(&s.name),
                    ast::Item::Const(c) => Some(&c.name),
                    _ => None,
                };
                if let Some(n) = name {
                    if let Some(prev) = first.get(&n.name) {
                        self.diags.push(CheckError::DefinedTwice {
                            name: n.name.clone(),
                            span: n.span,
                            first: *prev,
                        });
                        continue;
                    }
                    first.insert(n.name.clone(), n.span);
                }
                match item {
                    ast::Item::Use(_) => {}
                    ast::Item::Model(m) => {
                        self.models.insert(m.name.name.clone(), m);
                    }
                    ast::Item::Set(s) => {
                        self.sets.insert(s.name.name.clone(), s);
                    }
                    ast::Item::Const(c) => {
                        self.const_decls.insert(c.name.name.clone(), c);
                    }
                    ast::Item::Grid(g) => {
                        if let Some(prev) = self.grids.get(&g.model.name) {
                            self.diags.push(CheckError::GridTwice {
                                model: g.model.name.clone(),
                                span: g.model.span,
                                first: prev.model.span,
                            });
                        } else {
                            self.grids.insert(g.model.name.clone(), g);
                        }
                    }
                    _ if !is_root => self.diags.push(CheckError::NotImportable { span: item.span() }),
                    ast::Item::Vehicle(v) => {
                        if let Some(prev) = vfirst.get(&v.name.name) {
                            self.diags.push(CheckError::VehicleTwice {
                                name: v.name.name.clone(),
                                span: v.name.span,
                                first: *prev,
                            });
                            continue;
                        }
                        vfirst.insert(v.name.name.clone(), v.name.span);
                        self.vehicles.push(v);
                    }
                    ast::Item::Horizon(h) => self.horizons.push(h),
                    ast::Item::Priority(p) => self.priorities.push(p),
                    ast::Item::Clearance(c) => self.clearances.push(c),
                }
            }
        }
        for (what, spans) in [
            ("horizon", self.horizons.iter().map(|h| h.span).collect::<Vec<_>>()),
            ("priority", self.priorities.iter().map(|h| h.span).collect()),
            ("clearance", self.clearances.iter().map(|h| h.span).collect()),
        ] {
            for s in spans.iter().skip(1) {
                self.diags.push(CheckError::DeclaredTwice { what, span: *s, first: spans[0] });
            }
        }
    }

    /// A scope with no local names: only the global constants (which every scope sees, after
    /// its own names; see [`Cx::term`]).
    pub fn const_scope(&self, context: &'static str) -> Scope {
        Scope::new(context)
    }

    /// A global constant as a binding (`Poison` when its definition had an error).
    pub fn const_binding(&self, name: &str) -> Option<Binding> {
        self.consts.get(name).map(|v| match v {
            Some((x, d)) => Binding::Value(*x, *d),
            None => Binding::Poison,
        })
    }

    fn eval_consts(&mut self) {
        let names: Vec<String> = self.const_decls.keys().cloned().collect();
        for n in names {
            let mut stack = Vec::new();
            self.eval_const(&n, &mut stack);
        }
    }

    fn eval_const(&mut self, name: &str, stack: &mut Vec<String>) -> Option<(f64, Dimension)> {
        if let Some(v) = self.consts.get(name) {
            return *v;
        }
        let decl = *self.const_decls.get(name)?;
        if stack.len() >= sets::MAX_DEPTH {
            self.diags.push(CheckError::ConstantsTooDeep { span: decl.name.span, depth: sets::MAX_DEPTH });
            self.consts.insert(name.to_string(), None);
            return None;
        }
        if stack.iter().any(|s| s == name) {
            self.diags.push(CheckError::ConstantCycle {
                name: name.to_string(),
                span: decl.name.span,
                cycle: stack.join(" -> "),
            });
            self.consts.insert(name.to_string(), None);
            return None;
        }
        stack.push(name.to_string());
        let mut refs = Vec::new();
        names_in_expr(&decl.value, &mut refs);
        let mut deps = Vec::new();
        for r in refs {
            if self.const_decls.contains_key(&r.name) {
                deps.push(r.name.clone());
                self.eval_const(&r.name, stack);
            }
        }
        stack.pop();
        self.const_deps.insert(name.to_string(), deps);
        // A constant read by another constant's definition is used only when that one is.
        let used = std::mem::take(&mut self.used_consts);
        let scope = self.const_scope("a constant");
        let v = self.term(&decl.value, &scope).and_then(|t| {
            let c = t.constant();
            c.map(|c| (c, t.dim))
        });
        self.used_consts = used;
        self.consts.insert(name.to_string(), v);
        v
    }

    /// Register a set of the HIR (deduplicated by name and model).
    pub fn register_set(
        &mut self,
        name: String,
        model: ModelId,
        expr: crate::model::SetExpr,
        span: Span,
    ) -> SetId {
        if let Some(&i) = self.hir_set_index.get(&(name.clone(), model)) {
            return SetId(i);
        }
        self.hir_set_index.insert((name.clone(), model), self.hir_sets.len() as u32);
        self.hir_sets.push(SetDef { name, model, expr, span });
        SetId(self.hir_sets.len() as u32 - 1)
    }
}

/// Every name an expression reads (not function names).
pub fn names_in_expr<'e>(e: &'e ast::Expr, out: &mut Vec<&'e ast::Ident>) {
    match &e.kind {
        ast::ExprKind::Quantity { .. } => {}
        ast::ExprKind::Name(i) => out.push(i),
        ast::ExprKind::Call { args, .. } => args.iter().for_each(|a| names_in_expr(a, out)),
        ast::ExprKind::Neg(a) | ast::ExprKind::WithUnit(a, _) => names_in_expr(a, out),
        ast::ExprKind::Binary(_, a, b) => {
            names_in_expr(a, out);
            names_in_expr(b, out)
        }
    }
}

#[cfg(test)]
mod tests;
