//! Plain spheres (one sphere a body, isotropic, moved with the pass) finished in lanes.
//!
//! The arithmetic is written once, over a lane type ([`Lanes`]): the sums gathered, gravity
//! and damping ([`plain_forces`]), the second half kick, the next step's first half kick and
//! drift, and the blow-up tests ([`plain_kick_drift`], [`plain_flags`]). A lane type is one
//! f64 ([`kick_drift_plain`], the loop of [`finish_group_in`]), eight in an AVX-512 register
//! ([`finish_plain8_avx512`]) or four in an AVX2 one ([`finish_plain4_avx2`]); each lane does
//! the scalar operations in the scalar order, with no fused multiply-add, so every width
//! gives the same bits. What else differs between the units is how a block's records move
//! between memory and lanes ([`PlainUnit`]): a sum ([`PairOut`]) and a [`Kin`] record are
//! rows of eight f64, a [`Geo`] record a row of four, transposed in registers; a block's
//! angular momenta are `3 W` consecutive f64s, moved on AVX-512 by permutes
//! ([`vectors_to_lanes`]), which made the spheres-20k step about 4 % faster than gathers
//! with a stride of 3 (in one process, switched every 50 steps).
//!
//! Why not plain arrays of lanes, as the contact law ([`super::kernel`]) is written: given
//! the transposed rows as arrays, the compiler split them into single lanes and rebuilt
//! vectors from them, with the lanes spilled to the stack between (AVX-512: 1346
//! instructions, 280 of them stack accesses, against 749 and 43 with the lane type, and 890
//! and 76 for the hand-written AVX-512 function this replaced).

use super::*;

/// What the kicks and drift of a block of plain spheres make, by lane.
#[derive(Clone, Copy)]
pub(super) struct PlainMoved<V> {
    /// The next step's [`Kin`] records' slots: velocity, angular velocity, inverse mass and
    /// material (the last two as read).
    pub(super) kin: [V; 8],
    /// The next step's [`Geo`] records' slots: centre and radius (as read).
    pub(super) geo: [V; 4],
    /// Angular momentum.
    pub(super) l: [V; 3],
    /// The drift's step.
    pub(super) step: [V; 3],
    /// The step's squared length.
    pub(super) d2: V,
    /// Whether some lane may have a non-finite velocity, centre or angular momentum, or a
    /// step past the limit (then [`raise`] looks at each).
    pub(super) raised: bool,
}

/// Force and torque of a block of plain spheres from their sums' slots `sum` (force,
/// torque, two zeros: a [`PairOut`]), velocities (`kin[0..3]`), angular momenta `l` and
/// masses: `0 + sum + gravity m (- v (visc m))` and `0 + sum (- l visc)`, as
/// [`finish_group_in`] forms them for any body.
#[inline(always)]
pub(super) fn plain_forces<V: Lanes>(
    sum: &[V; 8],
    kin: &[V; 8],
    l: &[V; 3],
    mass: V,
    moves: &Moves,
) -> ([V; 3], [V; 3]) {
    let g = [moves.gravity.x, moves.gravity.y, moves.gravity.z];
    let (zero, visc) = (V::splat(0.0), moves.visc);
    let mut f: [V; 3] = std::array::from_fn(|e| zero.add(sum[e]).add(V::splat(g[e]).mul(mass)));
    let mut t: [V; 3] = std::array::from_fn(|e| zero.add(sum[3 + e]));
    if visc > 0.0 {
        let vm = V::splat(visc).mul(mass);
        for e in 0..3 {
            f[e] = f[e].sub(kin[e].mul(vm));
            t[e] = t[e].sub(l[e].mul(V::splat(visc)));
        }
    }
    (f, t)
}

/// The second half kick of a block of plain spheres under force `f` and torque `t`, then
/// the next step's first half kick and drift, from their records' slots `kin` and `geo`,
/// angular momenta `l0` and inverse moments of inertia (isotropic: one stands for all
/// three), with half a step and a step `(half, dt)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn plain_kick_drift<V: Lanes>(
    f: &[V; 3],
    t: &[V; 3],
    kin: &[V; 8],
    geo: &[V; 4],
    l0: &[V; 3],
    inv_inertia: V,
    (half, dt): (Real, Real),
    limit: Real,
) -> PlainMoved<V> {
    let (half, dt) = (V::splat(half), V::splat(dt));
    // The inverse mass from the record, which the pass has just read: its sphere's copy of
    // the body's, the same value (both are `1 / mass` of its template), so the same bits
    // (one array fewer to stream through).
    let hm = half.mul(kin[6]);
    // The second half kick, then the next step's first (its angular velocity is the
    // drift's: the second kick's is overwritten at once).
    let v: [V; 3] = std::array::from_fn(|e| kin[e].add(f[e].mul(hm)).add(f[e].mul(hm)));
    let step: [V; 3] = std::array::from_fn(|e| v[e].mul(dt));
    let x: [V; 3] = std::array::from_fn(|e| geo[e].add(step[e]));
    let l: [V; 3] = std::array::from_fn(|e| l0[e].add(t[e].mul(half)).add(t[e].mul(half)));
    let w: [V; 3] = std::array::from_fn(|e| l[e].mul(inv_inertia));
    let d2 = step[0]
        .mul(step[0])
        .add(step[1].mul(step[1]))
        .add(step[2].mul(step[2]));
    // [`raise`]'s tests: x 0 is 0 for a finite x, NaN otherwise.
    let zero = V::splat(0.0);
    let zeros = |a: &[V; 3]| a[0].mul(zero).add(a[1].mul(zero)).add(a[2].mul(zero));
    let bad = zeros(&v).add(zeros(&x)).add(zeros(&l));
    PlainMoved {
        kin: [v[0], v[1], v[2], w[0], w[1], w[2], kin[6], kin[7]],
        geo: [x[0], x[1], x[2], geo[3]],
        l,
        step,
        d2,
        raised: V::raised(bad, d2, limit * limit),
    }
}

/// The drift's flags of a block of plain spheres, bodies `i..`, as `moved` left them: the
/// largest step, and (if a lane may have raised one) [`raise`]'s, lane by lane.
#[inline(always)]
pub(super) fn plain_flags<V: Lanes>(
    flag: &mut BodyFlag,
    i: usize,
    moved: &PlainMoved<V>,
    limit: Real,
) {
    if !moved.raised {
        // Every lane finite: the largest step is the lanes' largest, in any order.
        flag.max_step2 = flag.max_step2.max(moved.d2.max_lane());
        return;
    }
    let at = |a: &[V], n: usize| Vector::new(a[0].lane(n), a[1].lane(n), a[2].lane(n));
    for n in 0..V::W {
        let step = at(&moved.step, n);
        flag.max_step2 = flag.max_step2.max(step.norm_squared());
        let (v, x, l) = (at(&moved.kin, n), at(&moved.geo, n), at(&moved.l, n));
        raise(flag, i + n, &v, &x, &l, step, limit);
    }
}

/// [`finish_group`]'s second half kick, then [`kick_drift_body`], of body `k` of `m`, a plain
/// sphere (one sphere, isotropic: no orientation), whose sums are `f` and `t`, sphere `g`:
/// [`plain_kick_drift`] one lane wide, on values held in registers and stored once (stores
/// read back at once, or records built on the stack and copied, stall the loads that follow
/// them).
///
/// Its position and velocity come from its records of this step, which the contact pass
/// has just read (its centre is its body's: the arm is zero), and go only to the records
/// of the next step: the world's copies (`bodies.position`, `velocity`,
/// `angular_velocity`, `spheres.position`) are left behind until
/// [`Pipeline::sync_world`] writes them, which halves the arrays the step streams through
/// for a plain sphere.
#[inline(always)]
pub(super) fn kick_drift_plain(
    inp: &BodyInputs,
    m: &mut BodiesMut,
    k: usize,
    g: usize,
    f: Vector,
    t: Vector,
    flag: &mut BodyFlag,
) {
    let i = m.body0 + k;
    let (cg, ck) = (*inp.geo[g].get(), *inp.kin[g].get());
    debug_assert_eq!(ck.inv_m.to_bits(), inp.inv_mass[i].to_bits());
    let [vx, vy, vz] = ck.v.into();
    let [wx, wy, wz] = ck.w.into();
    // (The material's slot is not read.)
    let kin = [vx, vy, vz, wx, wy, wz, ck.inv_m, 0.0];
    let geo = [cg.x.x, cg.x.y, cg.x.z, cg.r];
    let moved = plain_kick_drift(
        &f.into(),
        &t.into(),
        &kin,
        &geo,
        &m.l[k].into(),
        inp.inv_inertia[i].x,
        (inp.half, inp.dt),
        inp.limit,
    );
    let vector = |a: &[Real]| Vector::new(a[0], a[1], a[2]);
    // Its displacement since the list build is bounded by the steps, not measured (see
    // [`Pipeline::displacement_bound`]). Its step is the body's (to rounding, which the
    // near lists' spare margin covers).
    m.l[k] = moved.l.into();
    // SAFETY: its own record, read above; this thread alone writes it, after every read
    // of it in the pass (see [`Pipeline::forces`]).
    unsafe {
        inp.geo[g].put(Geo {
            x: vector(&moved.geo),
            r: cg.r,
        });
        inp.kin[g].put(ck.moved(vector(&moved.kin), vector(&moved.kin[3..])));
    }
    plain_flags(flag, i, &moved, inp.limit);
}

/// How a vector unit moves the records of a block of [`Lanes::W`] plain spheres between
/// memory and its lanes (`out[c]` lane `l` is slot `c` of row `l`; rows are consecutive).
///
/// # Safety
/// Each function needs the CPU to have the unit, and its pointer to be valid for the reads
/// or writes it does: `W` rows of eight f64 on a 64-byte boundary ([`PairOut`], [`Kin`]), of
/// four on a 32-byte one ([`Geo`]), `3 W` f64s for the vectors.
pub(super) trait PlainUnit {
    type V: Lanes;
    /// Whether to ask for the body arrays two blocks on (they stream from memory: on
    /// AVX-512 the first load, waited on, took a seventh of the block's time).
    const PREFETCH: bool;
    /// Rows of eight f64 from `p` on, by slot.
    unsafe fn rows8(p: *const f64) -> [Self::V; 8];
    /// Rows of four f64 from `p` on, by slot.
    unsafe fn rows4(p: *const f64) -> [Self::V; 4];
    /// Consecutive three-component vectors at `p`, by component.
    unsafe fn vectors(p: *const f64) -> [Self::V; 3];
    /// The inverse of [`PlainUnit::rows8`].
    unsafe fn put_rows8(p: *mut f64, v: &[Self::V; 8]);
    /// The inverse of [`PlainUnit::rows4`].
    unsafe fn put_rows4(p: *mut f64, v: &[Self::V; 4]);
    /// The inverse of [`PlainUnit::vectors`].
    unsafe fn put_vectors(p: *mut f64, v: &[Self::V; 3]);
    /// Lanes of `p[0..W]`.
    unsafe fn load(p: *const f64) -> Self::V;
}

/// [`finish_group`] for bodies `k..k + W` of `m`, plain spheres moved with the pass, in the
/// `W` lanes of unit `U`: their sums (own window, then the lower windows that reach them),
/// [`plain_forces`], [`plain_kick_drift`] and [`plain_flags`], with the same operations in
/// the same order per lane as the loop, so the same bits. Returns false, having changed
/// nothing, for a block the loop must take: one across a chunk's border, one that a lower
/// window reaches in part, or one with far shares (`far` is the first far share not
/// below the block's first sphere).
///
/// # Safety
/// The CPU must have `U`'s unit, and bodies `k..k + W` must be plain spheres of `m` (one
/// sphere each, the group's spheres `k..k + W`), moved with the pass.
#[inline(always)]
pub(super) unsafe fn finish_plain<U: PlainUnit>(
    inp: &BodyInputs,
    m: &mut BodiesMut,
    k: usize,
    sums: &Sums,
    far: usize,
    flag: &mut BodyFlag,
) -> bool {
    let w = U::V::W;
    let s = m.sphere0 + k;
    let c = s / SPHERE_CHUNK;
    if !block_in_lanes(s, w, sums, far) {
        return false;
    }
    let lowest = sums.lowest[c - sums.base];
    let i = m.body0 + k;
    debug_assert!((0..w)
        .all(|l| inp.first[i + l] as usize == s + l && inp.count[i + l] == 1 && inp.iso[i + l]));
    // SAFETY (every move of this function): the CPU has the unit (the caller's contract);
    // the slices are the group's (the indexing checks them); a window holds all of the
    // block or none of it (checked above); the records are this thread's alone to write,
    // after every read of them in the pass (see [`Pipeline::forces`]).
    let mut sum = unsafe { sum_rows::<U>(sums.shares[c - sums.base], s - c * SPHERE_CHUNK) };
    for d in lowest..c {
        let (sh, at) = (sums.shares[d - sums.base], s - d * SPHERE_CHUNK);
        if at < sh.len() {
            let o = unsafe { sum_rows::<U>(sh, at) };
            for (a, b) in sum.iter_mut().zip(o).take(6) {
                *a = a.add(b);
            }
        }
    }
    if U::PREFETCH {
        let on = (k + 2 * w).min(m.l.len() - 1);
        let ion = (i + 2 * w).min(inp.mass.len() - 1);
        for e in 0..3 {
            prefetch(&m.l[(on + 3 * e).min(m.l.len() - 1)]);
            prefetch(&inp.inv_inertia[(ion + 3 * e).min(inp.inv_inertia.len() - 1)]);
        }
        prefetch(&inp.mass[ion]);
    }
    let mass = unsafe { U::load(inp.mass[i..i + w].as_ptr()) };
    let l0 = unsafe { U::vectors(m.l[k..k + w].as_ptr().cast()) };
    let [inv_inertia, _, _] = unsafe { U::vectors(inp.inv_inertia[i..i + w].as_ptr().cast()) };
    let (kin_at, geo_at) = (inp.kin[s..s + w].as_ptr(), inp.geo[s..s + w].as_ptr());
    let kin = unsafe { U::rows8(kin_at.cast()) };
    let geo = unsafe { U::rows4(geo_at.cast()) };
    let (f, t) = plain_forces(&sum, &kin, &l0, mass, &inp.moves);
    let moved = plain_kick_drift(
        &f,
        &t,
        &kin,
        &geo,
        &l0,
        inv_inertia,
        (inp.half, inp.dt),
        inp.limit,
    );
    unsafe {
        U::put_vectors(m.l[k..k + w].as_mut_ptr().cast(), &moved.l);
        // A Record is its value's cell: writable through a shared reference.
        U::put_rows4(geo_at.cast::<f64>().cast_mut(), &moved.geo);
        U::put_rows8(kin_at.cast::<f64>().cast_mut(), &moved.kin);
    }
    plain_flags(flag, i, &moved, inp.limit);
    true
}

/// The sums `w[at..at + W]`, by slot.
///
/// # Safety
/// The CPU must have `U`'s unit. (A function, not a closure, so that it is inlined into
/// the code compiled for the unit, and its moves' intrinsics with it.)
#[inline(always)]
unsafe fn sum_rows<U: PlainUnit>(w: &[PairOut], at: usize) -> [U::V; 8] {
    let w = &w[at..at + U::V::W];
    // SAFETY: the caller's contract; a PairOut is eight f64s on a 64-byte boundary.
    unsafe { U::rows8(w.as_ptr().cast()) }
}

/// [`finish_plain`] eight lanes wide, compiled for AVX-512.
///
/// # Safety
/// As [`finish_plain`]'s, with AVX-512F the unit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn finish_plain8_avx512(
    inp: &BodyInputs,
    m: &mut BodiesMut,
    k: usize,
    sums: &Sums,
    far: usize,
    flag: &mut BodyFlag,
) -> bool {
    // SAFETY: the caller's contract.
    unsafe { finish_plain::<Avx512>(inp, m, k, sums, far, flag) }
}

/// [`finish_plain`] four lanes wide, compiled for AVX2.
///
/// # Safety
/// As [`finish_plain`]'s, with AVX2 the unit.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn finish_plain4_avx2(
    inp: &BodyInputs,
    m: &mut BodiesMut,
    k: usize,
    sums: &Sums,
    far: usize,
    flag: &mut BodyFlag,
) -> bool {
    // SAFETY: the caller's contract.
    unsafe { finish_plain::<Avx2>(inp, m, k, sums, far, flag) }
}

#[cfg(target_arch = "x86_64")]
impl PlainUnit for Avx512 {
    type V = std::arch::x86_64::__m512d;
    const PREFETCH: bool = true;

    #[inline(always)]
    unsafe fn rows8(p: *const f64) -> [Self::V; 8] {
        use std::arch::x86_64::*;
        // SAFETY: the trait's contract.
        unsafe { lanes::transpose_8x8(std::array::from_fn(|l| _mm512_load_pd(p.add(8 * l)))) }
    }

    #[inline(always)]
    unsafe fn rows4(p: *const f64) -> [Self::V; 4] {
        use std::arch::x86_64::*;
        // SAFETY: the trait's contract. (Slots 4-7 of the transpose are undefined, unused.)
        let t = unsafe {
            lanes::transpose_8x8(std::array::from_fn(|l| {
                _mm512_castpd256_pd512(_mm256_loadu_pd(p.add(4 * l)))
            }))
        };
        [t[0], t[1], t[2], t[3]]
    }

    #[inline(always)]
    unsafe fn vectors(p: *const f64) -> [Self::V; 3] {
        // SAFETY: the trait's contract.
        unsafe { vectors_to_lanes(p) }
    }

    #[inline(always)]
    unsafe fn put_rows8(p: *mut f64, v: &[Self::V; 8]) {
        use std::arch::x86_64::*;
        // SAFETY: the trait's contract.
        unsafe {
            for (l, r) in lanes::transpose_8x8(*v).into_iter().enumerate() {
                _mm512_store_pd(p.add(8 * l), r);
            }
        }
    }

    #[inline(always)]
    unsafe fn put_rows4(p: *mut f64, v: &[Self::V; 4]) {
        use std::arch::x86_64::*;
        // SAFETY: the trait's contract.
        unsafe {
            let zero = _mm512_setzero_pd();
            let [a, b, c, d] = *v;
            let r = lanes::transpose_8x8([a, b, c, d, zero, zero, zero, zero]);
            for (l, r) in r.into_iter().enumerate() {
                _mm256_storeu_pd(p.add(4 * l), _mm512_castpd512_pd256(r));
            }
        }
    }

    #[inline(always)]
    unsafe fn put_vectors(p: *mut f64, v: &[Self::V; 3]) {
        // SAFETY: the trait's contract.
        unsafe { lanes_to_vectors(p, *v) }
    }

    #[inline(always)]
    unsafe fn load(p: *const f64) -> Self::V {
        // SAFETY: the trait's contract.
        unsafe { std::arch::x86_64::_mm512_loadu_pd(p) }
    }
}

#[cfg(target_arch = "x86_64")]
impl PlainUnit for Avx2 {
    type V = std::arch::x86_64::__m256d;
    const PREFETCH: bool = false;

    #[inline(always)]
    unsafe fn rows8(p: *const f64) -> [Self::V; 8] {
        use std::arch::x86_64::*;
        // SAFETY: the trait's contract.
        unsafe {
            let a = lanes::transpose_4x4(std::array::from_fn(|l| _mm256_load_pd(p.add(8 * l))));
            let b = lanes::transpose_4x4(std::array::from_fn(|l| _mm256_load_pd(p.add(8 * l + 4))));
            [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]]
        }
    }

    #[inline(always)]
    unsafe fn rows4(p: *const f64) -> [Self::V; 4] {
        use std::arch::x86_64::*;
        // SAFETY: the trait's contract.
        unsafe { lanes::transpose_4x4(std::array::from_fn(|l| _mm256_load_pd(p.add(4 * l)))) }
    }

    #[inline(always)]
    unsafe fn vectors(p: *const f64) -> [Self::V; 3] {
        use std::arch::x86_64::*;
        // SAFETY: the trait's contract.
        std::array::from_fn(|e| unsafe {
            _mm256_setr_pd(*p.add(e), *p.add(3 + e), *p.add(6 + e), *p.add(9 + e))
        })
    }

    #[inline(always)]
    unsafe fn put_rows8(p: *mut f64, v: &[Self::V; 8]) {
        use std::arch::x86_64::*;
        // SAFETY: the trait's contract.
        unsafe {
            let a = lanes::transpose_4x4([v[0], v[1], v[2], v[3]]);
            let b = lanes::transpose_4x4([v[4], v[5], v[6], v[7]]);
            for l in 0..4 {
                _mm256_store_pd(p.add(8 * l), a[l]);
                _mm256_store_pd(p.add(8 * l + 4), b[l]);
            }
        }
    }

    #[inline(always)]
    unsafe fn put_rows4(p: *mut f64, v: &[Self::V; 4]) {
        use std::arch::x86_64::*;
        // SAFETY: the trait's contract.
        unsafe {
            for (l, r) in lanes::transpose_4x4(*v).into_iter().enumerate() {
                _mm256_store_pd(p.add(4 * l), r);
            }
        }
    }

    #[inline(always)]
    unsafe fn put_vectors(p: *mut f64, v: &[Self::V; 3]) {
        for (e, v) in v.iter().enumerate() {
            for l in 0..4 {
                // SAFETY: the trait's contract.
                unsafe { *p.add(3 * l + e) = v.lane(l) };
            }
        }
    }

    #[inline(always)]
    unsafe fn load(p: *const f64) -> Self::V {
        // SAFETY: the trait's contract.
        unsafe { std::arch::x86_64::_mm256_loadu_pd(p) }
    }
}

/// Eight consecutive three-component vectors at `p` (24 f64s), by component: lane `l` of
/// `out[e]` is component `e` of vector `l`.
///
/// # Safety
/// The CPU must have AVX-512F, and `p` must point to 24 readable f64s.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
pub(super) unsafe fn vectors_to_lanes(p: *const f64) -> [std::arch::x86_64::__m512d; 3] {
    use std::arch::x86_64::*;
    // m0 = x0 y0 z0 x1 y1 z1 x2 y2, m1 = z2 x3 y3 z3 x4 y4 z4 x5, m2 = y5 z5 x6 y6 z6 x7 y7 z7.
    // SAFETY: the caller's contract.
    let (m0, m1, m2) = unsafe {
        (
            _mm512_loadu_pd(p),
            _mm512_loadu_pd(p.add(8)),
            _mm512_loadu_pd(p.add(16)),
        )
    };
    // The first pick fills lanes 0-4 or 0-5 from m0 and m1, the second the rest from m2.
    let x = pick(
        pick(m0, [0, 3, 6, 9, 12, 15, 0, 0], m1),
        [0, 1, 2, 3, 4, 5, 10, 13],
        m2,
    );
    let y = pick(
        pick(m0, [1, 4, 7, 10, 13, 0, 0, 0], m1),
        [0, 1, 2, 3, 4, 8, 11, 14],
        m2,
    );
    let z = pick(
        pick(m0, [2, 5, 8, 11, 14, 0, 0, 0], m1),
        [0, 1, 2, 3, 4, 9, 12, 15],
        m2,
    );
    [x, y, z]
}

/// The inverse of [`vectors_to_lanes`]: stores lanes `v[0]`, `v[1]`, `v[2]` (components x,
/// y, z of eight vectors) at `p` as eight consecutive three-component vectors.
///
/// # Safety
/// The CPU must have AVX-512F, and `p` must point to 24 writable f64s.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
pub(super) unsafe fn lanes_to_vectors(p: *mut f64, v: [std::arch::x86_64::__m512d; 3]) {
    use std::arch::x86_64::*;
    let [x, y, z] = v;
    // x and y first (index 8 + l is y_l), then z (8 + l is z_l) into the slots left.
    let m0 = pick(
        pick(x, [0, 8, 0, 1, 9, 0, 2, 10], y),
        [0, 1, 8, 3, 4, 9, 6, 7],
        z,
    );
    let m1 = pick(
        pick(x, [0, 3, 11, 0, 4, 12, 0, 5], y),
        [10, 1, 2, 11, 4, 5, 12, 7],
        z,
    );
    let m2 = pick(
        pick(x, [13, 0, 6, 14, 0, 7, 15, 0], y),
        [0, 13, 2, 3, 14, 5, 6, 15],
        z,
    );
    // SAFETY: the caller's contract.
    unsafe {
        _mm512_storeu_pd(p, m0);
        _mm512_storeu_pd(p.add(8), m1);
        _mm512_storeu_pd(p.add(16), m2);
    }
}

/// Lane `l` of the result is lane `idx[l]` of `a` (for 0-7) or lane `idx[l] - 8` of `b`
/// (for 8-15).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
pub(super) fn pick(
    a: std::arch::x86_64::__m512d,
    idx: [i64; 8],
    b: std::arch::x86_64::__m512d,
) -> std::arch::x86_64::__m512d {
    use std::arch::x86_64::*;
    let [i0, i1, i2, i3, i4, i5, i6, i7] = idx;
    _mm512_permutex2var_pd(a, _mm512_setr_epi64(i0, i1, i2, i3, i4, i5, i6, i7), b)
}
