//! `islc simulate DIR (--vehicle V | --joint) [--samples N] [--seed S] [--from feasible|infeasible]
//! [--controller satisfaction|corridor] [--substeps K] [--out FILE] [--format human|json] [--color auto|always|never]`.
//!
//! - `--vehicle V`: closed-loop simulation of a vehicle under the optimal controller of its
//!   satisfaction tube (see [`crate::sim`]), from initial states drawn in its entry set inside
//!   its departure window. Writes `{summary, trajectories}` as JSON to `FILE` [default:
//!   `DIR/<V>.trajectories.json`].
//! - `--joint`: `N` scenarios of all vehicles together at their scheduled departures, starts
//!   inside their corridors, pairwise separation checked against the clearance (see
//!   [`crate::sim::joint`]), each vehicle driven by its corridor tube's optimal controller
//!   (the default: lower vehicles avoid exactly the corridor, so that is the behaviour they were
//!   verified against) or, with `--controller satisfaction`, its satisfaction tube's. Writes `{summary, …, scenarios}` to `FILE` [default:
//!   `DIR/joint.trajectories.json`]. `--from` does not apply.
//!
//! Prints the summary. Exit codes: 0 every sampled trajectory (scenario) satisfies the
//! specification; 3 some does not, or nothing could be drawn; 1 errors; 2 usage.

use super::{ColorChoice, EXIT_ERRORS, EXIT_OK};
use crate::control::ValueTube;
use crate::control::results::{VehicleResults, load_vehicle, manifest_grid};
use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic, render};
use crate::hj::Grid;
use crate::model::GridSpec;
use crate::results::TubeKind;
use crate::results::guard::read_manifest;
use crate::sim::joint::{
    Controller, JointSettings, JointSummary, JointVehicle, Scenario, StartSet, draw_starts, run_scenario,
    summarize,
};
use crate::sim::lookahead::Lookahead;
use crate::sim::{
    Between, Danger, Origin, Rng, SimSettings, Spec, Summary, Trajectory, sample_initial, simulate,
};
use crate::source::SourceMap;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Some trajectory fails (as `islc verify`'s "infeasible").
pub const EXIT_UNSATISFIED: i32 = 3;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FromArg {
    /// entry states inside the satisfaction set
    Feasible,
    /// entry states outside it (their trajectories should be flagged)
    Infeasible,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerArg {
    /// the optimal controller of the satisfaction tube (as `--vehicle`)
    Satisfaction,
    /// the optimal controller of the corridor tube (towards the exit inside the arrival window)
    Corridor,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SimFormat {
    Human,
    Json,
}

/// Most initial states `--samples` accepts (each is a closed-loop simulation; the sampler tries
/// 20,000 candidates per state).
pub const MAX_SAMPLES: usize = 100_000;

fn parse_lookahead(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if n <= 200 => Ok(n),
        _ => Err("give a whole number from 0 to 200".to_string()),
    }
}

fn parse_samples(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=MAX_SAMPLES).contains(&n) => Ok(n),
        _ => Err(format!("give a whole number from 1 to {MAX_SAMPLES}")),
    }
}

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["vehicle", "joint"])))]
pub struct SimulateArgs {
    /// A results directory of `islc verify`
    pub dir: PathBuf,
    /// Simulate this vehicle alone
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Simulate all vehicles together and check their pairwise separation
    #[arg(long)]
    pub joint: bool,
    /// Number of initial states (joint: of scenarios), 1 to 100000
    #[arg(long, default_value_t = 100, value_parser = parse_samples)]
    pub samples: usize,
    /// Seed of the sampler
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Which initial states to draw (single vehicle only)
    #[arg(long, value_enum, default_value = "feasible", conflicts_with = "joint")]
    pub from: FromArg,
    /// Whose optimal controller drives each vehicle (joint only)
    #[arg(long, value_enum, default_value = "corridor", conflicts_with = "vehicle")]
    pub controller: ControllerArg,
    /// Falsify: the highest vehicles hold random admissible inputs inside their corridors' cells,
    /// the others drive their satisfaction tubes; every such pair must keep clearance +
    /// footprints (joint only)
    #[arg(long, requires = "joint")]
    pub adversarial: bool,
    /// RK4 steps per output sample; one RK4 step is one control period (the input is held
    /// over it)
    #[arg(long, default_value_t = 20)]
    pub substeps: usize,
    /// Control periods the controller looks ahead before it picks the input to hold (0: the
    /// tube's bang-bang input, without lookahead)
    #[arg(long, default_value_t = Lookahead::default().steps, value_parser = parse_lookahead)]
    pub lookahead: usize,
    /// Control periods over which each candidate input, held, must keep the vehicle's rules
    #[arg(long, default_value_t = Lookahead::default().safety, value_parser = parse_lookahead)]
    pub safety_horizon: usize,
    /// Trajectory file [default: DIR/<vehicle>.trajectories.json, DIR/joint.trajectories.json]
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "human")]
    pub format: SimFormat,
    #[arg(long, value_enum, default_value = "auto")]
    pub color: ColorChoice,
}

#[derive(serde::Serialize)]
struct File<'a> {
    summary: &'a Summary,
    state_names: Vec<&'a str>,
    input_names: Vec<&'a str>,
    trajectories: &'a [Trajectory],
}

pub fn run(a: &SimulateArgs) -> i32 {
    let color = a.color.enabled();
    let fail = |d: Box<Diagnostic>| {
        eprint!("{}", render::human(&SourceMap::new(), &[*d], color));
        EXIT_ERRORS
    };
    let result = match &a.vehicle {
        Some(v) if !a.joint => run_vehicle(a, v),
        _ => run_joint(a),
    };
    result.unwrap_or_else(fail)
}

/// The danger x–y tube of `vehicle`, when the results hold one.
pub(crate) fn load_danger(
    res: &VehicleResults,
    dir: &Path,
    vehicle: &str,
) -> Result<Option<Danger>, Box<Diagnostic>> {
    let Some(e) = res.manifest.tube(vehicle, TubeKind::Danger) else { return Ok(None) };
    let values = res.manifest.load_tube(dir, e).map_err(|e| Box::new(e.into_diagnostic()))?;
    let pos = res.manifest.position_axes;
    let axes = vec![res.manifest.axes[pos[0]].grid_axis(), res.manifest.axes[pos[1]].grid_axis()];
    let grid = Grid::new(&GridSpec { axes }).map_err(|e| {
        Box::new(
            Diagnostic::error(Code::E0503, "cannot read the results directory")
                .with_note(format!("the position grid is invalid: {e}")),
        )
    })?;
    Ok(Some(Danger {
        grid,
        values,
        times: res.manifest.times.clone(),
        position: pos,
        between: Between::Held,
    }))
}

/// The departure window of `vehicle` in the report (the whole horizon when it has none).
fn departure_of(res: &VehicleResults, vehicle: &str) -> [f64; 2] {
    let horizon = res.tube.times[res.tube.times.len() - 1];
    res.report
        .vehicles
        .iter()
        .find(|r| r.name == vehicle)
        .and_then(|r| r.departure)
        .unwrap_or([res.tube.times[0], horizon])
}

fn output_step(tube: &crate::control::ValueTube) -> f64 {
    let n = tube.times.len();
    if n > 1 { (tube.times[n - 1] - tube.times[0]) / (n - 1) as f64 } else { 0.0 }
}

fn write_json(out: &Path, value: &impl serde::Serialize) -> Result<(), Box<Diagnostic>> {
    let text = serde_json::to_string(value)
        .map_err(|e| Box::new(Diagnostic::internal(format!("cannot serialize trajectories: {e}"))))?;
    std::fs::write(out, text).map_err(|e| {
        Box::new(
            Diagnostic::error(Code::E0502, "cannot write the results directory")
                .with_note(format!("cannot write `{}`: {e}", out.display()))
                .with_help("choose another file with `--out FILE`"),
        )
    })
}

fn print_pretty(value: &impl serde::Serialize) -> Result<(), Box<Diagnostic>> {
    let j = serde_json::to_string_pretty(value)
        .map_err(|e| Box::new(Diagnostic::internal(format!("cannot serialize the summary: {e}"))))?;
    println!("{j}");
    Ok(())
}

fn sim_settings(a: &SimulateArgs) -> SimSettings {
    SimSettings {
        substeps: a.substeps.max(1),
        lookahead: Lookahead { steps: a.lookahead, safety: a.safety_horizon, ..Lookahead::default() },
        ..SimSettings::default()
    }
}

fn run_vehicle(a: &SimulateArgs, vehicle: &str) -> Result<i32, Box<Diagnostic>> {
    let res = load_vehicle(&a.dir, vehicle, TubeKind::Satisfaction)?;
    let spec = Spec::of(&res.hir, res.vehicle)?;
    let v = &res.hir.vehicles[res.vehicle];
    let entry = res.hir.sets[v.entry.0 as usize].expr.clone();
    let departure = departure_of(&res, vehicle);
    let danger = load_danger(&res, &a.dir, vehicle)?;
    let origin = match a.from {
        FromArg::Feasible => Origin::Feasible,
        FromArg::Infeasible => Origin::Infeasible,
    };
    let mut rng = Rng::new(a.seed);
    let starts =
        sample_initial(&res.tube, &entry, departure, origin, a.samples, &mut rng, a.samples.max(1) * 20_000);
    let settings = sim_settings(a);
    let trajectories: Vec<Trajectory> = starts
        .par_iter()
        .map(|(t0, z0)| simulate(&res.model, &res.tube, &spec, danger.as_ref(), *t0, z0, settings))
        .collect();
    let satisfied = trajectories.iter().filter(|t| t.satisfied).count();
    let summary = Summary {
        vehicle: vehicle.to_string(),
        origin,
        requested: a.samples,
        sampled: trajectories.len(),
        satisfied,
        share: (!trajectories.is_empty()).then(|| satisfied as f64 / trajectories.len() as f64),
        worst_margin: trajectories.iter().map(|t| t.margin).reduce(f64::min),
        dt: output_step(&res.tube) / settings.substeps as f64,
        seed: a.seed,
    };
    let out = a.out.clone().unwrap_or_else(|| a.dir.join(format!("{vehicle}.trajectories.json")));
    let file = File {
        summary: &summary,
        state_names: res.model.states.iter().map(|s| s.name.as_str()).collect(),
        input_names: res.model.inputs.iter().map(|s| s.name.as_str()).collect(),
        trajectories: &trajectories,
    };
    write_json(&out, &file)?;
    match a.format {
        SimFormat::Json => print_pretty(&summary)?,
        SimFormat::Human => {
            let what = match origin {
                Origin::Feasible => "feasible",
                Origin::Infeasible => "infeasible",
            };
            println!(
                "{vehicle}: {} {what} entry states sampled (of {} requested), departures in [{}, {}] s, dt = {:.4} s",
                summary.sampled, summary.requested, departure[0], departure[1], summary.dt
            );
            match (summary.share, summary.worst_margin) {
                (Some(s), Some(m)) => {
                    println!("{satisfied} satisfy the specification ({:.1}%), worst margin {m:.4}", 100.0 * s)
                }
                _ => println!("no initial state could be drawn"),
            }
            for t in trajectories.iter().filter(|t| !t.satisfied).take(5) {
                println!(
                    "  fails from t0 = {} s, z0 = {:?} (V = {:.4}): {}",
                    t.t0,
                    t.z0,
                    t.value0,
                    t.failure.as_deref().unwrap_or("?")
                );
            }
            println!("trajectories in {}", out.display());
        }
    }
    Ok(if summary.sampled > 0 && satisfied == summary.sampled { EXIT_OK } else { EXIT_UNSATISFIED })
}

/// The joint trajectory file.
#[derive(serde::Serialize)]
struct JointFile<'a> {
    summary: &'a JointSummary,
    /// Vehicles in priority order (the order of every scenario's `vehicles`).
    vehicles: Vec<&'a str>,
    state_names: Vec<&'a str>,
    input_names: Vec<&'a str>,
    /// Indices of the `(x, y)` components in `z`.
    position_axes: [usize; 2],
    scenarios: &'a [Scenario],
}

/// Every admitted vehicle of the results directory, in priority order, with what the joint simulation
/// needs; and the clearance.
fn load_joint(dir: &Path) -> Result<(Vec<JointVehicle>, f64), Box<Diagnostic>> {
    let manifest = read_manifest(dir).map_err(|e| Box::new(e.into_diagnostic()))?;
    // A vehicle that is not admitted never enters the scene (the manager refuses it, lower
    // vehicles are verified without it): the joint simulation leaves it out. Results without a
    // report keep every vehicle.
    let admitted: Vec<String> = match crate::results::guard::read_report(dir).ok() {
        Some(r) => manifest
            .vehicles
            .iter()
            .filter(|n| r.vehicles.iter().find(|v| &v.name == *n).is_none_or(|v| v.admitted))
            .cloned()
            .collect(),
        None => manifest.vehicles.clone(),
    };
    let left_out: Vec<&String> = manifest.vehicles.iter().filter(|n| !admitted.contains(n)).collect();
    if !left_out.is_empty() {
        let names: Vec<String> = left_out.iter().map(|n| format!("`{n}`")).collect();
        eprintln!("note: {} not admitted (infeasible): left out of the joint simulation", names.join(", "));
    }
    let mut out = Vec::new();
    let mut clearance = 0.0;
    for name in &admitted {
        let res = load_vehicle(dir, name, TubeKind::Satisfaction)?;
        clearance = res.hir.clearance;
        let spec = Spec::of(&res.hir, res.vehicle)?;
        let hv = &res.hir.vehicles[res.vehicle];
        let entry = res.hir.sets[hv.entry.0 as usize].expr.clone();
        let danger = load_danger(&res, dir, name)?;
        let Some(e) = res.manifest.tube(name, TubeKind::Corridor) else {
            return Err(Box::new(
                Diagnostic::error(
                    Code::E0607,
                    format!("no corridor tube of `{name}` in `{}`", dir.display()),
                )
                .with_note("the joint simulation starts every vehicle inside its corridor")
                .with_help("run `islc verify` again to write every vehicle's corridor"),
            ));
        };
        let values = res.manifest.load_tube(dir, e).map_err(|e| Box::new(e.into_diagnostic()))?;
        if values.ndim() != res.manifest.axes.len() + 1 {
            return Err(Box::new(
                Diagnostic::error(
                    Code::E0607,
                    format!("the corridor tube of `{name}` is not over the full grid"),
                )
                .with_help("run `islc verify` again to refresh the results"),
            ));
        }
        let corridor = ValueTube::new(manifest_grid(&res.manifest)?, values, res.manifest.times.clone())
            .map_err(|e| Box::new(e.into_diagnostic()))?;
        let report = res.report.vehicles.iter().find(|r| &r.name == name);
        out.push(JointVehicle {
            name: name.clone(),
            departure: departure_of(&res, name),
            arrival: report.and_then(|r| r.arrival),
            position: res.manifest.position_axes,
            model: res.model,
            satisfaction: res.tube,
            corridor,
            spec,
            danger,
            entry,
            footprint: hv.footprint,
            cells_xy: match res.manifest.tube(name, TubeKind::CorridorCells) {
                Some(e) => Some(
                    res.manifest
                        .load_tube(dir, e)
                        .map_err(|e| Box::new(e.into_diagnostic()))?
                        .into_dimensionality::<ndarray::Ix3>()
                        .map_err(|_| {
                            Box::new(Diagnostic::error(
                                Code::E0503,
                                format!("the corridor cells of `{name}` are not an x–y tube"),
                            ))
                        })?,
                ),
                None => None,
            },
            slack: None,
            margins: None,
        });
    }
    // The slack of each vehicle: the least grid + sampling + numerics margins of the vehicles
    // below it.
    let report = read_report_margins(dir, &admitted);
    for i in 0..out.len() {
        out[i].slack = crate::sim::joint::slack_below(&report[i + 1..]);
        out[i].margins = report[i];
    }
    Ok((out, clearance))
}

/// Per vehicle (in `names`' order): the margins its report gives.
fn read_report_margins(dir: &Path, names: &[String]) -> Vec<Option<crate::results::Margins>> {
    let report = crate::results::guard::read_report(dir).ok();
    names
        .iter()
        .map(|n| {
            report.as_ref().and_then(|r| r.vehicles.iter().find(|v| &v.name == n)).and_then(|v| v.margins)
        })
        .collect()
}

/// Seconds without float noise (`8.200000000000001` → `8.2`).
fn secs(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

fn fmt_opt(x: Option<f64>, digits: usize) -> String {
    x.map_or_else(|| "none".to_string(), |x| format!("{x:.digits$}"))
}

fn run_joint(a: &SimulateArgs) -> Result<i32, Box<Diagnostic>> {
    let (vehicles, clearance) = load_joint(&a.dir)?;
    let controller = match a.controller {
        ControllerArg::Satisfaction => Controller::Satisfaction,
        ControllerArg::Corridor => Controller::Corridor,
    };
    let mut rng = Rng::new(a.seed);
    let starts = draw_starts(&vehicles, a.samples, &mut rng, a.samples.max(1) * 20_000);
    let n = starts.iter().map(|s| s.1.len()).min().unwrap_or(0);
    let settings = sim_settings(a);
    let sets: Vec<StartSet> = starts.iter().map(|s| s.0).collect();
    if a.adversarial {
        return run_adversarial(a, &vehicles, clearance, &starts, n, settings);
    }
    let js = JointSettings { clearance, controller, sim: settings };
    let scenarios: Vec<Scenario> = (0..n)
        .into_par_iter()
        .map(|k| {
            let s: Vec<(f64, Vec<f64>)> = starts.iter().map(|v| v.1[k].clone()).collect();
            run_scenario(&vehicles, &sets, &s, k, js)
        })
        .collect();
    let dt = vehicles.first().map_or(0.0, |v| output_step(&v.satisfaction)) / settings.substeps as f64;
    let summary = summarize(
        &vehicles,
        &scenarios,
        a.samples,
        &starts.iter().map(|s| (s.0, s.1.len())).collect::<Vec<_>>(),
        js,
        dt,
        a.seed,
    );
    let out = a.out.clone().unwrap_or_else(|| a.dir.join("joint.trajectories.json"));
    let first = vehicles.first();
    let file = JointFile {
        summary: &summary,
        vehicles: vehicles.iter().map(|v| v.name.as_str()).collect(),
        state_names: first.map_or(vec![], |v| v.model.states.iter().map(|s| s.name.as_str()).collect()),
        input_names: first.map_or(vec![], |v| v.model.inputs.iter().map(|s| s.name.as_str()).collect()),
        position_axes: first.map_or([0, 1], |v| v.position),
        scenarios: &scenarios,
    };
    write_json(&out, &file)?;
    match a.format {
        SimFormat::Json => print_pretty(&summary)?,
        SimFormat::Human => print_joint(&vehicles, &summary, &out),
    }
    Ok(if summary.sampled > 0 && summary.passed == summary.sampled { EXIT_OK } else { EXIT_UNSATISFIED })
}

/// `--joint --adversarial`: see [`crate::sim::adversarial`]. Scenario `k` draws its inputs
/// from its own generator (seeded by the seed and `k`), so a violation replays alone.
fn run_adversarial(
    a: &SimulateArgs,
    vehicles: &[JointVehicle],
    clearance: f64,
    starts: &[(StartSet, crate::sim::joint::Starts)],
    n: usize,
    settings: SimSettings,
) -> Result<i32, Box<Diagnostic>> {
    use crate::sim::adversarial::{Marks, run_adversarial, summarize};
    if vehicles.len() < 2 {
        println!("adversarial: one vehicle, no pair to check");
        return Ok(EXIT_OK);
    }
    let marks: Vec<Marks> = vehicles
        .iter()
        .map(|v| match &v.cells_xy {
            Some(c) => Marks::from_xy(c, &v.corridor, v.position),
            None => Marks::of(&v.corridor, v.position),
        })
        .collect();
    let sets: Vec<StartSet> = starts.iter().map(|s| s.0).collect();
    let scenarios: Vec<_> = (0..n)
        .map(|k| {
            let s: Vec<(f64, Vec<f64>)> = starts.iter().map(|v| v.1[k].clone()).collect();
            let mut rng = Rng::new(a.seed ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let js = JointSettings { clearance, controller: Controller::Satisfaction, sim: settings };
            run_adversarial(vehicles, &marks, &sets, &s, k, js, &mut rng)
        })
        .collect();
    let summary = summarize(vehicles, &scenarios, clearance, a.seed);
    let out = a.out.clone().unwrap_or_else(|| a.dir.join("joint.adversarial.json"));
    write_json(&out, &serde_json::json!({ "summary": &summary, "scenarios": &scenarios }))?;
    match a.format {
        SimFormat::Json => print_pretty(&summary)?,
        SimFormat::Human => {
            println!(
                "adversarial: {} scenarios (of {} requested), seed {}, clearance {} m (+ footprints)",
                summary.scenarios, a.samples, a.seed, clearance
            );
            match (&summary.min_distance, &summary.min_pair) {
                (Some(d), Some((h, l, k))) => println!("  minimum distance {d:.4} m ({h}–{l}, scenario {k})"),
                _ => println!("  no adversary and lower vehicle were ever in the scene together"),
            }
            println!("  scenarios with a trapped adversary (track ends early): {}", summary.trapped);
            println!(
                "  scenarios the rescue kept going (no input stayed inside; out of the cells by ≤ {:.4} m, the front-error term allows): {}",
                summary.rescue_excursion, summary.rescued
            );
            println!(
                "  of which needed the grace (every input ends a little above the zero level of its satisfaction tube or a rule): {}",
                summary.graced
            );
            println!(
                "  of which went on beyond its satisfaction tube (inside its rules and its reservation): {}",
                summary.beyond
            );
            println!("  of which drove off the grid at the end (left the scene): {}", summary.off_grid);
            println!("  violations: {}", summary.violations.len());
            for v in summary.violations.iter().take(20) {
                println!(
                    "    scenario {} (seed {}): {}–{} {:.4} m < {:.4} m at t = {:.3} s",
                    v.scenario, v.seed, v.higher, v.lower, v.distance, v.required, v.at
                );
            }
            println!("adversarial results in {}", out.display());
        }
    }
    Ok(if summary.scenarios > 0 && summary.violations.is_empty() { EXIT_OK } else { EXIT_UNSATISFIED })
}

fn print_joint(vehicles: &[JointVehicle], s: &JointSummary, out: &Path) {
    let names: Vec<&str> = vehicles.iter().map(|v| v.name.as_str()).collect();
    println!(
        "joint: {} scenarios of {} (of {} requested), {} controllers, clearance {} m, dt = {:.4} s",
        s.sampled,
        names.join(", "),
        s.requested,
        match s.controller {
            Controller::Satisfaction => "satisfaction-tube",
            Controller::Corridor => "corridor-tube",
        },
        s.clearance,
        s.dt
    );
    let Some(share) = s.share else {
        let short: Vec<String> = s
            .vehicles
            .iter()
            .filter(|v| v.starts < s.requested)
            .map(|v| format!("{} ({})", v.vehicle, v.starts))
            .collect();
        println!("no scenario could be drawn: too few starts for {}", short.join(", "));
        println!("trajectories in {}", out.display());
        return;
    };
    println!(
        "{} pass ({:.1}%): every vehicle satisfies its specification and every pair stays ≥ {} m apart",
        s.passed,
        100.0 * share,
        s.clearance
    );
    println!(
        "min pairwise distance {} m, worst specification margin {}",
        fmt_opt(s.min_distance, 4),
        fmt_opt(s.worst_margin, 4)
    );
    for p in &s.pairs {
        match (p.min_distance, p.scenario, p.at) {
            (Some(d), Some(k), Some(t)) => println!(
                "  {}–{}: min {d:.4} m (scenario {k}, t = {t:.2} s), together in {} scenarios, {} below the clearance",
                p.a, p.b, p.together, p.violations
            ),
            _ => println!("  {}–{}: never in the scene together", p.a, p.b),
        }
    }
    for (v, vs) in vehicles.iter().zip(&s.vehicles) {
        if vs.start_set == StartSet::Satisfaction {
            println!(
                "  {}: its corridor is empty in its departure window; it starts in its satisfaction set",
                vs.vehicle
            );
        }
        let arrival = match (v.arrival, vs.in_arrival_window) {
            (Some([lo, hi]), Some(k)) => {
                format!(", {k} reach the exit inside the arrival window [{}, {}] s", secs(lo), secs(hi))
            }
            _ => String::new(),
        };
        println!(
            "  {}: {}/{} satisfy (worst margin {}), {} stay in the corridor until the exit (worst corridor margin {}){arrival}",
            vs.vehicle,
            vs.satisfied,
            s.sampled,
            fmt_opt(vs.worst_margin, 4),
            vs.in_corridor,
            fmt_opt(vs.worst_corridor_margin, 4),
        );
        if let Some(kept) = vs.kept_reservation {
            let worst = match (vs.worst_excursion, vs.worst_excursion_scenario) {
                (Some(e), Some(k)) => format!("{e:.4} m (scenario {k})"),
                _ => "none".into(),
            };
            let late = if vs.after_reservation > 0 {
                format!(", {} still on the road when its cells end", vs.after_reservation)
            } else {
                String::new()
            };
            match vs.slack {
                Some(slack) => println!(
                    "    reservation: {kept}/{} keep it (within its slack of {slack:.4} m of its corridor cells), worst excursion {worst}{late}",
                    s.sampled
                ),
                None => println!(
                    "    reservation: worst excursion from its corridor cells {worst}{late} (no vehicle below it relies on them)"
                ),
            }
        }
        for f in vs.failures.iter().take(5) {
            println!("    scenario {}: {}", f.scenario, f.reason);
        }
        if vs.failures.len() > 5 {
            println!("    … {} more", vs.failures.len() - 5);
        }
    }
    println!("trajectories in {}", out.display());
}
