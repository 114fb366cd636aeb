//! The fused stage kernel: one pass over the grid per Runge-Kutta stage computes, for every
//! node, the upwind derivatives along all axes, the Hamiltonian at `p̄` with the bang-bang
//! optimal input, the Lax-Friedrichs dissipation and the stage's update
//!
//! ```text
//! out = c0·base + c1·(W + Δτ·HPP(H(z, p̄) + ½ Σ_i α_i (p⁺_i − p⁻_i)))      (backward in time)
//! ```
//!
//! (optionally followed by the value post-processor `max(min(out, l), g)`). The grid is walked
//! row by row along the contiguous last axis; rows are split into fixed chunks processed in
//! parallel with rayon, each chunk with its own preallocated scratch, so there is no
//! allocation per step and the result does not depend on the number of threads (every node
//! is computed by the same arithmetic, and no reduction crosses rows).

use super::Real;
use super::dynamics::{Coef, Dynamics, RowCoef};
use super::stencil::{MAX_G, MAX_ROWS, Stencil};
use rayon::prelude::*;

/// Geometry of the row walk.
#[derive(Clone, Debug)]
pub(crate) struct Layout<T> {
    pub shape: Vec<usize>,
    /// Row stride (in rows) of each outer axis.
    pub row_strides: Vec<usize>,
    pub periodic: Vec<bool>,
    pub inv_dx: Vec<T>,
    /// Rows per parallel chunk.
    pub chunk_rows: usize,
}

impl<T: Real> Layout<T> {
    pub fn new(shape: &[usize], periodic: &[bool], spacing: &[f64]) -> Layout<T> {
        let d = shape.len();
        let mut row_strides = vec![1usize; d.saturating_sub(1)];
        for a in (0..d.saturating_sub(2)).rev() {
            row_strides[a] = row_strides[a + 1] * shape[a + 1];
        }
        let n = shape[d - 1];
        let rows: usize = shape[..d - 1].iter().product();
        // About 2048 nodes per chunk, and at least 64 chunks when the grid is large enough.
        let chunk_rows = (2048 / n).clamp(1, rows.div_ceil(64).max(1));
        Layout {
            shape: shape.to_vec(),
            row_strides,
            periodic: periodic.to_vec(),
            inv_dx: spacing.iter().map(|&h| T::from_f64(1.0 / h)).collect(),
            chunk_rows,
        }
    }

    pub fn n(&self) -> usize {
        self.shape[self.shape.len() - 1]
    }

    pub fn rows(&self) -> usize {
        self.shape[..self.shape.len() - 1].iter().product()
    }

    pub fn num_chunks(&self) -> usize {
        self.rows().div_ceil(self.chunk_rows)
    }
}

/// Per-chunk scratch rows (length `n` each, except `pad`).
#[derive(Clone, Debug)]
pub(crate) struct Scratch<T> {
    pad: Vec<T>,
    ghosts: Vec<T>,
    pb: Vec<T>,
    dp: Vec<T>,
    ham: Vec<T>,
    diss: Vec<T>,
    su: Vec<T>,
    sw: Vec<T>,
    outer: Vec<usize>,
}

impl<T: Real> Scratch<T> {
    pub fn new(lay: &Layout<T>, nu: usize, nw: usize) -> Scratch<T> {
        let n = lay.n();
        Scratch {
            pad: vec![T::ZERO; n + 2 * MAX_G],
            ghosts: vec![T::ZERO; MAX_ROWS * n],
            pb: vec![T::ZERO; n],
            dp: vec![T::ZERO; n],
            ham: vec![T::ZERO; n],
            diss: vec![T::ZERO; n],
            su: vec![T::ZERO; nu.max(1) * n],
            sw: vec![T::ZERO; nw.max(1) * n],
            outer: vec![0; lay.shape.len()],
        }
    }
}

/// The coefficients of one stage: `out = c0·base + c1·(w + dt·rhs)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StageCoefs<T> {
    pub c0: T,
    pub c1: T,
    pub dt: T,
    /// Apply the BRT Hamiltonian post-processor `min(·, 0)`.
    pub brt: bool,
}

/// The value post-processor fused into the last stage: `max(min(out, l), g)`.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Post<'a, T> {
    pub target: Option<&'a [T]>,
    pub constraint: Option<&'a [T]>,
}

/// Run one stage over the whole grid. `w` is the field whose derivatives are taken, `base`
/// the field of the convex combination, `out` the destination (all of the grid's size).
#[allow(clippy::too_many_arguments)]
pub(crate) fn stage<T: Real, S: Stencil>(
    lay: &Layout<T>,
    dy: &Dynamics<T>,
    w: &[T],
    base: &[T],
    k: StageCoefs<T>,
    post: Post<'_, T>,
    out: &mut [T],
    scratch: &mut [Scratch<T>],
) {
    let n = lay.n();
    let chunk = lay.chunk_rows * n;
    out.par_chunks_mut(chunk).zip(scratch.par_iter_mut()).enumerate().for_each(|(c, (out, sc))| {
        let r0 = c * lay.chunk_rows;
        // Outer multi-index of the first row of the chunk.
        let mut rem = r0;
        for a in 0..lay.row_strides.len() {
            sc.outer[a] = rem / lay.row_strides[a];
            rem %= lay.row_strides[a];
        }
        for (i, o) in out.chunks_mut(n).enumerate() {
            let r = r0 + i;
            row::<T, S>(lay, dy, w, base, k, post, r, o, sc);
            // Odometer increment of the outer index.
            for a in (0..lay.row_strides.len()).rev() {
                sc.outer[a] += 1;
                if sc.outer[a] < lay.shape[a] {
                    break;
                }
                sc.outer[a] = 0;
            }
        }
    });
}

#[inline(always)]
fn add_product<T: Real>(acc: &mut [T], p: &[T], c: RowCoef<'_, T>) {
    let n = acc.len();
    let p = &p[..n];
    match c {
        RowCoef::Zero => {}
        RowCoef::Scalar(s) => {
            for j in 0..n {
                acc[j] += p[j] * s;
            }
        }
        RowCoef::Slice(s) => {
            let s = &s[..n];
            for j in 0..n {
                acc[j] += p[j] * s[j];
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn row<T: Real, S: Stencil>(
    lay: &Layout<T>,
    dy: &Dynamics<T>,
    w: &[T],
    base: &[T],
    k: StageCoefs<T>,
    post: Post<'_, T>,
    r: usize,
    out: &mut [T],
    sc: &mut Scratch<T>,
) {
    let n = lay.n();
    let d = lay.shape.len();
    let g = S::G;
    let Scratch { pad, ghosts, pb, dp, ham, diss, su, sw, outer } = sc;
    let outer = &outer[..d - 1];
    let me = &w[r * n..(r + 1) * n];
    ham.fill(T::ZERO);
    diss.fill(T::ZERO);
    su.fill(T::ZERO);
    sw.fill(T::ZERO);
    let nu = dy.controls.len();
    let nw = dy.disturbances.len();

    let accumulate =
        |axis: usize, pb: &[T], dp: &[T], ham: &mut [T], diss: &mut [T], su: &mut [T], sw: &mut [T]| {
            add_product(ham, pb, dy.f[axis].row(outer, n));
            add_product(diss, dp, dy.alpha[axis].row(outer, n));
            for (j, col) in dy.controls.iter().enumerate() {
                add_product(&mut su[j * n..(j + 1) * n], pb, col.coef[axis].row(outer, n));
            }
            for (j, col) in dy.disturbances.iter().enumerate() {
                add_product(&mut sw[j * n..(j + 1) * n], pb, col.coef[axis].row(outer, n));
            }
        };

    // Outer axes: neighbour rows are whole rows of `w` (or wrapped rows, or ghost rows).
    for a in 0..d - 1 {
        if matches!(dy.f[a], Coef::Zero)
            && matches!(dy.alpha[a], Coef::Zero)
            && dy.controls.iter().all(|c| matches!(c.coef[a], Coef::Zero))
            && dy.disturbances.iter().all(|c| matches!(c.coef[a], Coef::Zero))
        {
            continue; // no transport along this axis
        }
        let ia = outer[a] as isize;
        let na = lay.shape[a] as isize;
        let rs = lay.row_strides[a] as isize;
        let row_at = |idx: isize| -> &[T] {
            let rr = (r as isize + (idx - ia) * rs) as usize;
            &w[rr * n..(rr + 1) * n]
        };
        // Ghost rows first (they need mutable scratch), then the row table.
        for m in -(g as isize)..=(g as isize) {
            let kk = ia + m;
            if (0..na).contains(&kk) || lay.periodic[a] {
                continue;
            }
            let (e0, e1, j) = if kk < 0 {
                (row_at(0), row_at(1), -kk)
            } else {
                (row_at(na - 1), row_at(na - 2), kk - na + 1)
            };
            let slot = (m + g as isize) as usize;
            let gr = &mut ghosts[slot * n..(slot + 1) * n];
            let jf = T::from_f64(j as f64);
            for t in 0..n {
                gr[t] = e0[t] + e0[t].sign0() * (e1[t] - e0[t]).abs() * jf;
            }
        }
        let mut rows: [&[T]; MAX_ROWS] = [me; MAX_ROWS];
        for m in -(g as isize)..=(g as isize) {
            let kk = ia + m;
            let slot = (m + g as isize) as usize;
            rows[slot] = if (0..na).contains(&kk) {
                row_at(kk)
            } else if lay.periodic[a] {
                row_at(kk.rem_euclid(na))
            } else {
                &ghosts[slot * n..(slot + 1) * n]
            };
        }
        S::row(&rows, lay.inv_dx[a], pb, dp);
        accumulate(a, pb, dp, ham, diss, su, sw);
    }

    // Last axis: a padded copy of the row.
    {
        let a = d - 1;
        let pad = &mut pad[..n + 2 * g];
        pad[g..g + n].copy_from_slice(me);
        for j in 1..=g {
            if lay.periodic[a] {
                pad[g - j] = me[(n as isize - j as isize).rem_euclid(n as isize) as usize];
                pad[g + n - 1 + j] = me[(j - 1) % n];
            } else {
                let jf = T::from_f64(j as f64);
                pad[g - j] = me[0] + me[0].sign0() * (me[1] - me[0]).abs() * jf;
                pad[g + n - 1 + j] = me[n - 1] + me[n - 1].sign0() * (me[n - 1] - me[n - 2]).abs() * jf;
            }
        }
        let pad: &[T] = pad;
        let mut rows: [&[T]; MAX_ROWS] = [me; MAX_ROWS];
        for (slot, rw) in rows.iter_mut().enumerate().take(2 * g + 1) {
            *rw = &pad[slot..slot + n];
        }
        S::row(&rows, lay.inv_dx[a], pb, dp);
        accumulate(a, pb, dp, ham, diss, su, sw);
    }

    // Bang-bang inputs at p̄: a minimizing control takes lo where (p̄ᵀG)_j > 0, else hi (ties
    // give hi); a maximizing disturbance takes lo where (p̄ᵀH)_k < 0, else hi.
    for (j, col) in dy.controls.iter().enumerate().take(nu) {
        let s = &su[j * n..(j + 1) * n];
        for t in 0..n {
            ham[t] += s[t] * if s[t] > T::ZERO { col.lo } else { col.hi };
        }
    }
    for (j, col) in dy.disturbances.iter().enumerate().take(nw) {
        let s = &sw[j * n..(j + 1) * n];
        for t in 0..n {
            ham[t] += s[t] * if s[t] < T::ZERO { col.lo } else { col.hi };
        }
    }
    let half = T::from_f64(0.5);
    let b = &base[r * n..(r + 1) * n];
    let (ham, diss) = (&ham[..n], &diss[..n]);
    for t in 0..n {
        let mut h = ham[t] + diss[t] * half;
        if k.brt {
            h = h.min(T::ZERO);
        }
        out[t] = k.c0 * b[t] + k.c1 * (me[t] + k.dt * h);
    }
    if let Some(l) = post.target {
        let l = &l[r * n..(r + 1) * n];
        for t in 0..n {
            out[t] = out[t].min(l[t]);
        }
    }
    if let Some(gc) = post.constraint {
        let gc = &gc[r * n..(r + 1) * n];
        for t in 0..n {
            out[t] = out[t].max(gc[t]);
        }
    }
}
