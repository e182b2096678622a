//! Contact forces are equal and opposite, and so are their moments.
//!
//! Newton's third law for every contact: the force one sphere exerts on another is minus the
//! force it receives, and both act at the same contact point, so the contact forces sum to
//! zero and their moments about any point cancel (the moments of a pair are `r_c x F` and
//! `r_c x (-F)`). With the wall loads taken as the reaction the walls receive, the total over
//! bodies and walls is then
//!
//! ```text
//! sum_i F_i - sum_i m_i g + sum_w F_w = 0
//! sum_i (tau_i + x_i x F_i) - sum_i x_i x m_i g + sum_w (tau_w + o_w x F_w) = 0
//! ```
//!
//! (`tau_i` about the centre of mass `x_i`, `tau_w` about the wall origin `o_w`). This holds
//! for normal, damping and friction forces alike, to round-off: checked for two clumps in a
//! sliding, spinning contact and for a small random pile of Z clumps and spheres on a floor
//! inside a cylinder, with friction, at many instants.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use granlab::dem::pour::random_orientation;
use granlab::dem::{
    pour, BodyState, BodyTemplate, CylinderRegion, Pipeline, PourParams, Shape, Wall, WallShape,
    World, WorldParams,
};
use granlab::math::{identity_rotation, vector, Real, Vector};

use super::support::{free_params, material, DENSITY};

/// Net force and net moment about the origin over bodies (less gravity) and walls, and the
/// sums of their magnitudes (the scale of the round-off).
fn imbalance(world: &World) -> (Vector, Vector, Real, Real) {
    let b = &world.bodies;
    let g = world.params.gravity;
    let (mut f, mut t, mut f_scale, mut t_scale) = (Vector::zeros(), Vector::zeros(), 0.0, 0.0);
    for i in 0..b.len() {
        let contact = b.force[i] - g * b.mass[i];
        f += contact;
        let moment = b.torque[i] + b.position[i].cross(&contact);
        t += moment;
        f_scale += contact.norm();
        t_scale += b.torque[i].norm() + b.position[i].norm() * contact.norm();
    }
    for w in &world.walls.walls {
        f += w.force;
        t += w.torque + w.origin.cross(&w.force);
        f_scale += w.force.norm();
        t_scale += w.torque.norm() + w.origin.norm() * w.force.norm();
    }
    (f, t, f_scale, t_scale)
}

/// Asserts the balance to 1e-12 of the scale; returns the larger relative imbalance.
fn assert_balanced(world: &World, what: &str) -> Real {
    let (f, t, fs, ts) = imbalance(world);
    assert!(fs > 0.0, "{what}: no contact forces to check");
    assert!(
        f.norm() <= 1e-12 * fs,
        "{what}: net force {f:?} N (scale {fs:e} N)"
    );
    assert!(
        t.norm() <= 1e-12 * ts,
        "{what}: net moment {t:?} N m (scale {ts:e} N m)"
    );
    (f.norm() / fs).max(t.norm() / ts)
}

#[test]
fn two_clumps_in_sliding_contact_exert_equal_and_opposite_loads() {
    let mut rng = Pcg64::seed_from_u64(11);
    let mut world = World::new(free_params(0.0));
    let m = world
        .add_material(material("grain", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let d = 1.0e-3;
    let t = world.add_template(BodyTemplate::new(&Shape::z(d), DENSITY));
    // Z0 at the origin; Z1 randomly turned, placed beyond Z0's extreme sphere along a random
    // direction n so that the two extreme spheres overlap by 1% of d.
    let n = vector(
        rng.random::<Real>() - 0.5,
        rng.random::<Real>() - 0.5,
        rng.random::<Real>() - 0.5,
    )
    .normalize();
    let q1 = random_orientation(&mut rng, None);
    let spheres = world.templates[t.0 as usize].spheres.clone();
    let extreme = |dir: Vector, q: granlab::math::Rotation| {
        spheres
            .iter()
            .map(|s| q * s.centre)
            .max_by(|a, b| a.dot(&dir).total_cmp(&b.dot(&dir)))
    };
    let a = extreme(n, identity_rotation()).expect("spheres");
    let b = extreme(-n, q1).expect("spheres");
    let centre1 = a + n * (0.99 * d) - b;
    let tangent = n.cross(&Vector::x()).normalize();
    world.add_body(
        t,
        m,
        BodyState {
            position: Vector::zeros(),
            orientation: identity_rotation(),
            velocity: Vector::zeros(),
            angular_velocity: vector(30.0, -20.0, 10.0),
        },
    );
    world.add_body(
        t,
        m,
        BodyState {
            position: centre1,
            orientation: q1,
            velocity: tangent * 0.05 - n * 0.01,
            angular_velocity: vector(-15.0, 25.0, 40.0),
        },
    );
    let mut pipeline = Pipeline::new(1);
    let mut checked = 0;
    let mut tangential: Real = 0.0;
    let mut worst: Real = 0.0;
    for step in 0..50 {
        pipeline.step(&mut world).expect("no blow-up");
        if world.bodies.force[0] == Vector::zeros() {
            continue; // apart, or touching while the damping cancels the elastic force
        }
        let b = &world.bodies;
        assert!(
            (b.force[0] + b.force[1]).norm() <= 1e-12 * b.force[0].norm(),
            "step {step}: {:?} vs {:?}",
            b.force[0],
            b.force[1]
        );
        worst = worst.max(assert_balanced(&world, &format!("two clumps, step {step}")));
        tangential = tangential.max(b.force[0].cross(&n).norm() / b.force[0].norm());
        checked += 1;
    }
    println!(
        "two clumps: {checked} steps in contact, largest tangential share of the force \
         {tangential:.3}, worst relative imbalance {worst:.2e}"
    );
    assert!(
        checked >= 10,
        "the clumps were in contact for only {checked} steps"
    );
    assert!(
        tangential > 0.05,
        "friction never acted (tangential share {tangential}): the test is weak"
    );
}

#[test]
fn a_frictional_pile_exerts_no_net_load() {
    let params = WorldParams {
        dt: 5.0e-6,
        ..WorldParams::default()
    };
    let mut world = World::new(params);
    let grain = world
        .add_material(material("grain", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let floor_m = world
        .add_material(material("floor", 3.0e7, 0.3, 0.8))
        .expect("valid material");
    world.add_wall(Wall::new(
        "floor",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        floor_m,
        Vector::zeros(),
    ));
    world.add_wall(Wall::new(
        "cylinder",
        WallShape::Cylinder {
            axis: vector(0.0, 0.0, 1.0),
            radius: 0.012,
            inside: true,
            half_length: None,
        },
        grain,
        Vector::zeros(),
    ));
    let z = world.add_template(BodyTemplate::new(&Shape::z(1.0e-3), DENSITY));
    let s = world.add_template(BodyTemplate::new(&Shape::sphere(1.5e-3), DENSITY));
    let region = CylinderRegion {
        base: Vector::zeros(),
        radius: 0.0119,
        height: 0.015,
    };
    let mut p = PourParams::new(25, 3);
    p.velocity = vector(0.0, 0.0, -0.3);
    pour(&mut world, z, grain, &region, &p).expect("room for the clumps");
    let mut p = PourParams::new(60, 4);
    p.velocity = vector(0.1, 0.0, -0.3);
    pour(&mut world, s, grain, &region, &p).expect("room for the spheres");
    let mut pipeline = Pipeline::new(2);
    let mut checks = 0;
    let mut most = (0, 0);
    let mut worst: Real = 0.0;
    for block in 0..150 {
        pipeline.run(&mut world, 100).expect("no blow-up");
        let c = (world.contacts.touching, world.contacts.wall_touching);
        most = (most.0.max(c.0), most.1.max(c.1));
        if c.0 > 0 && c.1 > 0 {
            let what = format!(
                "pile after {} steps ({} pair, {} wall contacts)",
                (block + 1) * 100,
                c.0,
                c.1
            );
            worst = worst.max(assert_balanced(&world, &what));
            checks += 1;
        }
    }
    println!(
        "pile: {checks} checks, up to {} pair and {} wall contacts, worst relative imbalance \
         {worst:.2e}",
        most.0, most.1
    );
    assert!(
        checks >= 50 && most.0 >= 30,
        "too few contacts to test anything: {most:?} in {checks} checks"
    );
}

/// A block of `side^3` touching spheres (lattice spacing 0.99 d) with random velocities and
/// spins, added in lattice order or in the order `perm` gives; returns the world and, per
/// lattice site, its body index.
fn sphere_block(side: usize, perm: Option<&[usize]>) -> (World, Vec<usize>) {
    let mut world = World::new(free_params(2.0e-6));
    let m = world
        .add_material(material("grain", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let d = 1.0e-3;
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(d), DENSITY));
    let n = side * side * side;
    let mut rng = Pcg64::seed_from_u64(5);
    let sites: Vec<BodyState> = (0..n)
        .map(|s| {
            let (x, y, z) = (s % side, (s / side) % side, s / (side * side));
            let r = |rng: &mut Pcg64, k: Real| k * (rng.random::<Real>() - 0.5);
            BodyState {
                position: vector(x as Real, y as Real, z as Real) * (0.99 * d),
                orientation: identity_rotation(),
                velocity: vector(r(&mut rng, 0.1), r(&mut rng, 0.1), r(&mut rng, 0.1)),
                angular_velocity: vector(
                    r(&mut rng, 200.0),
                    r(&mut rng, 200.0),
                    r(&mut rng, 200.0),
                ),
            }
        })
        .collect();
    let order: Vec<usize> = perm.map_or_else(|| (0..n).collect(), <[usize]>::to_vec);
    let mut body_of = vec![0; n];
    for (b, &s) in order.iter().enumerate() {
        world.add_body(t, m, sites[s]);
        body_of[s] = b;
    }
    (world, body_of)
}

#[test]
fn a_block_of_many_chunks_balances_in_any_sphere_order() {
    // 4,096 spheres: several chunks of the contact pass. In lattice order the shares of the
    // higher spheres fall in each chunk's window above it; shuffled, they are scattered and
    // go through the far lists. Both must balance and give the same force on every sphere.
    let side = 16;
    let n = side * side * side;
    let mut perm: Vec<usize> = (0..n).collect();
    let mut rng = Pcg64::seed_from_u64(9);
    for i in (1..n).rev() {
        perm.swap(i, rng.random_range(0..=i));
    }
    let (mut ordered, ordered_of) = sphere_block(side, None);
    let (mut shuffled, shuffled_of) = sphere_block(side, Some(&perm));
    let mut pipeline = Pipeline::new(2);
    pipeline.serial_below = 0; // split the passes although the block is small
    for step in 0..5 {
        pipeline.step(&mut ordered).expect("no blow-up");
        pipeline.step(&mut shuffled).expect("no blow-up");
        assert_balanced(&ordered, &format!("lattice order, step {step}"));
        assert_balanced(&shuffled, &format!("shuffled, step {step}"));
        let scale = ordered
            .bodies
            .force
            .iter()
            .map(|f| f.norm())
            .fold(0.0, Real::max);
        for s in 0..n {
            let (a, b) = (ordered_of[s], shuffled_of[s]);
            let df = ordered.bodies.force[a] - shuffled.bodies.force[b];
            assert!(
                df.norm() <= 1e-9 * scale,
                "step {step}, site {s}: force {:?} in lattice order, {:?} shuffled",
                ordered.bodies.force[a],
                shuffled.bodies.force[b]
            );
        }
    }
    assert!(
        ordered.contacts.touching as usize > 2 * n,
        "the block is not packed"
    );
}
