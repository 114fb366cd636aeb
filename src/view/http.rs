//! The viewer's endpoints over one results directory (read-only, `GET` only):
//!
//! | endpoint | answer |
//! |---|---|
//! | `GET /` | the page |
//! | `GET /viewer.js`, `GET /viewer.css` | its script and style |
//! | `GET /api/scene` | grid, times, vehicles (verdicts, windows, margins, reasons), layers, slice axes, boxes, road |
//! | `GET /api/frame?t=K&slice=AXIS:I,...` | every layer's mask at sample `K` (`application/octet-stream`, [`super::data::pack_mask`] each, in the scene's `layers` order); axes not named are projected |
//! | `GET /api/query?vehicle=V&t=K&x=X&y=Y&slice=...` | `islc query`'s answer at that point (other axes: held, or the least value's node) |
//! | `GET /api/trajectories` | the joint scenario of `joint.trajectories.json` (404 when there is none) |
//!
//! Errors are `{"error": {"code", "message"}}` with status 400 or 404, as the manager's.

use std::collections::HashMap;
use std::sync::Arc;

use axum::Router;
use axum::extract::{Query, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use serde_json::{Value, json};

use super::data::ResultsView;

/// A JSON answer.
pub fn json_answer(status: u16, body: &Value) -> Response {
    let status = StatusCode::from_u16(status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    let text = serde_json::to_string(body).unwrap_or_else(|_| "{}".into());
    (status, [(header::CONTENT_TYPE, HeaderValue::from_static("application/json"))], text).into_response()
}

fn error(status: u16, code: &str, message: impl Into<String>) -> Response {
    json_answer(status, &json!({ "error": { "code": code, "message": message.into() } }))
}

/// The page's script or style, by file name (`None` for any other name).
pub fn asset(name: &str) -> Option<Response> {
    let (body, kind) = match name {
        "viewer.js" => (super::SCRIPT, "text/javascript; charset=utf-8"),
        "viewer.css" => (super::STYLE, "text/css; charset=utf-8"),
        _ => return None,
    };
    Some(([(header::CONTENT_TYPE, HeaderValue::from_static(kind))], body).into_response())
}

/// The page in `mode` (`results` or `manager`).
pub fn index(mode: &str) -> Response {
    let html = super::page(&json!({ "mode": mode }), false);
    ([(header::CONTENT_TYPE, HeaderValue::from_static("text/html; charset=utf-8"))], html).into_response()
}

type Params = Query<HashMap<String, String>>;

fn sample(p: &HashMap<String, String>) -> Result<usize, Response> {
    let t = p.get("t").ok_or_else(|| error(400, "bad-query", "give the sample: `t=K`"))?;
    t.parse().map_err(|_| error(400, "bad-query", format!("`t={t}` is not a sample index")))
}

fn number(p: &HashMap<String, String>, name: &str) -> Result<f64, Response> {
    let v = p.get(name).ok_or_else(|| error(400, "bad-query", format!("give `{name}`")))?;
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| error(400, "bad-query", format!("`{name}={v}` is not a number")))
}

async fn frame(State(v): State<Arc<ResultsView>>, Query(p): Params) -> Response {
    let run = || -> Result<Vec<u8>, Response> {
        let t = sample(&p)?;
        let slice = v
            .parse_slice(p.get("slice").map_or("", String::as_str))
            .map_err(|e| error(400, "bad-query", e.0))?;
        v.frame(t, &slice).map_err(|e| error(400, "bad-query", e.0))
    };
    match run() {
        Ok(bytes) => ([(header::CONTENT_TYPE, HeaderValue::from_static("application/octet-stream"))], bytes)
            .into_response(),
        Err(r) => r,
    }
}

async fn query(State(v): State<Arc<ResultsView>>, Query(p): Params) -> Response {
    let run = || -> Result<Value, Response> {
        let t = sample(&p)?;
        let vehicle = p.get("vehicle").ok_or_else(|| error(400, "bad-query", "give `vehicle`"))?;
        let xy = [number(&p, "x")?, number(&p, "y")?];
        let slice = v
            .parse_slice(p.get("slice").map_or("", String::as_str))
            .map_err(|e| error(400, "bad-query", e.0))?;
        v.query(vehicle, t, xy, &slice).map_err(|e| error(400, "bad-query", e.0))
    };
    match run() {
        Ok(body) => json_answer(200, &body),
        Err(r) => r,
    }
}

/// The viewer's router over `view`.
pub fn router(view: Arc<ResultsView>) -> Router {
    Router::new()
        .route("/", get(|| async { index("results") }))
        .route(
            "/viewer.js",
            get(|| async { asset("viewer.js").unwrap_or_else(|| error(404, "not-found", "")) }),
        )
        .route(
            "/viewer.css",
            get(|| async { asset("viewer.css").unwrap_or_else(|| error(404, "not-found", "")) }),
        )
        .route(
            "/api/scene",
            get(|State(v): State<Arc<ResultsView>>| async move { json_answer(200, &v.scene()) }),
        )
        .route("/api/frame", get(frame))
        .route("/api/query", get(query))
        .route(
            "/api/trajectories",
            get(|State(v): State<Arc<ResultsView>>| async move {
                match v.trajectories() {
                    Some(t) => json_answer(200, t),
                    None => error(
                        404,
                        "no-trajectories",
                        "no joint.trajectories.json: run `islc simulate DIR --joint`",
                    ),
                }
            }),
        )
        .fallback(|uri: axum::http::Uri| async move {
            error(404, "not-found", format!("no endpoint {}", uri.path()))
        })
        .with_state(view)
}
