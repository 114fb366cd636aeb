//! `share`: hash-consing of identical subtrees.
//!
//! Invariant established: no two nodes have the same content (kind with children, model) —
//! commutative operands compared as sets, set leaves compared by expression (not by name).
//! Two vehicles with the same model, goal and rules therefore share one offline tube, which
//! the runtime computes (or loads from the cache) once. The first node of a class (lowest id,
//! i.e. highest in the bottom-up order) is kept with its origin. Intersections and unions whose
//! children became one node lose the duplicates (`x ∩ x = x`).

use super::Pass;
use crate::diagnostic::Diagnostics;
use crate::tlt::ir::{NodeKind, Tlt};
use std::collections::HashMap;

#[derive(Default)]
pub struct Share;

impl Pass for Share {
    const NAME: &'static str = "share";
    const DESCRIPTION: &'static str = "share identical subtrees (hash-consing by content)";

    fn run(&mut self, tlt: &mut Tlt, _diags: &mut Diagnostics) {
        // Only looked up, never iterated: output order comes from the arena.
        let mut seen: HashMap<String, crate::tlt::NodeId> = HashMap::new();
        *tlt = tlt.rebuild(|new, _, old, kind| {
            // Children that became one node: `x ∩ x = x ∪ x = x`.
            let kind = match kind {
                NodeKind::Intersection { of } | NodeKind::Union { of } if has_duplicates(&of) => {
                    let union = matches!(old.kind, NodeKind::Union { .. });
                    let mut uniq = Vec::new();
                    for c in of {
                        if !uniq.contains(&c) {
                            uniq.push(c);
                        }
                    }
                    if uniq.len() == 1 {
                        return uniq[0];
                    }
                    if union { NodeKind::Union { of: uniq } } else { NodeKind::Intersection { of: uniq } }
                }
                k => k,
            };
            let key = content_key(&kind, old.model.0);
            if let Some(&id) = seen.get(&key) {
                return id;
            }
            let id = new.add(kind, old.model, old.origin);
            seen.insert(key, id);
            id
        });
    }
}

fn has_duplicates(of: &[crate::tlt::NodeId]) -> bool {
    of.iter().enumerate().any(|(i, c)| of[..i].contains(c))
}

/// The content of a node with already-shared children, as a string key.
fn content_key(kind: &NodeKind, model: u32) -> String {
    let canon = match kind {
        NodeKind::Set(leaf) => serde_json::json!({ "set": super::hash::set_value(&leaf.expr) }),
        NodeKind::Intersection { of } | NodeKind::Union { of } => {
            let mut of = of.clone();
            of.sort_unstable();
            serde_json::json!({ "op": kind.op_name(), "of": of })
        }
        k => serde_json::to_value(k).unwrap_or(serde_json::Value::Null),
    };
    format!("{model}:{canon}")
}
