//! Building packings: pour particles into a container at random non-overlapping positions
//! and orientations from a seed, let them settle under gravity, measure the packing fraction.
//!
//! Placement is random sequential addition (RSA): each particle gets a random orientation and
//! a random position inside the pour region; it is kept if none of its spheres comes closer
//! than `(1 + clearance)` times the sum of radii to a sphere already placed, else redrawn.
//! Fully random orientations of hooked shapes make tall, open cages when the cloud falls, so
//! orientations can be limited to a random yaw about the vertical plus a tilt of at most
//! `max_tilt` about a random horizontal axis (the research notes' pour used 20 degrees).
//!
//! The placed particles are numbered from the bottom of the region up (by the height of
//! their centre): a cloud settles roughly in that order, so that bodies near each other in
//! the bed are near in number, and so in memory, where the contact pass reads a partner's
//! records by number. On the z-1000 bench bed this made the step 20-35 % faster on two
//! threads than numbering in the order of placement (random in space). The order is set
//! once; the engine does not renumber bodies as they move (body ids are what users see).

use std::collections::HashMap;

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

use crate::math::{rotation_about, vector, Real, Rotation, Vector};

use super::error::BlowUp;
use super::material::MaterialId;
use super::pipeline::Pipeline;
use super::world::{BodyId, BodyState, TemplateId, World};

/// A vertical cylindrical region: the pour volume, or where a packing fraction is measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderRegion {
    /// Point on the axis at the bottom [m].
    pub base: Vector,
    /// Radius [m].
    pub radius: Real,
    /// Height above `base` [m].
    pub height: Real,
}

impl CylinderRegion {
    /// Whether a point lies inside.
    pub fn contains(&self, p: &Vector) -> bool {
        let d = p - self.base;
        d.z >= 0.0 && d.z <= self.height && d.x * d.x + d.y * d.y <= self.radius * self.radius
    }

    /// Volume [m^3].
    pub fn volume(&self) -> Real {
        std::f64::consts::PI * self.radius * self.radius * self.height
    }
}

/// How to pour.
#[derive(Clone, Debug, PartialEq)]
pub struct PourParams {
    /// Number of particles.
    pub count: usize,
    /// Seed of the random placement.
    pub seed: u64,
    /// Largest tilt from the template's orientation [rad]; `None`: uniformly random
    /// orientations (default: `None`).
    pub max_tilt: Option<Real>,
    /// Extra gap between spheres at placement, as a fraction of the sum of radii
    /// (default: 0.15).
    pub clearance: Real,
    /// Attempts before giving up (default: 100 per particle + 10^6).
    pub max_tries: u64,
    /// Initial velocity of every particle [m/s] (default: 0).
    pub velocity: Vector,
}

impl PourParams {
    /// `count` particles from `seed` with the defaults.
    pub fn new(count: usize, seed: u64) -> PourParams {
        PourParams {
            count,
            seed,
            max_tilt: None,
            clearance: 0.15,
            max_tries: 100 * count as u64 + 1_000_000,
            velocity: Vector::zeros(),
        }
    }
}

/// Why a pour failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PourError {
    /// The region is too full (or too small) for the requested count.
    #[error(
        "pour: placed only {placed} of {requested} particles after {tries} attempts; make the \
         pour region taller or wider, or reduce the count or the clearance"
    )]
    RegionFull {
        /// Particles placed.
        placed: usize,
        /// Particles asked for.
        requested: usize,
        /// Attempts made.
        tries: u64,
    },
    /// The particle does not fit the region at all.
    #[error("pour: a '{shape}' particle ({size:.3e} m across) does not fit the region")]
    TooLarge {
        /// Template name.
        shape: String,
        /// Bounding diameter [m].
        size: Real,
    },
}

/// Places `params.count` bodies of `template` in `region` without overlaps, numbered from
/// the bottom up (see the module doc); returns them in that order.
pub fn pour(
    world: &mut World,
    template: TemplateId,
    material: MaterialId,
    region: &CylinderRegion,
    params: &PourParams,
) -> Result<Vec<BodyId>, PourError> {
    let t = world.templates[template.0 as usize].clone();
    let r_max = t.spheres.iter().map(|s| s.radius).fold(0.0, Real::max);
    // Existing spheres (from earlier pours) count as obstacles.
    let mut grid = Obstacles::new(r_max, params.clearance);
    for (p, r) in world.spheres.position.iter().zip(&world.spheres.radius) {
        grid.add(*p, *r);
    }
    let mut rng = Pcg64::seed_from_u64(params.seed);
    let mut placed = Vec::with_capacity(params.count);
    let mut tries = 0u64;
    let mut local = Vec::with_capacity(t.spheres.len());
    while placed.len() < params.count {
        if tries >= params.max_tries {
            return Err(PourError::RegionFull {
                placed: placed.len(),
                requested: params.count,
                tries,
            });
        }
        tries += 1;
        let q = random_orientation(&mut rng, params.max_tilt);
        local.clear();
        local.extend(t.spheres.iter().map(|s| (q * s.centre, s.radius)));
        // Lateral and vertical extent of the rotated particle.
        let reach_xy = local
            .iter()
            .map(|(c, r)| (c.x * c.x + c.y * c.y).sqrt() + r)
            .fold(0.0, Real::max);
        let z_lo = local
            .iter()
            .map(|(c, r)| c.z - r)
            .fold(Real::INFINITY, Real::min);
        let z_hi = local
            .iter()
            .map(|(c, r)| c.z + r)
            .fold(Real::NEG_INFINITY, Real::max);
        if reach_xy > region.radius || z_hi - z_lo > region.height {
            if tries > 1000 && placed.is_empty() {
                return Err(PourError::TooLarge {
                    shape: t.name.clone(),
                    size: 2.0 * t.bounding_radius(),
                });
            }
            continue;
        }
        let ang = rng.random::<Real>() * std::f64::consts::TAU;
        let rad = rng.random::<Real>().sqrt() * region.radius;
        let z = rng.random::<Real>() * region.height;
        let centre = region.base + vector(rad * ang.cos(), rad * ang.sin(), z);
        let fits = local.iter().all(|(c, r)| {
            let p = centre + c;
            let d = p - region.base;
            (d.x * d.x + d.y * d.y).sqrt() + r <= region.radius
                && d.z - r >= 0.0
                && d.z + r <= region.height
        });
        if !fits {
            continue;
        }
        if !local.iter().all(|(c, r)| grid.clear(&(centre + c), *r)) {
            continue;
        }
        for (c, r) in &local {
            grid.add(centre + c, *r);
        }
        placed.push(BodyState {
            position: centre,
            orientation: q,
            velocity: params.velocity,
            angular_velocity: Vector::zeros(),
        });
    }
    // Numbered from the bottom up: the poured particles settle roughly in the order of
    // their heights, so that bodies near in space are near in number, and so in memory
    // (the contact pass reads a partner's records by number).
    placed.sort_by(|a, b| a.position.z.total_cmp(&b.position.z));
    Ok(placed
        .into_iter()
        .map(|state| world.add_body(template, material, state))
        .collect())
}

/// A random orientation: uniform on SO(3), or a uniform yaw about z composed with a tilt
/// of at most `max_tilt` [rad] about a random horizontal axis.
pub fn random_orientation(rng: &mut Pcg64, max_tilt: Option<Real>) -> Rotation {
    match max_tilt {
        None => {
            // Shoemake's method: uniform unit quaternion from three uniforms.
            let (u1, u2, u3): (Real, Real, Real) = (rng.random(), rng.random(), rng.random());
            let tau = std::f64::consts::TAU;
            let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
            Rotation::from_quaternion(nalgebra::Quaternion::new(
                a * (tau * u2).sin(),
                a * (tau * u2).cos(),
                b * (tau * u3).sin(),
                b * (tau * u3).cos(),
            ))
        }
        Some(tilt) => {
            let yaw = rng.random::<Real>() * std::f64::consts::TAU;
            let t = (2.0 * rng.random::<Real>() - 1.0) * tilt;
            let a = rng.random::<Real>() * std::f64::consts::TAU;
            let tilt_rot = rotation_about(vector(a.cos(), a.sin(), 0.0), t);
            tilt_rot * rotation_about(vector(0.0, 0.0, 1.0), yaw)
        }
    }
}

/// When a packing counts as settled.
#[derive(Clone, Debug, PartialEq)]
pub struct SettleParams {
    /// Mean kinetic energy per body below which the packing is at rest [J]
    /// (default: 1e-9 J).
    pub kinetic_energy_per_body: Real,
    /// Simulated time before the first check [s] (default: 0.02 s).
    pub min_time: Real,
    /// Give up after this much simulated time [s] (default: 2 s).
    pub max_time: Real,
    /// Steps between checks (default: 500).
    pub check_every: u64,
}

impl Default for SettleParams {
    fn default() -> Self {
        SettleParams {
            kinetic_energy_per_body: 1e-9,
            min_time: 0.02,
            max_time: 2.0,
            check_every: 500,
        }
    }
}

/// Why settling failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SettleError {
    /// The run blew up.
    #[error(transparent)]
    BlowUp(#[from] BlowUp),
    /// Still moving at the time limit.
    #[error(
        "settle: still moving after {time:.3} s of simulated time (kinetic energy {ke:.3e} J \
         per body, threshold {threshold:.3e} J)"
    )]
    NotSettled {
        /// Simulated time spent [s].
        time: Real,
        /// Kinetic energy per body at the end [J].
        ke: Real,
        /// Threshold [J].
        threshold: Real,
    },
}

/// Steps until the mean kinetic energy per body falls below the threshold; returns the
/// simulated time it took [s].
pub fn settle(
    world: &mut World,
    pipeline: &mut Pipeline,
    params: &SettleParams,
) -> Result<Real, SettleError> {
    let t0 = world.time;
    let n = world.bodies.len().max(1) as Real;
    loop {
        pipeline.run(world, params.check_every)?;
        let elapsed = world.time - t0;
        let ke = world.kinetic_energy() / n;
        if elapsed >= params.min_time && ke < params.kinetic_energy_per_body {
            return Ok(elapsed);
        }
        if elapsed >= params.max_time {
            return Err(SettleError::NotSettled {
                time: elapsed,
                ke,
                threshold: params.kinetic_energy_per_body,
            });
        }
    }
}

/// Packing fraction of `region`: the solid volume of the bodies whose centre of mass lies in
/// it, each counted whole (its template's union volume, overlaps once), over the region's
/// volume. Bodies cut by the region's boundary make this uncertain by about their number
/// times half a body volume; measure well inside a packing.
pub fn packing_fraction(world: &World, region: &CylinderRegion) -> Real {
    let b = &world.bodies;
    let mut v = 0.0;
    for i in 0..b.len() {
        if region.contains(&b.position[i]) {
            v += world.templates[b.template[i].0 as usize].volume;
        }
    }
    v / region.volume()
}

/// Where a stream's particles enter the mould: a band of centre heights in a vertical
/// cylinder, above the pile (see [`insert_stream`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StreamBand {
    /// A point on the axis [m] (its z is not used).
    pub axis: Vector,
    /// No part of a sphere may lie farther than this from the axis [m].
    pub radius: Real,
    /// Lowest centre height [m] (absolute z).
    pub z_lo: Real,
    /// Highest centre height [m] (absolute z).
    pub z_hi: Real,
    /// Height the particles fell from, at rest [m] (absolute z, at least `z_hi`): a particle
    /// entering with its centre at `z` moves down at `sqrt(2 g (release - z))`.
    pub release: Real,
}

/// Places up to `count` bodies of `template` in `band`, each where none of its spheres comes
/// closer than `(1 + clearance)` times the sum of radii to a sphere already in the world
/// (only spheres that can reach the band are looked at), with a random orientation
/// ([`random_orientation`]: uniform, or limited to `max_tilt` from lying flat) and the
/// velocity of a free fall from `band.release`; at most `tries` attempts in all. Returns the
/// bodies added, numbered from the lowest up. The draws come from `rng`, so a stream fed
/// tick by tick from one generator is repeatable.
#[allow(clippy::too_many_arguments)]
pub fn insert_stream(
    world: &mut World,
    template: TemplateId,
    material: MaterialId,
    band: &StreamBand,
    max_tilt: Option<Real>,
    clearance: Real,
    count: usize,
    tries: u64,
    rng: &mut Pcg64,
) -> Vec<BodyId> {
    if count == 0 || band.z_hi.is_nan() || band.z_lo.is_nan() || band.z_hi < band.z_lo {
        return Vec::new();
    }
    let t = world.templates[template.0 as usize].clone();
    let r_max = t.spheres.iter().map(|s| s.radius).fold(0.0, Real::max);
    let reach = t.bounding_radius();
    let mut grid = Obstacles::new(r_max, clearance);
    // Only spheres that a placed particle's spheres can come near are obstacles.
    let (lo, hi) = (band.z_lo - reach - grid.cell, band.z_hi + reach + grid.cell);
    for (p, r) in world.spheres.position.iter().zip(&world.spheres.radius) {
        if p.z >= lo && p.z <= hi {
            grid.add(*p, *r);
        }
    }
    let g = world.params.gravity.norm();
    let down = if g > 0.0 {
        world.params.gravity / g
    } else {
        vector(0.0, 0.0, -1.0)
    };
    let mut placed: Vec<BodyState> = Vec::with_capacity(count);
    let mut local = Vec::with_capacity(t.spheres.len());
    for _ in 0..tries {
        if placed.len() >= count {
            break;
        }
        let q = random_orientation(rng, max_tilt);
        local.clear();
        local.extend(t.spheres.iter().map(|s| (q * s.centre, s.radius)));
        let ang = rng.random::<Real>() * std::f64::consts::TAU;
        let rad = rng.random::<Real>().sqrt() * band.radius;
        let z = band.z_lo + rng.random::<Real>() * (band.z_hi - band.z_lo);
        let centre = vector(
            band.axis.x + rad * ang.cos(),
            band.axis.y + rad * ang.sin(),
            z,
        );
        let inside = local.iter().all(|(c, r)| {
            let p = centre + c;
            let (dx, dy) = (p.x - band.axis.x, p.y - band.axis.y);
            (dx * dx + dy * dy).sqrt() + r <= band.radius
        });
        if !inside {
            continue;
        }
        if !local.iter().all(|(c, r)| grid.clear(&(centre + c), *r)) {
            continue;
        }
        for (c, r) in &local {
            grid.add(centre + c, *r);
        }
        let fall = (band.release - z).max(0.0);
        placed.push(BodyState {
            position: centre,
            orientation: q,
            velocity: down * (2.0 * g * fall).sqrt(),
            angular_velocity: Vector::zeros(),
        });
    }
    placed.sort_by(|a, b| a.position.z.total_cmp(&b.position.z));
    placed
        .into_iter()
        .map(|state| world.add_body(template, material, state))
        .collect()
}

/// The spheres a placed particle must keep clear of, binned in cubic cells of twice the
/// largest radius (scaled by the clearance), so that a sphere's neighbours are in the 27
/// cells about its own.
struct Obstacles {
    cell: Real,
    clearance: Real,
    grid: HashMap<(i64, i64, i64), Vec<(Vector, Real)>>,
}

impl Obstacles {
    fn new(r_max: Real, clearance: Real) -> Obstacles {
        Obstacles {
            cell: 2.0 * r_max * (1.0 + clearance),
            clearance,
            grid: HashMap::new(),
        }
    }

    fn key(&self, p: &Vector) -> (i64, i64, i64) {
        (
            (p.x / self.cell).floor() as i64,
            (p.y / self.cell).floor() as i64,
            (p.z / self.cell).floor() as i64,
        )
    }

    fn add(&mut self, p: Vector, r: Real) {
        self.grid.entry(self.key(&p)).or_default().push((p, r));
    }

    /// Whether a sphere of radius `r` at `p` keeps `(r + r_o)(1 + clearance)` from every
    /// obstacle.
    fn clear(&self, p: &Vector, r: Real) -> bool {
        let (kx, ky, kz) = self.key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = self.grid.get(&(kx + dx, ky + dy, kz + dz)) {
                        for (o, ro) in list {
                            let reach = (r + ro) * (1.0 + self.clearance);
                            if (p - o).norm_squared() < reach * reach {
                                return false;
                            }
                        }
                    }
                }
            }
        }
        true
    }
}
