//! Tethers: a wire from a moving anchor to a point on a body (the pull test's hook on its
//! wire).
//!
//! A tether is a linear spring-dashpot that only pulls: with `L` the distance from the anchor
//! to the attachment point and `L0` the rest length, the force on the body is
//! `F = max(0, k (L - L0) + c (v_anchor - v_point) . n) n` towards the anchor while `L > L0`,
//! and zero while the wire is slack. It is evaluated with the contact forces, at the same
//! positions, so velocity Verlet stays second order and time-reversible for `c = 0`. The
//! anchor moves at `anchor_velocity` (the engine advances it with each step, as it moves
//! walls); its owner (the crosshead of the testing machine) sets that velocity, or the
//! anchor itself, between steps. The work the anchor does on the particles is kept for the
//! engine's energy balance.

use crate::math::{Real, Vector};

use super::bodies::BodyId;

/// A wire from an anchor to a point fixed on a body.
#[derive(Clone, Debug, PartialEq)]
pub struct Tether {
    /// Name, for messages.
    pub name: String,
    /// The body pulled.
    pub body: BodyId,
    /// Attachment point in the body's principal frame, from its centre of mass [m].
    pub point: Vector,
    /// Anchor position [m].
    pub anchor: Vector,
    /// Anchor velocity [m/s]; the engine moves the anchor by it every step.
    pub anchor_velocity: Vector,
    /// Axial stiffness [N/m].
    pub stiffness: Real,
    /// Axial damping [N s/m] (default 0).
    pub damping: Real,
    /// Rest length [m].
    pub rest_length: Real,
    /// Force on the body at the last evaluation [N].
    pub force: Vector,
    /// Elastic energy stored at the last evaluation [J].
    pub energy: Real,
    /// Work done by the moving anchor on the particles since the start [J].
    pub work: Real,
}

impl Tether {
    /// A slack-free wire of `stiffness` [N/m] from `anchor` to `point` on `body`, with rest
    /// length `rest_length` [m] and no damping.
    pub fn new(
        name: &str,
        body: BodyId,
        point: Vector,
        anchor: Vector,
        stiffness: Real,
        rest_length: Real,
    ) -> Tether {
        Tether {
            name: name.to_string(),
            body,
            point,
            anchor,
            anchor_velocity: Vector::zeros(),
            stiffness,
            damping: 0.0,
            rest_length,
            force: Vector::zeros(),
            energy: 0.0,
            work: 0.0,
        }
    }

    /// Tension [N] at the last evaluation.
    pub fn tension(&self) -> Real {
        self.force.norm()
    }

    /// Force on the body [N] and stored energy [J] with the attachment point at `p` moving
    /// at `v_point`.
    pub fn evaluate(&self, p: &Vector, v_point: &Vector) -> (Vector, Real) {
        let d = self.anchor - p;
        let length = d.norm();
        let stretch = length - self.rest_length;
        if stretch <= 0.0 || length == 0.0 {
            return (Vector::zeros(), 0.0);
        }
        let n = d / length;
        let rate = (self.anchor_velocity - v_point).dot(&n);
        let magnitude = (self.stiffness * stretch + self.damping * rate).max(0.0);
        (n * magnitude, 0.5 * self.stiffness * stretch * stretch)
    }
}
