//! `reach-avoid`: `◇g ∧ □c` → one reach-avoid tube (paper §3, "Simplifying the Reachability
//! Analysis").
//!
//! Invariant established: no intersection has exactly one `reach` child and a whole-horizon
//! `rci` child. An intersection with exactly one `reach` `R(G; A)` (for `◇g`, `A = true`;
//! its window `I`, if bounded, is kept: the goal is still reached at a time in `I`) and
//! whole-horizon `rci` children `RCI(C₁) … RCI(Cₖ)` becomes, with `C = C₁ ∩ … ∩ Cₖ`:
//! - `R(G ∩ RCI(C); A ∩ C)` in general: `(a U g) ∧ □c ≡ (a ∧ c) U (g ∧ □c)`: stay in the
//!   constraints until the goal, then stay in `c` forever. Exact: the intersection of two
//!   tubes (over-approximate) becomes a tube over exact children;
//! - `R(G; A ∩ C)` when `G` is the declared exit of every vehicle owning the node and the
//!   window starts at 0: reaching the exit is leaving the scene, so `□c` only constrains the
//!   trace up to the exit.
//!
//! With `□¬d` among the `rci` children, `C` holds `Dᶜ`: the result is the paper's single tube
//! `R(G; C ∩ Dᶜ)` per vehicle. Other children of the intersection are kept beside the tube.

use super::Pass;
use crate::diagnostic::Diagnostics;
use crate::tlt::ir::{NodeId, NodeKind, Tlt, TubeWindow};

#[derive(Default)]
pub struct ReachAvoid;

impl Pass for ReachAvoid {
    const NAME: &'static str = "reach-avoid";
    const DESCRIPTION: &'static str = "turn `eventually g and always c` into one reach-avoid tube `c U (g and RCI(c))`, or `c U g` for an exit";

    fn run(&mut self, tlt: &mut Tlt, _diags: &mut Diagnostics) {
        let owners = tlt.owners();
        let old_tlt = &*tlt;
        let exits: Vec<_> = old_tlt
            .vehicles
            .iter()
            .map(|v| (v.exit_set, old_tlt.kind(v.exit).as_set().map(|l| l.expr.clone())))
            .collect();
        let rebuilt = old_tlt.rebuild(|new, old_id, old, kind| {
            let NodeKind::Intersection { of } = &kind else {
                return new.add(kind, old.model, old.origin);
            };
            let is_reach = |c: NodeId| matches!(new.kind(c), NodeKind::Reach { .. });
            let is_rci = |c: NodeId| matches!(new.kind(c), NodeKind::Rci { window: TubeWindow::Horizon, .. });
            let reaches: Vec<NodeId> = of.iter().copied().filter(|&c| is_reach(c)).collect();
            let rcis: Vec<NodeId> = of.iter().copied().filter(|&c| is_rci(c)).collect();
            if reaches.len() != 1 || rcis.is_empty() {
                return new.add(kind, old.model, old.origin);
            }
            let NodeKind::Reach { target: g, constraint: a, window } = *new.kind(reaches[0]) else {
                return new.add(kind, old.model, old.origin);
            };
            let mut cs = Vec::new();
            for &r in &rcis {
                if let NodeKind::Rci { constraint, .. } = new.kind(r)
                    && !cs.contains(constraint)
                {
                    cs.push(*constraint);
                }
            }
            let model = old.model;
            let derived = old.origin.derived(Self::NAME);
            let c = if cs.len() == 1 {
                cs[0]
            } else {
                new.add(NodeKind::Intersection { of: cs }, model, derived)
            };
            let constraint = if new.kind(a).is_full() || a == c {
                c
            } else {
                new.add(NodeKind::Intersection { of: vec![a, c] }, model, derived)
            };
            // Is the goal the declared exit of every vehicle whose tree holds this node?
            let own = &owners[old_id.index()];
            // Only when the first visit to the exit counts: a window from 0 (a visit before a
            // later window's start would end the trace early).
            let from_zero = matches!(window, TubeWindow::Horizon | TubeWindow::Within { lo: 0.0, .. });
            let goal_is_exit = from_zero
                && !own.is_empty()
                && own.iter().all(|v| {
                    let (exit_set, exit_expr) = &exits[v.0 as usize];
                    new.kind(g)
                        .as_set()
                        .is_some_and(|l| l.set == Some(*exit_set) || Some(&l.expr) == exit_expr.as_ref())
                });
            let target = if goal_is_exit {
                g
            } else {
                let inv =
                    new.add(NodeKind::Rci { constraint: c, window: TubeWindow::Horizon }, model, derived);
                new.add(NodeKind::Intersection { of: vec![g, inv] }, model, derived)
            };
            let tube = new.add(NodeKind::Reach { target, constraint, window }, model, derived);
            let mut rest: Vec<NodeId> =
                of.iter().copied().filter(|&x| x != reaches[0] && !rcis.contains(&x)).collect();
            if rest.is_empty() {
                tube
            } else {
                rest.insert(0, tube);
                new.add(NodeKind::Intersection { of: rest }, model, old.origin)
            }
        });
        *tlt = rebuilt;
    }
}
