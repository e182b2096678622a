//! Same scene, same seed: bitwise the same state, whatever the number of threads.
//!
//! The engine sums forces in a fixed order (pairs in list order, chunks of fixed size in
//! order) and builds its neighbour list in sphere order, so floating-point round-off is the
//! same in every run: a pour of 100 Z clumps and 100 spheres into a cylinder, stepped a few
//! thousand times through its first impacts on the floor and on each other, must end in
//! bitwise identical states (equal `state_hash`, equal positions) with one thread, with two,
//! again with two, and with two when the world is small enough to be stepped on the calling
//! thread (`Pipeline::serial_below`; the other runs split the passes all the same). A
//! different seed places the particles differently and must give a different state: the
//! hash is not blind.

use granlab::dem::{
    pour, BodyTemplate, CylinderRegion, Pipeline, PourParams, Shape, Wall, WallShape, World,
    WorldParams,
};
use granlab::math::{vector, Real, Vector};

use super::support::material;

const D: Real = 1.3e-3;
const STEPS: u64 = 3000;

/// The scene poured from `seed`, stepped `STEPS` times on `threads` threads, with the
/// parallel passes split even though the world is small (`split`), or not.
fn run(seed: u64, threads: usize, split: bool) -> World {
    let mut world = World::new(WorldParams::default());
    let grain = world
        .add_material(material("resin", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let slick = world
        .add_material(material("mould", 1.0e7, 0.0, 0.5))
        .expect("valid material");
    world.add_wall(Wall::new(
        "floor",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        grain,
        Vector::zeros(),
    ));
    world.add_wall(Wall::new(
        "cylinder",
        WallShape::Cylinder {
            axis: vector(0.0, 0.0, 1.0),
            radius: 0.02,
            inside: true,
            half_length: None,
        },
        slick,
        Vector::zeros(),
    ));
    let z = world.add_template(BodyTemplate::new(&Shape::z(D), 1170.0));
    let s = world.add_template(BodyTemplate::new(&Shape::sphere(1.5 * D), 1170.0));
    let region = CylinderRegion {
        base: Vector::zeros(),
        radius: 0.0199,
        height: 0.04,
    };
    let mut p = PourParams::new(100, seed);
    p.max_tilt = Some(20f64.to_radians());
    p.velocity = vector(0.0, 0.0, -0.8);
    pour(&mut world, z, grain, &region, &p).expect("room for the clumps");
    let mut p = PourParams::new(100, seed + 1000);
    p.velocity = vector(0.2, -0.1, -0.8);
    pour(&mut world, s, grain, &region, &p).expect("room for the spheres");
    let mut pipeline = Pipeline::new(threads);
    pipeline.serial_below = if split { 0 } else { usize::MAX };
    assert_eq!(pipeline.threads(), threads);
    pipeline.run(&mut world, STEPS).expect("no blow-up");
    world
}

#[test]
fn same_seed_gives_bitwise_identical_states_on_any_number_of_threads() {
    let one = run(5, 1, true);
    let two = run(5, 2, true);
    let again = run(5, 2, true);
    let serial = run(5, 2, false);
    let other = run(6, 2, true);
    println!(
        "determinism: {} bodies, {} spheres, {} touching pairs and {} wall contacts after {STEPS} \
         steps; hashes {:016x} {:016x} {:016x}, other seed {:016x}",
        one.bodies.len(),
        one.spheres.len(),
        one.contacts.touching,
        one.contacts.wall_touching,
        one.state_hash(),
        two.state_hash(),
        again.state_hash(),
        other.state_hash()
    );
    assert!(
        one.contacts.touching > 100 && one.contacts.wall_touching > 50,
        "too few contacts ({} pairs, {} walls) to exercise the force sums",
        one.contacts.touching,
        one.contacts.wall_touching
    );
    assert_eq!(one.state_hash(), two.state_hash(), "1 thread vs 2 threads");
    assert_eq!(two.state_hash(), again.state_hash(), "2 threads, twice");
    assert_eq!(
        two.state_hash(),
        serial.state_hash(),
        "2 threads, split vs on the calling thread"
    );
    for (a, b) in [(&one, &two), (&two, &again), (&two, &serial)] {
        assert!(a.bodies.position == b.bodies.position, "positions differ");
        assert!(
            a.bodies.angular_momentum == b.bodies.angular_momentum,
            "angular momenta differ"
        );
        assert!(
            a.bodies.orientation == b.bodies.orientation,
            "orientations differ"
        );
    }
    assert_ne!(
        one.state_hash(),
        other.state_hash(),
        "a different seed gave the same hash"
    );
    assert!(
        one.bodies.position != other.bodies.position,
        "a different seed gave the same positions"
    );
}
