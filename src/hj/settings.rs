//! Solver settings: the spatial scheme, the time integrator, the dissipation, the CFL number
//! and the resource limits; [`SolverSettings::with_accuracy`] gives the reference's presets.

use super::SolveError;
use serde::{Deserialize, Serialize};

/// The accuracy presets of `hj_reachability.SolverSettings.with_accuracy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Accuracy {
    /// First-order upwind + forward Euler (TVD-RK1).
    Low,
    /// ENO2 + TVD-RK2.
    Medium,
    /// WENO3 + TVD-RK3.
    High,
    /// WENO5 + TVD-RK3 (the reference's default `SolverSettings()`).
    VeryHigh,
}

impl Accuracy {
    pub const ALL: [Accuracy; 4] = [Accuracy::Low, Accuracy::Medium, Accuracy::High, Accuracy::VeryHigh];

    /// The reference's name: `low`, `medium`, `high`, `very_high`.
    pub fn name(self) -> &'static str {
        match self {
            Accuracy::Low => "low",
            Accuracy::Medium => "medium",
            Accuracy::High => "high",
            Accuracy::VeryHigh => "very_high",
        }
    }

    /// The preset a run whose corridors are read (a corridor is a forward reachable tube whose
    /// x–y cells become lower vehicles' danger) is solved at: at least `high`. A dissipative scheme makes a forward front lag;
    /// the danger margins keep the lag of `high` and finer (`FRONT_CELLS` cells of the larger
    /// position spacing), but first-order upwind lags without bound (15 cells after 1.8 s in
    /// a lane two cells wide, where the true front had reached the exit), and second-order ENO
    /// lags exactly the margin there, with nothing to spare. The corridor is an
    /// over-approximation a lower vehicle trusts, and it is cut to the vehicle's own
    /// satisfaction tube (the states from which its goal is still reachable), which a
    /// dissipative scheme shrinks too; so the whole run is solved at this preset.
    pub fn for_corridors(self) -> Accuracy {
        match self {
            Accuracy::Low | Accuracy::Medium | Accuracy::High => Accuracy::High,
            Accuracy::VeryHigh => Accuracy::VeryHigh,
        }
    }

    /// The one reader of accuracy names (the CLI, the Python package and the API all come
    /// here): a [`name`](Self::name), in any case, with `-` for `_` (`very-high`, as the CLI
    /// spells it).
    pub fn from_name(s: &str) -> Option<Accuracy> {
        let s = s.trim().to_ascii_lowercase().replace('-', "_");
        Accuracy::ALL.into_iter().find(|a| a.name() == s)
    }
}

/// Upwind first-derivative approximations (left and right), as in
/// `hj_reachability.finite_differences.upwind_first`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Scheme {
    /// First-order one-sided differences (WENO1).
    Upwind1,
    /// Second-order ENO (Osher & Shu 1991).
    Eno2,
    /// Third-order WENO (Jiang & Peng 2000), ε = 1e-6.
    Weno3,
    /// Fifth-order WENO (Jiang & Shu 1996), ε = 1e-6.
    Weno5,
}

impl Scheme {
    /// Ghost cells each side (the stencil half-width).
    pub fn ghosts(self) -> usize {
        match self {
            Scheme::Upwind1 => 1,
            Scheme::Eno2 | Scheme::Weno3 => 2,
            Scheme::Weno5 => 3,
        }
    }
}

/// Strong-stability-preserving (SSP, also "TVD") Runge-Kutta methods in Shu-Osher form: each
/// keeps the forward-Euler stability of the spatial operator for steps up to `c` times the
/// forward-Euler step, `c` its SSP coefficient ([`ssp_coefficient`](Self::ssp_coefficient)).
/// The CFL number of [`SolverSettings`] is per forward-Euler step: a solve steps by
/// `c · cfl / rate`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TimeIntegrator {
    /// Forward Euler (TVD-RK1): 1 stage, c = 1, first order.
    Rk1,
    /// Heun's method (TVD-RK2, Shu & Osher 1988): 2 stages, c = 1, second order.
    Rk2,
    /// TVD-RK3 (Shu & Osher 1988; the reference's): 3 stages, c = 1, third order.
    Rk3,
    /// SSPRK(4,3) (Kraaijevanger 1991; Spiteri & Ruuth 2002): 4 stages, c = 2, third order,
    /// 0.5 forward-Euler steps per stage against TVD-RK3's 0.33.
    Ssp43,
    /// SSPRK(10,4) (Ketcheson 2008, its two-register form): 10 stages, c = 6, fourth order,
    /// 0.6 forward-Euler steps per stage.
    Ssp104,
}

impl TimeIntegrator {
    pub const ALL: [TimeIntegrator; 5] = [
        TimeIntegrator::Rk1,
        TimeIntegrator::Rk2,
        TimeIntegrator::Rk3,
        TimeIntegrator::Ssp43,
        TimeIntegrator::Ssp104,
    ];

    /// Evaluations of the spatial operator per step.
    pub fn stages(self) -> u64 {
        match self {
            TimeIntegrator::Rk1 => 1,
            TimeIntegrator::Rk2 => 2,
            TimeIntegrator::Rk3 => 3,
            TimeIntegrator::Ssp43 => 4,
            TimeIntegrator::Ssp104 => 10,
        }
    }

    /// The SSP coefficient: the stable step in forward-Euler steps.
    pub fn ssp_coefficient(self) -> f64 {
        match self {
            TimeIntegrator::Rk1 | TimeIntegrator::Rk2 | TimeIntegrator::Rk3 => 1.0,
            TimeIntegrator::Ssp43 => 2.0,
            TimeIntegrator::Ssp104 => 6.0,
        }
    }

    /// The order of accuracy in time.
    pub fn order(self) -> u32 {
        match self {
            TimeIntegrator::Rk1 => 1,
            TimeIntegrator::Rk2 => 2,
            TimeIntegrator::Rk3 | TimeIntegrator::Ssp43 => 3,
            TimeIntegrator::Ssp104 => 4,
        }
    }

    /// The name in reports and the verify header: `tvd-rk1`, `tvd-rk2`, `tvd-rk3`, `ssprk(4,3)`,
    /// `ssprk(10,4)`.
    pub fn display_name(self) -> &'static str {
        match self {
            TimeIntegrator::Rk1 => "tvd-rk1",
            TimeIntegrator::Rk2 => "tvd-rk2",
            TimeIntegrator::Rk3 => "tvd-rk3",
            TimeIntegrator::Ssp43 => "ssprk(4,3)",
            TimeIntegrator::Ssp104 => "ssprk(10,4)",
        }
    }

    /// The name in scheme ids and cache keys: `tvdrk1`, `tvdrk2`, `tvdrk3` (as
    /// always), `ssprk43`, `ssprk104`.
    pub fn name(self) -> &'static str {
        match self {
            TimeIntegrator::Rk1 => "tvdrk1",
            TimeIntegrator::Rk2 => "tvdrk2",
            TimeIntegrator::Rk3 => "tvdrk3",
            TimeIntegrator::Ssp43 => "ssprk43",
            TimeIntegrator::Ssp104 => "ssprk104",
        }
    }
}

/// Lax-Friedrichs dissipation coefficients.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Dissipation {
    /// The reference's "global" LF: per node and axis, `α_i = |f_i| + Σ|G_ij| max|u_j| + Σ|H_ik| max|w_k|`.
    Global,
    /// The tight per-node bound `α_i = max_{u,w} |f_i + G_i u + H_i w|` (less smearing when
    /// input boxes are not symmetric about zero; equal to `Global` when they are and `f_i` is 0).
    Local,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverSettings {
    pub scheme: Scheme,
    pub integrator: TimeIntegrator,
    pub dissipation: Dissipation,
    /// CFL number in (0, 1]; 0.75 by default.
    pub cfl: f64,
    /// Refuse to allocate a tube (plus work arrays) beyond this many bytes.
    pub memory_limit: u64,
    /// Refuse a problem needing more CFL sub-steps than this for one output interval.
    pub max_steps_per_interval: u64,
    /// Force an instruction-set variant of the stage kernel (`None`: the widest this CPU runs;
    /// a variant the CPU cannot run falls back to that too). Every variant gives the same bits
    /// (see `hj::dispatch`), so this is for tests and benchmarks; it is not part of cache keys.
    #[serde(skip)]
    pub isa: Option<super::Isa>,
    /// Stop stepping at a fixed point (see [`super::solve`]): the samples after it are copies,
    /// bit for bit what stepping gives. On by default; off only to measure or test that.
    #[serde(skip, default = "yes")]
    pub fixed_point_stop: bool,
}

fn yes() -> bool {
    true
}

impl Default for SolverSettings {
    /// The reference's default (`very_high`).
    fn default() -> Self {
        SolverSettings::with_accuracy(Accuracy::VeryHigh)
    }
}

impl SolverSettings {
    pub fn with_accuracy(a: Accuracy) -> SolverSettings {
        let (scheme, integrator) = match a {
            Accuracy::Low => (Scheme::Upwind1, TimeIntegrator::Rk1),
            Accuracy::Medium => (Scheme::Eno2, TimeIntegrator::Rk2),
            Accuracy::High => (Scheme::Weno3, TimeIntegrator::Rk3),
            Accuracy::VeryHigh => (Scheme::Weno5, TimeIntegrator::Rk3),
        };
        SolverSettings {
            scheme,
            integrator,
            dissipation: Dissipation::Global,
            cfl: 0.75,
            memory_limit: 8 << 30,
            max_steps_per_interval: 100_000,
            isa: None,
            fixed_point_stop: true,
        }
    }

    pub fn integrator(mut self, integrator: TimeIntegrator) -> Self {
        self.integrator = integrator;
        self
    }

    /// The step of a solve whose dynamics have CFL rate `rate` (`Σ_i α_i / Δx_i`, the
    /// forward-Euler step being `1 / rate`): `c · cfl / rate`, with `c` the integrator's SSP
    /// coefficient; infinite without motion.
    pub fn step_for_rate(&self, rate: f64) -> f64 {
        if rate > 0.0 { self.integrator.ssp_coefficient() * self.cfl / rate } else { f64::INFINITY }
    }

    pub fn cfl(mut self, cfl: f64) -> Self {
        self.cfl = cfl;
        self
    }

    pub fn dissipation(mut self, d: Dissipation) -> Self {
        self.dissipation = d;
        self
    }

    pub fn isa(mut self, isa: Option<super::Isa>) -> Self {
        self.isa = isa;
        self
    }

    pub fn fixed_point_stop(mut self, on: bool) -> Self {
        self.fixed_point_stop = on;
        self
    }

    pub fn memory_limit(mut self, bytes: u64) -> Self {
        self.memory_limit = bytes;
        self
    }

    /// Validate the parameters (called by every solve).
    pub fn check(&self) -> Result<(), SolveError> {
        if !(self.cfl > 0.0 && self.cfl <= 1.0) {
            return Err(SolveError::CflOutOfRange { cfl: self.cfl });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::Accuracy;

    #[test]
    fn accuracy_names_are_read_in_one_place_whatever_their_spelling() {
        for a in Accuracy::ALL {
            assert_eq!(Accuracy::from_name(a.name()), Some(a));
        }
        assert_eq!(Accuracy::from_name("very-high"), Some(Accuracy::VeryHigh));
        assert_eq!(Accuracy::from_name(" High "), Some(Accuracy::High));
        assert_eq!(Accuracy::from_name("ultra"), None);
    }
}
