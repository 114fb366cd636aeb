//! The manager's state machine: routes, active reservations, the admission of one request at a
//! time, the situation cache and the suggestion of a later departure. It knows nothing of HTTP
//! (see [`super::http`]) and computes no tube itself: the [`Admission`] it is given decides one
//! newcomer against a list of shifted reservations ([`super::admit`] is the real one, built on
//! `verify`'s executor; unit tests use a fake).
//!
//! ## Frames and shifts
//! Every request has its own frame: time 0 of its route's windows and tubes is its
//! `earliest_departure` `t0`. A reservation admitted at origin `o` (its request's `t0`) has
//! corridor cells at `o + kΔt`. Seen from a newcomer's frame (origin `t0 ≥ o`), the
//! reservation's sample `k` is at `(k − d)Δt` with `d = (t0 − o)/Δt ≥ 0` ([`Shift::of`]). When
//! `d` is a whole number `w`, the newcomer's sample `j` is the reservation's sample `j + w`,
//! exactly as in a batch run. When it is not, the newcomer's sample `j` lies strictly between
//! the reservation's samples `⌊d⌋ + j` and `⌊d⌋ + j + 1`, and [`shift_cells`] marks both (see
//! there for why that keeps a batch verdict's guarantee).

use crate::results::{Reason, ReasonKind};
use ndarray::{Array3, Axis, Zip};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::{HashMap, VecDeque};
use std::sync::Arc;
use std::time::Instant;

/// A route: one `vehicle` declaration of the served file.
#[derive(Clone, Debug, Serialize)]
pub struct RouteInfo {
    pub name: String,
    pub model: String,
    /// Footprint radius (m).
    pub footprint: f64,
    /// The departure and arrival rules as written (relative to a request's departure time).
    pub departure: String,
    pub arrival: String,
}

/// The sampling every route shares.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Frame {
    pub samples: usize,
    pub step: f64,
}

impl Frame {
    pub fn horizon(&self) -> f64 {
        (self.samples.saturating_sub(1)) as f64 * self.step
    }
}

/// Relative times closer than this many samples to a whole number of samples count as that
/// number (f64 arithmetic on client times: `(12.6 − 12.0) / 0.2 = 2.9999999999999964`). At a
/// planar speed `v`, the error this admits is `v · 1e-9 Δt`, nine orders of magnitude below the
/// sampling margin `v Δt / 2` that every danger set already keeps.
pub const WHOLE_TOLERANCE: f64 = 1e-9;

/// A reservation's time offset as seen from a newcomer: `d = (t0 − o)/Δt` samples, as the
/// whole part and whether there is a fractional rest. Two situations with equal shifts give
/// equal danger sets, so this (not the seconds) is what the situation cache keys on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct Shift {
    pub whole: usize,
    pub fractional: bool,
}

impl Shift {
    /// The shift of a reservation `seconds ≥ 0` older than the newcomer (`None` when negative
    /// or not finite, which the manager never asks for).
    pub fn of(seconds: f64, step: f64) -> Option<Shift> {
        let d = seconds / step;
        if !d.is_finite() || d < -WHOLE_TOLERANCE {
            return None;
        }
        let r = d.round();
        if (d - r).abs() <= WHOLE_TOLERANCE * r.max(1.0) {
            return Some(Shift { whole: r as usize, fractional: false });
        }
        Some(Shift { whole: d.floor() as usize, fractional: true })
    }
}

/// A reservation's x–y corridor cells `[n_times, n_x, n_y]` (`≤ 0` marked) in the newcomer's
/// frame: sample `j` is the reservation's sample `j + w`, or, with a fractional shift, the
/// union of its samples `j + w` and `j + w + 1`; samples past the reservation's horizon are
/// empty (`big`).
///
/// Why the union is enough: the danger set a newcomer's sample `j` gets
/// (`verify::danger::danger_xy`) is built from the marks of its samples `j` and `j + 1`,
/// inflated by `v Δt / 2`, and must hold the higher vehicle during `[t_j, t_{j+1}]`. In the
/// reservation's frame that interval is `[j + d, j + 1 + d]Δt`, inside
/// `[j + w, j + w + 2]Δt`. At any time of it, the reservation is in one of its sample
/// intervals `[k, k+1]` with `k = j + w` or `j + w + 1`, hence within `v Δt / 2` of its marks
/// at `k` or `k + 1`: all of which are in the shifted marks of `j` (`j + w`, `j + w + 1`)
/// and `j + 1` (`j + w + 1`, `j + w + 2`). With a whole shift the shifted cells are the
/// reservation's own, so the danger set is exactly a batch run's.
pub fn shift_cells(cells: &Array3<f32>, shift: Shift, big: f32) -> Array3<f32> {
    let n = cells.len_of(Axis(0));
    let mut out = Array3::from_elem(cells.dim(), big);
    for j in 0..n {
        let k = j + shift.whole;
        if k >= n {
            break;
        }
        let mut plane = out.index_axis_mut(Axis(0), j);
        plane.assign(&cells.index_axis(Axis(0), k));
        if shift.fractional && k + 1 < n {
            Zip::from(&mut plane).and(cells.index_axis(Axis(0), k + 1)).for_each(|a, &b| *a = a.min(b));
        }
    }
    out
}

/// A reservation as the newcomer sees it.
pub struct Blocker<'a> {
    pub id: &'a str,
    pub route: usize,
    pub cells: &'a Arc<Array3<f32>>,
    pub shift: Shift,
}

/// The verdict on one newcomer (windows relative to its frame).
#[derive(Clone, Debug)]
pub struct Decision {
    pub admitted: bool,
    pub departure: Option<[f64; 2]>,
    pub arrival: Option<[f64; 2]>,
    pub reason: Option<Reason>,
    /// The newcomer's corridor cells (its frame), when admitted.
    pub cells: Option<Arc<Array3<f32>>>,
    /// Which path decided it.
    pub path: Path,
}

/// Which path decided a request ([`super::admit`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Path {
    /// The route's corridor without danger, clear of every reservation: no solve.
    Fast,
    /// The online pass and corridor against the reservations (answers recorded before the fast
    /// path existed read as this).
    #[default]
    Slow,
}

/// Decides one newcomer of `route` at the lowest priority, below `higher`. With `explain`, a
/// refusal's reason names the reservations that block (which may cost more); without, it may
/// name them all.
pub trait Admission: Send {
    fn decide(&mut self, route: usize, higher: &[Blocker<'_>], explain: bool) -> Result<Decision, String>;

    /// The fast path alone (no solve): `Some` when it admits `route` against `higher`; with
    /// `sub_windows` false only the route's whole departure window is tried. An admission
    /// without a fast path never decides here.
    fn fast(
        &mut self,
        route: usize,
        higher: &[Blocker<'_>],
        sub_windows: bool,
    ) -> Result<Option<Decision>, String> {
        let _ = (route, higher, sub_windows);
        Ok(None)
    }

    /// What a provisional hold reserves for a request of `route` while its solve runs: a
    /// decision whose corridor contains every corridor a solve against reservations can give
    /// the route (not admitted: no solve admits it). `None`: not known.
    fn hold(&mut self, route: usize) -> Result<Option<Decision>, String> {
        let _ = route;
        Ok(None)
    }

    /// Whether a vehicle of `route` with corridor cells `cells` keeps out of every corridor in
    /// `higher` (the fast path's test, for cells other than the route's own). An admission
    /// without one says no.
    fn clear(&mut self, route: usize, cells: &Array3<f32>, higher: &[Blocker<'_>]) -> Result<bool, String> {
        let _ = (route, cells, higher);
        Ok(false)
    }

    /// An admission of the same routes that decides on another thread (solves against
    /// reservations while this one answers the fast path). `None`: every solve runs in turn
    /// on the manager's own thread.
    fn twin(&self) -> Option<Box<dyn Admission>> {
        None
    }
}

impl Admission for Box<dyn Admission> {
    fn decide(&mut self, route: usize, higher: &[Blocker<'_>], explain: bool) -> Result<Decision, String> {
        (**self).decide(route, higher, explain)
    }
    fn fast(
        &mut self,
        route: usize,
        higher: &[Blocker<'_>],
        sub_windows: bool,
    ) -> Result<Option<Decision>, String> {
        (**self).fast(route, higher, sub_windows)
    }
    fn hold(&mut self, route: usize) -> Result<Option<Decision>, String> {
        (**self).hold(route)
    }
    fn clear(&mut self, route: usize, cells: &Array3<f32>, higher: &[Blocker<'_>]) -> Result<bool, String> {
        (**self).clear(route, cells, higher)
    }
    fn twin(&self) -> Option<Box<dyn Admission>> {
        (**self).twin()
    }
}

/// A request, as posted.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Request {
    pub route: String,
    pub earliest_departure: f64,
    #[serde(default)]
    pub id: Option<String>,
}

/// The answer to a request (absolute times on the clients' clock).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct Answer {
    pub id: String,
    /// Position in the admission order (1, 2, ...), over every answered request.
    pub seq: u64,
    pub route: String,
    pub earliest_departure: f64,
    pub admitted: bool,
    pub departure: Option<[f64; 2]>,
    pub arrival: Option<[f64; 2]>,
    pub reason: Option<Reason>,
    /// For a refusal: the earliest later departure (a whole number of samples after
    /// `earliest_departure`, within the horizon) that would be admitted against the same
    /// reservations, if there is one.
    pub suggested_departure: Option<f64>,
    /// Seconds spent deciding (the admission and the suggestion search).
    pub seconds: f64,
    /// Whether the decision came from the situation cache.
    pub cached: bool,
    /// Which path decided the admission (a cached decision keeps the path that computed it).
    #[serde(default)]
    pub path: Path,
}

/// An active reservation.
#[derive(Clone, Debug)]
pub struct Reservation {
    pub id: String,
    pub seq: u64,
    pub route: usize,
    /// Its request's `earliest_departure`: time 0 of its frame.
    pub origin: f64,
    pub departure: [f64; 2],
    pub arrival: [f64; 2],
    pub cells: Arc<Array3<f32>>,
    /// SHA-256 of the cells (the situation cache's name for them).
    pub hash: [u8; 32],
}

/// What `GET /reservations` lists.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ReservationView {
    pub id: String,
    pub seq: u64,
    pub route: String,
    pub departure: [f64; 2],
    pub arrival: [f64; 2],
}

/// A request the manager refuses to decide (a 4xx/5xx answer).
#[derive(Clone, Debug, PartialEq)]
pub struct ApiError {
    pub status: u16,
    pub code: &'static str,
    pub message: String,
}

impl ApiError {
    pub fn new(status: u16, code: &'static str, message: impl Into<String>) -> ApiError {
        ApiError { status, code, message: message.into() }
    }
}

/// SHA-256 of an array's values (little-endian f32) and shape.
pub fn cells_hash(cells: &Array3<f32>) -> [u8; 32] {
    let mut h = Sha256::new();
    for d in cells.shape() {
        h.update((*d as u64).to_le_bytes());
    }
    for v in cells.iter() {
        h.update(v.to_le_bytes());
    }
    h.finalize().into()
}

/// Where the manager writes what it decides (the database; a no-op in some unit tests).
pub trait Store: Send {
    /// Record one answer, the reservation it made (if admitted), the reservations that ended
    /// before it, and the latest time answered: all or nothing, durable when this returns.
    fn record(
        &mut self,
        answer: &Answer,
        admitted: Option<&Reservation>,
        expired: &[String],
        latest: f64,
    ) -> Result<(), String>;
    /// Record that a reservation was cancelled.
    fn cancel(&mut self, id: &str) -> Result<(), String>;
}

/// A store that keeps nothing: for in-process managers (replays, tests, benchmarks).
pub struct NoStore;

impl Store for NoStore {
    fn record(&mut self, _: &Answer, _: Option<&Reservation>, _: &[String], _: f64) -> Result<(), String> {
        Ok(())
    }
    fn cancel(&mut self, _: &str) -> Result<(), String> {
        Ok(())
    }
}

/// What a restarted manager starts from.
#[derive(Default)]
pub struct Restored {
    pub latest: Option<f64>,
    pub answers: Vec<Answer>,
    pub active: Vec<Reservation>,
}

/// Situation cache entries kept (the oldest is dropped first).
pub const SITUATION_CACHE_ENTRIES: usize = 512;

type SituationKey = (usize, bool, Vec<(usize, [u8; 32], Shift)>);

/// In a reason, each reservation named `from` becomes `to` (in `vehicles` and, between
/// backticks, in the message): the situation cache keeps reasons with placeholders `#k` for
/// the `k`-th reservation of the situation, since the same situation recurs with other ids.
fn rename(reason: &mut Reason, map: &[(String, String)]) {
    for v in &mut reason.vehicles {
        if let Some((_, to)) = map.iter().find(|(from, _)| from == v) {
            v.clone_from(to);
        }
    }
    for (from, to) in map {
        reason.message = reason.message.replace(&format!("`{from}`"), &format!("`{to}`"));
    }
}

/// What [`Manager::request`] gives: the answer, or that the request waits for a solve.
// Replies live for one hand-over between threads: boxing the answer would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    Answered(Answer),
    /// The request needs a solve ([`Manager::next_solve`]); its answer comes from
    /// [`Manager::finish`]. Until then a provisional hold stands for it (see [`Manager`]).
    Pending(PendingView),
}

/// A request waiting for its solve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PendingView {
    pub id: String,
    /// Its position in the admission order, given on arrival.
    pub seq: u64,
    pub route: String,
    pub earliest_departure: f64,
}

/// A request waiting for its solve, with the hold that stands for it.
struct Pending {
    view: PendingView,
    route: usize,
    started: Instant,
    /// The route's hold ([`Admission::hold`]: a corridor containing any its solve can give), as
    /// a reservation at the request's origin (`None`: the route is not admitted even alone).
    hold: Option<Reservation>,
}

/// One solve to run off the manager's thread ([`solve`]), against the reservations it must
/// keep out of: every active reservation earlier in the admission order.
#[derive(Clone, Debug)]
pub struct SolveJob {
    pub id: String,
    pub seq: u64,
    pub route: usize,
    pub t0: f64,
    pub reservations: Vec<Reservation>,
    pub frame: Frame,
    pub suggest_samples: usize,
}

/// What [`solve`] found.
#[derive(Clone, Debug)]
pub struct Solved {
    pub decision: Decision,
    pub suggested: Option<f64>,
}

/// The manager.
///
/// **Order.** Every request gets its place in the admission order (`seq`) when it arrives,
/// and is decided against every active reservation earlier in that order. Most are decided on
/// arrival. With an admission that has a [`Admission::twin`], a request that needs a solve
/// waits for it (answered by [`Manager::finish`]) while later requests are answered; until its
/// answer, a **provisional hold** stands for it ([`Admission::hold`]: its route's corridor
/// against no reservation with both windows widened to the horizon, which contains whatever
/// corridor the solve admits; [`Manager::finish`] checks that it does). A later
/// request is admitted on arrival only by the fast path over its whole window, clear of every
/// hold and reservation; otherwise it waits too. Solves run one at a time in the admission
/// order, each against the reservations earlier in the order, all decided by then (the holds
/// of later requests are not danger to it: those requests keep out of it). So any two admitted
/// vehicles were checked against each other in the order of their `seq`, the later one
/// against the earlier one's corridor or against a set containing it, as without holds.
pub struct Manager<A: Admission, S: Store> {
    admission: A,
    store: S,
    routes: Vec<RouteInfo>,
    frame: Frame,
    active: Vec<Reservation>,
    latest: Option<f64>,
    answers: HashMap<String, Answer>,
    next_seq: u64,
    memo: HashMap<SituationKey, Decision>,
    memo_order: VecDeque<SituationKey>,
    /// Samples after a refused request's departure that the suggestion search tries.
    suggest_samples: usize,
    /// Whether a request that needs a solve waits for it off the manager's thread.
    solve_aside: bool,
    /// Requests waiting for their solve, in the admission order; the first one's solve may
    /// be running ([`Manager::next_solve`]).
    pending: VecDeque<Pending>,
    solving: bool,
    /// Situation cache hits and misses.
    pub hits: u64,
    pub misses: u64,
}

impl<A: Admission, S: Store> Manager<A, S> {
    pub fn new(
        admission: A,
        store: S,
        routes: Vec<RouteInfo>,
        frame: Frame,
        restored: Restored,
        suggest_samples: usize,
    ) -> Self {
        let next_seq = restored.answers.iter().map(|a| a.seq).max().unwrap_or(0) + 1;
        Manager {
            admission,
            store,
            routes,
            frame,
            active: restored.active,
            latest: restored.latest,
            answers: restored.answers.into_iter().map(|a| (a.id.clone(), a)).collect(),
            next_seq,
            memo: HashMap::new(),
            memo_order: VecDeque::new(),
            suggest_samples,
            solve_aside: false,
            pending: VecDeque::new(),
            solving: false,
            hits: 0,
            misses: 0,
        }
    }

    /// Let requests that need a solve wait for it (run by [`solve`] with the admission's
    /// [`Admission::twin`], the answer given by [`Manager::finish`]) instead of deciding them
    /// in turn. The caller must then run every [`Manager::next_solve`].
    pub fn solve_aside(mut self, on: bool) -> Self {
        self.solve_aside = on && self.admission.twin().is_some();
        self
    }

    /// An admission for the thread that runs the solves, when they run aside.
    pub fn solver(&self) -> Option<Box<dyn Admission>> {
        if self.solve_aside { self.admission.twin() } else { None }
    }

    pub fn routes(&self) -> &[RouteInfo] {
        &self.routes
    }

    pub fn latest(&self) -> Option<f64> {
        self.latest
    }

    pub fn reservations(&self) -> Vec<ReservationView> {
        self.active
            .iter()
            .map(|r| ReservationView {
                id: r.id.clone(),
                seq: r.seq,
                route: self.routes[r.route].name.clone(),
                departure: r.departure,
                arrival: r.arrival,
            })
            .collect()
    }

    /// Each active reservation's id, origin (its request's `earliest_departure`) and corridor
    /// cells (`[n_samples, n_x, n_y]` in its frame), for the manager's page.
    pub fn reservation_cells(&self) -> Vec<(String, f64, Arc<Array3<f32>>)> {
        self.active.iter().map(|r| (r.id.clone(), r.origin, r.cells.clone())).collect()
    }

    /// The requests waiting for their solve, in the admission order.
    pub fn pending(&self) -> Vec<PendingView> {
        self.pending.iter().map(|p| p.view.clone()).collect()
    }

    /// The answer to request `id`, or that it waits (`None`: no such request).
    pub fn lookup(&self, id: &str) -> Option<Reply> {
        if let Some(a) = self.answers.get(id) {
            return Some(Reply::Answered(a.clone()));
        }
        self.pending.iter().find(|p| p.view.id == id).map(|p| Reply::Pending(p.view.clone()))
    }

    /// Decide a request, record it, and answer: [`Manager::submit`], with any solve it waits
    /// for run here (and the solves of the requests before it).
    pub fn request(&mut self, req: Request) -> Result<Answer, ApiError> {
        match self.submit(req)? {
            Reply::Answered(a) => Ok(a),
            Reply::Pending(p) => {
                self.run_solves()?;
                match self.lookup(&p.id) {
                    Some(Reply::Answered(a)) => Ok(a),
                    _ => Err(internal(format!("request `{}` was not answered", p.id))),
                }
            }
        }
    }

    /// Run every waiting solve here, in order (each request's answer is recorded).
    pub fn run_solves(&mut self) -> Result<(), ApiError> {
        while let Some(job) = self.next_solve() {
            let solved = solve(&mut self.admission, &job);
            self.finish(&job, solved)?;
        }
        Ok(())
    }

    /// Decide a request, record it, and answer (or, with solves aside, let it wait). A request
    /// whose id was answered before gets that answer again (a client retrying after a lost
    /// connection or a restart); one that waits is waiting still.
    pub fn submit(&mut self, req: Request) -> Result<Reply, ApiError> {
        if let Some(id) = &req.id {
            check_id(id)?;
            let before = match self.lookup(id) {
                Some(Reply::Answered(a)) => Some((a.route.clone(), a.earliest_departure, Reply::Answered(a))),
                Some(Reply::Pending(p)) => Some((p.route.clone(), p.earliest_departure, Reply::Pending(p))),
                None => None,
            };
            if let Some((route, t, reply)) = before {
                if route == req.route && t == req.earliest_departure {
                    return Ok(reply);
                }
                return Err(ApiError::new(
                    409,
                    "id-conflict",
                    format!("request `{id}` was answered before, for route {route} at {t}"),
                ));
            }
        }
        let Some(route) = self.routes.iter().position(|r| r.name == req.route) else {
            let names: Vec<&str> = self.routes.iter().map(|r| r.name.as_str()).collect();
            return Err(ApiError::new(
                404,
                "unknown-route",
                format!("no route `{}`; the routes are {}", req.route, names.join(", ")),
            ));
        };
        let t0 = req.earliest_departure;
        if !t0.is_finite() || t0.abs() > 1e12 {
            return Err(ApiError::new(
                400,
                "bad-time",
                "earliest_departure must be a finite number of seconds (|t| ≤ 1e12)",
            ));
        }
        if let Some(l) = self.latest
            && t0 < l
        {
            return Err(ApiError::new(
                409,
                "time-backwards",
                format!(
                    "earliest_departure {t0} is before {l}, the latest time already answered: time goes forward only"
                ),
            ));
        }
        let started = Instant::now();
        let seq = self.next_seq;
        let id = match req.id {
            Some(id) => id,
            None => {
                let mut n = seq;
                while self.answers.contains_key(&format!("r{n}"))
                    || self.pending.iter().any(|p| p.view.id == format!("r{n}"))
                {
                    n += 1;
                }
                format!("r{n}")
            }
        };
        if self.solve_aside {
            return self.arrive(id, seq, route, req.route, t0, started);
        }
        let (decision, cached) = self.decide(route, t0, true).map_err(internal)?;
        let suggested = if decision.admitted { None } else { self.suggest(route, t0)? };
        let answer = self.record(id, seq, route, req.route, t0, decision, suggested, cached, started)?;
        self.next_seq += 1;
        Ok(Reply::Answered(answer))
    }

    /// With solves aside: decide on arrival by the fast path (or the situation cache) when it
    /// can, else let the request wait behind a hold.
    fn arrive(
        &mut self,
        id: String,
        seq: u64,
        route: usize,
        name: String,
        t0: f64,
        started: Instant,
    ) -> Result<Reply, ApiError> {
        let holds = in_scene_of(self.pending.iter().filter_map(|p| p.hold.as_ref()), t0, self.frame)
            .map_err(internal)?;
        let decided = if holds.is_empty() {
            // No hold in the scene: as without solves aside, but no solve on this thread.
            self.decide_now(route, t0)?
        } else {
            // A hold stands for a corridor that will be smaller: the fast path over the
            // whole window only (which the real corridor then keeps clear of too), and no
            // situation cache (its entries were decided against final corridors).
            let mut scene = in_scene(&self.active, t0, self.frame).map_err(internal)?;
            scene.extend(holds);
            self.admission.fast(route, &blockers(&scene), false).map_err(internal)?.map(|d| (d, false))
        };
        self.next_seq += 1;
        // A refusal (from the situation cache) waits too: its suggestion needs solves.
        if let Some((decision, cached)) = decided.filter(|(d, _)| d.admitted) {
            let answer = self.record(id, seq, route, name, t0, decision, None, cached, started)?;
            return Ok(Reply::Answered(answer));
        }
        let hold = match self.admission.hold(route).map_err(internal)? {
            Some(Decision {
                admitted: true,
                departure: Some([d0, d1]),
                arrival: Some([a0, a1]),
                cells: Some(cells),
                ..
            }) => Some(Reservation {
                id: id.clone(),
                seq,
                route,
                origin: t0,
                departure: [t0 + d0, t0 + d1],
                arrival: [t0 + a0, t0 + a1],
                hash: cells_hash(&cells),
                cells,
            }),
            Some(Decision { admitted: false, .. }) => None,
            _ => return Err(internal("a route's hold is not known".into())),
        };
        self.latest = Some(self.latest.map_or(t0, |l| l.max(t0)));
        let view = PendingView { id, seq, route: name, earliest_departure: t0 };
        self.pending.push_back(Pending { view: view.clone(), route, started, hold });
        Ok(Reply::Pending(view))
    }

    /// The situation cache's decision, else the fast path's (no solve); `None`: it needs one.
    fn decide_now(&mut self, route: usize, t0: f64) -> Result<Option<(Decision, bool)>, ApiError> {
        let higher = in_scene(&self.active, t0, self.frame).map_err(internal)?;
        let (key, to_ids) = situation(route, true, &higher);
        if let Some(d) = cached(&self.memo, &key, &to_ids) {
            self.hits += 1;
            return Ok(Some((d, true)));
        }
        Ok(self.admission.fast(route, &blockers(&higher), true).map_err(internal)?.map(|d| (d, false)))
    }

    /// The next solve to run, when none is running and a request waits: against every active
    /// reservation earlier in the admission order (all decided by now).
    pub fn next_solve(&mut self) -> Option<SolveJob> {
        if self.solving {
            return None;
        }
        let p = self.pending.front()?;
        self.solving = true;
        Some(SolveJob {
            id: p.view.id.clone(),
            seq: p.view.seq,
            route: p.route,
            t0: p.view.earliest_departure,
            reservations: self.active.iter().filter(|r| r.seq < p.view.seq).cloned().collect(),
            frame: self.frame,
            suggest_samples: self.suggest_samples,
        })
    }

    /// Record the solve of the first waiting request and answer it.
    pub fn finish(&mut self, job: &SolveJob, solved: Result<Solved, String>) -> Result<Answer, ApiError> {
        if self.pending.front().is_none_or(|p| p.view.id != job.id) {
            return Err(internal(format!(
                "a solve for `{}`, which is not the first waiting request",
                job.id
            )));
        }
        self.solving = false;
        let p = self.pending.pop_front().ok_or_else(|| internal("no waiting request".into()))?;
        let mut solved = solved.map_err(internal)?;
        if let Ok(higher) = in_scene(&job.reservations, job.t0, self.frame) {
            let (key, to_ids) = situation(p.route, true, &higher);
            self.remember(key, &to_ids, &solved.decision);
        }
        // Later requests were admitted against the hold: the corridor must lie inside it, or
        // else each of them must keep out of the corridor itself (the fast path's test, with
        // the corridor seen from that request's frame).
        // (A route with no hold is not admitted even alone: a solve that admits it anyway is
        // held to the same test.)
        if let (true, Some(cells)) = (solved.decision.admitted, &solved.decision.cells)
            && !p.hold.as_ref().is_some_and(|hold| inside(cells, &hold.cells))
        {
            let mut meets = Vec::new();
            for r in self.active.iter().filter(|r| r.seq > p.view.seq) {
                let Some(shift) = Shift::of(r.origin - p.view.earliest_departure, self.frame.step) else {
                    continue;
                };
                if shift.whole >= self.frame.samples {
                    continue;
                }
                let corridor = Arc::clone(cells);
                let blocker = Blocker { id: &p.view.id, route: p.route, cells: &corridor, shift };
                if !self.admission.clear(r.route, &r.cells, &[blocker]).map_err(internal)? {
                    meets.push(r.id.clone());
                }
            }
            if !meets.is_empty() {
                let named: Vec<String> = meets.iter().map(|id| format!("`{id}`")).collect();
                solved = Solved {
                    decision: Decision {
                        admitted: false,
                        departure: None,
                        arrival: None,
                        reason: Some(Reason {
                            vehicles: meets,
                            ..Reason::new(
                                ReasonKind::Blocked,
                                format!(
                                    "its corridor reaches beyond the hold that stood for it while it waited, into the way of {}, admitted meanwhile",
                                    named.join(", ")
                                ),
                            )
                        }),
                        cells: None,
                        path: Path::Slow,
                    },
                    suggested: None,
                };
            }
        }
        self.record(
            p.view.id.clone(),
            p.view.seq,
            p.route,
            p.view.route.clone(),
            p.view.earliest_departure,
            solved.decision,
            solved.suggested,
            false,
            p.started,
        )
    }

    /// The earliest later departure (whole samples, within `suggest_samples`) that would be
    /// admitted against the same reservations.
    fn suggest(&mut self, route: usize, t0: f64) -> Result<Option<f64>, ApiError> {
        for m in 1..=self.suggest_samples {
            let t = t0 + m as f64 * self.frame.step;
            let (d, _) = self.decide(route, t, false).map_err(internal)?;
            if d.admitted {
                return Ok(Some(t));
            }
        }
        Ok(None)
    }

    /// Record a decision made for request `id` (place `seq`) and make its reservation.
    #[allow(clippy::too_many_arguments)]
    fn record(
        &mut self,
        id: String,
        seq: u64,
        route: usize,
        name: String,
        t0: f64,
        decision: Decision,
        suggested: Option<f64>,
        cached: bool,
        started: Instant,
    ) -> Result<Answer, ApiError> {
        // Reservations whose arrival window ended before t0 (and before every waiting
        // request's: its solve may still need them) have left the scene.
        let gone = self.pending.iter().map(|p| p.view.earliest_departure).fold(t0, f64::min);
        let expired: Vec<String> =
            self.active.iter().filter(|r| r.arrival[1] < gone).map(|r| r.id.clone()).collect();
        // A refusal reserves nothing and promises no window, whatever windows the verdict
        // computed on the way (a `grid` refusal can come with a departure window).
        let abs = |w: Option<[f64; 2]>| w.map(|[a, b]| [t0 + a, t0 + b]);
        let promised = |w: Option<[f64; 2]>| abs(w.filter(|_| decision.admitted));
        let answer = Answer {
            id: id.clone(),
            seq,
            route: name,
            earliest_departure: t0,
            admitted: decision.admitted,
            departure: promised(decision.departure),
            arrival: promised(decision.arrival),
            reason: decision.reason.clone().map(|mut r| {
                r.times = abs(r.times);
                r
            }),
            suggested_departure: suggested,
            seconds: started.elapsed().as_secs_f64(),
            cached,
            path: decision.path,
        };
        let reservation = match (&answer.departure, &answer.arrival, &decision.cells) {
            (Some(dep), Some(arr), Some(cells)) if decision.admitted => Some(Reservation {
                id: id.clone(),
                seq,
                route,
                origin: t0,
                departure: *dep,
                arrival: *arr,
                hash: cells_hash(cells),
                cells: cells.clone(),
            }),
            _ if decision.admitted => {
                return Err(internal("an admitted decision without windows or corridor cells".into()));
            }
            _ => None,
        };
        let latest = self.latest.map_or(t0, |l| l.max(t0));
        self.store
            .record(&answer, reservation.as_ref(), &expired, latest)
            .map_err(|e| ApiError::new(503, "database", format!("the answer could not be recorded: {e}")))?;
        self.latest = Some(latest);
        self.active.retain(|r| !expired.contains(&r.id));
        if let Some(r) = reservation {
            self.active.push(r);
        }
        self.answers.insert(id, answer.clone());
        Ok(answer)
    }

    /// Cancel an active reservation (its vehicle left, or will not come).
    pub fn cancel(&mut self, id: &str) -> Result<ReservationView, ApiError> {
        let Some(i) = self.active.iter().position(|r| r.id == id) else {
            if self.pending.iter().any(|p| p.view.id == id) {
                return Err(ApiError::new(
                    409,
                    "pending",
                    format!(
                        "request `{id}` is still being decided: cancel its reservation once it is answered"
                    ),
                ));
            }
            return Err(ApiError::new(404, "unknown-reservation", format!("no active reservation `{id}`")));
        };
        self.store.cancel(id).map_err(|e| {
            ApiError::new(503, "database", format!("the cancellation could not be recorded: {e}"))
        })?;
        let r = self.active.remove(i);
        Ok(ReservationView {
            id: r.id,
            seq: r.seq,
            route: self.routes[r.route].name.clone(),
            departure: r.departure,
            arrival: r.arrival,
        })
    }

    /// Keep a decision in the situation cache (its reason with the situation's marks).
    fn remember(&mut self, key: SituationKey, to_ids: &[(String, String)], d: &Decision) {
        if self.memo.contains_key(&key) {
            return;
        }
        if self.memo_order.len() >= SITUATION_CACHE_ENTRIES
            && let Some(old) = self.memo_order.pop_front()
        {
            self.memo.remove(&old);
        }
        self.memo_order.push_back(key.clone());
        let mut kept = d.clone();
        if let Some(r) = &mut kept.reason {
            let to_marks: Vec<(String, String)> =
                to_ids.iter().map(|(k, id)| (id.clone(), k.clone())).collect();
            rename(r, &to_marks);
        }
        self.memo.insert(key, kept);
    }

    /// The decision for a newcomer of `route` departing at `t0`, against the reservations
    /// still in the scene then; from the situation cache when the same route met the same
    /// corridors at the same shifts before.
    fn decide(&mut self, route: usize, t0: f64, explain: bool) -> Result<(Decision, bool), String> {
        let higher = in_scene(&self.active, t0, self.frame)?;
        let (key, to_ids) = situation(route, explain, &higher);
        if let Some(d) = cached(&self.memo, &key, &to_ids) {
            self.hits += 1;
            return Ok((d, true));
        }
        self.misses += 1;
        let d = decide_against(&mut self.admission, route, &higher, explain, self.frame)?;
        self.remember(key, &to_ids, &d);
        Ok((d, false))
    }
}

/// A decision from the situation cache, renamed to this situation's ids.
fn cached(
    memo: &HashMap<SituationKey, Decision>,
    key: &SituationKey,
    to_ids: &[(String, String)],
) -> Option<Decision> {
    let mut d = memo.get(key)?.clone();
    if let Some(r) = &mut d.reason {
        rename(r, to_ids);
    }
    Some(d)
}

/// The situation cache's key of a newcomer of `route` among `higher`, and the map from its
/// marks `#k` to the ids of the situation's reservations.
fn situation(
    route: usize,
    explain: bool,
    higher: &[(&Reservation, Shift)],
) -> (SituationKey, Vec<(String, String)>) {
    let mut higher: Vec<&(&Reservation, Shift)> = higher.iter().collect();
    higher.sort_by_key(|(r, s)| (r.route, r.hash, *s));
    let key: Vec<(usize, [u8; 32], Shift)> = higher.iter().map(|(r, s)| (r.route, r.hash, *s)).collect();
    // `#k` ↔ the id of the situation's `k`-th reservation.
    let to_ids = higher.iter().enumerate().map(|(k, (r, _))| (format!("#{k}"), r.id.clone())).collect();
    ((route, explain, key), to_ids)
}

/// The reservations of a scene as an admission reads them.
fn blockers<'a, 'b: 'a>(scene: impl IntoIterator<Item = &'a (&'b Reservation, Shift)>) -> Vec<Blocker<'a>> {
    scene
        .into_iter()
        .map(|(r, s)| Blocker { id: &r.id, route: r.route, cells: &r.cells, shift: *s })
        .collect()
}

/// The admission's decision on a newcomer of `route` among `higher`, its cells checked.
fn decide_against<A: Admission + ?Sized>(
    admission: &mut A,
    route: usize,
    higher: &[(&Reservation, Shift)],
    explain: bool,
    frame: Frame,
) -> Result<Decision, String> {
    let mut higher: Vec<&(&Reservation, Shift)> = higher.iter().collect();
    higher.sort_by_key(|(r, s)| (r.route, r.hash, *s));
    let d = admission.decide(route, &blockers(higher), explain)?;
    if let Some(c) = &d.cells
        && c.len_of(Axis(0)) != frame.samples
    {
        return Err(format!("corridor cells with {} samples, expected {}", c.len_of(Axis(0)), frame.samples));
    }
    Ok(d)
}

/// Run a waiting request's solve (on any thread): its decision against the job's
/// reservations, and for a refusal the earliest later departure that would be admitted
/// against them.
pub fn solve<A: Admission + ?Sized>(admission: &mut A, job: &SolveJob) -> Result<Solved, String> {
    let higher = in_scene(&job.reservations, job.t0, job.frame)?;
    let decision = decide_against(admission, job.route, &higher, true, job.frame)?;
    let mut suggested = None;
    if !decision.admitted {
        for m in 1..=job.suggest_samples {
            let t = job.t0 + m as f64 * job.frame.step;
            let higher = in_scene(&job.reservations, t, job.frame)?;
            if decide_against(admission, job.route, &higher, false, job.frame)?.admitted {
                suggested = Some(t);
                break;
            }
        }
    }
    Ok(Solved { decision, suggested })
}

/// The reservations still in the scene for a newcomer departing at `t0` (their arrival
/// window has not ended and their horizon reaches `t0`), with their shifts.
pub fn in_scene(active: &[Reservation], t0: f64, frame: Frame) -> Result<Vec<(&Reservation, Shift)>, String> {
    in_scene_of(active.iter(), t0, frame)
}

fn in_scene_of<'a>(
    reservations: impl Iterator<Item = &'a Reservation>,
    t0: f64,
    frame: Frame,
) -> Result<Vec<(&'a Reservation, Shift)>, String> {
    let mut out = Vec::new();
    for r in reservations.filter(|r| r.arrival[1] >= t0) {
        let shift = Shift::of(t0 - r.origin, frame.step).ok_or("a reservation departs after the newcomer")?;
        if shift.whole < frame.samples {
            out.push((r, shift));
        }
    }
    Ok(out)
}

/// Whether every cell `cells` marks (`≤ 0`) is marked in `hold` too (same shape).
fn inside(cells: &Array3<f32>, hold: &Array3<f32>) -> bool {
    cells.shape() == hold.shape() && Zip::from(cells).and(hold).all(|&c, &h| c > 0.0 || h <= 0.0)
}

fn internal(msg: String) -> ApiError {
    ApiError::new(500, "internal", format!("the admission failed: {msg}"))
}

/// Ids are 1 to 64 characters of `A-Z a-z 0-9 . _ -`, other than `.` and `..` (they appear in
/// URLs, where a client resolves those two as path segments before it sends the request).
pub fn check_id(id: &str) -> Result<(), ApiError> {
    let ok = !id.is_empty()
        && id.len() <= 64
        && id != "."
        && id != ".."
        && id.bytes().all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-'));
    if ok {
        Ok(())
    } else {
        Err(ApiError::new(400, "bad-id", "an id is 1 to 64 characters of A-Z a-z 0-9 . _ -, not `.` or `..`"))
    }
}
