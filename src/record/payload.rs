//! The records a run hands the recorder besides instrument traffic: log lines, engine
//! statistics and particle snapshots. Plain data, independent of the DEM types, so that
//! `record` depends on nothing else in the crate.

/// Severity of a procedure log line, numbered as Foxglove's `foxglove.LogLevel` (0 is
/// "unknown" there and never written).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum LogLevel {
    /// Detail for debugging (Foxglove level 1).
    Debug,
    /// Normal progress (2).
    Info,
    /// Something unexpected that the run survives (3).
    Warning,
    /// A step failed (4).
    Error,
    /// The run cannot go on (5).
    Fatal,
}

impl LogLevel {
    /// The Foxglove level number (1..=5).
    pub fn foxglove(self) -> u8 {
        match self {
            LogLevel::Debug => 1,
            LogLevel::Info => 2,
            LogLevel::Warning => 3,
            LogLevel::Error => 4,
            LogLevel::Fatal => 5,
        }
    }

    /// The level with Foxglove number `n`, if there is one (0, "unknown", is not).
    pub fn from_foxglove(n: u64) -> Option<LogLevel> {
        Some(match n {
            1 => LogLevel::Debug,
            2 => LogLevel::Info,
            3 => LogLevel::Warning,
            4 => LogLevel::Error,
            5 => LogLevel::Fatal,
            _ => return None,
        })
    }
}

/// Engine statistics of one DEM step, for `/dem/stats`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StatsRecord {
    /// Step number since the start.
    pub step: u64,
    /// Time step [s].
    pub dt: f64,
    /// Total kinetic energy, translational plus rotational [J].
    pub kinetic_energy: f64,
    /// Sphere-sphere contacts.
    pub contacts: u64,
    /// Sphere-wall contacts.
    pub wall_contacts: u64,
    /// Largest overlap of any contact [m].
    pub max_overlap: f64,
    /// The same overlap over the smaller radius of its pair [-].
    pub max_overlap_fraction: f64,
    /// Bodies (clumps) in the world.
    pub bodies: u64,
    /// Spheres in the world.
    pub spheres: u64,
}

/// The particles (and walls) at one instant, for `/dem/particles` (a Foxglove scene),
/// `/dem/bodies`, `/dem/walls` and `/dem/contacts`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleSnapshot {
    /// Sphere centres [m].
    pub positions: Vec<[f64; 3]>,
    /// Sphere radii [m], one per position.
    pub radii: Vec<f64>,
    /// Index of each sphere's body in `body_positions`, one per position.
    pub body: Vec<u32>,
    /// Body centres of mass [m].
    pub body_positions: Vec<[f64; 3]>,
    /// Body orientations as unit quaternions (x, y, z, w) [-], one per body.
    pub body_orientations: Vec<[f64; 4]>,
    /// Index of each body's template in `templates`, one per body (empty: not recorded).
    pub body_template: Vec<u32>,
    /// The body templates (shapes) the bodies are made from.
    pub templates: Vec<TemplateSnapshot>,
    /// The walls.
    pub walls: Vec<WallSnapshot>,
    /// The touching contacts, each with its force.
    pub contacts: Vec<ContactSnapshot>,
}

/// A body template (a particle shape) in a [`ParticleSnapshot`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TemplateSnapshot {
    /// The shape's name, e.g. `z`, `rod`.
    pub name: String,
    /// Spheres in the body frame (centre of mass at the origin, principal axes): centre x,
    /// y, z and radius [m].
    pub spheres: Vec<[f64; 4]>,
    /// Volume of the union of the spheres [m^3].
    pub volume: f64,
    /// Mass [kg].
    pub mass: f64,
}

/// One touching contact in a [`ParticleSnapshot`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContactSnapshot {
    /// The first body's index.
    pub body: u32,
    /// The first sphere's index within its body.
    pub sphere: u32,
    /// The other body's index, or for a wall contact the wall's index in `walls`.
    pub other: u32,
    /// The other sphere's index within its body; `None` for a wall contact.
    pub other_sphere: Option<u32>,
    /// Contact point [m].
    pub point: [f64; 3],
    /// Unit normal from the first sphere towards the other side [-].
    pub normal: [f64; 3],
    /// Overlap [m].
    pub overlap: f64,
    /// Normal force [N] (>= 0, pushing the first sphere along `-normal`).
    pub normal_force: f64,
    /// Tangential force on the first sphere [N].
    pub tangential_force: [f64; 3],
}

/// One wall in a [`ParticleSnapshot`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WallSnapshot {
    /// Wall name, e.g. `platen`.
    pub name: String,
    /// Kind, e.g. `plane`, `cylinder`, `half-cylinder`.
    pub kind: String,
    /// A point of the wall: a plane's origin, a cylinder's axis point [m].
    pub origin: [f64; 3],
    /// Whether it takes part in contacts.
    pub active: bool,
    /// Total force of the particles on it [N].
    pub force: [f64; 3],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_number_as_foxglove_and_back() {
        for (level, n) in [
            (LogLevel::Debug, 1),
            (LogLevel::Info, 2),
            (LogLevel::Warning, 3),
            (LogLevel::Error, 4),
            (LogLevel::Fatal, 5),
        ] {
            assert_eq!(level.foxglove(), n);
            assert_eq!(LogLevel::from_foxglove(u64::from(n)), Some(level));
        }
        assert_eq!(LogLevel::from_foxglove(0), None);
        assert_eq!(LogLevel::from_foxglove(6), None);
    }
}
