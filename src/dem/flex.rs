//! Flexible particles: a particle's spheres as beads held in its shape by elastic bonds,
//! so that its arms and backbone bend under load as a printed particle does.
//!
//! A rigid clump cannot bend: where a packing of clumps can only deform by squeezing its
//! contacts (a flat stack, or a jammed pour), the largest overlap grows in proportion to the
//! strain whatever the modulus (`docs/specimen.md`). A fibre mass gives way by the bending of
//! each fibre between its contacts (van Wyk, *J. Textile Inst.* 37, 1946); this model gives
//! each particle that compliance.
//!
//! A flexible particle is a chain of touching spheres of one radius `r` (the Z family, the
//! rod), each sphere a body of its own (a *bead*, of the particle's mass over the number of
//! beads). The beads' contacts with other particles and the walls are the ordinary contacts;
//! beads of one particle never touch each other (they share a contact group). What holds
//! the shape, every term evaluated at the step's new positions with the half-step
//! velocities, as the contacts are:
//!
//! - **stretch**: each touching pair of the shape is a spring of the rod's axial stiffness
//!   `k_s = E A / l` (`A = pi r^2`, `l` the bond's rest length), with a dashpot;
//! - **bending where the chain is straight**: for each bead `j` between beads `a` and `b` on
//!   a line, the discrete curvature `b = x_a - 2 x_j + x_b` with `E = k_b |b|^2 / 2`,
//!   `k_b = E I / l^3`, `I = pi r^4 / 4`: for a smooth bend of curvature `kappa` this is the
//!   beam's `E I kappa^2 l / 2` per bead. Linear, so exact for any small or large deflection
//!   of a straight run, and free of the singularity an angle has at 180 degrees;
//! - **bending at a corner** (a bead whose two neighbours make an angle `theta0` that is not
//!   straight): `E = K (cos theta - cos theta0)^2 / 2` with `K = k_theta / sin^2 theta0`,
//!   `k_theta = E I / l`, the same stiffness as a beam's joint for small changes of angle;
//! - **twist between two corners** (the Z's arms about its backbone: Z 180, Z90 90, U 0
//!   degrees): the dihedral angle `phi` of (arm bead, corner, corner, arm bead), with
//!   `E = k_phi (phi - phi0)^2 / 2`, `k_phi = G J / L`, `J = pi r^4 / 2`, `G = E / (2 (1 + nu))`,
//!   `L` the backbone's length between the corners.
//!
//! The beads are welded into their particle: a bead has no spin of its own. For its
//! contacts each bead spins at its particle's rate of rotation (`I^-1 L` of its beads), and
//! the contacts' torques on a bead about its centre turn the particle as a whole
//! ([`FlexSet::weld_torques`]). Left to roll on their own, beads let friction spin them
//! instead of holding, and a column of such particles flows apart.
//!
//! The bonds' forces are seeded into the contact pass's sums of their beads, before the
//! pairs' shares; the welding comes after the pass, so a world with flexible particles steps
//! without the drift fused with the pass.
//!
//! Every stiffness follows the beads' contact material, read at each evaluation, so a change
//! of modulus ([`super::World::set_young`]) stiffens the particle with its contacts: the
//! particle bends as a rod of the contact material. Each term has a dashpot of damping ratio
//! [`FlexSet::damping_ratio`] on its own mode.
//!
//! The stiffest mode (the chain's stretch, `omega^2 <= 4 k_s / m`, plus the straight runs'
//! bending, `16 k_b / m`) bounds the step: velocity Verlet needs `omega dt < 2`; the engine
//! refuses a step with `omega dt > 1` ([`FlexSet::step_limit`]).

use std::ops::Range;

use rayon::prelude::*;

use crate::math::{Real, Vector};

use super::bodies::{BodySet, TemplateId};
use super::mass::BodyTemplate;
use super::material::{MaterialId, MaterialSet};

/// Particles per parallel task of [`FlexSet::evaluate`].
const PARTICLES_PER_TASK: usize = 32;

/// A pair of beads held at their rest distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bond {
    /// The beads, by index within the particle.
    pub beads: [u32; 2],
    /// Rest length [m].
    pub length: Real,
    /// Stiffness per unit modulus, `A / l` [m].
    pub stiffness: Real,
    /// Dashpot per unit damping ratio and root modulus, `sqrt(2 m A / l)`.
    pub damping: Real,
}

/// A bead `beads[1]` between two beads on a straight line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Straight {
    /// The beads: neighbour, middle, neighbour.
    pub beads: [u32; 3],
    /// Mean rest length of the two bonds [m].
    pub length: Real,
    /// Stiffness per unit modulus, `I / l^3` [m].
    pub stiffness: Real,
    /// Dashpot per unit damping ratio and root modulus, `sqrt(6 m I / l^3) / 3`.
    pub damping: Real,
}

/// A bead `beads[1]` whose neighbours meet at an angle that is not straight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Corner {
    /// The beads: neighbour, corner, neighbour.
    pub beads: [u32; 3],
    /// Cosine of the rest angle [-].
    pub cos0: Real,
    /// Mean rest length of the two bonds [m].
    pub length: Real,
    /// Stiffness per unit modulus, `I / (l sin^2 theta0)` [m^3].
    pub stiffness: Real,
    /// Dashpot per unit damping ratio and root modulus, `sqrt(2 m l^2 I / (l sin^2
    /// theta0))`.
    pub damping: Real,
}

/// The dihedral angle of (arm bead, corner, corner, arm bead) across a straight run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Twist {
    /// The beads: arm bead by the first corner, the two corners, arm bead by the second.
    pub beads: [u32; 4],
    /// Rest dihedral angle [rad], in (-pi, pi].
    pub phi0: Real,
    /// Rest distance between the corners [m].
    pub span: Real,
    /// Stiffness per unit shear modulus, `J / L` [m^3].
    pub stiffness: Real,
    /// Dashpot per unit damping ratio and root shear modulus, `2 sqrt(J / L I_t)`, with
    /// `I_t` the moment of inertia of the mode that twists the two ends against each other.
    pub damping: Real,
}

/// The bonded form of one particle shape.
#[derive(Clone, Debug, PartialEq)]
pub struct FlexShape {
    /// The rigid template the particles are made from (their shape, mass and volume).
    pub template: TemplateId,
    /// The template of one bead (a sphere of the bead's radius and mass).
    pub bead: TemplateId,
    /// Bead centres in the rigid template's principal frame [m].
    pub local: Vec<Vector>,
    /// Bead radius [m].
    pub radius: Real,
    /// Bead mass [kg].
    pub bead_mass: Real,
    /// Stretch bonds.
    pub bonds: Vec<Bond>,
    /// Bending terms of straight runs.
    pub straights: Vec<Straight>,
    /// Bending terms of corners.
    pub corners: Vec<Corner>,
    /// Twist terms between corners.
    pub twists: Vec<Twist>,
    /// The contact material of the first particle made of this shape (whose modulus sets
    /// the step the bonds allow).
    pub material: Option<MaterialId>,
}

/// Why a template cannot be made flexible.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FlexError {
    /// The spheres are not all of one radius.
    #[error(
        "shape `{name}` cannot be made flexible: its spheres are not all of one radius \
         ({min} m to {max} m)"
    )]
    Radii {
        /// The shape's name.
        name: String,
        /// Smallest radius [m].
        min: Real,
        /// Largest radius [m].
        max: Real,
    },
    /// Two spheres overlap (a bead chain needs touching, not overlapping, spheres).
    #[error(
        "shape `{name}` cannot be made flexible: spheres {a} and {b} overlap (a flexible \
         particle is a chain of touching spheres)"
    )]
    Overlap {
        /// The shape's name.
        name: String,
        /// One sphere.
        a: usize,
        /// The other.
        b: usize,
    },
    /// A sphere touches more than two others, or the spheres do not form one chain.
    #[error(
        "shape `{name}` cannot be made flexible: sphere {index} {why} (a flexible particle \
         is one unbranched chain of touching spheres)"
    )]
    NotAChain {
        /// The shape's name.
        name: String,
        /// The sphere at fault.
        index: usize,
        /// What is wrong with it.
        why: &'static str,
    },
}

/// Angles closer to straight than this (in cosine) are bent as straight runs [-].
const STRAIGHT_COS: Real = -1.0 + 1e-9;

impl FlexShape {
    /// The bonded form of `template` (one unbranched chain of touching spheres of one radius),
    /// whose beads are made from `bead`.
    pub fn new(
        template: TemplateId,
        t: &BodyTemplate,
        bead: TemplateId,
    ) -> Result<FlexShape, FlexError> {
        let name = || t.name.clone();
        let n = t.spheres.len();
        let (min, max) = t
            .spheres
            .iter()
            .fold((Real::INFINITY, 0.0 as Real), |(lo, hi), s| {
                (lo.min(s.radius), hi.max(s.radius))
            });
        if max - min > 1e-9 * max {
            return Err(FlexError::Radii {
                name: name(),
                min,
                max,
            });
        }
        let r = max;
        let local: Vec<Vector> = t.spheres.iter().map(|s| s.centre).collect();
        let bead_mass = t.mass / n as Real;
        let area = std::f64::consts::PI * r * r;
        let second_moment = 0.25 * std::f64::consts::PI * r.powi(4);
        let polar = 2.0 * second_moment;
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut bonds = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                let d = (local[b] - local[a]).norm();
                if d < 2.0 * r * (1.0 - 1e-6) {
                    return Err(FlexError::Overlap { name: name(), a, b });
                }
                if d <= 2.0 * r * (1.0 + 1e-6) {
                    let k = area / d;
                    bonds.push(Bond {
                        beads: [a as u32, b as u32],
                        length: d,
                        stiffness: k,
                        damping: (2.0 * bead_mass * k).sqrt(),
                    });
                    neighbours[a].push(b as u32);
                    neighbours[b].push(a as u32);
                }
            }
        }
        for (index, nb) in neighbours.iter().enumerate() {
            if nb.len() > 2 {
                return Err(FlexError::NotAChain {
                    name: name(),
                    index,
                    why: "touches more than two others",
                });
            }
            if nb.is_empty() && n > 1 {
                return Err(FlexError::NotAChain {
                    name: name(),
                    index,
                    why: "touches no other",
                });
            }
        }
        if n > 1 && bonds.len() != n - 1 {
            return Err(FlexError::NotAChain {
                name: name(),
                index: 0,
                why: "is on a closed loop or the spheres form several chains",
            });
        }
        let length = |a: usize, b: usize| (local[b] - local[a]).norm();
        let mut straights = Vec::new();
        let mut corners = Vec::new();
        for (j, nb) in neighbours.iter().enumerate() {
            if nb.len() != 2 {
                continue;
            }
            let (a, b) = (nb[0] as usize, nb[1] as usize);
            let (u, w) = (local[a] - local[j], local[b] - local[j]);
            let cos0 = u.dot(&w) / (u.norm() * w.norm());
            let l = 0.5 * (length(a, j) + length(j, b));
            if cos0 <= STRAIGHT_COS {
                let k = second_moment / l.powi(3);
                straights.push(Straight {
                    beads: [a as u32, j as u32, b as u32],
                    length: l,
                    stiffness: k,
                    damping: (6.0 * bead_mass * k).sqrt() / 3.0,
                });
            } else {
                let k = second_moment / l / (1.0 - cos0 * cos0);
                corners.push(Corner {
                    beads: [a as u32, j as u32, b as u32],
                    cos0,
                    length: l,
                    stiffness: k,
                    damping: (2.0 * bead_mass * l * l * k).sqrt(),
                });
            }
        }
        // A twist for each two corners joined by a straight run: walk from each corner
        // along each of its bonds through straight beads.
        let is_corner = |k: usize| corners.iter().any(|c| c.beads[1] as usize == k);
        let mut twists = Vec::new();
        for c in &corners {
            let c1 = c.beads[1] as usize;
            for &first in &neighbours[c1] {
                let (mut prev, mut at) = (c1, first as usize);
                while !is_corner(at) && neighbours[at].len() == 2 {
                    let next = neighbours[at]
                        .iter()
                        .map(|&k| k as usize)
                        .find(|&k| k != prev);
                    let Some(next) = next else { break };
                    (prev, at) = (at, next);
                }
                if !is_corner(at) || at <= c1 {
                    continue;
                }
                let c2 = at;
                let a = neighbours[c1]
                    .iter()
                    .map(|&k| k as usize)
                    .find(|&k| k != first as usize)
                    .expect("a corner has two neighbours");
                let b = neighbours[c2]
                    .iter()
                    .map(|&k| k as usize)
                    .find(|&k| k != prev)
                    .expect("a corner has two neighbours");
                let (phi0, _) = dihedral(&[local[a], local[c1], local[c2], local[b]]);
                let axis = (local[c2] - local[c1]).normalize();
                let inertia: Real = local
                    .iter()
                    .map(|x| {
                        let d = x - local[c1];
                        (d - axis * d.dot(&axis)).norm_squared()
                    })
                    .sum::<Real>()
                    * bead_mass
                    / 4.0;
                let span = length(c1, c2);
                let k = polar / span;
                twists.push(Twist {
                    beads: [a as u32, c1 as u32, c2 as u32, b as u32],
                    phi0,
                    span,
                    stiffness: k,
                    damping: 2.0 * (k * inertia).sqrt(),
                });
            }
        }
        Ok(FlexShape {
            template,
            bead,
            local,
            radius: r,
            bead_mass,
            bonds,
            straights,
            corners,
            twists,
            material: None,
        })
    }

    /// Number of beads.
    pub fn len(&self) -> usize {
        self.local.len()
    }

    /// Whether the shape has no beads (never, for a shape [`FlexShape::new`] made).
    pub fn is_empty(&self) -> bool {
        self.local.is_empty()
    }
}

/// One flexible particle: its shape and its beads (contiguous bodies).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlexParticle {
    /// Index of its shape in [`FlexSet::shapes`].
    pub shape: u32,
    /// The first bead's body.
    pub first: u32,
}

/// The stiffnesses of one particle at one modulus.
#[derive(Clone, Copy, Debug)]
struct Stiffness {
    young: Real,
    shear: Real,
}

/// One task's share of [`FlexForces`].
#[derive(Debug, Default)]
struct FlexTask {
    /// The forces on its particles' beads, one after another [N].
    forces: Vec<Vector>,
    /// Each particle's frame as a rigid body ([`frame_of`]), at the pass's positions.
    frames: Vec<Frame>,
    /// The bonds' elastic energy [J].
    energy: Real,
}

/// The flexible particles of a world and the shapes they are made from.
#[derive(Clone, Debug, PartialEq)]
pub struct FlexSet {
    /// Bonded forms of templates, one per template made flexible.
    pub shapes: Vec<FlexShape>,
    /// The particles, in the order of their beads.
    pub particles: Vec<FlexParticle>,
    /// Damping ratio of each term's mode [-] (default: 0.2, about the contacts' at a
    /// restitution of 0.5).
    pub damping_ratio: Real,
    /// Elastic energy of all bonds at the last evaluation [J].
    pub energy: Real,
}

impl Default for FlexSet {
    fn default() -> Self {
        FlexSet {
            shapes: Vec::new(),
            particles: Vec::new(),
            damping_ratio: 0.2,
            energy: 0.0,
        }
    }
}

/// The bonds' forces on the beads: scratch of the step, reused from step to step.
#[derive(Debug, Default)]
pub(crate) struct FlexForces {
    /// Per task of [`PARTICLES_PER_TASK`] particles.
    tasks: Vec<FlexTask>,
    /// Total elastic energy [J].
    pub energy: Real,
}

impl FlexSet {
    /// Whether there are no flexible particles.
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }

    /// The bonded form of template `t`, if it was made flexible.
    pub fn shape_of(&self, t: TemplateId) -> Option<usize> {
        self.shapes.iter().position(|s| s.template == t)
    }

    /// The largest step [s] the bonds allow (`omega_max dt <= 1`), at the current moduli of
    /// the shapes' materials; infinite with no flexible particles.
    pub fn step_limit(&self, materials: &MaterialSet) -> Real {
        let mut limit = Real::INFINITY;
        for shape in &self.shapes {
            let Some(material) = shape.material else {
                continue;
            };
            let young = materials.get(material).young;
            let r = shape.radius;
            let l = shape
                .bonds
                .iter()
                .map(|b| b.length)
                .fold(Real::INFINITY, Real::min);
            if !l.is_finite() {
                continue;
            }
            let k_s = young * std::f64::consts::PI * r * r / l;
            let k_b = young * std::f64::consts::PI * r.powi(4) / 4.0 / l.powi(3);
            let omega = ((4.0 * k_s + 16.0 * k_b) / shape.bead_mass).sqrt();
            limit = limit.min(1.0 / omega);
        }
        limit
    }

    /// The forces of every particle's bonds into `out` (its buffers reused from call to
    /// call), and each particle's frame as a rigid body ([`frame_of`]: its rate of rotation
    /// `I^-1 L` is the rate its beads spin at for the contacts; its centre and inertia serve
    /// [`FlexSet::weld_torques`] after the pass, at the same positions), with `motion(b)`
    /// the position [m] and velocity [m/s] of bead body `b`, `mass(b)` its mass [kg] and
    /// own moment of inertia [kg m^2], and `material(b)` its contact material. In parallel
    /// over tasks of [`PARTICLES_PER_TASK`] particles.
    pub(crate) fn evaluate(
        &self,
        motion: impl Fn(usize) -> (Vector, Vector) + Sync,
        mass: impl Fn(usize) -> (Real, Real) + Sync,
        material: impl Fn(usize) -> MaterialId + Sync,
        materials: &MaterialSet,
        out: &mut FlexForces,
    ) {
        let zeta = self.damping_ratio;
        out.tasks.resize_with(
            self.particles.len().div_ceil(PARTICLES_PER_TASK),
            Default::default,
        );
        self.particles
            .par_chunks(PARTICLES_PER_TASK)
            .zip(out.tasks.par_iter_mut())
            .for_each(|(ps, task)| {
                task.forces.clear();
                task.frames.clear();
                task.energy = 0.0;
                let (mut x, mut v, mut m) = (Vec::new(), Vec::new(), Vec::new());
                for p in ps {
                    let shape = &self.shapes[p.shape as usize];
                    let first = p.first as usize;
                    let n = shape.len();
                    let mat = materials.get(material(first));
                    let k = Stiffness {
                        young: mat.young,
                        shear: mat.young / (2.0 * (1.0 + mat.poisson)),
                    };
                    x.clear();
                    v.clear();
                    m.clear();
                    for b in first..first + n {
                        let (xb, vb) = motion(b);
                        x.push(xb);
                        v.push(vb);
                        m.push(mass(b));
                    }
                    let base = task.forces.len();
                    task.forces.resize(base + n, Vector::zeros());
                    task.energy +=
                        particle_forces(shape, &x, &v, k, zeta, &mut task.forces[base..]);
                    task.frames.push(frame_of(&x, &v, &m));
                }
            });
        out.energy = out.tasks.iter().map(|t| t.energy).sum();
    }

    /// The bodies of each task's particles (as [`FlexSet::evaluate`] deals them), in
    /// ascending order: from the first particle's first bead to the last one's last.
    pub(crate) fn task_bodies(&self) -> Vec<Range<usize>> {
        self.particles
            .chunks(PARTICLES_PER_TASK)
            .map(|ps| {
                let last = ps[ps.len() - 1];
                ps[0].first as usize..last.first as usize + self.shapes[last.shape as usize].len()
            })
            .collect()
    }

    /// Moves the contacts' torques on each bead about its own centre to the particle as a
    /// whole: the beads are welded into the particle, they do not roll on their own. With
    /// `tau` the sum of those torques and `I` the particle's inertia (its [`Frame`], which
    /// `forces` holds from the [`FlexSet::evaluate`] of this pass: the positions have not
    /// moved since), the particle's angular acceleration `alpha = I^-1 tau` is given by
    /// forces `m_k alpha x a_k` on the beads (`a_k` from the centre of mass: no net force,
    /// the torque `tau`), and the beads' own torques are taken off. With `kick`, the half
    /// kick of `half` [s] the pass gave the beads is corrected to match: each bead's
    /// velocity changes by `half alpha x a_k`, the particle's angular momentum by `half
    /// I_c alpha` (`I_c` the inertia of the beads' centres). A bead has no spin of its own:
    /// each is given its particle's rate after the correction, `I^-1 L`. In parallel over
    /// the tasks' bodies.
    pub(crate) fn weld_torques(
        &self,
        b: &mut BodySet,
        forces: &FlexForces,
        kick: bool,
        half: Real,
    ) {
        let ranges = self.task_bodies();
        let BodySet {
            position,
            velocity,
            mass,
            inv_mass,
            inertia,
            force,
            torque,
            angular_velocity,
            angular_momentum,
            ..
        } = b;
        let (position, mass, inv_mass, inertia) = (&*position, &*mass, &*inv_mass, &*inertia);
        let slices = (
            split_ranges(velocity, &ranges),
            split_ranges(force, &ranges),
            split_ranges(torque, &ranges),
            split_ranges(angular_velocity, &ranges),
            split_ranges(angular_momentum, &ranges),
        );
        slices
            .into_par_iter()
            .zip(ranges.par_iter())
            .zip(self.particles.par_chunks(PARTICLES_PER_TASK))
            .zip(forces.tasks.par_iter())
            .for_each(
                |((((velocity, force, torque, spin, momentum), range), ps), task)| {
                    for (p, frame) in ps.iter().zip(&task.frames) {
                        let first = p.first as usize;
                        let beads = first..first + self.shapes[p.shape as usize].len();
                        let local = beads.start - range.start..beads.end - range.start;
                        let (mut m_total, mut v_mean) = (0.0, Vector::zeros());
                        for (k, q) in beads.clone().zip(local.clone()) {
                            m_total += mass[k];
                            v_mean += velocity[q] * mass[k];
                        }
                        if m_total > 0.0 {
                            v_mean /= m_total;
                        }
                        let (mut l, mut tau) = (Vector::zeros(), Vector::zeros());
                        for (k, q) in beads.clone().zip(local.clone()) {
                            let a = position[k] - frame.centre;
                            l += (a * mass[k]).cross(&(velocity[q] - v_mean));
                            tau += torque[q];
                        }
                        let alpha = frame.inverse * tau;
                        let rate = if kick {
                            frame.inverse * (l + frame.centres * alpha * half)
                        } else {
                            frame.inverse * l
                        };
                        for (k, q) in beads.zip(local) {
                            let f = (alpha * mass[k]).cross(&(position[k] - frame.centre));
                            force[q] += f;
                            torque[q] = Vector::zeros();
                            if kick {
                                velocity[q] += f * (half * inv_mass[k]);
                            }
                            spin[q] = rate;
                            momentum[q] = rate * inertia[k].x;
                        }
                    }
                },
            );
    }

    /// Calls `f(body, force, rate)` for every bead of task `t` (of
    /// [`FlexSet::task_bodies`]), in body order, with the forces and the particle's rate of
    /// rotation of [`FlexSet::evaluate`].
    pub(crate) fn for_each_bead_of(
        &self,
        forces: &FlexForces,
        t: usize,
        mut f: impl FnMut(usize, Vector, Vector),
    ) {
        let task = &forces.tasks[t];
        let n = self.particles.len();
        let ps =
            &self.particles[(t * PARTICLES_PER_TASK).min(n)..((t + 1) * PARTICLES_PER_TASK).min(n)];
        let mut k = 0;
        for (p, frame) in ps.iter().zip(&task.frames) {
            let n = self.shapes[p.shape as usize].len();
            for (i, force) in task.forces[k..k + n].iter().enumerate() {
                f(p.first as usize + i, *force, frame.rate);
            }
            k += n;
        }
    }
}

/// `v` cut into the pieces `ranges` name (ascending, disjoint, within `v`).
pub(crate) fn split_ranges<'a, T>(mut v: &'a mut [T], ranges: &[Range<usize>]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(ranges.len());
    let mut at = 0;
    for r in ranges {
        let (_, rest) = std::mem::take(&mut v).split_at_mut(r.start - at);
        let (piece, rest) = rest.split_at_mut(r.end - r.start);
        out.push(piece);
        v = rest;
        at = r.end;
    }
    out
}

/// Adds the forces of one particle's bonds to `out` (one per bead); returns their elastic
/// energy [J].
fn particle_forces(
    shape: &FlexShape,
    x: &[Vector],
    v: &[Vector],
    k: Stiffness,
    zeta: Real,
    out: &mut [Vector],
) -> Real {
    use std::f64::consts::PI;
    let (e, ce) = (k.young, zeta * k.young.sqrt());
    let (g_mod, cg) = (k.shear, zeta * k.shear.sqrt());
    let mut energy = 0.0;
    for b in &shape.bonds {
        let [i, j] = b.beads.map(|q| q as usize);
        let d = x[j] - x[i];
        let len = d.norm();
        if len == 0.0 {
            continue;
        }
        let n = d / len;
        let ks = e * b.stiffness;
        let stretch = len - b.length;
        let f = ks * stretch + ce * b.damping * (v[j] - v[i]).dot(&n);
        out[i] += n * f;
        out[j] -= n * f;
        energy += 0.5 * ks * stretch * stretch;
    }
    for s in &shape.straights {
        let [a, j, b] = s.beads.map(|q| q as usize);
        let kb = e * s.stiffness;
        let curve = x[a] - 2.0 * x[j] + x[b];
        let rate = v[a] - 2.0 * v[j] + v[b];
        let g = curve * kb + rate * (ce * s.damping);
        out[a] -= g;
        out[j] += g * 2.0;
        out[b] -= g;
        energy += 0.5 * kb * curve.norm_squared();
    }
    for c in &shape.corners {
        let [a, j, b] = c.beads.map(|q| q as usize);
        let (u, w) = (x[a] - x[j], x[b] - x[j]);
        let (nu, nw) = (u.norm(), w.norm());
        if nu == 0.0 || nw == 0.0 {
            continue;
        }
        let cos = u.dot(&w) / (nu * nw);
        let da = w / (nu * nw) - u * (cos / (nu * nu));
        let db = u / (nu * nw) - w * (cos / (nw * nw));
        let dj = -(da + db);
        let stiff = e * c.stiffness;
        let rate = da.dot(&v[a]) + db.dot(&v[b]) + dj.dot(&v[j]);
        let g = stiff * (cos - c.cos0) + ce * c.damping * rate;
        out[a] -= da * g;
        out[b] -= db * g;
        out[j] -= dj * g;
        energy += 0.5 * stiff * (cos - c.cos0).powi(2);
    }
    for t in &shape.twists {
        let beads = t.beads.map(|q| q as usize);
        let p = beads.map(|q| x[q]);
        let (phi, grad) = dihedral(&p);
        let mut delta = phi - t.phi0;
        if delta > PI {
            delta -= 2.0 * PI;
        } else if delta < -PI {
            delta += 2.0 * PI;
        }
        let stiff = g_mod * t.stiffness;
        let rate: Real = (0..4).map(|q| grad[q].dot(&v[beads[q]])).sum();
        let g = stiff * delta + cg * t.damping * rate;
        for q in 0..4 {
            out[beads[q]] -= grad[q] * g;
        }
        energy += 0.5 * stiff * delta * delta;
    }
    energy
}

/// A flexible particle as a rigid body at its beads' positions ([`frame_of`]).
#[derive(Clone, Copy, Debug)]
struct Frame {
    /// Centre of mass [m].
    centre: Vector,
    /// `I^-1`, with `I` the inertia about the centre of mass, the beads' own moments
    /// included (zero where `I` is singular) [1/(kg m^2)].
    inverse: crate::math::Matrix,
    /// The inertia of the beads' centres alone about the centre of mass (`I` less the
    /// beads' own moments) [kg m^2].
    centres: crate::math::Matrix,
    /// Rate of rotation `I^-1 L` [rad/s], `L` the angular momentum about the centre of mass.
    rate: Vector,
}

/// The [`Frame`] of beads at positions `x` [m] with velocities `v` [m/s] and `(mass, own
/// moment of inertia)` `m` [kg, kg m^2]: the beads' own inertia is included in `I`, so that
/// a straight particle, whose beads' centres lie on one line, has one. The second moments
/// are summed as six numbers (the inertia is symmetric), and each particle's frame is found
/// once a pass: [`FlexSet::weld_torques`] takes the centre and the inertia from it.
fn frame_of(x: &[Vector], v: &[Vector], m: &[(Real, Real)]) -> Frame {
    use crate::math::Matrix;
    let (mut mass, mut centre, mut velocity) = (0.0, Vector::zeros(), Vector::zeros());
    for ((x, v), &(m, _)) in x.iter().zip(v).zip(m) {
        mass += m;
        centre += x * m;
        velocity += v * m;
    }
    if mass <= 0.0 {
        return Frame {
            centre: Vector::zeros(),
            inverse: Matrix::zeros(),
            centres: Matrix::zeros(),
            rate: Vector::zeros(),
        };
    }
    centre /= mass;
    velocity /= mass;
    let [mut xx, mut yy, mut zz, mut xy, mut xz, mut yz, mut own] = [0.0; 7];
    let mut momentum = Vector::zeros();
    for ((x, v), &(m, o)) in x.iter().zip(v).zip(m) {
        let a = x - centre;
        let ma = a * m;
        xx += ma.x * a.x;
        yy += ma.y * a.y;
        zz += ma.z * a.z;
        xy += ma.x * a.y;
        xz += ma.x * a.z;
        yz += ma.y * a.z;
        own += o;
        momentum += ma.cross(&(v - velocity));
    }
    #[rustfmt::skip]
    let centres = Matrix::new(
        yy + zz, -xy, -xz,
        -xy, xx + zz, -yz,
        -xz, -yz, xx + yy,
    );
    let inverse = (centres + Matrix::identity() * own)
        .try_inverse()
        .unwrap_or_else(Matrix::zeros);
    Frame {
        centre,
        inverse,
        centres,
        rate: inverse * momentum,
    }
}

/// The dihedral angle [rad] of four points, in (-pi, pi], and its gradient with respect to
/// each point (zero where the angle is undefined: three points on a line).
pub fn dihedral(p: &[Vector; 4]) -> (Real, [Vector; 4]) {
    let b1 = p[1] - p[0];
    let b2 = p[2] - p[1];
    let b3 = p[3] - p[2];
    let n1 = b1.cross(&b2);
    let n2 = b2.cross(&b3);
    let (n1sq, n2sq, b2len) = (n1.norm_squared(), n2.norm_squared(), b2.norm());
    let phi = (b2len * b1.dot(&n2)).atan2(n1.dot(&n2));
    if n1sq == 0.0 || n2sq == 0.0 || b2len == 0.0 {
        return (phi, [Vector::zeros(); 4]);
    }
    // Blondel & Karplus, J. Comput. Chem. 17 (1996) 1132, in the convention of this atan2.
    let g0 = -n1 * (b2len / n1sq);
    let g3 = n2 * (b2len / n2sq);
    let s1 = b1.dot(&b2) / (b2len * b2len);
    let s3 = b3.dot(&b2) / (b2len * b2len);
    let g1 = -g0 + g0 * s1 - g3 * s3;
    let g2 = -g3 + g3 * s3 - g0 * s1;
    (phi, [g0, g1, g2, g3])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::shape::Shape;

    fn template(shape: &Shape) -> BodyTemplate {
        BodyTemplate::new(shape, 1170.0)
    }

    #[test]
    fn the_z_family_bonds_as_a_chain_with_two_corners_and_one_twist() {
        for (shape, phi0) in [
            (Shape::z(1.3e-3), std::f64::consts::PI),
            (Shape::u(1.3e-3), 0.0),
            (Shape::z90(1.3e-3), std::f64::consts::FRAC_PI_2),
        ] {
            let t = template(&shape);
            let f = FlexShape::new(TemplateId(0), &t, TemplateId(1)).unwrap();
            assert_eq!(f.bonds.len(), 21, "{}", shape.name);
            assert_eq!(f.straights.len(), 18, "{}", shape.name);
            assert_eq!(f.corners.len(), 2, "{}", shape.name);
            assert_eq!(f.twists.len(), 1, "{}", shape.name);
            for c in &f.corners {
                assert!(c.cos0.abs() < 1e-12, "right-angled corners");
            }
            // The sign of a dihedral is a convention: its size is the arm angle.
            let got = f.twists[0].phi0.abs();
            assert!((got - phi0).abs() < 1e-9, "{}: {got} vs {phi0}", shape.name);
            assert!((f.bead_mass * 22.0 - t.mass).abs() < 1e-15);
        }
        let rod =
            FlexShape::new(TemplateId(0), &template(&Shape::rod(1e-3)), TemplateId(1)).unwrap();
        assert_eq!((rod.bonds.len(), rod.straights.len()), (21, 20));
        assert!(rod.corners.is_empty() && rod.twists.is_empty());
    }

    #[test]
    fn shapes_that_are_not_chains_are_refused_with_the_sphere_named() {
        let s = |x: Real, y: Real| crate::dem::SphereSpec::new(Vector::new(x, y, 0.0), 0.5);
        let branched = Shape::custom(
            "tee",
            vec![s(0.0, 0.0), s(1.0, 0.0), s(-1.0, 0.0), s(0.0, 1.0)],
        )
        .unwrap();
        let e = FlexShape::new(TemplateId(0), &template(&branched), TemplateId(1)).unwrap_err();
        assert!(matches!(e, FlexError::NotAChain { index: 0, .. }), "{e}");
        let overlapping = Shape::custom("dimer", vec![s(0.0, 0.0), s(0.5, 0.0)]).unwrap();
        let e = FlexShape::new(TemplateId(0), &template(&overlapping), TemplateId(1)).unwrap_err();
        assert!(matches!(e, FlexError::Overlap { a: 0, b: 1, .. }), "{e}");
    }

    /// The forces are minus the gradient of the energy (checked by central differences on a
    /// bent, stretched and twisted Z), and the dashpots vanish at rest.
    #[test]
    fn forces_are_the_energy_gradient() {
        let t = template(&Shape::z90(1.3e-3));
        let f = FlexShape::new(TemplateId(0), &t, TemplateId(1)).unwrap();
        let k = Stiffness {
            young: 1e7,
            shear: 1e7 / 2.7,
        };
        let mut x = f.local.clone();
        let mut seed: u64 = 7;
        for p in x.iter_mut() {
            for c in 0..3 {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                p[c] += 2e-5 * (((seed >> 11) as Real / (1u64 << 53) as Real) - 0.5);
            }
        }
        let v = vec![Vector::zeros(); x.len()];
        let energy = |x: &[Vector]| {
            let mut out = vec![Vector::zeros(); x.len()];
            particle_forces(&f, x, &v, k, 0.2, &mut out)
        };
        let mut out = vec![Vector::zeros(); x.len()];
        particle_forces(&f, &x, &v, k, 0.2, &mut out);
        let h = 1e-9;
        let scale = out.iter().map(|g| g.norm()).fold(0.0, Real::max);
        assert!(scale > 0.0);
        for i in 0..x.len() {
            for c in 0..3 {
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[i][c] += h;
                xm[i][c] -= h;
                let g = -(energy(&xp) - energy(&xm)) / (2.0 * h);
                assert!(
                    (g - out[i][c]).abs() < 1e-5 * scale,
                    "bead {i} axis {c}: {g} vs {}",
                    out[i][c]
                );
            }
        }
        let mut rest = vec![Vector::zeros(); x.len()];
        let e = particle_forces(&f, &f.local, &v, k, 0.2, &mut rest);
        assert!(e.abs() < 1e-30 && rest.iter().all(|g| g.norm() < 1e-12 * scale));
    }

    /// The bonds' total force vanishes for any positions and velocities, and their total
    /// torque for any positions at rest (internal forces): the bonds never push or turn a
    /// particle as a whole. (The straight runs' dashpot acts on the world-frame rate of
    /// the curvature vector, so a bent run that turns feels a drag of order
    /// `c_b |curve| |omega x curve|`, second order in the bend.)
    #[test]
    fn bond_forces_have_no_resultant() {
        let t = template(&Shape::z(1.3e-3));
        let f = FlexShape::new(TemplateId(0), &t, TemplateId(1)).unwrap();
        let k = Stiffness {
            young: 1e8,
            shear: 1e8 / 2.7,
        };
        let n = f.len();
        let x: Vec<Vector> = (0..n)
            .map(|i| {
                f.local[i] + Vector::new((i as Real).sin(), (i as Real * 1.7).cos(), 0.3) * 3e-5
            })
            .collect();
        let v: Vec<Vector> = (0..n)
            .map(|i| Vector::new(0.01 * i as Real, -0.02, 0.005))
            .collect();
        let mut out = vec![Vector::zeros(); n];
        particle_forces(&f, &x, &v, k, 0.2, &mut out);
        let force: Vector = out.iter().sum();
        let scale = out.iter().map(|g| g.norm()).fold(0.0, Real::max);
        assert!(force.norm() < 1e-9 * scale, "{force}");
        let rest = vec![Vector::zeros(); n];
        let mut out = vec![Vector::zeros(); n];
        particle_forces(&f, &x, &rest, k, 0.2, &mut out);
        let torque: Vector = x.iter().zip(&out).map(|(p, g)| p.cross(g)).sum();
        let scale = out.iter().map(|g| g.norm()).fold(0.0, Real::max);
        // Lever arms are about 0.02 m: round-off of the sum of 22 moments.
        assert!(torque.norm() < 1e-12 * scale, "{torque}");
    }
}
