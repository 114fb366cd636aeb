//! The time-stepping driver: problems (backward reach tube, reach-avoid, invariance, online
//! re-solve; forward tubes are these problems on the reversed dynamics), CFL sub-steps between output samples, TVD Runge-Kutta, the value
//! post-processor once per full step, guards, and progress reporting.

use super::dispatch::Isa;
use super::kernel::{self, Layout, Post, Scratch, StageCoefs};
use super::stencil::{Eno2, Stencil, Upwind1, Weno3, Weno5};
use super::{Dynamics, Grid, Real, Scheme, SolveError, SolverSettings, TimeIntegrator, Tube};
use crate::model::TimeSpec;
use ndarray::{ArrayD, ArrayViewD, IxDyn};
use rayon::prelude::*;
use std::time::Instant;

/// A target or constraint surface: fixed, or given per output sample.
pub enum TimeField<'a, T> {
    /// No set (no target term / no constraint).
    None,
    /// The same surface at every sample.
    Constant(ArrayViewD<'a, T>),
    /// `fill(k, out)` writes the surface of output sample `k` (time `k·step`) into `out`
    /// (C-order, the grid's size). Used for sub-steps in `(t_k, t_{k+1}]` … see [`solve`].
    PerSample(&'a (dyn Fn(usize, &mut [T]) + Sync)),
}

/// What to compute. Value functions are `≤ 0` inside sets (targets `l`, constraints `g > 0`
/// where violated).
pub enum Problem<'a, T> {
    /// Backward reachable tube of `target`: `V(T) = l`, Hamiltonian post-processor `min(·, 0)`.
    /// A time-varying target also applies `V ← min(V, l(t))` after every full step.
    BackwardReach { target: TimeField<'a, T> },
    /// Reach-avoid tube `R(G; C)`: `V(T) = max(min(seed, l), g)` (`seed` defaults to `l`), and
    /// `V ← max(min(V, l(t)), g(t))` after every full step (the double-obstacle VI as the
    /// reference's value post-processor writes it). With `terminal = V_offline(t_b)` and a
    /// horizon of `t_b` this is the online re-solve of a split tube.
    ReachAvoid { target: TimeField<'a, T>, constraint: TimeField<'a, T>, terminal: Option<ArrayViewD<'a, T>> },
    /// Robust control invariance `RCI(C)` over the horizon: `V(T) = g`, `V ← max(V, g(t))`.
    Invariance { constraint: TimeField<'a, T> },
}

/// Reported after every output sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Output samples done (1 = the terminal/initial sample), out of `samples`.
    pub done: usize,
    pub samples: usize,
    /// The time of the sample just computed.
    pub time: f64,
    /// CFL sub-steps so far.
    pub steps: u64,
}

/// Counters of one solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveStats {
    /// Full (Runge-Kutta) steps.
    pub steps: u64,
    /// Stage evaluations (`steps × stages`).
    pub stages: u64,
    /// The CFL time step of full steps (s).
    pub dt: f64,
    /// Wall time of the time stepping (s), excluding setup.
    pub wall_s: f64,
    /// Output intervals not stepped because the value had reached a fixed point of the same
    /// interval map (see [`solve`]): their samples are copies, bit for bit what stepping gives.
    pub skipped_intervals: u64,
    /// The instruction-set variant of the stage kernel that ran.
    pub isa: Isa,
}

fn check_shape<T>(a: &ArrayViewD<'_, T>, grid: &Grid) -> Result<(), SolveError> {
    if a.shape() != grid.shape() {
        return Err(SolveError::ShapeMismatch { expected: grid.shape().to_vec(), found: a.shape().to_vec() });
    }
    Ok(())
}

/// Copy a state-order array into the solver's internal axis order (C-order data).
fn to_internal<T: Real>(a: ArrayViewD<'_, T>, perm: &[usize]) -> Vec<T> {
    match a.as_slice() {
        Some(src) => {
            let mut out = vec![T::ZERO; src.len()];
            permute_into(src, a.shape(), perm, &mut out);
            out
        }
        None => a.permuted_axes(IxDyn(perm)).iter().copied().collect(),
    }
}

/// `dst` (C-order, axes `perm[0], perm[1], ...` of `src`) from `src` (C-order, shape `shape`):
/// `dst[i_0, i_1, ...] = src[j]` with `j_{perm[k]} = i_k`. A strided gather along the last
/// destination axis under an odometer over the others (ndarray's generic permuted iterator
/// costs several times more per element, and this runs for every output sample), on all
/// threads: each block of destination rows starts its odometer at its first row.
fn permute_into<T: Copy + Send + Sync>(src: &[T], shape: &[usize], perm: &[usize], dst: &mut [T]) {
    let d = shape.len();
    debug_assert_eq!(src.len(), dst.len());
    let mut src_strides = vec![1usize; d];
    for a in (0..d.saturating_sub(1)).rev() {
        src_strides[a] = src_strides[a + 1] * shape[a + 1];
    }
    if d == 0 || perm.iter().enumerate().all(|(k, &a)| k == a) {
        dst.copy_from_slice(src);
        return;
    }
    let dshape: Vec<usize> = perm.iter().map(|&a| shape[a]).collect();
    let dstr: Vec<usize> = perm.iter().map(|&a| src_strides[a]).collect();
    let (n, step) = (dshape[d - 1], dstr[d - 1]);
    if n == 0 {
        return;
    }
    // About 64 Ki values per block.
    let rows_per_block = (65536 / n).max(1);
    dst.par_chunks_mut(rows_per_block * n).enumerate().for_each(|(blk, out)| {
        // The odometer at the block's first row (mixed radix over the outer destination axes).
        let mut idx = vec![0usize; d - 1];
        let mut rem = blk * rows_per_block;
        for a in (0..d - 1).rev() {
            idx[a] = rem % dshape[a];
            rem /= dshape[a];
        }
        let mut base: usize = idx.iter().zip(&dstr).map(|(i, s)| i * s).sum();
        for row in out.chunks_exact_mut(n) {
            for (j, x) in row.iter_mut().enumerate() {
                *x = src[base + j * step];
            }
            for a in (0..d - 1).rev() {
                idx[a] += 1;
                base += dstr[a];
                if idx[a] < dshape[a] {
                    break;
                }
                base -= dstr[a] * dshape[a];
                idx[a] = 0;
            }
        }
    });
}

/// A field resolved to contiguous internal-order data for one sample, followed by
/// [`kernel::PAD`] zeros (the kernel reads it in whole blocks).
struct FieldBuf<'f, 'a, T> {
    field: &'f TimeField<'a, T>,
    constant: Option<Vec<T>>,
    buf: Vec<T>,
    raw: Vec<T>,
    shape: Vec<usize>,
    perm: Vec<usize>,
}

impl<'f, 'a, T: Real> FieldBuf<'f, 'a, T> {
    fn new(field: &'f TimeField<'a, T>, grid: &Grid, perm: &[usize]) -> Result<Self, SolveError> {
        let n = grid.num_nodes();
        let (shape, perm) = (grid.shape().to_vec(), perm.to_vec());
        Ok(match field {
            TimeField::None => {
                FieldBuf { field, constant: None, buf: Vec::new(), raw: Vec::new(), shape, perm }
            }
            TimeField::Constant(a) => {
                check_shape(a, grid)?;
                let mut c = to_internal(a.view(), &perm);
                c.resize(n + kernel::PAD, T::ZERO);
                FieldBuf { field, constant: Some(c), buf: Vec::new(), raw: Vec::new(), shape, perm }
            }
            TimeField::PerSample(_) => {
                let buf = vec![T::ZERO; n + kernel::PAD];
                FieldBuf { field, constant: None, buf, raw: vec![T::ZERO; n], shape, perm }
            }
        })
    }

    fn is_some(&self) -> bool {
        !matches!(self.field, TimeField::None)
    }

    fn is_varying(&self) -> bool {
        matches!(self.field, TimeField::PerSample(_))
    }

    /// Load sample `k` and return its data.
    fn load(&mut self, k: usize) -> Option<&[T]> {
        match self.field {
            TimeField::None => None,
            TimeField::Constant(_) => self.constant.as_deref(),
            TimeField::PerSample(f) => {
                f(k, &mut self.raw);
                let n = self.raw.len();
                permute_into(&self.raw, &self.shape, &self.perm, &mut self.buf[..n]);
                Some(&self.buf)
            }
        }
    }
}

/// Solve `problem` on `grid` with `dynamics` over the samples of `times`, backward from the
/// last sample. On dynamics built with `reversed = true` this is the original system's forward
/// tube, with time running from the last sample: sample `k` of a [`Problem::BackwardReach`] of
/// an initial set is the set reachable from it within `[0, horizon − t_k]` (how `verify`
/// computes its forward tubes, as reach-avoid problems).
///
/// Between consecutive output samples the solver takes CFL sub-steps
/// `dt = cfl / max_z Σ_i α_i(z)/Δ_i` (the dissipation coefficients do not depend on the values
/// for affine dynamics, so this is one number per solve, as the reference measures it at each
/// step's first stage), the last one clipped to land on the sample. Time-varying targets and
/// constraints use, for every sub-step of the interval `(t_k, t_{k+1})`, the surface of the
/// sample `k` the interval ends on (backward in time). `progress` is called after each sample.
///
/// Once an interval returns its input bit for bit and the next interval has the same length
/// and the same surfaces bit for bit, that interval is not stepped: its map is the same, so
/// the sample is a copy, exactly what stepping gives ([`SolveStats::skipped_intervals`];
/// [`SolverSettings::fixed_point_stop`] turns this off).
pub fn solve<T: Real>(
    grid: &Grid,
    dynamics: &Dynamics<T>,
    settings: &SolverSettings,
    times: &TimeSpec,
    problem: &Problem<'_, T>,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Tube<T>, SolveError> {
    settings.check()?;
    if !(times.step > 0.0 && times.horizon >= 0.0 && times.step.is_finite() && times.horizon.is_finite()) {
        return Err(SolveError::BadTimeSpec { horizon: times.horizon, step: times.step });
    }
    if dynamics.f.len() != grid.dim() {
        return Err(SolveError::DimensionMismatch { grid: grid.dim(), model: dynamics.f.len() });
    }
    let samples = times.num_samples();
    let nn = grid.num_nodes();
    let bytes = |count: usize| (count as u64) * (nn as u64) * (std::mem::size_of::<T>() as u64);
    let needed = bytes(samples + 5);
    if needed > settings.memory_limit {
        return Err(SolveError::MemoryLimit { needed, limit: settings.memory_limit });
    }
    let dt_cfl = settings.step_for_rate(dynamics.cfl_rate);
    let steps_per = (times.step / dt_cfl).ceil().max(1.0) as u64;
    if steps_per > settings.max_steps_per_interval {
        return Err(SolveError::TooManySteps {
            dt: dt_cfl,
            interval: times.step,
            steps: steps_per,
            limit: settings.max_steps_per_interval,
        });
    }

    let none = TimeField::None;
    let (target, constraint, seed, brt) = match problem {
        Problem::BackwardReach { target } => (target, &none, None, true),
        Problem::ReachAvoid { target, constraint, terminal } => {
            (target, constraint, terminal.as_ref(), false)
        }
        Problem::Invariance { constraint } => (&none, constraint, None, false),
    };
    if let Some(s) = seed {
        check_shape(s, grid)?;
    }
    let perm = dynamics.perm.clone();
    let identity = perm.iter().enumerate().all(|(k, &a)| k == a);
    let ishape = dynamics.internal.shape().to_vec();
    let mut lbuf = FieldBuf::new(target, grid, &perm)?;
    let mut gbuf = FieldBuf::new(constraint, grid, &perm)?;
    if matches!(problem, Problem::BackwardReach { .. }) && !lbuf.is_some() {
        return Err(SolveError::MissingSet { what: "target" });
    }
    if matches!(problem, Problem::Invariance { .. }) && !gbuf.is_some() {
        return Err(SolveError::MissingSet { what: "constraint" });
    }
    // BRT with a fixed target: the reference applies no value post-processor.
    let brt_post_target = brt && lbuf.is_varying();

    let last = samples - 1;
    let mut tube = vec![T::ZERO; samples * nn];
    // Terminal value.
    let mut v: Vec<T> = match seed {
        Some(s) => to_internal(s.view(), &perm),
        None => match lbuf.load(last) {
            Some(l) => l.to_vec(),
            None => match gbuf.load(last) {
                Some(g) => g.to_vec(),
                None => return Err(SolveError::MissingSet { what: "target or constraint" }),
            },
        },
    };
    {
        let combine = seed.is_some() || gbuf.is_some();
        if let (true, Some(l)) = (combine, lbuf.load(last)) {
            v.iter_mut().zip(l).for_each(|(x, &l)| *x = x.min(l));
        }
        if let Some(g) = gbuf.load(last) {
            v.iter_mut().zip(g).for_each(|(x, &g)| *x = x.max(g));
        }
    }
    let check_finite = |v: &[T], k: usize| -> Result<(), SolveError> {
        let count = v.par_iter().filter(|x| !x.is_finite()).count();
        if count > 0 {
            return Err(SolveError::NonFinite { sample: k, time: times.sample(k), count });
        }
        Ok(())
    };
    // Store a sample in state axis order.
    let store = |tube: &mut [T], k: usize, v: &[T]| {
        let dst = &mut tube[k * nn..(k + 1) * nn];
        if identity {
            dst.copy_from_slice(v);
        } else {
            let mut inv = vec![0; perm.len()];
            for (k, &a) in perm.iter().enumerate() {
                inv[a] = k;
            }
            permute_into(v, &ishape, &inv, dst);
        }
    };
    // The kernel reads its fields in whole blocks: zeros past the grid (never written).
    v.resize(nn + kernel::PAD, T::ZERO);
    check_finite(&v[..nn], last)?;
    store(&mut tube, last, &v[..nn]);
    let mut stats = SolveStats {
        steps: 0,
        stages: 0,
        dt: dt_cfl.min(times.step),
        wall_s: 0.0,
        skipped_intervals: 0,
        isa: Isa::Baseline,
    };
    progress(&Progress { done: 1, samples, time: times.sample(last), steps: 0 });

    let ig = &dynamics.internal;
    let lay = Layout::<T>::new(
        ig.shape(),
        &(0..ig.dim()).map(|a| ig.is_periodic(a)).collect::<Vec<_>>(),
        &ig.spacing,
    );
    let mut scratch: Vec<Scratch<T>> = (0..lay.num_chunks())
        .map(|_| Scratch::new(&lay, dynamics.controls.len(), dynamics.disturbances.len()))
        .collect();
    let mut a = vec![T::ZERO; nn + kernel::PAD];
    let mut b = vec![T::ZERO; nn + kernel::PAD];
    let isa = Isa::resolve(settings.isa);
    stats.isa = isa;
    let start = Instant::now();
    let stages = settings.integrator.stages();
    // Early stop at a fixed point. One output interval maps `v` to `Φ(v)`, where `Φ` is a
    // deterministic function of `v`, the interval's length (which fixes the sub-step sequence)
    // and the surfaces `l(k)`, `g(k)` of the sample it ends on. If an interval gave back its
    // input bit for bit (`Φ(v) = v`) and the next interval has the same length and the same
    // surfaces bit for bit, its map is the same `Φ`, so stepping it would give `v` again:
    // the sample is a copy, exactly what stepping computes. `fixed` holds the interval
    // length of the last such fixed point; `prev_*` the surfaces it was found with.
    let mut fixed: Option<u64> = None;
    let mut before: Vec<T> = Vec::new();
    let (mut prev_l, mut prev_g): (Vec<T>, Vec<T>) = (Vec::new(), Vec::new());
    for k in (0..last).rev() {
        // Surfaces of the sample this interval ends on.
        let l = if brt && !brt_post_target { None } else { lbuf.load(k) };
        let g = gbuf.load(k);
        let post = Post { target: l, constraint: g };
        let length = times.sample(k + 1) - times.sample(k);
        let same_surfaces = same_bits_opt(l, &prev_l) && same_bits_opt(g, &prev_g);
        if settings.fixed_point_stop && fixed == Some(length.to_bits()) && same_surfaces {
            stats.skipped_intervals += 1;
        } else {
            before.clear();
            before.extend_from_slice(&v[..nn]);
            let mut done = 0.0f64;
            loop {
                let rest = length - done;
                let (h, finished) =
                    if rest <= dt_cfl * (1.0 + 1e-12) { (rest, true) } else { (dt_cfl, false) };
                let args = StepArgs { isa, lay: &lay, dy: dynamics, dt: T::from_f64(h), brt, post };
                step(settings.scheme, settings.integrator, &args, &mut v, &mut a, &mut b, &mut scratch);
                stats.steps += 1;
                stats.stages += stages;
                done += h;
                if finished {
                    break;
                }
            }
            fixed = same_bits(&before, &v[..nn]).then_some(length.to_bits());
            for (keep, now) in [(&mut prev_l, l), (&mut prev_g, g)] {
                keep.clear();
                if let Some(now) = now {
                    keep.extend_from_slice(now);
                }
            }
        }
        check_finite(&v[..nn], k)?;
        store(&mut tube, k, &v[..nn]);
        progress(&Progress { done: last - k + 1, samples, time: times.sample(k), steps: stats.steps });
    }
    stats.wall_s = start.elapsed().as_secs_f64();
    let mut shape = vec![samples];
    shape.extend_from_slice(grid.shape());
    let values = ArrayD::from_shape_vec(IxDyn(&shape), tube)
        .map_err(|_| SolveError::ShapeMismatch { expected: shape.clone(), found: vec![samples * nn] })?;
    Ok(Tube { values, times: (0..samples).map(|k| times.sample(k)).collect(), stats })
}

/// Whether two arrays hold the same values bit for bit (`-0.0` and `0.0` differ, as they may in
/// later arithmetic).
fn same_bits<T: Real>(a: &[T], b: &[T]) -> bool {
    a.len() == b.len() && a.par_iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// [`same_bits`] for an optional surface against the one kept from an earlier interval (an
/// absent surface is kept as an empty array).
fn same_bits_opt<T: Real>(a: Option<&[T]>, kept: &[T]) -> bool {
    match a {
        Some(a) => same_bits(a, kept),
        None => kept.is_empty(),
    }
}

struct StepArgs<'x, T> {
    isa: Isa,
    lay: &'x Layout<T>,
    dy: &'x Dynamics<T>,
    dt: T,
    brt: bool,
    post: Post<'x, T>,
}

fn step<T: Real>(
    scheme: Scheme,
    integ: TimeIntegrator,
    args: &StepArgs<'_, T>,
    v: &mut Vec<T>,
    a: &mut Vec<T>,
    b: &mut Vec<T>,
    scratch: &mut [Scratch<T>],
) {
    match scheme {
        Scheme::Upwind1 => step_with::<T, Upwind1>(integ, args, v, a, b, scratch),
        Scheme::Eno2 => step_with::<T, Eno2>(integ, args, v, a, b, scratch),
        Scheme::Weno3 => step_with::<T, Weno3>(integ, args, v, a, b, scratch),
        Scheme::Weno5 => step_with::<T, Weno5>(integ, args, v, a, b, scratch),
    }
}

/// One full Runge-Kutta step; the result is left in `v`. TVD-RK1-3 (Shu & Osher 1988) apply the
/// value post-processor once, fused into the last stage, as the reference does. The SSP
/// methods, whose steps are 2 and 6 forward-Euler steps long, apply it after every stage
/// (each stage is a convex combination of forward-Euler steps of at most 0.75 of the
/// forward-Euler limit): once per long step would let the value cross a thin constraint
/// region between two clamps, a satisfaction set larger than the reachable one.
fn step_with<T: Real, S: Stencil>(
    integ: TimeIntegrator,
    x: &StepArgs<'_, T>,
    v: &mut Vec<T>,
    a: &mut Vec<T>,
    b: &mut Vec<T>,
    scratch: &mut [Scratch<T>],
) {
    let c = |c0: f64, c1: f64| StageCoefs { c0: T::from_f64(c0), c1: T::from_f64(c1), dt: x.dt, brt: x.brt };
    let none = Post::default();
    match integ {
        TimeIntegrator::Rk1 => {
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, v, v, c(0.0, 1.0), x.post, a, scratch);
            std::mem::swap(v, a);
        }
        TimeIntegrator::Rk2 => {
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, v, v, c(0.0, 1.0), none, a, scratch);
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, a, v, c(0.5, 0.5), x.post, b, scratch);
            std::mem::swap(v, b);
        }
        TimeIntegrator::Rk3 => {
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, v, v, c(0.0, 1.0), none, a, scratch);
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, a, v, c(0.75, 0.25), none, b, scratch);
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, b, v, c(1.0 / 3.0, 2.0 / 3.0), x.post, a, scratch);
            std::mem::swap(v, a);
        }
        TimeIntegrator::Ssp43 => {
            // u1 = u + h/2 L(u); u2 = u1 + h/2 L(u1); u3 = 2/3 u + 1/3 (u2 + h/2 L(u2));
            // u⁺ = u3 + h/2 L(u3).
            let half = StageCoefs { dt: x.dt * T::from_f64(0.5), ..c(0.0, 1.0) };
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, v, v, half, x.post, a, scratch);
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, a, v, half, x.post, b, scratch);
            let third = StageCoefs { c0: T::from_f64(2.0 / 3.0), c1: T::from_f64(1.0 / 3.0), ..half };
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, b, v, third, x.post, a, scratch);
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, a, v, half, x.post, b, scratch);
            std::mem::swap(v, b);
        }
        TimeIntegrator::Ssp104 => {
            // Ketcheson (2008), two registers: q1 = q2 = u; five times q1 += h/6 L(q1);
            // q2 = q2/25 + 9 q1/25; q1 = 15 q2 − 5 q1; four times q1 += h/6 L(q1);
            // u⁺ = q2 + 3/5 (q1 + h/6 L(q1)). Here q2 lives in `v`, q1 moves between `a` and `b`.
            let sixth = StageCoefs { dt: x.dt * T::from_f64(1.0 / 6.0), ..c(0.0, 1.0) };
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, v, v, sixth, x.post, a, scratch);
            for _ in 1..5 {
                kernel::stage::<T, S>(x.isa, x.lay, x.dy, a, v, sixth, x.post, b, scratch);
                std::mem::swap(a, b);
            }
            // 15 q2 − 5 q1 is 3/5 u + 2/5 q1 (q2 still holds u here): computed as that convex
            // combination, which keeps every register inside the post-processor's bounds and
            // does not amplify rounding by 20.
            let (k25, k925, k35, k25b) =
                (T::from_f64(1.0 / 25.0), T::from_f64(9.0 / 25.0), T::from_f64(0.6), T::from_f64(0.4));
            v.par_chunks_mut(1 << 14).zip(a.par_chunks_mut(1 << 14)).for_each(|(q2, q1)| {
                for (u, q1) in q2.iter_mut().zip(q1.iter_mut()) {
                    let (u0, q) = (*u, *q1);
                    *u = k25 * u0 + k925 * q;
                    *q1 = k35 * u0 + k25b * q;
                }
            });
            for _ in 5..9 {
                kernel::stage::<T, S>(x.isa, x.lay, x.dy, a, v, sixth, x.post, b, scratch);
                std::mem::swap(a, b);
            }
            let last = StageCoefs { c0: T::ONE, c1: T::from_f64(3.0 / 5.0), ..sixth };
            kernel::stage::<T, S>(x.isa, x.lay, x.dy, a, v, last, x.post, b, scratch);
            std::mem::swap(v, b);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permute_into_matches_ndarray_for_every_axis_order() {
        let shape = [3usize, 4, 2, 5];
        let src: Vec<f32> = (0..120).map(|i| i as f32).collect();
        let a = ArrayViewD::from_shape(IxDyn(&shape), &src).unwrap();
        let perms = [[0, 1, 2, 3], [0, 1, 3, 2], [3, 2, 1, 0], [1, 3, 0, 2], [2, 0, 3, 1]];
        for perm in perms {
            let want: Vec<f32> = a.view().permuted_axes(IxDyn(&perm)).iter().copied().collect();
            let mut got = vec![0.0; 120];
            permute_into(&src, &shape, &perm, &mut got);
            assert_eq!(got, want, "{perm:?}");
            assert_eq!(to_internal(a.view(), &perm), want);
        }
        // Large enough for many blocks of rows (each restarts the odometer mid-array), with a
        // row length that does not divide the block size.
        let shape = [9usize, 37, 13, 83];
        let src: Vec<f32> = (0..shape.iter().product::<usize>()).map(|i| i as f32).collect();
        let a = ArrayViewD::from_shape(IxDyn(&shape), &src).unwrap();
        for perm in [[3, 0, 2, 1], [1, 2, 3, 0], [0, 1, 3, 2]] {
            let want: Vec<f32> = a.view().permuted_axes(IxDyn(&perm)).iter().copied().collect();
            let mut got = vec![0.0; src.len()];
            permute_into(&src, &shape, &perm, &mut got);
            assert_eq!(got, want, "{perm:?}");
        }
        // A non-contiguous view takes ndarray's path and agrees.
        let t = a.view().reversed_axes();
        let perm = [1, 0, 3, 2];
        let want: Vec<f32> = t.clone().permuted_axes(IxDyn(&perm)).iter().copied().collect();
        assert_eq!(to_internal(t, &perm), want);
    }
}
