//! Particle shapes: named rigid lists of spheres.
//!
//! A [`Shape`] is a named, rigid list of spheres: the Z family (U, Z90, Z), the rod, the
//! plain sphere, or a user list checked by [`Shape::custom`]. The mass properties of a shape
//! (volume, mass, centre of mass and principal inertia of the *union* of its spheres) and the
//! [`BodyTemplate`](super::mass::BodyTemplate) the engine instantiates are computed in
//! [`super::mass`], which builds on this module (not the other way round).
//!
//! A pair whose centres are closer than `(r₁ + r₂)(1 + 1e-9)` touches, and joins the clump
//! for [`Shape::custom`].

use crate::math::{Real, Vector};
use std::f64::consts::PI;

/// Relative tolerance on `r₁ + r₂` for "touching" (and, below it, "overlapping").
pub(crate) const TOUCH_TOLERANCE: Real = 1e-9;

/// One sphere of a clump, in the clump's own frame. `centre` [m], `radius` [m].
///
/// Serialised as `{ centre = [x, y, z], radius = r }`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SphereSpec {
    /// Centre of the sphere [m] in the clump's frame.
    #[serde(with = "vector_as_array")]
    pub centre: Vector,
    /// Radius [m].
    pub radius: Real,
}

impl SphereSpec {
    /// A sphere of `radius` [m] at `centre` [m].
    pub fn new(centre: Vector, radius: Real) -> SphereSpec {
        SphereSpec { centre, radius }
    }
}

/// Serde for a [`Vector`] as a plain `[x, y, z]` array (independent of nalgebra's features).
mod vector_as_array {
    use crate::math::{Real, Vector};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Vector, s: S) -> Result<S::Ok, S::Error> {
        [v.x, v.y, v.z].serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vector, D::Error> {
        let [x, y, z] = <[Real; 3]>::deserialize(d)?;
        Ok(Vector::new(x, y, z))
    }
}

/// Why a sphere list is not a valid shape. Every variant names the shape; sphere indices
/// count from 0 in the list as given.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ShapeError {
    /// The list has no spheres.
    #[error("shape `{name}` has no spheres")]
    Empty {
        /// Name of the shape.
        name: String,
    },
    /// A centre coordinate or radius is NaN or infinite.
    #[error("shape `{name}`: sphere {index} has a non-finite {field} ({value})")]
    NonFinite {
        /// Name of the shape.
        name: String,
        /// Index of the offending sphere.
        index: usize,
        /// Which value: "centre.x", "centre.y", "centre.z" or "radius".
        field: &'static str,
        /// The value [m].
        value: Real,
    },
    /// A radius is zero or negative.
    #[error("shape `{name}`: sphere {index} has radius {radius} m; a radius must be > 0")]
    NonPositiveRadius {
        /// Name of the shape.
        name: String,
        /// Index of the offending sphere.
        index: usize,
        /// The radius given [m].
        radius: Real,
    },
    /// A sphere is not joined to sphere 0 by a chain of touching or overlapping spheres.
    #[error(
        "shape `{name}`: sphere {index} is not connected to sphere 0 (no chain of touching \
         or overlapping spheres joins them; smallest gap {gap} m)"
    )]
    Disconnected {
        /// Name of the shape.
        name: String,
        /// The first sphere not joined to sphere 0.
        index: usize,
        /// Smallest surface gap [m] between the spheres joined to sphere 0 and the rest.
        gap: Real,
    },
    /// [`Shape::builtin`] was given a name it does not know.
    #[error("unknown built-in shape `{name}` (expected one of: z, u, z90, rod, sphere)")]
    UnknownBuiltin {
        /// The name given.
        name: String,
    },
}

/// A particle shape: a named rigid list of spheres (any frame; not necessarily centred).
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// Name used in scene files, logs and recordings.
    pub name: String,
    /// The spheres [m], in the shape's own frame.
    pub spheres: Vec<SphereSpec>,
}

impl Shape {
    /// The Z family for sphere diameter `d` [m] and arm angle `gamma` [rad].
    ///
    /// A backbone of 12 touching spheres along +x (centres `0, d, ..., 11d`; spheres 0..=11),
    /// and at each end an arm of 5 more touching spheres (arm length `6d` counting the shared
    /// corner sphere), perpendicular to the backbone: arm 1 (spheres 12..=16, at x = 0) along
    /// +y, arm 2 (spheres 17..=21, at x = 11d) along +y rotated by `gamma` about +x, i.e.
    /// `(0, cos γ, sin γ)`. U: `gamma = 0`, Z90: `gamma = π/2`, Z: `gamma = π`. 22 spheres.
    /// Named "u", "z90", "z" for those angles, else `zfamily(gamma=...)`.
    ///
    /// # Panics
    /// If `d` is not finite and positive, or `gamma` is not finite.
    pub fn z_family(d: Real, gamma: Real) -> Shape {
        check_diameter(d);
        assert!(
            gamma.is_finite(),
            "arm angle gamma must be finite, got {gamma}"
        );
        let r = 0.5 * d;
        // Snap the rounding residue of cos/sin at multiples of pi/2 so that Z is exactly
        // centrosymmetric and Z90 exactly planar per arm.
        let snap = |v: Real| if v.abs() < 1e-15 { 0.0 } else { v };
        let (sin, cos) = gamma.sin_cos();
        let arm2 = Vector::new(0.0, snap(cos), snap(sin));
        let end = Vector::new(11.0 * d, 0.0, 0.0);
        let mut spheres: Vec<SphereSpec> = (0..12)
            .map(|i| SphereSpec::new(Vector::new(i as Real * d, 0.0, 0.0), r))
            .collect();
        spheres.extend((1..=5).map(|k| SphereSpec::new(Vector::y() * (k as Real * d), r)));
        spheres.extend((1..=5).map(|k| SphereSpec::new(end + arm2 * (k as Real * d), r)));
        let name = if gamma == 0.0 {
            "u".to_string()
        } else if gamma == PI / 2.0 {
            "z90".to_string()
        } else if gamma == PI {
            "z".to_string()
        } else {
            format!("zfamily(gamma={gamma})")
        };
        Shape { name, spheres }
    }

    /// The Z: [`Shape::z_family`] with `gamma = π`; sphere diameter `d` [m].
    pub fn z(d: Real) -> Shape {
        Shape::z_family(d, PI)
    }

    /// The U: [`Shape::z_family`] with `gamma = 0`; sphere diameter `d` [m].
    pub fn u(d: Real) -> Shape {
        Shape::z_family(d, 0.0)
    }

    /// The Z90: [`Shape::z_family`] with `gamma = π/2`; sphere diameter `d` [m].
    pub fn z90(d: Real) -> Shape {
        Shape::z_family(d, PI / 2.0)
    }

    /// Straight rod of 22 touching spheres of diameter `d` [m] along +x (centres `0..=21 d`;
    /// length `22d`, the volume of a Z). Named "rod".
    ///
    /// # Panics
    /// If `d` is not finite and positive.
    pub fn rod(d: Real) -> Shape {
        check_diameter(d);
        let spheres = (0..22)
            .map(|i| SphereSpec::new(Vector::new(i as Real * d, 0.0, 0.0), 0.5 * d))
            .collect();
        Shape {
            name: "rod".to_string(),
            spheres,
        }
    }

    /// One sphere of diameter `d` [m] at the origin. Named "sphere".
    ///
    /// # Panics
    /// If `d` is not finite and positive.
    pub fn sphere(d: Real) -> Shape {
        check_diameter(d);
        let spheres = vec![SphereSpec::new(Vector::zeros(), 0.5 * d)];
        Shape {
            name: "sphere".to_string(),
            spheres,
        }
    }

    /// A built-in shape by name ("z", "u", "z90", "rod", "sphere"), sphere diameter `d` [m].
    pub fn builtin(name: &str, d: Real) -> Result<Shape, ShapeError> {
        match name {
            "z" => Ok(Shape::z(d)),
            "u" => Ok(Shape::u(d)),
            "z90" => Ok(Shape::z90(d)),
            "rod" => Ok(Shape::rod(d)),
            "sphere" => Ok(Shape::sphere(d)),
            _ => Err(ShapeError::UnknownBuiltin {
                name: name.to_string(),
            }),
        }
    }

    /// A user-defined sphere list [m], checked: not empty, all values finite, radii > 0, and
    /// (for more than one sphere) connected: every sphere is joined to sphere 0 by a chain of
    /// touching (relative tolerance 1e-9 on `r₁ + r₂`) or overlapping spheres.
    pub fn custom(name: &str, spheres: Vec<SphereSpec>) -> Result<Shape, ShapeError> {
        let name_owned = || name.to_string();
        if spheres.is_empty() {
            return Err(ShapeError::Empty { name: name_owned() });
        }
        for (index, s) in spheres.iter().enumerate() {
            let fields = [
                ("centre.x", s.centre.x),
                ("centre.y", s.centre.y),
                ("centre.z", s.centre.z),
                ("radius", s.radius),
            ];
            if let Some(&(field, value)) = fields.iter().find(|(_, v)| !v.is_finite()) {
                return Err(ShapeError::NonFinite {
                    name: name_owned(),
                    index,
                    field,
                    value,
                });
            }
            if s.radius <= 0.0 {
                let radius = s.radius;
                return Err(ShapeError::NonPositiveRadius {
                    name: name_owned(),
                    index,
                    radius,
                });
            }
        }
        let gap =
            |a: &SphereSpec, b: &SphereSpec| (a.centre - b.centre).norm() - (a.radius + b.radius);
        let joined = |a: &SphereSpec, b: &SphereSpec| {
            (a.centre - b.centre).norm() <= (a.radius + b.radius) * (1.0 + TOUCH_TOLERANCE)
        };
        let mut reached = vec![false; spheres.len()];
        reached[0] = true;
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            for j in 0..spheres.len() {
                if !reached[j] && joined(&spheres[i], &spheres[j]) {
                    reached[j] = true;
                    stack.push(j);
                }
            }
        }
        if let Some(index) = reached.iter().position(|&r| !r) {
            let mut smallest = Real::INFINITY;
            for (a, _) in spheres.iter().zip(&reached).filter(|(_, &r)| r) {
                for (b, _) in spheres.iter().zip(&reached).filter(|(_, &r)| !r) {
                    smallest = smallest.min(gap(a, b));
                }
            }
            return Err(ShapeError::Disconnected {
                name: name_owned(),
                index,
                gap: smallest,
            });
        }
        Ok(Shape {
            name: name.to_string(),
            spheres,
        })
    }

    /// Smallest sphere radius [m] (infinite for an empty list).
    pub fn min_radius(&self) -> Real {
        self.spheres
            .iter()
            .map(|s| s.radius)
            .fold(Real::INFINITY, Real::min)
    }
}

fn check_diameter(d: Real) {
    assert!(
        d.is_finite() && d > 0.0,
        "sphere diameter must be finite and > 0, got {d} m"
    );
}
#[cfg(test)]
mod tests {
    //! Shape geometry and the checks of user lists; the mass properties are tested in
    //! `super::super::mass`.
    use super::*;

    const D: Real = 1.3e-3;

    fn rel(a: Real, b: Real) -> Real {
        (a - b).abs() / b.abs()
    }

    fn sph(x: Real, y: Real, z: Real, r: Real) -> SphereSpec {
        SphereSpec::new(Vector::new(x, y, z), r)
    }

    #[test]
    fn z_family_geometry() {
        for (shape, gamma) in [
            (Shape::u(D), 0.0),
            (Shape::z90(D), PI / 2.0),
            (Shape::z(D), PI),
            (Shape::z_family(D, 1.0), 1.0),
            (Shape::z_family(D, 2.5), 2.5),
        ] {
            let c: Vec<Vector> = shape.spheres.iter().map(|s| s.centre).collect();
            assert_eq!(c.len(), 22);
            // Chains of touching spheres: backbone 0..=11, arm 1 from 0, arm 2 from 11.
            let chains = [
                (0..12).collect::<Vec<_>>(),
                [0].into_iter().chain(12..17).collect(),
                [11].into_iter().chain(17..22).collect(),
            ];
            for chain in &chains {
                for w in chain.windows(2) {
                    assert!(rel((c[w[1]] - c[w[0]]).norm(), D) < 1e-12);
                }
            }
            let arm1 = (c[16] - c[0]) / (5.0 * D);
            let arm2 = (c[21] - c[11]) / (5.0 * D);
            assert!(rel((c[11] - c[0]).norm(), 11.0 * D) < 1e-12);
            assert!(
                arm1.x.abs() < 1e-12 && arm2.x.abs() < 1e-12,
                "arms are perpendicular"
            );
            assert!((arm1.dot(&arm2).clamp(-1.0, 1.0).acos() - gamma).abs() < 1e-9);
            assert!(shape.spheres.iter().all(|s| s.radius == D / 2.0));
        }
        assert_eq!(Shape::z_family(D, 1.0).name, "zfamily(gamma=1)");
        assert_eq!(
            (Shape::u(D).name, Shape::z90(D).name),
            ("u".to_string(), "z90".to_string())
        );
    }

    #[test]
    fn custom_rejects_bad_lists_with_clear_messages() {
        let msg =
            |spheres: Vec<SphereSpec>| Shape::custom("blob", spheres).unwrap_err().to_string();
        assert_eq!(msg(vec![]), "shape `blob` has no spheres");
        assert_eq!(
            msg(vec![sph(0.0, 0.0, 0.0, 1.0), sph(Real::NAN, 0.0, 0.0, 1.0)]),
            "shape `blob`: sphere 1 has a non-finite centre.x (NaN)"
        );
        assert_eq!(
            msg(vec![sph(0.0, 0.0, Real::NEG_INFINITY, 1.0)]),
            "shape `blob`: sphere 0 has a non-finite centre.z (-inf)"
        );
        assert_eq!(
            msg(vec![sph(0.0, 0.0, 0.0, Real::INFINITY)]),
            "shape `blob`: sphere 0 has a non-finite radius (inf)"
        );
        assert_eq!(
            msg(vec![sph(0.0, 0.0, 0.0, 1.0), sph(1.0, 0.0, 0.0, -0.5)]),
            "shape `blob`: sphere 1 has radius -0.5 m; a radius must be > 0"
        );
        assert_eq!(
            msg(vec![sph(0.0, 0.0, 0.0, 0.0)]),
            "shape `blob`: sphere 0 has radius 0 m; a radius must be > 0"
        );
        let disconnected =
            "shape `blob`: sphere 1 is not connected to sphere 0 (no chain of touching \
                            or overlapping spheres joins them; smallest gap 1 m)";
        assert_eq!(
            msg(vec![sph(0.0, 0.0, 0.0, 1.0), sph(3.0, 0.0, 0.0, 1.0)]),
            disconnected
        );
        // Two touching pairs 6 m apart: each sphere touches another, but the list is split.
        let two_pairs = vec![
            sph(0.0, 0.0, 0.0, 1.0),
            sph(2.0, 0.0, 0.0, 1.0),
            sph(10.0, 0.0, 0.0, 1.0),
            sph(12.0, 0.0, 0.0, 1.0),
        ];
        let err = Shape::custom("blob", two_pairs).unwrap_err();
        assert_eq!(
            err,
            ShapeError::Disconnected {
                name: "blob".to_string(),
                index: 2,
                gap: 6.0
            }
        );
        // Touching within the 1e-9 relative tolerance joins; beyond it does not.
        assert!(Shape::custom(
            "ok",
            vec![sph(0.0, 0.0, 0.0, 1.0), sph(2.0 + 1e-9, 0.0, 0.0, 1.0)]
        )
        .is_ok());
        assert!(Shape::custom(
            "no",
            vec![sph(0.0, 0.0, 0.0, 1.0), sph(2.0 + 1e-8, 0.0, 0.0, 1.0)]
        )
        .is_err());
        assert!(Shape::custom("one", vec![sph(5.0, 0.0, 0.0, 1.0)]).is_ok());
        assert_eq!(
            Shape::builtin("q", D).unwrap_err().to_string(),
            "unknown built-in shape `q` (expected one of: z, u, z90, rod, sphere)"
        );
        assert_eq!(Shape::builtin("z90", D).unwrap(), Shape::z90(D));
    }

    #[test]
    fn sphere_spec_serialises_as_an_array() {
        let s = sph(1.0, -2.0, 0.5, 0.25);
        let text = toml::to_string(&s).unwrap();
        assert_eq!(text.trim(), "centre = [1.0, -2.0, 0.5]\nradius = 0.25");
        assert_eq!(toml::from_str::<SphereSpec>(&text).unwrap(), s);
    }
}
