//! Explanations of infeasible verdicts: one small 2-D scenario per `reason.kind`
//! (`tests/fixtures/explain/*.isl`), each infeasible for a reason known by construction (its
//! comment says why). Each test asserts the reason's kind, the vehicles and the times, and
//! snapshots the human summary (with the run's timings set to zero, so it is deterministic).
//! One more (`window_gap`) is feasible once its departure window is narrowed to one run.

use islc::check::{FsLoader, check_source};
use islc::hj::Accuracy;
use islc::results::{Reason, Report, human_summary};
use islc::source::SourceMap;
use islc::verify::progress::{Progress, ProgressMode};
use islc::verify::{RunOptions, verify};
use std::path::Path;

fn run(name: &str) -> Report {
    run_into(name, None)
}

fn run_into(name: &str, out: Option<&Path>) -> Report {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/explain").join(format!("{name}.isl"));
    let text = std::fs::read_to_string(&path).expect("fixture exists");
    let mut map = SourceMap::new();
    let id = map.add(format!("tests/fixtures/explain/{name}.isl"), text, false);
    let (hir, diags) = check_source(&mut map, id, &FsLoader);
    let hir = hir.unwrap_or_else(|| panic!("{name} checks: {diags:?}"));
    let opts = RunOptions {
        accuracy: Accuracy::High,
        cache: None,
        out: out.map(Path::to_path_buf),
        input: format!("tests/fixtures/explain/{name}.isl"),
        grid_overridden: false,
    };
    let mut report = verify(&hir, &opts, &Progress::new(ProgressMode::Quiet)).expect("runs").report;
    // Deterministic for the snapshot: no timings, one thread.
    report.total_seconds = 0.0;
    report.run.threads = 1;
    for v in &mut report.vehicles {
        for p in &mut v.passes {
            p.seconds = 0.0;
        }
    }
    report
}

fn reason<'a>(report: &'a Report, vehicle: &str) -> &'a Reason {
    let v = report.vehicles.iter().find(|v| v.name == vehicle).expect("vehicle");
    assert!(!v.feasible && !v.admitted, "{vehicle} is infeasible by construction: {v:?}");
    v.reason.as_ref().expect("an infeasible vehicle has a reason")
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn entry_outside_rules_names_the_rule_and_the_entry_box() {
    let r = run("entry_outside_rules");
    let why = reason(&r, "A");
    assert_eq!(why.kind, "entry-outside-rules");
    assert!(why.message.contains("`horizontal`"), "{}", why.message);
    let region = why.region.expect("the entry's box");
    // The entry box is x ∈ [-1.9, -1.5], y ∈ [1.0, 1.4]: the box of its grid nodes (every
    // 0.1 m; a node on the box's edge may evaluate just outside in f32) lies inside it and
    // within a cell of its edges.
    let within = |got: [f64; 2], want: [f64; 2]| {
        got[0] >= want[0] - 1e-6
            && got[1] <= want[1] + 1e-6
            && got[0] <= want[0] + 0.1 + 1e-6
            && got[1] >= want[1] - 0.1 - 1e-6
    };
    assert!(within(region.x, [-1.9, -1.5]) && within(region.y, [1.0, 1.4]), "{region:?}");
    assert!(why.vehicles.is_empty() && why.grid.is_empty(), "{why:?}");
    insta::assert_snapshot!("explain_entry_outside_rules", human_summary(&r));
}

#[test]
fn goal_unreachable_even_alone() {
    let r = run("goal_unreachable");
    let why = reason(&r, "A");
    assert_eq!(why.kind, "goal-unreachable");
    assert!(why.message.contains("even alone") && why.message.contains("4 s horizon"), "{}", why.message);
    insta::assert_snapshot!("explain_goal_unreachable", human_summary(&r));
}

#[test]
fn blocked_names_the_higher_vehicle_the_times_and_the_region() {
    let r = run("blocked");
    assert!(r.vehicles[0].feasible, "A alone is feasible: {:?}", r.vehicles[0]);
    let why = reason(&r, "B");
    assert_eq!(why.kind, "blocked");
    assert_eq!(why.vehicles, vec!["A".to_string()]);
    let [t0, t1] = why.times.expect("when A's danger covers B's way");
    // A may be in the crossing from its departure on to the end of its reservation.
    assert!(t0 < 1.0 && t1 > 3.0, "{t0} .. {t1}");
    let region = why.region.expect("where");
    // B's way is the vertical road |x| ≤ 0.5; A's danger covers the horizontal road, inflated.
    assert!(region.x[0] >= -0.5 - 1e-6 && region.x[1] <= 0.5 + 1e-6, "{region:?}");
    assert!(region.y[0] < 0.0 && region.y[1] > 0.0, "{region:?}");
    insta::assert_snapshot!("explain_blocked", human_summary(&r));
}

#[test]
fn no_departure_window_gives_the_feasible_departures() {
    let r = run("no_departure_window");
    let why = reason(&r, "A");
    assert_eq!(why.kind, "no-departure-window");
    let [t0, t1] = why.times.expect("the feasible departures");
    // Crossing 3 m at 1.5 m/s takes 2 s: departures up to about 2 s before the horizon.
    assert!(close(t0, 0.0, 1e-9) && t1 < 3.0 && t1 > 1.0, "{t0} .. {t1}");
    insta::assert_snapshot!("explain_no_departure_window", human_summary(&r));
}

#[test]
fn no_arrival_window_gives_the_earliest_arrival() {
    let r = run("no_arrival_window");
    let why = reason(&r, "A");
    assert_eq!(why.kind, "no-arrival-window");
    let [t0, _] = why.times.expect("the earliest arrival");
    // 3 m at 1.5 m/s: about 2 s, later than the window's end (1 s).
    assert!(t0 > 1.0 && t0 < 3.0, "{t0}");
    insta::assert_snapshot!("explain_no_arrival_window", human_summary(&r));
}

#[test]
fn no_arrival_window_names_the_higher_vehicle_that_delays_it() {
    let r = run("delayed_arrival");
    assert!(r.vehicles[0].feasible, "A is feasible: {:?}", r.vehicles[0]);
    let why = reason(&r, "B");
    assert_eq!(why.kind, "no-arrival-window");
    // Alone B crosses 3 m at 1.5 m/s (about 2 s), inside its window (by 2.8 s): A's danger set
    // is the cause, so the reason names A and says both.
    assert_eq!(why.vehicles, vec!["A".to_string()], "{why:?}");
    assert!(why.message.contains("alone it could reach its exit `north` at 2.20 s"), "{}", why.message);
    assert!(why.message.contains("danger set of `A`"), "{}", why.message);
    let [t0, _] = why.times.expect("the earliest arrival, a lower bound");
    assert!(t0 <= 2.8, "{t0}");
    insta::assert_snapshot!("explain_delayed_arrival", human_summary(&r));
    // Without a higher vehicle in the way (its own too-early window) no vehicle is named.
    let alone = run("no_arrival_window");
    assert!(reason(&alone, "A").vehicles.is_empty());
}

#[test]
fn grid_reason_for_an_exit_between_grid_nodes() {
    let r = run("grid");
    let why = reason(&r, "A");
    assert_eq!(why.kind, "grid");
    assert!(why.message.contains("`thin_east`") && why.message.contains("no grid node"), "{}", why.message);
    insta::assert_snapshot!("explain_grid", human_summary(&r));
}

/// Pixels of `colour` in a PNG figure.
fn pixels_of(path: &Path, colour: [u8; 3]) -> usize {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).expect("png")));
    let mut reader = dec.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png frame");
    buf[..info.buffer_size()]
        .chunks_exact(3)
        .filter(|c| c[0] == colour[0] && c[1] == colour[1] && c[2] == colour[2])
        .count()
}

#[test]
fn plot_draws_the_blocking_region_on_the_blocked_vehicles_figure_only() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("out");
    let report = run_into("blocked", Some(&out));
    assert_eq!(reason(&report, "B").kind, "blocked");
    let files = islc::plot::plot_dir(&out, None).expect("plots");
    let figure = |name: &str| files.iter().find(|f| f.ends_with(name)).expect("figure written").clone();
    let (a, b) =
        (pixels_of(&figure("A.png"), islc::plot::REASON), pixels_of(&figure("B.png"), islc::plot::REASON));
    assert_eq!(a, 0, "A is feasible: no reason is drawn");
    assert!(b > 100, "B's blocking region is outlined ({b} pixels)");
}

/// B can depart before A passes its entry or after A has gone; `depart within 5 s of earliest`
/// holds both runs. B is feasible, told the first run only (a window is one interval its
/// corridor holds), on the file's grid and on a coarser one, and never refused for `grid`.
#[test]
fn a_window_over_two_runs_of_departures_is_narrowed_to_the_first_not_refused_for_the_grid() {
    for grid in [None, Some("x=31,y=21")] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/explain/window_gap.isl");
        let mut map = SourceMap::new();
        let id = map.add("window_gap.isl", std::fs::read_to_string(&path).expect("fixture"), false);
        let (hir, diags) = check_source(&mut map, id, &FsLoader);
        let mut hir = hir.unwrap_or_else(|| panic!("checks: {diags:?}"));
        if let Some(g) = grid {
            islc::cli::grid::GridOverride::parse_counts(g).expect("counts").apply(&mut hir).expect("applies");
        }
        let opts = RunOptions {
            accuracy: Accuracy::High,
            cache: None,
            out: None,
            input: "window_gap.isl".into(),
            grid_overridden: grid.is_some(),
        };
        let report = verify(&hir, &opts, &Progress::new(ProgressMode::Quiet)).expect("runs").report;
        let b = report.vehicles.iter().find(|v| v.name == "B").expect("B");
        assert!(b.feasible, "{grid:?}: {:?}", b.reason);
        let [first, last] = b.departure.expect("a departure window");
        // Before A reaches B's entry (A needs more than 2 s to get there at 1 m/s), and not the
        // later run (after A's arrival, from 5.2 s).
        assert!(first == 0.0 && last < 3.0, "{grid:?}: departure {:?}", b.departure);
    }
}
