//! One time step, and the scratch it needs.
//!
//! Translation is integrated by velocity Verlet (kick-drift-kick): `v += F/m dt/2`,
//! `x += v dt`, forces at the new positions, `v += F/m dt/2`. Contact damping sees the
//! half-step velocities, as in LAMMPS `fix nve/sphere` and `fix rigid`. Rotation of
//! clumps follows the same splitting on the world-frame angular momentum `L`
//! (`L += tau dt/2` twice per step); the free rotation in between is the symplectic
//! splitting of Dullweber, Leimkuhler & McLachlan (*J. Chem. Phys.* 107, 1997, 5840; the
//! NO_SQUISH scheme of Miller et al., *J. Chem. Phys.* 116, 2002, 8649, in quaternion form):
//! exact rotations about the principal axes in the order x(dt/2) y(dt/2) z(dt) y(dt/2)
//! x(dt/2). Each sub-rotation conserves the world angular momentum exactly (up to
//! round-off); the kinetic energy has a bounded error of order `(w dt)^2` with no drift,
//! as for any symplectic scheme. A body with equal principal moments has `w = L / I`, constant
//! between kicks: a clump of them turns by `|w| dt` about `w`, exactly; a plain sphere's
//! orientation places nothing and is not integrated.
//!
//! Parallel work is done over fixed-size chunks of spheres and bodies, and every sum is
//! taken in a fixed order (within a chunk of spheres, the pairs in list order and then the
//! walls; a sphere's sums from several chunks in chunk order): results are bitwise
//! identical for any number of threads.
//!
//! Within one [`Pipeline::run`], each step but the last goes on from a body's second half
//! kick to the next step's first half kick and drift while the body is in cache (the same
//! operations in the same order as two passes; see [`Pipeline::forces`]); a step that checks
//! the energy balance, or that has tethers to pull or flexible particles to weld (see
//! [`super::flex`]), ends at its kick as [`Pipeline::step`] always does, so that the state
//! between calls is always a whole step's.
//!
//! A step ([`Pipeline::step`], `step_inner` here), in the order it runs:
//!
//! | file | part |
//! |---|---|
//! | `integrate.rs` | first half kick and drift, when not done with the last pass; the clumps' free rotation |
//! | (`neighbor`) | the Verlet list rebuilt when a sphere may have moved half the skin |
//! | `pass.rs` | the contact pass over chunks of spheres, each body finished as its sums complete |
//! | `schedule.rs` | which thread does which chunk, and when a group of bodies is complete |
//! | `chunk.rs` | one chunk: its touching pairs, the kernel, its wall contacts |
//! | `sums.rs` | where each pair's shares are summed (the chunk's window, far shares) |
//! | `finish.rs` | a group's sums gathered, the second half kick, the next drift; the drift's flags |
//! | `plain.rs` | the same for plain spheres, one copy of the arithmetic over lanes of any width |
//! | `guards.rs` | the energy balance and non-finite state |
//! | `mod.rs` (here) | the pipeline, its scratch and counters, tethers |
//!
//! The vector units' lanes and the packed sphere records the pass reads are in
//! [`super::lanes`] and [`super::kernel`].

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock, PoisonError, RwLock};
use std::time::Instant;

use rayon::prelude::*;

use crate::math::{Real, Rotation, Vector};

use super::error::BlowUp;
use super::kernel::{self, PairBatch, PairResult, WallBatch, WallResult, LANES};
use super::lanes::{self, Geo, Kin, Lanes, Near, Record, Touch};
#[cfg(target_arch = "x86_64")]
use super::lanes::{Avx2, Avx512};
use super::mass::BodyTemplate;
use super::material::{MaterialId, MaterialSet};
use super::neighbor::{split_by_sphere_chunks, NearChunk, NeighborScratch, SPHERE_CHUNK};
use super::wall::Wall;
use super::world::{arm_of, BodySet, SphereSet, TemplateId, World};

mod chunk;
mod finish;
mod guards;
mod integrate;
mod pass;
mod plain;
mod schedule;
mod sums;
#[cfg(test)]
mod tests;

use chunk::*;
use finish::*;
use guards::*;
use integrate::*;
use plain::*;
use schedule::*;
pub use sums::FAR_BLOCKS;
use sums::*;

/// Most bodies in a chunk of the body passes (see [`body_chunk`]).
const BODY_CHUNK: usize = 512;
/// Worlds with fewer spheres than this step on the calling thread alone (see
/// [`Pipeline::serial_below`]).
pub const SERIAL_BELOW: usize = 6000;
/// How far above its own spheres a chunk of the contact pass sums the higher spheres'
/// shares densely; shares for spheres beyond go to its list of far shares.
const HALO: usize = 2 * SPHERE_CHUNK;
pub(crate) use super::contact::PINNED_FRICTION;
use super::lanes::prefetch;

/// A force on a sphere and a torque about its centre: one pair's share, or a sum of shares.
/// One 64-byte line (padding included, as zeros), so that it can be summed as one vector.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct PairOut {
    force: Vector,
    torque: Vector,
    zero: [Real; 2],
}

impl PairOut {
    fn new(force: Vector, torque: Vector) -> PairOut {
        PairOut {
            force,
            torque,
            zero: [0.0; 2],
        }
    }
}

/// A sphere's records from the world's state.
fn records(world: &World, i: usize) -> (Geo, Kin) {
    let s = &world.spheres;
    let id = super::world::SphereId(i as u32);
    (
        Geo {
            x: s.position[i],
            r: s.radius[i],
        },
        Kin::new(
            world.sphere_velocity(id),
            world.sphere_angular_velocity(id),
            s.inv_body_mass[i],
            s.material[i],
        ),
    )
}

/// Per-wall sums of one chunk of spheres.
#[derive(Clone, Copy, Debug, Default)]
struct WallSum {
    force: Vector,
    torque: Vector,
    contacts: u32,
}

/// What one chunk of the contact loop reports: counts, elastic energy, per-wall sums and
/// the worst overlaps `(fraction, sphere, other sphere or wall)`.
#[derive(Clone, Debug, Default)]
struct ChunkStats {
    touching: u64,
    wall_touching: u64,
    energy: Real,
    worst: (Real, u32, u32),
    wall_worst: (Real, u32, u32),
    walls: Vec<WallSum>,
}

/// The flags a body loop raises.
#[derive(Clone, Copy, Debug, Default)]
struct BodyFlag {
    non_finite: Option<(u32, &'static str)>,
    too_far: Option<(u32, Real)>,
    /// Largest squared distance of a sphere of the chunk from its place at the last
    /// neighbour-list build [m^2].
    max_disp2: Real,
    /// A bound on the squared distance any sphere of the chunk moved in the drift (its
    /// body's bound: see [`kick_move_body`]) [m^2].
    max_step2: Real,
}

/// Counters of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EngineStats {
    /// Steps taken by this pipeline.
    pub steps: u64,
    /// Neighbour-list builds by this pipeline.
    pub rebuilds: u64,
    /// Contact passes that tested the whole neighbour list and took the near lists anew
    /// (see [`super::neighbor`]); the others tested the near lists.
    pub near_renewals: u64,
    /// Elastic energy stored in the contacts at the last energy check [J].
    pub elastic_energy: Real,
    /// Largest overlap / smaller radius at the last step [-].
    pub max_overlap: Real,
    /// Wall time spent in each part of the step, summed over the steps taken while
    /// [`Pipeline::profile`] was on.
    pub phases: PhaseTimes,
}

/// Wall time per part of the step (see [`Pipeline::profile`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    /// First half kick and drift, over bodies.
    pub kick_drift: std::time::Duration,
    /// Neighbour-list rebuilds.
    pub rebuild: std::time::Duration,
    /// The contact pass: selection and evaluation of sphere pairs, then wall contacts, over
    /// chunks of spheres, with the bodies it finishes as it goes (sums per body, gravity,
    /// the second half kick and the next drift): all of them in a world of spheres.
    pub contacts: std::time::Duration,
    /// Bodies finished after the contact pass (those of a world without spheres).
    pub bodies: std::time::Duration,
    /// The bonds of flexible particles.
    pub bonds: std::time::Duration,
}

/// Starts a phase timer when profiling.
fn tick(on: bool) -> Option<std::time::Instant> {
    on.then(std::time::Instant::now)
}

/// Adds the time since `start` (if timing) to `total`.
fn tock(start: Option<std::time::Instant>, total: &mut std::time::Duration) {
    if let Some(t) = start {
        *total += t.elapsed();
    }
}

/// Steps a [`World`]. Holds scratch buffers and the thread pool, nothing that is state.
pub struct Pipeline {
    pool: std::sync::Arc<rayon::ThreadPool>,
    no_walls: Vec<Vector>,
    neighbor: NeighborScratch,
    /// Per chunk of spheres, the force and torque sums of its pairs and walls: its own
    /// spheres first, then the spheres above it that its pairs reach (see [`Pipeline::forces`]).
    shares: Vec<Vec<PairOut>>,
    /// Per chunk of spheres, the shares of spheres beyond its halo: `(sphere, share)` in
    /// evaluation order, by the block of spheres theirs is in (see [`Pipeline::far_blocks`]).
    far: Vec<FarShares>,
    /// Per thread of the contact pass, the touching pairs of its chunk at hand: `(pair, sphere)`,
    /// the pair's index in the chunk's piece of the list and its lower sphere's in the
    /// chunk.
    touching: Vec<Vec<Touch>>,
    /// The spheres' records the next contact pass reads (a drift fused with the pass
    /// writes the next step's over them: see [`Pipeline::forces`]).
    geo: Vec<Geo>,
    kin: Vec<Kin>,
    /// The flags of a drift done with the last contact pass, for the next step to raise
    /// (None: the next step drifts on its own).
    pending_drift: Option<DriftFlags>,
    /// Whether a drift done with the contact pass left the world's copies of the spheres'
    /// centres and of the plain spheres' motion behind their records (see
    /// [`Pipeline::sync_world`]).
    world_behind: bool,
    /// The bonds' forces on the beads of flexible particles, by particle, and by sphere
    /// (what the contact pass seeds its sums with).
    flex: super::flex::FlexForces,
    bond_forces: Vec<Vector>,
    /// Largest sphere displacement since the last list build, measured by the last drift
    /// or (see [`Pipeline::displacement_bound`]) bounded (None: measure it again).
    max_displacement: Option<Real>,
    /// Whether [`Pipeline::max_displacement`] is only a bound: the last measured
    /// displacement plus the largest step of each drift done with a contact pass since
    /// then, which measure nothing (reading every sphere's place at the last build was a
    /// stream of its own in their pass). A bound that would have the list rebuilt is
    /// measured first: the list is rebuilt at the same steps as when every drift measures.
    displacement_bound: bool,
    /// Largest sphere step of the last drift (None: unknown, so the contact pass tests the
    /// whole list again).
    max_step: Option<Real>,
    /// Counters.
    pub stats: EngineStats,
    /// Time the parts of each step into [`EngineStats::phases`] (off by default; a
    /// profile costs a clock read per part, tens of nanoseconds a step).
    pub profile: bool,
    /// A world with fewer spheres than this is stepped on the calling thread alone (default
    /// [`SERIAL_BELOW`]): its parallel passes are too short to pay for waking the other
    /// workers. Measured on 2 cores: the small rig's column run (4,180 spheres) took 92 s on
    /// one thread and 110 s on two, while `spheres-20k` runs 1.95 times faster on two. The
    /// results are the same bits either way.
    pub serial_below: usize,
    /// Finish groups of plain spheres several at a time (default [`LANES`]: eight where the
    /// CPU has AVX-512, else four where it has AVX2; 4: four on AVX2 even with AVX-512; 0:
    /// one by one). The same bits any way: 0 is the unit tests' reference.
    pub(crate) finish_lanes: usize,
    /// Most blocks a chunk's far shares are kept in, by the spheres they are for (default
    /// [`FAR_BLOCKS`]): one block per chunk of spheres up to this many chunks, so that a body
    /// looks only at its own chunks' shares; wider blocks beyond, so that the lists of all
    /// chunks grow as the number of chunks and not as its square. The results are the same
    /// bits for any value.
    pub far_blocks: usize,
    /// Margin of the near lists, as a fraction of the skin (default [`NEAR_MARGIN`]; 0
    /// tests the whole neighbour list every step): see [`super::neighbor`]. The results are
    /// the same bits for any value.
    pub near_margin: Real,
    /// What the in-order pass took per chunk, and how late each thread started, for the
    /// next pass's cut (see [`PassTimes`]).
    pass_times: PassTimes,
}

/// Default [`Pipeline::near_margin`]. On the settled spheres-20k bed the near lists hold
/// 2.8 pairs per sphere against 4.3 listed, and a tenth of the skin lasts tens of steps
/// even with its fastest rattler; a list taken anew costs about one test of the whole list.
pub const NEAR_MARGIN: Real = 0.1;

impl Pipeline {
    /// A pipeline running on `threads` threads (0: one per core).
    pub fn new(threads: usize) -> Pipeline {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap_or_else(|_| {
                rayon::ThreadPoolBuilder::new()
                    .build()
                    .expect("thread pool")
            });
        Pipeline {
            pool: std::sync::Arc::new(pool),
            no_walls: Vec::new(),
            neighbor: NeighborScratch::default(),
            shares: Vec::new(),
            far: Vec::new(),
            touching: Vec::new(),
            geo: Vec::new(),
            kin: Vec::new(),
            pending_drift: None,
            world_behind: false,
            flex: Default::default(),
            bond_forces: Vec::new(),
            max_displacement: None,
            displacement_bound: false,
            max_step: None,
            stats: EngineStats::default(),
            profile: false,
            serial_below: SERIAL_BELOW,
            finish_lanes: LANES,
            far_blocks: FAR_BLOCKS,
            near_margin: NEAR_MARGIN,
            pass_times: PassTimes::default(),
        }
    }

    /// Number of worker threads.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Advances the world by `steps` steps.
    pub fn run(&mut self, world: &mut World, steps: u64) -> Result<(), BlowUp> {
        // One entry into the pool for all the steps: entering it from outside costs a
        // cross-thread hand-off (tens of microseconds), as much as a small scene's step.
        let pool = self.pool.clone();
        let r = pool.install(|| {
            // Each step but the last does the next one's drift with its contact pass.
            self.pending_drift = None;
            for k in 0..steps {
                self.step_inner(world, k + 1 < steps)?;
            }
            Ok(())
        });
        // The world whole again, also where a step failed (whose forces may then be an
        // earlier step's: the plain spheres' are not stored by a step that drifts on).
        self.sync_world(world);
        if r.is_err() {
            world.forces_current = false;
        }
        r
    }

    /// Writes the world's copies of what the drifts fused with the contact pass left in
    /// the records alone: every sphere's centre, and a plain sphere's centre, velocity and
    /// angular velocity as its body's (see [`kick_drift_plain`]); the same values, so the
    /// same bits. Before anything reads them: a step that does not drift with its pass, a
    /// list build, the end of [`Pipeline::run`].
    fn sync_world(&mut self, world: &mut World) {
        if !std::mem::take(&mut self.world_behind) {
            return;
        }
        let World {
            bodies: b,
            spheres: s,
            ..
        } = world;
        for (p, g) in s.position.iter_mut().zip(&self.geo) {
            *p = g.x;
        }
        for i in 0..b.len() {
            if b.isotropic[i] && b.sphere_count[i] == 1 {
                let g = b.first_sphere[i] as usize;
                let (geo, kin) = (&self.geo[g], &self.kin[g]);
                b.position[i] = geo.x;
                b.velocity[i] = kin.v;
                b.angular_velocity[i] = kin.w;
            }
        }
    }

    /// Advances the world by one step of [`World::dt`].
    pub fn step(&mut self, world: &mut World) -> Result<(), BlowUp> {
        let pool = self.pool.clone();
        self.pending_drift = None;
        pool.install(|| self.step_inner(world, false))
    }

    /// Runs `f` on the pipeline's thread pool, so that the steps it takes enter the pool
    /// without a hand-off each (a caller that interleaves its own work between steps, like
    /// the lab bench, wraps a batch of steps in one call).
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        self.pool.install(f)
    }

    /// [`Pipeline::install`] with the pipeline itself handed to `f` (to step inside).
    pub fn install_with<R: Send>(&mut self, f: impl FnOnce(&mut Pipeline) -> R + Send) -> R {
        let pool = self.pool.clone();
        pool.install(|| f(self))
    }

    /// The least number of chunks a parallel pass hands to one job: all of them (so the
    /// pass runs on the calling thread) for a world below [`Pipeline::serial_below`].
    fn min_split(&self, world: &World) -> usize {
        if world.spheres.len() < self.serial_below {
            usize::MAX
        } else {
            1
        }
    }

    /// Evaluates forces for the current state without moving anything (fills
    /// `bodies.force`, `bodies.torque`, wall loads and contact counts).
    pub fn evaluate_forces(&mut self, world: &mut World) -> Result<(), BlowUp> {
        let pool = self.pool.clone();
        self.pending_drift = None;
        let r = pool.install(|| self.forces(world, false, false, false));
        world.forces_current = r.is_ok();
        r
    }

    /// One step; with `more`, another follows in the same call, so the contact pass may do
    /// its drift (see [`Pipeline::forces`]).
    fn step_inner(&mut self, world: &mut World, more: bool) -> Result<(), BlowUp> {
        if world.bodies.is_empty() {
            // Nothing to integrate (an empty rig waiting for a pour): just the clock, the
            // walls and the tether anchors.
            let dt = world.dt();
            world.time += dt;
            world.step += 1;
            for w in &mut world.walls.walls {
                w.advance_to(world.time);
                w.force = Vector::zeros();
                w.torque = Vector::zeros();
                w.contacts = 0;
            }
            for t in &mut world.tethers {
                t.anchor += t.anchor_velocity * dt;
            }
            self.stats.steps += 1;
            return Ok(());
        }
        if !world.forces_current {
            // The state was set from outside: check it before a force evaluation spreads a
            // bad value to the neighbours, so that the body at fault is the one named.
            self.pending_drift = None;
            check_finite(world)?;
            self.forces(world, false, false, false)?;
            world.forces_current = true;
        }
        let dt = world.dt();
        let t = tick(self.profile);
        match self.pending_drift.take() {
            Some(flags) => flags.check(world, dt)?,
            None => self.kick_drift(world, dt)?,
        }
        tock(t, &mut self.stats.phases.kick_drift);
        world.time += dt;
        world.step += 1;
        for w in &mut world.walls.walls {
            w.advance_to(world.time);
        }
        for t in &mut world.tethers {
            t.anchor += t.anchor_velocity * dt;
        }
        let interval = world.params.energy_check_interval;
        let check = interval > 0 && world.step.is_multiple_of(interval);
        // The energy check reads the full-step velocities, and a tether's pull and the
        // welding of the beads' torques to their particles are added after the pass: those
        // steps end without the next drift.
        let drift = more && !check && world.tethers.is_empty() && world.flex.is_empty();
        self.forces(world, true, check, drift)?;
        self.stats.steps += 1;
        if check {
            self.check_energy(world)?;
        }
        Ok(())
    }

    /// Adds the tethers' pulls to their bodies (few, so serially, after the parallel pass;
    /// the order is fixed, so results do not depend on the thread count).
    fn tethers(&mut self, world: &mut World, kick: bool, half: Real) {
        let b = &mut world.bodies;
        for t in world.tethers.iter_mut() {
            let i = t.body.0 as usize;
            let arm = arm_of(&b.orientation[i], &t.point);
            let v_point = b.velocity[i] + b.angular_velocity[i].cross(&arm);
            let (f, energy) = t.evaluate(&(b.position[i] + arm), &v_point);
            t.force = f;
            t.energy = energy;
            let torque = arm.cross(&f);
            b.force[i] += f;
            b.torque[i] += torque;
            if kick {
                b.velocity[i] += f * (half * b.inv_mass[i]);
                b.angular_momentum[i] += torque * half;
                let (q, l) = (b.orientation[i], b.angular_momentum[i]);
                b.angular_velocity[i] = if b.isotropic[i] {
                    l * b.inv_inertia[i].x
                } else {
                    q * (q.inverse() * l).component_mul(&b.inv_inertia[i])
                };
            }
        }
    }
}

/// Bodies per chunk of the body passes: about [`SPHERE_CHUNK`] spheres' worth, at least 16
/// and at most [`BODY_CHUNK`] bodies (512 plain spheres; 46 Z clumps of 22 spheres), so that
/// a world of clumps splits into as many chunks as one of spheres. A thread that is held up
/// (on a busy host, a virtual CPU the hypervisor takes away) then holds up a small piece of
/// the pass, not half of it. The size changes no result: the body passes treat each body on
/// its own, and a raised flag is the one of the lowest body in any chunking.
fn body_chunk(world: &World) -> usize {
    let per_body = world
        .spheres
        .len()
        .div_ceil(world.bodies.len().max(1))
        .max(1);
    (SPHERE_CHUNK / per_body).clamp(16, BODY_CHUNK)
}

/// Splits `data` at the given ascending offsets (the first is 0, the last `data.len()`)
/// into consecutive mutable pieces.
fn split_at<'a, T>(mut data: &'a mut [T], offsets: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(offsets.len());
    for w in offsets.windows(2) {
        let (head, tail) = data.split_at_mut(w[1] - w[0]);
        out.push(head);
        data = tail;
    }
    out
}
