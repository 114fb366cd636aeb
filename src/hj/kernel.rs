//! The fused stage kernel: one pass over the grid per Runge-Kutta stage computes, for every
//! node, the upwind derivatives along all axes, the Hamiltonian at `p̄` with the bang-bang
//! optimal input, the Lax-Friedrichs dissipation and the stage's update
//!
//! ```text
//! out = c0·base + c1·(W + Δτ·HPP(H(z, p̄) + ½ Σ_i α_i (p⁺_i − p⁻_i)))      (backward in time)
//! ```
//!
//! (optionally followed by the value post-processor `max(min(out, l), g)`). The grid is walked
//! plane by plane: a plane is the contiguous block of the last two axes (fixed indices of the
//! others), so every loop runs over one long contiguous slice. Along an outer axis the
//! neighbours of a plane are whole planes (or wrapped planes, or ghost planes); along the
//! second-to-last axis they are row-shifted slices of a padded copy of the plane; along the
//! last axis, shifted slices of a copy padded per row. Planes are split into fixed chunks
//! processed in parallel with rayon, each with its own preallocated scratch, so there is no
//! allocation per step and the result does not depend on the number of threads (every node
//! is computed by the same arithmetic, and no reduction crosses nodes).

use super::Real;
use super::dispatch::{Isa, planes_for};
use super::dynamics::{Coef, Dynamics, RowCoef};
use super::stencil::{MAX_G, MAX_ROWS, Stencil};
use rayon::prelude::*;

/// Geometry of the plane walk.
#[derive(Clone, Debug)]
pub(crate) struct Layout<T> {
    pub shape: Vec<usize>,
    /// Plane stride (in planes) of each outer axis (all but the last two).
    pub plane_strides: Vec<usize>,
    pub periodic: Vec<bool>,
    pub inv_dx: Vec<T>,
    /// Rows per plane (the second-to-last axis; 1 for a 1-D grid) and row length.
    pub rows: usize,
    pub n: usize,
    /// Planes per parallel chunk.
    pub chunk_planes: usize,
}

impl<T: Real> Layout<T> {
    pub fn new(shape: &[usize], periodic: &[bool], spacing: &[f64]) -> Layout<T> {
        let d = shape.len();
        let outer = d.saturating_sub(2);
        let mut plane_strides = vec![1usize; outer];
        for a in (0..outer.saturating_sub(1)).rev() {
            plane_strides[a] = plane_strides[a + 1] * shape[a + 1];
        }
        let n = shape[d - 1];
        let rows = if d >= 2 { shape[d - 2] } else { 1 };
        let planes: usize = shape[..outer].iter().product();
        // About 4096 nodes per chunk, and at least 32 chunks when the grid is large enough.
        let chunk_planes = (4096 / (rows * n)).clamp(1, planes.div_ceil(32).max(1));
        Layout {
            shape: shape.to_vec(),
            plane_strides,
            periodic: periodic.to_vec(),
            inv_dx: spacing.iter().map(|&h| T::from_f64(1.0 / h)).collect(),
            rows,
            n,
            chunk_planes,
        }
    }

    /// Nodes per plane.
    pub fn plane(&self) -> usize {
        self.rows * self.n
    }

    pub fn planes(&self) -> usize {
        self.shape[..self.shape.len().saturating_sub(2)].iter().product()
    }

    pub fn num_chunks(&self) -> usize {
        self.planes().div_ceil(self.chunk_planes)
    }
}

/// Per-chunk scratch (plane-sized buffers).
#[derive(Clone, Debug)]
pub(crate) struct Scratch<T> {
    /// The plane padded along the second-to-last axis: `(rows + 2g) × n`.
    padr: Vec<T>,
    /// The plane padded along the last axis: `rows × (n + 2g)`, and derivative outputs on it.
    padc: Vec<T>,
    pbc: Vec<T>,
    dpc: Vec<T>,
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
        let (rows, n, len) = (lay.rows, lay.n, lay.plane());
        let z = T::ZERO;
        Scratch {
            padr: vec![z; (rows + 2 * MAX_G) * n],
            padc: vec![z; rows * (n + 2 * MAX_G)],
            pbc: vec![z; rows * (n + 2 * MAX_G)],
            dpc: vec![z; rows * (n + 2 * MAX_G)],
            ghosts: vec![z; MAX_ROWS * len],
            pb: vec![z; len],
            dp: vec![z; len],
            ham: vec![z; len],
            diss: vec![z; len],
            su: vec![z; nu.max(1) * len],
            sw: vec![z; nw.max(1) * len],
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
/// the field of the convex combination, `out` the destination (all of the grid's size, C-order
/// in the solver's internal axis order).
/// The chunks run in parallel, each in the instruction-set variant `isa` (see
/// [`super::dispatch`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn stage<T: Real, S: Stencil>(
    isa: Isa,
    lay: &Layout<T>,
    dy: &Dynamics<T>,
    w: &[T],
    base: &[T],
    k: StageCoefs<T>,
    post: Post<'_, T>,
    out: &mut [T],
    scratch: &mut [Scratch<T>],
) {
    let chunk = lay.chunk_planes * lay.plane();
    out.par_chunks_mut(chunk).zip(scratch.par_iter_mut()).enumerate().for_each(|(c, (out, sc))| {
        planes_for::<T, S>(isa, lay, dy, w, base, k, post, c * lay.chunk_planes, out, sc)
    });
}

/// The planes `p0, p0 + 1, ...` of one chunk (`out` holds them). Everything it calls is
/// inlined, so each instruction-set variant of it is the whole kernel in that variant.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn planes<T: Real, S: Stencil>(
    lay: &Layout<T>,
    dy: &Dynamics<T>,
    w: &[T],
    base: &[T],
    k: StageCoefs<T>,
    post: Post<'_, T>,
    p0: usize,
    out: &mut [T],
    sc: &mut Scratch<T>,
) {
    let len = lay.plane();
    let outer_dims = lay.plane_strides.len();
    let mut rem = p0;
    for a in 0..outer_dims {
        sc.outer[a] = rem / lay.plane_strides[a];
        rem %= lay.plane_strides[a];
    }
    for (i, o) in out.chunks_mut(len).enumerate() {
        plane::<T, S>(lay, dy, w, base, k, post, p0 + i, o, sc);
        for a in (0..outer_dims).rev() {
            sc.outer[a] += 1;
            if sc.outer[a] < lay.shape[a] {
                break;
            }
            sc.outer[a] = 0;
        }
    }
}

/// Which accumulators of a plane hold a value so far: bit 0 the Hamiltonian term, bit 1 the
/// dissipation, bit `2 + j` control `j`'s switching term, bit `2 + nu + k` disturbance `k`'s.
/// An accumulator's first contribution is written as `0 + p·c`, exactly what adding it to a
/// zeroed buffer gives (signed zeros included: `0 + (−0) = +0`), so no plane buffer is zeroed
/// per plane; one that no axis contributes to is zeroed at the end.
#[derive(Clone, Copy)]
struct Written(u64);

impl Written {
    /// The most accumulators the mask tracks; with more inputs every buffer is zeroed up front
    /// and counted as written.
    const MAX: usize = 64;
    const HAM: usize = 0;
    const DISS: usize = 1;

    /// Whether accumulator `bit` holds a value (beyond [`Written::MAX`]: always, as every
    /// buffer was zeroed up front).
    #[inline(always)]
    fn has(self, bit: usize) -> bool {
        bit >= Self::MAX || self.0 >> bit & 1 == 1
    }

    #[inline(always)]
    fn set(&mut self, bit: usize) {
        if bit < Self::MAX {
            self.0 |= 1 << bit;
        }
    }
}

/// `acc += p·c`, or `acc = 0 + p·c` when `acc` holds nothing yet (bit `bit` of `written`).
#[inline(always)]
fn add_product<T: Real>(acc: &mut [T], p: &[T], c: RowCoef<'_, T>, written: &mut Written, bit: usize) {
    let n = acc.len();
    let p = &p[..n];
    let first = !written.has(bit);
    match c {
        RowCoef::Zero => return,
        RowCoef::Scalar(s) if first => {
            for j in 0..n {
                acc[j] = T::ZERO + p[j] * s;
            }
        }
        RowCoef::Scalar(s) => {
            for j in 0..n {
                acc[j] += p[j] * s;
            }
        }
        RowCoef::Slice(s) if first => {
            let s = &s[..n];
            for j in 0..n {
                acc[j] = T::ZERO + p[j] * s[j];
            }
        }
        RowCoef::Slice(s) => {
            let s = &s[..n];
            for j in 0..n {
                acc[j] += p[j] * s[j];
            }
        }
    }
    written.set(bit);
}

/// The Hamiltonian terms of one axis's central gradient `pb`, and the dissipation of `dp`, the
/// jump, when given (`None`: the stencil has added the dissipation already).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn accumulate<T: Real>(
    dy: &Dynamics<T>,
    axis: usize,
    outer: &[usize],
    pb: &[T],
    dp: Option<&[T]>,
    ham: &mut [T],
    diss: &mut [T],
    su: &mut [T],
    sw: &mut [T],
    written: &mut Written,
) {
    let len = pb.len();
    add_product(ham, pb, dy.f[axis].plane(outer, len), written, Written::HAM);
    if let Some(dp) = dp {
        add_product(diss, dp, dy.alpha[axis].plane(outer, len), written, Written::DISS);
    }
    let nu = dy.controls.len();
    for (j, col) in dy.controls.iter().enumerate() {
        add_product(&mut su[j * len..(j + 1) * len], pb, col.coef[axis].plane(outer, len), written, 2 + j);
    }
    for (j, col) in dy.disturbances.iter().enumerate() {
        let bit = 2 + nu + j;
        add_product(&mut sw[j * len..(j + 1) * len], pb, col.coef[axis].plane(outer, len), written, bit);
    }
}

/// Derivatives along `axis` for a plane, accumulated into the Hamiltonian terms; the
/// dissipation is fused into the stencil loop when `α` is tabulated.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fused<T: Real, S: Stencil>(
    dy: &Dynamics<T>,
    axis: usize,
    outer: &[usize],
    nb: &[&[T]; MAX_ROWS],
    inv_dx: T,
    pb: &mut [T],
    dp: &mut [T],
    ham: &mut [T],
    diss: &mut [T],
    su: &mut [T],
    sw: &mut [T],
    written: &mut Written,
) {
    let len = pb.len();
    match dy.alpha[axis].plane(outer, len) {
        RowCoef::Slice(alpha) => {
            S::row_fused(nb, inv_dx, pb, dp, alpha, diss, !written.has(Written::DISS));
            written.set(Written::DISS);
            accumulate(dy, axis, outer, pb, None, ham, diss, su, sw, written);
        }
        _ => {
            S::row(nb, inv_dx, pb, dp);
            accumulate(dy, axis, outer, pb, Some(dp), ham, diss, su, sw, written);
        }
    }
}

/// Whether anything moves along `axis` (otherwise its derivatives are not needed).
fn moves_along<T: Real>(dy: &Dynamics<T>, axis: usize) -> bool {
    !(matches!(dy.f[axis], Coef::Zero)
        && matches!(dy.alpha[axis], Coef::Zero)
        && dy.controls.iter().all(|c| matches!(c.coef[axis], Coef::Zero))
        && dy.disturbances.iter().all(|c| matches!(c.coef[axis], Coef::Zero)))
}

/// Ghost values "extrapolated away from zero": `e0 + sign(e0)·|e1 − e0|·j`.
#[inline(always)]
fn ghost<T: Real>(out: &mut [T], e0: &[T], e1: &[T], j: usize) {
    let n = out.len();
    let (e0, e1) = (&e0[..n], &e1[..n]);
    let jf = T::from_f64(j as f64);
    for t in 0..n {
        out[t] = e0[t] + e0[t].sign0() * (e1[t] - e0[t]).abs() * jf;
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn plane<T: Real, S: Stencil>(
    lay: &Layout<T>,
    dy: &Dynamics<T>,
    w: &[T],
    base: &[T],
    k: StageCoefs<T>,
    post: Post<'_, T>,
    p: usize,
    out: &mut [T],
    sc: &mut Scratch<T>,
) {
    let d = lay.shape.len();
    let g = S::G;
    let (rows, n, len) = (lay.rows, lay.n, lay.plane());
    let Scratch { padr, padc, pbc, dpc, ghosts, pb, dp, ham, diss, su, sw, outer } = sc;
    let outer_dims = lay.plane_strides.len();
    let outer = &outer[..outer_dims];
    let me = &w[p * len..(p + 1) * len];
    let (nu, nw) = (dy.controls.len(), dy.disturbances.len());
    let mut written = Written(0);
    if 2 + nu + nw > Written::MAX {
        for buf in [&mut ham[..], &mut diss[..], &mut su[..], &mut sw[..]] {
            buf.fill(T::ZERO);
        }
        written = Written(u64::MAX);
    }

    // Outer axes: neighbours are whole planes of `w` (or wrapped planes, or ghost planes).
    for a in 0..outer_dims {
        if !moves_along(dy, a) {
            continue;
        }
        let ia = outer[a] as isize;
        let na = lay.shape[a] as isize;
        let ps = lay.plane_strides[a] as isize;
        let plane_at = |idx: isize| -> &[T] {
            let q = (p as isize + (idx - ia) * ps) as usize;
            &w[q * len..(q + 1) * len]
        };
        for m in -(g as isize)..=(g as isize) {
            let kk = ia + m;
            if (0..na).contains(&kk) || lay.periodic[a] {
                continue;
            }
            let slot = (m + g as isize) as usize;
            let gr = &mut ghosts[slot * len..(slot + 1) * len];
            if kk < 0 {
                ghost(gr, plane_at(0), plane_at(1), (-kk) as usize);
            } else {
                ghost(gr, plane_at(na - 1), plane_at(na - 2), (kk - na + 1) as usize);
            }
        }
        let mut nb: [&[T]; MAX_ROWS] = [me; MAX_ROWS];
        for m in -(g as isize)..=(g as isize) {
            let kk = ia + m;
            let slot = (m + g as isize) as usize;
            nb[slot] = if (0..na).contains(&kk) {
                plane_at(kk)
            } else if lay.periodic[a] {
                plane_at(kk.rem_euclid(na))
            } else {
                &ghosts[slot * len..(slot + 1) * len]
            };
        }
        fused::<T, S>(dy, a, outer, &nb, lay.inv_dx[a], pb, dp, ham, diss, su, sw, &mut written);
    }

    // Second-to-last axis: row-shifted slices of the plane padded with g ghost rows each side.
    if d >= 2 && moves_along(dy, d - 2) {
        let a = d - 2;
        let padr = &mut padr[..(rows + 2 * g) * n];
        padr[g * n..(g + rows) * n].copy_from_slice(me);
        for j in 1..=g {
            if lay.periodic[a] {
                let src_l = (rows as isize - j as isize).rem_euclid(rows as isize) as usize;
                let src_r = (j - 1) % rows;
                padr.copy_within((g + src_l) * n..(g + src_l + 1) * n, (g - j) * n);
                padr.copy_within((g + src_r) * n..(g + src_r + 1) * n, (g + rows - 1 + j) * n);
            } else {
                let (head, body) = padr.split_at_mut(g * n);
                let (body, tail) = body.split_at_mut(rows * n);
                ghost(&mut head[(g - j) * n..(g - j + 1) * n], &body[..n], &body[n..2 * n], j);
                ghost(
                    &mut tail[(j - 1) * n..j * n],
                    &body[(rows - 1) * n..],
                    &body[(rows - 2) * n..(rows - 1) * n],
                    j,
                );
            }
        }
        let padr: &[T] = padr;
        let mut nb: [&[T]; MAX_ROWS] = [me; MAX_ROWS];
        for (slot, r) in nb.iter_mut().enumerate().take(2 * g + 1) {
            *r = &padr[slot * n..slot * n + len];
        }
        fused::<T, S>(dy, a, outer, &nb, lay.inv_dx[a], pb, dp, ham, diss, su, sw, &mut written);
    }

    // Last axis: shifted slices of the plane padded per row; derivatives are computed on the
    // padded layout (the pad positions are discarded) and gathered back.
    if moves_along(dy, d - 1) {
        let a = d - 1;
        let w2 = n + 2 * g;
        let padc = &mut padc[..rows * w2];
        for i in 0..rows {
            let src = &me[i * n..(i + 1) * n];
            let dst = &mut padc[i * w2..(i + 1) * w2];
            dst[g..g + n].copy_from_slice(src);
            for j in 1..=g {
                if lay.periodic[a] {
                    dst[g - j] = src[(n as isize - j as isize).rem_euclid(n as isize) as usize];
                    dst[g + n - 1 + j] = src[(j - 1) % n];
                } else {
                    let jf = T::from_f64(j as f64);
                    dst[g - j] = src[0] + src[0].sign0() * (src[1] - src[0]).abs() * jf;
                    dst[g + n - 1 + j] =
                        src[n - 1] + src[n - 1].sign0() * (src[n - 1] - src[n - 2]).abs() * jf;
                }
            }
        }
        let m = rows * w2 - 2 * g;
        let padc: &[T] = padc;
        let mut nb: [&[T]; MAX_ROWS] = [me; MAX_ROWS];
        for (slot, r) in nb.iter_mut().enumerate().take(2 * g + 1) {
            *r = &padc[slot..slot + m];
        }
        S::row(&nb, lay.inv_dx[a], &mut pbc[..m], &mut dpc[..m]);
        for i in 0..rows {
            pb[i * n..(i + 1) * n].copy_from_slice(&pbc[i * w2..i * w2 + n]);
            dp[i * n..(i + 1) * n].copy_from_slice(&dpc[i * w2..i * w2 + n]);
        }
        accumulate(dy, a, outer, pb, Some(dp), ham, diss, su, sw, &mut written);
    }

    // Bang-bang inputs at p̄: a minimizing control takes lo where (p̄ᵀG)_j > 0, else hi (ties
    // give hi); a maximizing disturbance takes lo where (p̄ᵀH)_k < 0, else hi.
    // Accumulators no axis contributed to hold zero (an input that moves nothing).
    if !written.has(Written::HAM) {
        ham.fill(T::ZERO);
    }
    if !written.has(Written::DISS) {
        diss.fill(T::ZERO);
    }
    for j in 0..nu + nw {
        if !written.has(2 + j) {
            let buf = if j < nu {
                &mut su[j * len..(j + 1) * len]
            } else {
                &mut sw[(j - nu) * len..(j - nu + 1) * len]
            };
            buf.fill(T::ZERO);
        }
    }
    let ham = &mut ham[..len];
    for (j, col) in dy.controls.iter().enumerate() {
        let s = &su[j * len..(j + 1) * len];
        for t in 0..len {
            ham[t] += s[t] * if s[t] > T::ZERO { col.lo } else { col.hi };
        }
    }
    for (j, col) in dy.disturbances.iter().enumerate() {
        let s = &sw[j * len..(j + 1) * len];
        for t in 0..len {
            ham[t] += s[t] * if s[t] < T::ZERO { col.lo } else { col.hi };
        }
    }
    let half = T::from_f64(0.5);
    let b = &base[p * len..(p + 1) * len];
    let diss = &diss[..len];
    let out = &mut out[..len];
    for t in 0..len {
        let mut h = ham[t] + diss[t] * half;
        if k.brt {
            h = h.min(T::ZERO);
        }
        out[t] = k.c0 * b[t] + k.c1 * (me[t] + k.dt * h);
    }
    if let Some(l) = post.target {
        let l = &l[p * len..(p + 1) * len];
        for t in 0..len {
            out[t] = out[t].min(l[t]);
        }
    }
    if let Some(gc) = post.constraint {
        let gc = &gc[p * len..(p + 1) * len];
        for t in 0..len {
            out[t] = out[t].max(gc[t]);
        }
    }
}
