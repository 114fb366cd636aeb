//! Stable printed forms of a TLT: text (snapshots, `islc tlt`), JSON (serde) and Graphviz DOT.
//!
//! Output depends only on the arena (node order, vehicle order), never on hash-map order, so
//! it is byte-stable across runs and machines. Numbers are printed with at most six decimals.

use super::ir::{Node, NodeId, NodeKind, Origin, Tlt, TubeWindow};
use crate::check::hir::VehicleId;
use crate::model::{Model, SetExpr};
use crate::source::{SourceMap, Span};
use std::fmt::Write as _;

/// A number in short form: `0.2`, `-1.2`, `0.628319`, `inf`.
pub fn num(x: f64) -> String {
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// A set expression with the model's axis names: `x ∈ [-1, -0.7] ∧ y ∈ [0.2, 0.5]`.
pub fn set_expr(e: &SetExpr, model: &Model) -> String {
    let ax = |i: usize| model.states.get(i).map_or_else(|| format!("z{i}"), |s| s.name.clone());
    let axes = |is: &[usize]| is.iter().map(|&i| ax(i)).collect::<Vec<_>>().join(", ");
    match e {
        SetExpr::Empty => "empty".into(),
        SetExpr::Full => "full".into(),
        SetExpr::Interval { axis, lo, hi } => match (lo.is_finite(), hi.is_finite()) {
            (true, true) => format!("{} ∈ [{}, {}]", ax(*axis), num(*lo), num(*hi)),
            (true, false) => format!("{} ≥ {}", ax(*axis), num(*lo)),
            (false, true) => format!("{} ≤ {}", ax(*axis), num(*hi)),
            (false, false) => format!("{} ∈ ℝ", ax(*axis)),
        },
        SetExpr::AngleInterval { axis, lo, hi } => format!("{} ∈ arc[{}, {}]", ax(*axis), num(*lo), num(*hi)),
        SetExpr::HalfSpace { coeffs, rhs } => {
            let terms: Vec<String> = coeffs.iter().map(|(i, c)| format!("{}·{}", num(*c), ax(*i))).collect();
            format!("{} ≤ {}", terms.join(" + "), num(*rhs))
        }
        SetExpr::Box { axes: is, lo, hi } => {
            let parts: Vec<String> = is
                .iter()
                .zip(lo.iter().zip(hi))
                .map(|(&i, (l, h))| set_expr(&SetExpr::Interval { axis: i, lo: *l, hi: *h }, model))
                .collect();
            parts.join(" ∧ ")
        }
        SetExpr::Ball { axes: is, center, radius } => {
            let c: Vec<String> = center.iter().map(|&c| num(c)).collect();
            format!("|({}) - ({})| ≤ {}", axes(is), c.join(", "), num(*radius))
        }
        SetExpr::Polygon { axes: is, vertices } => {
            let v: Vec<String> =
                vertices.iter().map(|[a, b]| format!("({}, {})", num(*a), num(*b))).collect();
            format!("({}) ∈ polygon[{}]", axes(is), v.join(", "))
        }
        SetExpr::Union(xs) => {
            format!("({})", xs.iter().map(|x| set_expr(x, model)).collect::<Vec<_>>().join(" ∪ "))
        }
        SetExpr::Intersection(xs) => {
            format!("({})", xs.iter().map(|x| set_expr(x, model)).collect::<Vec<_>>().join(" ∩ "))
        }
        SetExpr::Complement(x) => format!("not ({})", set_expr(x, model)),
    }
}

fn window(w: &TubeWindow) -> String {
    match w {
        TubeWindow::Horizon => "horizon".into(),
        TubeWindow::Within { lo, hi } => format!("[{} s, {} s]", num(*lo), num(*hi)),
        TubeWindow::WithinEarliest { width, min_samples } => {
            format!("within {} s of earliest, ≥ {min_samples} samples", num(*width))
        }
    }
}

fn span_text(span: Span, map: Option<&SourceMap>) -> String {
    match map {
        Some(map) if (span.source.0 as usize) < map.len() => {
            let src = map.get(span.source);
            let (l1, c1) = src.line_col(span.start as usize);
            let (l2, c2) = src.line_col(span.end as usize);
            let prefix = if src.is_stdlib { format!("{}:", src.name) } else { String::new() };
            format!("{prefix}{l1}:{c1}-{l2}:{c2}")
        }
        _ => format!("@{}..{}", span.start, span.end),
    }
}

/// `src 3:5-3:20`, `from 3:5-3:20 by reach-avoid`, `synthetic`.
pub fn origin(o: &Origin, map: Option<&SourceMap>) -> String {
    match o {
        Origin::Source(s) => format!("src {}", span_text(*s, map)),
        Origin::Derived { from, pass } => format!("from {} by {pass}", span_text(*from, map)),
        Origin::Synthetic => "synthetic".into(),
    }
}

fn vehicle_names(tlt: &Tlt, vs: &[VehicleId]) -> String {
    vs.iter()
        .map(|v| {
            tlt.vehicles.get(v.0 as usize).map_or_else(|| format!("vehicle#{}", v.0), |t| t.name.clone())
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The operator and operands of a node, e.g. `reach(target: node-1, constraint: node-4)`.
pub fn describe(tlt: &Tlt, node: &Node) -> String {
    let ids = |xs: &[NodeId]| xs.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", ");
    let w =
        |wd: &TubeWindow| if wd.is_horizon() { String::new() } else { format!(", window: {}", window(wd)) };
    match &node.kind {
        NodeKind::Set(leaf) => {
            let model = &tlt.models[node.model.0 as usize].model;
            format!("set {} = {}", leaf.name, set_expr(&leaf.expr, model))
        }
        NodeKind::Danger { vehicles } => format!("danger({})", vehicle_names(tlt, vehicles)),
        NodeKind::Complement { of } => format!("complement({of})"),
        NodeKind::Intersection { of } => format!("intersection({})", ids(of)),
        NodeKind::Union { of } => format!("union({})", ids(of)),
        NodeKind::Reach { target, constraint, window } => {
            format!("reach(target: {target}, constraint: {constraint}{})", w(window))
        }
        NodeKind::Rci { constraint, window } => format!("rci(constraint: {constraint}{})", w(window)),
        NodeKind::Forward { source, constraint, window } => {
            format!("forward(source: {source}, constraint: {constraint}{})", w(window))
        }
        NodeKind::Corridor { forward, backward } => format!("corridor({forward}, {backward})"),
        NodeKind::Online { offline, target, constraint, danger } => format!(
            "online(offline: {offline}, target: {target}, constraint: {constraint}, danger: {}, over [0, t_b])",
            vehicle_names(tlt, danger)
        ),
    }
}

/// The vehicles to show: all, or the one named.
fn selected(tlt: &Tlt, only: Option<VehicleId>) -> Vec<VehicleId> {
    match only {
        Some(v) => vec![v],
        None => (0..tlt.vehicles.len() as u32).map(VehicleId).collect(),
    }
}

/// Vehicles in priority order (then any the priority order misses, in HIR order).
fn in_priority(tlt: &Tlt, vs: Vec<VehicleId>) -> Vec<VehicleId> {
    let ranks = tlt.ranks();
    let rank = |v: &VehicleId| ranks.get(v.0 as usize).copied().flatten().unwrap_or(usize::MAX);
    let mut vs = vs;
    vs.sort_by_key(|v| (rank(v), v.0));
    vs
}

/// The stable text form. Vehicles in priority order; each lists the nodes its roots reach that
/// no earlier vehicle listed, in id order, and names the nodes it shares with earlier ones.
pub fn text(tlt: &Tlt, map: Option<&SourceMap>, only: Option<VehicleId>) -> String {
    let mut out = String::new();
    let vs = in_priority(tlt, selected(tlt, only));
    let mut printed = vec![false; tlt.nodes.len()];
    let ranks = tlt.ranks();
    for v in vs {
        let tree = tlt.vehicle(v);
        let rank = ranks.get(v.0 as usize).copied().flatten().map_or(0, |r| r + 1);
        let model = &tlt.models[tree.model.0 as usize].model.name;
        let tag = |id: NodeId| {
            let n = tlt.node(id);
            format!("[{}, {}]", n.approx.as_str(), n.time.as_str())
        };
        let _ = writeln!(out, "vehicle {} (priority {rank}, model {model})", tree.name);
        let _ = writeln!(out, "  satisfaction = {} {}", tree.satisfaction, tag(tree.satisfaction));
        let _ = writeln!(out, "  corridor = {} {}", tree.corridor, tag(tree.corridor));
        let reach = tlt.reachable(&[tree.satisfaction, tree.corridor, tree.entry, tree.exit]);
        let shared: Vec<String> =
            reach.iter().filter(|i| printed[i.index()]).map(|i| i.to_string()).collect();
        if !shared.is_empty() {
            let _ = writeln!(out, "  shares {}", shared.join(", "));
        }
        for &id in &reach {
            let (i, node) = (id.index(), tlt.node(id));
            if !printed[i] {
                printed[i] = true;
                let _ = writeln!(
                    out,
                    "  {} = {}  [{}, {}]  {}",
                    id,
                    describe(tlt, node),
                    node.approx.as_str(),
                    node.time.as_str(),
                    origin(&node.origin, map)
                );
            }
        }
    }
    out
}

/// The JSON form: vehicles (roots and their tags) and every node they reach.
pub fn json(tlt: &Tlt, only: Option<VehicleId>) -> serde_json::Value {
    let vs = in_priority(tlt, selected(tlt, only));
    let mut roots = Vec::new();
    let mut vehicles = Vec::new();
    for v in &vs {
        let t = tlt.vehicle(*v);
        roots.extend([t.satisfaction, t.corridor, t.entry, t.exit]);
        let sat = tlt.node(t.satisfaction);
        vehicles.push(serde_json::json!({
            "name": t.name,
            "priority": tlt.priority.iter().position(|p| p == v).map(|r| r + 1),
            "model": t.model.0,
            "satisfaction": t.satisfaction,
            "approx": sat.approx,
            "time": sat.time,
            "corridor": t.corridor,
            "entry": t.entry,
            "exit": t.exit,
            "departure": t.departure,
            "arrival": t.arrival,
        }));
    }
    let reach = tlt.reachable_from(&roots);
    let nodes: Vec<serde_json::Value> = tlt
        .nodes
        .iter()
        .enumerate()
        .filter(|(i, _)| reach[*i])
        .map(|(i, n)| {
            let mut v = serde_json::to_value(n).unwrap_or(serde_json::Value::Null);
            if let Some(obj) = v.as_object_mut() {
                obj.insert("id".into(), serde_json::json!(i));
                obj.insert("text".into(), serde_json::json!(describe(tlt, n)));
            }
            v
        })
        .collect();
    serde_json::json!({ "vehicles": vehicles, "nodes": nodes })
}

fn dot_escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// Graphviz DOT: one box per node (colour by approximation), one ellipse per vehicle.
pub fn dot(tlt: &Tlt, only: Option<VehicleId>) -> String {
    let vs = in_priority(tlt, selected(tlt, only));
    let mut roots = Vec::new();
    let mut out = String::from("digraph tlt {\n  rankdir=TB;\n  node [shape=box, fontname=\"monospace\"];\n");
    for v in &vs {
        let t = tlt.vehicle(*v);
        roots.extend([t.satisfaction, t.corridor, t.entry, t.exit]);
        let name = dot_escape(&t.name);
        let _ = writeln!(out, "  \"v_{name}\" [shape=ellipse, label=\"{name}\"];");
        let _ = writeln!(out, "  \"v_{name}\" -> n{} [label=\"satisfaction\"];", t.satisfaction.0);
        let _ = writeln!(out, "  \"v_{name}\" -> n{} [label=\"corridor\", style=dashed];", t.corridor.0);
    }
    let reach = tlt.reachable_from(&roots);
    for (i, n) in tlt.nodes.iter().enumerate().filter(|(i, _)| reach[*i]) {
        let color = match n.approx {
            super::ir::Approx::Exact => "black",
            super::ir::Approx::Under => "blue",
            super::ir::Approx::Over => "red",
            super::ir::Approx::None => "orange",
        };
        let head = match &n.kind {
            NodeKind::Set(l) => format!("set {}", l.name),
            k => k.op_name().to_string(),
        };
        let label = format!("node-{i}\\n{}\\n{}, {}", dot_escape(&head), n.approx.as_str(), n.time.as_str());
        let _ = writeln!(out, "  n{i} [label=\"{label}\", color={color}];");
        let edges: Vec<(NodeId, &str)> = match &n.kind {
            NodeKind::Reach { target, constraint, .. } => {
                vec![(*target, "target"), (*constraint, "constraint")]
            }
            NodeKind::Rci { constraint, .. } => vec![(*constraint, "constraint")],
            NodeKind::Forward { source, constraint, .. } => {
                vec![(*source, "source"), (*constraint, "constraint")]
            }
            NodeKind::Online { offline, target, constraint, .. } => {
                vec![(*offline, "seed"), (*target, "target"), (*constraint, "constraint")]
            }
            NodeKind::Corridor { forward, backward } => vec![(*forward, "forward"), (*backward, "backward")],
            k => k.children().into_iter().map(|c| (c, "")).collect(),
        };
        for (c, l) in edges {
            let _ = writeln!(out, "  n{i} -> n{} [label=\"{l}\"];", c.0);
        }
    }
    out.push_str("}\n");
    out
}
