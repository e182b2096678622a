//! Finishing a group of bodies once the contact pass has summed everything that acts on
//! them: their spheres' shares gathered in a fixed order, gravity and damping, the second
//! half kick and (within a run) the next step's drift, written while in cache. Plain
//! spheres go eight (AVX-512) or four (AVX2) at a time ([`super::plain`]), with the same
//! bits as one by one; the flags the drift raises are merged and checked here
//! ([`DriftFlags`]).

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
