//! The vector units' lanes as one type each ([`Lanes`]): one f64, eight in an AVX-512
//! register, four in an AVX2 one, with the few operations the step's vector loops share
//! (add, subtract, multiply, compare into a mask, reduce), each lane by lane and correctly
//! rounded, so that arithmetic written once over `Lanes` gives the scalar bits at every width
//! (the plain spheres' kick and drift, `pipeline/plain.rs`). [`Avx512`] and [`Avx2`] name the
//! units, for the moves of records into lanes that each does its own way.
//!
//! The vector impls' intrinsics are single instructions only where they are inlined into
//! code compiled for their unit: every function here is `#[inline(always)]`, and called
//! only from a function compiled with the unit's `target_feature`. That is also what makes
//! them sound: their methods are safe to call, as arithmetic reads more plainly so, which
//! holds only on a CPU with the unit; a vector value is made only by the units' moves,
//! which are `unsafe` and say so, and by [`Lanes::splat`] within the same functions. So
//! the trait is crate-private, and code over a vector `Lanes` is generic code that only
//! a unit's `target_feature` function instantiates.

use crate::math::Real;

/// A lane type: `W` f64s side by side, each operation lane by lane, correctly rounded (the
/// scalar operation's bits in every lane).
pub(crate) trait Lanes: Copy {
    /// Lanes it holds.
    const W: usize;
    /// `x` in every lane.
    fn splat(x: Real) -> Self;
    fn add(self, b: Self) -> Self;
    fn sub(self, b: Self) -> Self;
    fn mul(self, b: Self) -> Self;
    /// Whether a lane of `bad` is not 0 (a NaN is not), or a lane of `d2` is above `limit2`.
    fn raised(bad: Self, d2: Self, limit2: Real) -> bool;
    /// The largest lane (of finite lanes, in any order: the same).
    fn max_lane(self) -> Real;
    /// Lane `n`.
    fn lane(self, n: usize) -> Real;
}

impl Lanes for Real {
    const W: usize = 1;

    #[inline(always)]
    fn splat(x: Real) -> Real {
        x
    }

    #[inline(always)]
    fn add(self, b: Real) -> Real {
        self + b
    }

    #[inline(always)]
    fn sub(self, b: Real) -> Real {
        self - b
    }

    #[inline(always)]
    fn mul(self, b: Real) -> Real {
        self * b
    }

    #[inline(always)]
    fn raised(bad: Real, d2: Real, limit2: Real) -> bool {
        bad != 0.0 || d2 > limit2
    }

    #[inline(always)]
    fn max_lane(self) -> Real {
        self
    }

    #[inline(always)]
    fn lane(self, _: usize) -> Real {
        self
    }
}

/// AVX-512F: lanes of eight f64s (`__m512d`). (Its functions are inlined into code
/// compiled for AVX-512, where each intrinsic is one instruction; called from anywhere else,
/// they would not be.)
#[cfg(target_arch = "x86_64")]
pub(crate) struct Avx512;

/// AVX2: lanes of four f64s (`__m256d`). (Inlined into code compiled for AVX2.)
#[cfg(target_arch = "x86_64")]
pub(crate) struct Avx2;

#[cfg(target_arch = "x86_64")]
impl Lanes for std::arch::x86_64::__m512d {
    const W: usize = 8;

    #[inline(always)]
    fn splat(x: Real) -> Self {
        // SAFETY (each intrinsic of this impl): inlined into code compiled for AVX-512F
        // (see [`Avx512`]).
        unsafe { std::arch::x86_64::_mm512_set1_pd(x) }
    }

    #[inline(always)]
    fn add(self, b: Self) -> Self {
        unsafe { std::arch::x86_64::_mm512_add_pd(self, b) }
    }

    #[inline(always)]
    fn sub(self, b: Self) -> Self {
        unsafe { std::arch::x86_64::_mm512_sub_pd(self, b) }
    }

    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        unsafe { std::arch::x86_64::_mm512_mul_pd(self, b) }
    }

    #[inline(always)]
    fn raised(bad: Self, d2: Self, limit2: Real) -> bool {
        use std::arch::x86_64::*;
        unsafe {
            let zero = _mm512_setzero_pd();
            (_mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(bad, zero)
                | _mm512_cmp_pd_mask::<_CMP_GT_OQ>(d2, _mm512_set1_pd(limit2)))
                != 0
        }
    }

    #[inline(always)]
    fn max_lane(self) -> Real {
        unsafe { std::arch::x86_64::_mm512_reduce_max_pd(self) }
    }

    #[inline(always)]
    fn lane(self, n: usize) -> Real {
        // SAFETY: both are 64 bytes of eight f64s, any bits valid.
        unsafe { std::mem::transmute::<Self, [Real; 8]>(self)[n] }
    }
}

#[cfg(target_arch = "x86_64")]
impl Lanes for std::arch::x86_64::__m256d {
    const W: usize = 4;

    #[inline(always)]
    fn splat(x: Real) -> Self {
        // SAFETY (each intrinsic of this impl): inlined into code compiled for AVX2 (see
        // [`Avx2`]).
        unsafe { std::arch::x86_64::_mm256_set1_pd(x) }
    }

    #[inline(always)]
    fn add(self, b: Self) -> Self {
        unsafe { std::arch::x86_64::_mm256_add_pd(self, b) }
    }

    #[inline(always)]
    fn sub(self, b: Self) -> Self {
        unsafe { std::arch::x86_64::_mm256_sub_pd(self, b) }
    }

    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        unsafe { std::arch::x86_64::_mm256_mul_pd(self, b) }
    }

    #[inline(always)]
    fn raised(bad: Self, d2: Self, limit2: Real) -> bool {
        use std::arch::x86_64::*;
        unsafe {
            let zero = _mm256_setzero_pd();
            _mm256_movemask_pd(_mm256_or_pd(
                _mm256_cmp_pd::<_CMP_NEQ_UQ>(bad, zero),
                _mm256_cmp_pd::<_CMP_GT_OQ>(d2, _mm256_set1_pd(limit2)),
            )) != 0
        }
    }

    #[inline(always)]
    fn max_lane(self) -> Real {
        let a = unsafe { std::mem::transmute::<Self, [Real; 4]>(self) };
        a.iter().fold(Real::NEG_INFINITY, |m, &b| m.max(b))
    }

    #[inline(always)]
    fn lane(self, n: usize) -> Real {
        // SAFETY: both are 32 bytes of four f64s, any bits valid.
        unsafe { std::mem::transmute::<Self, [Real; 4]>(self)[n] }
    }
}
