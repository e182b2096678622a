//! What the VG-100 twin's code implements ([`SPEC`], checked against its definition file),
//! the settings it reads from `[settings]` in SI ([`ShakerConfig`]), and the rig it drives
//! ([`TableRig`]).

use crate::dem::{WallId, World};
use crate::math::{vector, Real, Vector};
use crate::twin::definition::{
    CommandSpec, InstrumentDefinition, ParamKindSpec, ParamSpec, TwinSpec,
};
use crate::units::{Dimension, STANDARD_GRAVITY};

const fn number(d: Option<Dimension>) -> ParamSpec {
    ParamSpec::required(ParamKindSpec::Number(d))
}

const FREQUENCY: &[ParamSpec] = &[number(Some(Dimension::Frequency))];
const ACCELERATION: &[ParamSpec] = &[number(Some(Dimension::Acceleration))];
const TIME: &[ParamSpec] = &[number(Some(Dimension::Time))];
const LENGTH: &[ParamSpec] = &[number(Some(Dimension::Length))];
const VELOCITY: &[ParamSpec] = &[number(Some(Dimension::Velocity))];
const FORCE: &[ParamSpec] = &[number(Some(Dimension::Force))];
const PURE: &[ParamSpec] = &[number(None)];
const BOOL: &[ParamSpec] = &[ParamSpec::required(ParamKindSpec::Bool)];

/// The VG-100 twin as its code implements it; `instruments/vg-100.toml` must match.
pub const SPEC: TwinSpec = TwinSpec {
    twin: "vg-100",
    commands: &[
        CommandSpec::value("source.frequency", FREQUENCY),
        CommandSpec::value("source.level", ACCELERATION),
        CommandSpec::value("control.ramp", PURE),
        CommandSpec::value("schedule.step", ACCELERATION),
        CommandSpec::value("schedule.interval", TIME),
        CommandSpec::value("schedule.maximum", ACCELERATION),
        CommandSpec::value("schedule.state", BOOL),
        CommandSpec::query("schedule.level"),
        CommandSpec::value("schedule.end.contact", BOOL),
        CommandSpec::value("schedule.end.debounce", TIME),
        CommandSpec::value("limit.stroke", LENGTH),
        CommandSpec::value("limit.velocity", VELOCITY),
        CommandSpec::value("limit.force", FORCE),
        CommandSpec::value("limit.tolerance", PURE),
        CommandSpec::action("initiate", &[]),
        CommandSpec::action("abort", &[]),
        CommandSpec::query("abort.reason"),
        CommandSpec::query("shaker.state"),
        CommandSpec::query("measure.level"),
        CommandSpec::query("measure.contact"),
        CommandSpec::query("measure.failure"),
        CommandSpec::query("measure.drive"),
        CommandSpec::value("data.rate", FREQUENCY),
    ],
    settings: &[
        ("rated_force", Some(Dimension::Force)),
        ("armature_mass", Some(Dimension::Mass)),
        ("stroke_max", Some(Dimension::Length)),
        ("velocity_max", Some(Dimension::Velocity)),
        ("frequency", Some(Dimension::Frequency)),
        ("level", Some(Dimension::Acceleration)),
        ("ramp_cycles", None),
        ("shutdown_cycles", None),
        ("tolerance", None),
        ("schedule_step", Some(Dimension::Acceleration)),
        ("schedule_interval", Some(Dimension::Time)),
        ("schedule_maximum", Some(Dimension::Acceleration)),
        ("contact_debounce", Some(Dimension::Time)),
    ],
    channels: &[
        "time",
        "demand",
        "acceleration",
        "displacement",
        "drive",
        "level",
        "contact",
    ],
};

/// Why a definition's settings or a rig cannot make a working shaker.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ShakerSetupError {
    /// A setting of the definition is out of its sensible range.
    #[error("{origin}: settings.{name} = {value} (SI): {rule}")]
    Setting {
        /// The definition's origin (file name).
        origin: String,
        /// The setting.
        name: &'static str,
        /// Its value [SI].
        value: Real,
        /// What it must be.
        rule: &'static str,
    },
    /// A telemetry channel's unit is not one of its dimension's.
    #[error(
        "{origin}: telemetry channel `{channel}`: `{unit}` is not a unit of it; allowed: {allowed}"
    )]
    Channel {
        /// The definition's origin (file name).
        origin: String,
        /// The channel.
        channel: String,
        /// The unit the file names.
        unit: String,
        /// The units allowed.
        allowed: String,
    },
    /// A field of the [`TableRig`] does not fit the world.
    #[error("shaker table rig: {field}: {rule}")]
    Rig {
        /// The field.
        field: &'static str,
        /// What is wrong.
        rule: String,
    },
}

/// The shaker's settings from `[settings]`, SI. See `instruments/vg-100.toml` for what each
/// one is; the defaults below are the shipped file's, used for a setting a definition lacks.
#[derive(Clone, Debug, PartialEq)]
pub struct ShakerConfig {
    /// Rated sine force [N] (default: 445); the top of `LIMit:FORCe`.
    pub rated_force: Real,
    /// Armature mass [kg] (default: 0.5).
    pub armature_mass: Real,
    /// Rated peak (0-pk) stroke [m] (default: 6.35e-3); the top of `LIMit:STROke`.
    pub stroke_max: Real,
    /// Rated peak velocity [m/s] (default: 1.5); the top of `LIMit:VELocity`.
    pub velocity_max: Real,
    /// Power-on frequency [Hz] (default: 20).
    pub frequency: Real,
    /// Power-on level [m/s^2] (default: 0.1 g).
    pub level: Real,
    /// Power-on ramp length [cycles] (default: 3).
    pub ramp_cycles: Real,
    /// Ramp-down length after a limit trips [cycles] (default: 1).
    pub shutdown_cycles: Real,
    /// Power-on abort tolerance [dB] (default: 6).
    pub tolerance: Real,
    /// Power-on schedule step [m/s^2] (default: 0.1 g).
    pub schedule_step: Real,
    /// Power-on schedule interval [s] (default: 10).
    pub schedule_interval: Real,
    /// Power-on schedule maximum [m/s^2] (default: 10 g).
    pub schedule_maximum: Real,
    /// Power-on contact debounce [s] (default: 0.5).
    pub contact_debounce: Real,
}

/// Each setting: name, fallback [SI], whether it must be strictly positive (else >= 0).
const SETTINGS: [(&str, Real, bool); 13] = [
    ("rated_force", 445.0, true),
    ("armature_mass", 0.5, false),
    ("stroke_max", 6.35e-3, true),
    ("velocity_max", 1.5, true),
    ("frequency", 20.0, true),
    ("level", 0.1 * STANDARD_GRAVITY, true),
    ("ramp_cycles", 3.0, true),
    ("shutdown_cycles", 1.0, true),
    ("tolerance", 6.0, true),
    ("schedule_step", 0.1 * STANDARD_GRAVITY, false),
    ("schedule_interval", 10.0, true),
    ("schedule_maximum", 10.0 * STANDARD_GRAVITY, true),
    ("contact_debounce", 0.5, true),
];

/// Each telemetry channel's dimension and its unit in the shipped file.
const CHANNEL_UNITS: [(Option<Dimension>, &str); 7] = [
    (Some(Dimension::Time), "s"),
    (Some(Dimension::Acceleration), "g"),
    (Some(Dimension::Acceleration), "g"),
    (Some(Dimension::Length), "mm"),
    (None, "1"),
    (Some(Dimension::Acceleration), "g"),
    (None, "1"),
];

/// SI value of one unit of a channel: the unit the file names if it is one of the channel's
/// dimension, else the shipped unit.
fn unit_factor(dimension: Option<Dimension>, unit: &str) -> Option<Real> {
    match dimension {
        Some(d) => d.factor(unit),
        None => match unit {
            "1" => Some(1.0),
            "%" => Some(0.01),
            _ => None,
        },
    }
}

/// SI value of one unit of each telemetry channel, in channel order.
pub(crate) fn channel_scale(def: &InstrumentDefinition) -> [Real; 7] {
    let mut scale = [1.0; 7];
    for (k, (dimension, shipped)) in CHANNEL_UNITS.iter().enumerate() {
        let named = def.telemetry.channels.get(k).map(|c| c.unit.as_str());
        scale[k] = named
            .and_then(|u| unit_factor(*dimension, u))
            .or_else(|| unit_factor(*dimension, shipped))
            .unwrap_or(1.0);
    }
    scale
}

/// Whether a setting's value can be used: finite, and above 0 (`positive`) or at least 0.
fn usable(x: Real, positive: bool) -> bool {
    x.is_finite() && if positive { x > 0.0 } else { x >= 0.0 }
}

impl ShakerConfig {
    /// Reads the settings of a definition checked against [`SPEC`]. Never fails: a value the
    /// shaker cannot use is reported by [`ShakerConfig::check`] and replaced by its default
    /// here, so the twin still runs.
    pub fn from_definition(def: &InstrumentDefinition) -> ShakerConfig {
        let v: Vec<Real> = SETTINGS
            .iter()
            .map(|(name, fallback, positive)| {
                def.settings
                    .get(*name)
                    .copied()
                    .filter(|x| usable(*x, *positive))
                    .unwrap_or(*fallback)
            })
            .collect();
        ShakerConfig {
            rated_force: v[0],
            armature_mass: v[1],
            stroke_max: v[2],
            velocity_max: v[3],
            frequency: v[4],
            level: v[5],
            ramp_cycles: v[6],
            shutdown_cycles: v[7],
            tolerance: v[8],
            schedule_step: v[9],
            schedule_interval: v[10],
            schedule_maximum: v[11],
            contact_debounce: v[12],
        }
    }

    /// Checks that a shaker can run from these settings: every one finite, the masses and
    /// the schedule step zero or more, everything else above zero; and that each telemetry
    /// channel's unit is one of its dimension's.
    pub fn check(def: &InstrumentDefinition) -> Result<(), ShakerSetupError> {
        for (k, (dimension, shipped)) in CHANNEL_UNITS.iter().enumerate() {
            if let Some(c) = def.telemetry.channels.get(k) {
                if unit_factor(*dimension, &c.unit).is_none() {
                    return Err(ShakerSetupError::Channel {
                        origin: def.origin.clone(),
                        channel: c.name.clone(),
                        unit: c.unit.clone(),
                        allowed: match dimension {
                            Some(d) => d.allowed(),
                            None => format!("1, % (shipped: {shipped})"),
                        },
                    });
                }
            }
        }
        for (name, fallback, positive) in SETTINGS {
            let value = def.settings.get(name).copied().unwrap_or(fallback);
            if !usable(value, positive) {
                return Err(ShakerSetupError::Setting {
                    origin: def.origin.clone(),
                    name,
                    value,
                    rule: if positive {
                        "must be a finite number above 0"
                    } else {
                        "must be a finite number, 0 or more"
                    },
                });
            }
        }
        Ok(())
    }
}

/// What the shaker moves and senses in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct TableRig {
    /// Walls mounted on the table, moved with it along [`TableRig::axis`] every DEM step: the
    /// column's bottom and top end caps. Only their component along the axis is written, so
    /// another twin may move them across it (the crosshead holds the top cap in z).
    pub table: Vec<WallId>,
    /// Direction of the table's motion, horizontal (default: x); the shaker normalises it
    /// (a zero vector is read as x).
    pub axis: Vector,
    /// The contact sensor: the column's top cap (`MEASure:CONTact?`, the contact end).
    pub top_cap: WallId,
    /// Mass of the fixture moved with the table and the armature [kg] (default: 0).
    pub payload_mass: Real,
}

impl TableRig {
    /// A table carrying `bottom` and `top` end caps, moving along x, no payload.
    pub fn new(bottom: WallId, top: WallId) -> TableRig {
        TableRig {
            table: vec![bottom, top],
            axis: vector(1.0, 0.0, 0.0),
            top_cap: top,
            payload_mass: 0.0,
        }
    }

    /// The unit axis (x when the axis given is zero or not finite).
    pub(crate) fn unit_axis(&self) -> Vector {
        let n = self.axis.norm();
        if n.is_finite() && n > 0.0 {
            self.axis / n
        } else {
            vector(1.0, 0.0, 0.0)
        }
    }

    /// Checks the rig against the world it will act on: the walls exist, the axis is a
    /// direction perpendicular to gravity, the payload mass is zero or more.
    pub fn check(&self, world: &World) -> Result<(), ShakerSetupError> {
        for (field, id) in self
            .table
            .iter()
            .map(|id| ("table", id))
            .chain(std::iter::once(("top_cap", &self.top_cap)))
        {
            if id.0 as usize >= world.walls.len() {
                return Err(ShakerSetupError::Rig {
                    field,
                    rule: format!(
                        "wall {} is not in the world (it has {} walls)",
                        id.0,
                        world.walls.len()
                    ),
                });
            }
        }
        let n = self.axis.norm();
        let g = world.params.gravity;
        if !(n.is_finite() && n > 0.0) || self.axis.dot(&g).abs() > 1e-9 * n * g.norm() {
            return Err(ShakerSetupError::Rig {
                field: "axis",
                rule: format!(
                    "must be a direction perpendicular to gravity, not {:?}",
                    self.axis
                ),
            });
        }
        if !(self.payload_mass.is_finite() && self.payload_mass >= 0.0) {
            return Err(ShakerSetupError::Rig {
                field: "payload_mass",
                rule: format!("must be 0 kg or more, not {} kg", self.payload_mass),
            });
        }
        Ok(())
    }
}
