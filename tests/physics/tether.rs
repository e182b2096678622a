//! A mass on a wire (the pull test's hook): a sphere of mass `m` hangs from a fixed anchor on
//! a tether of stiffness `k` and rest length `L0`, released at rest with the wire just taut.
//! Undamped, it oscillates about the static stretch `m g / k` with amplitude `m g / k` and
//! period `2 pi sqrt(m / k)`, and the total energy (kinetic + gravitational + the wire's
//! elastic energy) stays constant. Pulled up by an anchor moving at constant speed, the
//! wire's work shows up in the engine's energy balance, and the mean tension equals the
//! weight. A slack wire (the body above the rest length) pulls nothing.

use granlab::dem::{BodyState, BodyTemplate, Pipeline, Shape, Tether, World, WorldParams};
use granlab::math::{vector, Real};

use super::support::{material, sphere_mass, DENSITY};

const R: Real = 1e-3;
const K: Real = 50.0;
const L0: Real = 0.01;

fn hanging(anchor_speed: Real) -> (World, Real) {
    let mut world = World::new(WorldParams {
        dt: 1e-5,
        ..WorldParams::default()
    });
    let m = world
        .add_material(material("grain", 1e7, 0.5, 0.5))
        .unwrap();
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), DENSITY));
    let body = world.add_body(t, m, BodyState::at(vector(0.0, 0.0, 0.0)));
    let mut tether = Tether::new(
        "wire",
        body,
        vector(0.0, 0.0, 0.0),
        vector(0.0, 0.0, L0),
        K,
        L0,
    );
    tether.anchor_velocity = vector(0.0, 0.0, anchor_speed);
    world.tethers.push(tether);
    (world, sphere_mass(R, DENSITY))
}

fn energy(world: &World) -> Real {
    world.kinetic_energy() + world.potential_energy() + world.tethers[0].energy
}

#[test]
fn a_hanging_mass_oscillates_about_its_static_stretch() {
    let (mut world, mass) = hanging(0.0);
    let g = 9.81;
    let static_stretch = mass * g / K;
    let period = 2.0 * std::f64::consts::PI * (mass / K).sqrt();
    let mut pipeline = Pipeline::new(1);
    pipeline.evaluate_forces(&mut world).unwrap();
    let e0 = energy(&world);
    let mut lowest = (0.0, 0.0);
    let mut worst_energy: Real = 0.0;
    let steps = (1.5 * period / world.dt()).ceil() as u64;
    for _ in 0..steps {
        pipeline.step(&mut world).unwrap();
        let z = world.bodies.position[0].z;
        if z < lowest.1 {
            lowest = (world.time, z);
        }
        worst_energy = worst_energy.max((energy(&world) - e0).abs());
    }
    // The lowest point: twice the static stretch, half a period after release.
    assert!(
        (-lowest.1 / (2.0 * static_stretch) - 1.0).abs() < 1e-4,
        "{lowest:?}"
    );
    assert!(
        (lowest.0 / (0.5 * period) - 1.0).abs() < 2e-3,
        "{lowest:?} vs {period}"
    );
    // Velocity Verlet's energy error is of order (omega dt)^2 / 8 = 1.5e-4 here.
    assert!(
        worst_energy < 1e-3 * mass * g * static_stretch,
        "{worst_energy}"
    );
}

#[test]
fn a_wire_pulled_up_lifts_the_mass_and_its_work_is_accounted() {
    let (mut world, mass) = hanging(0.02);
    world.tethers[0].damping = 2.0 * (K * mass).sqrt(); // critically damped
    let mut pipeline = Pipeline::new(1);
    pipeline.run(&mut world, 100_000).unwrap(); // 1 s; the energy check runs throughout
    let tension = world.tethers[0].tension();
    assert!((tension / (mass * 9.81) - 1.0).abs() < 1e-3, "{tension}");
    let v = world.bodies.velocity[0].z;
    assert!((v / 0.02 - 1.0).abs() < 1e-3, "{v}");
    assert!(world.tethers[0].work > 0.0);
}

#[test]
fn a_slack_wire_pulls_nothing() {
    let (mut world, _) = hanging(0.0);
    world.tethers[0].anchor = vector(0.0, 0.0, 0.5 * L0);
    let mut pipeline = Pipeline::new(1);
    pipeline.evaluate_forces(&mut world).unwrap();
    assert_eq!(world.tethers[0].tension(), 0.0);
}
