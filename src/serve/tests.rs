//! The manager's state machine, database and HTTP layer, with a fake admission (the real one
//! is tested end to end in `tests/serve_e2e.rs`).

use super::db::{Db, DbError};
use super::engine::*;
use super::http::{BODY_LIMIT, Server};
use crate::results::{Reason, ReasonKind};
use ndarray::Array3;
use serde_json::{Value, json};
use std::sync::Arc;

const SAMPLES: usize = 11;
const STEP: f64 = 0.2;

/// Route `i` marks cell `(0, i % 2)` from sample 2 to 5. A newcomer is refused when the
/// sample 0 of some shifted reservation marks its own column.
struct Fake {
    calls: usize,
}

impl Admission for Fake {
    fn decide(&mut self, route: usize, higher: &[Blocker<'_>], _explain: bool) -> Result<Decision, String> {
        self.calls += 1;
        let mut cells = Array3::from_elem((SAMPLES, 1, 2), 1.0f32);
        for k in 2..=5 {
            cells[[k, 0, route % 2]] = -1.0;
        }
        for b in higher {
            let shifted = shift_cells(b.cells, b.shift, 1.0);
            if shifted[[0, 0, route % 2]] <= 0.0 {
                return Ok(Decision {
                    admitted: false,
                    departure: None,
                    arrival: None,
                    reason: Some(Reason {
                        vehicles: vec![b.id.to_string()],
                        times: Some([0.0, 0.2]),
                        ..Reason::new(ReasonKind::Blocked, format!("blocked by `{}`", b.id))
                    }),
                    cells: None,
                    path: Path::Slow,
                });
            }
        }
        Ok(Decision {
            admitted: true,
            departure: Some([0.0, 0.4]),
            arrival: Some([0.6, 1.0]),
            reason: None,
            cells: Some(Arc::new(cells)),
            path: Path::Slow,
        })
    }
}

fn routes() -> Vec<RouteInfo> {
    ["A", "B", "C"]
        .iter()
        .map(|n| RouteInfo {
            name: n.to_string(),
            model: "m".into(),
            footprint: 0.0,
            departure: "within 0.4 s".into(),
            arrival: "within 0.4 s".into(),
        })
        .collect()
}

fn frame() -> Frame {
    Frame { samples: SAMPLES, step: STEP }
}

fn manager<S: Store>(store: S, restored: Restored) -> Manager<Fake, S> {
    Manager::new(Fake { calls: 0 }, store, routes(), frame(), restored, SAMPLES - 1)
}

fn req(route: &str, t: f64, id: Option<&str>) -> Request {
    Request { route: route.into(), earliest_departure: t, id: id.map(String::from) }
}

#[test]
fn shifts_are_whole_up_to_float_noise_and_fractional_otherwise() {
    assert_eq!(Shift::of(12.6 - 12.0, 0.2), Some(Shift { whole: 3, fractional: false }));
    assert_eq!(Shift::of(0.0, 0.2), Some(Shift { whole: 0, fractional: false }));
    assert_eq!(Shift::of(0.5, 0.2), Some(Shift { whole: 2, fractional: true }));
    assert_eq!(Shift::of(0.21, 0.2), Some(Shift { whole: 1, fractional: true }));
    assert_eq!(Shift::of(-1.0, 0.2), None);
    assert_eq!(Shift::of(f64::NAN, 0.2), None);
}

#[test]
fn shifted_cells_are_the_reservations_own_or_the_union_of_two_neighbours() {
    let mut c = Array3::from_elem((5, 1, 3), 1.0f32);
    for k in 0..5 {
        c[[k, 0, k % 3]] = -(k as f32) - 1.0;
    }
    let whole = shift_cells(&c, Shift { whole: 2, fractional: false }, 9.0);
    for j in 0..3 {
        assert_eq!(whole.index_axis(ndarray::Axis(0), j), c.index_axis(ndarray::Axis(0), j + 2));
    }
    assert!(whole.index_axis(ndarray::Axis(0), 3).iter().all(|&v| v == 9.0));
    let frac = shift_cells(&c, Shift { whole: 1, fractional: true }, 9.0);
    // Sample 0 = union of samples 1 and 2: marks at columns 1 and 2.
    assert_eq!(frac[[0, 0, 1]], -2.0);
    assert_eq!(frac[[0, 0, 2]], -3.0);
    assert_eq!(frac[[0, 0, 0]], 1.0);
    // The last sample of the reservation has no neighbour after it: its own marks.
    assert_eq!(frac[[3, 0, 1]], -5.0);
    assert!(frac.index_axis(ndarray::Axis(0), 4).iter().all(|&v| v == 9.0));
}

fn close(w: Option<[f64; 2]>, want: [f64; 2]) -> bool {
    w.is_some_and(|w| (w[0] - want[0]).abs() < 1e-9 && (w[1] - want[1]).abs() < 1e-9)
}

#[test]
fn requests_are_admitted_in_order_refused_with_a_suggestion_and_expire() {
    let mut m = manager(NoStore, Restored::default());
    let a = m.request(req("A", 10.0, None)).expect("answered");
    assert!(a.admitted);
    assert_eq!((a.id.as_str(), a.seq), ("r1", 1));
    assert!(close(a.departure, [10.0, 10.4]) && close(a.arrival, [10.6, 11.0]), "{a:?}");
    // B is in the other column: admitted at the same time.
    assert!(m.request(req("B", 10.0, Some("b1"))).expect("answered").admitted);
    // C shares A's column: refused at 10.4 (A's marks at samples 2..5, shifted by 2); the
    // first later sample-aligned departure that would be admitted is at shift 6: 11.2.
    let c = m.request(req("C", 10.4, None)).expect("answered");
    assert!(!c.admitted);
    assert_eq!(c.reason.as_ref().map(|r| r.message.as_str()), Some("blocked by `r1`"));
    let s = c.suggested_departure.expect("a later departure");
    assert!((s - 11.2).abs() < 1e-9, "{s}");
    // Time goes forward only.
    let e = m.request(req("A", 10.3, None)).expect_err("backwards");
    assert_eq!((e.status, e.code), (409, "time-backwards"));
    let e = m.request(req("Z", 12.0, None)).expect_err("unknown");
    assert_eq!((e.status, e.code), (404, "unknown-route"));
    let e = m.request(req("A", f64::INFINITY, None)).expect_err("inf");
    assert_eq!(e.code, "bad-time");
    let e = m.request(req("A", 12.0, Some("a b"))).expect_err("bad id");
    assert_eq!(e.code, "bad-id");
    assert_eq!(m.reservations().len(), 2);
    // After A's and B's arrival windows end (11.0) both expire.
    let late = m.request(req("C", 11.2, None)).expect("answered");
    assert!(late.admitted);
    let ids: Vec<String> = m.reservations().into_iter().map(|r| r.id).collect();
    assert_eq!(ids, vec![late.id.clone()]);
}

#[test]
fn a_fractional_shift_counts_the_later_neighbouring_sample_too() {
    // A whole shift of 1: A's sample 1 (unmarked) is the newcomer's sample 0.
    let mut m = manager(NoStore, Restored::default());
    m.request(req("A", 0.0, None)).expect("answered");
    assert!(m.request(req("C", 0.2, None)).expect("answered").admitted);
    // 1.5 samples: between A's samples 1 and 2, and sample 2 is marked.
    let mut m = manager(NoStore, Restored::default());
    m.request(req("A", 0.0, None)).expect("answered");
    assert!(!m.request(req("C", 0.3, None)).expect("answered").admitted);
}

#[test]
fn a_retried_id_gets_its_answer_again_and_a_different_request_under_it_is_a_conflict() {
    let mut m = manager(NoStore, Restored::default());
    let a = m.request(req("A", 1.0, Some("v-1"))).expect("answered");
    let again = m.request(req("A", 1.0, Some("v-1"))).expect("answered");
    assert_eq!(a, again);
    let e = m.request(req("B", 1.0, Some("v-1"))).expect_err("conflict");
    assert_eq!((e.status, e.code), (409, "id-conflict"));
    // An automatic id never takes a client's.
    let b = m.request(req("B", 1.0, Some("r2"))).expect("answered");
    let c = m.request(req("C", 2.4, None)).expect("answered");
    assert_eq!(b.seq, 2);
    assert_ne!(c.id, "r2");
}

#[test]
fn identical_situations_up_to_a_time_shift_hit_the_situation_cache() {
    let mut m = manager(NoStore, Restored::default());
    let a = m.request(req("A", 0.0, None)).expect("answered");
    assert!(!a.cached);
    let b = m.request(req("B", 0.6, None)).expect("answered");
    assert!(b.admitted && !b.cached);
    // 10 s later (both expired), the same pair at the same relative shift.
    let a2 = m.request(req("A", 10.0, None)).expect("answered");
    assert!(a2.cached, "A alone again");
    let b2 = m.request(req("B", 10.6, None)).expect("answered");
    assert!(b2.cached, "B 3 samples after an A whose corridor is the same");
    assert!(close(a2.departure, [10.0, 10.4]) && close(b2.arrival, [11.2, 11.6]));
    assert_eq!((m.hits, m.misses), (2, 2));
}

#[test]
fn a_cached_refusal_names_the_reservations_of_its_own_situation_at_absolute_times() {
    let mut m = manager(NoStore, Restored::default());
    m.request(req("A", 0.0, Some("first"))).expect("answered");
    let c = m.request(req("C", 0.4, None)).expect("answered");
    let r = c.reason.expect("a reason");
    assert_eq!((r.vehicles, r.message.as_str()), (vec!["first".to_string()], "blocked by `first`"));
    assert!(close(r.times, [0.4, 0.6]), "{:?}", r.times);
    // The same situation 10 s later, with another reservation's id: from the cache.
    m.request(req("A", 10.0, Some("second"))).expect("answered");
    let c = m.request(req("C", 10.4, None)).expect("answered");
    assert!(c.cached);
    let r = c.reason.expect("a reason");
    assert_eq!((r.vehicles, r.message.as_str()), (vec!["second".to_string()], "blocked by `second`"));
    assert!(close(r.times, [10.4, 10.6]), "{:?}", r.times);
}

#[test]
fn cancelled_reservations_stop_blocking() {
    let mut m = manager(NoStore, Restored::default());
    let a = m.request(req("A", 0.0, None)).expect("answered");
    assert!(!m.request(req("C", 0.4, None)).expect("answered").admitted);
    assert_eq!(m.cancel(&a.id).expect("cancelled").id, a.id);
    assert_eq!(m.cancel(&a.id).expect_err("gone").code, "unknown-reservation");
    assert!(m.request(req("C", 0.6, None)).expect("answered").admitted);
}

#[test]
fn the_database_restores_reservations_answers_and_the_latest_time() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("m.db");
    let answers: Vec<Answer>;
    {
        let db = Db::open(&path, "scenario-1").expect("open");
        let restored = db.restore(|n| routes().iter().position(|r| r.name == n)).expect("restore");
        let mut m = manager(db, restored);
        answers = vec![
            m.request(req("A", 0.0, None)).expect("answered"),
            m.request(req("C", 0.4, None)).expect("answered"),
            m.request(req("B", 0.6, Some("x"))).expect("answered"),
        ];
        m.cancel("x").expect("cancelled");
    }
    let db = Db::open(&path, "scenario-1").expect("reopen");
    let restored = db.restore(|n| routes().iter().position(|r| r.name == n)).expect("restore");
    assert_eq!(restored.latest, Some(0.6));
    assert_eq!(restored.answers, answers);
    let active: Vec<&str> = restored.active.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(active, vec!["r1"], "B was cancelled, C refused");
    let mut m = manager(db, restored);
    // Same answers after the restart: the retry, and a new request that A still blocks.
    assert_eq!(m.request(req("A", 0.0, Some("r1"))).expect("replayed"), answers[0]);
    assert_eq!(m.request(req("C", 0.6, None)).map(|a| (a.admitted, a.seq)), Ok((false, 4)));
    assert_eq!(m.request(req("A", 0.3, None)).expect_err("backwards").code, "time-backwards");
    drop(m);
    assert!(matches!(Db::open(&path, "scenario-2"), Err(DbError::OtherScenario)));
}

#[test]
fn a_corrupted_reservation_is_reported_not_trusted() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("m.db");
    {
        let db = Db::open(&path, "s").expect("open");
        let mut m = manager(db, Restored::default());
        m.request(req("A", 0.0, None)).expect("answered");
    }
    let conn = rusqlite::Connection::open(&path).expect("open");
    conn.execute("UPDATE reservations SET cells = zeroblob(length(cells))", []).expect("update");
    drop(conn);
    let db = Db::open(&path, "s").expect("open");
    let err = db.restore(|_| Some(0)).err().expect("damaged");
    assert!(err.to_string().contains("checksum"), "{err}");
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder().http_status_as_error(false).build().into()
}

fn call(agent: &ureq::Agent, method: &str, url: &str, body: Option<&str>) -> (u16, String) {
    let resp = match (method, body) {
        ("GET", _) => agent.get(url).call(),
        ("DELETE", _) => agent.delete(url).call(),
        (_, Some(b)) => agent.post(url).header("Content-Type", "application/json").send(b),
        _ => agent.post(url).send_empty(),
    };
    let mut resp = resp.expect("a response");
    let status = resp.status().as_u16();
    (status, resp.body_mut().read_to_string().unwrap_or_default())
}

fn error_code(body: &str) -> String {
    let v: Value = serde_json::from_str(body).expect("JSON error body");
    v["error"]["code"].as_str().expect("a code").to_string()
}

#[test]
fn the_http_api_answers_every_endpoint_and_every_bad_request_with_a_json_error() {
    let server = Server::start("127.0.0.1:0", 4).expect("listen");
    let base = format!("http://{}", server.addr());
    let shared = server.shared();
    shared.set_routes(routes(), frame(), "test".into());
    shared.set_progress(1, 3, "A");
    let ag = agent();
    let (s, body) = call(&ag, "GET", &format!("{base}/health"), None);
    let h: Value = serde_json::from_str(&body).expect("json");
    assert_eq!((s, h["status"].as_str(), h["progress"]["total"].as_u64()), (200, Some("loading"), Some(3)));
    let (s, body) =
        call(&ag, "POST", &format!("{base}/requests"), Some(r#"{"route":"A","earliest_departure":0}"#));
    assert_eq!((s, error_code(&body).as_str()), (503, "loading"));
    let stopper = server.stopper();
    let worker = std::thread::spawn(move || server.serve(manager(NoStore, Restored::default())));
    let ready = (0..200).any(|_| {
        let (_, b) = call(&ag, "GET", &format!("{base}/health"), None);
        std::thread::sleep(std::time::Duration::from_millis(10));
        b.contains("\"ready\"")
    });
    assert!(ready);
    let (s, body) = call(&ag, "GET", &format!("{base}/routes"), None);
    let r: Value = serde_json::from_str(&body).expect("json");
    assert_eq!((s, r["routes"][1]["name"].as_str(), r["samples"].as_u64()), (200, Some("B"), Some(11)));
    let post = |b: &str| call(&ag, "POST", &format!("{base}/requests"), Some(b));
    let (s, body) = post(r#"{"route":"A","earliest_departure":1.0,"id":"a"}"#);
    let a: Answer = serde_json::from_str(&body).expect("an answer");
    assert_eq!((s, a.admitted), (200, true));
    assert!(close(a.departure, [1.0, 1.4]));
    let (s, body) = post(r#"{"route":"C","earliest_departure":1.4}"#);
    let c: Value = serde_json::from_str(&body).expect("json");
    assert_eq!((s, &c["admitted"], &c["reason"]["kind"]), (200, &json!(false), &json!("blocked")));
    for (body, status, code) in [
        (r#"{"route":"A","earliest_departure":"#, 400, "malformed-json"),
        ("not json", 400, "malformed-json"),
        (r#"{"route":"A"}"#, 400, "bad-request"),
        (r#"{"route":"A","earliest_departure":2,"colour":"red"}"#, 400, "bad-request"),
        (r#"{"route":"Q","earliest_departure":2}"#, 404, "unknown-route"),
        (r#"{"route":"A","earliest_departure":0.5}"#, 409, "time-backwards"),
        (r#"{"route":"A","earliest_departure":1e300}"#, 400, "bad-time"),
    ] {
        let (s, b) = post(body);
        assert_eq!((s, error_code(&b)), (status, code.to_string()), "{body}");
    }
    let big = format!(r#"{{"route":"A","earliest_departure":2,"id":"{}"}}"#, "x".repeat(BODY_LIMIT));
    let (s, b) = post(&big);
    assert_eq!((s, error_code(&b).as_str()), (413, "body-too-large"));
    let (s, b) = call(&ag, "GET", &format!("{base}/nowhere"), None);
    assert_eq!((s, error_code(&b).as_str()), (404, "not-found"));
    let (s, b) = call(&ag, "DELETE", &format!("{base}/routes"), None);
    assert_eq!((s, error_code(&b).as_str()), (405, "method-not-allowed"));
    let (s, body) = call(&ag, "GET", &format!("{base}/reservations"), None);
    let list: Value = serde_json::from_str(&body).expect("json");
    assert_eq!((s, list["reservations"][0]["id"].as_str()), (200, Some("a")));
    let (s, b) = call(&ag, "DELETE", &format!("{base}/reservations/nope"), None);
    assert_eq!((s, error_code(&b).as_str()), (404, "unknown-reservation"));
    let (s, _) = call(&ag, "DELETE", &format!("{base}/reservations/a"), None);
    assert_eq!(s, 200);
    let (_, body) = call(&ag, "GET", &format!("{base}/reservations"), None);
    assert!(body.contains("[]"), "{body}");
    let (s, text) = call(&ag, "GET", &format!("{base}/metrics"), None);
    assert_eq!(s, 200);
    for line in [
        "islc_admissions_total 1",
        "islc_refusals_total 1",
        "islc_admission_seconds_count 2",
        "islc_http_errors_total{code=\"time-backwards\"} 1",
        "islc_http_requests_total{endpoint=\"requests\"} 11",
        "# TYPE islc_admission_seconds histogram",
    ] {
        assert!(text.lines().any(|l| l == line), "missing `{line}` in\n{text}");
    }
    stopper.stop();
    worker.join().expect("the worker ends");
}

/// An answer's JSON without what a restart may change: the time spent deciding and whether the
/// situation cache (memory only) decided it.
fn decided(a: &Answer) -> String {
    serde_json::to_string(&Answer { seconds: 0.0, cached: false, ..a.clone() }).expect("json")
}

/// One step of a client: a new request (route, seconds after the previous one, an arbitrary
/// fraction), or the retry of an earlier id; `restart`: the manager restarts before it.
#[derive(Clone, Debug)]
enum Step {
    New { route: usize, samples: u8, fraction: f64, restart: bool },
    Retry { back: usize, restart: bool },
}

fn steps() -> impl proptest::strategy::Strategy<Value = Vec<Step>> {
    use proptest::prelude::*;
    let step = prop_oneof![
        3 => (0usize..3, 0u8..8, 0.0f64..1.0, proptest::bool::weighted(0.3))
            .prop_map(|(route, samples, fraction, restart)| Step::New { route, samples, fraction, restart }),
        1 => (0usize..8, proptest::bool::weighted(0.5)).prop_map(|(back, restart)| Step::Retry { back, restart }),
    ];
    proptest::collection::vec(step, 1..14)
}

/// Run `steps` against a database in `dir`, restarting where a step says so when `restarts`;
/// every answer, retries included.
fn answers_of(steps: &[Step], dir: &std::path::Path, restarts: bool) -> Vec<Answer> {
    let path = dir.join("m.db");
    let open = || {
        let db = Db::open(&path, "s").expect("open");
        let restored = db.restore(|n| routes().iter().position(|r| r.name == n)).expect("restore");
        manager(db, restored)
    };
    let mut m = open();
    let mut t = 0.0f64;
    let mut out: Vec<Answer> = Vec::new();
    let mut asked: Vec<Request> = Vec::new();
    for (i, s) in steps.iter().enumerate() {
        let restart = match s {
            Step::New { restart, .. } | Step::Retry { restart, .. } => *restart,
        };
        if restarts && restart {
            drop(m);
            m = open();
        }
        let r = match s {
            Step::New { route, samples, fraction, .. } => {
                // Sums of steps and arbitrary fractions: times with all 17 digits.
                t += f64::from(*samples) * STEP + fraction;
                let r = req(["A", "B", "C"][*route], t, Some(&format!("v{i}")));
                asked.push(r.clone());
                r
            }
            Step::Retry { back, .. } if !asked.is_empty() => {
                asked[asked.len() - 1 - back % asked.len()].clone()
            }
            Step::Retry { .. } => continue,
        };
        out.push(m.request(r).expect("answered"));
    }
    out
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

    /// A manager restarted between requests answers as one that never was: new requests get
    /// the same decisions, and a retried id gets exactly (bit for bit) its first answer.
    #[test]
    fn answers_are_the_same_with_and_without_restarts(steps in steps()) {
        let (a, b) = (tempfile::tempdir().expect("tempdir"), tempfile::tempdir().expect("tempdir"));
        let straight = answers_of(&steps, a.path(), false);
        let restarted = answers_of(&steps, b.path(), true);
        proptest::prop_assert_eq!(straight.len(), restarted.len());
        let mut first: std::collections::HashMap<String, String> = Default::default();
        for (x, y) in straight.iter().zip(&restarted) {
            proptest::prop_assert_eq!(decided(x), decided(y));
            let text = serde_json::to_string(y).expect("json");
            let was = first.entry(y.id.clone()).or_insert_with(|| text.clone());
            proptest::prop_assert_eq!(&*was, &text, "retry of `{}`", y.id);
        }
    }
}

#[test]
fn an_answer_read_back_from_the_database_is_bit_for_bit_the_one_recorded() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("m.db");
    // 3.8000000000000003 (0.1 × 38 as f64) read back as 3.8 before serde_json's float_roundtrip.
    let t = 3.8000000000000003f64;
    assert_ne!(t, 3.8);
    let first = {
        let mut m = manager(Db::open(&path, "s").expect("open"), Restored::default());
        m.request(req("A", t, Some("x"))).expect("answered")
    };
    let db = Db::open(&path, "s").expect("reopen");
    let restored = db.restore(|n| routes().iter().position(|r| r.name == n)).expect("restore");
    assert_eq!(restored.answers[0].earliest_departure.to_bits(), t.to_bits());
    let mut m = manager(db, restored);
    let again = m.request(req("A", t, Some("x"))).expect("the retry is answered, not a conflict");
    assert_eq!(serde_json::to_string(&again).expect("json"), serde_json::to_string(&first).expect("json"));
}

#[test]
fn the_ids_dot_and_dot_dot_are_refused_as_a_url_cannot_name_them() {
    let mut m = manager(NoStore, Restored::default());
    for id in [".", ".."] {
        let e = m.request(req("A", 1.0, Some(id))).expect_err("refused");
        assert_eq!((e.status, e.code), (400, "bad-id"), "{id}");
    }
    for id in ["...", ".a", "a.", "v1.2"] {
        assert!(m.request(req("A", 1.0, Some(id))).is_ok(), "{id}");
    }
}

#[test]
fn a_second_manager_on_the_same_database_is_refused_while_the_first_holds_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("m.db");
    let first = Db::open(&path, "s").expect("open");
    let second = Db::open(&path, "s").err().expect("refused while the first is open");
    let msg = second.to_string();
    assert!(msg.contains("in use by another manager"), "{msg}");
    assert!(msg.contains(&format!("pid {}", std::process::id())), "{msg}");
    drop(first);
    Db::open(&path, "s").expect("the lock goes with its holder");
}

#[test]
fn restored_metadata_that_is_not_a_finite_time_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("m.db");
    {
        let mut m = manager(Db::open(&path, "s").expect("open"), Restored::default());
        m.request(req("A", 2.0, None)).expect("answered");
    }
    for bad in ["NaN", "inf", "-inf", "1.0"] {
        let conn = rusqlite::Connection::open(&path).expect("open");
        conn.execute("UPDATE meta SET value = ?1 WHERE key = 'latest'", [bad]).expect("update");
        drop(conn);
        let db = Db::open(&path, "s").expect("open");
        let err = db.restore(|n| routes().iter().position(|r| r.name == n)).err().expect("damaged");
        assert!(err.to_string().contains("latest time"), "{bad}: {err}");
    }
}

#[test]
fn a_database_that_cannot_be_written_is_refused_at_open() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("m.db");
    drop(Db::open(&path, "s").expect("create"));
    // What SQLite does by itself with a file it may not write: it opens it read-only.
    let ro = rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY | rusqlite::OpenFlags::SQLITE_OPEN_NO_MUTEX;
    let err = Db::open_with(&path, "s", ro).err().expect("refused");
    assert!(matches!(err, DbError::ReadOnly), "{err}");
    assert!(err.to_string().contains("cannot be written"), "{err}");
    // A mode-0444 file: refused too, unless this process may write anyway (root).
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o444)).expect("chmod");
    let writable = std::fs::OpenOptions::new().write(true).open(&path).is_ok();
    match Db::open(&path, "s") {
        Err(DbError::ReadOnly) => assert!(!writable),
        Ok(_) => assert!(writable, "a read-only database was opened"),
        Err(e) => panic!("{e}"),
    }
}

/// Refuses every request for a `grid` reason, with the departure window its verdict computed
/// on the way (as `verify`'s report of such a vehicle can carry).
struct GridRefusal;

impl Admission for GridRefusal {
    fn decide(&mut self, _route: usize, _higher: &[Blocker<'_>], _explain: bool) -> Result<Decision, String> {
        Ok(Decision {
            admitted: false,
            departure: Some([0.0, 0.4]),
            arrival: Some([0.6, 1.0]),
            reason: Some(Reason::new(ReasonKind::Grid, "the grid is too coarse")),
            cells: None,
            path: Path::Slow,
        })
    }
}

#[test]
fn a_refusal_promises_no_window() {
    let mut m = Manager::new(GridRefusal, NoStore, routes(), frame(), Restored::default(), 0);
    let a = m.request(req("A", 1.0, None)).expect("decided");
    assert!(!a.admitted);
    assert_eq!((a.departure, a.arrival), (None, None), "{a:?}");
    assert!(m.reservations().is_empty());
}

/// [`Fake`] with solves aside: routes in `fast` are admitted by the fast path when no shifted
/// reservation marks their column at their sample 0; a route alone reserves its column from
/// sample `hold.0` to `hold.1` (its hold), and the solve is [`Fake`]'s (samples 2 to 5).
#[derive(Clone)]
struct Aside {
    fast: Vec<bool>,
    hold: (usize, usize),
    solves: std::sync::Arc<std::sync::atomic::AtomicUsize>,
    /// How long a solve takes.
    delay: std::time::Duration,
}

impl Aside {
    fn new(fast: [bool; 3], hold: (usize, usize)) -> Aside {
        Aside { fast: fast.to_vec(), hold, solves: Default::default(), delay: std::time::Duration::ZERO }
    }
    fn column_clear(route: usize, higher: &[Blocker<'_>]) -> bool {
        higher.iter().all(|b| shift_cells(b.cells, b.shift, 1.0)[[0, 0, route % 2]] > 0.0)
    }
    fn marked(route: usize, (from, to): (usize, usize)) -> Array3<f32> {
        let mut cells = Array3::from_elem((SAMPLES, 1, 2), 1.0f32);
        for k in from..=to {
            cells[[k, 0, route % 2]] = -1.0;
        }
        cells
    }
}

impl Admission for Aside {
    fn decide(&mut self, route: usize, higher: &[Blocker<'_>], explain: bool) -> Result<Decision, String> {
        self.solves.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        std::thread::sleep(self.delay);
        Fake { calls: 0 }.decide(route, higher, explain)
    }
    fn fast(
        &mut self,
        route: usize,
        higher: &[Blocker<'_>],
        _subs: bool,
    ) -> Result<Option<Decision>, String> {
        if !(self.fast[route] && Aside::column_clear(route, higher)) {
            return Ok(None);
        }
        Ok(Some(Decision {
            admitted: true,
            departure: Some([0.0, 0.4]),
            arrival: Some([0.6, 1.0]),
            reason: None,
            cells: Some(Arc::new(Aside::marked(route, self.hold))),
            path: Path::Fast,
        }))
    }
    fn hold(&mut self, route: usize) -> Result<Option<Decision>, String> {
        Ok(Some(Decision {
            admitted: true,
            departure: Some([0.0, 0.4]),
            arrival: Some([0.6, 1.0]),
            reason: None,
            cells: Some(Arc::new(Aside::marked(route, self.hold))),
            path: Path::Slow,
        }))
    }
    fn twin(&self) -> Option<Box<dyn Admission>> {
        Some(Box::new(self.clone()))
    }
}

fn aside(fast: [bool; 3], hold: (usize, usize)) -> Manager<Aside, NoStore> {
    Manager::new(Aside::new(fast, hold), NoStore, routes(), frame(), Restored::default(), SAMPLES - 1)
        .solve_aside(true)
}

fn answered(r: Reply) -> Answer {
    match r {
        Reply::Answered(a) => a,
        Reply::Pending(p) => panic!("`{}` waits", p.id),
    }
}

fn waits(r: Reply) -> PendingView {
    match r {
        Reply::Pending(p) => p,
        Reply::Answered(a) => panic!("`{}` was answered: {a:?}", a.id),
    }
}

#[test]
fn a_request_that_needs_a_solve_waits_behind_its_hold_while_later_ones_are_answered() {
    let mut m = aside([false, true, false], (1, 6));
    // A needs a solve: it waits, first in the admission order.
    let a = waits(m.submit(req("A", 0.0, None)).expect("submitted"));
    assert_eq!((a.id.as_str(), a.seq), ("r1", 1));
    // B (the other column) is clear of A's hold: answered at once, second in the order.
    let b = answered(m.submit(req("B", 0.2, None)).expect("submitted"));
    assert_eq!((b.seq, b.admitted, b.path), (2, true, Path::Fast));
    // C shares A's column; A's hold marks it at C's sample 0 (A's sample 1): C waits too,
    // although A's corridor (samples 2 to 5) will not.
    let c = waits(m.submit(req("C", 0.2, Some("c"))).expect("submitted"));
    assert_eq!(c.seq, 3);
    assert_eq!(m.pending().iter().map(|p| p.id.as_str()).collect::<Vec<_>>(), ["r1", "c"]);
    // A retry of a waiting request waits with it; another request under its id is a conflict;
    // it has no reservation to cancel yet.
    assert_eq!(m.submit(req("C", 0.2, Some("c"))), Ok(Reply::Pending(c.clone())));
    assert_eq!(m.submit(req("A", 0.4, Some("c"))).expect_err("conflict").code, "id-conflict");
    assert_eq!(m.cancel("c").expect_err("waits").code, "pending");
    assert_eq!(m.lookup("c"), Some(Reply::Pending(c)));
    assert_eq!(m.lookup("nobody"), None);
    // One solve at a time, in the admission order, each against the reservations before it.
    let job = m.next_solve().expect("A's solve");
    assert!(m.next_solve().is_none(), "a second solve while the first runs");
    assert_eq!((job.id.as_str(), job.reservations.len()), ("r1", 0));
    let mut solver = m.solver().expect("a solver");
    let solved = solve(&mut solver, &job);
    let a = m.finish(&job, solved).expect("A's answer");
    assert_eq!((a.seq, a.admitted, a.path), (1, true, Path::Slow));
    let job = m.next_solve().expect("C's solve");
    let seen: Vec<&str> = job.reservations.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(seen, ["r2", "r1"], "C's solve keeps out of B and of A's corridor, not A's hold");
    let solved = solve(&mut solver, &job);
    let c = m.finish(&job, solved).expect("C's answer");
    // Against A's corridor (its sample 1 is clear) C is admitted, as without solves aside.
    assert_eq!((c.seq, c.admitted), (3, true));
    assert!(m.pending().is_empty());
    assert_eq!(m.lookup("c"), Some(Reply::Answered(c)));
    // The same arrivals decided in turn give the same verdicts.
    let mut inline = Manager::new(
        Aside::new([false, true, false], (1, 6)),
        NoStore,
        routes(),
        frame(),
        Restored::default(),
        SAMPLES - 1,
    );
    let verdicts: Vec<(u64, bool)> = [req("A", 0.0, None), req("B", 0.2, None), req("C", 0.2, Some("c"))]
        .into_iter()
        .map(|r| inline.request(r).map(|a| (a.seq, a.admitted)).expect("answered"))
        .collect();
    assert_eq!(verdicts, [(1, true), (2, true), (3, true)]);
}

#[test]
fn a_later_request_is_decided_against_a_waiting_ones_hold_not_its_absence() {
    // A waits; B in A's column departs when A's hold (samples 0 to 8) covers its sample 0:
    // B cannot be admitted by the fast path past the hold, so it waits, and its solve sees
    // A's corridor.
    let mut m = aside([false, false, true], (0, 8));
    waits(m.submit(req("A", 0.0, None)).expect("submitted"));
    let c = waits(m.submit(req("C", 0.4, None)).expect("submitted"));
    m.run_solves().expect("solves");
    let Some(Reply::Answered(c)) = m.lookup(&c.id) else { panic!("C is answered") };
    // Against A's corridor (samples 2 to 5), C's sample 0 is A's sample 2: blocked by A.
    assert!(!c.admitted);
    assert_eq!(c.reason.as_ref().map(|r| r.vehicles.clone()), Some(vec!["r1".to_string()]));
}

#[test]
fn a_corridor_outside_the_hold_that_stood_for_it_is_refused() {
    // The hold (samples 3 to 4) does not contain the corridor the solve gives (2 to 5): a
    // later request admitted against the hold may meet it, so the waiting one is refused.
    let mut m = aside([false, true, true], (3, 4));
    waits(m.submit(req("A", 0.0, None)).expect("submitted"));
    let c = answered(m.submit(req("C", 0.0, None)).expect("submitted"));
    assert!(c.admitted, "C is clear of A's hold at its sample 0");
    m.run_solves().expect("solves");
    let Some(Reply::Answered(a)) = m.lookup("r1") else { panic!("A is answered") };
    assert!(!a.admitted);
    let reason = a.reason.expect("a reason");
    assert!(reason.message.contains("beyond the hold"), "{}", reason.message);
    assert_eq!(reason.vehicles, [c.id]);
}

#[test]
fn a_reservation_stays_while_a_request_before_its_end_waits() {
    // E (route B, arrival until 1.0) is admitted at 0; A waits from 0.8; B again at 2.0 would
    // expire E, but A's solve must still keep out of it.
    let mut m = aside([false, true, false], (1, 6));
    let e = answered(m.submit(req("B", 0.0, Some("e"))).expect("submitted"));
    assert!(e.admitted);
    waits(m.submit(req("A", 0.8, None)).expect("submitted"));
    assert!(answered(m.submit(req("B", 2.0, None)).expect("submitted")).admitted);
    let job = m.next_solve().expect("A's solve");
    assert!(job.reservations.iter().any(|r| r.id == "e"), "E is gone before A's solve");
    let solved = solve(&mut m.solver().expect("a solver"), &job);
    m.finish(&job, solved).expect("answered");
    // Once A is answered, a later request expires E.
    answered(m.submit(req("B", 3.4, None)).expect("submitted"));
    assert!(m.reservations().iter().all(|r| r.id != "e"));
}

#[test]
fn the_http_api_answers_202_while_a_request_waits_and_its_answer_at_its_location() {
    let server = Server::start("127.0.0.1:0", 4).expect("listen");
    let base = format!("http://{}", server.addr());
    server.shared().set_routes(routes(), frame(), "test".into());
    let stopper = server.stopper();
    let worker = std::thread::spawn(move || server.serve(aside([false, true, false], (1, 6))));
    let ag = agent();
    assert!((0..200).any(|_| {
        std::thread::sleep(std::time::Duration::from_millis(10));
        call(&ag, "GET", &format!("{base}/health"), None).1.contains("\"ready\"")
    }));
    let post_async = |b: &str| {
        let mut r = ag
            .post(format!("{base}/requests"))
            .header("Content-Type", "application/json")
            .header("Prefer", "wait=5, respond-async")
            .send(b)
            .expect("a response");
        let location = r.headers().get("location").and_then(|v| v.to_str().ok()).map(String::from);
        (r.status().as_u16(), location, r.body_mut().read_to_string().unwrap_or_default())
    };
    let (s, location, body) = post_async(r#"{"route":"A","earliest_departure":1.0,"id":"a"}"#);
    let v: Value = serde_json::from_str(&body).expect("json");
    // A's solve may already have ended: 202 with its location, else its answer.
    if s == 202 {
        assert_eq!(
            (location.as_deref(), v["status"].as_str(), v["seq"].as_u64()),
            (Some("/requests/a"), Some("pending"), Some(1))
        );
    } else {
        assert_eq!((s, v["seq"].as_u64()), (200, Some(1)), "{body}");
    }
    // Without the preference a request waits for its answer.
    let (s, body) =
        call(&ag, "POST", &format!("{base}/requests"), Some(r#"{"route":"C","earliest_departure":1.2}"#));
    let c: Answer = serde_json::from_str(&body).expect("an answer");
    assert_eq!((s, c.seq), (200, 2));
    let answer = (0..500).find_map(|_| {
        let (s, body) = call(&ag, "GET", &format!("{base}/requests/a"), None);
        if s == 200 {
            return Some(serde_json::from_str::<Answer>(&body).expect("an answer"));
        }
        assert_eq!(s, 202, "{body}");
        std::thread::sleep(std::time::Duration::from_millis(10));
        None
    });
    let a = answer.expect("A is answered");
    assert_eq!((a.id.as_str(), a.seq, a.admitted), ("a", 1, true));
    let (s, b) = call(&ag, "GET", &format!("{base}/requests/nope"), None);
    assert_eq!((s, error_code(&b).as_str()), (404, "unknown-request"));
    let (s, b) = call(&ag, "GET", &format!("{base}/requests/a%20b"), None);
    assert_eq!((s, error_code(&b).as_str()), (400, "bad-id"));
    let (_, body) = call(&ag, "GET", &format!("{base}/health"), None);
    let h: Value = serde_json::from_str(&body).expect("json");
    assert_eq!(h["pending_requests"], 0);
    let (_, text) = call(&ag, "GET", &format!("{base}/metrics"), None);
    assert!(text.lines().any(|l| l == "islc_pending_requests 0"), "{text}");
    stopper.stop();
    worker.join().expect("the worker ends");
}

#[test]
fn a_stop_answers_the_requests_that_wait_for_their_solve() {
    let server = Server::start("127.0.0.1:0", 2).expect("listen");
    let base = format!("http://{}", server.addr());
    server.shared().set_routes(routes(), frame(), "test".into());
    let stopper = server.stopper();
    let mut slow = Aside::new([false, false, false], (0, 8));
    slow.delay = std::time::Duration::from_millis(400);
    let solves = slow.solves.clone();
    let m = Manager::new(slow, NoStore, routes(), frame(), Restored::default(), 0).solve_aside(true);
    let worker = std::thread::spawn(move || server.serve(m));
    let ag = agent();
    assert!((0..200).any(|_| {
        std::thread::sleep(std::time::Duration::from_millis(10));
        call(&ag, "GET", &format!("{base}/health"), None).1.contains("\"ready\"")
    }));
    let waiting: Vec<_> = (0..3)
        .map(|k| {
            let (ag, base) = (ag.clone(), base.clone());
            std::thread::spawn(move || {
                // Apart in time and space: each is admitted, after a 0.4 s solve.
                let body = format!(r#"{{"route":"A","earliest_departure":{}}}"#, 1.0 + k as f64 * 3.0);
                std::thread::sleep(std::time::Duration::from_millis(20 * k));
                call(&ag, "POST", &format!("{base}/requests"), Some(&body))
            })
        })
        .collect();
    // All three are queued (the first one's solve runs); then the stop.
    std::thread::sleep(std::time::Duration::from_millis(300));
    stopper.stop();
    for w in waiting {
        let (s, body) = w.join().expect("a client");
        assert_eq!(s, 200, "{body}");
    }
    worker.join().expect("the worker ends");
    assert_eq!(solves.load(std::sync::atomic::Ordering::SeqCst), 3);
}
