//! The runnable scene: what [`super::build`] makes of a scene file and [`super::run`] runs.
//!
//! A [`Scene`] holds the world at `t = 0` (materials, templates, walls, placed bodies), the
//! stepper, the pours still to come, the schedule of wall changes of the main phase, and the
//! output plan. Everything in it is SI and resolved (ids instead of names).

use crate::dem::pour::{CylinderRegion, PourParams, SettleParams};
use crate::dem::{BodyId, MaterialId, Pipeline, TemplateId, WallId, WallMotion, World};
use crate::math::Real;

/// A pour: placed at its turn, then optionally settled.
#[derive(Clone, Debug)]
pub struct PourStage {
    /// Index of the `[[pour]]` entry.
    pub index: usize,
    /// Template of the particles.
    pub template: TemplateId,
    /// Their material.
    pub material: MaterialId,
    /// Where they are placed.
    pub region: CylinderRegion,
    /// Placement parameters.
    pub params: PourParams,
    /// Settling after placement, if asked for.
    pub settle: Option<SettleStage>,
}

/// How a pour settles.
#[derive(Clone, Debug, PartialEq)]
pub struct SettleStage {
    /// When it counts as settled.
    pub params: SettleParams,
    /// Viscous damping rate while settling [1/s].
    pub damping: Real,
}

/// What happens to a wall at a time of the main phase.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WallAction {
    /// Start a motion law (a sine's phase is referred to this moment).
    Move(WallMotion),
    /// Stop where it is.
    Stop,
    /// Take the wall out (it no longer touches anything).
    Remove,
}

/// A scheduled change of a wall.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallEvent {
    /// Time after the start of the main phase [s].
    pub at: Real,
    /// The wall.
    pub wall: WallId,
    /// The change.
    pub action: WallAction,
}

/// When samples are written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sampling {
    /// Every this many steps.
    Steps(u64),
    /// Every this much simulated time [s].
    Interval(Real),
}

/// Which particles are written.
#[derive(Clone, Debug, PartialEq)]
pub enum ParticlePlan {
    /// None.
    None,
    /// Every body.
    All,
    /// These bodies (from the moment they exist).
    Ids(Vec<BodyId>),
}

/// What to write, resolved against the world.
#[derive(Clone, Debug, PartialEq)]
pub struct OutputPlan {
    /// When.
    pub sampling: Sampling,
    /// `walls.csv` columns, in this order (empty: no file).
    pub walls: Vec<WallId>,
    /// `particles.csv` rows.
    pub particles: ParticlePlan,
    /// `energy.csv`.
    pub energy: bool,
    /// `contacts.csv`.
    pub contacts: bool,
    /// `final.csv`.
    pub final_state: bool,
    /// Whether samples are taken while pours settle.
    pub settling: bool,
}

/// A scene ready to run (see [`super::run`]).
pub struct Scene {
    /// The file's `title`, if any.
    pub title: Option<String>,
    /// The file as the user named it.
    pub file: String,
    /// The file's text (copied into the output folder).
    pub text: String,
    /// The world at the start: materials, templates, walls, placed bodies.
    pub world: World,
    /// The stepper.
    pub pipeline: Pipeline,
    /// Pours, in file order.
    pub pours: Vec<PourStage>,
    /// Wall changes of the main phase, by time.
    pub schedule: Vec<WallEvent>,
    /// Simulated time of the main phase [s].
    pub duration: Real,
    /// Base viscous damping rate [1/s] (pours' settling may raise it for a while).
    pub viscous_damping: Real,
    /// Smallest Rayleigh time of the spheres the scene uses [s] (infinite with none).
    pub rayleigh_time: Real,
    /// Outputs.
    pub output: OutputPlan,
    /// Advice about the scene (each names the file and key).
    pub warnings: Vec<String>,
}

impl Scene {
    /// Time step [s].
    pub fn dt(&self) -> Real {
        self.world.params.dt
    }
}
