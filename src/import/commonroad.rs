//! CommonRoad scenario XML (versions 2018b and 2020a) to `.isl`, one file per intersection.
//!
//! [`parse`] reads the XML (with `roxmltree`: no DTDs, no entity expansion) into a
//! [`Scenario`]: lanelets (bounds, predecessors, successors, adjacency, traffic-sign and
//! traffic-light references, stop lines), traffic signs, traffic lights, intersections
//! (incomings with their left, straight and right successors and `isLeftOf`, crossings),
//! planning problems and dynamic obstacles. Every id is checked once and every reference is
//! resolved, so the emitter never meets a dangling id. Errors are E09xx diagnostics labelled at
//! the XML element.
//!
//! [`emit`] writes one intersection as `.isl` text (the mapping is documented in the guide,
//! `docs/src/commands/import.md`):
//! - a local frame: the intersection's lanelets are rotated (the angle whose axis-aligned
//!   bounding box has the least area, searched in 0.5° steps) and translated (the box's centre
//!   to the origin), so that the grid is tight;
//! - each lanelet as a union of convex quadrilaterals, one per pair of consecutive bound
//!   vertices (split into two triangles where the quadrilateral is not convex after rounding to
//!   centimetres), each with the heading band of its centre line; incoming lanelets are cut to
//!   their last `approach` metres and outgoing ones to their first;
//! - one vehicle per incoming lanelet and successor (left, straight, right), with the
//!   kinematic bicycle (`std::models::bicycle5d`, reference point the rear axle) and the bounds
//!   of CommonRoad vehicle type 1, 2 or 3 ([`VEHICLE_TYPES`]);
//! - the priority order from the right-of-way the file encodes ([`route_order`]);
//! - the grid from the geometry and the speed bound, coarsened until the tube storage estimate
//!   stays under a budget, with the estimate in a comment.
//!
//! Everything else (traffic lights, crossings, stop lines, dynamic obstacles, planning problems
//! in the route mode, signs other than priority, yield, stop and speed limits) is a W0901
//! warning and a comment in the output.

use crate::diagnostic::{Code, Diagnostic};
use crate::source::{SourceId, Span};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

// ---- the data model -------------------------------------------------------------------------

/// The CommonRoad format versions this reader knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Version {
    #[serde(rename = "2018b")]
    V2018b,
    #[serde(rename = "2020a")]
    V2020a,
}

impl Version {
    pub fn as_str(self) -> &'static str {
        match self {
            Version::V2018b => "2018b",
            Version::V2020a => "2020a",
        }
    }
}

pub type Point = [f64; 2];

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Lanelet {
    pub id: u64,
    pub left: Vec<Point>,
    pub right: Vec<Point>,
    pub predecessors: Vec<u64>,
    pub successors: Vec<u64>,
    /// `(id, same direction)`.
    pub adjacent_left: Option<(u64, bool)>,
    pub adjacent_right: Option<(u64, bool)>,
    pub traffic_signs: Vec<u64>,
    pub traffic_lights: Vec<u64>,
    pub has_stop_line: bool,
    #[serde(skip)]
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrafficSign {
    pub id: u64,
    /// `(sign id, additional values)`, e.g. `("274", ["13.89"])`.
    pub elements: Vec<(String, Vec<String>)>,
    #[serde(skip)]
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrafficLight {
    pub id: u64,
    #[serde(skip)]
    pub span: Span,
}

/// Which way a successor of an incoming turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Turn {
    Right,
    Straight,
    Left,
}

impl Turn {
    pub fn as_str(self) -> &'static str {
        match self {
            Turn::Right => "right",
            Turn::Straight => "straight",
            Turn::Left => "left",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Incoming {
    pub id: u64,
    pub lanelets: Vec<u64>,
    /// `(turn, lanelet)` in file order.
    pub successors: Vec<(Turn, u64)>,
    /// `<isLeftOf ref>`: this incoming lies to the left of the referenced one (seen by a driver
    /// on the referenced incoming, approaching the junction), so the referenced one comes from
    /// this one's right. (The vendored test junction's geometry reads so; commonroad-io keeps
    /// the reference as `left_of`.)
    pub is_left_of: Option<u64>,
    #[serde(skip)]
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Intersection {
    pub id: u64,
    pub incomings: Vec<Incoming>,
    pub crossings: Vec<u64>,
    #[serde(skip)]
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanningProblem {
    pub id: u64,
    pub position: Option<Point>,
    pub orientation: Option<f64>,
    pub velocity: Option<f64>,
    /// Goal time intervals in time steps.
    pub goal_times: Vec<(f64, f64)>,
    #[serde(skip)]
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Obstacle {
    pub id: u64,
    pub kind: String,
    pub dynamic: bool,
    #[serde(skip)]
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scenario {
    pub benchmark_id: String,
    pub version: Version,
    pub time_step: f64,
    pub lanelets: BTreeMap<u64, Lanelet>,
    pub traffic_signs: BTreeMap<u64, TrafficSign>,
    pub traffic_lights: BTreeMap<u64, TrafficLight>,
    pub intersections: Vec<Intersection>,
    pub planning_problems: Vec<PlanningProblem>,
    pub obstacles: Vec<Obstacle>,
}

// ---- vehicle parameters ---------------------------------------------------------------------

/// One of CommonRoad's documented vehicle parameter sets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleType {
    pub id: u8,
    pub name: &'static str,
    pub length: f64,
    pub width: f64,
    /// Centre of gravity to the front axle (`a`, `l_f`) and to the rear axle (`b`, `l_r`).
    pub a: f64,
    pub b: f64,
    pub max_steer: f64,
    pub max_steer_rate: f64,
    pub max_speed: f64,
    pub max_accel: f64,
}

impl VehicleType {
    pub fn wheelbase(&self) -> f64 {
        self.a + self.b
    }

    /// The radius of the disc around the rear axle that covers the body at every heading,
    /// taking the body's centre at the centre of gravity: `sqrt((b + L/2)² + (W/2)²)`, rounded
    /// up to the centimetre (what the output prints).
    pub fn footprint_radius(&self) -> f64 {
        let r = ((self.b + self.length / 2.0).powi(2) + (self.width / 2.0).powi(2)).sqrt();
        (r * 100.0).ceil() / 100.0
    }
}

/// CommonRoad vehicle types 1–3, from the parameter sets of "CommonRoad: Vehicle Models"
/// (Althoff, Würsching, TUM, version 2020a), as `parameters_vehicle1/2/3` of the PyPI package
/// `commonroad-vehicle-models` (3.0, which commonroad-io 2026.1 installs) give them: length and
/// width `l`, `w`; axle distances `a`, `b`; steering limits `steering.max` and
/// `steering.v_max`; `longitudinal.v_max` and `a_max`.
pub const VEHICLE_TYPES: [VehicleType; 3] = [
    VehicleType {
        id: 1,
        name: "Ford Escort",
        length: 4.298,
        width: 1.674,
        a: 0.88392,
        b: 1.50876,
        max_steer: 0.910,
        max_steer_rate: 0.4,
        max_speed: 45.8,
        max_accel: 11.5,
    },
    VehicleType {
        id: 2,
        name: "BMW 320i",
        length: 4.508,
        width: 1.610,
        a: 1.1561957064,
        b: 1.4227170936,
        max_steer: 1.066,
        max_steer_rate: 0.4,
        max_speed: 50.8,
        max_accel: 11.5,
    },
    VehicleType {
        id: 3,
        name: "VW Vanagon",
        length: 4.569,
        width: 1.844,
        a: 1.1507916024,
        b: 1.3211363976,
        max_steer: 1.023,
        max_steer_rate: 0.4,
        max_speed: 41.7,
        max_accel: 11.5,
    },
];

// ---- parsing --------------------------------------------------------------------------------

struct Reader {
    src: SourceId,
    errors: Vec<Diagnostic>,
}

impl Reader {
    fn span(&self, n: roxmltree::Node) -> Span {
        let r = n.range();
        // Label the opening tag only: an element's whole range can be thousands of lines.
        let end = n.document().input_text()[r.clone()].find('>').map_or(r.end, |k| r.start + k + 1);
        Span::new(self.src, r.start, end)
    }

    fn err(&mut self, code: Code, n: roxmltree::Node, msg: impl Into<String>, label: impl Into<String>) {
        let d = Diagnostic::error(code, msg).with_primary(self.span(n), label);
        self.errors.push(d);
    }

    fn id(&mut self, n: roxmltree::Node) -> Option<u64> {
        match n.attribute("id") {
            None => {
                self.err(
                    Code::E0903,
                    n,
                    format!("`<{}>` without an `id`", n.tag_name().name()),
                    "no `id` attribute",
                );
                None
            }
            Some(s) => match s.trim().parse::<u64>() {
                Ok(v) => Some(v),
                Err(_) => {
                    self.err(
                        Code::E0903,
                        n,
                        format!("`id=\"{s}\"` is not a non-negative integer"),
                        "bad `id`",
                    );
                    None
                }
            },
        }
    }

    fn reference(&mut self, n: roxmltree::Node) -> Option<u64> {
        match n.attribute("ref").map(|s| s.trim().parse::<u64>()) {
            Some(Ok(v)) => Some(v),
            _ => {
                self.err(
                    Code::E0903,
                    n,
                    format!("`<{}>` without a valid `ref`", n.tag_name().name()),
                    "expected `ref=\"<id>\"`",
                );
                None
            }
        }
    }

    fn number(&mut self, n: roxmltree::Node) -> Option<f64> {
        let t = n.text().unwrap_or("").trim();
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Some(v),
            _ => {
                self.err(
                    Code::E0903,
                    n,
                    format!("`<{}>` is not a finite number: `{t}`", n.tag_name().name()),
                    "expected a number",
                );
                None
            }
        }
    }

    fn child_number(&mut self, n: roxmltree::Node, tag: &str) -> Option<f64> {
        match child(n, tag) {
            Some(c) => self.number(c),
            None => {
                self.err(
                    Code::E0903,
                    n,
                    format!("`<{}>` without `<{tag}>`", n.tag_name().name()),
                    format!("no `<{tag}>`"),
                );
                None
            }
        }
    }

    fn point(&mut self, n: roxmltree::Node) -> Option<Point> {
        let x = self.child_number(n, "x")?;
        let y = self.child_number(n, "y")?;
        Some([x, y])
    }

    fn bound(&mut self, lanelet: roxmltree::Node, tag: &str) -> Vec<Point> {
        let Some(b) = child(lanelet, tag) else {
            self.err(Code::E0903, lanelet, format!("lanelet without `<{tag}>`"), format!("no `<{tag}>`"));
            return Vec::new();
        };
        let pts: Vec<Point> = children(b, "point").filter_map(|p| self.point(p)).collect();
        if pts.len() < 2 {
            self.err(
                Code::E0903,
                b,
                format!("`<{tag}>` with fewer than 2 points"),
                "a bound needs at least 2 points",
            );
        }
        pts
    }

    /// `<exact>v</exact>` or `<intervalStart>a</intervalStart><intervalEnd>b</intervalEnd>`
    /// (the interval's midpoint for a value, both ends for a time).
    fn value(&mut self, n: roxmltree::Node) -> Option<(f64, f64)> {
        if let Some(e) = child(n, "exact") {
            let v = self.number(e)?;
            return Some((v, v));
        }
        match (child(n, "intervalStart"), child(n, "intervalEnd")) {
            (Some(a), Some(b)) => Some((self.number(a)?, self.number(b)?)),
            _ => None,
        }
    }
}

fn child<'a, 'i>(n: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.children().find(|c| c.has_tag_name(tag))
}

fn children<'a, 'i: 'a>(
    n: roxmltree::Node<'a, 'i>,
    tag: &'a str,
) -> impl Iterator<Item = roxmltree::Node<'a, 'i>> + 'a {
    n.children().filter(move |c| c.has_tag_name(tag))
}

/// Read a CommonRoad scenario. `src` is the id under which `text` is registered in the source
/// map, so that the diagnostics point into it. Never panics; every error is a diagnostic.
pub fn parse(text: &str, src: SourceId) -> Result<Scenario, Vec<Diagnostic>> {
    let opts = roxmltree::ParsingOptions { allow_dtd: false, ..Default::default() };
    let doc = match roxmltree::Document::parse_with_options(text, opts) {
        Ok(d) => d,
        Err(e) => {
            let pos = e.pos();
            let offset = line_col_offset(text, pos.row as usize, pos.col as usize);
            let end = (offset + 1).min(text.len()).max(offset);
            return Err(vec![
                Diagnostic::error(Code::E0901, format!("not well-formed XML: {e}"))
                    .with_primary(Span::new(src, offset, end), "here")
                    .with_help("a CommonRoad scenario is an XML file whose root element is `<commonRoad>`"),
            ]);
        }
    };
    let root = doc.root_element();
    let mut r = Reader { src, errors: Vec::new() };
    if !root.has_tag_name("commonRoad") {
        r.err(
            Code::E0901,
            root,
            format!("the root element is `<{}>`, not `<commonRoad>`", root.tag_name().name()),
            "expected `<commonRoad>`",
        );
        return Err(r.errors);
    }
    let version = match root.attribute("commonRoadVersion").map(str::trim) {
        Some("2018b") => Version::V2018b,
        Some("2020a") => Version::V2020a,
        other => {
            let shown = other.map_or("no version".to_string(), |v| format!("version `{v}`"));
            r.errors.push(
                Diagnostic::error(Code::E0902, format!("unsupported CommonRoad {shown}"))
                    .with_primary(r.span(root), "`commonRoadVersion` must be \"2018b\" or \"2020a\"")
                    .with_help("convert the file with commonroad-io (read it and write it back as 2020a)"),
            );
            return Err(r.errors);
        }
    };
    let benchmark_id = root.attribute("benchmarkID").unwrap_or("scenario").to_string();
    let time_step = match root.attribute("timeStepSize").map(|s| s.trim().parse::<f64>()) {
        Some(Ok(v)) if v.is_finite() && v > 0.0 => v,
        _ => {
            r.err(Code::E0903, root, "`timeStepSize` missing or not a positive number", "bad `timeStepSize`");
            0.1
        }
    };

    let mut sc = Scenario {
        benchmark_id,
        version,
        time_step,
        lanelets: BTreeMap::new(),
        traffic_signs: BTreeMap::new(),
        traffic_lights: BTreeMap::new(),
        intersections: Vec::new(),
        planning_problems: Vec::new(),
        obstacles: Vec::new(),
    };
    // Every id of the file, for the duplicate check (CommonRoad ids are unique file-wide).
    let mut ids: BTreeMap<u64, Span> = BTreeMap::new();
    let mut claim = |r: &mut Reader, n: roxmltree::Node, id: u64| -> bool {
        let span = r.span(n);
        if let Some(first) = ids.get(&id) {
            r.errors.push(
                Diagnostic::error(Code::E0903, format!("id {id} is used twice"))
                    .with_primary(span, "second use")
                    .with_secondary(*first, "first use"),
            );
            false
        } else {
            ids.insert(id, span);
            true
        }
    };

    for n in root.children().filter(|n| n.is_element()) {
        match n.tag_name().name() {
            "lanelet" => {
                let Some(id) = r.id(n) else { continue };
                let mut left = r.bound(n, "leftBound");
                let mut right = r.bound(n, "rightBound");
                if left.len() >= 2 && right.len() >= 2 && left.len() != right.len() {
                    let k = left.len().max(right.len());
                    left = resample(&left, k);
                    right = resample(&right, k);
                }
                let refs = |r: &mut Reader, tag: &str| -> Vec<u64> {
                    children(n, tag).filter_map(|c| r.reference(c)).collect()
                };
                let predecessors = refs(&mut r, "predecessor");
                let successors = refs(&mut r, "successor");
                let traffic_signs = refs(&mut r, "trafficSignRef");
                let traffic_lights = refs(&mut r, "trafficLightRef");
                let adj = |r: &mut Reader, tag: &str| -> Option<(u64, bool)> {
                    let c = child(n, tag)?;
                    let id = r.reference(c)?;
                    Some((id, c.attribute("drivingDir") != Some("opposite")))
                };
                let adjacent_left = adj(&mut r, "adjacentLeft");
                let adjacent_right = adj(&mut r, "adjacentRight");
                if claim(&mut r, n, id) {
                    let span = r.span(n);
                    sc.lanelets.insert(
                        id,
                        Lanelet {
                            id,
                            left,
                            right,
                            predecessors,
                            successors,
                            adjacent_left,
                            adjacent_right,
                            traffic_signs,
                            traffic_lights,
                            has_stop_line: child(n, "stopLine").is_some(),
                            span,
                        },
                    );
                }
            }
            "trafficSign" => {
                let Some(id) = r.id(n) else { continue };
                let elements = children(n, "trafficSignElement")
                    .map(|e| {
                        let sign =
                            child(e, "trafficSignID").and_then(|t| t.text()).unwrap_or("").trim().to_string();
                        let values = children(e, "additionalValue")
                            .map(|v| v.text().unwrap_or("").trim().to_string())
                            .collect();
                        (sign, values)
                    })
                    .collect();
                if claim(&mut r, n, id) {
                    let span = r.span(n);
                    sc.traffic_signs.insert(id, TrafficSign { id, elements, span });
                }
            }
            "trafficLight" => {
                let Some(id) = r.id(n) else { continue };
                if claim(&mut r, n, id) {
                    let span = r.span(n);
                    sc.traffic_lights.insert(id, TrafficLight { id, span });
                }
            }
            "intersection" => {
                let Some(id) = r.id(n) else { continue };
                let mut incomings = Vec::new();
                for inc in children(n, "incoming") {
                    let Some(iid) = r.id(inc) else { continue };
                    let lanelets: Vec<u64> =
                        children(inc, "incomingLanelet").filter_map(|c| r.reference(c)).collect();
                    if lanelets.is_empty() {
                        r.err(
                            Code::E0903,
                            inc,
                            "an incoming without `<incomingLanelet>`",
                            "no incoming lanelet",
                        );
                    }
                    let mut successors = Vec::new();
                    for c in inc.children().filter(|c| c.is_element()) {
                        let turn = match c.tag_name().name() {
                            "successorsLeft" => Turn::Left,
                            "successorsStraight" => Turn::Straight,
                            "successorsRight" => Turn::Right,
                            _ => continue,
                        };
                        if let Some(l) = r.reference(c) {
                            successors.push((turn, l));
                        }
                    }
                    let is_left_of = child(inc, "isLeftOf").and_then(|c| r.reference(c));
                    if claim(&mut r, inc, iid) {
                        let span = r.span(inc);
                        incomings.push(Incoming { id: iid, lanelets, successors, is_left_of, span });
                    }
                }
                let crossings = children(n, "crossing")
                    .flat_map(|c| {
                        c.children().filter(|l| l.has_tag_name("crossingLanelet")).collect::<Vec<_>>()
                    })
                    .filter_map(|c| r.reference(c))
                    .collect();
                if claim(&mut r, n, id) {
                    let span = r.span(n);
                    sc.intersections.push(Intersection { id, incomings, crossings, span });
                }
            }
            "planningProblem" => {
                let Some(id) = r.id(n) else { continue };
                let init = child(n, "initialState");
                let position = init
                    .and_then(|s| child(s, "position"))
                    .and_then(|p| child(p, "point"))
                    .and_then(|p| r.point(p));
                let orientation = init
                    .and_then(|s| child(s, "orientation"))
                    .and_then(|o| r.value(o))
                    .map(|v| (v.0 + v.1) / 2.0);
                let velocity = init
                    .and_then(|s| child(s, "velocity"))
                    .and_then(|o| r.value(o))
                    .map(|v| (v.0 + v.1) / 2.0);
                let goal_times = children(n, "goalState")
                    .filter_map(|g| child(g, "time"))
                    .filter_map(|t| r.value(t))
                    .collect();
                if claim(&mut r, n, id) {
                    let span = r.span(n);
                    sc.planning_problems.push(PlanningProblem {
                        id,
                        position,
                        orientation,
                        velocity,
                        goal_times,
                        span,
                    });
                }
            }
            tag @ ("dynamicObstacle" | "staticObstacle" | "obstacle") => {
                let Some(id) = r.id(n) else { continue };
                let kind = child(n, "type").and_then(|t| t.text()).unwrap_or("unknown").trim().to_string();
                let dynamic = match tag {
                    "dynamicObstacle" => true,
                    "staticObstacle" => false,
                    // 2018b: `<obstacle><role>dynamic</role>`.
                    _ => child(n, "role").and_then(|t| t.text()).map(str::trim) == Some("dynamic"),
                };
                if claim(&mut r, n, id) {
                    let span = r.span(n);
                    sc.obstacles.push(Obstacle { id, kind, dynamic, span });
                }
            }
            _ => {}
        }
    }

    // Resolve every reference.
    let lanelet_ids: BTreeSet<u64> = sc.lanelets.keys().copied().collect();
    let dangling = |r: &mut Reader, span: Span, what: &str, id: u64, ok: bool| {
        if !ok {
            r.errors.push(
                Diagnostic::error(
                    Code::E0904,
                    format!("reference to {what} {id}, which the file does not define"),
                )
                .with_primary(span, format!("refers to {what} {id}")),
            );
        }
    };
    for l in sc.lanelets.values() {
        for &p in l.predecessors.iter().chain(&l.successors) {
            dangling(&mut r, l.span, "lanelet", p, lanelet_ids.contains(&p));
        }
        for (a, _) in l.adjacent_left.iter().chain(&l.adjacent_right) {
            dangling(&mut r, l.span, "lanelet", *a, lanelet_ids.contains(a));
        }
        for s in &l.traffic_signs {
            dangling(&mut r, l.span, "traffic sign", *s, sc.traffic_signs.contains_key(s));
        }
        for s in &l.traffic_lights {
            dangling(&mut r, l.span, "traffic light", *s, sc.traffic_lights.contains_key(s));
        }
    }
    for i in &sc.intersections {
        let incoming_ids: BTreeSet<u64> = i.incomings.iter().map(|x| x.id).collect();
        for inc in &i.incomings {
            for &l in inc.lanelets.iter().chain(inc.successors.iter().map(|(_, l)| l)) {
                dangling(&mut r, inc.span, "lanelet", l, lanelet_ids.contains(&l));
            }
            if let Some(o) = inc.is_left_of {
                dangling(&mut r, inc.span, "incoming", o, incoming_ids.contains(&o));
            }
        }
        for &c in &i.crossings {
            dangling(&mut r, i.span, "lanelet", c, lanelet_ids.contains(&c));
        }
    }
    if r.errors.is_empty() { Ok(sc) } else { Err(r.errors) }
}

fn line_col_offset(text: &str, row: usize, col: usize) -> usize {
    let mut offset = 0;
    for (k, line) in text.split_inclusive('\n').enumerate() {
        if k + 1 == row {
            let c: usize = line.chars().take(col.saturating_sub(1)).map(char::len_utf8).sum();
            return (offset + c).min(text.len());
        }
        offset += line.len();
    }
    text.len()
}

// ---- geometry -------------------------------------------------------------------------------

fn dist(a: Point, b: Point) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn lerp(a: Point, b: Point, t: f64) -> Point {
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

/// `n >= 2` points evenly spaced by arc length along a polyline of at least 2 points.
pub fn resample(poly: &[Point], n: usize) -> Vec<Point> {
    let mut s = vec![0.0];
    for w in poly.windows(2) {
        s.push(s[s.len() - 1] + dist(w[0], w[1]));
    }
    let total = s[s.len() - 1];
    (0..n)
        .map(|k| {
            let target = total * k as f64 / (n - 1).max(1) as f64;
            let i = s.partition_point(|&v| v < target).clamp(1, poly.len() - 1);
            let seg = s[i] - s[i - 1];
            let t = if seg > 0.0 { (target - s[i - 1]) / seg } else { 0.0 };
            lerp(poly[i - 1], poly[i], t.clamp(0.0, 1.0))
        })
        .collect()
}

/// The part of a lanelet between arc lengths `from` and `to` of its centre line (clamped to
/// the lanelet), as new left and right bounds with the same number of points.
pub fn clip(left: &[Point], right: &[Point], from: f64, to: f64) -> (Vec<Point>, Vec<Point>) {
    let n = left.len().min(right.len());
    if n < 2 {
        return (left.to_vec(), right.to_vec());
    }
    let centre: Vec<Point> = (0..n).map(|k| lerp(left[k], right[k], 0.5)).collect();
    let mut s = vec![0.0];
    for w in centre.windows(2) {
        s.push(s[s.len() - 1] + dist(w[0], w[1]));
    }
    let total = s[n - 1];
    let (from, to) = (from.clamp(0.0, total), to.clamp(0.0, total));
    let at = |target: f64| -> (usize, f64) {
        let i = s.partition_point(|&v| v < target).clamp(1, n - 1);
        let seg = s[i] - s[i - 1];
        (i, if seg > 0.0 { ((target - s[i - 1]) / seg).clamp(0.0, 1.0) } else { 0.0 })
    };
    let (i0, t0) = at(from);
    let (i1, t1) = at(to);
    let mut l = vec![lerp(left[i0 - 1], left[i0], t0)];
    let mut r = vec![lerp(right[i0 - 1], right[i0], t0)];
    for k in i0..i1 {
        if s[k] > from && s[k] < to {
            l.push(left[k]);
            r.push(right[k]);
        }
    }
    l.push(lerp(left[i1 - 1], left[i1], t1));
    r.push(lerp(right[i1 - 1], right[i1], t1));
    (l, r)
}

/// Arc length of a lanelet's centre line.
pub fn length(left: &[Point], right: &[Point]) -> f64 {
    let n = left.len().min(right.len());
    (1..n).map(|k| dist(lerp(left[k - 1], right[k - 1], 0.5), lerp(left[k], right[k], 0.5))).sum()
}

/// Round to centimetres (what the output prints).
fn round_cm(p: Point) -> Point {
    [(p[0] * 100.0).round() / 100.0, (p[1] * 100.0).round() / 100.0]
}

fn signed_area(vs: &[Point]) -> f64 {
    let n = vs.len();
    (0..n).map(|k| vs[k][0] * vs[(k + 1) % n][1] - vs[(k + 1) % n][0] * vs[k][1]).sum::<f64>() / 2.0
}

/// The checker's polygon test (E0213), repeated here with a margin: at least 3 vertices, an
/// area above 1 cm², every turn the same way, one full turn in all.
pub fn is_convex(vs: &[Point]) -> bool {
    let n = vs.len();
    if n < 3 {
        return false;
    }
    let area = signed_area(vs);
    if area.abs() < 1e-4 {
        return false;
    }
    let sign = area.signum();
    let mut turning = 0.0;
    for k in 0..n {
        let [ax, ay] = vs[k];
        let [bx, by] = vs[(k + 1) % n];
        let [cx, cy] = vs[(k + 2) % n];
        let (ux, uy, wx, wy) = (bx - ax, by - ay, cx - bx, cy - by);
        let cross = ux * wy - uy * wx;
        if cross * sign < 1e-9 {
            return false;
        }
        turning += cross.atan2(ux * wx + uy * wy);
    }
    (turning.abs() - std::f64::consts::TAU).abs() < 1e-6
}

/// One convex piece of a lanelet: its vertices (rounded to centimetres) and the heading of
/// the centre line along it (radians).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Piece {
    pub vertices: Vec<Point>,
    pub heading: f64,
}

/// The convex pieces of a lanelet given by its bounds (already in the output frame): one
/// quadrilateral per pair of consecutive vertex pairs, or two triangles where the rounded
/// quadrilateral is not convex; pieces with no area are dropped (`dropped` counts them). The
/// union of the pieces is the lanelet's polygon up to the centimetre rounding.
pub fn pieces(left: &[Point], right: &[Point], dropped: &mut usize) -> Vec<Piece> {
    let n = left.len().min(right.len());
    let mut out = Vec::new();
    for k in 1..n {
        let (l0, l1, r0, r1) =
            (round_cm(left[k - 1]), round_cm(left[k]), round_cm(right[k - 1]), round_cm(right[k]));
        let c0 = lerp(left[k - 1], right[k - 1], 0.5);
        let c1 = lerp(left[k], right[k], 0.5);
        let heading = (c1[1] - c0[1]).atan2(c1[0] - c0[0]);
        let mut quad = vec![r0, r1, l1, l0];
        quad.dedup();
        if quad.len() > 1 && quad[0] == quad[quad.len() - 1] {
            quad.pop();
        }
        if is_convex(&quad) {
            out.push(Piece { vertices: quad, heading });
            continue;
        }
        for tri in [vec![r0, r1, l1], vec![r0, l1, l0]] {
            if is_convex(&tri) {
                out.push(Piece { vertices: tri, heading });
            } else {
                *dropped += 1;
            }
        }
    }
    out
}

/// A rigid frame: `local = R(-angle) (p - origin)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub origin: Point,
    pub angle: f64,
}

impl Frame {
    pub fn apply(&self, p: Point) -> Point {
        let (s, c) = self.angle.sin_cos();
        let (dx, dy) = (p[0] - self.origin[0], p[1] - self.origin[1]);
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// The frame whose axes make the bounding box of `points` smallest (0.5° steps over a
    /// quarter turn), centred on that box.
    pub fn tight(points: &[Point]) -> Frame {
        let mut best = (f64::INFINITY, 0.0, [0.0, 0.0]);
        for k in 0..180 {
            let angle = (k as f64 * 0.5).to_radians();
            let f = Frame { origin: [0.0, 0.0], angle };
            let (lo, hi) = bbox(points.iter().map(|&p| f.apply(p)));
            let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
            if area < best.0 - 1e-9 {
                // The box's centre in the rotated frame, back in world coordinates.
                let cl = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
                let (s, c) = angle.sin_cos();
                best = (area, angle, [c * cl[0] - s * cl[1], s * cl[0] + c * cl[1]]);
            }
        }
        Frame { origin: best.2, angle: best.1 }
    }
}

fn bbox(points: impl Iterator<Item = Point>) -> (Point, Point) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in points {
        for a in 0..2 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

// ---- right of way -----------------------------------------------------------------------------

/// The right-of-way class of an incoming from the signs on its lanelets, their predecessors
/// and its successors in the junction (where many scenarios put them): 0 priority (German 301,
/// 306), 1 none, 2 yield or stop (205, 206, US R1-1, R1-2; these win over a priority sign).
pub fn sign_rank(sc: &Scenario, inc: &Incoming) -> (u8, Vec<u64>) {
    let mut rank = 1;
    let mut signs = Vec::new();
    let mut lanelets: Vec<u64> = inc.lanelets.clone();
    for l in &inc.lanelets {
        if let Some(ll) = sc.lanelets.get(l) {
            lanelets.extend(&ll.predecessors);
        }
    }
    lanelets.extend(inc.successors.iter().map(|(_, l)| *l));
    for l in lanelets {
        let Some(ll) = sc.lanelets.get(&l) else { continue };
        for s in &ll.traffic_signs {
            let Some(sign) = sc.traffic_signs.get(s) else { continue };
            for (id, _) in &sign.elements {
                let r = match id.as_str() {
                    "205" | "206" | "R1-1" | "R1-2" => 2,
                    "301" | "306" => 0,
                    _ => continue,
                };
                signs.push(*s);
                rank = if r == 2 || rank == 2 { 2 } else { r };
            }
        }
    }
    signs.sort_unstable();
    signs.dedup();
    (rank, signs)
}

/// The order of the incomings by right-before-left within one sign class: `A isLeftOf B` puts
/// `B` (which comes from `A`'s right) before `A`. A cycle (four arms, all right-before-left)
/// is broken at the incoming with the smallest id, which goes first; the edges not kept are
/// returned as `(before, after)` pairs of the cycle.
pub fn right_before_left(incomings: &[&Incoming]) -> (Vec<u64>, Vec<(u64, u64)>) {
    let ids: BTreeSet<u64> = incomings.iter().map(|i| i.id).collect();
    // edge a -> b: a before b.
    let mut edges: BTreeSet<(u64, u64)> = incomings
        .iter()
        .filter_map(|i| i.is_left_of.filter(|o| ids.contains(o)).map(|o| (o, i.id)))
        .collect();
    let mut order = Vec::new();
    let mut broken = Vec::new();
    let mut left: BTreeSet<u64> = ids;
    while !left.is_empty() {
        let free = left.iter().copied().find(|&n| !edges.iter().any(|&(a, b)| b == n && left.contains(&a)));
        let next = match free {
            Some(n) => n,
            None => {
                let n = *left.iter().next().unwrap_or(&0);
                for e in edges.iter().filter(|&&(a, b)| b == n && left.contains(&a)) {
                    broken.push(*e);
                }
                edges.retain(|&(_, b)| b != n);
                n
            }
        };
        order.push(next);
        left.remove(&next);
    }
    (order, broken)
}

// ---- emission -------------------------------------------------------------------------------

/// Options of [`emit`].
#[derive(Clone, Debug)]
pub struct Options {
    /// CommonRoad vehicle type (1, 2 or 3).
    pub vehicle_type: u8,
    /// Metres of each incoming lanelet (before the junction) and outgoing lanelet (after it)
    /// that the output keeps.
    pub approach: f64,
    /// Speed bound when no speed-limit sign applies (m/s).
    pub default_speed: f64,
    /// Tube storage the grid is coarsened to fit (bytes).
    pub memory_budget: f64,
    /// Horizon in seconds; `None` chooses one from the routes and the speed bound.
    pub horizon: Option<f64>,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            vehicle_type: 2,
            approach: 15.0,
            default_speed: 50.0 / 3.6,
            memory_budget: 6.0 * 1024f64.powi(3),
            horizon: None,
        }
    }
}

/// One route of the output: a vehicle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Route {
    pub name: String,
    pub incoming: u64,
    pub entry_lanelet: u64,
    pub turn: Turn,
    pub via: u64,
    pub exit_lanelet: u64,
    pub rank: u8,
}

/// What [`emit`] wrote.
#[derive(Clone, Debug)]
pub struct Emitted {
    pub intersection: u64,
    /// The `.isl` text (not yet formatted).
    pub text: String,
    pub routes: Vec<Route>,
    /// Nodes per axis: x, y, theta, delta, v.
    pub grid: [usize; 5],
    pub samples: usize,
    /// Estimated tube storage (bytes), as W0105 counts it.
    pub memory: f64,
    pub warnings: Vec<Diagnostic>,
}

fn fmt_num(v: f64) -> String {
    let r = (v * 100.0).round() / 100.0;
    let s = format!("{r:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
    if s == "-0" { "0".to_string() } else { s }
}

fn fmt_deg(rad: f64) -> String {
    format!("{} deg", fmt_num((rad.to_degrees() * 10.0).round() / 10.0))
}

/// The priority order of the routes: sign class first (priority road, none, yield/stop), then
/// within a class the turns that cross oncoming traffic (left) after the others, then the
/// incomings in right-before-left order, then right, straight, left.
pub fn route_order(routes: &mut [Route], rbl: &[u64]) {
    let pos = |i: u64| rbl.iter().position(|&x| x == i).unwrap_or(usize::MAX);
    routes.sort_by_key(|r| (r.rank, r.turn == Turn::Left, pos(r.incoming), r.turn, r.entry_lanelet, r.via));
}

/// Write intersection `id` of `sc` as `.isl` text. `Err` is an E0905 diagnostic (no such
/// intersection, or one without a route).
pub fn emit(sc: &Scenario, id: u64, opts: &Options) -> Result<Emitted, Box<Diagnostic>> {
    let Some(inter) = sc.intersections.iter().find(|i| i.id == id) else {
        let known: Vec<String> = sc.intersections.iter().map(|i| i.id.to_string()).collect();
        return Err(Box::new(
            Diagnostic::error(Code::E0905, format!("the scenario has no intersection {id}")).with_note(
                if known.is_empty() {
                    "the file has no `<intersection>` element".to_string()
                } else {
                    format!("its intersections: {}", known.join(", "))
                },
            ),
        ));
    };
    let vt = VEHICLE_TYPES.iter().find(|v| v.id == opts.vehicle_type).copied().unwrap_or(VEHICLE_TYPES[1]);
    let mut warnings = Vec::new();
    let mut unmapped: Vec<String> = Vec::new();
    let warn = |warnings: &mut Vec<Diagnostic>, unmapped: &mut Vec<String>, span: Span, msg: String| {
        unmapped.push(msg.clone());
        warnings.push(Diagnostic::warning(Code::W0901, msg).with_primary(span, "not mapped"));
    };

    // Routes: incoming lanelet -> successor inside the junction -> its first successor.
    let mut routes = Vec::new();
    let mut roles: BTreeMap<u64, &'static str> = BTreeMap::new();
    for inc in &inter.incomings {
        let (rank, _) = sign_rank(sc, inc);
        for &(turn, via) in &inc.successors {
            let entry = inc
                .lanelets
                .iter()
                .copied()
                .find(|l| sc.lanelets.get(l).is_some_and(|ll| ll.successors.contains(&via)))
                .or_else(|| inc.lanelets.first().copied());
            let Some(entry) = entry else { continue };
            let vl = &sc.lanelets[&via];
            let exit = vl.successors.first().copied().unwrap_or(via);
            if vl.successors.len() > 1 {
                warn(
                    &mut warnings,
                    &mut unmapped,
                    vl.span,
                    format!(
                        "lanelet {via} has {} successors; the route leaves by the first, {exit}",
                        vl.successors.len()
                    ),
                );
            }
            roles.insert(entry, "incoming");
            roles.insert(via, "in the junction");
            if exit != via {
                roles.entry(exit).or_insert("outgoing");
            }
            routes.push(Route {
                name: format!("{}_{entry}_{via}", turn.as_str()),
                incoming: inc.id,
                entry_lanelet: entry,
                turn,
                via,
                exit_lanelet: exit,
                rank,
            });
        }
    }
    if routes.is_empty() {
        return Err(Box::new(Diagnostic::error(Code::E0905, format!("intersection {id} has no route"))
            .with_primary(inter.span, "no incoming with a successor")
            .with_note("a route is an incoming lanelet and one of its successorsLeft, successorsStraight or successorsRight")));
    }
    // A lanelet that is incoming of one route and outgoing of another stays whole.
    let incoming_set: BTreeSet<u64> = routes.iter().map(|r| r.entry_lanelet).collect();
    let via_set: BTreeSet<u64> = routes.iter().map(|r| r.via).collect();

    // Clipped bounds, world coordinates.
    let mut shapes: BTreeMap<u64, (Vec<Point>, Vec<Point>)> = BTreeMap::new();
    for (&l, &role) in &roles {
        let ll = &sc.lanelets[&l];
        let len = length(&ll.left, &ll.right);
        let is_out = routes.iter().any(|r| r.exit_lanelet == l && r.exit_lanelet != r.via);
        let (from, to) = if via_set.contains(&l) || (incoming_set.contains(&l) && is_out) {
            (0.0, len)
        } else if role == "incoming" {
            ((len - opts.approach).max(0.0), len)
        } else {
            (0.0, opts.approach.min(len))
        };
        shapes.insert(l, clip(&ll.left, &ll.right, from, to));
    }
    let all: Vec<Point> = shapes.values().flat_map(|(l, r)| l.iter().chain(r).copied()).collect();
    let frame = Frame::tight(&all);
    let local: BTreeMap<u64, (Vec<Point>, Vec<Point>)> = shapes
        .iter()
        .map(|(&k, (l, r))| {
            (k, (l.iter().map(|&p| frame.apply(p)).collect(), r.iter().map(|&p| frame.apply(p)).collect()))
        })
        .collect();

    // Speed bound: the smallest speed limit (274) on the routes' lanelets, else the default.
    let mut vmax = opts.default_speed;
    let mut speed_signs = Vec::new();
    let mut other_signs: BTreeSet<u64> = BTreeSet::new();
    for l in roles.keys() {
        for s in &sc.lanelets[l].traffic_signs {
            let sign = &sc.traffic_signs[s];
            for (sid, vals) in &sign.elements {
                match sid.as_str() {
                    "274" => {
                        if let Some(v) = vals.first().and_then(|v| v.parse::<f64>().ok()).filter(|v| *v > 0.0)
                        {
                            vmax = if speed_signs.is_empty() { v } else { vmax.min(v) };
                            speed_signs.push(*s);
                        }
                    }
                    "205" | "206" | "301" | "306" | "R1-1" | "R1-2" => {}
                    _ => {
                        other_signs.insert(*s);
                    }
                }
            }
        }
    }
    let vmax = vmax.min(vt.max_speed);
    speed_signs.sort_unstable();
    speed_signs.dedup();
    for s in &other_signs {
        let sign = &sc.traffic_signs[s];
        let ids: Vec<&str> = sign
            .elements
            .iter()
            .map(|(i, _)| i.as_str())
            .filter(|i| !["274", "205", "206", "301", "306", "R1-1", "R1-2"].contains(i))
            .collect();
        warn(
            &mut warnings,
            &mut unmapped,
            sign.span,
            format!("traffic sign {s}: element {} is not mapped", ids.join(", ")),
        );
    }
    // Traffic lights, stop lines, crossings, obstacles, planning problems.
    let mut lights: BTreeSet<u64> = BTreeSet::new();
    for l in roles.keys() {
        let ll = &sc.lanelets[l];
        lights.extend(&ll.traffic_lights);
        if ll.has_stop_line {
            warn(
                &mut warnings,
                &mut unmapped,
                ll.span,
                format!("the stop line of lanelet {l} is not mapped"),
            );
        }
    }
    for t in &lights {
        warn(
            &mut warnings,
            &mut unmapped,
            sc.traffic_lights[t].span,
            format!("traffic light {t}: its cycle is not mapped (the priority order ignores it)"),
        );
    }
    for c in &inter.crossings {
        warn(
            &mut warnings,
            &mut unmapped,
            sc.lanelets[c].span,
            format!("crossing lanelet {c} (pedestrians, cyclists) is not mapped"),
        );
    }
    for o in &sc.obstacles {
        let what = if o.dynamic { "dynamic" } else { "static" };
        warn(
            &mut warnings,
            &mut unmapped,
            o.span,
            format!(
                "{what} obstacle {} ({}) is not mapped (no time-varying occupants in the language)",
                o.id, o.kind
            ),
        );
    }
    for p in &sc.planning_problems {
        warn(
            &mut warnings,
            &mut unmapped,
            p.span,
            format!("planning problem {} is not mapped (the output has one vehicle per route)", p.id),
        );
    }

    // Priority order.
    let mut rbl_all = Vec::new();
    let mut broken_all = Vec::new();
    for rank in 0..3u8 {
        let group: Vec<&Incoming> = inter.incomings.iter().filter(|i| sign_rank(sc, i).0 == rank).collect();
        let (order, broken) = right_before_left(&group);
        rbl_all.extend(order);
        broken_all.extend(broken);
    }
    for (a, b) in &broken_all {
        let span = inter.incomings.iter().find(|i| i.id == *a).map_or(inter.span, |i| i.span);
        warnings.push(
            Diagnostic::warning(Code::W0902, format!("right-before-left is cyclic: incoming {b} is put before incoming {a}, which has the right of way"))
                .with_primary(span, "this incoming's right of way over the next is not kept")
                .with_note("a priority order is total; at a junction where every arm yields to its right, one arm must go first"),
        );
    }
    route_order(&mut routes, &rbl_all);

    // Grid.
    let pieces_of: BTreeMap<u64, Vec<Piece>> = {
        let mut dropped = 0;
        let m = local.iter().map(|(&k, (l, r))| (k, pieces(l, r, &mut dropped))).collect();
        if dropped > 0 {
            warnings.push(
                Diagnostic::warning(
                    Code::W0903,
                    format!("{dropped} lanelet pieces with no area after rounding were dropped"),
                )
                .with_primary(inter.span, "in this intersection's lanelets"),
            );
        }
        m
    };
    let pts: Vec<Point> = pieces_of.values().flatten().flat_map(|p| p.vertices.iter().copied()).collect();
    let (lo, hi) = bbox(pts.iter().copied());
    // Lanelets with no area, or coordinates so far apart that no grid can hold them.
    let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    if !(extent.is_finite() && extent > 0.0 && extent <= 10_000.0) {
        return Err(Box::new(
            Diagnostic::error(Code::E0905, format!("intersection {id} has no usable geometry"))
                .with_primary(inter.span, "its lanelets span no area, or more than 10 km")
                .with_note("the grid covers the lanelets of the intersection's routes in a local frame"),
        ));
    }
    let margin = 1.0;
    let lo = [((lo[0] - margin) * 2.0).floor() / 2.0, ((lo[1] - margin) * 2.0).floor() / 2.0];
    let hi = [((hi[0] + margin) * 2.0).ceil() / 2.0, ((hi[1] + margin) * 2.0).ceil() / 2.0];
    let lane_width = local
        .values()
        .flat_map(|(l, r)| l.iter().zip(r).map(|(a, b)| dist(*a, *b)))
        .filter(|w| *w > 0.5)
        .fold(f64::INFINITY, f64::min);
    let lane_width = if lane_width.is_finite() { lane_width } else { 3.5 };
    let route_len = |r: &Route| -> f64 {
        [r.entry_lanelet, r.via, r.exit_lanelet]
            .iter()
            .collect::<BTreeSet<_>>()
            .iter()
            .map(|l| local.get(l).map_or(0.0, |(a, b)| length(a, b)))
            .sum()
    };
    let longest = routes.iter().map(route_len).fold(0.0, f64::max);
    let dt = 0.5;
    // Crossing the longest route at half the speed bound, one and a half times over, plus the
    // time to pass one vehicle per route ahead.
    let horizon = opts.horizon.unwrap_or_else(|| {
        let t = 1.5 * longest / (vmax / 2.0) + 2.0;
        (t / dt).ceil() * dt
    });
    let horizon = (horizon / dt).ceil().max(2.0) * dt;
    let samples = (horizon / dt).round() as usize + 1;
    let (nt, nd, nv) = (24usize, 5usize, 8usize);
    let mut cell = (lane_width / 3.0).clamp(0.5, 2.0);
    let nodes_for = |cell: f64| -> (usize, usize) {
        let nx = (((hi[0] - lo[0]) / cell).ceil() as usize + 1).clamp(11, 201);
        let ny = (((hi[1] - lo[1]) / cell).ceil() as usize + 1).clamp(11, 201);
        (nx, ny)
    };
    let memory_of =
        |nx: usize, ny: usize| (samples * nx * ny * nt * nd * nv) as f64 * 4.0 * 3.0 * routes.len() as f64;
    let (mut nx, mut ny) = nodes_for(cell);
    for _ in 0..200 {
        if memory_of(nx, ny) <= opts.memory_budget || (nx <= 11 && ny <= 11) {
            break;
        }
        cell *= 1.1;
        (nx, ny) = nodes_for(cell);
    }
    let memory = memory_of(nx, ny);

    // ---- the text ----
    let mut o = String::new();
    let gib = memory / 1024f64.powi(3);
    let _ = writeln!(
        o,
        "// Imported from CommonRoad scenario {} (format {}), intersection {id},",
        sc.benchmark_id,
        sc.version.as_str()
    );
    let _ = writeln!(o, "// by `islc import commonroad`. Edit freely; re-importing overwrites the file.");
    let _ = writeln!(o, "//");
    let (x0, y0) = (frame.origin[0], frame.origin[1]);
    let shift = |v: f64, name: &str| {
        if v < 0.0 { format!("{name} + {}", fmt_num(-v)) } else { format!("{name} - {}", fmt_num(v)) }
    };
    let _ = writeln!(
        o,
        "// Local frame (metres), with (X, Y) the scenario's coordinates and a = {}:",
        fmt_deg(frame.angle)
    );
    let _ = writeln!(o, "//     x = cos(a) ({}) + sin(a) ({}),", shift(x0, "X"), shift(y0, "Y"));
    let _ = writeln!(o, "//     y = -sin(a) ({}) + cos(a) ({}).", shift(x0, "X"), shift(y0, "Y"));
    let _ = writeln!(
        o,
        "// Lanelets are unions of convex pieces (one per pair of bound vertices, rounded to 1 cm);"
    );
    let _ = writeln!(
        o,
        "// incoming lanelets keep their last {} m, outgoing ones their first {} m.",
        fmt_num(opts.approach),
        fmt_num(opts.approach)
    );
    let _ = writeln!(o, "//");
    let _ = writeln!(
        o,
        "// Vehicles: CommonRoad vehicle type {} ({}); the kinematic single-track model",
        vt.id, vt.name
    );
    let _ = writeln!(
        o,
        "// is the bicycle (reference point: the rear axle), wheelbase {:.3} m, steering",
        vt.wheelbase()
    );
    let _ = writeln!(
        o,
        "// within {} rad at {} rad/s, acceleration {} m/s^2, speeds up to {} m/s",
        vt.max_steer,
        vt.max_steer_rate,
        vt.max_accel,
        fmt_num(vmax)
    );
    let _ = writeln!(
        o,
        "// ({}).",
        if speed_signs.is_empty() {
            "no speed-limit sign: the default, 50 km/h".to_string()
        } else {
            format!("the least speed-limit sign of {speed_signs:?}")
        }
    );
    let _ = writeln!(
        o,
        "// Footprint: the disc around the rear axle that covers the {} m x {} m body",
        vt.length, vt.width
    );
    let _ = writeln!(o, "// at every heading, radius {} m.", fmt_num(vt.footprint_radius()));
    let _ = writeln!(o, "//");
    let _ = writeln!(o, "// Not mapped:");
    if unmapped.is_empty() && broken_all.is_empty() {
        let _ = writeln!(o, "// - nothing");
    }
    for u in &unmapped {
        let _ = writeln!(o, "// - {u}");
    }
    for (a, b) in &broken_all {
        let _ =
            writeln!(o, "// - right-before-left of incoming {a} over incoming {b} (a cycle: {b} goes first)");
    }
    o.push('\n');
    let _ = writeln!(o, "use std::models::bicycle5d;\n");
    let _ = writeln!(
        o,
        "// {nx} x {ny} x {nt} x {nd} x {nv} = {} nodes, cells of {} m x {} m; tube storage about {:.1} GiB",
        nx * ny * nt * nd * nv,
        fmt_num((hi[0] - lo[0]) / (nx - 1) as f64),
        fmt_num((hi[1] - lo[1]) / (ny - 1) as f64),
        gib
    );
    let _ = writeln!(
        o,
        "// ({samples} samples x nodes x 4 bytes x 3 tubes x {} vehicles). The steering",
        routes.len()
    );
    let _ =
        writeln!(o, "// and speed axes end at the limits, so their end nodes obey them at any --grid-scale.");
    let _ = writeln!(o, "grid bicycle5d {{");
    let _ = writeln!(o, "    x: [{}, {}] m / {nx};", fmt_num(lo[0]), fmt_num(hi[0]));
    let _ = writeln!(o, "    y: [{}, {}] m / {ny};", fmt_num(lo[1]), fmt_num(hi[1]));
    let _ = writeln!(o, "    theta: [-pi, pi) / {nt};");
    let _ = writeln!(o, "    delta: [-{}, {}] / {nd};", vt.max_steer, vt.max_steer);
    let _ = writeln!(o, "    v: [0, {}] m/s / {nv};", fmt_num(vmax));
    let _ = writeln!(o, "}}\n");
    let _ = writeln!(o, "horizon {} s every {} s;", fmt_num(horizon), fmt_num(dt));
    let _ = writeln!(o, "clearance 0.25 m;\n");
    let _ = writeln!(o, "set heading(dir: angle) = theta in [dir - 45 deg, dir + 45 deg];");
    let _ = writeln!(
        o,
        "set limits = v in [0, {}] m/s and delta in [-{}, {}];\n",
        fmt_num(vmax),
        vt.max_steer,
        vt.max_steer
    );
    let poly = |p: &Piece| -> String {
        let vs: Vec<String> =
            p.vertices.iter().map(|v| format!("({}, {})", fmt_num(v[0]), fmt_num(v[1]))).collect();
        format!("((x, y) in polygon({} m) and heading({}))", vs.join(" m, "), fmt_deg(p.heading))
    };
    for (l, role) in &roles {
        let ps = &pieces_of[l];
        let _ = writeln!(
            o,
            "// Lanelet {l} ({role}), {} convex piece{}.",
            ps.len(),
            if ps.len() == 1 { "" } else { "s" }
        );
        if ps.is_empty() {
            let _ = writeln!(o, "set lanelet_{l} = false;");
            continue;
        }
        let body: Vec<String> = ps.iter().map(poly).collect();
        let _ = writeln!(o, "set lanelet_{l} = {};", body.join(" or "));
    }
    o.push('\n');
    // Entries and exits: the first `GATE` metres of the incoming lanelet, the last of the exit.
    const GATE: f64 = 5.0;
    let bare = |p: &Piece| -> String {
        let vs: Vec<String> =
            p.vertices.iter().map(|v| format!("({}, {})", fmt_num(v[0]), fmt_num(v[1]))).collect();
        format!("(x, y) in polygon({} m)", vs.join(" m, "))
    };
    let mut entries = BTreeSet::new();
    let mut exits = BTreeSet::new();
    for r in &routes {
        entries.insert(r.entry_lanelet);
        exits.insert(r.exit_lanelet);
    }
    let gate = |l: u64, at_start: bool| -> String {
        let (a, b) = &local[&l];
        let len = length(a, b);
        let (ca, cb) =
            if at_start { clip(a, b, 0.0, GATE.min(len)) } else { clip(a, b, (len - GATE).max(0.0), len) };
        let mut dropped = 0;
        let ps: Vec<String> = pieces(&ca, &cb, &mut dropped).iter().map(bare).collect();
        if ps.is_empty() { "false".to_string() } else { ps.join(" or ") }
    };
    for &l in &entries {
        let _ =
            writeln!(o, "set entry_{l} = {}; // the first {} m of lanelet {l}", gate(l, true), fmt_num(GATE));
    }
    for &l in &exits {
        let _ =
            writeln!(o, "set exit_{l} = {}; // the last {} m of lanelet {l}", gate(l, false), fmt_num(GATE));
    }
    o.push('\n');
    let _ = writeln!(
        o,
        "// Right of way: signs first (priority road, none, yield or stop), then straight and right"
    );
    let _ =
        writeln!(o, "// turns before left turns, then right-before-left (`isLeftOf`) between the incomings.");
    let names: Vec<&str> = routes.iter().map(|r| r.name.as_str()).collect();
    if names.len() == 1 {
        let _ = writeln!(o, "priority {};\n", names[0]);
    } else {
        let _ = writeln!(o, "priority {};\n", names.join(" > "));
    }
    let window_end = ((horizon / 3.0) / dt).round() * dt;
    for (k, r) in routes.iter().enumerate() {
        let rank = ["priority road", "no sign", "yield or stop sign"][r.rank as usize];
        let _ = writeln!(
            o,
            "// Incoming {} ({rank}): lanelet {} {} through lanelet {} to lanelet {}.",
            r.incoming,
            r.entry_lanelet,
            match r.turn {
                Turn::Straight => "goes straight",
                Turn::Left => "turns left",
                Turn::Right => "turns right",
            },
            r.via,
            r.exit_lanelet
        );
        let lanes: Vec<String> = [r.entry_lanelet, r.via, r.exit_lanelet]
            .iter()
            .collect::<BTreeSet<_>>()
            .iter()
            .map(|l| format!("lanelet_{l}"))
            .collect();
        let _ = writeln!(
            o,
            "vehicle {}: bicycle5d(wheelbase = {:.3} m, max_steer_rate = {} rad/s, max_accel = {} m/s^2) {{",
            r.name,
            vt.wheelbase(),
            vt.max_steer_rate,
            vt.max_accel
        );
        let _ =
            writeln!(o, "    entry entry_{} depart in [0 s, {} s];", r.entry_lanelet, fmt_num(window_end));
        let _ =
            writeln!(o, "    exit exit_{} arrive within 2 s of earliest (min 3 samples);", r.exit_lanelet);
        let _ = writeln!(o, "    footprint radius {} m;", fmt_num(vt.footprint_radius()));
        let conflict = if k == 0 { "" } else { " and always not conflict(higher)" };
        let _ = writeln!(
            o,
            "    spec eventually exit_{} and always ({}) and always limits{conflict};",
            r.exit_lanelet,
            lanes.join(" or ")
        );
        let _ = writeln!(o, "}}\n");
    }
    Ok(Emitted { intersection: id, text: o, routes, grid: [nx, ny, nt, nd, nv], samples, memory, warnings })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sid() -> SourceId {
        SourceId(0)
    }

    #[test]
    fn resample_keeps_the_ends_and_spacing() {
        let p = resample(&[[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]], 4);
        assert_eq!(p.len(), 4);
        assert!(
            (p[1][0] - 1.0).abs() < 1e-12 && (p[2][0] - 2.0).abs() < 1e-12 && (p[3][0] - 3.0).abs() < 1e-12
        );
    }

    #[test]
    fn clip_cuts_by_centre_line_arc_length() {
        let l = [[0.0, 1.0], [10.0, 1.0], [20.0, 1.0]];
        let r = [[0.0, -1.0], [10.0, -1.0], [20.0, -1.0]];
        let (cl, cr) = clip(&l, &r, 15.0, 100.0);
        assert_eq!(cl, vec![[15.0, 1.0], [20.0, 1.0]]);
        assert_eq!(cr, vec![[15.0, -1.0], [20.0, -1.0]]);
        let (cl, _) = clip(&l, &r, 5.0, 12.0);
        assert_eq!(cl, vec![[5.0, 1.0], [10.0, 1.0], [12.0, 1.0]]);
        assert!((length(&l, &r) - 20.0).abs() < 1e-12);
    }

    #[test]
    fn convexity_matches_the_checker() {
        assert!(is_convex(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]));
        assert!(is_convex(&[[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]]));
        // A bow tie and a notch.
        assert!(!is_convex(&[[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]));
        assert!(!is_convex(&[[0.0, 0.0], [2.0, 0.0], [1.0, 0.2], [2.0, 1.0], [0.0, 1.0]]));
        assert!(!is_convex(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]));
    }

    #[test]
    fn a_sharp_bend_splits_into_triangles() {
        // The inner bound folds back: the quadrilateral is not convex.
        let left = [[0.0, 0.0], [0.2, 0.1]];
        let right = [[0.0, -3.0], [3.0, -0.5]];
        let mut dropped = 0;
        let ps = pieces(&left, &right, &mut dropped);
        assert!(ps.iter().all(|p| is_convex(&p.vertices)));
        assert!(!ps.is_empty());
    }

    #[test]
    fn the_tight_frame_aligns_a_diagonal_road() {
        let pts: Vec<Point> =
            (0..20).flat_map(|k| [[k as f64, k as f64], [k as f64 + 1.0, k as f64 - 1.0]]).collect();
        let f = Frame::tight(&pts);
        let (lo, hi) = bbox(pts.iter().map(|&p| f.apply(p)));
        // 45 degrees: the road runs along one axis; the box is centred.
        assert!(((hi[0] - lo[0]).min(hi[1] - lo[1]) - 2f64.sqrt()).abs() < 1e-6, "{lo:?} {hi:?}");
        assert!((lo[0] + hi[0]).abs() < 1e-9 && (lo[1] + hi[1]).abs() < 1e-9);
    }

    #[test]
    fn right_before_left_breaks_a_four_arm_cycle() {
        let inc = |id, left| Incoming {
            id,
            lanelets: vec![],
            successors: vec![],
            is_left_of: Some(left),
            span: Span::new(sid(), 0, 0),
        };
        let a = [inc(1, 2), inc(2, 3), inc(3, 4), inc(4, 1)];
        let refs: Vec<&Incoming> = a.iter().collect();
        let (order, broken) = right_before_left(&refs);
        // 1 is left of 2, so 2 goes before 1; 2 before 1 is the edge the cycle loses.
        assert_eq!(order, vec![1, 4, 3, 2]);
        assert_eq!(broken, vec![(2, 1)]);
        // A T junction: 3 is left of 2, 2 of 1: 1 comes from everybody's right.
        let b = [inc(3, 2), inc(2, 1), Incoming { is_left_of: None, ..inc(1, 0) }];
        let refs: Vec<&Incoming> = b.iter().collect();
        assert_eq!(right_before_left(&refs), (vec![1, 2, 3], vec![]));
    }

    fn parse_err(text: &str) -> Vec<Code> {
        match parse(text, sid()) {
            Ok(_) => vec![],
            Err(ds) => ds.iter().map(|d| d.code).collect(),
        }
    }

    #[test]
    fn bad_input_is_a_diagnostic() {
        assert_eq!(parse_err("not xml at all <"), vec![Code::E0901]);
        assert_eq!(parse_err("<osm/>"), vec![Code::E0901]);
        assert_eq!(
            parse_err(r#"<commonRoad commonRoadVersion="2099z" timeStepSize="0.1"/>"#),
            vec![Code::E0902]
        );
        assert_eq!(parse_err(r#"<commonRoad timeStepSize="0.1"/>"#), vec![Code::E0902]);
        let lanelet = |id: &str, extra: &str| {
            format!(
                r#"<lanelet {id}><leftBound><point><x>0</x><y>1</y></point><point><x>5</x><y>1</y></point></leftBound>
                <rightBound><point><x>0</x><y>-1</y></point><point><x>5</x><y>-1</y></point></rightBound>{extra}</lanelet>"#
            )
        };
        let doc = |body: String| {
            format!(r#"<commonRoad commonRoadVersion="2020a" timeStepSize="0.1">{body}</commonRoad>"#)
        };
        assert_eq!(parse_err(&doc(lanelet("", ""))), vec![Code::E0903]);
        assert_eq!(parse_err(&doc(lanelet(r#"id="x""#, ""))), vec![Code::E0903]);
        assert_eq!(parse_err(&doc(lanelet(r#"id="1""#, r#"<successor ref="7"/>"#))), vec![Code::E0904]);
        assert_eq!(parse_err(&doc(lanelet(r#"id="1""#, "") + &lanelet(r#"id="1""#, ""))), vec![Code::E0903]);
        assert_eq!(
            parse_err(&doc(
                r#"<lanelet id="1"><leftBound><point><x>nan</x><y>0</y></point></leftBound></lanelet>"#
                    .into()
            )),
            vec![Code::E0903, Code::E0903, Code::E0903]
        );
        let ok = parse(&doc(lanelet(r#"id="1""#, r#"<successor ref="1"/>"#)), sid()).expect("parses");
        assert_eq!(ok.lanelets[&1].successors, vec![1]);
        assert_eq!(ok.version, Version::V2020a);
        // A DTD (an entity expansion bomb's carrier) is refused.
        assert_eq!(parse_err(r#"<!DOCTYPE x [<!ENTITY a "aaaa">]><commonRoad/>"#), vec![Code::E0901]);
    }

    fn junction(coords: &[(&str, [f64; 4])]) -> String {
        // Lanelets 1 (incoming) -> 2 (in the junction) -> 3 (outgoing), each a straight strip
        // `[x0, x1]` wide `w` at height `y`, given as (id, [x0, x1, y, w]).
        let mut body = String::new();
        for (id, [x0, x1, y, w]) in coords {
            let succ = match *id {
                "1" => r#"<successor ref="2"/>"#,
                "2" => r#"<successor ref="3"/>"#,
                _ => "",
            };
            let pt = |x: f64, y: f64| format!("<point><x>{x}</x><y>{y}</y></point>");
            body += &format!(
                "<lanelet id=\"{id}\"><leftBound>{}{}</leftBound><rightBound>{}{}</rightBound>{succ}</lanelet>",
                pt(*x0, y + w / 2.0),
                pt(*x1, y + w / 2.0),
                pt(*x0, y - w / 2.0),
                pt(*x1, y - w / 2.0)
            );
        }
        body += r#"<intersection id="9"><incoming id="8"><incomingLanelet ref="1"/><successorsStraight ref="2"/></incoming></intersection>"#;
        format!(
            r#"<commonRoad commonRoadVersion="2020a" timeStepSize="0.1" benchmarkID="ZAM_Unit-1">{body}</commonRoad>"#
        )
    }

    #[test]
    fn a_straight_road_is_one_vehicle_and_degenerate_geometry_an_error() {
        let text = junction(&[
            ("1", [0.0, 20.0, 0.0, 3.5]),
            ("2", [20.0, 30.0, 0.0, 3.5]),
            ("3", [30.0, 50.0, 0.0, 3.5]),
        ]);
        let sc = parse(&text, sid()).expect("parses");
        let e = emit(&sc, 9, &Options::default()).expect("emits");
        assert_eq!(e.routes.len(), 1);
        assert_eq!(e.routes[0].name, "straight_1_2");
        assert!(e.text.contains("priority straight_1_2;"), "{}", e.text);
        assert!(e.text.contains("// - nothing"), "{}", e.text);
        // The road runs along x in the local frame (the tight frame of a strip is unrotated).
        assert!(e.grid[0] > e.grid[1], "{:?}", e.grid);
        assert_eq!(emit(&sc, 10, &Options::default()).map_err(|d| d.code).err(), Some(Code::E0905));
        // Every lanelet a point: no area, an error and no endless coarsening.
        let text = junction(&[
            ("1", [5.0, 5.0, 0.0, 0.0]),
            ("2", [5.0, 5.0, 0.0, 0.0]),
            ("3", [5.0, 5.0, 0.0, 0.0]),
        ]);
        let sc = parse(&text, sid()).expect("parses");
        assert_eq!(emit(&sc, 9, &Options::default()).map_err(|d| d.code).err(), Some(Code::E0905));
        // Far apart: more than 10 km.
        let text = junction(&[
            ("1", [0.0, 20.0, 0.0, 3.5]),
            ("2", [20.0, 30.0, 0.0, 3.5]),
            ("3", [30.0, 1e7, 0.0, 3.5]),
        ]);
        let sc = parse(&text, sid()).expect("parses");
        assert_eq!(
            emit(&sc, 9, &Options { approach: 1e8, ..Options::default() }).map_err(|d| d.code).err(),
            Some(Code::E0905)
        );
    }

    #[test]
    fn the_footprint_covers_the_body() {
        let bmw = VEHICLE_TYPES[1];
        assert!((bmw.wheelbase() - 2.5789128).abs() < 1e-9);
        let r = bmw.footprint_radius();
        // Front corners: b + L/2 ahead of the rear axle, W/2 to the side; rounded up.
        let exact = ((1.4227170936f64 + 2.254).powi(2) + 0.805f64.powi(2)).sqrt();
        assert!(r >= exact && r - exact < 0.01, "{r} {exact}");
        assert!(r > bmw.length / 2.0);
    }
}
