//! Free rotation of an asymmetric rigid clump.
//!
//! A torque-free rigid body keeps its angular momentum `L` (world frame) and its rotational
//! kinetic energy `T = 1/2 sum_k I_k w_k^2` (body-frame components, principal moments
//! `I_1 < I_2 < I_3`), while `w` and the orientation change (Euler's equations). The engine
//! stores `L` and derives `w = R I^-1 R^T L`; both laws are checked here from the stored `w`
//! and orientation, so that an inconsistent `w` or a drifting orientation would show: a Z
//! clump (three distinct moments) spun at a random `w` keeps `L = R I R^T w` to round-off
//! (relative 1e-12) and `T` to 1e-6 over 10^5 steps, while its orientation and `w` turn by
//! large angles. The splitting integrator is second order: the orientation error at a fixed
//! time falls four-fold when the step is halved.
//!
//! Stability of steady spin (the tennis-racket or Dzhanibekov effect): a spin about the axis
//! of the smallest or the largest moment is stable, a small perturbation `eps` stays small;
//! about the intermediate axis it grows as `exp(lambda t)`,
//! `lambda = w sqrt((I_2 - I_1)(I_3 - I_2) / (I_1 I_3))`, and the body flips over: the
//! intermediate axis turns against `L` within a few `ln(1/eps) / lambda`.
//!
//! A clump without angular momentum keeps its orientation (up to round-off).
//!
//! A clump whose principal moments are equal (a jack: a sphere with six more on its axes)
//! spins at constant `w`: after a time `t` it has turned by `|w| t` about `w`, and its
//! spheres with it.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use granlab::dem::{BodyState, BodyTemplate, Pipeline, Shape, SphereSpec, World};
use granlab::math::{Real, Rotation, Vector};

use super::support::{free_params, material};

/// A world holding one free Z clump (d = 1 mm) spinning at `w` (world frame) [rad/s], with
/// the given time step [s] (0: the engine's default).
fn spinning_z(w: Vector, dt: Real) -> World {
    let mut world = World::new(free_params(dt));
    let m = world
        .add_material(material("grain", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let t = world.add_template(BodyTemplate::new(
        &Shape::z(1.0e-3),
        super::support::DENSITY,
    ));
    let q = Rotation::from_euler_angles(0.3, -0.7, 1.1);
    world.add_body(
        t,
        m,
        BodyState {
            position: Vector::zeros(),
            orientation: q,
            velocity: Vector::zeros(),
            angular_velocity: w,
        },
    );
    world
}

/// World-frame angular momentum from the stored orientation and angular velocity.
fn momentum_from_w(world: &World) -> Vector {
    let b = &world.bodies;
    let q = b.orientation[0];
    q * b.inertia[0].component_mul(&(q.inverse() * b.angular_velocity[0]))
}

/// Rotational kinetic energy from the stored orientation and angular velocity.
fn energy_from_w(world: &World) -> Real {
    let b = &world.bodies;
    let wb = b.orientation[0].inverse() * b.angular_velocity[0];
    0.5 * (0..3)
        .map(|k| b.inertia[0][k] * wb[k] * wb[k])
        .sum::<Real>()
}

#[test]
fn free_asymmetric_clump_keeps_angular_momentum_and_energy() {
    let mut rng = Pcg64::seed_from_u64(2024);
    let w0 = Vector::new(
        rng.random::<Real>() - 0.5,
        rng.random::<Real>() - 0.5,
        rng.random::<Real>() - 0.5,
    )
    .normalize()
        * 100.0;
    let mut world = spinning_z(w0, 0.0);
    let inertia = world.bodies.inertia[0];
    assert!(
        inertia.y - inertia.x > 0.05 * inertia.z && inertia.z - inertia.y > 0.05 * inertia.z,
        "the Z must be clearly asymmetric: {inertia:?}"
    );
    let q0 = world.bodies.orientation[0];
    let l0 = momentum_from_w(&world);
    let t0 = energy_from_w(&world);
    let mut pipeline = Pipeline::new(1);
    let (mut worst_l, mut worst_t, mut turned, mut w_turned) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for _ in 0..1000 {
        pipeline
            .run(&mut world, 100)
            .expect("a free body cannot blow up");
        let b = &world.bodies;
        worst_l = worst_l.max((momentum_from_w(&world) - l0).norm() / l0.norm());
        worst_l = worst_l.max((b.angular_momentum[0] - l0).norm() / l0.norm());
        worst_t = worst_t.max((energy_from_w(&world) - t0).abs() / t0);
        turned = turned.max(b.orientation[0].angle_to(&q0));
        w_turned = w_turned.max(b.angular_velocity[0].angle(&w0));
        assert!(
            b.position[0].norm() == 0.0 && b.velocity[0].norm() == 0.0,
            "a free body at rest must not move"
        );
    }
    println!(
        "free Z: I = {inertia:?}, dt = {:.3e} s, |L| error {worst_l:.3e}, T error {worst_t:.3e}, \
         largest orientation change {turned:.3} rad, of w {w_turned:.3} rad",
        world.dt()
    );
    assert!(
        worst_l < 1e-12,
        "angular momentum changed by {worst_l:e} (relative)"
    );
    assert!(
        worst_t < 1e-6,
        "rotational kinetic energy changed by {worst_t:e} (relative)"
    );
    assert!(
        turned > 1.0,
        "the orientation barely changed ({turned} rad): the test is vacuous"
    );
    assert!(
        w_turned > 0.1,
        "w stayed parallel to L ({w_turned} rad): the test is vacuous"
    );
}

#[test]
fn free_rotation_converges_at_second_order() {
    let w0 = Vector::new(40.0, -70.0, 55.0);
    let duration = 0.02;
    let orientation_at = |dt: Real| {
        let mut world = spinning_z(w0, dt);
        let steps = (duration / dt).round() as u64;
        Pipeline::new(1)
            .run(&mut world, steps)
            .expect("a free body cannot blow up");
        world.bodies.orientation[0]
    };
    let dt = 2.0e-5;
    let reference = orientation_at(dt / 16.0);
    let e1 = orientation_at(dt).angle_to(&reference);
    let e2 = orientation_at(dt / 2.0).angle_to(&reference);
    let order = (e1 / e2).log2();
    println!("free rotation: error {e1:.3e} rad at dt, {e2:.3e} at dt/2: order {order:.3}");
    assert!(
        e1 > 1e-9,
        "no error at all at a coarse step: the test is vacuous"
    );
    assert!(
        (order - 2.0).abs() < 0.2,
        "convergence order {order:.3} (errors {e1:e}, {e2:e} rad)"
    );
}

/// Spin of the Z about its principal axis `axis` (0, 1, 2: ascending moments) at 100 rad/s,
/// with the angular momentum tilted by `eps` towards each of the other two axes.
struct SpinRun {
    /// Largest `sin^2` of the angle between the spin axis (in the world) and `L`.
    largest_sin2: Real,
    /// Smallest cosine of that angle.
    lowest_cos: Real,
    /// Bound on `sin^2` from the conserved `2T - |L|^2 / I_k` (stable axes only).
    bound_sin2: Real,
    /// Growth rate of the intermediate-axis instability [1/s].
    lambda: Real,
    /// Simulated time [s].
    time: Real,
}

/// Runs a spin about `axis`: see [`SpinRun`]. For a stable axis `k` with the others `a, b`,
/// `2T - |L|^2/I_k = sum_(i = a, b) L_i^2 (1/I_i - 1/I_k) = C` holds exactly (body-frame
/// components), and both coefficients have the sign of `C`, so `L_a^2 + L_b^2`, hence
/// `sin^2` of the angle between the axis and `L`, is at most `C / (|L|^2 min |1/I_i - 1/I_k|)`.
fn spin_about(axis: usize, eps: Real, steps: u64) -> SpinRun {
    let spin = 100.0;
    let probe = spinning_z(Vector::zeros(), 0.0);
    let q = probe.bodies.orientation[0];
    let i = probe.bodies.inertia[0];
    let lambda = spin * ((i.y - i.x) * (i.z - i.y) / (i.x * i.z)).sqrt();
    let mut lb = Vector::repeat(eps);
    lb[axis] = 1.0;
    lb *= i[axis] * spin;
    let others: Vec<usize> = (0..3).filter(|&k| k != axis).collect();
    let c_of = |k: usize| 1.0 / i[k] - 1.0 / i[axis];
    let conserved: Real = others.iter().map(|&k| lb[k] * lb[k] * c_of(k)).sum();
    let closest = others
        .iter()
        .map(|&k| c_of(k))
        .min_by(|a, b| a.abs().total_cmp(&b.abs()));
    let bound_sin2 = conserved / closest.expect("two other axes") / lb.norm_squared();
    let mut world = spinning_z(q * lb.component_div(&i), 0.0);
    let l = world.bodies.angular_momentum[0].normalize();
    let mut body_axis = Vector::zeros();
    body_axis[axis] = 1.0;
    let mut pipeline = Pipeline::new(1);
    let (mut largest_sin2, mut lowest_cos): (Real, Real) = (0.0, 1.0);
    for _ in 0..steps / 50 {
        pipeline
            .run(&mut world, 50)
            .expect("a free body cannot blow up");
        let a = world.bodies.orientation[0] * body_axis;
        lowest_cos = lowest_cos.min(a.dot(&l));
        largest_sin2 = largest_sin2.max(a.cross(&l).norm_squared());
    }
    SpinRun {
        largest_sin2,
        lowest_cos,
        bound_sin2,
        lambda,
        time: world.time,
    }
}

#[test]
fn spin_about_extreme_axes_is_stable_and_about_the_intermediate_axis_flips() {
    let eps = 1e-3;
    let steps = 60_000;
    let runs: Vec<SpinRun> = (0..3).map(|k| spin_about(k, eps, steps)).collect();
    for (k, r) in runs.iter().enumerate() {
        println!(
            "spin about axis {k}: largest sin^2(axis, L) {:.4e} (bound {:.4e}), lowest cos {:.6}, \
             run {:.3} s = {:.1} growth times",
            r.largest_sin2,
            r.bound_sin2,
            r.lowest_cos,
            r.time,
            r.time * r.lambda / (1.0 / eps).ln()
        );
    }
    let mid = &runs[1];
    assert!(
        mid.time * mid.lambda > 3.0 * (1.0 / eps).ln(),
        "the run is too short to see the flip"
    );
    for k in [0, 2] {
        let r = &runs[k];
        // The bound is tight (the motion reaches it) and small (the spin is stable).
        assert!(
            r.bound_sin2 < (20.0 * eps).powi(2),
            "axis {k}: bound {:e} is not small",
            r.bound_sin2
        );
        assert!(
            r.largest_sin2 <= r.bound_sin2 * 1.01 && r.largest_sin2 > 0.5 * r.bound_sin2,
            "spin about axis {k}: sin^2 reached {:e}, the conserved quantities allow {:e}",
            r.largest_sin2,
            r.bound_sin2
        );
    }
    assert!(
        mid.lowest_cos < -0.9,
        "spin about the intermediate axis did not flip: lowest cos = {}",
        mid.lowest_cos
    );
}
#[test]
fn a_body_at_rest_stays_at_rest() {
    let mut world = spinning_z(Vector::zeros(), 0.0);
    let q0 = world.bodies.orientation[0];
    Pipeline::new(1).run(&mut world, 1000).expect("no blow-up");
    let turned = world.bodies.orientation[0].angle_to(&q0);
    assert!(turned < 1e-12, "a body at rest turned by {turned:e} rad");
    assert_eq!(world.bodies.angular_velocity[0], Vector::zeros());
}

#[test]
fn a_clump_with_equal_moments_spins_about_its_angular_velocity() {
    let r = 0.5e-3;
    let mut spheres = vec![SphereSpec {
        centre: Vector::zeros(),
        radius: r,
    }];
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut c = Vector::zeros();
            c[axis] = sign * 2.0 * r;
            spheres.push(SphereSpec {
                centre: c,
                radius: r,
            });
        }
    }
    let jack = Shape::custom("jack", spheres).expect("a valid jack");
    let mut world = World::new(free_params(0.0));
    let m = world
        .add_material(material("grain", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let t = world.add_template(BodyTemplate::new(&jack, super::support::DENSITY));
    let moments = world.templates[t.0 as usize].principal_inertia;
    assert!(
        (moments.x - moments.z).abs() < 1e-12 * moments.x,
        "equal moments: {moments:?}"
    );
    let w = Vector::new(30.0, -20.0, 60.0);
    let q0 = Rotation::from_euler_angles(0.2, 0.4, -0.3);
    world.add_body(
        t,
        m,
        BodyState {
            position: Vector::zeros(),
            orientation: q0,
            velocity: Vector::zeros(),
            angular_velocity: w,
        },
    );
    let arm0 = world.spheres.position[1];
    let steps = 20_000;
    Pipeline::new(1).run(&mut world, steps).expect("no blow-up");
    let time = steps as Real * world.dt();
    let turn = Rotation::from_scaled_axis(w * time);
    let expected = turn * q0;
    let off = world.bodies.orientation[0].angle_to(&expected);
    assert!(
        off < 1e-9 * w.norm() * time,
        "turned {:.6} rad, {off:e} rad away from the expected {:.6} rad about w",
        world.bodies.orientation[0].angle_to(&q0),
        w.norm() * time
    );
    let arm = world.spheres.position[1] - world.bodies.position[0];
    assert!(
        (arm - turn * arm0).norm() < 1e-9 * arm0.norm(),
        "sphere 1 at {arm:?}, expected {:?}",
        turn * arm0
    );
    assert!((world.bodies.angular_velocity[0] - w).norm() < 1e-12 * w.norm());
}
