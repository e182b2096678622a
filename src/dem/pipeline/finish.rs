//! Finishing a group of bodies once the contact pass has summed everything that acts on
//! them: their spheres' shares gathered in a fixed order, gravity and damping, the second
//! half kick and (within a run) the next step's drift, written while in cache. Plain
//! spheres go eight (AVX-512) or four (AVX2) at a time, with the same bits as one by one;
//! the flags the drift raises are merged and checked here ([`DriftFlags`]).

use super::*;

/// Where a body finds its spheres' sums: the chunks' windows from chunk `base` on, the
/// lowest chunk whose window reaches each chunk (from `base` on too), and the far shares sorted by sphere (stably: for each
/// sphere in chunk order, then in the order of evaluation); they may hold other spheres'.
pub(super) struct Sums<'a> {
    pub(super) shares: &'a [&'a [PairOut]],
    pub(super) base: usize,
    pub(super) lowest: &'a [usize],
    pub(super) far: &'a [(u32, PairOut)],
}

/// Sums the spheres of each body of `m`, adds gravity and viscous damping, stores the
/// force and torque, then (as `inp.moves` says) kicks and drifts it.
pub(super) fn finish_group(inp: &BodyInputs, m: &mut BodiesMut, sums: &Sums) -> BodyFlag {
    #[cfg(target_arch = "x86_64")]
    {
        if !has_avx512() && has_avx2() {
            // SAFETY: the CPU has AVX2.
            return unsafe { finish_group_avx2(inp, m, sums) };
        }
    }
    finish_group_in(inp, m, sums)
}

/// [`finish_group`] compiled for AVX2 (its loops over bodies vectorise wider; with no
/// fused multiply-add, which Rust never forms, the same operations: the same bits).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn finish_group_avx2(
    inp: &BodyInputs,
    m: &mut BodiesMut,
    sums: &Sums,
) -> BodyFlag {
    finish_group_in(inp, m, sums)
}

/// [`finish_group`]'s body, for each instruction set it is compiled for.
#[inline(always)]
pub(super) fn finish_group_in(inp: &BodyInputs, m: &mut BodiesMut, sums: &Sums) -> BodyFlag {
    let mut flag = BodyFlag::default();
    let Moves {
        gravity,
        visc,
        kick,
        drift,
    } = inp.moves;
    let half = inp.half;
    let sphere0 = m.sphere0 as u32;
    let mut far = sums.far.partition_point(|&(j, _)| j < sphere0);
    // A group of plain spheres only (one sphere per body: each body is a plain sphere),
    // moved with the pass, goes eight bodies at a time on a CPU with AVX-512 (see
    // [`finish_plain8_avx512`]), four on one with AVX2 ([`finish_plain4_avx2`]), but for
    // the blocks they leave to the loop below.
    let plain = inp.lanes > 0 && kick && drift && m.px.len() == m.x.len();
    let plain8 = plain && inp.lanes == LANES && has_avx512();
    let plain4 = plain && !plain8 && has_avx2();
    let mut k = 0;
    while k < m.x.len() {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: the CPU has AVX-512F (`plain8`), and bodies `k..k + 8` are plain
            // spheres of the group, moved with the pass.
            if plain8
                && k + LANES <= m.x.len()
                && unsafe { finish_plain8_avx512(inp, m, k, sums, far, &mut flag) }
            {
                k += LANES;
                continue;
            }
            // SAFETY: the CPU has AVX2 (`plain4`), and bodies `k..k + 4` are plain spheres
            // of the group, moved with the pass.
            if plain4
                && k + 4 <= m.x.len()
                && unsafe { finish_plain4_avx2(inp, m, k, sums, far, &mut flag) }
            {
                k += 4;
                continue;
            }
        }
        let i = m.body0 + k;
        let s0 = inp.first[i] as usize;
        let single = inp.count[i] == 1;
        let mut fb = Vector::zeros();
        let mut tb = Vector::zeros();
        for sidx in s0..s0 + inp.count[i] as usize {
            // The sphere's own chunk, then the lower chunks that reach it, in chunk order.
            let c = sidx / SPHERE_CHUNK;
            let PairOut {
                force: mut fs,
                torque: mut ts,
                ..
            } = sums.shares[c - sums.base][sidx - c * SPHERE_CHUNK];
            for d in sums.lowest[c - sums.base]..c {
                if let Some(o) = sums.shares[d - sums.base].get(sidx - d * SPHERE_CHUNK) {
                    fs += o.force;
                    ts += o.torque;
                }
            }
            while far < sums.far.len() && (sums.far[far].0 as usize) <= sidx {
                if sums.far[far].0 as usize == sidx {
                    fs += sums.far[far].1.force;
                    ts += sums.far[far].1.torque;
                }
                far += 1;
            }
            fb += fs;
            if single {
                // Its arm is zero: the cross product would add zeros (the same bits, but
                // one more array to stream through).
                tb += ts;
            } else {
                tb += ts + m.pa[sidx - m.sphere0].cross(&fs);
            }
        }
        // A plain sphere moved with the pass has its velocity in its record (see
        // [`kick_drift_plain`]).
        let fused_plain = kick && drift && inp.iso[i] && inp.count[i] == 1;
        fb += gravity * inp.mass[i];
        if visc > 0.0 {
            let v = if fused_plain {
                inp.kin[s0].get().v
            } else {
                m.v[k]
            };
            fb -= v * (visc * inp.mass[i]);
            tb -= m.l[k] * visc;
        }
        if fused_plain {
            // Its force and torque go straight into its kicks; the world's are written by
            // the step that ends the run (one without a drift), so they are not stored
            // here (stores to lines not in cache).
            kick_drift_plain(inp, m, k, s0, fb, tb, &mut flag);
            k += 1;
            continue;
        }
        m.f[k] = fb;
        m.t[k] = tb;
        if kick {
            m.v[k] += fb * (half * inp.inv_mass[i]);
            m.l[k] += tb * half;
            if drift {
                // Moved below (its angular velocity is the drift's).
                k += 1;
                continue;
            }
            // Full-step angular velocity from the full-step angular momentum.
            m.w[k] = if inp.iso[i] {
                m.l[k] * inp.inv_inertia[i].x
            } else {
                m.q[k] * (m.q[k].inverse() * m.l[k]).component_mul(&inp.inv_inertia[i])
            };
        }
        k += 1;
    }
    if kick && drift {
        // The other bodies' drift, in two passes: their free rotations (each a chain of
        // dependent operations) one after another, so that the CPU runs several side by
        // side, then their spheres.
        let body0 = m.body0;
        let plain = |k: usize| inp.iso[body0 + k] && inp.count[body0 + k] == 1;
        let mut max_step: Real = 0.0;
        for k in 0..m.x.len() {
            if !plain(k) {
                max_step = max_step.max(kick_move_body(inp, m, k));
            }
        }
        flag.max_step2 = flag.max_step2.max(max_step * max_step);
        for k in 0..m.x.len() {
            if !plain(k) {
                place_spheres(inp, m, k, &mut flag);
            }
        }
    }
    flag
}

/// Whether the CPU has AVX2 (and this is an x86_64 build).
#[inline(always)]
pub(super) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the CPU has AVX-512F (and this is an x86_64 build).
#[inline(always)]
pub(super) fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the block of spheres `s..s + width` can be finished in lanes: it lies in one
/// chunk, has no far shares (`far` is the first far share not below `s`), and each lower
/// window that reaches the chunk holds either all of the block or none of it.
#[inline(always)]
pub(super) fn block_in_lanes(s: usize, width: usize, sums: &Sums, far: usize) -> bool {
    let c = s / SPHERE_CHUNK;
    if (s + width - 1) / SPHERE_CHUNK != c
        || sums
            .far
            .get(far)
            .is_some_and(|&(j, _)| (j as usize) < s + width)
    {
        return false;
    }
    (sums.lowest[c - sums.base]..c).all(|d| {
        let (len, at) = (sums.shares[d - sums.base].len(), s - d * SPHERE_CHUNK);
        !(at < len && at + width > len)
    })
}

/// [`finish_group`] for bodies `k..k + 8` of `m`, plain spheres moved with the pass, as
/// eight lanes: their sums (own window, then the lower windows that reach them), gravity
/// and damping, and [`kick_drift_plain`]'s kicks and drift, with the same operations in
/// the same order per lane as the loop, so the same bits. Returns false, having changed
/// nothing, for a block the loop must take: one across a chunk's border, one that a lower
/// window reaches in part, or one with far shares (`far` is the first far share not
/// below the block's first sphere).
///
/// # Safety
/// The CPU must have AVX-512F, and bodies `k..k + 8` must be plain spheres of `m` (one
/// sphere each, the group's spheres `k..k + 8`), moved with the pass.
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
    use std::arch::x86_64::*;
    let s = m.sphere0 + k;
    let c = s / SPHERE_CHUNK;
    if !block_in_lanes(s, LANES, sums, far) {
        return false;
    }
    let lowest = sums.lowest[c - sums.base];
    let i = m.body0 + k;
    debug_assert!((0..LANES)
        .all(|l| inp.first[i + l] as usize == s + l && inp.count[i + l] == 1 && inp.iso[i + l]));
    // Lane l of each: the sums of sphere s + l, by component (force, torque, 0, 0).
    // SAFETY: a PairOut is eight f64s on a 64-byte boundary, and the eight are in the
    // window (checked above, or by the indexing).
    let rows = |w: &[PairOut], at: usize| -> [__m512d; 8] {
        let w = &w[at..at + LANES];
        lanes::transpose_8x8(std::array::from_fn(|l| unsafe {
            _mm512_load_pd((&w[l] as *const PairOut).cast())
        }))
    };
    let mut sum = rows(sums.shares[c - sums.base], s - c * SPHERE_CHUNK);
    for d in lowest..c {
        let (w, at) = (sums.shares[d - sums.base], s - d * SPHERE_CHUNK);
        if at < w.len() {
            let o = rows(w, at);
            for (a, b) in sum.iter_mut().zip(o).take(6) {
                *a = _mm512_add_pd(*a, b);
            }
        }
    }
    let zero = _mm512_setzero_pd();
    let splat = _mm512_set1_pd;
    // SAFETY (all loads below): bodies and spheres i..i + 8 (s..s + 8) are the group's.
    let mass = unsafe { _mm512_loadu_pd(inp.mass.as_ptr().add(i)) };
    // A Vector is three f64s: eight consecutive ones are 24 f64s, loaded as three vectors
    // and sorted into components by permutes, and stored back the same way. Gathers and
    // scatters with a stride of 3 did the same: the permutes made the spheres-20k step
    // about 4 % faster (in one process, switched every 50 steps).
    let split3 = |v: &[Vector], from: usize| -> [__m512d; 3] {
        let v = &v[from..from + LANES];
        // SAFETY: eight Vectors are 24 contiguous f64s (`repr(C)` of three each).
        unsafe { vectors_to_lanes(v.as_ptr().cast()) }
    };
    // Ask for the angular momenta, inverse inertias and masses two blocks on (the body
    // arrays stream from memory: the first load, waited on, took a seventh of the time
    // here).
    let on = (k + 2 * LANES).min(m.l.len() - 1);
    let ion = (i + 2 * LANES).min(inp.mass.len() - 1);
    for e in 0..3 {
        prefetch(&m.l[(on + 3 * e).min(m.l.len() - 1)]);
        prefetch(&inp.inv_inertia[(ion + 3 * e).min(inp.inv_inertia.len() - 1)]);
    }
    prefetch(&inp.mass[ion]);
    let l0 = split3(m.l, k);
    // Isotropic: the first principal moment stands for all three.
    let [inv_inertia, _, _] = split3(inp.inv_inertia, i);
    // SAFETY: a Kin is eight f64 slots on a 64-byte boundary, a Geo four f64s.
    let kin = lanes::transpose_8x8(std::array::from_fn(|l| unsafe {
        _mm512_load_pd(inp.kin[s + l].as_ptr().cast())
    }));
    let geo: [__m512d; 8] = lanes::transpose_8x8(std::array::from_fn(|l| unsafe {
        _mm512_castpd256_pd512(_mm256_loadu_pd(inp.geo[s + l].as_ptr().cast()))
    }));
    let g = [
        inp.moves.gravity.x,
        inp.moves.gravity.y,
        inp.moves.gravity.z,
    ];
    let visc = inp.moves.visc;
    let (half, dt) = (splat(inp.half), splat(inp.dt));
    // fb = 0 + fs + gravity m (- v (visc m)); tb = 0 + ts (- l visc).
    let mut f: [__m512d; 3] = std::array::from_fn(|e| {
        _mm512_add_pd(
            _mm512_add_pd(zero, sum[e]),
            _mm512_mul_pd(splat(g[e]), mass),
        )
    });
    let mut t: [__m512d; 3] = std::array::from_fn(|e| _mm512_add_pd(zero, sum[3 + e]));
    if visc > 0.0 {
        let vm = _mm512_mul_pd(splat(visc), mass);
        for e in 0..3 {
            f[e] = _mm512_sub_pd(f[e], _mm512_mul_pd(kin[e], vm));
            t[e] = _mm512_sub_pd(t[e], _mm512_mul_pd(l0[e], splat(visc)));
        }
    }
    // The kicks and drift of [`kick_drift_plain`].
    let hm = _mm512_mul_pd(half, kin[6]);
    let mut v: [__m512d; 3] =
        std::array::from_fn(|e| _mm512_add_pd(kin[e], _mm512_mul_pd(f[e], hm)));
    let mut l: [__m512d; 3] =
        std::array::from_fn(|e| _mm512_add_pd(l0[e], _mm512_mul_pd(t[e], half)));
    for e in 0..3 {
        v[e] = _mm512_add_pd(v[e], _mm512_mul_pd(f[e], hm));
    }
    let step: [__m512d; 3] = std::array::from_fn(|e| _mm512_mul_pd(v[e], dt));
    let x: [__m512d; 3] = std::array::from_fn(|e| _mm512_add_pd(geo[e], step[e]));
    for e in 0..3 {
        l[e] = _mm512_add_pd(l[e], _mm512_mul_pd(t[e], half));
    }
    let w: [__m512d; 3] = std::array::from_fn(|e| _mm512_mul_pd(l[e], inv_inertia));
    let d2 = _mm512_add_pd(
        _mm512_add_pd(
            _mm512_mul_pd(step[0], step[0]),
            _mm512_mul_pd(step[1], step[1]),
        ),
        _mm512_mul_pd(step[2], step[2]),
    );
    // [`raise`]'s tests: x 0 is 0 for a finite x, NaN otherwise.
    let zeros = |a: &[__m512d; 3]| {
        _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(a[0], zero), _mm512_mul_pd(a[1], zero)),
            _mm512_mul_pd(a[2], zero),
        )
    };
    let bad = _mm512_add_pd(_mm512_add_pd(zeros(&v), zeros(&x)), zeros(&l));
    let limit = splat(inp.limit);
    let raised = _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(bad, zero)
        | _mm512_cmp_pd_mask::<_CMP_GT_OQ>(d2, _mm512_mul_pd(limit, limit));
    // The records and angular momenta back, one row per lane.
    let geo_rows = lanes::transpose_8x8([x[0], x[1], x[2], geo[3], zero, zero, zero, zero]);
    let kin_rows = lanes::transpose_8x8([v[0], v[1], v[2], w[0], w[1], w[2], kin[6], kin[7]]);
    let lane = |a: &[__m512d; 3], l: usize| {
        let mut out = [[0.0; LANES]; 3];
        for (o, a) in out.iter_mut().zip(a) {
            // SAFETY: eight f64s into eight.
            unsafe { _mm512_storeu_pd(o.as_mut_ptr(), *a) };
        }
        Vector::new(out[0][l], out[1][l], out[2][l])
    };
    let own_l = &mut m.l[k..k + LANES];
    // SAFETY: the eight angular momenta are 24 contiguous f64s, this group's, and this
    // thread's alone.
    unsafe { lanes_to_vectors(own_l.as_mut_ptr().cast(), l) };
    for ln in 0..LANES {
        // SAFETY: its own records, read above; this thread alone writes them, after every
        // read of them in the pass (see [`Pipeline::forces`]).
        unsafe {
            _mm256_storeu_pd(
                inp.geo[s + ln].as_ptr().cast(),
                _mm512_castpd512_pd256(geo_rows[ln]),
            );
            _mm512_store_pd(inp.kin[s + ln].as_ptr().cast(), kin_rows[ln]);
        }
    }
    if raised == 0 {
        // Every lane finite: the largest step is the lanes' largest, in any order.
        flag.max_step2 = flag.max_step2.max(_mm512_reduce_max_pd(d2));
    } else {
        for ln in 0..LANES {
            let step = lane(&step, ln);
            flag.max_step2 = flag.max_step2.max(step.norm_squared());
            raise(
                flag,
                i + ln,
                &lane(&v, ln),
                &lane(&x, ln),
                &lane(&l, ln),
                step,
                inp.limit,
            );
        }
    }
    true
}

/// [`finish_plain8_avx512`] four bodies at a time on AVX2: bodies `k..k + 4` of `m`, plain
/// spheres moved with the pass, as four lanes, with the same operations in the same order
/// per lane as the loop, so the same bits. A sum, a `Kin` line and a `Geo` record are rows
/// of 256 bits (two, two and one), transposed to lanes and back. Returns false, having
/// changed nothing, for a block the loop must take (as the AVX-512 function does).
///
/// # Safety
/// The CPU must have AVX2, and bodies `k..k + 4` must be plain spheres of `m` (one sphere
/// each, the group's spheres `k..k + 4`), moved with the pass.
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
    use std::arch::x86_64::*;
    const W: usize = 4;
    let s = m.sphere0 + k;
    let c = s / SPHERE_CHUNK;
    if !block_in_lanes(s, W, sums, far) {
        return false;
    }
    let lowest = sums.lowest[c - sums.base];
    let i = m.body0 + k;
    debug_assert!((0..W)
        .all(|l| inp.first[i + l] as usize == s + l && inp.count[i + l] == 1 && inp.iso[i + l]));
    // SAFETY (all the loads and stores of this function): the four sums are in the window
    // (checked above, or by the indexing), a PairOut is eight f64s on a 64-byte boundary,
    // a Kin eight f64 slots on one, a Geo four f64s on a 32-byte one; bodies and spheres
    // i..i + 4 (s..s + 4) are the group's, and their records this thread's alone to write,
    // after every read of them in the pass (see [`Pipeline::forces`]).
    let ld = |p: *const f64| unsafe { _mm256_loadu_pd(p) };
    let t4 = |r: [__m256d; 4]| unsafe { lanes::transpose_4x4(r) };
    // Lanes of (force, torque x) and (torque y, z, 0, 0) of spheres s..s + 4 in window `w`.
    let rows = |w: &[PairOut], at: usize| -> [__m256d; 8] {
        let w = &w[at..at + W];
        let p = |l: usize| (&w[l] as *const PairOut).cast::<f64>();
        let a = t4(std::array::from_fn(|l| ld(p(l))));
        let b = t4(std::array::from_fn(|l| ld(unsafe { p(l).add(4) })));
        [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]]
    };
    let mut sum = rows(sums.shares[c - sums.base], s - c * SPHERE_CHUNK);
    for d in lowest..c {
        let (w, at) = (sums.shares[d - sums.base], s - d * SPHERE_CHUNK);
        if at < w.len() {
            let o = rows(w, at);
            for (a, b) in sum.iter_mut().zip(o).take(6) {
                *a = _mm256_add_pd(*a, b);
            }
        }
    }
    let zero = _mm256_setzero_pd();
    let splat = _mm256_set1_pd;
    let mass = ld(inp.mass[i..i + W].as_ptr());
    // The angular momenta and (isotropic: the first stands for all three) inverse inertias,
    // component by component.
    let lv = &m.l[k..k + W];
    let l0: [__m256d; 3] =
        std::array::from_fn(|e| _mm256_setr_pd(lv[0][e], lv[1][e], lv[2][e], lv[3][e]));
    let ii = &inp.inv_inertia[i..i + W];
    let inv_inertia = _mm256_setr_pd(ii[0].x, ii[1].x, ii[2].x, ii[3].x);
    let kp = |l: usize| inp.kin[s + l].as_ptr().cast::<f64>();
    let kin_a = t4(std::array::from_fn(|l| ld(kp(l))));
    let kin_b = t4(std::array::from_fn(|l| ld(unsafe { kp(l).add(4) })));
    // v x, y, z, w x | w y, z, inverse mass, material.
    let kin = [
        kin_a[0], kin_a[1], kin_a[2], kin_a[3], kin_b[0], kin_b[1], kin_b[2], kin_b[3],
    ];
    let geo = t4(std::array::from_fn(|l| {
        ld(inp.geo[s + l].as_ptr().cast::<f64>())
    }));
    let g = [
        inp.moves.gravity.x,
        inp.moves.gravity.y,
        inp.moves.gravity.z,
    ];
    let visc = inp.moves.visc;
    let (half, dt) = (splat(inp.half), splat(inp.dt));
    // fb = 0 + fs + gravity m (- v (visc m)); tb = 0 + ts (- l visc).
    let mut f: [__m256d; 3] = std::array::from_fn(|e| {
        _mm256_add_pd(
            _mm256_add_pd(zero, sum[e]),
            _mm256_mul_pd(splat(g[e]), mass),
        )
    });
    let mut t: [__m256d; 3] = std::array::from_fn(|e| _mm256_add_pd(zero, sum[3 + e]));
    if visc > 0.0 {
        let vm = _mm256_mul_pd(splat(visc), mass);
        for e in 0..3 {
            f[e] = _mm256_sub_pd(f[e], _mm256_mul_pd(kin[e], vm));
            t[e] = _mm256_sub_pd(t[e], _mm256_mul_pd(l0[e], splat(visc)));
        }
    }
    // The kicks and drift of [`kick_drift_plain`].
    let hm = _mm256_mul_pd(half, kin[6]);
    let mut v: [__m256d; 3] =
        std::array::from_fn(|e| _mm256_add_pd(kin[e], _mm256_mul_pd(f[e], hm)));
    let mut l: [__m256d; 3] =
        std::array::from_fn(|e| _mm256_add_pd(l0[e], _mm256_mul_pd(t[e], half)));
    for e in 0..3 {
        v[e] = _mm256_add_pd(v[e], _mm256_mul_pd(f[e], hm));
    }
    let step: [__m256d; 3] = std::array::from_fn(|e| _mm256_mul_pd(v[e], dt));
    let x: [__m256d; 3] = std::array::from_fn(|e| _mm256_add_pd(geo[e], step[e]));
    for e in 0..3 {
        l[e] = _mm256_add_pd(l[e], _mm256_mul_pd(t[e], half));
    }
    let w: [__m256d; 3] = std::array::from_fn(|e| _mm256_mul_pd(l[e], inv_inertia));
    let d2 = _mm256_add_pd(
        _mm256_add_pd(
            _mm256_mul_pd(step[0], step[0]),
            _mm256_mul_pd(step[1], step[1]),
        ),
        _mm256_mul_pd(step[2], step[2]),
    );
    // [`raise`]'s tests: x 0 is 0 for a finite x, NaN otherwise.
    let zeros = |a: &[__m256d; 3]| {
        _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(a[0], zero), _mm256_mul_pd(a[1], zero)),
            _mm256_mul_pd(a[2], zero),
        )
    };
    let bad = _mm256_add_pd(_mm256_add_pd(zeros(&v), zeros(&x)), zeros(&l));
    let limit = splat(inp.limit);
    let raised = _mm256_movemask_pd(_mm256_or_pd(
        _mm256_cmp_pd::<_CMP_NEQ_UQ>(bad, zero),
        _mm256_cmp_pd::<_CMP_GT_OQ>(d2, _mm256_mul_pd(limit, limit)),
    ));
    // The records and angular momenta back, one row per lane.
    let geo_rows = t4([x[0], x[1], x[2], geo[3]]);
    let kin_a = t4([v[0], v[1], v[2], w[0]]);
    let kin_b = t4([w[1], w[2], kin[6], kin[7]]);
    let to_array = |a: __m256d| {
        let mut out = [0.0; W];
        // SAFETY: four f64s into four.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), a) };
        out
    };
    let lanes3 = |a: &[__m256d; 3]| a.map(to_array);
    let (l_lanes, d2_lanes) = (lanes3(&l), to_array(d2));
    for ln in 0..W {
        m.l[k + ln] = Vector::new(l_lanes[0][ln], l_lanes[1][ln], l_lanes[2][ln]);
        unsafe {
            _mm256_store_pd(inp.geo[s + ln].as_ptr().cast(), geo_rows[ln]);
            _mm256_store_pd(inp.kin[s + ln].as_ptr().cast(), kin_a[ln]);
            _mm256_store_pd(inp.kin[s + ln].as_ptr().cast::<f64>().add(4), kin_b[ln]);
        }
    }
    if raised == 0 {
        // Every lane finite: the largest step is the lanes' largest, in any order.
        flag.max_step2 = d2_lanes.iter().fold(flag.max_step2, |a, &b| a.max(b));
    } else {
        let (v_lanes, x_lanes, s_lanes) = (lanes3(&v), lanes3(&x), lanes3(&step));
        let at = |a: &[[Real; W]; 3], ln: usize| Vector::new(a[0][ln], a[1][ln], a[2][ln]);
        for ln in 0..W {
            let step = at(&s_lanes, ln);
            flag.max_step2 = flag.max_step2.max(step.norm_squared());
            raise(
                flag,
                i + ln,
                &at(&v_lanes, ln),
                &at(&x_lanes, ln),
                &at(&l_lanes, ln),
                step,
                inp.limit,
            );
        }
    }
    true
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

/// The blow-up flags of a drift, merged over its runs of bodies in body order.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct DriftFlags {
    pub(super) non_finite: Option<(u32, &'static str)>,
    pub(super) too_far: Option<(u32, Real)>,
    pub(super) max_disp2: Real,
    pub(super) max_step2: Real,
}

impl DriftFlags {
    /// The flags of runs in body order: the first body raising each, the largest
    /// displacement.
    pub(super) fn merge<'a>(flags: impl Iterator<Item = &'a BodyFlag>) -> DriftFlags {
        let mut out = DriftFlags::default();
        for f in flags {
            out.non_finite = out.non_finite.or(f.non_finite);
            out.too_far = out.too_far.or(f.too_far);
            out.max_disp2 = out.max_disp2.max(f.max_disp2);
            out.max_step2 = out.max_step2.max(f.max_step2);
        }
        out
    }

    /// The error the flags raise for the step that starts at the world's current step
    /// (a non-finite value before a step too long).
    pub(super) fn check(&self, world: &World, dt: Real) -> Result<(), BlowUp> {
        if let Some((body, quantity)) = self.non_finite {
            return Err(BlowUp::NonFinite {
                step: world.step + 1,
                time: world.time + dt,
                body,
                quantity,
            });
        }
        if let Some((body, distance)) = self.too_far {
            return Err(BlowUp::StepDisplacement {
                step: world.step + 1,
                time: world.time + dt,
                body,
                distance,
                limit: world.params.max_step_displacement * world.min_radius(),
                fraction: world.params.max_step_displacement,
            });
        }
        Ok(())
    }
}
