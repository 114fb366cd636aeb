//! Safe controls from a value function: the value, its gradient, the optimal input and the
//! admissible input set at a state `z` and time `t`.
//!
//! # What is computed (and how)
//! - **Value** `V(z, t)`: the tube's multilinear interpolation in space, linear in time between
//!   samples (as [`crate::hj::Tube::value`]). `V ≤ 0` is inside the satisfaction set.
//! - **Gradient** `∇V(z, t)`: central differences of the *interpolated* value with a step of one
//!   grid spacing per axis, `(V(z + Δ_i e_i) − V(z − Δ_i e_i)) / 2Δ_i`. On a node this is the
//!   grid's central difference, i.e. the solver's first-order `p̄ = (p⁻ + p⁺)/2`. Periodic axes
//!   wrap; on a bounded axis the points are clamped into `[lo, hi]` (one-sided at the edge).
//! - **Time derivative** `∂V/∂t`: the slope of the sample interval containing `t`,
//!   `(V(z, t_{k+1}) − V(z, t_k)) / step` (the last interval at the horizon).
//! - **Optimal input**: bang-bang per component, as the solver's Hamiltonian: with
//!   `b = ∇V·G(z)`, `u_j = lo_j` if `b_j > 0`, else `hi_j` (ties go to `hi`).
//! - **Admissible inputs**: the safe-control half-space for control-affine dynamics,
//!   `∂V/∂t + ∇V·(f(z) + G(z)u) + max_w ∇V·H(z)w ≤ −γ·V(z, t)`, intersected with the input
//!   box. `γ = 0` is the standard condition (the value does not increase along the
//!   trajectory); `γ > 0` is the least-restrictive relaxation that lets the value rise while
//!   the state is strictly inside (`V < 0`) and tightens to `γ = 0` on the boundary. Writing the
//!   condition as `a + b·u ≤ 0` (`a` collects everything that does not depend on `u`),
//!   [`ControlQuery::intervals`] reports, for each input `j`, the **exact interval of `u_j`
//!   with every other input held at its optimal value** (`None` when that interval is empty,
//!   e.g. through discretization error at the boundary); when there is a single input this is
//!   exactly the half-space intersected with the box. [`ControlQuery::margin`] is
//!   `min_{u ∈ box} (a + b·u) = a + b·u*`: the set is non-empty iff `margin ≤ 0`.
//!
//! The dynamics are re-evaluated at `z` from the model ([`eval_dynamics`]), not read from the
//! grid tables, so any state inside the grid can be queried.

pub mod results;

use crate::hj::{Grid, interpolate};
use crate::model::Model;
use ndarray::{ArrayD, Axis};

/// A tube as read back from a results directory: values `[n_times, n_1, …, n_d]` and the
/// sample times.
#[derive(Clone, Debug)]
pub struct ValueTube {
    pub grid: Grid,
    pub values: ArrayD<f32>,
    pub times: Vec<f64>,
}

/// Why a query cannot be answered.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ControlError {
    #[error("the state has {found} components, the grid {expected}")]
    Dimension { expected: usize, found: usize },
    #[error("state component {axis} = {value} is outside the grid's [{lo}, {hi}]")]
    OutsideGrid { axis: usize, value: f64, lo: f64, hi: f64 },
    #[error("time {t} s is outside the tube's [{lo}, {hi}] s")]
    OutsideHorizon { t: f64, lo: f64, hi: f64 },
    #[error("the tube's shape {found:?} does not match the grid and times {expected:?}")]
    Shape { expected: Vec<usize>, found: Vec<usize> },
    #[error("the model has {model} states, the grid {grid}")]
    ModelMismatch { model: usize, grid: usize },
}

impl ValueTube {
    pub fn new(grid: Grid, values: ArrayD<f32>, times: Vec<f64>) -> Result<ValueTube, ControlError> {
        let expected: Vec<usize> = std::iter::once(times.len()).chain(grid.shape().iter().copied()).collect();
        if values.shape() != expected.as_slice() || times.is_empty() {
            return Err(ControlError::Shape { expected, found: values.shape().to_vec() });
        }
        Ok(ValueTube { grid, values, times })
    }

    /// Check that `z` lies on the grid (bounded axes) and `t` in the horizon.
    pub fn check(&self, z: &[f64], t: f64) -> Result<(), ControlError> {
        if z.len() != self.grid.dim() {
            return Err(ControlError::Dimension { expected: self.grid.dim(), found: z.len() });
        }
        for (i, a) in self.grid.axes.iter().enumerate() {
            let on_axis = a.periodic || (z[i] >= a.lo && z[i] <= a.hi);
            if !z[i].is_finite() || !on_axis {
                return Err(ControlError::OutsideGrid { axis: i, value: z[i], lo: a.lo, hi: a.hi });
            }
        }
        let (lo, hi) = (self.times[0], self.times[self.times.len() - 1]);
        if !(t >= lo && t <= hi) {
            return Err(ControlError::OutsideHorizon { t, lo, hi });
        }
        Ok(())
    }

    /// `V(z, t_k)` at sample `k`.
    pub fn at_sample(&self, z: &[f64], k: usize) -> f64 {
        interpolate(&self.grid, self.values.index_axis(Axis(0), k), z)
    }

    /// The sample interval `[k, k+1]` containing `t` and the weight of `k + 1`
    /// (`k = 0`, weight 0 for a single sample).
    fn interval(&self, t: f64) -> (usize, f64) {
        crate::hj::sample_interval(&self.times, t)
    }

    /// `V(z, t)`: multilinear in space, linear in time; NaN off the grid or horizon.
    pub fn value(&self, z: &[f64], t: f64) -> f64 {
        if self.check(z, t).is_err() {
            return f64::NAN;
        }
        let (k, w) = self.interval(t);
        let a = self.at_sample(z, k);
        if w == 0.0 {
            return a;
        }
        (1.0 - w) * a + w * self.at_sample(z, k + 1)
    }

    /// `∂V/∂t`: the slope of the sample interval containing `t` (0 for a single sample).
    pub fn time_derivative(&self, z: &[f64], t: f64) -> f64 {
        let n = self.times.len();
        if n == 1 {
            return 0.0;
        }
        let (k, _) = self.interval(t);
        (self.at_sample(z, k + 1) - self.at_sample(z, k)) / (self.times[k + 1] - self.times[k])
    }

    /// `∇V(z, t)`: central differences of the interpolated value, one grid spacing per axis
    /// (clamped into the box on bounded axes, wrapping on periodic ones).
    pub fn gradient(&self, z: &[f64], t: f64) -> Vec<f64> {
        let mut p = z.to_vec();
        let mut m = z.to_vec();
        (0..self.grid.dim())
            .map(|i| {
                let a = &self.grid.axes[i];
                let h = self.grid.spacing[i];
                let (zp, zm) = if a.periodic {
                    (z[i] + h, z[i] - h)
                } else {
                    ((z[i] + h).min(a.hi), (z[i] - h).max(a.lo))
                };
                p[i] = zp;
                m[i] = zm;
                let g = (self.value(&p, t) - self.value(&m, t)) / (zp - zm);
                p[i] = z[i];
                m[i] = z[i];
                g
            })
            .collect()
    }
}

/// `f(z)`, `G(z)` (`g[i][j]`), `H(z)` (`h[i][k]`) of `model` at the state `z`.
#[derive(Clone, Debug, PartialEq)]
pub struct DynamicsAt {
    pub f: Vec<f64>,
    pub g: Vec<Vec<f64>>,
    pub h: Vec<Vec<f64>>,
}

/// Evaluate the model's affine dynamics at `z`.
pub fn eval_dynamics(model: &Model, z: &[f64]) -> DynamicsAt {
    let dy = &model.dynamics;
    DynamicsAt {
        f: dy.f.iter().map(|e| e.eval(z)).collect(),
        g: dy.g.iter().map(|row| row.iter().map(|e| e.eval(z)).collect()).collect(),
        h: dy.h.iter().map(|row| row.iter().map(|e| e.eval(z)).collect()).collect(),
    }
}

impl DynamicsAt {
    /// `ż = f + G u + H w`.
    pub fn rate(&self, u: &[f64], w: &[f64]) -> Vec<f64> {
        (0..self.f.len())
            .map(|i| {
                self.f[i]
                    + self.g[i].iter().zip(u).map(|(g, u)| g * u).sum::<f64>()
                    + self.h[i].iter().zip(w).map(|(h, w)| h * w).sum::<f64>()
            })
            .collect()
    }
}

/// Everything a query at `(z, t)` reports.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ControlQuery {
    pub value: f64,
    /// `value ≤ 0`.
    pub inside: bool,
    pub time_derivative: f64,
    pub gradient: Vec<f64>,
    /// The bang-bang optimal input (control minimizes `∇V·G u`).
    pub optimal: Vec<f64>,
    /// The worst-case disturbance (maximizes `∇V·H w`).
    pub disturbance: Vec<f64>,
    /// `b = ∇V·G`: the half-space's normal in input space.
    pub normal: Vec<f64>,
    /// `a`: the half-space's offset (`a + b·u ≤ 0`), including `γ·V`.
    pub offset: f64,
    /// `a + b·u*`: the admissible set is non-empty iff this is `≤ 0`.
    pub margin: f64,
    /// Per input: the admissible interval of `u_j` with the others at their optimal values.
    pub intervals: Vec<Option<[f64; 2]>>,
    pub gamma: f64,
}

/// Bang-bang input per component: `lo` where `coef > 0`, else `hi` (ties → `hi`).
pub fn bang_bang(coef: &[f64], bounds: &[(f64, f64)]) -> Vec<f64> {
    coef.iter().zip(bounds).map(|(&c, &(lo, hi))| if c > 0.0 { lo } else { hi }).collect()
}

/// The optimal control at `(z, t)` alone (what the closed loop evaluates every step).
pub fn optimal_input(model: &Model, tube: &ValueTube, z: &[f64], t: f64) -> Vec<f64> {
    let grad = tube.gradient(z, t);
    let dy = eval_dynamics(model, z);
    let b = normal(&dy, &grad, model.inputs.len());
    let bounds: Vec<(f64, f64)> = model.inputs.iter().map(|u| (u.lo, u.hi)).collect();
    bang_bang(&b, &bounds)
}

fn normal(dy: &DynamicsAt, grad: &[f64], m: usize) -> Vec<f64> {
    (0..m)
        .map(|j| grad.iter().zip(&dy.g).map(|(p, row)| p * row.get(j).copied().unwrap_or(0.0)).sum())
        .collect()
}

/// Value, derivatives, optimal input and admissible intervals at `(z, t)` (see the module
/// docs); `gamma ≥ 0` is the relaxation rate of the safe-control condition.
pub fn query(
    model: &Model,
    tube: &ValueTube,
    z: &[f64],
    t: f64,
    gamma: f64,
) -> Result<ControlQuery, ControlError> {
    if model.dim() != tube.grid.dim() {
        return Err(ControlError::ModelMismatch { model: model.dim(), grid: tube.grid.dim() });
    }
    tube.check(z, t)?;
    let value = tube.value(z, t);
    let dvdt = tube.time_derivative(z, t);
    let grad = tube.gradient(z, t);
    let dy = eval_dynamics(model, z);
    let b = normal(&dy, &grad, model.inputs.len());
    let c: Vec<f64> = (0..model.disturbances.len())
        .map(|k| grad.iter().zip(&dy.h).map(|(p, row)| p * row.get(k).copied().unwrap_or(0.0)).sum())
        .collect();
    let ubounds: Vec<(f64, f64)> = model.inputs.iter().map(|u| (u.lo, u.hi)).collect();
    let optimal = bang_bang(&b, &ubounds);
    // The disturbance maximizes: hi where c > 0, else lo.
    let disturbance: Vec<f64> =
        c.iter().zip(&model.disturbances).map(|(&ck, w)| if ck > 0.0 { w.hi } else { w.lo }).collect();
    let drift: f64 = grad.iter().zip(&dy.f).map(|(p, f)| p * f).sum();
    let dist: f64 = c.iter().zip(&disturbance).map(|(c, w)| c * w).sum();
    let offset = dvdt + drift + dist + gamma * value;
    let bu: Vec<f64> = b.iter().zip(&optimal).map(|(b, u)| b * u).collect();
    let margin = offset + bu.iter().sum::<f64>();
    let intervals = (0..b.len())
        .map(|j| {
            let (lo, hi) = ubounds[j];
            // a + Σ_{i≠j} b_i u*_i + b_j u_j ≤ 0.
            let rest = margin - bu[j];
            let bj = b[j];
            if bj == 0.0 {
                return (rest <= 0.0).then_some([lo, hi]);
            }
            let bound = -rest / bj;
            let (l, h) = if bj > 0.0 { (lo, hi.min(bound)) } else { (lo.max(bound), hi) };
            (l <= h).then_some([l, h])
        })
        .collect();
    Ok(ControlQuery {
        value,
        inside: value <= 0.0,
        time_derivative: dvdt,
        gradient: grad,
        optimal,
        disturbance,
        normal: b,
        offset,
        margin,
        intervals,
        gamma,
    })
}

#[cfg(test)]
mod tests;
