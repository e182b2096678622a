//! Oblique impact of a sphere on a plane in gross sliding.
//!
//! A sphere of radius `R` hits a plane with normal speed `v_n` and tangential speed `v_t`.
//! If the contact point slides throughout the impact, Coulomb's law holds for the impulses:
//! the tangential impulse is `mu` times the normal one, `J_t = mu J_n = mu (1 + e) m v_n`,
//! opposing the slip. Hence (Maw, Barber & Fawcett 1976; Brilliantov & Poeschel, *Kinetic
//! Theory of Granular Gases*, ch. 3) the rebound tangential velocity is
//! `v_t' = v_t - mu (1 + e) v_n`, and the spin the friction impulse gives a solid sphere
//! (`I = 2/5 m R^2`, lever `R`) is `w' = J_t R / I = 5 mu (1 + e) v_n / (2 R)`, about the axis
//! `n x t` that makes it roll forwards. Sliding lasts through the impact when the contact
//! point's tangential speed stays positive, `v_t - 7/2 mu (1 + e) v_n > 0`, and sets in at
//! the first instant when the Mindlin spring `8 G* sqrt(R delta) v_t t` exceeds
//! `mu 4/3 E* sqrt(R) delta^(3/2)`, i.e. when `6 G* v_t / (mu E* v_n) >> 1`; both hold for the
//! cases below. Measured against these, within 1%: the change of tangential velocity, the
//! rebound tangential velocity and the spin. The overlap stays below 0.4% of `R`, so the
//! lever `R - delta/2` the engine uses differs from `R` by less than 0.2%.
//!
//! In sustained contact, a sphere sliding on a floor under gravity is slowed and spun up by
//! friction until it rolls at `5/7` of its initial speed (below).

use granlab::dem::{BodyState, BodyTemplate, Pipeline, Shape, Wall, WallShape, World, WorldParams};
use granlab::math::{identity_rotation, vector, Vector};

use super::support::{material, rel, run_impact, ImpactSetup, Target, DENSITY};

fn check_sliding(mu: f64, e: f64, v_n: f64, v_t: f64) {
    let sphere = material("grain", 1.0e8, mu, e);
    let wall = material("plate", 1.0e8, mu, e);
    let mut setup = ImpactSetup::head_on(Target::Plane, sphere, wall, v_n);
    setup.tangential_speed = v_t;
    assert!(
        v_t - 3.5 * mu * (1.0 + e) * v_n > 0.0,
        "the test case must slide throughout"
    );
    let r = setup.radius;
    let run = run_impact(&setup);
    assert!(
        run.peak_overlap() < 0.004 * r,
        "overlap {:e} too large for the lever-arm bound",
        run.peak_overlap()
    );

    let b = &run.world.bodies;
    let (v, w) = (b.velocity[0], b.angular_velocity[0]);
    let impulse = mu * (1.0 + e) * v_n; // per unit mass
    let dv_expected = impulse;
    let vt_expected = v_t - impulse;
    let w_expected = 5.0 * mu * (1.0 + e) * v_n / (2.0 * r);
    let report = format!(
        "mu = {mu}, e = {e}, v_n = {v_n}, v_t = {v_t}: v_t' = {:.6} (expected {vt_expected:.6}), \
         dv_t = {:.6} (expected {dv_expected:.6}), w_y = {:.4} (expected {w_expected:.4}) rad/s, \
         v_n' = {:.6} (expected {:.6}), w = {w:?}",
        v.x,
        v_t - v.x,
        w.y,
        v.z,
        e * v_n
    );
    println!("{report}");
    assert!(
        rel(v_t - v.x, dv_expected) < 0.01,
        "tangential impulse: {report}"
    );
    assert!(
        rel(v.x, vt_expected) < 0.01,
        "rebound tangential velocity: {report}"
    );
    assert!(rel(w.y, w_expected) < 0.01, "spin: {report}");
    assert!(rel(v.z, e * v_n) < 0.01, "normal rebound: {report}");
    // Everything happens in the x-z plane: no sideways drift, spin only about y.
    assert!(
        v.y.abs() < 1e-12 * v_t && w.x.abs() < 1e-9 * w_expected && w.z.abs() < 1e-9 * w_expected,
        "{report}"
    );
    // The contact point still slides forwards after the impact (sliding throughout).
    assert!(
        v.x - w.y * r > 0.0,
        "the contact point stopped sliding: {report}"
    );
}

/// Two equal spheres meeting at normal speed `v_n` (along x) with relative tangential speed
/// `v_t` (along y): `J_n = m* (1 + e) v_n` with `m* = m/2`, `J_t = mu J_n`; each sphere's
/// tangential velocity changes by `J_t / m = mu (1 + e) v_n / 2` and each spins up to
/// `J_t R / I = 5 mu (1 + e) v_n / (4 R)`, both about -z (the first moves +x, +y). Unlike a
/// plane, the line of centres turns while the spheres slide past each other, by about
/// `v_t t_c / (4 R)` either side of its direction at mid-impact; the impulse laws hold for
/// a fixed normal, so the material is stiff (`E = 10 GPa`, `t_c = 14 us`) to keep that angle
/// below 1e-3, and the velocity changes are resolved along the normal at mid-impact.
#[test]
fn oblique_sphere_sphere_impact_in_gross_sliding() {
    let (mu, e, v_n, v_t) = (0.2, 0.7, 0.1, 0.25);
    let sphere = material("grain", 1.0e10, mu, e);
    let mut setup = ImpactSetup::head_on(Target::Sphere, sphere.clone(), sphere, v_n);
    setup.tangential_speed = v_t;
    assert!(
        v_t - 3.5 * mu * (1.0 + e) * v_n > 0.0,
        "the test case must slide throughout"
    );
    let r = setup.radius;
    let turn = v_t * setup.theory().duration / (4.0 * r);
    assert!(turn < 1e-3, "the line of centres turns by {turn} rad");
    let run = run_impact(&setup);
    let n = run.normal_at_peak();
    let t = Vector::z().cross(&n); // +y turned with the normal
    let b = &run.world.bodies;
    let v_in = vector(0.5 * v_n, 0.5 * v_t, 0.0); // the first sphere's, before
    let dv = b.velocity[0] - v_in;
    let (dv_n, dv_t) = (-dv.dot(&n), -dv.dot(&t)); // pushed back along both
    let approach = 2.0 * v_in.dot(&n);
    let dv_n_expected = 0.5 * (1.0 + e) * approach;
    let dv_t_expected = mu * dv_n_expected;
    let w_expected = 5.0 * dv_t_expected / (2.0 * r);
    let report = format!(
        "sphere-sphere: normal at mid-impact {n:?}; dv_n = {dv_n:.6} (expected \
         {dv_n_expected:.6}), dv_t = {dv_t:.6} (expected {dv_t_expected:.6}) m/s, w_z = {:.4} / \
         {:.4} (expected -{w_expected:.4}) rad/s",
        b.angular_velocity[0].z, b.angular_velocity[1].z
    );
    println!("{report}");
    assert!(rel(dv_n, dv_n_expected) < 0.01, "normal impulse: {report}");
    assert!(
        rel(dv_t, dv_t_expected) < 0.01,
        "tangential impulse: {report}"
    );
    for i in 0..2 {
        assert!(
            rel(-b.angular_velocity[i].z, w_expected) < 0.01,
            "sphere {i}, spin: {report}"
        );
    }
    assert!(
        (b.velocity[0] + b.velocity[1]).norm() < 1e-12,
        "momentum: {report}"
    );
}

#[test]
fn oblique_impact_in_gross_sliding_low_friction() {
    check_sliding(0.1, 0.5, 0.1, 0.2);
}

#[test]
fn oblique_impact_in_gross_sliding_high_friction() {
    check_sliding(0.3, 0.9, 0.1, 0.3);
}

/// A sphere thrown without spin onto a frictional floor slides, friction slows it and spins
/// it up until it rolls. Friction acts at the contact point and gravity and the normal force
/// have no moment about it, so the angular momentum about the contact point,
/// `m v R + I w`, is conserved whatever the friction history: with `w = 0` at first and
/// `w R = v` when rolling, `v_roll = v0 / (1 + I / (m R^2)) = 5/7 v0` for a solid sphere,
/// reached after `t = 2 v0 / (7 mu g)`. A rolling sphere on a flat floor then keeps rolling
/// (the model has no rolling resistance).
#[test]
fn a_sliding_sphere_starts_rolling_at_five_sevenths_of_its_speed() {
    let (mu, v0, r) = (0.3, 0.1, 1.0e-3);
    let mut world = World::new(WorldParams::default());
    let g = world
        .add_material(material("grain", 1.0e7, mu, 0.5))
        .expect("valid material");
    let p = world
        .add_material(material("plate", 3.0e7, mu, 0.5))
        .expect("valid material");
    world.add_wall(Wall::new(
        "floor",
        WallShape::Plane {
            normal: vector(0.0, 0.0, 1.0),
        },
        p,
        Vector::zeros(),
    ));
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * r), DENSITY));
    world.add_body(
        t,
        g,
        BodyState {
            position: vector(0.0, 0.0, r),
            orientation: identity_rotation(),
            velocity: vector(v0, 0.0, 0.0),
            angular_velocity: Vector::zeros(),
        },
    );
    let slide_time = 2.0 * v0 / (7.0 * mu * 9.81);
    let mut pipeline = Pipeline::new(1);
    let steps = (3.0 * slide_time / world.dt()) as u64;
    pipeline.run(&mut world, steps).expect("no blow-up");
    let (v, w) = (world.bodies.velocity[0], world.bodies.angular_velocity[0]);
    let v_roll = 5.0 / 7.0 * v0;
    println!(
        "rolling: after {:.4} s v = {:.6} m/s (5/7 v0 = {v_roll:.6}), w R = {:.6} m/s",
        world.time,
        v.x,
        w.y * r
    );
    assert!(
        rel(v.x, v_roll) < 0.01,
        "rolling speed {} m/s, expected {v_roll} m/s",
        v.x
    );
    assert!(
        rel(w.y * r, v_roll) < 0.01,
        "w R = {} m/s, expected {v_roll} m/s",
        w.y * r
    );
    // It keeps rolling.
    pipeline.run(&mut world, steps).expect("no blow-up");
    let later = world.bodies.velocity[0].x;
    assert!(
        rel(later, v_roll) < 0.01,
        "rolling speed fell to {later} m/s"
    );
}
