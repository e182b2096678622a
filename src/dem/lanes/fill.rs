//! How a batch's lanes are filled from the sphere records ([`fill_evaluate`]): on AVX-512
//! each record loaded whole and eight of them transposed in registers, on AVX2 four at a
//! time, elsewhere field by field; all only move bits (the centre difference is one
//! subtraction per lane, as in the scalar law), so the batch is bitwise the same any way.

use crate::math::{Real, Vector};

use crate::dem::kernel::{PairBatch, PairResult, LANES};
use crate::dem::material::{MaterialId, MaterialSet};

use super::*;

/// One lane of a batch: sphere `i`, sphere `j` (`j`'s centre minus `i`'s is the pair's
/// separation) and the pair's index in the history slice.
pub(crate) type Lane = (u32, u32, u32);

/// Fills every lane of `b` from the records of its pair (see the module doc), then
/// evaluates the batch ([`kernel::evaluate_lanes`](crate::dem::kernel::evaluate_lanes)) with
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
            crate::dem::kernel::evaluate_lanes(b, dt, out);
            return;
        }
    }
    fill_fields(b, lanes, geo, kin, hist, mats);
    crate::dem::kernel::evaluate_lanes(b, dt, out);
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
    crate::dem::kernel::evaluate_lanes(b, dt, out);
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
pub(super) fn fill_fields(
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
pub(super) unsafe fn fill_avx2(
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
