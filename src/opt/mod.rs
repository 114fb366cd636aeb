//! Stage 4: TLT → TLT (optimizer passes) → [`Plan`] (runtime operations).
//!
//! Every pass is an equivalence on satisfaction sets that lets the HJ runtime do less work or
//! removes an approximation; each lives in its own file whose doc comment states the invariant
//! it establishes. Passes rebuild the arena with [`Tlt::rebuild`], so tags are always
//! re-inferred by the rules in [`crate::tlt::ir`]: a rewrite can only *earn* a better tag.
//!
//! Pipelines (Calyx-style aliases):
//! - `none`: no pass (the lowered tree);
//! - `default`: `fold-sets, merge-always, reach-avoid, fold-sets, split-online, share`.
//!
//! The rewrites follow the paper's §3 "Computational Approaches": one tube `R(G; C ∩ Dᶜ)` per
//! vehicle when the goal is an exit, split into an offline segment (cacheable, shared between
//! vehicles) and an online segment over `[0, t_b]`.

pub mod fold_sets;
pub mod hash;
pub mod merge_always;
pub mod plan;
pub mod reach_avoid;
pub mod share;
pub mod split_online;

pub use plan::Plan;

use crate::check::hir::Hir;
use crate::diagnostic::{Diagnostic, Diagnostics};
use crate::tlt::error::TltError;
use crate::tlt::ir::{Approx, NodeId, NodeKind, Tlt};

/// An optimizer pass: a unit struct with a kebab-case name and a one-line description.
pub trait Pass: Default {
    const NAME: &'static str;
    const DESCRIPTION: &'static str;
    fn run(&mut self, tlt: &mut Tlt, diags: &mut Diagnostics);
}

/// A registered pass, callable by name.
#[derive(Clone, Copy)]
pub struct PassInfo {
    pub name: &'static str,
    pub description: &'static str,
    run: fn(&mut Tlt, &mut Diagnostics),
}

impl PassInfo {
    fn of<P: Pass>() -> PassInfo {
        PassInfo { name: P::NAME, description: P::DESCRIPTION, run: |t, d| P::default().run(t, d) }
    }

    pub fn run(&self, tlt: &mut Tlt, diags: &mut Diagnostics) {
        (self.run)(tlt, diags)
    }
}

impl std::fmt::Debug for PassInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

/// Every pass, in the order `islc` documents them.
pub fn registry() -> Vec<PassInfo> {
    vec![
        PassInfo::of::<fold_sets::FoldSets>(),
        PassInfo::of::<merge_always::MergeAlways>(),
        PassInfo::of::<reach_avoid::ReachAvoid>(),
        PassInfo::of::<split_online::SplitOnline>(),
        PassInfo::of::<share::Share>(),
    ]
}

/// Named pipelines.
pub const PIPELINES: &[(&str, &[&str])] = &[
    ("none", &[]),
    ("default", &["fold-sets", "merge-always", "reach-avoid", "fold-sets", "split-online", "share"]),
];

/// A pipeline or pass name that does not exist (a usage error, not a source diagnostic).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum OptError {
    #[error("unknown pipeline `{name}` (known: {known})")]
    UnknownPipeline { name: String, known: String },
    #[error("unknown pass `{name}` (known: {known})")]
    UnknownPass { name: String, known: String },
}

/// Runs a list of passes, validating the IR after each one in debug builds.
#[derive(Clone, Debug)]
pub struct PassManager {
    passes: Vec<PassInfo>,
}

impl PassManager {
    /// The passes of a named pipeline.
    pub fn pipeline(name: &str) -> Result<PassManager, OptError> {
        let known = || PIPELINES.iter().map(|p| p.0).collect::<Vec<_>>().join(", ");
        let (_, names) = PIPELINES
            .iter()
            .find(|p| p.0 == name)
            .ok_or_else(|| OptError::UnknownPipeline { name: name.into(), known: known() })?;
        PassManager::from_names(names)
    }

    /// The named passes, in order.
    pub fn from_names(names: &[&str]) -> Result<PassManager, OptError> {
        let reg = registry();
        let known = || reg.iter().map(|p| p.name).collect::<Vec<_>>().join(", ");
        let passes = names
            .iter()
            .map(|n| {
                reg.iter()
                    .find(|p| p.name == *n)
                    .copied()
                    .ok_or_else(|| OptError::UnknownPass { name: n.to_string(), known: known() })
            })
            .collect::<Result<_, _>>()?;
        Ok(PassManager { passes })
    }

    pub fn passes(&self) -> &[PassInfo] {
        &self.passes
    }

    pub fn run(&self, tlt: &mut Tlt, diags: &mut Diagnostics) {
        self.run_observed(tlt, diags, |_, _| {})
    }

    /// Run every pass; `after(name, tlt)` sees the tree after each one (for snapshots).
    pub fn run_observed(&self, tlt: &mut Tlt, diags: &mut Diagnostics, mut after: impl FnMut(&str, &Tlt)) {
        for p in &self.passes {
            p.run(tlt, diags);
            // Always, not only in debug builds: the tests run optimized (`cargo test --release`),
            // and the validator holds the soundness invariants (a danger set is never an
            // under-approximation); it costs microseconds on a scenario's tree.
            check_ir(tlt, p.name, diags);
            after(p.name, tlt);
        }
    }
}

/// Validate and turn violations into one internal-error diagnostic.
pub fn check_ir(tlt: &Tlt, after: &str, diags: &mut Diagnostics) -> bool {
    match crate::tlt::validate(tlt) {
        Ok(()) => true,
        Err(vs) => {
            let mut d = Diagnostic::internal(format!("invalid TLT after `{after}`"));
            for v in vs {
                d = d.with_note(v.0);
            }
            diags.push(d);
            false
        }
    }
}

/// Everything the middle end produces for one scenario.
#[derive(Clone, Debug)]
pub struct Analysis {
    pub lowered: Tlt,
    pub optimized: Tlt,
    pub plan: Plan,
    /// E03xx (lowering), W03xx (lints on the optimized tree), internal errors.
    pub diagnostics: Diagnostics,
}

/// Lower, optimize with `pipeline`, lint and plan. `islc check` and `islc tlt` call this.
pub fn analyze(hir: &Hir, pipeline: &str) -> Result<Analysis, OptError> {
    let pm = PassManager::pipeline(pipeline)?;
    let (lowered, mut diags) = crate::tlt::lower(hir);
    check_ir(&lowered, "lowering", &mut diags);
    let mut optimized = lowered.clone();
    if !diags.has_errors() {
        pm.run(&mut optimized, &mut diags);
        lint(&optimized, &mut diags);
    }
    let plan = Plan::build(&optimized);
    Ok(Analysis { lowered, optimized, plan, diagnostics: diags })
}

/// W03xx: a satisfaction set that is over-approximated or has no guarantee, naming the node
/// that introduced the approximation; a specification that folded to the empty set.
pub fn lint(tlt: &Tlt, diags: &mut Diagnostics) {
    lint_tree(tlt, false, diags)
}

/// [`lint`], for a tree that is (`before_optimization`) or is not the lowered one.
pub fn lint_tree(tlt: &Tlt, before_optimization: bool, diags: &mut Diagnostics) {
    let mut order: Vec<usize> = (0..tlt.vehicles.len()).collect();
    let ranks = tlt.ranks();
    order.sort_by_key(|&v| ranks[v].unwrap_or(usize::MAX));
    for v in order {
        let tree = &tlt.vehicles[v];
        let sat = tlt.node(tree.satisfaction);
        if sat.kind.is_empty_set() {
            diags.push(TltError::Unsatisfiable { vehicle: tree.name.clone(), spec_span: tree.spec_span });
        }
        if matches!(sat.approx, Approx::Over | Approx::None) {
            let culprit = culprit(tlt, tree.satisfaction);
            let node = tlt.node(culprit);
            diags.push(TltError::Approximated {
                vehicle: tree.name.clone(),
                vehicle_span: tree.span,
                approx: sat.approx,
                culprit,
                culprit_op: node.kind.op_name(),
                culprit_why: why_over(&node.kind),
                culprit_span: node.origin.span(),
                before_optimization,
            });
        }
    }
}

/// The lowest node under `root` that is over-approximated (or has no guarantee) while none of
/// its children is: the node whose own rule introduced the approximation. Danger leaves are
/// over-approximated by design (the safe direction: a lower vehicle avoids more), never the
/// culprit.
pub fn culprit(tlt: &Tlt, root: NodeId) -> NodeId {
    let bad = |id: NodeId| {
        matches!(tlt.node(id).approx, Approx::Over | Approx::None)
            && !matches!(tlt.kind(id), NodeKind::Danger { .. })
    };
    tlt.reachable(&[root])
        .into_iter()
        .find(|&id| bad(id) && !tlt.kind(id).children().into_iter().any(bad))
        .unwrap_or(root)
}

fn why_over(kind: &NodeKind) -> &'static str {
    match kind {
        NodeKind::Intersection { .. } => {
            "intersecting temporal formulas over-approximates their conjunction (conflicting objectives)"
        }
        NodeKind::Reach { .. }
        | NodeKind::Rci { .. }
        | NodeKind::Forward { .. }
        | NodeKind::Online { .. } => "a tube whose constraint is a temporal formula over-approximates it",
        NodeKind::Union { .. } => "a union of tubes under disturbances mixes approximations",
        _ => "the approximation is introduced here",
    }
}

#[cfg(test)]
mod tests;
