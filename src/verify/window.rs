//! Departure and arrival windows: which output samples a vehicle may leave its entry set (or
//! reach its exit) at, given for each sample whether that is possible at all.
//!
//! The rule of the paper's public code (`earliest_window`): the earliest run of at least
//! `min_samples` consecutive feasible samples, from its first sample for as long as the run
//! lasts, but limited to samples less than `width` seconds after the first (2.2 s at 0.2 s: 11
//! samples). The paper's code drops the run's last sample when the run is shorter than the
//! limit; islc keeps it. An explicit window `[lo, hi]` is every feasible sample inside it.

use crate::tlt::ir::TubeWindow;

/// An inclusive range of output samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SampleRange {
    pub first: usize,
    pub last: usize,
}

impl SampleRange {
    pub fn contains(&self, k: usize) -> bool {
        self.first <= k && k <= self.last
    }

    pub fn seconds(&self, step: f64) -> [f64; 2] {
        [self.first as f64 * step, self.last as f64 * step]
    }
}

/// Tolerance when comparing sample times with window bounds (seconds).
const EPS: f64 = 1e-9;

/// The window of `rule` over `feasible` (one flag per output sample, `step` seconds apart), or
/// `None` when no sample qualifies. For [`TubeWindow::Horizon`] it is the first to the last
/// feasible sample.
pub fn resolve(rule: TubeWindow, feasible: &[bool], step: f64) -> Option<SampleRange> {
    match rule {
        TubeWindow::Horizon => {
            let first = feasible.iter().position(|&f| f)?;
            let last = feasible.iter().rposition(|&f| f)?;
            Some(SampleRange { first, last })
        }
        TubeWindow::Within { lo, hi } => {
            let inside = |k: usize| {
                let t = k as f64 * step;
                t >= lo - EPS && t <= hi + EPS
            };
            let first = (0..feasible.len()).find(|&k| inside(k) && feasible[k])?;
            let last = (0..feasible.len()).rev().find(|&k| inside(k) && feasible[k])?;
            Some(SampleRange { first, last })
        }
        TubeWindow::WithinEarliest { width, min_samples } => {
            let need = (min_samples as usize).max(1);
            let n = feasible.len();
            let first = (0..n).find(|&i| i + need <= n && feasible[i..i + need].iter().all(|&f| f))?;
            let run_end = (first..n).take_while(|&k| feasible[k]).last().unwrap_or(first);
            let last = run_end.min(first + earliest_span(width, step) - 1);
            Some(SampleRange { first, last })
        }
    }
}

/// How many samples a [`TubeWindow::WithinEarliest`] window of `width` seconds spans at most:
/// the samples strictly less than `width` after its first. So once its first sample `f` is
/// known, the window is decided by sample `f + earliest_span(width, step)`.
pub fn earliest_span(width: f64, step: f64) -> usize {
    ((width / step) - EPS).ceil().max(1.0) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(s: &str) -> Vec<bool> {
        s.chars().map(|c| c == '1').collect()
    }

    #[test]
    fn earliest_run_of_at_least_min_samples_limited_to_the_width() {
        let rule = TubeWindow::WithinEarliest { width: 2.2, min_samples: 5 };
        // A run of 3 is too short; the run of 20 starting at 6 qualifies, limited to 11 samples.
        let m = mask("0111001111111111111111111110");
        assert_eq!(resolve(rule, &m, 0.2), Some(SampleRange { first: 6, last: 16 }));
        // A run shorter than the limit is used whole.
        let m = mask("00111111000");
        assert_eq!(resolve(rule, &m, 0.2), Some(SampleRange { first: 2, last: 7 }));
        assert_eq!(resolve(rule, &mask("1111011110"), 0.2), None);
        assert_eq!(resolve(rule, &mask("11111"), 0.2), Some(SampleRange { first: 0, last: 4 }));
        assert_eq!(SampleRange { first: 6, last: 16 }.seconds(0.2)[1], 16.0 * 0.2);
    }

    #[test]
    fn explicit_windows_keep_the_feasible_samples_inside() {
        let rule = TubeWindow::Within { lo: 0.4, hi: 1.0 };
        assert_eq!(resolve(rule, &mask("1111111111"), 0.2), Some(SampleRange { first: 2, last: 5 }));
        assert_eq!(resolve(rule, &mask("1100011111"), 0.2), Some(SampleRange { first: 5, last: 5 }));
        assert_eq!(resolve(rule, &mask("1100001111"), 0.2), None);
        assert_eq!(
            resolve(TubeWindow::Horizon, &mask("0011010"), 0.2),
            Some(SampleRange { first: 2, last: 5 })
        );
        assert_eq!(resolve(TubeWindow::Horizon, &mask("000"), 0.2), None);
    }
}
