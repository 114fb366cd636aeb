//! `islc import commonroad FILE.xml [--intersection ID ...] [--out FILE.isl | --out-dir DIR]`
//!
//! Reads a CommonRoad scenario ([`crate::import::commonroad`]) and writes one formatted,
//! checked `.isl` file per intersection: to `--out` (one intersection), into `--out-dir` as
//! `<benchmark id>_<intersection id>.isl`, or, for one intersection and neither flag, to
//! stdout. Diagnostics go to stderr, labelled in the XML. Exit 0 written (warnings included),
//! 1 errors in the scenario (or an output that does not check), 2 usage or I/O.

use super::{ColorChoice, EXIT_ERRORS, EXIT_OK, EXIT_USAGE};
use crate::diagnostic::{Code, Diagnostic, render};
use crate::import::commonroad::{self, Options};
use crate::source::{SourceMap, read_source};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    #[command(subcommand)]
    pub format: ImportFormat,
}

#[derive(clap::Subcommand, Debug)]
pub enum ImportFormat {
    /// A CommonRoad scenario (XML, format 2018b or 2020a): one `.isl` file per intersection.
    Commonroad(CommonroadArgs),
}

#[derive(clap::Args, Debug)]
pub struct CommonroadArgs {
    /// The scenario file (`.xml`)
    pub file: PathBuf,
    /// Import only these intersections (their `<intersection id>`); default all
    #[arg(long = "intersection", value_name = "ID")]
    pub intersections: Vec<u64>,
    /// Write the one imported intersection to this file
    #[arg(long, conflicts_with = "out_dir")]
    pub out: Option<PathBuf>,
    /// Write one file per intersection into this directory (created if missing)
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// CommonRoad vehicle type whose parameters the vehicles get (1 Ford Escort, 2 BMW 320i,
    /// 3 VW Vanagon)
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=3))]
    pub vehicle_type: u8,
    /// Metres of each incoming and outgoing lanelet kept around the junction
    #[arg(long, default_value_t = 15.0)]
    pub approach: f64,
    /// Horizon in seconds (default: from the routes' lengths and the speed bound)
    #[arg(long)]
    pub horizon: Option<f64>,
    /// Print the scenario as read (lanelets, signs, lights, intersections, planning problems,
    /// obstacles) as JSON on stdout and write no `.isl` file
    #[arg(long, conflicts_with_all = ["out", "out_dir"])]
    pub dump_json: bool,
    /// Colour of diagnostics
    #[arg(long, value_enum, default_value = "auto")]
    pub color: ColorChoice,
}

pub fn run(a: &ImportArgs) -> i32 {
    match &a.format {
        ImportFormat::Commonroad(c) => run_commonroad(c),
    }
}

/// One imported intersection: its formatted text and the diagnostics of checking it.
pub struct Imported {
    pub intersection: u64,
    pub text: String,
    pub emitted: commonroad::Emitted,
}

/// Emit, format and check intersection `id`. `Err` holds E0905/E0906 diagnostics.
pub fn import_one(
    sc: &commonroad::Scenario,
    id: u64,
    opts: &Options,
) -> Result<Imported, Vec<(SourceMap, Diagnostic)>> {
    let emitted = commonroad::emit(sc, id, opts).map_err(|d| vec![(SourceMap::new(), *d)])?;
    let name = format!("<import {}:{id}>", sc.benchmark_id);
    let text = match crate::fmt::format_text(&name, &emitted.text, &crate::fmt::Options::default()) {
        Ok(t) => t,
        Err((map, ds)) => {
            return Err(ds
                .into_iter()
                .map(|d| {
                    (
                        map.clone(),
                        Diagnostic {
                            code: Code::E0906,
                            message: format!("imported file: {}", d.message),
                            ..d
                        },
                    )
                })
                .collect());
        }
    };
    let (map, diags) = crate::driver::check_text(&name, text.clone());
    let errors: Vec<Diagnostic> = diags.into_iter().filter(Diagnostic::is_error).collect();
    if !errors.is_empty() {
        return Err(errors
            .into_iter()
            .map(|d| {
                let msg = format!("imported file: {}", d.message);
                (map.clone(), Diagnostic { code: Code::E0906, message: msg, ..d })
            })
            .collect());
    }
    Ok(Imported { intersection: id, text, emitted })
}

fn run_commonroad(a: &CommonroadArgs) -> i32 {
    let color = a.color.enabled();
    let text = match read_source(&a.file) {
        Ok(t) => t,
        Err(msg) => {
            eprintln!("islc: error[E0701]: {msg}");
            return EXIT_USAGE;
        }
    };
    if !(a.approach.is_finite() && a.approach > 0.0) {
        eprintln!("islc: error: --approach must be a positive number of metres");
        return EXIT_USAGE;
    }
    if a.horizon.is_some_and(|h| !(h.is_finite() && h > 0.0 && h <= 3600.0)) {
        eprintln!("islc: error: --horizon must be a positive number of seconds (at most 3600)");
        return EXIT_USAGE;
    }
    let mut xml_map = SourceMap::new();
    let src = xml_map.add(a.file.display().to_string(), text.clone(), false);
    let sc = match commonroad::parse(&text, src) {
        Ok(sc) => sc,
        Err(ds) => {
            let (shown, omitted) = render::cap(&ds);
            eprint!("{}", render::human(&xml_map, shown, color));
            if omitted > 0 {
                eprintln!("note: {}", render::omitted_note(&a.file.display().to_string(), omitted));
            }
            return EXIT_ERRORS;
        }
    };
    if a.dump_json {
        return match serde_json::to_string(&sc) {
            Ok(j) => {
                println!("{j}");
                EXIT_OK
            }
            Err(e) => {
                eprintln!("islc: error: {e}");
                EXIT_ERRORS
            }
        };
    }
    let ids: Vec<u64> = if a.intersections.is_empty() {
        sc.intersections.iter().map(|i| i.id).collect()
    } else {
        a.intersections.clone()
    };
    if ids.is_empty() {
        let d =
            Diagnostic::error(Code::E0905, "the scenario has no intersection to import").with_note(format!(
                "format {}: `<intersection>` elements exist from CommonRoad 2020a on",
                sc.version.as_str()
            ));
        eprint!("{}", render::human(&xml_map, &[d], color));
        return EXIT_ERRORS;
    }
    if a.out_dir.is_none() && ids.len() > 1 {
        eprintln!(
            "islc: error: the scenario has {} intersections ({}); pick one with --intersection or write them all with --out-dir",
            ids.len(),
            ids.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
        );
        return EXIT_USAGE;
    }
    let opts = Options {
        vehicle_type: a.vehicle_type,
        approach: a.approach,
        horizon: a.horizon,
        ..Options::default()
    };
    if let Some(dir) = &a.out_dir
        && let Err(e) = std::fs::create_dir_all(dir)
    {
        eprintln!("islc: error: cannot create `{}`: {e}", dir.display());
        return EXIT_USAGE;
    }
    let mut code = EXIT_OK;
    for id in ids {
        let imported = match import_one(&sc, id, &opts) {
            Ok(i) => i,
            Err(ds) => {
                for (map, d) in ds {
                    let map = if d.primary.as_ref().is_some_and(|l| l.span.source == src) && map.is_empty() {
                        &xml_map
                    } else {
                        &map
                    };
                    eprint!("{}", render::human(map, std::slice::from_ref(&d), color));
                }
                code = EXIT_ERRORS;
                continue;
            }
        };
        let e = &imported.emitted;
        eprint!("{}", render::human(&xml_map, &e.warnings, color));
        let target = match (&a.out, &a.out_dir) {
            (Some(p), _) => Some(p.clone()),
            (None, Some(d)) => Some(d.join(format!("{}_{id}.isl", sanitize(&sc.benchmark_id)))),
            (None, None) => None,
        };
        let [nx, ny, nt, nd, nv] = e.grid;
        let summary = format!(
            "intersection {id}: {} routes, grid {nx} x {ny} x {nt} x {nd} x {nv}, {} samples, about {:.1} GiB of tubes, {} warnings",
            e.routes.len(),
            e.samples,
            e.memory / 1024f64.powi(3),
            e.warnings.len()
        );
        match target {
            Some(p) => {
                if let Err(err) = std::fs::write(&p, &imported.text) {
                    eprintln!("islc: error: cannot write `{}`: {err}", p.display());
                    return EXIT_USAGE;
                }
                eprintln!("{summary}: wrote {}", p.display());
            }
            None => {
                print!("{}", imported.text);
                eprintln!("{summary}");
            }
        }
    }
    code
}

/// A benchmark id as a file name: letters, digits, `-`, `_` and `.` kept, the rest `_`.
fn sanitize(s: &str) -> String {
    let t: String =
        s.chars().map(|c| if c.is_ascii_alphanumeric() || "-_.".contains(c) { c } else { '_' }).collect();
    if t.is_empty() || t.starts_with('.') { format!("scenario{t}") } else { t }
}
