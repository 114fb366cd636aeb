//! Danger sets: what a lower-priority vehicle must keep away from, built so that a feasible
//! verdict is a guarantee (`docs/src/guarantee.md`).
//!
//! The danger set that one admitted higher-priority vehicle `h` makes for a vehicle `l`, at output
//! sample `k` (the sample whose constraint the solver applies on `[t_k, t_{k+1}]`):
//!
//! 1. **cells**: `h`'s corridor is kept cell-wise ([`super::cells::corridor_cells`]): every grid
//!    cell in which both of its tubes may be `≤ 0` is in it, with all its corners. The x–y
//!    projection (minimum over the other axes) marks the corners of the cells' x–y rectangles,
//!    so every position `h` can take at a sample lies in a marked rectangle, however thin the
//!    corridor is. At a grid node the Euclidean distance to the marked nodes *is* the distance to
//!    the union of those rectangles (rectangles of a lattice are nearest to a lattice point at
//!    one of their corners), so the distance transform measures from the set the values
//!    represent, not from nodes;
//! 2. **sweep**: the marks of samples `k` and `k + 1` together, inflated by
//!    `v_h · Δt / 2` (`v_h` bounds `h`'s planar speed over its grid and inputs): on
//!    `[t_k, t_{k+1}]`, `h` is within `v_h Δt / 2` of where it was at `t_k` or will be at
//!    `t_{k+1}`;
//! 3. **clearance and bodies**: the scenario's clearance and both footprint radii;
//! 4. **numerics**: the solver's front error: `h` may truly be up to [`FRONT_CELLS`] x–y cells
//!    outside its corridor cells (measured, see there);
//! 5. **grid**: `l` is solved on its grid and moves between the nodes, where its value function
//!    is the multilinear interpolation of node values. The danger value is `dist − R`, a
//!    1-Lipschitz function of position, and an interpolation of a 1-Lipschitz function is below
//!    its true value by at most half the x–y cell diagonal, so that much more is kept.
//!
//! The danger value at a node is `dist(node, marked) − R` with
//! `R = clearance + footprints + grid + sampling + numerics` ([`Margins`]); lower vehicles' constraints
//! are `R − dist ≤ 0`. Under the assumptions the guide states (each vehicle's own value
//! function, interpolated, is its true one), a lower vehicle inside its satisfaction set is at
//! least `clearance + footprints` away from every admitted higher vehicle at every time.

use crate::hj::{self, SolveError};
use crate::results::Margins;
use ndarray::{Array3, Axis, Zip};

pub use crate::model::FRONT_CELLS;

/// The margins between a lower vehicle and one admitted higher one.
pub fn margins(clearance: f64, footprints: f64, spacing: [f64; 2], speed: f64, step: f64) -> Margins {
    let grid = 0.5 * spacing[0].hypot(spacing[1]);
    let sampling = 0.5 * speed * step;
    let numerics = crate::model::front_error(spacing);
    Margins {
        clearance,
        footprints,
        grid,
        sampling,
        numerics,
        total: clearance + footprints + grid + sampling + numerics,
    }
}

/// The larger of two margin sets (by total), for the report: a vehicle's margins are the
/// largest it keeps to any higher vehicle.
pub fn widest(a: Option<Margins>, b: Margins) -> Margins {
    match a {
        Some(a) if a.total >= b.total => a,
        _ => b,
    }
}

/// The danger value `[n_times, n_x, n_y]` of one higher vehicle from the x–y projection of its
/// cell-wise corridor (`≤ 0` at marked nodes): sample `k` marks samples `k` and `k + 1`
/// together, and every node gets its distance to the marks minus `radius` (marked nodes
/// `−radius`). A sample with no mark in either stays empty (`+big`).
pub fn danger_xy(
    corridor_xy: &Array3<f32>,
    spacing: [f64; 2],
    radius: f64,
    big: f32,
) -> Result<Array3<f32>, SolveError> {
    let samples = corridor_xy.len_of(Axis(0));
    let mut out = Array3::from_elem(corridor_xy.dim(), big);
    for k in 0..samples {
        let next = (k + 1).min(samples - 1);
        let mut marks = corridor_xy.index_axis(Axis(0), k).mapv(|v| if v <= 0.0 { -1.0f32 } else { 1.0 });
        Zip::from(&mut marks).and(corridor_xy.index_axis(Axis(0), next)).for_each(|m, &v| {
            if v <= 0.0 {
                *m = -1.0;
            }
        });
        if !marks.iter().any(|&m| m <= 0.0) {
            continue;
        }
        // Marked nodes are at distance 0: `inflate_2d` keeps `value − radius` there.
        marks.mapv_inplace(|m| if m <= 0.0 { 0.0 } else { 1.0 });
        let d = hj::inflate_2d(marks.view(), spacing, radius)?;
        out.index_axis_mut(Axis(0), k).assign(&d);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn margins_add_up_and_the_grid_term_is_half_the_cell_diagonal() {
        let m = margins(0.1, 0.3, [0.3, 0.4], 2.0, 0.2);
        assert!((m.grid - 0.25).abs() < 1e-12);
        assert!((m.sampling - 0.2).abs() < 1e-12);
        assert!((m.numerics - FRONT_CELLS * 0.4).abs() < 1e-12, "cells of the larger spacing");
        assert!((m.total - (0.1 + 0.3 + 0.25 + 0.2 + FRONT_CELLS * 0.4)).abs() < 1e-12);
        assert_eq!(widest(Some(m), margins(0.0, 0.0, [0.1, 0.1], 0.0, 0.2)), m);
    }

    #[test]
    fn danger_covers_both_ends_of_each_sample_interval() {
        // 1 × 7 positions (spacing 1), a mark at x = 1 at sample 0 and x = 5 at sample 1.
        let mut c = Array3::from_elem((3, 7, 1), 1.0f32);
        c[[0, 1, 0]] = -0.5;
        c[[1, 5, 0]] = -0.5;
        let d = danger_xy(&c, [1.0, 1.0], 0.5, 99.0).expect("valid");
        // Sample 0 covers the marks of samples 0 and 1.
        assert_eq!(d[[0, 1, 0]], -0.5);
        assert_eq!(d[[0, 5, 0]], -0.5);
        assert_eq!(d[[0, 3, 0]], 1.5, "distance 2 to both marks, minus the radius");
        // Sample 1 covers its own mark only (sample 2 is empty); sample 2 is empty.
        assert_eq!(d[[1, 1, 0]], 3.5);
        assert!(d.index_axis(Axis(0), 2).iter().all(|&v| v == 99.0));
    }
}
