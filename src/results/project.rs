//! Projections of tubes on the x–y plane and outlines of box-like sets.

use ndarray::{Array2, Array3, ArrayD, ArrayViewD, Axis, Ix2, Ix3};

use crate::model::SetExpr;

/// Minimum over every axis not in `keep` (indices into `values`' axes): the projection of an
/// implicit surface onto the kept axes (a point is in the projection iff some point above it
/// is in the set). The kept axes stay in their original order. NaNs are ignored.
///
/// Memory: the first fold reads `values` in place (no copy of the full tube); each fold's result
/// is smaller than its input.
pub fn project_min(values: &ArrayViewD<f32>, keep: &[usize]) -> ArrayD<f32> {
    let min = |&acc: &f32, &x: &f32| acc.min(x);
    // Fold the outermost dropped axis first: its sub-views keep the inner axes contiguous.
    // After each fold the later axes' indices shift down by one.
    let mut dropped = (0..values.ndim()).filter(|a| !keep.contains(a)).enumerate().map(|(k, a)| a - k);
    let Some(first) = dropped.next() else { return values.to_owned() };
    let mut out = values.fold_axis(Axis(first), f32::INFINITY, min);
    for ax in dropped {
        out = out.fold_axis(Axis(ax), f32::INFINITY, min);
    }
    out
}

/// Projection of a full tube `[n_times, n_1, ..., n_d]` onto x–y: `[n_times, n_x, n_y]`.
pub fn project_tube_xy(tube: &ArrayViewD<f32>, position_axes: [usize; 2]) -> Array3<f32> {
    let [px, py] = position_axes;
    let p = project_min(tube, &[0, 1 + px, 1 + py]);
    let p = if px < py { p } else { p.permuted_axes(ndarray::IxDyn(&[0, 2, 1])) };
    p.into_dimensionality::<Ix3>().expect("invariant: three kept axes").as_standard_layout().to_owned()
}

/// Projection of a state-space array `[n_1, ..., n_d]` onto x–y: `[n_x, n_y]`.
pub fn project_xy(values: &ArrayViewD<f32>, position_axes: [usize; 2]) -> Array2<f32> {
    let [px, py] = position_axes;
    let p = project_min(values, &[px, py]);
    let p = if px < py { p } else { p.reversed_axes() };
    p.into_dimensionality::<Ix2>().expect("invariant: two kept axes").as_standard_layout().to_owned()
}

/// The x–y outline of a box-like set, for [`ResultsWriter::add_box`]: the set's projection on
/// the position axes `[px, py]` as a polygon (counter-clockwise), clipped to `bounds`
/// (`[[x_lo, x_hi], [y_lo, y_hi]]`, e.g. the grid's). Handles [`SetExpr::Box`],
/// [`SetExpr::Interval`], [`SetExpr::Full`], a [`SetExpr::Polygon`] in the x–y plane, and
/// intersections of axis-aligned ones; constraints on the other axes (heading, speed) do not
/// change the projection and are ignored. Returns `None` for any other set (unions, balls,
/// complements, ...), or an empty projection; plot those from an x–y region array instead.
pub fn xy_outline(set: &SetExpr, position_axes: [usize; 2], bounds: [[f64; 2]; 2]) -> Option<Vec<[f64; 2]>> {
    if let SetExpr::Polygon { axes, vertices } = set {
        return if *axes == position_axes {
            Some(vertices.clone())
        } else if *axes == [position_axes[1], position_axes[0]] {
            // Swapping the coordinates mirrors the polygon: reverse to stay counter-clockwise.
            Some(vertices.iter().rev().map(|&[a, b]| [b, a]).collect())
        } else {
            None
        };
    }
    let [[x0, x1], [y0, y1]] = xy_rect(set, position_axes, bounds)?;
    if x0 >= x1 || y0 >= y1 {
        return None;
    }
    Some(vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
}

/// The axis-aligned rectangle of an axis-aligned set's projection, or `None`.
pub(super) fn xy_rect(set: &SetExpr, [px, py]: [usize; 2], bounds: [[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let clip = |r: [[f64; 2]; 2], axis: usize, lo: f64, hi: f64| {
        let mut r = r;
        for (k, p) in [px, py].into_iter().enumerate() {
            if axis == p {
                r[k] = [r[k][0].max(lo), r[k][1].min(hi)];
            }
        }
        r
    };
    match set {
        SetExpr::Full => Some(bounds),
        SetExpr::Interval { axis, lo, hi } => Some(clip(bounds, *axis, *lo, *hi)),
        SetExpr::AngleInterval { axis, .. } if *axis != px && *axis != py => Some(bounds),
        SetExpr::Box { axes, lo, hi } => {
            Some(axes.iter().zip(lo.iter().zip(hi)).fold(bounds, |r, (&a, (&l, &h))| clip(r, a, l, h)))
        }
        SetExpr::Intersection(parts) => parts.iter().try_fold(bounds, |r, part| {
            let p = xy_rect(part, [px, py], bounds)?;
            Some([[r[0][0].max(p[0][0]), r[0][1].min(p[0][1])], [r[1][0].max(p[1][0]), r[1][1].min(p[1][1])]])
        }),
        _ => None,
    }
}
