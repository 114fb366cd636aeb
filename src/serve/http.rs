//! The HTTP + JSON API: HTTP/1.1 by hyper, routed by axum, on a tokio runtime of a few worker
//! threads. Handlers answer the read-only endpoints from a view the admission worker publishes;
//! `POST /requests`, `GET /requests/{id}` and `DELETE /reservations/{id}` go through one FIFO
//! queue to the single admission worker (the thread that calls [`Server::serve`]), so requests
//! take their place in the admission order in the order they arrived in the queue. A request
//! that needs a solve waits for it on the solver thread, behind a provisional hold
//! ([`Manager`]), while the worker answers the requests after it.
//!
//! | endpoint | answer |
//! |---|---|
//! | `GET /health` | `{"status": "loading"\|"ready", "progress": {"done", "total", "current"}, ...}` |
//! | `GET /routes` | the routes and the sampling |
//! | `POST /requests` | `{"route", "earliest_departure", "id"?}` → an [`Answer`] (`200`), or with `Prefer: respond-async` a waiting request (`202`, `Location: /requests/{id}`) |
//! | `GET /requests/{id}` | the [`Answer`] (`200`), or the waiting request (`202`) |
//! | `GET /reservations` | the active reservations and the waiting requests |
//! | `DELETE /reservations/{id}` | the cancelled reservation |
//! | `GET /metrics` | Prometheus text format |
//!
//! Errors are `{"error": {"code", "message"}}` with a 4xx or 5xx status; a handler or an admission
//! that panics answers 500 `internal` and the server goes on.
//!
//! What the connection layer guarantees ([`Limits`]):
//! - at most `max_connections` connections are served at once (never more than the process's
//!   file-descriptor limit allows, which is raised to its hard limit at start); one more is
//!   answered 503 `busy` and closed, so a flood of idle connections cannot starve `/health`;
//! - a connection that sends no complete request head for `idle_timeout` (a slow client, or an
//!   idle kept-alive one) is closed;
//! - an `accept` that fails (EMFILE, ENFILE, ENOBUFS, ...) is retried with a back-off of 5 ms
//!   doubling to 1 s, never given up (`islc_http_accept_errors_total` counts them);
//! - a request whose head is not HTTP/1.x (bad request line, `HTTP/9.9`, a header without `:`)
//!   is answered 400 `bad-http` with the JSON body, whether it opens its connection or follows
//!   good requests on a kept-alive one (their answers are sent first; [`Guard`]);
//! - [`Stopper::stop`] (and SIGTERM or SIGINT, with [`Server::stop_on_signals`]) stops accepting,
//!   answers the requests already queued and the solves still to run, lets open connections
//!   finish for `grace`, and ends.

use super::engine::{
    self, Admission, Answer, ApiError, Frame, Manager, PendingView, Reply, Request, ReservationView,
    RouteInfo, SolveJob, Solved, Store,
};
use super::metrics::Metrics;
use axum::Router;
use axum::body::Body;
use axum::extract::State;
use axum::http::{HeaderValue, Request as HttpRequest, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{MethodFilter, MethodRouter, on};
use http_body_util::BodyExt;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::{GracefulShutdown, Watcher};
use hyper_util::service::TowerToHyperService;
use serde_json::{Value, json};
use std::collections::HashMap;
use std::io;
use std::net::SocketAddr;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::pin::Pin;
use std::sync::mpsc;
use std::sync::{Arc, Mutex, RwLock};
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt, ReadBuf};
use tokio::sync::{Semaphore, oneshot, watch};

/// Largest request body accepted (bytes).
pub const BODY_LIMIT: usize = 64 * 1024;

/// Most bytes of an oversized body read before answering 413 (so that the client sees the
/// answer rather than a reset connection).
const DRAIN_LIMIT: u64 = 1 << 20;

/// Largest request head (request line and headers) read before hyper takes over.
const HEAD_LIMIT: usize = 16 * 1024;

/// File descriptors kept free for what is not a connection (the database and its journal, the
/// cache's files, the runtime's own), when `max_connections` is derived from the process limit.
const FD_RESERVE: u64 = 64;

/// The connection layer's limits (see the module's documentation).
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Connections served at once.
    pub max_connections: usize,
    /// Whether `max_connections` was asked for (kept even above the descriptor limit) or is the
    /// default (lowered to what the descriptor limit allows).
    pub explicit: bool,
    /// A connection without a complete request head for this long is closed.
    pub idle_timeout: Duration,
    /// How long open connections get to finish once the server stops.
    pub grace: Duration,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            max_connections: 8192,
            explicit: false,
            idle_timeout: Duration::from_secs(30),
            grace: Duration::from_secs(10),
        }
    }
}

/// What `/health` says.
#[derive(Clone, Debug)]
pub enum Phase {
    Loading { done: usize, total: usize, current: String },
    Ready,
}

enum Job {
    /// A request, whether its client takes a `202` while it waits for its solve
    /// (`Prefer: respond-async`), and where its reply goes.
    Request(Request, bool, oneshot::Sender<Result<Reply, ApiError>>),
    Cancel(String, oneshot::Sender<Result<ReservationView, ApiError>>),
    Lookup(String, oneshot::Sender<Option<Reply>>),
    /// A solve ended (on the solver thread).
    Solved(Box<SolveJob>, Result<Solved, String>),
    /// The queue is closed ([`Stopper::stop`]): what is already in it is still answered.
    Stop,
}

#[derive(Default)]
struct View {
    routes: Vec<RouteInfo>,
    frame: Option<Frame>,
    reservations: Vec<ReservationView>,
    pending: Vec<PendingView>,
    latest: Option<f64>,
    answered: u64,
    scenario: String,
    /// What the page draws under the reservations ([`super::admit::Routes::map`]).
    map: Option<Value>,
    /// Each active reservation's corridor cells and origin, for `GET /cells/{id}`.
    cells: HashMap<String, (f64, Arc<ndarray::Array3<f32>>)>,
    /// The latest decisions, for `GET /events` (at most [`EVENTS_KEPT`]), numbered from 1.
    events: std::collections::VecDeque<Value>,
    events_seen: u64,
}

/// Decisions `GET /events` keeps.
pub const EVENTS_KEPT: usize = 500;

/// State shared by the handlers and the worker.
pub struct Shared {
    /// With a token, the mutating endpoints need it ([`super::auth`]).
    token: Option<super::auth::Token>,
    phase: RwLock<Phase>,
    queue: Mutex<Option<mpsc::Sender<Job>>>,
    view: RwLock<View>,
    pub metrics: Metrics,
}

impl Shared {
    #[cfg(test)]
    pub(crate) fn new() -> Shared {
        Shared::with_token(None)
    }

    pub(crate) fn with_token(token: Option<super::auth::Token>) -> Shared {
        Shared {
            token,
            phase: RwLock::new(Phase::Loading { done: 0, total: 0, current: String::new() }),
            queue: Mutex::new(None),
            view: RwLock::new(View::default()),
            metrics: Metrics::new(),
        }
    }

    pub fn set_progress(&self, done: usize, total: usize, current: &str) {
        if let Ok(mut p) = self.phase.write() {
            *p = Phase::Loading { done, total, current: current.to_string() };
        }
    }

    /// What the page draws under the reservations: the grid's x–y axes and each route's lane.
    pub fn set_map(&self, map: Value) {
        if let Ok(mut v) = self.view.write() {
            v.map = Some(map);
        }
    }

    /// One more decision for `GET /events`: `kind` is `admitted`, `refused`, `pending` or
    /// `cancelled`.
    fn record(&self, kind: &str, detail: Value) {
        if let Ok(mut v) = self.view.write() {
            v.events_seen += 1;
            let mut e = json!({ "n": v.events_seen, "kind": kind });
            if let (Some(e), Value::Object(d)) = (e.as_object_mut(), detail) {
                e.extend(d);
            }
            v.events.push_back(e);
            while v.events.len() > EVENTS_KEPT {
                v.events.pop_front();
            }
        }
    }

    fn record_answer(&self, a: &Answer) {
        self.record(
            if a.admitted { "admitted" } else { "refused" },
            json!({
                "id": a.id, "seq": a.seq, "route": a.route, "earliest_departure": a.earliest_departure,
                "departure": a.departure, "arrival": a.arrival, "path": a.path,
                "reason": a.reason.as_ref().map(|r| json!({"kind": r.kind, "message": r.message})),
            }),
        );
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
    shared: Arc<Shared>,
    addr: SocketAddr,
    limits: Limits,
    runtime: Option<tokio::runtime::Runtime>,
    stop: Arc<watch::Sender<bool>>,
    /// Says when the accept loop has ended and its connections have finished (or `grace` ran out).
    drained: Option<mpsc::Receiver<()>>,
}

impl Server {
    /// Listen on `addr` with `threads` HTTP worker threads and the default [`Limits`];
    /// `/health` says loading until [`Server::serve`] is called.
    pub fn start(addr: &str, threads: usize) -> Result<Server, String> {
        Server::start_with(addr, threads, Limits::default())
    }

    /// [`Server::start`] with the given limits.
    pub fn start_with(addr: &str, threads: usize, limits: Limits) -> Result<Server, String> {
        Server::start_secured(addr, threads, limits, None)
    }

    /// [`Server::start_with`], with the token the mutating endpoints need (none: open).
    pub fn start_secured(
        addr: &str,
        threads: usize,
        limits: Limits,
        token: Option<super::auth::Token>,
    ) -> Result<Server, String> {
        let (runtime, listener, local, limits) = Server::bind(addr, threads, limits)?;
        Ok(Server::launch_secured(runtime, listener, local, limits, token))
    }

    /// Serve `app` (another router than the manager's: the viewer's) with the same connection
    /// layer and [`Limits`]; [`Server::serve`] is not called then, and [`Server::wait`] serves.
    pub fn start_app(addr: &str, threads: usize, limits: Limits, app: Router) -> Result<Server, String> {
        let (runtime, listener, local, limits) = Server::bind(addr, threads, limits)?;
        let shared = Arc::new(Shared::with_token(None));
        Ok(Server::launch_app(runtime, listener, local, limits, shared, app))
    }

    /// Until stopped (see [`Server::stop_on_signals`]): for a server of [`Server::start_app`].
    pub fn wait(mut self) {
        let mut stopped = self.stop.subscribe();
        if let Some(rt) = &self.runtime {
            rt.block_on(async {
                while !*stopped.borrow() {
                    if stopped.changed().await.is_err() {
                        break;
                    }
                }
            });
        }
        if let Some(drained) = self.drained.take() {
            let _ = drained.recv_timeout(self.limits.grace + Duration::from_secs(1));
        }
    }

    fn bind(
        addr: &str,
        threads: usize,
        limits: Limits,
    ) -> Result<(tokio::runtime::Runtime, TcpAccept, SocketAddr, Limits), String> {
        let nofile = raise_fd_limit();
        let mut limits = limits;
        if !limits.explicit
            && let Some(n) = nofile
        {
            let allowed = n.saturating_sub(FD_RESERVE).max(16);
            limits.max_connections =
                limits.max_connections.min(usize::try_from(allowed).unwrap_or(usize::MAX));
        }
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(threads.max(1))
            .thread_name("islc-http")
            .enable_all()
            .build()
            .map_err(|e| format!("cannot start the HTTP runtime: {e}"))?;
        let std_listener =
            std::net::TcpListener::bind(addr).map_err(|e| format!("cannot listen on {addr}: {e}"))?;
        let local = std_listener.local_addr().map_err(|e| format!("cannot listen on {addr}: {e}"))?;
        std_listener.set_nonblocking(true).map_err(|e| format!("cannot listen on {addr}: {e}"))?;
        let listener = {
            let _entered = runtime.enter();
            tokio::net::TcpListener::from_std(std_listener)
                .map_err(|e| format!("cannot listen on {addr}: {e}"))?
        };
        Ok((runtime, TcpAccept(listener), local, limits))
    }

    /// Serve the connections `listener` gives on `runtime`.
    #[cfg(test)]
    pub(crate) fn launch<L: Accept>(
        runtime: tokio::runtime::Runtime,
        listener: L,
        local: SocketAddr,
        limits: Limits,
    ) -> Server {
        Server::launch_secured(runtime, listener, local, limits, None)
    }

    /// Serve the connections `listener` gives on `runtime`, with a token.
    pub(crate) fn launch_secured<L: Accept>(
        runtime: tokio::runtime::Runtime,
        listener: L,
        local: SocketAddr,
        limits: Limits,
        token: Option<super::auth::Token>,
    ) -> Server {
        let shared = Arc::new(Shared::with_token(token));
        let app = router(shared.clone());
        Server::launch_app(runtime, listener, local, limits, shared, app)
    }

    fn launch_app<L: Accept>(
        runtime: tokio::runtime::Runtime,
        listener: L,
        local: SocketAddr,
        limits: Limits,
        shared: Arc<Shared>,
        app: Router,
    ) -> Server {
        let (stop, stopped) = watch::channel(false);
        let (done_tx, drained) = mpsc::channel();
        runtime.spawn(accept_loop(listener, app, shared.clone(), limits, stopped, done_tx));
        Server {
            shared,
            addr: local,
            limits,
            runtime: Some(runtime),
            stop: Arc::new(stop),
            drained: Some(drained),
        }
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn shared(&self) -> Arc<Shared> {
        self.shared.clone()
    }

    /// The limits in force (`max_connections` as lowered to the descriptor limit).
    pub fn limits(&self) -> Limits {
        self.limits
    }

    /// Stop as [`Stopper::stop`] does on SIGTERM or SIGINT (Unix; elsewhere, Ctrl-C), saying
    /// `message` on stderr.
    pub fn stop_on_signals(&self, message: &'static str) {
        let stopper = self.stopper();
        if let Some(rt) = &self.runtime {
            rt.spawn(async move {
                if wait_for_signal().await {
                    eprintln!("{message}");
                    stopper.stop();
                }
            });
        }
    }

    /// Say ready and decide requests until the server is stopped (by [`Stopper::stop`]). With
    /// solves aside ([`Manager::solve_aside`]), a solver thread runs the solves one at a time
    /// while this one answers the rest; a stop answers what is queued and waits for every
    /// solve still to run.
    pub fn serve<A: Admission, S: Store>(self, manager: Manager<A, S>) {
        let (tx, rx) = mpsc::channel::<Job>();
        // The worker's own sender, for the solver's results, until the queue is closed and no
        // request waits; the loop ends when every sender is gone.
        let mut back = Some(tx.clone());
        if let Ok(mut q) = self.shared.queue.lock() {
            // A stop before this point leaves the queue closed.
            if !*self.stop.borrow() {
                *q = Some(tx);
            }
        }
        if self.shared.queue.lock().map_or(true, |q| q.is_none()) {
            back = None;
        }
        let mut manager = manager;
        // Solves run one at a time on this thread, each result sent back on the sender it
        // comes with.
        let (solve_tx, solve_rx) = mpsc::channel::<(SolveJob, mpsc::Sender<Job>)>();
        let solver = manager.solver().map(|mut admission| {
            std::thread::Builder::new().name("islc-solver".into()).spawn(move || {
                for (job, reply) in solve_rx {
                    let r = catch_unwind(AssertUnwindSafe(|| engine::solve(&mut admission, &job)))
                        .unwrap_or_else(|_| Err("the solve panicked".into()));
                    let _ = reply.send(Job::Solved(Box::new(job), r));
                }
            })
        });
        let solver = match solver {
            Some(Ok(handle)) => Some(handle),
            Some(Err(e)) => {
                eprintln!("islc serve: warning: no solver thread ({e})");
                None
            }
            None => None,
        };
        publish(&self.shared, &manager, 0);
        if let Ok(mut p) = self.shared.phase.write() {
            *p = Phase::Ready;
        }
        let mut answered = 0u64;
        let mut waiting: HashMap<String, Vec<oneshot::Sender<Result<Reply, ApiError>>>> = HashMap::new();
        let mut stopping = back.is_none();
        let mut inline: Option<mpsc::Receiver<Job>> = None;
        loop {
            // A solve started after the stop answers on its own channel.
            let job = match inline.take() {
                Some(once) => match once.recv() {
                    Ok(job) => job,
                    Err(_) => continue,
                },
                None => match rx.recv() {
                    Ok(job) => job,
                    Err(_) => break,
                },
            };
            let m = &self.shared.metrics;
            let shared = &self.shared;
            let count = |r: &Result<Answer, ApiError>, answered: &mut u64| {
                if let Ok(a) = r {
                    shared.record_answer(a);
                    *answered += 1;
                    m.latency.observe(a.seconds);
                    if a.admitted { m.admissions.inc() } else { m.refusals.inc() }
                }
            };
            match job {
                Job::Request(req, respond_async, reply) => {
                    let r = catch_unwind(AssertUnwindSafe(|| manager.submit(req)))
                        .unwrap_or_else(|_| Err(ApiError::new(500, "internal", "the admission panicked")));
                    if let Ok(Reply::Pending(p)) = &r {
                        self.shared.record(
                            "pending",
                            json!({"id": p.id, "seq": p.seq, "route": p.route, "earliest_departure": p.earliest_departure}),
                        );
                    }
                    match r {
                        Ok(Reply::Pending(p)) if !respond_async => {
                            waiting.entry(p.id.clone()).or_default().push(reply);
                        }
                        r => {
                            if let Ok(Reply::Answered(a)) = &r {
                                count(&Ok(a.clone()), &mut answered);
                            }
                            // What a client reads next (`GET /reservations`) includes its answer.
                            publish(&self.shared, &manager, answered);
                            let _ = reply.send(r);
                        }
                    }
                }
                Job::Solved(job, result) => {
                    let r = catch_unwind(AssertUnwindSafe(|| manager.finish(&job, result)))
                        .unwrap_or_else(|_| Err(ApiError::new(500, "internal", "the admission panicked")));
                    count(&r, &mut answered);
                    publish(&self.shared, &manager, answered);
                    for w in waiting.remove(&job.id).unwrap_or_default() {
                        let _ = w.send(r.clone().map(Reply::Answered));
                    }
                }
                Job::Lookup(id, reply) => {
                    let _ = reply.send(manager.lookup(&id));
                }
                Job::Cancel(id, reply) => {
                    let r = catch_unwind(AssertUnwindSafe(|| manager.cancel(&id)))
                        .unwrap_or_else(|_| Err(ApiError::new(500, "internal", "the cancellation panicked")));
                    if let Ok(c) = &r {
                        self.shared.record("cancelled", json!({"id": c.id, "seq": c.seq, "route": c.route}));
                    }
                    publish(&self.shared, &manager, answered);
                    let _ = reply.send(r);
                }
                Job::Stop => stopping = true,
            }
            if let Some(job) = manager.next_solve() {
                let reply = match &back {
                    Some(b) => b.clone(),
                    None => {
                        let (once_tx, once_rx) = mpsc::channel();
                        inline = Some(once_rx);
                        once_tx
                    }
                };
                if let Err(mpsc::SendError((job, _))) = solve_tx.send((job, reply)) {
                    // No solver thread: the solve fails, and so does the request.
                    inline = None;
                    let r = manager.finish(&job, Err("the solver thread is gone".into()));
                    publish(&self.shared, &manager, answered);
                    for w in waiting.remove(&job.id).unwrap_or_default() {
                        let _ = w.send(r.clone().map(Reply::Answered));
                    }
                }
            }
            if stopping && manager.pending().is_empty() {
                back = None;
            }
            publish(&self.shared, &manager, answered);
        }
        drop(solve_tx);
        if let Some(h) = solver {
            let _ = h.join();
        }
    }

    /// A handle that stops the server from another thread.
    pub fn stopper(&self) -> Stopper {
        Stopper { stop: self.stop.clone(), shared: self.shared.clone() }
    }
}

/// Stops a [`Server`]: no new connection or request is taken, the worker ends after the queued
/// jobs, and open connections get the server's `grace` to finish.
#[derive(Clone)]
pub struct Stopper {
    stop: Arc<watch::Sender<bool>>,
    shared: Arc<Shared>,
}

impl Stopper {
    pub fn stop(self) {
        if let Ok(mut q) = self.shared.queue.lock()
            && let Some(tx) = q.take()
        {
            let _ = tx.send(Job::Stop);
        }
        self.stop.send_replace(true);
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.send_replace(true);
        if let Some(drained) = self.drained.take() {
            let _ = drained.recv_timeout(self.limits.grace + Duration::from_secs(1));
        }
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(Duration::from_secs(1));
        }
    }
}

#[cfg(unix)]
async fn wait_for_signal() -> bool {
    use tokio::signal::unix::{SignalKind, signal};
    let (Ok(mut term), Ok(mut int)) = (signal(SignalKind::terminate()), signal(SignalKind::interrupt()))
    else {
        return false;
    };
    tokio::select! {
        _ = term.recv() => true,
        _ = int.recv() => true,
    }
}

#[cfg(not(unix))]
async fn wait_for_signal() -> bool {
    tokio::signal::ctrl_c().await.is_ok()
}

/// Raise the soft limit on open files to the hard limit (as Go's runtime does) and return the
/// limit in force; `None` where it cannot be read.
#[cfg(target_os = "linux")]
#[allow(unsafe_code)]
pub fn raise_fd_limit() -> Option<u64> {
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes only the struct it is given, which lives on this stack.
    if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) } != 0 {
        return None;
    }
    if lim.rlim_cur < lim.rlim_max {
        let raised = libc::rlimit { rlim_cur: lim.rlim_max, rlim_max: lim.rlim_max };
        // SAFETY: setrlimit only reads the struct it is given.
        if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &raised) } == 0 {
            lim.rlim_cur = lim.rlim_max;
        }
    }
    Some(if lim.rlim_cur == libc::RLIM_INFINITY { u64::MAX } else { lim.rlim_cur })
}

#[cfg(not(target_os = "linux"))]
pub fn raise_fd_limit() -> Option<u64> {
    None
}

// ---- connections ------------------------------------------------------------------------------

/// Where connections come from: a TCP listener, or (in tests) one that fails as a kernel can.
pub(crate) trait Accept: Send + 'static {
    type Conn: AsyncRead + AsyncWrite + Unpin + Send + 'static;
    fn accept(&mut self) -> impl Future<Output = io::Result<Self::Conn>> + Send;
}

pub(crate) struct TcpAccept(pub tokio::net::TcpListener);

impl Accept for TcpAccept {
    type Conn = tokio::net::TcpStream;
    async fn accept(&mut self) -> io::Result<tokio::net::TcpStream> {
        let (s, _) = self.0.accept().await?;
        let _ = s.set_nodelay(true);
        Ok(s)
    }
}

/// Errors of one connection that `accept` reports but that say nothing about the listener.
fn is_connection_error(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::ConnectionRefused | io::ErrorKind::ConnectionAborted | io::ErrorKind::ConnectionReset
    )
}

/// Accept connections until stopped; an accept error is retried with back-off, never the end.
pub(crate) async fn accept_loop<L: Accept>(
    mut listener: L,
    app: Router,
    shared: Arc<Shared>,
    limits: Limits,
    mut stopped: watch::Receiver<bool>,
    drained: mpsc::Sender<()>,
) {
    let graceful = GracefulShutdown::new();
    let permits = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let mut backoff = Duration::from_millis(5);
    let mut warned = false;
    loop {
        if *stopped.borrow() {
            break;
        }
        let accepted = tokio::select! {
            r = listener.accept() => r,
            _ = stopped.changed() => break,
        };
        match accepted {
            Ok(conn) => {
                backoff = Duration::from_millis(5);
                match permits.clone().try_acquire_owned() {
                    Ok(permit) => {
                        shared.metrics.connections.inc();
                        let (app, shared, watcher) = (app.clone(), shared.clone(), graceful.watcher());
                        tokio::spawn(async move {
                            serve_connection(conn, app, limits.idle_timeout, watcher).await;
                            shared.metrics.connections.dec();
                            drop(permit);
                        });
                    }
                    Err(_) => {
                        shared.metrics.errors.with_label_values(&["busy"]).inc();
                        let msg = format!(
                            "the manager serves at most {} connections at once: retry shortly",
                            limits.max_connections
                        );
                        tokio::spawn(refuse(conn, ApiError::new(503, "busy", msg)));
                    }
                }
            }
            Err(e) if is_connection_error(&e) => {}
            Err(e) => {
                shared.metrics.accept_errors.inc();
                if !warned {
                    eprintln!("islc serve: warning: accept failed ({e}); retrying with back-off");
                    warned = true;
                }
                tokio::select! {
                    _ = tokio::time::sleep(backoff) => {}
                    _ = stopped.changed() => break,
                }
                backoff = (backoff * 2).min(Duration::from_secs(1));
            }
        }
    }
    drop(listener);
    tokio::select! {
        _ = graceful.shutdown() => {}
        _ = tokio::time::sleep(limits.grace) => {}
    }
    let _ = drained.send(());
}

/// Serve one connection: its first request head is checked here (so that what is not HTTP gets
/// the JSON error body), then hyper reads it again and serves the connection.
pub(crate) async fn serve_connection<C>(mut conn: C, app: Router, idle: Duration, watcher: Watcher)
where
    C: AsyncRead + AsyncWrite + Unpin + Send + 'static,
{
    let head = match tokio::time::timeout(idle, first_head(&mut conn)).await {
        Ok(Ok(Head::Http(bytes))) => bytes,
        Ok(Ok(Head::NotHttp(why))) => return refuse(conn, bad_http(&why)).await,
        Ok(Ok(Head::Closed)) | Ok(Err(_)) | Err(_) => return,
    };
    let refusal = Arc::new(Mutex::new(Refusal { why: None, conn: None }));
    let io = TokioIo::new(Guard::new(conn, head, refusal.clone()));
    let mut b = hyper::server::conn::http1::Builder::new();
    // Half-close: a client that ends its side after its request still gets the answer, and the
    // end of the stream that a [`Guard`] reports for a bad head does not cut the answer in flight.
    b.timer(TokioTimer::new()).header_read_timeout(idle).half_close(true);
    let served = b.serve_connection(io, TowerToHyperService::new(app));
    let _ = watcher.watch(served).await;
    let (why, conn) = match refusal.lock() {
        Ok(mut r) => (r.why.take(), r.conn.take()),
        Err(_) => (None, None),
    };
    if let (Some(why), Some(conn)) = (why, conn) {
        refuse(conn, bad_http(&why)).await;
    }
}

/// The answer to a request head that is not HTTP/1.x.
fn bad_http(why: &dyn std::fmt::Display) -> ApiError {
    ApiError::new(400, "bad-http", format!("the request is not HTTP/1.x: {why}"))
}

enum Head {
    /// The bytes read so far: a whole head (or more than `HEAD_LIMIT`, for hyper to refuse).
    Http(Vec<u8>),
    NotHttp(httparse::Error),
    Closed,
}

async fn first_head<C: AsyncRead + Unpin>(conn: &mut C) -> io::Result<Head> {
    let mut buf = Vec::with_capacity(1024);
    loop {
        let mut headers = [httparse::EMPTY_HEADER; 128];
        match httparse::Request::new(&mut headers).parse(&buf) {
            Ok(httparse::Status::Complete(_)) | Err(httparse::Error::TooManyHeaders) => {
                return Ok(Head::Http(buf));
            }
            Ok(httparse::Status::Partial) if buf.len() >= HEAD_LIMIT => return Ok(Head::Http(buf)),
            Ok(httparse::Status::Partial) => {}
            Err(e) => return Ok(Head::NotHttp(e)),
        }
        if conn.read_buf(&mut buf).await? == 0 {
            return Ok(if buf.is_empty() { Head::Closed } else { Head::Http(buf) });
        }
    }
}

/// What a [`Guard`] found that hyper must not see: a request head that is not HTTP/1.x after
/// the first, and the connection, handed back when hyper is done with it so that the JSON 400
/// can be written.
struct Refusal<C> {
    why: Option<String>,
    conn: Option<C>,
}

/// A connection as hyper reads it: the bytes already read (the first head) are read again, and
/// every later request head is held back until it is whole and checked with `httparse`, so that a
/// head that is not HTTP is answered with the JSON error body on a kept-alive connection too
/// (hyper would answer it with an empty 400). The body of each request is passed through by its
/// `Content-Length`; a `Transfer-Encoding` (or a head past `HEAD_LIMIT`) ends the checking for
/// the connection, and hyper reads the rest itself. A head that is not HTTP reads as the end of
/// the stream: hyper finishes the answer in flight (it is served with half-close) and closes;
/// its shutdown is held back, and [`serve_connection`] writes the 400 and closes.
struct Guard<C> {
    inner: Option<C>,
    /// Bytes read from `inner` that hyper has not read, from `at`.
    pending: Vec<u8>,
    at: usize,
    /// Leading bytes of `pending[at..]` that hyper may read (a checked head, a body's bytes).
    ready: usize,
    /// Bytes of the current request's body still to pass through.
    body_left: u64,
    /// No more checking: everything passes through.
    opaque: bool,
    /// The client ended its side.
    eof: bool,
    refusal: Arc<Mutex<Refusal<C>>>,
}

impl<C> Guard<C> {
    fn new(conn: C, read: Vec<u8>, refusal: Arc<Mutex<Refusal<C>>>) -> Guard<C> {
        Guard {
            inner: Some(conn),
            pending: read,
            at: 0,
            ready: 0,
            body_left: 0,
            opaque: false,
            eof: false,
            refusal,
        }
    }

    fn refused(&self) -> bool {
        self.refusal.lock().is_ok_and(|r| r.why.is_some())
    }

    /// Check the head at `pending[at..]`: `Some(Ok(()))` when its bytes (and what follows) may
    /// be read, `Some(Err(why))` when it is not HTTP, `None` when more bytes are needed.
    fn check_head(&mut self) -> Option<Result<(), String>> {
        let avail = &self.pending[self.at..];
        let mut headers = [httparse::EMPTY_HEADER; 128];
        let mut req = httparse::Request::new(&mut headers);
        match req.parse(avail) {
            Ok(httparse::Status::Complete(n)) => {
                let mut lengths = Vec::new();
                for h in req.headers.iter() {
                    if h.name.eq_ignore_ascii_case("transfer-encoding") {
                        self.opaque = true;
                    } else if h.name.eq_ignore_ascii_case("content-length") {
                        lengths.push(
                            std::str::from_utf8(h.value).ok().and_then(|v| v.trim().parse::<u64>().ok()),
                        );
                    }
                }
                if !self.opaque {
                    match lengths.split_first() {
                        None => self.body_left = 0,
                        Some((Some(first), rest)) if rest.iter().all(|l| *l == Some(*first)) => {
                            self.body_left = *first
                        }
                        Some(_) => return Some(Err("its Content-Length is not one whole number".into())),
                    }
                }
                self.ready = n;
                Some(Ok(()))
            }
            Err(httparse::Error::TooManyHeaders) => {
                self.opaque = true;
                Some(Ok(()))
            }
            Ok(httparse::Status::Partial) if avail.len() >= HEAD_LIMIT || self.eof => {
                self.opaque = true;
                Some(Ok(()))
            }
            Ok(httparse::Status::Partial) => None,
            Err(e) => Some(Err(e.to_string())),
        }
    }
}

impl<C: AsyncRead + Unpin> AsyncRead for Guard<C> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let me = &mut *self;
        loop {
            if me.refused() {
                return Poll::Ready(Ok(()));
            }
            if me.ready > 0 {
                let n = me.ready.min(buf.remaining());
                buf.put_slice(&me.pending[me.at..me.at + n]);
                me.at += n;
                me.ready -= n;
                if me.at == me.pending.len() {
                    me.pending.clear();
                    me.at = 0;
                }
                return Poll::Ready(Ok(()));
            }
            let avail = me.pending.len() - me.at;
            if me.opaque || me.body_left > 0 {
                if avail > 0 {
                    let n = if me.opaque {
                        avail
                    } else {
                        avail.min(usize::try_from(me.body_left).unwrap_or(usize::MAX))
                    };
                    if !me.opaque {
                        me.body_left -= n as u64;
                    }
                    me.ready = n;
                    continue;
                }
                if me.opaque || me.eof {
                    // Nothing held back: read straight into hyper's buffer.
                    let Some(inner) = me.inner.as_mut() else { return Poll::Ready(Ok(())) };
                    return Pin::new(inner).poll_read(cx, buf);
                }
            } else if avail > 0 || me.eof {
                if avail == 0 {
                    return Poll::Ready(Ok(()));
                }
                match me.check_head() {
                    Some(Ok(())) => continue,
                    Some(Err(why)) => {
                        if let Ok(mut r) = me.refusal.lock() {
                            r.why = Some(why);
                        }
                        return Poll::Ready(Ok(()));
                    }
                    None => {}
                }
            }
            // More bytes from the client.
            let Some(inner) = me.inner.as_mut() else { return Poll::Ready(Ok(())) };
            let mut chunk = [0u8; 8192];
            let mut rb = ReadBuf::new(&mut chunk);
            match Pin::new(inner).poll_read(cx, &mut rb) {
                Poll::Pending => return Poll::Pending,
                Poll::Ready(Err(e)) => return Poll::Ready(Err(e)),
                Poll::Ready(Ok(())) if rb.filled().is_empty() => me.eof = true,
                Poll::Ready(Ok(())) => me.pending.extend_from_slice(rb.filled()),
            }
        }
    }
}

impl<C: AsyncWrite + Unpin> AsyncWrite for Guard<C> {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        match self.inner.as_mut() {
            Some(c) => Pin::new(c).poll_write(cx, buf),
            None => Poll::Ready(Err(io::ErrorKind::NotConnected.into())),
        }
    }
    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        match self.inner.as_mut() {
            Some(c) => Pin::new(c).poll_flush(cx),
            None => Poll::Ready(Ok(())),
        }
    }
    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        // The 400 is still to be written after hyper's last answer.
        if self.refused() {
            return Poll::Ready(Ok(()));
        }
        match self.inner.as_mut() {
            Some(c) => Pin::new(c).poll_shutdown(cx),
            None => Poll::Ready(Ok(())),
        }
    }
}

impl<C> Drop for Guard<C> {
    fn drop(&mut self) {
        if let Ok(mut r) = self.refusal.lock()
            && r.why.is_some()
        {
            r.conn = self.inner.take();
        }
    }
}

/// Answer a connection that will not be served, and close it.
async fn refuse<C: AsyncWrite + Unpin>(mut conn: C, e: ApiError) {
    let body = error_text(&e);
    let _ = tokio::time::timeout(Duration::from_secs(1), async {
        let _ = conn.write_all(&raw_response(e.status, &body)).await;
        let _ = conn.shutdown().await;
    })
    .await;
}

/// A whole HTTP/1.1 response with a JSON body, for the answers given before hyper takes over.
fn raw_response(status: u16, body: &str) -> Vec<u8> {
    let reason = StatusCode::from_u16(status).ok().and_then(|s| s.canonical_reason()).unwrap_or("Error");
    format!(
        "HTTP/1.1 {status} {reason}\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n\r\n{body}",
        body.len()
    )
    .into_bytes()
}

// ---- routing and handlers ---------------------------------------------------------------------

/// One operation of the API: its method, its path (`{id}` stands for one path segment's worth of
/// id, checked by [`super::engine::check_id`]) and its name in the metrics' `endpoint` label.
/// [`router`] routes exactly these, and `docs/openapi.yaml` must describe exactly these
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
    Endpoint { method: "GET", path: "/requests/{id}", label: "request" },
    Endpoint { method: "GET", path: "/reservations", label: "reservations" },
    Endpoint { method: "DELETE", path: "/reservations/{id}", label: "reservation" },
    Endpoint { method: "GET", path: "/metrics", label: "metrics" },
    Endpoint { method: "GET", path: "/", label: "page" },
    Endpoint { method: "GET", path: "/viewer.js", label: "asset" },
    Endpoint { method: "GET", path: "/viewer.css", label: "asset" },
    Endpoint { method: "GET", path: "/map", label: "map" },
    Endpoint { method: "GET", path: "/cells/{id}", label: "cells" },
    Endpoint { method: "GET", path: "/events", label: "events" },
];

/// Whether `path` (without its query) is an instance of the template `tmpl`.
fn matches(tmpl: &str, path: &str) -> bool {
    match tmpl.strip_suffix("{id}") {
        Some(prefix) => path.strip_prefix(prefix).is_some_and(|id| !id.is_empty() && !id.contains('/')),
        None => tmpl == path,
    }
}

/// The axum router of [`ENDPOINTS`], with JSON 404 and 405 answers.
pub(crate) fn router(shared: Arc<Shared>) -> Router {
    let mut by_path: Vec<(&'static str, MethodRouter<Arc<Shared>>)> = Vec::new();
    for &e in ENDPOINTS {
        let filter = match e.method {
            "GET" => MethodFilter::GET,
            "POST" => MethodFilter::POST,
            _ => MethodFilter::DELETE,
        };
        let handler = move |State(s): State<Arc<Shared>>, req: HttpRequest<Body>| async move {
            answer(&s, e, req).await
        };
        match by_path.iter_mut().find(|(p, _)| *p == e.path) {
            Some((_, m)) => *m = std::mem::take(m).on(filter, handler),
            None => by_path.push((e.path, on(filter, handler))),
        }
    }
    let mut r = Router::new();
    for (path, m) in by_path {
        r = r.route(path, m);
    }
    r.method_not_allowed_fallback(|State(s): State<Arc<Shared>>, req: HttpRequest<Body>| async move {
        let path = req.uri().path().to_string();
        let label = ENDPOINTS.iter().find(|e| matches(e.path, &path)).map_or("other", |e| e.label);
        s.metrics.requests.with_label_values(&[label]).inc();
        let e =
            ApiError::new(405, "method-not-allowed", format!("{} is not allowed on {path}", req.method()));
        error_response(&s, &e)
    })
    .fallback(|State(s): State<Arc<Shared>>, req: HttpRequest<Body>| async move {
        s.metrics.requests.with_label_values(&["other"]).inc();
        let e = ApiError::new(404, "not-found", format!("no endpoint {}", req.uri().path()));
        error_response(&s, &e)
    })
    .with_state(shared)
}

async fn answer(shared: &Shared, e: Endpoint, req: HttpRequest<Body>) -> Response {
    shared.metrics.requests.with_label_values(&[e.label]).inc();
    if e.method != "GET"
        && let Some(token) = &shared.token
        && !token.accepts(req.headers().get(header::AUTHORIZATION).map(|v| v.as_bytes()))
    {
        let present = req.headers().contains_key(header::AUTHORIZATION);
        let e = ApiError::new(
            401,
            "unauthorized",
            if present {
                format!("{} {} needs the manager's token: the one given is not it", e.method, e.path)
            } else {
                format!(
                    "{} {} needs the manager's token: send `Authorization: Bearer <token>`",
                    e.method, e.path
                )
            },
        );
        let mut r = error_response(shared, &e);
        let challenge =
            if present { "Bearer realm=\"islc\", error=\"invalid_token\"" } else { "Bearer realm=\"islc\"" };
        r.headers_mut().insert(header::WWW_AUTHENTICATE, HeaderValue::from_static(challenge));
        return r;
    }
    let result: Result<(u16, Value), ApiError> = match e.path {
        "/health" => guarded(|| Ok((200, health(shared)))),
        "/routes" => guarded(|| Ok((200, routes(shared)))),
        "/reservations" => guarded(|| Ok((200, reservations(shared)))),
        "/metrics" => {
            let text = shared.metrics.render();
            let mut r = text.into_response();
            r.headers_mut().insert(
                header::CONTENT_TYPE,
                HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
            );
            return r;
        }
        "/" => return crate::view::http::index("manager"),
        "/viewer.js" | "/viewer.css" => {
            return crate::view::http::asset(&e.path[1..]).unwrap_or_else(|| {
                error_response(shared, &ApiError::new(404, "not-found", "no such asset"))
            });
        }
        "/map" => guarded(|| map(shared)),
        "/cells/{id}" => {
            let id = req.uri().path().strip_prefix("/cells/").unwrap_or("").to_string();
            guarded(|| cells(shared, &id))
        }
        "/events" => {
            let after = req.uri().query().unwrap_or("").split('&').find_map(|kv| kv.strip_prefix("after="));
            let after = match after.map(str::parse::<u64>) {
                None => Ok(0),
                Some(Ok(n)) => Ok(n),
                Some(Err(_)) => Err(ApiError::new(400, "bad-request", "`after` is not a whole number")),
            };
            after.and_then(|after| guarded(|| Ok((200, events(shared, after)))))
        }
        "/requests" => return reply_response(shared, post_request(shared, req).await),
        "/requests/{id}" => {
            let id = req.uri().path().strip_prefix("/requests/").unwrap_or("").to_string();
            return reply_response(shared, lookup(shared, &id).await);
        }
        "/reservations/{id}" => {
            let id = req.uri().path().strip_prefix("/reservations/").unwrap_or("").to_string();
            cancel(shared, &id).await
        }
        _ => Err(ApiError::new(500, "internal", format!("no handler for {} {}", e.method, e.path))),
    };
    match result {
        Ok((status, body)) => json_response(status, &body),
        Err(err) => error_response(shared, &err),
    }
}

/// A handler's synchronous part, with a panic answered 500 (none is known).
fn guarded(f: impl FnOnce() -> Result<(u16, Value), ApiError>) -> Result<(u16, Value), ApiError> {
    catch_unwind(AssertUnwindSafe(f))
        .unwrap_or_else(|_| Err(ApiError::new(500, "internal", "the handler panicked")))
}

fn json_response(status: u16, body: &Value) -> Response {
    let mut text = serde_json::to_string_pretty(body).unwrap_or_else(|_| "{}".into());
    text.push('\n');
    let status = StatusCode::from_u16(status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    (status, [(header::CONTENT_TYPE, HeaderValue::from_static("application/json"))], text).into_response()
}

fn error_body(e: &ApiError) -> Value {
    json!({ "error": { "code": e.code, "message": e.message } })
}

fn error_text(e: &ApiError) -> String {
    let mut text = serde_json::to_string_pretty(&error_body(e)).unwrap_or_else(|_| "{}".into());
    text.push('\n');
    text
}

fn error_response(shared: &Shared, e: &ApiError) -> Response {
    shared.metrics.errors.with_label_values(&[e.code]).inc();
    json_response(e.status, &error_body(e))
}

fn publish<A: Admission, S: Store>(shared: &Shared, m: &Manager<A, S>, answered: u64) {
    if let Ok(mut v) = shared.view.write() {
        v.reservations = m.reservations();
        v.cells =
            m.reservation_cells().into_iter().map(|(id, origin, cells)| (id, (origin, cells))).collect();
        v.pending = m.pending();
        shared.metrics.pending.set(v.pending.len() as i64);
        v.latest = m.latest();
        v.answered = answered;
        shared.metrics.active.set(v.reservations.len() as i64);
    }
    shared.metrics.cache_hits.set(m.hits as i64);
    shared.metrics.cache_misses.set(m.misses as i64);
}

fn health(shared: &Shared) -> Value {
    let phase = shared.phase.read().map(|p| p.clone()).unwrap_or(Phase::Ready);
    let v = shared.view.read();
    let (active, pending, latest, answered) = match &v {
        Ok(v) => (v.reservations.len(), v.pending.len(), v.latest, v.answered),
        Err(_) => (0, 0, None, 0),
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
            "pending_requests": pending,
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
        Ok(v) => json!({ "reservations": v.reservations, "pending": v.pending, "latest": v.latest }),
        Err(_) => json!({ "reservations": [] }),
    }
}

fn map(shared: &Shared) -> Result<(u16, Value), ApiError> {
    let v = shared.view.read().map_err(|_| ApiError::new(500, "internal", "the view is poisoned"))?;
    match &v.map {
        Some(m) => Ok((200, m.clone())),
        None => Err(ApiError::new(503, "loading", "the manager is still loading its routes")),
    }
}

/// A reservation's corridor cells at every sample of its frame, one mask each
/// ([`crate::view::data::pack_mask`]), base64.
fn cells(shared: &Shared, id: &str) -> Result<(u16, Value), ApiError> {
    engine::check_id(id)?;
    let v = shared.view.read().map_err(|_| ApiError::new(500, "internal", "the view is poisoned"))?;
    let (origin, cells) = v
        .cells
        .get(id)
        .ok_or_else(|| ApiError::new(404, "unknown-reservation", format!("no active reservation `{id}`")))?;
    let mut masks = Vec::new();
    for t in 0..cells.shape()[0] {
        masks.extend(crate::view::data::pack_mask(&cells.index_axis(ndarray::Axis(0), t)));
    }
    Ok((
        200,
        json!({
            "id": id,
            "origin": origin,
            "samples": cells.shape()[0],
            "step": v.frame.map(|f| f.step),
            "masks": crate::view::data::base64(&masks),
        }),
    ))
}

fn events(shared: &Shared, after: u64) -> Value {
    match shared.view.read() {
        Ok(v) => {
            let events: Vec<&Value> =
                v.events.iter().filter(|e| e["n"].as_u64().is_some_and(|n| n > after)).collect();
            json!({ "events": events, "last": v.events_seen })
        }
        Err(_) => json!({ "events": [], "last": after }),
    }
}

fn queue(shared: &Shared) -> Result<mpsc::Sender<Job>, ApiError> {
    let q = shared.queue.lock().map_err(|_| ApiError::new(500, "internal", "the queue is poisoned"))?;
    q.clone().ok_or_else(|| match shared.phase.read().map(|p| p.clone()) {
        Ok(Phase::Ready) => ApiError::new(503, "stopping", "the manager is stopping"),
        _ => ApiError::new(
            503,
            "loading",
            "the manager is still loading its routes' tubes: retry when /health says ready",
        ),
    })
}

/// The body, at most [`BODY_LIMIT`] bytes; a larger one is read up to [`DRAIN_LIMIT`] and
/// answered 413.
async fn read_body(req: HttpRequest<Body>) -> Result<Vec<u8>, ApiError> {
    let too_large =
        || ApiError::new(413, "body-too-large", format!("a request body is at most {BODY_LIMIT} bytes"));
    let declared = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > DRAIN_LIMIT) {
        return Err(too_large());
    }
    let mut body = req.into_body();
    let (mut buf, mut seen) = (Vec::new(), 0u64);
    while let Some(frame) = body.frame().await {
        let frame =
            frame.map_err(|e| ApiError::new(400, "bad-body", format!("the body could not be read: {e}")))?;
        if let Ok(data) = frame.into_data() {
            seen += data.len() as u64;
            if buf.len() <= BODY_LIMIT {
                buf.extend_from_slice(&data);
            }
            if seen > DRAIN_LIMIT {
                break;
            }
        }
    }
    if seen > BODY_LIMIT as u64 { Err(too_large()) } else { Ok(buf) }
}

/// Whether the request says `Prefer: respond-async` (RFC 7240): a request that waits for its
/// solve is then answered `202` at once, with the location to poll.
fn respond_async(req: &HttpRequest<Body>) -> bool {
    req.headers().get_all("prefer").iter().filter_map(|v| v.to_str().ok()).any(|v| {
        v.split(',')
            .any(|p| p.split(';').next().is_some_and(|t| t.trim().eq_ignore_ascii_case("respond-async")))
    })
}

async fn post_request(shared: &Shared, req: HttpRequest<Body>) -> Result<Reply, ApiError> {
    let async_ok = respond_async(&req);
    let body = read_body(req).await?;
    let value: Value = serde_json::from_slice(&body)
        .map_err(|e| ApiError::new(400, "malformed-json", format!("the body is not JSON: {e}")))?;
    let request: Request = serde_json::from_value(value).map_err(|e| {
        ApiError::new(
            400,
            "bad-request",
            format!("expected {{\"route\": NAME, \"earliest_departure\": SECONDS, \"id\": optional}}: {e}"),
        )
    })?;
    let (tx, rx) = oneshot::channel();
    queue(shared)?
        .send(Job::Request(request, async_ok, tx))
        .map_err(|_| ApiError::new(503, "stopping", "the manager is stopping"))?;
    rx.await.map_err(|_| ApiError::new(500, "internal", "the admission worker stopped"))?
}

/// `GET /requests/{id}`: the answer, or that it still waits.
async fn lookup(shared: &Shared, id: &str) -> Result<Reply, ApiError> {
    super::engine::check_id(id)?;
    let (tx, rx) = oneshot::channel();
    queue(shared)?
        .send(Job::Lookup(id.to_string(), tx))
        .map_err(|_| ApiError::new(503, "stopping", "the manager is stopping"))?;
    rx.await
        .map_err(|_| ApiError::new(500, "internal", "the admission worker stopped"))?
        .ok_or_else(|| ApiError::new(404, "unknown-request", format!("no request `{id}`")))
}

/// A reply as an HTTP response: `200` and the answer, or `202` with the waiting request and
/// `Location: /requests/{id}`.
fn reply_response(shared: &Shared, r: Result<Reply, ApiError>) -> Response {
    match r {
        Ok(Reply::Answered(a)) => json_response(200, &serde_json::to_value(&a).unwrap_or(Value::Null)),
        Ok(Reply::Pending(p)) => {
            let mut body = serde_json::to_value(&p).unwrap_or(Value::Null);
            body["status"] = json!("pending");
            let mut r = json_response(202, &body);
            if let Ok(v) = HeaderValue::from_str(&format!("/requests/{}", p.id)) {
                r.headers_mut().insert(header::LOCATION, v);
            }
            r.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
            r
        }
        Err(e) => error_response(shared, &e),
    }
}

async fn cancel(shared: &Shared, id: &str) -> Result<(u16, Value), ApiError> {
    super::engine::check_id(id)?;
    let (tx, rx) = oneshot::channel();
    queue(shared)?
        .send(Job::Cancel(id.to_string(), tx))
        .map_err(|_| ApiError::new(503, "stopping", "the manager is stopping"))?;
    let r = rx.await.map_err(|_| ApiError::new(500, "internal", "the admission worker stopped"))??;
    Ok((200, json!({ "cancelled": r })))
}

#[cfg(test)]
#[path = "http_tests.rs"]
mod tests;
