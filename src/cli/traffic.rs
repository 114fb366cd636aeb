//! `islc simulate-traffic FILE --rate R --duration S [--real-time] [--server URL] [--token-file F] [--seed N]
//! [--scenarios K] [--format human|json] [--quiet]` and the scenario flags of `islc serve` (the same file, grid and
//! accuracy as the manager's: the client checks the scenario key).
//!
//! Sends Poisson arrivals to a running manager, then replays the admitted vehicles in the joint
//! adversarial simulation ([`crate::serve::traffic`]). Exit codes: 0 no violation and no
//! mismatch; 3 a violation or a mismatch; 1 errors in the file; 2 usage errors or a manager that
//! cannot be reached.

use super::serve::ScenarioArgs;
use super::{EXIT_OK, EXIT_USAGE};
use crate::serve::traffic::{TrafficReport, TrafficSettings, run as run_traffic, significant};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TrafficFormat {
    Human,
    Json,
}

#[derive(clap::Args, Debug)]
pub struct TrafficArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Arrivals per second of the clients' clock (over all routes)
    #[arg(long)]
    pub rate: f64,
    /// Seconds of the clients' clock to send arrivals over
    #[arg(long)]
    pub duration: f64,
    /// The manager's URL
    #[arg(long, default_value = "http://127.0.0.1:7878")]
    pub server: String,
    /// File holding the manager's token, sent with each request [default: the `ISLC_TOKEN`
    /// environment variable, else none]
    #[arg(long)]
    pub token_file: Option<std::path::PathBuf>,
    /// Seed of the arrivals and of the adversarial scenarios
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Adversarial scenarios of the replay (0: no replay)
    #[arg(long, default_value_t = 100)]
    pub scenarios: usize,
    /// RK4 steps per output sample in the replay
    #[arg(long, default_value_t = 20)]
    pub substeps: usize,
    /// Output format
    #[arg(long, value_enum, default_value = "human")]
    pub format: TrafficFormat,
    /// No progress lines on stderr
    #[arg(long)]
    pub quiet: bool,
    /// Send each request when the clients' clock reaches its arrival (the run then takes
    /// `--duration` seconds at least), instead of all at once as fast as the manager takes them
    #[arg(long)]
    pub real_time: bool,
}

/// Exit code when a violation or a mismatch was found.
const EXIT_FOUND: i32 = 3;

pub fn run(a: &TrafficArgs) -> i32 {
    if !(a.rate.is_finite() && a.rate > 0.0 && a.duration.is_finite() && a.duration > 0.0) {
        eprintln!("islc: error: --rate and --duration must be positive numbers");
        return EXIT_USAGE;
    }
    if a.rate * a.duration > 100_000.0 {
        eprintln!("islc: error: --rate × --duration asks for more than 100,000 requests");
        return EXIT_USAGE;
    }
    let token = match crate::serve::auth::configured_text(a.token_file.as_deref()) {
        Ok(t) => t,
        Err(msg) => {
            eprintln!("islc: error[{}]: {msg}", crate::diagnostic::Code::E0803);
            return EXIT_USAGE;
        }
    };
    let (hir, mut routes) = match a.scenario.routes() {
        Ok(r) => r,
        Err(code) => return code,
    };
    let settings = TrafficSettings {
        server: a.server.clone(),
        token,
        rate: a.rate,
        duration: a.duration,
        seed: a.seed,
        scenarios: a.scenarios,
        substeps: a.substeps,
        progress: !a.quiet,
        real_time: a.real_time,
    };
    let report = match run_traffic(&hir, &mut routes, &settings) {
        Ok(r) => r,
        Err(msg) => {
            eprintln!("islc: error: {msg}");
            return EXIT_USAGE;
        }
    };
    match a.format {
        TrafficFormat::Json => match serde_json::to_string_pretty(&report) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("islc: error: {e}");
                return EXIT_USAGE;
            }
        },
        TrafficFormat::Human => print_human(&report),
    }
    let violations = report.adversarial.as_ref().is_some_and(|s| !s.violations.is_empty());
    if violations || !report.mismatches.is_empty() { EXIT_FOUND } else { EXIT_OK }
}

fn print_human(r: &TrafficReport) {
    let ms = |x: f64| x * 1e3;
    println!(
        "traffic: {} requests ({} per s over {} s, seed {}{}) to {}",
        r.requests,
        r.rate,
        r.duration,
        r.seed,
        if r.real_time { ", in real time" } else { "" },
        r.server
    );
    println!(
        "  admitted {}, refused {} ({} with a later departure), errors {}",
        r.admitted,
        r.refused,
        r.suggested,
        r.errors.len()
    );
    println!(
        "  decision time: median {:.2} ms, p95 {:.2} ms, max {:.2} ms",
        ms(r.decision.median),
        ms(r.decision.p95),
        ms(r.decision.max)
    );
    println!(
        "    admissions: median {:.2} ms, p95 {:.2} ms; refusals (with the search): median {:.2} ms, p95 {:.2} ms",
        ms(r.decision_admitted.median),
        ms(r.decision_admitted.p95),
        ms(r.decision_refused.median),
        ms(r.decision_refused.p95)
    );
    println!(
        "    fast path (no solve): {} of {} answers, median {:.2} ms, p95 {:.2} ms, max {:.2} ms; slow path: median {:.2} ms, p95 {:.2} ms, max {:.2} ms",
        r.fast,
        r.admitted + r.refused,
        ms(r.decision_fast.median),
        ms(r.decision_fast.p95),
        ms(r.decision_fast.max),
        ms(r.decision_slow.median),
        ms(r.decision_slow.p95),
        ms(r.decision_slow.max)
    );
    println!(
        "  round trip (POST): median {:.2} ms, p95 {:.2} ms; {} waited for their solve (202, polled); throughput {} requests/s ({:.2} s wall)",
        ms(r.round_trip.median),
        ms(r.round_trip.p95),
        r.waited,
        significant(r.throughput),
        r.wall_seconds
    );
    match &r.adversarial {
        None => println!("  no replay (fewer than two admissions, or --scenarios 0)"),
        Some(s) => {
            println!("  replay: {} mismatches with the manager's decisions", r.mismatches.len());
            println!("    fast-path admissions the solve would have refused: {}", r.fast_only.len());
            for f in r.fast_only.iter().take(10) {
                println!("      {f}");
            }
            println!("  adversarial: {} scenarios, seed {}", s.scenarios, s.seed);
            match (&s.min_distance, &s.min_pair) {
                (Some(d), Some((h, l, k))) => {
                    println!("    minimum distance {d:.4} m ({h}–{l}, scenario {k})")
                }
                _ => println!("    no adversary and later vehicle were ever in the scene together"),
            }
            println!("    scenarios with a trapped adversary: {}", s.trapped);
            println!(
                "    scenarios the rescue kept going: {} (≤ {:.4} m out of the cells; {} with the grace, {} beyond the satisfaction tube, {} off the grid at the end)",
                s.rescued, s.rescue_excursion, s.graced, s.beyond, s.off_grid
            );
            println!("    violations: {}", s.violations.len());
            for v in s.violations.iter().take(20) {
                println!(
                    "      scenario {}: {}–{} {:.4} m < {:.4} m at t = {:.3} s",
                    v.scenario, v.higher, v.lower, v.distance, v.required, v.at
                );
            }
        }
    }
}
