//! Contact detection: a cell grid, a Verlet neighbour list with a skin, and the tangential
//! history that lives with each listed pair.
//!
//! Every sphere pair closer than `r_i + r_j + skin` is listed once (`i < j`, spheres of the
//! same contact group never: a body's own, a flexible particle's beads). The list is rebuilt only when some sphere has moved more than half the
//! skin since the last build, or a sphere and a wall together have closed more than the skin,
//! so no contact can be missed between builds (the LAMMPS/LIGGGHTS `neigh_modify check yes`
//! rule). Building bins spheres into cubic cells of edge `2 r_max + skin` with a counting
//! sort, then searches the 27 neighbouring cells of each sphere, in parallel chunks whose
//! results are concatenated in sphere order: the list, and hence every force sum, is the same
//! whatever the number of threads. Each sphere's partners are sorted, so the tangential
//! history of a surviving pair is carried into the new list by a merge.
//!
//! Spheres are also given a bit mask of the walls they are close to (within the skin), so
//! that the wall loop touches only candidates.
//!
//! The contact pass does not test every listed pair each step: it keeps, per chunk of
//! spheres, the [`NearLists`] of the pairs that were closer than `r_i + r_j + margin` when
//! it last went through the whole list (the margin a tenth of the skin: in a settled bed
//! of spheres, 2.8 of the 4.3 pairs listed per sphere), and tests only those while no
//! sphere can have moved half the margin since (a bound summed from each step's largest
//! sphere step). A pair left out cannot touch before then, so the pass finds the same
//! touching pairs, in the same order, as a test of the whole list.

use rayon::prelude::*;

use crate::math::{Real, Vector};

use super::bodies::SphereSet;
use super::lanes::Near;
use super::wall::WallSet;

/// Spheres per parallel chunk in sphere loops (fixed, so that reductions do not depend on
/// the number of threads).
pub(crate) const SPHERE_CHUNK: usize = 1024;

/// The neighbour list, its tangential history, and bookkeeping for the rebuild criterion.
#[derive(Clone, Debug, Default)]
pub struct ContactSet {
    valid: bool,
    /// CSR offsets: pairs of sphere `i` (as the lower index) are `start[i]..start[i + 1]`.
    pub(crate) start: Vec<u32>,
    /// Lower sphere index of each pair.
    pub(crate) pair_i: Vec<u32>,
    /// Higher sphere index of each pair.
    pub(crate) pair_j: Vec<u32>,
    /// Per chunk of [`SPHERE_CHUNK`] spheres, one past the highest sphere its pairs reach
    /// (0 for a chunk without pairs): a chunk's pairs touch no sphere at or above it.
    pub(crate) chunk_top: Vec<u32>,
    /// Tangential spring displacement of each pair [m] (zero when not touching).
    pub(crate) history: Vec<Vector>,
    /// Per pair, whether its history may be non-zero (it touched at the last evaluation or
    /// carries history from before the build): a pair whose flag is clear holds zero
    /// history, so the contact pass writes a pair that does not touch only when it has
    /// just come apart.
    pub(crate) touched: Vec<bool>,
    /// Per sphere, bit w set when wall w (w < 64) is within the skin; walls >= 64 are
    /// always checked.
    pub(crate) wall_mask: Vec<u64>,
    /// Tangential displacement of each sphere-wall contact, index `s * n_walls + w` [m].
    pub(crate) wall_history: Vec<Vector>,
    pub(crate) wall_history_walls: usize,
    /// Sphere positions at the last build (empty before the first).
    pub(crate) ref_position: Vec<Vector>,
    ref_wall: Vec<Vector>,
    /// Which walls were active at the last build: a wall switched on (a fixture mounted)
    /// may have moved anywhere while it was off, so a change forces a rebuild.
    ref_active: Vec<bool>,
    skin: Real,
    /// Number of list builds so far.
    pub builds: u64,
    /// Sphere-sphere contacts (touching pairs) at the last force evaluation.
    pub touching: u64,
    /// Sphere-wall contacts at the last force evaluation.
    pub wall_touching: u64,
    /// The pairs the contact pass tests.
    pub(crate) near: NearLists,
}

/// The listed pairs that the contact pass tests each step (see the module doc): those
/// that were closer than `r_i + r_j + margin` when the pass last tested the whole list.
#[derive(Clone, Debug, Default)]
pub(crate) struct NearLists {
    /// Whether they hold for the current list (cleared by a build or an invalidation).
    pub valid: bool,
    /// The margin they were taken with [m].
    pub margin: Real,
    /// A bound on how far any sphere has moved since they were taken [m].
    pub drift: Real,
    /// Per chunk of [`SPHERE_CHUNK`] spheres.
    pub chunks: Vec<NearChunk>,
}

/// One chunk's [`NearLists`].
#[derive(Clone, Debug, Default)]
pub(crate) struct NearChunk {
    /// The pairs, in list order: each one's index in the chunk's piece of the list,
    /// whether it touched at its last test, and its higher sphere.
    pub pairs: Vec<Near>,
    /// Per pair, its lower sphere's index in the chunk.
    pub own: Vec<u32>,
}

/// Reusable buffers of a list build.
#[derive(Debug, Default)]
pub struct NeighborScratch {
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    cell_items: Vec<u32>,
}

impl ContactSet {
    /// Forces a rebuild at the next step (after spheres or walls were added or moved by hand).
    pub fn invalidate(&mut self) {
        self.valid = false;
        self.near.valid = false;
    }

    /// Number of listed pairs (touching or not).
    pub fn listed_pairs(&self) -> usize {
        self.pair_i.len()
    }

    /// Iterates over the listed pairs `(i, j, tangential history)`.
    pub fn pairs(&self) -> impl Iterator<Item = (u32, u32, &Vector)> {
        self.pair_i
            .iter()
            .zip(&self.pair_j)
            .zip(&self.history)
            .map(|((&i, &j), h)| (i, j, h))
    }

    /// Whether the list must be rebuilt before forces are evaluated, the spheres having
    /// moved at most `max_displacement` since the last build (None: unknown, so it must).
    pub(crate) fn needs_rebuild(
        &self,
        spheres: &SphereSet,
        walls: &WallSet,
        skin: Real,
        max_displacement: Option<Real>,
    ) -> bool {
        if !self.valid
            || self.skin != skin
            || self.ref_position.len() != spheres.len()
            || self.ref_wall.len() != walls.len()
            || walls
                .walls
                .iter()
                .zip(&self.ref_active)
                .any(|(w, &a)| w.active != a)
        {
            return true;
        }
        let Some(max_sphere) = max_displacement else {
            return true;
        };
        if 2.0 * max_sphere > skin {
            return true;
        }
        let max_wall = walls
            .walls
            .iter()
            .zip(&self.ref_wall)
            .filter(|(w, _)| w.active)
            .map(|(w, r)| (w.origin - r).norm())
            .fold(0.0, Real::max);
        max_sphere + max_wall > skin
    }

    /// Largest distance of any sphere from where it was at the last build [m].
    pub(crate) fn max_displacement(&self, position: &[Vector]) -> Real {
        position
            .par_chunks(SPHERE_CHUNK)
            .zip(self.ref_position.par_chunks(SPHERE_CHUNK))
            .map(|(p, r)| {
                p.iter()
                    .zip(r)
                    .map(|(a, b)| (a - b).norm_squared())
                    .fold(0.0, Real::max)
            })
            .reduce(|| 0.0, Real::max)
            .sqrt()
    }

    /// Fills [`ContactSet::chunk_top`] from `start` and `pair_j`.
    fn set_chunk_tops(&mut self) {
        let n = self.start.len().saturating_sub(1);
        self.chunk_top = (0..n.div_ceil(SPHERE_CHUNK))
            .map(|c| {
                let (s0, s1) = (c * SPHERE_CHUNK, ((c + 1) * SPHERE_CHUNK).min(n));
                let (a, b) = (self.start[s0] as usize, self.start[s1] as usize);
                self.pair_j[a..b].iter().map(|&j| j + 1).max().unwrap_or(0)
            })
            .collect();
    }

    /// Rebuilds the pair list and the wall masks, carrying tangential history over.
    pub(crate) fn rebuild(
        &mut self,
        spheres: &SphereSet,
        walls: &WallSet,
        skin: Real,
        scratch: &mut NeighborScratch,
    ) {
        let n = spheres.len();
        let r_max = spheres.radius.iter().copied().fold(0.0, Real::max);
        let (new_start, new_j) = build_pairs(spheres, skin, r_max, scratch);
        let mut new_i = vec![0u32; new_j.len()];
        for i in 0..n {
            for k in new_start[i]..new_start[i + 1] {
                new_i[k as usize] = i as u32;
            }
        }
        // Carry history: merge each sphere's old and new (sorted) partner lists.
        let mut new_hist = vec![Vector::zeros(); new_j.len()];
        if self.start.len() >= 2 {
            let old_n = self.start.len() - 1;
            let old_start = &self.start;
            let old_j = &self.pair_j;
            let old_hist = &self.history;
            let pieces = split_by_sphere_chunks(&mut new_hist, &new_start);
            pieces.into_par_iter().enumerate().for_each(|(c, piece)| {
                let s0 = c * SPHERE_CHUNK;
                let s1 = (s0 + SPHERE_CHUNK).min(n);
                let base = new_start[s0] as usize;
                for i in s0..s1.min(old_n) {
                    let (mut a, a1) = (old_start[i] as usize, old_start[i + 1] as usize);
                    for k in new_start[i] as usize..new_start[i + 1] as usize {
                        let j = new_j[k];
                        while a < a1 && old_j[a] < j {
                            a += 1;
                        }
                        if a < a1 && old_j[a] == j {
                            piece[k - base] = old_hist[a];
                        }
                    }
                }
            });
        }
        let touched = new_hist.iter().map(|h| *h != Vector::zeros()).collect();
        // Wall masks, and the wall history re-laid out if the number of walls changed.
        let nw = walls.len();
        let mut mask = vec![0u64; n];
        mask.par_chunks_mut(SPHERE_CHUNK)
            .enumerate()
            .for_each(|(c, m)| {
                for (k, mk) in m.iter_mut().enumerate() {
                    let s = c * SPHERE_CHUNK + k;
                    let (x, r) = (spheres.position[s], spheres.radius[s]);
                    let mut bits = 0u64;
                    for (w, wall) in walls.walls.iter().enumerate().take(64) {
                        if wall.active && wall.gap(&x, r) < skin {
                            bits |= 1 << w;
                        }
                    }
                    *mk = bits;
                }
            });
        if self.wall_history_walls != nw || self.wall_history.len() != n * nw {
            let old_nw = self.wall_history_walls;
            let mut wh = vec![Vector::zeros(); n * nw];
            if let Some(old_n) = self.wall_history.len().checked_div(old_nw) {
                for s in 0..n.min(old_n) {
                    for w in 0..nw.min(old_nw) {
                        wh[s * nw + w] = self.wall_history[s * old_nw + w];
                    }
                }
            }
            self.wall_history = wh;
            self.wall_history_walls = nw;
        }
        self.start = new_start;
        self.pair_i = new_i;
        self.pair_j = new_j;
        self.set_chunk_tops();
        self.history = new_hist;
        self.touched = touched;
        self.wall_mask = mask;
        self.ref_position.clone_from(&spheres.position);
        self.ref_wall = walls.walls.iter().map(|w| w.origin).collect();
        self.ref_active = walls.walls.iter().map(|w| w.active).collect();
        self.skin = skin;
        self.valid = true;
        self.near.valid = false;
        self.builds += 1;
    }
}

/// Splits `data` (indexed by pair) into the pieces that belong to consecutive chunks of
/// `SPHERE_CHUNK` spheres.
pub(crate) fn split_by_sphere_chunks<'a, T>(
    mut data: &'a mut [T],
    start: &[u32],
) -> Vec<&'a mut [T]> {
    let n = start.len() - 1;
    let mut out = Vec::with_capacity(n / SPHERE_CHUNK + 1);
    let mut s0 = 0;
    while s0 < n {
        let s1 = (s0 + SPHERE_CHUNK).min(n);
        let len = (start[s1] - start[s0]) as usize;
        let (head, tail) = data.split_at_mut(len);
        out.push(head);
        data = tail;
        s0 = s1;
    }
    out
}

/// Bins the spheres and lists every pair within `r_i + r_j + skin`: returns the CSR offsets
/// and the higher indices, each sphere's partners sorted ascending.
fn build_pairs(
    spheres: &SphereSet,
    skin: Real,
    r_max: Real,
    scratch: &mut NeighborScratch,
) -> (Vec<u32>, Vec<u32>) {
    let n = spheres.len();
    if n == 0 {
        return (vec![0], Vec::new());
    }
    let pos = &spheres.position;
    let mut lo = pos[0];
    let mut hi = pos[0];
    for p in pos {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    // Cell edge at least the largest interaction distance; coarsen if the box is sparse so
    // that the grid never has many more cells than spheres.
    let mut h = (2.0 * r_max + skin).max(1e-12);
    let span = hi - lo;
    let dims = |h: Real| -> [usize; 3] {
        [0, 1, 2].map(|k| ((span[k] / h).floor() as usize).saturating_add(1).max(1))
    };
    let mut d = dims(h);
    while (d[0] as u128) * (d[1] as u128) * (d[2] as u128) > (8 * n + 64) as u128 {
        h *= 1.26;
        d = dims(h);
    }
    let [nx, ny, nz] = d;
    let ncells = nx * ny * nz;
    let inv_h = 1.0 / h;
    let cell_coord = |p: &Vector| -> [usize; 3] {
        let c = (p - lo) * inv_h;
        [
            (c.x as usize).min(nx - 1),
            (c.y as usize).min(ny - 1),
            (c.z as usize).min(nz - 1),
        ]
    };
    scratch.cell_of.clear();
    scratch.cell_of.extend(pos.iter().map(|p| {
        let [x, y, z] = cell_coord(p);
        (x + nx * (y + ny * z)) as u32
    }));
    scratch.cell_start.clear();
    scratch.cell_start.resize(ncells + 1, 0);
    for &c in &scratch.cell_of {
        scratch.cell_start[c as usize + 1] += 1;
    }
    for c in 0..ncells {
        scratch.cell_start[c + 1] += scratch.cell_start[c];
    }
    scratch.cell_items.clear();
    scratch.cell_items.resize(n, 0);
    {
        let mut fill = scratch.cell_start.clone();
        for (s, &c) in scratch.cell_of.iter().enumerate() {
            scratch.cell_items[fill[c as usize] as usize] = s as u32;
            fill[c as usize] += 1;
        }
    }
    let cell_start = &scratch.cell_start;
    let cell_items = &scratch.cell_items;
    let radius = &spheres.radius;
    let group = &spheres.group;
    let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(SPHERE_CHUNK))
        .into_par_iter()
        .map(|c| {
            let s0 = c * SPHERE_CHUNK;
            let s1 = (s0 + SPHERE_CHUNK).min(n);
            let mut js = Vec::with_capacity((s1 - s0) * 8);
            let mut counts = Vec::with_capacity(s1 - s0);
            for i in s0..s1 {
                let before = js.len();
                let (pi, ri, gi) = (pos[i], radius[i], group[i]);
                let [cx, cy, cz] = cell_coord(&pi);
                for z in cz.saturating_sub(1)..(cz + 2).min(nz) {
                    for y in cy.saturating_sub(1)..(cy + 2).min(ny) {
                        let row = nx * (y + ny * z);
                        let c0 = row + cx.saturating_sub(1);
                        let c1 = row + (cx + 1).min(nx - 1);
                        let (a, b) = (cell_start[c0] as usize, cell_start[c1 + 1] as usize);
                        for &j in &cell_items[a..b] {
                            if j as usize <= i || group[j as usize] == gi {
                                continue;
                            }
                            let reach = ri + radius[j as usize] + skin;
                            if (pos[j as usize] - pi).norm_squared() < reach * reach {
                                js.push(j);
                            }
                        }
                    }
                }
                js[before..].sort_unstable();
                counts.push((js.len() - before) as u32);
            }
            (js, counts)
        })
        .collect();
    let total: usize = chunks.iter().map(|(js, _)| js.len()).sum();
    let mut start = Vec::with_capacity(n + 1);
    let mut all = Vec::with_capacity(total);
    start.push(0u32);
    for (js, counts) in chunks {
        for cnt in counts {
            let last = *start.last().unwrap_or(&0);
            start.push(last + cnt);
        }
        all.extend_from_slice(&js);
    }
    (start, all)
}

impl ContactSet {
    /// Every listed pair's `(i, j, history)` whose history is non-zero, and the wall history
    /// (`s * n_walls + w`), for a snapshot.
    pub fn history_snapshot(&self) -> (Vec<(u32, u32, Vector)>, usize, Vec<Vector>) {
        let pairs = self
            .pairs()
            .filter(|(_, _, h)| **h != Vector::zeros())
            .map(|(i, j, h)| (i, j, *h))
            .collect();
        (pairs, self.wall_history_walls, self.wall_history.clone())
    }

    /// Installs tangential history from a snapshot (pairs sorted by `(i, j)`); the list is
    /// rebuilt, and the history carried into it, at the next step.
    pub fn restore_history(
        &mut self,
        n_spheres: usize,
        mut pairs: Vec<(u32, u32, Vector)>,
        walls: usize,
        wall_history: Vec<Vector>,
    ) {
        pairs.sort_by_key(|&(i, j, _)| (i, j));
        let mut start = vec![0u32; n_spheres + 1];
        for &(i, _, _) in &pairs {
            start[i as usize + 1] += 1;
        }
        for s in 0..n_spheres {
            start[s + 1] += start[s];
        }
        self.start = start;
        self.pair_i = pairs.iter().map(|p| p.0).collect();
        self.pair_j = pairs.iter().map(|p| p.1).collect();
        self.set_chunk_tops();
        self.history = pairs.iter().map(|p| p.2).collect();
        self.wall_history_walls = walls;
        self.wall_history = wall_history;
        self.valid = false;
    }
}
