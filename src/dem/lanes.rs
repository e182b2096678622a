//! The packed sphere records of the contact pass, how the touching pairs of the near
//! lists are selected from them ([`select_near`], eight pairs at a time on AVX-512, four on
//! AVX2), and how a batch's lanes are filled from them.
//!
//! The contact pass reads a sphere through two records instead of six arrays: [`Geo`]
//! (centre and radius, read for every listed pair) and [`Kin`] (velocity, angular
//! velocity, inverse mass and material: one 64-byte cache line, read for pairs that
//! touch). [`fill_evaluate`] copies eight touching pairs into the lanes of a
//! [`PairBatch`] and has the kernel evaluate them. On a CPU with AVX-512 it loads each
//! record whole and transposes eight of them in registers (eight `Kin` lines become the
//! eight lane vectors of `v`, `w` and the inverse mass; eight `Geo` records the lanes of
//! the centre and radius), instead of 27 scalar loads and stores per pair. On AVX2 it does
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

use super::kernel::{PairBatch, PairResult, LANES};
use super::material::{MaterialId, MaterialSet};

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

/// One lane of a batch: sphere `i`, sphere `j` (`j`'s centre minus `i`'s is the pair's
/// separation) and the pair's index in the history slice.
pub(crate) type Lane = (u32, u32, u32);

/// Fills every lane of `b` from the records of its pair (see the module doc), then
/// evaluates the batch ([`kernel::evaluate_lanes`](super::kernel::evaluate_lanes)) with
/// time step `dt` into `out`. On a CPU with AVX-512 both are one function, so that the
/// kernel can take the lanes from the registers the transposes left them in rather than
/// load back what was just stored; elsewhere both inline into the caller (the contact pass,
/// compiled for AVX2 where the CPU has it). The same operations, so the same bits.
///
/// Panics if an index is out of range of its slice (an internal error: the pass builds
/// the lanes from its own lists).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn fill_evaluate(
    b: &mut PairBatch,
    lanes: &[Lane; LANES],
    geo: &[Record<Geo>],
    kin: &[Record<Kin>],
    hist: &[Vector],
    mats: &MaterialSet,
    dt: Real,
    out: &mut PairResult,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            check_lanes(lanes, geo, kin, hist);
            // SAFETY: the CPU has AVX-512F, and every index was checked.
            unsafe { fill_evaluate_avx512(b, lanes, geo, kin, hist, mats, dt, out) };
            return;
        }
    }
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            check_lanes(lanes, geo, kin, hist);
            // SAFETY: the CPU has AVX2, and every index was checked.
            unsafe { fill_avx2(b, lanes, geo, kin, hist, mats) };
            super::kernel::evaluate_lanes(b, dt, out);
            return;
        }
    }
    fill_fields(b, lanes, geo, kin, hist, mats);
    super::kernel::evaluate_lanes(b, dt, out);
}

/// [`fill_evaluate`] on AVX-512.
///
/// # Safety
/// As [`fill_avx512`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn fill_evaluate_avx512(
    b: &mut PairBatch,
    lanes: &[Lane; LANES],
    geo: &[Record<Geo>],
    kin: &[Record<Kin>],
    hist: &[Vector],
    mats: &MaterialSet,
    dt: Real,
    out: &mut PairResult,
) {
    // SAFETY: the caller's contract.
    unsafe { fill_avx512(b, lanes, geo, kin, hist, mats) };
    super::kernel::evaluate_lanes(b, dt, out);
}

/// Panics unless every index of `lanes` is in range (`i` and `j` of `geo` and `kin`, the
/// history index of `hist`).
#[cfg(target_arch = "x86_64")]
fn check_lanes(lanes: &[Lane; LANES], geo: &[Record<Geo>], kin: &[Record<Kin>], hist: &[Vector]) {
    let n = geo.len().min(kin.len());
    assert!(
        lanes
            .iter()
            .all(|&(i, j, h)| (i as usize) < n && (j as usize) < n && (h as usize) < hist.len()),
        "batch lane out of range"
    );
}

/// [`fill_evaluate`]'s fill, field by field.
#[inline(always)]
fn fill_fields(
    b: &mut PairBatch,
    lanes: &[Lane; LANES],
    geo: &[Record<Geo>],
    kin: &[Record<Kin>],
    hist: &[Vector],
    mats: &MaterialSet,
) {
    for (l, &(i, j, h)) in lanes.iter().enumerate() {
        let (i, j, h) = (i as usize, j as usize, h as usize);
        let (gi, gj, ki, kj) = (geo[i].get(), geo[j].get(), kin[i].get(), kin[j].get());
        let h = &hist[h];
        for a in 0..3 {
            b.d[a][l] = gj.x[a] - gi.x[a];
            b.vi[a][l] = ki.v[a];
            b.vj[a][l] = kj.v[a];
            b.wi[a][l] = ki.w[a];
            b.wj[a][l] = kj.w[a];
            b.h[a][l] = h[a];
        }
        b.ri[l] = gi.r;
        b.rj[l] = gj.r;
        b.inv_mi[l] = ki.inv_m;
        b.inv_mj[l] = kj.inv_m;
        set_coeffs(b, l, mats, ki.material(), kj.material());
    }
}

/// Lane `l`'s contact coefficients, of materials `mi` and `mj`.
#[inline(always)]
fn set_coeffs(b: &mut PairBatch, l: usize, mats: &MaterialSet, mi: MaterialId, mj: MaterialId) {
    let c = mats.pair(mi, mj);
    b.normal_factor[l] = c.normal_factor;
    b.normal_damping[l] = c.normal_damping_factor;
    b.tangential_factor[l] = c.tangential_factor;
    b.tangential_damping[l] = c.tangential_damping_factor;
    b.friction[l] = c.friction;
}

/// Every lane's contact coefficients: with `shared` (the two materials' ids, when every
/// lane has the same two: the common case) one lookup for all, else one per lane.
#[inline(always)]
fn set_batch_coeffs(
    b: &mut PairBatch,
    lanes: &[Lane; LANES],
    kin: &[Record<Kin>],
    mats: &MaterialSet,
    shared: Option<(i64, i64)>,
) {
    if let Some((mi, mj)) = shared {
        let c = mats.pair(MaterialId(mi as u16), MaterialId(mj as u16));
        b.normal_factor = [c.normal_factor; LANES];
        b.normal_damping = [c.normal_damping_factor; LANES];
        b.tangential_factor = [c.tangential_factor; LANES];
        b.tangential_damping = [c.tangential_damping_factor; LANES];
        b.friction = [c.friction; LANES];
    } else {
        for (l, &(i, j, _)) in lanes.iter().enumerate() {
            let (ki, kj) = (kin[i as usize].get(), kin[j as usize].get());
            set_coeffs(b, l, mats, ki.material(), kj.material());
        }
    }
}

/// [`fill_evaluate`]'s fill with AVX-512 loads and in-register transposes.
///
/// # Safety
/// The CPU must have AVX-512F, and every index of `lanes` must be in range: `i` and `j`
/// of `geo` and `kin`, the history index of `hist`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn fill_avx512(
    b: &mut PairBatch,
    lanes: &[Lane; LANES],
    geo: &[Record<Geo>],
    kin: &[Record<Kin>],
    hist: &[Vector],
    mats: &MaterialSet,
) {
    use std::arch::x86_64::*;
    let kp = kin.as_ptr().cast::<f64>();
    let gp = geo.as_ptr().cast::<f64>();
    let hp = hist.as_ptr().cast::<f64>();
    // SAFETY (all the loads below): the indices are in range (the caller's contract), a
    // `Kin` is 8 f64 slots on a 64-byte boundary, a `Geo` 4 and a `Vector` 3, all `repr(C)`
    // with no padding (a [`Record`] has its value's layout), and no record is written
    // while it is read ([`Record::put`]'s contract).
    let (kin_i, kin_j, geo_i, geo_j) = unsafe {
        let mut ri = [_mm512_setzero_pd(); LANES];
        let mut rj = [_mm512_setzero_pd(); LANES];
        let mut gi = [_mm256_setzero_pd(); LANES];
        let mut gj = [_mm256_setzero_pd(); LANES];
        for l in 0..LANES {
            let (i, j, _) = lanes[l];
            ri[l] = _mm512_load_pd(kp.add(i as usize * 8));
            rj[l] = _mm512_load_pd(kp.add(j as usize * 8));
            gi[l] = _mm256_loadu_pd(gp.add(i as usize * 4));
            gj[l] = _mm256_loadu_pd(gp.add(j as usize * 4));
        }
        (
            transpose_8x8(ri),
            transpose_8x8(rj),
            transpose_8x4(gi),
            transpose_8x4(gj),
        )
    };
    let store = |dst: &mut [Real; LANES], v: __m512d| {
        // SAFETY: `dst` is 8 f64s.
        unsafe { _mm512_storeu_pd(dst.as_mut_ptr(), v) }
    };
    for a in 0..3 {
        store(&mut b.vi[a], kin_i[a]);
        store(&mut b.vj[a], kin_j[a]);
        store(&mut b.wi[a], kin_i[3 + a]);
        store(&mut b.wj[a], kin_j[3 + a]);
        store(&mut b.d[a], _mm512_sub_pd(geo_j[a], geo_i[a]));
    }
    store(&mut b.inv_mi, kin_i[6]);
    store(&mut b.inv_mj, kin_j[6]);
    store(&mut b.ri, geo_i[3]);
    store(&mut b.rj, geo_j[3]);
    // The tangential springs: a row of three per lane, transposed (three gathers of one
    // component each made the spheres-20k step about 4 % slower: in one process, switched
    // every 50 steps, 6 runs of 6 on two threads and 2 of 2 on one).
    let springs: [__m256d; LANES] = std::array::from_fn(|l| {
        // SAFETY: `hist[h]` is in range; the mask loads its three f64s and no more.
        unsafe {
            _mm512_castpd512_pd256(_mm512_maskz_loadu_pd(
                0b111,
                hp.add(lanes[l].2 as usize * 3),
            ))
        }
    });
    for (h, v) in b.h.iter_mut().zip(transpose_8x4(springs)) {
        store(h, v);
    }
    // The coefficients: one lookup when every lane has the same two materials (the common
    // case), else one per lane.
    let (mi, mj) = (_mm512_castpd_si512(kin_i[7]), _mm512_castpd_si512(kin_j[7]));
    let (mi0, mj0) = (
        _mm_cvtsi128_si64(_mm512_castsi512_si128(mi)),
        _mm_cvtsi128_si64(_mm512_castsi512_si128(mj)),
    );
    let same = _mm512_cmpeq_epi64_mask(mi, _mm512_set1_epi64(mi0))
        & _mm512_cmpeq_epi64_mask(mj, _mm512_set1_epi64(mj0));
    let shared = (same == 0xff).then_some((mi0, mj0));
    set_batch_coeffs(b, lanes, kin, mats, shared);
}

/// [`fill_evaluate`]'s fill with AVX2 loads and in-register transposes, four lanes at a
/// time: a `Geo` record is one 256-bit row, a `Kin` line two, a spring three f64s of one
/// (masked) row; four rows transposed give four lanes of four fields.
///
/// # Safety
/// The CPU must have AVX2, and every index of `lanes` must be in range: `i` and `j` of
/// `geo` and `kin`, the history index of `hist`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn fill_avx2(
    b: &mut PairBatch,
    lanes: &[Lane; LANES],
    geo: &[Record<Geo>],
    kin: &[Record<Kin>],
    hist: &[Vector],
    mats: &MaterialSet,
) {
    use std::arch::x86_64::*;
    // Which sphere of a lane a row is read for.
    type Side = fn(&Lane) -> u32;
    let kp = kin.as_ptr().cast::<f64>();
    let gp = geo.as_ptr().cast::<f64>();
    let hp = hist.as_ptr().cast::<f64>();
    let three = _mm256_setr_epi64x(-1, -1, -1, 0);
    // Per half, the lanes' materials (of `i`, then of `j`).
    let mut mats_of = [[_mm256_setzero_si256(); 2]; LANES / 4];
    for (half, mats_half) in mats_of.iter_mut().enumerate() {
        let at = 4 * half;
        // SAFETY (the loads): the indices are in range (the caller's contract), a `Kin` is
        // 8 f64 slots on a 64-byte boundary, a `Geo` 4 and a `Vector` 3, all `repr(C)` with
        // no padding (a [`Record`] has its value's layout), the mask loads a spring's three
        // f64s and no more, and no record is written while it is read ([`Record::put`]'s
        // contract).
        let rows = |p: *const f64, index: Side, width: usize, off: usize| {
            transpose_4x4(std::array::from_fn(|l| unsafe {
                _mm256_loadu_pd(p.add(index(&lanes[at + l]) as usize * width + off))
            }))
        };
        let (i_of, j_of): (Side, Side) = (|l| l.0, |l| l.1);
        let (gi, gj) = (rows(gp, i_of, 4, 0), rows(gp, j_of, 4, 0));
        let (ki_lo, ki_hi) = (rows(kp, i_of, 8, 0), rows(kp, i_of, 8, 4));
        let (kj_lo, kj_hi) = (rows(kp, j_of, 8, 0), rows(kp, j_of, 8, 4));
        let springs = transpose_4x4(std::array::from_fn(|l| unsafe {
            _mm256_maskload_pd(hp.add(lanes[at + l].2 as usize * 3), three)
        }));
        let store = |dst: &mut [Real; LANES], v: __m256d| {
            // SAFETY: `dst` is 8 f64s and `at + 4 <= 8`.
            unsafe { _mm256_storeu_pd(dst.as_mut_ptr().add(at), v) }
        };
        for a in 0..3 {
            store(&mut b.d[a], _mm256_sub_pd(gj[a], gi[a]));
            store(&mut b.vi[a], ki_lo[a]);
            store(&mut b.vj[a], kj_lo[a]);
            store(&mut b.h[a], springs[a]);
        }
        store(&mut b.wi[0], ki_lo[3]);
        store(&mut b.wj[0], kj_lo[3]);
        for a in 0..2 {
            store(&mut b.wi[1 + a], ki_hi[a]);
            store(&mut b.wj[1 + a], kj_hi[a]);
        }
        store(&mut b.inv_mi, ki_hi[2]);
        store(&mut b.inv_mj, kj_hi[2]);
        store(&mut b.ri, gi[3]);
        store(&mut b.rj, gj[3]);
        *mats_half = [_mm256_castpd_si256(ki_hi[3]), _mm256_castpd_si256(kj_hi[3])];
    }
    // The coefficients: one lookup when every lane has the same two materials (the common
    // case), else one per lane.
    let (mi0, mj0) = (
        _mm_cvtsi128_si64(_mm256_castsi256_si128(mats_of[0][0])),
        _mm_cvtsi128_si64(_mm256_castsi256_si128(mats_of[0][1])),
    );
    let (bi, bj) = (_mm256_set1_epi64x(mi0), _mm256_set1_epi64x(mj0));
    let differ = mats_of
        .iter()
        .fold(_mm256_setzero_si256(), |d, [m_i, m_j]| {
            _mm256_or_si256(
                d,
                _mm256_or_si256(_mm256_xor_si256(*m_i, bi), _mm256_xor_si256(*m_j, bj)),
            )
        });
    let shared = (_mm256_testz_si256(differ, differ) == 1).then_some((mi0, mj0));
    set_batch_coeffs(b, lanes, kin, mats, shared);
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
mod tests {
    use super::*;
    use crate::dem::material::Material;
    use rand::{RngExt, SeedableRng};

    fn bits(b: &PairBatch) -> Vec<u64> {
        let mut v = Vec::new();
        let mut push = |l: &[Real; LANES]| v.extend(l.iter().map(|x| x.to_bits()));
        for a in 0..3 {
            push(&b.d[a]);
            push(&b.vi[a]);
            push(&b.vj[a]);
            push(&b.wi[a]);
            push(&b.wj[a]);
            push(&b.h[a]);
        }
        for l in [
            &b.ri,
            &b.rj,
            &b.inv_mi,
            &b.inv_mj,
            &b.normal_factor,
            &b.normal_damping,
            &b.tangential_factor,
            &b.tangential_damping,
            &b.friction,
        ] {
            push(l);
        }
        v
    }

    /// Whatever the CPU, [`fill_evaluate`] gives bitwise the lanes that the field-by-field
    /// copy gives, and the results of evaluating them, with one material and with several
    /// mixed in a batch.
    #[test]
    fn the_fast_fill_moves_the_same_bits() {
        let mut mats = MaterialSet::default();
        for (k, mu) in [0.5, 0.3, 0.0].into_iter().enumerate() {
            mats.add(Material {
                name: format!("m{k}"),
                young: 1e7 * (k + 1) as Real,
                poisson: 0.3,
                density: 1170.0,
                friction: mu,
                restitution: 0.5,
            })
            .expect("valid material");
        }
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let mut r = |s: Real| (rng.random::<Real>() - 0.5) * s;
        let n = 300;
        let mut geo: Vec<Geo> = Vec::new();
        let mut kin: Vec<Kin> = Vec::new();
        let mut hist = Vec::new();
        for k in 0..n {
            geo.push(Geo {
                x: Vector::new(r(1.0), r(1.0), r(1.0)),
                r: 1e-3 + r(1e-3).abs(),
            });
            let mixed = if k % 7 == 0 { (k / 7) % 3 } else { 0 };
            kin.push(Kin::new(
                Vector::new(r(2.0), r(2.0), r(2.0)),
                Vector::new(r(50.0), r(50.0), r(50.0)),
                1.0 / (1e-6 + r(1e-6).abs()),
                MaterialId(mixed as u16),
            ));
            hist.push(Vector::new(r(1e-5), r(1e-5), r(1e-5)));
        }
        let (geo, kin) = (Record::cells(&mut geo), Record::cells(&mut kin));
        let mut pick = rand_pcg::Pcg64::seed_from_u64(11);
        for batch in 0..200 {
            // Even batches: one material throughout (the broadcast path); odd: mixed.
            let mut lanes = [(0, 0, 0); LANES];
            for lane in lanes.iter_mut() {
                loop {
                    *lane = (
                        pick.random_range(0..n) as u32,
                        pick.random_range(0..n) as u32,
                        pick.random_range(0..n) as u32,
                    );
                    let plain = |k: u32| kin[k as usize].get().material() == MaterialId(0);
                    if batch % 2 == 1 || (plain(lane.0) && plain(lane.1)) {
                        break;
                    }
                }
            }
            let (mut fast, mut slow) = (PairBatch::default(), PairBatch::default());
            let (mut out_fast, mut out_slow) = (PairResult::default(), PairResult::default());
            fill_evaluate(
                &mut fast,
                &lanes,
                geo,
                kin,
                &hist,
                &mats,
                5e-6,
                &mut out_fast,
            );
            fill_fields(&mut slow, &lanes, geo, kin, &hist, &mats);
            assert_eq!(bits(&fast), bits(&slow), "batch {batch}");
            // The AVX2 fill also where the CPU has AVX-512 (which `fill_evaluate` takes).
            #[cfg(target_arch = "x86_64")]
            if super::unit_under_test("avx2") {
                let mut four = PairBatch::default();
                // SAFETY: the CPU has AVX2, and the indices are in range.
                unsafe { fill_avx2(&mut four, &lanes, geo, kin, &hist, &mats) };
                assert_eq!(bits(&four), bits(&slow), "AVX2, batch {batch}");
            }
            super::super::kernel::evaluate(&slow, 5e-6, &mut out_slow);
            let res_bits = |r: &PairResult| {
                [&r.force, &r.torque_i, &r.torque_j, &r.h]
                    .iter()
                    .flat_map(|v| v.iter().flatten().map(|x| x.to_bits()))
                    .collect::<Vec<u64>>()
            };
            assert_eq!(res_bits(&out_fast), res_bits(&out_slow), "batch {batch}");
        }
    }

    /// Whatever the CPU, [`select_near`] finds the touching pairs, in the same order, and
    /// leaves the tags, flags and springs, that the one-by-one test gives: near lists of
    /// several lengths (whole groups of eight and a remainder), pairs that touch, pairs
    /// exactly at contact (not touching), a sphere with a non-finite centre (never
    /// touching), pairs coming apart and coming together.
    #[test]
    fn the_fast_selection_finds_the_same_pairs() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let n = 400;
        let s0 = 50;
        let mut geo: Vec<Geo> = (0..n)
            .map(|_| Geo {
                x: Vector::new(
                    rng.random::<Real>() * 4e-3,
                    rng.random::<Real>() * 4e-3,
                    rng.random::<Real>() * 4e-3,
                ),
                r: 0.6e-3 + rng.random::<Real>() * 0.2e-3,
            })
            .collect();
        // Sphere 61 exactly at contact with sphere 62 (on a line, radii and distance
        // exact in binary); sphere 70 not finite.
        geo[61] = Geo {
            x: Vector::new(0.0, 0.0, 0.0),
            r: 0.5,
        };
        geo[62] = Geo {
            x: Vector::new(1.0, 0.0, 0.0),
            r: 0.5,
        };
        geo[70].x.y = Real::NAN;
        let mut kin = vec![Kin::default(); n];
        let (geo, kin) = (Record::cells(&mut geo), Record::cells(&mut kin));
        for len in [0, 5, 8, 13, 64, 1001] {
            let mut pairs = Vec::new();
            let mut own = Vec::new();
            let mut q = 0u32;
            for e in 0..len {
                let k = (e * 300 / len.max(1)) as u32;
                let j = if s0 + k as usize == 61 {
                    62
                } else {
                    rng.random_range(s0 + k as usize + 1..n) as u32
                };
                q += rng.random_range(1..4);
                pairs.push(Near::new(q, j, rng.random::<bool>()));
                own.push(k);
            }
            let m = q as usize + 1;
            let mut flags = vec![false; m];
            let hist = vec![Vector::new(1.0, 2.0, 3.0); m];
            for p in &pairs {
                flags[p.pair() as usize] = p.touched();
            }
            let (mut p_fast, mut p_slow) = (pairs.clone(), pairs.clone());
            let (mut f_fast, mut f_slow) = (flags.clone(), flags.clone());
            let (mut h_fast, mut h_slow) = (hist.clone(), hist.clone());
            let mut t_fast = vec![Touch::default(); len];
            let mut t_slow = vec![Touch::default(); len];
            let fast = select_near(NearSelection {
                geo,
                kin,
                s0,
                pairs: &mut p_fast,
                own: &own,
                touching: &mut t_fast,
                flags: &mut f_fast,
                hist: &mut h_fast,
            });
            let slow = select_near_fields(
                NearSelection {
                    geo,
                    kin,
                    s0,
                    pairs: &mut p_slow,
                    own: &own,
                    touching: &mut t_slow,
                    flags: &mut f_slow,
                    hist: &mut h_slow,
                },
                0,
                0,
            );
            assert_eq!(fast, slow, "{len} pairs: touching count");
            assert_eq!(t_fast[..fast], t_slow[..slow], "{len} pairs: touching");
            assert_eq!(p_fast, p_slow, "{len} pairs: tags");
            assert_eq!(f_fast, f_slow, "{len} pairs: flags");
            assert!(h_fast == h_slow, "{len} pairs: springs");
            // The AVX2 test also where the CPU has AVX-512 (which `select_near` takes).
            #[cfg(target_arch = "x86_64")]
            if super::unit_under_test("avx2") {
                let (mut p4, mut f4, mut h4) = (pairs.clone(), flags.clone(), hist.clone());
                let mut t4 = vec![Touch::default(); len];
                // SAFETY: the CPU has AVX2; `own` and `t4` are as long as the pairs.
                let four = unsafe {
                    select_near_avx2(NearSelection {
                        geo,
                        kin,
                        s0,
                        pairs: &mut p4,
                        own: &own,
                        touching: &mut t4,
                        flags: &mut f4,
                        hist: &mut h4,
                    })
                };
                assert_eq!(four, slow, "{len} pairs: AVX2 touching count");
                assert_eq!(t4[..four], t_slow[..slow], "{len} pairs: AVX2 touching");
                assert_eq!(p4, p_slow, "{len} pairs: AVX2 tags");
                assert_eq!(f4, f_slow, "{len} pairs: AVX2 flags");
                assert!(h4 == h_slow, "{len} pairs: AVX2 springs");
            }
            // The one-by-one test against the definition.
            let expect: Vec<Touch> = pairs
                .iter()
                .zip(&own)
                .filter(|(p, &k)| {
                    let (gi, gj) = (geo[s0 + k as usize].get(), geo[p.partner as usize].get());
                    let rs = gi.r + gj.r;
                    (gj.x - gi.x).norm_squared() < rs * rs
                })
                .map(|(p, &k)| Touch {
                    pair: p.pair(),
                    sphere: k,
                })
                .collect();
            assert_eq!(t_slow[..slow], expect[..], "{len} pairs: definition");
            for (p, e) in p_slow.iter().enumerate() {
                let q = e.pair() as usize;
                let touch = expect.iter().any(|t| t.pair == e.pair());
                assert_eq!(e.touched(), touch, "{len} pairs: tag of entry {p}");
                assert_eq!(f_slow[q], touch, "{len} pairs: flag of pair {q}");
                let cleared = pairs[p].touched() && !touch;
                assert_eq!(
                    h_slow[q] == Vector::zeros(),
                    cleared,
                    "{len} pairs: spring {q}"
                );
            }
            if len == 1001 {
                assert!(
                    slow > 50 && slow < len - 50,
                    "{slow} of {len} touch: too few either way"
                );
            }
        }
    }
}
