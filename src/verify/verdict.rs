//! A vehicle's verdict and report.

use super::error::VerifyError;
use super::exec::{Exec, VehicleState};
use super::output::{self, PassKind, PassReport, ResultsWriter, VehicleReport};
use super::window::{self};
use crate::opt::plan::{Op, VehiclePlan};
use ndarray::{Array2, Axis};
use rayon::prelude::*;

impl Exec<'_> {
    /// Verdict, report and outputs of one vehicle.
    pub(super) fn finish_vehicle(
        &mut self,
        v: &VehiclePlan,
        st: &mut VehicleState,
        writer: Option<&mut ResultsWriter>,
        road: &mut Option<Array2<f32>>,
        position: [usize; 2],
    ) -> Result<VehicleReport, VerifyError> {
        let shape = self.ctx(v.model).shape.clone();
        let sat = self.value(v, v.satisfaction)?;
        let entry = self.value(v, v.entry)?.sample(0, &shape);
        let entry = entry.as_slice().map(<[f32]>::to_vec).unwrap_or_else(|| entry.iter().copied().collect());
        let in_entry = entry.iter().filter(|&&e| e <= 0.0).count();
        let mut buf = vec![0f32; entry.len()];
        let counts: Vec<usize> = (0..self.samples)
            .map(|k| {
                sat.fill(k, &shape, &mut buf);
                buf.par_iter().zip(entry.par_iter()).filter(|(s, e)| **s <= 0.0 && **e <= 0.0).count()
            })
            .collect();
        drop(buf);
        let mask: Vec<bool> = counts.iter().map(|&c| c > 0).collect();
        let dep = window::resolve(v.departure, &mask, self.step);
        let frac = |c: usize| if in_entry == 0 { 0.0 } else { c as f64 / in_entry as f64 };
        let entry_fraction = match dep {
            Some(w) => frac(counts[w.first]),
            None => counts.iter().map(|&c| frac(c)).fold(0.0, f64::max),
        };
        st.departure = dep;
        let exit_nodes = {
            let mut buf = vec![0f32; entry.len()];
            self.value(v, v.exit)?.nonempty_at(0, &shape, &mut buf)
        };
        let needs_arrival = v.steps.iter().any(|s| matches!(s.op, Op::BackwardTube { .. }));
        let corridor_gap = match (dep, st.arrival, self.cells_xy.get(&v.corridor)) {
            (Some(_), Some(_), Some(c)) => {
                let live: Vec<bool> =
                    c.axis_iter(Axis(0)).map(|plane| plane.iter().any(|&x| x <= 0.0)).collect();
                time_gap(&live).map(|(a, b)| [a as f64 * self.step, b as f64 * self.step])
            }
            _ => None,
        };
        let reason = verdict_reason(VerdictFacts {
            entry: self.set_name(v, v.entry),
            exit: self.set_name(v, v.exit),
            entry_nodes: in_entry > 0,
            exit_nodes,
            departure: dep.is_some(),
            arrival: !needs_arrival || st.arrival.is_some(),
            corridor_gap,
        });
        let mut passes = std::mem::take(&mut st.passes);
        if st.corridor_ran {
            passes.push(PassReport {
                kind: PassKind::Corridor,
                seconds: st.corridor_seconds,
                cached: st.corridor_cached,
            });
        }
        if let Some(w) = writer {
            self.write_vehicle(v, st, &sat, w, road, position)?;
        }
        let feasible = reason.is_none();
        Ok(VehicleReport {
            name: v.name.clone(),
            feasible,
            admitted: feasible,
            verified_without: std::mem::take(&mut st.verified_without),
            margins: st.margins,
            reason,
            entry_fraction,
            t_a: st.t_a,
            t_b: st.t_b,
            departure: dep.map(|w| w.seconds(self.step)),
            arrival: st.arrival.map(|w| w.seconds(self.step)),
            passes,
        })
    }
}

/// What a verdict depends on.
pub(super) struct VerdictFacts {
    pub(super) entry: String,
    pub(super) exit: String,
    pub(super) entry_nodes: bool,
    pub(super) exit_nodes: bool,
    pub(super) departure: bool,
    pub(super) arrival: bool,
    /// The first run of samples at which the corridor is empty between samples at which it is
    /// not (seconds, inclusive).
    pub(super) corridor_gap: Option<[f64; 2]>,
}

/// The verdict: `None` (feasible) or the first reason the vehicle is infeasible. A vehicle is
/// feasible only if its entry and exit hold grid nodes (a goal with no node can be "reached"
/// only through the boundary rule's extrapolation), it can depart inside its departure window,
/// and, when it has a corridor, it can arrive inside its arrival window (a vehicle that cannot
/// arrive has no corridor to reserve, so it cannot be admitted).
pub(super) fn verdict_reason(f: VerdictFacts) -> Option<output::Reason> {
    let reason = |kind: &str, message: String| Some(output::Reason { kind: kind.into(), message });
    if !f.entry_nodes {
        return reason(
            "grid",
            format!("its entry set `{}` holds no grid node: refine the grid or widen the set", f.entry),
        );
    }
    if !f.exit_nodes {
        return reason(
            "grid",
            format!(
                "its exit `{}` holds no grid node (outside the grid or thinner than a cell): the goal cannot be reached on this grid",
                f.exit
            ),
        );
    }
    if !f.departure {
        return reason(
            "no-departure-window",
            "its satisfaction set meets its entry set at no sample of its departure window".into(),
        );
    }
    if !f.arrival {
        return reason(
            "no-arrival-window",
            format!("it cannot reach its exit `{}` inside its arrival window", f.exit),
        );
    }
    // A vehicle in the scene before and after a time is in the scene then: a corridor with a
    // hole in time has lost states to the scheme's dissipation (a set a few cells wide erodes),
    // and danger sets built from it would miss the vehicle. It is not admitted.
    if let Some([a, b]) = f.corridor_gap {
        return reason(
            "grid",
            format!(
                "its corridor has no grid cell from {a:.2} s to {b:.2} s, though it is in the scene before and after: \
                 the grid cannot represent it (a set it must stay in is only a few cells wide); refine the grid"
            ),
        );
    }
    None
}

/// The first run of `false` between two `true`s, as sample indices (inclusive).
pub(super) fn time_gap(live: &[bool]) -> Option<(usize, usize)> {
    let first = live.iter().position(|&x| x)?;
    let last = live.iter().rposition(|&x| x)?;
    let a = (first..=last).find(|&k| !live[k])?;
    let b = (a..=last).take_while(|&k| !live[k]).last()?;
    Some((a, b))
}
