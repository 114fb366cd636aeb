//! Values of plan nodes during execution: implicit surfaces that are fixed, given per output
//! sample (tubes), or given per sample on the position plane only (danger sets), and lazy set
//! operations over them.
//!
//! A danger set is a function of `(x, y, t)`; broadcasting it over the other axes for all 51
//! samples would cost one full tube (468 MB on the reference grid) per use. Instead a node's
//! value stays a small expression tree ([`Field`]) and the solver asks for one sample at a time
//! ([`Field::fill`]), which writes that sample into a caller's buffer. Fixed (time-invariant)
//! operations are folded when built, so only time-varying structure is lazy.
//!
//! Every value is an implicit surface (`≤ 0` inside); complement is negation, intersection
//! `max`, union `min`, as in [`crate::hj::surface`].

use ndarray::{Array3, ArrayD, Axis, IxDyn};
use rayon::prelude::*;
use std::sync::Arc;

/// A node's value.
#[derive(Clone, Debug)]
pub enum Field {
    /// The same surface at every sample (shape = the grid's).
    Static(Arc<ArrayD<f32>>),
    /// One surface per output sample: shape `[n_times, n_1, …, n_d]`.
    Tube(Arc<ArrayD<f32>>),
    /// One surface per sample on the position plane, `[n_times, n_x, n_y]`, constant along the
    /// other axes (`axes` = the grid axes of x and y, increasing).
    Xy {
        xy: Arc<Array3<f32>>,
        axes: [usize; 2],
    },
    /// A tube held only over the samples `first..first + n` (shape `[n, n_1, …, n_d]`), empty
    /// (`big` at every node) at every other sample: a forward corridor tube, which is computed
    /// from its departure window up to the arrival window only, so the samples outside are never
    /// held in memory.
    Window {
        tube: Arc<ArrayD<f32>>,
        first: usize,
        big: f32,
    },
    Complement(Box<Field>),
    Intersection(Vec<Field>),
    Union(Vec<Field>),
}

impl Field {
    /// Whether the value depends on the sample.
    pub fn is_varying(&self) -> bool {
        match self {
            Field::Static(_) => false,
            Field::Tube(_) | Field::Xy { .. } | Field::Window { .. } => true,
            Field::Complement(a) => a.is_varying(),
            Field::Intersection(xs) | Field::Union(xs) => xs.iter().any(Field::is_varying),
        }
    }

    /// The complement, folded when fixed.
    pub fn complement(self) -> Field {
        match self {
            Field::Static(a) => Field::Static(Arc::new(a.mapv(|v| -v))),
            Field::Complement(a) => *a,
            f => Field::Complement(Box::new(f)),
        }
    }

    /// Intersection (`max`), folded when every operand is fixed.
    pub fn intersection(of: Vec<Field>) -> Field {
        Self::combine(of, true)
    }

    /// Union (`min`), folded when every operand is fixed.
    pub fn union(of: Vec<Field>) -> Field {
        Self::combine(of, false)
    }

    fn combine(of: Vec<Field>, max: bool) -> Field {
        if of.len() == 1 {
            return of.into_iter().next().expect("invariant: one operand");
        }
        if of.iter().all(|f| !f.is_varying()) {
            let mut it = of.into_iter().filter_map(|f| match f {
                Field::Static(a) => Some(a),
                _ => None,
            });
            let Some(first) = it.next() else {
                // No operand: the identity of the operation.
                return Field::Union(Vec::new());
            };
            let mut acc = Arc::unwrap_or_clone(first);
            for a in it {
                ndarray::Zip::from(&mut acc)
                    .and(&*a)
                    .for_each(|x, &y| *x = if max { x.max(y) } else { x.min(y) });
            }
            return Field::Static(Arc::new(acc));
        }
        if max { Field::Intersection(of) } else { Field::Union(of) }
    }

    /// Write sample `k` into `out` (C order, `shape` = the grid's shape). Intersection of no
    /// operand is everything (`-∞`), union of none is nothing (`+∞`).
    pub fn fill(&self, k: usize, shape: &[usize], out: &mut [f32]) {
        match self {
            Field::Static(a) => copy_into(a.view(), out),
            Field::Tube(t) => copy_into(t.index_axis(Axis(0), k), out),
            Field::Window { tube, first, big } => match held_index(k, *first, tube.len_of(Axis(0))) {
                Some(i) => copy_into(tube.index_axis(Axis(0), i), out),
                None => out.par_iter_mut().for_each(|o| *o = *big),
            },
            Field::Xy { xy, axes } => {
                let plane = xy.index_axis(Axis(0), k);
                let strides = strides(shape);
                let (sx, nx, sy, ny) = (strides[axes[0]], shape[axes[0]], strides[axes[1]], shape[axes[1]]);
                out.par_chunks_mut(1 << 14).enumerate().for_each(|(c, chunk)| {
                    let base = c << 14;
                    for (j, o) in chunk.iter_mut().enumerate() {
                        let flat = base + j;
                        *o = plane[((flat / sx) % nx, (flat / sy) % ny)];
                    }
                });
            }
            Field::Complement(a) => {
                a.fill(k, shape, out);
                out.par_iter_mut().for_each(|v| *v = -*v);
            }
            Field::Intersection(xs) | Field::Union(xs) => {
                let max = matches!(self, Field::Intersection(_));
                let Some((first, rest)) = xs.split_first() else {
                    let v = if max { f32::NEG_INFINITY } else { f32::INFINITY };
                    out.iter_mut().for_each(|o| *o = v);
                    return;
                };
                first.fill(k, shape, out);
                let mut tmp = vec![0f32; out.len()];
                for x in rest {
                    x.fill(k, shape, &mut tmp);
                    out.par_iter_mut().zip(tmp.par_iter()).for_each(|(o, &t)| {
                        *o = if max { o.max(t) } else { o.min(t) };
                    });
                }
            }
        }
    }

    /// Sample `k` as an array of the grid's shape.
    pub fn sample(&self, k: usize, shape: &[usize]) -> ArrayD<f32> {
        let mut out = vec![0f32; shape.iter().product()];
        self.fill(k, shape, &mut out);
        ArrayD::from_shape_vec(IxDyn(shape), out).expect("invariant: buffer has the grid's size")
    }

    /// Whether sample `k` has a node with value `≤ 0`.
    pub fn nonempty_at(&self, k: usize, shape: &[usize], buf: &mut [f32]) -> bool {
        self.fill(k, shape, buf);
        buf.par_iter().any(|&v| v <= 0.0)
    }

    /// The whole value as a tube `[n_times, grid…]` (a copy, unless it already is one; a
    /// [`Field::Window`] is filled out with its empty samples).
    pub fn to_tube(&self, samples: usize, shape: &[usize]) -> Arc<ArrayD<f32>> {
        if let Field::Tube(t) = self {
            return t.clone();
        }
        let n: usize = shape.iter().product();
        let mut data = vec![0f32; samples * n];
        for (k, chunk) in data.chunks_mut(n).enumerate() {
            self.fill(k, shape, chunk);
        }
        let mut full = vec![samples];
        full.extend_from_slice(shape);
        Arc::new(ArrayD::from_shape_vec(IxDyn(&full), data).expect("invariant: buffer has the tube's size"))
    }
}

/// Which of a [`Field::Window`]'s held samples `first..first + len` sample `k` is, if any.
pub(super) fn held_index(k: usize, first: usize, len: usize) -> Option<usize> {
    k.checked_sub(first).filter(|&i| i < len)
}

fn strides(shape: &[usize]) -> Vec<usize> {
    let mut s = vec![1; shape.len()];
    for i in (0..shape.len().saturating_sub(1)).rev() {
        s[i] = s[i + 1] * shape[i + 1];
    }
    s
}

fn copy_into(a: ndarray::ArrayViewD<'_, f32>, out: &mut [f32]) {
    match a.as_slice() {
        Some(s) => out.par_iter_mut().zip(s.par_iter()).for_each(|(o, &v)| *o = v),
        None => out.iter_mut().zip(a.iter()).for_each(|(o, &v)| *o = v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array;

    fn shape() -> Vec<usize> {
        vec![3, 4, 2]
    }

    #[test]
    fn xy_fields_broadcast_over_the_other_axes() {
        let xy = Array3::from_shape_fn((2, 3, 4), |(k, i, j)| (100 * k + 10 * i + j) as f32);
        let f = Field::Xy { xy: Arc::new(xy), axes: [0, 1] };
        let s = f.sample(1, &shape());
        for ((i, j, l), &v) in s.clone().into_dimensionality::<ndarray::Ix3>().expect("3-d").indexed_iter() {
            assert_eq!(v, (100 + 10 * i + j) as f32, "at {i} {j} {l}");
        }
        // Position axes that are not the leading ones.
        let xy = Array3::from_shape_fn((1, 3, 2), |(_, i, l)| (10 * i + l) as f32);
        let f = Field::Xy { xy: Arc::new(xy), axes: [0, 2] };
        let s = f.sample(0, &shape());
        assert_eq!(s[[2, 3, 1]], 21.0);
        assert_eq!(s[[1, 0, 0]], 10.0);
    }

    #[test]
    fn a_window_is_its_tube_inside_and_empty_outside() {
        let tube = Array::from_shape_fn(IxDyn(&[2, 3, 4, 2]), |ix| ix[0] as f32 - 0.5 + ix[1] as f32 * 0.01);
        let w = Field::Window { tube: Arc::new(tube.clone()), first: 3, big: 9.0 };
        assert!(w.is_varying());
        let whole = w.to_tube(6, &shape());
        assert_eq!(whole.shape(), &[6, 3, 4, 2]);
        for k in 0..6 {
            let s = whole.index_axis(Axis(0), k);
            match k {
                3 | 4 => assert_eq!(s, tube.index_axis(Axis(0), k - 3), "sample {k}"),
                _ => assert!(s.iter().all(|&v| v == 9.0), "sample {k} is empty"),
            }
        }
        let mut buf = vec![0f32; 24];
        assert!(w.nonempty_at(3, &shape(), &mut buf) && !w.nonempty_at(4, &shape(), &mut buf));
        assert!(!w.nonempty_at(5, &shape(), &mut buf) && !w.nonempty_at(0, &shape(), &mut buf));
        assert_eq!(w.complement().sample(1, &shape())[[0, 0, 0]], -9.0);
    }

    #[test]
    fn set_operations_fold_when_fixed_and_stay_lazy_when_varying() {
        let a = Field::Static(Arc::new(Array::from_elem(IxDyn(&shape()), 1.0f32)));
        let b = Field::Static(Arc::new(Array::from_shape_fn(IxDyn(&shape()), |ix| ix[0] as f32 - 1.0)));
        let i = Field::intersection(vec![a.clone(), b.clone()]);
        assert!(matches!(i, Field::Static(_)));
        assert_eq!(i.sample(0, &shape())[[2, 0, 0]], 1.0);
        let u = Field::union(vec![a.clone(), b.clone().complement()]);
        assert_eq!(u.sample(0, &shape())[[2, 0, 0]], -1.0);
        let tube = Array::from_shape_fn(IxDyn(&[2, 3, 4, 2]), |ix| ix[0] as f32 - 0.5);
        let t = Field::Tube(Arc::new(tube));
        let lazy = Field::intersection(vec![b, t.complement()]);
        assert!(lazy.is_varying());
        let mut buf = vec![0f32; 24];
        // Sample 0: max(b, 0.5) > 0 everywhere; sample 1: max(b, -0.5) ≤ 0 where b ≤ 0.
        assert!(!lazy.nonempty_at(0, &shape(), &mut buf));
        assert!(lazy.nonempty_at(1, &shape(), &mut buf));
        let whole = lazy.to_tube(2, &shape());
        assert_eq!(whole.shape(), &[2, 3, 4, 2]);
        assert_eq!(whole[[1, 0, 0, 0]], -0.5);
        assert_eq!(whole[[0, 2, 0, 0]], 1.0);
    }
}
