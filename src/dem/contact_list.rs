//! The contacts of a world at one instant, each with where it is and the force it carries:
//! what a snapshot records for the analyses (force directions, P(f), contact locations,
//! clusters).
//!
//! The list is computed apart from the step, serially, from the state as it stands: the
//! positions and velocities of the spheres and the tangential history kept with each listed
//! pair. Each contact's force is the contact law evaluated with a zero time increment, so the
//! spring is the stored history projected into the current tangent plane, the damping sees
//! the current relative velocity, and the Coulomb limit applies: the force the contact
//! exerts now, without advancing anything. Nothing in the world is changed, so taking a list
//! never perturbs a run (a run with snapshots is bit-identical to one without).
//!
//! Only pairs in the neighbour list can touch (the list is valid between rebuilds, see
//! [`super::neighbor`]); a world whose list is not built yet (no step taken since spheres
//! were added) gives an empty list.

use crate::math::{Real, Vector};

use super::contact::PINNED_FRICTION;
use super::contact::{effective, hertz_mindlin};
use super::world::{SphereId, World};

/// What a contact is made with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactPartner {
    /// Another body's sphere.
    Sphere {
        /// The other body's index.
        body: u32,
        /// The other sphere's index within its body (0 = the body's first sphere).
        sphere: u32,
    },
    /// A wall, by its index in the world's wall set.
    Wall {
        /// The wall's index.
        wall: u32,
    },
}

/// One touching contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactInfo {
    /// The first body's index (for a sphere pair, the body of the lower sphere index).
    pub body: u32,
    /// The first sphere's index within its body.
    pub sphere: u32,
    /// The other side.
    pub partner: ContactPartner,
    /// The contact point [m]: on the line of centres, in the middle of the overlap.
    pub point: Vector,
    /// Unit normal from the first sphere's centre towards the other side [-].
    pub normal: Vector,
    /// Overlap [m].
    pub overlap: Real,
    /// Normal force magnitude [N] (>= 0; it pushes the first sphere along `-normal`).
    pub normal_force: Real,
    /// Tangential force on the first sphere [N] (perpendicular to `normal`).
    pub tangential_force: Vector,
}

/// Every touching contact of `world`: sphere pairs in neighbour-list order, then, per
/// sphere in index order, its wall contacts in wall order (inactive walls excluded).
pub fn contact_list(world: &World) -> Vec<ContactInfo> {
    let s = &world.spheres;
    let b = &world.bodies;
    let cs = &world.contacts;
    let n = s.len();
    if cs.start.len() != n + 1 || cs.history.len() != cs.pair_j.len() {
        return Vec::new();
    }
    let local_index = |i: usize| i as u32 - b.first_sphere[s.body[i] as usize];
    let mut out = Vec::new();
    for i in 0..n {
        let (xi, ri) = (s.position[i], s.radius[i]);
        let vi = world.sphere_velocity(SphereId(i as u32));
        let wi = world.sphere_angular_velocity(SphereId(i as u32));
        let inv_mi = s.inv_body_mass[i];
        let (a, e) = (cs.start[i] as usize, cs.start[i + 1] as usize);
        for k in a..e {
            let j = cs.pair_j[k] as usize;
            let d = s.position[j] - xi;
            let rs = ri + s.radius[j];
            let d2 = d.norm_squared();
            if d2 >= rs * rs || d2 == 0.0 {
                continue;
            }
            let dist = d2.sqrt();
            let nrm = d / dist;
            let delta = rs - dist;
            let rj = s.radius[j];
            let (li, lj) = (ri - 0.5 * delta, rj - 0.5 * delta);
            let vj = world.sphere_velocity(SphereId(j as u32));
            let wj = world.sphere_angular_velocity(SphereId(j as u32));
            let v_rel = vi - vj + (wi * li + wj * lj).cross(&nrm);
            let coeffs = world.materials.pair(s.material[i], s.material[j]);
            let (r_eff, m_eff) = effective(ri, rj, inv_mi, s.inv_body_mass[j]);
            let mut history = cs.history[k];
            let f = hertz_mindlin(
                coeffs,
                coeffs.friction,
                r_eff,
                m_eff,
                delta,
                &nrm,
                &v_rel,
                &mut history,
                0.0,
                false,
            );
            out.push(split(
                s.body[i],
                local_index(i),
                ContactPartner::Sphere {
                    body: s.body[j],
                    sphere: local_index(j),
                },
                xi + nrm * li,
                nrm,
                delta,
                f.force,
            ));
        }
    }
    let nw = world.walls.len();
    let wall_history = |i: usize, w: usize| {
        if cs.wall_history_walls == nw {
            cs.wall_history
                .get(i * nw + w)
                .copied()
                .unwrap_or_else(Vector::zeros)
        } else {
            Vector::zeros()
        }
    };
    for i in 0..n {
        let (xi, ri) = (s.position[i], s.radius[i]);
        let vi = world.sphere_velocity(SphereId(i as u32));
        let wi = world.sphere_angular_velocity(SphereId(i as u32));
        for (w, wall) in world.walls.walls.iter().enumerate() {
            if !wall.active {
                continue;
            }
            let Some(touch) = wall.touch(&xi, ri) else {
                continue;
            };
            let lever = touch.normal * (ri - 0.5 * touch.delta);
            let v_rel = vi + wi.cross(&lever) - wall.velocity;
            let coeffs = world.materials.pair(s.material[i], wall.material);
            let mu = if wall.pinned {
                PINNED_FRICTION
            } else {
                coeffs.friction
            };
            let mut history = wall_history(i, w);
            let f = hertz_mindlin(
                coeffs,
                mu,
                touch.radius,
                1.0 / s.inv_body_mass[i],
                touch.delta,
                &touch.normal,
                &v_rel,
                &mut history,
                0.0,
                false,
            );
            out.push(split(
                s.body[i],
                local_index(i),
                ContactPartner::Wall { wall: w as u32 },
                xi + lever,
                touch.normal,
                touch.delta,
                f.force,
            ));
        }
    }
    out
}

/// A contact from the force on the first sphere, split into its normal and tangential parts.
fn split(
    body: u32,
    sphere: u32,
    partner: ContactPartner,
    point: Vector,
    normal: Vector,
    overlap: Real,
    force: Vector,
) -> ContactInfo {
    // The law returns `F_t - F_n n` on the first sphere.
    let along = force.dot(&normal);
    ContactInfo {
        body,
        sphere,
        partner,
        point,
        normal,
        overlap,
        normal_force: (-along).max(0.0),
        tangential_force: force - normal * along,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::{
        BodyState, BodyTemplate, Material, Pipeline, Shape, Wall, WallShape, WorldParams,
    };
    use crate::math::vector;

    fn material() -> Material {
        Material {
            name: "m".into(),
            young: 1e7,
            poisson: 0.3,
            density: 1000.0,
            friction: 0.5,
            restitution: 0.5,
        }
    }

    /// A world with gravity, viscous damping (to settle fast) and a floor at z = 0.
    fn floored_world() -> (World, crate::dem::MaterialId) {
        let mut world = World::new(WorldParams {
            gravity: vector(0.0, 0.0, -9.81),
            viscous_damping: 50.0,
            ..WorldParams::default()
        });
        let m = world.add_material(material()).unwrap();
        world.add_wall(Wall::new(
            "floor",
            WallShape::Plane {
                normal: vector(0.0, 0.0, 1.0),
            },
            m,
            vector(0.0, 0.0, 0.0),
        ));
        (world, m)
    }

    /// A sphere resting on a floor under gravity: one wall contact whose normal force
    /// carries the weight, pointing down from the sphere to the floor.
    #[test]
    fn a_resting_sphere_carries_its_weight_on_the_floor() {
        let (mut world, m) = floored_world();
        let t = world.add_template(BodyTemplate::new(&Shape::sphere(2e-3), 1000.0));
        world.add_body(t, m, BodyState::at(vector(0.0, 0.0, 0.99e-3)));
        let mut p = Pipeline::new(1);
        p.run(&mut world, 40_000).unwrap();
        let list = contact_list(&world);
        assert_eq!(list.len(), 1);
        let c = list[0];
        assert_eq!(c.partner, ContactPartner::Wall { wall: 0 });
        assert_eq!((c.body, c.sphere), (0, 0));
        assert!((c.normal - vector(0.0, 0.0, -1.0)).norm() < 1e-12);
        let weight = world.bodies.mass[0] * 9.81;
        assert!(
            (c.normal_force - weight).abs() < 1e-3 * weight,
            "{} vs {weight}",
            c.normal_force
        );
        assert!(c.tangential_force.norm() < 1e-6 * weight);
        assert!((c.point.z - 0.0).abs() < 0.5 * c.overlap + 1e-12);
        // Taking the list changed nothing.
        let h = world.state_hash();
        let _ = contact_list(&world);
        assert_eq!(world.state_hash(), h);
    }

    /// Two spheres pressed together by gravity in a stack: the pair contact's normal force
    /// equals the top sphere's weight, the pair is reported once with the lower index
    /// first, and a clump's own spheres never appear as a contact.
    #[test]
    fn a_stack_reports_each_pair_once_with_its_load() {
        let (mut world, m) = floored_world();
        let t = world.add_template(BodyTemplate::new(&Shape::sphere(2e-3), 1000.0));
        let rod = world.add_template(BodyTemplate::new(&Shape::rod(1e-3), 1000.0));
        world.add_body(t, m, BodyState::at(vector(0.0, 0.0, 0.99e-3)));
        world.add_body(t, m, BodyState::at(vector(0.0, 0.0, 2.98e-3)));
        // A rod lying on the floor far away: 22 touching spheres of one body.
        world.add_body(rod, m, BodyState::at(vector(0.05, 0.0, 0.499e-3)));
        let mut p = Pipeline::new(1);
        p.run(&mut world, 40_000).unwrap();
        let list = contact_list(&world);
        let pairs: Vec<_> = list
            .iter()
            .filter(|c| matches!(c.partner, ContactPartner::Sphere { .. }))
            .collect();
        assert_eq!(pairs.len(), 1, "{list:?}");
        let c = pairs[0];
        assert_eq!(c.body, 0);
        assert_eq!(c.partner, ContactPartner::Sphere { body: 1, sphere: 0 });
        let weight = world.bodies.mass[1] * 9.81;
        assert!((c.normal_force - weight).abs() < 1e-3 * weight);
        assert!((c.normal - vector(0.0, 0.0, 1.0)).norm() < 1e-9);
        // The rod touches the floor with its spheres, whose indices run over the clump.
        let rod_walls: Vec<u32> = list
            .iter()
            .filter(|c| c.body == 2)
            .map(|c| c.sphere)
            .collect();
        assert!(!rod_walls.is_empty());
        assert!(rod_walls.iter().all(|&k| k < 22));
        let total: Real = list
            .iter()
            .filter(|c| matches!(c.partner, ContactPartner::Wall { .. }))
            .map(|c| c.normal_force)
            .sum();
        let all_weight = world.total_mass() * 9.81;
        assert!((total - all_weight).abs() < 1e-3 * all_weight);
    }
}
