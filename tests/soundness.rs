//! Sound verdicts, tested on cases whose answer is known without the HJ solver.
//!
//! The one-lane bridge: two single integrators in one lane `|y| ≤ w` of a bridge
//! `x ∈ [-L, L]`, narrower than the clearance (`2w < clearance`), so they can never pass each
//! other. A (higher priority) drives west → east, B east → west; A's exit box is B's entry box
//! and B's exit box is A's entry box. A, once it departs (at the first sample of its reported
//! departure window), may be anywhere on any admitted trajectory until the end of its reported
//! arrival window; it may wait. So B can be safe in exactly two ways: it is gone before A
//! appears (`t_d + τ_B < dep₀`), or it departs after A's reservation ended (`t_d > arr₁`) and
//! still arrives within the horizon (`t_d + τ_B ≤ T`), where `τ = (2L − 2e)/v_max` is the
//! shortest crossing (x-speed `v_max`, from the near edge of the entry box to the near edge of
//! the exit box) and `t_d` a sample of B's departure window. A alone is feasible iff it can
//! depart at a sample of its window and arrive by the end of its arrival window. These truths
//! are exact under islc's semantics (a vehicle is in the scene from its departure to its
//! arrival; a lower vehicle avoids every position a higher one may take).
//!
//! A verdict "feasible" where the truth is "infeasible" is a soundness failure, on any grid:
//! grids coarser than the lane and than the clearance are part of the family.

mod bridge_common;

use bridge_common::{Bridge, Lcg};
use islc::check::{FsLoader, check_source};
use islc::hj::Accuracy;
use islc::source::SourceMap;

impl Bridge {
    fn crossing(&self, speed: f64) -> f64 {
        (2.0 * self.half_length - 2.0 * self.box_len) / speed
    }

    fn samples_in(&self, w: [f64; 2]) -> Vec<f64> {
        let n = (self.horizon / self.step).round() as usize;
        (0..=n).map(|k| k as f64 * self.step).filter(|&t| t >= w[0] - 1e-9 && t <= w[1] + 1e-9).collect()
    }

    /// A alone: some departure sample reaches the exit by the end of its arrival window.
    fn a_truth(&self) -> bool {
        self.samples_in(self.depart_a)
            .iter()
            .any(|&t| t + self.crossing(self.speed_a) <= self.arrive_a_by + 1e-9)
    }

    /// B, given A's reported windows (`None`: A not admitted, B alone).
    fn b_truth(&self, a: Option<([f64; 2], [f64; 2])>) -> bool {
        let tau = self.crossing(self.speed_b);
        self.samples_in(self.depart_b).iter().any(|&t| {
            let alone = t + tau <= self.horizon + 1e-9;
            match a {
                None => alone,
                Some((dep, arr)) => t + tau < dep[0] - 1e-9 || (t > arr[1] + 1e-9 && alone),
            }
        })
    }
}

fn round_to(x: f64, step: f64) -> f64 {
    (x / step).round() * step
}

fn family(n: usize, seed: u64) -> Vec<Bridge> {
    let mut r = Lcg(seed);
    (0..n)
        .map(|_| {
            let step = 0.2;
            let horizon = r.pick(&[6.0, 8.0, 10.0]);
            let half_length = r.pick(&[1.0, 1.5, 2.0]);
            let lane = r.pick(&[0.03, 0.06, 0.1, 0.15]);
            let speed_a: f64 = r.pick(&[0.5, 1.0, 1.5]);
            let speed_b = r.pick(&[0.5, 1.0, 1.5]);
            let box_len = 0.3;
            let a0 = round_to(r.pick(&[0.0, 0.0, 1.0, 2.0, 3.0, 4.0]), step);
            let a1 = (a0 + r.pick(&[0.0, 1.0, 2.0])).min(horizon);
            let tau_a = (2.0 * half_length - 2.0 * box_len) / speed_a;
            let arrive_a_by =
                round_to((a0 + tau_a + r.pick(&[-0.4, 0.4, 1.0, 2.0, 4.0])).clamp(0.0, horizon), step);
            let b0: f64 = r.pick(&[0.0, 0.0, 0.4, 1.0, 2.0, 4.0]);
            let b1 = (b0 + r.pick(&[0.0, 2.0, 6.0])).min(horizon);
            Bridge {
                half_length,
                box_len,
                lane,
                clearance: 2.0 * lane + r.pick(&[0.02, 0.05, 0.1]),
                nx: r.pick(&[11, 21, 31, 41, 81]),
                ny: r.pick(&[3, 4, 5, 7, 11, 21]),
                speed_a,
                speed_b,
                horizon,
                step,
                depart_a: [a0, a1],
                arrive_a_by,
                depart_b: [b0, b1],
            }
        })
        .collect()
}

// The family at every accuracy preset: a preset is chosen by the accuracy it delivers, and
// none may buy its speed with a verdict that is not sound.
#[test]
fn one_lane_bridge_family_has_no_unsound_feasible_verdict() {
    family_is_sound(Accuracy::High);
}

#[test]
fn one_lane_bridge_family_has_no_unsound_feasible_verdict_at_low_accuracy() {
    family_is_sound(Accuracy::Low);
}

#[test]
fn one_lane_bridge_family_has_no_unsound_feasible_verdict_at_medium_accuracy() {
    family_is_sound(Accuracy::Medium);
}

#[test]
fn one_lane_bridge_family_has_no_unsound_feasible_verdict_at_very_high_accuracy() {
    family_is_sound(Accuracy::VeryHigh);
}

fn family_is_sound(accuracy: Accuracy) {
    let cases = family(240, 2026);
    let mut unsound = Vec::new();
    let (mut truly_feasible, mut called_infeasible, mut b_blocked) = (0, 0, 0);
    for (i, case) in cases.iter().enumerate() {
        let src = case.source();
        let r = bridge_common::run_at(&src, None, accuracy);
        let (a, b) = (&r.vehicles[0], &r.vehicles[1]);
        if a.feasible && !case.a_truth() {
            unsound.push(format!("case {i}: A feasible, truly infeasible\n{src}"));
        }
        let a_windows = a.admitted.then(|| (a.departure.expect("window"), a.arrival.expect("window")));
        if a.admitted {
            assert!(b.verified_without.is_empty(), "case {i}: A is admitted");
        } else {
            assert_eq!(b.verified_without, ["A"], "case {i}: B is verified without A");
        }
        let truth = case.b_truth(a_windows);
        if b.feasible && !truth {
            unsound.push(format!("case {i}: B feasible, truly infeasible (A windows {a_windows:?})\n{src}"));
        }
        truly_feasible += usize::from(truth);
        called_infeasible += usize::from(truth && !b.feasible);
        b_blocked += usize::from(a.admitted && !truth);
    }
    eprintln!(
        "bridge family at {accuracy:?}: {} cases, B truly feasible in {truly_feasible}, of which islc calls {called_infeasible} infeasible; B truly blocked by an admitted A in {b_blocked}",
        cases.len()
    );
    assert!(unsound.is_empty(), "{accuracy:?}: {} unsound verdicts:\n{}", unsound.len(), unsound.join("\n"));
    // The family must exercise both answers, or it proves nothing.
    assert!(b_blocked >= 40 && truly_feasible >= 40, "blocked {b_blocked}, feasible {truly_feasible}");
}

/// The case the soundness issue reported: a slow A needs almost the whole horizon, so its
/// corridor is thinner than a cell for seconds; B must cross the other way in the same lane.
/// The old node-wise corridor had no node from 0.4 s to 5.2 s and B was called feasible.
#[test]
fn slow_higher_vehicle_on_a_one_lane_bridge_blocks_the_other_on_every_grid() {
    for accuracy in Accuracy::ALL {
        slow_higher_vehicle_blocks(accuracy);
    }
}

fn slow_higher_vehicle_blocks(accuracy: Accuracy) {
    for (nx, ny) in [(41, 21), (21, 11), (11, 5), (81, 41)] {
        let case = Bridge {
            half_length: 2.0,
            box_len: 0.3,
            lane: 0.1,
            clearance: 0.25,
            nx,
            ny,
            speed_a: 0.4,
            speed_b: 1.0,
            horizon: 10.0,
            step: 0.2,
            depart_a: [0.0, 0.4],
            arrive_a_by: 10.0,
            depart_b: [0.0, 4.0],
        };
        let r = bridge_common::run_at(&case.source(), None, accuracy);
        let (a, b) = (&r.vehicles[0], &r.vehicles[1]);
        eprintln!("{accuracy:?} {nx}x{ny}: A {} ({:?}), B {}", a.admitted, a.reason, b.feasible);
        if a.admitted {
            assert!(!case.b_truth(Some((a.departure.unwrap(), a.arrival.unwrap()))));
            assert!(!b.feasible, "{accuracy:?} {nx}x{ny}: B cannot pass A: {b:?}");
        } else {
            // The grid cannot represent A's corridor (or even its satisfaction set): A is
            // refused, with the reason, and B is verified without it.
            assert!(a.reason.is_some(), "{a:?}");
            assert_eq!(b.verified_without, ["A"]);
        }
        if nx >= 41 {
            assert!(a.admitted, "{accuracy:?} {nx}x{ny}: A's corridor is representable: {a:?}");
        }
        assert_eq!(r.exit_code, 3);
    }
}

fn crossing_edited(edit: impl FnOnce(String) -> String) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/crossing_2d.isl");
    edit(std::fs::read_to_string(path).expect("example"))
}

/// The crossing with A's arrival window made impossible: A cannot arrive, so it is infeasible
/// and not admitted, B is verified without it, and the run does not exit 0.
#[test]
fn an_impossible_arrival_window_is_infeasible_and_not_admitted() {
    let src = crossing_edited(|t| {
        t.replace(
            "exit exit_a arrive within 1 s of earliest (min 3 samples);",
            "exit exit_a arrive in [0 s, 0.4 s];",
        )
    });
    assert!(src.contains("arrive in [0 s, 0.4 s]"));
    let r = bridge_common::run(&src, None);
    let (a, b) = (&r.vehicles[0], &r.vehicles[1]);
    assert!(!a.feasible && !a.admitted, "{a:?}");
    let reason = a.reason.as_ref().expect("a reason");
    assert_eq!(reason.kind, "no-arrival-window", "{reason:?}");
    assert_eq!(a.arrival, None);
    assert_eq!(b.verified_without, ["A"]);
    assert_eq!(b.margins, None, "no admitted vehicle above B");
    assert_ne!(r.exit_code, 0);
    assert!(r.warnings.iter().any(|w| w.starts_with("W0503")), "{:?}", r.warnings);
}

/// An exit beyond the grid holds no node: the goal is unreachable on any grid of those bounds,
/// whatever the boundary rule's extrapolation would make of the values at the edge. Such a file
/// does not get to a verdict at all: it is the check error E0229 (it used to be a `grid`
/// verdict of `islc verify`, which stays for an exit between nodes: tests/explain.rs).
#[test]
fn an_exit_outside_the_grid_is_refused_before_any_verdict() {
    let src = crossing_edited(|t| {
        t.replace(
            "set exit_a = (x, y) in box([1.5, 1.9] m, [-0.3, 0.3] m);",
            "set exit_a = (x, y) in box([2.05, 2.4] m, [-0.3, 0.3] m);",
        )
    });
    assert!(src.contains("2.05"));
    let mut map = SourceMap::new();
    let id = map.add("outside.isl", src.clone(), false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    assert!(hir.is_none(), "an exit outside the grid must not reach the solver");
    let diags = diags.sorted();
    let codes: Vec<&str> = diags.iter().filter(|d| d.is_error()).map(|d| d.code.as_str()).collect();
    assert_eq!(codes, ["E0229"], "{src}");
}

/// The margins in the report add up, the grid term is half the x–y cell diagonal, and
/// footprints count both vehicles.
#[test]
fn margins_are_reported_per_vehicle() {
    let src = crossing_edited(|t| {
        t.replace(
            "vehicle A: single_integrator(max_speed = 1.5 m/s) {",
            "vehicle A: single_integrator(max_speed = 1.5 m/s) {\n    footprint radius 0.05 m;",
        )
    });
    let r = bridge_common::run(&src, None);
    let (a, b) = (&r.vehicles[0], &r.vehicles[1]);
    assert_eq!(a.margins, None, "A has no vehicle above it");
    let m = b.margins.expect("B keeps away from A");
    assert!((m.clearance - 0.1).abs() < 1e-12);
    assert!((m.footprints - 0.05).abs() < 1e-12);
    assert!((m.grid - 0.5 * 0.1f64.hypot(0.1)).abs() < 1e-9, "{m:?}");
    // A's planar speed: |vx|, |vy| ≤ 1.5 m/s, so up to 1.5·√2; half a 0.2 s step.
    assert!((m.sampling - 0.1 * 1.5 * 2f64.sqrt()).abs() < 1e-6, "{m:?}");
    // The front error: FRONT_CELLS cells of the larger x–y spacing (0.1 m).
    assert!((m.numerics - islc::verify::danger::FRONT_CELLS * 0.1).abs() < 1e-9, "{m:?}");
    assert!((m.total - (m.clearance + m.footprints + m.grid + m.sampling + m.numerics)).abs() < 1e-12);
}

/// Family (a) of the reservation contract: A's departure rule allows departures seconds after
/// the last one from which it can still meet its arrival window. What A is told must be what
/// its corridor covers: every reported departure sample leaves A an entry state that reaches
/// its exit by the end of its reported arrival window (`t + τ_A ≤ arr₁`, τ_A the shortest
/// crossing, from the entry box's near edge), and its corridor holds entry states at every
/// reported sample (the entry fractions). B's verdict is then checked against A's reported
/// windows as in the bridge family.
#[test]
fn departure_windows_longer_than_the_arrival_window_allows_are_narrowed() {
    let mut r = Lcg(28);
    let cases: Vec<Bridge> = (0..120)
        .map(|_| {
            let step = 0.2;
            let horizon = r.pick(&[8.0, 10.0]);
            let half_length = r.pick(&[1.0, 1.5]);
            let lane = r.pick(&[0.06, 0.1, 0.15]);
            let speed_a: f64 = r.pick(&[0.5, 1.0, 1.5]);
            let box_len = 0.3;
            let tau_a = (2.0 * half_length - 2.0 * box_len) / speed_a;
            let a0 = round_to(r.pick(&[0.0, 0.4, 1.0]), step);
            // Departures allowed until `a0 + slack`, the rule's window runs on for seconds.
            let slack = r.pick(&[0.2, 0.6, 1.0]);
            let a1 = (a0 + slack + r.pick(&[1.0, 2.0, 3.0])).min(horizon);
            let arrive_a_by = round_to((a0 + tau_a + slack).min(horizon), step);
            let b0: f64 = r.pick(&[0.0, 0.4, 2.0]);
            Bridge {
                half_length,
                box_len,
                lane,
                clearance: 2.0 * lane + r.pick(&[0.02, 0.05]),
                nx: r.pick(&[11, 21, 31, 41]),
                ny: r.pick(&[3, 5, 7, 11]),
                speed_a,
                speed_b: r.pick(&[0.5, 1.0, 1.5]),
                horizon,
                step,
                depart_a: [a0, a1],
                arrive_a_by,
                depart_b: [b0, (b0 + 6.0).min(horizon)],
            }
        })
        .collect();
    let (mut unsound, mut narrowed, mut a_feasible, mut a_true) = (Vec::new(), 0, 0, 0);
    for (i, case) in cases.iter().enumerate() {
        let src = case.source();
        let rep = bridge_common::run(&src, None);
        let (a, b) = (&rep.vehicles[0], &rep.vehicles[1]);
        a_true += usize::from(case.a_truth());
        if a.feasible {
            a_feasible += 1;
            let (dep, arr) = (a.departure.expect("window"), a.arrival.expect("window"));
            let tau = case.crossing(case.speed_a);
            if dep[1] + tau > arr[1] + 1e-9 {
                unsound.push(format!(
                    "case {i}: A told it may depart at {:.2} s, but it needs {tau:.2} s and must arrive by {:.2} s\n{src}",
                    dep[1], arr[1]
                ));
            }
            narrowed += usize::from(dep[1] < case.depart_a[1] - 1e-9);
            let samples = case.samples_in(dep);
            assert_eq!(a.entry_fractions.len(), samples.len(), "case {i}: one fraction per reported sample");
            for p in &a.entry_fractions {
                if p[1] <= 0.0 {
                    unsound.push(format!("case {i}: no entry state in A's corridor at {:.2} s\n{src}", p[0]));
                }
            }
        }
        if a.feasible && !case.a_truth() {
            unsound.push(format!("case {i}: A feasible, truly infeasible\n{src}"));
        }
        let a_windows = a.admitted.then(|| (a.departure.expect("window"), a.arrival.expect("window")));
        if b.feasible && !case.b_truth(a_windows) {
            unsound.push(format!("case {i}: B feasible, truly infeasible (A windows {a_windows:?})\n{src}"));
        }
    }
    eprintln!(
        "departure family: {} cases, A truly feasible in {a_true}, called feasible in {a_feasible}, its window narrowed in {narrowed}",
        cases.len()
    );
    assert!(unsound.is_empty(), "{} unsound:\n{}", unsound.len(), unsound.join("\n"));
    // The family must exercise the narrowing, or it proves nothing.
    assert!(a_feasible >= 30 && narrowed >= 30, "feasible {a_feasible}, narrowed {narrowed}");
}

/// `low` and `medium` lag more than the danger margins keep (`tests/front_error.rs`), so a run
/// in which a vehicle avoids another's corridor is solved at `high`, with W0506 naming whose
/// corridors, and `report.json` keeps the preset asked for; a run whose corridors nobody reads
/// keeps the preset.
#[test]
fn low_and_medium_are_raised_to_high_where_a_corridor_is_read() {
    use islc::verify::progress::{Progress, ProgressMode};
    use islc::verify::{RunOptions, verify};
    let case = Bridge {
        half_length: 1.0,
        box_len: 0.3,
        lane: 0.1,
        clearance: 0.22,
        nx: 21,
        ny: 7,
        speed_a: 1.0,
        speed_b: 1.0,
        horizon: 6.0,
        step: 0.2,
        depart_a: [0.0, 1.0],
        arrive_a_by: 6.0,
        depart_b: [0.0, 6.0],
    };
    let run = |src: &str, accuracy: Accuracy| {
        let mut map = SourceMap::new();
        let id = map.add("bridge.isl", src.to_string(), false);
        let hir = check_source(&mut map, id, &FsLoader).0.expect("checks");
        let opts = RunOptions {
            accuracy,
            cache: None,
            out: None,
            input: "bridge.isl".into(),
            grid_overridden: false,
        };
        verify(&hir, &opts, &Progress::new(ProgressMode::Quiet)).expect("runs")
    };
    let avoided = case.source();
    let alone = avoided.replace(" and always not conflict(higher)", "");
    assert_ne!(alone, avoided);
    for accuracy in Accuracy::ALL {
        let raised = matches!(accuracy, Accuracy::Low | Accuracy::Medium);
        let out = run(&avoided, accuracy);
        let w0506: Vec<_> = out.warnings.iter().filter(|d| d.code.as_str() == "W0506").collect();
        assert_eq!(w0506.len(), usize::from(raised), "{accuracy:?}: {:?}", out.warnings);
        if raised {
            let text = format!("{:?}", w0506[0]);
            assert!(text.contains("`A`") && !text.contains("`B`"), "{text}");
        }
        let space = &out.report.run.scheme.space;
        let expected = match accuracy {
            Accuracy::VeryHigh => "weno5",
            _ => "weno3",
        };
        assert_eq!(space, expected, "{accuracy:?}");
        assert_eq!(out.report.run.scheme.accuracy_asked.as_deref(), raised.then(|| accuracy.name()));
        // Nobody reads a corridor: the preset asked for is the one solved at.
        let out = run(&alone, accuracy);
        assert!(out.warnings.iter().all(|d| d.code.as_str() != "W0506"), "{accuracy:?}");
        assert!(out.report.run.scheme.accuracy_asked.is_none());
        let space = &out.report.run.scheme.space;
        let expected =
            ["upwind1", "eno2", "weno3", "weno5"][Accuracy::ALL.iter().position(|a| *a == accuracy).unwrap()];
        assert_eq!(space, expected, "{accuracy:?} alone");
    }
}
