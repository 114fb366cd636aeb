//! The terminal table of `islc verify`.

use std::fmt::Write as _;

use super::*;

pub(super) fn secs(s: f64) -> String {
    // `+ 0.0` turns the `-0.0` of an empty f64 sum into `0.0` (never print "-0.00 s").
    format!("{:.2} s", s + 0.0)
}

/// A fraction as a percentage with one decimal, or three significant digits below 0.1 % (so a
/// tiny but non-empty feasible part never reads as `0.0%`).
pub fn percent(f: f64) -> String {
    let p = 100.0 * f;
    // Two significant digits below 1 %, so 0.06 % is not shown as 0.1 %, and a non-empty part
    // never as 0.
    if p > 0.0 && p < 0.01 {
        format!("{p:.1e}%")
    } else if p > 0.0 && p < 0.1 {
        format!("{p:.3}%")
    } else if p > 0.0 && p < 1.0 {
        format!("{p:.2}%")
    } else {
        format!("{p:.1}%")
    }
}

/// `[a, b]` seconds as `a–b s`, or `-`.
fn window(w: Option<[f64; 2]>) -> String {
    w.map_or_else(|| "-".to_string(), |[a, b]| format!("{a:.1}–{b:.1} s"))
}

pub(super) fn opt_time(t: Option<f64>) -> String {
    t.map_or_else(|| "-".to_string(), |t| format!("{t:.2} s"))
}

/// The terminal summary of a report: the run's settings, one table row per vehicle (verdict,
/// entry fraction, `t_a`, `t_b`, and each pass's time with `(cached)` for cache hits), totals
/// and the exit code.
pub fn human_summary(report: &Report) -> String {
    let run = &report.run;
    let mut s = String::new();
    let grid = run.grid.iter().map(|a| format!("{}={}", a.name, a.count)).collect::<Vec<_>>().join(" ");
    let nodes: usize = run.grid.iter().map(|a| a.count).product();
    let _ = writeln!(s, "islc {} verify {}", report.islc_version, run.input);
    let _ = writeln!(
        s,
        "grid {grid} ({nodes} nodes{}), {} samples over {} s, {} {} {} CFL {}, {}, {} thread{}",
        if run.grid_overridden { ", overridden" } else { "" },
        run.times.samples,
        run.times.horizon,
        run.scheme.space,
        run.scheme.time,
        run.scheme.dissipation,
        run.scheme.cfl,
        run.scheme.precision,
        run.threads,
        if run.threads == 1 { "" } else { "s" },
    );
    let _ = writeln!(
        s,
        "cache {}",
        match (&run.cache.enabled, &run.cache.dir) {
            (true, Some(d)) => d.as_str(),
            _ => "disabled",
        }
    );
    s.push('\n');

    let header: Vec<String> =
        ["vehicle", "feasible", "entry", "depart", "arrive", "t_a", "t_b", "offline", "online", "corridor"]
            .iter()
            .map(|h| h.to_string())
            .collect();
    let mut rows = vec![header];
    for v in &report.vehicles {
        let mut row = vec![
            v.name.clone(),
            if v.feasible { "yes".into() } else { "NO".into() },
            percent(v.entry_fraction),
            window(v.departure),
            window(v.arrival),
            opt_time(v.t_a),
            opt_time(v.t_b),
        ];
        for kind in PassKind::ALL {
            let passes: Vec<&PassReport> = v.passes.iter().filter(|p| p.kind == kind).collect();
            row.push(if passes.is_empty() {
                "-".into()
            } else {
                let t: f64 = passes.iter().map(|p| p.seconds).sum();
                let cached = passes.iter().all(|p| p.cached);
                format!("{}{}", secs(t), if cached { " (cached)" } else { "" })
            });
        }
        rows.push(row);
    }
    let widths: Vec<usize> =
        (0..rows[0].len()).map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0)).collect();
    for (i, row) in rows.iter().enumerate() {
        let line: Vec<String> = row
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(c, (cell, &w))| if c == 0 { format!("{cell:<w$}") } else { format!("{cell:>w$}") })
            .collect();
        let _ = writeln!(s, "{}", line.join("  ").trim_end());
        if i == 0 {
            let _ = writeln!(s, "{}", "-".repeat(widths.iter().sum::<usize>() + 2 * (widths.len() - 1)));
        }
    }
    s.push('\n');
    let by_kind = |k: PassKind| -> f64 {
        report.vehicles.iter().flat_map(|v| &v.passes).filter(|p| p.kind == k).map(|p| p.seconds).sum()
    };
    let _ = writeln!(
        s,
        "total {} (offline {}, online {}, corridor {})",
        secs(report.total_seconds),
        secs(by_kind(PassKind::Offline)),
        secs(by_kind(PassKind::Online)),
        secs(by_kind(PassKind::Corridor)),
    );
    for v in &report.vehicles {
        if let Some(r) = &v.reason {
            let _ = writeln!(s, "{}: infeasible ({}): {}", v.name, r.kind, r.message);
        }
        if v.entry_fractions.len() > 1 {
            let (lo, hi) =
                v.entry_fractions.iter().fold((f64::INFINITY, 0f64), |(a, b), p| (a.min(p[1]), b.max(p[1])));
            if hi > lo {
                let at = v.entry_fractions.iter().find(|p| p[1] == hi).map_or(0.0, |p| p[0]);
                let _ = writeln!(
                    s,
                    "{}: entry fraction {} to {} over the departure window (largest at {at:.1} s)",
                    v.name,
                    percent(lo),
                    percent(hi)
                );
            }
        }
        if !v.verified_without.is_empty() {
            let _ =
                writeln!(s, "{}: verified without {} (not admitted)", v.name, v.verified_without.join(", "));
        }
        if let Some(m) = &v.margins {
            let _ = writeln!(
                s,
                "{}: safety distance {:.3} m = clearance {:.3} + footprints {:.3} + grid {:.3} + sampling {:.3} + numerics {:.3}",
                v.name, m.total, m.clearance, m.footprints, m.grid, m.sampling, m.numerics
            );
        }
    }
    if let Some(r) = &report.refine {
        let each: Vec<String> = r
            .vehicles
            .iter()
            .map(|v| {
                format!(
                    "{} {} {}{}",
                    v.name,
                    if v.feasible { "yes" } else { "NO" },
                    percent(v.entry_fraction),
                    if v.stable { "" } else { " (changed)" }
                )
            })
            .collect();
        let _ = writeln!(
            s,
            "refine: on {} ({}): {}: {}",
            r.grid,
            secs(r.seconds),
            each.join(", "),
            if r.stable { "every verdict holds" } else { "some verdicts do not hold: use the finer grid" }
        );
    }
    let infeasible: Vec<&str> =
        report.vehicles.iter().filter(|v| !v.feasible).map(|v| v.name.as_str()).collect();
    if infeasible.is_empty() {
        let _ = writeln!(s, "every vehicle is feasible (exit code {})", report.exit_code);
    } else {
        let _ = writeln!(s, "infeasible: {} (exit code {})", infeasible.join(", "), report.exit_code);
    }
    for w in &report.warnings {
        let _ = writeln!(s, "warning {w}");
    }
    s
}
