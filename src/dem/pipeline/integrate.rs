//! Integration of the bodies: the first half kick and the drift as a pass of their own
//! ([`Pipeline::kick_drift`]), the per-body moves the finish also uses (kick, drift, the
//! spheres placed from their body), and the free rotation of a clump between its kicks
//! ([`rotate_free`], the NO_SQUISH splitting in quaternion form).

use super::*;

impl Pipeline {
    /// First half kick, drift, and the spheres' new positions, in one pass over chunks of
    /// bodies (a body's spheres are contiguous, so each chunk owns a range of spheres).
    /// Raises the blow-up flags of the drift.
    pub(super) fn kick_drift(&mut self, world: &mut World, dt: Real) -> Result<(), BlowUp> {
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
}

/// What the second half kick and the drift do besides their sums (see [`finish_group`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct Moves {
    pub(super) gravity: Vector,
    /// Viscous damping rate [1/s].
    pub(super) visc: Real,
    /// Whether to kick (the second half kick of the step).
    pub(super) kick: bool,
    /// Whether to go on with the next step's first half kick and drift.
    pub(super) drift: bool,
}

/// What the body passes read and do not change.
pub(super) struct BodyInputs<'a> {
    pub(super) inv_mass: &'a [Real],
    pub(super) inv_inertia: &'a [Vector],
    pub(super) mass: &'a [Real],
    pub(super) iso: &'a [bool],
    pub(super) first: &'a [u32],
    pub(super) count: &'a [u32],
    pub(super) local: &'a [Vector],
    pub(super) radius: &'a [Real],
    pub(super) inv_m: &'a [Real],
    pub(super) material: &'a [MaterialId],
    /// Each body's template, and per template the farthest of its spheres' centres from
    /// the centre of mass [m].
    pub(super) template: &'a [TemplateId],
    pub(super) reach: Vec<Real>,
    /// Sphere positions at the last list build, and whether they are those of these spheres.
    pub(super) reference: &'a [Vector],
    /// The spheres' records: this step's state, which the contact pass reads; a drift
    /// writes the next step's over a run's spheres (only the run's, and only once the pass
    /// reads them no more: see [`Record::put`]).
    pub(super) geo: &'a [Record<Geo>],
    pub(super) kin: &'a [Record<Kin>],
    pub(super) track: bool,
    pub(super) dt: Real,
    pub(super) half: Real,
    /// Largest allowed displacement in one step [m].
    pub(super) limit: Real,
    pub(super) moves: Moves,
    /// How many plain spheres at a time [`finish_group`] may take (see
    /// [`Pipeline::finish_lanes`]).
    pub(super) lanes: usize,
}

/// A run of consecutive bodies and their spheres, as the body passes change them:
/// `body0` and `sphere0` are the global indices of the first of each.
pub(super) struct BodiesMut<'a> {
    pub(super) body0: usize,
    pub(super) sphere0: usize,
    pub(super) x: &'a mut [Vector],
    pub(super) v: &'a mut [Vector],
    pub(super) q: &'a mut [Rotation],
    pub(super) l: &'a mut [Vector],
    pub(super) w: &'a mut [Vector],
    pub(super) f: &'a mut [Vector],
    pub(super) t: &'a mut [Vector],
    /// The spheres' positions and arms.
    pub(super) px: &'a mut [Vector],
    pub(super) pa: &'a mut [Vector],
}

/// The bodies split at `offsets` (ascending, from 0 to the number of bodies) into runs, with
/// their spheres (each body's spheres are contiguous and follow the previous body's), and
/// what the passes read of them. The drift writes the spheres' records in `geo` and `kin`.
#[allow(clippy::too_many_arguments)]
pub(super) fn body_views_of<'a>(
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
pub(super) fn kick_drift_body(inp: &BodyInputs, m: &mut BodiesMut, k: usize, flag: &mut BodyFlag) {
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
pub(super) fn kick_move_body(inp: &BodyInputs, m: &mut BodiesMut, k: usize) -> Real {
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
pub(super) fn place_spheres(inp: &BodyInputs, m: &mut BodiesMut, k: usize, flag: &mut BodyFlag) {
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
pub(super) fn raise(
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

/// `(sin x, cos x)`. Rotation angles per step are tiny, where the Taylor series to x^7 / x^8
/// is exact to below half an ulp (|x| < 1e-2: the first omitted terms are below 3e-21 of
/// the result) and several times cheaper than the library call; larger angles use it.
#[inline]
pub(super) fn sin_cos(x: Real) -> (Real, Real) {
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
pub(super) struct FreeRotation {
    pub(super) w: Real,
    pub(super) v: [Real; 3],
    pub(super) lb: [Real; 3],
    pub(super) inv: [Real; 3],
}

impl FreeRotation {
    /// The exact free rotation about principal axis `K` over `h`.
    #[inline(always)]
    pub(super) fn sub<const K: usize>(&mut self, h: Real) {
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
