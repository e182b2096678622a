//! Energy is conserved when nothing dissipates.
//!
//! With restitution 1 (no contact damping), no friction and no viscous damping, the only
//! forces are the conservative Hertz contact forces, derived from the potential
//! `U = 8/15 E* sqrt(R*) delta^(5/2)` per contact (sphere-sphere: `R* = R/2`; sphere-plane:
//! `R* = R`). The total `E = sum 1/2 m v^2 + sum 1/2 L.w + sum U` is then a constant of the
//! motion. Velocity Verlet is symplectic: for smooth forces it conserves a shadow energy
//! within `O(dt^2)` without secular drift; a Hertz contact adds a small error per collision
//! (the force's curvature is singular at first touch) that falls fast with the step. So in a
//! gas of 32 spheres bouncing in a box of six planes (gravity off, ~1500 sphere-sphere
//! and sphere-wall collisions over 10^5 steps, each collision resolved by ~40 steps) the
//! energy, computed here from positions and velocities, must stay within 1e-3 of its
//! initial value.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use granlab::dem::{BodyState, BodyTemplate, Pipeline, Shape, Wall, WallShape, World, WorldParams};
use granlab::math::{identity_rotation, vector, Real, Vector};

use super::support::{effective_modulus, hertz_energy, material};

const R: Real = 1.0e-3;
const HALF_BOX: Real = 6.0e-3;
/// Time step as a fraction of the Rayleigh time: 0.07 resolves a collision at these speeds
/// (~0.3-0.4 m/s, contact time ~1.7e-4 s) by about 40 steps. Measured with single impacts,
/// Verlet's energy error per Hertz collision falls as about dt^3.5 and is mostly a gain
/// (the force's curvature is singular at first touch): 4e-5 of the pair's energy at 30
/// steps per contact, 5e-4 at 15; at the default fraction 0.2 (~15 steps per contact here)
/// this gas gains ~8e-3 of its energy in 10^5 steps.
const RAYLEIGH_FRACTION: Real = 0.07;

/// Kinetic plus elastic energy, from the state alone [J]; also the elastic part.
fn total_energy(world: &World, e_star: Real) -> (Real, Real) {
    let b = &world.bodies;
    let mut kinetic = 0.0;
    for i in 0..b.len() {
        kinetic += 0.5 * b.mass[i] * b.velocity[i].norm_squared();
        let l = b.angular_momentum[i];
        kinetic += 0.5 * l.norm_squared() / b.inertia[i].x; // spheres: isotropic
    }
    let mut elastic = 0.0;
    for i in 0..b.len() {
        for j in i + 1..b.len() {
            let delta = 2.0 * R - (b.position[j] - b.position[i]).norm();
            elastic += hertz_energy(e_star, 0.5 * R, delta);
        }
        for w in &world.walls.walls {
            let WallShape::Plane { normal } = w.shape else {
                unreachable!()
            };
            let delta = R - (b.position[i] - w.origin).dot(&normal);
            elastic += hertz_energy(e_star, R, delta);
        }
    }
    (kinetic + elastic, elastic)
}

#[test]
fn energy_is_conserved_without_damping_or_friction() {
    let grain = material("grain", 1.0e7, 0.0, 1.0);
    let e_star = effective_modulus(&grain, &grain);
    let params = WorldParams {
        gravity: Vector::zeros(),
        rayleigh_fraction: RAYLEIGH_FRACTION,
        ..WorldParams::default()
    };
    let mut world = World::new(params);
    let g = world.add_material(grain).expect("valid material");
    for k in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut normal = Vector::zeros();
            normal[k] = -sign;
            let mut origin = Vector::zeros();
            origin[k] = sign * HALF_BOX;
            world.add_wall(Wall::new(
                &format!("wall{k}{sign}"),
                WallShape::Plane { normal },
                g,
                origin,
            ));
        }
    }
    let t = world.add_template(BodyTemplate::new(&Shape::sphere(2.0 * R), grain_density()));
    let mut rng = Pcg64::seed_from_u64(7);
    let a = 3.0e-3;
    for ix in 0..4 {
        for iy in 0..4 {
            for iz in 0..2 {
                let lattice = vector(
                    -4.5e-3 + a * ix as Real,
                    -4.5e-3 + a * iy as Real,
                    -1.5e-3 + a * iz as Real,
                );
                let p = lattice + centred_uniform(&mut rng) * 0.4e-3;
                let v = centred_uniform(&mut rng) * 0.6;
                world.add_body(
                    t,
                    g,
                    BodyState {
                        position: p,
                        orientation: identity_rotation(),
                        velocity: v,
                        angular_velocity: Vector::zeros(),
                    },
                );
            }
        }
    }
    let (e0, u0) = total_energy(&world, e_star);
    assert_eq!(u0, 0.0, "the gas must start without contacts");
    let mut pipeline = Pipeline::new(1);
    let (mut pair_onsets, mut wall_onsets) = (0u64, 0u64);
    let (mut last_pairs, mut last_walls) = (0u64, 0u64);
    let mut worst: Real = 0.0;
    let mut peak_elastic: Real = 0.0;
    for step in 1..=100_000u64 {
        pipeline.step(&mut world).expect("no blow-up");
        let (p, w) = (world.contacts.touching, world.contacts.wall_touching);
        pair_onsets += p.saturating_sub(last_pairs);
        wall_onsets += w.saturating_sub(last_walls);
        (last_pairs, last_walls) = (p, w);
        if step % 50 == 0 {
            let (e, u) = total_energy(&world, e_star);
            worst = worst.max((e - e0).abs() / e0);
            peak_elastic = peak_elastic.max(u);
        }
    }
    println!(
        "energy: E0 = {e0:.6e} J, worst relative deviation {worst:.3e}, {pair_onsets} pair and \
         {wall_onsets} wall collisions, dt = {:.3e} s, peak elastic energy {peak_elastic:.3e} J",
        world.dt()
    );
    assert!(
        pair_onsets > 200 && wall_onsets > 200,
        "too few collisions to test anything: {pair_onsets} pair, {wall_onsets} wall"
    );
    assert!(
        worst < 1e-3,
        "energy drifted by {worst:.3e} of the total over 1e5 steps"
    );
}

fn grain_density() -> Real {
    super::support::DENSITY
}

/// A vector of three uniform numbers in [-1/2, 1/2).
fn centred_uniform(rng: &mut Pcg64) -> Vector {
    vector(
        rng.random::<Real>() - 0.5,
        rng.random::<Real>() - 0.5,
        rng.random::<Real>() - 0.5,
    )
}
