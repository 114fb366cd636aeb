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
//!
//! The derivative, accumulation and update loops run over the plane rounded up to whole blocks
//! of [`LANES`] values, so they have no scalar remainder (a remainder of up to 7 nodes per loop,
//! each costing as much as a whole vector iteration, was ≈ 15 % of the kernel on the 21 grid).
//! The values past the plane are read from the next plane (the fields, the post-processor's
//! surfaces and the coefficient tables carry [`PAD`] zeros at their end for the last one) and
//! what is computed from them is discarded: every node's arithmetic is its own, so they change
//! no node's value.

use super::Real;
use super::dispatch::{Isa, planes_for};
use super::dynamics::{Coef, Dynamics, RowCoef};
use super::stencil::{MAX_G, MAX_ROWS, Stencil, shifted_extent};
use rayon::prelude::*;

/// The kernel's loops run over whole blocks of this many values (one 512-bit vector of `f32`).
pub(crate) const LANES: usize = 16;

/// Values a field or a coefficient table carries past its end, so that the last plane can be
/// read in whole blocks of [`LANES`].
pub(crate) const PAD: usize = LANES;

/// `len` rounded up to whole blocks of [`LANES`].
pub(crate) fn padded(len: usize) -> usize {
    len.div_ceil(LANES) * LANES
}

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
    /// The plane rounded up to whole blocks ([`padded`]).
    pub lenp: usize,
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
            lenp: padded(rows * n),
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

    /// Nodes of the grid.
    pub fn nodes(&self) -> usize {
        self.planes() * self.plane()
    }

    /// The length of a field the kernel reads: the grid and [`PAD`] values after it.
    pub fn field_len(&self) -> usize {
        self.nodes() + PAD
    }

    /// Room for the last axis's rows padded for the widest stencil, `rows × (n + 2·MAX_G)`
    /// values rounded up to whole blocks: the stencil's centres (all but the first and last g
    /// values, in whole blocks) fit in it.
    fn padc_span(&self) -> usize {
        padded(self.rows * (self.n + 2 * MAX_G))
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
    /// Divided differences and smoothness terms of an in-plane axis
    /// ([`Stencil::row_shifted`]).
    dd: Vec<T>,
    ee: Vec<T>,
    ghosts: Vec<T>,
    /// The central gradient and the jump of one axis over the padded plane, and [`LANES`]
    /// values more (room for [`copy_blocks`] past the last row).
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
        let (rows, n, len) = (lay.rows, lay.n, lay.lenp);
        let z = T::ZERO;
        let span = lay.padc_span();
        // The row axis reads `padr` at stride n for the plane's nodes, the last axis `padc` at
        // stride 1 for up to `span` nodes.
        let (row_reads, row_d, row_e) = shifted_extent(len, n);
        let (col_reads, col_d, col_e) = shifted_extent(span, 1);
        Scratch {
            padr: vec![z; ((rows + 2 * MAX_G) * n + PAD).max(row_reads)],
            // `LANES` more than the loops read: the last row's copy in whole blocks
            // ([`copy_blocks`]) may run past it.
            padc: vec![z; (span + 2 * MAX_G).max(col_reads) + LANES],
            pbc: vec![z; span + LANES],
            dpc: vec![z; span + LANES],
            dd: vec![z; row_d.max(col_d)],
            ee: vec![z; row_e.max(col_e)],
            ghosts: vec![z; MAX_ROWS * len],
            pb: vec![z; len + LANES],
            dp: vec![z; len + LANES],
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
/// the field of the convex combination, `out` the destination (C-order in the solver's
/// internal axis order; `w`, `base` and the post-processor's surfaces of
/// [`Layout::field_len`], their last [`PAD`] values zero; `out` of at least the grid's size,
/// of which the first [`Layout::nodes`] values are written).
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
    let fl = lay.field_len();
    assert!(w.len() >= fl && base.len() >= fl && out.len() >= lay.nodes());
    assert!([post.target, post.constraint].iter().flatten().all(|s| s.len() >= fl));
    let chunk = lay.chunk_planes * lay.plane();
    out[..lay.nodes()].par_chunks_mut(chunk).zip(scratch.par_iter_mut()).enumerate().for_each(
        |(c, (out, sc))| planes_for::<T, S>(isa, lay, dy, w, base, k, post, c * lay.chunk_planes, out, sc),
    );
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

/// `dst[..n] = src[..n]`, in whole blocks of [`LANES`]: writes `padded(n)` values of `dst`
/// (those past `n` are `src`'s next values) and reads as many of `src`. Fixed-size copies
/// compile to vector moves; a copy of a run-time length (`copy_from_slice`) is a call to
/// `memmove`, which for the plane's short rows (11–31 values, three per row and stage) was
/// 8 % of the kernel's time on a Zen 4 CPU.
#[inline(always)]
fn copy_blocks<T: Copy>(dst: &mut [T], src: &[T], n: usize) {
    let m = padded(n);
    let (dst, src) = (&mut dst[..m], &src[..m]);
    let (dst, _) = dst.as_chunks_mut::<LANES>();
    let (src, _) = src.as_chunks::<LANES>();
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
}

/// Whether anything moves along `axis` (otherwise its derivatives are not needed).
#[inline(always)]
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
    let (rows, n, len, lenp) = (lay.rows, lay.n, lay.plane(), lay.lenp);
    let Scratch { padr, padc, pbc, dpc, dd, ee, ghosts, pb: pbx, dp: dpx, ham, diss, su, sw, outer } = sc;
    let (pb, dp) = (&mut pbx[..lenp], &mut dpx[..lenp]);
    let outer_dims = lay.plane_strides.len();
    let outer = &outer[..outer_dims];
    let me = &w[p * len..(p + 1) * len];
    // The plane and the values after it up to a whole block (see the module's notes).
    let mep = &w[p * len..p * len + lenp];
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
            &w[q * len..q * len + lenp]
        };
        for m in -(g as isize)..=(g as isize) {
            let kk = ia + m;
            if (0..na).contains(&kk) || lay.periodic[a] {
                continue;
            }
            let slot = (m + g as isize) as usize;
            let gr = &mut ghosts[slot * lenp..(slot + 1) * lenp];
            if kk < 0 {
                ghost(gr, plane_at(0), plane_at(1), (-kk) as usize);
            } else {
                ghost(gr, plane_at(na - 1), plane_at(na - 2), (kk - na + 1) as usize);
            }
        }
        let mut nb: [&[T]; MAX_ROWS] = [mep; MAX_ROWS];
        for m in -(g as isize)..=(g as isize) {
            let kk = ia + m;
            let slot = (m + g as isize) as usize;
            nb[slot] = if (0..na).contains(&kk) {
                plane_at(kk)
            } else if lay.periodic[a] {
                plane_at(kk.rem_euclid(na))
            } else {
                &ghosts[slot * lenp..(slot + 1) * lenp]
            };
        }
        fused::<T, S>(dy, a, outer, &nb, lay.inv_dx[a], pb, dp, ham, diss, su, sw, &mut written);
    }

    // Second-to-last axis: row-shifted slices of the plane padded with g ghost rows each side.
    if d >= 2 && moves_along(dy, d - 2) {
        let a = d - 2;
        // In whole blocks: what runs past the plane lands in the ghost rows, written next.
        copy_blocks(&mut padr[g * n..], &w[p * len..], len);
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
        if let RowCoef::Slice(_) = dy.alpha[a].plane(outer, lenp) {
            let mut nb: [&[T]; MAX_ROWS] = [mep; MAX_ROWS];
            for (slot, r) in nb.iter_mut().enumerate().take(2 * g + 1) {
                *r = &padr[slot * n..slot * n + lenp];
            }
            fused::<T, S>(dy, a, outer, &nb, lay.inv_dx[a], pb, dp, ham, diss, su, sw, &mut written);
        } else {
            // What `fused` does for an α that is not tabulated, on the shifted plane.
            S::row_shifted(padr, n, lay.inv_dx[a], pb, dp, dd, ee);
            accumulate(dy, a, outer, pb, Some(dp), ham, diss, su, sw, &mut written);
        }
    }

    // Last axis: shifted slices of the plane padded per row; derivatives are computed on the
    // padded layout (the pad positions are discarded) and gathered back.
    if moves_along(dy, d - 1) {
        let a = d - 1;
        let w2 = n + 2 * g;
        // Rows in order, each copied in whole blocks (its last block runs into the next row,
        // which is written after it; the last row's into the buffer's tail, never read as a
        // node), then its ghosts.
        let plane_start = p * len;
        for i in 0..rows {
            let src = &me[i * n..(i + 1) * n];
            copy_blocks(&mut padc[i * w2 + g..], &w[plane_start + i * n..], n);
            let dst = &mut padc[i * w2..(i + 1) * w2];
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
        // The stencil's centres run over all but the first and last g values of the padded
        // rows, rounded up to whole blocks (the buffer has room past its rows for that).
        let m = padded(rows * w2 - 2 * g);
        S::row_shifted(padc, 1, lay.inv_dx[a], &mut pbc[..m], &mut dpc[..m], dd, ee);
        // Back into the plane's layout, rows in order and in whole blocks as above (the last
        // row's last block into the `LANES` values past the padded plane).
        for i in 0..rows {
            copy_blocks(&mut pbx[i * n..], &pbc[i * w2..], n);
            copy_blocks(&mut dpx[i * n..], &dpc[i * w2..], n);
        }
        let (pb, dp) = (&pbx[..lenp], &dpx[..lenp]);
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
                &mut su[j * lenp..(j + 1) * lenp]
            } else {
                &mut sw[(j - nu) * lenp..(j - nu + 1) * lenp]
            };
            buf.fill(T::ZERO);
        }
    }
    // From here on every loop runs over the padded plane too (the post-processor's surfaces
    // and `base` are padded like the fields); the plane's values are copied out at the end.
    // The input bounds are read into locals first: selecting between two fields of `col`
    // compiled to a gather of their addresses.
    let ham = &mut ham[..lenp];
    for (j, col) in dy.controls.iter().enumerate() {
        let s = &su[j * lenp..(j + 1) * lenp];
        let (lo, hi) = (col.lo, col.hi);
        for t in 0..lenp {
            ham[t] += s[t] * if s[t] > T::ZERO { lo } else { hi };
        }
    }
    for (j, col) in dy.disturbances.iter().enumerate() {
        let s = &sw[j * lenp..(j + 1) * lenp];
        let (lo, hi) = (col.lo, col.hi);
        for t in 0..lenp {
            ham[t] += s[t] * if s[t] < T::ZERO { lo } else { hi };
        }
    }
    let half = T::from_f64(0.5);
    let b = &base[p * len..p * len + lenp];
    let diss = &diss[..lenp];
    let res = ham;
    for t in 0..lenp {
        let mut h = res[t] + diss[t] * half;
        if k.brt {
            h = h.min(T::ZERO);
        }
        res[t] = k.c0 * b[t] + k.c1 * (mep[t] + k.dt * h);
    }
    if let Some(l) = post.target {
        let l = &l[p * len..p * len + lenp];
        for t in 0..lenp {
            res[t] = res[t].min(l[t]);
        }
    }
    if let Some(gc) = post.constraint {
        let gc = &gc[p * len..p * len + lenp];
        for t in 0..lenp {
            res[t] = res[t].max(gc[t]);
        }
    }
    // The whole blocks without a call to `memmove` (see [`copy_blocks`]), then the rest (the
    // next plane is not this chunk's to write past).
    let full = len / LANES * LANES;
    copy_blocks(&mut out[..full], &res[..full], full);
    out[full..len].copy_from_slice(&res[full..len]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hj::stencil::{Eno2, Upwind1, Weno3, Weno5};
    use crate::hj::{Coef, Grid};
    use crate::model::{
        AffineDynamics, BinaryOp, BoundedVar, Dimension, Expr, GridAxis, GridSpec, Model, StateVar, UnaryOp,
    };

    /// A model whose every coefficient depends on the state (so every kind of coefficient
    /// table is read in blocks): `ż_i = sin(z_{i+1}) + u_0·cos(z_i) + w_0·z_{i+1}`, with the
    /// last state periodic.
    fn model(d: usize) -> Model {
        let st = |i: usize| Expr::State(i % d);
        let un = |op, e| Expr::Unary(op, Box::new(e));
        let var = |name: &str, lo, hi| BoundedVar {
            name: name.into(),
            dimension: Dimension::NONE,
            unit: String::new(),
            lo,
            hi,
        };
        Model {
            name: "test".into(),
            params: vec![],
            states: (0..d)
                .map(|i| StateVar {
                    name: format!("z{i}"),
                    dimension: Dimension::NONE,
                    unit: String::new(),
                    period: (i == d - 1).then_some(2.0),
                })
                .collect(),
            inputs: vec![var("u", -0.7, 1.0)],
            disturbances: vec![var("w", -0.2, 0.3)],
            dynamics: AffineDynamics {
                f: (0..d).map(|i| un(UnaryOp::Sin, st(i + 1))).collect(),
                g: (0..d).map(|i| vec![un(UnaryOp::Cos, st(i))]).collect(),
                h: (0..d)
                    .map(|i| {
                        vec![Expr::Binary(BinaryOp::Mul, Box::new(st(i + 1)), Box::new(Expr::Const(1.0)))]
                    })
                    .collect(),
            },
            position: None,
        }
    }

    /// One stage with `lay` on the grid of `shape`, from `w` (values past the grid included).
    fn run<S: Stencil>(
        lay: &Layout<f64>,
        dy: &Dynamics<f64>,
        w: &[f64],
        l: &[f64],
        g: &[f64],
        brt: bool,
    ) -> Vec<f64> {
        let nn = lay.nodes();
        let mut out = vec![0.0; nn];
        let mut scratch: Vec<Scratch<f64>> = (0..lay.num_chunks()).map(|_| Scratch::new(lay, 1, 1)).collect();
        let k = StageCoefs { c0: 0.25, c1: 0.75, dt: 0.01, brt };
        let post = Post { target: Some(l), constraint: Some(g) };
        stage::<f64, S>(Isa::best(), lay, dy, w, w, k, post, &mut out, &mut scratch);
        out
    }

    struct Case<'a> {
        lay: &'a Layout<f64>,
        exact: &'a Layout<f64>,
        dy: &'a Dynamics<f64>,
        w: &'a [f64],
        l: &'a [f64],
        g: &'a [f64],
        shape: &'a [usize],
    }

    /// Scheme `S` with and without the post-processor's BRT clamp: the padded walk of `c.lay`
    /// against the exact one of `c.exact`.
    fn check<S: Stencil>(c: &Case<'_>, name: &str) {
        for brt in [false, true] {
            let a = run::<S>(c.lay, c.dy, c.w, c.l, c.g, brt);
            let b = run::<S>(c.exact, c.dy, c.w, c.l, c.g, brt);
            let shape = c.shape;
            assert!(a.iter().all(|x| x.is_finite()), "{shape:?} {name}: a node read past the grid");
            assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()), "{shape:?} {name} brt={brt}");
        }
    }

    #[test]
    fn whole_blocks_give_the_bits_of_exact_lengths_and_never_read_into_a_node() {
        // Planes of 13, 63, 42, 18 and 35 nodes (none a whole number of blocks, one under a
        // block), 1-D to 5-D, every scheme. The padded walk must give exactly what the walk
        // over the exact plane length gives, with everything past the grid (the fields' and
        // the coefficient tables' padding) set to NaN, which any node reading it would show.
        let shapes: [&[usize]; 5] = [&[13], &[7, 9], &[3, 6, 7], &[4, 3, 2, 9], &[3, 4, 3, 5, 7]];
        for shape in shapes {
            let d = shape.len();
            let spec = GridSpec {
                axes: shape
                    .iter()
                    .enumerate()
                    .map(|(i, &n)| GridAxis { lo: -1.0, hi: 1.0, n, periodic: i == d - 1 })
                    .collect(),
            };
            let grid = Grid::new(&spec).unwrap();
            let mut dy = Dynamics::<f64>::new(&model(d), &grid).unwrap();
            // The solver's internal order moves the longest axis last; these grids already
            // have it there, so the internal grid is the grid.
            assert_eq!(dy.perm, (0..d).collect::<Vec<_>>());
            let mut tables = 0;
            for c in
                dy.f.iter_mut()
                    .chain(dy.alpha.iter_mut())
                    .chain(dy.controls.iter_mut().flat_map(|c| c.coef.iter_mut()))
            {
                if let Coef::Table { data, .. } = c {
                    let n = data.len();
                    data[n - PAD..].fill(f64::NAN);
                    tables += 1;
                }
            }
            assert!(tables >= 2 * d, "{shape:?}: coefficients not tabulated");
            let lay = Layout::<f64>::new(
                grid.shape(),
                &(0..d).map(|a| grid.is_periodic(a)).collect::<Vec<_>>(),
                &grid.spacing,
            );
            let exact = Layout { lenp: lay.plane(), ..lay.clone() };
            assert!(lay.lenp > lay.plane() && lay.lenp.is_multiple_of(LANES));
            let nn = lay.nodes();
            let field = |seed: f64| -> Vec<f64> {
                let mut v: Vec<f64> = (0..nn).map(|i| ((i as f64 + seed) * 0.618).sin() - 0.2).collect();
                v.extend([f64::NAN; PAD]);
                v
            };
            let (w, l, g) = (field(0.0), field(7.0), field(3.0).iter().map(|x| x - 0.5).collect::<Vec<_>>());
            let c = Case { lay: &lay, exact: &exact, dy: &dy, w: &w, l: &l, g: &g, shape };
            check::<Upwind1>(&c, "upwind1");
            check::<Eno2>(&c, "eno2");
            check::<Weno3>(&c, "weno3");
            check::<Weno5>(&c, "weno5");
        }
    }
}
