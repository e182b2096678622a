//! Elastic Hertz impact, sphere on sphere and sphere on a plane.
//!
//! Without damping (restitution 1), friction or gravity, a head-on impact at relative speed
//! `v` of effective mass `m*`, radius `R*` and modulus `E*` follows
//! `m* delta'' = -4/3 E* sqrt(R*) delta^(3/2)`. Energy conservation gives the largest overlap
//! `delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)`, the largest force
//! `F_max = 4/3 E* sqrt(R*) delta_max^(3/2)` and the contact time
//! `t_c = 2 (delta_max / v) integral_0^1 dx / sqrt(1 - x^(5/2)) = 2.9433 delta_max / v`
//! (Johnson, *Contact Mechanics*, sec. 11.4). For two spheres `m* = m1 m2 / (m1 + m2)` and
//! `R* = r1 r2 / (r1 + r2)` (equal spheres: `m/2`, `R/2`; also a pair 1:2.5 in radius);
//! for a sphere on a plane `m* = m`, `R* = R`; here the plane is three times stiffer than the
//! sphere, so `E*` also checks the mixing of two materials. At a step of `t_c / 2000` the
//! simulated peak overlap (from positions), peak force (as the engine reports it, on the body
//! or on the wall) and contact time (zero crossings of the overlap) must all be within 1% of
//! theory. The undamped rebound speed must equal the impact speed.

use super::support::{material, rel, run_impact, ImpactSetup, Target};

const TOLERANCE: f64 = 0.01;

fn check_impact(target: Target, speed: f64, partner_radius: f64) {
    let sphere = material("grain", 1.0e8, 0.0, 1.0);
    let wall = material("platen", 3.0e8, 0.0, 1.0);
    let mut setup = ImpactSetup::head_on(target, sphere, wall, speed);
    setup.partner_radius = partner_radius;
    let theory = setup.theory();
    let run = run_impact(&setup);

    let (overlap, force, duration) = (run.peak_overlap(), run.peak_force(), run.duration());
    let report = format!(
        "{target:?} (partner radius {partner_radius:e} m) at {speed} m/s: overlap \
         {overlap:.6e} vs {:.6e} m, force {force:.6e} vs \
         {:.6e} N, duration {duration:.6e} vs {:.6e} s",
        theory.max_overlap, theory.max_force, theory.duration
    );
    println!("{report}");
    assert!(
        rel(overlap, theory.max_overlap) < TOLERANCE,
        "peak overlap: {report}"
    );
    assert!(
        rel(force, theory.max_force) < TOLERANCE,
        "peak force: {report}"
    );
    assert!(
        rel(duration, theory.duration) < TOLERANCE,
        "contact time: {report}"
    );

    // The engine counts a contact exactly while the positions overlap.
    for s in &run.samples {
        assert_eq!(
            s.touching,
            s.overlap > 0.0,
            "contact flag at t = {:e}: {report}",
            s.time
        );
    }
    // No damping: the spheres come apart as fast as they met.
    let b = &run.world.bodies;
    let out = match target {
        Target::Sphere => (b.velocity[1] - b.velocity[0]).x,
        Target::Plane => b.velocity[0].z,
    };
    assert!(
        rel(out, speed) < 1e-3,
        "rebound speed {out} vs {speed}: {report}"
    );
}

#[test]
fn sphere_on_sphere_matches_hertz_theory() {
    check_impact(Target::Sphere, 0.5, 1.0e-3);
}

/// Unequal spheres: `m* = m1 m2 / (m1 + m2)`, `R* = r1 r2 / (r1 + r2)`.
#[test]
fn unequal_spheres_match_hertz_theory() {
    check_impact(Target::Sphere, 0.5, 2.5e-3);
}

#[test]
fn sphere_on_plane_matches_hertz_theory() {
    check_impact(Target::Plane, 0.5, 1.0e-3);
}

/// The force during the impact follows the Hertz law of the overlap at every step, not only
/// at its peak: `F = 4/3 E* sqrt(R*) delta^(3/2)` within round-off (no damping).
#[test]
fn force_follows_the_hertz_law_throughout_the_impact() {
    let sphere = material("grain", 1.0e8, 0.0, 1.0);
    let wall = material("platen", 3.0e8, 0.0, 1.0);
    for target in [Target::Sphere, Target::Plane] {
        let setup = ImpactSetup::head_on(target, sphere.clone(), wall.clone(), 0.5);
        let (_, r_eff, e_star) = setup.effective();
        let run = run_impact(&setup);
        let peak = run.peak_force();
        for s in &run.samples {
            let f = super::support::hertz_force(e_star, r_eff, s.overlap);
            assert!(
                (s.force - f).abs() <= 1e-9 * peak,
                "{target:?} at t = {:e}: force {:e} N, Hertz law {f:e} N (overlap {:e} m)",
                s.time,
                s.force,
                s.overlap
            );
        }
    }
}
