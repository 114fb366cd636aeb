//! Stable content hashes of cacheable (danger-free) tubes.
//!
//! The key is SHA-256 over a canonical JSON serialization of everything that determines the
//! tube's value function: the cache format version, the numerical scheme, the model (name,
//! parameters, states, inputs, disturbances, dynamics), the grid, the horizon and sampling,
//! and the tube's subtree with its set expressions. Names, spans, node ids and origins are
//! left out, so renaming a set or moving it in the file keeps the key; `serde_json` writes
//! f64 deterministically (shortest round-trip form), and struct fields in declaration order.
//!
//! The compiler does not know the runtime's scheme or precision, so the plan's hashes use
//! [`SCHEME_PLACEHOLDER`]; the runtime recomputes the key with [`content_hash`] and its real
//! scheme id (e.g. `"weno3-tvdrk3-lf-cfl0.75-f32"`).

use crate::model::SetExpr;
use crate::tlt::ir::{NodeId, NodeKind, Tlt};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};

/// Bumped whenever the canonical form or the meaning of a cached tube changes.
pub const CACHE_FORMAT_VERSION: u32 = 1;

/// The scheme id the compiler puts into plan hashes.
pub const SCHEME_PLACEHOLDER: &str = "default";

/// The canonical form of the subtree at `id` (children inlined, no ids, names or spans).
pub fn canonical(tlt: &Tlt, id: NodeId) -> Value {
    let c = |x: NodeId| canonical(tlt, x);
    match tlt.kind(id) {
        NodeKind::Set(leaf) => json!({ "set": set_value(&leaf.expr) }),
        NodeKind::Danger { vehicles } => json!({ "danger": vehicles }),
        NodeKind::Complement { of } => json!({ "complement": c(*of) }),
        NodeKind::Intersection { of } => {
            json!({ "intersection": of.iter().map(|&x| c(x)).collect::<Vec<_>>() })
        }
        NodeKind::Union { of } => json!({ "union": of.iter().map(|&x| c(x)).collect::<Vec<_>>() }),
        NodeKind::Reach { target, constraint, window } => {
            json!({ "reach": { "target": c(*target), "constraint": c(*constraint), "window": window } })
        }
        NodeKind::Rci { constraint, window } => {
            json!({ "rci": { "constraint": c(*constraint), "window": window } })
        }
        NodeKind::Forward { source, constraint, window } => {
            json!({ "forward": { "source": c(*source), "constraint": c(*constraint), "window": window } })
        }
        NodeKind::Corridor { forward, backward } => {
            json!({ "corridor": { "forward": c(*forward), "backward": c(*backward) } })
        }
        NodeKind::Online { offline, target, constraint, danger } => json!({ "online": {
            "offline": c(*offline), "target": c(*target), "constraint": c(*constraint), "danger": danger } }),
    }
}

/// A float that keeps its sign at infinity (serde_json writes every non-finite float as `null`,
/// which would make `x ≥ 0` and an empty `0 ≤ x ≤ -∞` one key).
fn float(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else if x > 0.0 {
        json!("inf")
    } else if x < 0.0 {
        json!("-inf")
    } else {
        json!("nan")
    }
}

fn floats(xs: &[f64]) -> Value {
    Value::Array(xs.iter().map(|&x| float(x)).collect())
}

/// The canonical form of a set expression (as its serde form, with signed infinities).
pub fn set_value(e: &SetExpr) -> Value {
    match e {
        SetExpr::Empty => json!("empty"),
        SetExpr::Full => json!("full"),
        SetExpr::Interval { axis, lo, hi } => json!({ "interval": [axis, float(*lo), float(*hi)] }),
        SetExpr::AngleInterval { axis, lo, hi } => json!({ "angle": [axis, float(*lo), float(*hi)] }),
        SetExpr::HalfSpace { coeffs, rhs } => json!({ "halfspace": {
            "coeffs": coeffs.iter().map(|(i, c)| json!([i, float(*c)])).collect::<Vec<_>>(), "rhs": float(*rhs) } }),
        SetExpr::Box { axes, lo, hi } => {
            json!({ "box": { "axes": axes, "lo": floats(lo), "hi": floats(hi) } })
        }
        SetExpr::Ball { axes, center, radius } => {
            json!({ "ball": { "axes": axes, "center": floats(center), "radius": float(*radius) } })
        }
        SetExpr::Polygon { axes, vertices } => json!({ "polygon": {
            "axes": axes, "vertices": vertices.iter().map(|v| floats(v)).collect::<Vec<_>>() } }),
        SetExpr::Union(xs) => json!({ "union": xs.iter().map(set_value).collect::<Vec<_>>() }),
        SetExpr::Intersection(xs) => json!({ "intersection": xs.iter().map(set_value).collect::<Vec<_>>() }),
        SetExpr::Complement(x) => json!({ "complement": set_value(x) }),
    }
}

/// The full canonical key of the tube at `id` computed with `scheme`.
pub fn canonical_key(tlt: &Tlt, id: NodeId, scheme: &str) -> Value {
    let node = tlt.node(id);
    let def = &tlt.models[node.model.0 as usize];
    json!({
        "format": CACHE_FORMAT_VERSION,
        "scheme": scheme,
        "model": def.model,
        "grid": def.grid,
        "time": { "horizon": tlt.time.horizon, "step": tlt.time.step, "samples": tlt.time.num_samples() },
        "tube": canonical(tlt, id),
    })
}

/// The SHA-256 of the canonical key as 64 lowercase hex digits (a plain hex string, as the
/// offline cache (`cache`) requires of its keys: it is used as a file name).
pub fn content_hash(tlt: &Tlt, id: NodeId, scheme: &str) -> String {
    let bytes = serde_json::to_vec(&canonical_key(tlt, id, scheme)).unwrap_or_default();
    sha256_hex(&bytes)
}

/// SHA-256 of `bytes` as 64 lowercase hex digits (every content hash and cache key of islc).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use std::fmt::Write;
    Sha256::digest(bytes).iter().fold(String::with_capacity(64), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

/// Content hashes of every node a plan computes, keyed by node: a Merkle tree over the plan's
/// steps. A node's hash covers its operation (set expressions with their model and grid,
/// windows, the clearance of a danger set, the offline content hash, the `t_b` rule) and its
/// operands' hashes; a tube's hash also covers the model it is solved with. So the hash of a
/// vehicle's corridor covers everything its value depends on, including, through its danger
/// set, the whole chain of higher-priority corridors, and nothing else: names, node ids, spans,
/// and vehicles it does not depend on leave it unchanged. The horizon, sampling, scheme and
/// precision are not included (the runtime adds them to its cache keys). A step whose operand
/// has no hash (not computed by an earlier step) gets none either.
pub fn plan_node_hashes(plan: &super::plan::Plan) -> std::collections::BTreeMap<NodeId, String> {
    use super::plan::Op;
    use std::collections::BTreeMap;
    let mut models: BTreeMap<_, Value> = BTreeMap::new();
    for m in &plan.models {
        models.insert(m.id, json!({ "model": m.model, "grid": m.grid }));
    }
    let mut out: BTreeMap<NodeId, String> = BTreeMap::new();
    for v in &plan.vehicles {
        let model = models.get(&v.model).cloned().unwrap_or(Value::Null);
        for s in &v.steps {
            let h = |n: &NodeId| out.get(n).cloned();
            let hs = |ns: &[NodeId]| ns.iter().map(|n| out.get(n).cloned()).collect::<Option<Vec<String>>>();
            let opt = |n: &Option<NodeId>| match n {
                None => Some(Value::Null),
                Some(n) => out.get(n).map(|h| json!(h)),
            };
            let value: Option<Value> = match &s.op {
                Op::EvalSet { model: m, expr, .. } => Some(json!({
                    "set": set_value(expr), "model": models.get(m).cloned().unwrap_or(Value::Null) })),
                Op::Complement { of } => h(of).map(|x| json!({ "complement": x })),
                Op::Intersection { of } => hs(of).map(|x| json!({ "intersection": x })),
                Op::Union { of } => hs(of).map(|x| json!({ "union": x })),
                Op::OfflineTube { tube, target, constraint, window, hash } => {
                    match (opt(target), h(constraint)) {
                        (Some(t), Some(c)) => Some(json!({ "offline": {
                            "tube": tube, "target": t, "constraint": c, "window": window,
                            "content": hash, "model": model } })),
                        _ => None,
                    }
                }
                Op::Danger { corridors, clearance, footprint, footprints, .. } => hs(corridors).map(|c| {
                    json!({ "danger": { "corridors": c, "clearance": float(*clearance),
                        "footprint": float(*footprint),
                        "footprints": footprints.iter().map(|&f| float(f)).collect::<Vec<_>>() } })
                }),
                Op::Corridor { forward, backward } => match (h(forward), h(backward)) {
                    (Some(f), Some(b)) => Some(json!({ "corridor": { "forward": f, "backward": b } })),
                    _ => None,
                },
                Op::Tube { tube, target, constraint, window } => match (opt(target), h(constraint)) {
                    (Some(t), Some(c)) => Some(json!({ "tube": {
                        "tube": tube, "target": t, "constraint": c, "window": window, "model": model } })),
                    _ => None,
                },
                Op::OnlineTube { offline, target, constraint, t_b, .. } => {
                    match (h(offline), h(target), h(constraint)) {
                        (Some(o), Some(t), Some(c)) => Some(json!({ "online": {
                            "offline": o, "target": t, "constraint": c, "t_b": t_b, "model": model } })),
                        _ => None,
                    }
                }
                Op::ForwardTube { source, constraint, window } => match (h(source), h(constraint)) {
                    (Some(s), Some(c)) => Some(json!({ "forward": {
                        "source": s, "constraint": c, "window": window, "model": model } })),
                    _ => None,
                },
                Op::BackwardTube { target, constraint, window } => match (h(target), h(constraint)) {
                    (Some(t), Some(c)) => Some(json!({ "backward": {
                        "target": t, "constraint": c, "window": window, "model": model } })),
                    _ => None,
                },
            };
            if let Some(value) = value {
                let bytes = serde_json::to_vec(&value).unwrap_or_default();
                out.insert(s.node, sha256_hex(&bytes));
            }
        }
    }
    out
}
