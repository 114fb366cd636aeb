//! `islc check` scales linearly with the number of vehicles (issue 14: 6,000 vehicles took
//! 49.5 s; the plan builder, the danger and owner queries and the validator each walked the
//! whole node arena once per vehicle or per node).
//!
//! No timing is asserted (timings live in `cargo bench --bench frontend`). Instead the test
//! counts the nodes that reachability queries touch ([`islc::tlt::ir::reachability_visits`]):
//! linear work gives ten times the count for ten times the vehicles, work per vehicle in the
//! size of the arena a hundred times.

mod frontend_common;

use islc::check::{NoLoader, check_source};
use islc::source::SourceMap;
use islc::tlt::ir::reachability_visits;

/// Check and analyse a generated file (what `islc check` runs): the number of vehicles in the
/// plan, and the reachability visits it took.
fn check(n: usize, conflict: bool) -> (usize, u64) {
    let src = frontend_common::many_vehicles(n, conflict);
    let mut map = SourceMap::new();
    let id = map.add("many.isl", src, false);
    let before = reachability_visits();
    let (hir, diags) = check_source(&mut map, id, &NoLoader);
    let diags = diags.sorted();
    assert!(!diags.iter().any(|d| d.is_error()), "{:?}", diags.first());
    let a = islc::opt::analyze(&hir.expect("checks"), "default").expect("the default pipeline exists");
    assert!(!a.diagnostics.has_errors());
    (a.plan.vehicles.len(), reachability_visits() - before)
}

#[test]
fn checking_three_thousand_vehicles_does_linear_work() {
    let (n_small, small) = check(300, false);
    let (n_large, large) = check(3000, false);
    assert_eq!((n_small, n_large), (300, 3000));
    assert!(small > 0);
    let ratio = large as f64 / small as f64;
    println!("reachability visits: 300 vehicles {small}, 3000 vehicles {large} ({ratio:.2}x)");
    assert!(ratio < 13.0, "10x the vehicles took {ratio:.1}x the reachability work ({small} -> {large})");
}

#[test]
fn danger_sets_of_every_higher_vehicle_keep_the_queries_linear() {
    // Each danger set names every higher vehicle, so the plan itself grows with n²; the
    // reachability queries must not (a danger leaf does not reach the higher corridors).
    let (_, small) = check(100, true);
    let (n, large) = check(400, true);
    assert_eq!(n, 400);
    let ratio = large as f64 / small as f64;
    println!(
        "reachability visits with danger sets: 100 vehicles {small}, 400 vehicles {large} ({ratio:.2}x)"
    );
    assert!(ratio < 5.5, "4x the vehicles took {ratio:.1}x the reachability work ({small} -> {large})");
}
