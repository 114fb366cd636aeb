//! The model's dynamics `ż = f(z) + G(z) u + H(z) w` evaluated **once** onto the grid.
//!
//! Each coefficient (`f_i`, `G_ij`, `H_ik`) and each dissipation coefficient `α_i` is stored
//! over only the axes it depends on (`Expr::states`) plus the two plane axes the kernel walks
//! (the last two), e.g. `v·cos θ` as a `n_v × n_θ` table: the tables are tiny, stay in cache,
//! and the hot loop reads one contiguous slice per plane, or one broadcast constant. No
//! expression interpreter runs in the time-stepping loop.

use super::error::DynTerm;
use super::{Dissipation, Grid, Real, SolveError};
use crate::model::{Expr, Model};

/// One coefficient over the grid, stored over the axes it depends on.
#[derive(Clone, Debug, PartialEq)]
pub enum Coef<T> {
    Zero,
    Const(T),
    /// `data` is C-order over the dependent axes, which always include the plane axes (the
    /// last two grid axes); `strides[a]` is the element stride of grid axis `a` in `data` (0
    /// for axes it does not depend on). A plane (fixed outer indices) is a contiguous slice.
    /// `kernel::PAD` zeros follow the values, so a plane can be read in whole blocks.
    Table {
        data: Vec<T>,
        strides: Vec<usize>,
    },
}

/// A coefficient over one plane (fixed outer indices, all of the plane axes).
#[derive(Clone, Copy, Debug)]
pub enum RowCoef<'a, T> {
    Zero,
    Scalar(T),
    Slice(&'a [T]),
}

impl<T: Real> Coef<T> {
    /// Tabulate a function of the state over the axes in `deps` plus the grid's plane axes
    /// (the last two, or the only one), so that every plane is one contiguous slice.
    fn tabulate(grid: &Grid, deps: &[usize], mut f: impl FnMut(&[f64]) -> f64) -> Result<Coef<T>, Vec<f64>> {
        let d = grid.dim();
        let mut deps = deps.to_vec();
        deps.extend(d.saturating_sub(2)..d);
        deps.sort_unstable();
        deps.dedup();
        let mut strides = vec![0; d];
        let mut size = 1;
        for &a in deps.iter().rev() {
            strides[a] = size;
            size *= grid.shape()[a];
        }
        let mut data = Vec::with_capacity(size);
        let mut z = vec![0.0; d];
        let mut idx = vec![0usize; deps.len()];
        for _ in 0..size {
            for (k, &a) in deps.iter().enumerate() {
                z[a] = grid.coords[a][idx[k]];
            }
            let v = f(&z);
            if !v.is_finite() {
                return Err(z);
            }
            data.push(T::from_f64(v));
            for k in (0..deps.len()).rev() {
                idx[k] += 1;
                if idx[k] < grid.shape()[deps[k]] {
                    break;
                }
                idx[k] = 0;
            }
        }
        // Room for the kernel's last block (see `kernel::PAD`).
        data.resize(size + super::kernel::PAD, T::ZERO);
        Ok(Coef::Table { data, strides })
    }

    fn from_expr(
        grid: &Grid,
        e: &Expr,
        scale: f64,
        row: usize,
        term: DynTerm,
    ) -> Result<Coef<T>, SolveError> {
        let err = |state| SolveError::NonFiniteDynamics { row, term, state, axes: e.states() };
        match e.as_const() {
            Some(c) if c * scale == 0.0 => Ok(Coef::Zero),
            Some(c) if (c * scale).is_finite() => Ok(Coef::Const(T::from_f64(c * scale))),
            Some(_) => Err(err(vec![])),
            None => Self::tabulate(grid, &e.states(), |z| scale * e.eval(z)).map_err(err),
        }
    }

    /// This coefficient over the plane with outer indices `outer` (one per non-plane axis);
    /// `len` is the plane's size, or the kernel's padded plane (which reads on into the next
    /// plane, or the zeros past the table).
    #[inline]
    pub fn plane(&self, outer: &[usize], len: usize) -> RowCoef<'_, T> {
        match self {
            Coef::Zero => RowCoef::Zero,
            Coef::Const(c) => RowCoef::Scalar(*c),
            Coef::Table { data, strides } => {
                let base: usize = outer.iter().zip(strides).map(|(i, s)| i * s).sum();
                RowCoef::Slice(&data[base..base + len])
            }
        }
    }

    /// The value at the node with multi-index `idx` (`f64`).
    pub fn at(&self, idx: &[usize]) -> f64 {
        match self {
            Coef::Zero => 0.0,
            Coef::Const(c) => c.to_f64(),
            Coef::Table { data, strides, .. } => {
                data[idx.iter().zip(strides).map(|(i, s)| i * s).sum::<usize>()].to_f64()
            }
        }
    }
}

/// An input (control or disturbance) column: its coefficients in every state equation and its
/// bounds.
#[derive(Clone, Debug, PartialEq)]
pub struct InputColumn<T> {
    /// `coef[i]` = `G_ij` (or `H_ik`) for state `i`.
    pub coef: Vec<Coef<T>>,
    pub lo: T,
    pub hi: T,
}

/// Dynamics tabulated on one grid, with the dissipation coefficients and the CFL rate.
#[derive(Clone, Debug, PartialEq)]
pub struct Dynamics<T> {
    pub f: Vec<Coef<T>>,
    /// Control columns (minimizing).
    pub controls: Vec<InputColumn<T>>,
    /// Disturbance columns (maximizing).
    pub disturbances: Vec<InputColumn<T>>,
    /// Lax-Friedrichs coefficients `α_i(z)`.
    pub alpha: Vec<Coef<T>>,
    /// `max_z Σ_i α_i(z) / Δ_i` (1/s): the CFL time step is `cfl / rate`.
    pub cfl_rate: f64,
    /// Whether `f, G, H` were negated (forward tubes solve the time-reversed dynamics).
    pub reversed: bool,
    /// The solver's internal axis order: internal axis `k` is state axis `perm[k]`. The
    /// longest axis is moved last (contiguous) so the kernel's vectorized rows are long; the
    /// solver permutes inputs and outputs, callers always see state order.
    pub perm: Vec<usize>,
    /// The grid in internal axis order (the tables above are over it).
    pub internal: Grid,
}

/// The internal axis order for a grid shape: all axes in order except the longest (the last
/// one among ties), which goes last.
pub(crate) fn internal_order(shape: &[usize]) -> Vec<usize> {
    let d = shape.len();
    let mut last = d - 1;
    for a in (0..d).rev() {
        if shape[a] > shape[last] {
            last = a;
        }
    }
    let mut perm: Vec<usize> = (0..d).filter(|&a| a != last).collect();
    perm.push(last);
    perm
}

fn remap(e: &Expr, inv: &[usize]) -> Expr {
    match e {
        Expr::Const(c) => Expr::Const(*c),
        Expr::State(i) => Expr::State(inv[*i]),
        Expr::Unary(op, a) => Expr::Unary(*op, Box::new(remap(a, inv))),
        Expr::Binary(op, a, b) => Expr::Binary(*op, Box::new(remap(a, inv)), Box::new(remap(b, inv))),
    }
}

impl<T: Real> Dynamics<T> {
    /// An upper bound of the planar speed `|(ż_x, ż_y)|` over the grid nodes and every input and
    /// disturbance in their bounds: `max_z hypot(α_x(z), α_y(z))`, since `α_i(z)` bounds `|ż_i|`
    /// at `z` (`x`, `y` are state axes).
    pub fn max_planar_speed(&self, [x, y]: [usize; 2]) -> f64 {
        let k = |a: usize| self.perm.iter().position(|&p| p == a).unwrap_or(a);
        let (ax, ay) = (&self.alpha[k(x)], &self.alpha[k(y)]);
        let shape = self.internal.shape();
        let mut idx = vec![0usize; shape.len()];
        let mut best = 0.0f64;
        for _ in 0..self.internal.num_nodes() {
            best = best.max(ax.at(&idx).hypot(ay.at(&idx)));
            for a in (0..idx.len()).rev() {
                idx[a] += 1;
                if idx[a] < shape[a] {
                    break;
                }
                idx[a] = 0;
            }
        }
        best
    }

    /// Tabulate `model`'s dynamics on `grid` with the reference's global Lax-Friedrichs
    /// coefficients `α_i = |f_i| + Σ_j |G_ij| max|u_j| + Σ_k |H_ik| max|w_k|`.
    pub fn new(model: &Model, grid: &Grid) -> Result<Dynamics<T>, SolveError> {
        Self::build(model, grid, Dissipation::Global, false)
    }

    /// As [`Dynamics::new`], choosing the dissipation and whether to reverse time
    /// (`ż = −f − G u − H w`, for forward tubes).
    pub fn build(
        model: &Model,
        grid: &Grid,
        dissipation: Dissipation,
        reversed: bool,
    ) -> Result<Dynamics<T>, SolveError> {
        let d = grid.dim();
        let dy = &model.dynamics;
        if model.dim() != d || dy.f.len() != d || dy.g.len() != d || dy.h.len() != d {
            return Err(SolveError::DimensionMismatch { grid: d, model: model.dim() });
        }
        let perm = internal_order(grid.shape());
        let mut inv = vec![0; d];
        for (k, &a) in perm.iter().enumerate() {
            inv[a] = k;
        }
        let spec = crate::model::GridSpec { axes: perm.iter().map(|&a| grid.axes[a].clone()).collect() };
        let internal = Grid::new(&spec)?;
        let mut pm = model.clone();
        pm.states = perm.iter().map(|&a| model.states[a].clone()).collect();
        pm.dynamics = crate::model::AffineDynamics {
            f: perm.iter().map(|&a| remap(&dy.f[a], &inv)).collect(),
            g: perm.iter().map(|&a| dy.g[a].iter().map(|e| remap(e, &inv)).collect()).collect(),
            h: perm.iter().map(|&a| dy.h[a].iter().map(|e| remap(e, &inv)).collect()).collect(),
        };
        let mut out = Self::build_internal(&pm, &internal, dissipation, reversed)
            .map_err(|e| e.to_state_order(&perm))?;
        out.perm = perm;
        out.internal = internal;
        Ok(out)
    }

    fn build_internal(
        model: &Model,
        grid: &Grid,
        dissipation: Dissipation,
        reversed: bool,
    ) -> Result<Dynamics<T>, SolveError> {
        let d = grid.dim();
        let dy = &model.dynamics;
        let s = if reversed { -1.0 } else { 1.0 };
        for b in model.inputs.iter().chain(&model.disturbances) {
            if !(b.lo.is_finite() && b.hi.is_finite() && b.lo <= b.hi) {
                return Err(SolveError::BadInputBounds { name: b.name.clone(), lo: b.lo, hi: b.hi });
            }
        }
        let f = (0..d)
            .map(|i| Coef::from_expr(grid, &dy.f[i], s, i, DynTerm::Drift))
            .collect::<Result<Vec<_>, _>>()?;
        let column = |rows: &Vec<Vec<Expr>>, j: usize, b: &crate::model::BoundedVar, term: DynTerm| {
            let coef = (0..d)
                .map(|i| match rows[i].get(j) {
                    Some(e) => Coef::from_expr(grid, e, s, i, term),
                    None => Ok(Coef::Zero),
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok::<_, SolveError>(InputColumn { coef, lo: T::from_f64(b.lo), hi: T::from_f64(b.hi) })
        };
        let controls = (0..model.inputs.len())
            .map(|j| column(&dy.g, j, &model.inputs[j], DynTerm::Control(j)))
            .collect::<Result<Vec<_>, _>>()?;
        let disturbances = (0..model.disturbances.len())
            .map(|k| column(&dy.h, k, &model.disturbances[k], DynTerm::Disturbance(k)))
            .collect::<Result<Vec<_>, _>>()?;

        // α_i over the union of the axes of row i's expressions, evaluated in f64.
        let mut alpha = Vec::with_capacity(d);
        let bounds = |vars: &[crate::model::BoundedVar]| -> Vec<(f64, f64)> {
            vars.iter().map(|b| (b.lo, b.hi)).collect()
        };
        let (ub, wb) = (bounds(&model.inputs), bounds(&model.disturbances));
        for i in 0..d {
            let gi: Vec<&Expr> = dy.g[i].iter().take(ub.len()).collect();
            let hi: Vec<&Expr> = dy.h[i].iter().take(wb.len()).collect();
            let mut deps = dy.f[i].states();
            gi.iter().chain(&hi).for_each(|e| deps.extend(e.states()));
            deps.sort_unstable();
            deps.dedup();
            let a = Coef::tabulate(grid, &deps, |z| {
                let fi = dy.f[i].eval(z);
                let terms = gi.iter().zip(&ub).chain(hi.iter().zip(&wb));
                match dissipation {
                    Dissipation::Global => {
                        fi.abs()
                            + terms.map(|(e, (lo, hi))| e.eval(z).abs() * lo.abs().max(hi.abs())).sum::<f64>()
                    }
                    Dissipation::Local => {
                        // max over the input box of |f_i + G_i u + H_i w|: centre plus radius.
                        let (mut c, mut r) = (fi, 0.0);
                        for (e, (lo, hi)) in terms {
                            let g = e.eval(z);
                            c += g * (lo + hi) / 2.0;
                            r += g.abs() * (hi - lo) / 2.0;
                        }
                        c.abs() + r
                    }
                }
            })
            .map_err(|state| SolveError::NonFiniteDynamics {
                row: i,
                term: DynTerm::Dissipation,
                state,
                axes: deps.clone(),
            })?;
            // Always a plane-expanded table (even when constant), so the kernel fuses the
            // dissipation into its stencil loop.
            alpha.push(a);
        }

        // max_z Σ α_i/Δ_i over the union of all α axes.
        let mut deps: Vec<usize> = Vec::new();
        for i in 0..d {
            deps.extend(dy.f[i].states());
            dy.g[i].iter().chain(&dy.h[i]).for_each(|e| deps.extend(e.states()));
        }
        deps.sort_unstable();
        deps.dedup();
        let mut rate = 0.0f64;
        let mut idx_full = vec![0usize; d];
        let size: usize = deps.iter().map(|&a| grid.shape()[a]).product();
        let mut idx = vec![0usize; deps.len()];
        for _ in 0..size {
            for (k, &a) in deps.iter().enumerate() {
                idx_full[a] = idx[k];
            }
            let r: f64 = (0..d).map(|i| alpha[i].at(&idx_full) / grid.spacing[i]).sum();
            rate = rate.max(r);
            for k in (0..deps.len()).rev() {
                idx[k] += 1;
                if idx[k] < grid.shape()[deps[k]] {
                    break;
                }
                idx[k] = 0;
            }
        }
        Ok(Dynamics {
            f,
            controls,
            disturbances,
            alpha,
            cfl_rate: rate,
            reversed,
            perm: (0..d).collect(),
            internal: grid.clone(),
        })
    }
}
