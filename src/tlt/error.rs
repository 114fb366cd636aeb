//! Facts the TLT stage and the optimizer report, and their wording (the only English here).

use super::ir::{Approx, NodeId};
use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic};
use crate::source::Span;

/// What lowering or the optimizer found wrong (or suspicious) about a specification.
///
/// The first three are outside the LTL fragment, which the checker owns (E0217, E0221, with
/// the user's spans and wording): on a checked HIR they cannot occur, so they are worded as
/// internal errors (E0001), never as user errors with a code of their own.
#[derive(Clone, Debug, PartialEq)]
pub enum TltError {
    /// `¬(a U b)` (also `¬(a U[I] b)`): the release operator has no reach-avoid tube.
    NegatedUntil { span: Span, not_span: Option<Span> },
    /// A bounded operator's window is not inside `[0, horizon]` (or is empty).
    WindowOutsideHorizon { span: Span, lo: f64, hi: f64, horizon: f64 },
    /// A bounded operator below another temporal operator: its window would be relative to a
    /// time the runtime does not track.
    NestedBounded { span: Span, outer: Span },
    /// `a U[lo, hi] b` with `lo > 0`: a visit to `b` before `lo` does not count, which the
    /// reach-avoid tube cannot express.
    LateUntilWindow { span: Span, lo: f64, hi: f64 },
    /// A vehicle's satisfaction set is over-approximated (or has no guarantee), because of the
    /// node `culprit` (written at `culprit_span`, when it has a place in the source).
    Approximated {
        vehicle: String,
        vehicle_span: Span,
        approx: Approx,
        culprit: NodeId,
        culprit_op: &'static str,
        culprit_why: &'static str,
        culprit_span: Option<Span>,
        /// The tree is the lowered one (before the optimizer), which may remove the cause.
        before_optimization: bool,
    },
    /// The specification folded to the empty set.
    Unsatisfiable { vehicle: String, spec_span: Span },
}

impl IntoDiagnostic for TltError {
    fn into_diagnostic(self) -> Diagnostic {
        match self {
            // The checker owns the LTL fragment (`check::formula`, E0217; windows E0221): a
            // checked HIR never has these. Lowering still reports them, as bugs, for a HIR built
            // by hand or by a checker that missed one.
            TltError::NegatedUntil { span, not_span } => {
                let d = Diagnostic::internal("lowering met a negated `until`, which the checker rejects (E0217)")
                    .with_primary(span, "this `until` is under a negation");
                match not_span {
                    Some(n) if n != span => d.with_secondary(n, "negated here"),
                    _ => d,
                }
            }
            TltError::WindowOutsideHorizon { span, lo, hi, horizon } => Diagnostic::internal(
                "lowering met a time window outside the horizon, which the checker rejects (E0221)",
            )
            .with_primary(span, format!("window [{lo} s, {hi} s] outside [0 s, {horizon} s]")),
            TltError::LateUntilWindow { span, lo, hi } => Diagnostic::error(
                Code::E0304,
                "bounded `until` with a window that starts after 0 s cannot be computed exactly",
            )
            .with_primary(span, format!("window [{lo} s, {hi} s]"))
            .with_note(
                "`a until[lo, hi] b` needs `a` until a visit to `b` inside the window; an earlier visit to `b` \
                 does not count, and a reach-avoid tube cannot tell the two apart",
            )
            .with_help(format!(
                "use a window from 0 s (`until[0 s, {hi} s]`), or the stronger `eventually[{lo} s, {hi} s] b and always a`"
            )),
            TltError::NestedBounded { span, outer } => Diagnostic::internal(
                "lowering met a bounded temporal operator inside another, which the checker rejects (E0217)",
            )
            .with_primary(span, "this window would be relative to the time the outer operator is evaluated")
            .with_secondary(outer, "inside this temporal operator"),
            TltError::Approximated {
                vehicle,
                vehicle_span,
                approx,
                culprit,
                culprit_op,
                culprit_why,
                culprit_span,
                before_optimization,
            } => {
                let (code, headline) = if approx == Approx::Over {
                    (Code::W0301, format!("satisfaction set of vehicle `{vehicle}` is over-approximated"))
                } else {
                    (Code::W0302, format!("satisfaction set of vehicle `{vehicle}` has no approximation guarantee"))
                };
                let label = format!("{culprit} ({culprit_op}): {culprit_why}");
                let d = Diagnostic::warning(code, headline);
                let d = match culprit_span {
                    Some(s) => d.with_primary(s, label).with_secondary(vehicle_span, "vehicle declared here"),
                    None => d.with_primary(vehicle_span, label),
                };
                d.with_note(if approx == Approx::Over {
                    "the computed set may contain states from which the specification cannot be met: a \
                     `feasible` verdict would be unsound"
                } else {
                    "the computed set mixes under- and over-approximations: neither verdict is sound"
                })
                .with_help(if before_optimization {
                    "this is the tree before optimization: `--stage optimized` shows whether the optimizer \
                     removes the approximation"
                } else {
                    "write the specification as `eventually goal and always rules and always not conflict(..)` \
                     so the optimizer can turn it into one exact reach-avoid tube"
                })
            }
            TltError::Unsatisfiable { vehicle, spec_span } => Diagnostic::warning(
                Code::W0303,
                format!("specification of vehicle `{vehicle}` can never be satisfied"),
            )
            .with_primary(spec_span, "this folds to the empty set")
            .with_help("check for contradictory sets (e.g. an empty intersection) or `false`"),
        }
    }
}
