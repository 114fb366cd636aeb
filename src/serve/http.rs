//! The HTTP + JSON API (tiny_http). A small pool of handler threads parses requests and answers
//! the read-only endpoints from a view the admission worker publishes; `POST /requests` and
//! `DELETE /reservations/{id}` go through one FIFO queue to the single admission worker, so
//! requests are decided one at a time in the order they arrived in the queue.
//!
//! | endpoint | answer |
//! |---|---|
//! | `GET /health` | `{"status": "loading"\|"ready", "progress": {"done", "total", "current"}, ...}` |
//! | `GET /routes` | the routes and the sampling |
//! | `POST /requests` | `{"route", "earliest_departure", "id"?}` → an [`Answer`] |
//! | `GET /reservations` | the active reservations |
//! | `DELETE /reservations/{id}` | the cancelled reservation |
//! | `GET /metrics` | Prometheus text format |
//!
//! Errors are `{"error": {"code", "message"}}` with a 4xx or 5xx status. A handler or admission
//! that panics answers 500 `internal`; the server goes on.

use super::engine::{
    Admission, Answer, ApiError, Frame, Manager, Request, ReservationView, RouteInfo, Store,
};
use super::metrics::Metrics;
use serde_json::{Value, json};
use std::io::Read;
use std::net::SocketAddr;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, RwLock};
use std::thread::JoinHandle;

/// Largest request body accepted (bytes).
pub const BODY_LIMIT: usize = 64 * 1024;

/// Most bytes of an oversized body read before answering 413.
const DRAIN_LIMIT: u64 = 1 << 20;

/// What `/health` says.
#[derive(Clone, Debug)]
pub enum Phase {
    Loading { done: usize, total: usize, current: String },
    Ready,
}

enum Job {
    Request(Request, mpsc::Sender<Result<Answer, ApiError>>),
    Cancel(String, mpsc::Sender<Result<ReservationView, ApiError>>),
}

#[derive(Default)]
struct View {
    routes: Vec<RouteInfo>,
    frame: Option<Frame>,
    reservations: Vec<ReservationView>,
    latest: Option<f64>,
    answered: u64,
    scenario: String,
}

/// State shared by the handler threads and the worker.
pub struct Shared {
    phase: RwLock<Phase>,
    queue: Mutex<Option<mpsc::Sender<Job>>>,
    view: RwLock<View>,
    pub metrics: Metrics,
}

impl Shared {
    pub fn set_progress(&self, done: usize, total: usize, current: &str) {
        if let Ok(mut p) = self.phase.write() {
            *p = Phase::Loading { done, total, current: current.to_string() };
        }
    }

    /// The routes, the sampling and the scenario key (clients check they replay the same).
    pub fn set_routes(&self, routes: Vec<RouteInfo>, frame: Frame, scenario: String) {
        if let Ok(mut v) = self.view.write() {
            v.routes = routes;
            v.frame = Some(frame);
            v.scenario = scenario;
        }
    }
}

/// A listening server.
pub struct Server {
    http: Arc<tiny_http::Server>,
    shared: Arc<Shared>,
    handlers: Vec<JoinHandle<()>>,
    addr: SocketAddr,
}

impl Server {
    /// Listen on `addr` with `threads` handler threads; `/health` says loading until
    /// [`Server::serve`] is called.
    pub fn start(addr: &str, threads: usize) -> Result<Server, String> {
        let http = tiny_http::Server::http(addr).map_err(|e| format!("cannot listen on {addr}: {e}"))?;
        let addr = http
            .server_addr()
            .to_ip()
            .ok_or_else(|| format!("cannot listen on {addr}: not an IP address"))?;
        let http = Arc::new(http);
        let shared = Arc::new(Shared {
            phase: RwLock::new(Phase::Loading { done: 0, total: 0, current: String::new() }),
            queue: Mutex::new(None),
            view: RwLock::new(View::default()),
            metrics: Metrics::new(),
        });
        let handlers = (0..threads.max(1))
            .map(|_| {
                let (http, shared) = (http.clone(), shared.clone());
                std::thread::spawn(move || {
                    while let Ok(req) = http.recv() {
                        let shared = &shared;
                        // A panic here (none is known) costs one answer, not the server.
                        let _ = catch_unwind(AssertUnwindSafe(|| handle(shared, req)));
                    }
                })
            })
            .collect();
        Ok(Server { http, shared, handlers, addr })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn shared(&self) -> Arc<Shared> {
        self.shared.clone()
    }

    /// Say ready and decide requests until the server is stopped (by [`Stopper::stop`]).
    pub fn serve<A: Admission, S: Store>(self, manager: Manager<A, S>) {
        let (tx, rx) = mpsc::channel::<Job>();
        if let Ok(mut q) = self.shared.queue.lock() {
            *q = Some(tx);
        }
        let mut manager = manager;
        publish(&self.shared, &manager, 0);
        if let Ok(mut p) = self.shared.phase.write() {
            *p = Phase::Ready;
        }
        let mut answered = 0u64;
        for job in rx {
            let m = &self.shared.metrics;
            match job {
                Job::Request(req, reply) => {
                    let r = catch_unwind(AssertUnwindSafe(|| manager.request(req)))
                        .unwrap_or_else(|_| Err(ApiError::new(500, "internal", "the admission panicked")));
                    if let Ok(a) = &r {
                        answered += 1;
                        m.latency.observe(a.seconds);
                        if a.admitted { m.admissions.inc() } else { m.refusals.inc() }
                    }
                    publish(&self.shared, &manager, answered);
                    let _ = reply.send(r);
                }
                Job::Cancel(id, reply) => {
                    let r = catch_unwind(AssertUnwindSafe(|| manager.cancel(&id)))
                        .unwrap_or_else(|_| Err(ApiError::new(500, "internal", "the cancellation panicked")));
                    publish(&self.shared, &manager, answered);
                    let _ = reply.send(r);
                }
            }
        }
    }

    /// A handle that stops the server from another thread.
    pub fn stopper(&self) -> Stopper {
        Stopper { http: self.http.clone(), shared: self.shared.clone() }
    }
}

/// Stops a [`Server`]: handler threads end, and the worker ends after the queued jobs.
pub struct Stopper {
    http: Arc<tiny_http::Server>,
    shared: Arc<Shared>,
}

impl Stopper {
    pub fn stop(self) {
        if let Ok(mut q) = self.shared.queue.lock() {
            q.take();
        }
        for _ in 0..64 {
            self.http.unblock();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        for _ in &self.handlers {
            self.http.unblock();
        }
        for h in self.handlers.drain(..) {
            let _ = h.join();
        }
    }
}

fn publish<A: Admission, S: Store>(shared: &Shared, m: &Manager<A, S>, answered: u64) {
    if let Ok(mut v) = shared.view.write() {
        v.reservations = m.reservations();
        v.latest = m.latest();
        v.answered = answered;
        shared.metrics.active.set(v.reservations.len() as i64);
    }
    shared.metrics.cache_hits.set(m.hits as i64);
    shared.metrics.cache_misses.set(m.misses as i64);
}

fn json_response(status: u16, body: &Value) -> tiny_http::Response<std::io::Cursor<Vec<u8>>> {
    let mut text = serde_json::to_string_pretty(body).unwrap_or_else(|_| "{}".into());
    text.push('\n');
    tiny_http::Response::from_data(text.into_bytes())
        .with_status_code(status)
        .with_header(header("Content-Type", "application/json"))
}

fn header(k: &str, v: &str) -> tiny_http::Header {
    tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes()).expect("invariant: a valid ASCII header")
}

fn error_body(e: &ApiError) -> Value {
    json!({ "error": { "code": e.code, "message": e.message } })
}

/// One operation of the API: its method, its path (`{id}` stands for one path segment's worth of
/// id, checked by [`super::engine::check_id`]) and its name in the metrics' `endpoint` label.
/// [`handle`] dispatches through this table, and `docs/openapi.yaml` must describe exactly these
/// operations (`tests/serve_e2e.rs` checks both ways).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Endpoint {
    pub method: &'static str,
    pub path: &'static str,
    pub label: &'static str,
}

/// Every operation the server answers; any other method on these paths is 405, any other path 404.
pub const ENDPOINTS: &[Endpoint] = &[
    Endpoint { method: "GET", path: "/health", label: "health" },
    Endpoint { method: "GET", path: "/routes", label: "routes" },
    Endpoint { method: "POST", path: "/requests", label: "requests" },
    Endpoint { method: "GET", path: "/reservations", label: "reservations" },
    Endpoint { method: "DELETE", path: "/reservations/{id}", label: "reservation" },
    Endpoint { method: "GET", path: "/metrics", label: "metrics" },
];

/// Whether `path` (without its query) is an instance of the template `tmpl`, and the id it holds.
fn matches<'a>(tmpl: &str, path: &'a str) -> Option<Option<&'a str>> {
    match tmpl.strip_suffix("{id}") {
        Some(prefix) => path.strip_prefix(prefix).map(Some),
        None => (tmpl == path).then_some(None),
    }
}

fn handle(shared: &Shared, mut req: tiny_http::Request) {
    let path = req.url().split('?').next().unwrap_or("").to_string();
    let method = req.method().as_str().to_string();
    let on_path: Vec<(&Endpoint, Option<&str>)> =
        ENDPOINTS.iter().filter_map(|e| matches(e.path, &path).map(|id| (e, id))).collect();
    let label = on_path.first().map_or("other", |(e, _)| e.label);
    shared.metrics.requests.with_label_values(&[label]).inc();
    let result: Result<(u16, Value), ApiError> = match on_path.iter().find(|(e, _)| e.method == method) {
        None if on_path.is_empty() => Err(ApiError::new(404, "not-found", format!("no endpoint {path}"))),
        None => Err(ApiError::new(405, "method-not-allowed", format!("{method} is not allowed on {path}"))),
        Some((e, id)) => match (e.path, id) {
            ("/health", _) => Ok((200, health(shared))),
            ("/routes", _) => Ok((200, routes(shared))),
            ("/reservations", _) => Ok((200, reservations(shared))),
            ("/metrics", _) => {
                let text = shared.metrics.render();
                let resp = tiny_http::Response::from_data(text.into_bytes())
                    .with_header(header("Content-Type", "text/plain; version=0.0.4; charset=utf-8"));
                let _ = req.respond(resp);
                return;
            }
            ("/requests", _) => post_request(shared, &mut req),
            ("/reservations/{id}", Some(id)) => cancel(shared, id),
            _ => Err(ApiError::new(500, "internal", format!("no handler for {method} {}", e.path))),
        },
    };
    let resp = match result {
        Ok((status, body)) => json_response(status, &body),
        Err(e) => {
            shared.metrics.errors.with_label_values(&[e.code]).inc();
            json_response(e.status, &error_body(&e))
        }
    };
    let _ = req.respond(resp);
}

fn health(shared: &Shared) -> Value {
    let phase = shared.phase.read().map(|p| p.clone()).unwrap_or(Phase::Ready);
    let v = shared.view.read();
    let (active, latest, answered) = match &v {
        Ok(v) => (v.reservations.len(), v.latest, v.answered),
        Err(_) => (0, None, 0),
    };
    match phase {
        Phase::Loading { done, total, current } => json!({
            "status": "loading",
            "progress": { "done": done, "total": total, "current": current },
        }),
        Phase::Ready => json!({
            "status": "ready",
            "progress": null,
            "active_reservations": active,
            "latest": latest,
            "answered_since_start": answered,
        }),
    }
}

fn routes(shared: &Shared) -> Value {
    match shared.view.read() {
        Ok(v) => json!({
            "routes": v.routes,
            "samples": v.frame.map(|f| f.samples),
            "step": v.frame.map(|f| f.step),
            "horizon": v.frame.map(|f| f.horizon()),
            "scenario": v.scenario,
        }),
        Err(_) => json!({ "routes": [] }),
    }
}

fn reservations(shared: &Shared) -> Value {
    match shared.view.read() {
        Ok(v) => json!({ "reservations": v.reservations, "latest": v.latest }),
        Err(_) => json!({ "reservations": [] }),
    }
}

fn queue(shared: &Shared) -> Result<mpsc::Sender<Job>, ApiError> {
    let q = shared.queue.lock().map_err(|_| ApiError::new(500, "internal", "the queue is poisoned"))?;
    q.clone().ok_or_else(|| {
        ApiError::new(
            503,
            "loading",
            "the manager is still loading its routes' tubes: retry when /health says ready",
        )
    })
}

fn post_request(shared: &Shared, req: &mut tiny_http::Request) -> Result<(u16, Value), ApiError> {
    let too_large =
        || ApiError::new(413, "body-too-large", format!("a request body is at most {BODY_LIMIT} bytes"));
    // An oversized body is read (up to DRAIN_LIMIT, so that the client sees the answer rather
    // than a reset connection) and dropped.
    let drain = |req: &mut tiny_http::Request| {
        let _ = std::io::copy(&mut req.as_reader().take(DRAIN_LIMIT), &mut std::io::sink());
    };
    if req.body_length().is_some_and(|n| n > BODY_LIMIT) {
        drain(req);
        return Err(too_large());
    }
    let mut body = Vec::new();
    req.as_reader()
        .take(BODY_LIMIT as u64 + 1)
        .read_to_end(&mut body)
        .map_err(|e| ApiError::new(400, "bad-body", format!("the body could not be read: {e}")))?;
    if body.len() > BODY_LIMIT {
        drain(req);
        return Err(too_large());
    }
    let value: Value = serde_json::from_slice(&body)
        .map_err(|e| ApiError::new(400, "malformed-json", format!("the body is not JSON: {e}")))?;
    let request: Request = serde_json::from_value(value).map_err(|e| {
        ApiError::new(
            400,
            "bad-request",
            format!("expected {{\"route\": NAME, \"earliest_departure\": SECONDS, \"id\": optional}}: {e}"),
        )
    })?;
    let q = queue(shared)?;
    let (tx, rx) = mpsc::channel();
    q.send(Job::Request(request, tx))
        .map_err(|_| ApiError::new(503, "stopping", "the manager is stopping"))?;
    let answer = rx.recv().map_err(|_| ApiError::new(500, "internal", "the admission worker stopped"))??;
    Ok((200, serde_json::to_value(&answer).unwrap_or(Value::Null)))
}

fn cancel(shared: &Shared, id: &str) -> Result<(u16, Value), ApiError> {
    super::engine::check_id(id)?;
    let q = queue(shared)?;
    let (tx, rx) = mpsc::channel();
    q.send(Job::Cancel(id.to_string(), tx))
        .map_err(|_| ApiError::new(503, "stopping", "the manager is stopping"))?;
    let r = rx.recv().map_err(|_| ApiError::new(500, "internal", "the admission worker stopped"))??;
    Ok((200, json!({ "cancelled": r })))
}
