//! The contact pass ([`Pipeline::forces`]): the forces at the current positions over
//! the chunks of spheres, on one thread or several, with the bodies finished (and, within
//! a run, drifted for the next step) as their sums complete.

use super::*;

impl Pipeline {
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
    pub(super) fn forces(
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
            let ext = crate::dem::flex::split_ranges(&mut self.bond_forces, &spheres);
            let kin = crate::dem::flex::split_ranges(&mut self.kin, &spheres);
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
            world
                .flex
                .weld_torques(&mut world.bodies, &self.flex, kick, half);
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
}
