//! A poured pile of Z clumps comes to rest, and the floor carries its weight.
//!
//! Clumps poured into a frictionless cylinder on a frictional floor lose their kinetic
//! energy to contact damping (restitution 0.5) and friction (0.5) until they lock into a
//! static packing: the mean kinetic energy per clump must fall below a small threshold within
//! a bounded simulated time. At rest the net force on the pile vanishes; a frictionless
//! cylinder pushes only radially (its normal is perpendicular to its vertical axis), so the
//! floor alone balances gravity: the vertical load on the floor equals the total weight
//! `M g` (within 1%, the residual vibration), and the horizontal loads of floor and cylinder
//! cancel.

use granlab::dem::{
    pour, BodyTemplate, CylinderRegion, Pipeline, PourParams, Shape, Wall, WallShape, World,
    WorldParams,
};
use granlab::math::{vector, Real, Vector};

use super::support::material;

const D: Real = 1.3e-3;
const RADIUS: Real = 0.015;
/// Rest: mean kinetic energy per clump below this [J] (a clump of 3e-5 kg at 0.26 mm/s).
const AT_REST: Real = 1.0e-12;
/// Simulated time by which the pile must be at rest [s].
const TIME_LIMIT: Real = 1.0;

fn kinetic_energy(world: &World) -> Real {
    let b = &world.bodies;
    (0..b.len())
        .map(|i| {
            0.5 * b.mass[i] * b.velocity[i].norm_squared()
                + 0.5 * b.angular_momentum[i].dot(&b.angular_velocity[i])
        })
        .sum()
}

#[test]
fn a_poured_pile_of_z_clumps_comes_to_rest_on_the_floor() {
    let mut world = World::new(WorldParams::default());
    let grain = world
        .add_material(material("resin", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let slick = world
        .add_material(material("mould", 1.0e7, 0.0, 0.5))
        .expect("valid material");
    let floor = world.add_wall(Wall::new(
        "floor",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        grain,
        Vector::zeros(),
    ));
    let cylinder = world.add_wall(Wall::new(
        "cylinder",
        WallShape::Cylinder {
            axis: vector(0.0, 0.0, 1.0),
            radius: RADIUS,
            inside: true,
            half_length: None,
        },
        slick,
        Vector::zeros(),
    ));
    let z = world.add_template(BodyTemplate::new(&Shape::z(D), 1170.0));
    let region = CylinderRegion {
        base: vector(0.0, 0.0, 0.0),
        radius: RADIUS - 0.05 * D,
        height: 0.03,
    };
    let mut p = PourParams::new(30, 17);
    p.max_tilt = Some(20f64.to_radians());
    pour(&mut world, z, grain, &region, &p).expect("room for the clumps");
    let n = world.bodies.len() as Real;
    let weight = world.bodies.mass.iter().sum::<Real>() * 9.81;
    let height = |w: &World| w.bodies.position.iter().map(|p| p.z).sum::<Real>() / n;
    let start_height = height(&world);

    let mut pipeline = Pipeline::new(2);
    let settled = loop {
        pipeline.run(&mut world, 500).expect("no blow-up");
        let ke = kinetic_energy(&world) / n;
        if world.step.is_multiple_of(5000) {
            let f = world.walls.get(floor).force;
            println!(
                "pile: t = {:.4} s, KE/clump {ke:.3e} J, floor {:.5} of the weight, {} contacts",
                world.time,
                -f.z / weight,
                world.contacts.touching
            );
        }
        if ke < AT_REST {
            break Some(world.time);
        }
        if world.time > TIME_LIMIT {
            break None;
        }
    };
    let ke = kinetic_energy(&world) / n;
    let Some(t_rest) = settled else {
        panic!("still moving after {TIME_LIMIT} s: {ke:e} J per clump");
    };
    let f_floor = world.walls.get(floor).force;
    let end_height = height(&world);
    // Mean loads over the next 500 steps (residual vibrations average out).
    let (mut mean_floor, mut mean_cyl) = (Vector::zeros(), Vector::zeros());
    for _ in 0..500 {
        pipeline.step(&mut world).expect("no blow-up");
        mean_floor += world.walls.get(floor).force / 500.0;
        mean_cyl += world.walls.get(cylinder).force / 500.0;
    }
    println!(
        "pile at rest after {t_rest:.3} s ({ke:.2e} J per clump, mean height {end_height:.4} m): \
         floor {:.5} of the weight (mean {:.5}), net horizontal load {:.2e} of the weight, \
         cylinder vertical load {:e} N",
        -f_floor.z / weight,
        -mean_floor.z / weight,
        (mean_floor + mean_cyl).xy().norm() / weight,
        mean_cyl.z
    );
    assert!(
        end_height < 0.5 * start_height,
        "the pile did not fall: mean height {start_height} -> {end_height} m"
    );
    assert!(
        (-f_floor.z - weight).abs() < 0.01 * weight,
        "floor carries {:.6e} N, weight {weight:.6e} N",
        -f_floor.z
    );
    assert!(
        (-mean_floor.z - weight).abs() < 0.01 * weight,
        "floor carries {:.6e} N on average, weight {weight:.6e} N",
        -mean_floor.z
    );
    assert!(
        mean_cyl.z.abs() < 1e-9 * weight,
        "the frictionless cylinder carries {} N vertically",
        mean_cyl.z
    );
    let horizontal = (mean_floor + mean_cyl).xy().norm();
    assert!(
        horizontal < 0.01 * weight,
        "horizontal loads do not cancel: {horizontal:e} N"
    );
}
