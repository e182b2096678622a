//! The contact law evaluated for a batch of sphere-sphere pairs, or of sphere-wall
//! contacts, at once.
//!
//! The contact pass first selects the touching pairs of a chunk of spheres, then evaluates
//! them [`LANES`] at a time through [`evaluate_lanes`], inlined into the pass compiled for
//! the CPU's widest vector unit (see [`super::lanes::fill_evaluate`]); then it finds the
//! chunk's wall contacts and evaluates them [`LANES`] at a time through [`evaluate_walls`].
//! Both share the law ([`law_lanes`]): the law of
//! [`hertz_mindlin`](super::contact::hertz_mindlin), written lane by lane over arrays, so
//! that the compiler keeps the lanes in SIMD registers and the long chains of square roots
//! and divisions of independent contacts run side by side instead of one after another
//! (one contact at a time, the pass waits on those chains).
//!
//! Each lane does exactly the scalar law's operations in the same order, with no fused
//! multiply-add (Rust never contracts `a * b + c`), and square root and division are
//! correctly rounded in every instruction set: the results are bitwise those of the scalar
//! law whatever vector width the CPU offers, so the choice of the pass's implementation at
//! run time cannot change a trajectory. Unit tests hold both kernels to the scalar law,
//! bit for bit, on each vector unit the CPU has (the pairs through `evaluate`, the tests'
//! entry).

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

/// Defines `$name(b, dt, out)`, which runs `$lanes` compiled for the widest vector unit
/// this CPU has, and the two compiled versions it chooses from, `$avx512` and `$avx2`
/// (the tests call each); elsewhere, `$lanes` as compiled for the baseline.
macro_rules! on_widest_unit {
    (
        $(#[$attr:meta])*
        fn $name:ident($batch:ty, $result:ty) = $lanes:ident,
            avx512: $avx512:ident, avx2: $avx2:ident;
    ) => {
        $(#[$attr])*
        pub(crate) fn $name(b: &$batch, dt: Real, out: &mut $result) {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has the feature the function is compiled for.
                    return unsafe { $avx512(b, dt, out) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: as above.
                    return unsafe { $avx2(b, dt, out) };
                }
            }
            $lanes(b, dt, out)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        fn $avx512(b: &$batch, dt: Real, out: &mut $result) {
            $lanes(b, dt, out)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2(b: &$batch, dt: Real, out: &mut $result) {
            $lanes(b, dt, out)
        }
    };
}

#[cfg(test)]
on_widest_unit! {
    /// Evaluates the contact law for every lane of `b` with time step `dt`, on the widest
    /// vector unit this CPU has (the result does not depend on which: see the module doc).
    /// The tests' entry; the pass inlines [`evaluate_lanes`] instead.
    fn evaluate(PairBatch, PairResult) = evaluate_lanes,
        avx512: evaluate_avx512, avx2: evaluate_avx2;
}

/// One batch of sphere-wall contacts, one per lane, their geometry known (see the wall
/// contacts of the contact pass): what [`hertz_mindlin`](super::contact::hertz_mindlin)
/// takes for each.
#[derive(Clone, Copy, Debug, Default)]
#[repr(align(64))]
pub(crate) struct WallBatch {
    /// Unit normal from the sphere's centre towards the wall.
    pub n: [Lanes; 3],
    /// Velocity of the sphere's contact point relative to the wall [m/s].
    pub v: [Lanes; 3],
    /// Tangential spring [m].
    pub h: [Lanes; 3],
    /// Effective radius (the sphere's, or the curved wall's combined) [m], the sphere's
    /// body mass [kg] and the overlap [m].
    pub r_eff: Lanes,
    pub m_eff: Lanes,
    pub delta: Lanes,
    /// The pair's normal, normal damping, tangential and tangential damping factors, and
    /// the friction the contact slides at.
    pub coeffs: [Lanes; 5],
}

/// What [`evaluate_walls`] returns for each lane.
#[derive(Clone, Copy, Debug, Default)]
#[repr(align(64))]
pub(crate) struct WallResult {
    /// Force on the sphere [N].
    pub force: [Lanes; 3],
    /// Updated tangential spring [m].
    pub h: [Lanes; 3],
    /// Elastic energy stored in the contact [J].
    pub energy: Lanes,
}

on_widest_unit! {
    /// Evaluates the contact law for every lane of the wall batch `b` with time step `dt`,
    /// on the widest vector unit this CPU has: bitwise what
    /// [`hertz_mindlin`](super::contact::hertz_mindlin) gives each lane (with the energy
    /// asked for), as the pair kernel is (see the module doc).
    fn evaluate_walls(WallBatch, WallResult) = evaluate_wall_lanes,
        avx512: evaluate_walls_avx512, avx2: evaluate_walls_avx2;
}

/// The law for a wall batch, lane by lane (see [`law_lanes`]).
#[inline(always)]
fn evaluate_wall_lanes(b: &WallBatch, dt: Real, out: &mut WallResult) {
    let [normal, normal_damping, tangential, tangential_damping, friction] = &b.coeffs;
    let law = Law {
        coeffs: [
            normal,
            normal_damping,
            tangential,
            tangential_damping,
            friction,
        ],
        r_eff: &b.r_eff,
        m_eff: &b.m_eff,
        delta: &b.delta,
        n: &b.n,
        v: &b.v,
        h: &b.h,
    };
    law_lanes(&law, dt, &mut out.force, &mut out.h, &mut out.energy);
}

/// The pair kernel, lane by lane: the pair's geometry, then the law ([`law_lanes`]), then
/// the torques. Every expression is parenthesised as the scalar code evaluates it.
#[inline(always)]
pub(crate) fn evaluate_lanes(b: &PairBatch, dt: Real, out: &mut PairResult) {
    let mut n = [[0.0; LANES]; 3];
    let mut v = [[0.0; LANES]; 3];
    let mut r_eff = [0.0; LANES];
    let mut m_eff = [0.0; LANES];
    let mut lever = [[0.0; LANES]; 2];
    for l in 0..LANES {
        let (dx, dy, dz) = (b.d[0][l], b.d[1][l], b.d[2][l]);
        let (ri, rj) = (b.ri[l], b.rj[l]);
        let rs = ri + rj;
        let d2 = (dx * dx + dy * dy) + dz * dz;
        (r_eff[l], m_eff[l]) = effective(ri, rj, b.inv_mi[l], b.inv_mj[l]);
        let dist = d2.sqrt();
        let inv = 1.0 / dist;
        let (nx, ny, nz) = (dx * inv, dy * inv, dz * inv);
        let delta = rs - dist;
        let (li, lj) = (ri - 0.5 * delta, rj - 0.5 * delta);
        // Relative velocity of the contact point: vi - vj + (wi li + wj lj) x n.
        let ax = b.wi[0][l] * li + b.wj[0][l] * lj;
        let ay = b.wi[1][l] * li + b.wj[1][l] * lj;
        let az = b.wi[2][l] * li + b.wj[2][l] * lj;
        v[0][l] = (b.vi[0][l] - b.vj[0][l]) + (ay * nz - az * ny);
        v[1][l] = (b.vi[1][l] - b.vj[1][l]) + (az * nx - ax * nz);
        v[2][l] = (b.vi[2][l] - b.vj[2][l]) + (ax * ny - ay * nx);
        (n[0][l], n[1][l], n[2][l]) = (nx, ny, nz);
        (lever[0][l], lever[1][l]) = (li, lj);
        out.delta[l] = delta;
    }
    let law = Law {
        coeffs: [
            &b.normal_factor,
            &b.normal_damping,
            &b.tangential_factor,
            &b.tangential_damping,
            &b.friction,
        ],
        r_eff: &r_eff,
        m_eff: &m_eff,
        delta: &out.delta,
        n: &n,
        v: &v,
        h: &b.h,
    };
    let mut force = [[0.0; LANES]; 3];
    law_lanes(&law, dt, &mut force, &mut out.h, &mut out.energy);
    out.force = force;
    for l in 0..LANES {
        let (nx, ny, nz) = (n[0][l], n[1][l], n[2][l]);
        let (fx, fy, fz) = (force[0][l], force[1][l], force[2][l]);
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

/// What the law takes for a batch of contacts whose geometry is known, lane by lane: the
/// pair's normal, normal damping, tangential and tangential damping factors and the
/// friction it slides at ([`super::material::PairCoeffs`]), the effective radius and
/// mass, the overlap, the unit normal from the first body, the relative velocity of its
/// contact point and the tangential spring.
struct Law<'a> {
    coeffs: [&'a Lanes; 5],
    r_eff: &'a Lanes,
    m_eff: &'a Lanes,
    delta: &'a Lanes,
    n: &'a [Lanes; 3],
    v: &'a [Lanes; 3],
    h: &'a [Lanes; 3],
}

/// The law of [`hertz_mindlin`](super::contact::hertz_mindlin), lane by lane over arrays
/// (see [`super::contact`] for the physics), every expression parenthesised as it
/// evaluates it: the force on the first body, the new spring and the elastic energy of
/// each lane. The Coulomb limit's rescaling (a square root and two divisions per lane)
/// is done only for a batch in which some lane slides (about one batch in thirteen of a
/// settled bed); lanes that stick keep their spring.
#[inline(always)]
fn law_lanes(c: &Law, dt: Real, force: &mut [Lanes; 3], xi: &mut [Lanes; 3], energy: &mut Lanes) {
    let [normal, normal_damping, tangential, tangential_damping, friction] = c.coeffs;
    let (n, v, h) = (c.n, c.v, c.h);
    let mut ft = [[0.0; LANES]; 3];
    let mut kt = [0.0; LANES];
    let mut fn_mag = [0.0; LANES];
    let mut f_el = [0.0; LANES];
    let mut limit = [0.0; LANES];
    let mut ft2 = [0.0; LANES];
    for l in 0..LANES {
        let (nx, ny, nz) = (n[0][l], n[1][l], n[2][l]);
        let (vx, vy, vz) = (v[0][l], v[1][l], v[2][l]);
        let delta = c.delta[l];
        let sqrt_rd = (c.r_eff[l] * delta).sqrt();
        let el = (normal[l] * sqrt_rd) * delta;
        let vn = (vx * nx + vy * ny) + vz * nz;
        let root = (c.m_eff[l] * sqrt_rd).sqrt();
        let fnm = (el + (normal_damping[l] * root) * vn).max(0.0);
        let (vtx, vty, vtz) = (vx - nx * vn, vy - ny * vn, vz - nz * vn);
        let (hx, hy, hz) = (h[0][l], h[1][l], h[2][l]);
        let hn = (hx * nx + hy * ny) + hz * nz;
        let xx = (hx - nx * hn) + vtx * dt;
        let xy = (hy - ny * hn) + vty * dt;
        let xz = (hz - nz * hn) + vtz * dt;
        let k = tangential[l] * sqrt_rd;
        let damp_t = tangential_damping[l] * root;
        let ftx = -(xx * k) - vtx * damp_t;
        let fty = -(xy * k) - vty * damp_t;
        let ftz = -(xz * k) - vtz * damp_t;
        (ft[0][l], ft[1][l], ft[2][l]) = (ftx, fty, ftz);
        (xi[0][l], xi[1][l], xi[2][l]) = (xx, xy, xz);
        (kt[l], fn_mag[l], f_el[l]) = (k, fnm, el);
        limit[l] = friction[l] * fnm;
        ft2[l] = (ftx * ftx + fty * fty) + ftz * ftz;
    }
    let slides: [bool; LANES] = std::array::from_fn(|l| ft2[l] > limit[l] * limit[l]);
    if slides.iter().any(|&s| s) {
        for l in 0..LANES {
            if slides[l] {
                // A sliding lane has `ft2 > 0`.
                let scale = limit[l] / ft2[l].sqrt();
                let back = -1.0 / kt[l];
                let spring = kt[l] > 0.0;
                for (f, h) in ft.iter_mut().zip(xi.iter_mut()) {
                    f[l] *= scale;
                    h[l] = if spring { f[l] * back } else { 0.0 };
                }
            }
        }
    }
    for l in 0..LANES {
        let (hx, hy, hz) = (xi[0][l], xi[1][l], xi[2][l]);
        energy[l] = (0.4 * f_el[l]) * c.delta[l] + (0.5 * kt[l]) * ((hx * hx + hy * hy) + hz * hz);
        force[0][l] = ft[0][l] - n[0][l] * fn_mag[l];
        force[1][l] = ft[1][l] - n[1][l] * fn_mag[l];
        force[2][l] = ft[2][l] - n[2][l] * fn_mag[l];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::contact::hertz_mindlin;
    use crate::dem::material::{Material, PairCoeffs};
    use crate::math::Vector;
    use rand::{RngExt, SeedableRng};

    /// The bench beds' particle material.
    fn grain() -> Material {
        Material {
            name: "grain".into(),
            young: 1e7,
            poisson: 0.3,
            density: 1170.0,
            friction: 0.5,
            restitution: 0.5,
        }
    }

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
        let grain = grain();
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

    /// The wall kernel against the scalar law, lane by lane, bit for bit: contacts that
    /// stick, slide, separate fast enough that damping cancels the normal force, and
    /// pinned ones (friction 1e30, as a tack's).
    #[test]
    fn wall_lanes_are_bitwise_the_scalar_law() {
        let grain = grain();
        let steel = Material {
            name: "steel".into(),
            young: 2e11,
            poisson: 0.29,
            density: 7850.0,
            friction: 0.3,
            restitution: 0.8,
        };
        let c = PairCoeffs::between(&grain, &steel);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let (mut sliding, mut sticking, mut pulled, mut pinned) = (0, 0, 0, 0);
        for round in 0..300 {
            let mut b = WallBatch::default();
            for l in 0..LANES {
                let mut r3 = |s: Real| {
                    Vector::new(
                        rng.random_range(-s..s),
                        rng.random_range(-s..s),
                        rng.random_range(-s..s),
                    )
                };
                let (n, v, h) = (r3(1.0).normalize(), r3(0.5), r3(2e-5));
                // Every third round has a lane leave fast: damping outweighs the spring.
                let v = if round % 3 == 0 && l == 1 {
                    v - n * 5.0
                } else {
                    v
                };
                for e in 0..3 {
                    (b.n[e][l], b.v[e][l], b.h[e][l]) = (n[e], v[e], h[e]);
                }
                b.r_eff[l] = rng.random_range(0.5e-3..3e-3);
                b.m_eff[l] = 1.0 / rng.random_range(1e5..1e6);
                b.delta[l] = rng.random_range(0.0..2e-5);
                let mu = if l == 7 && round % 2 == 0 {
                    crate::dem::contact::PINNED_FRICTION
                } else {
                    c.friction
                };
                for (lanes, f) in b.coeffs.iter_mut().zip(c.law_factors(mu)) {
                    lanes[l] = f;
                }
            }
            // Each instruction set the CPU has, and none.
            let mut outs = vec![WallResult::default()];
            evaluate_wall_lanes(&b, 5e-6, &mut outs[0]);
            #[cfg(target_arch = "x86_64")]
            for (has, f) in [
                (
                    crate::dem::lanes::unit_under_test("avx2"),
                    evaluate_walls_avx2 as unsafe fn(&WallBatch, Real, &mut WallResult),
                ),
                (
                    crate::dem::lanes::unit_under_test("avx512f"),
                    evaluate_walls_avx512,
                ),
            ] {
                if has {
                    let mut out = WallResult::default();
                    // SAFETY: the CPU has the feature the function is compiled for.
                    unsafe { f(&b, 5e-6, &mut out) };
                    outs.push(out);
                }
            }
            for l in 0..LANES {
                let get = |v: &[Lanes; 3]| Vector::new(v[0][l], v[1][l], v[2][l]);
                let mut h = get(&b.h);
                let mu = b.coeffs[4][l];
                let (r_eff, m_eff, delta) = (b.r_eff[l], b.m_eff[l], b.delta[l]);
                let (n, v) = (get(&b.n), get(&b.v));
                let cf = hertz_mindlin(&c, mu, r_eff, m_eff, delta, &n, &v, &mut h, 5e-6, true);
                let bits = |v: Vector| v.map(|x| x.to_bits());
                for out in &outs {
                    assert_eq!(bits(get(&out.force)), bits(cf.force), "force, lane {l}");
                    assert_eq!(bits(get(&out.h)), bits(h), "spring, lane {l}");
                    let energy = out.energy[l].to_bits();
                    assert_eq!(energy, cf.energy.to_bits(), "energy, lane {l}");
                }
                let normal = -cf.force.dot(&n);
                let tangential = (cf.force + n * normal).norm();
                let slides = tangential >= 0.999 * mu * normal;
                sliding += (slides && normal > 0.0) as usize;
                sticking += (!slides && normal > 0.0) as usize;
                pulled += (normal == 0.0) as usize;
                pinned += (mu > 1.0) as usize;
            }
        }
        assert!(
            sliding > 50 && sticking > 50 && pulled > 50 && pinned > 100,
            "{sliding} sliding, {sticking} sticking, {pulled} pulled, {pinned} pinned"
        );
    }
}
