//! Cell-wise set operations: what a grid can say about a set *between* its nodes.
//!
//! The runtime represents a set by a value function on the grid nodes, and the set between the
//! nodes by the value's multilinear interpolation. A point inside a grid cell has an
//! interpolated value that is a convex combination of the cell's `2^d` corner values, so it is
//! `≤ 0` only if some corner is `≤ 0`. Hence:
//!
//! - a cell *may meet* a set iff the minimum of the set's value over the cell's corners is
//!   `≤ 0` ([`cell_min`]);
//! - a cell may meet the intersection of two sets only if it may meet each of them, so the
//!   cells where both corner minima are `≤ 0` cover the (interpolated) intersection, however
//!   thin it is: two sets that overlap only between nodes still share a cell, whereas their
//!   node sets can be disjoint. That is how a corridor thinner than a cell stays in the danger
//!   set of lower vehicles instead of vanishing ([`corridor_cells`]);
//! - spreading a cell test back to nodes ([`node_min`]: the minimum over the cells a node is a
//!   corner of) gives the minimum over the node's neighbourhood ([`neighbourhood_min`]): `≤ 0`
//!   at every corner of every cell the set may touch, a node over-approximation whose x–y
//!   projection marks the corners of those cells.
//!
//! Periodic axes wrap (the cell between the last node and the first exists); on other axes a
//! node has one cell less on the far side.

use ndarray::{ArrayD, ArrayViewD, ArrayViewMutD, Axis, Zip};
use rayon::prelude::*;

/// In place: `a[i] ← min over the corners of the cell whose lowest corner is node i`. On a
/// non-periodic axis the last node starts no cell: its value becomes `+∞`.
pub fn cell_min(a: &mut ArrayViewMutD<'_, f32>, periodic: &[bool]) {
    passes(a, periodic, Pass::Cell);
}

/// In place: `a[i] ← min over the cells node i is a corner of` (the inverse spreading of
/// [`cell_min`]: `a` holds one value per cell, indexed by its lowest corner).
pub fn node_min(a: &mut ArrayViewMutD<'_, f32>, periodic: &[bool]) {
    passes(a, periodic, Pass::Node);
}

/// `pass` along every axis: on whole rows when `a` is contiguous in C order, on its lanes
/// otherwise (the same values either way).
fn passes(a: &mut ArrayViewMutD<'_, f32>, periodic: &[bool], pass: Pass) {
    let shape = a.shape().to_vec();
    match a.as_slice_mut() {
        Some(data) => {
            for (ax, &p) in periodic.iter().enumerate() {
                blocked_pass(data, &shape, ax, p, pass);
            }
        }
        None => lane_passes(a, periodic, pass),
    }
}

/// One of the two separable passes along an axis.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Pass {
    /// `x_i ← min(x_i, x_{i+1})`; the last node gets `min(x_{n−1}, x_0)` (periodic) or `+∞`.
    Cell,
    /// `x_i ← min(x_i, x_{i−1})`, from the last node down; the first gets `min(x_0, x_{n−1})`
    /// (periodic, with the old `x_{n−1}`) or keeps its value.
    Node,
}

/// `pass` along every axis of `a` on its lanes (any memory layout): the definition the blocked
/// passes reproduce bit for bit (same operations, same operand order).
fn lane_passes(a: &mut ArrayViewMutD<'_, f32>, periodic: &[bool], pass: Pass) {
    for (ax, &p) in periodic.iter().enumerate() {
        for mut lane in a.lanes_mut(Axis(ax)) {
            let n = lane.len();
            match pass {
                Pass::Cell => {
                    let first = lane[0];
                    for i in 0..n - 1 {
                        lane[i] = lane[i].min(lane[i + 1]);
                    }
                    lane[n - 1] = if p { lane[n - 1].min(first) } else { f32::INFINITY };
                }
                Pass::Node => {
                    let last = lane[n - 1];
                    for i in (1..n).rev() {
                        lane[i] = lane[i].min(lane[i - 1]);
                    }
                    if p {
                        lane[0] = lane[0].min(last);
                    }
                }
            }
        }
    }
}

/// `pass` along axis `ax` of C-order `data` of `shape`, as whole contiguous rows: the array is
/// `outer × n × inner` around the axis, and each step combines two rows of `inner` values
/// (vectorized), instead of walking one strided lane at a time. Same values as
/// [`lane_passes`], bit for bit.
fn blocked_pass(data: &mut [f32], shape: &[usize], ax: usize, periodic: bool, pass: Pass) {
    let n = shape[ax];
    let inner: usize = shape[ax + 1..].iter().product();
    if n == 0 || inner == 0 {
        return;
    }
    let block = n * inner;
    let mut wrap = vec![0f32; inner];
    for blk in data.chunks_exact_mut(block) {
        match pass {
            Pass::Cell => {
                if periodic {
                    wrap.copy_from_slice(&blk[..inner]);
                }
                for i in 0..n - 1 {
                    let (lo, hi) = blk.split_at_mut((i + 1) * inner);
                    let (row, next) = (&mut lo[i * inner..], &hi[..inner]);
                    row.iter_mut().zip(next).for_each(|(x, &y)| *x = x.min(y));
                }
                let last = &mut blk[(n - 1) * inner..];
                if periodic {
                    last.iter_mut().zip(&wrap).for_each(|(x, &y)| *x = x.min(y));
                } else {
                    last.fill(f32::INFINITY);
                }
            }
            Pass::Node => {
                if periodic {
                    wrap.copy_from_slice(&blk[(n - 1) * inner..]);
                }
                for i in (1..n).rev() {
                    let (lo, hi) = blk.split_at_mut(i * inner);
                    let (prev, row) = (&lo[(i - 1) * inner..], &mut hi[..inner]);
                    row.iter_mut().zip(prev).for_each(|(x, &y)| *x = x.min(y));
                }
                if periodic {
                    blk[..inner].iter_mut().zip(&wrap).for_each(|(x, &y)| *x = x.min(y));
                }
            }
        }
    }
}

/// The cell-wise intersection of tubes `[n_times, grid…]` (a corridor: its forward and its
/// backward tube): at each sample, `max over the tubes of (min of the tube over the node's
/// neighbourhood)`, the neighbourhood being every node that shares a cell with it. It is `≤ 0`
/// at every corner of every cell in which all tubes may be `≤ 0` (each tube has a corner `≤ 0`
/// there, and every corner of a cell neighbours every other), and wherever all tubes are `≤ 0`
/// at a node. Taking the neighbourhood minimum of each tube before the maximum (rather than
/// testing each cell) keeps the value as smooth as the tubes (each is only shifted by up to a
/// cell), so the corridor stays a usable value function for its optimal controller; it marks at
/// most the nodes within one cell of both tubes. A sample at which some tube has no node `≤ 0`
/// is empty (`big`).
pub fn corridor_cells(tubes: &[&ArrayD<f32>], periodic: &[bool], big: f32) -> ArrayD<f32> {
    let Some((first, rest)) = tubes.split_first() else { return ArrayD::zeros(ndarray::IxDyn(&[0])) };
    let rest: Vec<ArrayViewD<'_, f32>> = rest.iter().map(|t| t.view()).collect();
    let mut out = (*first).clone();
    out.axis_iter_mut(Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each(|(k, mut acc)| cells_sample(&mut acc, k, &rest, periodic, big));
    out
}

/// [`corridor_cells`] projected sample by sample with `project` (e.g. onto x–y), without the
/// whole cell-wise tube in memory: one sample per thread at a time. Sample `k` of the result is
/// `project` of sample `k` of [`corridor_cells`]'s.
pub fn corridor_cells_projected<T: Send>(
    tubes: &[ArrayViewD<'_, f32>],
    periodic: &[bool],
    big: f32,
    project: impl Fn(ndarray::ArrayViewD<'_, f32>) -> T + Sync,
) -> Vec<T> {
    let Some((first, rest)) = tubes.split_first() else { return Vec::new() };
    (0..first.len_of(Axis(0)))
        .into_par_iter()
        .map(|k| {
            let mut acc = first.index_axis(Axis(0), k).to_owned();
            cells_sample(&mut acc.view_mut(), k, rest, periodic, big);
            project(acc.view())
        })
        .collect()
}

/// Sample `k` of [`corridor_cells`], in place in `acc` (which holds sample `k` of the first tube).
fn cells_sample(
    acc: &mut ArrayViewMutD<'_, f32>,
    k: usize,
    rest: &[ArrayViewD<'_, f32>],
    periodic: &[bool],
    big: f32,
) {
    let live = |x: &f32| *x <= 0.0;
    if !acc.iter().any(live) || rest.iter().any(|t| !t.index_axis(Axis(0), k).iter().any(live)) {
        acc.fill(big);
        return;
    }
    neighbourhood_min(acc, periodic);
    for t in rest {
        let mut c = t.index_axis(Axis(0), k).to_owned();
        neighbourhood_min(&mut c.view_mut(), periodic);
        Zip::from(&mut *acc).and(&c).for_each(|x, &y| *x = x.max(y));
    }
    acc.mapv_inplace(|x| if x.is_finite() { x } else { big });
}

/// In place: the minimum over every node that shares a cell with the node (itself and its
/// neighbours up to one index away on every axis).
pub fn neighbourhood_min(a: &mut ArrayViewMutD<'_, f32>, periodic: &[bool]) {
    cell_min(a, periodic);
    node_min(a, periodic);
}

/// Whether some grid cell may meet both sets (one sample each, the grid's shape): the cell
/// test of [`corridor_cells`] without building the result.
///
/// Only the cells inside both sets' bounding boxes are tested: a cell has a corner `≤ 0` in a
/// set only if its lowest corner lies in the set's box grown by one node downwards, so on a
/// non-periodic axis the cells that may meet both start in `[max(lo_a, lo_b) − 1,
/// min(hi_a, hi_b)]` (and not at the last node, which starts no cell). Those cells' corners are
/// copied out (one node more on the high side) and tested as the whole grid would be; a
/// periodic axis is kept whole. The answer is that of the whole grid's test
/// (`the_bounding_box_test_is_the_whole_grids`).
pub fn cells_meet(a: ArrayViewD<'_, f32>, b: ArrayViewD<'_, f32>, periodic: &[bool]) -> bool {
    let (Some(ba), Some(bb)) = (live_box(&a), live_box(&b)) else { return false };
    let mut ranges = Vec::with_capacity(a.ndim());
    for (ax, &n) in a.shape().iter().enumerate() {
        if periodic.get(ax).copied().unwrap_or(false) {
            ranges.push((0, n));
            continue;
        }
        let lo = ba[ax].0.max(bb[ax].0).saturating_sub(1);
        let hi = ba[ax].1.min(bb[ax].1).min(n.saturating_sub(2));
        if n < 2 || lo > hi {
            return false;
        }
        ranges.push((lo, hi + 2));
    }
    let sub = |x: &ArrayViewD<'_, f32>| {
        let mut v = x.view();
        for (ax, &(lo, end)) in ranges.iter().enumerate() {
            v.slice_axis_inplace(Axis(ax), ndarray::Slice::from(lo..end));
        }
        v.as_standard_layout().into_owned()
    };
    let (mut ca, mut cb) = (sub(&a), sub(&b));
    cell_min(&mut ca.view_mut(), periodic);
    cell_min(&mut cb.view_mut(), periodic);
    Zip::from(&ca).and(&cb).fold(false, |acc, &x, &y| acc || x.max(y) <= 0.0)
}

/// Per axis, the lowest and highest index of a node `≤ 0` (`None`: no such node), from one
/// parallel scan of the values in memory order.
fn live_box(a: &ArrayViewD<'_, f32>) -> Option<Vec<(usize, usize)>> {
    let shape = a.shape().to_vec();
    let d = shape.len();
    let std = a.as_standard_layout();
    let data = std.as_slice().expect("invariant: a standard-layout array is contiguous");
    let mut strides = vec![1usize; d];
    for ax in (0..d.saturating_sub(1)).rev() {
        strides[ax] = strides[ax + 1] * shape[ax + 1];
    }
    let merge = |x: Option<Vec<(usize, usize)>>, y: Option<Vec<(usize, usize)>>| match (x, y) {
        (Some(x), Some(y)) => Some(x.iter().zip(&y).map(|(p, q)| (p.0.min(q.0), p.1.max(q.1))).collect()),
        (x, None) => x,
        (None, y) => y,
    };
    const BLOCK: usize = 1 << 16;
    data.par_chunks(BLOCK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut found: Option<Vec<(usize, usize)>> = None;
            for (j, _) in chunk.iter().enumerate().filter(|(_, v)| **v <= 0.0) {
                let flat = c * BLOCK + j;
                let here = found.get_or_insert_with(|| vec![(usize::MAX, 0); d]);
                for ax in 0..d {
                    let i = flat / strides[ax] % shape[ax];
                    here[ax] = (here[ax].0.min(i), here[ax].1.max(i));
                }
            }
            found
        })
        .reduce(|| None, merge)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array, IxDyn};

    /// Brute force: the minimum over the neighbourhood (±1 on every axis, wrapping periodic
    /// axes, clipped on the others), then the maximum over the tubes.
    fn brute(f: &ArrayD<f32>, b: &ArrayD<f32>, periodic: &[bool]) -> ArrayD<f32> {
        let shape = f.shape().to_vec();
        let d = shape.len();
        let nbh_min = |x: &ArrayD<f32>, node: &[usize]| -> f32 {
            let mut m = f32::INFINITY;
            for code in 0..3usize.pow(d as u32) {
                let mut idx = vec![0; d];
                let mut ok = true;
                let mut c = code;
                for a in 0..d {
                    let off = (c % 3) as isize - 1;
                    c /= 3;
                    let i = node[a] as isize + off;
                    let n = shape[a] as isize;
                    if i < 0 || i >= n {
                        if periodic[a] {
                            idx[a] = ((i + n) % n) as usize;
                        } else {
                            ok = false;
                        }
                    } else {
                        idx[a] = i as usize;
                    }
                }
                if ok {
                    m = m.min(x[IxDyn(&idx)]);
                }
            }
            m
        };
        Array::from_shape_fn(IxDyn(&shape), |ix| {
            let node: Vec<usize> = (0..d).map(|a| ix[a]).collect();
            nbh_min(f, &node).max(nbh_min(b, &node))
        })
    }

    proptest::proptest! {
        /// The bounding-box test gives the answer of the whole grid's cell test (both sets'
        /// cell minima everywhere, then any cell where both are `≤ 0`), on bounded and
        /// periodic axes, for sparse and dense sets and for non-contiguous views.
        #[test]
        fn the_bounding_box_test_is_the_whole_grids(
            shape in proptest::collection::vec(1usize..7, 1..5),
            periodic_bits in 0u8..16,
            seed in proptest::prelude::any::<u64>(),
            density_a in 0.0f64..0.3,
            density_b in 0.0f64..0.3,
            transpose in proptest::bool::ANY,
        ) {
            let d = shape.len();
            let periodic: Vec<bool> = (0..d).map(|a| periodic_bits >> a & 1 == 1).collect();
            let mut state = seed | 1;
            let mut rnd = move || {
                state ^= state << 13; state ^= state >> 7; state ^= state << 17;
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            let mut make = |density: f64| {
                Array::from_shape_fn(IxDyn(&shape), |_| {
                    let u = rnd();
                    if u < density { -(u as f32) } else if u < density + 0.05 { 0.0 } else { u as f32 }
                })
            };
            let (a, b) = (make(density_a), make(density_b));
            let whole = {
                let (mut ca, mut cb) = (a.clone(), b.clone());
                cell_min(&mut ca.view_mut(), &periodic);
                cell_min(&mut cb.view_mut(), &periodic);
                Zip::from(&ca).and(&cb).fold(false, |acc, &x, &y| acc || x.max(y) <= 0.0)
            };
            proptest::prop_assert_eq!(cells_meet(a.view(), b.view(), &periodic), whole);
            if transpose {
                // The same grid held in reverse axis order, viewed back: not contiguous.
                let (ta, tb) = (a.t().as_standard_layout().into_owned(), b.t().as_standard_layout().into_owned());
                proptest::prop_assert_eq!(cells_meet(ta.t(), tb.t(), &periodic), whole);
            }
        }
    }

    #[test]
    fn blocked_passes_equal_the_lane_passes_bit_for_bit() {
        // Every axis position, periodic and not, with ±0 and repeated values; a non-contiguous
        // view takes the lane path and must agree as well.
        let mut seed = 11u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let v = ((seed >> 40) % 7) as f32 - 3.0;
            if v == 0.0 && seed & 1 == 1 { -0.0 } else { v * 0.25 }
        };
        for shape in [vec![7usize], vec![4, 5], vec![3, 1, 4], vec![2, 3, 4, 5], vec![5, 2, 1, 3, 2]] {
            let d = shape.len();
            let a = Array::from_shape_fn(IxDyn(&shape), |_| rnd());
            for mask in 0..(1u32 << d) {
                let periodic: Vec<bool> = (0..d).map(|k| mask >> k & 1 == 1).collect();
                for pass in [Pass::Cell, Pass::Node] {
                    let mut want = a.clone();
                    lane_passes(&mut want.view_mut(), &periodic, pass);
                    let mut got = a.clone();
                    match pass {
                        Pass::Cell => cell_min(&mut got.view_mut(), &periodic),
                        Pass::Node => node_min(&mut got.view_mut(), &periodic),
                    }
                    let same = got.iter().zip(want.iter()).all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "{shape:?} {periodic:?} {pass:?}");
                }
            }
        }
        let a = Array::from_shape_fn(IxDyn(&[4, 6]), |_| rnd());
        let mut t = a.t().to_owned();
        let mut v = a.clone();
        let mut view = v.view_mut().reversed_axes();
        assert!(view.as_slice_mut().is_none());
        cell_min(&mut view, &[true, false]);
        cell_min(&mut t.view_mut(), &[true, false]);
        assert!(view.iter().zip(t.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
    }

    #[test]
    fn separable_passes_match_neighbourhood_enumeration_on_periodic_and_bounded_axes() {
        let shape = [5usize, 4, 3];
        let periodic = [false, true, false];
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 33) as f32 / (1u64 << 31) as f32) - 0.5
        };
        let f = Array::from_shape_fn(IxDyn(&shape), |_| rnd());
        let b = Array::from_shape_fn(IxDyn(&shape), |_| rnd());
        let want = brute(&f, &b, &periodic);
        let mut tf = f.clone().insert_axis(Axis(0));
        let tb = b.clone().insert_axis(Axis(0));
        tf = corridor_cells(&[&tf, &tb], &periodic, 1e6);
        for (got, want) in tf.index_axis(Axis(0), 0).iter().zip(want.iter()) {
            assert_eq!(got, want);
        }
    }

    #[test]
    fn two_sets_that_meet_only_between_nodes_share_a_cell() {
        // 1-D grid x = 0, 1, ..., 9 (spacing 1): F = {x ≤ 4.6}, B = {x ≥ 4.4}. Their node sets
        // are disjoint, but the true intersection [4.4, 4.6] lies in the cell [4, 5].
        let x = Array::from_shape_fn(IxDyn(&[1, 10]), |ix| ix[1] as f32);
        let f = x.mapv(|x| x - 4.6);
        let b = x.mapv(|x| 4.4 - x);
        assert!(!Zip::from(&f).and(&b).fold(false, |acc, &a, &c| acc || a.max(c) <= 0.0), "no common node");
        let c = corridor_cells(&[&f, &b], &[false], 1e6);
        let marked: Vec<usize> = (0..10).filter(|&i| c[[0, i]] <= 0.0).collect();
        assert_eq!(marked, vec![4, 5], "both corners of the cell [4, 5]");
        assert!(cells_meet(f.index_axis(Axis(0), 0), b.index_axis(Axis(0), 0), &[false]));
        // Sets two cells apart do not meet.
        let b2 = x.mapv(|x| 6.5 - x);
        let f2 = x.mapv(|x| x - 4.0);
        assert!(!cells_meet(f2.index_axis(Axis(0), 0), b2.index_axis(Axis(0), 0), &[false]));
        let c2 = corridor_cells(&[&f2, &b2], &[false], 1e6);
        assert!(c2.iter().all(|&v| v > 0.0));
    }

    #[test]
    fn a_sample_where_a_tube_is_empty_stays_empty() {
        let f = Array::from_elem(IxDyn(&[2, 3, 3]), 1.0f32);
        let mut b = Array::from_elem(IxDyn(&[2, 3, 3]), -1.0f32);
        b[[1, 0, 0]] = 2.0;
        let c = corridor_cells(&[&f, &b], &[false, false], 9.0);
        assert!(c.iter().all(|&v| v == 9.0));
    }

    #[test]
    fn projected_cells_equal_the_projection_of_the_cells_bit_for_bit() {
        // 3 samples of a 5×4×3 grid (x, theta, y), the last axis periodic; values with ±0.
        let wave = |ix: IxDyn, phase: f32| {
            let (k, i, j, l) = (ix[0] as f32, ix[1] as f32, ix[2] as f32, ix[3] as f32);
            let v = ((i - 2.0 + 0.7 * k).abs() + (l - 1.0).abs() * 0.5 - 1.2 + 0.1 * (j * phase).sin())
                .round()
                * 0.5;
            if v == 0.0 && (i as usize + l as usize).is_multiple_of(2) { -0.0 } else { v }
        };
        let f = Array::from_shape_fn(IxDyn(&[3, 5, 4, 3]), |ix| wave(ix, 1.0));
        let b = Array::from_shape_fn(IxDyn(&[3, 5, 4, 3]), |ix| wave(ix, 2.0) - 0.5);
        let periodic = [false, false, true];
        let position = [0, 2];
        let whole =
            crate::results::project_tube_xy(&corridor_cells(&[&f, &b], &periodic, 7.0).view(), position);
        let per = corridor_cells_projected(&[f.view(), b.view()], &periodic, 7.0, |s| {
            crate::results::project_tube_xy(&s.insert_axis(Axis(0)), position)
        });
        assert_eq!(per.len(), 3);
        for (k, p) in per.iter().enumerate() {
            let a = whole.index_axis(Axis(0), k);
            let b = p.index_axis(Axis(0), 0);
            assert!(a.iter().zip(b.iter()).all(|(x, y)| x.to_bits() == y.to_bits()), "sample {k}");
        }
        assert!(whole.iter().any(|&v| v <= 0.0) && whole.iter().any(|&v| v == 7.0 || v > 0.0));
    }
}
