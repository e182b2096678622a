//! One chunk of the contact pass ([`contact_chunk`]): its touching pairs selected from
//! the near lists or the whole list, evaluated [`LANES`] at a time by the kernel and summed
//! into the chunk's window, then its spheres' wall contacts ([`add_wall_forces`]).

use super::*;

/// Chunk `c` of the contact pass: selects its touching pairs, evaluates them [`LANES`] at
/// a time and sums their shares into `acc` (and `far`), then its wall contacts.
#[allow(clippy::too_many_arguments)]
pub(super) fn contact_chunk(
    cx: &ContactInputs,
    c: usize,
    acc: &mut Vec<PairOut>,
    far: &mut FarShares,
    touching: &mut Vec<Touch>,
    wh: &mut [Vector],
    hist: &mut [Vector],
    flags: &mut [bool],
    near: &mut NearChunk,
) -> ChunkStats {
    #[cfg(target_arch = "x86_64")]
    {
        // A CPU with AVX-512 takes its own functions for the hot loops (called from the
        // body compiled for the baseline, as it was measured); one with AVX2 only the body
        // compiled for AVX2, into which the AVX2 loops inline.
        if !has_avx512() && has_avx2() {
            // SAFETY: the CPU has AVX2.
            return unsafe { contact_chunk_avx2(cx, c, acc, far, touching, wh, hist, flags, near) };
        }
    }
    contact_chunk_in(cx, c, acc, far, touching, wh, hist, flags, near)
}

/// [`contact_chunk`] compiled for AVX2, with the AVX2 selection, fill and sums and the
/// pair kernel inlined (no fused multiply-add, which Rust never forms: the same bits).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn contact_chunk_avx2(
    cx: &ContactInputs,
    c: usize,
    acc: &mut Vec<PairOut>,
    far: &mut FarShares,
    touching: &mut Vec<Touch>,
    wh: &mut [Vector],
    hist: &mut [Vector],
    flags: &mut [bool],
    near: &mut NearChunk,
) -> ChunkStats {
    contact_chunk_in(cx, c, acc, far, touching, wh, hist, flags, near)
}

/// [`contact_chunk`]'s body, for each instruction set it is compiled for.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn contact_chunk_in(
    cx: &ContactInputs,
    c: usize,
    acc: &mut Vec<PairOut>,
    far: &mut FarShares,
    touching: &mut Vec<Touch>,
    wh: &mut [Vector],
    hist: &mut [Vector],
    flags: &mut [bool],
    near: &mut NearChunk,
) -> ChunkStats {
    let ContactInputs {
        geo,
        kin,
        start,
        pj,
        renew,
        top,
        mask,
        walls,
        mats,
        n,
        far_width,
        nw,
        dt,
        want_energy,
        bonds,
    } = *cx;
    let mut st = ChunkStats {
        walls: vec![WallSum::default(); nw],
        ..ChunkStats::default()
    };
    let s0 = c * SPHERE_CHUNK;
    let len = SPHERE_CHUNK.min(n - s0);
    let base = start[s0] as usize;
    let end = start[s0 + len] as usize;
    // a. Select the touching pairs (list order), without a branch on the outcome (which
    // pairs touch is unpredictable), from the near lists ([`lanes::select_near`]) or
    // (taking them anew) from the whole list. Ask early for what b. and c. will read (the
    // pass waits on memory more than on arithmetic): the springs a few pairs ahead, the
    // sphere's wall springs, and below, each partner's kinematics and, some pairs ahead,
    // its centre (its load, waited on, took a tenth of the z-1000 step).
    touching.resize(end - base, Touch::default());
    let n_touch = if let Some(margin) = renew {
        let mut n_touch = 0;
        near.pairs.clear();
        near.pairs.resize(end - base, Near::default());
        near.own.clear();
        near.own.resize(end - base, 0);
        let mut n_near = 0;
        for k in 0..len {
            let i = s0 + k;
            let gi = geo[i].get();
            let (a, b) = (start[i] as usize, start[i + 1] as usize);
            if b > a {
                prefetch(&hist[(a + 8).min(end - 1) - base]);
            }
            if nw > 0 && mask[i] != 0 {
                prefetch(&wh[k * nw]);
            }
            for p in a..b {
                let j = pj[p] as usize;
                prefetch(&kin[j]);
                prefetch(&geo[pj[(p + 16).min(end - 1)] as usize]);
                let (d2, rs) = separation(gi, geo[j].get());
                let reach = rs + margin;
                let touch = d2 < rs * rs;
                near.pairs[n_near] = Near::new((p - base) as u32, j as u32, touch);
                near.own[n_near] = k as u32;
                n_near += (d2 < reach * reach) as usize;
                note_pair(touch, p - base, k, touching, &mut n_touch, flags, hist);
            }
        }
        near.pairs.truncate(n_near);
        near.own.truncate(n_near);
        n_touch
    } else {
        lanes::select_near(lanes::NearSelection {
            geo,
            kin,
            s0,
            pairs: &mut near.pairs,
            own: &near.own,
            touching,
            flags,
            hist,
        })
    };
    // The chunk's sums: its own spheres, then the window above them that its
    // pairs reach, up to HALO, when the window is not much larger than the number
    // of shares it would take (in a packing not ordered in space the partners are
    // scattered: their shares go to the far list instead). The bound comes from
    // the list (kept with it), not from the touching pairs: tracking it in the
    // selection loop made the whole spheres-20k step a fifth slower.
    let top = top[c] as usize;
    let window = top.saturating_sub(s0 + len).min(HALO);
    let window = if window <= 4 * n_touch { window } else { 0 };
    let reach = s0 + len + window;
    zero_sums(acc, reach - s0);
    if let Some(bonds) = bonds {
        for (sum, f) in acc.iter_mut().zip(&bonds[s0..s0 + len]) {
            sum.force += f;
        }
    }
    for bucket in far.iter_mut() {
        bucket.clear();
    }
    // b. The touching pairs, LANES at a time, in list order; meanwhile, ask for the wall
    // springs that c. reads, sphere by sphere as the pairs go up the chunk (their loads,
    // waited on, took nearly a tenth of the pass).
    let mut batch = PairBatch::default();
    let mut res = PairResult::default();
    let mut walls_asked = 0;
    for group in touching[..n_touch].chunks(LANES) {
        if nw > 0 {
            let upto = (group[group.len() - 1].sphere as usize + 1).min(len);
            for k in walls_asked..upto {
                if mask[s0 + k] != 0 {
                    prefetch(&wh[k * nw]);
                }
            }
            walls_asked = walls_asked.max(upto);
        }
        // A short last group repeats its last pair in the spare lanes.
        let mut picked: [lanes::Lane; LANES] = [(0, 0, 0); LANES];
        for (l, lane) in picked.iter_mut().enumerate() {
            let Touch { pair: q, sphere: k } = group[l.min(group.len() - 1)];
            *lane = ((s0 + k as usize) as u32, pj[base + q as usize], q);
        }
        lanes::fill_evaluate(&mut batch, &picked, geo, kin, hist, mats, dt, &mut res);
        let to = Window {
            acc,
            pj: &pj[base..],
            s0,
            reach,
            hist,
        };
        sum_batch(&res, group, to, |j, share| {
            far[j / far_width].push((j as u32, share))
        });
        if want_energy {
            for &e in &res.energy[..group.len()] {
                st.energy += e;
            }
        }
        // The worst overlap of the batch, as a fraction of the smaller radius (over all
        // lanes at once; a short group's spare lanes repeat its last pair), and the first
        // pair to reach it, when it is worse than the chunk's so far. Only a batch with a
        // lane that can beat the chunk's worst `w >= 0` is divided: `delta / r > w` needs
        // `delta > w r`, and the bound's margin covers its two roundings.
        let rmin: [Real; LANES] = std::array::from_fn(|l| batch.ri[l].min(batch.rj[l]));
        let bound = |l: usize| (st.worst.0 * rmin[l]) * (1.0 - 1e-12);
        if (0..LANES).fold(false, |any, l| any | (res.delta[l] > bound(l))) {
            let q: [Real; LANES] = std::array::from_fn(|l| res.delta[l] / rmin[l]);
            let q_max = q.iter().fold(Real::NEG_INFINITY, |a, &b| a.max(b));
            if q_max > st.worst.0 {
                if let Some(l) = q.iter().position(|&x| x == q_max) {
                    st.worst = (q_max, picked[l].0, picked[l].1);
                }
            }
        }
    }
    st.touching = n_touch as u64;
    // c. Wall contacts: found sphere by sphere, evaluated LANES at a time (in the order
    // found), their forces added in that order, as one by one (the same bits).
    let mut wb = WallBatch::default();
    let mut wr = WallResult::default();
    let mut found: [WallFound; LANES] = [WallFound::default(); LANES];
    let mut n_found = 0;
    for k in 0..len {
        let i = s0 + k;
        // A wall's history is non-zero only while touching, and a sphere whose
        // mask bit is clear cannot have touched that wall since the last build:
        // its entry is already zero.
        let bits = mask[i];
        if nw == 0 || (bits == 0 && nw <= 64) {
            continue;
        }
        let (gi, ki) = (geo[i].get(), kin[i].get());
        let (xi, vi, wi, ri) = (gi.x, ki.v, ki.w, gi.r);
        let (inv_mi, mat_i) = (ki.inv_m, ki.material());
        for (w, wall) in walls.iter().enumerate() {
            if w < 64 && bits & (1 << w) == 0 {
                continue;
            }
            let hw = &mut wh[k * nw + w];
            if !wall.active {
                *hw = Vector::zeros();
                continue;
            }
            let Some(touch) = wall.touch(&xi, ri) else {
                *hw = Vector::zeros();
                continue;
            };
            let lever = touch.normal * (ri - 0.5 * touch.delta);
            let v_rel = vi + wi.cross(&lever) - wall.velocity;
            let coeffs = mats.pair(mat_i, wall.material);
            let mu = if wall.pinned {
                PINNED_FRICTION
            } else {
                coeffs.friction
            };
            let l = n_found;
            for e in 0..3 {
                wb.n[e][l] = touch.normal[e];
                wb.v[e][l] = v_rel[e];
                wb.h[e][l] = hw[e];
            }
            (wb.r_eff[l], wb.m_eff[l], wb.delta[l]) = (touch.radius, 1.0 / inv_mi, touch.delta);
            for (c, f) in wb.coeffs.iter_mut().zip(coeffs.law_factors(mu)) {
                c[l] = f;
            }
            found[l] = WallFound {
                sphere: k as u32,
                wall: w as u32,
                arm: lever,
                at: xi + lever,
            };
            n_found += 1;
            st.walls[w].contacts += 1;
            st.wall_touching += 1;
            if touch.delta > st.wall_worst.0 * ri {
                st.wall_worst = (touch.delta / ri, i as u32, w as u32);
            }
            if n_found == LANES {
                add_wall_forces(
                    &wb,
                    &mut wr,
                    &found,
                    acc,
                    wh,
                    walls,
                    &mut st,
                    dt,
                    want_energy,
                );
                n_found = 0;
            }
        }
    }
    if n_found > 0 {
        let last = &found[..n_found];
        add_wall_forces(&wb, &mut wr, last, acc, wh, walls, &mut st, dt, want_energy);
    }
    st
}

/// A wall contact of the contact pass waiting in a [`WallBatch`]: the chunk's sphere, the
/// wall, the lever from the sphere's centre to the contact point, and that point.
#[derive(Clone, Copy, Default)]
pub(super) struct WallFound {
    pub(super) sphere: u32,
    pub(super) wall: u32,
    pub(super) arm: Vector,
    pub(super) at: Vector,
}

/// Evaluates the wall contacts `found` (the first lanes of `b`) and adds, in their order,
/// their forces and torques to the spheres' sums `acc` and to the walls' in `st`, their
/// energies to `st`'s, and stores their springs in `wh`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn add_wall_forces(
    b: &WallBatch,
    r: &mut WallResult,
    found: &[WallFound],
    acc: &mut [PairOut],
    wh: &mut [Vector],
    walls: &[Wall],
    st: &mut ChunkStats,
    dt: Real,
    want_energy: bool,
) {
    kernel::evaluate_walls(b, dt, r);
    let nw = walls.len();
    for (l, c) in found.iter().enumerate() {
        let (k, w) = (c.sphere as usize, c.wall as usize);
        let force = Vector::new(r.force[0][l], r.force[1][l], r.force[2][l]);
        wh[k * nw + w] = Vector::new(r.h[0][l], r.h[1][l], r.h[2][l]);
        let sum = &mut acc[k];
        sum.force += force;
        sum.torque += c.arm.cross(&force);
        st.energy += if want_energy { r.energy[l] } else { 0.0 };
        let ws = &mut st.walls[w];
        ws.force -= force;
        ws.torque -= (c.at - walls[w].origin).cross(&force);
    }
}
