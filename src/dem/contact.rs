//! The Hertz-Mindlin contact law with restitution-calibrated damping and a Coulomb limit.
//!
//! For an overlap `delta`, effective radius `R*`, effective mass `m*` and the pair's
//! coefficients ([`PairCoeffs`]):
//!
//! - normal: `F_n = max(0, 4/3 E* sqrt(R* delta) delta + alpha sqrt(m* 4/3 E* sqrt(R* delta)) v_n)`
//!   (Hertz 1882; damping of Tsuji et al. 1992 with `alpha` calibrated so that a binary
//!   impact gives back the requested restitution, see [`super::restitution`]); the `max`
//!   keeps the force repulsive;
//! - tangential: a Mindlin no-slip spring of stiffness `k_t = 8 G* sqrt(R* delta)` acting on
//!   the accumulated tangential displacement `xi` (kept per contact), with viscous damping
//!   `alpha sqrt(2/3 m* k_t)` (the same ratio to the critical value as the normal part, as in
//!   LIGGGHTS' `tangential history`). Each step `xi` is first projected into the current
//!   tangent plane (as LAMMPS `gran/hertz/history` does), then incremented by `v_t dt`. The
//!   projection shortens `xi` by a factor `cos(theta)` for a normal turning by `theta` in a
//!   step, i.e. by `theta^2 / 2`: with `theta = w dt ~ 1e-4` that is 5e-9 per step, below
//!   what the magnitude-preserving rescale (LAMMPS `pair granular`) is worth its square root
//!   and division in the hottest loop;
//! - Coulomb: if `|F_t| > mu F_n` the tangential force is scaled back to `mu F_n` and the
//!   spring is reset to `xi = -F_t / k_t`, so that it holds exactly the sliding force.
//!
//! The effective mass uses the masses of the two *bodies* (clumps), as LAMMPS does for rigid
//! bodies, so that damping and restitution refer to the clumps that collide.

use crate::math::{Real, Vector};

use super::material::PairCoeffs;

/// Friction coefficient used for pinned walls (never slides; finite so that `mu * 0 = 0`).
pub(crate) const PINNED_FRICTION: Real = 1.0e30;

/// The effective radius `R* = ri rj / (ri + rj)` and mass `m* = 1 / (1/mi + 1/mj)` of two
/// spheres of radii `ri`, `rj` on bodies of inverse masses `inv_mi`, `inv_mj`, with one
/// division for both (`p = 1 / ((ri + rj) (1/mi + 1/mj))`, `R* = ri rj (1/mi + 1/mj) p`,
/// `m* = (ri + rj) p`): within a few ulps of the two quotients, and one chain of division
/// fewer per pair in the contact pass. At least one inverse mass must be positive.
#[inline(always)]
pub(crate) fn effective(ri: Real, rj: Real, inv_mi: Real, inv_mj: Real) -> (Real, Real) {
    let rs = ri + rj;
    let inv_sum = inv_mi + inv_mj;
    let p = 1.0 / (rs * inv_sum);
    (((ri * rj) * inv_sum) * p, rs * p)
}

/// What one contact evaluation produced.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ContactForce {
    /// Force on the first body (the one `normal` points away from) [N].
    pub force: Vector,
    /// Elastic energy stored in the contact [J] (only when asked for, else 0). The
    /// contact pass takes it from the lane kernels, which the tests hold to this law.
    #[cfg_attr(not(test), allow(dead_code))]
    pub energy: Real,
}

/// Evaluates the contact law. `normal` is the unit vector from the first sphere's centre
/// towards the other (sphere or wall); `v_rel` the velocity of the first contact point
/// relative to the other's; `history` the tangential spring, updated in place.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn hertz_mindlin(
    c: &PairCoeffs,
    friction: Real,
    r_eff: Real,
    m_eff: Real,
    delta: Real,
    normal: &Vector,
    v_rel: &Vector,
    history: &mut Vector,
    dt: Real,
    want_energy: bool,
) -> ContactForce {
    let sqrt_rd = (r_eff * delta).sqrt();
    let f_el = c.normal_factor * sqrt_rd * delta;
    let vn = v_rel.dot(normal);
    // sqrt(m* k) for both stiffnesses share the factor sqrt(m* sqrt(R* delta)).
    let root = (m_eff * sqrt_rd).sqrt();
    let fn_mag = (f_el + c.normal_damping_factor * root * vn).max(0.0);
    let vt = v_rel - normal * vn;
    let mut xi = *history;
    xi -= normal * xi.dot(normal);
    xi += vt * dt;
    let kt = c.tangential_factor * sqrt_rd;
    let damp_t = c.tangential_damping_factor * root;
    let mut ft = -(xi * kt) - vt * damp_t;
    let limit = friction * fn_mag;
    let ft2 = ft.norm_squared();
    // Sliding (then `ft2 > 0`): one reciprocal of `kt` for the spring's three components.
    if ft2 > limit * limit {
        ft *= limit / ft2.sqrt();
        xi = if kt > 0.0 {
            ft * (-1.0 / kt)
        } else {
            Vector::zeros()
        };
    }
    *history = xi;
    let energy = if want_energy {
        0.4 * f_el * delta + 0.5 * kt * xi.norm_squared()
    } else {
        0.0
    };
    ContactForce {
        force: ft - normal * fn_mag,
        energy,
    }
}
