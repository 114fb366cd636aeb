//! The Hamilton-Jacobi reachability runtime: level-set value functions on an N-d grid.
//!
//! Input: a checked [`Model`](crate::model::Model) with its [`GridSpec`](crate::model::GridSpec),
//! target/constraint sets as [`SetExpr`](crate::model::SetExpr), and a
//! [`TimeSpec`](crate::model::TimeSpec). Output: a [`Tube`] of values at every output sample
//! (`V ≤ 0` inside the set). The PDE is `∂V/∂t + min_u max_w ∇V·(f + G u + H w) = 0`, solved
//! backward in time (Mitchell, Bayen & Tomlin 2005; Fisac et al. 2015 for the reach-avoid
//! double-obstacle form) with the numerics of `hj_reachability` 0.7.0
//! (the guide's Numerics chapter, `docs/src/numerics.md`): upwind ENO/WENO derivatives (Osher & Shu 1991,
//! Jiang & Shu 1996), Lax-Friedrichs dissipation (Crandall & Lions 1984; Osher & Fedkiw 2003,
//! ch. 5), TVD Runge-Kutta (Shu & Osher 1988), CFL-limited sub-steps.
//!
//! # API
//! ```text
//! let grid = Grid::new(&model_def.grid)?;                          // validates the grid
//! let l: ArrayD<f32> = surface::evaluate(&target_set, &grid)?;    // implicit surfaces
//! let dy = Dynamics::<f32>::new(&model, &grid)?;                   // f, G, H, α tabulated once
//! let settings = SolverSettings::with_accuracy(Accuracy::High);   // + .cfl(), .dissipation()
//! let tube = solve(&grid, &dy, &settings, &times,
//!                  &Problem::ReachAvoid { target: TimeField::Constant(l.view()),
//!                                         constraint: TimeField::Constant(g.view()),
//!                                         terminal: None },
//!                  &mut |p: &Progress| { /* one call per output sample */ })?;
//! tube.at(0);  tube.value(&grid, &z, t);  tube.project(&[0, 1])?;
//! tube::inflate_2d(xy.view(), [dx, dy], 0.1)?;  tube::broadcast(xy.view(), &[0, 1], &grid)?;
//! ```
//! Precision is the type parameter: `f32` (default, the reference's default) or `f64`.
//! Problems: [`Problem::BackwardReach`] (BRT), [`Problem::ReachAvoid`] (also the online re-solve
//! over `[0, t_b]`: horizon `t_b`, `terminal = Some(V_offline(t_b))`, a per-sample constraint),
//! [`Problem::Invariance`] (`RCI(C)`); a forward tube is any of these on the dynamics built
//! with `Dynamics::build(.., reversed = true)`, read from the last sample.
//!
//! # Numerics (as `hj_reachability` 0.7.0)
//! - Ghost values: periodic wrap, or "extrapolate away from zero" `V_0 + sign(V_0)·|V_1 − V_0|·j`
//!   with `sign(0) = 0`; left/right derivatives: first order, ENO2, WENO3, WENO5 (ε = 1e-6).
//! - Hamiltonian at `p̄ = (p⁻ + p⁺)/2` with bang-bang inputs (control minimizes, ties → `hi`;
//!   disturbance maximizes); global LF per node and axis
//!   `α_i = |f_i| + Σ|G_ij| max|u_j| + Σ|H_ik| max|w_k|` ([`Dissipation::Local`] is the tight
//!   per-node bound, an option).
//! - `dt = cfl / max_z Σ α_i/Δ_i` (one value: `α` does not depend on `V` for affine dynamics),
//!   the last sub-step of each output interval clipped onto the sample; TVD-RK 1/2/3; the value
//!   post-processor (target `min`, constraint `max`) once per full step; `min(·, 0)` on the
//!   Hamiltonian for backward reachable tubes.
//!
//! # Hot loop
//! One fused pass per Runge-Kutta stage (`kernel`): derivatives of all axes, Hamiltonian,
//! dissipation and the stage's convex combination, walking the grid plane by plane (the block
//! of the last two axes) in parallel chunks with preallocated scratch; deterministic regardless
//! of the number of threads (no cross-node reduction). Internally the longest axis is moved
//! last ([`Dynamics::perm`]) so the contiguous slices are long; inputs and outputs are
//! permuted, callers always see state order.

// Index loops over equal-length slices are deliberate: they are what LLVM vectorizes.
#![allow(clippy::needless_range_loop)]

mod dispatch;
mod dynamics;
mod error;
mod grid;
pub(crate) mod kernel;
pub mod memory;
mod real;
mod settings;
mod solve;
mod stencil;
pub mod surface;
pub mod tube;

pub use dispatch::Isa;
pub use dynamics::{Coef, Dynamics, InputColumn};
pub use error::{DynTerm, SolveError};
pub use grid::Grid;
pub use real::Real;
pub use settings::{Accuracy, Dissipation, Scheme, SolverSettings, TimeIntegrator};
pub use solve::{Problem, Progress, SolveStats, TimeField, solve};
pub use stencil::upwind_1d;
pub use tube::{Tube, broadcast, inflate_2d, interpolate, project, sample_interval};
