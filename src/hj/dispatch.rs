//! Runtime CPU dispatch of the stage kernel: one of the two modules of islc with `unsafe` code
//! (the other is `crate::mapped`, the cache's file-backed tubes).
//!
//! The stage kernel's inner loops are plain slice loops that LLVM vectorizes for whatever
//! instruction set the function is compiled for. A portable binary (`-C target-cpu=x86-64`)
//! would get SSE2 only; here the per-chunk plane walk ([`super::kernel::planes`], every
//! function under it is `#[inline(always)]`) is compiled three times — for the build's own
//! baseline, for AVX2 and for AVX-512 (F, VL, BW, DQ) — and the variant is chosen at run time
//! from what the CPU reports (`is_x86_feature_detected!`), or forced through
//! [`super::SolverSettings::isa`].
//!
//! islc is built for the generic x86-64 target (`.cargo/config.toml`). The vector width LLVM
//! picks inside a `#[target_feature]` function follows the build's CPU *tuning*: the generic
//! tuning lets the AVX-512 variant use 512-bit vectors, while `-C target-cpu=native` on an Ice
//! Lake or Sapphire Rapids CPU (tuned to prefer 256 bits) holds it to 256 (1.12-1.15x slower
//! on the 21-grid tube, one thread). The kernel's loops run over whole blocks of
//! [`super::kernel::LANES`] (16) values, one 512-bit vector, so at neither width do its
//! arithmetic loops leave a scalar remainder.
//!
//! # Why the variants give the same bits
//! The variants differ only in vector width. Rust never contracts `a * b + c` into a fused
//! multiply-add (there is no fast-math), so every lane computes the same IEEE-754 operations
//! in the same order as the scalar code: `+ − × ÷` are correctly rounded, `abs` and the
//! comparisons are exact, and `f32::min`/`max` are `minNum`/`maxNum` in every width. No loop
//! reduces across lanes (every node's arithmetic is its own), so neither the vector width
//! nor the split of a loop into vector body and scalar tail changes a result (nor the values
//! computed past a plane's end in its last block, which are discarded). The test
//! `tests/runtime.rs::dispatched_kernels_give_identical_bits` pins this on the machine at hand.
//!
//! # Safety
//! A `#[target_feature]` function may only be called where the CPU has those features; every
//! call below is behind [`Isa::available`], which checks exactly the features the function
//! enables. Nothing else here is unsafe.

#![allow(unsafe_code)]

use super::Real;
use super::dynamics::Dynamics;
use super::kernel::{Layout, Post, Scratch, StageCoefs, planes};
use super::stencil::Stencil;

/// An instruction-set variant of the stage kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Isa {
    /// Compiled for the build's target CPU only (SSE2 in a portable x86-64 build).
    Baseline,
    /// x86-64 with AVX2 and FMA (FMA is enabled for the instruction selection, never used to
    /// contract arithmetic).
    Avx2,
    /// x86-64 with AVX-512 F, VL, BW, DQ (and AVX2, FMA).
    Avx512,
}

impl Isa {
    /// Every variant, fastest last.
    pub const ALL: [Isa; 3] = [Isa::Baseline, Isa::Avx2, Isa::Avx512];

    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    pub fn from_name(s: &str) -> Option<Isa> {
        Isa::ALL.into_iter().find(|i| i.name() == s)
    }

    /// Whether this CPU can run the variant.
    pub fn available(self) -> bool {
        match self {
            Isa::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                Isa::Avx2.available()
                    && std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512vl")
                    && std::is_x86_feature_detected!("avx512bw")
                    && std::is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The widest variant this CPU runs (detected once).
    pub fn best() -> Isa {
        static BEST: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *BEST.get_or_init(|| Isa::ALL.into_iter().rev().find(|i| i.available()).unwrap_or(Isa::Baseline))
    }

    /// `requested` if this CPU runs it, else the best variant it runs.
    pub fn resolve(requested: Option<Isa>) -> Isa {
        match requested {
            Some(i) if i.available() => i,
            _ => Isa::best(),
        }
    }
}

/// The plane walk of one chunk, in the instruction set `isa` (which must be
/// [`Isa::available`]; [`Isa::resolve`] gives one that is).
#[allow(clippy::too_many_arguments)]
pub(crate) fn planes_for<T: Real, S: Stencil>(
    isa: Isa,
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
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if Isa::Avx512.available() => {
            // SAFETY: the CPU has every feature `planes_avx512` enables (checked just above).
            unsafe { planes_avx512::<T, S>(lay, dy, w, base, k, post, p0, out, sc) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 if Isa::Avx2.available() => {
            // SAFETY: the CPU has every feature `planes_avx2` enables (checked just above).
            unsafe { planes_avx2::<T, S>(lay, dy, w, base, k, post, p0, out, sc) }
        }
        _ => planes::<T, S>(lay, dy, w, base, k, post, p0, out, sc),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn planes_avx2<T: Real, S: Stencil>(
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
    planes::<T, S>(lay, dy, w, base, k, post, p0, out, sc)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,avx512f,avx512vl,avx512bw,avx512dq")]
#[allow(clippy::too_many_arguments)]
fn planes_avx512<T: Real, S: Stencil>(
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
    planes::<T, S>(lay, dy, w, base, k, post, p0, out, sc)
}
