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
//! as for any symplectic scheme. Plain spheres (isotropic) need no orientation:
//! `w = L / I`.
//!
//! Parallel work is done over fixed-size chunks of spheres and bodies, and every sum is
//! taken in a fixed order (within a chunk of spheres, the pairs in list order and then the
//! walls; a sphere's sums from several chunks in chunk order): results are bitwise
//! identical for any number of threads.

use rayon::prelude::*;

use crate::math::{Real, Rotation, Vector};

use super::contact::hertz_mindlin;
use super::error::BlowUp;
use super::kernel::{self, PairBatch, PairResult, LANES};
use super::lanes::{self, Geo, Kin};
use super::neighbor::{split_by_sphere_chunks, NeighborScratch, SPHERE_CHUNK};
use super::world::{arm_of, World};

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
#[derive(Clone, Copy, Debug, Default)]
struct PairOut {
    force: Vector,
    torque: Vector,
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
}

/// Counters of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EngineStats {
    /// Steps taken by this pipeline.
    pub steps: u64,
    /// Neighbour-list builds by this pipeline.
    pub rebuilds: u64,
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
    /// Selection and evaluation of sphere pairs, then wall contacts, over spheres.
    pub contacts: std::time::Duration,
    /// Sums per body, gravity and the second half kick, over bodies.
    pub bodies: std::time::Duration,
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
    /// evaluation order.
    far: Vec<Vec<(u32, PairOut)>>,
    /// Per chunk of spheres, the touching pairs `(pair, sphere in chunk)` of the step.
    touching: Vec<Vec<(u32, u32)>>,
    /// The far shares grouped by sphere (CSR: `far_start`, `far_items`), in chunk order.
    far_start: Vec<u32>,
    far_items: Vec<PairOut>,
    geo: Vec<Geo>,
    kin: Vec<Kin>,
    /// Largest sphere displacement since the last list build, measured by the last drift
    /// (None: measure it again).
    max_displacement: Option<Real>,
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
}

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
            far_start: Vec::new(),
            far_items: Vec::new(),
            geo: Vec::new(),
            kin: Vec::new(),
            max_displacement: None,
            stats: EngineStats::default(),
            profile: false,
            serial_below: SERIAL_BELOW,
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
        pool.install(|| {
            for _ in 0..steps {
                self.step_inner(world)?;
            }
            Ok(())
        })
    }

    /// Advances the world by one step of [`World::dt`].
    pub fn step(&mut self, world: &mut World) -> Result<(), BlowUp> {
        let pool = self.pool.clone();
        pool.install(|| self.step_inner(world))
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
        let r = pool.install(|| self.forces(world, false, false));
        world.forces_current = r.is_ok();
        r
    }

    fn step_inner(&mut self, world: &mut World) -> Result<(), BlowUp> {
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
            check_finite(world)?;
            self.forces(world, false, false)?;
            world.forces_current = true;
        }
        let dt = world.dt();
        let t = tick(self.profile);
        self.kick_drift(world, dt)?;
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
        self.forces(world, true, check)?;
        self.stats.steps += 1;
        if check {
            self.check_energy(world)?;
        }
        Ok(())
    }

    /// First half kick, drift, and the spheres' new positions, in one pass over chunks of
    /// bodies (a body's spheres are contiguous, so each chunk owns a range of spheres).
    /// Returns nothing; raises the blow-up flags of the drift.
    fn kick_drift(&mut self, world: &mut World, dt: Real) -> Result<(), BlowUp> {
        let half = 0.5 * dt;
        let limit = world.params.max_step_displacement * world.min_radius();
        let split = self.min_split(world);
        let nb = world.bodies.len();
        let chunk = body_chunk(world);
        let offsets: Vec<usize> = (0..nb.div_ceil(chunk))
            .map(|c| world.bodies.first_sphere[c * chunk] as usize)
            .chain(std::iter::once(world.spheres.len()))
            .collect();
        let reference = world.contacts.reference_positions();
        let track = reference.len() == world.spheres.len();
        let s = &mut world.spheres;
        let sx = split_at(&mut s.position, &offsets);
        let sa = split_at(&mut s.arm, &offsets);
        self.kin.resize(s.radius.len(), Kin::default());
        self.geo.resize(s.radius.len(), Geo::default());
        let sk = split_at(&mut self.kin, &offsets);
        let sg = split_at(&mut self.geo, &offsets);
        let (local, radius, inv_m, material) = (&s.local, &s.radius, &s.inv_body_mass, &s.material);
        let b = &mut world.bodies;
        let (inv_mass, inv_inertia, force, torque, iso) = (
            &b.inv_mass,
            &b.inv_inertia,
            &b.force,
            &b.torque,
            &b.isotropic,
        );
        let (first, count) = (&b.first_sphere, &b.sphere_count);
        let flags: Vec<BodyFlag> = b
            .position
            .par_chunks_mut(chunk)
            .zip(b.velocity.par_chunks_mut(chunk))
            .zip(b.orientation.par_chunks_mut(chunk))
            .zip(b.angular_momentum.par_chunks_mut(chunk))
            .zip(b.angular_velocity.par_chunks_mut(chunk))
            .zip(sx.into_par_iter().zip(sa).zip(sk).zip(sg))
            .enumerate()
            .with_min_len(split)
            .map(|(c, (((((x, v), q), l), w), (((px, pa), pk), pg)))| {
                let mut flag = BodyFlag::default();
                let base = offsets[c];
                for k in 0..x.len() {
                    let i = c * chunk + k;
                    v[k] += force[i] * (half * inv_mass[i]);
                    let step = v[k] * dt;
                    x[k] += step;
                    l[k] += torque[i] * half;
                    let s0 = first[i] as usize - base;
                    let ns = count[i] as usize;
                    if iso[i] {
                        w[k] = l[k] * inv_inertia[i].x;
                    } else {
                        let (qn, wn) = rotate_free(&q[k], &l[k], &inv_inertia[i], dt);
                        q[k] = qn;
                        w[k] = wn;
                    }
                    if iso[i] && ns == 1 {
                        // A plain sphere: its arm is the (zero) local offset, set once.
                        let g = base + s0;
                        px[s0] = x[k] + pa[s0];
                        if track {
                            flag.max_disp2 =
                                flag.max_disp2.max((px[s0] - reference[g]).norm_squared());
                        }
                        pg[s0] = Geo {
                            x: px[s0],
                            r: radius[g],
                        };
                        pk[s0] = Kin::new(v[k], w[k], inv_m[g], material[g]);
                    } else {
                        // One rotation matrix per body is cheaper than a quaternion product
                        // per sphere.
                        let rot = q[k].to_rotation_matrix();
                        for t in s0..s0 + ns {
                            let g = base + t;
                            let arm = rot * local[g];
                            pa[t] = arm;
                            px[t] = x[k] + arm;
                            if track {
                                flag.max_disp2 =
                                    flag.max_disp2.max((px[t] - reference[g]).norm_squared());
                            }
                            pg[t] = Geo {
                                x: px[t],
                                r: radius[g],
                            };
                            let vs = v[k] + w[k].cross(&arm);
                            pk[t] = Kin::new(vs, w[k], inv_m[g], material[g]);
                        }
                    }
                    if flag.non_finite.is_none() {
                        // A bad velocity also spoils the position: name the cause.
                        let bad = if !v[k].iter().all(|c| c.is_finite()) {
                            Some("velocity")
                        } else if !x[k].iter().all(|c| c.is_finite()) {
                            Some("position")
                        } else if !l[k].iter().all(|c| c.is_finite()) {
                            Some("angular momentum")
                        } else {
                            None
                        };
                        if let Some(what) = bad {
                            flag.non_finite = Some((i as u32, what));
                        }
                    }
                    let d2 = step.norm_squared();
                    if d2 > limit * limit && flag.too_far.is_none() {
                        flag.too_far = Some((i as u32, d2.sqrt()));
                    }
                }
                flag
            })
            .collect();
        self.max_displacement = if track {
            Some(
                flags
                    .iter()
                    .map(|f| f.max_disp2)
                    .fold(0.0, Real::max)
                    .sqrt(),
            )
        } else {
            None
        };
        for f in &flags {
            if let Some((body, quantity)) = f.non_finite {
                return Err(BlowUp::NonFinite {
                    step: world.step + 1,
                    time: world.time + dt,
                    body,
                    quantity,
                });
            }
        }
        for f in &flags {
            if let Some((body, distance)) = f.too_far {
                return Err(BlowUp::StepDisplacement {
                    step: world.step + 1,
                    time: world.time + dt,
                    body,
                    distance,
                    limit,
                    fraction: world.params.max_step_displacement,
                });
            }
        }
        Ok(())
    }

    /// Contact forces at the current positions; with `kick`, the second half kick.
    ///
    /// One pass over chunks of spheres evaluates the listed pairs whose lower sphere is in
    /// the chunk, then the chunk's wall contacts. It selects the touching pairs first and
    /// evaluates them [`LANES`] at a time ([`kernel`]). Each chunk sums the forces and
    /// torques of its pairs densely over its own spheres and the window of higher spheres
    /// its pairs reach (at most [`HALO`]: the neighbours of a packing ordered in space; none
    /// when the window would be far larger than the chunk's contacts); a share for a sphere
    /// beyond goes to the chunk's far list. A second pass over chunks of bodies
    /// adds up each sphere's sums (own chunk, lower chunks that reach it, far shares, in
    /// that order), sums each body's spheres, adds gravity and kicks. Compared with a
    /// buffer slot per pair, read back through a reverse index, this keeps the writes of
    /// the higher sphere's share in a small, cached window.
    fn forces(&mut self, world: &mut World, kick: bool, want_energy: bool) -> Result<(), BlowUp> {
        let dt = world.dt();
        let skin = world.skin();
        // The drift measured the displacements; a force evaluation outside a step measures.
        let moved = if kick {
            self.max_displacement.take()
        } else {
            None
        };
        if world
            .contacts
            .needs_rebuild(&world.spheres, &world.walls, skin, moved)
        {
            let t = tick(self.profile);
            world
                .contacts
                .rebuild(&world.spheres, &world.walls, skin, &mut self.neighbor);
            self.stats.rebuilds += 1;
            tock(t, &mut self.stats.phases.rebuild);
        }
        let t_contacts = tick(self.profile);
        let split = self.min_split(world);
        let n = world.spheres.len();
        let n_chunks = n.div_ceil(SPHERE_CHUNK);
        self.shares.resize_with(n_chunks, Vec::new);
        self.far.resize_with(n_chunks, Vec::new);
        self.touching.resize_with(n_chunks, Vec::new);
        if !kick || self.kin.len() != n {
            let w: &World = world;
            (self.geo, self.kin) = (0..n).map(|i| records(w, i)).unzip();
        }
        let (geo, kin) = (&self.geo, &self.kin);
        let nw = world.walls.len();
        if nw == 0 {
            self.no_walls
                .resize(n.div_ceil(SPHERE_CHUNK) * SPHERE_CHUNK, Vector::zeros());
        }

        // 1. Per chunk of spheres: their pairs, then their wall contacts.
        let mats = &world.materials;
        let walls = &world.walls.walls;
        let cs = &mut world.contacts;
        let start = &cs.start;
        let pj = &cs.pair_j;
        let mask = &cs.wall_mask;
        let hist_pieces = split_by_sphere_chunks(&mut cs.history, start);
        let flag_pieces = split_by_sphere_chunks(&mut cs.touched, start);
        let whist: &mut [Vector] = if nw == 0 {
            &mut self.no_walls
        } else {
            &mut cs.wall_history
        };
        let wchunk = SPHERE_CHUNK * nw.max(1);
        let chunk_stats: Vec<ChunkStats> = self
            .shares
            .par_iter_mut()
            .zip(self.far.par_iter_mut())
            .zip(self.touching.par_iter_mut())
            .zip(whist.par_chunks_mut(wchunk))
            .zip(hist_pieces)
            .zip(flag_pieces)
            .enumerate()
            .with_min_len(split)
            .map(|(c, (((((acc, far), touching), wh), hist), flags))| {
                let mut st = ChunkStats {
                    walls: vec![WallSum::default(); nw],
                    ..ChunkStats::default()
                };
                let s0 = c * SPHERE_CHUNK;
                let len = SPHERE_CHUNK.min(n - s0);
                let base = start[s0] as usize;
                let end = start[s0 + len] as usize;
                // a. Select the touching pairs (list order), without a branch on the outcome
                // (which pairs touch is unpredictable). A pair that has just come apart loses
                // its history; that is rare, so that branch is predicted.
                touching.resize(end - base, (0, 0));
                let mut n_touch = 0;
                for k in 0..len {
                    let i = s0 + k;
                    let gi = &geo[i];
                    let (a, b) = (start[i] as usize, start[i + 1] as usize);
                    // Ask early for what b. and c. will read (the pass waits on memory more
                    // than on arithmetic): the springs a few pairs ahead, the sphere's wall
                    // springs, and below, each partner's kinematics.
                    if b > a {
                        prefetch(&hist[(a + 8).min(end - 1) - base]);
                    }
                    if nw > 0 && mask[i] != 0 {
                        prefetch(&wh[k * nw]);
                    }
                    for p in a..b {
                        let j = pj[p] as usize;
                        prefetch(&kin[j]);
                        let gj = &geo[j];
                        let d = gj.x - gi.x;
                        let rs = gi.r + gj.r;
                        let touch = d.norm_squared() < rs * rs;
                        touching[n_touch] = (p as u32, k as u32);
                        n_touch += touch as usize;
                        if touch != flags[p - base] {
                            flags[p - base] = touch;
                            if !touch {
                                hist[p - base] = Vector::zeros();
                            }
                        }
                    }
                }
                // The chunk's sums: its own spheres, then the window above them that its
                // pairs reach, up to HALO, when the window is not much larger than the number
                // of shares it would take (in a packing not ordered in space the partners are
                // scattered: their shares go to the far list instead). The bound comes from
                // the list, not from the touching pairs: tracking it in the selection loop
                // made the whole spheres-20k step a fifth slower.
                let top = pj[base..end]
                    .iter()
                    .map(|&j| j as usize + 1)
                    .max()
                    .unwrap_or(0);
                let window = top.saturating_sub(s0 + len).min(HALO);
                let window = if window <= 4 * n_touch { window } else { 0 };
                let reach = s0 + len + window;
                acc.clear();
                far.clear();
                acc.resize(reach - s0, PairOut::default());
                // b. The touching pairs, LANES at a time, in list order.
                let mut batch = PairBatch::default();
                let mut res = PairResult::default();
                for group in touching[..n_touch].chunks(LANES) {
                    // A short last group repeats its last pair in the spare lanes.
                    let picked: [lanes::Lane; LANES] = std::array::from_fn(|l| {
                        let (p, k) = group[l.min(group.len() - 1)];
                        ((s0 + k as usize) as u32, pj[p as usize], p - base as u32)
                    });
                    lanes::fill(&mut batch, &picked, geo, kin, hist, mats);
                    kernel::evaluate(&batch, dt, &mut res);
                    for (l, &(p, k)) in group.iter().enumerate() {
                        let (p, k) = (p as usize, k as usize);
                        let lane = |v: &[[Real; LANES]; 3]| Vector::new(v[0][l], v[1][l], v[2][l]);
                        let force = lane(&res.force);
                        hist[p - base] = lane(&res.h);
                        let own = &mut acc[k];
                        own.force += force;
                        own.torque += lane(&res.torque_i);
                        let j = pj[p] as usize;
                        let share = PairOut {
                            force: -force,
                            torque: lane(&res.torque_j),
                        };
                        if j < reach {
                            let other = &mut acc[j - s0];
                            other.force += share.force;
                            other.torque += share.torque;
                        } else {
                            far.push((j as u32, share));
                        }
                        st.energy += res.energy[l];
                        let delta = res.delta[l];
                        let (ri, rj) = (batch.ri[l], batch.rj[l]);
                        let r_min = ri.min(rj);
                        if delta > st.worst.0 * r_min {
                            st.worst = (delta / r_min, (s0 + k) as u32, pj[p]);
                        }
                    }
                }
                st.touching = n_touch as u64;
                if !want_energy {
                    st.energy = 0.0;
                }
                // c. Wall contacts.
                for k in 0..len {
                    let i = s0 + k;
                    // A wall's history is non-zero only while touching, and a sphere whose
                    // mask bit is clear cannot have touched that wall since the last build:
                    // its entry is already zero.
                    let bits = mask[i];
                    if nw == 0 || (bits == 0 && nw <= 64) {
                        continue;
                    }
                    let (gi, ki) = (&geo[i], &kin[i]);
                    let (xi, vi, wi, ri) = (gi.x, ki.v, ki.w, gi.r);
                    let (inv_mi, mat_i) = (ki.inv_m, ki.material());
                    let PairOut {
                        force: mut f,
                        torque: mut t,
                    } = acc[k];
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
                        let cf = hertz_mindlin(
                            coeffs,
                            mu,
                            touch.radius,
                            1.0 / inv_mi,
                            touch.delta,
                            &touch.normal,
                            &v_rel,
                            hw,
                            dt,
                            want_energy,
                        );
                        f += cf.force;
                        t += lever.cross(&cf.force);
                        st.energy += cf.energy;
                        let ws = &mut st.walls[w];
                        ws.force -= cf.force;
                        ws.torque -= (xi + lever - wall.origin).cross(&cf.force);
                        ws.contacts += 1;
                        st.wall_touching += 1;
                        if touch.delta > st.wall_worst.0 * ri {
                            st.wall_worst = (touch.delta / ri, i as u32, w as u32);
                        }
                    }
                    acc[k] = PairOut {
                        force: f,
                        torque: t,
                    };
                }
                st
            })
            .collect();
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

        tock(t_contacts, &mut self.stats.phases.contacts);
        let t_bodies = tick(self.profile);

        // 2. Per chunk of bodies: add the higher spheres' shares, sum each body's spheres,
        // add gravity and viscous damping, optionally kick.
        let half = 0.5 * dt;
        let g = world.params.gravity;
        let visc = world.params.viscous_damping;
        let s = &world.spheres;
        // Per chunk of spheres, the first chunk whose sums reach into it.
        // The far shares, grouped by sphere in chunk order.
        let n_far: usize = self.far.iter().map(Vec::len).sum();
        if n_far > 0 {
            self.far_start.clear();
            self.far_start.resize(n + 1, 0);
            for &(j, _) in self.far.iter().flatten() {
                self.far_start[j as usize + 1] += 1;
            }
            for s in 0..n {
                self.far_start[s + 1] += self.far_start[s];
            }
            self.far_items.resize(n_far, PairOut::default());
            let mut fill = self.far_start.clone();
            for &(j, share) in self.far.iter().flatten() {
                self.far_items[fill[j as usize] as usize] = share;
                fill[j as usize] += 1;
            }
        }
        let (far_start, far_items) = (&self.far_start, &self.far_items);
        let shares = &self.shares;
        let lowest: Vec<usize> = (0..n_chunks)
            .map(|c| {
                (0..c)
                    .find(|&d| d * SPHERE_CHUNK + shares[d].len() > c * SPHERE_CHUNK)
                    .unwrap_or(c)
            })
            .collect();
        let chunk = body_chunk(world);
        let b = &mut world.bodies;
        let (first, count, mass) = (&b.first_sphere, &b.sphere_count, &b.mass);
        let (q, inv_inertia, inv_mass, iso) =
            (&b.orientation, &b.inv_inertia, &b.inv_mass, &b.isotropic);
        b.force
            .par_chunks_mut(chunk)
            .zip(b.torque.par_chunks_mut(chunk))
            .zip(b.velocity.par_chunks_mut(chunk))
            .zip(b.angular_momentum.par_chunks_mut(chunk))
            .zip(b.angular_velocity.par_chunks_mut(chunk))
            .enumerate()
            .with_min_len(split)
            .for_each(|(c, ((((f, t), v), l), w))| {
                for k in 0..f.len() {
                    let i = c * chunk + k;
                    let s0 = first[i] as usize;
                    let mut fb = Vector::zeros();
                    let mut tb = Vector::zeros();
                    for sidx in s0..s0 + count[i] as usize {
                        // The sphere's own chunk, then the lower chunks that reach it, in
                        // chunk order.
                        let c = sidx / SPHERE_CHUNK;
                        let PairOut {
                            force: mut fs,
                            torque: mut ts,
                        } = shares[c][sidx - c * SPHERE_CHUNK];
                        for (d, sh) in shares.iter().enumerate().take(c).skip(lowest[c]) {
                            if let Some(o) = sh.get(sidx - d * SPHERE_CHUNK) {
                                fs += o.force;
                                ts += o.torque;
                            }
                        }
                        if n_far > 0 {
                            let range = far_start[sidx] as usize..far_start[sidx + 1] as usize;
                            for o in &far_items[range] {
                                fs += o.force;
                                ts += o.torque;
                            }
                        }
                        fb += fs;
                        tb += ts + s.arm[sidx].cross(&fs);
                    }
                    fb += g * mass[i];
                    if visc > 0.0 {
                        fb -= v[k] * (visc * mass[i]);
                        tb -= l[k] * visc;
                    }
                    f[k] = fb;
                    t[k] = tb;
                    if kick {
                        v[k] += fb * (half * inv_mass[i]);
                        l[k] += tb * half;
                        // Full-step angular velocity from the full-step angular momentum.
                        w[k] = if iso[i] {
                            l[k] * inv_inertia[i].x
                        } else {
                            q[i] * (q[i].inverse() * l[k]).component_mul(&inv_inertia[i])
                        };
                    }
                }
            });
        tock(t_bodies, &mut self.stats.phases.bodies);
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
        let tether_energy: Real = world.tethers.iter().map(|t| t.energy).sum();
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
    let mut lb = q.inverse() * l;
    let qq = q.quaternion();
    // (w, v) with v = (i, j, k).
    let (mut w, mut v) = (qq.w, Vector::new(qq.i, qq.j, qq.k));
    let mut sub = |axis: usize, h: Real| {
        let theta = h * lb[axis] * inv_inertia[axis];
        let (s, c) = sin_cos(0.5 * theta);
        let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
        // q <- q * (c + s e_axis), the Hamilton product written out for a unit axis.
        let (vk, va, vb) = (v[axis], v[a], v[b]);
        v[axis] = c * vk + w * s;
        v[a] = c * va + vb * s;
        v[b] = c * vb - va * s;
        w = c * w - vk * s;
        // lb <- rot_axis(-theta) lb, with sin and cos of the full angle from the half angle.
        let (st, ct) = (2.0 * s * c, c * c - s * s);
        let (ua, ub) = (lb[a], lb[b]);
        lb[a] = ct * ua + st * ub;
        lb[b] = -st * ua + ct * ub;
    };
    sub(0, 0.5 * dt);
    sub(1, 0.5 * dt);
    sub(2, dt);
    sub(1, 0.5 * dt);
    sub(0, 0.5 * dt);
    let qn = Rotation::new_normalize(nalgebra::Quaternion::new(w, v.x, v.y, v.z));
    let wn = qn * lb.component_mul(inv_inertia);
    (qn, wn)
}

/// Asks the cache for the line holding `x` (a hint: no effect on results).
#[inline(always)]
fn prefetch<T>(x: &T) {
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
