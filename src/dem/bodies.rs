//! The bodies and their spheres as struct-of-arrays, and their indices: the state the
//! integrator and the contact pass read and write, apart from the [`super::world::World`]
//! that holds them (so that the neighbour list, the flexible particles and the tethers use
//! them without depending on the world).

use crate::math::{Real, Rotation, Vector};

use super::material::MaterialId;

/// Index of a body (a particle: a clump or a single sphere).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BodyId(pub u32);

/// Index of a sphere (a contact primitive; belongs to one body).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SphereId(pub u32);

/// Index of a body template (a shape with its mass properties).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TemplateId(pub u32);

/// Rigid bodies, struct-of-arrays.
#[derive(Clone, Debug, Default)]
pub struct BodySet {
    /// Centre of mass [m].
    pub position: Vec<Vector>,
    /// Velocity of the centre of mass [m/s].
    pub velocity: Vec<Vector>,
    /// Orientation, body (principal) frame to world frame.
    pub orientation: Vec<Rotation>,
    /// Angular momentum about the centre of mass, world frame [kg m^2/s].
    pub angular_momentum: Vec<Vector>,
    /// Angular velocity, world frame [rad/s].
    pub angular_velocity: Vec<Vector>,
    /// Mass [kg].
    pub mass: Vec<Real>,
    /// Principal moments of inertia [kg m^2].
    pub inertia: Vec<Vector>,
    /// Inverse mass [1/kg] (derived from `mass`; the integrator multiplies, never divides).
    pub inv_mass: Vec<Real>,
    /// Inverse principal moments [1/(kg m^2)] (derived from `inertia`).
    pub inv_inertia: Vec<Vector>,
    /// Total force at the last evaluation, gravity included [N].
    pub force: Vec<Vector>,
    /// Total torque about the centre of mass at the last evaluation [N m].
    pub torque: Vec<Vector>,
    /// First sphere of the body.
    pub first_sphere: Vec<u32>,
    /// Number of spheres.
    pub sphere_count: Vec<u32>,
    /// Template the body was made from.
    pub template: Vec<TemplateId>,
    /// Whether the inertia is isotropic (a plain sphere: no orientation integration needed).
    pub isotropic: Vec<bool>,
}

impl BodySet {
    /// World angular velocity of body `i` from its angular momentum and orientation [rad/s],
    /// computed exactly as the integrator does.
    pub fn angular_velocity_of(&self, i: usize) -> Vector {
        let l = self.angular_momentum[i];
        if self.isotropic[i] {
            l * self.inv_inertia[i].x
        } else {
            let q = &self.orientation[i];
            q * (q.inverse() * l).component_mul(&self.inv_inertia[i])
        }
    }

    /// Number of bodies.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no bodies.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
}

/// Spheres, struct-of-arrays. Positions are derived from the owning body at every drift;
/// velocities are not stored (see [`World::sphere_velocity`]).
#[derive(Clone, Debug, Default)]
pub struct SphereSet {
    /// Centre [m].
    pub position: Vec<Vector>,
    /// Radius [m].
    pub radius: Vec<Real>,
    /// Inverse mass of the owning body [1/kg] (the contact's effective mass uses the body mass).
    pub inv_body_mass: Vec<Real>,
    /// Owning body.
    pub body: Vec<u32>,
    /// Contact group: spheres of one group never touch (a body's own spheres; the beads of
    /// one flexible particle, whose group is its first bead's body).
    pub group: Vec<u32>,
    /// Contact material.
    pub material: Vec<MaterialId>,
    /// Centre relative to the body's centre of mass, body frame [m].
    pub local: Vec<Vector>,
    /// Centre relative to the body's centre of mass, world frame [m].
    pub arm: Vec<Vector>,
}

impl SphereSet {
    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no spheres.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
}
