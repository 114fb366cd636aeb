//! Cache keys: what an offline tube, an online segment or a corridor depends on, hashed.

use crate::hj::{self, Scheme, SolverSettings};
use crate::model::{GridSpec, TimeSpec};
use crate::opt::hash::sha256_hex;
use crate::tlt::ir::TubeWindow;
use serde_json::json;

/// Bumped when the executor's meaning of an offline tube changes (part of the cache key).
pub const EXECUTOR_VERSION: u32 = 1;

/// Bumped when the meaning of a cached corridor changes (part of corridor keys only):
/// 2 = cell-wise corridors, backward tube inside the satisfaction set, swept and inflated
/// danger sets, only admitted vehicles' corridors; 3 = the danger sets' margins keep the
/// solver's front error (`numerics`).
pub const CORRIDOR_RULE_VERSION: u32 = 3;

/// The scheme id used in cache keys and reports, e.g. `weno3-tvdrk3-global-lf-cfl0.75-f32`.
pub fn scheme_id(s: &SolverSettings) -> String {
    format!(
        "{}-{}-{}-cfl{}-f32",
        scheme_name(s.scheme),
        s.integrator.name(),
        match s.dissipation {
            hj::Dissipation::Global => "global-lf",
            hj::Dissipation::Local => "local-lf",
        },
        s.cfl
    )
}

pub(super) fn scheme_name(s: Scheme) -> &'static str {
    match s {
        Scheme::Upwind1 => "upwind1",
        Scheme::Eno2 => "eno2",
        Scheme::Weno3 => "weno3",
        Scheme::Weno5 => "weno5",
    }
}

/// The cache key of an offline tube: SHA-256 (hex) over the plan's content hash, the scheme
/// id, the precision, the grid actually used and the format versions.
pub fn cache_key(plan_hash: &str, scheme: &str, grid: &GridSpec) -> String {
    let canon = json!({
        "plan_hash": plan_hash,
        "scheme": scheme,
        "precision": "f32",
        "grid": grid,
        "cache_format": crate::cache::FORMAT_VERSION,
        "executor": EXECUTOR_VERSION,
    });
    sha256_hex(canon.to_string().as_bytes())
}

/// The cache key of a vehicle's corridor: SHA-256 (hex) over the corridor's plan node hash
/// ([`crate::opt::hash::plan_node_hashes`], which covers the chain of higher-priority corridors
/// its danger set reads), the scheme id, the precision, the grid and sampling actually used and
/// the format versions.
pub fn corridor_cache_key(node_hash: &str, scheme: &str, grid: &GridSpec, time: &TimeSpec) -> String {
    node_key("corridor", node_hash, scheme, grid, time)
}

/// The cache key of a vehicle's online segment (the re-solve over `[0, t_b]`): as a
/// corridor's, over the online node's hash, which covers the offline tube, the target, the
/// constraint and the danger set with the chain of higher-priority corridors it reads.
pub fn online_cache_key(node_hash: &str, scheme: &str, grid: &GridSpec, time: &TimeSpec) -> String {
    node_key("online", node_hash, scheme, grid, time)
}

/// The key of a plan node's value computed at run time (`kind`: `corridor` or `online`).
fn node_key(kind: &str, node_hash: &str, scheme: &str, grid: &GridSpec, time: &TimeSpec) -> String {
    let canon = json!({
        "kind": kind,
        "node_hash": node_hash,
        "scheme": scheme,
        "precision": "f32",
        "grid": grid,
        "time": { "horizon": time.horizon, "step": time.step, "samples": time.num_samples() },
        "cache_format": crate::cache::FORMAT_VERSION,
        "executor": EXECUTOR_VERSION,
        "corridor_rule": CORRIDOR_RULE_VERSION,
        // The danger sets' front-error term (a measured constant: a new measurement changes
        // every danger set, so it is part of the key, not only of the rule's version).
        "front_cells": super::danger::FRONT_CELLS,
    });
    sha256_hex(canon.to_string().as_bytes())
}

/// The accuracy a run of `plan` asked for `accuracy` is solved at: raised to `high` where a
/// corridor is read (by a lower vehicle, or as the manager's reservation, `hooks`).
pub(super) fn run_accuracy(
    plan: &crate::opt::plan::Plan,
    hooks: bool,
    accuracy: hj::Accuracy,
) -> hj::Accuracy {
    let reads_corridors = hooks
        || plan.vehicles.iter().flat_map(|v| &v.steps).any(
            |s| matches!(&s.op, crate::opt::plan::Op::Danger { corridors, .. } if !corridors.is_empty()),
        );
    if reads_corridors { accuracy.for_corridors() } else { accuracy }
}

/// The cache keys of the offline tubes a run of `plan` asked at `accuracy` reads or solves, in
/// plan order, without solving (the accuracy raised as the run raises it, W0506): two files
/// whose keys meet share a tube, which is what `islc verify --shard` keeps on one shard. Each
/// key comes with its grid's node count (what the tube costs, roughly).
pub fn offline_keys(plan: &crate::opt::plan::Plan, accuracy: hj::Accuracy) -> Vec<(String, u64)> {
    let scheme = scheme_id(&SolverSettings::with_accuracy(run_accuracy(plan, false, accuracy)));
    let mut keys = Vec::new();
    for v in &plan.vehicles {
        let Some(grid) = plan.models.iter().find(|m| m.id == v.model).map(|m| &m.grid) else { continue };
        for s in &v.steps {
            if let crate::opt::plan::Op::OfflineTube { hash, .. } = &s.op {
                let key = cache_key(hash, &scheme, grid);
                if !keys.iter().any(|(k, _)| *k == key) {
                    keys.push((key, grid.axes.iter().map(|a| a.n as u64).product()));
                }
            }
        }
    }
    keys
}

/// The cache key of one answer of a refused vehicle's blocker search: whether leaving out the
/// danger set of `without` frees a departure. It derives from the online segment's key (the
/// offline tube, target, rules and the danger chain) and adds what the answer reads beyond the
/// segment: the departure window and the entry set's node values.
pub(super) fn blocker_key(online_key: &str, without: &str, departure: &TubeWindow, entry: &[f32]) -> String {
    let entry = blake3::hash(bytemuck::cast_slice(entry));
    let departure = serde_json::to_string(departure).expect("invariant: a window serializes");
    sha256_hex(format!("{online_key}/blocked-without/{without}/{departure}/{entry}").as_bytes())
}

/// The cache key of a corridor's x–y cells, derived from the corridor's key.
pub(super) fn cells_key(corridor_key: &str) -> String {
    sha256_hex(format!("{corridor_key}/corridor-cells").as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hj::Accuracy;
    use crate::model::GridAxis;

    #[test]
    fn a_blocker_answer_is_keyed_by_what_it_reads_beyond_the_online_segment() {
        let w = TubeWindow::Within { lo: 0.0, hi: 3.0 };
        let entry = [1.0f32, -0.5, 2.0];
        let k = blocker_key("abc", "V1", &w, &entry);
        assert_eq!(k, blocker_key("abc", "V1", &w, &entry));
        assert!(k.chars().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(k, blocker_key("abd", "V1", &w, &entry), "the online segment");
        assert_ne!(k, blocker_key("abc", "V2", &w, &entry), "the vehicle left out");
        assert_ne!(
            k,
            blocker_key("abc", "V1", &TubeWindow::Within { lo: 0.0, hi: 2.0 }, &entry),
            "the window"
        );
        assert_ne!(k, blocker_key("abc", "V1", &w, &[1.0, 0.5, 2.0]), "the entry set");
    }

    #[test]
    fn cache_keys_cover_scheme_and_grid_and_are_plain_hex() {
        let g = crate::tlt::testing::grid();
        let k = cache_key("sha256:abc", "weno3-tvdrk3-global-lf-cfl0.75-f32", &g);
        assert_eq!(k.len(), 64);
        assert!(k.chars().all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase()));
        assert_eq!(k, cache_key("sha256:abc", "weno3-tvdrk3-global-lf-cfl0.75-f32", &g));
        assert_ne!(k, cache_key("sha256:abd", "weno3-tvdrk3-global-lf-cfl0.75-f32", &g));
        assert_ne!(k, cache_key("sha256:abc", "weno5-tvdrk3-global-lf-cfl0.75-f32", &g));
        let mut g2 = g.clone();
        g2.axes[0] = GridAxis { n: 11, ..g2.axes[0] };
        assert_ne!(k, cache_key("sha256:abc", "weno3-tvdrk3-global-lf-cfl0.75-f32", &g2));
        assert_eq!(
            scheme_id(&SolverSettings::with_accuracy(Accuracy::High)),
            "weno3-tvdrk3-global-lf-cfl0.75-f32"
        );
    }
}
