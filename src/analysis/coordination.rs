//! Coordination number: mean number of particle-particle contacts per body.
//!
//! Z = 2 C / N with N the number of bodies and C the number of distinct contacts between
//! different bodies (each contact has two ends). C is counted two ways: per sphere pair (the
//! engine's contacts; a hooked pair may touch at several spheres) and per body pair (two
//! bodies touching count once however many spheres touch). Duplicate records of the same pair
//! (either order) count once. Wall contacts are reported apart and do not enter Z.

use std::collections::BTreeSet;

use super::contact::ContactRecord;
use super::error::AnalysisError;
use crate::math::Real;

/// Contact counts and coordination numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct Coordination {
    /// Number of bodies N.
    pub n_bodies: usize,
    /// Distinct sphere-pair contacts between different bodies.
    pub sphere_pair_contacts: usize,
    /// Distinct touching body pairs.
    pub body_pair_contacts: usize,
    /// Wall contact records.
    pub wall_contacts: usize,
    /// Z = 2 (sphere-pair contacts) / N [-].
    pub z_sphere_pairs: Real,
    /// Z = 2 (body-pair contacts) / N [-].
    pub z_body_pairs: Real,
}

/// Coordination of `n_bodies` bodies; a body index >= `n_bodies` is an error.
pub fn coordination_number(
    contacts: &[ContactRecord],
    n_bodies: usize,
) -> Result<Coordination, AnalysisError> {
    if n_bodies == 0 {
        return Err(AnalysisError::TooFewPoints {
            what: "bodies for a coordination number",
            needed: 1,
            got: 0,
        });
    }
    let check = |b: u32| {
        if (b as usize) < n_bodies {
            Ok(())
        } else {
            Err(AnalysisError::IndexOutOfRange {
                what: "body",
                index: b as usize,
                len: n_bodies,
            })
        }
    };
    let mut spheres = BTreeSet::new();
    let mut bodies = BTreeSet::new();
    let mut walls = 0;
    for c in contacts {
        check(c.body_a)?;
        if c.is_wall() {
            walls += 1;
        }
        let Some((b, sb)) = c.other_body() else {
            continue;
        };
        check(b)?;
        let (x, y) = ((c.body_a, c.sphere_a), (b, sb));
        spheres.insert(if x <= y { (x, y) } else { (y, x) });
        bodies.insert((c.body_a.min(b), c.body_a.max(b)));
    }
    let n = n_bodies as Real;
    Ok(Coordination {
        n_bodies,
        sphere_pair_contacts: spheres.len(),
        body_pair_contacts: bodies.len(),
        wall_contacts: walls,
        z_sphere_pairs: 2.0 * spheres.len() as Real / n,
        z_body_pairs: 2.0 * bodies.len() as Real / n,
    })
}

#[cfg(test)]
mod tests {
    use super::super::contact::{ContactOther, ContactRecord};
    use super::*;

    fn c(a: u32, sa: u32, b: u32, sb: u32) -> ContactRecord {
        ContactRecord {
            body_a: a,
            sphere_a: sa,
            other: ContactOther::Body {
                body: b,
                sphere: sb,
            },
            point: [0.0; 3],
            normal: [1.0, 0.0, 0.0],
            normal_force: 1.0,
            tangential_force: [0.0; 3],
        }
    }

    #[test]
    fn hooked_pairs_count_once_per_body_pair() {
        // Bodies 0 and 1 touch at two sphere pairs (one listed twice, reversed); 1 and 2 at
        // one; body 3 touches only a wall.
        let wall = ContactRecord {
            other: ContactOther::Wall { wall: 0 },
            ..c(3, 0, 0, 0)
        };
        let list = [
            c(0, 1, 1, 2),
            c(1, 2, 0, 1),
            c(0, 3, 1, 4),
            c(1, 0, 2, 0),
            wall,
        ];
        let z = coordination_number(&list, 4).unwrap();
        assert_eq!(z.sphere_pair_contacts, 3);
        assert_eq!(z.body_pair_contacts, 2);
        assert_eq!(z.wall_contacts, 1);
        assert_eq!(z.z_sphere_pairs, 1.5);
        assert_eq!(z.z_body_pairs, 1.0);
        assert!(coordination_number(&list, 3).is_err());
        assert!(coordination_number(&[], 0).is_err());
    }
}
