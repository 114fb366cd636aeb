//! `islc simulate DIR --vehicle V [--samples N] [--seed S] [--from feasible|infeasible]
//! [--out FILE] [--format human|json] [--color auto|always|never]`: closed-loop simulation of
//! a vehicle under the optimal controller of its satisfaction tube (see [`crate::sim`]),
//! from initial states drawn in its entry set inside its departure window.
//!
//! Writes `{summary, trajectories}` as JSON to `FILE` [default: `DIR/<V>.trajectories.json`]
//! and prints the summary. Exit codes: 0 every sampled trajectory satisfies the specification;
//! 3 some does not, or no initial state could be drawn; 1 errors; 2 usage.

use super::{ColorChoice, EXIT_ERRORS, EXIT_OK};
use crate::control::results::load_vehicle;
use crate::diagnostic::{Code, Diagnostic, render};
use crate::hj::Grid;
use crate::model::GridSpec;
use crate::sim::{Danger, Origin, Rng, SimSettings, Spec, Summary, Trajectory, sample_initial, simulate};
use crate::source::SourceMap;
use crate::verify::output::TubeKind;
use std::path::PathBuf;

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
pub enum SimFormat {
    Human,
    Json,
}

#[derive(clap::Args, Debug)]
pub struct SimulateArgs {
    /// A results directory of `islc verify`
    pub dir: PathBuf,
    #[arg(long)]
    pub vehicle: String,
    /// Number of initial states
    #[arg(long, default_value_t = 100)]
    pub samples: usize,
    /// Seed of the sampler
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Which initial states to draw
    #[arg(long, value_enum, default_value = "feasible")]
    pub from: FromArg,
    /// RK4 steps per output sample
    #[arg(long, default_value_t = 20)]
    pub substeps: usize,
    /// Trajectory file [default: DIR/<vehicle>.trajectories.json]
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
    let res = match load_vehicle(&a.dir, &a.vehicle, TubeKind::Satisfaction) {
        Ok(r) => r,
        Err(d) => return fail(d),
    };
    let spec = match Spec::of(&res.hir, res.vehicle) {
        Ok(s) => s,
        Err(d) => return fail(d),
    };
    let v = &res.hir.vehicles[res.vehicle];
    let entry = res.hir.sets[v.entry.0 as usize].expr.clone();
    let horizon = res.tube.times[res.tube.times.len() - 1];
    let departure = res
        .report
        .vehicles
        .iter()
        .find(|r| r.name == a.vehicle)
        .and_then(|r| r.departure)
        .unwrap_or([res.tube.times[0], horizon]);
    let danger = match res.manifest.tube(&a.vehicle, TubeKind::Danger) {
        None => None,
        Some(e) => {
            let values = match res.manifest.load_tube(&a.dir, e) {
                Ok(v) => v,
                Err(e) => return fail(Box::new(crate::diagnostic::IntoDiagnostic::into_diagnostic(e))),
            };
            let pos = res.manifest.position_axes;
            let axes = vec![res.manifest.axes[pos[0]].grid_axis(), res.manifest.axes[pos[1]].grid_axis()];
            let grid = match Grid::new(&GridSpec { axes }) {
                Ok(g) => g,
                Err(e) => {
                    return fail(Box::new(
                        Diagnostic::error(Code::E0503, "cannot read the results directory")
                            .with_note(format!("the position grid is invalid: {e}")),
                    ));
                }
            };
            Some(Danger { grid, values, times: res.manifest.times.clone(), position: pos })
        }
    };
    let origin = match a.from {
        FromArg::Feasible => Origin::Feasible,
        FromArg::Infeasible => Origin::Infeasible,
    };
    let mut rng = Rng::new(a.seed);
    let starts =
        sample_initial(&res.tube, &entry, departure, origin, a.samples, &mut rng, a.samples.max(1) * 20_000);
    let settings = SimSettings { substeps: a.substeps.max(1), ..SimSettings::default() };
    let trajectories: Vec<Trajectory> = starts
        .iter()
        .map(|(t0, z0)| simulate(&res.model, &res.tube, &spec, danger.as_ref(), *t0, z0, settings))
        .collect();
    let satisfied = trajectories.iter().filter(|t| t.satisfied).count();
    let n = res.tube.times.len();
    let step = if n > 1 { (horizon - res.tube.times[0]) / (n - 1) as f64 } else { 0.0 };
    let summary = Summary {
        vehicle: a.vehicle.clone(),
        origin,
        requested: a.samples,
        sampled: trajectories.len(),
        satisfied,
        share: (!trajectories.is_empty()).then(|| satisfied as f64 / trajectories.len() as f64),
        worst_margin: trajectories.iter().map(|t| t.margin).reduce(f64::min),
        dt: step / settings.substeps as f64,
        seed: a.seed,
    };
    let out = a.out.clone().unwrap_or_else(|| a.dir.join(format!("{}.trajectories.json", a.vehicle)));
    let file = File {
        summary: &summary,
        state_names: res.model.states.iter().map(|s| s.name.as_str()).collect(),
        input_names: res.model.inputs.iter().map(|s| s.name.as_str()).collect(),
        trajectories: &trajectories,
    };
    let text = match serde_json::to_string(&file) {
        Ok(t) => t,
        Err(e) => return fail(Box::new(Diagnostic::internal(format!("cannot serialize trajectories: {e}")))),
    };
    if let Err(e) = std::fs::write(&out, text) {
        return fail(Box::new(
            Diagnostic::error(Code::E0502, "cannot write the results directory")
                .with_note(format!("cannot write `{}`: {e}", out.display()))
                .with_help("choose another file with `--out FILE`"),
        ));
    }
    match a.format {
        SimFormat::Json => match serde_json::to_string_pretty(&summary) {
            Ok(j) => println!("{j}"),
            Err(e) => {
                return fail(Box::new(Diagnostic::internal(format!("cannot serialize the summary: {e}"))));
            }
        },
        SimFormat::Human => {
            let what = match origin {
                Origin::Feasible => "feasible",
                Origin::Infeasible => "infeasible",
            };
            println!(
                "{}: {} {what} entry states sampled (of {} requested), departures in [{}, {}] s, dt = {:.4} s",
                a.vehicle, summary.sampled, summary.requested, departure[0], departure[1], summary.dt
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
    if summary.sampled > 0 && satisfied == summary.sampled { EXIT_OK } else { EXIT_UNSATISFIED }
}
