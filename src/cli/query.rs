//! `islc query DIR --vehicle V --time T --state x=…,y=…[,…] [--gamma G] [--format human|json]
//! [--color auto|always|never]`: value, inside or not, optimal input and admissible input
//! intervals of a vehicle at one state and time, read from an `islc verify` results directory
//! (see [`crate::control`] for exactly what is computed).
//!
//! `--time` is in seconds (`1.2`, `1.2s`, `1200ms`); `--state` names every state variable once,
//! in SI units (metres, radians, m/s). The scenario file is re-read from the path recorded in
//! `report.json` (run the query from where `islc verify` ran).
//!
//! Exit codes: 0 the query was answered; 1 errors (unknown vehicle, bad state or time, state
//! off the grid, unreadable or stale results); 2 usage errors.

use super::{ColorChoice, EXIT_ERRORS, EXIT_OK};
use crate::control::results::load_vehicle;
use crate::control::{ControlQuery, query};
use crate::diagnostic::{Code, Diagnostic, IntoDiagnostic, render};
use crate::model::Model;
use crate::results::TubeKind;
use crate::source::SourceMap;
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum QueryFormat {
    Human,
    Json,
}

#[derive(clap::Args, Debug)]
pub struct QueryArgs {
    /// A results directory of `islc verify`
    pub dir: PathBuf,
    /// The vehicle to query
    #[arg(long)]
    pub vehicle: String,
    /// The time (s), e.g. `1.2s`
    #[arg(long)]
    pub time: String,
    /// The state, every variable once in SI units, e.g. `x=0.1,y=-1.2`
    #[arg(long, allow_hyphen_values = true)]
    pub state: String,
    /// Relaxation rate γ ≥ 0 (1/s) of the safe-control condition `dV/dt ≤ −γ V`
    #[arg(long, default_value_t = 0.0)]
    pub gamma: f64,
    #[arg(long, value_enum, default_value = "human")]
    pub format: QueryFormat,
    /// Colour of diagnostics
    #[arg(long, value_enum, default_value = "auto")]
    pub color: ColorChoice,
}

/// Parse a time in seconds: `1.2`, `1.2s`, `1.2 s`, `1200ms`.
pub fn parse_time(text: &str) -> Result<f64, Box<Diagnostic>> {
    let t = text.trim();
    let (num, scale) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else {
        (t, 1.0)
    };
    match num.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v * scale),
        _ => Err(Box::new(
            Diagnostic::error(Code::E0605, format!("`{text}` is not a time"))
                .with_help("write seconds, e.g. `--time 1.2s` or `--time 1200ms`"),
        )),
    }
}

/// Parse `name=value,...` naming every state of `model` exactly once; returns the state vector.
pub fn parse_state(text: &str, model: &Model) -> Result<Vec<f64>, Box<Diagnostic>> {
    let names: Vec<&str> = model.states.iter().map(|s| s.name.as_str()).collect();
    let bad = |msg: String| {
        Box::new(
            Diagnostic::error(Code::E0603, msg)
                .with_help(format!("give every state once, e.g. `--state {}`", example(&names))),
        )
    };
    let mut z: Vec<Option<f64>> = vec![None; names.len()];
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let Some((name, value)) = part.split_once('=') else {
            return Err(bad(format!("`{part}` is not `name=value`")));
        };
        let name = name.trim();
        let Some(i) = names.iter().position(|n| *n == name) else {
            return Err(bad(format!("`{name}` is not a state of model `{}`", model.name)));
        };
        let v = match value.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            _ => return Err(bad(format!("the value `{}` of `{name}` is not a number", value.trim()))),
        };
        if z[i].replace(v).is_some() {
            return Err(bad(format!("state `{name}` is given twice")));
        }
    }
    let missing: Vec<&str> = names.iter().zip(&z).filter(|(_, v)| v.is_none()).map(|(n, _)| *n).collect();
    if !missing.is_empty() {
        return Err(bad(format!(
            "missing state {}",
            missing.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
        )));
    }
    Ok(z.into_iter().flatten().collect())
}

fn example(names: &[&str]) -> String {
    names.iter().map(|n| format!("{n}=0")).collect::<Vec<_>>().join(",")
}

/// The JSON answer.
#[derive(serde::Serialize)]
struct Answer<'a> {
    vehicle: &'a str,
    time: f64,
    state: Vec<(&'a str, f64)>,
    inputs: Vec<&'a str>,
    /// The input `islc simulate`'s lookahead controller holds over the next control period
    /// (`null` when the specification is outside the fragment it checks).
    held: Option<Vec<f64>>,
    #[serde(flatten)]
    query: &'a ControlQuery,
}

/// The human answer.
pub fn human(vehicle: &str, t: f64, z: &[f64], model: &Model, q: &ControlQuery) -> String {
    let mut s = String::new();
    let state: Vec<String> = model.states.iter().zip(z).map(|(v, x)| format!("{}={x}", v.name)).collect();
    let _ = writeln!(s, "vehicle {vehicle} at t = {t} s, {}", state.join(", "));
    let _ = writeln!(
        s,
        "value      {:.6} ({})",
        q.value,
        if q.inside { "inside the satisfaction set" } else { "outside the satisfaction set" }
    );
    let _ = writeln!(s, "dV/dt      {:.6}", q.time_derivative);
    let grad: Vec<String> =
        model.states.iter().zip(&q.gradient).map(|(v, g)| format!("{}={g:.6}", v.name)).collect();
    let _ = writeln!(s, "gradient   {}", grad.join(", "));
    let opt: Vec<String> =
        model.inputs.iter().zip(&q.optimal).map(|(u, x)| format!("{}={x} {}", u.name, u.unit)).collect();
    let _ = writeln!(s, "optimal    {}", opt.join(", "));
    let _ = writeln!(
        s,
        "admissible (dV/dt + ∇V·(f + G u + H w*) ≤ −{}·V, each input with the others optimal; margin {:.6})",
        q.gamma, q.margin
    );
    for (u, iv) in model.inputs.iter().zip(&q.intervals) {
        match iv {
            Some([lo, hi]) => {
                let _ =
                    writeln!(s, "  {:<8} [{lo:.6}, {hi:.6}] {} (box [{}, {}])", u.name, u.unit, u.lo, u.hi);
            }
            None => {
                let _ = writeln!(s, "  {:<8} empty (box [{}, {}])", u.name, u.lo, u.hi);
            }
        }
    }
    s
}

pub fn run(a: &QueryArgs) -> i32 {
    let color = a.color.enabled();
    let fail = |d: Box<Diagnostic>| {
        eprint!("{}", render::human(&SourceMap::new(), &[*d], color));
        EXIT_ERRORS
    };
    if !(a.gamma.is_finite() && a.gamma >= 0.0) {
        return fail(Box::new(
            Diagnostic::error(Code::E0605, format!("`--gamma {}` is not a rate ≥ 0", a.gamma))
                .with_help("use `--gamma 0` for the standard condition"),
        ));
    }
    let t = match parse_time(&a.time) {
        Ok(t) => t,
        Err(d) => return fail(d),
    };
    let res = match load_vehicle(&a.dir, &a.vehicle, TubeKind::Satisfaction) {
        Ok(r) => r,
        Err(d) => return fail(d),
    };
    let z = match parse_state(&a.state, &res.model) {
        Ok(z) => z,
        Err(d) => return fail(d),
    };
    let q = match query(&res.model, &res.tube, &z, t, a.gamma) {
        Ok(q) => q,
        Err(e) => return fail(Box::new(e.into_diagnostic())),
    };
    let held = match held_input(a, &res, &z, t) {
        Ok(h) => h,
        Err(d) => return fail(d),
    };
    match a.format {
        QueryFormat::Human => {
            print!("{}", human(&a.vehicle, t, &z, &res.model, &q));
            if let Some(h) = &held {
                let u: Vec<String> = res
                    .model
                    .inputs
                    .iter()
                    .zip(h)
                    .map(|(u, x)| format!("{}={x} {}", u.name, u.unit))
                    .collect();
                println!("held       {} (the lookahead controller of `islc simulate`)", u.join(", "));
            }
        }
        QueryFormat::Json => {
            let ans = Answer {
                vehicle: &a.vehicle,
                time: t,
                state: res.model.states.iter().map(|s| s.name.as_str()).zip(z.iter().copied()).collect(),
                inputs: res.model.inputs.iter().map(|u| u.name.as_str()).collect(),
                held,
                query: &q,
            };
            match serde_json::to_string_pretty(&ans) {
                Ok(j) => println!("{j}"),
                Err(e) => {
                    return fail(Box::new(Diagnostic::internal(format!("cannot serialize the answer: {e}"))));
                }
            }
        }
    }
    EXIT_OK
}

/// The input the lookahead controller of `islc simulate --vehicle` holds from `(z, t)`: on the
/// satisfaction tube, with the vehicle's rules and danger set (`None` for a specification outside
/// the fragment `simulate` checks).
fn held_input(
    a: &QueryArgs,
    res: &crate::control::results::VehicleResults,
    z: &[f64],
    t: f64,
) -> Result<Option<Vec<f64>>, Box<Diagnostic>> {
    let Ok(spec) = crate::sim::Spec::of(&res.hir, res.vehicle) else { return Ok(None) };
    let danger = super::simulate::load_danger(res, &a.dir, &a.vehicle)?;
    let settings = crate::sim::SimSettings::default();
    Ok(Some(crate::sim::held_input(&res.model, &res.tube, &spec, danger.as_ref(), (z, t), settings)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_accept_seconds_and_milliseconds() {
        assert_eq!(parse_time("1.2s").expect("ok"), 1.2);
        assert_eq!(parse_time(" 1.2 s").expect("ok"), 1.2);
        assert!((parse_time("1200ms").expect("ok") - 1.2).abs() < 1e-12);
        assert_eq!(parse_time("3").expect("ok"), 3.0);
        assert_eq!(parse_time("1.2h").expect_err("bad").code, Code::E0605);
    }
}
