//! `islc serve` end to end on `examples/crossing_2d.isl` (41 × 41, 26 samples): a real process
//! on a free port driven over HTTP, killed with SIGKILL between requests and restarted on the
//! same database; 50 concurrent clients; and the manager's admissions against a batch
//! `islc verify` of the same priority order.

use islc::cache::Cache;
use islc::check::{FsLoader, check_source};
use islc::serve::admit::Routes;
use islc::serve::engine::{Answer, Frame, Manager, NoStore, Request, Restored};
use islc::source::SourceMap;
use islc::verify::progress::{Progress, ProgressMode};
use islc::verify::run::{RunOptions, verify};
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/crossing_2d.isl")
}

/// A running `islc serve`.
struct Served {
    child: Child,
    base: String,
    agent: ureq::Agent,
    /// The manager's token (`ISLC_TOKEN`), sent with the mutating requests.
    token: Option<String>,
}

/// A token for the tests (a random one in use).
const TOKEN: &str = "dGVzdC10b2tlbi1vZi1pc2xjLXNlcnZl";

impl Served {
    fn start(db: &Path, cache: &Path) -> Served {
        Served::start_as(db, cache, None)
    }

    fn start_as(db: &Path, cache: &Path, token: Option<&str>) -> Served {
        Served::start_file(&example(), db, cache, token)
    }

    fn start_file(file: &Path, db: &Path, cache: &Path, token: Option<&str>) -> Served {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_islc"));
        cmd.env_remove("ISLC_TOKEN");
        if let Some(t) = token {
            cmd.env("ISLC_TOKEN", t);
        }
        let mut child = cmd
            .args(["serve", file.to_str().expect("utf-8"), "--listen", "127.0.0.1:0"])
            .arg("--db")
            .arg(db)
            .arg("--cache")
            .arg(cache)
            .args(["--color", "never"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("islc serve starts");
        let mut lines = BufReader::new(child.stdout.take().expect("stdout")).lines();
        let first = lines.next().expect("a first line").expect("utf-8");
        let addr = first.strip_prefix("islc serve: listening on ").expect("the listening line").to_string();
        // Keep reading stdout so the server never blocks on a full pipe.
        std::thread::spawn(move || for _ in lines {});
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs(300)))
            .build()
            .into();
        let s = Served { child, base: addr, agent, token: token.map(str::to_string) };
        let started = Instant::now();
        loop {
            let (code, h) = s.get("/health");
            if code == 200 && h["status"] == "ready" {
                break;
            }
            assert!(started.elapsed() < Duration::from_secs(600), "not ready: {h}");
            std::thread::sleep(Duration::from_millis(50));
        }
        s
    }

    fn get(&self, path: &str) -> (u16, Value) {
        match self.agent.get(format!("{}{path}", self.base)).call() {
            Ok(mut r) => (r.status().as_u16(), r.body_mut().read_json().unwrap_or(Value::Null)),
            Err(_) => (0, Value::Null),
        }
    }

    fn post(&self, body: &str) -> (u16, Value) {
        let mut post =
            self.agent.post(format!("{}/requests", self.base)).header("Content-Type", "application/json");
        if let Some(t) = &self.token {
            post = post.header("Authorization", format!("Bearer {t}"));
        }
        let mut r = post.send(body).expect("an answer");
        (r.status().as_u16(), r.body_mut().read_json().expect("JSON"))
    }

    fn request(&self, route: &str, t: f64, id: &str) -> Answer {
        let (code, v) = self.post(&format!(r#"{{"route":"{route}","earliest_departure":{t},"id":"{id}"}}"#));
        assert_eq!(code, 200, "{v}");
        serde_json::from_value(v).expect("an answer")
    }

    /// SIGKILL, no shutdown of any kind.
    fn kill(mut self) {
        self.child.kill().expect("SIGKILL");
        let _ = self.child.wait();
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// An answer without what legitimately differs between two runs (compute time, cache hit).
fn decided(a: &Answer) -> Answer {
    Answer { seconds: 0.0, cached: false, ..a.clone() }
}

/// The request sequence: admissions, a refusal with a later departure, fractional shifts.
const SEQUENCE: &[(&str, f64, &str)] = &[
    ("A", 0.0, "a1"),
    ("B", 0.0, "b1"),
    ("B", 0.1, "b2"),
    ("A", 0.2, "a2"),
    ("A", 1.0, "a3"),
    ("B", 1.3, "b3"),
    ("A", 6.0, "a4"),
    ("B", 6.0, "b4"),
];

#[test]
fn a_killed_manager_restarts_with_its_reservations_and_answers_the_same_way() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    // The reference: the whole sequence on one manager.
    let reference: Vec<Answer> = {
        let s = Served::start(&dir.path().join("ref.db"), &cache);
        SEQUENCE.iter().map(|(r, t, id)| s.request(r, *t, id)).collect()
    };
    assert!(reference.iter().any(|a| a.admitted) && reference.iter().any(|a| !a.admitted));
    let refused = reference.iter().find(|a| !a.admitted).expect("a refusal");
    assert!(refused.reason.is_some() && refused.suggested_departure.is_some(), "{refused:?}");
    // The same sequence with a SIGKILL after every third request.
    let db = dir.path().join("m.db");
    let mut got = Vec::new();
    let mut s = Served::start(&db, &cache);
    for (i, (r, t, id)) in SEQUENCE.iter().enumerate() {
        if i > 0 && i % 3 == 0 {
            let (_, before) = s.get("/reservations");
            s.kill();
            s = Served::start(&db, &cache);
            let (_, after) = s.get("/reservations");
            assert_eq!(before, after, "the active reservations survive a SIGKILL");
            // A retry of an answered request gets its answer again, not a new decision.
            let last: &Answer = got.last().expect("an answer");
            assert_eq!(&s.request(&last.route, last.earliest_departure, &last.id), last);
            // Time still goes forward only.
            let (code, e) = s.post(r#"{"route":"A","earliest_departure":-1}"#);
            assert_eq!((code, e["error"]["code"].as_str()), (409, Some("time-backwards")));
        }
        got.push(s.request(r, *t, id));
    }
    let a: Vec<Answer> = reference.iter().map(decided).collect();
    let b: Vec<Answer> = got.iter().map(decided).collect();
    assert_eq!(a, b);
    // Bad requests against the real process: JSON errors, the server lives on.
    for (body, code, what) in [
        ("{", 400, "malformed-json"),
        (r#"{"route":"Z","earliest_departure":9}"#, 404, "unknown-route"),
        (r#"{"route":"A","earliest_departure":0}"#, 409, "time-backwards"),
        (r#"{"route":"A","earliest_departure":9,"id":"a1"}"#, 409, "id-conflict"),
    ] {
        let (c, e) = s.post(body);
        assert_eq!((c, e["error"]["code"].as_str()), (code, Some(what)), "{body}");
    }
    let huge = format!(r#"{{"route":"A","earliest_departure":9,"id":"{}"}}"#, "x".repeat(100_000));
    let (c, e) = s.post(&huge);
    assert_eq!((c, e["error"]["code"].as_str()), (413, Some("body-too-large")));
    let (c, h) = s.get("/health");
    assert_eq!((c, h["status"].as_str()), (200, Some("ready")));
    // A cancellation is durable too.
    let admitted = got.iter().rev().find(|a| a.admitted).expect("an admission");
    let r = s.agent.delete(format!("{}/reservations/{}", s.base, admitted.id)).call().expect("answer");
    assert_eq!(r.status().as_u16(), 200);
    s.kill();
    let s = Served::start(&db, &cache);
    let (_, list) = s.get("/reservations");
    let ids: Vec<&str> =
        list["reservations"].as_array().expect("list").iter().filter_map(|r| r["id"].as_str()).collect();
    assert!(!ids.contains(&admitted.id.as_str()), "{ids:?}");
}

#[test]
fn fifty_concurrent_clients_are_all_answered_in_one_consistent_admission_order() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    let s = Served::start(&dir.path().join("m.db"), &cache);
    let n = 50;
    let answers: Vec<Answer> = std::thread::scope(|scope| {
        let hs: Vec<_> = (0..n)
            .map(|i| {
                let s = &s;
                scope.spawn(move || {
                    let route = if i % 2 == 0 { "A" } else { "B" };
                    let (code, v) =
                        s.post(&format!(r#"{{"route":"{route}","earliest_departure":2.0,"id":"c{i}"}}"#));
                    (code, v)
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| {
                let (code, v) = h.join().expect("client");
                assert_eq!(code, 200, "{v}");
                serde_json::from_value(v).expect("an answer")
            })
            .collect()
    });
    // Every client answered, each at its own place in one order.
    let mut seqs: Vec<u64> = answers.iter().map(|a| a.seq).collect();
    seqs.sort_unstable();
    assert_eq!(seqs, (1..=n as u64).collect::<Vec<_>>());
    // The order is consistent: deciding the requests one by one in that order gives the same
    // answers, and the active reservations are the admitted ones.
    let mut ordered = answers.clone();
    ordered.sort_by_key(|a| a.seq);
    let (routes, frame) = routes(&cache);
    let mut m = Manager::new(routes.0, NoStore, routes.1, frame, Restored::default(), frame.samples - 1);
    for a in &ordered {
        let again = m
            .request(Request { route: a.route.clone(), earliest_departure: 2.0, id: Some(a.id.clone()) })
            .expect("decided");
        assert_eq!(decided(&again), decided(a));
    }
    let (_, list) = s.get("/reservations");
    let ids: Vec<&str> =
        list["reservations"].as_array().expect("list").iter().filter_map(|r| r["id"].as_str()).collect();
    let admitted: Vec<&str> = ordered.iter().filter(|a| a.admitted).map(|a| a.id.as_str()).collect();
    assert_eq!(ids, admitted);
    assert!(admitted.len() >= 2 && admitted.len() < n, "{admitted:?}");
}

/// The file's routes, in process (sharing the test's tube cache).
fn routes(cache: &Path) -> ((Routes, Vec<islc::serve::engine::RouteInfo>), Frame) {
    let hir = check(&example());
    let mut r = Routes::new(&hir, islc::hj::Accuracy::High, Some(Cache::open(cache).expect("cache")))
        .unwrap_or_else(|d| panic!("{d:?}"));
    r.load(|_, _, _| {}).expect("tubes");
    let infos = r.infos();
    let frame = r.frame();
    ((r, infos), frame)
}

fn check(file: &Path) -> islc::check::hir::Hir {
    let mut map = SourceMap::new();
    let id = map.add(file.display().to_string(), std::fs::read_to_string(file).expect("read"), false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    hir.unwrap_or_else(|| panic!("{diags:?}"))
}

#[test]
fn admissions_in_a_batch_priority_order_match_islc_verify_of_that_order() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    let hir = check(&example());
    let opts = RunOptions {
        accuracy: islc::hj::Accuracy::High,
        cache: Some(Cache::open(&cache).expect("cache")),
        out: None,
        input: "crossing_2d".into(),
        grid_overridden: false,
    };
    let batch = verify(&hir, &opts, &Progress::new(ProgressMode::Quiet)).expect("verified").report;
    let ((r, infos), frame) = routes(&cache);
    let mut m = Manager::new(r, NoStore, infos, frame, Restored::default(), 0);
    for &v in &hir.priority {
        let name = &hir.vehicle(v).name;
        let a =
            m.request(Request { route: name.clone(), earliest_departure: 0.0, id: None }).expect("decided");
        let b = batch.vehicles.iter().find(|x| &x.name == name).expect("in the report");
        assert_eq!(
            (a.admitted, a.departure, a.arrival, &a.reason),
            (b.admitted, b.departure, b.arrival, &b.reason),
            "{name}"
        );
    }
    assert!(batch.vehicles.iter().all(|v| v.admitted), "both vehicles are admitted in the batch");
}

/// `docs/openapi.yaml`, parsed.
fn openapi() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/openapi.yaml");
    let text = std::fs::read_to_string(&path).expect("docs/openapi.yaml");
    serde_norway::from_str(&text).expect("docs/openapi.yaml is YAML")
}

/// A validator for one of the file's schemas (usually a `$ref` into its components).
fn validator(doc: &Value, schema: &Value) -> jsonschema::Validator {
    let mut root = schema.clone();
    root.as_object_mut()
        .expect("a schema is an object")
        .insert("components".into(), doc["components"].clone());
    jsonschema::draft202012::new(&root).unwrap_or_else(|e| panic!("schema {schema}: {e}"))
}

/// The dotted paths of every object key in `v` (`[]` for array elements): what two JSON values
/// must share to have the same shape.
fn key_paths(v: &Value, at: &str, out: &mut std::collections::BTreeSet<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let p = format!("{at}.{k}");
                out.insert(p.clone());
                key_paths(x, &p, out);
            }
        }
        Value::Array(xs) => xs.iter().for_each(|x| key_paths(x, &format!("{at}[]"), out)),
        _ => {}
    }
}

fn shape(v: &Value) -> std::collections::BTreeSet<String> {
    let mut out = std::collections::BTreeSet::new();
    key_paths(v, "", &mut out);
    out
}

const METHODS: [&str; 7] = ["get", "put", "post", "delete", "patch", "head", "options"];

/// Any method on any path, with an optional body: the status, the `Content-Type` and the text.
fn call(s: &Served, method: &str, path: &str, body: Option<&str>) -> (u16, String, String) {
    call_as(s, s.token.as_deref(), method, path, body)
}

/// [`call`] with `token` as the bearer credential (none: no `Authorization` header).
fn call_as(
    s: &Served,
    token: Option<&str>,
    method: &str,
    path: &str,
    body: Option<&str>,
) -> (u16, String, String) {
    let uri = format!("{}{path}", s.base);
    let mut b = ureq::http::Request::builder().method(method).uri(&uri);
    if let Some(t) = token {
        b = b.header("Authorization", format!("Bearer {t}"));
    }
    let r = match body {
        Some(text) => s.agent.run(b.body(text.to_string()).expect("a request")),
        None => s.agent.run(b.body(()).expect("a request")),
    };
    let mut r = r.unwrap_or_else(|e| panic!("{method} {path}: {e}"));
    let ct = r.headers().get("content-type").and_then(|h| h.to_str().ok()).unwrap_or("").to_string();
    let text = if method == "HEAD" { String::new() } else { r.body_mut().read_to_string().expect("a body") };
    (r.status().as_u16(), ct, text)
}

#[test]
fn the_openapi_file_describes_the_live_api() {
    use islc::serve::http::ENDPOINTS;
    use std::collections::BTreeSet;
    let doc = openapi();
    assert!(doc["openapi"].as_str().is_some_and(|v| v.starts_with("3.1.")), "{}", doc["openapi"]);
    let paths = doc["paths"].as_object().expect("paths");

    // Its operations are exactly the server's dispatch table.
    let documented: BTreeSet<(String, String)> = paths
        .iter()
        .flat_map(|(p, ops)| {
            let ops = ops.as_object().expect("a path item");
            ops.keys().filter(|m| METHODS.contains(&m.as_str())).map(|m| (m.to_uppercase(), p.clone()))
        })
        .collect();
    let served: BTreeSet<(String, String)> =
        ENDPOINTS.iter().map(|e| (e.method.to_string(), e.path.to_string())).collect();
    assert_eq!(documented, served, "docs/openapi.yaml against src/serve/http.rs's ENDPOINTS");
    // The guide's `curl` examples of the manager use these operations.
    let section = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/src/api.md"))
        .expect("the guide's API chapter");
    let curl = regex::Regex::new(r"curl -s (?:-X ([A-Z]+) )?localhost:7878(/[^ ]*)(.*)").expect("regex");
    let mut shown = BTreeSet::new();
    for c in section.lines().filter_map(|l| curl.captures(l)) {
        let path = &c[2];
        let method = c.get(1).map_or(if c[3].contains(" -d ") { "POST" } else { "GET" }, |m| m.as_str());
        let op = ENDPOINTS.iter().find(|e| {
            e.method == method
                && match e.path.strip_suffix("{id}") {
                    Some(prefix) => path.starts_with(prefix) && path.len() > prefix.len(),
                    None => e.path == path,
                }
        });
        let op = op.unwrap_or_else(|| panic!("docs/src/api.md: `curl` {method} {path} is not an operation"));
        shown.insert((op.method.to_string(), op.path.to_string()));
    }
    assert_eq!(shown, served, "docs/src/api.md's curl examples show every operation");

    // Every response (the operations' and the shared ones) with its status; every JSON example
    // validates against its schema.
    let mut responses: Vec<(u16, &Value)> = Vec::new();
    for ops in paths.values() {
        for (m, op) in ops.as_object().expect("a path item") {
            if !METHODS.contains(&m.as_str()) {
                continue;
            }
            for (status, r) in op["responses"].as_object().expect("responses") {
                responses.push((status.parse().expect("a numeric status"), r));
            }
            if let Some(body) = op.get("requestBody") {
                responses.push((0, body));
            }
        }
    }
    for r in doc["components"]["responses"].as_object().expect("components.responses").values() {
        responses.push((r["x-status"].as_u64().expect("x-status") as u16, r));
    }
    let mut examples = 0;
    for (_, r) in &responses {
        let Some(json) = r["content"].get("application/json") else { continue };
        let v = validator(&doc, &json["schema"]);
        for (name, ex) in json["examples"].as_object().into_iter().flatten() {
            if let Err(e) = v.validate(&ex["value"]) {
                panic!("example {name} does not validate against its schema: {e}");
            }
            examples += 1;
        }
    }
    assert!(examples >= 15, "{examples} examples");

    // Every error the server's code can give is documented under its status, and nothing else.
    let documented_codes: BTreeSet<(u16, String)> = responses
        .iter()
        .flat_map(|(status, r)| {
            r["x-error-codes"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|c| (*status, c.as_str().expect("a code").into()))
        })
        .collect();
    let re = regex::Regex::new(r#"ApiError::new\(\s*(\d{3}),\s*"([a-z-]+)""#).expect("regex");
    let mut source_codes = BTreeSet::new();
    for file in ["engine.rs", "http.rs", "admit.rs", "db.rs"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/serve").join(file);
        let text = std::fs::read_to_string(&path).expect("source");
        for c in re.captures_iter(&text) {
            source_codes.insert((c[1].parse::<u16>().expect("status"), c[2].to_string()));
        }
    }
    assert!(source_codes.len() >= 15, "{source_codes:?}");
    let undocumented: Vec<_> = source_codes.difference(&documented_codes).collect();
    assert!(
        undocumented.is_empty(),
        "error codes the server gives but docs/openapi.yaml does not list: {undocumented:?}"
    );
    let unknown: Vec<_> = documented_codes.difference(&source_codes).collect();
    assert!(
        unknown.is_empty(),
        "error codes docs/openapi.yaml lists but the server never gives: {unknown:?}"
    );
    let enum_codes: BTreeSet<String> =
        doc["components"]["schemas"]["Error"]["properties"]["error"]["properties"]["code"]["enum"]
            .as_array()
            .expect("the codes")
            .iter()
            .map(|c| c.as_str().expect("a code").to_string())
            .collect();
    assert_eq!(enum_codes, source_codes.iter().map(|(_, c)| c.clone()).collect::<BTreeSet<_>>());

    // A live server's answers validate against the schema of their operation and status, error
    // codes are among those listed there, and each example has the shape of a live answer.
    // The server has a token: the mutating operations need it, the reads do not.
    let dir = tempfile::tempdir().expect("tempdir");
    let s = Served::start_as(&dir.path().join("m.db"), &dir.path().join("cache"), Some(TOKEN));
    let check_as =
        |token: Option<&str>, method: &str, tmpl: &str, path: &str, body: Option<&str>| -> (u16, Value) {
            let (status, ct, text) = call_as(&s, token, method, path, body);
            let op = &doc["paths"][tmpl][method.to_lowercase()];
            let r = &op["responses"][status.to_string()];
            assert!(
                r.is_object(),
                "{method} {path} answered {status}, which docs/openapi.yaml does not list: {text}"
            );
            let content = r["content"].as_object().expect("content");
            assert!(
                content.contains_key(&ct),
                "{method} {path}: Content-Type {ct} is not among {:?}",
                content.keys()
            );
            if ct != "application/json" {
                return (status, Value::String(text));
            }
            let v: Value = serde_json::from_str(&text).expect("JSON");
            if let Err(e) = validator(&doc, &content[&ct]["schema"]).validate(&v) {
                panic!("{method} {path} → {status} does not validate: {e}\n{v:#}");
            }
            if let Some(code) = v["error"]["code"].as_str() {
                let listed = r["x-error-codes"].as_array().expect("x-error-codes");
                assert!(
                    listed.iter().any(|c| c == code),
                    "{method} {path}: code {code} not listed for {status}"
                );
            }
            (status, v)
        };
    let check = |method: &str, tmpl: &str, path: &str, body: Option<&str>| {
        check_as(Some(TOKEN), method, tmpl, path, body)
    };
    let example = |tmpl: &str, method: &str, status: &str, name: &str| -> Value {
        let v = &doc["paths"][tmpl][method]["responses"][status]["content"]["application/json"]["examples"]
            [name]["value"];
        assert!(!v.is_null(), "no example {name} under {method} {tmpl} {status}");
        v.clone()
    };
    let request = r#"{"route":"A","earliest_departure":0}"#;
    for token in [None, Some("not-the-token-of-this-manager")] {
        let (status, e) = check_as(token, "POST", "/requests", "/requests", Some(request));
        assert_eq!((status, e["error"]["code"].as_str()), (401, Some("unauthorized")), "{e}");
        let (status, e) = check_as(token, "DELETE", "/reservations/{id}", "/reservations/r1", None);
        assert_eq!((status, e["error"]["code"].as_str()), (401, Some("unauthorized")), "{e}");
    }
    let (_, unauthorized) = check_as(None, "POST", "/requests", "/requests", Some(request));
    assert_eq!(shape(&unauthorized), shape(&example("/requests", "post", "401", "no_token")));
    for (tmpl, path) in [("/health", "/health"), ("/routes", "/routes"), ("/reservations", "/reservations")] {
        assert_eq!(check_as(None, "GET", tmpl, path, None).0, 200, "{path} is open");
    }
    let (_, health) = check("GET", "/health", "/health", None);
    assert_eq!(shape(&health), shape(&example("/health", "get", "200", "ready")));
    let (_, routes) = check("GET", "/routes", "/routes", None);
    assert_eq!(shape(&routes), shape(&example("/routes", "get", "200", "crossing_2d")));
    // Admissions and a blocked refusal (the sequence of the example in docs/src/api.md).
    let mut answers = Vec::new();
    for (route, t) in [("A", 0.0), ("B", 0.0), ("B", 0.3), ("A", 0.5)] {
        let body = format!(r#"{{"route":"{route}","earliest_departure":{t}}}"#);
        let (status, a) = check("POST", "/requests", "/requests", Some(&body));
        assert_eq!(status, 200, "{a}");
        answers.push(a);
    }
    let admitted = answers.iter().find(|a| a["admitted"] == true).expect("an admission");
    let refused = answers
        .iter()
        .find(|a| a["reason"]["kind"] == "blocked")
        .unwrap_or_else(|| panic!("a blocked refusal among {answers:?}"));
    assert_eq!(shape(admitted), shape(&example("/requests", "post", "200", "admitted")));
    assert_eq!(shape(refused), shape(&example("/requests", "post", "200", "refused")));
    let (_, list) = check("GET", "/reservations", "/reservations", None);
    assert_eq!(shape(&list), shape(&example("/reservations", "get", "200", "two")));
    let id = admitted["id"].as_str().expect("an id");
    // What the manager's page reads (#33): open, like every read.
    let (_, map) = check_as(None, "GET", "/map", "/map", None);
    assert_eq!(shape(&map), shape(&example("/map", "get", "200", "crossing_2d")));
    let (status, cells) = check_as(None, "GET", "/cells/{id}", &format!("/cells/{id}"), None);
    assert_eq!(status, 200, "{cells}");
    assert_eq!(shape(&cells), shape(&example("/cells/{id}", "get", "200", "r1")));
    let (nx, ny) = (map["x"]["n"].as_u64().expect("nx"), map["y"]["n"].as_u64().expect("ny"));
    let bytes = base64::Engine::decode(
        &base64::engine::general_purpose::STANDARD,
        cells["masks"].as_str().expect("masks"),
    )
    .expect("base64");
    let samples = cells["samples"].as_u64().expect("samples");
    assert!(samples > 0 && bytes.len() as u64 == samples * (nx * ny).div_ceil(8), "{} bytes", bytes.len());
    assert!(bytes.iter().any(|b| *b != 0), "the corridor has cells");
    assert_eq!(check_as(None, "GET", "/cells/{id}", "/cells/nobody", None).0, 404);
    let (_, events) = check_as(None, "GET", "/events", "/events", None);
    let kinds: Vec<&str> =
        events["events"].as_array().expect("events").iter().filter_map(|e| e["kind"].as_str()).collect();
    let decided = kinds.iter().filter(|k| matches!(**k, "admitted" | "refused")).count();
    assert_eq!(decided, 4, "one event per decision (and one per wait for a solve): {events}");
    assert!(kinds.contains(&"admitted") && kinds.contains(&"refused"), "{kinds:?}");
    let last = events["last"].as_u64().expect("last");
    assert_eq!(last as usize, kinds.len(), "{events}");
    let (_, later) = check_as(None, "GET", "/events", &format!("/events?after={}", last - 1), None);
    assert_eq!(later["events"].as_array().map(Vec::len), Some(1), "{later}");
    assert_eq!(check_as(None, "GET", "/events", "/events?after=soon", None).0, 400);
    for (path, says) in [("/", "<canvas"), ("/viewer.js", "window.islc"), ("/viewer.css", "#map")] {
        let (status, text) = check_as(None, "GET", path, path, None);
        assert_eq!(status, 200);
        assert!(text.as_str().is_some_and(|t| t.contains(says)), "{path}: {text}");
    }
    let one = format!("/reservations/{id}");
    let (status, cancelled) = check("DELETE", "/reservations/{id}", &one, None);
    assert_eq!(status, 200);
    assert_eq!(shape(&cancelled), shape(&example("/reservations/{id}", "delete", "200", "cancelled")));
    let (status, gone) = check("DELETE", "/reservations/{id}", &one, None);
    assert_eq!(status, 404);
    assert_eq!(shape(&gone), shape(&example("/reservations/{id}", "delete", "404", "unknown")));
    assert_eq!(check("DELETE", "/reservations/{id}", "/reservations/a%20b", None).0, 400);
    // Bad requests.
    let huge = format!(r#"{{"route":"A","earliest_departure":9,"id":"{}"}}"#, "x".repeat(100_000));
    for (body, want) in [
        ("{", 400),
        (r#"{"route":"A"}"#, 400),
        (r#"{"route":"A","earliest_departure":1e300}"#, 400),
        (r#"{"route":"A","earliest_departure":9,"id":"a b"}"#, 400),
        (r#"{"route":"Z","earliest_departure":9}"#, 404),
        (r#"{"route":"A","earliest_departure":-1}"#, 409),
        (huge.as_str(), 413),
    ] {
        let (status, e) = check("POST", "/requests", "/requests", Some(body));
        assert_eq!(status, want, "{e}");
    }
    let (_, missing) = check("POST", "/requests", "/requests", Some(r#"{"route":"A"}"#));
    assert_eq!(shape(&missing), shape(&example("/requests", "post", "400", "missing_field")));
    let (_, metrics) = check("GET", "/metrics", "/metrics", None);
    assert!(metrics.as_str().is_some_and(|t| t.contains("islc_admissions_total")), "{metrics}");
    // What is not an operation: 404 for another path, 405 for another method on a path.
    let shared = |name: &str, status: u16, (got, ct, text): (u16, String, String)| {
        let r = &doc["components"]["responses"][name];
        assert_eq!((got, ct.as_str()), (status, "application/json"), "{name}: {text}");
        let v: Value = serde_json::from_str(&text).expect("JSON");
        if let Err(e) = validator(&doc, &r["content"]["application/json"]["schema"]).validate(&v) {
            panic!("{name}: {e}");
        }
        assert!(
            r["x-error-codes"].as_array().expect("codes").iter().any(|c| c == &v["error"]["code"]),
            "{v}"
        );
    };
    shared("NotFound", 404, call(&s, "GET", "/nope", None));
    for (tmpl, ops) in paths {
        let path = tmpl.replace("{id}", "x");
        for m in ["GET", "PUT", "POST", "DELETE", "PATCH", "OPTIONS"] {
            if ops.get(m.to_lowercase()).is_none() {
                let body = matches!(m, "PUT" | "POST" | "PATCH").then_some("");
                shared("MethodNotAllowed", 405, call(&s, m, &path, body));
            }
        }
    }
}

/// Who may change reservations (#29): beyond loopback the manager starts only with a token; a
/// weak or unreadable token is refused at start; with one, a request without it is answered 401
/// with the `WWW-Authenticate` challenge, and `simulate-traffic` sends it from `ISLC_TOKEN`.
#[test]
fn a_manager_beyond_loopback_needs_a_token_and_requests_carry_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let serve = |listen: &str, token: Option<&str>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_islc"));
        cmd.env_remove("ISLC_TOKEN");
        if let Some(t) = token {
            cmd.env("ISLC_TOKEN", t);
        }
        cmd.args(["serve", example().to_str().expect("utf-8"), "--listen", listen, "--color", "never"])
            .arg("--db")
            .arg(dir.path().join("refused.db"))
            .arg("--no-cache")
            .output()
            .expect("islc serve runs")
    };
    for (listen, token, says) in [
        ("0.0.0.0:0", None, "has no token"),
        ("[::]:0", None, "has no token"),
        ("127.0.0.1:0", Some("too-short"), "fewer than 16"),
        ("127.0.0.1:0", Some("has spaces in the token"), "use letters, digits"),
    ] {
        let out = serve(listen, token);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{listen} {token:?}: {stderr}");
        assert!(stderr.contains("error[E0803]") && stderr.contains(says), "{stderr}");
        assert!(out.stdout.is_empty(), "refused before it listens: {}", String::from_utf8_lossy(&out.stdout));
    }
    assert!(!dir.path().join("refused.db").exists(), "refused before the database is opened");
    // With a token: reads are open, a request needs it, and the challenge says how.
    let s = Served::start_as(&dir.path().join("m.db"), &dir.path().join("cache"), Some(TOKEN));
    let r = s
        .agent
        .post(format!("{}/requests", s.base))
        .header("Content-Type", "application/json")
        .send(r#"{"route":"A","earliest_departure":0}"#)
        .expect("an answer");
    assert_eq!(r.status().as_u16(), 401);
    let challenge = r.headers().get("www-authenticate").and_then(|v| v.to_str().ok()).unwrap_or("");
    assert_eq!(challenge, r#"Bearer realm="islc""#);
    let (status, _, text) = call_as(&s, Some(&TOKEN[1..]), "POST", "/requests", Some("{}"));
    assert_eq!(status, 401, "{text}");
    assert_eq!(s.request("A", 0.0, "with-token").route, "A");
    let traffic = |token: Option<&str>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_islc"));
        cmd.env_remove("ISLC_TOKEN");
        if let Some(t) = token {
            cmd.env("ISLC_TOKEN", t);
        }
        cmd.args(["simulate-traffic", example().to_str().expect("utf-8"), "--rate", "1", "--duration", "2"])
            .args(["--server", &s.base, "--scenarios", "0", "--quiet", "--cache"])
            .arg(dir.path().join("cache"))
            .output()
            .expect("simulate-traffic runs")
    };
    let without = traffic(None);
    assert_eq!(without.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&without.stderr).contains("needs a token"));
    let with = traffic(Some(TOKEN));
    assert_eq!(with.status.code(), Some(0), "{}", String::from_utf8_lossy(&with.stderr));
}

/// Several intersections (#29): one manager per file, each with its own database and token,
/// started at the same time on one tube cache, each ready and serving its own routes only.
#[test]
fn managers_of_two_intersections_share_one_cache() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    let other = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/explain/blocked.isl");
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(|| Served::start_file(&example(), &dir.path().join("a.db"), &cache, Some(TOKEN)));
        let b = s.spawn(|| Served::start_file(&other, &dir.path().join("b.db"), &cache, Some(&TOKEN[2..])));
        (a.join().expect("the first manager"), b.join().expect("the second manager"))
    });
    let ((_, ra), (_, rb)) = (a.get("/routes"), b.get("/routes"));
    assert!(ra["scenario"].is_string() && ra["scenario"] != rb["scenario"], "{ra} {rb}");
    let (x, y) = (a.request("A", 0.0, "at-crossing"), b.request("A", 0.0, "at-blocked"));
    assert!(x.admitted && y.admitted, "{x:?} {y:?}");
    // Each token opens its own manager only.
    let (status, _, _) =
        call_as(&b, Some(TOKEN), "POST", "/requests", Some(r#"{"route":"B","earliest_departure":1}"#));
    assert_eq!(status, 401);
    let ids = |s: &Served| -> Vec<String> {
        s.get("/reservations").1["reservations"]
            .as_array()
            .expect("a list")
            .iter()
            .map(|r| r["id"].as_str().expect("an id").to_string())
            .collect()
    };
    assert_eq!((ids(&a), ids(&b)), (vec!["at-crossing".to_string()], vec!["at-blocked".to_string()]));
    // The same tubes from the shared cache: a third manager of the first file is ready without
    // solving its routes' base corridors again, and decides the same way.
    drop(a);
    let again = Served::start_file(&example(), &dir.path().join("c.db"), &cache, Some(TOKEN));
    let z = again.request("A", 0.0, "again");
    assert_eq!((z.departure, z.arrival, z.path), (x.departure, x.arrival, x.path));
}

/// `dubins_merge.isl --grid-scale 0.3`: on that grid a route's tube is one the placeholder's
/// plan computes (`share` merges identical nodes), and serve failed with "node-4 is read before
/// it is computed" (an internal error) where `verify` answers. Every route now loads and is
/// decided, and no answer names an internal node.
#[test]
fn a_coarse_grid_whose_routes_share_the_placeholders_nodes_is_served() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/dubins_merge.isl");
    let mut hir = check(&file);
    islc::cli::grid::GridOverride::Scale(0.3).apply(&mut hir).expect("scaled");
    let mut r = Routes::new(&hir, islc::hj::Accuracy::High, None).unwrap_or_else(|d| panic!("{d:?}"));
    r.load(|_, _, _| {}).expect("every route's tube, no internal error");
    let (infos, frame) = (r.infos(), r.frame());
    let mut m = Manager::new(r, NoStore, infos.clone(), frame, Restored::default(), 0);
    let mut answers = Vec::new();
    for info in &infos {
        let req = Request { route: info.name.clone(), earliest_departure: 0.0, id: None };
        let a = m.request(req).expect("decided");
        let text = serde_json::to_string(&a).expect("json");
        assert!(!text.contains("node-"), "{text}");
        // A refusal promises no window (a `grid` refusal used to carry a departure window).
        assert!(a.admitted || (a.departure.is_none() && a.arrival.is_none()), "{text}");
        answers.push(a);
    }
    // The first route decided (no reservation yet) gets the verdict `verify` gives the vehicle
    // of highest priority when it is that one (it avoids no one either).
    let opts = RunOptions {
        accuracy: islc::hj::Accuracy::High,
        cache: None,
        out: None,
        input: "dubins_merge".into(),
        grid_overridden: true,
    };
    let batch = verify(&hir, &opts, &Progress::new(ProgressMode::Quiet)).expect("verified").report;
    let top = &hir.vehicle(hir.priority[0]).name;
    if let Some(a) = answers.first().filter(|a| &a.route == top) {
        let b = batch.vehicles.iter().find(|x| &x.name == top).expect("in the report");
        let promised = |w: Option<[f64; 2]>| w.filter(|_| b.admitted);
        assert_eq!(
            (a.admitted, a.departure, a.arrival),
            (b.admitted, promised(b.departure), promised(b.arrival)),
            "{top}: serve {:?}, verify {:?}",
            a.reason,
            b.reason
        );
    }
}

/// `islc simulate-traffic` against a live manager: it says how far it is while it sends, its
/// throughput keeps its digits, the replay finds no mismatch and no violation, and the
/// manager's metrics count each request once (the replay is the client's own work).
#[test]
fn simulate_traffic_reports_progress_and_a_replay_without_violation() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    let s = Served::start(&dir.path().join("m.db"), &cache);
    let out = Command::new(env!("CARGO_BIN_EXE_islc"))
        .args(["simulate-traffic", example().to_str().expect("utf-8"), "--rate", "2", "--duration", "4"])
        .args(["--server", &s.base, "--scenarios", "20", "--format", "json", "--cache"])
        .arg(&cache)
        .output()
        .expect("simulate-traffic runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let report: Value = serde_json::from_slice(&out.stdout).expect("a JSON report");
    let n = report["requests"].as_u64().expect("requests");
    assert!(n >= 2, "{report}");
    assert!(stderr.contains(&format!("{n}/{n} sent")), "the last sending line:\n{stderr}");
    assert!(stderr.contains(&format!("{n} of {n} answered")), "the last progress line:\n{stderr}");
    assert!(report["throughput"].as_f64().is_some_and(|t| t > 0.0), "{report}");
    assert_eq!(report["mismatches"], serde_json::json!([]), "{report}");
    let adv = &report["adversarial"];
    assert!(adv.is_null() || adv["violations"] == serde_json::json!([]), "{adv}");
    // The replay runs in the client's process: the manager's metrics count each request once.
    let text = s
        .agent
        .get(format!("{}/metrics", s.base))
        .call()
        .expect("metrics")
        .body_mut()
        .read_to_string()
        .expect("text");
    let metric = |name: &str| -> u64 {
        let line = text.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("{name} in\n{text}"));
        line.rsplit(' ').next().and_then(|v| v.parse().ok()).expect("a count")
    };
    assert_eq!(metric("islc_http_requests_total{endpoint=\"requests\"}"), n, "{text}");
    assert_eq!(metric("islc_admissions_total") + metric("islc_refusals_total"), n, "{text}");
    assert_eq!(metric("islc_admissions_total"), report["admitted"].as_u64().expect("admitted"), "{text}");
}

/// `islc simulate-traffic --real-time` sends each request when the clients' clock reaches its
/// arrival: the run lasts until the last arrival at least, and every request is answered.
#[test]
fn simulate_traffic_in_real_time_sends_each_request_at_its_arrival() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    let s = Served::start(&dir.path().join("m.db"), &cache);
    let started = std::time::Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_islc"))
        .args(["simulate-traffic", example().to_str().expect("utf-8"), "--rate", "2", "--duration", "3"])
        .args(["--real-time", "--server", &s.base, "--scenarios", "0", "--format", "json", "--cache"])
        .arg(&cache)
        .output()
        .expect("simulate-traffic runs");
    let wall = started.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let report: Value = serde_json::from_slice(&out.stdout).expect("a JSON report");
    assert_eq!(report["real_time"], true, "{report}");
    let last = report["last_arrival"].as_f64().expect("last_arrival");
    let n = report["requests"].as_u64().expect("requests");
    assert!(n >= 2 && last > 0.5, "the seed's arrivals span more than half a second: {report}");
    assert!(report["wall_seconds"].as_f64().expect("wall") >= last - 0.01, "sent in real time: {report}");
    assert!(wall >= last, "{wall} s against the last arrival at {last} s");
    assert_eq!(
        report["admitted"].as_u64().unwrap_or(0) + report["refused"].as_u64().unwrap_or(0),
        n,
        "{report}"
    );
    assert!(stderr.contains("each at its arrival"), "{stderr}");
}

/// The fast path (#29) against the solve, on generated arrival sequences over `crossing_2d`:
/// whenever a route's corridor without danger is clear of the reservations, the solve against
/// them admits too, with windows inside the fast path's (its reservation is the larger one);
/// and both paths are taken (the test is not vacuous). Each request is decided both ways
/// against the same reservations; the one the manager would make (fast if clear, else the
/// solve's) is reserved.
#[test]
fn the_fast_path_admits_only_what_the_solve_admits_on_generated_arrivals() {
    use islc::serve::engine::{Blocker, Path as Decided, Reservation, cells_hash, in_scene};
    let dir = tempfile::tempdir().expect("tempdir");
    let ((mut r, infos), frame) = routes(&dir.path().join("cache"));
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move |n: u64| {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (state >> 33) % n
    };
    let (mut fast, mut slow_only, mut refused, mut sub, mut delay) = (0, 0, 0, 0, 0.0);
    for sequence in 0..4 {
        let mut active: Vec<Reservation> = Vec::new();
        let mut t0 = 0.0;
        for i in 0..7 {
            let route = next(infos.len() as u64) as usize;
            // Gaps of 0 to 3 s in whole samples, and now and then a fractional one.
            t0 += next(16) as f64 * frame.step + if next(4) == 0 { 0.07 } else { 0.0 };
            active.retain(|x| x.arrival[1] >= t0);
            let scene = in_scene(&active, t0, frame).expect("in scene");
            let blockers: Vec<Blocker<'_>> = scene
                .iter()
                .map(|(x, s)| Blocker { id: &x.id, route: x.route, cells: &x.cells, shift: *s })
                .collect();
            let f = r.fast(route, &blockers).expect("fast path");
            let s = r.run(route, &blockers, false, false).expect("solve").decision;
            let what = format!("sequence {sequence}, request {i}: {} at {t0:.2} s", infos[route].name);
            let chosen = match f {
                Some(f) => {
                    fast += 1;
                    assert!(f.admitted && f.path == Decided::Fast, "{what}");
                    assert!(s.admitted, "{what}: the fast path admits, the solve refuses: {:?}", s.reason);
                    let within = |a: Option<[f64; 2]>, b: Option<[f64; 2]>| {
                        let (a, b) = (a.expect("window"), b.expect("window"));
                        a[0] >= b[0] - 1e-9 && a[1] <= b[1] + 1e-9
                    };
                    let base = r.fast(route, &[]).expect("base").expect("admitted alone");
                    assert!(within(f.departure, base.departure), "{what}: a window inside the route's");
                    if f.departure == base.departure {
                        // The whole corridor: the solve's reservation lies inside it.
                        assert!(
                            within(s.departure, f.departure),
                            "{what}: {:?} ⊄ {:?}",
                            s.departure,
                            f.departure
                        );
                        assert!(within(s.arrival, f.arrival), "{what}: {:?} ⊄ {:?}", s.arrival, f.arrival);
                        // Every cell the solve's corridor marks, the fast path's marks too.
                        let (sc, fc) = (s.cells.as_ref().expect("cells"), f.cells.as_ref().expect("cells"));
                        assert!(sc.iter().zip(fc.iter()).all(|(a, b)| *a > 0.0 || *b <= 0.0), "{what}");
                    } else {
                        // A sub-window: the solve lets it depart no later (the cost of the fast
                        // path is this delay, measured here).
                        sub += 1;
                        let (sd, fd) = (s.departure.expect("window"), f.departure.expect("window"));
                        assert!(
                            sd[0] <= fd[0] + 1e-9,
                            "{what}: the solve departs from {sd:?}, the fast path {fd:?}"
                        );
                        delay += fd[0] - sd[0];
                    }
                    f
                }
                None if s.admitted => {
                    slow_only += 1;
                    s
                }
                None => {
                    refused += 1;
                    continue;
                }
            };
            let cells = chosen.cells.clone().expect("cells");
            let abs = |w: Option<[f64; 2]>| w.map(|[a, b]| [t0 + a, t0 + b]).expect("window");
            active.push(Reservation {
                id: format!("s{sequence}r{i}"),
                seq: i,
                route,
                origin: t0,
                departure: abs(chosen.departure),
                arrival: abs(chosen.arrival),
                hash: cells_hash(&cells),
                cells,
            });
        }
    }
    eprintln!(
        "fast {fast} ({sub} on a sub-window, departing {delay:.2} s later in all than the solve would), solve only {slow_only}, refused {refused}"
    );
    assert!(fast >= 3, "the fast path was taken {fast} times");
    assert!(slow_only + refused >= 3, "the solve decided {slow_only} admissions and {refused} refusals");
}

/// Solves aside (#29): on generated arrival sequences over `crossing_2d`, a manager whose
/// requests wait for their solves (run in between later arrivals, as a solver thread would)
/// answers every request exactly as a manager deciding them one at a time in the same order
/// does: same admissions, windows, reasons and suggestions, the same `seq`. And it is not
/// vacuous: requests do wait. (On `crossing_2d` the routes cross, so a waiting request's hold
/// covers every later request's way and none is answered before it: overtaking is checked by
/// the engine's unit tests, on routes apart.)
#[test]
fn requests_that_wait_for_their_solve_get_the_answers_of_deciding_in_turn() {
    use islc::serve::engine::{Reply, solve};
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move |n: u64| {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (state >> 33) % n
    };
    let (mut waited, mut overtaken) = (0, 0);
    for sequence in 0..3 {
        let ((r, infos), frame) = routes(&cache);
        let mut aside =
            Manager::new(r, NoStore, infos.clone(), frame, Restored::default(), frame.samples - 1)
                .solve_aside(true);
        let mut solver = aside.solver().expect("a solver");
        let mut answers: Vec<Answer> = Vec::new();
        let mut requests = Vec::new();
        let mut t0 = 0.0;
        for i in 0..8 {
            let route = infos[next(infos.len() as u64) as usize].name.clone();
            t0 += next(8) as f64 * frame.step + if next(4) == 0 { 0.07 } else { 0.0 };
            let req = Request { route, earliest_departure: t0, id: Some(format!("s{sequence}r{i}")) };
            requests.push(req.clone());
            match aside.submit(req).expect("submitted") {
                Reply::Answered(a) => {
                    if !aside.pending().is_empty() {
                        overtaken += 1;
                    }
                    answers.push(a)
                }
                Reply::Pending(_) => waited += 1,
            }
            // The solver ends a solve now and then, between arrivals.
            if next(3) == 0
                && let Some(job) = aside.next_solve()
            {
                let solved = solve(&mut solver, &job);
                answers.push(aside.finish(&job, solved).expect("answered"));
            }
        }
        while let Some(job) = aside.next_solve() {
            let solved = solve(&mut solver, &job);
            answers.push(aside.finish(&job, solved).expect("answered"));
        }
        answers.sort_by_key(|a| a.seq);
        assert_eq!(answers.iter().map(|a| a.seq).collect::<Vec<_>>(), (1..=8).collect::<Vec<u64>>());
        let ((r, infos), frame) = routes(&cache);
        let mut inline = Manager::new(r, NoStore, infos, frame, Restored::default(), frame.samples - 1);
        for (req, a) in requests.into_iter().zip(&answers) {
            let again = inline.request(req).expect("decided");
            assert_eq!(decided(&again), decided(a), "sequence {sequence}");
        }
    }
    eprintln!("{waited} requests waited for their solve; {overtaken} answered while an earlier one waited");
    assert!(waited >= 3, "waited {waited}");
}

/// The fast path's departure sub-windows: runs of the route's `min` samples (1 for an explicit
/// window) inside its window, earliest first, the whole window left out, at most
/// `MAX_SUB_WINDOWS` spread from the first start to the last.
#[test]
fn the_departure_sub_windows_tile_the_window_in_runs_of_min_samples() {
    use islc::serve::admit::MAX_SUB_WINDOWS;
    let dir = tempfile::tempdir().expect("tempdir");
    let ((r, infos), frame) = routes(&dir.path().join("cache"));
    let dt = frame.step;
    let a = infos.iter().position(|i| i.name == "A").expect("A");
    let b = infos.iter().position(|i| i.name == "B").expect("B");
    // A departs `within 1 s of earliest (min 3 samples)`: runs of 3 samples.
    let subs = r.sub_windows(a, [0.0, 1.0]);
    let want: Vec<[f64; 2]> =
        (0..=((1.0 / dt).round() as usize - 2)).map(|k| [k as f64 * dt, (k + 2) as f64 * dt]).collect();
    assert_eq!(subs.len(), want.len(), "{subs:?}");
    for (s, w) in subs.iter().zip(&want) {
        assert!((s[0] - w[0]).abs() < 1e-9 && (s[1] - w[1]).abs() < 1e-9, "{subs:?}");
    }
    assert!(r.sub_windows(a, [0.0, 2.0 * dt]).is_empty(), "a window of 3 samples is its only run");
    assert!(r.sub_windows(a, [0.0, dt]).is_empty(), "shorter than its min");
    // B departs `in [0 s, 3 s]`: single samples, spread when there are more than the cap.
    let subs = r.sub_windows(b, [0.0, 3.0]);
    assert_eq!(subs.len(), MAX_SUB_WINDOWS, "{subs:?}");
    assert!(subs.iter().all(|s| s[0] == s[1]), "{subs:?}");
    assert!(subs[0][0].abs() < 1e-9 && (subs[MAX_SUB_WINDOWS - 1][0] - 3.0).abs() < 1e-9, "{subs:?}");
    assert!(subs.windows(2).all(|p| p[0][0] < p[1][0]), "{subs:?}");
    let few = r.sub_windows(b, [dt, 3.0 * dt]);
    assert_eq!(few.len(), 3, "{few:?}");
}

/// `islc serve` is ready before the sub-window corridors exist: a manager that defers them
/// solves only each route's base decision while loading, and picks each route's sub-windows up
/// from the tube cache once a twin (the background thread) has computed them.
#[test]
fn deferred_sub_windows_are_picked_up_from_the_cache_once_computed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    let hir = check(&example());
    let mut main = Routes::new(&hir, islc::hj::Accuracy::High, Some(Cache::open(&cache).expect("cache")))
        .unwrap_or_else(|d| panic!("{d:?}"));
    main.defer_sub_windows();
    main.load(|_, _, _| {}).expect("tubes");
    let n = main.infos().len();
    assert_eq!(main.solves(), 2 * n, "two solves per route: its base decision and its hold");
    assert!((0..n).all(|r| main.ready_sub_windows(r).is_empty()), "none ready yet");
    let mut twin = main.twin();
    let mut counts = Vec::new();
    twin.compute_sub_windows(|_, k| counts.push(k)).expect("computed");
    assert!(twin.solves() > 0 && counts.iter().sum::<usize>() > 0, "{counts:?}");
    for (r, &k) in counts.iter().enumerate() {
        let ready = main.ready_sub_windows(r);
        assert_eq!(ready.len(), k, "route {r}");
        let theirs = twin.ready_sub_windows(r);
        for ((ra, a), (rb, b)) in ready.iter().zip(&theirs) {
            assert_eq!((ra, a.departure, a.arrival), (rb, b.departure, b.arrival));
            assert_eq!(a.cells.as_deref(), b.cells.as_deref());
        }
    }
    assert_eq!(main.solves(), 2 * n, "the manager itself solved nothing more");
}

/// A restarted manager reads every route's decision against no reservation (the fast path's
/// corridor) from the tube cache: it solves nothing while loading, and the decisions are the
/// first manager's, bit for bit.
#[test]
fn a_restarted_manager_reads_the_routes_corridors_from_the_cache() {
    let dir = tempfile::tempdir().expect("tempdir");
    let cache = dir.path().join("cache");
    let ((mut first, infos), _) = routes(&cache);
    assert!(first.solves() >= infos.len(), "the first load solves every route");
    let ((mut again, _), _) = routes(&cache);
    assert_eq!(again.solves(), 0, "the second load solves nothing");
    for (r, info) in infos.iter().enumerate() {
        let (a, b) = (first.fast(r, &[]).expect("fast"), again.fast(r, &[]).expect("fast"));
        let key = |d: &Option<islc::serve::engine::Decision>| {
            d.as_ref()
                .map(|d| (d.admitted, d.departure, d.arrival, d.cells.as_ref().map(|c| c.as_ref().clone())))
        };
        assert_eq!(key(&a), key(&b), "route {}", info.name);
    }
    assert_eq!(again.solves(), 0, "nor does the fast path against no reservation");
}
