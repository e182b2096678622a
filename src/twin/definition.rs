//! Instrument definition files: what a twin is, says and streams, as data.
//!
//! Each twin has one TOML file under `instruments/` (built into the binary as its default,
//! overridable with a file of the same schema). It reads like a spec sheet:
//!
//! ```toml
//! twin = "instron-5800"                 # which twin this file is for
//!
//! [identity]                            # the *IDN? reply: manufacturer,model,serial,firmware
//! manufacturer = "granlab"
//! model = "INSTRON-5800-TWIN"
//! serial = "5800-0001"
//! firmware = "0.1.0"
//!
//! [telemetry]                           # the acquisition: rate and channels, in order
//! rate = "100 Hz"                       # default rate; min_rate and max_rate bound DATA:RATE
//! min_rate = "1 Hz"
//! max_rate = "1 kHz"
//! channels = [
//!   { name = "time", unit = "s", doc = "simulation time" },
//!   { name = "load", unit = "N", doc = "load-cell reading, compression negative" },
//! ]
//!
//! [settings]                            # configuration values the twin uses, with units
//! speed_max = "1000 mm/min"
//!
//! [[command]]                           # one per command
//! id = "crosshead.speed"                # the id the code knows it by
//! header = "CROSshead:SPEed"            # SCPI notation: short form in capitals, [optional]
//! set = true                            # `CROS:SPE 5 MM/MIN` is accepted
//! query = true                          # `CROS:SPE?` is accepted and replies
//! doc = "Crosshead speed of moves."
//! reply = "the speed in mm/min"
//! params = [
//!   { name = "speed", kind = "number", dimension = "velocity", unit = "mm/min",
//!     min = "0.001 mm/min", max = "1000 mm/min" },
//! ]
//! ```
//!
//! Parameter kinds: `number` (with `dimension`, one of [`Dimension::name`] or `"none"`, its
//! wire `unit`, and `min`/`max`/`default` written with units; a bare number on the wire is in
//! the wire unit, a suffix is converted; `MIN`, `MAX`, `DEF` are accepted), `integer`
//! (`min`, `max`), `keyword` (`choices` in SCPI notation, `"COMPression"`), `bool`
//! (`ON|OFF|1|0`) and `string` (quoted). Parameters marked `optional = true` may be left out
//! (the code then sees fewer values).
//!
//! **File and code must agree.** The code of each twin declares a [`TwinSpec`]: the command ids
//! it implements with their forms and parameter kinds, the settings it reads with their
//! dimensions, and the telemetry channels it produces. Loading a file checks it against that
//! spec: a command or setting the code does not know, or one the file leaves out, or a
//! parameter of another kind, is an error naming the file, line and key. So a shipped file and
//! the code can never drift apart unnoticed (a test loads every shipped file).

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::input::{parse_toml, InputError, Quantity, Source};
use crate::math::Real;
use crate::protocol::{HeaderPattern, HeaderTable};
use crate::units::Dimension;

/// An error in an instrument definition file: file, line, column, key path, value, and why.
pub type DefinitionError = InputError;

/// What the code of a twin implements; a definition file must match it.
#[derive(Clone, Copy, Debug)]
pub struct TwinSpec {
    /// The twin's name as files write it (`"instron-5800"`).
    pub twin: &'static str,
    /// The commands, by id.
    pub commands: &'static [CommandSpec],
    /// The settings read from `[settings]`, with their dimensions (`None`: a bare number).
    pub settings: &'static [(&'static str, Option<Dimension>)],
    /// The telemetry channels, in order.
    pub channels: &'static [&'static str],
}

/// One command as the code implements it.
#[derive(Clone, Copy, Debug)]
pub struct CommandSpec {
    /// Stable id (`"crosshead.speed"`).
    pub id: &'static str,
    /// Accepts the set (non-query) form.
    pub set: bool,
    /// Accepts the query form.
    pub query: bool,
    /// Parameter kinds of the set form, in order (queries take none).
    pub params: &'static [ParamSpec],
}

impl CommandSpec {
    /// A setting: set and query forms, the set form taking `params`.
    pub const fn value(id: &'static str, params: &'static [ParamSpec]) -> CommandSpec {
        CommandSpec {
            id,
            set: true,
            query: true,
            params,
        }
    }

    /// A query only, without parameters.
    pub const fn query(id: &'static str) -> CommandSpec {
        CommandSpec {
            id,
            set: false,
            query: true,
            params: &[],
        }
    }

    /// An action: a set form taking `params`, no query form.
    pub const fn action(id: &'static str, params: &'static [ParamSpec]) -> CommandSpec {
        CommandSpec {
            id,
            set: true,
            query: false,
            params,
        }
    }
}

/// A parameter as the code expects it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamSpec {
    /// Its kind.
    pub kind: ParamKindSpec,
    /// Whether it may be left out.
    pub optional: bool,
}

/// Parameter kinds, as the code sees them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamKindSpec {
    /// A number of a dimension (`None`: dimensionless).
    Number(Option<Dimension>),
    /// An integer.
    Integer,
    /// One of a list of keywords.
    Keyword,
    /// ON/OFF.
    Bool,
    /// A quoted string.
    Text,
}

impl ParamSpec {
    /// A required parameter.
    pub const fn required(kind: ParamKindSpec) -> ParamSpec {
        ParamSpec {
            kind,
            optional: false,
        }
    }

    /// An optional parameter.
    pub const fn optional(kind: ParamKindSpec) -> ParamSpec {
        ParamSpec {
            kind,
            optional: true,
        }
    }
}

/// A parsed, checked instrument definition. All values SI.
#[derive(Clone, Debug)]
pub struct InstrumentDefinition {
    /// The twin's name (`"instron-5800"`).
    pub twin: String,
    /// The `*IDN?` fields.
    pub identity: Identity,
    /// The commands, in file order.
    pub commands: Vec<CommandDef>,
    /// The acquisition.
    pub telemetry: TelemetryDef,
    /// `[settings]`, SI, by name.
    pub settings: BTreeMap<String, Real>,
    /// Where it came from: a file name, or `built-in instruments/<file>`.
    pub origin: String,
    /// The text as read (kept for recordings, so a run can be reproduced).
    pub text: String,
    table: HeaderTable<usize>,
}

/// The `*IDN?` fields.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Identity {
    /// Manufacturer.
    pub manufacturer: String,
    /// Model.
    pub model: String,
    /// Serial number.
    pub serial: String,
    /// Firmware version.
    pub firmware: String,
}

impl Identity {
    /// The `*IDN?` reply: `manufacturer,model,serial,firmware`.
    pub fn idn(&self) -> String {
        format!(
            "{},{},{},{}",
            self.manufacturer, self.model, self.serial, self.firmware
        )
    }
}

/// One command of a definition.
#[derive(Clone, Debug)]
pub struct CommandDef {
    /// Stable id the code knows it by.
    pub id: String,
    /// The header pattern.
    pub header: HeaderPattern,
    /// Accepts the set form.
    pub set: bool,
    /// Accepts the query form.
    pub query: bool,
    /// Parameters of the set form.
    pub params: Vec<ParamDef>,
    /// What it does.
    pub doc: String,
    /// What the query replies, in words.
    pub reply: Option<String>,
}

/// One parameter of a command.
#[derive(Clone, Debug)]
pub struct ParamDef {
    /// Name, for messages and docs.
    pub name: String,
    /// Kind and range.
    pub kind: ParamKind,
    /// Whether it may be left out.
    pub optional: bool,
}

/// A parameter's kind and allowed values.
#[derive(Clone, Debug)]
pub enum ParamKind {
    /// A number; `min`, `max`, `default` in SI.
    Number {
        /// Dimension (`None`: dimensionless).
        dimension: Option<Dimension>,
        /// Unit of bare numbers on the wire and of replies.
        unit: String,
        /// SI value of one wire unit.
        factor: Real,
        /// Smallest allowed value [SI].
        min: Real,
        /// Largest allowed value [SI].
        max: Real,
        /// Value of `DEF` [SI], if any.
        default: Option<Real>,
    },
    /// An integer in `min..=max`.
    Integer {
        /// Smallest allowed.
        min: i64,
        /// Largest allowed.
        max: i64,
    },
    /// One of the keywords (SCPI notation, e.g. `COMPression`).
    Keyword {
        /// Allowed keywords as patterns.
        choices: Vec<HeaderPattern>,
    },
    /// ON/OFF/1/0.
    Bool,
    /// A quoted string.
    Text,
}

impl ParamKind {
    fn spec(&self) -> ParamKindSpec {
        match self {
            ParamKind::Number { dimension, .. } => ParamKindSpec::Number(*dimension),
            ParamKind::Integer { .. } => ParamKindSpec::Integer,
            ParamKind::Keyword { .. } => ParamKindSpec::Keyword,
            ParamKind::Bool => ParamKindSpec::Bool,
            ParamKind::Text => ParamKindSpec::Text,
        }
    }
}

/// The acquisition of a twin.
#[derive(Clone, Debug)]
pub struct TelemetryDef {
    /// Default sample rate [Hz].
    pub rate: Real,
    /// Lowest settable rate [Hz].
    pub min_rate: Real,
    /// Highest settable rate [Hz].
    pub max_rate: Real,
    /// Channels in order.
    pub channels: Vec<ChannelDef>,
}

/// One telemetry channel.
#[derive(Clone, Debug, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelDef {
    /// Name (`"load"`).
    pub name: String,
    /// Unit of its values (`"N"`; `"1"` for a pure number).
    pub unit: String,
    /// What it is.
    #[serde(default)]
    pub doc: String,
}

impl InstrumentDefinition {
    /// Parses definition text (`origin` names it in errors) and checks it against `spec`.
    pub fn parse(
        origin: &str,
        text: &str,
        spec: &TwinSpec,
    ) -> Result<InstrumentDefinition, DefinitionError> {
        let (file, source) = parse_toml::<DefinitionFile>(origin, text)?;
        build(file, &source, spec)
    }

    /// Reads and checks a definition file.
    pub fn read(
        path: &std::path::Path,
        spec: &TwinSpec,
    ) -> Result<InstrumentDefinition, DefinitionError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| InputError {
            file: name.clone(),
            location: None,
            path: String::new(),
            value: None,
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&name, &text, spec)
    }

    /// The command a program unit's header names: its index in [`Self::commands`].
    pub fn lookup(
        &self,
        unit: &crate::protocol::ProgramUnit,
    ) -> Result<&CommandDef, crate::protocol::ScpiError> {
        self.table
            .lookup(unit)
            .map(|(&index, _)| &self.commands[index])
    }

    /// The command with id `id` (a programming error if there is none: the spec check
    /// guarantees every id the code declares).
    pub fn command(&self, id: &str) -> &CommandDef {
        self.commands
            .iter()
            .find(|c| c.id == id)
            .unwrap_or_else(|| panic!("command {id} not in the definition"))
    }

    /// Setting `name` [SI] (a programming error if the spec does not declare it).
    pub fn setting(&self, name: &str) -> Real {
        *self
            .settings
            .get(name)
            .unwrap_or_else(|| panic!("setting {name} not in the definition"))
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DefinitionFile {
    twin: String,
    identity: Identity,
    telemetry: TelemetryFile,
    #[serde(default)]
    settings: BTreeMap<String, Quantity>,
    #[serde(default, rename = "command")]
    commands: Vec<CommandFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TelemetryFile {
    rate: Quantity,
    min_rate: Quantity,
    max_rate: Quantity,
    channels: Vec<ChannelDef>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CommandFile {
    id: String,
    header: String,
    #[serde(default)]
    set: bool,
    #[serde(default)]
    query: bool,
    doc: String,
    #[serde(default)]
    reply: Option<String>,
    #[serde(default)]
    params: Vec<ParamFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParamFile {
    name: String,
    kind: ParamKindName,
    #[serde(default)]
    dimension: Option<String>,
    #[serde(default)]
    unit: Option<String>,
    #[serde(default)]
    min: Option<Quantity>,
    #[serde(default)]
    max: Option<Quantity>,
    #[serde(default)]
    default: Option<Quantity>,
    #[serde(default)]
    choices: Vec<String>,
    #[serde(default)]
    optional: bool,
    #[serde(default)]
    #[allow(dead_code)]
    doc: String,
}

#[derive(Debug, Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum ParamKindName {
    Number,
    Integer,
    Keyword,
    Bool,
    String,
}

/// The SI factor of a dimensionless wire unit.
fn dimensionless_factor(unit: &str) -> Option<Real> {
    match unit {
        "1" => Some(1.0),
        "%" => Some(0.01),
        _ => None,
    }
}

fn quantity(
    q: &Quantity,
    dimension: Option<Dimension>,
    source: &Source,
    path: &str,
) -> Result<Real, DefinitionError> {
    let value = match (q, dimension) {
        (Quantity::Number(x), _) => Ok(*x),
        (q, Some(d)) => q.to_si(d).map_err(|e| e.to_string()),
        (Quantity::Text(t), None) => t
            .trim()
            .strip_suffix('%')
            .and_then(|n| n.trim().parse::<Real>().ok())
            .map(|x| x * 0.01)
            .ok_or_else(|| format!("`{t}` is not a pure number; write a number or \"<n> %\"")),
    };
    match value {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) => Err(source.error(path, "not a finite number")),
        Err(message) => Err(source.error(path, message)),
    }
}

fn build(
    file: DefinitionFile,
    source: &Source,
    spec: &TwinSpec,
) -> Result<InstrumentDefinition, DefinitionError> {
    if file.twin != spec.twin {
        return Err(source.error(
            "twin",
            format!("this file is for `{}`; expected `{}`", file.twin, spec.twin),
        ));
    }
    // Telemetry.
    let t = &file.telemetry;
    let f = Some(Dimension::Frequency);
    let rate = quantity(&t.rate, f, source, "telemetry.rate")?;
    let min_rate = quantity(&t.min_rate, f, source, "telemetry.min_rate")?;
    let max_rate = quantity(&t.max_rate, f, source, "telemetry.max_rate")?;
    if !(min_rate > 0.0 && min_rate <= rate && rate <= max_rate) {
        return Err(source.error(
            "telemetry.rate",
            format!(
                "rates must satisfy 0 < min_rate <= rate <= max_rate (here {min_rate} Hz, \
                 {rate} Hz, {max_rate} Hz)"
            ),
        ));
    }
    let names: Vec<&str> = t.channels.iter().map(|c| c.name.as_str()).collect();
    if names != spec.channels {
        return Err(source.error(
            "telemetry.channels",
            format!(
                "the {} twin streams the channels {} in this order; the file lists {}",
                spec.twin,
                spec.channels.join(", "),
                names.join(", ")
            ),
        ));
    }
    // Settings: exactly the spec's, each in its dimension.
    let mut settings = BTreeMap::new();
    for (name, q) in &file.settings {
        let path = format!("settings.{name}");
        let Some((_, dimension)) = spec.settings.iter().find(|s| s.0 == name) else {
            let known: Vec<&str> = spec.settings.iter().map(|s| s.0).collect();
            return Err(source.error(
                &path,
                format!(
                    "unknown setting; the {} twin reads: {}",
                    spec.twin,
                    known.join(", ")
                ),
            ));
        };
        settings.insert(name.clone(), quantity(q, *dimension, source, &path)?);
    }
    for (name, _) in spec.settings {
        if !settings.contains_key(*name) {
            return Err(source.error(
                &format!("settings.{name}"),
                "missing; the twin needs this setting",
            ));
        }
    }
    // Commands: exactly the spec's ids, forms and parameter kinds.
    let mut commands = Vec::new();
    let mut table = HeaderTable::new();
    for (i, c) in file.commands.iter().enumerate() {
        let path = format!("command[{i}]");
        let Some(cs) = spec.commands.iter().find(|s| s.id == c.id) else {
            let known: Vec<&str> = spec.commands.iter().map(|s| s.id).collect();
            return Err(source.error(
                &format!("{path}.id"),
                format!(
                    "the {} twin implements no such command; its commands: {}",
                    spec.twin,
                    known.join(", ")
                ),
            ));
        };
        if commands.iter().any(|d: &CommandDef| d.id == c.id) {
            return Err(source.error(&format!("{path}.id"), "listed twice"));
        }
        if c.set != cs.set || c.query != cs.query {
            return Err(source.error(
                &path,
                format!(
                    "forms disagree with the code: the file says set = {}, query = {}; the \
                     twin implements set = {}, query = {}",
                    c.set, c.query, cs.set, cs.query
                ),
            ));
        }
        let header = HeaderPattern::new(&c.header)
            .map_err(|e| source.error(&format!("{path}.header"), e.reason))?;
        let mut params = Vec::new();
        for (k, p) in c.params.iter().enumerate() {
            params.push(param(p, source, &format!("{path}.params[{k}]"))?);
        }
        let kinds: Vec<ParamSpec> = params
            .iter()
            .map(|p| ParamSpec {
                kind: p.kind.spec(),
                optional: p.optional,
            })
            .collect();
        if kinds != cs.params {
            return Err(source.error(
                &format!("{path}.params"),
                format!(
                    "parameters disagree with the code: the twin expects {}",
                    describe_params(cs.params)
                ),
            ));
        }
        for (j, earlier) in commands.iter().enumerate() {
            if let Some(written) = clash(&earlier.header, &header) {
                return Err(source.error(
                    &format!("{path}.header"),
                    format!(
                        "`{written}` would match both this header and command[{j}]'s `{}`; \
                         make the short forms differ",
                        earlier.header.as_str()
                    ),
                ));
            }
        }
        table.insert(header.clone(), commands.len());
        commands.push(CommandDef {
            id: c.id.clone(),
            header,
            set: c.set,
            query: c.query,
            params,
            doc: c.doc.clone(),
            reply: c.reply.clone(),
        });
    }
    for cs in spec.commands {
        if !commands.iter().any(|c| c.id == cs.id) {
            return Err(source.error(
                "command",
                format!(
                    "command `{}` is implemented by the twin but missing here",
                    cs.id
                ),
            ));
        }
    }
    Ok(InstrumentDefinition {
        twin: file.twin,
        identity: file.identity,
        commands,
        telemetry: TelemetryDef {
            rate,
            min_rate,
            max_rate,
            channels: file.telemetry.channels,
        },
        settings,
        origin: source.name.clone(),
        text: source.text.clone(),
        table,
    })
}

/// The short and long forms of a pattern, with its optional nodes and without them
/// (`MEASure:STRain` gives `MEAS:STR`, `MEASURE:STRAIN`).
fn spellings(pattern: &HeaderPattern) -> Vec<String> {
    let text = pattern.as_str().replace('#', "");
    let mut without = String::new();
    let mut depth = 0;
    for ch in text.chars() {
        match ch {
            '[' => depth += 1,
            ']' => depth -= 1,
            c if depth == 0 => without.push(c),
            _ => {}
        }
    }
    let with: String = text.chars().filter(|c| *c != '[' && *c != ']').collect();
    let mut out = Vec::new();
    for variant in [with, without] {
        let nodes: Vec<&str> = variant.split(':').filter(|n| !n.is_empty()).collect();
        let short: Vec<String> = nodes
            .iter()
            .map(|n| {
                n.chars()
                    .take_while(|c| !c.is_ascii_lowercase())
                    .collect::<String>()
            })
            .collect();
        let long: Vec<String> = nodes.iter().map(|n| n.to_ascii_uppercase()).collect();
        out.push(short.join(":"));
        out.push(long.join(":"));
    }
    out
}

/// A header that both patterns accept, if any (a clash that would make the table answer
/// with whichever command comes first).
fn clash(a: &HeaderPattern, b: &HeaderPattern) -> Option<String> {
    spellings(b)
        .into_iter()
        .find(|h| a.matches(h))
        .or_else(|| spellings(a).into_iter().find(|h| b.matches(h)))
}

fn describe_params(params: &[ParamSpec]) -> String {
    if params.is_empty() {
        return "no parameters".to_string();
    }
    let words: Vec<String> = params
        .iter()
        .map(|p| {
            let kind = match p.kind {
                ParamKindSpec::Number(Some(d)) => format!("a number ({})", d.name()),
                ParamKindSpec::Number(None) => "a number (dimension none)".to_string(),
                ParamKindSpec::Integer => "an integer".to_string(),
                ParamKindSpec::Keyword => "a keyword".to_string(),
                ParamKindSpec::Bool => "a bool".to_string(),
                ParamKindSpec::Text => "a string".to_string(),
            };
            if p.optional {
                format!("{kind}, optional")
            } else {
                kind
            }
        })
        .collect();
    words.join("; ")
}

fn param(p: &ParamFile, source: &Source, path: &str) -> Result<ParamDef, DefinitionError> {
    let kind = match p.kind {
        ParamKindName::Number => {
            let dimension = match p.dimension.as_deref() {
                None => {
                    return Err(source.error(
                        &format!("{path}.dimension"),
                        "missing; a number needs a dimension (or \"none\")",
                    ))
                }
                Some("none") => None,
                Some(name) => Some(Dimension::from_name(name).ok_or_else(|| {
                    let all: Vec<&str> = Dimension::ALL.iter().map(|d| d.name()).collect();
                    source.error(
                        &format!("{path}.dimension"),
                        format!("unknown dimension; allowed: none, {}", all.join(", ")),
                    )
                })?),
            };
            let unit = p.unit.clone().ok_or_else(|| {
                source.error(
                    &format!("{path}.unit"),
                    "missing; a number needs its wire unit",
                )
            })?;
            let factor = match dimension {
                Some(d) => d.factor(&unit).ok_or_else(|| {
                    source.error(
                        &format!("{path}.unit"),
                        format!("unknown unit for {}; allowed: {}", d.noun(), d.allowed()),
                    )
                })?,
                None => dimensionless_factor(&unit).ok_or_else(|| {
                    source.error(
                        &format!("{path}.unit"),
                        "a dimensionless number's unit is \"1\" or \"%\"",
                    )
                })?,
            };
            let bound = |q: &Option<Quantity>, key: &str| -> Result<Real, DefinitionError> {
                match q {
                    Some(q) => quantity(q, dimension, source, &format!("{path}.{key}")),
                    None => Err(source.error(
                        &format!("{path}.{key}"),
                        "missing; a number needs min and max",
                    )),
                }
            };
            let min = bound(&p.min, "min")?;
            let max = bound(&p.max, "max")?;
            if min > max {
                return Err(source.error(&format!("{path}.max"), "max is below min"));
            }
            let default = match &p.default {
                Some(q) => {
                    let d = quantity(q, dimension, source, &format!("{path}.default"))?;
                    if d < min || d > max {
                        return Err(source.error(
                            &format!("{path}.default"),
                            "the default is outside min..max",
                        ));
                    }
                    Some(d)
                }
                None => None,
            };
            ParamKind::Number {
                dimension,
                unit,
                factor,
                min,
                max,
                default,
            }
        }
        ParamKindName::Integer => {
            let int = |q: &Option<Quantity>, key: &str| -> Result<i64, DefinitionError> {
                match q {
                    Some(Quantity::Number(x)) if x.fract() == 0.0 => Ok(*x as i64),
                    _ => Err(source.error(
                        &format!("{path}.{key}"),
                        "an integer parameter needs integer min and max",
                    )),
                }
            };
            ParamKind::Integer {
                min: int(&p.min, "min")?,
                max: int(&p.max, "max")?,
            }
        }
        ParamKindName::Keyword => {
            if p.choices.is_empty() {
                return Err(source.error(
                    &format!("{path}.choices"),
                    "a keyword parameter needs its choices",
                ));
            }
            let mut choices = Vec::new();
            for (j, c) in p.choices.iter().enumerate() {
                choices.push(
                    HeaderPattern::new(c)
                        .map_err(|e| source.error(&format!("{path}.choices[{j}]"), e.reason))?,
                );
            }
            ParamKind::Keyword { choices }
        }
        ParamKindName::Bool => ParamKind::Bool,
        ParamKindName::String => ParamKind::Text,
    };
    Ok(ParamDef {
        name: p.name.clone(),
        kind,
        optional: p.optional,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: TwinSpec = TwinSpec {
        twin: "demo",
        commands: &[
            CommandSpec {
                id: "speed",
                set: true,
                query: true,
                params: &[ParamSpec::required(ParamKindSpec::Number(Some(
                    Dimension::Velocity,
                )))],
            },
            CommandSpec {
                id: "mode",
                set: true,
                query: false,
                params: &[ParamSpec::required(ParamKindSpec::Keyword)],
            },
        ],
        settings: &[("travel", Some(Dimension::Length)), ("gain", None)],
        channels: &["time", "load"],
    };

    const GOOD: &str = r#"
twin = "demo"
[identity]
manufacturer = "granlab"
model = "DEMO"
serial = "1"
firmware = "0.1"
[telemetry]
rate = "100 Hz"
min_rate = "1 Hz"
max_rate = "1 kHz"
channels = [{ name = "time", unit = "s" }, { name = "load", unit = "N" }]
[settings]
travel = "1079 mm"
gain = 2
[[command]]
id = "speed"
header = "CROSshead:SPEed"
set = true
query = true
doc = "speed"
params = [{ name = "speed", kind = "number", dimension = "velocity", unit = "mm/min", min = "0.001 mm/min", max = "1000 mm/min" }]
[[command]]
id = "mode"
header = "MODE"
set = true
doc = "mode"
params = [{ name = "mode", kind = "keyword", choices = ["COMPression", "BENDing"] }]
"#;

    #[test]
    fn a_good_file_loads_in_si() {
        let d = InstrumentDefinition::parse("demo.toml", GOOD, &SPEC).unwrap();
        assert_eq!(d.identity.idn(), "granlab,DEMO,1,0.1");
        assert_eq!(d.setting("travel"), 1.079);
        assert_eq!(d.telemetry.max_rate, 1000.0);
        let ParamKind::Number {
            min, max, factor, ..
        } = d.command("speed").params[0].kind
        else {
            panic!()
        };
        assert!((factor - 1e-3 / 60.0).abs() < 1e-20);
        assert!((max - 1000.0 * factor).abs() < 1e-15 && min > 0.0);
        let unit = &crate::protocol::parse("cros:spe?").unwrap()[0];
        assert_eq!(d.lookup(unit).unwrap().id, "speed");
    }

    fn error_of(text: &str) -> String {
        InstrumentDefinition::parse("demo.toml", text, &SPEC)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn file_and_code_must_agree() {
        let e = error_of(&GOOD.replace("id = \"mode\"", "id = \"moed\""));
        assert!(e.contains("implements no such command"), "{e}");
        assert!(e.starts_with("demo.toml:"), "{e}");
        let e = error_of(&GOOD.replace("gain = 2", "gain = 2\nzoom = 1"));
        assert!(
            e.contains("unknown setting; the demo twin reads: travel, gain"),
            "{e}"
        );
        let e = error_of(&GOOD.replace("gain = 2", ""));
        assert!(e.contains("settings.gain: missing"), "{e}");
        let e = error_of(&GOOD.replace("query = true\n", ""));
        assert!(e.contains("forms disagree"), "{e}");
        let e = error_of(&GOOD.replace("kind = \"keyword\"", "kind = \"bool\""));
        assert!(e.contains("parameters disagree with the code"), "{e}");
        let e = error_of(&GOOD.replace("{ name = \"load\", unit = \"N\" }", ""));
        assert!(e.contains("channels time, load in this order"), "{e}");
        let e = error_of(&GOOD.replace("twin = \"demo\"", "twin = \"vg-100\""));
        assert!(e.contains("this file is for `vg-100`"), "{e}");
    }

    #[test]
    fn bad_values_are_located() {
        let e = error_of(&GOOD.replace("travel = \"1079 mm\"", "travel = \"1079 mN\""));
        assert!(
            e.contains("settings.travel = \"1079 mN\": unknown unit `mN`"),
            "{e}"
        );
        let e = error_of(&GOOD.replace("unit = \"mm/min\"", "unit = \"furlong\""));
        assert!(e.contains("unknown unit for a velocity"), "{e}");
        let e = error_of(&GOOD.replace("header = \"MODE\"", "header = \"CROSshead:SPEEd\""));
        assert!(e.contains("`CROSSHEAD:SPEED` would match both"), "{e}");
        let e = error_of(&GOOD.replace("CROSshead:SPEed", "CROSS head"));
        assert!(e.contains("command[0].header"), "{e}");
        let e = error_of(&GOOD.replace("serial = \"1\"", "serial = \"1\"\ncolour = 3"));
        assert!(e.contains("identity.colour"), "{e}");
    }
}
