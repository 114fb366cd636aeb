//! `merge-always`: `□a ∧ □b` → `□(a ∧ b)`.
//!
//! Invariant established: no intersection has two `rci` children with the same window; they
//! are one `rci` over the intersection of their constraints (in the order they appeared). The
//! rewrite is exact (staying in `a` and in `b` throughout a window is staying in `a ∩ b`) and
//! turns an over-approximate intersection of two tubes into one tube.

use super::Pass;
use crate::diagnostic::Diagnostics;
use crate::tlt::ir::{NodeId, NodeKind, Tlt, TubeWindow};

#[derive(Default)]
pub struct MergeAlways;

impl Pass for MergeAlways {
    const NAME: &'static str = "merge-always";
    const DESCRIPTION: &'static str = "merge `always a and always b` into `always (a and b)`";

    fn run(&mut self, tlt: &mut Tlt, _diags: &mut Diagnostics) {
        *tlt = tlt.rebuild(|new, _, old, kind| {
            let NodeKind::Intersection { of } = &kind else {
                return new.add(kind, old.model, old.origin);
            };
            let rci = |new: &Tlt, c: NodeId| match new.kind(c) {
                NodeKind::Rci { constraint, window } => Some((*constraint, *window)),
                _ => None,
            };
            // Group rci children by window, in order of first appearance.
            // (window, distinct constraints, position of the first member, number of members)
            let mut groups: Vec<(TubeWindow, Vec<NodeId>, usize, usize)> = Vec::new();
            for (pos, &c) in of.iter().enumerate() {
                if let Some((constraint, window)) = rci(new, c) {
                    match groups.iter_mut().find(|g| g.0 == window) {
                        Some(g) => {
                            g.3 += 1;
                            if !g.1.contains(&constraint) {
                                g.1.push(constraint)
                            }
                        }
                        None => groups.push((window, vec![constraint], pos, 1)),
                    }
                }
            }
            if groups.iter().all(|g| g.3 < 2) {
                return new.add(kind, old.model, old.origin);
            }
            let derived = old.origin.derived(Self::NAME);
            let mut out = Vec::new();
            for (pos, &c) in of.iter().enumerate() {
                match rci(new, c) {
                    None => out.push(c),
                    Some((_, window)) => {
                        let g =
                            groups.iter().find(|g| g.0 == window).expect("invariant: every rci is grouped");
                        if g.3 < 2 {
                            out.push(c);
                        } else if g.2 == pos {
                            let constraints = g.1.clone();
                            let inter = if constraints.len() == 1 {
                                constraints[0]
                            } else {
                                new.add(NodeKind::Intersection { of: constraints }, old.model, derived)
                            };
                            out.push(new.add(
                                NodeKind::Rci { constraint: inter, window },
                                old.model,
                                derived,
                            ));
                        }
                    }
                }
            }
            if out.len() == 1 {
                out[0]
            } else {
                new.add(NodeKind::Intersection { of: out }, old.model, old.origin)
            }
        });
    }
}
