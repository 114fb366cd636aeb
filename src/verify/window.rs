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

/// The part of the window `w` (resolved for `rule`) that a vehicle may be told: the first run
/// of consecutive samples inside `w` at which `ok` holds (e.g. its corridor holds entry states
/// there), so every sample of what is reported qualifies; `None` when no sample does, or when
/// the run is shorter than a [`TubeWindow::WithinEarliest`] rule's `min_samples` requires (and
/// than `w` itself: a window cut short by its width keeps that length as its floor).
pub fn narrow(rule: TubeWindow, w: SampleRange, ok: impl Fn(usize) -> bool) -> Option<SampleRange> {
    let first = (w.first..=w.last).find(|&k| ok(k))?;
    let last = (first..=w.last).take_while(|&k| ok(k)).last().unwrap_or(first);
    let need = match rule {
        TubeWindow::WithinEarliest { min_samples, .. } => {
            (min_samples as usize).max(1).min(w.last - w.first + 1)
        }
        _ => 1,
    };
    (last - first + 1 >= need).then_some(SampleRange { first, last })
}

/// How many samples a [`TubeWindow::WithinEarliest`] window of `width` seconds spans at most:
/// the samples strictly less than `width` after its first. So once its first sample `f` is
/// known, the window is decided by sample `f + earliest_span(width, step) − 1`.
pub fn earliest_span(width: f64, step: f64) -> usize {
    ((width / step) - EPS).ceil().max(1.0) as usize
}

/// The sample by which the window of `rule` is decided at the latest, as far as the flags
/// `known` (samples `0..known.len()`) tell: whatever the later samples are, `resolve` over the
/// flags up to that sample gives the window of the whole mask. [`TubeWindow::Within`]: its
/// last sample inside `[lo, hi]`; [`TubeWindow::WithinEarliest`], once its first sample `f` is
/// known: `f + earliest_span − 1` (the run of `min_samples` that makes `f` the first is inside
/// `known` already); otherwise `None` (the horizon's last sample decides).
pub fn decided_by(rule: TubeWindow, known: &[bool], step: f64) -> Option<usize> {
    match rule {
        TubeWindow::Horizon => None,
        TubeWindow::Within { hi, .. } => {
            // The last `k` with `k·step ≤ hi + EPS`, by the comparison `resolve` makes.
            let inside = |k: usize| k as f64 * step <= hi + EPS;
            // (Clamped far beyond any horizon; the quotient is within a sample of it.)
            let mut k = ((hi + EPS) / step).floor().clamp(0.0, (1u64 << 40) as f64) as usize;
            for _ in 0..2 {
                if k > 0 && !inside(k) {
                    k -= 1;
                } else if k < 1 << 40 && inside(k + 1) {
                    k += 1;
                }
            }
            Some(k)
        }
        TubeWindow::WithinEarliest { width, .. } => {
            resolve(rule, known, step).map(|a| a.first + earliest_span(width, step) - 1)
        }
    }
}

/// Whether the flags `known` (samples `0..known.len()`, the later ones not yet known) decide
/// the window of `rule`: `resolve` over them gives the window of every mask that extends
/// them. [`TubeWindow::Within`]: its last sample inside is known; [`TubeWindow::WithinEarliest`]:
/// a window is found and either its run ended before the last known sample or it spans the
/// whole width; [`TubeWindow::Horizon`]: never before the horizon (the caller's last sample).
pub fn decided(rule: TubeWindow, known: &[bool], step: f64) -> bool {
    match rule {
        TubeWindow::Horizon => false,
        TubeWindow::Within { .. } => decided_by(rule, known, step).is_some_and(|d| d < known.len()),
        TubeWindow::WithinEarliest { width, .. } => resolve(rule, known, step)
            .is_some_and(|a| a.last + 1 < known.len() || a.last + 1 == a.first + earliest_span(width, step)),
    }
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

    proptest::proptest! {
        /// Once the known flags decide a window (`decided`), no later flag changes it; and the
        /// flags up to `decided_by` decide it (the forward corridor tube stops there).
        #[test]
        fn a_decided_window_is_the_whole_masks_window(
            bits in proptest::collection::vec(proptest::bool::weighted(0.7), 1..40),
            rule_kind in 0usize..3,
            a in 0usize..30,
            b in 0usize..30,
            min_samples in 1u32..6,
        ) {
            let step = 0.2;
            let rule = match rule_kind {
                0 => TubeWindow::Horizon,
                1 => {
                    let (lo, hi) = (a.min(b) as f64 * 0.13, a.max(b) as f64 * 0.13);
                    TubeWindow::Within { lo, hi }
                }
                _ => TubeWindow::WithinEarliest { width: 0.1 + a as f64 * 0.17, min_samples },
            };
            let whole = resolve(rule, &bits, step);
            for m in 1..=bits.len() {
                if decided(rule, &bits[..m], step) {
                    proptest::prop_assert_eq!(resolve(rule, &bits[..m], step), whole, "prefix {}", m);
                }
                if let Some(d) = decided_by(rule, &bits[..m], step)
                    && d < bits.len()
                    && d + 1 >= m
                {
                    proptest::prop_assert!(decided(rule, &bits[..=d], step), "decided by {} from {}", d, m);
                }
            }
        }
    }

    #[test]
    fn a_window_is_decided_by_its_last_possible_sample() {
        let step = 0.2;
        // WithinEarliest of 2.2 s (11 samples) starting at 3: decided by sample 13, not 14.
        let rule = TubeWindow::WithinEarliest { width: 2.2, min_samples: 5 };
        let m = mask("000111111111111111");
        assert_eq!(decided_by(rule, &m[..8], step), Some(13));
        assert!(!decided(rule, &m[..13], step));
        assert!(decided(rule, &m[..14], step));
        assert_eq!(resolve(rule, &m[..14], step), resolve(rule, &m, step));
        // A run that ends early is decided by the sample after it.
        let m = mask("0001111110");
        assert!(!decided(rule, &m[..9], step));
        assert!(decided(rule, &m[..10], step));
        // Within [0.4, 1.1]: the last sample inside is 5 (1.0 s); 6 (1.2 s) is not needed.
        let rule = TubeWindow::Within { lo: 0.4, hi: 1.1 };
        assert_eq!(decided_by(rule, &[], step), Some(5));
        assert!(!decided(rule, &mask("11111"), step));
        assert!(decided(rule, &mask("111111"), step));
        // A bound on a sample is inside: Within [0.4, 1.0] is decided by sample 5.
        assert_eq!(decided_by(TubeWindow::Within { lo: 0.4, hi: 1.0 }, &[], step), Some(5));
        assert!(!decided(TubeWindow::Horizon, &mask("1111"), step));
    }

    #[test]
    fn a_window_narrows_to_its_first_run_of_qualifying_samples() {
        let w = SampleRange { first: 2, last: 9 };
        let ok = |s: &'static str| move |k: usize| s.as_bytes()[k] == b'1';
        let within = TubeWindow::Within { lo: 0.0, hi: 10.0 };
        // Holes are not reported: the first run only.
        assert_eq!(narrow(within, w, ok("0011011110")), Some(SampleRange { first: 2, last: 3 }));
        // Samples outside `w` never count.
        assert_eq!(narrow(within, w, ok("1100000111")), Some(SampleRange { first: 7, last: 9 }));
        assert_eq!(narrow(within, w, ok("1100000000")), None);
        // A rule with `min 3 samples` refuses a shorter run; a window cut to 2 samples by its
        // width needs only those 2.
        let earliest = TubeWindow::WithinEarliest { width: 1.0, min_samples: 3 };
        assert_eq!(narrow(earliest, w, ok("0011011110")), None);
        assert_eq!(narrow(earliest, w, ok("0011101110")), Some(SampleRange { first: 2, last: 4 }));
        let short = SampleRange { first: 2, last: 3 };
        assert_eq!(narrow(earliest, short, ok("0011000000")), Some(short));
        assert_eq!(narrow(earliest, short, ok("0010000000")), None);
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
