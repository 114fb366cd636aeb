//! Tubes (value functions at every output sample) and the geometric operations the runtime
//! needs on them: multilinear interpolation, projection onto a subset of axes (min over the
//! others), exact Euclidean inflation of a 2-D set, and broadcasting back to a full grid.

use super::{Grid, Real, SolveError, SolveStats};
use ndarray::{Array2, ArrayD, ArrayView2, ArrayViewD, Axis, IxDyn};

/// Values at every output sample: `values` has shape `[n_times, n_1, …, n_d]`, time index 0 is
/// `t = 0`, index `k` is `times[k] = k·step`.
#[derive(Clone, Debug, PartialEq)]
pub struct Tube<T> {
    pub values: ArrayD<T>,
    pub times: Vec<f64>,
    pub stats: SolveStats,
}

impl<T: Real> Tube<T> {
    pub fn num_samples(&self) -> usize {
        self.times.len()
    }

    /// The value function at output sample `k`.
    pub fn at(&self, k: usize) -> ArrayViewD<'_, T> {
        self.values.index_axis(Axis(0), k)
    }

    /// `V(z, t)`: multilinear in space (see [`interpolate`]), linear in time between samples;
    /// NaN outside the grid's box on a non-periodic axis or outside `[0, horizon]`.
    pub fn value(&self, grid: &Grid, z: &[f64], t: f64) -> f64 {
        let (Some(&t0), Some(&t1)) = (self.times.first(), self.times.last()) else { return f64::NAN };
        if !(t >= t0 && t <= t1) {
            return f64::NAN;
        }
        let (k, w) = sample_interval(&self.times, t);
        let a = interpolate(grid, self.at(k), z);
        if w == 0.0 {
            return a;
        }
        (1.0 - w) * a + w * interpolate(grid, self.at(k + 1), z)
    }

    /// Project every sample onto the axes `keep` (min over the others): shape
    /// `[n_times, n_keep…]`.
    pub fn project(&self, keep: &[usize]) -> Result<ArrayD<T>, SolveError> {
        let per: Vec<ArrayD<T>> =
            (0..self.num_samples()).map(|k| project(self.at(k), keep)).collect::<Result<_, _>>()?;
        let views: Vec<_> = per.iter().map(|a| a.view()).collect();
        ndarray::stack(Axis(0), &views)
            .map_err(|_| SolveError::BadProjection { axes: keep.to_vec(), dim: self.values.ndim() - 1 })
    }
}

/// The sample interval `[k, k + 1]` of the uniform sample times `times` that contains `t`
/// (clamped to the ends), and the weight of sample `k + 1`: a tube at `t` is
/// `(1 − w)·V_k + w·V_{k+1}`. A single sample gives `(0, 0)`.
pub fn sample_interval(times: &[f64], t: f64) -> (usize, f64) {
    let n = times.len();
    if n < 2 {
        return (0, 0.0);
    }
    let (t0, t1) = (times[0], times[n - 1]);
    let step = (t1 - t0) / (n - 1) as f64;
    let p = ((t - t0) / step).clamp(0.0, (n - 1) as f64);
    let k = (p.floor() as usize).min(n - 2);
    (k, p - k as f64)
}

/// Multilinear interpolation of `values` (shape = the grid's) at state `z`: periodic axes wrap,
/// other axes give NaN outside `[lo, hi]` (as the reference's `Grid.interpolate`).
pub fn interpolate<T: Real>(grid: &Grid, values: ArrayViewD<'_, T>, z: &[f64]) -> f64 {
    let d = grid.dim();
    if z.len() != d || values.shape() != grid.shape() {
        return f64::NAN;
    }
    let mut lo = [0usize; 8];
    let mut hi = [0usize; 8];
    let mut wt = [0f64; 8];
    if d > 8 {
        return f64::NAN;
    }
    for i in 0..d {
        let a = &grid.axes[i];
        let n = a.n;
        let mut p = (z[i] - a.lo) / grid.spacing[i];
        if a.periodic {
            p = p.rem_euclid(n as f64);
            let k = (p.floor() as usize).min(n - 1);
            lo[i] = k;
            hi[i] = (k + 1) % n;
            wt[i] = p - k as f64;
        } else {
            if !(z[i] >= a.lo && z[i] <= a.hi) {
                return f64::NAN;
            }
            let k = (p.floor() as usize).min(n - 2);
            lo[i] = k;
            hi[i] = k + 1;
            wt[i] = (p - k as f64).clamp(0.0, 1.0);
        }
    }
    let strides = grid.strides();
    let data = values.as_standard_layout();
    let Some(flat) = data.as_slice() else { return f64::NAN };
    let mut sum = 0.0;
    for corner in 0..(1usize << d) {
        let mut w = 1.0;
        let mut off = 0;
        for i in 0..d {
            if corner >> i & 1 == 1 {
                w *= wt[i];
                off += hi[i] * strides[i];
            } else {
                w *= 1.0 - wt[i];
                off += lo[i] * strides[i];
            }
        }
        if w != 0.0 {
            sum += w * flat[off].to_f64();
        }
    }
    sum
}

fn check_keep(keep: &[usize], dim: usize) -> Result<(), SolveError> {
    let mut sorted = keep.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    if keep.is_empty() || sorted.len() != keep.len() || sorted.iter().any(|&a| a >= dim) || sorted != keep {
        return Err(SolveError::BadProjection { axes: keep.to_vec(), dim });
    }
    Ok(())
}

/// Project `values` onto the (strictly increasing) axes `keep`: the minimum over all other axes.
pub fn project<T: Real>(values: ArrayViewD<'_, T>, keep: &[usize]) -> Result<ArrayD<T>, SolveError> {
    check_keep(keep, values.ndim())?;
    let mut out = values.to_owned();
    for ax in (0..values.ndim()).rev() {
        if !keep.contains(&ax) {
            out = out.fold_axis(Axis(ax), T::from_f64(f64::INFINITY), |&m, &x| m.min(x));
        }
    }
    Ok(out)
}

/// Broadcast `sub` (defined over the grid axes `keep`, increasing) back over the full grid.
pub fn broadcast<T: Real>(
    sub: ArrayViewD<'_, T>,
    keep: &[usize],
    grid: &Grid,
) -> Result<ArrayD<T>, SolveError> {
    check_keep(keep, grid.dim())?;
    let expect: Vec<usize> = keep.iter().map(|&a| grid.shape()[a]).collect();
    if sub.shape() != expect.as_slice() {
        return Err(SolveError::ShapeMismatch { expected: expect, found: sub.shape().to_vec() });
    }
    let mut shape = vec![1usize; grid.dim()];
    for &a in keep {
        shape[a] = grid.shape()[a];
    }
    let reshaped = sub
        .to_owned()
        .into_shape_with_order(IxDyn(&shape))
        .map_err(|_| SolveError::ShapeMismatch { expected: shape.clone(), found: sub.shape().to_vec() })?;
    let b = reshaped
        .broadcast(IxDyn(grid.shape()))
        .ok_or_else(|| SolveError::ShapeMismatch { expected: grid.shape().to_vec(), found: shape.clone() })?;
    Ok(b.as_standard_layout().into_owned())
}

/// Inflate the 2-D set `{values ≤ 0}` (node spacings `spacing`) by `radius`: a node is in the
/// result iff its Euclidean distance to some node of the set is `≤ radius` (exact, by the
/// Felzenszwalb–Huttenlocher squared distance transform). The result is an implicit surface:
/// `values − radius` on the set, `dist − radius` off it. An empty set stays as it is.
pub fn inflate_2d<T: Real>(
    values: ArrayView2<'_, T>,
    spacing: [f64; 2],
    radius: f64,
) -> Result<Array2<T>, SolveError> {
    if !(radius.is_finite() && radius >= 0.0) {
        return Err(SolveError::BadInflation { dim: 2, radius });
    }
    let (n0, n1) = values.dim();
    if !values.iter().any(|&v| v <= T::ZERO) {
        return Ok(values.to_owned());
    }
    // Squared distances: 0 on the set, +inf elsewhere; transform along axis 1 then axis 0.
    let mut d2 =
        Array2::<f64>::from_shape_fn((n0, n1), |ij| if values[ij] <= T::ZERO { 0.0 } else { f64::INFINITY });
    let mut f = Vec::new();
    let mut out = Vec::new();
    for i in 0..n0 {
        f.clear();
        f.extend((0..n1).map(|j| d2[(i, j)]));
        dt1d(&f, spacing[1], &mut out);
        for j in 0..n1 {
            d2[(i, j)] = out[j];
        }
    }
    for j in 0..n1 {
        f.clear();
        f.extend((0..n0).map(|i| d2[(i, j)]));
        dt1d(&f, spacing[0], &mut out);
        for i in 0..n0 {
            d2[(i, j)] = out[i];
        }
    }
    Ok(Array2::from_shape_fn((n0, n1), |ij| {
        let v = values[ij];
        if v <= T::ZERO { T::from_f64(v.to_f64() - radius) } else { T::from_f64(d2[ij].sqrt() - radius) }
    }))
}

/// 1-D squared Euclidean distance transform (Felzenszwalb & Huttenlocher 2012) of `f` sampled at
/// spacing `h`: `out[q] = min_p (h(q − p))² + f[p]`.
fn dt1d(f: &[f64], h: f64, out: &mut Vec<f64>) {
    let n = f.len();
    out.clear();
    out.resize(n, f64::INFINITY);
    let sites: Vec<usize> = (0..n).filter(|&p| f[p].is_finite()).collect();
    if sites.is_empty() {
        return;
    }
    let x = |p: usize| p as f64 * h;
    // Lower envelope of parabolas y = (x − x_p)² + f[p].
    let mut v: Vec<usize> = Vec::with_capacity(sites.len());
    let mut z: Vec<f64> = Vec::with_capacity(sites.len() + 1);
    for &q in &sites {
        loop {
            match v.last() {
                None => {
                    v.push(q);
                    z.push(f64::NEG_INFINITY);
                    break;
                }
                Some(&p) => {
                    let s = ((f[q] + x(q) * x(q)) - (f[p] + x(p) * x(p))) / (2.0 * (x(q) - x(p)));
                    if s <= z[z.len() - 1] {
                        v.pop();
                        z.pop();
                    } else {
                        v.push(q);
                        z.push(s);
                        break;
                    }
                }
            }
        }
    }
    let mut k = 0;
    for q in 0..n {
        while k + 1 < v.len() && z[k + 1] < x(q) {
            k += 1;
        }
        let p = v[k];
        out[q] = (x(q) - x(p)).powi(2) + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{GridAxis, GridSpec};
    use ndarray::Array;

    fn grid() -> Grid {
        Grid::new(&GridSpec {
            axes: vec![
                GridAxis { lo: 0.0, hi: 2.0, n: 5, periodic: false },
                GridAxis { lo: 0.0, hi: 4.0, n: 4, periodic: true },
            ],
        })
        .expect("valid")
    }

    #[test]
    fn interpolation_is_exact_on_multilinear_functions_and_wraps_periodic_axes() {
        let g = grid();
        let v = Array::from_shape_fn(IxDyn(&[5, 4]), |ix| (2.0 * g.coords[0][ix[0]] + 1.0) as f32);
        assert!((interpolate(&g, v.view(), &[0.25, 1.3]) - 1.5).abs() < 1e-6);
        assert!(interpolate(&g, v.view(), &[2.5, 0.0]).is_nan());
        // Periodic: value between node 3 (x1 = 3) and node 0 (x1 = 4 ≡ 0).
        let p = Array::from_shape_fn(IxDyn(&[5, 4]), |ix| ix[1] as f32);
        assert!((interpolate(&g, p.view(), &[0.0, 3.5]) - 1.5).abs() < 1e-6);
        assert!((interpolate(&g, p.view(), &[0.0, -0.5]) - 1.5).abs() < 1e-6);
    }

    #[test]
    fn projection_takes_the_minimum_and_broadcast_inverts_it() {
        let g = grid();
        let v = Array::from_shape_fn(IxDyn(&[5, 4]), |ix| (ix[0] as f32 - 2.0).abs() + ix[1] as f32);
        let p = project(v.view(), &[0]).expect("valid");
        assert_eq!(p.as_slice().expect("contiguous"), &[2.0, 1.0, 0.0, 1.0, 2.0]);
        let b = broadcast(p.view(), &[0], &g).expect("valid");
        assert_eq!(b.shape(), &[5, 4]);
        assert_eq!(b[[3, 2]], 1.0);
        assert!(project(v.view(), &[1, 0]).is_err());
        assert!(project(v.view(), &[2]).is_err());
    }

    #[test]
    fn inflation_matches_brute_force_euclidean_distance() {
        let (n0, n1) = (17, 13);
        let h = [0.1, 0.15];
        let v = Array2::<f32>::from_shape_fn((n0, n1), |(i, j)| {
            if (i == 4 && j == 3) || (i == 12 && (5..9).contains(&j)) { -0.05 } else { 1.0 }
        });
        let r = 0.42;
        let out = inflate_2d(v.view(), h, r).expect("valid");
        for i in 0..n0 {
            for j in 0..n1 {
                let mut best = f64::INFINITY;
                for p in 0..n0 {
                    for q in 0..n1 {
                        if v[(p, q)] <= 0.0 {
                            let dd = ((i as f64 - p as f64) * h[0]).hypot((j as f64 - q as f64) * h[1]);
                            best = best.min(dd);
                        }
                    }
                }
                let want = if v[(i, j)] <= 0.0 { -0.05 - r } else { best - r };
                assert!((out[(i, j)] as f64 - want).abs() < 1e-5, "({i},{j}) {} vs {want}", out[(i, j)]);
            }
        }
        assert!(inflate_2d(v.view(), h, -1.0).is_err());
    }
}
