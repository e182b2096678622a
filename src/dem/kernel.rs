//! The sphere-sphere contact law evaluated for a batch of pairs at once.
//!
//! The contact pass first selects the touching pairs of a chunk of spheres, then evaluates
//! them [`LANES`] at a time through [`evaluate_lanes`], inlined into the pass compiled for
//! the CPU's widest vector unit (see [`super::lanes::fill_evaluate`]): the law of
//! [`hertz_mindlin`](super::contact::hertz_mindlin), written lane by lane over arrays, so
//! that the compiler keeps the lanes in SIMD registers and the long chains of square roots
//! and divisions of independent contacts run side by side instead of one after another
//! (one contact at a time, the pass waits on those chains).
//!
//! Each lane does exactly the scalar law's operations in the same order, with no fused
//! multiply-add (Rust never contracts `a * b + c`), and square root and division are
//! correctly rounded in every instruction set: the results are bitwise those of the scalar
//! law whatever vector width the CPU offers, so the choice of the pass's implementation at
//! run time cannot change a trajectory. A unit test holds the two to bitwise equality, on
//! each vector unit the CPU has (through `evaluate`, the tests' entry).

use crate::math::Real;

use super::contact::effective;

/// Pairs per batch.
pub(crate) const LANES: usize = 8;

type Lanes = [Real; LANES];

/// One batch of touching sphere pairs `(i, j)`, one pair per lane (components as `[x, y, z]`
/// arrays of lanes).
#[derive(Clone, Copy, Debug, Default)]
#[repr(align(64))]
pub(crate) struct PairBatch {
    /// Centre of `j` minus centre of `i` [m].
    pub d: [Lanes; 3],
    /// Radii [m].
    pub ri: Lanes,
    pub rj: Lanes,
    /// Inverse masses of the bodies the spheres belong to [1/kg].
    pub inv_mi: Lanes,
    pub inv_mj: Lanes,
    /// Velocities of the sphere centres [m/s].
    pub vi: [Lanes; 3],
    pub vj: [Lanes; 3],
    /// Angular velocities of the bodies [rad/s].
    pub wi: [Lanes; 3],
    pub wj: [Lanes; 3],
    /// Tangential spring of the pair [m].
    pub h: [Lanes; 3],
    /// The pair's [`super::material::PairCoeffs`]: normal, normal damping, tangential and
    /// tangential damping factors, and friction.
    pub normal_factor: Lanes,
    pub normal_damping: Lanes,
    pub tangential_factor: Lanes,
    pub tangential_damping: Lanes,
    pub friction: Lanes,
}

/// What [`evaluate_lanes`] returns for each lane.
#[derive(Clone, Copy, Debug, Default)]
#[repr(align(64))]
pub(crate) struct PairResult {
    /// Force on `i` (`j` gets its negative) [N].
    pub force: [Lanes; 3],
    /// Torque on `i` about its centre, and on `j` about its centre [N m].
    pub torque_i: [Lanes; 3],
    pub torque_j: [Lanes; 3],
    /// Updated tangential spring [m].
    pub h: [Lanes; 3],
    /// Overlap [m].
    pub delta: Lanes,
    /// Elastic energy stored in the contact [J].
    pub energy: Lanes,
}

/// Evaluates the contact law for every lane of `b` with time step `dt`, on the widest
/// vector unit this CPU has (the result does not depend on which: see the module doc).
/// The tests' entry; the pass inlines [`evaluate_lanes`] instead.
#[cfg(test)]
pub(crate) fn evaluate(b: &PairBatch, dt: Real, out: &mut PairResult) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has the feature the function is compiled for.
            return unsafe { evaluate_avx512(b, dt, out) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { evaluate_avx2(b, dt, out) };
        }
    }
    evaluate_lanes(b, dt, out)
}

#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx512f")]
fn evaluate_avx512(b: &PairBatch, dt: Real, out: &mut PairResult) {
    evaluate_lanes(b, dt, out)
}

#[cfg(all(test, target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
fn evaluate_avx2(b: &PairBatch, dt: Real, out: &mut PairResult) {
    evaluate_lanes(b, dt, out)
}

/// The law, lane by lane; see [`super::contact`] for the physics. Every expression is
/// parenthesised as the scalar law evaluates it. The Coulomb limit's rescaling (a square
/// root and two divisions per lane) is done only for a batch in which some lane slides
/// (about one batch in thirteen of a settled bed); lanes that stick keep their spring.
#[inline(always)]
pub(crate) fn evaluate_lanes(b: &PairBatch, dt: Real, out: &mut PairResult) {
    let mut n = [[0.0; LANES]; 3];
    let mut ft = [[0.0; LANES]; 3];
    let mut kt = [0.0; LANES];
    let mut fn_mag = [0.0; LANES];
    let mut f_el = [0.0; LANES];
    let mut limit = [0.0; LANES];
    let mut ft2 = [0.0; LANES];
    let mut lever = [[0.0; LANES]; 2];
    for l in 0..LANES {
        let (dx, dy, dz) = (b.d[0][l], b.d[1][l], b.d[2][l]);
        let (ri, rj) = (b.ri[l], b.rj[l]);
        let rs = ri + rj;
        let d2 = (dx * dx + dy * dy) + dz * dz;
        let (r_eff, m_eff) = effective(ri, rj, b.inv_mi[l], b.inv_mj[l]);
        let dist = d2.sqrt();
        let inv = 1.0 / dist;
        let (nx, ny, nz) = (dx * inv, dy * inv, dz * inv);
        let delta = rs - dist;
        let (li, lj) = (ri - 0.5 * delta, rj - 0.5 * delta);
        // Relative velocity of the contact point: vi - vj + (wi li + wj lj) x n.
        let ax = b.wi[0][l] * li + b.wj[0][l] * lj;
        let ay = b.wi[1][l] * li + b.wj[1][l] * lj;
        let az = b.wi[2][l] * li + b.wj[2][l] * lj;
        let vx = (b.vi[0][l] - b.vj[0][l]) + (ay * nz - az * ny);
        let vy = (b.vi[1][l] - b.vj[1][l]) + (az * nx - ax * nz);
        let vz = (b.vi[2][l] - b.vj[2][l]) + (ax * ny - ay * nx);

        let sqrt_rd = (r_eff * delta).sqrt();
        let el = (b.normal_factor[l] * sqrt_rd) * delta;
        let vn = (vx * nx + vy * ny) + vz * nz;
        let root = (m_eff * sqrt_rd).sqrt();
        let fnm = (el + (b.normal_damping[l] * root) * vn).max(0.0);
        let (vtx, vty, vtz) = (vx - nx * vn, vy - ny * vn, vz - nz * vn);
        let (hx, hy, hz) = (b.h[0][l], b.h[1][l], b.h[2][l]);
        let hn = (hx * nx + hy * ny) + hz * nz;
        let xx = (hx - nx * hn) + vtx * dt;
        let xy = (hy - ny * hn) + vty * dt;
        let xz = (hz - nz * hn) + vtz * dt;
        let k = b.tangential_factor[l] * sqrt_rd;
        let damp_t = b.tangential_damping[l] * root;
        let ftx = -(xx * k) - vtx * damp_t;
        let fty = -(xy * k) - vty * damp_t;
        let ftz = -(xz * k) - vtz * damp_t;
        let lim = b.friction[l] * fnm;
        (n[0][l], n[1][l], n[2][l]) = (nx, ny, nz);
        (ft[0][l], ft[1][l], ft[2][l]) = (ftx, fty, ftz);
        (out.h[0][l], out.h[1][l], out.h[2][l]) = (xx, xy, xz);
        (kt[l], fn_mag[l], f_el[l], limit[l]) = (k, fnm, el, lim);
        ft2[l] = (ftx * ftx + fty * fty) + ftz * ftz;
        (lever[0][l], lever[1][l]) = (li, lj);
        out.delta[l] = delta;
    }
    let slides: [bool; LANES] = std::array::from_fn(|l| ft2[l] > limit[l] * limit[l]);
    if slides.iter().any(|&s| s) {
        for l in 0..LANES {
            if slides[l] {
                // A sliding lane has `ft2 > 0`.
                let scale = limit[l] / ft2[l].sqrt();
                let back = -1.0 / kt[l];
                let spring = kt[l] > 0.0;
                for (f, h) in ft.iter_mut().zip(out.h.iter_mut()) {
                    f[l] *= scale;
                    h[l] = if spring { f[l] * back } else { 0.0 };
                }
            }
        }
    }
    for l in 0..LANES {
        let (nx, ny, nz) = (n[0][l], n[1][l], n[2][l]);
        let (hx, hy, hz) = (out.h[0][l], out.h[1][l], out.h[2][l]);
        let delta = out.delta[l];
        out.energy[l] = (0.4 * f_el[l]) * delta + (0.5 * kt[l]) * ((hx * hx + hy * hy) + hz * hz);
        let fx = ft[0][l] - nx * fn_mag[l];
        let fy = ft[1][l] - ny * fn_mag[l];
        let fz = ft[2][l] - nz * fn_mag[l];
        out.force[0][l] = fx;
        out.force[1][l] = fy;
        out.force[2][l] = fz;
        let tx = ny * fz - nz * fy;
        let ty = nz * fx - nx * fz;
        let tz = nx * fy - ny * fx;
        let (li, lj) = (lever[0][l], lever[1][l]);
        out.torque_i[0][l] = tx * li;
        out.torque_i[1][l] = ty * li;
        out.torque_i[2][l] = tz * li;
        out.torque_j[0][l] = tx * lj;
        out.torque_j[1][l] = ty * lj;
        out.torque_j[2][l] = tz * lj;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::contact::hertz_mindlin;
    use crate::dem::material::{Material, PairCoeffs};
    use crate::math::Vector;
    use rand::{RngExt, SeedableRng};

    /// The scalar path: the law of `contact.rs` with the pair geometry of the contact pass.
    fn scalar(
        b: &PairBatch,
        l: usize,
        c: &PairCoeffs,
        dt: Real,
    ) -> (Vector, Vector, Vector, Vector) {
        let get = |v: &[Lanes; 3]| Vector::new(v[0][l], v[1][l], v[2][l]);
        let (d, vi, vj, wi, wj) = (get(&b.d), get(&b.vi), get(&b.vj), get(&b.wi), get(&b.wj));
        let (ri, rj) = (b.ri[l], b.rj[l]);
        let rs = ri + rj;
        let (r_eff, m_eff) = effective(ri, rj, b.inv_mi[l], b.inv_mj[l]);
        let dist = d.norm_squared().sqrt();
        let nrm = d * (1.0 / dist);
        let delta = rs - dist;
        let (li, lj) = (ri - 0.5 * delta, rj - 0.5 * delta);
        let v_rel = vi - vj + (wi * li + wj * lj).cross(&nrm);
        let mut h = get(&b.h);
        let cf = hertz_mindlin(
            c, c.friction, r_eff, m_eff, delta, &nrm, &v_rel, &mut h, dt, true,
        );
        let tq = nrm.cross(&cf.force);
        (cf.force, tq * li, tq * lj, h)
    }

    #[test]
    fn lanes_are_bitwise_the_scalar_law() {
        let grain = Material {
            name: "grain".into(),
            young: 1e7,
            poisson: 0.3,
            density: 1170.0,
            friction: 0.5,
            restitution: 0.5,
        };
        let c = PairCoeffs::between(&grain, &grain);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let mut sliding = 0;
        for _ in 0..200 {
            let mut b = PairBatch::default();
            for l in 0..LANES {
                let (ri, rj) = (
                    rng.random_range(0.5e-3..1e-3),
                    rng.random_range(0.5e-3..1e-3),
                );
                let dir = Vector::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                .normalize();
                let d = dir * ((ri + rj) * rng.random_range(0.95..0.9999));
                let put = |v: &mut [Lanes; 3], x: Vector| {
                    for a in 0..3 {
                        v[a][l] = x[a];
                    }
                };
                let mut r3 = |s: Real| {
                    Vector::new(
                        rng.random_range(-s..s),
                        rng.random_range(-s..s),
                        rng.random_range(-s..s),
                    )
                };
                let (vi, vj, wi, wj, h) = (r3(0.5), r3(0.5), r3(100.0), r3(100.0), r3(2e-5));
                put(&mut b.d, d);
                put(&mut b.vi, vi);
                put(&mut b.vj, vj);
                put(&mut b.wi, wi);
                put(&mut b.wj, wj);
                put(&mut b.h, h);
                b.ri[l] = ri;
                b.rj[l] = rj;
                b.inv_mi[l] = 1.0 / rng.random_range(1e-6..1e-5);
                b.inv_mj[l] = 1.0 / rng.random_range(1e-6..1e-5);
                b.normal_factor[l] = c.normal_factor;
                b.normal_damping[l] = c.normal_damping_factor;
                b.tangential_factor[l] = c.tangential_factor;
                b.tangential_damping[l] = c.tangential_damping_factor;
                b.friction[l] = c.friction;
            }
            let mut out = PairResult::default();
            evaluate(&b, 5e-6, &mut out);
            for l in 0..LANES {
                let (f, ti, tj, h) = scalar(&b, l, &c, 5e-6);
                let get = |v: &[Lanes; 3]| Vector::new(v[0][l], v[1][l], v[2][l]);
                let bits = |v: Vector| v.map(|x| x.to_bits());
                assert_eq!(bits(get(&out.force)), bits(f), "force, lane {l}");
                assert_eq!(bits(get(&out.torque_i)), bits(ti), "torque on i, lane {l}");
                assert_eq!(bits(get(&out.torque_j)), bits(tj), "torque on j, lane {l}");
                assert_eq!(bits(get(&out.h)), bits(h), "history, lane {l}");
                let ft = f - get(&b.d).normalize() * f.dot(&get(&b.d).normalize());
                if ft.norm() > 0.49 * (f - ft).norm() {
                    sliding += 1;
                }
            }
        }
        // Both branches of the Coulomb limit were exercised.
        assert!(sliding > 50 && sliding < 1500, "sliding lanes: {sliding}");
    }
}
