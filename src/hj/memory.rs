//! Memory estimates made *before* anything is allocated, in overflow-checked integer arithmetic.
//!
//! A grid such as `--grid x=65536,y=65536` or `--grid-scale 1e300` must be refused with a coded
//! error (E0406) naming the estimate and the limit, not abort in an allocation. The limit is the
//! machine's physical memory (`/proc/meminfo`), or `--max-memory` when given.
//!
//! The estimate of a run is, for the largest model grid, `nodes × (TUBES_ALIVE × samples +
//! SCRATCH_ARRAYS + dim × (1 + inputs + disturbances)) × 4 bytes`: the tubes alive at once
//! (f32, see `verify::run`), the solver's work arrays (state, stages, derivatives, ...) and the
//! tabulated dynamics.

use crate::model::GridSpec;

/// Tubes alive at once during a verify run (the executor's documented peak).
pub const TUBES_ALIVE: u64 = 5;
/// Whole-grid work arrays of one solve (value, Runge–Kutta stages, one-sided derivatives per
/// axis, Hamiltonian, dissipation), counted generously.
pub const SCRATCH_ARRAYS: u64 = 16;
/// Bytes per stored value (tubes are f32).
pub const VALUE_BYTES: u64 = 4;

/// Node count of a grid, `None` on overflow.
pub fn grid_nodes(spec: &GridSpec) -> Option<u64> {
    spec.axes.iter().try_fold(1u64, |acc, a| acc.checked_mul(a.n as u64))
}

/// Bytes `Grid::new` allocates for a grid (coordinates per axis, 8 bytes each) and one f64
/// array over it; `None` on overflow.
pub fn grid_bytes(spec: &GridSpec) -> Option<u64> {
    let coords = spec.axes.iter().try_fold(0u64, |acc, a| acc.checked_add(a.n as u64))?;
    grid_nodes(spec)?.checked_add(coords)?.checked_mul(8)
}

/// The machine's physical memory in bytes (`MemTotal` of `/proc/meminfo`), if known.
pub fn physical_memory() -> Option<u64> {
    static MEM: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();
    *MEM.get_or_init(|| {
        let text = std::fs::read_to_string("/proc/meminfo").ok()?;
        let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
        let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        kb.checked_mul(1024)
    })
}

/// The estimate of one model's solve, `None` on overflow.
pub fn solve_bytes(spec: &GridSpec, samples: u64, inputs: u64) -> Option<u64> {
    let dim = spec.axes.len() as u64;
    let per_node = TUBES_ALIVE
        .checked_mul(samples)?
        .checked_add(SCRATCH_ARRAYS)?
        .checked_add(dim.checked_mul(inputs.checked_add(1)?)?)?;
    grid_nodes(spec)?.checked_mul(per_node)?.checked_mul(VALUE_BYTES)
}

/// Where a memory limit comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LimitSource {
    /// `--max-memory`.
    Flag,
    /// The machine's physical memory.
    Physical,
}

/// Why a run is refused before it starts.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OverBudget {
    /// The estimate in bytes (`None`: it overflows 64 bits).
    pub needed: Option<u64>,
    pub limit: u64,
    pub source: LimitSource,
    /// The model whose grid is the largest, its node count (`None` on overflow) and samples.
    pub model: String,
    pub nodes: Option<u64>,
    pub samples: u64,
}

/// A byte count for people: `1.5 GiB`, `512.0 MiB`, `17 bytes` (binary units, as
/// [`parse_bytes`] reads them). The only byte formatter of islc: every size it prints is this.
pub fn human_bytes(b: u64) -> String {
    const UNITS: [&str; 5] = ["KiB", "MiB", "GiB", "TiB", "PiB"];
    if b < 1024 {
        return format!("{b} bytes");
    }
    let mut v = b as f64 / 1024.0;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{v:.1} {}", UNITS[u])
}

impl OverBudget {
    pub fn into_diagnostic(self) -> crate::diagnostic::Diagnostic {
        use crate::diagnostic::{Code, Diagnostic};
        let needed = self.needed.map_or_else(|| "more than 16 EiB (it overflows)".to_string(), human_bytes);
        let nodes = self.nodes.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string());
        let limit = match self.source {
            LimitSource::Flag => format!("the limit of {} set by --max-memory", human_bytes(self.limit)),
            LimitSource::Physical => format!("this machine's physical memory of {}", human_bytes(self.limit)),
        };
        Diagnostic::error(Code::E0406, format!("the run needs about {needed} of memory, beyond {limit}"))
            .with_note(format!(
                "the grid of model `{}` has {nodes} nodes and the horizon {} samples; estimate: nodes × \
                 ({TUBES_ALIVE} tubes × samples + {SCRATCH_ARRAYS} work arrays + tabulated dynamics) × \
                 {VALUE_BYTES} bytes",
                self.model, self.samples
            ))
            .with_help("coarsen the grid (`--grid`, `--grid-scale` or the file's `grid`), sample less often (`every`), or raise `--max-memory`")
    }
}

/// One solve of a run, as the memory estimate sees it: the model's name (for the message), its
/// grid, and its inputs and disturbances together.
#[derive(Clone, Copy, Debug)]
pub struct Solve<'a> {
    pub model: &'a str,
    pub grid: &'a GridSpec,
    pub inputs: usize,
}

/// Refuse a run whose largest solve would not fit: checked before any grid is allocated.
/// `samples` is the horizon's output samples; `max_memory` is `--max-memory`; without it the
/// limit is the physical memory (no check when that is unknown, except for overflow). (The
/// language's side, which solves a file has, is `crate::verify::check_memory`.)
pub fn check_run<'a>(
    solves: impl IntoIterator<Item = Solve<'a>>,
    samples: u64,
    max_memory: Option<u64>,
) -> Result<(), OverBudget> {
    let (limit, source) = match max_memory {
        Some(m) => (m, LimitSource::Flag),
        None => (physical_memory().unwrap_or(u64::MAX), LimitSource::Physical),
    };
    for s in solves {
        let needed = solve_bytes(s.grid, samples, s.inputs as u64);
        if needed.is_none_or(|b| b > limit) {
            return Err(OverBudget {
                needed,
                limit,
                source,
                model: s.model.to_string(),
                nodes: grid_nodes(s.grid),
                samples,
            });
        }
    }
    Ok(())
}

/// Parse a `--max-memory` value: bytes, or a number with `K`, `M`, `G`, `T` (powers of 1024;
/// `KiB`, `MB`, ... accepted alike), e.g. `512M`, `1.5G`.
pub fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let v: f64 = num.parse().map_err(|_| format!("`{s}` is not a size such as 512M or 8G"))?;
    let mult: f64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" | "kib" => 1024.0,
        "m" | "mb" | "mib" => 1024f64.powi(2),
        "g" | "gb" | "gib" => 1024f64.powi(3),
        "t" | "tb" | "tib" => 1024f64.powi(4),
        u => return Err(format!("unknown size unit `{u}` in `{s}` (use K, M, G or T)")),
    };
    let bytes = v * mult;
    if !(bytes.is_finite() && (1.0..1.8e19).contains(&bytes)) {
        return Err(format!("`{s}` is not a size between 1 byte and 16 EiB"));
    }
    Ok(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::GridAxis;

    fn spec(ns: &[usize]) -> GridSpec {
        GridSpec { axes: ns.iter().map(|&n| GridAxis { lo: 0.0, hi: 1.0, n, periodic: false }).collect() }
    }

    #[test]
    fn estimates_are_overflow_checked() {
        assert_eq!(grid_nodes(&spec(&[65536, 65536])), Some(1 << 32));
        assert_eq!(grid_nodes(&spec(&[usize::MAX, 3])), None);
        assert_eq!(solve_bytes(&spec(&[10, 10]), 11, 2), Some(100 * (55 + 16 + 6) * 4));
        assert_eq!(solve_bytes(&spec(&[1 << 40, 1 << 30]), 11, 2), None);
        assert_eq!(grid_bytes(&spec(&[usize::MAX])), None);
    }

    #[test]
    fn parses_sizes() {
        assert_eq!(parse_bytes("512M"), Ok(512 << 20));
        assert_eq!(parse_bytes("1.5G"), Ok(3 << 29));
        assert_eq!(parse_bytes("100"), Ok(100));
        assert_eq!(parse_bytes("8 GiB"), Ok(8 << 30));
        assert!(parse_bytes("lots").is_err());
        assert!(parse_bytes("0").is_err());
        assert!(parse_bytes("1e300").is_err());
        assert!(parse_bytes("5X").is_err());
    }
}
