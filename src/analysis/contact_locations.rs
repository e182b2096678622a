//! Where on a particle contacts occur: contacts per sphere of the clump, per shape, and the
//! same along the particle's arc coordinate.
//!
//! Every counted contact end on a body adds one to (shape of that body, sphere index): both
//! ends of a particle-particle contact count, a wall contact counts once (at its particle) if
//! walls are included. Fractions divide by the shape's total, so a uniform distribution over a
//! 22-sphere clump is 1/22 per sphere. For shapes with a chain order
//! ([`super::geometry::arc_order`]) the fractions are also given against the arc coordinate
//! s ∈ [0, 1] of each sphere (tip 1 → backbone → tip 2). For a Z or U the two tips are
//! equivalent by symmetry, so a profile need not be symmetric in s ↔ 1 − s for a finite sample.

use super::contact::ContactRecord;
use super::error::AnalysisError;
use super::geometry::arc_coordinate;
use crate::math::Real;

/// Contacts per sphere index of one shape.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SphereContactCounts {
    /// Contact ends on sphere i of bodies of this shape.
    pub counts: Vec<u64>,
}

impl SphereContactCounts {
    /// Total contact ends on this shape.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// Share per sphere [-], summing to 1 (all zeros without contacts).
    pub fn fractions(&self) -> Vec<Real> {
        let t = self.total();
        self.counts
            .iter()
            .map(|&c| if t > 0 { c as Real / t as Real } else { 0.0 })
            .collect()
    }

    /// (arc coordinate s [-], share [-]) per sphere, sorted by s; `None` when the shape has no
    /// chain order.
    pub fn arc_profile(&self, shape_name: &str) -> Option<Vec<(Real, Real)>> {
        let n = self.counts.len();
        let f = self.fractions();
        let mut out = (0..n)
            .map(|i| Some((arc_coordinate(shape_name, n, i)?, f[i])))
            .collect::<Option<Vec<_>>>()?;
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        Some(out)
    }
}

/// Contacts per sphere, one entry per shape: body i has shape `shape_of_body[i]`, shape k has
/// `spheres_per_shape[k]` spheres. A body, shape or sphere index out of its table is an error.
pub fn contacts_per_sphere(
    contacts: &[ContactRecord],
    shape_of_body: &[usize],
    spheres_per_shape: &[usize],
    include_walls: bool,
) -> Result<Vec<SphereContactCounts>, AnalysisError> {
    let mut out: Vec<SphereContactCounts> = spheres_per_shape
        .iter()
        .map(|&n| SphereContactCounts { counts: vec![0; n] })
        .collect();
    let mut add = |body: u32, sphere: u32| -> Result<(), AnalysisError> {
        let shape = *shape_of_body
            .get(body as usize)
            .ok_or(AnalysisError::IndexOutOfRange {
                what: "body",
                index: body as usize,
                len: shape_of_body.len(),
            })?;
        let len = out.len();
        let counts = &mut out
            .get_mut(shape)
            .ok_or(AnalysisError::IndexOutOfRange {
                what: "shape",
                index: shape,
                len,
            })?
            .counts;
        let len = counts.len();
        let slot = counts
            .get_mut(sphere as usize)
            .ok_or(AnalysisError::IndexOutOfRange {
                what: "sphere",
                index: sphere as usize,
                len,
            })?;
        *slot += 1;
        Ok(())
    };
    for c in contacts.iter().filter(|c| c.counts(include_walls)) {
        add(c.body_a, c.sphere_a)?;
        if let Some((b, sb)) = c.other_body() {
            add(b, sb)?;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::contact::{ContactOther, ContactRecord};
    use super::*;

    fn contact(a: u32, sa: u32, other: ContactOther) -> ContactRecord {
        ContactRecord {
            body_a: a,
            sphere_a: sa,
            other,
            point: [0.0; 3],
            normal: [0.0, 0.0, 1.0],
            normal_force: 1.0,
            tangential_force: [0.0; 3],
        }
    }

    #[test]
    fn both_ends_count_and_walls_on_request() {
        // Bodies 0, 1: shape 0 (a 22-sphere Z); body 2: shape 1 (a sphere).
        let shapes = [0, 0, 1];
        let per_shape = [22, 1];
        let c = [
            contact(
                0,
                16,
                ContactOther::Body {
                    body: 1,
                    sphere: 16,
                },
            ),
            contact(0, 5, ContactOther::Body { body: 2, sphere: 0 }),
            contact(1, 21, ContactOther::Wall { wall: 0 }),
        ];
        let without = contacts_per_sphere(&c, &shapes, &per_shape, false).unwrap();
        assert_eq!(without[0].counts[16], 2);
        assert_eq!(without[0].counts[5], 1);
        assert_eq!(without[0].counts[21], 0);
        assert_eq!(without[1].counts, vec![1]);
        let with = contacts_per_sphere(&c, &shapes, &per_shape, true).unwrap();
        assert_eq!(with[0].total(), 4);
        assert_eq!(with[0].fractions()[16], 0.5);
        let profile = with[0].arc_profile("z").unwrap();
        assert_eq!(profile[0], (0.0, 0.5), "sphere 16 is tip 1");
        assert_eq!(profile[21], (1.0, 0.25), "sphere 21 is tip 2");
        assert!(with[1].arc_profile("sphere").is_none());
    }

    #[test]
    fn indices_out_of_range_are_errors() {
        let c = [contact(0, 30, ContactOther::Wall { wall: 0 })];
        assert_eq!(
            contacts_per_sphere(&c, &[0], &[22], true),
            Err(AnalysisError::IndexOutOfRange {
                what: "sphere",
                index: 30,
                len: 22
            })
        );
        let c = [contact(4, 0, ContactOther::Wall { wall: 0 })];
        assert!(contacts_per_sphere(&c, &[0], &[22], true).is_err());
        assert!(contacts_per_sphere(&c, &[0; 5], &[], true).is_err());
    }
}
