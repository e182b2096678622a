//! Restitution out equals restitution in, at any impact speed.
//!
//! The normal law `F = max(0, K delta^(3/2) + alpha sqrt(m* K) delta^(1/4) delta')` (Tsuji et
//! al. 1992, `K = 4/3 E* sqrt(R*)`) has no intrinsic velocity scale: rescaling overlap and
//! time reduces it to `x'' = -max(0, x^(3/2) + alpha x^(1/4) x')`, `x(0) = 0`, `x'(0) = 1`, so
//! the coefficient of restitution `e = -(relative normal speed after) / (before)` depends on
//! `alpha` alone. With `alpha` calibrated from the material's restitution, a simulated binary
//! impact at a fine step (`t_c / 2000`) must give back the restitution it was given, for
//! e = 0.2 ... 1.0, sphere on sphere and sphere on plane, within 1% (or 0.005 absolute), and
//! the same value at impact speeds a factor 5 apart.

use super::support::{material, run_impact, ImpactSetup, Target};

const RESTITUTIONS: [f64; 5] = [0.2, 0.4, 0.6, 0.8, 1.0];
const SPEEDS: [f64; 2] = [0.2, 1.0];

/// Measured coefficient of restitution of one impact.
fn measured_restitution(target: Target, e: f64, speed: f64) -> f64 {
    let sphere = material("grain", 1.0e8, 0.0, e);
    let wall = material("platen", 1.0e8, 0.0, e);
    let run = run_impact(&ImpactSetup::head_on(target, sphere, wall, speed));
    let b = &run.world.bodies;
    let out = match target {
        Target::Sphere => (b.velocity[1] - b.velocity[0]).x,
        Target::Plane => b.velocity[0].z,
    };
    out / speed
}

fn check(target: Target) {
    let mut failures = Vec::new();
    for e in RESTITUTIONS {
        let at: Vec<f64> = SPEEDS
            .iter()
            .map(|&v| measured_restitution(target, e, v))
            .collect();
        for (v, m) in SPEEDS.iter().zip(&at) {
            println!("{target:?}: e = {e}, v = {v} m/s: measured {m:.5}");
            if (m - e).abs() > (0.01 * e).max(0.005) {
                failures.push(format!("e = {e} at {v} m/s: measured {m:.5}"));
            }
        }
        if (at[0] - at[1]).abs() > 0.01 * e {
            failures.push(format!(
                "e = {e}: depends on speed, {:.5} at {} m/s, {:.5} at {} m/s",
                at[0], SPEEDS[0], at[1], SPEEDS[1]
            ));
        }
    }
    assert!(failures.is_empty(), "{target:?}: {}", failures.join("; "));
}

#[test]
fn sphere_on_sphere_restitution_out_equals_in() {
    check(Target::Sphere);
}

#[test]
fn sphere_on_plane_restitution_out_equals_in() {
    check(Target::Plane);
}
