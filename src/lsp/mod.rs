//! `islc lsp`: a Language Server Protocol server over stdio (`lsp-server` + `lsp-types`).
//!
//! Capabilities: incremental text sync (ranged changes in UTF-16 columns, or whole texts) with
//! diagnostics published on open, change and save (the checker's codes and messages; ranges in
//! UTF-16 columns as LSP counts them). A diagnostic in a file the document loads is published to
//! that file at its real range (unless the file is open itself, when its own analysis speaks for
//! it) and shown in the document at the `use` that loads it ([`loads`]); hover (kind,
//! owning model, dimension and unit, declaration text, where it is defined); go to definition,
//! also into the standard library; document symbols (models with their parameters, states,
//! inputs and disturbances, sets, constants, vehicles); completion of keywords and of every
//! name declared in the document or in what it loads; whole-document formatting via
//! [`crate::fmt`] (a file with syntax errors is left untouched).
//!
//! Stdlib sources have no file on disk: on a definition request into `<stdlib/...>`, the
//! module is written (once, atomically) to `$TMPDIR/islc-stdlib-<version>/...` and a `file:`
//! URI of that copy is returned. The copy is read-only by convention; editing it changes nothing.
//!
//! Every request is answered from the analysis of the last text received; the analysis is
//! total (see [`analysis`]), so a half-typed file never takes the server down.

pub mod analysis;
pub mod context;
pub mod loads;
pub mod transport;
pub mod uri;

use crate::check::FsLoader;
use crate::diagnostic::{Diagnostic, Severity, render};
use crate::source::{SourceMap, Span};
use analysis::{Analysis, DefKind, KEYWORDS, offset_of};
use lsp_server::{Connection, Message, Notification, Request, Response};
use lsp_types as lt;
use serde_json::{Value, json};
use std::collections::{BTreeMap, BTreeSet};

/// Run the server on stdin/stdout; the process exit code.
pub fn run() -> i32 {
    // Not `Connection::stdio()`: its reader ends the session at the first malformed frame.
    let (conn, io) = transport::stdio();
    let code = match serve(&conn) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("islc lsp: {e}");
            1
        }
    };
    drop(conn);
    if let Err(e) = io.join() {
        eprintln!("islc lsp: {e}");
    }
    code
}

fn capabilities() -> lt::ServerCapabilities {
    lt::ServerCapabilities {
        text_document_sync: Some(lt::TextDocumentSyncCapability::Options(lt::TextDocumentSyncOptions {
            open_close: Some(true),
            change: Some(lt::TextDocumentSyncKind::INCREMENTAL),
            save: Some(lt::TextDocumentSyncSaveOptions::Supported(true)),
            ..Default::default()
        })),
        hover_provider: Some(lt::HoverProviderCapability::Simple(true)),
        definition_provider: Some(lt::OneOf::Left(true)),
        document_symbol_provider: Some(lt::OneOf::Left(true)),
        document_formatting_provider: Some(lt::OneOf::Left(true)),
        completion_provider: Some(lt::CompletionOptions::default()),
        position_encoding: Some(lt::PositionEncodingKind::UTF16),
        ..Default::default()
    }
}

struct Server<'c> {
    conn: &'c Connection,
    /// Open documents by URI: the analysis of their last text.
    docs: BTreeMap<String, Analysis>,
    /// For each open document, the other files' URIs it published diagnostics to (cleared when
    /// they have none any more or the document closes).
    published: BTreeMap<String, BTreeSet<String>>,
}

/// The message loop on any connection (stdio in [`run`]; `Connection::memory()` in tests and
/// the fuzz target): the initialize handshake, then every request answered and every
/// notification handled until `shutdown` and `exit`.
pub fn serve(conn: &Connection) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    conn.initialize(serde_json::to_value(capabilities())?)?;
    let mut s = Server { conn, docs: BTreeMap::new(), published: BTreeMap::new() };
    for msg in &conn.receiver {
        match msg {
            Message::Request(req) => {
                if conn.handle_shutdown(&req)? {
                    return Ok(());
                }
                let resp = s.request(&req);
                conn.sender.send(Message::Response(resp))?;
            }
            // `exit` before `shutdown`: the protocol asks for exit code 1.
            Message::Notification(n) if n.method == "exit" => return Err("exit without shutdown".into()),
            Message::Notification(n) => s.notification(&n)?,
            Message::Response(_) => {}
        }
    }
    Ok(())
}

fn param<T: serde::de::DeserializeOwned>(v: &Value) -> Option<T> {
    serde_json::from_value(v.clone()).ok()
}

/// The LSP range of a span in its source.
fn range(map: &SourceMap, span: Span) -> lt::Range {
    let src = map.get(span.source);
    let (l0, c0) = src.line_col_utf16(span.start as usize);
    let (l1, c1) = src.line_col_utf16(span.end as usize);
    lt::Range::new(lt::Position::new(l0 as u32, c0 as u32), lt::Position::new(l1 as u32, c1 as u32))
}

impl Server<'_> {
    fn notification(&mut self, n: &Notification) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let (uri, text) = match n.method.as_str() {
            "textDocument/didOpen" => match param::<lt::DidOpenTextDocumentParams>(&n.params) {
                Some(p) => (p.text_document.uri.as_str().to_string(), p.text_document.text),
                None => return Ok(()),
            },
            "textDocument/didChange" => match param::<lt::DidChangeTextDocumentParams>(&n.params) {
                // Changes apply in order, each to the text the previous one left.
                Some(p) => {
                    let uri = p.text_document.uri.as_str().to_string();
                    let Some(mut text) = self.docs.get(&uri).map(|a| a.text().to_string()) else {
                        return Ok(());
                    };
                    for c in &p.content_changes {
                        text = loads::apply_change(&text, c);
                    }
                    (uri, text)
                }
                None => return Ok(()),
            },
            "textDocument/didSave" => match param::<lt::DidSaveTextDocumentParams>(&n.params) {
                Some(p) => {
                    let uri = p.text_document.uri.as_str().to_string();
                    let text = match (p.text, self.docs.get(&uri)) {
                        (Some(t), _) => t,
                        (None, Some(a)) => a.text().to_string(),
                        (None, None) => return Ok(()),
                    };
                    (uri, text)
                }
                None => return Ok(()),
            },
            "textDocument/didClose" => {
                if let Some(p) = param::<lt::DidCloseTextDocumentParams>(&n.params) {
                    let uri = p.text_document.uri.as_str().to_string();
                    self.docs.remove(&uri);
                    self.publish(&uri, Vec::new())?;
                    for other in self.published.remove(&uri).unwrap_or_default() {
                        self.publish(&other, Vec::new())?;
                    }
                }
                return Ok(());
            }
            _ => return Ok(()),
        };
        let name = uri::to_path(&uri).map_or_else(|| uri.clone(), |p| p.display().to_string());
        let a = Analysis::new(&name, &text, &FsLoader);
        // The same per-file cap as the command line (an editor gains nothing from thousands),
        // and the same closing note on how many were left out.
        let (shown, omitted) = render::cap(&a.diagnostics);
        let mut diags: Vec<Value> = shown.iter().map(|d| lsp_diagnostic(&a, &uri, &a.sites, d)).collect();
        if omitted > 0 {
            let first_left_out = lsp_diagnostic(&a, &uri, &a.sites, &a.diagnostics[shown.len()]);
            diags.push(omitted_note(&name, omitted, &first_left_out["range"]));
        }
        // Diagnostics of loaded files (not stdlib modules), at their real ranges, to those
        // files: each file's diagnostics in order, capped as the document's are. The URI is
        // worked out once per source, not once per diagnostic.
        let mut others: BTreeMap<String, OtherFile> = BTreeMap::new();
        let mut uris: BTreeMap<crate::source::SourceId, Option<String>> = BTreeMap::new();
        for d in &a.diagnostics {
            let Some(p) = &d.primary else { continue };
            if p.span.source == a.root || a.map.get(p.span.source).is_stdlib {
                continue;
            }
            let u = uris.entry(p.span.source).or_insert_with(|| {
                location_uri(&a.map, p.span, &uri).filter(|u| *u != uri && !self.docs.contains_key(u))
            });
            let Some(u) = u else { continue };
            let f = others.entry(u.clone()).or_insert_with(|| OtherFile {
                name: a.map.get(p.span.source).name.clone(),
                shown: Vec::new(),
                omitted: 0,
                first_omitted: Value::Null,
            });
            if f.shown.len() < render::MAX_PER_FILE {
                f.shown.push(lsp_diagnostic_in(&a, &uri, d));
            } else {
                if f.omitted == 0 {
                    f.first_omitted = json!(range(&a.map, p.span));
                }
                f.omitted += 1;
            }
        }
        let others: BTreeMap<String, Vec<Value>> = others
            .into_iter()
            .map(|(u, mut f)| {
                if f.omitted > 0 {
                    f.shown.push(omitted_note(&f.name, f.omitted, &f.first_omitted));
                }
                (u, f.shown)
            })
            .collect();
        self.docs.insert(uri.clone(), a);
        self.publish(&uri, diags)?;
        let before = self.published.remove(&uri).unwrap_or_default();
        for stale in before.iter().filter(|u| !others.contains_key(*u)) {
            self.publish(stale, Vec::new())?;
        }
        let now: BTreeSet<String> = others.keys().cloned().collect();
        for (u, ds) in others {
            self.publish(&u, ds)?;
        }
        if !now.is_empty() {
            self.published.insert(uri, now);
        }
        Ok(())
    }

    fn publish(
        &self,
        uri: &str,
        diagnostics: Vec<Value>,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        let params = json!({"uri": uri, "diagnostics": diagnostics});
        let n = Notification::new("textDocument/publishDiagnostics".to_string(), params);
        self.conn.sender.send(Message::Notification(n))?;
        Ok(())
    }

    fn request(&self, req: &Request) -> Response {
        let doc_uri = req.params.pointer("/textDocument/uri").and_then(Value::as_str).unwrap_or("");
        let Some(a) = self.docs.get(doc_uri) else {
            let known = [
                "textDocument/hover",
                "textDocument/definition",
                "textDocument/documentSymbol",
                "textDocument/completion",
                "textDocument/formatting",
            ];
            if known.contains(&req.method.as_str()) {
                return Response::new_ok(req.id.clone(), Value::Null);
            }
            return Response::new_err(
                req.id.clone(),
                lsp_server::ErrorCode::MethodNotFound as i32,
                format!("unsupported request `{}`", req.method),
            );
        };
        let pos = param::<lt::Position>(req.params.get("position").unwrap_or(&Value::Null))
            .map(|p| offset_of(a.text(), p.line, p.character));
        let result = match req.method.as_str() {
            "textDocument/hover" => pos.and_then(|o| a.def_at(o).map(|d| (o, d))).map(|(o, d)| {
                let r = a.use_at(o).map(|u| range(&a.map, u.ident.span));
                json!({"contents": {"kind": "markdown", "value": a.hover(d)}, "range": r})
            }),
            "textDocument/definition" => pos.and_then(|o| a.def_at(o)).and_then(|d| {
                let uri = location_uri(&a.map, d.span, doc_uri)?;
                Some(json!({"uri": uri, "range": range(&a.map, d.span)}))
            }),
            "textDocument/documentSymbol" => Some(symbols(a)),
            "textDocument/completion" => Some(completion(a, pos)),
            "textDocument/formatting" => {
                let opts = crate::fmt::Options::default();
                match crate::fmt::format_source(&a.map, a.root, &opts) {
                    Ok(text) if text != a.text() => {
                        let end = a.map.get(a.root).line_col_utf16(a.text().len());
                        Some(json!([{
                            "range": {"start": {"line": 0, "character": 0},
                                      "end": {"line": end.0, "character": end.1}},
                            "newText": text,
                        }]))
                    }
                    Ok(_) => Some(json!([])),
                    Err(_) => None, // syntax errors: nothing to do, the diagnostics say why
                }
            }
            other => {
                return Response::new_err(
                    req.id.clone(),
                    lsp_server::ErrorCode::MethodNotFound as i32,
                    format!("unsupported request `{other}`"),
                );
            }
        };
        Response::new_ok(req.id.clone(), result.unwrap_or(Value::Null))
    }
}

/// What a document publishes to one file it loads.
struct OtherFile {
    /// The file's name in diagnostics.
    name: String,
    /// The first [`render::MAX_PER_FILE`] diagnostics.
    shown: Vec<Value>,
    omitted: usize,
    /// The range of the first diagnostic left out.
    first_omitted: Value,
}

/// The diagnostic published after the first [`render::MAX_PER_FILE`] of a file: the command
/// line's closing note ([`render::omitted_note`]), as information at `range` (where the first
/// one left out is).
fn omitted_note(file: &str, omitted: usize, range: &Value) -> Value {
    json!({
        "range": range,
        "severity": 3,
        "source": "islc",
        "message": render::omitted_note(file, omitted),
    })
}

/// The URI of a source: the document itself, a file it loads, or a materialized stdlib copy.
fn location_uri(map: &SourceMap, span: Span, doc_uri: &str) -> Option<String> {
    let src = map.get(span.source);
    if span.source.0 == 0 {
        return Some(doc_uri.to_string());
    }
    if src.is_stdlib {
        let path = uri::materialize_stdlib(&src.name, &src.text).ok()?;
        return Some(uri::from_path(&path));
    }
    let p = std::path::Path::new(&src.name);
    let abs = if p.is_absolute() { p.to_path_buf() } else { std::env::current_dir().ok()?.join(p) };
    Some(uri::from_path(&abs))
}

/// A diagnostic as published for the document `uri`. One whose place is in another source (a
/// loaded file, the stdlib) is shown at the `use` that loads that source (`sites`), naming
/// where it is, with the real place as related information.
fn lsp_diagnostic(
    a: &Analysis,
    uri: &str,
    sites: &BTreeMap<crate::source::SourceId, Span>,
    d: &Diagnostic,
) -> Value {
    let mut v = lsp_diagnostic_in(a, uri, d);
    if let Some(p) = &d.primary
        && p.span.source != a.root
    {
        let src = a.map.get(p.span.source);
        let (line, col) = src.line_col(p.span.start as usize);
        let at = sites.get(&p.span.source).map_or_else(lt::Range::default, |s| range(&a.map, *s));
        v["range"] = json!(at);
        if let Some(m) = v["message"].as_str() {
            let (head, rest) = m.split_once('\n').map_or((m, ""), |(h, r)| (h, r));
            let sep = if rest.is_empty() { "" } else { "\n" };
            v["message"] = json!(format!("{head} (in {}:{line}:{col}){sep}{rest}", src.name));
        }
        if let (Some(u), Some(rel)) =
            (location_uri(&a.map, p.span, uri), v["relatedInformation"].as_array_mut())
        {
            let msg = if p.message.is_empty() { d.message.clone() } else { p.message.clone() };
            rel.insert(0, json!({"location": {"uri": u, "range": range(&a.map, p.span)}, "message": msg}));
        }
    }
    v
}

/// A diagnostic at its own place (in whichever source that is); related places are resolved
/// against the document `uri`.
fn lsp_diagnostic_in(a: &Analysis, uri: &str, d: &Diagnostic) -> Value {
    let severity = match d.severity {
        Severity::Error => 1,
        Severity::Warning => 2,
    };
    let mut message = d.message.clone();
    let r = match &d.primary {
        Some(p) => range(&a.map, p.span),
        None => lt::Range::default(),
    };
    if let Some(p) = &d.primary
        && !p.message.is_empty()
    {
        message.push_str(&format!("\n{}", p.message));
    }
    for n in &d.notes {
        message.push_str(&format!("\nnote: {n}"));
    }
    for h in &d.help {
        message.push_str(&format!("\nhelp: {h}"));
    }
    let related: Vec<Value> = d
        .secondary
        .iter()
        .filter_map(|l| {
            let u = location_uri(&a.map, l.span, uri)?;
            Some(json!({"location": {"uri": u, "range": range(&a.map, l.span)}, "message": l.message}))
        })
        .collect();
    json!({
        "range": r,
        "severity": severity,
        "code": d.code.as_str(),
        "source": "islc",
        "message": message,
        "relatedInformation": related,
    })
}

fn symbol_kind(k: DefKind) -> u32 {
    // LSP SymbolKind numbers.
    match k {
        DefKind::Model => 5,                          // Class
        DefKind::ModelParam | DefKind::SetParam => 7, // Property
        DefKind::State => 8,                          // Field
        DefKind::Input | DefKind::Disturbance => 13,  // Variable
        DefKind::Set => 12,                           // Function
        DefKind::Const => 14,                         // Constant
        DefKind::Vehicle => 23,                       // Struct
        DefKind::Module => 2,                         // Module
    }
}

/// Models (with their parameters and variables), sets, constants and vehicles of the document.
fn symbols(a: &Analysis) -> Value {
    let root_defs: Vec<_> = a.defs.iter().filter(|d| d.span.source == a.root).collect();
    let sym = |d: &analysis::Def, children: Vec<Value>| {
        json!({
            "name": d.name,
            "detail": d.kind.word(),
            "kind": symbol_kind(d.kind),
            "range": range(&a.map, d.decl),
            "selectionRange": range(&a.map, d.span),
            "children": children,
        })
    };
    let mut out = Vec::new();
    for d in &root_defs {
        match d.kind {
            DefKind::Model | DefKind::Set => {
                let kids = root_defs
                    .iter()
                    .filter(|c| c.owner.as_deref() == Some(d.name.as_str()) && c.kind != DefKind::Vehicle)
                    .filter(|c| (d.kind == DefKind::Set) == (c.kind == DefKind::SetParam))
                    .filter(|c| d.decl.start <= c.decl.start && c.decl.end <= d.decl.end)
                    .map(|c| sym(c, Vec::new()))
                    .collect();
                out.push(sym(d, kids));
            }
            DefKind::Const | DefKind::Vehicle => out.push(sym(d, Vec::new())),
            _ => {}
        }
    }
    Value::Array(out)
}

/// Completion items at byte `offset` (of the root document): the names that can appear there
/// (by [`context::context_at`]: a vehicle's spec offers sets, vehicles and its model's states
/// and parameters; a set's body its parameters, sets and states; a model its own names; a
/// `priority` vehicles; between declarations only declaration keywords), then keywords. Names
/// sort before keywords. Without a position, every name.
fn completion(a: &Analysis, offset: Option<usize>) -> Value {
    use context::Context;
    let ctx = offset.map(|o| context::context_at(a.text(), o));
    let owned = |d: &analysis::Def, m: &Option<String>| m.is_none() || d.owner == *m;
    let wanted = |d: &analysis::Def| -> bool {
        use DefKind as K;
        let Some(ctx) = &ctx else { return true };
        match ctx {
            Context::TopLevel | Context::Use => false,
            Context::Model(m) => {
                d.kind == K::Const
                    || (matches!(d.kind, K::ModelParam | K::State | K::Input | K::Disturbance) && owned(d, m))
            }
            Context::Set(s) => {
                matches!(d.kind, K::Set | K::Const | K::State)
                    || (d.kind == K::SetParam && s.is_some() && d.owner == *s)
            }
            Context::Vehicle(m) => {
                matches!(d.kind, K::Set | K::Const | K::Vehicle | K::Model)
                    || (matches!(d.kind, K::State | K::ModelParam) && owned(d, m))
            }
            Context::Grid(None) => d.kind == K::Model,
            Context::Grid(m) => d.kind == K::Const || (d.kind == K::State && owned(d, m)),
            Context::Priority => d.kind == K::Vehicle,
            Context::Expr => d.kind == K::Const,
        }
    };
    let top = matches!(ctx, Some(Context::TopLevel));
    let mut items: BTreeMap<String, Value> = BTreeMap::new();
    for d in a.defs.iter().filter(|d| d.kind != DefKind::Module && wanted(d)) {
        let kind = match d.kind {
            DefKind::Model => 7,
            DefKind::Vehicle => 22,
            DefKind::Set => 3,
            DefKind::Const => 21,
            _ => 6,
        };
        let detail = match &d.owner {
            Some(o) => format!("{} of {o}", d.kind.word()),
            None => d.kind.word().to_string(),
        };
        items.entry(d.name.clone()).or_insert_with(
            || json!({"label": d.name, "kind": kind, "detail": detail, "sortText": format!("0{}", d.name)}),
        );
    }
    let keywords = KEYWORDS.iter().filter(|k| !top || context::TOP_KEYWORDS.contains(k));
    for k in keywords {
        items.entry(k.to_string()).or_insert_with(
            || json!({"label": k, "kind": 14, "detail": "keyword", "sortText": format!("1{k}")}),
        );
    }
    json!({"isIncomplete": false, "items": items.into_values().collect::<Vec<_>>()})
}
