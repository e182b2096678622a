//! What the Instron twin's code implements ([`SPEC`], checked against its definition file)
//! and the settings it reads from `[settings]`, in SI ([`FrameConfig`]).

use thiserror::Error;

use crate::math::Real;
use crate::twin::definition::{
    CommandSpec, InstrumentDefinition, ParamKind, ParamKindSpec, ParamSpec, TwinSpec,
};
use crate::units::Dimension;

const fn number(d: Dimension) -> ParamSpec {
    ParamSpec::required(ParamKindSpec::Number(Some(d)))
}

const LENGTH: &[ParamSpec] = &[number(Dimension::Length)];
const FORCE: &[ParamSpec] = &[number(Dimension::Force)];
const PERCENT: &[ParamSpec] = &[ParamSpec::required(ParamKindSpec::Number(None))];
const KEYWORD: &[ParamSpec] = &[ParamSpec::required(ParamKindSpec::Keyword)];
const OPTIONAL_KEYWORD: &[ParamSpec] = &[ParamSpec::optional(ParamKindSpec::Keyword)];

/// Number of load-cell slots (`capacity_1` .. `capacity_6`).
pub const CAPACITY_SLOTS: usize = 6;

/// The Instron twin as its code implements it; `instruments/instron-5800.toml` must match.
pub const SPEC: TwinSpec = TwinSpec {
    twin: "instron-5800",
    commands: &[
        CommandSpec::query("frame.state"),
        CommandSpec::action("frame.unlock", &[]),
        CommandSpec::action("frame.return", &[]),
        CommandSpec::action("test.start", &[]),
        CommandSpec::action("test.stop", &[]),
        CommandSpec::query("test.reason"),
        CommandSpec::value("test.end.extension", LENGTH),
        CommandSpec::value("test.end.strain", PERCENT),
        CommandSpec::value("test.end.load", FORCE),
        CommandSpec::value("test.end.drop", PERCENT),
        CommandSpec::value("test.end.drop.minimum", FORCE),
        CommandSpec::value(
            "test.end.contact",
            &[ParamSpec::required(ParamKindSpec::Bool)],
        ),
        CommandSpec::action("test.end.clear", OPTIONAL_KEYWORD),
        CommandSpec::value("limit.load", FORCE),
        CommandSpec::value("limit.extension.upper", LENGTH),
        CommandSpec::value("limit.extension.lower", LENGTH),
        CommandSpec::action("limit.clear", OPTIONAL_KEYWORD),
        CommandSpec::value("crosshead.speed", &[number(Dimension::Velocity)]),
        CommandSpec::value("crosshead.direction", KEYWORD),
        CommandSpec::query("crosshead.position"),
        CommandSpec::action("crosshead.move.absolute", LENGTH),
        CommandSpec::action("crosshead.move.relative", LENGTH),
        CommandSpec::action("crosshead.stop", &[]),
        CommandSpec::value("lcell.capacity", FORCE),
        CommandSpec::action("lcell.balance", &[]),
        CommandSpec::action("extension.zero", &[]),
        CommandSpec::action("strain.reset", &[]),
        CommandSpec::value("gauge.length", LENGTH),
        CommandSpec::value("specimen.diameter", LENGTH),
        CommandSpec::value("fixture", KEYWORD),
        CommandSpec::value("data.rate", &[number(Dimension::Frequency)]),
        CommandSpec::query("measure.load"),
        CommandSpec::query("measure.extension"),
        CommandSpec::query("measure.strain"),
        CommandSpec::query("measure.stress"),
        CommandSpec::query("measure.time"),
        CommandSpec::query("measure.contact"),
        CommandSpec::query("measure.peak"),
    ],
    settings: &[
        ("travel_lower", Some(Dimension::Length)),
        ("travel_upper", Some(Dimension::Length)),
        ("return_speed", Some(Dimension::Velocity)),
        ("caution_timeout", Some(Dimension::Time)),
        ("contact_debounce", Some(Dimension::Time)),
        ("overload", None),
        ("capacity_1", Some(Dimension::Force)),
        ("capacity_2", Some(Dimension::Force)),
        ("capacity_3", Some(Dimension::Force)),
        ("capacity_4", Some(Dimension::Force)),
        ("capacity_5", Some(Dimension::Force)),
        ("capacity_6", Some(Dimension::Force)),
    ],
    channels: &["time", "extension", "load", "strain", "stress", "contact"],
};

/// The channels' dimensions and default units, in [`SPEC`] order (`None`: a pure number).
const CHANNEL_UNITS: [(Option<Dimension>, &str, Real); 6] = [
    (Some(Dimension::Time), "s", 1.0),
    (Some(Dimension::Length), "mm", 1e-3),
    (Some(Dimension::Force), "N", 1.0),
    (None, "%", 0.01),
    (Some(Dimension::Pressure), "kPa", 1e3),
    (None, "1", 1.0),
];

/// A setting that makes no sense for a frame (the file parsed, but the frame could not run
/// from it).
#[derive(Clone, Debug, PartialEq, Error)]
#[error("{origin}: {key}: {message}")]
pub struct SettingsError {
    /// Where the definition came from.
    pub origin: String,
    /// The key, e.g. `settings.return_speed`.
    pub key: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

/// The definition's settings and power-on values, in SI.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameConfig {
    /// Lowest crosshead position the frame reaches [m] (default: 0).
    pub travel_lower: Real,
    /// Highest crosshead position the frame reaches [m] (default: 1.079).
    pub travel_upper: Real,
    /// Speed of `FRAMe:RETurn` [m/s] (default: 1000 mm/min).
    pub return_speed: Real,
    /// READY falls back to SETUP after this long without `TEST:STARt` [s] (default: 2).
    pub caution_timeout: Real,
    /// Loss of contact that ends a test with `TEST:END:CONTact ON` [s] (default: 0.01).
    pub contact_debounce: Real,
    /// Overload trip level as a fraction of the cell's capacity [-] (default: 1.1).
    pub overload: Real,
    /// The cells that can be fitted [N], ascending, empty slots left out.
    pub capacities: Vec<Real>,
    /// Power-on crosshead speed [m/s] (the `crosshead.speed` default, else 5 mm/min).
    pub speed: Real,
    /// Power-on gauge length [m] (the `gauge.length` default, else 100 mm).
    pub gauge_length: Real,
    /// Power-on specimen diameter [m] (the `specimen.diameter` default, else 50 mm).
    pub diameter: Real,
    /// Power-on minimum peak of the drop criterion [N] (the default of
    /// `test.end.drop.minimum`, else 1 N).
    pub drop_minimum: Real,
    /// Power-on sample rate [Hz] (the telemetry block's `rate`).
    pub rate: Real,
    /// SI value of one unit of each telemetry channel, in channel order (the channel's unit
    /// when it is one of its dimension's units, else the default unit: s, mm, N, %, kPa, 1).
    pub channel_scale: [Real; 6],
}

impl FrameConfig {
    /// Reads the settings of a definition checked against [`SPEC`]. Never fails: a value a
    /// frame cannot use is kept as written and reported by [`FrameConfig::check`].
    pub fn from_definition(def: &InstrumentDefinition) -> FrameConfig {
        let s = |name: &str, fallback: Real| def.settings.get(name).copied().unwrap_or(fallback);
        let mut capacities: Vec<Real> = (1..=CAPACITY_SLOTS)
            .map(|k| s(&format!("capacity_{k}"), 0.0))
            .filter(|c| *c > 0.0 && c.is_finite())
            .collect();
        capacities.sort_by(Real::total_cmp);
        capacities.dedup();
        let mut channel_scale = [1.0; 6];
        for (k, (dimension, _, fallback)) in CHANNEL_UNITS.iter().enumerate() {
            let unit = def.telemetry.channels.get(k).map(|c| c.unit.as_str());
            channel_scale[k] = unit
                .and_then(|u| match dimension {
                    Some(d) => d.factor(u),
                    None => match u {
                        "1" => Some(1.0),
                        "%" => Some(0.01),
                        _ => None,
                    },
                })
                .unwrap_or(*fallback);
        }
        FrameConfig {
            travel_lower: s("travel_lower", 0.0),
            travel_upper: s("travel_upper", 1.079),
            return_speed: s("return_speed", 1e3 * 1e-3 / 60.0),
            caution_timeout: s("caution_timeout", 2.0),
            contact_debounce: s("contact_debounce", 0.01),
            overload: s("overload", 1.1),
            capacities,
            speed: param_default(def, "crosshead.speed").unwrap_or(5e-3 / 60.0),
            gauge_length: param_default(def, "gauge.length").unwrap_or(0.1),
            diameter: param_default(def, "specimen.diameter").unwrap_or(0.05),
            drop_minimum: param_default(def, "test.end.drop.minimum").unwrap_or(1.0),
            rate: def.telemetry.rate,
            channel_scale,
        }
    }

    /// Checks that a frame can run from these settings: a travel range, positive return
    /// speed, caution timeout and overload level, a non-negative debounce, at least one load
    /// cell, and channel units of the channels' dimensions.
    pub fn check(def: &InstrumentDefinition) -> Result<(), SettingsError> {
        let c = FrameConfig::from_definition(def);
        let fail = |key: &str, message: String| {
            Err(SettingsError {
                origin: def.origin.clone(),
                key: key.to_string(),
                message,
            })
        };
        if !above(c.travel_upper, c.travel_lower) {
            return fail(
                "settings.travel_upper",
                "the travel's upper end must lie above its lower end".into(),
            );
        }
        if !above(c.return_speed, 0.0) {
            return fail("settings.return_speed", "must be above 0".into());
        }
        if !above(c.caution_timeout, 0.0) {
            return fail("settings.caution_timeout", "must be above 0".into());
        }
        if !(above(c.contact_debounce, 0.0) || c.contact_debounce == 0.0) {
            return fail("settings.contact_debounce", "must be 0 or more".into());
        }
        if !above(c.overload, 0.0) {
            return fail(
                "settings.overload",
                "must be above 0 % of the capacity".into(),
            );
        }
        if c.capacities.is_empty() {
            return fail(
                "settings.capacity_1",
                "every load-cell slot is empty; fit at least one cell (capacity above 0 N)".into(),
            );
        }
        for (k, (dimension, default, _)) in CHANNEL_UNITS.iter().enumerate() {
            let Some(channel) = def.telemetry.channels.get(k) else {
                continue;
            };
            let known = match dimension {
                Some(d) => d.factor(&channel.unit).is_some(),
                None => matches!(channel.unit.as_str(), "1" | "%"),
            };
            if !known {
                return fail(
                    &format!("telemetry.channels[{k}].unit"),
                    format!(
                        "`{}` is not a unit of the {} channel; allowed: {}",
                        channel.unit,
                        channel.name,
                        match dimension {
                            Some(d) => d.allowed(),
                            None => format!("1, % (default {default})"),
                        }
                    ),
                );
            }
        }
        Ok(())
    }
}

/// `x > y`, false for NaN (settings are checked so that a NaN never passes).
fn above(x: Real, y: Real) -> bool {
    x > y
}

/// The `default` of a command's first (numeric) parameter [SI].
fn param_default(def: &InstrumentDefinition, id: &str) -> Option<Real> {
    let command = def.commands.iter().find(|c| c.id == id)?;
    match command.params.first()?.kind {
        ParamKind::Number { default, .. } => default,
        _ => None,
    }
}
