//! `split-online`: offline/online split of tubes that avoid danger sets (paper §3, "Avoiding
//! the Conflicting Objectives Problem" and "Full Computation").
//!
//! Invariant established: no whole-horizon `reach` tube with a danger-free target and a
//! non-temporal constraint that holds a danger set remains; each became an `online` node over
//! - an **offline** segment `R(G; C₀)`, where `C₀` is the constraint with every danger set
//!   replaced by `∅` (for `C ∩ Dᶜ` that is `C`): danger-free, so cacheable under a content
//!   hash and shareable between vehicles; it is computed over the whole horizon;
//! - an **online** segment `R(G; C)` over `[0, t_b]` seeded at `t_b` with the offline value.
//!   After `t_b` (one sample past the last overlap of the offline tube with the danger set,
//!   computed by the runtime) the danger set is empty, so the two tubes agree there and the
//!   split is exact.
//!
//! Tubes over a window, invariance tubes, and tubes whose target depends on a danger set are
//! left whole (the runtime computes them online over the whole horizon). The last case is the
//! non-exit goal `(c ∧ ¬d) U (g ∧ RCI(c ∧ ¬d))`: seeding it at `t_b` would need `t_b` to
//! also cover the overlaps of the nested invariance tube with the danger set, which the
//! offline reach tube's overlap alone does not bound.

use super::Pass;
use super::fold_sets;
use crate::diagnostic::Diagnostics;
use crate::tlt::ir::{NodeId, NodeKind, Tlt, TubeWindow};

#[derive(Default)]
pub struct SplitOnline;

impl Pass for SplitOnline {
    const NAME: &'static str = "split-online";
    const DESCRIPTION: &'static str = "split each tube that avoids a danger set into a cacheable offline segment and an online segment over [0, t_b]";

    fn run(&mut self, tlt: &mut Tlt, _diags: &mut Diagnostics) {
        *tlt = tlt.rebuild(|new, _, old, kind| {
            let NodeKind::Reach { target, constraint, window: TubeWindow::Horizon } = kind else {
                return new.add(kind, old.model, old.origin);
            };
            let splittable = !new.node(constraint).temporal
                && new.contains_danger(constraint)
                && !new.contains_danger(target);
            if !splittable {
                return new.add(kind, old.model, old.origin);
            }
            let derived = old.origin.derived(Self::NAME);
            let offline_constraint = without_danger(new, constraint);
            let offline = new.add(
                NodeKind::Reach { target, constraint: offline_constraint, window: TubeWindow::Horizon },
                old.model,
                derived,
            );
            let danger = new.danger_vehicles(constraint);
            new.add(NodeKind::Online { offline, target, constraint, danger }, old.model, derived)
        });
    }
}

/// A copy of the (non-temporal) set subtree at `id` with every danger leaf replaced by the
/// empty set, folded (so `C ∩ Dᶜ` gives back `C`'s node).
fn without_danger(new: &mut Tlt, id: NodeId) -> NodeId {
    if !new.contains_danger(id) {
        return id;
    }
    let node = new.node(id).clone();
    let pass = SplitOnline::NAME;
    match &node.kind {
        NodeKind::Danger { .. } => fold_sets::constant(new, false, node.model, node.origin.derived(pass)),
        k => {
            let kind = k.clone();
            let mapped: Vec<NodeId> = kind.children().into_iter().map(|c| without_danger(new, c)).collect();
            let mut it = mapped.into_iter();
            let kind = kind.map_children(|_| it.next().expect("invariant: one mapped id per child"));
            fold_sets::make(new, kind, node.model, node.origin.derived(pass), pass)
        }
    }
}
