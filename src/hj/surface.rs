//! Implicit surfaces: a set expression becomes a function `V` on the grid with `V ≤ 0` exactly
//! on the set (Osher & Fedkiw, *Level Set Methods*, ch. 1). Primitives give signed distances
//! (Euclidean for half-spaces, balls and polygons; the max-of-faces form for boxes and
//! intervals, as the reference scenario's code does); union is `min`, intersection `max`,
//! complement negation. Evaluated once per set in `f64`, stored in the value type.

use super::{Grid, Real, SolveError};
use crate::model::SetExpr;
use ndarray::{ArrayD, IxDyn};
use rayon::prelude::*;

/// Evaluate `set` as an implicit surface on every node of `grid` (shape = the grid's shape).
/// `Empty` is `+grid.big()` and `Full` is `-grid.big()`, so the result is always finite.
pub fn evaluate<T: Real>(set: &SetExpr, grid: &Grid) -> Result<ArrayD<T>, SolveError> {
    check_axes(set, grid.dim())?;
    let n = grid.num_nodes();
    let mut data = vec![T::ZERO; n];
    let big = grid.big();
    let chunk = grid.shape()[grid.dim() - 1];
    data.par_chunks_mut(chunk).enumerate().for_each(|(r, out)| {
        let mut z = vec![0.0; grid.dim()];
        for (j, o) in out.iter_mut().enumerate() {
            grid.node(r * chunk + j, &mut z);
            *o = T::from_f64(value_at(set, &z, grid, big));
        }
    });
    ArrayD::from_shape_vec(IxDyn(grid.shape()), data)
        .map_err(|_| SolveError::ShapeMismatch { expected: grid.shape().to_vec(), found: vec![n] })
}

fn check_axes(set: &SetExpr, dim: usize) -> Result<(), SolveError> {
    match set.axes().last() {
        Some(&axis) if axis >= dim => Err(SolveError::SetAxisOutOfRange { axis, dim }),
        _ => Ok(()),
    }
}

/// The implicit-surface value of `set` at the state `z` (`f64`).
pub fn value_at(set: &SetExpr, z: &[f64], grid: &Grid, big: f64) -> f64 {
    match set {
        SetExpr::Empty => big,
        SetExpr::Full => -big,
        SetExpr::Interval { axis, lo, hi } => interval(z[*axis], *lo, *hi, big),
        SetExpr::AngleInterval { axis, lo, hi } => {
            let p = grid.period(*axis).unwrap_or(std::f64::consts::TAU);
            let width = (hi - lo).rem_euclid(p);
            let center = lo + width / 2.0;
            // Angular distance to the arc's centre, in [0, p/2].
            let d = (z[*axis] - center + p / 2.0).rem_euclid(p) - p / 2.0;
            d.abs() - width / 2.0
        }
        SetExpr::HalfSpace { coeffs, rhs } => {
            let norm = coeffs.iter().map(|c| c.1 * c.1).sum::<f64>().sqrt();
            if norm == 0.0 {
                return if 0.0 <= *rhs { -big } else { big };
            }
            (coeffs.iter().map(|(i, c)| c * z[*i]).sum::<f64>() - rhs) / norm
        }
        SetExpr::Box { axes, lo, hi } => axes
            .iter()
            .zip(lo.iter().zip(hi))
            .map(|(&i, (&l, &h))| interval(z[i], l, h, big))
            .fold(-big, f64::max),
        SetExpr::Ball { axes, center, radius } => {
            axes.iter().zip(center).map(|(&i, c)| (z[i] - c).powi(2)).sum::<f64>().sqrt() - radius
        }
        SetExpr::Polygon { axes, vertices } => {
            let (px, py) = (z[axes[0]], z[axes[1]]);
            let n = vertices.len();
            if n == 0 {
                return big;
            }
            let mut v = -big;
            for k in 0..n {
                let [ax, ay] = vertices[k];
                let [bx, by] = vertices[(k + 1) % n];
                let (ex, ey) = (bx - ax, by - ay);
                let len = (ex * ex + ey * ey).sqrt();
                if len > 0.0 {
                    // Outward normal of a counter-clockwise edge is (ey, -ex).
                    v = v.max((ey * (px - ax) - ex * (py - ay)) / len);
                }
            }
            v
        }
        SetExpr::Union(xs) => xs.iter().map(|s| value_at(s, z, grid, big)).fold(big, f64::min),
        SetExpr::Intersection(xs) => xs.iter().map(|s| value_at(s, z, grid, big)).fold(-big, f64::max),
        SetExpr::Complement(s) => -value_at(s, z, grid, big),
    }
}

fn interval(x: f64, lo: f64, hi: f64, big: f64) -> f64 {
    let a = if lo.is_finite() { lo - x } else { -big };
    let b = if hi.is_finite() { x - hi } else { -big };
    a.max(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{GridAxis, GridSpec};
    use std::f64::consts::PI;

    fn grid2() -> Grid {
        Grid::new(&GridSpec {
            axes: vec![
                GridAxis { lo: -1.0, hi: 1.0, n: 21, periodic: false },
                GridAxis { lo: -PI, hi: PI, n: 24, periodic: true },
            ],
        })
        .expect("valid grid")
    }

    #[test]
    fn signs_agree_with_membership_for_every_primitive() {
        let g = grid2();
        let sets = vec![
            SetExpr::Interval { axis: 0, lo: -0.3, hi: 0.5 },
            SetExpr::Interval { axis: 0, lo: 0.25, hi: f64::INFINITY },
            SetExpr::AngleInterval { axis: 1, lo: 0.8 * PI, hi: -0.8 * PI },
            SetExpr::AngleInterval { axis: 1, lo: -0.2 * PI, hi: 0.2 * PI },
            SetExpr::HalfSpace { coeffs: vec![(0, 1.0), (1, 0.5)], rhs: 0.2 },
            SetExpr::Box { axes: vec![0, 1], lo: vec![-0.5, -1.0], hi: vec![0.2, 1.5] },
            SetExpr::Ball { axes: vec![0, 1], center: vec![0.1, 0.3], radius: 0.7 },
            SetExpr::Polygon { axes: [0, 1], vertices: vec![[-0.5, -1.0], [0.8, -0.5], [0.0, 2.0]] },
            SetExpr::Complement(Box::new(SetExpr::Ball { axes: vec![0], center: vec![0.0], radius: 0.45 })),
            SetExpr::Union(vec![
                SetExpr::Interval { axis: 0, lo: -0.9, hi: -0.6 },
                SetExpr::Interval { axis: 1, lo: 1.0, hi: 2.0 },
            ]),
            SetExpr::Intersection(vec![SetExpr::Full, SetExpr::Interval { axis: 1, lo: -1.0, hi: 2.0 }]),
        ];
        let per = |a: usize| g.period(a);
        for s in &sets {
            let v = evaluate::<f64>(s, &g).expect("evaluates");
            let mut z = [0.0; 2];
            for (flat, &val) in v.iter().enumerate() {
                g.node(flat, &mut z);
                // Points exactly on a boundary may go either way by round-off; skip near-zero values.
                if val.abs() > 1e-9 {
                    assert_eq!(val <= 0.0, s.contains(&z, &per), "{s:?} at {z:?}: {val}");
                }
            }
        }
    }

    #[test]
    fn distances_are_euclidean_for_balls_and_half_planes() {
        let g = grid2();
        let big = g.big();
        let ball = SetExpr::Ball { axes: vec![0, 1], center: vec![0.0, 0.0], radius: 0.5 };
        assert!((value_at(&ball, &[0.3, 0.4], &g, big) - 0.0).abs() < 1e-12);
        assert!((value_at(&ball, &[0.0, 1.5], &g, big) - 1.0).abs() < 1e-12);
        let hp = SetExpr::HalfSpace { coeffs: vec![(0, 3.0), (1, 4.0)], rhs: 5.0 };
        assert!((value_at(&hp, &[0.0, 0.0], &g, big) + 1.0).abs() < 1e-12);
        // Angular distance wraps through the seam.
        let west = SetExpr::AngleInterval { axis: 1, lo: 0.8 * PI, hi: -0.8 * PI };
        assert!((value_at(&west, &[0.0, PI], &g, big) + 0.2 * PI).abs() < 1e-12);
        assert!((value_at(&west, &[0.0, 0.0], &g, big) - 0.8 * PI).abs() < 1e-12);
        assert!(matches!(
            evaluate::<f32>(&SetExpr::Interval { axis: 5, lo: 0.0, hi: 1.0 }, &g),
            Err(SolveError::SetAxisOutOfRange { axis: 5, dim: 2 })
        ));
    }
}

#[cfg(test)]
mod props {
    use super::*;
    use crate::model::{GridAxis, GridSpec};
    use proptest::prelude::*;

    fn grid() -> Grid {
        Grid::new(&GridSpec {
            axes: vec![
                GridAxis { lo: -1.0, hi: 1.0, n: 9, periodic: false },
                GridAxis { lo: -1.0, hi: 1.0, n: 7, periodic: false },
            ],
        })
        .expect("valid grid")
    }

    fn leaf() -> impl Strategy<Value = SetExpr> {
        prop_oneof![
            (-1.0..1.0f64, 0.0..1.0f64).prop_map(|(lo, w)| SetExpr::Interval { axis: 0, lo, hi: lo + w }),
            (-1.0..1.0f64, -1.0..1.0f64, 0.05..1.0f64).prop_map(|(cx, cy, r)| SetExpr::Ball {
                axes: vec![0, 1],
                center: vec![cx, cy],
                radius: r
            }),
            (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
                .prop_map(|(a, b, c)| SetExpr::HalfSpace { coeffs: vec![(0, a), (1, b)], rhs: c }),
            (-1.0..0.0f64, -1.0..0.0f64, 0.1..1.0f64, 0.1..1.0f64).prop_map(|(x, y, w, h)| SetExpr::Box {
                axes: vec![0, 1],
                lo: vec![x, y],
                hi: vec![x + w, y + h]
            }),
        ]
    }

    fn set() -> impl Strategy<Value = SetExpr> {
        leaf().prop_recursive(3, 12, 3, |inner| {
            prop_oneof![
                prop::collection::vec(inner.clone(), 1..3).prop_map(SetExpr::Union),
                prop::collection::vec(inner.clone(), 1..3).prop_map(SetExpr::Intersection),
                inner.prop_map(|s| SetExpr::Complement(Box::new(s))),
            ]
        })
    }

    proptest! {
        /// The implicit surface is ≤ 0 exactly on the set (away from round-off on boundaries).
        #[test]
        fn sign_is_membership(s in set()) {
            let g = grid();
            let v = evaluate::<f64>(&s, &g).expect("evaluates");
            let mut z = [0.0; 2];
            for (flat, &val) in v.iter().enumerate() {
                g.node(flat, &mut z);
                if val.abs() > 1e-9 {
                    prop_assert_eq!(val <= 0.0, s.contains(&z, &|_| None));
                }
            }
        }
    }
}
