//! Upwind left/right first derivatives along one axis, for one grid row at a time.
//!
//! `rows[g + m]` holds the values at offset `m ∈ [-g, g]` along the axis (ghost rows already
//! filled); every row has the same length `n` (the nodes of the row, along the contiguous last
//! axis). With divided differences `D_k = (V_{k+1} - V_k)/Δ` the schemes are those of
//! `hj_reachability.finite_differences.upwind_first` (`docs/src/numerics.md`, "The scheme"):
//! first order `p⁻ = D_{-1}`, `p⁺ = D_0`; ENO2 (Osher & Shu 1991); WENO3 (Jiang & Peng 2000);
//! WENO5 (Jiang & Shu 1996), all with ε = 1e-6 unscaled. Each writes the central gradient
//! `p̄ = (p⁻ + p⁺)/2` into `pb` and the jump `p⁺ − p⁻` into `dp`. The loops run over contiguous
//! slices of equal length so the compiler vectorizes them.

use super::Real;

pub(crate) const MAX_G: usize = 3;
pub(crate) const MAX_ROWS: usize = 2 * MAX_G + 1;
const EPS: f64 = 1e-6;

pub(crate) trait Stencil {
    /// Ghost cells per side.
    const G: usize;
    fn row<T: Real>(rows: &[&[T]; MAX_ROWS], inv_dx: T, pb: &mut [T], dp: &mut [T]);

    /// As [`Stencil::row`], but accumulating the dissipation `diss += alpha·(p⁺ − p⁻)` instead
    /// of writing the jump (`dp` is scratch); with `first`, `diss = 0 + alpha·(p⁺ − p⁻)` (what
    /// adding to zero gives, bit for bit).
    #[inline(always)]
    fn row_fused<T: Real>(
        rows: &[&[T]; MAX_ROWS],
        inv_dx: T,
        pb: &mut [T],
        dp: &mut [T],
        alpha: &[T],
        diss: &mut [T],
        first: bool,
    ) {
        Self::row(rows, inv_dx, pb, dp);
        let n = pb.len();
        let (dp, alpha, diss) = (&dp[..n], &alpha[..n], &mut diss[..n]);
        if first {
            for j in 0..n {
                diss[j] = T::ZERO + alpha[j] * dp[j];
            }
        } else {
            for j in 0..n {
                diss[j] += alpha[j] * dp[j];
            }
        }
    }

    /// As [`Stencil::row`] for an axis inside the plane: the value at offset `m ∈ [-g, g]` of
    /// node `k` is `buf[k + (m + g)·stride]` (one buffer, shifted). `buf`, `d` and `e` hold at
    /// least the [`shifted_extent`] of `pb.len()` and `stride`; schemes that share work
    /// between neighbouring nodes this way override it (the default reads `2g·stride + n`).
    #[inline(always)]
    fn row_shifted<T: Real>(
        buf: &[T],
        stride: usize,
        inv_dx: T,
        pb: &mut [T],
        dp: &mut [T],
        _d: &mut [T],
        _e: &mut [T],
    ) {
        let n = pb.len();
        let mut rows: [&[T]; MAX_ROWS] = [&buf[..n]; MAX_ROWS];
        for (slot, r) in rows.iter_mut().enumerate().take(2 * Self::G + 1) {
            *r = &buf[slot * stride..slot * stride + n];
        }
        Self::row(&rows, inv_dx, pb, dp);
    }
}

/// The extent of [`Stencil::row_shifted`] for `n` nodes at `stride` (its loops run in whole
/// blocks of [`super::kernel::LANES`]): `(values it may read from buf, length of d, length of
/// e)`, for any scheme.
pub(crate) fn shifted_extent(n: usize, stride: usize) -> (usize, usize, usize) {
    use super::kernel::padded;
    let e = padded(n + 2 * stride);
    let d = padded(e + stride);
    (stride + d, d, e)
}

pub(crate) struct Upwind1;
pub(crate) struct Eno2;
pub(crate) struct Weno3;
pub(crate) struct Weno5;

impl Stencil for Upwind1 {
    const G: usize = 1;
    #[inline(always)]
    fn row<T: Real>(rows: &[&[T]; MAX_ROWS], s: T, pb: &mut [T], dp: &mut [T]) {
        let n = pb.len();
        let (rm1, r0, rp1) = (&rows[0][..n], &rows[1][..n], &rows[2][..n]);
        let dp = &mut dp[..n];
        let half = T::from_f64(0.5);
        for j in 0..n {
            let l = (r0[j] - rm1[j]) * s;
            let r = (rp1[j] - r0[j]) * s;
            pb[j] = (l + r) * half;
            dp[j] = r - l;
        }
    }
}

impl Stencil for Eno2 {
    const G: usize = 2;
    #[inline(always)]
    fn row<T: Real>(rows: &[&[T]; MAX_ROWS], s: T, pb: &mut [T], dp: &mut [T]) {
        let n = pb.len();
        let (rm2, rm1, r0, rp1, rp2) =
            (&rows[0][..n], &rows[1][..n], &rows[2][..n], &rows[3][..n], &rows[4][..n]);
        let dp = &mut dp[..n];
        let (half, c15) = (T::from_f64(0.5), T::from_f64(1.5));
        for j in 0..n {
            let dm2 = (rm1[j] - rm2[j]) * s;
            let dm1 = (r0[j] - rm1[j]) * s;
            let d0 = (rp1[j] - r0[j]) * s;
            let d1 = (rp2[j] - rp1[j]) * s;
            // Candidate approximations: left-biased a0, central a1, right-biased a2.
            let a0 = -half * dm2 + c15 * dm1;
            let a1 = half * dm1 + half * d0;
            let a2 = c15 * d0 - half * d1;
            let (s0, s1, s2) = ((dm1 - dm2).abs(), (d0 - dm1).abs(), (d1 - d0).abs());
            // The reference's ties: the left derivative keeps a0, the right one keeps a1.
            let l = if s1 < s0 { a1 } else { a0 };
            let r = if s2 < s1 { a2 } else { a1 };
            pb[j] = (l + r) * half;
            dp[j] = r - l;
        }
    }
}

impl Stencil for Weno3 {
    const G: usize = 2;
    #[inline(always)]
    fn row<T: Real>(rows: &[&[T]; MAX_ROWS], s: T, pb: &mut [T], dp: &mut [T]) {
        let n = pb.len();
        let (rm2, rm1, r0, rp1, rp2) =
            (&rows[0][..n], &rows[1][..n], &rows[2][..n], &rows[3][..n], &rows[4][..n]);
        let dp = &mut dp[..n];
        let half = T::from_f64(0.5);
        for j in 0..n {
            let [a0, a1, a2, q0, q1, q2] = weno3_candidates([rm2[j], rm1[j], r0[j], rp1[j], rp2[j]], s);
            let (l, r) = weno3_sides([a0, a1, a2], [q0, q1, q2]);
            pb[j] = (l + r) * half;
            dp[j] = r - l;
        }
    }

    /// A node's four divided differences and three smoothness terms are its neighbours' too,
    /// shifted by one node along the axis: they are computed once per position (`d`, `e`), by
    /// the same operations as [`weno3_candidates`] (its helpers), so every value is the same
    /// bits as [`Weno3::row`]'s.
    #[inline(always)]
    fn row_shifted<T: Real>(
        buf: &[T],
        st: usize,
        s: T,
        pb: &mut [T],
        dp: &mut [T],
        d: &mut [T],
        e: &mut [T],
    ) {
        let n = pb.len();
        let (_, nd, ne) = shifted_extent(n, st);
        let (b0, b1) = (&buf[..nd], &buf[st..st + nd]);
        let d = &mut d[..nd];
        for i in 0..nd {
            d[i] = (b1[i] - b0[i]) * s;
        }
        let d: &[T] = d;
        let eps = T::from_f64(EPS);
        {
            let (d0, d1, e) = (&d[..ne], &d[st..st + ne], &mut e[..ne]);
            for i in 0..ne {
                e[i] = weno3_smoothness(d0[i], d1[i], eps);
            }
        }
        let e: &[T] = e;
        let (dm2, dm1, d0, d1) = (&d[..n], &d[st..st + n], &d[2 * st..2 * st + n], &d[3 * st..3 * st + n]);
        let (q0, q1, q2) = (&e[..n], &e[st..st + n], &e[2 * st..2 * st + n]);
        let dp = &mut dp[..n];
        let half = T::from_f64(0.5);
        for j in 0..n {
            let a = weno3_one_sided([dm2[j], dm1[j], d0[j], d1[j]]);
            let (l, r) = weno3_sides(a, [q0[j], q1[j], q2[j]]);
            pb[j] = (l + r) * half;
            dp[j] = r - l;
        }
    }

    #[inline(always)]
    fn row_fused<T: Real>(
        rows: &[&[T]; MAX_ROWS],
        s: T,
        pb: &mut [T],
        _dp: &mut [T],
        alpha: &[T],
        diss: &mut [T],
        first: bool,
    ) {
        if first {
            weno3_fused::<T, true>(rows, s, pb, alpha, diss);
        } else {
            weno3_fused::<T, false>(rows, s, pb, alpha, diss);
        }
    }
}

/// WENO3 at one node from the five values `v[i-2..=i+2]` along the axis (`s` = 1/dx): the three
/// candidate one-sided derivatives `a0, a1, a2` and the squared smoothness terms `q0, q1, q2`
/// (ε added) that weight them, shared by [`Weno3::row`] and [`weno3_fused`]; the in-plane
/// form computes the same terms through the same helpers.
#[inline(always)]
fn weno3_candidates<T: Real>(v: [T; 5], s: T) -> [T; 6] {
    let eps = T::from_f64(EPS);
    let [rm2, rm1, r0, rp1, rp2] = v;
    let dm2 = (rm1 - rm2) * s;
    let dm1 = (r0 - rm1) * s;
    let d0 = (rp1 - r0) * s;
    let d1 = (rp2 - rp1) * s;
    let [a0, a1, a2] = weno3_one_sided([dm2, dm1, d0, d1]);
    let q0 = weno3_smoothness(dm2, dm1, eps);
    let q1 = weno3_smoothness(dm1, d0, eps);
    let q2 = weno3_smoothness(d0, d1, eps);
    [a0, a1, a2, q0, q1, q2]
}

/// WENO3's candidate derivatives from the divided differences `D_{-2}, D_{-1}, D_0, D_1`:
/// left-biased `a0`, central `a1`, right-biased `a2`.
#[inline(always)]
fn weno3_one_sided<T: Real>([dm2, dm1, d0, d1]: [T; 4]) -> [T; 3] {
    let (half, c15) = (T::from_f64(0.5), T::from_f64(1.5));
    [-half * dm2 + c15 * dm1, half * dm1 + half * d0, c15 * d0 - half * d1]
}

/// A squared smoothness term from two consecutive divided differences: `((hi − lo)² + ε)²`.
#[inline(always)]
fn weno3_smoothness<T: Real>(lo: T, hi: T, eps: T) -> T {
    let q = (hi - lo) * (hi - lo) + eps;
    q * q
}

/// The left and right derivatives from the candidates and the squared smoothness terms, one
/// division each: left weights (1/3)/q0 on a0 and (2/3)/q1 on a1, right (2/3)/q1 on a1 and
/// (1/3)/q2 on a2, normalized.
#[inline(always)]
fn weno3_sides<T: Real>([a0, a1, a2]: [T; 3], [q0, q1, q2]: [T; 3]) -> (T, T) {
    let two = T::from_f64(2.0);
    ((q1 * a0 + two * q0 * a1) / (q1 + two * q0), (two * q2 * a1 + q1 * a2) / (two * q2 + q1))
}

/// WENO3's fused row: `pb` and `diss (+)= alpha·(p⁺ − p⁻)` (`FIRST`: `diss = 0 + …`).
#[inline(always)]
fn weno3_fused<T: Real, const FIRST: bool>(
    rows: &[&[T]; MAX_ROWS],
    s: T,
    pb: &mut [T],
    alpha: &[T],
    diss: &mut [T],
) {
    let n = pb.len();
    let (rm2, rm1, r0, rp1, rp2) =
        (&rows[0][..n], &rows[1][..n], &rows[2][..n], &rows[3][..n], &rows[4][..n]);
    let (alpha, diss) = (&alpha[..n], &mut diss[..n]);
    let half = T::from_f64(0.5);
    for j in 0..n {
        let [a0, a1, a2, q0, q1, q2] = weno3_candidates([rm2[j], rm1[j], r0[j], rp1[j], rp2[j]], s);
        // Two divisions, as every other WENO3 row: the same bits as [`Weno3::row`]. One
        // division (`1/(dl·dr)` and five multiplications) was 3–8 % slower on a Zen 3 CPU,
        // and its products (≈ |D|⁹) overflowed f32 for divided differences above ≈ 2e4.
        let (l, r) = weno3_sides([a0, a1, a2], [q0, q1, q2]);
        pb[j] = (l + r) * half;
        let acc = if FIRST { T::ZERO } else { diss[j] };
        diss[j] = acc + alpha[j] * (r - l);
    }
}

#[inline(always)]
fn weno5_side<T: Real>(v1: T, v2: T, v3: T, v4: T, v5: T) -> T {
    let c = |x: f64| T::from_f64(x);
    let p1 = c(1.0 / 3.0) * v1 - c(7.0 / 6.0) * v2 + c(11.0 / 6.0) * v3;
    let p2 = c(-1.0 / 6.0) * v2 + c(5.0 / 6.0) * v3 + c(1.0 / 3.0) * v4;
    let p3 = c(1.0 / 3.0) * v3 + c(5.0 / 6.0) * v4 - c(1.0 / 6.0) * v5;
    let sq = |x: T| x * x;
    let k13 = c(13.0 / 12.0);
    let k14 = c(0.25);
    let b1 = k13 * sq(v1 - c(2.0) * v2 + v3) + k14 * sq(v1 - c(4.0) * v2 + c(3.0) * v3);
    let b2 = k13 * sq(v2 - c(2.0) * v3 + v4) + k14 * sq(v2 - v4);
    let b3 = k13 * sq(v3 - c(2.0) * v4 + v5) + k14 * sq(c(3.0) * v3 - c(4.0) * v4 + v5);
    let eps = c(EPS);
    let a1 = c(0.1) / sq(b1 + eps);
    let a2 = c(0.6) / sq(b2 + eps);
    let a3 = c(0.3) / sq(b3 + eps);
    (a1 * p1 + a2 * p2 + a3 * p3) / (a1 + a2 + a3)
}

impl Stencil for Weno5 {
    const G: usize = 3;
    #[inline(always)]
    fn row<T: Real>(rows: &[&[T]; MAX_ROWS], s: T, pb: &mut [T], dp: &mut [T]) {
        let n = pb.len();
        let (rm3, rm2, rm1, r0) = (&rows[0][..n], &rows[1][..n], &rows[2][..n], &rows[3][..n]);
        let (rp1, rp2, rp3) = (&rows[4][..n], &rows[5][..n], &rows[6][..n]);
        let dp = &mut dp[..n];
        let half = T::from_f64(0.5);
        for j in 0..n {
            let dm3 = (rm2[j] - rm3[j]) * s;
            let dm2 = (rm1[j] - rm2[j]) * s;
            let dm1 = (r0[j] - rm1[j]) * s;
            let d0 = (rp1[j] - r0[j]) * s;
            let d1 = (rp2[j] - rp1[j]) * s;
            let d2 = (rp3[j] - rp2[j]) * s;
            let l = weno5_side(dm3, dm2, dm1, d0, d1);
            let r = weno5_side(d2, d1, d0, dm1, dm2);
            pb[j] = (l + r) * half;
            dp[j] = r - l;
        }
    }
}

/// Left and right derivatives of a 1-D array with the given scheme and boundary rule (the
/// same code path as the last axis of the solver). For tests against the reference and for
/// diagnostics; `values.len() >= 2`.
pub fn upwind_1d(scheme: super::Scheme, values: &[f64], dx: f64, periodic: bool) -> (Vec<f64>, Vec<f64>) {
    let n = values.len();
    let g = scheme.ghosts();
    let mut pad = vec![0.0; n + 2 * g];
    pad[g..g + n].copy_from_slice(values);
    for j in 1..=g {
        if periodic {
            pad[g - j] = values[(n as isize - j as isize).rem_euclid(n as isize) as usize];
            pad[g + n - 1 + j] = values[(j - 1) % n];
        } else {
            let jf = j as f64;
            pad[g - j] = values[0] + values[0].sign0() * (values[1] - values[0]).abs() * jf;
            pad[g + n - 1 + j] =
                values[n - 1] + values[n - 1].sign0() * (values[n - 1] - values[n - 2]).abs() * jf;
        }
    }
    let mut rows: [&[f64]; MAX_ROWS] = [values; MAX_ROWS];
    for (slot, rw) in rows.iter_mut().enumerate().take(2 * g + 1) {
        *rw = &pad[slot..slot + n];
    }
    let (mut pb, mut dp) = (vec![0.0; n], vec![0.0; n]);
    let s = 1.0 / dx;
    match scheme {
        super::Scheme::Upwind1 => Upwind1::row(&rows, s, &mut pb, &mut dp),
        super::Scheme::Eno2 => Eno2::row(&rows, s, &mut pb, &mut dp),
        super::Scheme::Weno3 => Weno3::row(&rows, s, &mut pb, &mut dp),
        super::Scheme::Weno5 => Weno5::row(&rows, s, &mut pb, &mut dp),
    }
    pb.iter().zip(&dp).map(|(&p, &d)| (p - d / 2.0, p + d / 2.0)).unzip()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weno3_along_a_shifted_buffer_gives_the_bits_of_its_rows() {
        // The in-plane path shares differences and smoothness terms between neighbours; every
        // node must still get exactly what the five-row form computes, at strides 1 (the last
        // axis) and 11 (the row axis), for lengths in and out of whole blocks.
        for (stride, n) in [(1usize, 37usize), (1, 48), (11, 33), (11, 16), (5, 3)] {
            let (reads, nd, ne) = shifted_extent(n, stride);
            let buf: Vec<f32> =
                (0..reads).map(|i| ((i * i) as f32 * 0.37).sin() * (1.0 + (i % 3) as f32)).collect();
            let mut rows: [&[f32]; MAX_ROWS] = [&buf[..n]; MAX_ROWS];
            for (m, r) in rows.iter_mut().enumerate().take(5) {
                *r = &buf[m * stride..m * stride + n];
            }
            let (mut pb, mut dp) = (vec![0.0f32; n], vec![0.0f32; n]);
            Weno3::row(&rows, 3.0, &mut pb, &mut dp);
            let (mut pb2, mut dp2, mut d, mut e) =
                (vec![0.0f32; n], vec![0.0f32; n], vec![0.0; nd], vec![0.0; ne]);
            Weno3::row_shifted(&buf, stride, 3.0, &mut pb2, &mut dp2, &mut d, &mut e);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&pb), bits(&pb2), "stride {stride}, {n} nodes");
            assert_eq!(bits(&dp), bits(&dp2), "stride {stride}, {n} nodes");
            // And the default (unshared) form is the five-row form itself.
            let (mut pb3, mut dp3) = (vec![0.0f32; n], vec![0.0f32; n]);
            Eno2::row_shifted(&buf, stride, 3.0, &mut pb3, &mut dp3, &mut d, &mut e);
            Eno2::row(&rows, 3.0, &mut pb, &mut dp);
            assert_eq!(bits(&pb), bits(&pb3));
            assert_eq!(bits(&dp), bits(&dp3));
        }
    }

    #[test]
    fn weno3_with_the_dissipation_fused_gives_the_bits_of_the_unfused_row() {
        // An axis whose α is tabulated takes the fused row, one whose α is not the plain
        // row and a separate accumulation: both must give every node the same bits, first
        // contribution (`0 + α·jump`) and later ones (`acc + α·jump`) alike; and steep values
        // (divided differences near 1e5, where the products of smoothness terms that a
        // single division needs, ~|D|⁹, overflow f32) stay finite.
        for scale in [1.0f32, 3e4] {
            fused_against_unfused(scale);
        }
    }

    fn fused_against_unfused(scale: f32) {
        let n = 45;
        let vals: Vec<Vec<f32>> = (0..5)
            .map(|m| {
                (0..n)
                    .map(|i| (((i + 7 * m) * (i + 3)) as f32 * 0.29).sin() * (1.0 + (m % 2) as f32) * scale)
                    .collect()
            })
            .collect();
        let mut rows: [&[f32]; MAX_ROWS] = [&vals[0][..]; MAX_ROWS];
        for (m, r) in rows.iter_mut().enumerate().take(5) {
            *r = &vals[m][..];
        }
        let alpha: Vec<f32> = (0..n).map(|i| 0.5 + (i as f32 * 0.13).cos().abs()).collect();
        let acc0: Vec<f32> = (0..n).map(|i| (i as f32 * 0.7).sin()).collect();
        let (mut pb, mut dp) = (vec![0.0f32; n], vec![0.0f32; n]);
        Weno3::row(&rows, 2.5, &mut pb, &mut dp);
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for first in [true, false] {
            let (mut pbf, mut scratch, mut diss) = (vec![0.0f32; n], vec![0.0f32; n], acc0.clone());
            Weno3::row_fused(&rows, 2.5, &mut pbf, &mut scratch, &alpha, &mut diss, first);
            let want: Vec<f32> =
                (0..n).map(|j| if first { 0.0 } else { acc0[j] } + alpha[j] * dp[j]).collect();
            assert!(pbf.iter().chain(&diss).all(|x| x.is_finite()), "scale {scale}: not finite");
            assert_eq!(bits(&pbf), bits(&pb), "scale {scale}, first = {first}");
            assert_eq!(bits(&diss), bits(&want), "scale {scale}, first = {first}");
        }
    }
}
