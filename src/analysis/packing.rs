//! Packing fraction of an upright cylindrical region, counted by sphere volume and by the
//! real particles' solid volume.
//!
//! Two volumes per shape: the *union* volume of the clump's spheres (overlaps once, from the
//! engine's mass properties) and the *solid* volume of the real particle ([`solid_volume`]):
//! the built-in Z family and rod of n touching spheres of diameter d stand for a rod of
//! diameter d and length n d with flat ends, π d²/4 · n d (SPEC §1: a Z of 22 spheres has the
//! volume of the 22d rod); a "sphere" is itself; a custom shape is its union volume.
//!
//! Each sphere contributes its volume inside the region. The cuts by the bottom and top planes
//! are exact (spherical caps); a sphere crossing the curved wall is integrated over height:
//! the horizontal slice at height u is a disk of radius ρ(u) = sqrt(r² − u²) whose overlap
//! with the region's disk is the exact lens area of two circles. The integrand is smooth
//! between the heights where ρ = |R − e| or ρ = R + e (e: the sphere centre's distance from
//! the axis), so the range is split there and each piece is integrated by a fixed 20-point
//! Gauss-Legendre rule after the substitution u = a + (b − a)(1 − cos φ)/2, which removes the
//! square-root behaviour at the split points. Tests put the error below 1e-10 of the sphere's
//! volume against the analytic volume of a sphere pierced by a coaxial cylinder, and check the
//! planar limit against a spherical cap.
//!
//! Each body's sphere volumes are scaled by (union volume / Σ sphere volumes) so that its
//! overlaps count once; its solid contribution is its included fraction (Σ inside / Σ
//! sphere volumes) times its solid volume. Both are divided by the region's volume.

use super::error::AnalysisError;
use super::geometry::{shape_family, ShapeFamily};
use crate::dem::pour::CylinderRegion;
use crate::dem::shape::SphereSpec;
use crate::math::{Real, Rotation, Vector};
use std::f64::consts::PI;

/// Number of Gauss-Legendre points per smooth piece of a wall-crossing sphere.
pub const QUADRATURE_POINTS: usize = 20;

/// Volumes of one particle template.
#[derive(Clone, Debug, PartialEq)]
pub struct PackingTemplate {
    /// Spheres in the body frame [m] (the frame of the bodies' positions and orientations).
    pub spheres: Vec<SphereSpec>,
    /// Volume of the union of the spheres [m³].
    pub union_volume: Real,
    /// Volume of the real particle [m³] ([`solid_volume`]).
    pub solid_volume: Real,
}

impl PackingTemplate {
    /// A template named `shape_name` with its union volume [m³]; the solid volume from
    /// [`solid_volume`].
    pub fn new(shape_name: &str, spheres: Vec<SphereSpec>, union_volume: Real) -> Self {
        let solid_volume = solid_volume(shape_name, &spheres, union_volume);
        PackingTemplate {
            spheres,
            union_volume,
            solid_volume,
        }
    }
}

/// One body: its template, position [m] and orientation (body → world).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PackedBody {
    /// Index into the templates.
    pub template: usize,
    /// Position of the body frame's origin [m].
    pub position: Vector,
    /// Orientation, body frame → world frame.
    pub orientation: Rotation,
}

/// Packing fractions of a region.
#[derive(Clone, Debug, PartialEq)]
pub struct PackingFraction {
    /// Union-of-spheres volume inside / region volume [-].
    pub spheres: Real,
    /// Solid (real-particle) volume inside / region volume [-].
    pub solid: Real,
    /// Volume of the region [m³].
    pub region_volume: Real,
    /// Bodies with some volume inside.
    pub bodies_touching: usize,
    /// Bodies cut by the region's boundary (partly inside).
    pub bodies_cut: usize,
}

/// The real particle's volume [m³] (see the module docs): for a Z-family shape or rod whose
/// spheres share one radius, n π d³/4; for "sphere" (one sphere), 4π r³/3; otherwise
/// `union_volume`.
pub fn solid_volume(shape_name: &str, spheres: &[SphereSpec], union_volume: Real) -> Real {
    let equal = spheres
        .first()
        .is_some_and(|s0| spheres.iter().all(|s| s.radius == s0.radius));
    match shape_family(shape_name) {
        ShapeFamily::ZFamily | ShapeFamily::Rod if equal => {
            let d = 2.0 * spheres[0].radius;
            PI * d * d / 4.0 * d * spheres.len() as Real
        }
        ShapeFamily::Sphere if spheres.len() == 1 => 4.0 / 3.0 * PI * spheres[0].radius.powi(3),
        _ => union_volume,
    }
}

/// Packing fractions of `region` for `bodies` of the given `templates`.
pub fn packing_fraction(
    region: &CylinderRegion,
    templates: &[PackingTemplate],
    bodies: &[PackedBody],
) -> Result<PackingFraction, AnalysisError> {
    let region_volume = region.volume();
    if !(region.radius > 0.0 && region.height > 0.0 && region_volume.is_finite()) {
        return Err(AnalysisError::InvalidParameter {
            name: "region volume",
            value: region_volume,
            reason: "the region needs a finite, positive radius and height",
        });
    }
    let rule = GaussLegendre::new(QUADRATURE_POINTS);
    let mut scale = Vec::with_capacity(templates.len());
    for (i, t) in templates.iter().enumerate() {
        let sum: Real = t
            .spheres
            .iter()
            .map(|s| 4.0 / 3.0 * PI * s.radius.powi(3))
            .sum();
        if !(sum > 0.0 && t.union_volume.is_finite() && t.solid_volume.is_finite()) {
            return Err(AnalysisError::NonFinite {
                what: "template volume",
                index: i,
            });
        }
        scale.push(sum);
    }
    let (mut spheres, mut solid) = (0.0, 0.0);
    let (mut touching, mut cut) = (0, 0);
    for (index, b) in bodies.iter().enumerate() {
        let t = templates
            .get(b.template)
            .ok_or(AnalysisError::IndexOutOfRange {
                what: "template",
                index: b.template,
                len: templates.len(),
            })?;
        if !b.position.iter().all(|v| v.is_finite()) {
            return Err(AnalysisError::NonFinite {
                what: "body position",
                index,
            });
        }
        let inside: Real = t
            .spheres
            .iter()
            .map(|s| {
                let c = b.position + b.orientation * s.centre;
                volume_in_cylinder(region, c, s.radius, &rule)
            })
            .sum();
        let fraction = inside / scale[b.template];
        if fraction > 0.0 {
            touching += 1;
            if fraction < 1.0 - 1e-12 {
                cut += 1;
            }
        }
        spheres += fraction * t.union_volume;
        solid += fraction * t.solid_volume;
    }
    Ok(PackingFraction {
        spheres: spheres / region_volume,
        solid: solid / region_volume,
        region_volume,
        bodies_touching: touching,
        bodies_cut: cut,
    })
}

/// Volume [m³] of the sphere of `radius` [m] at `centre` [m] inside `region`.
pub fn sphere_volume_in_cylinder(region: &CylinderRegion, centre: Vector, radius: Real) -> Real {
    volume_in_cylinder(
        region,
        centre,
        radius,
        &GaussLegendre::new(QUADRATURE_POINTS),
    )
}

fn volume_in_cylinder(region: &CylinderRegion, c: Vector, r: Real, rule: &GaussLegendre) -> Real {
    let d = c - region.base;
    let ulo = (-r).max(-d.z);
    let uhi = r.min(region.height - d.z);
    if !(uhi > ulo && r > 0.0) {
        return 0.0;
    }
    let big = region.radius;
    let e = d.x.hypot(d.y);
    if e + r <= big {
        // Whole slices inside: π ∫ (r² − u²) du.
        let prim = |u: Real| PI * (r * r * u - u * u * u / 3.0);
        return prim(uhi) - prim(ulo);
    }
    if e - r >= big {
        return 0.0;
    }
    let mut cuts = vec![ulo, uhi];
    for rho in [(big - e).abs(), big + e] {
        if rho < r {
            let u = (r * r - rho * rho).sqrt();
            cuts.extend([-u, u].into_iter().filter(|&v| v > ulo && v < uhi));
        }
    }
    cuts.sort_by(Real::total_cmp);
    let slice = |u: Real| lens_area((r * r - u * u).max(0.0).sqrt(), big, e);
    cuts.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let half = 0.5 * (b - a);
            // u = a + (b − a)(1 − cos φ)/2, du = (b − a)/2 sin φ dφ, φ ∈ [0, π].
            rule.integrate(0.0, PI, |phi| {
                slice(a + half * (1.0 - phi.cos())) * half * phi.sin()
            })
        })
        .sum()
}

/// Area of the intersection of a disk of radius `a` and one of radius `big` whose centres are
/// `e` apart (written with factored sagittas, so that a huge `big` loses no digits).
fn lens_area(a: Real, big: Real, e: Real) -> Real {
    if a <= 0.0 || e >= a + big {
        return 0.0;
    }
    if e <= (big - a).abs() {
        let m = a.min(big);
        return PI * m * m;
    }
    // Sagittas of the two circular segments that make up the lens.
    let h_small = (big - e + a) * (big + e - a) / (2.0 * e);
    let h_big = (a - e + big) * (a + e - big) / (2.0 * e);
    segment(a, h_small) + segment(big, h_big)
}

/// Area of the segment of height `h` (0..=2c) of a circle of radius `c`.
fn segment(c: Real, h: Real) -> Real {
    let h = h.clamp(0.0, 2.0 * c);
    let half_chord = (h * (2.0 * c - h)).sqrt();
    let theta = half_chord.atan2(c - h); // half the central angle
    let x = 2.0 * theta;
    // c²/2 (x − sin x), by its series where x is small (no cancellation).
    let x_minus_sin = if x < 0.02 {
        let x2 = x * x;
        x * x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0)))
    } else {
        x - x.sin()
    };
    0.5 * c * c * x_minus_sin
}

/// A Gauss-Legendre rule on [−1, 1] (nodes by Newton iteration on P_n).
struct GaussLegendre {
    nodes: Vec<Real>,
    weights: Vec<Real>,
}

impl GaussLegendre {
    fn new(n: usize) -> Self {
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        for i in 0..n {
            let mut x = (PI * (i as Real + 0.75) / (n as Real + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (p, d) = legendre(n, x);
                dp = d;
                let dx = p / d;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            let (_, d) = legendre(n, x);
            dp = if d != 0.0 { d } else { dp };
            nodes[i] = x;
            weights[i] = 2.0 / ((1.0 - x * x) * dp * dp);
        }
        GaussLegendre { nodes, weights }
    }

    fn integrate(&self, lo: Real, hi: Real, f: impl Fn(Real) -> Real) -> Real {
        let (m, h) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        self.nodes
            .iter()
            .zip(&self.weights)
            .map(|(&x, &w)| w * f(m + h * x))
            .sum::<Real>()
            * h
    }
}

/// P_n(x) and P_n'(x).
fn legendre(n: usize, x: Real) -> (Real, Real) {
    let (mut p0, mut p1) = (1.0, x);
    for k in 2..=n {
        let p2 = ((2 * k - 1) as Real * x * p1 - (k - 1) as Real * p0) / k as Real;
        p0 = p1;
        p1 = p2;
    }
    let d = n as Real * (x * p1 - p0) / (x * x - 1.0);
    (p1, d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::shape::Shape;
    use crate::math::{identity_rotation, vector};

    fn region(radius: Real, z0: Real, z1: Real) -> CylinderRegion {
        CylinderRegion {
            base: vector(0.0, 0.0, z0),
            radius,
            height: z1 - z0,
        }
    }

    fn ball(r: Real) -> Real {
        4.0 / 3.0 * PI * r * r * r
    }

    #[test]
    fn quadrature_rule_is_exact_for_polynomials() {
        let g = GaussLegendre::new(QUADRATURE_POINTS);
        let w: Real = g.weights.iter().sum();
        assert!((w - 2.0).abs() < 1e-14);
        let i = g.integrate(0.0, 2.0, |x| x.powi(39));
        assert!((i / (2.0_f64.powi(40) / 40.0) - 1.0).abs() < 1e-13);
    }

    #[test]
    fn sphere_pierced_by_a_coaxial_cylinder_matches_the_analytic_volume() {
        // V = 4π/3 (r³ − (r² − R²)^{3/2}) for R < r.
        let r = 1.0;
        for big in [0.1, 0.5, 0.9, 0.999] {
            let v = sphere_volume_in_cylinder(&region(big, -5.0, 5.0), Vector::zeros(), r);
            let exact = 4.0 / 3.0 * PI * (r * r * r - (r * r - big * big).powf(1.5));
            assert!(
                (v - exact).abs() < 1e-10 * ball(r),
                "R = {big}: {v} vs {exact}"
            );
        }
    }

    #[test]
    fn a_huge_cylinder_cuts_like_a_plane() {
        // Centre on the wall: half; centre 0.3 r outside: a cap of height 0.7 r.
        let (r, big) = (1.0, 1e7);
        let on = sphere_volume_in_cylinder(&region(big, -5.0, 5.0), vector(big, 0.0, 0.0), r);
        assert!((on / ball(r) - 0.5).abs() < 1e-6, "{}", on / ball(r));
        let h = 0.7 * r;
        let cap = PI * h * h * (3.0 * r - h) / 3.0;
        let out =
            sphere_volume_in_cylinder(&region(big, -5.0, 5.0), vector(0.0, big + 0.3 * r, 0.0), r);
        assert!((out / cap - 1.0).abs() < 1e-6, "{} vs {}", out, cap);
        // A small offset sphere across the wall: inside + outside (complement) = whole.
        let reg = region(2.0, -5.0, 5.0);
        let inside = sphere_volume_in_cylinder(&reg, vector(1.7, 0.4, 0.1), 0.8);
        let big_reg = region(20.0, -5.0, 5.0);
        let whole = sphere_volume_in_cylinder(&big_reg, vector(1.7, 0.4, 0.1), 0.8);
        assert!((whole - ball(0.8)).abs() < 1e-14);
        assert!(inside > 0.0 && inside < whole);
    }

    #[test]
    fn planes_cut_exact_caps() {
        let reg = region(10.0, 0.0, 10.0);
        let half = sphere_volume_in_cylinder(&reg, Vector::zeros(), 1.0);
        assert!((half - 0.5 * ball(1.0)).abs() < 1e-15);
        let top = sphere_volume_in_cylinder(&reg, vector(0.0, 0.0, 10.5), 1.0);
        let h = 0.5;
        assert!((top - PI * h * h * (3.0 - h) / 3.0).abs() < 1e-14);
        // Half across a plane and centred on the curved wall: a quarter.
        let q = sphere_volume_in_cylinder(&region(1e7, 0.0, 10.0), vector(1e7, 0.0, 0.0), 1.0);
        assert!((q / ball(1.0) - 0.25).abs() < 1e-6);
    }

    /// Bodies of one sphere of diameter 1 at the given centres.
    fn lattice_fraction(centres: &[Vector], reg: &CylinderRegion) -> PackingFraction {
        let sphere = Shape::sphere(1.0);
        let t = PackingTemplate::new("sphere", sphere.spheres.clone(), ball(0.5));
        let bodies: Vec<PackedBody> = centres
            .iter()
            .map(|&p| PackedBody {
                template: 0,
                position: p,
                orientation: identity_rotation(),
            })
            .collect();
        packing_fraction(reg, &[t], &bodies).unwrap()
    }

    /// Mean packing fraction over a k × k grid of axis offsets spanning one lattice period
    /// `period` in x and y: averaging over the region's position removes the boundary's
    /// uneven sampling of the lattice (the exact average over all offsets is the density).
    fn offset_average(centres: &[Vector], radius: Real, z1: Real, period: Real) -> Real {
        let k = 4;
        let mut sum = 0.0;
        for i in 0..k {
            for j in 0..k {
                let mut reg = region(radius, 0.0, z1);
                reg.base.x = period * (i as Real + 0.5) / k as Real;
                reg.base.y = period * (j as Real + 0.5) / k as Real;
                sum += lattice_fraction(centres, &reg).spheres;
            }
        }
        sum / (k * k) as Real
    }

    #[test]
    fn simple_cubic_lattice_gives_pi_over_six() {
        let n = 13;
        let mut c = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                for k in -1..=13 {
                    c.push(vector(i as Real, j as Real, k as Real));
                }
            }
        }
        // z planes through layers of centres cut exact halves; a single position is off by
        // the wall's uneven sampling of the lattice (3e-3 here), the offset average is not.
        let one = lattice_fraction(&c, &region(10.3, 0.0, 12.0));
        assert_eq!(one.spheres, one.solid);
        assert!(one.bodies_cut > 0);
        assert!((one.spheres / (PI / 6.0) - 1.0).abs() < 1e-2);
        let mean = offset_average(&c, 10.3, 12.0, 1.0);
        assert!((mean / (PI / 6.0) - 1.0).abs() < 1e-4, "{mean}");
    }

    #[test]
    fn close_packing_gives_pi_over_three_root_two() {
        // FCC (same density as HCP): cube side √2 d, four spheres per cube.
        let a = 2.0_f64.sqrt();
        let basis = [
            vector(0.0, 0.0, 0.0),
            vector(0.5, 0.5, 0.0),
            vector(0.5, 0.0, 0.5),
            vector(0.0, 0.5, 0.5),
        ];
        let mut c = Vec::new();
        for i in -9..=9 {
            for j in -9..=9 {
                for k in -1..=7 {
                    for b in &basis {
                        c.push((vector(i as Real, j as Real, k as Real) + b) * a);
                    }
                }
            }
        }
        let exact = PI / (3.0 * 2.0_f64.sqrt());
        let mean = offset_average(&c, 10.0, 6.0 * a, a);
        assert!((mean / exact - 1.0).abs() < 1e-4, "{mean} vs {exact}");
    }

    #[test]
    fn overlaps_count_once_and_solid_uses_the_rod_volume() {
        // Two unit spheres 1 apart: union = 2 V − lens, lens = π (4r + d)(2r − d)²/12.
        let spheres = vec![
            SphereSpec::new(Vector::zeros(), 1.0),
            SphereSpec::new(Vector::x(), 1.0),
        ];
        let lens = PI * (4.0 + 1.0) * 1.0 / 12.0;
        let union = 2.0 * ball(1.0) - lens;
        let t = PackingTemplate::new("pair", spheres, union);
        assert_eq!(t.solid_volume, union);
        let body = PackedBody {
            template: 0,
            position: vector(0.0, 0.0, 5.0),
            orientation: identity_rotation(),
        };
        let reg = region(10.0, 0.0, 10.0);
        let p = packing_fraction(&reg, &[t], &[body]).unwrap();
        assert!((p.spheres * reg.volume() - union).abs() < 1e-12);
        let z = Shape::z(1.3e-3);
        let v = solid_volume(&z.name, &z.spheres, 0.0);
        assert!((v / (22.0 * PI * 1.3e-3_f64.powi(3) / 4.0) - 1.0).abs() < 1e-14);
        let s = Shape::sphere(2.0);
        assert!((solid_volume("sphere", &s.spheres, 0.0) - ball(1.0)).abs() < 1e-14);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let t = PackingTemplate::new("sphere", Shape::sphere(1.0).spheres, ball(0.5));
        let body = PackedBody {
            template: 1,
            position: Vector::zeros(),
            orientation: identity_rotation(),
        };
        assert!(
            packing_fraction(&region(1.0, 0.0, 1.0), std::slice::from_ref(&t), &[body]).is_err()
        );
        assert!(packing_fraction(&region(0.0, 0.0, 1.0), &[t], &[]).is_err());
    }
}
