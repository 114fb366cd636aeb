//! `islc tlt FILE [--vehicle V] [--stage lowered|optimized] [--format text|json|dot]
//! [--pipeline NAME]`: print the Temporal Logic Tree before or after optimization.
//!
//! The tree goes to stdout; diagnostics (front end, lowering, and the W03xx lints of the stage
//! shown) go to stderr. Exit codes as for `check`: 0 no errors, 1 errors, 2 usage or I/O.

use super::{ColorChoice, EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use crate::check::{FsLoader, check_source};
use crate::diagnostic::{Diagnostics, render};
use crate::opt::{self, Analysis};
use crate::source::SourceMap;
use crate::source::read_source;
use crate::tlt::print;
use clap::ValueEnum;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct TltArgs {
    /// The `.isl` file
    pub file: PathBuf,
    /// Show only this vehicle
    #[arg(long)]
    pub vehicle: Option<String>,
    /// Which tree to show
    #[arg(long, value_enum, default_value = "optimized")]
    pub stage: Stage,
    /// Output format
    #[arg(long, value_enum, default_value = "text")]
    pub format: TltFormat,
    /// Optimizer pipeline for `--stage optimized` (`default` or `none`)
    #[arg(long, default_value = "default")]
    pub pipeline: String,
    /// Colour of diagnostics
    #[arg(long, value_enum, default_value = "auto")]
    pub color: ColorChoice,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Stage {
    /// straight out of lowering (negation normal form, no rewrites)
    Lowered,
    /// after the optimizer pipeline, with the runtime plan
    Optimized,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TltFormat {
    /// stable text, one line per node (and the plan for `optimized`)
    Text,
    /// one JSON document: {"stage", "pipeline", "tlt": {"vehicles", "nodes"}, "plan"}
    Json,
    /// Graphviz DOT
    Dot,
}

pub fn run(a: &TltArgs) -> i32 {
    let text = match read_source(&a.file) {
        Ok(t) => t,
        Err(msg) => {
            eprintln!("islc: error[E0701]: {msg}");
            return EXIT_USAGE;
        }
    };
    let color = a.color.enabled();
    let mut map = SourceMap::new();
    let id = map.add(a.file.display().to_string(), text, false);
    let (hir, mut diags) = check_source(&mut map, id, &FsLoader);
    let Some(hir) = hir else {
        eprint!("{}", render::human(&map, &diags.sorted(), color));
        return EXIT_ERRORS;
    };
    let analysis = match opt::analyze(&hir, &a.pipeline) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("islc: error: {e}");
            return EXIT_USAGE;
        }
    };
    diags.extend(stage_diagnostics(&analysis, a.stage).sorted());
    let errors = diags.has_errors();
    eprint!("{}", render::human(&map, &diags.sorted(), color));
    if errors {
        return EXIT_ERRORS;
    }
    match emit(&analysis, a.stage, a.format, a.vehicle.as_deref(), &a.pipeline, &map) {
        Ok(out) => {
            print!("{out}");
            EXIT_OK
        }
        Err(msg) => {
            eprintln!("islc: error: {msg}");
            EXIT_USAGE
        }
    }
}

/// Lowering errors plus the W03xx lints of the tree being shown (the lowered tree's lints
/// for `--stage lowered`, so its over-approximations are named).
pub fn stage_diagnostics(a: &Analysis, stage: Stage) -> Diagnostics {
    match stage {
        Stage::Optimized => a.diagnostics.clone(),
        Stage::Lowered => {
            let mut d = Diagnostics::new();
            d.extend(a.diagnostics.iter().filter(|d| d.is_error()).cloned());
            if !d.has_errors() {
                opt::lint_tree(&a.lowered, true, &mut d);
            }
            d
        }
    }
}

/// The printed tree (and plan) of one stage. `Err` names an unknown vehicle.
pub fn emit(
    a: &Analysis,
    stage: Stage,
    format: TltFormat,
    vehicle: Option<&str>,
    pipeline: &str,
    map: &SourceMap,
) -> Result<String, String> {
    let tlt = match stage {
        Stage::Lowered => &a.lowered,
        Stage::Optimized => &a.optimized,
    };
    let only = match vehicle {
        None => None,
        Some(name) => Some(tlt.vehicle_by_name(name).ok_or_else(|| {
            let names: Vec<&str> = tlt.vehicles.iter().map(|v| v.name.as_str()).collect();
            let close = crate::check::suggest(name, names.iter().copied());
            let hint =
                close.map_or_else(String::new, |c| format!("; {}", crate::check::error::did_you_mean(&c)));
            format!("no vehicle `{name}` (vehicles: {}){hint}", names.join(", "))
        })?),
    };
    let stage_name = match stage {
        Stage::Lowered => "lowered",
        Stage::Optimized => "optimized",
    };
    let pipeline = if stage == Stage::Lowered { "none" } else { pipeline };
    Ok(match format {
        TltFormat::Text => {
            let mut s = format!("stage {stage_name} (pipeline {pipeline})\n");
            s.push_str(&print::text(tlt, Some(map), only));
            if stage == Stage::Optimized {
                s.push('\n');
                s.push_str(&a.plan.text(vehicle));
            }
            s
        }
        TltFormat::Json => {
            let mut doc = serde_json::json!({
                "stage": stage_name,
                "pipeline": pipeline,
                "tlt": print::json(tlt, only),
            });
            if stage == Stage::Optimized {
                let mut plan = serde_json::to_value(&a.plan).unwrap_or_default();
                if let (Some(name), Some(vs)) =
                    (vehicle, plan.get_mut("vehicles").and_then(|v| v.as_array_mut()))
                {
                    vs.retain(|v| v["name"] == name);
                }
                doc["plan"] = plan;
            }
            let mut s = serde_json::to_string_pretty(&doc).unwrap_or_default();
            s.push('\n');
            s
        }
        TltFormat::Dot => print::dot(tlt, only),
    })
}
