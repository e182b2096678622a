//! The packed sphere records of the contact pass, how the touching pairs of the near
//! lists are selected from them ([`select_near`], eight pairs at a time on AVX-512, four on
//! AVX2), and how a batch's lanes are filled from them (`fill.rs`); the in-register
//! transposes the pass's vector code shares; the tests' check of the CPU's vector units.
//!
//! The contact pass reads a sphere through two records instead of six arrays: [`Geo`]
//! (centre and radius, read for every listed pair) and [`Kin`] (velocity, angular
//! velocity, inverse mass and material: one 64-byte cache line, read for pairs that
//! touch). [`fill_evaluate`] copies eight touching pairs into the lanes of a
//! [`PairBatch`](super::kernel::PairBatch) and has the kernel evaluate them. On a CPU with
//! AVX-512 it loads each record whole and transposes eight of them in registers (eight
//! `Kin` lines become the eight lane vectors of `v`, `w` and the inverse mass; eight `Geo`
//! records the lanes of the centre and radius), instead of 27 scalar loads and stores per
//! pair. On AVX2 it does
//! the same four lanes at a time (a `Geo` record is one 256-bit row, a `Kin` line two);
//! elsewhere it copies field by field. All only move bits (the centre difference is one
//! subtraction per lane, as in the scalar law), so the batch is bitwise the same any way;
//! a unit test holds them to that.
//!
//! The AVX2 functions here are `#[inline(always)]` rather than compiled for AVX2
//! themselves: they are inlined into the contact pass, which is compiled for AVX2 on a CPU
//! that has it (see `contact_chunk` in [`super::pipeline`]), so that their intrinsics are
//! single instructions and their rows stay in registers.

use std::cell::UnsafeCell;

use crate::math::{Real, Vector};

use super::kernel::LANES;
use super::material::MaterialId;

mod fill;
mod units;

pub(crate) use fill::{fill_evaluate, Lane};
pub(crate) use units::Lanes;
#[cfg(target_arch = "x86_64")]
pub(crate) use units::{Avx2, Avx512};

/// A sphere's record as the threads of one contact pass share it: any thread reads it,
/// and the thread that finishes its body writes the next step's record over it, in place,
/// once the pass has no more reads of it to do (see [`Record::put`]). The same layout as
/// `T`, so a slice of them is the records' own slice.
#[repr(transparent)]
pub(crate) struct Record<T>(UnsafeCell<T>);

// SAFETY: a write takes `put`, whose contract orders it after every read of the record
// by any thread and excludes every other access while it is done; reads alone may be
// shared.
unsafe impl<T: Send + Sync> Sync for Record<T> {}

impl<T: Copy> Record<T> {
    /// The records of `data`, shared (for as long as it is borrowed).
    pub fn cells(data: &mut [T]) -> &[Record<T>] {
        // SAFETY: `Record<T>` is `repr(transparent)` over `UnsafeCell<T>`, which has the
        // layout of `T`; the exclusive borrow makes every access go through the cells.
        unsafe { &*(data as *mut [T] as *const [Record<T>]) }
    }

    /// The record.
    #[inline(always)]
    pub fn get(&self) -> &T {
        // SAFETY: no write overlaps a read (`put`'s contract), and a reference from here
        // is not held across one.
        unsafe { &*self.0.get() }
    }

    /// Writes `value` over the record.
    ///
    /// # Safety
    /// No other thread accesses the record until the pass synchronises again, every read
    /// of it in this pass happened before this write, and no reference from
    /// [`Record::get`] to it is alive.
    #[inline(always)]
    pub unsafe fn put(&self, value: T) {
        // SAFETY: the caller's contract.
        unsafe { *self.0.get() = value }
    }
}

/// What the contact pass reads of a sphere for every listed pair: its centre and radius.
/// Four f64s on a 32-byte boundary, so that a record loads as one 256-bit row that never
/// spans two cache lines (in an array aligned to 16 bytes only, as the allocator may give
/// it, every other record would span two; what that cost was not measured apart).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub(crate) struct Geo {
    pub x: Vector,
    pub r: Real,
}

/// What the contact pass reads of a sphere that touches: velocity of its centre, angular
/// velocity of its body, inverse body mass and material, in one cache line with no padding
/// (the material takes a whole 8-byte slot, so that the line can be loaded as one vector).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
pub(crate) struct Kin {
    pub v: Vector,
    pub w: Vector,
    pub inv_m: Real,
    material: u64,
}

impl Kin {
    pub fn new(v: Vector, w: Vector, inv_m: Real, material: MaterialId) -> Kin {
        Kin {
            v,
            w,
            inv_m,
            material: material.0 as u64,
        }
    }

    /// The same sphere with velocity `v` and angular velocity `w`.
    #[inline(always)]
    pub fn moved(&self, v: Vector, w: Vector) -> Kin {
        Kin { v, w, ..*self }
    }

    pub fn material(&self) -> MaterialId {
        MaterialId(self.material as u16)
    }
}

/// A pair of a chunk's near lists (see [`super::neighbor::NearLists`]): its index in the
/// chunk's piece of the list, whether it touched at its last test (the index's top bit),
/// and its higher sphere; eight bytes, so that eight entries load as one vector.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
pub(crate) struct Near {
    tagged: u32,
    /// The pair's higher sphere.
    pub partner: u32,
}

/// The tag bit of [`Near`]'s index: the pair touched at its last test.
const TOUCHED: u32 = 1 << 31;

impl Near {
    /// Pair `pair` (below 2^31) with higher sphere `partner`, which touched at its last test
    /// or not.
    pub fn new(pair: u32, partner: u32, touched: bool) -> Near {
        debug_assert!(pair < TOUCHED, "pair index {pair} out of range");
        Near {
            tagged: pair | (touched as u32) << 31,
            partner,
        }
    }

    /// The pair's index in the chunk's piece of the list.
    #[inline(always)]
    pub fn pair(&self) -> u32 {
        self.tagged & !TOUCHED
    }

    /// Whether the pair touched at its last test.
    #[inline(always)]
    pub fn touched(&self) -> bool {
        self.tagged & TOUCHED != 0
    }

    #[inline(always)]
    fn set_touched(&mut self, touched: bool) {
        self.tagged = self.pair() | (touched as u32) << 31;
    }
}

/// A touching pair of a chunk: its index in the chunk's piece of the list and its lower
/// sphere's index in the chunk (eight bytes: the vector selection stores eight at once).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
pub(crate) struct Touch {
    pub pair: u32,
    pub sphere: u32,
}

/// Notes the outcome of near pair `e`'s test when it differs from its last one (rare, so
/// the branch is predicted): the pair's flag, and its spring when it has just come apart.
#[inline(always)]
fn note_change(e: &mut Near, touch: bool, flags: &mut [bool], hist: &mut [Vector]) {
    if touch != e.touched() {
        e.set_touched(touch);
        let q = e.pair() as usize;
        flags[q] = touch;
        if !touch {
            hist[q] = Vector::zeros();
        }
    }
}

/// What [`select_near`] reads and changes: the spheres' records, a chunk's near lists
/// (`pairs`, in list order; `own[e]`, the lower sphere of pair `e`, is sphere `s0 + own[e]`),
/// where the touching pairs go (`touching`, at least as long as `pairs`), and the chunk's
/// pieces of the pairs' flags and springs.
pub(crate) struct NearSelection<'a> {
    pub geo: &'a [Record<Geo>],
    pub kin: &'a [Record<Kin>],
    pub s0: usize,
    pub pairs: &'a mut [Near],
    pub own: &'a [u32],
    pub touching: &'a mut [Touch],
    pub flags: &'a mut [bool],
    pub hist: &'a mut [Vector],
}

/// Tests the pairs of a chunk's near lists and writes the touching ones, in list order, to
/// the front of `touching`; returns how many touch (see [`NearSelection`]). A pair whose
/// outcome changed has its tag and its flag in `flags` set, and its spring in `hist`
/// cleared when it came apart. It asks early for each partner's kinematics in `kin` and
/// each pair's spring, which the pairs' evaluation reads next, and for the centres of the
/// partners some pairs on, which it reads itself.
///
/// On a CPU with AVX-512 it tests eight pairs at once (eight records of each side
/// transposed in registers, as [`fill_evaluate`] does; the touching ones compressed into
/// one store), on AVX2 four at once, elsewhere one by one. The arithmetic is the scalar
/// test's, lane by lane (`(dx^2 + dy^2) + dz^2 < (ri + rj)^2`), so all find the same
/// pairs; a unit test holds them to that.
///
/// Panics if an index is out of range of its slice, or `touching` is shorter than `pairs`
/// (an internal error: the pass builds the near lists from its own list).
#[inline(always)]
pub(crate) fn select_near(sel: NearSelection) -> usize {
    assert!(
        sel.own.len() == sel.pairs.len() && sel.touching.len() >= sel.pairs.len(),
        "near lists out of shape"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F; the slices' lengths were checked above.
            return unsafe { select_near_avx512(sel) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2; the slices' lengths were checked above.
            return unsafe { select_near_avx2(sel) };
        }
    }
    select_near_fields(sel, 0, 0)
}

/// [`select_near`] four pairs at a time, on AVX2: a `Geo` record is one 256-bit row, and
/// four of each side transposed give the lanes of the test.
///
/// # Safety
/// The CPU must have AVX2, `own` must be as long as `pairs`, and `touching` at least as
/// long. (Inlined into code compiled for AVX2, as the contact pass's is on such a CPU, its
/// intrinsics are single instructions.)
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn select_near_avx2(sel: NearSelection) -> usize {
    use std::arch::x86_64::*;
    let (geo, kin, s0, own) = (sel.geo, sel.kin, sel.s0, sel.own);
    let n = sel.pairs.len();
    let mut n_touch = 0;
    let mut e = 0;
    let load = |g: &Geo| {
        // SAFETY: a `Geo` is 4 f64s, `repr(C)` with no padding.
        unsafe { _mm256_loadu_pd((g as *const Geo).cast::<f64>()) }
    };
    let last = n.saturating_sub(1);
    while e + 4 <= n {
        let mut gi = [_mm256_setzero_pd(); 4];
        let mut gj = [_mm256_setzero_pd(); 4];
        for l in 0..4 {
            let j = sel.pairs[e + l].partner as usize;
            gi[l] = load(geo[s0 + own[e + l] as usize].get());
            gj[l] = load(geo[j].get());
            // Ask for the centre of the partner some pairs on, its kinematics and its
            // spring, as the AVX-512 test does.
            prefetch(&geo[sel.pairs[(e + l + 16).min(last)].partner as usize]);
            prefetch(&kin[j]);
            prefetch(&sel.hist[sel.pairs[e + l].pair() as usize]);
        }
        // SAFETY: the transposes only move lanes.
        let ([xi, yi, zi, ri], [xj, yj, zj, rj]) =
            unsafe { (transpose_4x4(gi), transpose_4x4(gj)) };
        let (dx, dy, dz) = (
            _mm256_sub_pd(xj, xi),
            _mm256_sub_pd(yj, yi),
            _mm256_sub_pd(zj, zi),
        );
        let d2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
            _mm256_mul_pd(dz, dz),
        );
        let rs = _mm256_add_pd(ri, rj);
        let touch = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d2, _mm256_mul_pd(rs, rs)));
        for l in 0..4 {
            let p = &mut sel.pairs[e + l];
            sel.touching[n_touch] = Touch {
                pair: p.pair(),
                sphere: own[e + l],
            };
            let t = touch >> l & 1 != 0;
            n_touch += t as usize;
            note_change(p, t, sel.flags, sel.hist);
        }
        e += 4;
    }
    select_near_fields(sel, e, n_touch)
}

/// [`select_near`] one pair at a time, from pair `from` on, after `n_touch` touching ones;
/// returns the number of touching pairs.
#[inline(always)]
fn select_near_fields(sel: NearSelection, from: usize, mut n_touch: usize) -> usize {
    let (geo, pairs) = (sel.geo, sel.pairs);
    let last = pairs.len().saturating_sub(1);
    for e in from..pairs.len() {
        let (k, j) = (sel.own[e], pairs[e].partner as usize);
        prefetch(&sel.kin[j]);
        prefetch(&geo[pairs[(e + 16).min(last)].partner as usize]);
        let (gi, gj) = (geo[sel.s0 + k as usize].get(), geo[j].get());
        let rs = gi.r + gj.r;
        let touch = (gj.x - gi.x).norm_squared() < rs * rs;
        sel.touching[n_touch] = Touch {
            pair: pairs[e].pair(),
            sphere: k,
        };
        n_touch += touch as usize;
        note_change(&mut pairs[e], touch, sel.flags, sel.hist);
    }
    n_touch
}

/// [`select_near`] eight pairs at a time.
///
/// # Safety
/// The CPU must have AVX-512F, `own` must be as long as `pairs`, and `touching` at least as
/// long.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn select_near_avx512(sel: NearSelection) -> usize {
    use std::arch::x86_64::*;
    let (geo, kin, s0, own) = (sel.geo, sel.kin, sel.s0, sel.own);
    let n = sel.pairs.len();
    let mut n_touch = 0;
    let mut e = 0;
    let load = |g: &Geo| {
        // SAFETY: a `Geo` is 4 f64s, `repr(C)` with no padding.
        unsafe { _mm256_loadu_pd((g as *const Geo).cast::<f64>()) }
    };
    let last = n.saturating_sub(1);
    while e + LANES <= n {
        let mut gi = [_mm256_setzero_pd(); LANES];
        let mut gj = [_mm256_setzero_pd(); LANES];
        for l in 0..LANES {
            let j = sel.pairs[e + l].partner as usize;
            gi[l] = load(geo[s0 + own[e + l] as usize].get());
            gj[l] = load(geo[j].get());
            // Ask for the centre of the partner two batches on, as the one-by-one test
            // does (its load, waited on, took most of this loop's time; asking made the
            // spheres-20k step 1-2 % faster, in one process, switched every 50 steps).
            prefetch(&geo[sel.pairs[(e + l + 16).min(last)].partner as usize]);
            prefetch(&kin[j]);
            // And its spring, which the fill reads (its load, waited on, took a
            // third of the fill).
            prefetch(&sel.hist[sel.pairs[e + l].pair() as usize]);
        }
        let [xi, yi, zi, ri] = transpose_8x4(gi);
        let [xj, yj, zj, rj] = transpose_8x4(gj);
        let (dx, dy, dz) = (
            _mm512_sub_pd(xj, xi),
            _mm512_sub_pd(yj, yi),
            _mm512_sub_pd(zj, zi),
        );
        let d2 = _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)),
            _mm512_mul_pd(dz, dz),
        );
        let rs = _mm512_add_pd(ri, rj);
        let touch = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(d2, _mm512_mul_pd(rs, rs));
        // SAFETY: `e + LANES <= n`, and a `Near` is two u32s (`repr(C)`): eight entries are
        // 64 bytes, index in the low half of each 64-bit lane (little-endian), tag on top.
        let (entries, spheres) = unsafe {
            (
                _mm512_loadu_si512(sel.pairs.as_ptr().add(e).cast()),
                _mm256_loadu_si256(own.as_ptr().add(e).cast()),
            )
        };
        let last = _mm512_test_epi64_mask(entries, _mm512_set1_epi64(TOUCHED as i64));
        let pair = _mm512_and_si512(entries, _mm512_set1_epi64(!TOUCHED as i64));
        let packed = _mm512_or_si512(
            pair,
            _mm512_slli_epi64::<32>(_mm512_cvtepu32_epi64(spheres)),
        );
        // The touching lanes packed to the front, stored whole (a `Touch` is the index in
        // the low half and the sphere in the high half of a 64-bit lane); the lanes past
        // them are overwritten by the next store or lie past the count.
        // SAFETY: `n_touch <= e` and `e + LANES <= n <= sel.touching.len()`.
        unsafe {
            _mm512_storeu_si512(
                sel.touching.as_mut_ptr().add(n_touch).cast(),
                _mm512_maskz_compress_epi64(touch, packed),
            );
        }
        n_touch += touch.count_ones() as usize;
        let mut changed = touch ^ last;
        while changed != 0 {
            let l = changed.trailing_zeros() as usize;
            changed &= changed - 1;
            note_change(
                &mut sel.pairs[e + l],
                touch >> l & 1 != 0,
                sel.flags,
                sel.hist,
            );
        }
        e += LANES;
    }
    select_near_fields(sel, e, n_touch)
}

/// Rows `r[0..4]` of 4 f64 each to columns: `out[c][l] = r[l][c]`.
///
/// # Safety
/// The CPU must have AVX. (Inlined into code compiled for AVX2, its intrinsics are single
/// instructions.)
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn transpose_4x4(
    r: [std::arch::x86_64::__m256d; 4],
) -> [std::arch::x86_64::__m256d; 4] {
    use std::arch::x86_64::*;
    // t0 = r0[0] r1[0] r0[2] r1[2], t1 = r0[1] r1[1] r0[3] r1[3]; likewise t2, t3 of r2, r3.
    let t0 = _mm256_unpacklo_pd(r[0], r[1]);
    let t1 = _mm256_unpackhi_pd(r[0], r[1]);
    let t2 = _mm256_unpacklo_pd(r[2], r[3]);
    let t3 = _mm256_unpackhi_pd(r[2], r[3]);
    [
        _mm256_permute2f128_pd::<0x20>(t0, t2),
        _mm256_permute2f128_pd::<0x20>(t1, t3),
        _mm256_permute2f128_pd::<0x31>(t0, t2),
        _mm256_permute2f128_pd::<0x31>(t1, t3),
    ]
}

/// Rows `r[0..8]` of 8 f64 each to columns: `out[c][l] = r[l][c]`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
pub(crate) fn transpose_8x8(r: [std::arch::x86_64::__m512d; 8]) -> [std::arch::x86_64::__m512d; 8] {
    use std::arch::x86_64::*;
    // Pairs of rows interleaved: t0 = r0[0] r1[0] r0[2] r1[2] r0[4] r1[4] r0[6] r1[6], ...
    let t0 = _mm512_unpacklo_pd(r[0], r[1]);
    let t1 = _mm512_unpackhi_pd(r[0], r[1]);
    let t2 = _mm512_unpacklo_pd(r[2], r[3]);
    let t3 = _mm512_unpackhi_pd(r[2], r[3]);
    let t4 = _mm512_unpacklo_pd(r[4], r[5]);
    let t5 = _mm512_unpackhi_pd(r[4], r[5]);
    let t6 = _mm512_unpacklo_pd(r[6], r[7]);
    let t7 = _mm512_unpackhi_pd(r[6], r[7]);
    // 128-bit blocks of four rows: u0 = (r0 r1)[0] (r0 r1)[4] (r2 r3)[0] (r2 r3)[4], ...
    let u0 = _mm512_shuffle_f64x2::<0b10_00_10_00>(t0, t2);
    let u1 = _mm512_shuffle_f64x2::<0b11_01_11_01>(t0, t2);
    let u2 = _mm512_shuffle_f64x2::<0b10_00_10_00>(t1, t3);
    let u3 = _mm512_shuffle_f64x2::<0b11_01_11_01>(t1, t3);
    let u4 = _mm512_shuffle_f64x2::<0b10_00_10_00>(t4, t6);
    let u5 = _mm512_shuffle_f64x2::<0b11_01_11_01>(t4, t6);
    let u6 = _mm512_shuffle_f64x2::<0b10_00_10_00>(t5, t7);
    let u7 = _mm512_shuffle_f64x2::<0b11_01_11_01>(t5, t7);
    [
        _mm512_shuffle_f64x2::<0b10_00_10_00>(u0, u4),
        _mm512_shuffle_f64x2::<0b10_00_10_00>(u2, u6),
        _mm512_shuffle_f64x2::<0b10_00_10_00>(u1, u5),
        _mm512_shuffle_f64x2::<0b10_00_10_00>(u3, u7),
        _mm512_shuffle_f64x2::<0b11_01_11_01>(u0, u4),
        _mm512_shuffle_f64x2::<0b11_01_11_01>(u2, u6),
        _mm512_shuffle_f64x2::<0b11_01_11_01>(u1, u5),
        _mm512_shuffle_f64x2::<0b11_01_11_01>(u3, u7),
    ]
}

/// Rows `r[0..8]` of 4 f64 each to columns: `out[c][l] = r[l][c]`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn transpose_8x4(r: [std::arch::x86_64::__m256d; 8]) -> [std::arch::x86_64::__m512d; 4] {
    use std::arch::x86_64::*;
    let pair = |a: __m256d, b: __m256d| _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(a), b);
    let (a, b, c, d) = (
        pair(r[0], r[1]),
        pair(r[2], r[3]),
        pair(r[4], r[5]),
        pair(r[6], r[7]),
    );
    // Of rows 0-3: columns 0 and 1 (xy), then 2 and 3 (zr); likewise of rows 4-7.
    let xy = _mm512_setr_epi64(0, 4, 8, 12, 1, 5, 9, 13);
    let zr = _mm512_setr_epi64(2, 6, 10, 14, 3, 7, 11, 15);
    let p = _mm512_permutex2var_pd(a, xy, b);
    let q = _mm512_permutex2var_pd(a, zr, b);
    let p2 = _mm512_permutex2var_pd(c, xy, d);
    let q2 = _mm512_permutex2var_pd(c, zr, d);
    [
        _mm512_shuffle_f64x2::<0b01_00_01_00>(p, p2),
        _mm512_shuffle_f64x2::<0b11_10_11_10>(p, p2),
        _mm512_shuffle_f64x2::<0b01_00_01_00>(q, q2),
        _mm512_shuffle_f64x2::<0b11_10_11_10>(q, q2),
    ]
}

/// Asks the cache for the line holding `x` (a hint: no effect on results).
#[inline(always)]
pub(crate) fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: SSE is part of every x86_64 target, and a prefetch never faults, whatever
        // the address.
        unsafe { _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast()) };
    }
}

/// Whether a test should run the code compiled for the vector unit `feature` (as
/// `is_x86_feature_detected!` names it: "avx2", "avx512f"). On a CPU that has it, yes. On one
/// that lacks it the test fails, so that a vector path cannot go untested unnoticed, unless
/// the environment variable `GRANLAB_CPU_LACKS` names the feature (a comma-separated list:
/// CI saying that its CPU lacks it), when the test skips that path.
#[cfg(all(test, target_arch = "x86_64"))]
pub(crate) fn unit_under_test(feature: &str) -> bool {
    let has = match feature {
        "avx2" => std::arch::is_x86_feature_detected!("avx2"),
        "avx512f" => std::arch::is_x86_feature_detected!("avx512f"),
        _ => panic!("unit_under_test: unknown vector unit {feature:?}"),
    };
    if has {
        return true;
    }
    let excused =
        std::env::var("GRANLAB_CPU_LACKS").is_ok_and(|v| v.split(',').any(|f| f.trim() == feature));
    assert!(
        excused,
        "this CPU lacks {feature}, so the code compiled for it goes untested; \
         set GRANLAB_CPU_LACKS={feature} where that is expected"
    );
    eprintln!("this CPU lacks {feature} (GRANLAB_CPU_LACKS): its path is not tested");
    false
}

#[cfg(test)]
mod tests;
