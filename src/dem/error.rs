//! How a run stops when its numbers stop making sense.
//!
//! The hot loop returns no `Result`: it raises flags, and the pipeline turns the first flag
//! of a step into one of these errors, naming the body (clump), the step and the reason.

use crate::math::Real;

/// A run stopped because its state became unphysical.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BlowUp {
    /// A position, velocity or angular momentum became NaN or infinite.
    #[error("step {step} (t = {time:.6e} s): body {body} has a non-finite {quantity}")]
    NonFinite {
        /// Step number.
        step: u64,
        /// Simulation time [s].
        time: Real,
        /// Offending body.
        body: u32,
        /// Which quantity.
        quantity: &'static str,
    },
    /// Two spheres, or a sphere and a wall, overlap by more than the allowed fraction.
    #[error(
        "step {step} (t = {time:.6e} s): body {body} overlaps {other} by {fraction:.3} of the \
         smaller radius (limit {limit}); the time step is too large or the material too soft \
         for the load"
    )]
    Overlap {
        /// Step number.
        step: u64,
        /// Simulation time [s].
        time: Real,
        /// Offending body.
        body: u32,
        /// What it overlaps ("body N" or "wall 'name'").
        other: String,
        /// Overlap / smaller radius [-].
        fraction: Real,
        /// Allowed fraction [-].
        limit: Real,
    },
    /// A body moved further in one step than the guard allows.
    #[error(
        "step {step} (t = {time:.6e} s): body {body} moved {distance:.3e} m in one step, more \
         than {limit:.3e} m ({fraction} of the smallest radius)"
    )]
    StepDisplacement {
        /// Step number.
        step: u64,
        /// Simulation time [s].
        time: Real,
        /// Offending body.
        body: u32,
        /// Distance moved in the step [m].
        distance: Real,
        /// Allowed distance [m].
        limit: Real,
        /// Allowed fraction of the smallest radius [-].
        fraction: Real,
    },
    /// Mechanical energy rose between two checks by more than the walls put in.
    #[error(
        "step {step} (t = {time:.6e} s): energy rose by {rise:.3e} J in {interval} steps \
         without input (walls did {work:.3e} J; allowed {allowed:.3e} J); body {body} is the \
         fastest"
    )]
    EnergyRise {
        /// Step number.
        step: u64,
        /// Simulation time [s].
        time: Real,
        /// Energy rise beyond the wall work [J].
        rise: Real,
        /// Work done by the walls in the interval [J].
        work: Real,
        /// Allowed rise [J].
        allowed: Real,
        /// Steps in the interval.
        interval: u64,
        /// Body with the largest kinetic energy.
        body: u32,
    },
    /// The step is too long for the bonds of a flexible particle (refused before it is
    /// taken).
    #[error(
        "step {step} (t = {time:.6e} s): the step {dt:.3e} s is too long for the bonds of the \
         flexible particles (at most {limit:.3e} s at their modulus; shorten the step)"
    )]
    BondStep {
        /// Step number.
        step: u64,
        /// Simulation time [s].
        time: Real,
        /// The step [s].
        dt: Real,
        /// The longest step the bonds allow [s].
        limit: Real,
    },
}

impl BlowUp {
    /// The step at which the run stopped.
    pub fn step(&self) -> u64 {
        match self {
            BlowUp::NonFinite { step, .. }
            | BlowUp::Overlap { step, .. }
            | BlowUp::StepDisplacement { step, .. }
            | BlowUp::EnergyRise { step, .. }
            | BlowUp::BondStep { step, .. } => *step,
        }
    }
}
