//! IR invariants. Run after lowering and after every pass in tests (and by the pass manager in
//! debug builds); a violation is a bug in islc, reported as an internal error.
//!
//! The invariants:
//! 1. children exist and precede their parent (ids are a topological order, so no cycles);
//! 2. every node's tags equal what [`Tlt::infer`] gives for its kind and children;
//! 3. a node and its children live over the same model; set leaves only name its axes;
//! 4. negation normal form: complements sit only on set or danger leaves;
//! 5. intersections and unions have at least two distinct children;
//! 6. windows are finite, `lo ≤ hi`, inside `[0, horizon]`;
//! 7. danger leaves name a sorted, non-empty list of vehicles, each strictly higher in the
//!    priority order than every vehicle whose tree holds the leaf;
//! 8. an online segment's offline node is a danger-free reach tube over the whole horizon with
//!    the same target, its constraint holds a danger set, and its `danger` list is exactly the
//!    vehicles its constraint refers to;
//! 9. vehicle roots exist, live over the vehicle's model, and entry/exit are set leaves; the
//!    priority order names every vehicle once;
//! 10. danger sets over-approximate: every vehicle a danger leaf names has a corridor root that
//!     is a `corridor` node of its forward and backward tubes, tagged over (or exact), and the
//!     leaf itself is tagged over: a danger set that could be an under-approximation would let
//!     a lower vehicle be called safe next to a vehicle it can hit.

use super::ir::{Approx, NodeId, NodeKind, Tlt, TubeWindow};
use crate::check::hir::VehicleId;

/// One broken invariant, in words (for the internal-error diagnostic and test failures).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Violation(pub String);

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Check every invariant; returns all violations found.
pub fn validate(tlt: &Tlt) -> Result<(), Vec<Violation>> {
    let mut out: Vec<Violation> = Vec::new();
    macro_rules! bad {
        ($($t:tt)*) => { out.push(Violation(format!($($t)*))) };
    }
    let n = tlt.nodes.len();
    // Rank per vehicle, looked up in O(1) (a search per danger leaf and owner was cubic in
    // the vehicle count).
    let ranks = tlt.ranks();
    let rank = |v: VehicleId| ranks.get(v.0 as usize).copied().flatten();

    // 9 (priority part).
    let mut seen = vec![0usize; tlt.vehicles.len()];
    for &p in &tlt.priority {
        match seen.get_mut(p.0 as usize) {
            Some(c) => *c += 1,
            None => bad!("priority names unknown vehicle {}", p.0),
        }
    }
    if seen.iter().any(|&c| c != 1) {
        bad!("priority order must name every vehicle exactly once");
    }
    for v in &tlt.vehicles {
        for (what, id) in
            [("satisfaction", v.satisfaction), ("corridor", v.corridor), ("entry", v.entry), ("exit", v.exit)]
        {
            if id.index() >= n {
                bad!("vehicle {}: {what} root {id} does not exist", v.name);
            } else if tlt.node(id).model != v.model {
                bad!("vehicle {}: {what} root {id} is over another model", v.name);
            }
        }
        for (what, id) in [("entry", v.entry), ("exit", v.exit)] {
            if id.index() < n && tlt.kind(id).as_set().is_none() {
                bad!("vehicle {}: {what} {id} is not a set leaf", v.name);
            }
        }
    }
    if !out.is_empty() {
        return Err(out);
    }

    let owners = tlt.owners();
    for (i, node) in tlt.nodes.iter().enumerate() {
        let id = NodeId(i as u32);
        let children = node.kind.children();
        // 1.
        if let Some(c) = children.iter().find(|c| c.index() >= i) {
            bad!("{id}: child {c} does not precede it");
            continue;
        }
        // 2.
        let (approx, time, temporal) = tlt.infer(&node.kind, node.model);
        if (approx, time, temporal) != (node.approx, node.time, node.temporal) {
            bad!(
                "{id}: tags ({}, {}, temporal {}) differ from the rules ({}, {}, temporal {temporal})",
                node.approx.as_str(),
                node.time.as_str(),
                node.temporal,
                approx.as_str(),
                time.as_str()
            );
        }
        // 3.
        for c in &children {
            if tlt.node(*c).model != node.model {
                bad!("{id}: child {c} is over another model");
            }
        }
        if node.model.0 as usize >= tlt.models.len() {
            bad!("{id}: model {} does not exist", node.model.0);
            continue;
        }
        let dim = tlt.models[node.model.0 as usize].model.dim();
        match &node.kind {
            NodeKind::Set(leaf) => {
                if let Some(a) = leaf.expr.axes().into_iter().find(|&a| a >= dim) {
                    bad!("{id}: set `{}` names axis {a} of a {dim}-d model", leaf.name);
                }
            }
            // 4.
            NodeKind::Complement { of } => {
                if !matches!(tlt.kind(*of), NodeKind::Set(_) | NodeKind::Danger { .. }) {
                    bad!("{id}: complement of {of}, which is not a leaf (not in NNF)");
                }
            }
            // 5.
            NodeKind::Intersection { of } | NodeKind::Union { of } => {
                let mut sorted = of.clone();
                sorted.sort_unstable();
                sorted.dedup();
                if sorted.len() < 2 || sorted.len() != of.len() {
                    bad!("{id}: {} needs at least two distinct children", node.kind.op_name());
                }
            }
            // 7.
            NodeKind::Danger { vehicles } => {
                let mut sorted = vehicles.clone();
                sorted.sort_unstable();
                sorted.dedup();
                if vehicles.is_empty() || sorted != *vehicles {
                    bad!("{id}: danger needs a sorted, non-empty list of vehicles");
                }
                // 10.
                if !matches!(node.approx, Approx::Over | Approx::Exact) {
                    bad!(
                        "{id}: danger set tagged {}: it could be an under-approximation of the higher vehicles' positions",
                        node.approx.as_str()
                    );
                }
                for &v in vehicles {
                    if let Some(t) = tlt.vehicles.get(v.0 as usize).filter(|t| t.corridor.index() < n) {
                        let c = tlt.node(t.corridor);
                        if !matches!(c.kind, NodeKind::Corridor { .. } | NodeKind::Set(_)) {
                            bad!(
                                "{id}: the corridor {} of vehicle {} is not a corridor node",
                                t.corridor,
                                t.name
                            );
                        } else if !matches!(c.approx, Approx::Over | Approx::Exact) {
                            bad!(
                                "{id}: the corridor {} of vehicle {} is tagged {}: the danger set could be an under-approximation",
                                t.corridor,
                                t.name,
                                c.approx.as_str()
                            );
                        }
                    }
                    for &o in &owners[i] {
                        match (rank(v), rank(o)) {
                            (Some(rv), Some(ro)) if rv < ro => {}
                            _ => bad!(
                                "{id}: danger of vehicle {} in the tree of vehicle {}, which is not lower in priority",
                                v.0,
                                o.0
                            ),
                        }
                    }
                }
            }
            // 8.
            NodeKind::Online { offline, target, constraint, danger } => {
                match tlt.kind(*offline) {
                    NodeKind::Reach { target: t, window: TubeWindow::Horizon, .. } if t == target => {}
                    _ => {
                        bad!("{id}: offline {offline} is not a whole-horizon reach tube with the same target")
                    }
                }
                if tlt.contains_danger(*offline) {
                    bad!("{id}: offline segment {offline} holds a danger set");
                }
                if !tlt.contains_danger(*constraint) {
                    bad!("{id}: online constraint {constraint} holds no danger set");
                }
                if tlt.danger_vehicles(*constraint) != *danger {
                    bad!("{id}: danger list differs from the vehicles its constraint refers to");
                }
            }
            NodeKind::Corridor { forward, backward } => {
                if !matches!(tlt.kind(*forward), NodeKind::Forward { .. } | NodeKind::Set(_))
                    || !matches!(tlt.kind(*backward), NodeKind::Reach { .. } | NodeKind::Set(_))
                {
                    bad!("{id}: a corridor needs a forward tube and a reach tube");
                }
            }
            NodeKind::Reach { .. } | NodeKind::Rci { .. } | NodeKind::Forward { .. } => {}
        }
        // 6.
        let window = match &node.kind {
            NodeKind::Reach { window, .. }
            | NodeKind::Rci { window, .. }
            | NodeKind::Forward { window, .. } => Some(*window),
            _ => None,
        };
        match window {
            Some(TubeWindow::Within { lo, hi })
                if !(lo.is_finite()
                    && hi.is_finite()
                    && 0.0 <= lo
                    && lo <= hi
                    && hi <= tlt.time.horizon + 1e-9) =>
            {
                bad!("{id}: window [{lo}, {hi}] is not inside [0, {}]", tlt.time.horizon)
            }
            Some(TubeWindow::WithinEarliest { width, .. }) if !(width.is_finite() && width >= 0.0) => {
                bad!("{id}: window width {width} is not a finite non-negative time")
            }
            _ => {}
        }
    }
    if out.is_empty() { Ok(()) } else { Err(out) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tlt::ir::Approx;

    fn reference() -> Tlt {
        let (tlt, diags) = crate::tlt::lower(&crate::tlt::testing::reference_hir());
        assert!(diags.sorted().iter().all(|d| !d.is_error()));
        tlt
    }

    #[test]
    fn danger_sets_are_tagged_over_from_their_corridors() {
        let tlt = reference();
        assert_eq!(validate(&tlt), Ok(()));
        for v in &tlt.vehicles {
            assert!(matches!(tlt.kind(v.corridor), NodeKind::Corridor { .. }));
            assert_eq!(tlt.node(v.corridor).approx, Approx::Over, "{}", v.name);
        }
        let dangers: Vec<&crate::tlt::ir::Node> =
            tlt.nodes.iter().filter(|n| matches!(n.kind, NodeKind::Danger { .. })).collect();
        assert!(!dangers.is_empty());
        assert!(dangers.iter().all(|n| n.approx == Approx::Over));
    }

    #[test]
    fn a_danger_set_that_could_be_an_under_approximation_is_rejected() {
        // V1's corridor claimed under-approximated (as a node-wise intersection of two tubes
        // would be): the danger sets of V2 and V3 read it.
        let mut tlt = reference();
        let c = tlt.vehicles[0].corridor;
        tlt.nodes[c.index()].approx = Approx::Under;
        let errs = validate(&tlt).expect_err("rejected");
        assert!(
            errs.iter().any(|e| e.0.contains("could be an under-approximation") && e.0.contains("V1")),
            "{errs:?}"
        );
        // A corridor root that is a plain intersection (node sets) is rejected too.
        let mut tlt = reference();
        let c = tlt.vehicles[0].corridor;
        let NodeKind::Corridor { forward, backward } = tlt.nodes[c.index()].kind.clone() else {
            panic!("corridor node")
        };
        tlt.nodes[c.index()].kind = NodeKind::Intersection { of: vec![forward, backward] };
        let errs = validate(&tlt).expect_err("rejected");
        assert!(errs.iter().any(|e| e.0.contains("is not a corridor node")), "{errs:?}");
    }
}
