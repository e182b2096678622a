//! The world: everything that is state (bodies, spheres, walls, materials, contacts with their
//! history, clock, parameters). The [`super::pipeline::Pipeline`] holds only scratch.
//!
//! Every particle is a rigid *body* made of one or more *spheres*. Hot per-body and per-sphere
//! data are struct-of-arrays ([`BodySet`], [`SphereSet`]). A body's spheres are contiguous
//! and are stored in its principal frame (`local` offsets from the centre of mass), so the
//! inertia tensor is diagonal in the body frame.

use crate::math::{Real, Rotation, Vector};

use super::flex::{FlexError, FlexParticle, FlexSet, FlexShape};
use super::mass::BodyTemplate;
use super::material::{Material, MaterialError, MaterialId, MaterialSet};
use super::neighbor::ContactSet;
use super::timestep;
use super::wall::{Wall, WallId, WallSet};

/// Standard gravity [m/s^2].
pub const STANDARD_GRAVITY: Real = 9.81;

pub use super::bodies::{BodyId, BodySet, SphereId, SphereSet, TemplateId};

/// Parameters of the integration and of the blow-up guards.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldParams {
    /// Gravitational acceleration [m/s^2] (default: (0, 0, -9.81)).
    pub gravity: Vector,
    /// Time step [s]; 0 means "computed": `rayleigh_fraction` times the Rayleigh time of the
    /// smallest sphere (default: 0).
    pub dt: Real,
    /// Fraction of the Rayleigh time used when `dt` is computed [-] (default: 0.2, the EDEM
    /// rule for coordination >= 4; see [`super::timestep`]).
    pub rayleigh_fraction: Real,
    /// Neighbour-list skin [m]; 0 means 0.2 times the smallest sphere diameter (default: 0).
    pub skin: Real,
    /// Largest allowed overlap as a fraction of the smaller radius [-] (default: 0.2).
    pub max_overlap: Real,
    /// Largest allowed displacement of a body in one step, as a fraction of the smallest
    /// sphere radius [-] (default: 0.25).
    pub max_step_displacement: Real,
    /// Steps between two energy-balance checks; 0 disables them (default: 200).
    pub energy_check_interval: u64,
    /// Energy may rise between two checks, beyond the work the walls did, by at most this
    /// fraction of the kinetic plus elastic energy (default: 0.1).
    pub energy_tolerance: Real,
    /// Viscous damping rate applied to every body, `a -= c v`, `dw/dt -= c w` [1/s]
    /// (default: 0; used only to settle packings quickly).
    pub viscous_damping: Real,
}

impl Default for WorldParams {
    fn default() -> Self {
        WorldParams {
            gravity: Vector::new(0.0, 0.0, -STANDARD_GRAVITY),
            dt: 0.0,
            rayleigh_fraction: 0.2,
            skin: 0.0,
            max_overlap: 0.2,
            max_step_displacement: 0.25,
            energy_check_interval: 200,
            energy_tolerance: 0.1,
            viscous_damping: 0.0,
        }
    }
}

/// A sphere's offset from its body's centre of mass in the world frame, computed the one
/// way the whole engine uses (through the rotation matrix), so that spheres placed by
/// [`World::add_body`], by a snapshot and by the drift agree to the last bit.
#[inline]
pub fn arm_of(orientation: &Rotation, local: &Vector) -> Vector {
    orientation.to_rotation_matrix() * local
}

/// Initial kinematic state of a new body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyState {
    /// Centre of mass [m].
    pub position: Vector,
    /// Orientation (body frame to world).
    pub orientation: Rotation,
    /// Velocity [m/s].
    pub velocity: Vector,
    /// Angular velocity, world frame [rad/s].
    pub angular_velocity: Vector,
}

impl BodyState {
    /// At rest at `position` with the template's orientation.
    pub fn at(position: Vector) -> BodyState {
        BodyState {
            position,
            orientation: Rotation::identity(),
            velocity: Vector::zeros(),
            angular_velocity: Vector::zeros(),
        }
    }
}

/// The simulated world.
#[derive(Clone, Debug, Default)]
pub struct World {
    /// Integration parameters and guards.
    pub params: WorldParams,
    /// Materials and their pair coefficients.
    pub materials: MaterialSet,
    /// Shapes bodies are made from.
    pub templates: Vec<BodyTemplate>,
    /// The bodies.
    pub bodies: BodySet,
    /// The spheres of all bodies.
    pub spheres: SphereSet,
    /// Walls and fixtures.
    pub walls: WallSet,
    /// Contact list with tangential history.
    pub contacts: ContactSet,
    /// Wires pulling bodies towards moving anchors.
    pub tethers: Vec<super::tether::Tether>,
    /// Flexible particles (beads held by bonds) and the shapes they are made from.
    pub flex: FlexSet,
    /// Simulation time [s].
    pub time: Real,
    /// Steps taken.
    pub step: u64,
    /// Whether `force`/`torque` of the bodies are those of the current state.
    pub(crate) forces_current: bool,
    /// The last energy-balance check: step, mechanical energy [J], total wall work [J]
    /// (kept with the world, so a pipeline can step several worlds).
    pub(crate) energy_reference: Option<(u64, Real, Real)>,
    /// Smallest sphere radius and smallest Rayleigh time so far, kept up to date by
    /// [`World::add_body`] (the step reads them every step).
    min_radius_cache: Option<Real>,
    rayleigh_cache: Option<Real>,
}

impl World {
    /// An empty world with the given parameters.
    pub fn new(params: WorldParams) -> World {
        World {
            params,
            ..World::default()
        }
    }

    /// Adds a material.
    pub fn add_material(&mut self, material: Material) -> Result<MaterialId, MaterialError> {
        self.materials.add(material)
    }

    /// Adds a body template.
    pub fn add_template(&mut self, template: BodyTemplate) -> TemplateId {
        self.templates.push(template);
        TemplateId((self.templates.len() - 1) as u32)
    }

    /// Adds a wall.
    pub fn add_wall(&mut self, wall: Wall) -> WallId {
        self.forces_current = false;
        self.energy_reference = None;
        self.contacts.invalidate();
        self.walls.add(wall)
    }

    /// Makes the particles of `template` added from now on flexible: each of its spheres a
    /// bead of its own, held in the shape by bonds (see [`super::flex`]). The template must
    /// be one unbranched chain of touching spheres of one radius (the Z family, the rod).
    pub fn make_flexible(&mut self, template: TemplateId) -> Result<(), FlexError> {
        if self.flex.shape_of(template).is_some() {
            return Ok(());
        }
        let t = &self.templates[template.0 as usize];
        let r = t.spheres.first().map_or(0.0, |s| s.radius);
        let density = t.mass / t.volume;
        let mut bead = BodyTemplate::with_mass(
            &super::shape::Shape::sphere(2.0 * r),
            density,
            Some(t.mass / t.spheres.len() as Real),
        );
        bead.name = format!("{}-bead", t.name);
        let t = t.clone();
        let bead_id = TemplateId(self.templates.len() as u32);
        let shape = FlexShape::new(template, &t, bead_id)?;
        self.add_template(bead);
        self.flex.shapes.push(shape);
        Ok(())
    }

    /// Makes `template` flexible ([`World::make_flexible`]) and turns every rigid body made
    /// from it into its beads, where it is and moving as it moves: each sphere becomes a bead
    /// with the velocity its place had (`v + w x arm`) and the body's spin, so the kinetic
    /// energy is the same (the union of a chain's touching spheres has the inertia of its
    /// spheres) and the bonds start unstrained. The spheres keep their indices, so every
    /// contact and its tangential history carries on. Bodies are renumbered (each bead a
    /// body, in the order of its spheres); tethers follow their body (tied to a turned body,
    /// to the bead nearest the point they were tied at). Returns how many bodies were turned.
    pub fn make_bodies_flexible(&mut self, template: TemplateId) -> Result<usize, FlexError> {
        self.make_flexible(template)?;
        let k = self.flex.shape_of(template).expect("just made flexible");
        let (bead, bead_mass) = (self.flex.shapes[k].bead, self.flex.shapes[k].bead_mass);
        let bead_inertia = self.templates[bead.0 as usize].principal_inertia;
        let old = std::mem::take(&mut self.bodies);
        let old_flex = std::mem::take(&mut self.flex.particles);
        let mut flex_at = old_flex.iter().map(|p| (p.first as usize, *p)).peekable();
        // New index of each old body's first body, and the particles of the new numbering.
        let mut renumber = vec![0u32; old.len()];
        let mut particles = Vec::with_capacity(old_flex.len());
        let mut turned = 0;
        let mut group = 0;
        for (i, slot) in renumber.iter_mut().enumerate() {
            let new_id = self.bodies.len() as u32;
            *slot = new_id;
            let first = old.first_sphere[i] as usize;
            let count = old.sphere_count[i] as usize;
            if old.template[i] == template {
                turned += 1;
                let material = self.spheres.material[first];
                self.flex.shapes[k].material.get_or_insert(material);
                particles.push(FlexParticle {
                    shape: k as u32,
                    first: new_id,
                });
                let (v, w) = (old.velocity[i], old.angular_velocity[i]);
                for s in first..first + count {
                    let arm = self.spheres.arm[s];
                    let b = &mut self.bodies;
                    let id = b.len() as u32;
                    b.position.push(self.spheres.position[s]);
                    b.velocity.push(v + w.cross(&arm));
                    b.orientation.push(old.orientation[i]);
                    b.angular_momentum.push(bead_inertia.component_mul(&w));
                    b.angular_velocity.push(w);
                    b.mass.push(bead_mass);
                    b.inertia.push(bead_inertia);
                    b.inv_mass.push(1.0 / bead_mass);
                    b.inv_inertia.push(bead_inertia.map(|x| 1.0 / x));
                    b.force.push(Vector::zeros());
                    b.torque.push(Vector::zeros());
                    b.first_sphere.push(s as u32);
                    b.sphere_count.push(1);
                    b.template.push(bead);
                    b.isotropic.push(true);
                    let sp = &mut self.spheres;
                    sp.body[s] = id;
                    sp.group[s] = new_id;
                    sp.inv_body_mass[s] = 1.0 / bead_mass;
                    sp.local[s] = Vector::zeros();
                    sp.arm[s] = Vector::zeros();
                }
                continue;
            }
            // A body kept as it is; a flexible particle's beads keep their group, its first.
            if flex_at.peek().is_some_and(|(f, _)| *f == i) {
                let (_, p) = flex_at.next().expect("peeked");
                group = new_id;
                particles.push(FlexParticle {
                    shape: p.shape,
                    first: new_id,
                });
            } else if self.spheres.group[first] == i as u32 {
                group = new_id;
            }
            let b = &mut self.bodies;
            b.position.push(old.position[i]);
            b.velocity.push(old.velocity[i]);
            b.orientation.push(old.orientation[i]);
            b.angular_momentum.push(old.angular_momentum[i]);
            b.angular_velocity.push(old.angular_velocity[i]);
            b.mass.push(old.mass[i]);
            b.inertia.push(old.inertia[i]);
            b.inv_mass.push(old.inv_mass[i]);
            b.inv_inertia.push(old.inv_inertia[i]);
            b.force.push(old.force[i]);
            b.torque.push(old.torque[i]);
            b.first_sphere.push(old.first_sphere[i]);
            b.sphere_count.push(old.sphere_count[i]);
            b.template.push(old.template[i]);
            b.isotropic.push(old.isotropic[i]);
            for s in first..first + count {
                self.spheres.body[s] = new_id;
                self.spheres.group[s] = group;
            }
        }
        self.flex.particles = particles;
        for t in &mut self.tethers {
            let i = t.body.0 as usize;
            if old.template[i] == template {
                let first = old.first_sphere[i] as usize;
                let local = &self.templates[template.0 as usize].spheres;
                let nearest = (0..local.len())
                    .min_by(|&a, &b| {
                        let (da, db) = (local[a].centre - t.point, local[b].centre - t.point);
                        da.norm().total_cmp(&db.norm())
                    })
                    .unwrap_or(0);
                t.body = BodyId(self.spheres.body[first + nearest]);
                t.point = Vector::zeros();
            } else {
                t.body = BodyId(renumber[i]);
            }
        }
        self.touch();
        Ok(turned)
    }

    /// Adds a particle made from `template` with all its spheres of `material`: one rigid
    /// body, or, for a template made flexible ([`World::make_flexible`]), its beads (bodies
    /// one after another, placed and moving as the rigid particle would; the first is
    /// returned).
    pub fn add_body(
        &mut self,
        template: TemplateId,
        material: MaterialId,
        state: BodyState,
    ) -> BodyId {
        if let Some(k) = self.flex.shape_of(template) {
            let shape = &mut self.flex.shapes[k];
            shape.material.get_or_insert(material);
            let (bead, q) = (shape.bead, state.orientation);
            let places: Vec<Vector> = shape.local.iter().map(|c| arm_of(&q, c)).collect();
            let first = self.bodies.len() as u32;
            for arm in places {
                self.add_rigid(
                    bead,
                    material,
                    BodyState {
                        position: state.position + arm,
                        orientation: q,
                        velocity: state.velocity + state.angular_velocity.cross(&arm),
                        angular_velocity: state.angular_velocity,
                    },
                    first,
                );
            }
            self.flex.particles.push(FlexParticle {
                shape: k as u32,
                first,
            });
            return BodyId(first);
        }
        let group = self.bodies.len() as u32;
        self.add_rigid(template, material, state, group)
    }

    /// Adds one rigid body whose spheres are in contact group `group`.
    fn add_rigid(
        &mut self,
        template: TemplateId,
        material: MaterialId,
        state: BodyState,
        group: u32,
    ) -> BodyId {
        let t = &self.templates[template.0 as usize];
        let id = self.bodies.len() as u32;
        let b = &mut self.bodies;
        let q = state.orientation;
        let inertia = t.principal_inertia;
        // World angular momentum L = R I R^T w.
        let w_body = q.inverse() * state.angular_velocity;
        let l = q * inertia.component_mul(&w_body);
        let isotropic = t.spheres.len() == 1
            || ((inertia.x - inertia.y).abs() <= 1e-12 * inertia.x
                && (inertia.y - inertia.z).abs() <= 1e-12 * inertia.x);
        b.position.push(state.position);
        b.velocity.push(state.velocity);
        b.orientation.push(q);
        b.angular_momentum.push(l);
        b.angular_velocity.push(state.angular_velocity);
        b.mass.push(t.mass);
        b.inertia.push(inertia);
        b.inv_mass.push(1.0 / t.mass);
        b.inv_inertia.push(inertia.map(|x| 1.0 / x));
        b.force.push(Vector::zeros());
        b.torque.push(Vector::zeros());
        b.first_sphere.push(self.spheres.len() as u32);
        b.sphere_count.push(t.spheres.len() as u32);
        b.template.push(template);
        b.isotropic.push(isotropic);
        let mat = self.materials.get(material).clone();
        for sp in &t.spheres {
            let r = self
                .min_radius_cache
                .map_or(sp.radius, |m| m.min(sp.radius));
            self.min_radius_cache = Some(r);
            let tr = timestep::rayleigh_time(sp.radius, &mat);
            self.rayleigh_cache = Some(self.rayleigh_cache.map_or(tr, |m| m.min(tr)));
        }
        let s = &mut self.spheres;
        for sp in &t.spheres {
            let arm = arm_of(&q, &sp.centre);
            s.position.push(state.position + arm);
            s.radius.push(sp.radius);
            s.inv_body_mass.push(1.0 / t.mass);
            s.body.push(id);
            s.group.push(group);
            s.material.push(material);
            s.local.push(sp.centre);
            s.arm.push(arm);
        }
        self.forces_current = false;
        self.energy_reference = None;
        self.contacts.invalidate();
        BodyId(id)
    }

    /// Gives every material the Young's modulus `young` [Pa], at rest or not: contacts and
    /// their tangential springs stay as they are, so each contact's forces change in the
    /// ratio of the moduli at the same overlap (the ratio of tangential to normal force, and
    /// so whether a contact slides, stays). The time step is the caller's to match
    /// ([`WorldParams::dt`]); the Rayleigh time is found again.
    pub fn set_young(&mut self, young: Real) -> Result<(), MaterialError> {
        for k in 0..self.materials.len() {
            self.materials
                .set_young(super::material::MaterialId(k as u16), young)?;
        }
        self.rayleigh_cache = None;
        for (r, m) in self.spheres.radius.iter().zip(&self.spheres.material) {
            let tr = timestep::rayleigh_time(*r, self.materials.get(*m));
            self.rayleigh_cache = Some(self.rayleigh_cache.map_or(tr, |c| c.min(tr)));
        }
        self.touch();
        Ok(())
    }

    /// Smallest sphere radius [m] (infinite when there are none).
    pub fn min_radius(&self) -> Real {
        self.spheres
            .radius
            .iter()
            .copied()
            .fold(Real::INFINITY, Real::min)
    }

    /// Largest sphere radius [m] (0 when there are none).
    pub fn max_radius(&self) -> Real {
        self.spheres.radius.iter().copied().fold(0.0, Real::max)
    }

    /// The neighbour skin in use [m].
    pub fn skin(&self) -> Real {
        if self.params.skin > 0.0 {
            self.params.skin
        } else {
            0.4 * self.min_radius()
        }
    }

    /// The time step in use [s]: `params.dt`, or the Rayleigh fraction of the smallest
    /// sphere's Rayleigh time, shortened if need be to the step the bonds of flexible
    /// particles allow ([`FlexSet::step_limit`]).
    pub fn dt(&self) -> Real {
        if self.params.dt > 0.0 {
            return self.params.dt;
        }
        let dt = self.params.rayleigh_fraction * self.rayleigh_time();
        if self.flex.is_empty() {
            dt
        } else {
            dt.min(self.flex.step_limit(&self.materials))
        }
    }

    /// The smallest Rayleigh time over all spheres [s] (see [`timestep::rayleigh_time`]).
    pub fn rayleigh_time(&self) -> Real {
        self.rayleigh_cache.unwrap_or(Real::INFINITY)
    }

    /// Translational plus rotational kinetic energy of all bodies [J].
    pub fn kinetic_energy(&self) -> Real {
        let b = &self.bodies;
        let mut e = 0.0;
        for i in 0..b.len() {
            e += 0.5 * b.mass[i] * b.velocity[i].norm_squared();
            e += 0.5 * b.angular_momentum[i].dot(&b.angular_velocity[i]);
        }
        e
    }

    /// Gravitational potential energy, zero at the origin [J].
    pub fn potential_energy(&self) -> Real {
        let g = self.params.gravity;
        let b = &self.bodies;
        (0..b.len())
            .map(|i| -b.mass[i] * g.dot(&b.position[i]))
            .sum()
    }

    /// Total mass of all bodies [kg].
    pub fn total_mass(&self) -> Real {
        self.bodies.mass.iter().sum()
    }

    /// A 64-bit FNV-1a hash of the bits of every body's position, velocity, orientation and
    /// angular momentum: equal hashes mean identical states.
    pub fn state_hash(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |x: Real| {
            for byte in x.to_bits().to_le_bytes() {
                h ^= byte as u64;
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
        };
        let b = &self.bodies;
        for i in 0..b.len() {
            for k in 0..3 {
                eat(b.position[i][k]);
                eat(b.velocity[i][k]);
                eat(b.angular_momentum[i][k]);
            }
            let q = b.orientation[i].quaternion();
            for c in [q.w, q.i, q.j, q.k] {
                eat(c);
            }
        }
        h
    }

    /// Velocity of a sphere's centre [m/s]: its body's `v + w x arm`.
    pub fn sphere_velocity(&self, sphere: SphereId) -> Vector {
        let s = sphere.0 as usize;
        let b = self.spheres.body[s] as usize;
        self.bodies.velocity[b] + self.bodies.angular_velocity[b].cross(&self.spheres.arm[s])
    }

    /// Angular velocity of a sphere (its body's) [rad/s].
    pub fn sphere_angular_velocity(&self, sphere: SphereId) -> Vector {
        self.bodies.angular_velocity[self.spheres.body[sphere.0 as usize] as usize]
    }

    /// The body a sphere belongs to.
    pub fn body_of(&self, sphere: SphereId) -> BodyId {
        BodyId(self.spheres.body[sphere.0 as usize])
    }

    /// Marks forces as stale (after an external change of positions or velocities).
    pub fn touch(&mut self) {
        self.forces_current = false;
        self.energy_reference = None;
    }

    /// Moves a body rigidly to a new state (keeps its contacts' history).
    pub fn set_body_state(&mut self, body: BodyId, state: BodyState) {
        let i = body.0 as usize;
        let b = &mut self.bodies;
        b.position[i] = state.position;
        b.orientation[i] = state.orientation;
        b.velocity[i] = state.velocity;
        let w_body = state.orientation.inverse() * state.angular_velocity;
        b.angular_momentum[i] = state.orientation * b.inertia[i].component_mul(&w_body);
        b.angular_velocity[i] = state.angular_velocity;
        let first = b.first_sphere[i] as usize;
        let n = b.sphere_count[i] as usize;
        for s in first..first + n {
            let arm = arm_of(&state.orientation, &self.spheres.local[s]);
            self.spheres.arm[s] = arm;
            self.spheres.position[s] = state.position + arm;
        }
        self.forces_current = false;
        self.energy_reference = None;
    }
}

/// One particle of a world: a rigid body, or a flexible particle's beads (contiguous
/// bodies).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleRef {
    /// Its first body.
    pub first: usize,
    /// Its number of bodies (1 for a rigid body).
    pub count: usize,
    /// The template it was made from (a flexible particle's rigid template).
    pub template: TemplateId,
}

impl World {
    /// The particles, in body order: each rigid body, and each flexible particle's beads
    /// as one.
    pub fn particles(&self) -> Vec<ParticleRef> {
        let mut out = Vec::with_capacity(self.bodies.len());
        let mut flex = self.flex.particles.iter().peekable();
        let mut i = 0;
        while i < self.bodies.len() {
            match flex.peek() {
                Some(p) if p.first as usize == i => {
                    let shape = &self.flex.shapes[p.shape as usize];
                    out.push(ParticleRef {
                        first: i,
                        count: shape.len(),
                        template: shape.template,
                    });
                    i += shape.len();
                    flex.next();
                }
                _ => {
                    out.push(ParticleRef {
                        first: i,
                        count: 1,
                        template: self.bodies.template[i],
                    });
                    i += 1;
                }
            }
        }
        out
    }

    /// Number of particles (rigid bodies and flexible particles).
    pub fn particle_count(&self) -> usize {
        let beads: usize = self
            .flex
            .particles
            .iter()
            .map(|p| self.flex.shapes[p.shape as usize].len() - 1)
            .sum();
        self.bodies.len() - beads
    }

    /// Centre of mass [m] and velocity of the centre of mass [m/s] of a particle.
    pub fn particle_motion(&self, p: &ParticleRef) -> (Vector, Vector) {
        let b = &self.bodies;
        if p.count == 1 {
            return (b.position[p.first], b.velocity[p.first]);
        }
        let range = p.first..p.first + p.count;
        let mass: Real = b.mass[range.clone()].iter().sum();
        let (mut x, mut v) = (Vector::zeros(), Vector::zeros());
        for i in range {
            x += b.position[i] * b.mass[i];
            v += b.velocity[i] * b.mass[i];
        }
        (x / mass, v / mass)
    }

    /// Centre of mass [m] and orientation of a particle: a rigid body's own; for a
    /// flexible particle, the rotation that best fits its rigid template's sphere centres to
    /// its beads (least squares, Kabsch).
    pub fn particle_pose(&self, p: &ParticleRef) -> (Vector, Rotation) {
        let b = &self.bodies;
        if p.count == 1 {
            return (b.position[p.first], b.orientation[p.first]);
        }
        let (c, _) = self.particle_motion(p);
        let t = &self.templates[p.template.0 as usize];
        let mut h = crate::math::Matrix::zeros();
        for (k, s) in t.spheres.iter().enumerate() {
            h += s.centre * (b.position[p.first + k] - c).transpose();
        }
        let svd = h.svd(true, true);
        let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
            return (c, Rotation::identity());
        };
        let mut v = vt.transpose();
        if (v * u.transpose()).determinant() < 0.0 {
            // A reflection fits better: turn the axis of the least singular value instead
            // (for a flat particle, the one its sphere centres do not span).
            let least = (0..3)
                .min_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]))
                .unwrap_or(2);
            let mut col = v.column_mut(least);
            col *= -1.0;
        }
        let r = v * u.transpose();
        let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
        (c, Rotation::from_rotation_matrix(&rot))
    }

    /// The particle each body belongs to (an index into [`World::particles`]).
    pub fn particle_of_bodies(&self) -> Vec<u32> {
        let mut out = vec![0; self.bodies.len()];
        for (k, p) in self.particles().iter().enumerate() {
            out[p.first..p.first + p.count].fill(k as u32);
        }
        out
    }

    /// Declares `bodies.force`/`torque` to be those of the current state (after restoring
    /// them from a snapshot), so the next step does not re-evaluate them.
    pub fn mark_forces_current(&mut self) {
        self.forces_current = true;
    }
}
