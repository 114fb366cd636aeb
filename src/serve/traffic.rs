//! `islc simulate-traffic`: Poisson arrivals over the routes against a running manager, then
//! the admitted vehicles replayed in the joint closed-loop adversarial simulation.
//!
//! 1. **Arrivals.** Requests arrive as a Poisson process of rate `R` per second of the clients'
//!    clock over `S` seconds (exponential gaps, route drawn uniformly), starting at the
//!    manager's latest answered time; they are sent one after another, as fast as the manager
//!    answers (it keeps no clock), each with `Prefer: respond-async`: one that waits for its
//!    solve is answered `202` and its answer polled while the next ones are sent. Each answer
//!    and each `POST`'s round-trip time is recorded.
//! 2. **Replay.** The admitted vehicles are decided again in process, in admission order (`seq`), each
//!    against the earlier ones still in the scene at its departure (the same shifted corridor
//!    cells as the manager's): the decision must be the manager's (else a *mismatch*), and the
//!    run hands back the vehicle's satisfaction and corridor tubes.
//! 3. **Adversarial simulation** (as `islc simulate --joint --adversarial`,
//!    [`crate::sim::adversarial`]): in scenario `k` each vehicle is an adversary with
//!    probability ½ (random admissible inputs inside its corridor, [`drive`]) or drives its
//!    satisfaction controller; every pair of an earlier adversary and a later
//!    satisfaction-driven vehicle must keep `clearance + both footprints` while both are in the
//!    scene, measured on their tracks in absolute time.

use super::admit::Routes;
use super::engine::{Answer, Path, Reservation, cells_hash, in_scene};
use crate::check::hir::Hir;
use crate::control::ValueTube;
use crate::hj::Grid;
use crate::sim::adversarial::{AdversarialScenario, AdversarialSummary, Marks, drive, summarize};
use crate::sim::joint::{Controller, JointVehicle, Track, draw_starts, pairs_where, simulate_vehicle};
use crate::sim::{Rng, SimSettings, Spec};
use serde::Serialize;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Settings of a traffic run.
#[derive(Clone, Debug)]
pub struct TrafficSettings {
    pub server: String,
    /// The manager's token, sent as `Authorization: Bearer` with each request.
    pub token: Option<String>,
    /// Arrivals per second of the clients' clock.
    pub rate: f64,
    /// Seconds of the clients' clock.
    pub duration: f64,
    pub seed: u64,
    /// Adversarial scenarios of the replay (0: no replay).
    pub scenarios: usize,
    pub substeps: usize,
    /// Progress lines on stderr while the requests are answered and the replay runs.
    pub progress: bool,
    /// Send each request when the clients' clock reaches its arrival (one second of the clock
    /// per second of wall time) instead of all of them at once: the answer latencies are then
    /// those of a manager that sees the traffic as it comes.
    pub real_time: bool,
}

/// `x` with three significant digits (`0.0112`, `3.40`, `1250`): a rate of one request a
/// minute is not "0.0".
pub fn significant(x: f64) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let decimals = (2 - x.abs().log10().floor() as i64).clamp(0, 12) as usize;
    format!("{x:.decimals$}")
}

/// Median, 95th percentile and maximum (seconds).
#[derive(Clone, Copy, Debug, Serialize, Default)]
pub struct Latency {
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

impl Latency {
    pub fn of(xs: &[f64]) -> Latency {
        if xs.is_empty() {
            return Latency::default();
        }
        let mut v = xs.to_vec();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
        Latency { median: q(0.5), p95: q(0.95), max: v[v.len() - 1] }
    }
}

/// What a traffic run measured.
#[derive(Clone, Debug, Serialize)]
pub struct TrafficReport {
    pub server: String,
    pub rate: f64,
    pub duration: f64,
    pub seed: u64,
    /// Whether the requests were sent in real time (`--real-time`) or all at once.
    pub real_time: bool,
    /// Seconds of the clients' clock from the start to the last arrival (in real time, the
    /// least wall time the run can take).
    pub last_arrival: f64,
    pub requests: usize,
    pub admitted: usize,
    pub refused: usize,
    /// Refusals with a suggested later departure.
    pub suggested: usize,
    /// Requests answered with an error (status and code).
    pub errors: Vec<String>,
    /// Wall seconds sending the requests, and answered requests per wall second.
    pub wall_seconds: f64,
    pub throughput: f64,
    /// Round trips seen by the client (of the `POST`: a request that waits for its solve is
    /// answered `202` at once and its answer polled).
    pub round_trip: Latency,
    /// Requests that waited for their solve (answered `202`, then polled).
    pub waited: usize,
    /// The manager's own decision times (`seconds` of the answers): all, admissions, refusals
    /// (a refusal includes the search for a later departure).
    pub decision: Latency,
    pub decision_admitted: Latency,
    pub decision_refused: Latency,
    /// Admissions the in-process replay decided differently (ids).
    pub mismatches: Vec<String>,
    /// Answers decided by the fast path (no solve), and the decision times of each path.
    pub fast: usize,
    pub decision_fast: Latency,
    pub decision_slow: Latency,
    /// Fast-path admissions that the solve, run besides in the replay, would have refused
    /// (`id: reason`): the price of the larger reservation is elsewhere (later vehicles), and
    /// each of these is sound by the fast path's own argument; listed to be seen.
    pub fast_only: Vec<String>,
    /// The adversarial replay (`None` without one).
    pub adversarial: Option<AdversarialSummary>,
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(3600)))
        .build()
        .into()
}

fn get_json(agent: &ureq::Agent, url: &str) -> Result<serde_json::Value, String> {
    let mut r = agent.get(url).call().map_err(|e| format!("GET {url}: {e}"))?;
    if r.status().as_u16() != 200 {
        return Err(format!("GET {url}: status {}", r.status().as_u16()));
    }
    r.body_mut().read_json().map_err(|e| format!("GET {url}: {e}"))
}

/// Drive the manager at `s.server` with Poisson arrivals over `routes`, then replay (see the
/// module documentation).
pub fn run(hir: &Hir, routes: &mut Routes, s: &TrafficSettings) -> Result<TrafficReport, String> {
    let agent = agent();
    let base = s.server.trim_end_matches('/');
    let health = get_json(&agent, &format!("{base}/health"))?;
    if health["status"] != "ready" {
        return Err(format!("the manager at {base} is not ready: {health}"));
    }
    let served = get_json(&agent, &format!("{base}/routes"))?;
    if served["scenario"].as_str() != Some(routes.scenario_key().as_str()) {
        return Err(format!(
            "the manager at {base} serves another scenario (file, grid or accuracy differ from this one's)"
        ));
    }
    let names: Vec<String> = routes.infos().into_iter().map(|r| r.name).collect();
    let listed = get_json(&agent, &format!("{base}/reservations"))?;
    let start = listed["latest"].as_f64().unwrap_or(0.0);
    // Arrivals.
    let mut rng = Rng::new(s.seed);
    let mut arrivals = Vec::new();
    let mut t = start;
    loop {
        let u = rng.unit().max(f64::MIN_POSITIVE);
        t += -u.ln() / s.rate;
        if t > start + s.duration {
            break;
        }
        let route = names[(rng.next_u64() % names.len() as u64) as usize].clone();
        arrivals.push((route, t));
    }
    let mut answers: Vec<Answer> = Vec::new();
    let mut errors = Vec::new();
    let mut round_trips = Vec::new();
    let sending = Instant::now();
    let mut said = Instant::now();
    let total = arrivals.len();
    if s.progress {
        if s.real_time {
            eprintln!(
                "simulate-traffic: {total} requests to send, each at its arrival, over {} s",
                s.duration
            );
        } else {
            eprintln!("simulate-traffic: {total} requests to send, one after another");
        }
    }
    let mut waiting: Vec<String> = Vec::new();
    let mut waited = 0;
    for (i, (route, t)) in arrivals.iter().enumerate() {
        if s.real_time {
            // Until the arrival, collect the answers of the requests that wait for their solve.
            let due = sending + Duration::from_secs_f64(t - start);
            while let Some(left) = due.checked_duration_since(Instant::now()) {
                collect(&agent, base, &mut waiting, &mut answers, &mut errors, false)?;
                std::thread::sleep(left.min(Duration::from_millis(50)));
            }
        }
        let body = serde_json::json!({ "route": route, "earliest_departure": t }).to_string();
        let sent = Instant::now();
        let mut post = agent
            .post(format!("{base}/requests"))
            .header("Content-Type", "application/json")
            .header("Prefer", "respond-async");
        if let Some(t) = &s.token {
            post = post.header("Authorization", format!("Bearer {t}"));
        }
        let mut r = post.send(&body).map_err(|e| format!("POST {base}/requests: {e}"))?;
        round_trips.push(sent.elapsed().as_secs_f64());
        let status = r.status().as_u16();
        let v: serde_json::Value = r.body_mut().read_json().map_err(|e| format!("an answer: {e}"))?;
        if status == 401 {
            return Err(match s.token {
                None => format!("the manager at {base} needs a token: give --token-file FILE or ISLC_TOKEN"),
                Some(_) => format!("the manager at {base} refused the token given"),
            });
        }
        match status {
            200 => answers.push(serde_json::from_value(v).map_err(|e| format!("an answer: {e}"))?),
            202 => {
                waited += 1;
                waiting.push(v["id"].as_str().ok_or("a 202 without an id")?.to_string());
            }
            _ => errors.push(format!("{status} {}", v["error"]["code"].as_str().unwrap_or("?"))),
        }
        // Answers of earlier requests that waited, as they come.
        collect(&agent, base, &mut waiting, &mut answers, &mut errors, false)?;
        // A line every 5 s (and after the last answer), with the rate so far and what is left.
        let done = i + 1;
        if s.progress && (said.elapsed() >= Duration::from_secs(5) || done == total) {
            let elapsed = sending.elapsed().as_secs_f64();
            // In real time the last request goes when the clock reaches its arrival.
            let eta = if s.real_time {
                (arrivals.last().map_or(0.0, |(_, t)| t - start) - elapsed).max(0.0)
            } else {
                elapsed / done as f64 * (total - done) as f64
            };
            eprintln!(
                "simulate-traffic: {done}/{total} sent, {} answered ({} admitted), {} waiting for a solve, {elapsed:.1} s, ETA {eta:.1} s",
                answers.len(),
                answers.iter().filter(|a| a.admitted).count(),
                waiting.len()
            );
            said = Instant::now();
        }
    }
    if s.progress && !waiting.is_empty() {
        eprintln!("simulate-traffic: all sent; waiting for {} solves, oldest first", waiting.len());
    }
    collect(&agent, base, &mut waiting, &mut answers, &mut errors, true)?;
    if s.progress {
        eprintln!(
            "simulate-traffic: {} of {total} answered ({} admitted), {} errors",
            answers.len(),
            answers.iter().filter(|a| a.admitted).count(),
            errors.len()
        );
    }
    // The admission order.
    answers.sort_by_key(|a| a.seq);
    let wall = sending.elapsed().as_secs_f64();
    let admitted: Vec<&Answer> = answers.iter().filter(|a| a.admitted).collect();
    let mut report = TrafficReport {
        server: base.to_string(),
        rate: s.rate,
        duration: s.duration,
        seed: s.seed,
        real_time: s.real_time,
        last_arrival: arrivals.last().map_or(0.0, |(_, t)| t - start),
        requests: arrivals.len(),
        admitted: admitted.len(),
        refused: answers.len() - admitted.len(),
        suggested: answers.iter().filter(|a| a.suggested_departure.is_some()).count(),
        errors,
        wall_seconds: wall,
        throughput: if wall > 0.0 { answers.len() as f64 / wall } else { 0.0 },
        round_trip: Latency::of(&round_trips),
        waited,
        decision: Latency::of(&answers.iter().map(|a| a.seconds).collect::<Vec<_>>()),
        decision_admitted: Latency::of(&admitted.iter().map(|a| a.seconds).collect::<Vec<_>>()),
        decision_refused: Latency::of(
            &answers.iter().filter(|a| !a.admitted).map(|a| a.seconds).collect::<Vec<_>>(),
        ),
        mismatches: Vec::new(),
        fast: answers.iter().filter(|a| a.path == Path::Fast).count(),
        decision_fast: Latency::of(
            &answers.iter().filter(|a| a.path == Path::Fast).map(|a| a.seconds).collect::<Vec<_>>(),
        ),
        decision_slow: Latency::of(
            &answers.iter().filter(|a| a.path == Path::Slow).map(|a| a.seconds).collect::<Vec<_>>(),
        ),
        fast_only: Vec::new(),
        adversarial: None,
    };
    if s.scenarios > 0 && admitted.len() >= 2 {
        if s.progress {
            eprintln!(
                "simulate-traffic: replaying the {} admitted vehicles in process, then {} adversarial scenarios",
                admitted.len(),
                s.scenarios
            );
        }
        let replayed = replay(hir, routes, &admitted, &listed)?;
        report.mismatches = replayed.mismatches;
        report.fast_only = replayed.fast_only;
        report.adversarial = Some(adversarial(&replayed.vehicles, &replayed.origins, hir.clearance, s));
    }
    Ok(report)
}

/// Poll the requests that wait for their solve (`GET /requests/{id}`), oldest first: their
/// solves end in that order. Without `all`, stop at the first still waiting; with it, until
/// none waits.
fn collect(
    agent: &ureq::Agent,
    base: &str,
    waiting: &mut Vec<String>,
    answers: &mut Vec<Answer>,
    errors: &mut Vec<String>,
    all: bool,
) -> Result<(), String> {
    while let Some(id) = waiting.first().cloned() {
        let url = format!("{base}/requests/{id}");
        let mut r = agent.get(&url).call().map_err(|e| format!("GET {url}: {e}"))?;
        let status = r.status().as_u16();
        let v: serde_json::Value = r.body_mut().read_json().map_err(|e| format!("GET {url}: {e}"))?;
        match status {
            202 if all => std::thread::sleep(Duration::from_millis(50)),
            202 => return Ok(()),
            200 => {
                answers.push(serde_json::from_value(v).map_err(|e| format!("an answer: {e}"))?);
                waiting.remove(0);
            }
            _ => {
                errors.push(format!("{status} {}", v["error"]["code"].as_str().unwrap_or("?")));
                waiting.remove(0);
            }
        }
    }
    Ok(())
}

/// What the replay found.
struct Replayed {
    /// The replayed vehicles and their origins (absolute departure-window time 0).
    vehicles: Vec<JointVehicle>,
    origins: Vec<f64>,
    /// The ids whose decision differs from the manager's.
    mismatches: Vec<String>,
    /// Fast-path admissions that the solve would have refused, with its reason.
    fast_only: Vec<String>,
}

/// The admitted vehicles decided again in process, with their tubes; the ids whose decision
/// differs from the manager's.
fn replay(
    hir: &Hir,
    routes: &mut Routes,
    admitted: &[&Answer],
    before: &serde_json::Value,
) -> Result<Replayed, String> {
    if before["reservations"].as_array().is_some_and(|a| !a.is_empty()) {
        return Err(
            "the manager had active reservations before this run: the replay cannot know their corridors \
                    (start it on a fresh database, or wait until they end)"
                .into(),
        );
    }
    let infos = routes.infos();
    let frame = routes.frame();
    let md = hir.model(hir.vehicles[0].model);
    let grid = Grid::new(&md.grid).map_err(|e| e.to_string())?;
    let position = md.model.position.ok_or("the model declares no position axes")?;
    let times: Vec<f64> = (0..frame.samples).map(|k| k as f64 * frame.step).collect();
    let mut active: Vec<Reservation> = Vec::new();
    let mut vehicles = Vec::new();
    let mut origins = Vec::new();
    let mut mismatches = Vec::new();
    let mut fast_only = Vec::new();
    for a in admitted {
        let r = infos.iter().position(|i| i.name == a.route).ok_or_else(|| format!("route {}", a.route))?;
        let t0 = a.earliest_departure;
        active.retain(|x| x.arrival[1] >= t0);
        let scene = in_scene(&active, t0, frame)?;
        let blockers: Vec<super::engine::Blocker<'_>> = scene
            .iter()
            .map(|(x, shift)| super::engine::Blocker {
                id: &x.id,
                route: x.route,
                cells: &x.cells,
                shift: *shift,
            })
            .collect();
        // The path the manager took: the fast one must find the same corridor clear (and the
        // solve, run besides, shows what the fast path admitted that it would not have).
        let out = if a.path == Path::Fast {
            let Some(fast) = routes.fast_admit(r, &blockers, true).map_err(|e| e.to_string())? else {
                mismatches.push(a.id.clone());
                continue;
            };
            let slow = routes.run(r, &blockers, false, false).map_err(|e| e.to_string())?;
            if !slow.decision.admitted {
                let why = slow.decision.reason.map_or("refused".to_string(), |x| x.message);
                fast_only.push(format!("{}: {why}", a.id));
            }
            fast
        } else {
            routes.run(r, &blockers, true, false).map_err(|e| e.to_string())?
        };
        let d = out.decision;
        let abs = |w: Option<[f64; 2]>| w.map(|[p, q]| [t0 + p, t0 + q]);
        let same = |x: Option<[f64; 2]>, y: Option<[f64; 2]>| match (x, y) {
            (Some(x), Some(y)) => (x[0] - y[0]).abs() < 1e-9 && (x[1] - y[1]).abs() < 1e-9,
            (None, None) => true,
            _ => false,
        };
        if !(d.admitted && same(abs(d.departure), a.departure) && same(abs(d.arrival), a.arrival)) {
            mismatches.push(a.id.clone());
            continue;
        }
        let (Some(cells), Some(tubes), Some(dep)) = (d.cells.clone(), out.tubes, d.departure) else {
            mismatches.push(a.id.clone());
            continue;
        };
        let (Some(sat), Some(cor)) = (tubes.satisfaction, tubes.corridor) else {
            mismatches.push(a.id.clone());
            continue;
        };
        let tube = |t: Arc<ndarray::ArrayD<f32>>| {
            ValueTube::new(grid.clone(), Arc::unwrap_or_clone(t), times.clone()).map_err(|e| e.to_string())
        };
        let v = &hir.vehicles[r];
        vehicles.push(JointVehicle {
            name: a.id.clone(),
            model: md.model.clone(),
            satisfaction: tube(sat)?,
            corridor: tube(cor)?,
            spec: Spec::of(hir, r).map_err(|e| e.message.clone())?,
            danger: None,
            entry: hir.set(v.entry).expr.clone(),
            departure: dep,
            arrival: d.arrival,
            position,
            footprint: v.footprint,
            cells_xy: Some((*cells).clone()),
            slack: None,
            margins: None,
        });
        origins.push(t0);
        active.push(Reservation {
            id: a.id.clone(),
            seq: a.seq,
            route: r,
            origin: t0,
            departure: a.departure.unwrap_or([t0, t0]),
            arrival: a.arrival.unwrap_or([t0, t0]),
            hash: cells_hash(&cells),
            cells,
        });
    }
    Ok(Replayed { vehicles, origins, mismatches, fast_only })
}

/// The adversarial scenarios over the replayed vehicles (tracks in absolute time).
fn adversarial(
    vehicles: &[JointVehicle],
    origins: &[f64],
    clearance: f64,
    s: &TrafficSettings,
) -> AdversarialSummary {
    let settings = SimSettings { substeps: s.substeps.max(1), ..SimSettings::default() };
    let mut rng = Rng::new(s.seed ^ 0x5EED);
    let starts = draw_starts(vehicles, s.scenarios, &mut rng, s.scenarios.max(1) * 20_000);
    let n = starts.iter().map(|x| x.1.len()).min().unwrap_or(0);
    let marks: Vec<Marks> = vehicles
        .iter()
        .map(|v| match &v.cells_xy {
            Some(c) => Marks::from_xy(c, &v.corridor, v.position),
            None => Marks::of(&v.corridor, v.position),
        })
        .collect();
    let scenarios: Vec<AdversarialScenario> = (0..n)
        .map(|k| {
            let mut rng = Rng::new(s.seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let adversary: Vec<bool> = vehicles.iter().map(|_| rng.next_u64().is_multiple_of(2)).collect();
            let mut tracks = Vec::new();
            let (mut trapped, mut trapped_why, mut rescued) = (Vec::new(), Vec::new(), Vec::new());
            for (i, v) in vehicles.iter().enumerate() {
                let (set, ref list) = starts[i];
                let (t0, z0) = &list[k];
                let tr = if adversary[i] {
                    let d = drive(v, &marks[i], *t0, z0, &mut rng, settings);
                    d.record(&v.name, &mut trapped, &mut trapped_why, &mut rescued);
                    d.trajectory
                } else {
                    simulate_vehicle(v, (set, *t0, z0), Controller::Satisfaction, settings, None).trajectory
                };
                let mut track = Track::of(&tr, v.position);
                track.t.iter_mut().for_each(|t| *t += origins[i]);
                tracks.push((v.name.as_str(), track, v.footprint));
            }
            let pairs = pairs_where(&tracks, clearance, |i, j| adversary[i] && !adversary[j]);
            AdversarialScenario {
                index: k,
                adversaries: adversary.iter().filter(|&&a| a).count(),
                trapped,
                trapped_why,
                rescued,
                pairs,
            }
        })
        .collect();
    summarize(vehicles, &scenarios, clearance, s.seed)
}

#[cfg(test)]
mod tests {
    use super::significant;

    #[test]
    fn rates_keep_three_significant_digits() {
        // `{:.1}` printed a manager deciding one request in 90 s as "0.0 requests/s".
        assert_eq!(significant(1.0 / 90.0), "0.0111");
        assert_eq!(significant(3.4), "3.40");
        assert_eq!(significant(1250.0), "1250");
        assert_eq!(significant(0.0), "0");
    }
}
