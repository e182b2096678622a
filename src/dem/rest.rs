//! Rest: a world whose bodies are in static equilibrium skips its steps until something
//! comes near it, as the sleeping islands of game and robotics engines do (Box2D, Bullet,
//! rapier), here for the whole world at once.
//!
//! A settled bed waiting for the platen to come down, or a column standing between two
//! still platens, does nothing a step could show: integrating it costs as much as a step
//! under load. The lab's operator moves fast through air; this lets the simulation do the
//! same.
//!
//! **At rest.** Every body stays within [`RestParams::drift`] of where it was (its farthest
//! point, `|dx| + |dtheta| r_b`, with `r_b` its template's bounding radius) for
//! [`RestParams::hold`] of simulated time, checked every [`RestParams::check_every`] steps;
//! every wall that touches a sphere stands still, and every tether is slack. A settled bed
//! does not stop dead: its softest contacts (a Hertz contact is soft and weakly damped at a
//! small overlap) keep rocking single particles at a few hertz with speeds of a millimetre
//! per second for seconds, in place, with amplitudes of a hundredth of a sphere diameter.
//! So rest is judged by where the bodies go, not by how fast they go: a body at the top of
//! a bounce, or a packing that creeps, leaves its place within the hold; a particle rocking
//! in its place does not. A packing creeping slower than `drift / hold` counts as at rest.
//! Without gravity nothing rests.
//!
//! **Calm.** The rocking can last: a clump rolling to and fro on another's sphere, or on a
//! frictionless wall, loses energy only as far as its overlaps change, and the contact law
//! has no rolling resistance. While a world may rest (walls that touch it still, tethers
//! slack) and its mean kinetic energy per particle is below [`RestParams::calm_energy`], the
//! watch damps every body's motion at [`RestParams::calm`] (viscous, `a -= c v`,
//! `dL/dt -= c L`): dynamic relaxation, as quasi-static DEM codes do throughout (Cundall's
//! local damping in PFC and Yade). It takes out such oscillations within a few `1/c`; on a
//! body creeping at `v` it is a drag of `c v`, 0.16 m/s^2 (1.6 % of g) at the 8 mm/s rms a
//! body has at `calm_energy`, above which the damping is off. It does slow an instability
//! near its onset (a column starting to topple at a growth rate `l` grows at
//! `sqrt(c^2/4 + l^2) - c/2` instead), so wherever stability is the question, the caller
//! turns it off ([`RestWatch::set_calm`]): the column procedures do from un-moulding on.
//! It ends the moment anything stops the world from resting, and when the rest begins.
//! Calm and drift together make a test of the forces: under the damping a body driven by a
//! net force `m a` creeps at `a / c` and so leaves its place within the hold unless
//! `a < c drift / hold` (5e-3 m/s^2, 0.05 % of g, by default); a body the forces leave at
//! rest or merely rocking, or coasting with no force at all, is brought to rest.
//!
//! **Resting.** A resting world's steps only advance its clock, its walls' motion laws and
//! its tethers' anchors ([`RestWatch::skip`]); bodies, contacts and the walls' loads stay as
//! they were. Before every step [`RestWatch::may_skip`] checks that nothing disturbed the
//! rest, and wakes the world at once if anything did:
//!
//! - a body was added, or the state was set from outside ([`World::touch`],
//!   [`World::set_body_state`]: the world's forces are no longer current);
//! - the parameters (gravity, step) or the materials changed;
//! - a wall that touched a sphere when the rest began changed at all (moved, left, was
//!   removed);
//! - any other wall changed and came within [`RestParams::margin`] of a sphere: its gap
//!   to the bed is found over all spheres (conservative, [`super::wall::Wall::gap`]), and
//!   since a rigidly translated wall's gap changes by at most the distance it moved, the
//!   search is repeated only once the wall has moved by the gap less the margin;
//! - a tether came taut.
//!
//! Nothing of this depends on threads or on the order of anything: resting is as
//! deterministic as stepping. A world that rests counts its skipped steps in
//! [`RestWatch::skipped`].

use crate::math::{Real, Vector};

use super::wall::{Wall, WallShape};
use super::world::World;

/// When a world counts as at rest (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestParams {
    /// Farthest a point of a body may move during the hold and still count as at rest [m]
    /// (default: 0; 0 means 0.02 times the smallest sphere diameter, 26 um for d = 1.3 mm).
    pub drift: Real,
    /// How long the bodies must stay in place before steps are skipped [s] (default: 0.1:
    /// a packing creeping at 0.26 mm/s with d = 1.3 mm is not at rest).
    pub hold: Real,
    /// Steps between two checks of whether the bodies are in place (default: 50).
    pub check_every: u64,
    /// A wall that moves while the world rests wakes it once it comes this close to a
    /// sphere [m] (default: 0; 0 means the world's neighbour skin).
    pub margin: Real,
    /// Viscous damping rate applied to every body while the world is calm but not yet at
    /// rest [1/s] (default: 20; 0: none): see the module docs.
    pub calm: Real,
    /// Mean kinetic energy per particle below which a world that may rest is calm [J]
    /// (default: 1e-9, the clamshell's settle threshold).
    pub calm_energy: Real,
}

impl Default for RestParams {
    fn default() -> Self {
        RestParams {
            drift: 0.0,
            hold: 0.1,
            check_every: 50,
            margin: 0.0,
            calm: 20.0,
            calm_energy: 1e-9,
        }
    }
}

/// What of a wall decides whether it disturbs a resting world.
#[derive(Clone, Debug, PartialEq)]
struct WallKey {
    shape: WallShape,
    material: super::material::MaterialId,
    origin: Vector,
    active: bool,
    pinned: bool,
    edges: bool,
}

impl WallKey {
    fn of(w: &Wall) -> WallKey {
        WallKey {
            shape: w.shape,
            material: w.material,
            origin: w.origin,
            active: w.active,
            pinned: w.pinned,
            edges: w.edges,
        }
    }

    /// Whether the wall changed in anything but its origin.
    fn same_but_origin(&self, w: &Wall) -> bool {
        self.shape == w.shape
            && self.material == w.material
            && self.active == w.active
            && self.pinned == w.pinned
            && self.edges == w.edges
    }
}

/// A wall of a resting world: as it was when its gap was last found, and that gap.
#[derive(Clone, Debug)]
struct RestingWall {
    key: WallKey,
    /// Whether it touched a sphere when the rest began.
    touching: bool,
    /// Its gap to the nearest sphere at `key.origin` [m] (infinite for an inactive wall).
    gap: Real,
}

/// What the world was when its rest began.
#[derive(Clone, Debug)]
struct Resting {
    bodies: usize,
    dt: Real,
    gravity: Vector,
    materials: usize,
    walls: Vec<RestingWall>,
}

/// A quiet spell: where the bodies were when it began.
#[derive(Clone, Debug)]
struct Quiet {
    since: Real,
    bodies: usize,
    position: Vec<Vector>,
    orientation: Vec<crate::math::Rotation>,
}

impl Quiet {
    fn begin(world: &World) -> Quiet {
        Quiet {
            since: world.time,
            bodies: world.bodies.len(),
            position: world.bodies.position.clone(),
            orientation: world.bodies.orientation.clone(),
        }
    }

    /// Whether every body is still within `drift` of its place at the start.
    fn in_place(&self, world: &World, drift: Real) -> bool {
        let b = &world.bodies;
        if b.len() != self.bodies {
            return false;
        }
        (0..b.len()).all(|i| {
            let reach = world.templates[b.template[i].0 as usize].bounding_radius();
            let turn = self.orientation[i].angle_to(&b.orientation[i]);
            (b.position[i] - self.position[i]).norm() + turn * reach <= drift
        })
    }
}

/// Watches a world for rest and skips its steps while it rests. See the module docs.
#[derive(Clone, Debug, Default)]
pub struct RestWatch {
    /// When a world counts as at rest.
    pub params: RestParams,
    /// Whether resting is allowed at all (default: true).
    pub enabled: bool,
    /// The bodies' places at the start of the quiet spell, and when it began [s] (None:
    /// not in a spell).
    quiet: Option<Quiet>,
    /// Steps since the last check.
    since_check: u64,
    resting: Option<Resting>,
    /// The world's own viscous damping while the watch calms it (None: not calming).
    calming: Option<Real>,
    /// Steps skipped so far.
    pub skipped: u64,
    /// Times the world fell to rest so far.
    pub rests: u64,
}

impl RestWatch {
    /// A watch with the given parameters, enabled.
    pub fn new(params: RestParams) -> RestWatch {
        RestWatch {
            params,
            enabled: true,
            ..RestWatch::default()
        }
    }

    /// Whether the world is resting (its steps are skipped).
    pub fn resting(&self) -> bool {
        self.resting.is_some()
    }

    /// Called before a step, once the walls are where the step would put them: whether the
    /// step may be skipped. Wakes the world if anything disturbed its rest.
    pub fn may_skip(&mut self, world: &mut World) -> bool {
        let Some(resting) = self.resting.as_mut() else {
            if self.calming.is_some() && !may_rest(world) {
                // Something moves the walls that touch it, or pulls a tether: no more
                // damping from this step on.
                self.wake_in(world);
            }
            return false;
        };
        if self.enabled && still_resting(resting, world, margin(&self.params, world)) {
            return true;
        }
        self.wake_in(world);
        false
    }

    /// Skips one step of a resting world: the clock, the walls' motion laws and the tethers'
    /// anchors advance; nothing else changes.
    pub fn skip(&mut self, world: &mut World) {
        let dt = world.dt();
        world.time += dt;
        for w in &mut world.walls.walls {
            w.advance_to(world.time);
        }
        for t in &mut world.tethers {
            t.anchor += t.anchor_velocity * dt;
        }
        self.skipped += 1;
    }

    /// Called after a step that was taken: checks, every
    /// [`RestParams::check_every`] steps, whether the bodies are still in place, and lets
    /// the world rest once they have been for [`RestParams::hold`].
    pub fn stepped(&mut self, world: &mut World) {
        if !self.enabled || self.resting.is_some() {
            return;
        }
        self.since_check += 1;
        if self.since_check < self.params.check_every.max(1) {
            return;
        }
        self.since_check = 0;
        if !may_rest(world) {
            self.quiet = None;
            self.stop_calming(world);
            return;
        }
        // Per particle: a flexible particle's beads count as the one particle they make.
        let calm =
            world.kinetic_energy() < self.params.calm_energy * world.particle_count() as Real;
        if calm && self.params.calm > 0.0 && self.calming.is_none() {
            self.calming = Some(world.params.viscous_damping);
            world.params.viscous_damping = world.params.viscous_damping.max(self.params.calm);
        } else if !calm {
            self.stop_calming(world);
        }
        let drift = if self.params.drift > 0.0 {
            self.params.drift
        } else {
            0.04 * world.min_radius()
        };
        match &self.quiet {
            Some(q) if q.in_place(world, drift) => {
                if world.time - q.since + 1e-12 >= self.params.hold {
                    self.stop_calming(world);
                    self.resting = Some(begin_rest(world));
                    self.quiet = None;
                    self.rests += 1;
                }
            }
            Some(_) => {
                self.quiet = Some(Quiet::begin(world));
            }
            None => self.quiet = Some(Quiet::begin(world)),
        }
    }

    /// Ends a rest (or a quiet spell) now: the next steps are taken. A world the watch was
    /// calming gets its own damping back with [`RestWatch::wake_in`].
    pub fn wake(&mut self) {
        self.resting = None;
        self.quiet = None;
        self.since_check = 0;
    }

    /// [`RestWatch::wake`], and the world's own viscous damping back if the watch was
    /// calming it.
    pub fn wake_in(&mut self, world: &mut World) {
        self.wake();
        self.stop_calming(world);
    }

    /// Sets [`RestParams::calm`] to `rate` [1/s] (0: never calm); a world being calmed gets
    /// its own damping back at once if `rate` is 0, the new rate at the next check if not.
    pub fn set_calm(&mut self, world: &mut World, rate: Real) {
        self.params.calm = rate.max(0.0);
        self.stop_calming(world);
    }

    /// Whether the watch is damping the world to calm it.
    pub fn calming(&self) -> bool {
        self.calming.is_some()
    }

    fn stop_calming(&mut self, world: &mut World) {
        if let Some(own) = self.calming.take() {
            world.params.viscous_damping = own;
        }
    }
}

fn margin(params: &RestParams, world: &World) -> Real {
    if params.margin > 0.0 {
        params.margin
    } else {
        world.skin()
    }
}

/// Whether the world may rest at all now: gravity, bodies, forces of the current state,
/// every wall that touches a sphere still, every tether slack.
fn may_rest(world: &World) -> bool {
    let g = world.params.gravity.norm();
    if g.is_nan() || g <= 0.0 || world.bodies.is_empty() || !world.forces_current {
        return false;
    }
    let walls_still = world
        .walls
        .walls
        .iter()
        .all(|w| !w.active || w.contacts == 0 || w.velocity == Vector::zeros());
    walls_still && world.tethers.iter().all(|t| t.force == Vector::zeros())
}

/// The world as its rest begins.
fn begin_rest(world: &World) -> Resting {
    let walls = world
        .walls
        .walls
        .iter()
        .map(|w| RestingWall {
            key: WallKey::of(w),
            touching: w.active && w.contacts > 0,
            gap: gap_of(w, world),
        })
        .collect();
    Resting {
        bodies: world.bodies.len(),
        dt: world.dt(),
        gravity: world.params.gravity,
        materials: world.materials.len(),
        walls,
    }
}

/// The smallest gap between an active wall and any sphere [m] (infinite when inactive).
fn gap_of(w: &Wall, world: &World) -> Real {
    if !w.active {
        return Real::INFINITY;
    }
    let s = &world.spheres;
    s.position
        .iter()
        .zip(&s.radius)
        .map(|(x, r)| w.gap(x, *r))
        .fold(Real::INFINITY, Real::min)
}

/// Whether nothing has disturbed a resting world (see the module docs); updates the walls'
/// gaps where they had to be found again.
fn still_resting(resting: &mut Resting, world: &World, margin: Real) -> bool {
    if !world.forces_current
        || world.bodies.len() != resting.bodies
        || world.dt() != resting.dt
        || world.params.gravity != resting.gravity
        || world.materials.len() != resting.materials
        || world.walls.walls.len() != resting.walls.len()
    {
        return false;
    }
    for (w, r) in world.walls.walls.iter().zip(resting.walls.iter_mut()) {
        if r.key.origin == w.origin && r.key.same_but_origin(w) {
            continue;
        }
        if r.touching {
            return false;
        }
        // A wall moved by translation only: its gap fell by at most the distance moved.
        let moved = (w.origin - r.key.origin).norm();
        if r.key.same_but_origin(w) && r.gap - moved > margin {
            continue;
        }
        let gap = gap_of(w, world);
        if gap <= margin {
            return false;
        }
        r.key = WallKey::of(w);
        r.gap = gap;
    }
    world.tethers.iter().all(|t| {
        let b = t.body.0 as usize;
        let point = world.bodies.position[b] + world.bodies.orientation[b] * t.point;
        (t.anchor - point).norm() <= t.rest_length
    })
}

#[cfg(test)]
mod tests {
    //! A sphere dropped on a floor bounces, comes to rest and then rests: its steps are
    //! skipped and nothing of its state changes, while the clock goes on. What must wake it
    //! does (a plane coming down onto it, a body added, the floor moving under it), what is
    //! no disturbance does not (a wall far away moving), and what never stops moving never
    //! rests (a sphere sliding at 1 mm/s on a frictionless floor).
    use super::*;
    use crate::dem::{
        BodyState, BodyTemplate, Material, Pipeline, Shape, Wall, WallMotion, WallShape,
        WorldParams,
    };
    use crate::math::vector;

    const R: Real = 1e-3;

    fn world(friction: Real) -> World {
        let mut w = World::new(WorldParams {
            dt: 2e-6,
            ..WorldParams::default()
        });
        let m = w
            .add_material(Material {
                name: "grain".into(),
                young: 1e7,
                poisson: 0.3,
                density: 1000.0,
                friction,
                restitution: 0.5,
            })
            .unwrap();
        w.add_wall(Wall::new(
            "floor",
            WallShape::Plane {
                normal: vector(0.0, 0.0, 1.0),
            },
            m,
            Vector::zeros(),
        ));
        let t = w.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), 1000.0));
        w.add_body(t, m, BodyState::at(vector(0.0, 0.0, 1.5 * R)));
        w
    }

    /// Steps `world` `n` times under the watch; the steps skipped.
    fn run(world: &mut World, pipeline: &mut Pipeline, watch: &mut RestWatch, n: u64) -> u64 {
        let before = watch.skipped;
        for _ in 0..n {
            if watch.may_skip(world) {
                watch.skip(world);
            } else {
                pipeline.step(world).unwrap();
                watch.stepped(world);
            }
        }
        watch.skipped - before
    }

    /// Runs until the world rests (at most `limit` steps); the time it took [s].
    fn until_rest(world: &mut World, pipeline: &mut Pipeline, watch: &mut RestWatch) -> Real {
        let t0 = world.time;
        for _ in 0..400_000 {
            run(world, pipeline, watch, 1);
            if watch.resting() {
                return world.time - t0;
            }
        }
        panic!("never rested");
    }

    #[test]
    fn a_dropped_sphere_rests_once_in_place_and_its_state_stays_as_it_was() {
        let mut w = world(0.5);
        let mut p = Pipeline::new(1);
        let mut watch = RestWatch::new(RestParams::default());
        let t = until_rest(&mut w, &mut p, &mut watch);
        // It fell half a radius and bounced: not at rest before it has been in place for
        // the hold.
        assert!(t > watch.params.hold, "rested after {t} s");
        let z = w.bodies.position[0].z;
        assert!((z - R).abs() < 0.05 * R, "resting at z = {z}");
        let (hash, step, time) = (w.state_hash(), w.step, w.time);
        assert_eq!(run(&mut w, &mut p, &mut watch, 1000), 1000);
        assert_eq!((w.state_hash(), w.step), (hash, step));
        assert!((w.time - time - 1000.0 * w.dt()).abs() < 1e-12);
        // The floor still carries the sphere's weight.
        let weight = w.bodies.mass[0] * 9.81;
        assert!((w.walls.walls[0].force.z + weight).abs() < 0.01 * weight);
    }

    #[test]
    fn a_plane_coming_down_wakes_the_world_before_it_touches() {
        let mut w = world(0.5);
        let mut platen = Wall::new(
            "platen",
            WallShape::Plane {
                normal: vector(0.0, 0.0, -1.0),
            },
            crate::dem::MaterialId(0),
            vector(0.0, 0.0, 20.0 * R),
        );
        platen.motion = WallMotion::Velocity(vector(0.0, 0.0, -0.05));
        let platen = w.add_wall(platen);
        // Hold the platen still until the sphere rests.
        w.walls.get_mut(platen).motion = WallMotion::Fixed;
        let mut p = Pipeline::new(1);
        let mut watch = RestWatch::new(RestParams::default());
        until_rest(&mut w, &mut p, &mut watch);
        let now = w.time;
        w.walls
            .get_mut(platen)
            .set_motion(WallMotion::Velocity(vector(0.0, 0.0, -0.05)), now);
        // The platen travels 18 R = 18 mm at 50 mm/s: 0.36 s, 180,000 steps; the world
        // rests through most of it and is awake before the platen reaches the sphere.
        let mut skipped = 0;
        loop {
            let gap = w.walls.walls[platen.0 as usize].gap(&w.spheres.position[0], R);
            if gap <= 0.0 {
                assert!(!watch.resting(), "resting while the platen touches");
                break;
            }
            skipped += run(&mut w, &mut p, &mut watch, 1);
        }
        assert!(skipped > 150_000, "skipped only {skipped} steps");
        // It comes to press on the sphere: the steps are taken.
        let skipped_after = run(&mut w, &mut p, &mut watch, 2000);
        assert_eq!(skipped_after, 0);
        assert!(w.walls.walls[platen.0 as usize].force.z > 0.0);
        // Pressed by a moving wall, the world is neither calmed nor resting.
        assert!(!watch.calming() && w.params.viscous_damping == 0.0);
    }

    #[test]
    fn a_calm_world_is_damped_until_it_rests_and_gets_its_own_damping_back() {
        let mut w = world(0.5);
        w.params.viscous_damping = 0.5;
        let mut p = Pipeline::new(1);
        let mut watch = RestWatch::new(RestParams::default());
        let mut calmed = false;
        for _ in 0..400_000 {
            run(&mut w, &mut p, &mut watch, 1);
            if watch.calming() {
                calmed = true;
                assert_eq!(w.params.viscous_damping, watch.params.calm);
            }
            if watch.resting() {
                break;
            }
        }
        assert!(calmed && watch.resting());
        assert_eq!(w.params.viscous_damping, 0.5);
    }

    #[test]
    fn a_body_added_or_the_floor_moving_wakes_it_and_a_far_wall_does_not() {
        let mut w = world(0.5);
        let mut far = Wall::new(
            "far",
            WallShape::Plane {
                normal: vector(-1.0, 0.0, 0.0),
            },
            crate::dem::MaterialId(0),
            vector(0.05, 0.0, 0.0),
        );
        far.motion = WallMotion::Fixed;
        let far = w.add_wall(far);
        let mut p = Pipeline::new(1);
        let mut watch = RestWatch::new(RestParams::default());
        until_rest(&mut w, &mut p, &mut watch);
        // A wall 5 cm away moving 1 cm closer: still at rest.
        let now = w.time;
        w.walls
            .get_mut(far)
            .set_motion(WallMotion::Velocity(vector(-0.1, 0.0, 0.0)), now);
        assert_eq!(run(&mut w, &mut p, &mut watch, 50_000), 50_000);
        let now = w.time;
        w.walls.get_mut(far).set_motion(WallMotion::Fixed, now);
        assert!(watch.resting());
        // The floor (touching the sphere) moves by a nanometre: awake at once.
        w.walls.walls[0].origin.x += 1e-9;
        assert!(!watch.may_skip(&mut w));
        until_rest(&mut w, &mut p, &mut watch);
        // A body added.
        let t = w.bodies.template[0];
        let m = w.spheres.material[0];
        w.add_body(t, m, BodyState::at(vector(0.01, 0.0, 3.0 * R)));
        assert!(!watch.may_skip(&mut w));
        assert!(!watch.resting());
    }

    #[test]
    fn a_sphere_sliding_slowly_never_rests_unless_calmed_to_a_stop() {
        let slide = |calm: Real| {
            let mut w = world(0.0);
            let mut p = Pipeline::new(1);
            let mut watch = RestWatch::new(RestParams {
                calm,
                ..RestParams::default()
            });
            run(&mut w, &mut p, &mut watch, 100_000);
            // On the frictionless floor, set sliding at 1 mm/s: it moves 0.1 mm in the hold,
            // five times the drift allowed.
            let mut s = BodyState::at(w.bodies.position[0]);
            s.velocity = vector(1e-3, 0.0, 0.0);
            w.set_body_state(crate::dem::BodyId(0), s);
            let skipped = run(&mut w, &mut p, &mut watch, 200_000);
            (skipped, w.bodies.position[0].x)
        };
        // Left alone, it coasts on: 0.4 mm in 0.4 s, never at rest.
        let (skipped, x) = slide(0.0);
        assert_eq!(skipped, 0);
        assert!((x - 0.4e-3).abs() < 1e-5, "{x}");
        // Calmed, its coasting (no force drives it) is damped out within a few 1/c, after
        // 1 mm/s / c = 0.05 mm, and then it rests.
        let (skipped, x) = slide(20.0);
        assert!(skipped > 100_000, "{skipped}");
        assert!((x - 0.05e-3).abs() < 5e-6, "{x}");
    }
}
