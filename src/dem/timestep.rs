//! The stable time step and the analytic Hertz impact it is checked against.
//!
//! The explicit step of a DEM run is bounded by the fastest elastic wave through its smallest
//! sphere: the Rayleigh-wave transit time (Li, Xu & Thornton, *Powder Technol.* 160, 2005,
//! 219; the form EDEM documents)
//!
//! ```text
//! T_R = pi R sqrt(rho / G) / (0.1631 nu + 0.8766)
//! ```
//!
//! The engine uses a fraction of it, [`super::world::WorldParams::rayleigh_fraction`]
//! (default 0.2, EDEM's advice for coordination numbers of 4 and more; LAMMPS benches in
//! `shared/research` used 0.13). For clumps the limit is set by the clump-clump contact time,
//! which involves the clump mass and is longer (the research notes measured stability up to
//! ~1-2 T_R for Z clumps), so the default is conservative.

use crate::math::Real;

use super::material::Material;

/// Rayleigh time of a sphere of radius `radius` [m] of `material` [s].
pub fn rayleigh_time(radius: Real, material: &Material) -> Real {
    let g = material.shear_modulus();
    std::f64::consts::PI * radius * (material.density / g).sqrt()
        / (0.1631 * material.poisson + 0.8766)
}

/// Analytic elastic Hertz impact (Johnson, *Contact Mechanics*, sec. 11.4) of effective
/// mass `m_eff` [kg], effective radius `r_eff` [m], effective modulus `e_star` [Pa] at
/// relative normal speed `v` [m/s].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HertzImpact {
    /// Largest overlap [m]: `(15 m* v^2 / (16 E* sqrt(R*)))^(2/5)`.
    pub max_overlap: Real,
    /// Largest force [N]: `4/3 E* sqrt(R*) delta_max^(3/2)`.
    pub max_force: Real,
    /// Contact duration [s]: `2 delta_max / v * (2/5) B(2/5, 1/2) = 2.94328 delta_max / v`
    /// (the familiar `2.87 (m*^2 / (R* E*^2 v))^(1/5)`).
    pub duration: Real,
}

impl HertzImpact {
    /// The undamped impact.
    pub fn new(m_eff: Real, r_eff: Real, e_star: Real, v: Real) -> HertzImpact {
        let k = 4.0 / 3.0 * e_star * r_eff.sqrt();
        let max_overlap = (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4);
        // integral_0^1 dx / sqrt(1 - x^(5/2)) = (2/5) Gamma(2/5) Gamma(1/2) / Gamma(9/10) = 1.471638.
        let duration = 2.943_275_23 * max_overlap / v;
        HertzImpact {
            max_overlap,
            max_force: k * max_overlap.powf(1.5),
            duration,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rayleigh_time_of_the_bench_material() {
        // shared/research/peers-dem-bench.md: 3.85e-5 s at E = 10 MPa, 3.85e-6 s at 1 GPa.
        let m = Material {
            young: 1e7,
            poisson: 0.3,
            density: 1170.0,
            ..Material::default()
        };
        let t = rayleigh_time(0.65e-3, &m);
        assert!((t - 3.85e-5).abs() < 0.01e-5, "{t}");
    }
}
