//! The Cartesian grid of a state space: node coordinates (in `f64`), spacings, strides, and the
//! boundary rule per axis (periodic wrap, or the reference's "extrapolate away from zero").

use super::SolveError;
use crate::model::{GridAxis, GridSpec};

/// A validated grid. Values on it are C-order arrays with axes in state order (the last axis is
/// contiguous), shape `[n_0, …, n_{d-1}]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub axes: Vec<GridAxis>,
    /// Node coordinates per axis (periodic axes exclude the endpoint `hi`).
    pub coords: Vec<Vec<f64>>,
    /// Spacing per axis.
    pub spacing: Vec<f64>,
    shape: Vec<usize>,
    strides: Vec<usize>,
}

impl Grid {
    /// Validate a grid specification: at least one axis, each with `n >= 2` nodes and finite
    /// bounds `lo < hi`.
    pub fn new(spec: &GridSpec) -> Result<Grid, SolveError> {
        if spec.axes.is_empty() {
            return Err(SolveError::AxisTooSmall { axis: 0, n: 0 });
        }
        for (i, a) in spec.axes.iter().enumerate() {
            if a.n < 2 {
                return Err(SolveError::AxisTooSmall { axis: i, n: a.n });
            }
            if !(a.lo.is_finite() && a.hi.is_finite() && a.lo < a.hi) {
                return Err(SolveError::BadAxisBounds { axis: i, lo: a.lo, hi: a.hi });
            }
        }
        // Overflow-checked before anything is allocated: a grid whose coordinates and one array
        // over it cannot fit in memory is refused, never aborted on.
        let limit = super::memory::physical_memory().unwrap_or(isize::MAX as u64).min(isize::MAX as u64);
        match super::memory::grid_bytes(spec) {
            Some(b) if b <= limit => {}
            needed => return Err(SolveError::MemoryLimit { needed: needed.unwrap_or(u64::MAX), limit }),
        }
        let shape = spec.shape();
        let mut strides = vec![1; shape.len()];
        for i in (0..shape.len().saturating_sub(1)).rev() {
            strides[i] = strides[i + 1] * shape[i + 1];
        }
        Ok(Grid {
            coords: spec.axes.iter().map(|a| (0..a.n).map(|k| a.coord(k)).collect()).collect(),
            spacing: spec.axes.iter().map(|a| a.spacing()).collect(),
            axes: spec.axes.clone(),
            shape,
            strides,
        })
    }

    pub fn dim(&self) -> usize {
        self.axes.len()
    }

    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    /// Element strides of the C-order layout.
    pub fn strides(&self) -> &[usize] {
        &self.strides
    }

    pub fn num_nodes(&self) -> usize {
        self.shape.iter().product()
    }

    pub fn is_periodic(&self, axis: usize) -> bool {
        self.axes[axis].periodic
    }

    /// The period of a periodic axis (`hi - lo`).
    pub fn period(&self, axis: usize) -> Option<f64> {
        let a = &self.axes[axis];
        a.periodic.then_some(a.hi - a.lo)
    }

    /// A finite magnitude larger than any implicit-surface value on the grid (twice the box
    /// diagonal, plus one): the value of `Empty` (and `-big` that of `Full`).
    pub fn big(&self) -> f64 {
        2.0 * self.axes.iter().map(|a| (a.hi - a.lo).powi(2)).sum::<f64>().sqrt() + 1.0
    }

    /// The coordinates of the node with flat (C-order) index `flat`, written into `z`.
    pub fn node(&self, flat: usize, z: &mut [f64]) {
        let mut rem = flat;
        for i in 0..self.dim() {
            let k = rem / self.strides[i];
            rem %= self.strides[i];
            z[i] = self.coords[i][k];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_axes_exclude_the_endpoint_and_strides_are_c_order() {
        let spec = GridSpec {
            axes: vec![
                GridAxis { lo: 0.0, hi: 1.0, n: 11, periodic: false },
                GridAxis { lo: -3.0, hi: 3.0, n: 6, periodic: true },
            ],
        };
        let g = Grid::new(&spec).expect("valid");
        assert_eq!(g.strides(), &[6, 1]);
        assert_eq!(g.coords[1], vec![-3.0, -2.0, -1.0, 0.0, 1.0, 2.0]);
        let mut z = [0.0; 2];
        g.node(6 * 3 + 4, &mut z);
        assert_eq!(z, [g.coords[0][3], 1.0]);
        assert!(matches!(
            Grid::new(&GridSpec { axes: vec![GridAxis { lo: 0.0, hi: 1.0, n: 1, periodic: false }] }),
            Err(SolveError::AxisTooSmall { axis: 0, n: 1 })
        ));
    }

    #[test]
    fn huge_grids_are_refused_before_allocating() {
        for ns in [vec![10_000_000_000usize], vec![usize::MAX, 2], vec![1 << 32, 1 << 32]] {
            let spec = GridSpec {
                axes: ns.iter().map(|&n| GridAxis { lo: 0.0, hi: 1.0, n, periodic: false }).collect(),
            };
            assert!(matches!(Grid::new(&spec), Err(SolveError::MemoryLimit { .. })), "{ns:?}");
        }
    }
}
