//! Walls report the loads the particles put on them, with the right contact geometry.
//!
//! - A sphere at rest on a floor: the floor carries its weight `m g`, at the Hertz
//!   equilibrium overlap `delta = (m g / (4/3 E* sqrt(R)))^(2/3)`.
//! - A sphere pressed into a curved wall: Hertz with the equivalent radius of the elliptical
//!   contact (Johnson, *Contact Mechanics*, sec. 4.2), `R_e = sqrt(R' R'')` with `R'' = r`
//!   along the axis and `1/R' = 1/r - 1/R_c` across it inside a cylinder (concave), `1/r +
//!   1/R_c` against an indenter (convex): `F = 4/3 E* sqrt(R_e) delta^(3/2)` along the line
//!   from the axis through the sphere's centre, pushing the wall away from the sphere. The
//!   wall's moment about its origin is `(contact point - origin) x F`; the sphere receives
//!   `-F`. An indenter of finite length ignores a sphere beyond its ends.
//! - An indenter driven down at constant velocity onto a sphere lying on a floor: quasi-static
//!   compression, so at the end of the stroke the floor carries the indenter's load plus the
//!   weight, and the work the indenter has done is the elastic energy stored in the two
//!   contacts (less the sphere's small loss of potential energy); stopped and at rest, both
//!   loads follow the Hertz law of their overlaps exactly.
//! - A closed clamshell mould is one cylinder: a sphere touching it at the seam between the
//!   halves gets one Hertz contact, not one from each half.
//! - A clamshell mould (two half-cylinders) holds a sphere bouncing inside it, each half
//!   pushed outwards in turn; when the halves move apart faster than the sphere, the sphere
//!   leaves the mould's former radius untouched (its velocity unchanged, no load on either
//!   half), at the speed it was thrown in with (the bounces were elastic).

use granlab::dem::{
    BodyState, BodyTemplate, Pipeline, Shape, Wall, WallMotion, WallShape, World, WorldParams,
};
use granlab::math::{identity_rotation, vector, Real, Vector};

use super::support::{
    effective_modulus, free_params, hertz_energy, hertz_force, material, rel, sphere_mass, DENSITY,
};

const R: Real = 1.0e-3;

#[test]
fn a_sphere_at_rest_on_a_floor_loads_it_with_its_weight() {
    let grain = material("grain", 1.0e7, 0.5, 0.3);
    let platen = material("platen", 3.0e7, 0.5, 0.3);
    let e_star = effective_modulus(&grain, &platen);
    let mut world = World::new(WorldParams::default());
    let g = world.add_material(grain).expect("valid material");
    let p = world.add_material(platen).expect("valid material");
    let floor = world.add_wall(Wall::new(
        "floor",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        p,
        vector(0.0, 0.0, -0.01),
    ));
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), DENSITY));
    world.add_body(t, g, BodyState::at(vector(0.002, -0.003, -0.01 + R)));
    Pipeline::new(1).run(&mut world, 5000).expect("no blow-up");
    let weight = sphere_mass(R, DENSITY) * 9.81;
    let f = world.walls.get(floor).force;
    let delta = R - (world.bodies.position[0].z + 0.01);
    let expected = (weight / (4.0 / 3.0 * e_star * R.sqrt())).powf(2.0 / 3.0);
    println!(
        "resting sphere: floor {f:?} N, weight {weight:.6e} N; overlap {delta:.6e} m, Hertz \
         {expected:.6e} m"
    );
    assert!(
        (f - vector(0.0, 0.0, -weight)).norm() < 1e-6 * weight,
        "floor load {f:?}, weight {weight:e}"
    );
    assert!(
        rel(delta, expected) < 1e-4,
        "overlap {delta:e} m, Hertz equilibrium {expected:e} m"
    );
    assert_eq!(world.walls.get(floor).contacts, 1);
}

/// A world without gravity holding one sphere (`r = R`) at `centre` and `wall`; returns the
/// world after one force evaluation.
fn static_contact(wall: WallShape, origin: Vector, centre: Vector) -> (World, Real) {
    let grain = material("grain", 1.0e7, 0.0, 1.0);
    let steel = material("steel", 2.0e8, 0.0, 1.0);
    let e_star = effective_modulus(&grain, &steel);
    let mut world = World::new(free_params(0.0));
    let g = world.add_material(grain).expect("valid material");
    let s = world.add_material(steel).expect("valid material");
    world.add_wall(Wall::new("wall", wall, s, origin));
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), DENSITY));
    world.add_body(t, g, BodyState::at(centre));
    Pipeline::new(1)
        .evaluate_forces(&mut world)
        .expect("a small overlap is fine");
    (world, e_star)
}

/// Checks a curved-wall contact: the wall load is `F` along `direction` with the Hertz
/// magnitude for `r_eff` and `delta`, its moment about `origin` is `(contact - origin) x F`
/// and the sphere receives `-F`.
fn check_curved(
    world: &World,
    e_star: Real,
    r_eff: Real,
    delta: Real,
    direction: Vector,
    origin: Vector,
) {
    let w = &world.walls.walls[0];
    let expected = direction * hertz_force(e_star, r_eff, delta);
    let x = world.bodies.position[0];
    let contact = x + direction * (R - 0.5 * delta);
    let moment = (contact - origin).cross(&expected);
    println!("curved wall: load {:?} N, Hertz {:?} N", w.force, expected);
    assert!(
        (w.force - expected).norm() < 1e-9 * expected.norm(),
        "load {:?} N, Hertz {expected:?} N",
        w.force
    );
    assert!(
        (w.torque - moment).norm() < 1e-9 * moment.norm(),
        "moment {:?}, expected {moment:?}",
        w.torque
    );
    assert!(
        (world.bodies.force[0] + w.force).norm() < 1e-12 * expected.norm(),
        "sphere gets {:?}",
        world.bodies.force[0]
    );
    assert_eq!(w.contacts, 1);
}

#[test]
fn a_sphere_pressed_into_a_container_wall() {
    let (rc, delta) = (5.0e-3, 1.0e-5);
    let origin = vector(1.0e-3, 2.0e-3, -4.0e-3);
    let radial = vector(0.6, -0.8, 0.0);
    let centre = origin + radial * (rc - R + delta) + vector(0.0, 0.0, 3.0e-3);
    let wall = WallShape::Cylinder {
        axis: vector(0.0, 0.0, 1.0),
        radius: rc,
        inside: true,
        half_length: None,
    };
    let (world, e_star) = static_contact(wall, origin, centre);
    let r_eff = (R / (1.0 - R / rc) * R).sqrt();
    // The sphere pushes the wall outwards, along the radius through its centre.
    check_curved(&world, e_star, r_eff, delta, radial, origin);
}

#[test]
fn an_indenter_pressed_onto_a_sphere() {
    let (rc, delta) = (8.0e-3, 1.0e-5);
    let origin = vector(0.0, 0.0, 0.01);
    let axis = vector(0.0, 1.0, 0.0);
    let radial = vector(0.28, 0.0, -0.96);
    let wall = WallShape::Cylinder {
        axis,
        radius: rc,
        inside: false,
        half_length: Some(0.01),
    };
    let centre = origin + radial * (rc + R - delta) + axis * 0.004;
    let (world, e_star) = static_contact(wall, origin, centre);
    let r_eff = (R / (1.0 + R / rc) * R).sqrt();
    // The sphere (below) pushes the indenter away from itself, towards -radial.
    check_curved(&world, e_star, r_eff, delta, -radial, origin);

    // Beyond the indenter's end there is no contact.
    let (beyond, _) = static_contact(wall, origin, centre + axis * 0.0065 + axis * R);
    assert_eq!(
        beyond.walls.walls[0].force,
        Vector::zeros(),
        "a sphere beyond the end loads the indenter"
    );
    assert_eq!(beyond.bodies.force[0], Vector::zeros());
}

#[test]
fn a_driven_indenter_squeezes_a_sphere_onto_the_floor() {
    let grain = material("grain", 1.0e7, 0.5, 0.3);
    let steel = material("steel", 2.0e8, 0.5, 0.3);
    let e_star = effective_modulus(&grain, &steel);
    let mut world = World::new(WorldParams::default());
    let g = world.add_material(grain).expect("valid material");
    let s = world.add_material(steel).expect("valid material");
    let floor = world.add_wall(Wall::new(
        "floor",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        s,
        Vector::zeros(),
    ));
    let rc = 8.0e-3;
    let start = vector(0.0, 0.0, 2.0 * R + rc + 2.0e-6);
    let indenter = world.add_wall(Wall::new(
        "indenter",
        WallShape::Cylinder {
            axis: vector(0.0, 1.0, 0.0),
            radius: rc,
            inside: false,
            half_length: Some(0.01),
        },
        s,
        start,
    ));
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), DENSITY));
    world.add_body(t, g, BodyState::at(vector(0.0, 0.0, R)));
    let mut pipeline = Pipeline::new(1);
    pipeline.run(&mut world, 2000).expect("the sphere settles"); // rests on the floor
    let speed = 1.0e-3;
    let now = world.time;
    let work_before = world.walls.get(indenter).work;
    let z_before = world.bodies.position[0].z;
    world
        .walls
        .get_mut(indenter)
        .set_motion(WallMotion::Velocity(vector(0.0, 0.0, -speed)), now);
    // Drive the indenter 2e-5 m down (1e-5 m into the sphere when both contacts share it).
    let steps = (2.2e-5 / speed / world.dt()) as u64;
    pipeline
        .run(&mut world, steps)
        .expect("slow compression is stable");
    let weight = sphere_mass(R, DENSITY) * 9.81;
    let r_eff = (R / (1.0 + R / rc) * R).sqrt();
    let indenter_overlap =
        |w: &World| rc + R - (w.walls.get(indenter).origin - w.bodies.position[0]).norm();

    // While driven: the floor carries the indenter's load and the weight.
    let (f_floor, f_ind) = (
        world.walls.get(floor).force,
        world.walls.get(indenter).force,
    );
    println!("driven indenter: indenter {f_ind:?} N, floor {f_floor:?} N, weight {weight:.3e} N");
    assert!(
        f_ind.z > 100.0 * weight,
        "the indenter barely touched the sphere: {f_ind:?}"
    );
    assert!(
        rel(-f_floor.z, f_ind.z + weight) < 0.01,
        "floor {:e} N, indenter + weight {:e} N",
        -f_floor.z,
        f_ind.z + weight
    );
    // Its work went into the two contacts' elastic energy (quasi-static: the damping takes
    // little) less the sphere's loss of height.
    let x = world.bodies.position[0];
    let work = world.walls.get(indenter).work - work_before;
    let stored = hertz_energy(e_star, r_eff, indenter_overlap(&world))
        + hertz_energy(e_star, R, R - x.z)
        - hertz_energy(e_star, R, R - z_before)
        - weight * (z_before - x.z);
    println!("driven indenter: work {work:.6e} J, stored {stored:.6e} J");
    assert!(
        rel(work, stored) < 0.02,
        "indenter work {work:e} J, stored elastic energy {stored:e} J"
    );

    // Stopped, at rest: both contacts follow the Hertz law exactly and balance.
    let now = world.time;
    world
        .walls
        .get_mut(indenter)
        .set_motion(WallMotion::Fixed, now);
    pipeline.run(&mut world, 3000).expect("no blow-up");
    let (f_floor, f_ind) = (
        world.walls.get(floor).force,
        world.walls.get(indenter).force,
    );
    let x = world.bodies.position[0];
    let hertz_ind = hertz_force(e_star, r_eff, indenter_overlap(&world));
    let hertz_floor = hertz_force(e_star, R, R - x.z);
    println!(
        "stopped indenter: indenter {:.6e} N (Hertz {hertz_ind:.6e}), floor {:.6e} N (Hertz \
         {hertz_floor:.6e})",
        f_ind.z, -f_floor.z
    );
    assert!(
        rel(f_ind.z, hertz_ind) < 1e-6,
        "indenter load {:e} N, Hertz {hertz_ind:e} N",
        f_ind.z
    );
    assert!(
        rel(-f_floor.z, hertz_floor) < 1e-6,
        "floor load {:e} N, Hertz {hertz_floor:e} N",
        -f_floor.z
    );
    assert!(
        rel(-f_floor.z, f_ind.z + weight) < 1e-6,
        "floor {:e} N, indenter + weight {:e} N",
        -f_floor.z,
        f_ind.z + weight
    );
}

/// A closed mould is a whole cylinder: a sphere touching it exactly at the seam between the
/// halves (the plane through the axis that separates them) gets one Hertz contact, as it
/// would anywhere else, not one from each half.
#[test]
fn a_closed_mould_pushes_once_at_its_seam() {
    let (rc, delta) = (5.0e-3, 1.0e-5);
    let grain = material("grain", 1.0e7, 0.0, 1.0);
    let mould = material("mould", 1.0e7, 0.0, 1.0);
    let e_star = effective_modulus(&grain, &mould);
    let r_eff = (R / (1.0 - R / rc) * R).sqrt();
    let expected = hertz_force(e_star, r_eff, delta);
    let axis = vector(0.0, 0.0, 1.0);
    for (where_, radial) in [
        ("inside a half", vector(0.6, 0.8, 0.0)),
        ("at the seam", vector(0.0, 1.0, 0.0)),
    ] {
        let mut world = World::new(free_params(0.0));
        let g = world.add_material(grain.clone()).expect("valid material");
        let m = world.add_material(mould.clone()).expect("valid material");
        for (name, side) in [("right", 1.0), ("left", -1.0)] {
            let shape = WallShape::HalfCylinder {
                axis,
                radius: rc,
                side: vector(side, 0.0, 0.0),
            };
            world.add_wall(Wall::new(name, shape, m, Vector::zeros()));
        }
        let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), DENSITY));
        world.add_body(t, g, BodyState::at(radial * (rc - R + delta)));
        Pipeline::new(1)
            .evaluate_forces(&mut world)
            .expect("a small overlap is fine");
        let total: Vector = world.walls.walls.iter().map(|w| w.force).sum();
        let contacts: u32 = world.walls.walls.iter().map(|w| w.contacts).sum();
        println!(
            "mould, sphere {where_}: load {total:?} N on {contacts} halves, Hertz {expected:.6e} N"
        );
        assert!(
            (total - radial * expected).norm() < 1e-9 * expected,
            "sphere {where_}: the mould carries {total:?} N ({contacts} contacts), one Hertz \
             contact is {:?} N",
            radial * expected
        );
    }
}

#[test]
fn opening_the_mould_releases_a_sphere() {
    let rc = 5.0e-3;
    let speed = 0.1;
    let grain = material("grain", 1.0e7, 0.0, 1.0);
    let mould = material("mould", 1.0e7, 0.0, 1.0);
    let mut world = World::new(free_params(0.0));
    let g = world.add_material(grain).expect("valid material");
    let m = world.add_material(mould).expect("valid material");
    let axis = vector(0.0, 0.0, 1.0);
    let mut halves = Vec::new();
    for (name, side) in [("right", 1.0), ("left", -1.0)] {
        let shape = WallShape::HalfCylinder {
            axis,
            radius: rc,
            side: vector(side, 0.0, 0.0),
        };
        halves.push(world.add_wall(Wall::new(name, shape, m, Vector::zeros())));
    }
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), DENSITY));
    world.add_body(
        t,
        g,
        BodyState {
            position: vector(0.0, 0.0, 0.0),
            orientation: identity_rotation(),
            velocity: vector(speed, 0.0, 0.0),
            angular_velocity: Vector::zeros(),
        },
    );
    let mut pipeline = Pipeline::new(1);
    // Closed: the sphere bounces between the halves (~5 crossings in 0.2 s).
    let (mut push_right, mut push_left, mut reach): (Real, Real, Real) = (0.0, 0.0, 0.0);
    while world.time < 0.2 {
        pipeline.step(&mut world).expect("no blow-up");
        push_right = push_right.max(world.walls.get(halves[0]).force.x);
        push_left = push_left.min(world.walls.get(halves[1]).force.x);
        reach = reach.max(world.bodies.position[0].x.abs());
    }
    println!(
        "closed mould: largest loads {push_right:.3e} N (right), {push_left:.3e} N (left), \
         reach {reach:.4e} m"
    );
    assert!(
        push_right > 0.0 && push_left < 0.0,
        "each half must be pushed outwards in turn"
    );
    assert!(
        reach < rc - R + 0.05 * R && reach > rc - R,
        "the sphere left the closed mould (reach {reach})"
    );
    // Open: each half moves out at three times the sphere's speed.
    let now = world.time;
    world
        .walls
        .get_mut(halves[0])
        .set_motion(WallMotion::Velocity(vector(3.0 * speed, 0.0, 0.0)), now);
    world
        .walls
        .get_mut(halves[1])
        .set_motion(WallMotion::Velocity(vector(-3.0 * speed, 0.0, 0.0)), now);
    let t_open = world.time;
    let v_open = world.bodies.velocity[0];
    assert!(
        v_open.x > 0.0,
        "the test opens the mould while the sphere moves towards +x"
    );
    while world.bodies.position[0].x.abs() < rc + R {
        assert!(
            world.time - t_open < 0.2,
            "the sphere is still inside the mould's former radius"
        );
        pipeline.step(&mut world).expect("no blow-up");
        for &h in &halves {
            assert_eq!(
                world.walls.get(h).force,
                Vector::zeros(),
                "the opened mould still loaded"
            );
        }
    }
    let v = world.bodies.velocity[0];
    println!(
        "opened mould: the sphere left after {:.4} s at {v:?} m/s",
        world.time - t_open
    );
    assert_eq!(v, v_open, "the opening mould touched the sphere");
    assert!(
        rel(v.norm(), speed) < 1e-3,
        "speed {} m/s after elastic bounces, thrown in at {speed} m/s",
        v.norm()
    );
    assert_eq!(world.contacts.wall_touching, 0);
}
