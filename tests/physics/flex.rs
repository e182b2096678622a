//! Flexible particles ([`granlab::dem::flex`]): beads held in a particle's shape by bonds.
//!
//! - A straight chain of beads resting on two supports under its own weight sags at mid-span
//!   by Euler-Bernoulli's `5 w L^4 / (384 E I)` for a simply supported beam under a uniform
//!   load `w` (`I = pi r^4 / 4`, the rod's second moment).
//! - Ten times softer under a tenth of the gravity, the same chain rests in the same shape
//!   (a quasi-static state depends on the loads only through `sigma / E`); under the full
//!   gravity it sags ten times as far.
//! - A free, undamped, deformed Z in zero gravity keeps its total energy (kinetic plus the
//!   bonds' elastic energy) and its momentum: the bonds are internal, conservative forces.
//! - A flexible Z dropped onto a floor comes to rest in its own shape (the fitted pose puts
//!   every bead within a small fraction of a radius of the rigid shape's sphere).
//! - A step longer than the bonds allow is refused, naming the limit.
//! - Poured flexible Z give bitwise the same state on one thread and on two.

use granlab::dem::{
    pour, BlowUp, BodyState, BodyTemplate, CylinderRegion, Pipeline, PourParams, Shape, SphereSpec,
    Wall, WallShape, World, WorldParams,
};
use granlab::math::{vector, Real, Vector};

use super::support::{free_params, material, rel, DENSITY, POISSON};

const D: Real = 1.3e-3;
const YOUNG: Real = 1.0e7;

/// An empty world of `params` with a floor at z = 0, and its one material (Young's modulus
/// `young` [Pa], friction and restitution 0.5), the grains' and the floor's.
fn on_a_floor(params: WorldParams, young: Real) -> (World, granlab::dem::MaterialId) {
    let mut world = World::new(params);
    let grain = world
        .add_material(material("grain", young, 0.5, 0.5))
        .unwrap();
    world.add_wall(Wall::new(
        "floor",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        grain,
        Vector::zeros(),
    ));
    (world, grain)
}

/// A straight chain of `N_BEAM` beads of Young's modulus `young` [Pa] resting on two
/// cylindrical supports under gravity `g` [m/s^2], brought to rest (viscous damping):
/// returns the world and the chain's mid-span sag [m].
fn beam_on_supports(young: Real, g: Real) -> (World, Real) {
    let n = N_BEAM;
    let r = 0.5 * D;
    let mut world = World::new(WorldParams {
        dt: 2e-6,
        viscous_damping: 400.0,
        gravity: vector(0.0, 0.0, -g),
        ..WorldParams::default()
    });
    let grain = world
        .add_material(material("grain", young, 0.5, 0.5))
        .unwrap();
    let spheres = (0..n)
        .map(|i| SphereSpec::new(vector(i as Real * D, 0.0, 0.0), r))
        .collect();
    let rod = Shape::custom("rod21", spheres).unwrap();
    let t = world.add_template(BodyTemplate::new(&rod, DENSITY));
    world.make_flexible(t).unwrap();
    let span = (n - 1) as Real * D;
    let support_r = 1e-3;
    for (name, x) in [("left", -0.5 * span), ("right", 0.5 * span)] {
        world.add_wall(Wall::new(
            name,
            WallShape::Cylinder {
                axis: vector(0.0, 1.0, 0.0),
                radius: support_r,
                inside: false,
                half_length: None,
            },
            grain,
            vector(x, 0.0, -support_r - r),
        ));
    }
    world.add_body(t, grain, BodyState::at(vector(0.0, 0.0, 0.0)));
    let mut pipeline = Pipeline::new(1);
    pipeline.run(&mut world, 100_000).unwrap();
    let z: Vec<Real> = world.bodies.position.iter().map(|p| p.z).collect();
    let sag = 0.5 * (z[0] + z[n - 1]) - z[n / 2];
    (world, sag)
}

/// Beads in [`beam_on_supports`].
const N_BEAM: usize = 21;

#[test]
fn a_chain_of_beads_on_two_supports_sags_as_a_beam() {
    let (n, r) = (N_BEAM, 0.5 * D);
    let (world, sag) = beam_on_supports(YOUNG, 9.81);
    let span = (n - 1) as Real * D;
    let bead_mass = world.bodies.mass[0];
    let w = bead_mass * 9.81 / D;
    let ei = YOUNG * std::f64::consts::PI * r.powi(4) / 4.0;
    let expected = 5.0 * w * span.powi(4) / (384.0 * ei);
    let speed = world
        .bodies
        .velocity
        .iter()
        .map(|v| v.norm())
        .fold(0.0, Real::max);
    assert!(speed < 1e-5, "at rest: fastest bead {speed} m/s");
    // The 19 interior beads are point loads, not a uniform load: within 5 %.
    println!("mid-span sag {sag:.4e} m, Euler-Bernoulli {expected:.4e} m");
    assert!(
        rel(sag, expected) < 0.05,
        "mid-span sag {sag:.4e} m, Euler-Bernoulli {expected:.4e} m"
    );
}

/// The similarity the lab's flexible tests stand on (`procedures/lib/column.rhai`,
/// `lighten`): a quasi-static state of elastic particles on Hertz contacts depends on the
/// loads only through `sigma / E`, so a beam ten times softer under a tenth of the gravity
/// rests in the same shape, on the same support overlaps; under the full gravity it sags
/// ten times as far (bending is linear in `w / E`).
#[test]
fn a_softer_beam_under_less_gravity_rests_in_the_same_shape() {
    let (stiff, sag) = beam_on_supports(YOUNG, 9.81);
    let (similar, sag_similar) = beam_on_supports(0.1 * YOUNG, 0.981);
    let (_, sag_soft) = beam_on_supports(0.1 * YOUNG, 9.81);
    println!(
        "sag {sag:.4e} m; a tenth of E and of g {sag_similar:.4e} m; a tenth of E {sag_soft:.4e} m"
    );
    assert!(
        rel(sag_similar, sag) < 0.01,
        "{sag_similar:.4e} against {sag:.4e} m"
    );
    // Not exactly ten times: the end beads the sag is measured from rest on Hertz contacts,
    // whose overlap grows as (F / E)^(2/3), and turn with the beam's slope there.
    assert!(
        rel(sag_soft, 10.0 * sag) < 0.05,
        "{sag_soft:.4e} against 10 x {sag:.4e} m"
    );
    let worst = stiff
        .bodies
        .position
        .iter()
        .zip(&similar.bodies.position)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, Real::max);
    assert!(
        worst < 0.01 * sag,
        "a bead {worst:.3e} m apart (sag {sag:.3e} m)"
    );
}

/// A Z with every bead displaced a little from its place.
fn deformed_z(world: &mut World) -> usize {
    let grain = world
        .add_material(material("grain", YOUNG, 0.5, 0.5))
        .unwrap();
    let t = world.add_template(BodyTemplate::new(&Shape::z(D), DENSITY));
    world.make_flexible(t).unwrap();
    world.add_body(t, grain, BodyState::at(vector(0.0, 0.0, 0.0)));
    let n = world.bodies.len();
    for i in 0..n {
        let mut s = BodyState::at(world.bodies.position[i]);
        let k = i as Real;
        s.position += vector((1.3 * k).sin(), (0.7 * k).cos(), (2.1 * k).sin()) * 2e-5;
        world.set_body_state(granlab::dem::BodyId(i as u32), s);
    }
    n
}

#[test]
fn a_free_undamped_z_keeps_its_energy_and_momentum() {
    let mut world = World::new(free_params(2e-6));
    world.params.energy_check_interval = 0;
    let n = deformed_z(&mut world);
    world.flex.damping_ratio = 0.0;
    let mut pipeline = Pipeline::new(1);
    pipeline.evaluate_forces(&mut world).unwrap();
    let e0 = world.kinetic_energy() + world.flex.energy;
    assert!(e0 > 0.0);
    let mut worst: Real = 0.0;
    for _ in 0..200 {
        pipeline.run(&mut world, 100).unwrap();
        let e = world.kinetic_energy() + world.flex.energy;
        worst = worst.max(rel(e, e0));
    }
    // Velocity Verlet: a bounded energy error of order (omega dt)^2, no drift.
    assert!(worst < 0.01, "energy error {worst}");
    let p: Vector = (0..n)
        .map(|i| world.bodies.velocity[i] * world.bodies.mass[i])
        .sum();
    let scale = world.bodies.mass[0] * (2.0 * e0 / world.bodies.mass[0]).sqrt();
    assert!(p.norm() < 1e-10 * scale, "momentum {p}");
}

#[test]
fn a_dropped_flexible_z_rests_in_its_shape() {
    let (mut world, grain) = on_a_floor(
        WorldParams {
            dt: 2e-6,
            ..WorldParams::default()
        },
        YOUNG,
    );
    let t = world.add_template(BodyTemplate::new(&Shape::z(D), DENSITY));
    world.make_flexible(t).unwrap();
    let tilt = granlab::math::Rotation::from_axis_angle(&Vector::x_axis(), 0.3);
    world.add_body(
        t,
        grain,
        BodyState {
            position: vector(0.0, 0.0, 0.012),
            orientation: tilt,
            velocity: vector(0.0, 0.0, -0.3),
            angular_velocity: vector(5.0, 0.0, 0.0),
        },
    );
    assert_eq!(world.particle_count(), 1);
    let mut pipeline = Pipeline::new(1);
    pipeline.run(&mut world, 150_000).unwrap();
    let p = world.particles()[0];
    let (c, q) = world.particle_pose(&p);
    let template = &world.templates[t.0 as usize];
    let worst = template
        .spheres
        .iter()
        .enumerate()
        .map(|(k, s)| (c + q * s.centre - world.bodies.position[k]).norm())
        .fold(0.0, Real::max);
    assert!(
        worst < 0.02 * 0.5 * D,
        "a bead is {worst:.3e} m off the rigid shape"
    );
    let lowest = world
        .bodies
        .position
        .iter()
        .map(|x| x.z)
        .fold(Real::INFINITY, Real::min);
    assert!(lowest < 0.5 * D, "on the floor: lowest bead at {lowest}");
    let _ = POISSON;
}

#[test]
fn a_step_too_long_for_the_bonds_is_refused() {
    let mut world = World::new(free_params(2e-5));
    deformed_z(&mut world);
    let mut pipeline = Pipeline::new(1);
    match pipeline.run(&mut world, 10) {
        Err(e @ BlowUp::BondStep { dt, limit, .. }) => {
            assert!(dt > limit, "{e}");
            assert!(e.to_string().contains("too long for the bonds"), "{e}");
        }
        other => panic!("expected the step refused, got {other:?}"),
    }
}

fn poured(threads: usize) -> World {
    let (mut world, grain) = on_a_floor(WorldParams::default(), YOUNG);
    let z = world.add_template(BodyTemplate::new(&Shape::z(D), 1170.0));
    world.make_flexible(z).unwrap();
    let region = CylinderRegion {
        base: Vector::zeros(),
        radius: 0.03,
        height: 0.1,
    };
    let mut p = PourParams::new(300, 5);
    p.velocity = vector(0.0, 0.0, -0.5);
    pour(&mut world, z, grain, &region, &p).expect("room for the particles");
    assert_eq!(world.particle_count(), 300);
    assert_eq!(world.bodies.len(), 300 * 22);
    let mut pipeline = Pipeline::new(threads);
    pipeline.serial_below = 0;
    if let Err(e) = pipeline.run(&mut world, 3000) {
        panic!("{e}");
    }
    world
}

#[test]
fn poured_flexible_z_are_bitwise_the_same_on_one_thread_and_two() {
    let (one, two) = (poured(1), poured(2));
    assert_eq!(one.state_hash(), two.state_hash());
    assert!(one.contacts.touching > 0, "the particles touch");
}

/// A bed of rigid Z and spheres on a floor, with a Z on a wire, turned flexible in place:
/// the spheres stay where they are, the kinetic energy and momentum are those of the rigid
/// bodies, every contact carries on with its overlap, each particle's beads share one
/// contact group of their own, and the wire follows its particle.
#[test]
fn rigid_z_turned_flexible_carry_on_where_they_were() {
    let (mut world, grain) = on_a_floor(WorldParams::default(), YOUNG);
    let z = world.add_template(BodyTemplate::new(&Shape::z(D), 1170.0));
    let ball = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * D), 1170.0));
    let region = CylinderRegion {
        base: Vector::zeros(),
        radius: 0.02,
        height: 0.05,
    };
    let mut p = PourParams::new(40, 3);
    p.velocity = vector(0.0, 0.0, -0.5);
    pour(&mut world, z, grain, &region, &p).unwrap();
    let mut p = PourParams::new(20, 4);
    p.velocity = vector(0.1, 0.0, -0.5);
    pour(&mut world, ball, grain, &region, &p).unwrap();
    let hooked = granlab::dem::BodyId(7);
    assert_eq!(world.bodies.template[7], z);
    let point = world.templates[z.0 as usize].spheres[3].centre;
    world.tethers.push(granlab::dem::Tether::new(
        "wire",
        hooked,
        point,
        vector(0.0, 0.0, 0.2),
        10.0,
        1.0,
    ));
    let mut pipeline = Pipeline::new(1);
    pipeline.run(&mut world, 40_000).unwrap();
    let tied_at = world.spheres.position[world.bodies.first_sphere[7] as usize + 3];
    let before = granlab::dem::contact_list(&world);
    let (ke, positions) = (world.kinetic_energy(), world.spheres.position.clone());
    let momentum: Vector = (0..world.bodies.len())
        .map(|i| world.bodies.velocity[i] * world.bodies.mass[i])
        .sum();
    assert!(before.len() > 50 && ke > 0.0);
    let turned = world.make_bodies_flexible(z).unwrap();
    assert_eq!(turned, 40);
    assert_eq!(world.particle_count(), 60);
    assert_eq!(world.bodies.len(), 40 * 22 + 20);
    assert_eq!(world.spheres.position, positions, "no sphere moved");
    assert!(rel(world.kinetic_energy(), ke) < 1e-12, "kinetic energy");
    let after_momentum: Vector = (0..world.bodies.len())
        .map(|i| world.bodies.velocity[i] * world.bodies.mass[i])
        .sum();
    assert!((after_momentum - momentum).norm() < 1e-12 * momentum.norm().max(1e-12));
    let after = granlab::dem::contact_list(&world);
    assert_eq!(after.len(), before.len(), "every contact carries on");
    for (a, b) in before.iter().zip(&after) {
        assert_eq!(a.overlap, b.overlap);
        assert_eq!(a.point, b.point);
    }
    // One group per particle, shared by all its spheres and by no other particle's.
    let mut seen = std::collections::HashSet::new();
    for p in world.particles() {
        let s0 = world.bodies.first_sphere[p.first] as usize;
        let g = world.spheres.group[s0];
        assert!(seen.insert(g), "group {g} shared by two particles");
        for b in p.first..p.first + p.count {
            let s = world.bodies.first_sphere[b] as usize;
            for k in s..s + world.bodies.sphere_count[b] as usize {
                assert_eq!(world.spheres.group[k], g);
            }
        }
    }
    let wire = &world.tethers[0];
    assert_eq!(world.bodies.position[wire.body.0 as usize], tied_at);
    assert_eq!(wire.point, Vector::zeros());
    let touching = world.contacts.touching;
    pipeline.step(&mut world).unwrap();
    assert_eq!(world.contacts.touching, touching, "the contacts carry on");
    pipeline.run(&mut world, 2000).unwrap();
}

/// A bed of rigid Z on a floor, turned flexible, moves on as the rigid bed does: its
/// beads are welded into their particles (the contacts' torques on a bead turn the whole
/// particle), so friction holds as it did. (Beads left to roll on their own, each contact's
/// friction only spins its bead: the bed sank 1.7 times as fast as the rigid one.)
#[test]
fn a_bed_turned_flexible_moves_on_as_the_rigid_bed() {
    let (mut world, grain) = on_a_floor(
        WorldParams {
            dt: 1.58e-6,
            viscous_damping: 200.0,
            ..WorldParams::default()
        },
        1e8,
    );
    let z = world.add_template(BodyTemplate::new(&Shape::z(D), 1170.0));
    let region = CylinderRegion {
        base: Vector::zeros(),
        radius: 0.02,
        height: 0.03,
    };
    pour(&mut world, z, grain, &region, &PourParams::new(60, 9)).unwrap();
    let mut pipeline = Pipeline::new(1);
    pipeline.run(&mut world, 200_000).unwrap();
    world.params.viscous_damping = 0.0;
    let centre = |w: &World| {
        let b = &w.bodies;
        (0..b.len())
            .map(|i| b.mass[i] * b.position[i].z)
            .sum::<Real>()
            / w.total_mass()
    };
    let z0 = centre(&world);
    let mut rigid = world.clone();
    pipeline.run(&mut rigid, 2_000).unwrap();
    world.make_bodies_flexible(z).unwrap();
    pipeline.run(&mut world, 2_000).unwrap();
    let (sink_rigid, sink_flex) = (z0 - centre(&rigid), z0 - centre(&world));
    println!("sank {sink_rigid:.3e} m rigid, {sink_flex:.3e} m flexible");
    assert!(
        (sink_flex - sink_rigid).abs() < 0.3 * sink_rigid.abs() + 2e-6,
        "sank {sink_rigid:.3e} m rigid, {sink_flex:.3e} m flexible"
    );
}
