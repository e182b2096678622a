//! A run whose numbers stop making sense stops with an error that names a body and a step.
//!
//! An explicit integrator is stable only for steps below about the period of the stiffest
//! contact; the engine's bound is a fraction of the Rayleigh time `T_R`. A compressed pile
//! stepped at `dt = 50 T_R` is violently unstable: within a few steps a body jumps further
//! than a fraction of a radius in one step, or two spheres overlap beyond the allowed
//! fraction, or the energy grows. The engine must detect this and return `Err(BlowUp)`
//! naming an existing body and the step being taken (counted here), never panic, and never
//! return `Ok` from a step that left a non-finite number in the state. The same pile at the
//! default step runs without error (so the error is the step's fault), and a body whose
//! velocity is made NaN is named at the next step, alone or in a pile (where its contacts
//! pass the NaN on to its neighbours within the same step: the body reported must still be
//! the one whose state went bad, not a neighbour it contaminated).

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use granlab::dem::{
    BlowUp, BodyState, BodyTemplate, Pipeline, Shape, Wall, WallShape, World, WorldParams,
};
use granlab::math::{identity_rotation, vector, Real, Vector};

use super::support::material;

const R: Real = 1.0e-3;

/// 27 spheres on a cubic lattice, overlapping their neighbours and the six walls of a box by
/// 2% of the radius, jittered by up to 0.5% of the radius; gravity on.
fn compressed_pile(dt_in_rayleigh_times: Real) -> World {
    let mut world = World::new(WorldParams::default());
    let m = world
        .add_material(material("grain", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let spacing = 2.0 * R - 0.02 * R;
    let half = spacing + R - 0.02 * R; // the outer spheres' centres are at +-spacing
    for k in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut normal = Vector::zeros();
            normal[k] = -sign;
            world.add_wall(Wall::new(
                &format!("wall {k}{sign:+}"),
                WallShape::Plane { normal },
                m,
                -normal * half,
            ));
        }
    }
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), 1000.0));
    let mut rng = Pcg64::seed_from_u64(1);
    for ix in -1..=1 {
        for iy in -1..=1 {
            for iz in -1..=1 {
                let jitter = vector(
                    rng.random::<Real>() - 0.5,
                    rng.random::<Real>() - 0.5,
                    rng.random::<Real>() - 0.5,
                ) * (0.01 * R);
                let p = vector(ix as Real, iy as Real, iz as Real) * spacing + jitter;
                world.add_body(t, m, BodyState::at(p));
            }
        }
    }
    world.params.dt = dt_in_rayleigh_times * world.rayleigh_time();
    world
}

/// Asserts that every body's position, velocity and angular momentum is finite.
fn assert_finite(world: &World, after: &str) {
    let b = &world.bodies;
    for i in 0..b.len() {
        let ok = [b.position[i], b.velocity[i], b.angular_momentum[i]]
            .iter()
            .all(|v| v.iter().all(|c| c.is_finite()));
        assert!(
            ok,
            "body {i} is not finite after {after}, and the step returned Ok"
        );
    }
}

/// Steps the compressed pile at `dt_in_rayleigh_times` until it fails; checks the error.
fn check_blow_up(dt_in_rayleigh_times: Real) {
    let mut world = compressed_pile(dt_in_rayleigh_times);
    let n = world.bodies.len() as u32;
    let mut pipeline = Pipeline::new(1);
    let mut error = None;
    for k in 1..=MAX_STEPS {
        match pipeline.step(&mut world) {
            Ok(()) => assert_finite(&world, &format!("step {k}")),
            Err(e) => {
                error = Some((k, e));
                break;
            }
        }
    }
    let Some((k, e)) = error else {
        panic!("{MAX_STEPS} steps of {dt_in_rayleigh_times} Rayleigh times ran without an error");
    };
    println!("blow-up at {dt_in_rayleigh_times} T_R, step {k}: {e}");
    let body = match &e {
        BlowUp::NonFinite { body, .. }
        | BlowUp::Overlap { body, .. }
        | BlowUp::StepDisplacement { body, .. }
        | BlowUp::EnergyRise { body, .. } => *body,
        BlowUp::BondStep { .. } => panic!("no flexible particles here: {e}"),
    };
    assert!(body < n, "the error names body {body}, there are {n}");
    assert_eq!(
        e.step(),
        k,
        "the error names step {}, the failing step was {k}",
        e.step()
    );
    let message = e.to_string();
    assert!(
        message.contains(&format!("step {k}")) && message.contains(&format!("body {body}")),
        "message: {message}"
    );
}

const MAX_STEPS: u64 = 2000;

#[test]
fn a_far_too_large_step_is_reported_not_silent() {
    check_blow_up(50.0);
}

#[test]
fn a_moderately_too_large_step_is_reported_not_silent() {
    for factor in [10.0, 3.0] {
        check_blow_up(factor);
    }
}

#[test]
fn the_same_pile_at_the_default_step_runs() {
    let mut world = compressed_pile(0.0);
    world.params.dt = 0.0; // the engine's choice: 0.2 T_R
    Pipeline::new(1)
        .run(&mut world, 3000)
        .expect("the default step must be stable");
    assert_finite(&world, "3000 steps");
}

#[test]
fn a_non_finite_velocity_of_a_free_body_names_it() {
    let mut world = World::new(WorldParams::default());
    let m = world
        .add_material(material("grain", 1.0e7, 0.5, 0.5))
        .expect("valid material");
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), 1000.0));
    for i in 0..3 {
        world.add_body(t, m, BodyState::at(vector(10.0 * R * i as Real, 0.0, 0.0)));
    }
    let mut pipeline = Pipeline::new(1);
    pipeline.run(&mut world, 10).expect("free fall is stable");
    let mut state = BodyState::at(world.bodies.position[1]);
    state.velocity = vector(0.0, Real::NAN, 0.0);
    world.set_body_state(granlab::dem::BodyId(1), state);
    let e = pipeline
        .step(&mut world)
        .expect_err("a NaN velocity must stop the run");
    println!("NaN velocity of a free body: {e}");
    assert!(
        matches!(
            e,
            BlowUp::NonFinite {
                body: 1,
                step: 11,
                ..
            }
        ),
        "expected body 1 at step 11, got {e:?}"
    );
}

#[test]
fn a_non_finite_velocity_in_a_pile_names_its_body() {
    let mut world = compressed_pile(0.0);
    world.params.dt = 0.0;
    let mut pipeline = Pipeline::new(1);
    pipeline.run(&mut world, 10).expect("stable");
    let victim = granlab::dem::BodyId(13);
    let p = world.bodies.position[13];
    world.set_body_state(
        victim,
        BodyState {
            position: p,
            orientation: identity_rotation(),
            velocity: vector(Real::NAN, 0.0, 0.0),
            angular_velocity: Vector::zeros(),
        },
    );
    let e = pipeline
        .step(&mut world)
        .expect_err("a NaN velocity must stop the run");
    println!("NaN velocity in a pile: {e}");
    match e {
        BlowUp::NonFinite { body, step, .. } => {
            assert_eq!(
                body, 13,
                "the NaN was put into body 13; the error names body {body}, which got it \
                 through a contact"
            );
            assert_eq!(step, 11);
        }
        other => panic!("expected NonFinite for body 13, got {other:?}"),
    }
}
