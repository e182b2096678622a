//! Who does which chunk of the contact pass: one sweep in order on one thread
//! ([`sweep`]), or, on several, ranges of chunks cut by the last pass's times
//! ([`PassTimes`]) and taken from shared counters, a thread that is done stealing the upper
//! half of the largest range left ([`ChunkRange`], [`InOrder`], [`work_in_order`]). Each
//! chunk is dealt once, and a group of bodies is finished by the thread that completes the
//! last chunk it needs; the sums do not depend on who did what.

use super::*;

/// Per chunk, the lowest chunk whose pairs reach into it (itself when none below does),
/// from each chunk's `top` (one past the highest sphere its pairs reach).
pub(super) fn lowest_reaching(top: &[u32], n_chunks: usize) -> Vec<usize> {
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
pub(super) struct ContactInputs<'a> {
    pub(super) geo: &'a [Record<Geo>],
    pub(super) kin: &'a [Record<Kin>],
    pub(super) start: &'a [u32],
    pub(super) pj: &'a [u32],
    /// Test the whole list and take the near lists anew with this margin [m], or (None)
    /// test the near lists.
    pub(super) renew: Option<Real>,
    pub(super) top: &'a [u32],
    pub(super) mask: &'a [u64],
    pub(super) walls: &'a [Wall],
    pub(super) mats: &'a MaterialSet,
    pub(super) n: usize,
    /// Spheres per block of the far lists.
    pub(super) far_width: usize,
    pub(super) nw: usize,
    pub(super) dt: Real,
    pub(super) want_energy: bool,
    /// Forces on the spheres from beyond the pair law (the bonds of flexible particles),
    /// by sphere, seeded into each sphere's sum before its pairs' shares.
    pub(super) bonds: Option<&'a [Vector]>,
}

/// What the sweep on one thread takes: every chunk's buffers and pieces of the pairs' and
/// walls' history, and every group of bodies.
pub(super) struct SweepWork<'s, 'b> {
    pub(super) shares: &'s mut [Vec<PairOut>],
    pub(super) far: &'s mut [FarShares],
    pub(super) touching: &'s mut Vec<Touch>,
    pub(super) hist: Vec<&'s mut [Vector]>,
    pub(super) flags: Vec<&'s mut [bool]>,
    pub(super) wh: Vec<&'s mut [Vector]>,
    pub(super) near: Vec<&'s mut NearChunk>,
    pub(super) groups: Vec<BodiesMut<'b>>,
}

/// Per chunk, the lowest chunk reaching it; per group, the chunk of its first sphere.
pub(super) struct SweepPlan<'a> {
    pub(super) lowest: &'a [usize],
    pub(super) group_first: &'a [usize],
}

/// The sweep on one thread (see [`Pipeline::forces`]): each chunk's contacts in order, then
/// the group of bodies ending in it (every chunk giving its spheres shares is done). Returns
/// the chunks' stats and the groups' flags.
pub(super) fn sweep(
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
pub(super) struct ChunkWork<'s> {
    pub(super) shares: Vec<PairOut>,
    pub(super) far: FarShares,
    pub(super) hist: &'s mut [Vector],
    pub(super) flags: &'s mut [bool],
    pub(super) wh: &'s mut [Vector],
    pub(super) near: &'s mut NearChunk,
}

/// A chunk of the in-order pass done: its sums, read by the groups it reaches, and stats.
pub(super) struct ChunkDone {
    /// Taken (left empty) for another chunk once every group reading it is done.
    pub(super) shares: RwLock<Vec<PairOut>>,
    pub(super) far: FarShares,
    pub(super) stats: ChunkStats,
}

/// What the threads of the in-order pass share (see [`work_in_order`]).
pub(super) struct InOrder<'s, 'b> {
    /// Per part of the pass, the chunks it has still to take, `front..back` (see
    /// [`ChunkRange`]).
    pub(super) ranges: Vec<AtomicU64>,
    /// How many parts have started, and how many have ended.
    pub(super) started: AtomicUsize,
    pub(super) ended: AtomicUsize,
    pub(super) chunks: Vec<Mutex<Option<ChunkWork<'s>>>>,
    pub(super) done: Vec<OnceLock<ChunkDone>>,
    pub(super) groups: Vec<Mutex<Option<BodiesMut<'b>>>>,
    /// Per group, the lowest chunk giving its spheres shares (it needs that chunk and all
    /// above it up to its own), and how many of those chunks are not done yet.
    pub(super) need: Vec<usize>,
    pub(super) waiting: Vec<AtomicUsize>,
    /// Per chunk, the highest group that needs it, and how many groups needing it are
    /// not done yet.
    pub(super) last_reader: Vec<usize>,
    pub(super) readers: Vec<AtomicUsize>,
}

impl<'s, 'b> InOrder<'s, 'b> {
    /// The pass over the chunks' buffers `bufs`, their pieces and the groups of bodies
    /// (one per chunk), in as many parts as `ranges` (each part's chunks to start with:
    /// see [`PassTimes::cut`]).
    pub(super) fn new<'a>(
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
    pub(super) fn wait_for_others(&self) {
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
pub(super) struct ChunkRange;

impl ChunkRange {
    /// Chunks `0..n` cut into `parts` ranges of equal length (to one).
    pub(super) fn cut(n: usize, parts: usize) -> Vec<AtomicU64> {
        (0..parts)
            .map(|t| AtomicU64::new(ChunkRange::pack(t * n / parts, (t + 1) * n / parts)))
            .collect()
    }

    pub(super) fn pack(front: usize, back: usize) -> u64 {
        front as u64 | (back as u64) << 32
    }

    pub(super) fn unpack(r: u64) -> (usize, usize) {
        ((r & 0xffff_ffff) as usize, (r >> 32) as usize)
    }

    /// The next chunk for part `part` of `ranges`: the front of its range, or, with its
    /// range done, the first of the upper half of the largest range left, whose rest
    /// becomes its range (to take in order, and to be taken over in turn); None when all
    /// are taken.
    pub(super) fn next(ranges: &[AtomicU64], part: usize) -> Option<usize> {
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
    pub(super) fn take_front(range: &AtomicU64) -> Option<usize> {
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
    pub(super) fn steal(ranges: &[AtomicU64]) -> Option<(usize, usize)> {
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
pub(super) struct InOrderDone {
    /// The flags of the groups it finished.
    pub(super) flags: Vec<(usize, BodyFlag)>,
    /// The buffers it holds.
    pub(super) held: Vec<Vec<PairOut>>,
    /// Seconds it took over the contacts of a chunk, and over the finish of a group, by
    /// the chunk (of the group).
    pub(super) times: Vec<(usize, f64)>,
    /// Seconds from the start of the pass to its own start.
    pub(super) lag: f64,
    /// Seconds from the start of the pass to when it found no chunk left to take.
    pub(super) end: f64,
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
pub(super) struct PassTimes {
    /// Per chunk, seconds: its contacts and the finish of its group [s].
    pub(super) chunk: Vec<f64>,
    /// Per thread, seconds from the start of the pass to its own [s].
    pub(super) lag: Vec<f64>,
    /// Per thread, seconds its share of the pass is cut short by: the sum over passes of
    /// a quarter of how much later than the threads' mean it ended (each pass's at most a
    /// mean chunk's time; the sum at most four, either way) [s].
    pub(super) bias: Vec<f64>,
}

impl PassTimes {
    /// Weight of the last pass in the running means: a few passes follow a change (a
    /// thread held up by a busy host, a rebuilt list).
    const LAST: f64 = 0.25;

    /// Chunks `0..n` cut into `parts` ranges that end together by the running means
    /// (each range takes the chunks whose midpoint falls before its share of the time); an
    /// equal cut ([`ChunkRange::cut`]) before there are means for these chunks and parts.
    pub(super) fn cut(&self, n: usize, parts: usize) -> Vec<AtomicU64> {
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
    pub(super) fn learn(&mut self, n: usize, out: &[InOrderDone]) {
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
pub(super) fn work_in_order(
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
