//! Scene builders and closed-form results shared by the physics tests.
//!
//! The contact formulas here are written out from the textbooks, independently of the
//! engine's own coefficient tables, so that a test compares the engine with theory:
//!
//! - effective modulus of two materials (Johnson, *Contact Mechanics*, eq. 4.22):
//!   `1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2`;
//! - Hertz normal force `F = 4/3 E* sqrt(R*) delta^(3/2)` and the elastic energy it stores,
//!   `U = integral F d(delta) = 8/15 E* sqrt(R*) delta^(5/2)`;
//! - mass of a sphere `4/3 pi r^3 rho` and its moment of inertia `2/5 m r^2`.
//!
//! [`run_impact`] drives a binary head-on (or oblique) impact of a sphere against a sphere or
//! a plane and records, at every step, the overlap computed from the positions, the contact
//! force the engine reports and whether the engine counts a contact.

use granlab::dem::timestep::HertzImpact;
use granlab::dem::{
    BodyState, BodyTemplate, Material, Pipeline, Shape, Wall, WallShape, World, WorldParams,
};
use granlab::math::{identity_rotation, vector, Real, Vector};

/// Poisson ratio of every test material [-].
pub const POISSON: Real = 0.3;
/// Density of every test material [kg/m^3].
pub const DENSITY: Real = 1000.0;

/// A material with the test Poisson ratio and density.
pub fn material(name: &str, young: Real, friction: Real, restitution: Real) -> Material {
    Material {
        name: name.to_string(),
        young,
        poisson: POISSON,
        density: DENSITY,
        friction,
        restitution,
    }
}

/// Effective Young's modulus of a contact between `a` and `b` [Pa].
pub fn effective_modulus(a: &Material, b: &Material) -> Real {
    1.0 / ((1.0 - a.poisson * a.poisson) / a.young + (1.0 - b.poisson * b.poisson) / b.young)
}

/// Mass of a solid sphere [kg].
pub fn sphere_mass(radius: Real, density: Real) -> Real {
    4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) * density
}

/// Hertz normal force [N].
pub fn hertz_force(e_star: Real, r_eff: Real, delta: Real) -> Real {
    if delta <= 0.0 {
        return 0.0;
    }
    4.0 / 3.0 * e_star * r_eff.sqrt() * delta.powf(1.5)
}

/// Elastic energy stored in a Hertz contact [J].
pub fn hertz_energy(e_star: Real, r_eff: Real, delta: Real) -> Real {
    if delta <= 0.0 {
        return 0.0;
    }
    8.0 / 15.0 * e_star * r_eff.sqrt() * delta.powf(2.5)
}

/// Parameters without gravity and with a given time step [s] (all guards at their defaults).
pub fn free_params(dt: Real) -> WorldParams {
    WorldParams {
        gravity: Vector::zeros(),
        dt,
        ..WorldParams::default()
    }
}

/// Relative difference `|measured - expected| / |expected|`.
pub fn rel(measured: Real, expected: Real) -> Real {
    (measured - expected).abs() / expected.abs()
}

/// What a sphere hits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// Another sphere (of [`ImpactSetup::partner_radius`]) moving the other way, the centre of
    /// mass at rest.
    Sphere,
    /// The plane `z = 0` (a floor with normal +z).
    Plane,
}

/// A binary impact.
#[derive(Clone, Debug)]
pub struct ImpactSetup {
    /// What is hit.
    pub target: Target,
    /// Sphere radius [m].
    pub radius: Real,
    /// Radius of the other sphere [m] (ignored for [`Target::Plane`]).
    pub partner_radius: Real,
    /// Material of the sphere(s).
    pub sphere: Material,
    /// Material of the plane (ignored for [`Target::Sphere`]).
    pub wall: Material,
    /// Normal approach speed: relative speed of the two spheres, or speed towards the plane
    /// [m/s].
    pub normal_speed: Real,
    /// Tangential speed: along +x against the plane; of the first sphere relative to the
    /// second along +y [m/s].
    pub tangential_speed: Real,
    /// Time step as a fraction of the analytic (undamped) contact time [-].
    pub dt_fraction: Real,
}

impl ImpactSetup {
    /// A head-on impact with the contact time resolved by 2000 steps.
    pub fn head_on(target: Target, sphere: Material, wall: Material, speed: Real) -> ImpactSetup {
        ImpactSetup {
            target,
            radius: 1.0e-3,
            partner_radius: 1.0e-3,
            sphere,
            wall,
            normal_speed: speed,
            tangential_speed: 0.0,
            dt_fraction: 1.0 / 2000.0,
        }
    }

    /// Effective mass [kg], effective radius [m] and effective modulus [Pa] of the contact.
    pub fn effective(&self) -> (Real, Real, Real) {
        let m = sphere_mass(self.radius, self.sphere.density);
        match self.target {
            Target::Sphere => {
                let (r1, r2) = (self.radius, self.partner_radius);
                let m2 = sphere_mass(r2, self.sphere.density);
                let e_star = effective_modulus(&self.sphere, &self.sphere);
                (m * m2 / (m + m2), r1 * r2 / (r1 + r2), e_star)
            }
            Target::Plane => (m, self.radius, effective_modulus(&self.sphere, &self.wall)),
        }
    }

    /// The analytic elastic impact.
    pub fn theory(&self) -> HertzImpact {
        let (m, r, e) = self.effective();
        HertzImpact::new(m, r, e, self.normal_speed)
    }
}

/// One step of an impact.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    /// Simulation time [s].
    pub time: Real,
    /// Overlap from the positions [m] (negative: a gap).
    pub overlap: Real,
    /// Magnitude of the contact force the engine reports [N].
    pub force: Real,
    /// Whether the engine counts a contact.
    pub touching: bool,
    /// Unit contact normal, from the (first) sphere's centre towards the other sphere or the
    /// plane [-].
    pub normal: Vector,
}

/// The record of an impact, and the world after it.
pub struct ImpactRun {
    /// Step 0 (the initial state) and every step after it.
    pub samples: Vec<Sample>,
    /// The world when the run stopped (a few steps after the contact ended).
    pub world: World,
}

impl ImpactRun {
    /// Largest overlap [m].
    pub fn peak_overlap(&self) -> Real {
        self.samples
            .iter()
            .map(|s| s.overlap)
            .fold(Real::NEG_INFINITY, Real::max)
    }

    /// The contact normal at the largest overlap (mid-impact).
    pub fn normal_at_peak(&self) -> Vector {
        let peak = self.peak_overlap();
        self.samples
            .iter()
            .find(|s| s.overlap == peak)
            .expect("a peak")
            .normal
    }

    /// Largest contact force [N].
    pub fn peak_force(&self) -> Real {
        self.samples.iter().map(|s| s.force).fold(0.0, Real::max)
    }

    /// Contact duration [s]: the two zero crossings of the overlap, each located by linear
    /// interpolation between the steps around it (the overlap is linear in time there).
    pub fn duration(&self) -> Real {
        let s = &self.samples;
        let first = s
            .iter()
            .position(|x| x.overlap > 0.0)
            .expect("the spheres never touched");
        let last = s
            .iter()
            .rposition(|x| x.overlap > 0.0)
            .expect("the spheres never touched");
        assert!(
            first > 0 && last + 1 < s.len(),
            "the run must start and end apart"
        );
        assert!(
            s[first..=last].iter().all(|x| x.overlap > 0.0),
            "the contact was broken and made again"
        );
        let cross = |a: &Sample, b: &Sample| {
            a.time + (b.time - a.time) * a.overlap / (a.overlap - b.overlap)
        };
        cross(&s[last], &s[last + 1]) - cross(&s[first - 1], &s[first])
    }
}

/// Runs an impact: starts the bodies 10 steps apart (along x for two spheres), steps until
/// the contact has ended (plus 5 steps), recording every step.
pub fn run_impact(setup: &ImpactSetup) -> ImpactRun {
    let theory = setup.theory();
    let dt = theory.duration * setup.dt_fraction;
    let r = setup.radius;
    let r2 = setup.partner_radius;
    let v = setup.normal_speed;
    let gap = 10.0 * v * dt;
    let mut world = World::new(free_params(dt));
    let grain = world
        .add_material(setup.sphere.clone())
        .expect("valid material");
    let t = world.add_template(BodyTemplate::new(
        &Shape::sphere(2.0 * r),
        setup.sphere.density,
    ));
    match setup.target {
        Target::Sphere => {
            // Centre of mass at rest: speeds in inverse proportion to the masses.
            let (m1, m2) = (
                sphere_mass(r, setup.sphere.density),
                sphere_mass(r2, setup.sphere.density),
            );
            let t2 = world.add_template(BodyTemplate::new(
                &Shape::sphere(2.0 * r2),
                setup.sphere.density,
            ));
            let share = |m: Real| m / (m1 + m2);
            let (vn, vt) = (v, setup.tangential_speed);
            let first = (-(r + 0.5 * gap), vector(vn, vt, 0.0) * share(m2), t);
            let second = (r2 + 0.5 * gap, vector(-vn, -vt, 0.0) * share(m1), t2);
            for (x, u, t) in [first, second] {
                world.add_body(
                    t,
                    grain,
                    BodyState {
                        position: vector(x, 0.0, 0.0),
                        orientation: identity_rotation(),
                        velocity: u,
                        angular_velocity: Vector::zeros(),
                    },
                );
            }
        }
        Target::Plane => {
            let wm = world
                .add_material(setup.wall.clone())
                .expect("valid material");
            world.add_wall(Wall::new(
                "floor",
                WallShape::Plane {
                    normal: vector(0.0, 0.0, 1.0),
                },
                wm,
                Vector::zeros(),
            ));
            world.add_body(
                t,
                grain,
                BodyState {
                    position: vector(0.0, 0.0, r + gap),
                    orientation: identity_rotation(),
                    velocity: vector(setup.tangential_speed, 0.0, -v),
                    angular_velocity: Vector::zeros(),
                },
            );
        }
    }
    let measure = |w: &World| -> Sample {
        let b = &w.bodies;
        let (overlap, force, touching, normal) = match setup.target {
            Target::Sphere => (
                r + r2 - (b.position[1] - b.position[0]).norm(),
                b.force[0].norm(),
                w.contacts.touching > 0,
                (b.position[1] - b.position[0]).normalize(),
            ),
            Target::Plane => (
                r - b.position[0].z,
                w.walls.walls[0].force.norm(),
                w.contacts.wall_touching > 0,
                vector(0.0, 0.0, -1.0),
            ),
        };
        Sample {
            time: w.time,
            overlap,
            force,
            touching,
            normal,
        }
    };
    let mut pipeline = Pipeline::new(1);
    let mut samples = vec![measure(&world)];
    let mut ended_at = None;
    while ended_at.is_none_or(|e| samples.len() < e + 5) {
        assert!(samples.len() < 200_000, "impact did not end");
        pipeline
            .step(&mut world)
            .expect("an impact at a fine step must not blow up");
        let s = measure(&world);
        if ended_at.is_none() && s.overlap <= 0.0 && samples.iter().any(|x| x.overlap > 0.0) {
            ended_at = Some(samples.len());
        }
        samples.push(s);
    }
    ImpactRun { samples, world }
}
