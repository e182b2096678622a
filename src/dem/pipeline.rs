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

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock, PoisonError, RwLock};
use std::time::Instant;

use rayon::prelude::*;

use crate::math::{Real, Rotation, Vector};

use super::error::BlowUp;
use super::kernel::{self, PairBatch, PairResult, WallBatch, WallResult, LANES};
use super::lanes::{self, Geo, Kin, Near, Record, Touch};
use super::mass::BodyTemplate;
use super::material::{MaterialId, MaterialSet};
use super::neighbor::{split_by_sphere_chunks, NearChunk, NeighborScratch, SPHERE_CHUNK};
use super::wall::Wall;
use super::world::{arm_of, BodySet, SphereSet, TemplateId, World};

/// Most bodies in a chunk of the body passes (see [`body_chunk`]).
const BODY_CHUNK: usize = 512;
/// Worlds with fewer spheres than this step on the calling thread alone (see
/// [`Pipeline::serial_below`]).
pub const SERIAL_BELOW: usize = 6000;
/// How far above its own spheres a chunk of the contact pass sums the higher spheres'
/// shares densely; shares for spheres beyond go to its list of far shares.
const HALO: usize = 2 * SPHERE_CHUNK;
/// Friction coefficient used for pinned walls (never slides; finite so that `mu * 0 = 0`).
pub(crate) const PINNED_FRICTION: Real = 1.0e30;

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

    /// First half kick, drift, and the spheres' new positions, in one pass over chunks of
    /// bodies (a body's spheres are contiguous, so each chunk owns a range of spheres).
    /// Raises the blow-up flags of the drift.
    fn kick_drift(&mut self, world: &mut World, dt: Real) -> Result<(), BlowUp> {
        debug_assert!(!self.world_behind, "a drift from a world left behind");
        let split = self.min_split(world);
        let chunk = body_chunk(world);
        let (nb, n) = (world.bodies.len(), world.spheres.len());
        self.kin.resize(n, Kin::default());
        self.geo.resize(n, Geo::default());
        let offsets: Vec<usize> = (0..=nb.div_ceil(chunk))
            .map(|c| (c * chunk).min(nb))
            .collect();
        let limit = world.params.max_step_displacement * world.min_radius();
        let moves = Moves {
            gravity: Vector::zeros(),
            visc: 0.0,
            kick: false,
            drift: true,
        };
        let World {
            bodies,
            spheres,
            contacts,
            templates,
            ..
        } = &mut *world;
        let (inputs, pieces) = body_views_of(
            bodies,
            spheres,
            templates,
            &contacts.ref_position,
            &offsets,
            (Record::cells(&mut self.geo), Record::cells(&mut self.kin)),
            (dt, limit),
            moves,
        );
        let track = inputs.track;
        let flags: Vec<BodyFlag> = pieces
            .into_par_iter()
            .with_min_len(split)
            .map(|mut m| {
                let mut flag = BodyFlag::default();
                for k in 0..m.x.len() {
                    kick_drift_body(&inputs, &mut m, k, &mut flag);
                }
                flag
            })
            .collect();
        let flags = DriftFlags::merge(flags.iter());
        self.max_displacement = track.then_some(flags.max_disp2.sqrt());
        self.max_step = Some(flags.max_step2.sqrt());
        flags.check(world, dt)
    }

    /// Contact forces at the current positions; with `kick`, the second half kick; with
    /// `drift` too, the first half kick and drift of the next step (whose blow-up flags wait
    /// in [`Pipeline::pending_drift`] for that step to report them).
    ///
    /// On a single thread one sweep takes the spheres' chunks in order; on several, each
    /// thread takes its own range of chunks in order, and a thread done with its range takes
    /// over the upper half of the largest range left ([`work_in_order`]). For each chunk
    /// the pass evaluates the listed pairs whose lower sphere is in the chunk, then the
    /// chunk's wall contacts. It selects the touching pairs first and
    /// evaluates them [`LANES`] at a time ([`kernel`]). Each chunk sums the forces and
    /// torques of its pairs densely over its own spheres and the window of higher spheres
    /// its pairs reach (at most [`HALO`]: the neighbours of a packing ordered in space; none
    /// when the window would be far larger than the chunk's contacts); a share for a sphere
    /// beyond goes to the chunk's far list. A pair only gives shares to spheres at or above
    /// its chunk, so the sums of the bodies that end in a chunk are complete once it and the
    /// lower chunks reaching them (known from the list: in a packing ordered in space, the
    /// chunk below) are done. Then, while their data are still in cache, the pass adds up
    /// each sphere's sums (own chunk, lower chunks whose windows reach it, far shares, in
    /// that order), sums each body's spheres, adds gravity, kicks and drifts: the sweep
    /// right after each chunk (handing the window of a chunk whose bodies are all done on to
    /// the next chunk, still in cache), and on several threads the thread that completes the
    /// last chunk a group needs (the other is then at work on the next chunk).
    /// Every sum is taken in the same order whichever thread does it. The drift writes the
    /// next step's records over this step's, in place: a sphere's record is read only by
    /// the chunks that give it shares (a pair's lower sphere is in the chunk, its higher one
    /// at or above it), which are all done before its group is finished, the ordering its
    /// sums already need; so no chunk waits for a drift, and the drift writes to lines the
    /// pass has just read, not to a second buffer's, a step cold (on spheres-20k that
    /// buffer's lines were most of the misses of the pass's writes).
    /// Compared with the separate passes over bodies this replaced (sums and kick, then the
    /// next step's drift), the 4 MiB cache that cachegrind simulates misses 42 % fewer lines
    /// on spheres-20k on one thread (18 % on two), and the step takes 8-9 % fewer
    /// instructions.
    fn forces(
        &mut self,
        world: &mut World,
        kick: bool,
        want_energy: bool,
        drift: bool,
    ) -> Result<(), BlowUp> {
        let dt = world.dt();
        let skin = world.skin();
        let drift = drift && kick;
        // The drift measured the displacements, or bounded them (a drift done with the
        // last pass); a force evaluation outside a step measures.
        let (moved, stepped) = (self.max_displacement.take(), self.max_step.take());
        let (mut moved, stepped) = if kick { (moved, stepped) } else { (None, None) };
        let bounded = std::mem::take(&mut self.displacement_bound) && moved.is_some();
        if !(drift && moved.is_some()) {
            // This pass reads the world's positions or velocities, or moves the plain
            // spheres the slow way.
            self.sync_world(world);
        }
        if !world.flex.is_empty() {
            let limit = world.flex.step_limit(&world.materials);
            if kick && dt > limit {
                return Err(BlowUp::BondStep {
                    step: world.step,
                    time: world.time,
                    dt,
                    limit,
                });
            }
        }
        let n = world.spheres.len();
        let spheres_listed = world.contacts.ref_position.len() == n;
        if spheres_listed
            && (moved.is_none()
                || bounded
                    && world
                        .contacts
                        .needs_rebuild(&world.spheres, &world.walls, skin, moved))
        {
            // Measured (as a drift measures it: the same value) where it is unknown, and
            // where only its bound says the list may be out of date.
            self.sync_world(world);
            moved = Some(world.contacts.max_displacement(&world.spheres.position));
        }
        let rebuild = world
            .contacts
            .needs_rebuild(&world.spheres, &world.walls, skin, moved);
        if rebuild {
            self.sync_world(world);
            let t = tick(self.profile);
            world
                .contacts
                .rebuild(&world.spheres, &world.walls, skin, &mut self.neighbor);
            self.stats.rebuilds += 1;
            tock(t, &mut self.stats.phases.rebuild);
        }
        // The largest displacement from the list's places at the start of this pass.
        let moved = if rebuild { Some(0.0) } else { moved };
        let t_contacts = tick(self.profile);
        let split = self.min_split(world);
        let threads = self.threads();
        let nb = world.bodies.len();
        let n_chunks = n.div_ceil(SPHERE_CHUNK);
        // The near lists hold while no sphere can have moved half their margin since they
        // were taken (with a hundredth of it to spare for rounding); else this pass tests
        // the whole list and takes them anew.
        let margin = self.near_margin.max(0.0) * skin;
        let near = &mut world.contacts.near;
        let renew = match stepped {
            Some(d)
                if near.valid
                    && near.margin == margin
                    && near.chunks.len() == n_chunks
                    && 2.0 * (near.drift + d) < 0.99 * margin =>
            {
                near.drift += d;
                None
            }
            _ => {
                near.chunks.resize_with(n_chunks, Default::default);
                near.valid = margin > 0.0;
                near.margin = margin;
                near.drift = 0.0;
                self.stats.near_renewals += 1;
                Some(margin)
            }
        };
        self.shares.resize_with(n_chunks, Vec::new);
        // Far shares are kept by the block of spheres they are for: a chunk each, or wider
        // blocks in a world of more than `far_blocks` chunks (the lists stay linear in size).
        let far_width = n_chunks.div_ceil(self.far_blocks.max(1)) * SPHERE_CHUNK;
        self.far.resize_with(n_chunks, Vec::new);
        for f in &mut self.far {
            f.resize_with(n.div_ceil(far_width).max(1), Vec::new);
        }
        if !kick || self.kin.len() != n {
            let w: &World = world;
            (self.geo, self.kin) = (0..n).map(|i| records(w, i)).unzip();
        }
        // The bonds of flexible particles, at the positions and (half-step) velocities the
        // contacts see (the records), seeded into their beads' sums before the pairs'.
        let bonded = !world.flex.is_empty();
        if bonded {
            let t = tick(self.profile);
            let (fs, geo, kin) = (&world.bodies.first_sphere, &self.geo, &self.kin);
            let material = &world.spheres.material;
            let b = &world.bodies;
            world.flex.evaluate(
                |k| {
                    let s = fs[k] as usize;
                    (geo[s].x, kin[s].v)
                },
                |k| (b.mass[k], b.inertia[k].x),
                |k| material[fs[k] as usize],
                &world.materials,
                &mut self.flex,
            );
            world.flex.energy = self.flex.energy;
            // The beads turn with their particle: the contacts see each bead spin at its
            // particle's rate of rotation.
            // Written in parallel, each task's beads by the thread that found them (their
            // lines are in that core's cache); a sphere that is no bead gets none.
            self.bond_forces.clear();
            self.bond_forces.resize(n, Vector::zeros());
            let bodies = world.flex.task_bodies();
            let spheres: Vec<_> = bodies
                .iter()
                .map(|r| fs[r.start] as usize..fs[r.end - 1] as usize + 1)
                .collect();
            let ext = super::flex::split_ranges(&mut self.bond_forces, &spheres);
            let kin = super::flex::split_ranges(&mut self.kin, &spheres);
            let (flex, forces) = (&world.flex, &self.flex);
            (ext, kin)
                .into_par_iter()
                .zip(spheres.par_iter())
                .enumerate()
                .for_each(|(t, ((ext, kin), range))| {
                    flex.for_each_bead_of(forces, t, |k, f, w| {
                        let s = fs[k] as usize - range.start;
                        ext[s] = f;
                        kin[s] = kin[s].moved(kin[s].v, w);
                    });
                });
            tock(t, &mut self.stats.phases.bonds);
        }
        let nw = world.walls.len();
        if nw == 0 {
            self.no_walls
                .resize(n.div_ceil(SPHERE_CHUNK) * SPHERE_CHUNK, Vector::zeros());
        }
        let limit = world.params.max_step_displacement * world.min_radius();
        let moves = Moves {
            gravity: world.params.gravity,
            visc: world.params.viscous_damping,
            kick,
            drift,
        };

        // The lowest chunk whose pairs reach each chunk (from the list alone).
        let lowest = lowest_reaching(&world.contacts.chunk_top, n_chunks);
        // On a single thread one sweep takes every chunk in order, and finishes each group
        // of bodies as soon as the chunks giving its spheres shares are done. On several,
        // each thread starts on its own range of chunks (cut where the last passes' times
        // say the threads end together: see [`PassTimes`]) and takes them in order; one
        // done with its range takes over the upper half of the largest range left, so a
        // thread held up (on a busy host, a virtual CPU taken away) holds up no more than
        // half of what it had left. The thread that completes the last chunk a
        // group needs finishes that group (see [`work_in_order`]). Each thread then keeps
        // what its chunks write (sums, springs, records, bodies) in its own core's cache,
        // but for the groups at the cuts: taking the chunks from one shared counter, which
        // dealt neighbouring chunks to alternate threads, had each group read sums from the
        // other core's cache, and was 6 % slower on both spheres-20k and z-1000 (medians
        // of 16 alternating pairs; 12 of 16 faster each). (A fixed cut with no taking over
        // was 9 % faster than the counter on a quiet host but 5-16 % slower on a busy one.
        // One range per chunk, with the groups that a lower chunk reaches, nearly all,
        // finished after all chunks, lost the cache.)
        let in_order = !(split == usize::MAX || threads == 1) && n_chunks > 0;
        self.touching
            .resize_with(if in_order { threads } else { 1 }, Vec::new);
        // The bodies in groups: group c holds the bodies whose last sphere is in chunk c
        // (one group for a world without spheres).
        let n_groups = n_chunks.max(1);
        let (first, count) = (&world.bodies.first_sphere, &world.bodies.sphere_count);
        let end = |b: usize| (first[b] + count[b]) as usize;
        let groups: Vec<usize> = (0..n_groups)
            .map(|c| {
                if c == 0 {
                    return 0;
                }
                let (mut a, mut z) = (0, nb);
                while a < z {
                    let mid = (a + z) / 2;
                    if end(mid) <= c * SPHERE_CHUNK {
                        a = mid + 1;
                    } else {
                        z = mid;
                    }
                }
                a
            })
            .chain(std::iter::once(nb))
            .collect();
        // The chunk of each group's first sphere; for a group without bodies (a body of more
        // than a chunk's spheres spans its chunk), that of the body after it, so that the
        // list ascends.
        let group_first: Vec<usize> = (0..n_groups)
            .map(|c| {
                if groups[c] < nb {
                    first[groups[c]] as usize / SPHERE_CHUNK
                } else {
                    c
                }
            })
            .collect();

        let (chunk_stats, body_flags) = {
            let World {
                bodies,
                spheres,
                contacts: cs,
                walls,
                materials,
                templates,
                ..
            } = &mut *world;
            let hist_pieces = split_by_sphere_chunks(&mut cs.history, &cs.start);
            let flag_pieces = split_by_sphere_chunks(&mut cs.touched, &cs.start);
            let near_pieces = cs.near.chunks.iter_mut();
            let whist: &mut [Vector] = if nw == 0 {
                &mut self.no_walls
            } else {
                &mut cs.wall_history
            };
            let wh_pieces: Vec<&mut [Vector]> =
                whist.chunks_mut(SPHERE_CHUNK * nw.max(1)).collect();
            let (geo, kin) = (Record::cells(&mut self.geo), Record::cells(&mut self.kin));
            let cx = ContactInputs {
                geo,
                kin,
                start: &cs.start,
                pj: &cs.pair_j,
                renew,
                top: &cs.chunk_top,
                mask: &cs.wall_mask,
                walls: &walls.walls,
                mats: materials,
                n,
                far_width,
                nw,
                dt,
                want_energy,
                bonds: bonded.then_some(&self.bond_forces[..]),
            };
            let (mut inputs, group_views) = body_views_of(
                bodies,
                spheres,
                templates,
                // The drift measures no displacement (see [`Pipeline::displacement_bound`]).
                &[],
                &groups,
                (geo, kin),
                (dt, limit),
                moves,
            );
            inputs.lanes = self.finish_lanes;
            let plan = SweepPlan {
                lowest: &lowest,
                group_first: &group_first,
            };
            let mut chunk_stats = Vec::with_capacity(n_chunks);
            let mut body_flags: Vec<(usize, BodyFlag)> = Vec::new();
            let mut bodiless: Vec<(usize, BodiesMut)> = Vec::new();
            if in_order {
                let state = InOrder::new(
                    &plan,
                    self.pass_times.cut(n_chunks, threads),
                    self.shares.iter_mut().zip(self.far.iter_mut()),
                    hist_pieces.into_iter().zip(flag_pieces).zip(wh_pieces),
                    near_pieces,
                    group_views,
                );
                let t_pass = Instant::now();
                let out: Vec<InOrderDone> = self
                    .touching
                    .par_iter_mut()
                    .enumerate()
                    .with_max_len(1)
                    .map(|(part, t)| work_in_order(&cx, &inputs, &plan, &state, part, t, t_pass))
                    .collect();
                self.pass_times.learn(n_chunks, &out);
                // The buffers back, one per chunk, whichever chunk each served.
                let mut bufs = Vec::new();
                for done in out {
                    body_flags.extend(done.flags);
                    bufs.extend(done.held);
                }
                for (c, done) in state.done.into_iter().enumerate() {
                    let done = done.into_inner().expect("every chunk is taken");
                    bufs.push(
                        done.shares
                            .into_inner()
                            .unwrap_or_else(PoisonError::into_inner),
                    );
                    self.far[c] = done.far;
                    chunk_stats.push(done.stats);
                }
                bufs.retain(|b| b.capacity() > 0);
                for s in self.shares.iter_mut() {
                    *s = bufs.pop().unwrap_or_default();
                }
            } else {
                // One sweep takes all chunks; the group no chunk holds (a world without
                // spheres: there are no chunks, and one group) is finished afterwards.
                let mut groups = group_views;
                bodiless.extend(groups.drain(n_chunks..).enumerate());
                let (stats, flags) = sweep(
                    &cx,
                    &inputs,
                    &plan,
                    SweepWork {
                        shares: &mut self.shares[..],
                        far: &mut self.far[..],
                        touching: &mut self.touching[0],
                        hist: hist_pieces,
                        flags: flag_pieces,
                        wh: wh_pieces,
                        near: near_pieces.collect(),
                        groups,
                    },
                );
                chunk_stats = stats;
                body_flags = flags;
            }
            tock(t_contacts, &mut self.stats.phases.contacts);
            let t_bodies = tick(self.profile);
            for (c, mut g) in bodiless {
                // Nothing to sum: gravity and damping only.
                let sums = Sums {
                    shares: &[],
                    base: 0,
                    lowest: &[],
                    far: &[],
                };
                body_flags.push((c, finish_group(&inputs, &mut g, &sums)));
            }
            tock(t_bodies, &mut self.stats.phases.bodies);
            (chunk_stats, body_flags)
        };
        if drift {
            self.world_behind = true;
            let mut body_flags = body_flags;
            body_flags.sort_by_key(|&(c, _)| c);
            let flags = DriftFlags::merge(body_flags.iter().map(|(_, f)| f));
            // Each sphere moved at most the drift's largest step; the bound takes a
            // billionth of it and of the skin more for rounding (a step of the centre is
            // rounded to a few 1e-17 m).
            let step = flags.max_step2.sqrt();
            let track = world.contacts.ref_position.len() == n;
            self.max_displacement = moved
                .filter(|_| track)
                .map(|d| (d + step) * (1.0 + 1e-9) + 1e-9 * skin);
            self.displacement_bound = true;
            self.max_step = Some(step);
            self.pending_drift = Some(flags);
        }

        for w in world.walls.walls.iter_mut() {
            w.force = Vector::zeros();
            w.torque = Vector::zeros();
            w.contacts = 0;
        }
        let mut total = ChunkStats::default();
        for st in &chunk_stats {
            for (w, ws) in st.walls.iter().enumerate() {
                let wall = &mut world.walls.walls[w];
                wall.force += ws.force;
                wall.torque += ws.torque;
                wall.contacts += ws.contacts;
            }
            total.touching += st.touching;
            total.wall_touching += st.wall_touching;
            total.energy += st.energy;
            if st.worst.0 > total.worst.0 {
                total.worst = st.worst;
            }
            if st.wall_worst.0 > total.wall_worst.0 {
                total.wall_worst = st.wall_worst;
            }
        }
        world.contacts.touching = total.touching;
        world.contacts.wall_touching = total.wall_touching;
        if want_energy {
            self.stats.elastic_energy = total.energy;
        }
        self.stats.max_overlap = total.worst.0.max(total.wall_worst.0);
        let limit = world.params.max_overlap;
        if self.stats.max_overlap > limit {
            let sb = &world.spheres.body;
            let (body, other, fraction) = if total.worst.0 >= total.wall_worst.0 {
                let (f, i, j) = total.worst;
                (sb[i as usize], format!("body {}", sb[j as usize]), f)
            } else {
                let (f, i, w) = total.wall_worst;
                (
                    sb[i as usize],
                    format!("wall '{}'", world.walls.walls[w as usize].name),
                    f,
                )
            };
            return Err(BlowUp::Overlap {
                step: world.step,
                time: world.time,
                body,
                other,
                fraction,
                limit,
            });
        }
        let half = 0.5 * dt;
        if bonded {
            world.flex.weld_torques(&mut world.bodies, kick, half);
        }
        self.tethers(world, kick, half);
        if kick {
            for t in world.tethers.iter_mut() {
                t.work += t.force.dot(&t.anchor_velocity) * dt;
            }
            // Work done by the walls on the particles during the step.
            for w in world.walls.walls.iter_mut() {
                w.work += -w.force.dot(&w.velocity) * dt;
            }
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

    /// Energy balance between two checks: mechanical energy must not rise by more than the
    /// walls put in (damping, friction and the force clamp only remove energy).
    fn check_energy(&mut self, world: &mut World) -> Result<(), BlowUp> {
        let ke = world.kinetic_energy();
        let tether_energy: Real =
            world.tethers.iter().map(|t| t.energy).sum::<Real>() + world.flex.energy;
        let e = ke + world.potential_energy() + self.stats.elastic_energy + tether_energy;
        let work: Real = world.walls.walls.iter().map(|w| w.work).sum::<Real>()
            + world.tethers.iter().map(|t| t.work).sum::<Real>();
        if let Some((step0, e0, w0)) = world.energy_reference {
            let rise = (e - e0) - (work - w0);
            let scale = ke + self.stats.elastic_energy + (work - w0).abs();
            let floor = 1e-9
                * world.total_mass()
                * world.params.gravity.norm().max(1.0)
                * world.min_radius();
            let allowed = world.params.energy_tolerance * scale + floor;
            if rise > allowed && rise > 0.0 {
                let b = &world.bodies;
                let fastest = (0..b.len())
                    .max_by(|&x, &y| {
                        (b.mass[x] * b.velocity[x].norm_squared())
                            .total_cmp(&(b.mass[y] * b.velocity[y].norm_squared()))
                    })
                    .unwrap_or(0) as u32;
                return Err(BlowUp::EnergyRise {
                    step: world.step,
                    time: world.time,
                    rise,
                    work: work - w0,
                    allowed,
                    interval: world.step - step0,
                    body: fastest,
                });
            }
        }
        world.energy_reference = Some((world.step, e, work));
        Ok(())
    }
}

/// What the second half kick and the drift do besides their sums (see [`finish_group`]).
#[derive(Clone, Copy, Debug)]
struct Moves {
    gravity: Vector,
    /// Viscous damping rate [1/s].
    visc: Real,
    /// Whether to kick (the second half kick of the step).
    kick: bool,
    /// Whether to go on with the next step's first half kick and drift.
    drift: bool,
}

/// What the body passes read and do not change.
struct BodyInputs<'a> {
    inv_mass: &'a [Real],
    inv_inertia: &'a [Vector],
    mass: &'a [Real],
    iso: &'a [bool],
    first: &'a [u32],
    count: &'a [u32],
    local: &'a [Vector],
    radius: &'a [Real],
    inv_m: &'a [Real],
    material: &'a [MaterialId],
    /// Each body's template, and per template the farthest of its spheres' centres from
    /// the centre of mass [m].
    template: &'a [TemplateId],
    reach: Vec<Real>,
    /// Sphere positions at the last list build, and whether they are those of these spheres.
    reference: &'a [Vector],
    /// The spheres' records: this step's state, which the contact pass reads; a drift
    /// writes the next step's over a run's spheres (only the run's, and only once the pass
    /// reads them no more: see [`Record::put`]).
    geo: &'a [Record<Geo>],
    kin: &'a [Record<Kin>],
    track: bool,
    dt: Real,
    half: Real,
    /// Largest allowed displacement in one step [m].
    limit: Real,
    moves: Moves,
    /// How many plain spheres at a time [`finish_group`] may take (see
    /// [`Pipeline::finish_lanes`]).
    lanes: usize,
}

/// A run of consecutive bodies and their spheres, as the body passes change them:
/// `body0` and `sphere0` are the global indices of the first of each.
struct BodiesMut<'a> {
    body0: usize,
    sphere0: usize,
    x: &'a mut [Vector],
    v: &'a mut [Vector],
    q: &'a mut [Rotation],
    l: &'a mut [Vector],
    w: &'a mut [Vector],
    f: &'a mut [Vector],
    t: &'a mut [Vector],
    /// The spheres' positions and arms.
    px: &'a mut [Vector],
    pa: &'a mut [Vector],
}

/// The bodies split at `offsets` (ascending, from 0 to the number of bodies) into runs, with
/// their spheres (each body's spheres are contiguous and follow the previous body's), and
/// what the passes read of them. The drift writes the spheres' records in `geo` and `kin`.
#[allow(clippy::too_many_arguments)]
fn body_views_of<'a>(
    b: &'a mut BodySet,
    s: &'a mut SphereSet,
    templates: &[BodyTemplate],
    reference: &'a [Vector],
    offsets: &[usize],
    (geo, kin): (&'a [Record<Geo>], &'a [Record<Kin>]),
    (dt, limit): (Real, Real),
    moves: Moves,
) -> (BodyInputs<'a>, Vec<BodiesMut<'a>>) {
    let (nb, ns) = (b.position.len(), s.position.len());
    let soff: Vec<usize> = offsets
        .iter()
        .map(|&o| {
            if o < nb {
                b.first_sphere[o] as usize
            } else {
                ns
            }
        })
        .collect();
    let mut x = split_at(&mut b.position, offsets).into_iter();
    let mut v = split_at(&mut b.velocity, offsets).into_iter();
    let mut q = split_at(&mut b.orientation, offsets).into_iter();
    let mut l = split_at(&mut b.angular_momentum, offsets).into_iter();
    let mut w = split_at(&mut b.angular_velocity, offsets).into_iter();
    let mut f = split_at(&mut b.force, offsets).into_iter();
    let mut t = split_at(&mut b.torque, offsets).into_iter();
    let mut px = split_at(&mut s.position, &soff).into_iter();
    let mut pa = split_at(&mut s.arm, &soff).into_iter();
    let views = (0..offsets.len() - 1)
        .map(|g| BodiesMut {
            body0: offsets[g],
            sphere0: soff[g],
            x: x.next().unwrap_or_default(),
            v: v.next().unwrap_or_default(),
            q: q.next().unwrap_or_default(),
            l: l.next().unwrap_or_default(),
            w: w.next().unwrap_or_default(),
            f: f.next().unwrap_or_default(),
            t: t.next().unwrap_or_default(),
            px: px.next().unwrap_or_default(),
            pa: pa.next().unwrap_or_default(),
        })
        .collect();
    let inputs = BodyInputs {
        inv_mass: &b.inv_mass,
        inv_inertia: &b.inv_inertia,
        mass: &b.mass,
        iso: &b.isotropic,
        first: &b.first_sphere,
        count: &b.sphere_count,
        local: &s.local,
        radius: &s.radius,
        inv_m: &s.inv_body_mass,
        material: &s.material,
        template: &b.template,
        reach: templates
            .iter()
            .map(|t| {
                t.spheres
                    .iter()
                    .map(|p| p.centre.norm())
                    .fold(0.0, Real::max)
            })
            .collect(),
        reference,
        geo,
        kin,
        track: reference.len() == ns,
        dt,
        half: 0.5 * dt,
        limit,
        moves,
        lanes: LANES,
    };
    (inputs, views)
}

/// First half kick and drift of body `k` of `m`, from the force and torque in `m.f`,
/// `m.t`; writes its spheres' positions, arms and records, and raises `flag`.
#[inline(always)]
fn kick_drift_body(inp: &BodyInputs, m: &mut BodiesMut, k: usize, flag: &mut BodyFlag) {
    let step = kick_move_body(inp, m, k);
    flag.max_step2 = flag.max_step2.max(step * step);
    place_spheres(inp, m, k, flag);
}

/// The body part of [`kick_drift_body`]: the first half kick, the drift of the centre and
/// the free rotation (a long chain of dependent operations, which the CPU overlaps with the
/// next body's when nothing else lies between them: see [`finish_group`]). Returns a bound
/// on how far any of its spheres moves [m]: the centre's step plus `2 |q' - q| reach` (the
/// chord of unit quaternions bounds the turn of every arm: `|R' a - R a| <= 2 |q' - q| |a|`,
/// with the sign of `q'` nearer `q`).
#[inline(always)]
fn kick_move_body(inp: &BodyInputs, m: &mut BodiesMut, k: usize) -> Real {
    let i = m.body0 + k;
    let (dt, half) = (inp.dt, inp.half);
    m.v[k] += m.f[k] * (half * inp.inv_mass[i]);
    let step = m.v[k] * dt;
    m.x[k] += step;
    m.l[k] += m.t[k] * half;
    let q = m.q[k];
    if inp.iso[i] {
        let w = m.l[k] * inp.inv_inertia[i].x;
        m.w[k] = w;
        if inp.count[i] == 1 {
            // A plain sphere: its orientation places nothing, and is left as it is.
            return step.norm();
        }
        // Equal moments: the angular velocity is constant in free flight, and the body
        // turns by |w| dt about it, exactly.
        m.q[k] = Rotation::new_normalize((Rotation::from_scaled_axis(w * dt) * q).into_inner());
    } else {
        let (qn, wn) = rotate_free(&q, &m.l[k], &inp.inv_inertia[i], dt);
        m.q[k] = qn;
        m.w[k] = wn;
    }
    let (a, b) = (m.q[k].coords - q.coords, m.q[k].coords + q.coords);
    let chord = a.norm_squared().min(b.norm_squared()).sqrt();
    step.norm() + 2.0 * chord * inp.reach[inp.template[i].0 as usize]
}

/// The sphere part of [`kick_drift_body`], after [`kick_move_body`]: places body `k`'s
/// spheres and writes their records, and raises `flag` (for the lowest body raising each
/// flag, so that the order the bodies come in does not matter).
#[inline(always)]
fn place_spheres(inp: &BodyInputs, m: &mut BodiesMut, k: usize, flag: &mut BodyFlag) {
    let i = m.body0 + k;
    let s0 = inp.first[i] as usize - m.sphere0;
    let ns = inp.count[i] as usize;
    // The drift that starts a call (no kick before it) also measures each sphere's step
    // from where it stood: a body moved by hand since the last call (without
    // `World::touch`) may have jumped further than its velocity says.
    let measure = !inp.moves.kick;
    if inp.iso[i] && ns == 1 {
        // A plain sphere: its arm is the (zero) local offset, set once.
        let g = m.sphere0 + s0;
        let px = m.x[k] + m.pa[s0];
        if inp.track {
            flag.max_disp2 = flag.max_disp2.max((px - inp.reference[g]).norm_squared());
        }
        if measure {
            flag.max_step2 = flag.max_step2.max((px - m.px[s0]).norm_squared());
        }
        m.px[s0] = px;
        // SAFETY: a record of this run's sphere, which this thread alone writes: in a
        // drift done with the contact pass, after every read of it in the pass (see
        // [`Pipeline::forces`]); in a drift on its own, nothing else reads the records.
        // No reference to it is held.
        unsafe {
            inp.geo[g].put(Geo {
                x: px,
                r: inp.radius[g],
            });
            inp.kin[g].put(Kin::new(m.v[k], m.w[k], inp.inv_m[g], inp.material[g]));
        }
    } else {
        // One rotation matrix per body is cheaper than a quaternion product per sphere.
        // Values held in registers and stored once (see [`kick_drift_plain`]).
        let rot = m.q[k].to_rotation_matrix();
        let (x, v, w) = (m.x[k], m.v[k], m.w[k]);
        // The largest displacement in a register: through `flag`, each sphere's maximum
        // waited on the store of the one before.
        let (mut max_disp2, mut max_step2) = (flag.max_disp2, flag.max_step2);
        for t in s0..s0 + ns {
            let g = m.sphere0 + t;
            let arm = rot * inp.local[g];
            let px = x + arm;
            if inp.track {
                max_disp2 = max_disp2.max((px - inp.reference[g]).norm_squared());
            }
            if measure {
                max_step2 = max_step2.max((px - m.px[t]).norm_squared());
            }
            m.pa[t] = arm;
            if measure {
                // A drift fused with the contact pass leaves the world's copy of the
                // centre to [`Pipeline::sync_world`].
                m.px[t] = px;
            }
            // SAFETY: as for a plain sphere above.
            unsafe {
                inp.geo[g].put(Geo {
                    x: px,
                    r: inp.radius[g],
                });
                inp.kin[g].put(Kin::new(
                    v + w.cross(&arm),
                    w,
                    inp.inv_m[g],
                    inp.material[g],
                ));
            }
        }
        flag.max_disp2 = max_disp2;
        flag.max_step2 = max_step2;
    }
    raise(
        flag,
        i,
        &m.v[k],
        &m.x[k],
        &m.l[k],
        m.v[k] * inp.dt,
        inp.limit,
    );
}

/// Raises `flag` for body `i` after its drift: a non-finite velocity, position or angular
/// momentum `v`, `x`, `l` (a bad velocity also spoils the position: the cause is named),
/// a `step` longer than `limit`; each only if no lower body raised it.
#[inline(always)]
fn raise(
    flag: &mut BodyFlag,
    i: usize,
    v: &Vector,
    x: &Vector,
    l: &Vector,
    step: Vector,
    limit: Real,
) {
    let i = i as u32;
    // x * 0 is 0 for a finite x and NaN otherwise: one test for all nine components.
    let zero = |a: &Vector| a.x * 0.0 + a.y * 0.0 + a.z * 0.0;
    if zero(v) + zero(x) + zero(l) != 0.0 && flag.non_finite.is_none_or(|(b, _)| i < b) {
        let bad = if !v.iter().all(|c| c.is_finite()) {
            "velocity"
        } else if !x.iter().all(|c| c.is_finite()) {
            "position"
        } else {
            "angular momentum"
        };
        flag.non_finite = Some((i, bad));
    }
    let d2 = step.norm_squared();
    if d2 > limit * limit && flag.too_far.is_none_or(|(b, _)| i < b) {
        flag.too_far = Some((i, d2.sqrt()));
    }
}

/// [`finish_group`]'s second half kick, then [`kick_drift_body`], of body `k` of `m`, a plain
/// sphere (one sphere, isotropic: no orientation), whose sums are `f` and `t`, sphere `g`:
/// the same operations in the same order, on values held in registers and stored once
/// (stores read back at once, or records built on the stack and copied, stall the loads
/// that follow them).
///
/// Its position and velocity come from its records of this step, which the contact pass
/// has just read (its centre is its body's: the arm is zero), and go only to the records
/// of the next step: the world's copies (`bodies.position`, `velocity`,
/// `angular_velocity`, `spheres.position`) are left behind until
/// [`Pipeline::sync_world`] writes them, which halves the arrays the step streams through
/// for a plain sphere.
#[inline(always)]
fn kick_drift_plain(
    inp: &BodyInputs,
    m: &mut BodiesMut,
    k: usize,
    g: usize,
    f: Vector,
    t: Vector,
    flag: &mut BodyFlag,
) {
    let i = m.body0 + k;
    let (dt, half) = (inp.dt, inp.half);
    let (cg, ck) = (*inp.geo[g].get(), *inp.kin[g].get());
    // Its inverse mass from its record, which the pass has just read: its sphere's copy of
    // the body's, the same value (both are `1 / mass` of its template), so the same bits
    // (one array fewer to stream through).
    let (inv_mass, inv_inertia) = (ck.inv_m, inp.inv_inertia[i].x);
    debug_assert_eq!(inv_mass.to_bits(), inp.inv_mass[i].to_bits());
    // The second half kick (its angular velocity is overwritten by the drift's below).
    let mut v = ck.v + f * (half * inv_mass);
    let mut l = m.l[k] + t * half;
    // The next step's first half kick and drift.
    v += f * (half * inv_mass);
    let step = v * dt;
    let x = cg.x + step;
    l += t * half;
    let w = l * inv_inertia;
    // Its displacement since the list build is bounded by the steps, not measured (see
    // [`Pipeline::displacement_bound`]). Its step is the body's (to rounding, which the
    // near lists' spare margin covers).
    flag.max_step2 = flag.max_step2.max(step.norm_squared());
    m.l[k] = l;
    // SAFETY: its own record, read above; this thread alone writes it, after every read
    // of it in the pass (see [`Pipeline::forces`]).
    unsafe {
        inp.geo[g].put(Geo { x, r: cg.r });
        inp.kin[g].put(ck.moved(v, w));
    }
    raise(flag, i, &v, &x, &l, step, inp.limit);
}

/// Where a body finds its spheres' sums: the chunks' windows from chunk `base` on, the
/// lowest chunk whose window reaches each chunk (from `base` on too), and the far shares sorted by sphere (stably: for each
/// sphere in chunk order, then in the order of evaluation); they may hold other spheres'.
struct Sums<'a> {
    shares: &'a [&'a [PairOut]],
    base: usize,
    lowest: &'a [usize],
    far: &'a [(u32, PairOut)],
}

/// Sums the spheres of each body of `m`, adds gravity and viscous damping, stores the
/// force and torque, then (as `inp.moves` says) kicks and drifts it.
fn finish_group(inp: &BodyInputs, m: &mut BodiesMut, sums: &Sums) -> BodyFlag {
    #[cfg(target_arch = "x86_64")]
    {
        if !has_avx512() && has_avx2() {
            // SAFETY: the CPU has AVX2.
            return unsafe { finish_group_avx2(inp, m, sums) };
        }
    }
    finish_group_in(inp, m, sums)
}

/// [`finish_group`] compiled for AVX2 (its loops over bodies vectorise wider; with no
/// fused multiply-add, which Rust never forms, the same operations: the same bits).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn finish_group_avx2(inp: &BodyInputs, m: &mut BodiesMut, sums: &Sums) -> BodyFlag {
    finish_group_in(inp, m, sums)
}

/// [`finish_group`]'s body, for each instruction set it is compiled for.
#[inline(always)]
fn finish_group_in(inp: &BodyInputs, m: &mut BodiesMut, sums: &Sums) -> BodyFlag {
    let mut flag = BodyFlag::default();
    let Moves {
        gravity,
        visc,
        kick,
        drift,
    } = inp.moves;
    let half = inp.half;
    let sphere0 = m.sphere0 as u32;
    let mut far = sums.far.partition_point(|&(j, _)| j < sphere0);
    // A group of plain spheres only (one sphere per body: each body is a plain sphere),
    // moved with the pass, goes eight bodies at a time on a CPU with AVX-512 (see
    // [`finish_plain8_avx512`]), four on one with AVX2 ([`finish_plain4_avx2`]), but for
    // the blocks they leave to the loop below.
    let plain = inp.lanes > 0 && kick && drift && m.px.len() == m.x.len();
    let plain8 = plain && inp.lanes == LANES && has_avx512();
    let plain4 = plain && !plain8 && has_avx2();
    let mut k = 0;
    while k < m.x.len() {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: the CPU has AVX-512F (`plain8`), and bodies `k..k + 8` are plain
            // spheres of the group, moved with the pass.
            if plain8
                && k + LANES <= m.x.len()
                && unsafe { finish_plain8_avx512(inp, m, k, sums, far, &mut flag) }
            {
                k += LANES;
                continue;
            }
            // SAFETY: the CPU has AVX2 (`plain4`), and bodies `k..k + 4` are plain spheres
            // of the group, moved with the pass.
            if plain4
                && k + 4 <= m.x.len()
                && unsafe { finish_plain4_avx2(inp, m, k, sums, far, &mut flag) }
            {
                k += 4;
                continue;
            }
        }
        let i = m.body0 + k;
        let s0 = inp.first[i] as usize;
        let single = inp.count[i] == 1;
        let mut fb = Vector::zeros();
        let mut tb = Vector::zeros();
        for sidx in s0..s0 + inp.count[i] as usize {
            // The sphere's own chunk, then the lower chunks that reach it, in chunk order.
            let c = sidx / SPHERE_CHUNK;
            let PairOut {
                force: mut fs,
                torque: mut ts,
                ..
            } = sums.shares[c - sums.base][sidx - c * SPHERE_CHUNK];
            for d in sums.lowest[c - sums.base]..c {
                if let Some(o) = sums.shares[d - sums.base].get(sidx - d * SPHERE_CHUNK) {
                    fs += o.force;
                    ts += o.torque;
                }
            }
            while far < sums.far.len() && (sums.far[far].0 as usize) <= sidx {
                if sums.far[far].0 as usize == sidx {
                    fs += sums.far[far].1.force;
                    ts += sums.far[far].1.torque;
                }
                far += 1;
            }
            fb += fs;
            if single {
                // Its arm is zero: the cross product would add zeros (the same bits, but
                // one more array to stream through).
                tb += ts;
            } else {
                tb += ts + m.pa[sidx - m.sphere0].cross(&fs);
            }
        }
        // A plain sphere moved with the pass has its velocity in its record (see
        // [`kick_drift_plain`]).
        let fused_plain = kick && drift && inp.iso[i] && inp.count[i] == 1;
        fb += gravity * inp.mass[i];
        if visc > 0.0 {
            let v = if fused_plain {
                inp.kin[s0].get().v
            } else {
                m.v[k]
            };
            fb -= v * (visc * inp.mass[i]);
            tb -= m.l[k] * visc;
        }
        if fused_plain {
            // Its force and torque go straight into its kicks; the world's are written by
            // the step that ends the run (one without a drift), so they are not stored
            // here (stores to lines not in cache).
            kick_drift_plain(inp, m, k, s0, fb, tb, &mut flag);
            k += 1;
            continue;
        }
        m.f[k] = fb;
        m.t[k] = tb;
        if kick {
            m.v[k] += fb * (half * inp.inv_mass[i]);
            m.l[k] += tb * half;
            if drift {
                // Moved below (its angular velocity is the drift's).
                k += 1;
                continue;
            }
            // Full-step angular velocity from the full-step angular momentum.
            m.w[k] = if inp.iso[i] {
                m.l[k] * inp.inv_inertia[i].x
            } else {
                m.q[k] * (m.q[k].inverse() * m.l[k]).component_mul(&inp.inv_inertia[i])
            };
        }
        k += 1;
    }
    if kick && drift {
        // The other bodies' drift, in two passes: their free rotations (each a chain of
        // dependent operations) one after another, so that the CPU runs several side by
        // side, then their spheres.
        let body0 = m.body0;
        let plain = |k: usize| inp.iso[body0 + k] && inp.count[body0 + k] == 1;
        let mut max_step: Real = 0.0;
        for k in 0..m.x.len() {
            if !plain(k) {
                max_step = max_step.max(kick_move_body(inp, m, k));
            }
        }
        flag.max_step2 = flag.max_step2.max(max_step * max_step);
        for k in 0..m.x.len() {
            if !plain(k) {
                place_spheres(inp, m, k, &mut flag);
            }
        }
    }
    flag
}

/// Whether the CPU has AVX2 (and this is an x86_64 build).
#[inline(always)]
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the CPU has AVX-512F (and this is an x86_64 build).
#[inline(always)]
fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the block of spheres `s..s + width` can be finished in lanes: it lies in one
/// chunk, has no far shares (`far` is the first far share not below `s`), and each lower
/// window that reaches the chunk holds either all of the block or none of it.
#[inline(always)]
fn block_in_lanes(s: usize, width: usize, sums: &Sums, far: usize) -> bool {
    let c = s / SPHERE_CHUNK;
    if (s + width - 1) / SPHERE_CHUNK != c
        || sums
            .far
            .get(far)
            .is_some_and(|&(j, _)| (j as usize) < s + width)
    {
        return false;
    }
    (sums.lowest[c - sums.base]..c).all(|d| {
        let (len, at) = (sums.shares[d - sums.base].len(), s - d * SPHERE_CHUNK);
        !(at < len && at + width > len)
    })
}

/// [`finish_group`] for bodies `k..k + 8` of `m`, plain spheres moved with the pass, as
/// eight lanes: their sums (own window, then the lower windows that reach them), gravity
/// and damping, and [`kick_drift_plain`]'s kicks and drift, with the same operations in
/// the same order per lane as the loop, so the same bits. Returns false, having changed
/// nothing, for a block the loop must take: one across a chunk's border, one that a lower
/// window reaches in part, or one with far shares (`far` is the first far share not
/// below the block's first sphere).
///
/// # Safety
/// The CPU must have AVX-512F, and bodies `k..k + 8` must be plain spheres of `m` (one
/// sphere each, the group's spheres `k..k + 8`), moved with the pass.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn finish_plain8_avx512(
    inp: &BodyInputs,
    m: &mut BodiesMut,
    k: usize,
    sums: &Sums,
    far: usize,
    flag: &mut BodyFlag,
) -> bool {
    use std::arch::x86_64::*;
    let s = m.sphere0 + k;
    let c = s / SPHERE_CHUNK;
    if !block_in_lanes(s, LANES, sums, far) {
        return false;
    }
    let lowest = sums.lowest[c - sums.base];
    let i = m.body0 + k;
    debug_assert!((0..LANES)
        .all(|l| inp.first[i + l] as usize == s + l && inp.count[i + l] == 1 && inp.iso[i + l]));
    // Lane l of each: the sums of sphere s + l, by component (force, torque, 0, 0).
    // SAFETY: a PairOut is eight f64s on a 64-byte boundary, and the eight are in the
    // window (checked above, or by the indexing).
    let rows = |w: &[PairOut], at: usize| -> [__m512d; 8] {
        let w = &w[at..at + LANES];
        lanes::transpose_8x8(std::array::from_fn(|l| unsafe {
            _mm512_load_pd((&w[l] as *const PairOut).cast())
        }))
    };
    let mut sum = rows(sums.shares[c - sums.base], s - c * SPHERE_CHUNK);
    for d in lowest..c {
        let (w, at) = (sums.shares[d - sums.base], s - d * SPHERE_CHUNK);
        if at < w.len() {
            let o = rows(w, at);
            for (a, b) in sum.iter_mut().zip(o).take(6) {
                *a = _mm512_add_pd(*a, b);
            }
        }
    }
    let zero = _mm512_setzero_pd();
    let splat = _mm512_set1_pd;
    // SAFETY (all loads below): bodies and spheres i..i + 8 (s..s + 8) are the group's.
    let mass = unsafe { _mm512_loadu_pd(inp.mass.as_ptr().add(i)) };
    // A Vector is three f64s: eight consecutive ones are 24 f64s, loaded as three vectors
    // and sorted into components by permutes, and stored back the same way. Gathers and
    // scatters with a stride of 3 did the same: the permutes made the spheres-20k step
    // about 4 % faster (in one process, switched every 50 steps).
    let split3 = |v: &[Vector], from: usize| -> [__m512d; 3] {
        let v = &v[from..from + LANES];
        // SAFETY: eight Vectors are 24 contiguous f64s (`repr(C)` of three each).
        unsafe { vectors_to_lanes(v.as_ptr().cast()) }
    };
    // Ask for the angular momenta, inverse inertias and masses two blocks on (the body
    // arrays stream from memory: the first load, waited on, took a seventh of the time
    // here).
    let on = (k + 2 * LANES).min(m.l.len() - 1);
    let ion = (i + 2 * LANES).min(inp.mass.len() - 1);
    for e in 0..3 {
        prefetch(&m.l[(on + 3 * e).min(m.l.len() - 1)]);
        prefetch(&inp.inv_inertia[(ion + 3 * e).min(inp.inv_inertia.len() - 1)]);
    }
    prefetch(&inp.mass[ion]);
    let l0 = split3(m.l, k);
    // Isotropic: the first principal moment stands for all three.
    let [inv_inertia, _, _] = split3(inp.inv_inertia, i);
    // SAFETY: a Kin is eight f64 slots on a 64-byte boundary, a Geo four f64s.
    let kin = lanes::transpose_8x8(std::array::from_fn(|l| unsafe {
        _mm512_load_pd(inp.kin[s + l].as_ptr().cast())
    }));
    let geo: [__m512d; 8] = lanes::transpose_8x8(std::array::from_fn(|l| unsafe {
        _mm512_castpd256_pd512(_mm256_loadu_pd(inp.geo[s + l].as_ptr().cast()))
    }));
    let g = [
        inp.moves.gravity.x,
        inp.moves.gravity.y,
        inp.moves.gravity.z,
    ];
    let visc = inp.moves.visc;
    let (half, dt) = (splat(inp.half), splat(inp.dt));
    // fb = 0 + fs + gravity m (- v (visc m)); tb = 0 + ts (- l visc).
    let mut f: [__m512d; 3] = std::array::from_fn(|e| {
        _mm512_add_pd(
            _mm512_add_pd(zero, sum[e]),
            _mm512_mul_pd(splat(g[e]), mass),
        )
    });
    let mut t: [__m512d; 3] = std::array::from_fn(|e| _mm512_add_pd(zero, sum[3 + e]));
    if visc > 0.0 {
        let vm = _mm512_mul_pd(splat(visc), mass);
        for e in 0..3 {
            f[e] = _mm512_sub_pd(f[e], _mm512_mul_pd(kin[e], vm));
            t[e] = _mm512_sub_pd(t[e], _mm512_mul_pd(l0[e], splat(visc)));
        }
    }
    // The kicks and drift of [`kick_drift_plain`].
    let hm = _mm512_mul_pd(half, kin[6]);
    let mut v: [__m512d; 3] =
        std::array::from_fn(|e| _mm512_add_pd(kin[e], _mm512_mul_pd(f[e], hm)));
    let mut l: [__m512d; 3] =
        std::array::from_fn(|e| _mm512_add_pd(l0[e], _mm512_mul_pd(t[e], half)));
    for e in 0..3 {
        v[e] = _mm512_add_pd(v[e], _mm512_mul_pd(f[e], hm));
    }
    let step: [__m512d; 3] = std::array::from_fn(|e| _mm512_mul_pd(v[e], dt));
    let x: [__m512d; 3] = std::array::from_fn(|e| _mm512_add_pd(geo[e], step[e]));
    for e in 0..3 {
        l[e] = _mm512_add_pd(l[e], _mm512_mul_pd(t[e], half));
    }
    let w: [__m512d; 3] = std::array::from_fn(|e| _mm512_mul_pd(l[e], inv_inertia));
    let d2 = _mm512_add_pd(
        _mm512_add_pd(
            _mm512_mul_pd(step[0], step[0]),
            _mm512_mul_pd(step[1], step[1]),
        ),
        _mm512_mul_pd(step[2], step[2]),
    );
    // [`raise`]'s tests: x 0 is 0 for a finite x, NaN otherwise.
    let zeros = |a: &[__m512d; 3]| {
        _mm512_add_pd(
            _mm512_add_pd(_mm512_mul_pd(a[0], zero), _mm512_mul_pd(a[1], zero)),
            _mm512_mul_pd(a[2], zero),
        )
    };
    let bad = _mm512_add_pd(_mm512_add_pd(zeros(&v), zeros(&x)), zeros(&l));
    let limit = splat(inp.limit);
    let raised = _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(bad, zero)
        | _mm512_cmp_pd_mask::<_CMP_GT_OQ>(d2, _mm512_mul_pd(limit, limit));
    // The records and angular momenta back, one row per lane.
    let geo_rows = lanes::transpose_8x8([x[0], x[1], x[2], geo[3], zero, zero, zero, zero]);
    let kin_rows = lanes::transpose_8x8([v[0], v[1], v[2], w[0], w[1], w[2], kin[6], kin[7]]);
    let lane = |a: &[__m512d; 3], l: usize| {
        let mut out = [[0.0; LANES]; 3];
        for (o, a) in out.iter_mut().zip(a) {
            // SAFETY: eight f64s into eight.
            unsafe { _mm512_storeu_pd(o.as_mut_ptr(), *a) };
        }
        Vector::new(out[0][l], out[1][l], out[2][l])
    };
    let own_l = &mut m.l[k..k + LANES];
    // SAFETY: the eight angular momenta are 24 contiguous f64s, this group's, and this
    // thread's alone.
    unsafe { lanes_to_vectors(own_l.as_mut_ptr().cast(), l) };
    for ln in 0..LANES {
        // SAFETY: its own records, read above; this thread alone writes them, after every
        // read of them in the pass (see [`Pipeline::forces`]).
        unsafe {
            _mm256_storeu_pd(
                inp.geo[s + ln].as_ptr().cast(),
                _mm512_castpd512_pd256(geo_rows[ln]),
            );
            _mm512_store_pd(inp.kin[s + ln].as_ptr().cast(), kin_rows[ln]);
        }
    }
    if raised == 0 {
        // Every lane finite: the largest step is the lanes' largest, in any order.
        flag.max_step2 = flag.max_step2.max(_mm512_reduce_max_pd(d2));
    } else {
        for ln in 0..LANES {
            let step = lane(&step, ln);
            flag.max_step2 = flag.max_step2.max(step.norm_squared());
            raise(
                flag,
                i + ln,
                &lane(&v, ln),
                &lane(&x, ln),
                &lane(&l, ln),
                step,
                inp.limit,
            );
        }
    }
    true
}

/// [`finish_plain8_avx512`] four bodies at a time on AVX2: bodies `k..k + 4` of `m`, plain
/// spheres moved with the pass, as four lanes, with the same operations in the same order
/// per lane as the loop, so the same bits. A sum, a `Kin` line and a `Geo` record are rows
/// of 256 bits (two, two and one), transposed to lanes and back. Returns false, having
/// changed nothing, for a block the loop must take (as the AVX-512 function does).
///
/// # Safety
/// The CPU must have AVX2, and bodies `k..k + 4` must be plain spheres of `m` (one sphere
/// each, the group's spheres `k..k + 4`), moved with the pass.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn finish_plain4_avx2(
    inp: &BodyInputs,
    m: &mut BodiesMut,
    k: usize,
    sums: &Sums,
    far: usize,
    flag: &mut BodyFlag,
) -> bool {
    use std::arch::x86_64::*;
    const W: usize = 4;
    let s = m.sphere0 + k;
    let c = s / SPHERE_CHUNK;
    if !block_in_lanes(s, W, sums, far) {
        return false;
    }
    let lowest = sums.lowest[c - sums.base];
    let i = m.body0 + k;
    debug_assert!((0..W)
        .all(|l| inp.first[i + l] as usize == s + l && inp.count[i + l] == 1 && inp.iso[i + l]));
    // SAFETY (all the loads and stores of this function): the four sums are in the window
    // (checked above, or by the indexing), a PairOut is eight f64s on a 64-byte boundary,
    // a Kin eight f64 slots on one, a Geo four f64s on a 32-byte one; bodies and spheres
    // i..i + 4 (s..s + 4) are the group's, and their records this thread's alone to write,
    // after every read of them in the pass (see [`Pipeline::forces`]).
    let ld = |p: *const f64| unsafe { _mm256_loadu_pd(p) };
    let t4 = |r: [__m256d; 4]| unsafe { lanes::transpose_4x4(r) };
    // Lanes of (force, torque x) and (torque y, z, 0, 0) of spheres s..s + 4 in window `w`.
    let rows = |w: &[PairOut], at: usize| -> [__m256d; 8] {
        let w = &w[at..at + W];
        let p = |l: usize| (&w[l] as *const PairOut).cast::<f64>();
        let a = t4(std::array::from_fn(|l| ld(p(l))));
        let b = t4(std::array::from_fn(|l| ld(unsafe { p(l).add(4) })));
        [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]]
    };
    let mut sum = rows(sums.shares[c - sums.base], s - c * SPHERE_CHUNK);
    for d in lowest..c {
        let (w, at) = (sums.shares[d - sums.base], s - d * SPHERE_CHUNK);
        if at < w.len() {
            let o = rows(w, at);
            for (a, b) in sum.iter_mut().zip(o).take(6) {
                *a = _mm256_add_pd(*a, b);
            }
        }
    }
    let zero = _mm256_setzero_pd();
    let splat = _mm256_set1_pd;
    let mass = ld(inp.mass[i..i + W].as_ptr());
    // The angular momenta and (isotropic: the first stands for all three) inverse inertias,
    // component by component.
    let lv = &m.l[k..k + W];
    let l0: [__m256d; 3] =
        std::array::from_fn(|e| _mm256_setr_pd(lv[0][e], lv[1][e], lv[2][e], lv[3][e]));
    let ii = &inp.inv_inertia[i..i + W];
    let inv_inertia = _mm256_setr_pd(ii[0].x, ii[1].x, ii[2].x, ii[3].x);
    let kp = |l: usize| inp.kin[s + l].as_ptr().cast::<f64>();
    let kin_a = t4(std::array::from_fn(|l| ld(kp(l))));
    let kin_b = t4(std::array::from_fn(|l| ld(unsafe { kp(l).add(4) })));
    // v x, y, z, w x | w y, z, inverse mass, material.
    let kin = [
        kin_a[0], kin_a[1], kin_a[2], kin_a[3], kin_b[0], kin_b[1], kin_b[2], kin_b[3],
    ];
    let geo = t4(std::array::from_fn(|l| {
        ld(inp.geo[s + l].as_ptr().cast::<f64>())
    }));
    let g = [
        inp.moves.gravity.x,
        inp.moves.gravity.y,
        inp.moves.gravity.z,
    ];
    let visc = inp.moves.visc;
    let (half, dt) = (splat(inp.half), splat(inp.dt));
    // fb = 0 + fs + gravity m (- v (visc m)); tb = 0 + ts (- l visc).
    let mut f: [__m256d; 3] = std::array::from_fn(|e| {
        _mm256_add_pd(
            _mm256_add_pd(zero, sum[e]),
            _mm256_mul_pd(splat(g[e]), mass),
        )
    });
    let mut t: [__m256d; 3] = std::array::from_fn(|e| _mm256_add_pd(zero, sum[3 + e]));
    if visc > 0.0 {
        let vm = _mm256_mul_pd(splat(visc), mass);
        for e in 0..3 {
            f[e] = _mm256_sub_pd(f[e], _mm256_mul_pd(kin[e], vm));
            t[e] = _mm256_sub_pd(t[e], _mm256_mul_pd(l0[e], splat(visc)));
        }
    }
    // The kicks and drift of [`kick_drift_plain`].
    let hm = _mm256_mul_pd(half, kin[6]);
    let mut v: [__m256d; 3] =
        std::array::from_fn(|e| _mm256_add_pd(kin[e], _mm256_mul_pd(f[e], hm)));
    let mut l: [__m256d; 3] =
        std::array::from_fn(|e| _mm256_add_pd(l0[e], _mm256_mul_pd(t[e], half)));
    for e in 0..3 {
        v[e] = _mm256_add_pd(v[e], _mm256_mul_pd(f[e], hm));
    }
    let step: [__m256d; 3] = std::array::from_fn(|e| _mm256_mul_pd(v[e], dt));
    let x: [__m256d; 3] = std::array::from_fn(|e| _mm256_add_pd(geo[e], step[e]));
    for e in 0..3 {
        l[e] = _mm256_add_pd(l[e], _mm256_mul_pd(t[e], half));
    }
    let w: [__m256d; 3] = std::array::from_fn(|e| _mm256_mul_pd(l[e], inv_inertia));
    let d2 = _mm256_add_pd(
        _mm256_add_pd(
            _mm256_mul_pd(step[0], step[0]),
            _mm256_mul_pd(step[1], step[1]),
        ),
        _mm256_mul_pd(step[2], step[2]),
    );
    // [`raise`]'s tests: x 0 is 0 for a finite x, NaN otherwise.
    let zeros = |a: &[__m256d; 3]| {
        _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(a[0], zero), _mm256_mul_pd(a[1], zero)),
            _mm256_mul_pd(a[2], zero),
        )
    };
    let bad = _mm256_add_pd(_mm256_add_pd(zeros(&v), zeros(&x)), zeros(&l));
    let limit = splat(inp.limit);
    let raised = _mm256_movemask_pd(_mm256_or_pd(
        _mm256_cmp_pd::<_CMP_NEQ_UQ>(bad, zero),
        _mm256_cmp_pd::<_CMP_GT_OQ>(d2, _mm256_mul_pd(limit, limit)),
    ));
    // The records and angular momenta back, one row per lane.
    let geo_rows = t4([x[0], x[1], x[2], geo[3]]);
    let kin_a = t4([v[0], v[1], v[2], w[0]]);
    let kin_b = t4([w[1], w[2], kin[6], kin[7]]);
    let to_array = |a: __m256d| {
        let mut out = [0.0; W];
        // SAFETY: four f64s into four.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), a) };
        out
    };
    let lanes3 = |a: &[__m256d; 3]| a.map(to_array);
    let (l_lanes, d2_lanes) = (lanes3(&l), to_array(d2));
    for ln in 0..W {
        m.l[k + ln] = Vector::new(l_lanes[0][ln], l_lanes[1][ln], l_lanes[2][ln]);
        unsafe {
            _mm256_store_pd(inp.geo[s + ln].as_ptr().cast(), geo_rows[ln]);
            _mm256_store_pd(inp.kin[s + ln].as_ptr().cast(), kin_a[ln]);
            _mm256_store_pd(inp.kin[s + ln].as_ptr().cast::<f64>().add(4), kin_b[ln]);
        }
    }
    if raised == 0 {
        // Every lane finite: the largest step is the lanes' largest, in any order.
        flag.max_step2 = d2_lanes.iter().fold(flag.max_step2, |a, &b| a.max(b));
    } else {
        let (v_lanes, x_lanes, s_lanes) = (lanes3(&v), lanes3(&x), lanes3(&step));
        let at = |a: &[[Real; W]; 3], ln: usize| Vector::new(a[0][ln], a[1][ln], a[2][ln]);
        for ln in 0..W {
            let step = at(&s_lanes, ln);
            flag.max_step2 = flag.max_step2.max(step.norm_squared());
            raise(
                flag,
                i + ln,
                &at(&v_lanes, ln),
                &at(&x_lanes, ln),
                &at(&l_lanes, ln),
                step,
                inp.limit,
            );
        }
    }
    true
}

/// Eight consecutive three-component vectors at `p` (24 f64s), by component: lane `l` of
/// `out[e]` is component `e` of vector `l`.
///
/// # Safety
/// The CPU must have AVX-512F, and `p` must point to 24 readable f64s.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn vectors_to_lanes(p: *const f64) -> [std::arch::x86_64::__m512d; 3] {
    use std::arch::x86_64::*;
    // m0 = x0 y0 z0 x1 y1 z1 x2 y2, m1 = z2 x3 y3 z3 x4 y4 z4 x5, m2 = y5 z5 x6 y6 z6 x7 y7 z7.
    // SAFETY: the caller's contract.
    let (m0, m1, m2) = unsafe {
        (
            _mm512_loadu_pd(p),
            _mm512_loadu_pd(p.add(8)),
            _mm512_loadu_pd(p.add(16)),
        )
    };
    // The first pick fills lanes 0-4 or 0-5 from m0 and m1, the second the rest from m2.
    let x = pick(
        pick(m0, [0, 3, 6, 9, 12, 15, 0, 0], m1),
        [0, 1, 2, 3, 4, 5, 10, 13],
        m2,
    );
    let y = pick(
        pick(m0, [1, 4, 7, 10, 13, 0, 0, 0], m1),
        [0, 1, 2, 3, 4, 8, 11, 14],
        m2,
    );
    let z = pick(
        pick(m0, [2, 5, 8, 11, 14, 0, 0, 0], m1),
        [0, 1, 2, 3, 4, 9, 12, 15],
        m2,
    );
    [x, y, z]
}

/// The inverse of [`vectors_to_lanes`]: stores lanes `v[0]`, `v[1]`, `v[2]` (components x,
/// y, z of eight vectors) at `p` as eight consecutive three-component vectors.
///
/// # Safety
/// The CPU must have AVX-512F, and `p` must point to 24 writable f64s.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
unsafe fn lanes_to_vectors(p: *mut f64, v: [std::arch::x86_64::__m512d; 3]) {
    use std::arch::x86_64::*;
    let [x, y, z] = v;
    // x and y first (index 8 + l is y_l), then z (8 + l is z_l) into the slots left.
    let m0 = pick(
        pick(x, [0, 8, 0, 1, 9, 0, 2, 10], y),
        [0, 1, 8, 3, 4, 9, 6, 7],
        z,
    );
    let m1 = pick(
        pick(x, [0, 3, 11, 0, 4, 12, 0, 5], y),
        [10, 1, 2, 11, 4, 5, 12, 7],
        z,
    );
    let m2 = pick(
        pick(x, [13, 0, 6, 14, 0, 7, 15, 0], y),
        [0, 13, 2, 3, 14, 5, 6, 15],
        z,
    );
    // SAFETY: the caller's contract.
    unsafe {
        _mm512_storeu_pd(p, m0);
        _mm512_storeu_pd(p.add(8), m1);
        _mm512_storeu_pd(p.add(16), m2);
    }
}

/// Lane `l` of the result is lane `idx[l]` of `a` (for 0-7) or lane `idx[l] - 8` of `b`
/// (for 8-15).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn pick(
    a: std::arch::x86_64::__m512d,
    idx: [i64; 8],
    b: std::arch::x86_64::__m512d,
) -> std::arch::x86_64::__m512d {
    use std::arch::x86_64::*;
    let [i0, i1, i2, i3, i4, i5, i6, i7] = idx;
    _mm512_permutex2var_pd(a, _mm512_setr_epi64(i0, i1, i2, i3, i4, i5, i6, i7), b)
}

/// The blow-up flags of a drift, merged over its runs of bodies in body order.
#[derive(Clone, Copy, Debug, Default)]
struct DriftFlags {
    non_finite: Option<(u32, &'static str)>,
    too_far: Option<(u32, Real)>,
    max_disp2: Real,
    max_step2: Real,
}

impl DriftFlags {
    /// The flags of runs in body order: the first body raising each, the largest
    /// displacement.
    fn merge<'a>(flags: impl Iterator<Item = &'a BodyFlag>) -> DriftFlags {
        let mut out = DriftFlags::default();
        for f in flags {
            out.non_finite = out.non_finite.or(f.non_finite);
            out.too_far = out.too_far.or(f.too_far);
            out.max_disp2 = out.max_disp2.max(f.max_disp2);
            out.max_step2 = out.max_step2.max(f.max_step2);
        }
        out
    }

    /// The error the flags raise for the step that starts at the world's current step
    /// (a non-finite value before a step too long).
    fn check(&self, world: &World, dt: Real) -> Result<(), BlowUp> {
        if let Some((body, quantity)) = self.non_finite {
            return Err(BlowUp::NonFinite {
                step: world.step + 1,
                time: world.time + dt,
                body,
                quantity,
            });
        }
        if let Some((body, distance)) = self.too_far {
            return Err(BlowUp::StepDisplacement {
                step: world.step + 1,
                time: world.time + dt,
                body,
                distance,
                limit: world.params.max_step_displacement * world.min_radius(),
                fraction: world.params.max_step_displacement,
            });
        }
        Ok(())
    }
}

/// Per chunk, the lowest chunk whose pairs reach into it (itself when none below does),
/// from each chunk's `top` (one past the highest sphere its pairs reach).
fn lowest_reaching(top: &[u32], n_chunks: usize) -> Vec<usize> {
    let mut lowest: Vec<usize> = (0..n_chunks).collect();
    for (d, &t) in top.iter().enumerate().take(n_chunks) {
        let last = (t as usize).div_ceil(SPHERE_CHUNK).min(n_chunks);
        for low in lowest.iter_mut().take(last).skip(d + 1) {
            *low = (*low).min(d);
        }
    }
    lowest
}

/// What the contact pass reads.
struct ContactInputs<'a> {
    geo: &'a [Record<Geo>],
    kin: &'a [Record<Kin>],
    start: &'a [u32],
    pj: &'a [u32],
    /// Test the whole list and take the near lists anew with this margin [m], or (None)
    /// test the near lists.
    renew: Option<Real>,
    top: &'a [u32],
    mask: &'a [u64],
    walls: &'a [Wall],
    mats: &'a MaterialSet,
    n: usize,
    /// Spheres per block of the far lists.
    far_width: usize,
    nw: usize,
    dt: Real,
    want_energy: bool,
    /// Forces on the spheres from beyond the pair law (the bonds of flexible particles),
    /// by sphere, seeded into each sphere's sum before its pairs' shares.
    bonds: Option<&'a [Vector]>,
}

/// What the sweep on one thread takes: every chunk's buffers and pieces of the pairs' and
/// walls' history, and every group of bodies.
struct SweepWork<'s, 'b> {
    shares: &'s mut [Vec<PairOut>],
    far: &'s mut [FarShares],
    touching: &'s mut Vec<Touch>,
    hist: Vec<&'s mut [Vector]>,
    flags: Vec<&'s mut [bool]>,
    wh: Vec<&'s mut [Vector]>,
    near: Vec<&'s mut NearChunk>,
    groups: Vec<BodiesMut<'b>>,
}

/// Per chunk, the lowest chunk reaching it; per group, the chunk of its first sphere.
struct SweepPlan<'a> {
    lowest: &'a [usize],
    group_first: &'a [usize],
}

/// The sweep on one thread (see [`Pipeline::forces`]): each chunk's contacts in order, then
/// the group of bodies ending in it (every chunk giving its spheres shares is done). Returns
/// the chunks' stats and the groups' flags.
fn sweep(
    cx: &ContactInputs,
    inp: &BodyInputs,
    plan: &SweepPlan,
    work: SweepWork,
) -> (Vec<ChunkStats>, Vec<(usize, BodyFlag)>) {
    let SweepWork {
        shares,
        far,
        touching,
        hist,
        flags,
        wh,
        near,
        groups,
    } = work;
    let n_chunks = shares.len();
    // Where a group gathers its far shares.
    let mut scratch = FarScratch::default();
    // Per chunk, the lowest chunk whose window reaches it.
    let mut reached: Vec<usize> = (0..n_chunks).collect();
    // Windows no group still needs, recycled for the next chunks while they are in cache
    // (a window is zeroed and filled anew for each chunk): `spare` holds their buffers,
    // `free` their slots, which take the cold buffers in exchange, emptied (a group that
    // looks into a chunk whose window does not reach it must find it short).
    let (mut spare, mut free): (Vec<Vec<PairOut>>, Vec<usize>) = (Vec::new(), Vec::new());
    // Chunks whose windows are still in use, with the last group they reach.
    let mut in_use: std::collections::VecDeque<(usize, usize)> = Default::default();
    let mut stats = Vec::with_capacity(n_chunks);
    let mut done = Vec::with_capacity(n_chunks);
    let pieces = hist.into_iter().zip(flags).zip(wh).zip(near).zip(groups);
    for (c, ((((h, fl), w), nr), mut g)) in pieces.enumerate() {
        if let (Some(hot), Some(slot)) = (spare.pop(), free.pop()) {
            let mut cold = std::mem::replace(&mut shares[c], hot);
            cold.clear();
            shares[slot] = cold;
        }
        let st = contact_chunk(cx, c, &mut shares[c], &mut far[c], touching, w, h, fl, nr);
        stats.push(st);
        // The last chunk the window reaches, and the last group with a sphere there.
        let reach = (c * SPHERE_CHUNK + shares[c].len()).saturating_sub(1) / SPHERE_CHUNK;
        let mut last = c;
        while last + 1 < plan.group_first.len() && plan.group_first[last + 1] <= reach {
            last += 1;
        }
        in_use.push_back((c, last));
        for r in reached
            .iter_mut()
            .take((reach + 1).min(n_chunks))
            .skip(c + 1)
        {
            *r = (*r).min(c);
        }
        if !g.x.is_empty() {
            let mine = scratch.gather(far.iter().take(c + 1), cx.far_width, &g);
            // The windows from the lowest one reaching the group's spheres.
            let lo = (plan.group_first[c].min(c)..=c)
                .map(|e| reached[e])
                .min()
                .unwrap_or(c);
            let views: Vec<&[PairOut]> = shares[lo..=c].iter().map(Vec::as_slice).collect();
            let sums = Sums {
                shares: &views,
                base: lo,
                lowest: &reached[lo..],
                far: mine,
            };
            done.push((c, finish_group(inp, &mut g, &sums)));
        }
        // The windows whose last group is done.
        while let Some(&(d, last)) = in_use.front() {
            if last > c {
                break;
            }
            in_use.pop_front();
            spare.push(std::mem::take(&mut shares[d]));
            free.push(d);
        }
    }
    // The recycled buffers back into free slots, for the next step.
    for (buf, slot) in spare.into_iter().zip(free) {
        shares[slot] = buf;
        shares[slot].clear();
    }
    (stats, done)
}

/// A chunk of the in-order pass, as it waits to be taken: its buffers and its pieces of the
/// pairs' and walls' history.
struct ChunkWork<'s> {
    shares: Vec<PairOut>,
    far: FarShares,
    hist: &'s mut [Vector],
    flags: &'s mut [bool],
    wh: &'s mut [Vector],
    near: &'s mut NearChunk,
}

/// A chunk of the in-order pass done: its sums, read by the groups it reaches, and stats.
struct ChunkDone {
    /// Taken (left empty) for another chunk once every group reading it is done.
    shares: RwLock<Vec<PairOut>>,
    far: FarShares,
    stats: ChunkStats,
}

/// What the threads of the in-order pass share (see [`work_in_order`]).
struct InOrder<'s, 'b> {
    /// Per part of the pass, the chunks it has still to take, `front..back` (see
    /// [`ChunkRange`]).
    ranges: Vec<AtomicU64>,
    /// How many parts have started, and how many have ended.
    started: AtomicUsize,
    ended: AtomicUsize,
    chunks: Vec<Mutex<Option<ChunkWork<'s>>>>,
    done: Vec<OnceLock<ChunkDone>>,
    groups: Vec<Mutex<Option<BodiesMut<'b>>>>,
    /// Per group, the lowest chunk giving its spheres shares (it needs that chunk and all
    /// above it up to its own), and how many of those chunks are not done yet.
    need: Vec<usize>,
    waiting: Vec<AtomicUsize>,
    /// Per chunk, the highest group that needs it, and how many groups needing it are
    /// not done yet.
    last_reader: Vec<usize>,
    readers: Vec<AtomicUsize>,
}

impl<'s, 'b> InOrder<'s, 'b> {
    /// The pass over the chunks' buffers `bufs`, their pieces and the groups of bodies
    /// (one per chunk), in as many parts as `ranges` (each part's chunks to start with:
    /// see [`PassTimes::cut`]).
    fn new<'a>(
        plan: &SweepPlan,
        ranges: Vec<AtomicU64>,
        bufs: impl Iterator<Item = (&'a mut Vec<PairOut>, &'a mut FarShares)>,
        pieces: impl Iterator<Item = ((&'s mut [Vector], &'s mut [bool]), &'s mut [Vector])>,
        near: impl Iterator<Item = &'s mut NearChunk>,
        groups: Vec<BodiesMut<'b>>,
    ) -> InOrder<'s, 'b> {
        let chunks: Vec<Mutex<Option<ChunkWork>>> = bufs
            .zip(pieces)
            .zip(near)
            .map(|(((shares, far), ((hist, flags), wh)), near)| {
                Mutex::new(Some(ChunkWork {
                    shares: std::mem::take(shares),
                    far: std::mem::take(far),
                    hist,
                    flags,
                    wh,
                    near,
                }))
            })
            .collect();
        let n = chunks.len();
        let need: Vec<usize> = (0..n)
            .map(|g| {
                (plan.group_first[g].min(g)..=g)
                    .map(|c| plan.lowest[c])
                    .min()
                    .unwrap_or(g)
            })
            .collect();
        let mut last_reader: Vec<usize> = (0..n).collect();
        let mut readers = vec![0; n];
        for (g, &lo) in need.iter().enumerate() {
            for d in lo..=g {
                last_reader[d] = last_reader[d].max(g);
                readers[d] += 1;
            }
        }
        InOrder {
            ranges,
            started: AtomicUsize::new(0),
            ended: AtomicUsize::new(0),
            done: (0..n).map(|_| OnceLock::new()).collect(),
            groups: groups.into_iter().map(|g| Mutex::new(Some(g))).collect(),
            waiting: need
                .iter()
                .enumerate()
                .map(|(g, &lo)| AtomicUsize::new(g + 1 - lo))
                .collect(),
            need,
            last_reader,
            readers: readers.into_iter().map(AtomicUsize::new).collect(),
            chunks,
        }
    }
}

impl InOrder<'_, '_> {
    /// Longest a part done with its chunks waits for the others [s].
    const WAIT: f64 = 200e-6;

    /// Spins, for at most [`InOrder::WAIT`], until the parts that have started have ended,
    /// this one included (a part not started yet may be waiting for this thread). A thread
    /// that waits for the others in the pool's idle loop instead soon sleeps, and is woken
    /// for the next pass only some tens of microseconds after it starts.
    fn wait_for_others(&self) {
        let ended = self.ended.fetch_add(1, Ordering::AcqRel) + 1;
        if ended >= self.started.load(Ordering::Acquire) {
            return;
        }
        let t = Instant::now();
        loop {
            for _ in 0..64 {
                std::hint::spin_loop();
            }
            if self.ended.load(Ordering::Acquire) >= self.started.load(Ordering::Acquire)
                || t.elapsed().as_secs_f64() > InOrder::WAIT
            {
                return;
            }
        }
    }
}

/// A part's range of chunks still to take, `front..back`, packed in one atomic word (front
/// in the low half) so that its owner taking the front and a thief taking the upper half
/// cannot both take a chunk.
struct ChunkRange;

impl ChunkRange {
    /// Chunks `0..n` cut into `parts` ranges of equal length (to one).
    fn cut(n: usize, parts: usize) -> Vec<AtomicU64> {
        (0..parts)
            .map(|t| AtomicU64::new(ChunkRange::pack(t * n / parts, (t + 1) * n / parts)))
            .collect()
    }

    fn pack(front: usize, back: usize) -> u64 {
        front as u64 | (back as u64) << 32
    }

    fn unpack(r: u64) -> (usize, usize) {
        ((r & 0xffff_ffff) as usize, (r >> 32) as usize)
    }

    /// The next chunk for part `part` of `ranges`: the front of its range, or, with its
    /// range done, the first of the upper half of the largest range left, whose rest
    /// becomes its range (to take in order, and to be taken over in turn); None when all
    /// are taken.
    fn next(ranges: &[AtomicU64], part: usize) -> Option<usize> {
        let mine = &ranges[part];
        if let Some(c) = ChunkRange::take_front(mine) {
            return Some(c);
        }
        let (from, to) = ChunkRange::steal(ranges)?;
        // No other part changes an empty range.
        mine.store(ChunkRange::pack(from + 1, to), Ordering::Relaxed);
        Some(from)
    }

    /// The front chunk of `range`, taken.
    fn take_front(range: &AtomicU64) -> Option<usize> {
        let mut r = range.load(Ordering::Relaxed);
        loop {
            let (f, b) = ChunkRange::unpack(r);
            if f >= b {
                return None;
            }
            match range.compare_exchange_weak(
                r,
                ChunkRange::pack(f + 1, b),
                Ordering::Relaxed,
                Ordering::Relaxed,
            ) {
                Ok(_) => return Some(f),
                Err(now) => r = now,
            }
        }
    }

    /// The upper half of the largest range left of `ranges` (the upper one of two equal),
    /// taken: `mid..back`.
    fn steal(ranges: &[AtomicU64]) -> Option<(usize, usize)> {
        loop {
            let (mut best, mut left) = (None, 0);
            for (t, range) in ranges.iter().enumerate() {
                let r = range.load(Ordering::Relaxed);
                let (f, b) = ChunkRange::unpack(r);
                if b > f && b - f >= left {
                    (best, left) = (Some((t, r)), b - f);
                }
            }
            let (t, r) = best?;
            let (f, b) = ChunkRange::unpack(r);
            let mid = f + (b - f) / 2;
            if ranges[t]
                .compare_exchange(
                    r,
                    ChunkRange::pack(f, mid),
                    Ordering::Relaxed,
                    Ordering::Relaxed,
                )
                .is_ok()
            {
                return Some((mid, b));
            }
        }
    }
}

/// What a thread of the in-order pass leaves.
struct InOrderDone {
    /// The flags of the groups it finished.
    flags: Vec<(usize, BodyFlag)>,
    /// The buffers it holds.
    held: Vec<Vec<PairOut>>,
    /// Seconds it took over the contacts of a chunk, and over the finish of a group, by
    /// the chunk (of the group).
    times: Vec<(usize, f64)>,
    /// Seconds from the start of the pass to its own start.
    lag: f64,
    /// Seconds from the start of the pass to when it found no chunk left to take.
    end: f64,
}

/// What the in-order pass took per chunk, and how late each of its threads started, as
/// running means over passes: the next pass cuts its chunks into ranges that these say
/// end together (see [`PassTimes::cut`]). The chunks of a settled bed are not equal work:
/// on spheres-20k the lower half of the chunks (the denser, loaded part of the bed, and
/// the floor's contacts) took longer than the upper half, and the thread that started
/// last (woken from sleep) started some tens of microseconds late. With an equal cut the
/// thread done first waited on the other for about a chunk's time each step (a tenth of
/// the pass); taking over ranges does not help when the other's last chunk is already
/// taken. The cut decides only which thread does what: the results are the same bits.
///
/// A group's finish counts in its own chunk's time, but the thread that completes the
/// last chunk the group needs does it: the groups just above a cut need the chunks just
/// below it, which the lower thread takes last, so it finishes them at the end of its
/// range, where the other cannot take them over. On z-1000, where finishing the clumps is
/// most of the pass, the upper thread waited some 60 us of a 230 us step for that work.
/// So each thread's cut also follows how late it ended against the others (`bias`), until
/// the threads end together.
#[derive(Default)]
struct PassTimes {
    /// Per chunk, seconds: its contacts and the finish of its group [s].
    chunk: Vec<f64>,
    /// Per thread, seconds from the start of the pass to its own [s].
    lag: Vec<f64>,
    /// Per thread, seconds its share of the pass is cut short by: the sum over passes of
    /// a quarter of how much later than the threads' mean it ended (each pass's at most a
    /// mean chunk's time; the sum at most four, either way) [s].
    bias: Vec<f64>,
}

impl PassTimes {
    /// Weight of the last pass in the running means: a few passes follow a change (a
    /// thread held up by a busy host, a rebuilt list).
    const LAST: f64 = 0.25;

    /// Chunks `0..n` cut into `parts` ranges that end together by the running means
    /// (each range takes the chunks whose midpoint falls before its share of the time); an
    /// equal cut ([`ChunkRange::cut`]) before there are means for these chunks and parts.
    fn cut(&self, n: usize, parts: usize) -> Vec<AtomicU64> {
        if parts < 2 || self.chunk.len() != n || self.lag.len() != parts {
            return ChunkRange::cut(n, parts);
        }
        let total = self.chunk.iter().sum::<f64>() + self.lag.iter().sum::<f64>();
        let each = total / parts as f64;
        let (mut front, mut c, mut done, mut goal) = (0, 0, 0.0, 0.0);
        let mut ranges = Vec::with_capacity(parts);
        for (t, lag) in self.lag.iter().enumerate() {
            goal += each - lag - self.bias.get(t).copied().unwrap_or(0.0);
            if t + 1 == parts {
                c = n;
            }
            while c < n && done + 0.5 * self.chunk[c] <= goal {
                done += self.chunk[c];
                c += 1;
            }
            ranges.push(AtomicU64::new(ChunkRange::pack(front, c)));
            front = c;
        }
        ranges
    }

    /// Adds what the threads `out` of a pass over `n` chunks took to the running means
    /// (which start anew for another number of chunks or threads). A time the host made
    /// long (a virtual CPU taken away for milliseconds, or a part left to run after
    /// another on the same thread) would skew the next cuts for several passes: a chunk's
    /// time counts for at most four times its mean (or the mean chunk's time, if more),
    /// and a late start for at most the mean chunk's time (beyond that, the others take
    /// over the late part's range anyway).
    fn learn(&mut self, n: usize, out: &[InOrderDone]) {
        let mut took = vec![0.0; n];
        for done in out {
            for &(c, secs) in &done.times {
                if let Some(sum) = took.get_mut(c) {
                    *sum += secs;
                }
            }
        }
        let fresh = self.chunk.len() != n || self.lag.len() != out.len();
        if fresh {
            self.chunk = took.clone();
            self.lag = vec![0.0; out.len()];
            self.bias = vec![0.0; out.len()];
        }
        let w = if fresh { 1.0 } else { PassTimes::LAST };
        let per_chunk = self.chunk.iter().sum::<f64>() / n.max(1) as f64;
        for (mean, secs) in self.chunk.iter_mut().zip(took) {
            *mean += w * (secs.min((4.0 * *mean).max(per_chunk)) - *mean);
        }
        for (mean, done) in self.lag.iter_mut().zip(out) {
            *mean += w * (done.lag.min(per_chunk) - *mean);
        }
        // How much later than the mean each ended, as far as a mean chunk's time (a thread
        // held up by the host moves the cut no more than that in a pass).
        let mean_end = out.iter().map(|d| d.end).sum::<f64>() / out.len().max(1) as f64;
        for (bias, done) in self.bias.iter_mut().zip(out) {
            let late = (done.end - mean_end).clamp(-per_chunk, per_chunk);
            *bias = (*bias + PassTimes::LAST * late).clamp(-4.0 * per_chunk, 4.0 * per_chunk);
        }
    }
}

/// Part `part` of the in-order pass, on one thread (see [`Pipeline::forces`]): it takes
/// the next chunk of its range (or, with its range done, of the upper half of the largest
/// range left, which becomes its range) and does its contacts, then finishes each group
/// for which that chunk was the last one needed, while the chunk's sums are in cache. The
/// shares of a group's spheres are summed in the same order whichever thread finishes it.
/// The window of a chunk that no group reads any more serves this thread's next chunk,
/// still in cache (its cold buffer is set aside). Done, it waits for the parts still at
/// work ([`InOrder::wait_for_others`]), and returns the flags of the groups it finished,
/// the buffers it holds, and its times (how late it started after `pass_start`, and what
/// each chunk and group took) for the next cut.
fn work_in_order(
    cx: &ContactInputs,
    inp: &BodyInputs,
    plan: &SweepPlan,
    st: &InOrder,
    part: usize,
    touching: &mut Vec<Touch>,
    pass_start: Instant,
) -> InOrderDone {
    let lag = pass_start.elapsed().as_secs_f64();
    st.started.fetch_add(1, Ordering::AcqRel);
    let mut times = Vec::new();
    let mut scratch = FarScratch::default();
    let mut flags = Vec::new();
    let (mut hot, mut cold): (Vec<Vec<PairOut>>, Vec<Vec<PairOut>>) = (Vec::new(), Vec::new());
    while let Some(c) = ChunkRange::next(&st.ranges, part) {
        let Some(slot) = st.chunks.get(c) else {
            break;
        };
        let t_chunk = Instant::now();
        let work = slot.lock().ok().and_then(|mut w| w.take());
        let Some(ChunkWork {
            mut shares,
            mut far,
            hist,
            flags: touched,
            wh,
            near,
        }) = work
        else {
            continue;
        };
        if let Some(buf) = hot.pop() {
            cold.push(std::mem::replace(&mut shares, buf));
        }
        let stats = contact_chunk(
            cx,
            c,
            &mut shares,
            &mut far,
            touching,
            wh,
            hist,
            touched,
            near,
        );
        times.push((c, t_chunk.elapsed().as_secs_f64()));
        let shares = RwLock::new(shares);
        let _ = st.done[c].set(ChunkDone { shares, far, stats });
        for g in c..=st.last_reader[c] {
            // The thread that counts down a group's last chunk finishes it (the count
            // orders every chunk's sums before its reads).
            if st.need[g] > c || st.waiting[g].fetch_sub(1, Ordering::AcqRel) != 1 {
                continue;
            }
            let lo = st.need[g];
            let done: Vec<&ChunkDone> = st.done[lo..=g]
                .iter()
                .map(|d| d.get().expect("a counted-down chunk is done"))
                .collect();
            let t_group = Instant::now();
            let group = st.groups[g].lock().ok().and_then(|mut b| b.take());
            if let Some(mut group) = group.filter(|b| !b.x.is_empty()) {
                let held: Vec<_> = done
                    .iter()
                    .map(|d| d.shares.read().unwrap_or_else(PoisonError::into_inner))
                    .collect();
                let views: Vec<&[PairOut]> = held.iter().map(|v| v.as_slice()).collect();
                // Per chunk, the lowest chunk whose window reaches it.
                let reached: Vec<usize> = (lo..=g)
                    .map(|e| {
                        (plan.lowest[e].max(lo)..e)
                            .find(|&d| d * SPHERE_CHUNK + views[d - lo].len() > e * SPHERE_CHUNK)
                            .unwrap_or(e)
                    })
                    .collect();
                let mine = scratch.gather(done.iter().map(|d| &d.far), cx.far_width, &group);
                let sums = Sums {
                    shares: &views,
                    base: lo,
                    lowest: &reached,
                    far: mine,
                };
                flags.push((g, finish_group(inp, &mut group, &sums)));
            }
            // The windows this group was the last to read.
            for (d, chunk) in (lo..=g).zip(&done) {
                if st.readers[d].fetch_sub(1, Ordering::AcqRel) == 1 {
                    let mut shares = chunk.shares.write().unwrap_or_else(PoisonError::into_inner);
                    hot.push(std::mem::take(&mut *shares));
                }
            }
            times.push((g, t_group.elapsed().as_secs_f64()));
        }
    }
    hot.append(&mut cold);
    let end = pass_start.elapsed().as_secs_f64();
    st.wait_for_others();
    InOrderDone {
        flags,
        held: hot,
        times,
        lag,
        end,
    }
}

/// A chunk's far shares, by the block of [`ContactInputs::far_width`] spheres their sphere
/// is in: `(sphere, share)` in the order they were evaluated.
type FarShares = Vec<Vec<(u32, PairOut)>>;

/// Most blocks of a chunk's far shares: one per chunk up to this many chunks (so that a
/// group reads only the shares of its own chunks), wider blocks beyond (so that the lists
/// of all chunks grow as the chunks, not as their square).
pub const FAR_BLOCKS: usize = 64;

/// Scratch of [`FarScratch::gather`].
#[derive(Default)]
struct FarScratch {
    gathered: Vec<(u32, PairOut)>,
    at: Vec<u32>,
    sorted: Vec<(u32, PairOut)>,
}

impl FarScratch {
    /// The far shares for the spheres of group `g` from the chunks `lists` (in chunk
    /// order, in blocks of `width` spheres), sorted by sphere and, for each sphere, in chunk
    /// order and then in the order of evaluation (a counting sort over the group's spheres).
    fn gather<'s, 'l>(
        &'s mut self,
        lists: impl Iterator<Item = &'l FarShares>,
        width: usize,
        g: &BodiesMut,
    ) -> &'s [(u32, PairOut)] {
        let (a, b) = (g.sphere0, g.sphere0 + g.px.len());
        self.gathered.clear();
        self.sorted.clear();
        if a == b {
            return &self.sorted;
        }
        let ours = |&&(j, _): &&(u32, PairOut)| (a..b).contains(&(j as usize));
        for list in lists {
            for bucket in &list[a / width..=(b - 1) / width] {
                self.gathered.extend(bucket.iter().filter(ours));
            }
        }
        if self.gathered.is_empty() {
            return &self.sorted;
        }
        let at = &mut self.at;
        at.clear();
        at.resize(b - a + 1, 0);
        for &(j, _) in &self.gathered {
            at[j as usize - a + 1] += 1;
        }
        for s in 0..b - a {
            at[s + 1] += at[s];
        }
        self.sorted
            .resize(self.gathered.len(), (0, PairOut::default()));
        for &e in &self.gathered {
            let slot = &mut at[e.0 as usize - a];
            self.sorted[*slot as usize] = e;
            *slot += 1;
        }
        &self.sorted
    }
}

/// Sets `acc` to `len` zero sums with one `memset` (its widest stores), not the compiler's
/// loop of 16-byte stores. A window handed on from a chunk done earlier is mostly out of
/// the cache again by then: zeroing still takes 3-6 % of the spheres-20k step.
fn zero_sums(acc: &mut Vec<PairOut>, len: usize) {
    acc.clear();
    acc.reserve(len);
    // SAFETY: the capacity holds `len` sums, a sum is eight f64s, and all-zero bits are an
    // f64's +0.0, the value `PairOut::default()` holds.
    unsafe {
        std::ptr::write_bytes(acc.as_mut_ptr(), 0, len);
        acc.set_len(len);
    }
}

/// The squared distance of two spheres' centres and the sum of their radii.
#[inline(always)]
fn separation(gi: &Geo, gj: &Geo) -> (Real, Real) {
    ((gj.x - gi.x).norm_squared(), gi.r + gj.r)
}

/// Notes pair `q` of a chunk's piece of the list (lower sphere `k` of the chunk): when it
/// touches, as the next of `touching`; when it has just come apart (rare, so the branch is
/// predicted), it loses its flag and its history.
#[inline(always)]
fn note_pair(
    touch: bool,
    q: usize,
    k: usize,
    touching: &mut [Touch],
    n_touch: &mut usize,
    flags: &mut [bool],
    hist: &mut [Vector],
) {
    touching[*n_touch] = Touch {
        pair: q as u32,
        sphere: k as u32,
    };
    *n_touch += touch as usize;
    if touch != flags[q] {
        flags[q] = touch;
        if !touch {
            hist[q] = Vector::zeros();
        }
    }
}

/// Where a chunk's batches are summed (see [`sum_batch`]): its window `acc` of sums of
/// spheres `s0..reach`, its piece of the list's partners `pj` and of the pairs' springs
/// `hist`.
struct Window<'a> {
    acc: &'a mut [PairOut],
    pj: &'a [u32],
    s0: usize,
    reach: usize,
    hist: &'a mut [Vector],
}

/// Lane `l` of a vector of lanes.
#[inline(always)]
fn lane(v: &[[Real; LANES]; 3], l: usize) -> Vector {
    Vector::new(v[0][l], v[1][l], v[2][l])
}

/// Sums the results `res` of the batch of touching pairs `group` (in lane order) into the
/// window `to`: each pair's force and torque on its lower sphere, and its share (the
/// opposite force and the torque on the higher sphere) on its higher one when the window
/// holds it, else to `far(sphere, share)`; stores each pair's spring.
///
/// On a CPU with AVX-512 a lane's six sums are one vector (a [`PairOut`] is one 64-byte
/// line): the batch's results are transposed in registers to one row per lane, and each
/// sum takes one load, add and store instead of six; on AVX2, two of each (two 256-bit
/// rows). The adds are the same, one component each, in the same order: the same bits.
#[inline(always)]
fn sum_batch(res: &PairResult, group: &[Touch], mut to: Window, far: impl FnMut(usize, PairOut)) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F.
            let beyond = unsafe { sum_batch_avx512(res, group, &mut to) };
            return shares_beyond(res, group, to.pj, beyond, far);
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            let beyond = unsafe { sum_batch_avx2(res, group, &mut to) };
            return shares_beyond(res, group, to.pj, beyond, far);
        }
    }
    sum_batch_fields(res, group, to, far);
}

/// Hands the shares of the lanes `beyond` of the batch `group` (results `res`, partners
/// `pj`) to `far`, in lane order.
#[inline(always)]
fn shares_beyond(
    res: &PairResult,
    group: &[Touch],
    pj: &[u32],
    beyond: u32,
    mut far: impl FnMut(usize, PairOut),
) {
    if beyond != 0 {
        for (l, t) in group.iter().enumerate() {
            if beyond & (1 << l) != 0 {
                let share = PairOut::new(-lane(&res.force, l), lane(&res.torque_j, l));
                far(pj[t.pair as usize] as usize, share);
            }
        }
    }
}

/// [`sum_batch`] on AVX2, but for the shares beyond the window: returns the mask of the
/// lanes whose share is left to the caller. A sum is two 256-bit rows, `(force, torque x)`
/// and `(torque y, z, 0, 0)`; four lanes' rows come from one transpose of their results.
///
/// # Safety
/// The CPU must have AVX2. (Inlined into code compiled for AVX2, as [`contact_chunk`]'s
/// body is on such a CPU, its intrinsics are single instructions.)
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn sum_batch_avx2(res: &PairResult, group: &[Touch], to: &mut Window) -> u32 {
    use std::arch::x86_64::*;
    // SAFETY: a lane array is 8 f64s, and `at + 4 <= 8`.
    let ld = |v: &[Real; LANES], at: usize| unsafe { _mm256_loadu_pd(v.as_ptr().add(at)) };
    let sign = _mm256_set1_pd(-0.0);
    let zero = _mm256_setzero_pd();
    // SAFETY: a PairOut is eight f64s on a 64-byte boundary (`repr(C, align(64))`), and
    // `sum` is one of `acc`'s (the indexing checked it); adding the rows' zeros leaves its
    // last two zero.
    let add = |sum: &mut PairOut, rows: (__m256d, __m256d)| unsafe {
        let p = (sum as *mut PairOut).cast::<f64>();
        _mm256_store_pd(p, _mm256_add_pd(_mm256_load_pd(p), rows.0));
        _mm256_store_pd(p.add(4), _mm256_add_pd(_mm256_load_pd(p.add(4)), rows.1));
    };
    let (f, ti, tj) = (&res.force, &res.torque_i, &res.torque_j);
    let mut beyond = 0;
    for (half, quad) in group.chunks(4).enumerate() {
        let at = 4 * half;
        let f3 = [ld(&f[0], at), ld(&f[1], at), ld(&f[2], at)];
        // SAFETY: the transposes only move lanes.
        let (own_a, own_b, other_a, other_b) = unsafe {
            (
                lanes::transpose_4x4([f3[0], f3[1], f3[2], ld(&ti[0], at)]),
                lanes::transpose_4x4([ld(&ti[1], at), ld(&ti[2], at), zero, zero]),
                lanes::transpose_4x4([
                    _mm256_xor_pd(f3[0], sign),
                    _mm256_xor_pd(f3[1], sign),
                    _mm256_xor_pd(f3[2], sign),
                    ld(&tj[0], at),
                ]),
                lanes::transpose_4x4([ld(&tj[1], at), ld(&tj[2], at), zero, zero]),
            )
        };
        for (m, &Touch { pair: q, sphere: k }) in quad.iter().enumerate() {
            let (q, l) = (q as usize, at + m);
            to.hist[q] = lane(&res.h, l);
            add(&mut to.acc[k as usize], (own_a[m], own_b[m]));
            let j = to.pj[q] as usize;
            if j < to.reach {
                add(&mut to.acc[j - to.s0], (other_a[m], other_b[m]));
            } else {
                beyond |= 1 << l;
            }
        }
    }
    beyond
}

/// [`sum_batch`] component by component.
#[inline(always)]
fn sum_batch_fields(
    res: &PairResult,
    group: &[Touch],
    to: Window,
    mut far: impl FnMut(usize, PairOut),
) {
    for (l, &Touch { pair: q, sphere: k }) in group.iter().enumerate() {
        let (q, k) = (q as usize, k as usize);
        let force = lane(&res.force, l);
        to.hist[q] = lane(&res.h, l);
        let own = &mut to.acc[k];
        own.force += force;
        own.torque += lane(&res.torque_i, l);
        let j = to.pj[q] as usize;
        let share = PairOut::new(-force, lane(&res.torque_j, l));
        if j < to.reach {
            let other = &mut to.acc[j - to.s0];
            other.force += share.force;
            other.torque += share.torque;
        } else {
            far(j, share);
        }
    }
}

/// [`sum_batch`] on AVX-512, but for the shares beyond the window: returns the mask of the
/// lanes whose share is left to the caller.
///
/// # Safety
/// The CPU must have AVX-512F.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn sum_batch_avx512(res: &PairResult, group: &[Touch], to: &mut Window) -> u32 {
    use std::arch::x86_64::*;
    // SAFETY: a lane array is 8 f64s.
    let ld = |v: &[Real; LANES]| unsafe { _mm512_loadu_pd(v.as_ptr()) };
    let neg = |v: __m512d| {
        _mm512_castsi512_pd(_mm512_xor_si512(
            _mm512_castpd_si512(v),
            _mm512_set1_epi64(i64::MIN),
        ))
    };
    let zero = _mm512_setzero_pd();
    let f = [ld(&res.force[0]), ld(&res.force[1]), ld(&res.force[2])];
    let (ti, tj) = (&res.torque_i, &res.torque_j);
    // Row l: the lane's (force, torque, 0, 0), a PairOut's layout.
    let own = lanes::transpose_8x8([
        f[0],
        f[1],
        f[2],
        ld(&ti[0]),
        ld(&ti[1]),
        ld(&ti[2]),
        zero,
        zero,
    ]);
    let other = lanes::transpose_8x8([
        neg(f[0]),
        neg(f[1]),
        neg(f[2]),
        ld(&tj[0]),
        ld(&tj[1]),
        ld(&tj[2]),
        zero,
        zero,
    ]);
    // SAFETY: a PairOut is eight f64s on a 64-byte boundary (`repr(C, align(64))`), and
    // `sum` is one of `acc`'s (the indexing checked it); adding the rows' zeros leaves its
    // last two zero.
    let add = |sum: &mut PairOut, row: __m512d| unsafe {
        let p = (sum as *mut PairOut).cast::<f64>();
        _mm512_store_pd(p, _mm512_add_pd(_mm512_load_pd(p), row));
    };
    let mut beyond = 0;
    for (l, &Touch { pair: q, sphere: k }) in group.iter().enumerate() {
        let q = q as usize;
        to.hist[q] = lane(&res.h, l);
        add(&mut to.acc[k as usize], own[l]);
        let j = to.pj[q] as usize;
        if j < to.reach {
            add(&mut to.acc[j - to.s0], other[l]);
        } else {
            beyond |= 1 << l;
        }
    }
    beyond
}

/// Chunk `c` of the contact pass: selects its touching pairs, evaluates them [`LANES`] at
/// a time and sums their shares into `acc` (and `far`), then its wall contacts.
#[allow(clippy::too_many_arguments)]
fn contact_chunk(
    cx: &ContactInputs,
    c: usize,
    acc: &mut Vec<PairOut>,
    far: &mut FarShares,
    touching: &mut Vec<Touch>,
    wh: &mut [Vector],
    hist: &mut [Vector],
    flags: &mut [bool],
    near: &mut NearChunk,
) -> ChunkStats {
    #[cfg(target_arch = "x86_64")]
    {
        // A CPU with AVX-512 takes its own functions for the hot loops (called from the
        // body compiled for the baseline, as it was measured); one with AVX2 only the body
        // compiled for AVX2, into which the AVX2 loops inline.
        if !has_avx512() && has_avx2() {
            // SAFETY: the CPU has AVX2.
            return unsafe { contact_chunk_avx2(cx, c, acc, far, touching, wh, hist, flags, near) };
        }
    }
    contact_chunk_in(cx, c, acc, far, touching, wh, hist, flags, near)
}

/// [`contact_chunk`] compiled for AVX2, with the AVX2 selection, fill and sums and the
/// pair kernel inlined (no fused multiply-add, which Rust never forms: the same bits).
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn contact_chunk_avx2(
    cx: &ContactInputs,
    c: usize,
    acc: &mut Vec<PairOut>,
    far: &mut FarShares,
    touching: &mut Vec<Touch>,
    wh: &mut [Vector],
    hist: &mut [Vector],
    flags: &mut [bool],
    near: &mut NearChunk,
) -> ChunkStats {
    contact_chunk_in(cx, c, acc, far, touching, wh, hist, flags, near)
}

/// [`contact_chunk`]'s body, for each instruction set it is compiled for.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn contact_chunk_in(
    cx: &ContactInputs,
    c: usize,
    acc: &mut Vec<PairOut>,
    far: &mut FarShares,
    touching: &mut Vec<Touch>,
    wh: &mut [Vector],
    hist: &mut [Vector],
    flags: &mut [bool],
    near: &mut NearChunk,
) -> ChunkStats {
    let ContactInputs {
        geo,
        kin,
        start,
        pj,
        renew,
        top,
        mask,
        walls,
        mats,
        n,
        far_width,
        nw,
        dt,
        want_energy,
        bonds,
    } = *cx;
    let mut st = ChunkStats {
        walls: vec![WallSum::default(); nw],
        ..ChunkStats::default()
    };
    let s0 = c * SPHERE_CHUNK;
    let len = SPHERE_CHUNK.min(n - s0);
    let base = start[s0] as usize;
    let end = start[s0 + len] as usize;
    // a. Select the touching pairs (list order), without a branch on the outcome (which
    // pairs touch is unpredictable), from the near lists ([`lanes::select_near`]) or
    // (taking them anew) from the whole list. Ask early for what b. and c. will read (the
    // pass waits on memory more than on arithmetic): the springs a few pairs ahead, the
    // sphere's wall springs, and below, each partner's kinematics and, some pairs ahead,
    // its centre (its load, waited on, took a tenth of the z-1000 step).
    touching.resize(end - base, Touch::default());
    let n_touch = if let Some(margin) = renew {
        let mut n_touch = 0;
        near.pairs.clear();
        near.pairs.resize(end - base, Near::default());
        near.own.clear();
        near.own.resize(end - base, 0);
        let mut n_near = 0;
        for k in 0..len {
            let i = s0 + k;
            let gi = geo[i].get();
            let (a, b) = (start[i] as usize, start[i + 1] as usize);
            if b > a {
                prefetch(&hist[(a + 8).min(end - 1) - base]);
            }
            if nw > 0 && mask[i] != 0 {
                prefetch(&wh[k * nw]);
            }
            for p in a..b {
                let j = pj[p] as usize;
                prefetch(&kin[j]);
                prefetch(&geo[pj[(p + 16).min(end - 1)] as usize]);
                let (d2, rs) = separation(gi, geo[j].get());
                let reach = rs + margin;
                let touch = d2 < rs * rs;
                near.pairs[n_near] = Near::new((p - base) as u32, j as u32, touch);
                near.own[n_near] = k as u32;
                n_near += (d2 < reach * reach) as usize;
                note_pair(touch, p - base, k, touching, &mut n_touch, flags, hist);
            }
        }
        near.pairs.truncate(n_near);
        near.own.truncate(n_near);
        n_touch
    } else {
        lanes::select_near(lanes::NearSelection {
            geo,
            kin,
            s0,
            pairs: &mut near.pairs,
            own: &near.own,
            touching,
            flags,
            hist,
        })
    };
    // The chunk's sums: its own spheres, then the window above them that its
    // pairs reach, up to HALO, when the window is not much larger than the number
    // of shares it would take (in a packing not ordered in space the partners are
    // scattered: their shares go to the far list instead). The bound comes from
    // the list (kept with it), not from the touching pairs: tracking it in the
    // selection loop made the whole spheres-20k step a fifth slower.
    let top = top[c] as usize;
    let window = top.saturating_sub(s0 + len).min(HALO);
    let window = if window <= 4 * n_touch { window } else { 0 };
    let reach = s0 + len + window;
    zero_sums(acc, reach - s0);
    if let Some(bonds) = bonds {
        for (sum, f) in acc.iter_mut().zip(&bonds[s0..s0 + len]) {
            sum.force += f;
        }
    }
    for bucket in far.iter_mut() {
        bucket.clear();
    }
    // b. The touching pairs, LANES at a time, in list order; meanwhile, ask for the wall
    // springs that c. reads, sphere by sphere as the pairs go up the chunk (their loads,
    // waited on, took nearly a tenth of the pass).
    let mut batch = PairBatch::default();
    let mut res = PairResult::default();
    let mut walls_asked = 0;
    for group in touching[..n_touch].chunks(LANES) {
        if nw > 0 {
            let upto = (group[group.len() - 1].sphere as usize + 1).min(len);
            for k in walls_asked..upto {
                if mask[s0 + k] != 0 {
                    prefetch(&wh[k * nw]);
                }
            }
            walls_asked = walls_asked.max(upto);
        }
        // A short last group repeats its last pair in the spare lanes.
        let mut picked: [lanes::Lane; LANES] = [(0, 0, 0); LANES];
        for (l, lane) in picked.iter_mut().enumerate() {
            let Touch { pair: q, sphere: k } = group[l.min(group.len() - 1)];
            *lane = ((s0 + k as usize) as u32, pj[base + q as usize], q);
        }
        lanes::fill_evaluate(&mut batch, &picked, geo, kin, hist, mats, dt, &mut res);
        let to = Window {
            acc,
            pj: &pj[base..],
            s0,
            reach,
            hist,
        };
        sum_batch(&res, group, to, |j, share| {
            far[j / far_width].push((j as u32, share))
        });
        if want_energy {
            for &e in &res.energy[..group.len()] {
                st.energy += e;
            }
        }
        // The worst overlap of the batch, as a fraction of the smaller radius (over all
        // lanes at once; a short group's spare lanes repeat its last pair), and the first
        // pair to reach it, when it is worse than the chunk's so far. Only a batch with a
        // lane that can beat the chunk's worst `w >= 0` is divided: `delta / r > w` needs
        // `delta > w r`, and the bound's margin covers its two roundings.
        let rmin: [Real; LANES] = std::array::from_fn(|l| batch.ri[l].min(batch.rj[l]));
        let bound = |l: usize| (st.worst.0 * rmin[l]) * (1.0 - 1e-12);
        if (0..LANES).fold(false, |any, l| any | (res.delta[l] > bound(l))) {
            let q: [Real; LANES] = std::array::from_fn(|l| res.delta[l] / rmin[l]);
            let q_max = q.iter().fold(Real::NEG_INFINITY, |a, &b| a.max(b));
            if q_max > st.worst.0 {
                if let Some(l) = q.iter().position(|&x| x == q_max) {
                    st.worst = (q_max, picked[l].0, picked[l].1);
                }
            }
        }
    }
    st.touching = n_touch as u64;
    // c. Wall contacts: found sphere by sphere, evaluated LANES at a time (in the order
    // found), their forces added in that order, as one by one (the same bits).
    let mut wb = WallBatch::default();
    let mut wr = WallResult::default();
    let mut found: [WallFound; LANES] = [WallFound::default(); LANES];
    let mut n_found = 0;
    for k in 0..len {
        let i = s0 + k;
        // A wall's history is non-zero only while touching, and a sphere whose
        // mask bit is clear cannot have touched that wall since the last build:
        // its entry is already zero.
        let bits = mask[i];
        if nw == 0 || (bits == 0 && nw <= 64) {
            continue;
        }
        let (gi, ki) = (geo[i].get(), kin[i].get());
        let (xi, vi, wi, ri) = (gi.x, ki.v, ki.w, gi.r);
        let (inv_mi, mat_i) = (ki.inv_m, ki.material());
        for (w, wall) in walls.iter().enumerate() {
            if w < 64 && bits & (1 << w) == 0 {
                continue;
            }
            let hw = &mut wh[k * nw + w];
            if !wall.active {
                *hw = Vector::zeros();
                continue;
            }
            let Some(touch) = wall.touch(&xi, ri) else {
                *hw = Vector::zeros();
                continue;
            };
            let lever = touch.normal * (ri - 0.5 * touch.delta);
            let v_rel = vi + wi.cross(&lever) - wall.velocity;
            let coeffs = mats.pair(mat_i, wall.material);
            let mu = if wall.pinned {
                PINNED_FRICTION
            } else {
                coeffs.friction
            };
            let l = n_found;
            for e in 0..3 {
                wb.n[e][l] = touch.normal[e];
                wb.v[e][l] = v_rel[e];
                wb.h[e][l] = hw[e];
            }
            (wb.r_eff[l], wb.m_eff[l], wb.delta[l]) = (touch.radius, 1.0 / inv_mi, touch.delta);
            for (c, f) in wb.coeffs.iter_mut().zip(coeffs.law_factors(mu)) {
                c[l] = f;
            }
            found[l] = WallFound {
                sphere: k as u32,
                wall: w as u32,
                arm: lever,
                at: xi + lever,
            };
            n_found += 1;
            st.walls[w].contacts += 1;
            st.wall_touching += 1;
            if touch.delta > st.wall_worst.0 * ri {
                st.wall_worst = (touch.delta / ri, i as u32, w as u32);
            }
            if n_found == LANES {
                add_wall_forces(
                    &wb,
                    &mut wr,
                    &found,
                    acc,
                    wh,
                    walls,
                    &mut st,
                    dt,
                    want_energy,
                );
                n_found = 0;
            }
        }
    }
    if n_found > 0 {
        let last = &found[..n_found];
        add_wall_forces(&wb, &mut wr, last, acc, wh, walls, &mut st, dt, want_energy);
    }
    st
}

/// A wall contact of the contact pass waiting in a [`WallBatch`]: the chunk's sphere, the
/// wall, the lever from the sphere's centre to the contact point, and that point.
#[derive(Clone, Copy, Default)]
struct WallFound {
    sphere: u32,
    wall: u32,
    arm: Vector,
    at: Vector,
}

/// Evaluates the wall contacts `found` (the first lanes of `b`) and adds, in their order,
/// their forces and torques to the spheres' sums `acc` and to the walls' in `st`, their
/// energies to `st`'s, and stores their springs in `wh`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn add_wall_forces(
    b: &WallBatch,
    r: &mut WallResult,
    found: &[WallFound],
    acc: &mut [PairOut],
    wh: &mut [Vector],
    walls: &[Wall],
    st: &mut ChunkStats,
    dt: Real,
    want_energy: bool,
) {
    kernel::evaluate_walls(b, dt, r);
    let nw = walls.len();
    for (l, c) in found.iter().enumerate() {
        let (k, w) = (c.sphere as usize, c.wall as usize);
        let force = Vector::new(r.force[0][l], r.force[1][l], r.force[2][l]);
        wh[k * nw + w] = Vector::new(r.h[0][l], r.h[1][l], r.h[2][l]);
        let sum = &mut acc[k];
        sum.force += force;
        sum.torque += c.arm.cross(&force);
        st.energy += if want_energy { r.energy[l] } else { 0.0 };
        let ws = &mut st.walls[w];
        ws.force -= force;
        ws.torque -= (c.at - walls[w].origin).cross(&force);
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

/// The first body (lowest index) whose velocity, position or angular momentum is not
/// finite, as a [`BlowUp::NonFinite`] at the world's current step.
fn check_finite(world: &World) -> Result<(), BlowUp> {
    let b = &world.bodies;
    let finite = |v: &Vector| v.iter().all(|c| c.is_finite());
    for i in 0..b.len() {
        let bad = if !finite(&b.velocity[i]) {
            Some("velocity")
        } else if !finite(&b.position[i]) {
            Some("position")
        } else if !finite(&b.angular_momentum[i]) {
            Some("angular momentum")
        } else {
            None
        };
        if let Some(quantity) = bad {
            return Err(BlowUp::NonFinite {
                step: world.step + 1,
                time: world.time,
                body: i as u32,
                quantity,
            });
        }
    }
    Ok(())
}

/// `(sin x, cos x)`. Rotation angles per step are tiny, where the Taylor series to x^7 / x^8
/// is exact to below half an ulp (|x| < 1e-2: the first omitted terms are below 3e-21 of
/// the result) and several times cheaper than the library call; larger angles use it.
#[inline]
fn sin_cos(x: Real) -> (Real, Real) {
    if x.abs() < 1e-2 {
        let x2 = x * x;
        let s =
            x * (1.0 - x2 * (1.0 / 6.0) * (1.0 - x2 * (1.0 / 20.0) * (1.0 - x2 * (1.0 / 42.0))));
        let c = 1.0
            - x2 * 0.5
                * (1.0 - x2 * (1.0 / 12.0) * (1.0 - x2 * (1.0 / 30.0) * (1.0 - x2 * (1.0 / 56.0))));
        (s, c)
    } else {
        x.sin_cos()
    }
}

/// Free rotation of a rigid body over `dt`: returns the new orientation and world angular
/// velocity. `l` is the world angular momentum (unchanged by free rotation), `inertia` the
/// principal moments.
#[inline]
pub(crate) fn rotate_free(
    q: &Rotation,
    l: &Vector,
    inv_inertia: &Vector,
    dt: Real,
) -> (Rotation, Vector) {
    let lb = q.inverse() * l;
    let qq = q.quaternion();
    // (w, v) with v = (i, j, k); plain arrays, so that every index below is a constant.
    let mut r = FreeRotation {
        w: qq.w,
        v: [qq.i, qq.j, qq.k],
        lb: [lb.x, lb.y, lb.z],
        inv: [inv_inertia.x, inv_inertia.y, inv_inertia.z],
    };
    r.sub::<0>(0.5 * dt);
    r.sub::<1>(0.5 * dt);
    r.sub::<2>(dt);
    r.sub::<1>(0.5 * dt);
    r.sub::<0>(0.5 * dt);
    let [i, j, k] = r.v;
    let qn = Rotation::new_normalize(nalgebra::Quaternion::new(r.w, i, j, k));
    let wn = qn * Vector::from(r.lb).component_mul(inv_inertia);
    (qn, wn)
}

/// The state [`rotate_free`] carries through its sub-rotations: the orientation `(w, v)`
/// and the angular momentum in the body frame, with the inverse principal moments.
struct FreeRotation {
    w: Real,
    v: [Real; 3],
    lb: [Real; 3],
    inv: [Real; 3],
}

impl FreeRotation {
    /// The exact free rotation about principal axis `K` over `h`.
    #[inline(always)]
    fn sub<const K: usize>(&mut self, h: Real) {
        let (a, b) = ((K + 1) % 3, (K + 2) % 3);
        let theta = h * self.lb[K] * self.inv[K];
        let (s, c) = sin_cos(0.5 * theta);
        // q <- q * (c + s e_K), the Hamilton product written out for a unit axis.
        let (w, v) = (self.w, &mut self.v);
        let (vk, va, vb) = (v[K], v[a], v[b]);
        v[K] = c * vk + w * s;
        v[a] = c * va + vb * s;
        v[b] = c * vb - va * s;
        self.w = c * w - vk * s;
        // lb <- rot_K(-theta) lb, with sin and cos of the full angle from the half angle.
        let (st, ct) = (2.0 * s * c, c * c - s * s);
        let lb = &mut self.lb;
        let (ua, ub) = (lb[a], lb[b]);
        lb[a] = ct * ua + st * ub;
        lb[b] = -st * ua + ct * ub;
    }
}

/// Asks the cache for the line holding `x` (a hint: no effect on results).
#[inline(always)]
pub(crate) fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: SSE is part of every x86_64 target, and a prefetch never faults, whatever
        // the address.
        unsafe { _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast()) };
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The vector sums of a batch are bitwise the component ones: the same windows,
    /// springs and far shares, with lanes that share their lower sphere, their higher one,
    /// or have it beyond the window, and short batches.
    #[test]
    fn batch_sums_are_bitwise_the_fields() {
        #[cfg(target_arch = "x86_64")]
        {
            if !std::arch::is_x86_feature_detected!("avx2") {
                eprintln!("no AVX2 on this CPU: only the component sums run");
                return;
            }
            let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
            let mut r = |s: Real| rng.random_range(-s..s);
            let (s0, reach, width) = (1000, 1040, 7);
            let mut beyond = 0;
            for round in 0..500 {
                let len = 1 + round % LANES;
                let mut res = PairResult::default();
                for v in [
                    &mut res.force,
                    &mut res.torque_i,
                    &mut res.torque_j,
                    &mut res.h,
                ] {
                    for c in v.iter_mut() {
                        for x in c.iter_mut() {
                            *x = r(1.0);
                        }
                    }
                }
                res.force[1][0] = -0.0;
                let mut k = 0;
                let group: Vec<Touch> = (0..len)
                    .map(|l| {
                        k += (r(1.0) > 0.3) as u32;
                        Touch {
                            pair: (3 * l) as u32 + (r(1.0) > 0.0) as u32,
                            sphere: k,
                        }
                    })
                    .collect();
                let pj: Vec<u32> = (0..3 * LANES as u32)
                    .map(|_| (s0 as Real + 9.0 + r(1.0).abs() * 45.0) as u32)
                    .collect();
                let acc0: Vec<PairOut> = (0..reach - s0)
                    .map(|_| {
                        PairOut::new(
                            Vector::new(r(2.0), r(2.0), r(2.0)),
                            Vector::new(r(2.0), r(2.0), r(2.0)),
                        )
                    })
                    .collect();
                let (mut acc_a, mut acc_b, mut acc_c) = (acc0.clone(), acc0.clone(), acc0);
                let (mut hist_a, mut hist_b) = (
                    vec![Vector::zeros(); pj.len()],
                    vec![Vector::zeros(); pj.len()],
                );
                let (mut far_a, mut far_b) = (Vec::new(), Vec::new());
                let window = |acc, hist| Window {
                    acc,
                    pj: &pj,
                    s0,
                    reach,
                    hist,
                };
                sum_batch_fields(&res, &group, window(&mut acc_a, &mut hist_a), |j, sh| {
                    far_a.push((j / width, j, sh))
                });
                sum_batch(&res, &group, window(&mut acc_b, &mut hist_b), |j, sh| {
                    far_b.push((j / width, j, sh))
                });
                // The AVX2 sums also where the CPU has AVX-512 (which `sum_batch` takes).
                let (mut hist_c, mut far_c) = (vec![Vector::zeros(); pj.len()], Vec::new());
                // SAFETY: the CPU has AVX2.
                let lanes_beyond =
                    unsafe { sum_batch_avx2(&res, &group, &mut window(&mut acc_c, &mut hist_c)) };
                shares_beyond(&res, &group, &pj, lanes_beyond, |j, sh| {
                    far_c.push((j / width, j, sh))
                });
                beyond += far_a.len();
                let bits = |v: &Vector| v.map(|x| x.to_bits());
                for (a, b) in acc_a.iter().zip(&acc_b) {
                    assert_eq!(bits(&a.force), bits(&b.force), "round {round}");
                    assert_eq!(bits(&a.torque), bits(&b.torque), "round {round}");
                    assert_eq!(b.zero, [0.0; 2]);
                }
                for (a, b) in hist_a.iter().zip(&hist_b) {
                    assert_eq!(bits(a), bits(b), "round {round}");
                }
                for (a, c) in acc_a.iter().zip(&acc_c) {
                    assert_eq!(bits(&a.force), bits(&c.force), "AVX2, round {round}");
                    assert_eq!(bits(&a.torque), bits(&c.torque), "AVX2, round {round}");
                    assert_eq!(c.zero, [0.0; 2]);
                }
                for (a, c) in hist_a.iter().zip(&hist_c) {
                    assert_eq!(bits(a), bits(c), "AVX2, round {round}");
                }
                for far in [&far_b, &far_c] {
                    assert_eq!(far_a.len(), far.len());
                    for (a, b) in far_a.iter().zip(far) {
                        assert_eq!((a.0, a.1), (b.0, b.1));
                        assert_eq!(bits(&a.2.force), bits(&b.2.force));
                        assert_eq!(bits(&a.2.torque), bits(&b.2.torque));
                    }
                }
            }
            // Some shares went beyond the window, most into it.
            assert!(beyond > 100 && beyond < 1500, "beyond: {beyond}");
        }
    }

    /// 3,000 spheres (and, with `trios`, clumps of three among them) laid in layers of
    /// 12 x 12 sites `gap` diameters apart (ordered in space), moving along x at random up
    /// to `speed` [m/s], on a floor, with viscous damping `visc`.
    fn layered(trios: bool, gap: Real, speed: Real, visc: Real) -> World {
        let mut world = World::new(crate::dem::WorldParams {
            viscous_damping: visc,
            ..Default::default()
        });
        let grain = world
            .add_material(crate::dem::Material {
                name: "grain".to_string(),
                young: 1.0e7,
                poisson: 0.3,
                density: 1000.0,
                friction: 0.5,
                restitution: 0.5,
            })
            .expect("a valid material");
        let d = 1.0e-3;
        world.add_wall(crate::dem::Wall::new(
            "floor",
            crate::dem::WallShape::Plane {
                normal: Vector::new(0.0, 0.0, 1.0),
            },
            grain,
            Vector::zeros(),
        ));
        let shape = crate::dem::Shape::sphere(d);
        let sphere = world.add_template(crate::dem::BodyTemplate::new(&shape, 1000.0));
        let a = gap * d;
        let trio: Vec<_> = (0..3)
            .map(|k| crate::dem::SphereSpec::new(Vector::new(k as Real * d, 0.0, 0.0), 0.5 * d))
            .collect();
        let trio = crate::dem::Shape::custom("trio", trio).expect("a valid clump");
        let trio = world.add_template(crate::dem::BodyTemplate::new(&trio, 1000.0));
        // Its spheres touch: at 0.99 d, the first and last of three sites overlap them.
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let mut spheres = 0;
        'fill: for layer in 0.. {
            for site in 0..144 {
                let (col, row) = (site % 12, site / 12);
                // A trio on the first three sites of every fourth row of every third layer.
                let clump = trios && layer % 3 == 1 && row % 4 == 0;
                if clump && col > 0 && col < 3 {
                    continue;
                }
                if spheres >= 3000 {
                    break 'fill;
                }
                let x = if clump && col == 0 {
                    d
                } else {
                    col as Real * a
                };
                let at = Vector::new(x, row as Real * a, (0.5 + gap * layer as Real) * d);
                let mut state = crate::dem::BodyState::at(at);
                state.velocity = Vector::new(rng.random_range(-speed..speed), 0.0, 0.0);
                let clump = clump && col == 0;
                world.add_body(if clump { trio } else { sphere }, grain, state);
                spheres += if clump { 3 } else { 1 };
            }
        }
        world
    }

    /// Eight vectors sorted into lanes by component and back are the vectors, component
    /// by component.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn vectors_to_lanes_and_back() {
        if !has_avx512() {
            eprintln!("no AVX-512 on this CPU: nothing to test");
            return;
        }
        let v: Vec<Vector> = (0..8)
            .map(|l| Vector::new(l as Real, 10.0 + l as Real, 20.0 + l as Real))
            .collect();
        // SAFETY: the CPU has AVX-512F; `v` and `back` are eight Vectors, 24 f64s each.
        let (lanes, back) = unsafe {
            let lanes = vectors_to_lanes(v.as_ptr().cast());
            let mut back = vec![Vector::zeros(); 8];
            lanes_to_vectors(back.as_mut_ptr().cast(), lanes);
            let mut out = [[0.0; 8]; 3];
            for (o, x) in out.iter_mut().zip(lanes) {
                std::arch::x86_64::_mm512_storeu_pd(o.as_mut_ptr(), x);
            }
            (out, back)
        };
        for l in 0..8 {
            for e in 0..3 {
                assert_eq!(lanes[e][l], v[l][e], "lane {l}, component {e}");
            }
        }
        assert_eq!(back, v);
    }

    /// Plain spheres finished eight at a time ([`finish_plain8_avx512`]) step to the same
    /// bits as one at a time: in a dense bed (windows reaching the chunk above) with
    /// clumps among the spheres (groups that mix them go one at a time) and without, with
    /// and without viscous damping, in a granular gas (shares in the far lists: blocks
    /// left to the loop), on one thread and on two, by one run and by single steps; and
    /// a step too long is raised for the same body.
    #[test]
    fn plain_spheres_in_lanes_step_to_the_same_bits() {
        if !has_avx2() {
            eprintln!("no AVX2 on this CPU: only the loop runs");
            return;
        }
        let beds = [
            (true, 0.99, 0.1, 0.0),
            (false, 0.99, 0.1, 0.0),
            (false, 0.99, 0.1, 5.0),
            (false, 1.3, 3.0, 0.0),
        ];
        for (b, &(trios, gap, speed, visc)) in beds.iter().enumerate() {
            let world = layered(trios, gap, speed, visc);
            for threads in [1, 2] {
                let stepped = |lanes: usize| {
                    let mut w = world.clone();
                    let mut p = Pipeline::new(threads);
                    p.serial_below = 0;
                    p.finish_lanes = lanes;
                    p.run(&mut w, 60).expect("no blow-up");
                    for _ in 0..3 {
                        p.step(&mut w).expect("no blow-up");
                    }
                    w
                };
                // One by one, the widest lanes the CPU has, and four (AVX2) lanes.
                let (a, b2, b3) = (stepped(0), stepped(LANES), stepped(4));
                let bits = |w: &World| {
                    let v =
                        |x: &[Vector]| x.iter().map(|v| v.map(Real::to_bits)).collect::<Vec<_>>();
                    (
                        v(&w.bodies.position),
                        v(&w.bodies.velocity),
                        v(&w.bodies.angular_momentum),
                        v(&w.bodies.angular_velocity),
                        v(&w.bodies.force),
                        v(&w.bodies.torque),
                        v(&w.spheres.position),
                    )
                };
                assert!(
                    bits(&a) == bits(&b2) && bits(&a) == bits(&b3),
                    "bed {b}, {threads} threads: bits differ"
                );
                assert_eq!(a.state_hash(), b2.state_hash());
            }
        }
        // A limit on the step below the beds' steps: the first body past it is named.
        let mut world = layered(false, 1.3, 3.0, 0.0);
        world.params.max_step_displacement = 1e-4;
        let raised = |lanes: usize| {
            let mut w = world.clone();
            let mut p = Pipeline::new(2);
            p.serial_below = 0;
            p.finish_lanes = lanes;
            format!("{:?}", p.run(&mut w, 5).expect_err("a step too long"))
        };
        assert_eq!(raised(0), raised(LANES));
        assert_eq!(raised(0), raised(4));
    }

    /// The cut of the in-order pass gives each thread the chunks that its start and the
    /// running means of their times say end with the others'.
    #[test]
    fn cuts_end_together_by_the_means() {
        let ranges = |times: &PassTimes, n, parts| -> Vec<(usize, usize)> {
            times
                .cut(n, parts)
                .iter()
                .map(|r| ChunkRange::unpack(r.load(Ordering::Relaxed)))
                .collect()
        };
        // Without means (or with means for other chunks or threads): the equal cut.
        let mut times = PassTimes::default();
        assert_eq!(ranges(&times, 5, 2), [(0, 2), (2, 5)]);
        times.chunk = vec![1.0; 4];
        times.lag = vec![0.0; 2];
        assert_eq!(ranges(&times, 5, 2), [(0, 2), (2, 5)]);
        // A heavy chunk below: 2 + 1 against 1 + 1 + 1.
        times.chunk = vec![2.0, 1.0, 1.0, 1.0, 1.0];
        assert_eq!(ranges(&times, 5, 2), [(0, 2), (2, 5)]);
        times.chunk = vec![3.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        assert_eq!(ranges(&times, 6, 2), [(0, 2), (2, 6)]);
        // A thread starting late gets less: 2 late + 2 against 4.
        times.chunk = vec![1.0; 6];
        times.lag = vec![0.0, 2.0];
        assert_eq!(ranges(&times, 6, 2), [(0, 4), (4, 6)]);
        // Three threads, the middle one late by its whole share: it gets nothing.
        times.chunk = vec![1.0; 6];
        times.lag = vec![0.0, 3.0, 0.0];
        assert_eq!(ranges(&times, 6, 3), [(0, 3), (3, 3), (3, 6)]);
        // The means follow the passes: the first sets them, later ones move them a quarter.
        let mut times = PassTimes::default();
        let pass = |times: Vec<(usize, f64)>, lag| InOrderDone {
            flags: Vec::new(),
            held: Vec::new(),
            times,
            lag,
            end: 0.0,
        };
        times.learn(
            3,
            &[
                pass(vec![(0, 2.0), (1, 2.0)], 0.0),
                pass(vec![(2, 4.0), (2, 4.0)], 1.0),
            ],
        );
        assert_eq!(
            (times.chunk.clone(), times.lag.clone()),
            (vec![2.0, 2.0, 8.0], vec![0.0, 1.0])
        );
        // A chunk's time counts for at most four times its mean (10 as 8), a late start
        // for at most a mean chunk's time (6 as 4).
        times.learn(
            3,
            &[
                pass(vec![(0, 10.0)], 6.0),
                pass(vec![(1, 2.0), (2, 0.0)], 1.0),
            ],
        );
        assert_eq!(
            (times.chunk.clone(), times.lag.clone()),
            (vec![3.5, 2.0, 6.0], vec![1.0, 1.0])
        );
        times.learn(2, &[pass(vec![(0, 5.0)], 4.0), pass(vec![(1, 2.0)], 1.0)]);
        assert_eq!((times.chunk, times.lag), (vec![5.0, 2.0], vec![3.5, 1.0]));
        // A thread that ended after the others has its share cut, by a quarter of how
        // late it was per pass (a mean chunk's time at most: 2 as 1), up to four mean
        // chunks.
        let mut times = PassTimes::default();
        let ended = |times: Vec<(usize, f64)>, end| InOrderDone {
            end,
            ..pass(times, 0.0)
        };
        let late_low = |times: &mut PassTimes, late: f64| {
            let low = ended(vec![(0, 1.0), (1, 1.0), (2, 1.0)], 3.0 + late);
            times.learn(6, &[low, ended(vec![(3, 1.0), (4, 1.0), (5, 1.0)], 3.0)]);
        };
        late_low(&mut times, 4.0);
        assert_eq!(times.bias, [0.25, -0.25]);
        assert_eq!(ranges(&times, 6, 2), [(0, 3), (3, 6)]);
        for _ in 0..3 {
            late_low(&mut times, 4.0);
        }
        assert_eq!(times.bias, [1.0, -1.0]);
        assert_eq!(ranges(&times, 6, 2), [(0, 2), (2, 6)]);
        for _ in 0..40 {
            late_low(&mut times, 4.0);
        }
        assert_eq!(times.bias, [4.0, -4.0]);
        // Ending together keeps the cut where it is.
        late_low(&mut times, 0.0);
        assert_eq!(times.bias, [4.0, -4.0]);
    }

    /// Parts that take the fronts of their ranges and, done, the upper halves of the
    /// others' take every chunk exactly once, also when more parts than threads run at a
    /// time (a part may find every range taken before it starts) and when ranges are empty.
    #[test]
    fn ranges_deal_every_chunk_once() {
        for (n, parts) in [(0, 2), (1, 2), (2, 3), (97, 2), (1000, 4), (5000, 9)] {
            let ranges = ChunkRange::cut(n, parts);
            let taken: Vec<AtomicUsize> = (0..n).map(|_| AtomicUsize::new(0)).collect();
            std::thread::scope(|s| {
                for part in 0..parts {
                    let (ranges, taken) = (&ranges, &taken);
                    s.spawn(move || {
                        while let Some(c) = ChunkRange::next(ranges, part) {
                            taken[c].fetch_add(1, Ordering::Relaxed);
                            if c % 7 == 0 {
                                // A part held up now and then, so that others take over.
                                std::thread::yield_now();
                            }
                        }
                    });
                }
            });
            for (c, t) in taken.iter().enumerate() {
                assert_eq!(
                    t.load(Ordering::Relaxed),
                    1,
                    "{n} chunks, {parts} parts: chunk {c}"
                );
            }
            for r in &ranges {
                let (f, b) = ChunkRange::unpack(r.load(Ordering::Relaxed));
                assert!(f >= b, "{n} chunks, {parts} parts: a range left");
            }
        }
    }
}
