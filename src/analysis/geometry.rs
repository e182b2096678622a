//! Particle axes from a template's sphere list: backbone axis, plane normal, arc coordinate.
//!
//! Conventions follow the sphere order of `dem::shape` (spheres in the body frame, any
//! origin). The Z family ("z", "u", "z90", "zfamily(...)", 22 spheres): spheres 0..=11 are the
//! backbone, arm 1 is 12..=16 growing from sphere 0, arm 2 is 17..=21 growing from sphere 11.
//! - backbone axis: Z family s₁₁ − s₀; "rod" (or any straight chain) last − first; none for a
//!   "sphere" or a bent custom shape. An axis has no sign.
//! - plane normal: for a Z-family shape whose arms are parallel (U) or antiparallel (Z) the
//!   particle is planar and its normal is backbone × arm 1 (arm 1 = s₁₆ − s₀); none for Z90,
//!   other arm angles, rods and spheres. "Parallel" means |â₁ × â₂| <= 1e-6.
//! - arc coordinate: the position along the particle from one tip to the other, s ∈ [0, 1],
//!   of a sphere's centre, counted in spheres: Z family, in order tip 1 = sphere 16, 15, ...,
//!   12, then 0, 1, ..., 11, then 17, ..., 21 = tip 2, so sphere at position p has s = p/21
//!   (0 and 1 are the arm tips, 5/21 and 16/21 the corners); rod (n spheres) s = i/(n − 1).

use crate::math::{Real, Vector};

/// Number of spheres of a Z-family shape.
pub const Z_FAMILY_SPHERES: usize = 22;

/// Tolerance on |â₁ × â₂| below which two arms count as parallel, and on the distance of a
/// centre from a chain's line (relative to its length) for a straight chain.
pub const PARALLEL_TOLERANCE: Real = 1e-6;

/// The kind of shape a template name denotes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeFamily {
    /// "z", "u", "z90" or "zfamily(...)".
    ZFamily,
    /// "rod".
    Rod,
    /// "sphere".
    Sphere,
    /// Any other (user-defined) name.
    Custom,
}

/// The family a shape name denotes.
pub fn shape_family(name: &str) -> ShapeFamily {
    match name {
        "z" | "u" | "z90" => ShapeFamily::ZFamily,
        "rod" => ShapeFamily::Rod,
        "sphere" => ShapeFamily::Sphere,
        _ if name.starts_with("zfamily(") => ShapeFamily::ZFamily,
        _ => ShapeFamily::Custom,
    }
}

/// Unit backbone axis in the body frame (sign arbitrary), or `None` where there is none (a
/// sphere, a bent custom shape, a Z-family name with fewer than 22 spheres).
pub fn backbone_axis(centres: &[Vector], shape_name: &str) -> Option<Vector> {
    match shape_family(shape_name) {
        ShapeFamily::ZFamily if centres.len() >= Z_FAMILY_SPHERES => unit(centres[11] - centres[0]),
        ShapeFamily::ZFamily | ShapeFamily::Sphere => None,
        ShapeFamily::Rod | ShapeFamily::Custom => straight_chain_axis(centres),
    }
}

/// Unit normal of a planar Z-family particle (U, Z) in the body frame, backbone × arm 1;
/// `None` for non-planar or non-Z-family shapes.
pub fn plane_normal(centres: &[Vector], shape_name: &str) -> Option<Vector> {
    if shape_family(shape_name) != ShapeFamily::ZFamily || centres.len() < Z_FAMILY_SPHERES {
        return None;
    }
    let backbone = unit(centres[11] - centres[0])?;
    let arm1 = unit(centres[16] - centres[0])?;
    let arm2 = unit(centres[21] - centres[11])?;
    if arm1.cross(&arm2).norm() > PARALLEL_TOLERANCE {
        return None;
    }
    unit(backbone.cross(&arm1))
}

/// Sphere indices in order along the particle from tip 1 to tip 2, or `None` for shapes
/// without a chain order (spheres, custom shapes, a Z-family name without 22 spheres).
pub fn arc_order(shape_name: &str, n_spheres: usize) -> Option<Vec<usize>> {
    match shape_family(shape_name) {
        ShapeFamily::ZFamily if n_spheres == Z_FAMILY_SPHERES => {
            Some((12..=16).rev().chain(0..=11).chain(17..=21).collect())
        }
        ShapeFamily::Rod if n_spheres >= 2 => Some((0..n_spheres).collect()),
        _ => None,
    }
}

/// Arc coordinate s ∈ [0, 1] of `sphere` along the particle (see the module docs), or `None`
/// when the shape has no chain order or the index is out of range.
pub fn arc_coordinate(shape_name: &str, n_spheres: usize, sphere: usize) -> Option<Real> {
    let order = arc_order(shape_name, n_spheres)?;
    let p = order.iter().position(|&i| i == sphere)?;
    Some(p as Real / (order.len() - 1) as Real)
}

/// last − first, normalised, when every centre lies on that line.
fn straight_chain_axis(centres: &[Vector]) -> Option<Vector> {
    let (first, last) = (centres.first()?, centres.last()?);
    let d = last - first;
    let len = d.norm();
    let axis = unit(d)?;
    let straight = centres.iter().all(|c| {
        let r = c - first;
        (r - axis * r.dot(&axis)).norm() <= PARALLEL_TOLERANCE * len
    });
    straight.then_some(axis)
}

fn unit(v: Vector) -> Option<Vector> {
    let n = v.norm();
    (n > 0.0 && n.is_finite()).then(|| v / n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::shape::Shape;
    use std::f64::consts::PI;

    fn centres(s: &Shape) -> Vec<Vector> {
        s.spheres.iter().map(|s| s.centre).collect()
    }

    #[test]
    fn backbone_axes_of_the_builtin_shapes() {
        let d = 1.3e-3;
        for s in [
            Shape::z(d),
            Shape::u(d),
            Shape::z90(d),
            Shape::z_family(d, 1.0),
        ] {
            let a = backbone_axis(&centres(&s), &s.name).unwrap();
            assert!((a - Vector::x()).norm() < 1e-12, "{}", s.name);
        }
        let rod = Shape::rod(d);
        assert!((backbone_axis(&centres(&rod), "rod").unwrap() - Vector::x()).norm() < 1e-12);
        assert!(backbone_axis(&centres(&Shape::sphere(d)), "sphere").is_none());
        // A bent custom chain has no axis; a straight one does.
        let bent = vec![Vector::zeros(), Vector::x(), Vector::x() + Vector::y()];
        assert!(backbone_axis(&bent, "mine").is_none());
        assert!(backbone_axis(&bent[..2], "mine").is_some());
    }

    #[test]
    fn plane_normals_exist_for_u_and_z_only() {
        let d = 1.0;
        for s in [Shape::z(d), Shape::u(d)] {
            let n = plane_normal(&centres(&s), &s.name).unwrap();
            assert!((n - Vector::z()).norm() < 1e-12, "{}", s.name);
        }
        assert!(plane_normal(&centres(&Shape::z90(d)), "z90").is_none());
        assert!(plane_normal(&centres(&Shape::z_family(d, PI / 3.0)), "zfamily(x)").is_none());
        assert!(plane_normal(&centres(&Shape::rod(d)), "rod").is_none());
    }

    #[test]
    fn arc_coordinate_runs_tip_to_tip() {
        assert_eq!(arc_coordinate("z", 22, 16), Some(0.0));
        assert_eq!(arc_coordinate("z", 22, 12), Some(4.0 / 21.0));
        assert_eq!(arc_coordinate("z", 22, 0), Some(5.0 / 21.0));
        assert_eq!(arc_coordinate("u", 22, 11), Some(16.0 / 21.0));
        assert_eq!(arc_coordinate("z90", 22, 21), Some(1.0));
        assert_eq!(arc_coordinate("rod", 22, 21), Some(1.0));
        assert_eq!(arc_coordinate("rod", 22, 7), Some(7.0 / 21.0));
        assert_eq!(arc_coordinate("rod", 22, 22), None);
        assert_eq!(arc_coordinate("sphere", 1, 0), None);
        // Neighbours in arc order touch (centres one diameter apart) in the built-in shapes.
        for s in [
            Shape::z(1.0),
            Shape::u(1.0),
            Shape::z90(1.0),
            Shape::rod(1.0),
        ] {
            let order = arc_order(&s.name, s.spheres.len()).unwrap();
            for w in order.windows(2) {
                let gap = (s.spheres[w[0]].centre - s.spheres[w[1]].centre).norm();
                assert!((gap - 1.0).abs() < 1e-12, "{}: {:?}", s.name, w);
            }
        }
        let order = arc_order("z", 22).unwrap();
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, (0..22).collect::<Vec<_>>(), "a permutation");
    }
}
