//! One contact of a recorded snapshot, as the analyses of contacts read it.
//!
//! A contact touches sphere `sphere_a` of body `body_a` and either a sphere of another body or
//! a wall. `normal` is the unit normal from a towards b (towards the wall for a wall contact),
//! `normal_force` its magnitude [N] (>= 0, repulsive), `tangential_force` the friction force
//! on a [N]. A "particle-particle contact" is one whose other end is a sphere of a *different*
//! body; a record naming the same body at both ends (which the engine never produces) is
//! ignored by every analysis.

use crate::math::{vector, Real, Vector};

/// What the other end of a contact is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactOther {
    /// A sphere of another body.
    Body {
        /// Index of the body.
        body: u32,
        /// Index of the sphere within its clump (template order).
        sphere: u32,
    },
    /// A wall (platen, mould, indenter, ...).
    Wall {
        /// Index of the wall.
        wall: u32,
    },
}

/// One contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactRecord {
    /// Index of body a.
    pub body_a: u32,
    /// Index of the sphere of body a within its clump (template order).
    pub sphere_a: u32,
    /// The other end.
    pub other: ContactOther,
    /// Contact point in the world frame [m].
    pub point: [Real; 3],
    /// Unit normal from a towards b in the world frame [-].
    pub normal: [Real; 3],
    /// Normal force magnitude [N] (>= 0).
    pub normal_force: Real,
    /// Tangential (friction) force on a, world frame [N].
    pub tangential_force: [Real; 3],
}

impl ContactRecord {
    /// The other body, for a particle-particle contact between distinct bodies.
    pub fn other_body(&self) -> Option<(u32, u32)> {
        match self.other {
            ContactOther::Body { body, sphere } if body != self.body_a => Some((body, sphere)),
            _ => None,
        }
    }

    /// Whether the other end is a wall.
    pub fn is_wall(&self) -> bool {
        matches!(self.other, ContactOther::Wall { .. })
    }

    /// Whether an analysis that may leave out walls counts this contact.
    pub fn counts(&self, include_walls: bool) -> bool {
        self.other_body().is_some() || (include_walls && self.is_wall())
    }

    /// The normal as a vector [-].
    pub fn normal_vector(&self) -> Vector {
        vector(self.normal[0], self.normal[1], self.normal[2])
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A particle-particle contact with the given normal and force.
    pub(crate) fn pair(a: u32, b: u32, normal: [Real; 3], force: Real) -> ContactRecord {
        ContactRecord {
            body_a: a,
            sphere_a: 0,
            other: ContactOther::Body { body: b, sphere: 0 },
            point: [0.0; 3],
            normal,
            normal_force: force,
            tangential_force: [0.0; 3],
        }
    }

    #[test]
    fn self_contacts_and_walls_are_classified() {
        let c = pair(1, 1, [0.0, 0.0, 1.0], 1.0);
        assert_eq!(c.other_body(), None);
        assert!(!c.counts(true));
        let w = ContactRecord {
            other: ContactOther::Wall { wall: 2 },
            ..pair(1, 2, [0.0, 0.0, 1.0], 1.0)
        };
        assert!(w.is_wall() && w.counts(true) && !w.counts(false));
        assert_eq!(pair(1, 2, [0.0; 3], 0.0).other_body(), Some((2, 0)));
    }
}
