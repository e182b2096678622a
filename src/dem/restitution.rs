//! Restitution-calibrated damping of the Hertz normal law.
//!
//! The normal force on a contact of overlap `delta` and approach speed `v = d(delta)/dt` is
//!
//! ```text
//! F = max(0,  K delta^(3/2)  +  alpha sqrt(m* K) delta^(1/4) v),   K = 4/3 E* sqrt(R*)
//! ```
//!
//! the non-linear viscous damping of Tsuji, Tanaka & Ishida (*Powder Technol.* 71, 1992,
//! 239) that EDEM, LIGGGHTS and LAMMPS (`damping tsuji`) use. The `max(0, .)` keeps the
//! force from ever becoming attractive. Scaling `delta = L x`, `t = T tau` with
//! `T = (m*/(K v0^(1/2)))^(2/5)` and `L = v0 T` turns the equation of motion into
//!
//! ```text
//! x'' = -max(0, x^(3/2) + alpha x^(1/4) x'),   x(0) = 0, x'(0) = 1,
//! ```
//!
//! which contains no parameter but `alpha`: the coefficient of restitution `e = -x'(end)` is
//! independent of impact speed, masses, radii and moduli. The usual closed forms
//! (`alpha = sqrt(5) * -ln e / sqrt(ln^2 e + pi^2)`, from the linear spring) miss `e` by
//! several percent, and the force clamp moves it further. So the engine solves this
//! dimensionless problem numerically (classical RK4 with a fine step and the end of contact
//! located by interpolation, relative accuracy ~1e-7) and inverts `e(alpha)` by bisection:
//! a simulated impact then gives back the `e` it was given, up to its own time-step error.

use crate::math::Real;

/// Coefficient of restitution of the dimensionless damped Hertz impact with damping ratio
/// `alpha` [-].
pub fn restitution_for_damping_ratio(alpha: Real) -> Real {
    // State (x, v); acceleration with the no-attraction clamp.
    let acc = |x: Real, v: Real| -> Real {
        let xp = x.max(0.0);
        -(xp * xp.sqrt() + alpha * xp.sqrt().sqrt() * v).max(0.0)
    };
    let h = 1.0e-4;
    let (mut x, mut v) = (0.0, 1.0);
    let mut t = 0.0;
    loop {
        let (k1x, k1v) = (v, acc(x, v));
        let (k2x, k2v) = (v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v));
        let (k3x, k3v) = (v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v));
        let (k4x, k4v) = (v + h * k3v, acc(x + h * k3x, v + h * k3v));
        let xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        t += h;
        if xn <= 0.0 && t > h {
            // Contact ends between the two states: interpolate the speed at x = 0.
            let s = x / (x - xn);
            return -(v + s * (vn - v));
        }
        // Fully damped: the particles stick (x stalls with v ~ 0).
        if vn.abs() < 1e-9 && acc(xn, vn).abs() < 1e-12 {
            return 0.0;
        }
        x = xn;
        v = vn;
        if t > 1.0e3 {
            return 0.0;
        }
    }
}

/// Damping ratio `alpha` [-] that gives the coefficient of restitution `e` in (0, 1].
///
/// `e >= 1` gives 0 (no damping). Results are memoised per distinct `e`.
pub fn damping_ratio_for_restitution(e: Real) -> Real {
    if e >= 1.0 {
        return 0.0;
    }
    // The inversion costs a few million RK4 steps: memoise per distinct e.
    static CACHE: std::sync::Mutex<Vec<(u64, Real)>> = std::sync::Mutex::new(Vec::new());
    if let Ok(cache) = CACHE.lock() {
        if let Some(&(_, a)) = cache.iter().find(|(k, _)| *k == e.to_bits()) {
            return a;
        }
    }
    let a = invert(e);
    if let Ok(mut cache) = CACHE.lock() {
        cache.push((e.to_bits(), a));
    }
    a
}

fn invert(e: Real) -> Real {
    let e = e.max(1e-3);
    // e(alpha) is decreasing: bracket, then bisect.
    let mut lo = 0.0;
    let mut hi = 1.0;
    while restitution_for_damping_ratio(hi) > e {
        lo = hi;
        hi *= 2.0;
        if hi > 1e4 {
            return hi;
        }
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if restitution_for_damping_ratio(mid) > e {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-9 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undamped_impact_is_elastic() {
        assert!((restitution_for_damping_ratio(0.0) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn calibration_inverts() {
        for &e in &[0.2, 0.5, 0.9] {
            let a = damping_ratio_for_restitution(e);
            assert!(
                (restitution_for_damping_ratio(a) - e).abs() < 1e-6,
                "e = {e}, alpha = {a}"
            );
        }
    }

    #[test]
    fn more_damping_less_bounce() {
        let e1 = restitution_for_damping_ratio(0.3);
        let e2 = restitution_for_damping_ratio(0.6);
        assert!(e2 < e1 && e1 < 1.0);
    }
}
