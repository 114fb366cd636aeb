//! The reservation contract's check errors, on generated families whose answer follows from how
//! each case was generated (no solver): E0227 for a state that only the grid bounds, E0228 for
//! a goal that is not the exit on a vehicle that lower vehicles avoid.

mod bridge_common;

use bridge_common::Lcg;
use islc::check::{FsLoader, check_source};
use islc::source::SourceMap;

/// The error codes `check` gives for `src`.
fn errors(src: &str) -> Vec<String> {
    let mut map = SourceMap::new();
    let id = map.add("case.isl", src.to_string(), false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    let codes: Vec<String> =
        diags.sorted().iter().filter(|d| d.is_error()).map(|d| d.code.as_str().to_string()).collect();
    assert_eq!(hir.is_some(), codes.is_empty(), "a HIR iff no error: {codes:?}\n{src}");
    codes
}

/// Family (c): a double integrator whose velocity axes end at `±g` on the grid, with rules that
/// bound each velocity from below and above by values drawn around `±g` (or not at all). The
/// answer: E0227 exactly when some side of some velocity is not bounded inside the grid.
#[test]
fn a_velocity_bounded_only_by_the_grid_is_an_error() {
    let mut r = Lcg(227);
    let (mut with_error, mut without) = (0, 0);
    for i in 0..150 {
        let g: f64 = r.pick(&[0.6, 1.0, 2.0]);
        // Per velocity axis and side: no rule, a rule inside the grid, on its end, or beyond.
        // Half the cases draw every side inside the grid or on its end, so both answers occur.
        let inside = r.pick(&[true, false]);
        let choices: &[Option<f64>] =
            if inside { &[Some(0.5), Some(1.0)] } else { &[None, Some(0.5), Some(1.0), Some(1.5)] };
        let sides: Vec<Option<f64>> = (0..4).map(|_| r.pick(choices)).collect();
        let mut rules = Vec::new();
        let mut unbounded = false;
        for (k, axis) in ["vx", "vy"].iter().enumerate() {
            for (j, sign) in [-1.0, 1.0].iter().enumerate() {
                match sides[2 * k + j] {
                    None => unbounded = true,
                    Some(f) => {
                        let b = sign * f * g;
                        unbounded |= f > 1.0;
                        rules.push(if *sign < 0.0 {
                            format!("{axis} >= {b} m/s")
                        } else {
                            format!("{axis} <= {b} m/s")
                        });
                    }
                }
            }
        }
        let limits =
            if rules.is_empty() { String::new() } else { format!(" and always ({})", rules.join(" and ")) };
        // A rule under `eventually` or inside a disjunction with an unbounded side is no bound.
        let loose = r.pick(&[false, false, true]);
        let spec = if loose && !rules.is_empty() {
            unbounded = true;
            format!(
                "eventually exit and always (lane or vx >= 0 m/s){}",
                limits.replace("always", "eventually")
            )
        } else {
            format!("eventually exit and always lane{limits}")
        };
        let src = format!(
            "use std::models::double_integrator;\n\
             grid double_integrator {{ x: [-2, 2] m / 11; y: [-1, 1] m / 5; vx: [-{g}, {g}] m/s / 5; vy: [-{g}, {g}] m/s / 5; }}\n\
             horizon 4 s every 0.5 s;\n\
             set lane = y in [-0.5, 0.5] m;\n\
             set entry = x in [-1.9, -1.5] m and y in [-0.3, 0.3] m;\n\
             set exit = x in [1.5, 1.9] m and y in [-0.3, 0.3] m;\n\
             priority A;\n\
             vehicle A: double_integrator {{ entry entry depart in [0 s, 1 s]; exit exit arrive in [0 s, 4 s]; spec {spec}; }}\n"
        );
        let codes = errors(&src);
        let got = codes.iter().any(|c| c == "E0227");
        assert_eq!(got, unbounded, "case {i}: E0227 expected {unbounded}, got {codes:?}\n{src}");
        assert!(codes.iter().all(|c| c == "E0227"), "case {i}: only E0227: {codes:?}\n{src}");
        if got {
            with_error += 1;
        } else {
            without += 1;
        }
    }
    assert!(with_error >= 30 && without >= 30, "with {with_error}, without {without}");
}

/// Family (b): a higher vehicle A with an `until` or `eventually` goal drawn among its exit, a
/// gate before the exit, the exit narrowed (`exit and ...`) and the exit widened (`exit or
/// gate`); a lower vehicle B that avoids A or not. The answer: E0228 exactly when B avoids A and
/// some goal of A is not inside A's exit.
#[test]
fn a_goal_before_the_exit_on_an_avoided_vehicle_is_an_error() {
    let mut r = Lcg(228);
    let (mut with_error, mut without) = (0, 0);
    for i in 0..150 {
        let goals =
            [("exit_a", true), ("gate", false), ("(exit_a and lane)", true), ("(exit_a or gate)", false)];
        let (g1, ok1) = r.pick(&goals);
        let (g2, ok2) = r.pick(&goals);
        let shape = r.pick(&[0, 1, 2, 3]);
        let (spec_a, ok) = match shape {
            0 => (format!("eventually {g1} and always road"), ok1),
            1 => (format!("lane until {g1} and always road"), ok1),
            2 => (format!("(eventually {g1} or eventually {g2}) and always road"), ok1 && ok2),
            _ => (format!("lane until {g1} and eventually {g2}"), ok1 && ok2),
        };
        let avoided = r.pick(&[true, true, false]);
        let spec_b = if avoided {
            "eventually exit_b and always road and always not conflict(higher)"
        } else {
            "eventually exit_b and always road"
        };
        let src = format!(
            "use std::models::single_integrator;\n\
             grid single_integrator {{ x: [-2, 2] m / 21; y: [-2, 2] m / 21; }}\n\
             horizon 5 s every 0.25 s;\n\
             set road = y in [-0.5, 0.5] m or x in [-0.5, 0.5] m;\n\
             set lane = y in [-0.5, 0.5] m;\n\
             set gate = x in [-0.2, 0.2] m and y in [-0.5, 0.5] m;\n\
             set entry_a = x in [-1.9, -1.5] m and y in [-0.3, 0.3] m;\n\
             set exit_a = x in [1.5, 1.9] m and y in [-0.3, 0.3] m;\n\
             set entry_b = x in [-0.3, 0.3] m and y in [-1.9, -1.5] m;\n\
             set exit_b = x in [-0.3, 0.3] m and y in [1.5, 1.9] m;\n\
             priority A > B;\n\
             vehicle A: single_integrator {{ entry entry_a depart in [0 s, 1 s]; exit exit_a arrive in [0 s, 5 s]; spec {spec_a}; }}\n\
             vehicle B: single_integrator {{ entry entry_b depart in [0 s, 3 s]; exit exit_b arrive in [0 s, 5 s]; spec {spec_b}; }}\n"
        );
        let want = avoided && !ok;
        let codes = errors(&src);
        let got = codes.iter().any(|c| c == "E0228");
        assert_eq!(got, want, "case {i}: E0228 expected {want}, got {codes:?}\n{src}");
        assert!(codes.iter().all(|c| c == "E0228"), "case {i}: only E0228: {codes:?}\n{src}");
        if got {
            with_error += 1;
        } else {
            without += 1;
        }
    }
    assert!(with_error >= 30 && without >= 30, "with {with_error}, without {without}");
}
