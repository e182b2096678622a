//! Where a pair's shares go: the chunk's window of spheres (its own and the halo above,
//! summed densely, eight lanes at a time on AVX-512 or four on AVX2, one loop over the
//! unit's rows ([`SumUnit`]), the same bits as field by field) and the far shares of
//! spheres beyond the halo, listed by block and gathered in a fixed order for the group
//! that reads them ([`FarScratch`]).

use super::*;

/// A chunk's far shares, by the block of [`ContactInputs::far_width`] spheres their sphere
/// is in: `(sphere, share)` in the order they were evaluated.
pub(super) type FarShares = Vec<Vec<(u32, PairOut)>>;

/// Most blocks of a chunk's far shares: one per chunk up to this many chunks (so that a
/// group reads only the shares of its own chunks), wider blocks beyond (so that the lists
/// of all chunks grow as the chunks, not as their square).
pub const FAR_BLOCKS: usize = 64;

/// Scratch of [`FarScratch::gather`].
#[derive(Default)]
pub(super) struct FarScratch {
    pub(super) gathered: Vec<(u32, PairOut)>,
    pub(super) at: Vec<u32>,
    pub(super) sorted: Vec<(u32, PairOut)>,
}

impl FarScratch {
    /// The far shares for the spheres of group `g` from the chunks `lists` (in chunk
    /// order, in blocks of `width` spheres), sorted by sphere and, for each sphere, in chunk
    /// order and then in the order of evaluation (a counting sort over the group's spheres).
    pub(super) fn gather<'s, 'l>(
        &'s mut self,
        lists: impl Iterator<Item = &'l FarShares>,
        width: usize,
        g: &BodiesMut,
    ) -> &'s [(u32, PairOut)] {
        let (a, b) = (g.sphere0, g.sphere0 + g.px.len());
        self.gathered.clear();
        self.sorted.clear();
        if a == b {
            return &self.sorted;
        }
        let ours = |&&(j, _): &&(u32, PairOut)| (a..b).contains(&(j as usize));
        for list in lists {
            for bucket in &list[a / width..=(b - 1) / width] {
                self.gathered.extend(bucket.iter().filter(ours));
            }
        }
        if self.gathered.is_empty() {
            return &self.sorted;
        }
        let at = &mut self.at;
        at.clear();
        at.resize(b - a + 1, 0);
        for &(j, _) in &self.gathered {
            at[j as usize - a + 1] += 1;
        }
        for s in 0..b - a {
            at[s + 1] += at[s];
        }
        self.sorted
            .resize(self.gathered.len(), (0, PairOut::default()));
        for &e in &self.gathered {
            let slot = &mut at[e.0 as usize - a];
            self.sorted[*slot as usize] = e;
            *slot += 1;
        }
        &self.sorted
    }
}

/// Sets `acc` to `len` zero sums with one `memset` (its widest stores), not the compiler's
/// loop of 16-byte stores. A window handed on from a chunk done earlier is mostly out of
/// the cache again by then: zeroing still takes 3-6 % of the spheres-20k step.
pub(super) fn zero_sums(acc: &mut Vec<PairOut>, len: usize) {
    acc.clear();
    acc.reserve(len);
    // SAFETY: the capacity holds `len` sums, a sum is eight f64s, and all-zero bits are an
    // f64's +0.0, the value `PairOut::default()` holds.
    unsafe {
        std::ptr::write_bytes(acc.as_mut_ptr(), 0, len);
        acc.set_len(len);
    }
}

/// The squared distance of two spheres' centres and the sum of their radii.
#[inline(always)]
pub(super) fn separation(gi: &Geo, gj: &Geo) -> (Real, Real) {
    ((gj.x - gi.x).norm_squared(), gi.r + gj.r)
}

/// Notes pair `q` of a chunk's piece of the list (lower sphere `k` of the chunk): when it
/// touches, as the next of `touching`; when it has just come apart (rare, so the branch is
/// predicted), it loses its flag and its history.
#[inline(always)]
pub(super) fn note_pair(
    touch: bool,
    q: usize,
    k: usize,
    touching: &mut [Touch],
    n_touch: &mut usize,
    flags: &mut [bool],
    hist: &mut [Vector],
) {
    touching[*n_touch] = Touch {
        pair: q as u32,
        sphere: k as u32,
    };
    *n_touch += touch as usize;
    if touch != flags[q] {
        flags[q] = touch;
        if !touch {
            hist[q] = Vector::zeros();
        }
    }
}

/// Where a chunk's batches are summed (see [`sum_batch`]): its window `acc` of sums of
/// spheres `s0..reach`, its piece of the list's partners `pj` and of the pairs' springs
/// `hist`.
pub(super) struct Window<'a> {
    pub(super) acc: &'a mut [PairOut],
    pub(super) pj: &'a [u32],
    pub(super) s0: usize,
    pub(super) reach: usize,
    pub(super) hist: &'a mut [Vector],
}

/// Lane `l` of a vector of lanes.
#[inline(always)]
pub(super) fn lane(v: &[[Real; LANES]; 3], l: usize) -> Vector {
    Vector::new(v[0][l], v[1][l], v[2][l])
}

/// Sums the results `res` of the batch of touching pairs `group` (in lane order) into the
/// window `to`: each pair's force and torque on its lower sphere, and its share (the
/// opposite force and the torque on the higher sphere) on its higher one when the window
/// holds it, else to `far(sphere, share)`; stores each pair's spring.
///
/// On a CPU with AVX-512 a lane's six sums are one vector (a [`PairOut`] is one 64-byte
/// line): the batch's results are transposed in registers to one row per lane, and each
/// sum takes one load, add and store instead of six; on AVX2, two of each (two 256-bit
/// rows). The adds are the same, one component each, in the same order: the same bits.
#[inline(always)]
pub(super) fn sum_batch(
    res: &PairResult,
    group: &[Touch],
    mut to: Window,
    far: impl FnMut(usize, PairOut),
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F.
            let beyond = unsafe { sum_batch_avx512(res, group, &mut to) };
            return shares_beyond(res, group, to.pj, beyond, far);
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            let beyond = unsafe { sum_batch_avx2(res, group, &mut to) };
            return shares_beyond(res, group, to.pj, beyond, far);
        }
    }
    sum_batch_fields(res, group, to, far);
}

/// Hands the shares of the lanes `beyond` of the batch `group` (results `res`, partners
/// `pj`) to `far`, in lane order.
#[inline(always)]
pub(super) fn shares_beyond(
    res: &PairResult,
    group: &[Touch],
    pj: &[u32],
    beyond: u32,
    mut far: impl FnMut(usize, PairOut),
) {
    if beyond != 0 {
        for (l, t) in group.iter().enumerate() {
            if beyond & (1 << l) != 0 {
                let share = PairOut::new(-lane(&res.force, l), lane(&res.torque_j, l));
                far(pj[t.pair as usize] as usize, share);
            }
        }
    }
}

/// How a vector unit sums a batch's results into a window: as rows of a [`PairOut`]'s eight
/// f64s (force, torque, two zeros), made for [`SumUnit::W`] lanes at a time by transposes
/// in registers, each added with one load, add and store per register.
///
/// # Safety
/// Each function needs the CPU to have the unit.
pub(super) trait SumUnit {
    /// Lanes a block of rows holds.
    const W: usize;
    /// One lane's sum, as the unit holds it.
    type Row: Copy;
    /// A block's rows.
    type Rows: std::ops::Index<usize, Output = Self::Row>;
    /// The rows of lanes `at..at + W` of `res`: the force and torque on the lower sphere,
    /// and the share of the higher one (the opposite force, its torque).
    unsafe fn rows(res: &PairResult, at: usize) -> (Self::Rows, Self::Rows);
    /// `sum += row`, one component each.
    unsafe fn add(sum: &mut PairOut, row: Self::Row);
}

/// [`sum_batch`] by unit `U`, but for the shares beyond the window: returns the mask of the
/// lanes whose share is left to the caller. The adds are [`sum_batch_fields`]'s, one
/// component each, in the same order: the same bits.
///
/// # Safety
/// The CPU must have `U`'s unit.
#[inline(always)]
unsafe fn sum_batch_in<U: SumUnit>(res: &PairResult, group: &[Touch], to: &mut Window) -> u32 {
    let mut beyond = 0;
    // A batch is at most LANES pairs: the blocks are counted, so that one block of eight
    // (AVX-512) is no loop at all.
    for at in (0..LANES).step_by(U::W) {
        if at >= group.len() {
            break;
        }
        let block = &group[at..group.len().min(at + U::W)];
        // SAFETY (the unit's functions): the caller's contract.
        let (own, other) = unsafe { U::rows(res, at) };
        for (m, &Touch { pair: q, sphere: k }) in block.iter().enumerate() {
            let (q, l) = (q as usize, at + m);
            to.hist[q] = lane(&res.h, l);
            unsafe { U::add(&mut to.acc[k as usize], own[m]) };
            let j = to.pj[q] as usize;
            if j < to.reach {
                unsafe { U::add(&mut to.acc[j - to.s0], other[m]) };
            } else {
                beyond |= 1 << l;
            }
        }
    }
    beyond
}

/// [`sum_batch_in`] on AVX2.
///
/// # Safety
/// The CPU must have AVX2. (Inlined into code compiled for AVX2, as [`contact_chunk`]'s
/// body is on such a CPU, its intrinsics are single instructions.)
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn sum_batch_avx2(res: &PairResult, group: &[Touch], to: &mut Window) -> u32 {
    // SAFETY: the caller's contract.
    unsafe { sum_batch_in::<Avx2>(res, group, to) }
}

/// AVX2: a sum is two 256-bit rows, `(force, torque x)` and `(torque y, z, 0, 0)`; four
/// lanes' rows come from one transpose of their results.
#[cfg(target_arch = "x86_64")]
impl SumUnit for Avx2 {
    const W: usize = 4;
    type Row = (std::arch::x86_64::__m256d, std::arch::x86_64::__m256d);
    type Rows = [Self::Row; 4];

    #[inline(always)]
    unsafe fn rows(res: &PairResult, at: usize) -> (Self::Rows, Self::Rows) {
        use std::arch::x86_64::*;
        // SAFETY: a lane array is 8 f64s, and `at + 4 <= 8`; the CPU has AVX2 (the trait's
        // contract); the transposes only move lanes.
        unsafe {
            let ld = |v: &[Real; LANES]| _mm256_loadu_pd(v.as_ptr().add(at));
            let sign = _mm256_set1_pd(-0.0);
            let zero = _mm256_setzero_pd();
            let (f, ti, tj) = (&res.force, &res.torque_i, &res.torque_j);
            let f3 = [ld(&f[0]), ld(&f[1]), ld(&f[2])];
            let own_a = lanes::transpose_4x4([f3[0], f3[1], f3[2], ld(&ti[0])]);
            let own_b = lanes::transpose_4x4([ld(&ti[1]), ld(&ti[2]), zero, zero]);
            let other_a = lanes::transpose_4x4([
                _mm256_xor_pd(f3[0], sign),
                _mm256_xor_pd(f3[1], sign),
                _mm256_xor_pd(f3[2], sign),
                ld(&tj[0]),
            ]);
            let other_b = lanes::transpose_4x4([ld(&tj[1]), ld(&tj[2]), zero, zero]);
            (
                std::array::from_fn(|m| (own_a[m], own_b[m])),
                std::array::from_fn(|m| (other_a[m], other_b[m])),
            )
        }
    }

    #[inline(always)]
    unsafe fn add(sum: &mut PairOut, row: Self::Row) {
        use std::arch::x86_64::*;
        // SAFETY: a PairOut is eight f64s on a 64-byte boundary (`repr(C, align(64))`);
        // adding the rows' zeros leaves its last two zero.
        unsafe {
            let p = (sum as *mut PairOut).cast::<f64>();
            _mm256_store_pd(p, _mm256_add_pd(_mm256_load_pd(p), row.0));
            _mm256_store_pd(p.add(4), _mm256_add_pd(_mm256_load_pd(p.add(4)), row.1));
        }
    }
}

/// [`sum_batch`] component by component.
#[inline(always)]
pub(super) fn sum_batch_fields(
    res: &PairResult,
    group: &[Touch],
    to: Window,
    mut far: impl FnMut(usize, PairOut),
) {
    for (l, &Touch { pair: q, sphere: k }) in group.iter().enumerate() {
        let (q, k) = (q as usize, k as usize);
        let force = lane(&res.force, l);
        to.hist[q] = lane(&res.h, l);
        let own = &mut to.acc[k];
        own.force += force;
        own.torque += lane(&res.torque_i, l);
        let j = to.pj[q] as usize;
        let share = PairOut::new(-force, lane(&res.torque_j, l));
        if j < to.reach {
            let other = &mut to.acc[j - to.s0];
            other.force += share.force;
            other.torque += share.torque;
        } else {
            far(j, share);
        }
    }
}

/// [`sum_batch_in`] on AVX-512.
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn sum_batch_avx512(res: &PairResult, group: &[Touch], to: &mut Window) -> u32 {
    // SAFETY: the caller's contract.
    unsafe { sum_batch_in::<Avx512>(res, group, to) }
}

/// AVX-512: a lane's sum is one 512-bit row (a [`PairOut`] is one 64-byte line); the
/// batch's eight rows come from one 8 x 8 transpose of its results.
#[cfg(target_arch = "x86_64")]
impl SumUnit for Avx512 {
    const W: usize = LANES;
    type Row = std::arch::x86_64::__m512d;
    type Rows = [Self::Row; LANES];

    #[inline(always)]
    unsafe fn rows(res: &PairResult, _at: usize) -> (Self::Rows, Self::Rows) {
        use std::arch::x86_64::*;
        // SAFETY: a lane array is 8 f64s; the CPU has AVX-512F (the trait's contract).
        unsafe {
            let ld = |v: &[Real; LANES]| _mm512_loadu_pd(v.as_ptr());
            let neg = |v: __m512d| {
                _mm512_castsi512_pd(_mm512_xor_si512(
                    _mm512_castpd_si512(v),
                    _mm512_set1_epi64(i64::MIN),
                ))
            };
            let zero = _mm512_setzero_pd();
            let f = [ld(&res.force[0]), ld(&res.force[1]), ld(&res.force[2])];
            let (ti, tj) = (&res.torque_i, &res.torque_j);
            // Row l: the lane's (force, torque, 0, 0), a PairOut's layout.
            let own = lanes::transpose_8x8([
                f[0],
                f[1],
                f[2],
                ld(&ti[0]),
                ld(&ti[1]),
                ld(&ti[2]),
                zero,
                zero,
            ]);
            let other = lanes::transpose_8x8([
                neg(f[0]),
                neg(f[1]),
                neg(f[2]),
                ld(&tj[0]),
                ld(&tj[1]),
                ld(&tj[2]),
                zero,
                zero,
            ]);
            (own, other)
        }
    }

    #[inline(always)]
    unsafe fn add(sum: &mut PairOut, row: Self::Row) {
        use std::arch::x86_64::*;
        // SAFETY: a PairOut is eight f64s on a 64-byte boundary (`repr(C, align(64))`);
        // adding the rows' zeros leaves its last two zero.
        unsafe {
            let p = (sum as *mut PairOut).cast::<f64>();
            _mm512_store_pd(p, _mm512_add_pd(_mm512_load_pd(p), row));
        }
    }
}
