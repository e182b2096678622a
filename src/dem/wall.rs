//! Walls and fixtures: rigid surfaces with prescribed motion that report the force and torque
//! the particles exert on them.
//!
//! Every wall has a reference point (its `origin`, which moves with the wall) and a shape
//! described relative to it:
//! - [`WallShape::Plane`]: an infinite plane through the origin; particles live on the side
//!   its normal points to (platens, the floor);
//! - [`WallShape::Disk`]: a plane bounded to a radius about the origin, contact on the normal
//!   side only (end caps);
//! - [`WallShape::Cylinder`]: a cylinder about an axis through the origin, touched from
//!   inside (a container) or outside (the 3-point-bending indenter and supports), optionally
//!   of finite length;
//! - [`WallShape::HalfCylinder`]: the inside surface of one half of a split cylinder, the
//!   half whose points lie on the `side` of the plane through the axis (one clamshell half).
//!
//! Hertz contact with a curved wall uses the equivalent radius of an elliptical contact,
//! `R_e = sqrt(R' R'')` with principal relative radii `1/R' = 1/r +- 1/R` (across the axis,
//! `+` outside, `-` inside) and `R'' = r` (along it), Johnson, *Contact Mechanics*, sec. 4.2.
//! Walls move rigidly by translation only.

use crate::math::{Real, Vector};

use super::material::MaterialId;

/// Index of a wall in a [`WallSet`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct WallId(pub u32);

/// The geometry of a wall, relative to its moving origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WallShape {
    /// Infinite plane through the origin; `normal` (unit) points into the particle side.
    Plane {
        /// Unit normal towards the particles [-].
        normal: Vector,
    },
    /// A plane disk of `radius` [m] about the origin, touched from the `normal` side.
    Disk {
        /// Unit normal towards the particles [-].
        normal: Vector,
        /// Radius [m].
        radius: Real,
    },
    /// Cylinder of `radius` [m] about the line through the origin along `axis` (unit). With a
    /// finite length, a sphere touches it only while its centre lies within the length (the
    /// ends are open and have no rim).
    Cylinder {
        /// Unit axis direction [-].
        axis: Vector,
        /// Radius [m].
        radius: Real,
        /// True: particles inside (a container); false: outside (an indenter, a support).
        inside: bool,
        /// Half of the length along the axis [m], centred on the origin; `None` is infinite.
        half_length: Option<Real>,
    },
    /// One half of a split cylinder touched from inside: the half on the `side` (unit,
    /// perpendicular to `axis`) of the plane that contains the axis.
    HalfCylinder {
        /// Unit axis direction [-].
        axis: Vector,
        /// Radius [m].
        radius: Real,
        /// Unit direction from the axis into this half [-].
        side: Vector,
    },
}

/// How a wall's origin moves in time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WallMotion {
    /// The wall stays where it is.
    Fixed,
    /// Constant velocity [m/s].
    Velocity(Vector),
    /// `origin(t) = origin_0 + amplitude sin(2 pi f (t - t0) + phase)`.
    Sine {
        /// Displacement amplitude [m].
        amplitude: Vector,
        /// Frequency [Hz].
        frequency: Real,
        /// Phase [rad].
        phase: Real,
        /// Time the oscillation is referred to [s].
        t0: Real,
    },
    /// Position and velocity are set by the caller each step ([`Wall::set_state`]).
    External,
}

/// A wall, its motion and the load the particles put on it.
#[derive(Clone, Debug)]
pub struct Wall {
    /// Name used in scene files and output columns.
    pub name: String,
    /// Geometry.
    pub shape: WallShape,
    /// Contact material.
    pub material: MaterialId,
    /// Motion law.
    pub motion: WallMotion,
    /// Current origin [m].
    pub origin: Vector,
    /// Current velocity [m/s].
    pub velocity: Vector,
    /// Origin when the motion law was set [m].
    pub origin_0: Vector,
    /// Time the current motion law started [s].
    pub motion_start: Real,
    /// Whether the wall takes part in contacts (a removed mould is inactive).
    pub active: bool,
    /// A pinning wall ("tack"): its contacts never slide (infinite friction).
    pub pinned: bool,
    /// Force the particles exert on the wall at the last force evaluation [N].
    pub force: Vector,
    /// Torque the particles exert on the wall about its origin [N m].
    pub torque: Vector,
    /// Number of sphere contacts at the last force evaluation.
    pub contacts: u32,
    /// Work done by the wall on the particles since the start [J].
    pub work: Real,
    /// A half-cylinder's edges touch spheres beyond its seam plane (default: false). Off
    /// while the mould is closed: the other half continues the surface there, and edges
    /// would push a sphere at the seam twice. The clamshell turns them on once the halves
    /// part, so a sphere slipping through the gap meets an edge instead of jumping into
    /// the face.
    pub edges: bool,
}

impl Wall {
    /// A fixed, active wall.
    pub fn new(name: &str, shape: WallShape, material: MaterialId, origin: Vector) -> Wall {
        Wall {
            name: name.to_string(),
            shape,
            material,
            motion: WallMotion::Fixed,
            origin,
            velocity: Vector::zeros(),
            origin_0: origin,
            motion_start: 0.0,
            active: true,
            pinned: false,
            force: Vector::zeros(),
            torque: Vector::zeros(),
            contacts: 0,
            work: 0.0,
            edges: false,
        }
    }

    /// Replaces the motion law from time `now` [s] on, starting at the current origin.
    pub fn set_motion(&mut self, motion: WallMotion, now: Real) {
        self.motion = motion;
        self.origin_0 = self.origin;
        self.motion_start = now;
        match motion {
            WallMotion::Fixed => self.velocity = Vector::zeros(),
            WallMotion::External => {}
            WallMotion::Velocity(_) => self.advance_to(now),
            WallMotion::Sine {
                amplitude,
                frequency,
                phase,
                t0,
            } => {
                // Referred to its rest position: origin_0 is where sin() = 0.
                let (w, arg) = sine_phase(frequency, phase, t0, now);
                self.origin_0 = self.origin - amplitude * arg.sin();
                self.velocity = amplitude * w * arg.cos();
            }
        }
    }

    /// Sets position [m] and velocity [m/s] directly (for [`WallMotion::External`]).
    pub fn set_state(&mut self, origin: Vector, velocity: Vector) {
        self.origin = origin;
        self.velocity = velocity;
    }

    /// Moves the wall to where its motion law puts it at time `t` [s].
    pub fn advance_to(&mut self, t: Real) {
        match self.motion {
            WallMotion::Fixed | WallMotion::External => {}
            WallMotion::Velocity(v) => {
                self.origin = self.origin_0 + v * (t - self.motion_start);
                self.velocity = v;
            }
            WallMotion::Sine {
                amplitude,
                frequency,
                phase,
                t0,
            } => {
                let (w, arg) = sine_phase(frequency, phase, t0, t);
                self.origin = self.origin_0 + amplitude * arg.sin();
                self.velocity = amplitude * w * arg.cos();
            }
        }
    }

    /// Contact geometry of a sphere of centre `x` and radius `r` with this wall: `None` when
    /// the sphere does not touch it.
    #[inline]
    pub fn touch(&self, x: &Vector, r: Real) -> Option<WallTouch> {
        let rel = x - self.origin;
        match self.shape {
            WallShape::Plane { normal } => {
                let h = rel.dot(&normal);
                let delta = r - h;
                (delta > 0.0).then(|| WallTouch {
                    delta,
                    normal: -normal,
                    radius: r,
                })
            }
            WallShape::Disk { normal, radius } => {
                let h = rel.dot(&normal);
                let delta = r - h;
                if delta <= 0.0 || h < 0.0 {
                    return None;
                }
                let lateral = rel - normal * h;
                (lateral.norm_squared() <= radius * radius).then(|| WallTouch {
                    delta,
                    normal: -normal,
                    radius: r,
                })
            }
            WallShape::Cylinder {
                axis,
                radius,
                inside,
                half_length,
            } => {
                let along = rel.dot(&axis);
                if let Some(hl) = half_length {
                    if along.abs() > hl {
                        return None;
                    }
                }
                curved_touch(&(rel - axis * along), r, radius, inside)
            }
            WallShape::HalfCylinder { axis, radius, side } => {
                let along = rel.dot(&axis);
                let radial = rel - axis * along;
                // The seam plane belongs to one half only (the one for which the seam lies
                // at +90 degrees from `side` about the axis), so a closed mould pushes once.
                let d = radial.dot(&side);
                if d < 0.0 || (d == 0.0 && radial.dot(&axis.cross(&side)) <= 0.0) {
                    // Beyond the seam plane: only the half's edges can touch, once the
                    // mould has opened (a sphere slipping through the gap meets an edge).
                    return if self.edges {
                        edge_touch(&radial, r, radius, &axis.cross(&side))
                    } else {
                        None
                    };
                }
                // A thin shell: a centre inside touches the inner face, one outside (a
                // sphere that got out through the gap) the outer face; both agree with the
                // edges on the seam plane, so nothing jumps when a sphere crosses it.
                curved_touch(&radial, r, radius, radial.norm() <= radius)
            }
        }
    }

    /// Distance from a sphere's surface to the wall [m] (negative when overlapping), used to
    /// decide which spheres are contact candidates; conservative (never larger than the truth).
    pub fn gap(&self, x: &Vector, r: Real) -> Real {
        let rel = x - self.origin;
        match self.shape {
            WallShape::Plane { normal } | WallShape::Disk { normal, .. } => rel.dot(&normal) - r,
            WallShape::Cylinder {
                axis,
                radius,
                inside,
                ..
            } => {
                let rho = (rel - axis * rel.dot(&axis)).norm();
                if inside {
                    radius - rho - r
                } else {
                    rho - radius - r
                }
            }
            WallShape::HalfCylinder { axis, radius, .. } => {
                let rho = (rel - axis * rel.dot(&axis)).norm();
                radius - rho - r
            }
        }
    }
}

/// Angular frequency [rad/s] and phase [rad] at time `t` of a sine motion.
#[inline]
fn sine_phase(frequency: Real, phase: Real, t0: Real, t: Real) -> (Real, Real) {
    let w = 2.0 * std::f64::consts::PI * frequency;
    (w, w * (t - t0) + phase)
}

/// Contact of a sphere with a cylinder surface, given the sphere centre's offset from the
/// axis (`radial`, perpendicular to it): touched from inside or outside.
#[inline]
fn curved_touch(radial: &Vector, r: Real, radius: Real, inside: bool) -> Option<WallTouch> {
    let rho = radial.norm();
    let delta = if inside {
        rho + r - radius
    } else {
        radius + r - rho
    };
    if delta <= 0.0 || rho == 0.0 {
        return None;
    }
    // Principal relative radius across the axis; along it the sphere's own radius.
    let across = if inside {
        1.0 / (1.0 / r - 1.0 / radius)
    } else {
        1.0 / (1.0 / r + 1.0 / radius)
    };
    let outward = radial / rho;
    Some(WallTouch {
        delta,
        normal: if inside { outward } else { -outward },
        radius: (across * r).sqrt(),
    })
}

/// Contact of a sphere with the nearer edge of a half-cylinder (lines at `±radius perp`
/// from the axis, `radial` the sphere centre's offset from the axis, perpendicular to it),
/// as with a flat wall (effective radius the sphere's: an edge has no curvature to give).
#[inline]
fn edge_touch(radial: &Vector, r: Real, radius: Real, perp: &Vector) -> Option<WallTouch> {
    let q = [radial - perp * radius, radial + perp * radius]
        .into_iter()
        .min_by(|a, b| a.norm().total_cmp(&b.norm()))?;
    let dist = q.norm();
    let delta = r - dist;
    if delta <= 0.0 || dist == 0.0 {
        return None;
    }
    Some(WallTouch {
        delta,
        normal: -q / dist,
        radius: r,
    })
}

/// Where a sphere touches a wall.
#[derive(Clone, Copy, Debug)]
pub struct WallTouch {
    /// Overlap [m].
    pub delta: Real,
    /// Unit vector from the sphere's centre towards the wall [-].
    pub normal: Vector,
    /// Effective radius of curvature R* of the contact [m].
    pub radius: Real,
}

/// The walls of a world.
#[derive(Clone, Debug, Default)]
pub struct WallSet {
    /// The walls, indexed by [`WallId`].
    pub walls: Vec<Wall>,
}

impl WallSet {
    /// Adds a wall; returns its id.
    pub fn add(&mut self, wall: Wall) -> WallId {
        self.walls.push(wall);
        WallId((self.walls.len() - 1) as u32)
    }

    /// Looks a wall up by name.
    pub fn find(&self, name: &str) -> Option<WallId> {
        self.walls
            .iter()
            .position(|w| w.name == name)
            .map(|i| WallId(i as u32))
    }

    /// The wall with this id.
    pub fn get(&self, id: WallId) -> &Wall {
        &self.walls[id.0 as usize]
    }

    /// The wall with this id, mutable.
    pub fn get_mut(&mut self, id: WallId) -> &mut Wall {
        &mut self.walls[id.0 as usize]
    }

    /// Number of walls.
    pub fn len(&self) -> usize {
        self.walls.len()
    }

    /// Whether there are no walls.
    pub fn is_empty(&self) -> bool {
        self.walls.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vector;

    #[test]
    fn plane_overlap_and_normal() {
        let w = Wall::new(
            "floor",
            WallShape::Plane {
                normal: vector(0.0, 0.0, 1.0),
            },
            MaterialId(0),
            Vector::zeros(),
        );
        let t = w.touch(&vector(0.3, 0.0, 0.9e-3), 1e-3).unwrap();
        assert!((t.delta - 1e-4).abs() < 1e-15);
        assert_eq!(t.normal, vector(0.0, 0.0, -1.0));
        assert!(w.touch(&vector(0.0, 0.0, 1.1e-3), 1e-3).is_none());
    }

    #[test]
    fn container_and_indenter() {
        let axis = vector(0.0, 0.0, 1.0);
        let cup = Wall::new(
            "mould",
            WallShape::Cylinder {
                axis,
                radius: 0.025,
                inside: true,
                half_length: None,
            },
            MaterialId(0),
            Vector::zeros(),
        );
        let t = cup.touch(&vector(0.0245, 0.0, 0.5), 1e-3).unwrap();
        assert!((t.delta - 0.5e-3).abs() < 1e-12);
        assert!((t.normal - vector(1.0, 0.0, 0.0)).norm() < 1e-12);
        let pin = Wall::new(
            "indenter",
            WallShape::Cylinder {
                axis: vector(0.0, 1.0, 0.0),
                radius: 0.008,
                inside: false,
                half_length: Some(0.01),
            },
            MaterialId(0),
            Vector::zeros(),
        );
        let t = pin.touch(&vector(0.0, 0.0, -0.0085), 1e-3).unwrap();
        assert!((t.delta - 0.5e-3).abs() < 1e-12);
        assert!((t.normal - vector(0.0, 0.0, 1.0)).norm() < 1e-12);
        assert!(pin.touch(&vector(0.0, 0.02, -0.0085), 1e-3).is_none());
    }

    #[test]
    fn half_cylinder_only_touches_its_side() {
        let half = Wall::new(
            "left",
            WallShape::HalfCylinder {
                axis: vector(0.0, 0.0, 1.0),
                radius: 0.025,
                side: vector(-1.0, 0.0, 0.0),
            },
            MaterialId(0),
            Vector::zeros(),
        );
        assert!(half.touch(&vector(-0.0245, 0.0, 0.0), 1e-3).is_some());
        assert!(half.touch(&vector(0.0245, 0.0, 0.0), 1e-3).is_none());
    }

    #[test]
    fn a_half_cylinder_overlap_is_continuous_across_its_seam() {
        // A sphere near the seam of the -x half (edge at y = +R), crossing the seam plane
        // x = 0 inside and outside the radius: the overlap and the normal do not jump.
        let mut half = Wall::new(
            "mould",
            WallShape::HalfCylinder {
                axis: vector(0.0, 0.0, 1.0),
                radius: 0.025,
                side: vector(-1.0, 0.0, 0.0),
            },
            MaterialId(0),
            Vector::zeros(),
        );
        let r = 1e-3;
        assert!(
            half.touch(&vector(1e-12, 0.0246, 0.0), r).is_none(),
            "closed: no edges"
        );
        half.edges = true;
        for y in [0.0246, 0.0254] {
            let a = half.touch(&vector(-1e-12, y, 0.0), r).unwrap();
            let b = half.touch(&vector(1e-12, y, 0.0), r).unwrap();
            assert!(
                (a.delta - b.delta).abs() < 1e-9,
                "{y}: {} {}",
                a.delta,
                b.delta
            );
            assert!((a.normal - b.normal).norm() < 1e-6, "{y}");
            assert!((a.delta - (r - (y - 0.025_f64).abs())).abs() < 1e-9);
        }
        // Well beyond the seam and away from the edges: nothing.
        assert!(half.touch(&vector(0.01, 0.0245, 0.0), r).is_none());
        // Outside the shell on its side, away from it: nothing; close to its outer face:
        // pushed outwards.
        assert!(half.touch(&vector(-0.03, 0.0, 0.0), r).is_none());
        let out = half.touch(&vector(-0.0255, 0.0, 0.0), r).unwrap();
        assert!((out.delta - 0.0005).abs() < 1e-12 && out.normal.x > 0.99);
    }

    #[test]
    fn sine_motion_is_continuous_when_started_mid_stroke() {
        let mut w = Wall::new(
            "table",
            WallShape::Plane {
                normal: vector(0.0, 0.0, 1.0),
            },
            MaterialId(0),
            vector(0.0, 0.0, 0.1),
        );
        let m = WallMotion::Sine {
            amplitude: vector(1e-3, 0.0, 0.0),
            frequency: 20.0,
            phase: 0.0,
            t0: 0.0,
        };
        w.set_motion(m, 0.0);
        w.advance_to(0.0125); // a quarter period
        assert!((w.origin - vector(1e-3, 0.0, 0.1)).norm() < 1e-12);
        assert!(w.velocity.norm() < 1e-9);
    }
}
