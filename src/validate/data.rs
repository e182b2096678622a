//! What the validator reads out of a recording, in memory and in SI: each instrument's
//! telemetry (by channel), rate changes, commands with their replies, events and definition;
//! the procedure's marks; the run's time steps and metadata.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::math::Real;
use crate::record::schema::{InstrumentTopic, MARK_TOPIC, RATE_KEY, UNIT_PREFIX};
use crate::record::{self, MetadataRecord, RecordError};
use crate::twin::{clamshell, instron, shaker, InstrumentDefinition, TwinSpec};
use crate::units::Dimension;

/// One instrument's telemetry: one sample per index, values in SI.
#[derive(Clone, Debug, Default)]
pub(crate) struct Telemetry {
    /// The topic, `/<instrument>/telemetry`.
    pub topic: String,
    /// Configured rate at the start [Hz] (the channel's `rate` metadata).
    pub rate: Option<Real>,
    /// Rate changes: (time [s], rate [Hz]), in time order.
    pub rate_changes: Vec<(Real, Real)>,
    /// Sample numbers.
    pub seq: Vec<u64>,
    /// Sample times [s].
    pub time: Vec<Real>,
    /// Values by channel [SI]; NaN where the recording has `null`.
    pub channels: BTreeMap<String, Vec<Real>>,
    /// Each channel's unit as the recording names it.
    pub units: BTreeMap<String, String>,
}

impl Telemetry {
    /// The values of `channel` [SI], if the instrument has it.
    pub fn channel(&self, channel: &str) -> Option<&[Real]> {
        self.channels.get(channel).map(Vec::as_slice)
    }

    /// The configured rate [Hz] at `t` [s]: the last change at or before `t`, else the
    /// starting rate. A sample taken at the very tick of a change belongs to the old rate,
    /// so a change at `t` counts only for times after it.
    pub fn rate_at(&self, t: Real) -> Option<Real> {
        self.rate_changes
            .iter()
            .rev()
            .find(|(at, _)| *at < t)
            .map(|(_, r)| *r)
            .or(self.rate)
    }

    /// Index of the first sample at or after `t` [s] (`len` when none is).
    pub fn index_at_or_after(&self, t: Real) -> usize {
        self.time.partition_point(|&s| s < t)
    }
}

/// A command line with its answer.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Exchange {
    /// Request number.
    pub request: u64,
    /// The line (`None` for a reply whose command is not in the recording).
    pub line: Option<String>,
    /// When the line was taken up [s].
    pub received: Real,
    /// When it was answered [s] (`None`: no reply recorded).
    pub answered: Option<Real>,
}

/// One instrument as recorded.
#[derive(Clone, Debug, Default)]
pub(crate) struct Instrument {
    /// Its name, the first part of its topics.
    pub name: String,
    /// Its telemetry.
    pub telemetry: Telemetry,
    /// Its commands and replies, in the order the commands were recorded.
    pub exchanges: Vec<Exchange>,
    /// Whether the recording has a reply topic for it.
    pub has_replies: bool,
    /// Its events: (time [s], message).
    pub events: Vec<(Real, String)>,
    /// Its definition: the one attached to the recording, else the built-in one.
    pub definition: Option<InstrumentDefinition>,
}

/// A procedure's mark.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Mark {
    /// When [s].
    pub time: Real,
    /// What, e.g. `prestrain`.
    pub name: String,
    /// Its values.
    pub values: Map<String, Value>,
}

impl Mark {
    /// Value `key` as a number.
    pub fn number(&self, key: &str) -> Option<Real> {
        self.values.get(key).and_then(Value::as_f64)
    }

    /// Value `key` as a string.
    pub fn text(&self, key: &str) -> Option<&str> {
        self.values.get(key).and_then(Value::as_str)
    }
}

/// Everything the checks read.
#[derive(Clone, Debug, Default)]
pub(crate) struct Data {
    /// The file.
    pub path: PathBuf,
    /// Metadata records in file order.
    pub metadata: Vec<MetadataRecord>,
    /// DEM time step [s] (`run.dt`).
    pub dt: Option<Real>,
    /// Control tick [s] (`run.control_dt`).
    pub control_dt: Option<Real>,
    /// The instruments, by name.
    pub instruments: BTreeMap<String, Instrument>,
    /// Whether the recording has the mark topic.
    pub has_marks: bool,
    /// The marks in time order.
    pub marks: Vec<Mark>,
    /// Notes about the recording itself (a definition that did not parse): (subject, text).
    pub notes: Vec<(String, String)>,
}

impl Data {
    /// Metadata record `name`, value `key`.
    pub fn meta(&self, name: &str, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .and_then(|(_, m)| m.get(key))
            .map(String::as_str)
    }

    /// The marks called `name`.
    pub fn marks<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Mark> {
        self.marks.iter().filter(move |m| m.name == name)
    }
}

/// The twin spec an instrument of the standard bench is built from, by name.
pub(crate) fn spec_for(instrument: &str) -> Option<&'static TwinSpec> {
    match instrument {
        "instron" => Some(&instron::SPEC),
        "shaker" => Some(&shaker::SPEC),
        "clamshell" => Some(&clamshell::SPEC),
        _ => None,
    }
}

fn builtin(spec: &TwinSpec) -> Option<InstrumentDefinition> {
    let text = match spec.twin {
        t if t == instron::SPEC.twin => include_str!("../../instruments/instron-5800.toml"),
        t if t == shaker::SPEC.twin => include_str!("../../instruments/vg-100.toml"),
        t if t == clamshell::SPEC.twin => include_str!("../../instruments/clamshell.toml"),
        _ => return None,
    };
    InstrumentDefinition::parse(&format!("built-in {}", spec.twin), text, spec).ok()
}

/// SI value of one unit of a telemetry channel (`"mm"`, `"g"`, `"%"`, `"1"`); `None` for a
/// unit the validator does not know (the channel is then read as recorded).
pub(crate) fn unit_factor(unit: &str) -> Option<Real> {
    match unit {
        "1" | "" => return Some(1.0),
        "%" => return Some(0.01),
        _ => {}
    }
    [
        Dimension::Time,
        Dimension::Length,
        Dimension::Force,
        Dimension::Acceleration,
        Dimension::Pressure,
        Dimension::Frequency,
        Dimension::Velocity,
    ]
    .into_iter()
    .find_map(|d| d.factor(unit))
}

fn number(v: &Value) -> Real {
    v.as_f64().unwrap_or(Real::NAN)
}

/// Reads `path`. Fails only when the file cannot be read as a whole recording
/// ([`RecordError::Incomplete`] for a truncated one); missing topics and marks are simply
/// absent here.
pub(crate) fn load(path: &Path) -> Result<Data, RecordError> {
    let info = record::info(path)?;
    let attachments = record::attachments(path)?;
    let mut data = Data {
        path: path.to_path_buf(),
        metadata: info.metadata.clone(),
        ..Data::default()
    };
    let parse = |key: &str| {
        data.meta("run", key)
            .and_then(|v| v.trim().parse::<Real>().ok())
            .filter(|v| v.is_finite() && *v > 0.0)
    };
    let (dt, control_dt) = (parse("dt"), parse("control_dt"));
    data.dt = dt;
    data.control_dt = control_dt;
    data.has_marks = info.channel(MARK_TOPIC).is_some();

    // Instruments: every `/<name>/telemetry` channel.
    let suffix = format!("/{}", InstrumentTopic::Telemetry.suffix());
    let mut factors: BTreeMap<String, Vec<(String, Real)>> = BTreeMap::new();
    for c in &info.channels {
        let Some(name) = c
            .topic
            .strip_prefix('/')
            .and_then(|t| t.strip_suffix(&suffix))
        else {
            continue;
        };
        if name.contains('/') {
            continue;
        }
        let mut t = Telemetry {
            topic: c.topic.clone(),
            rate: c
                .metadata
                .get(RATE_KEY)
                .and_then(|r| r.parse::<Real>().ok())
                .filter(|r| r.is_finite() && *r > 0.0),
            ..Telemetry::default()
        };
        let mut fs = Vec::new();
        for (key, unit) in &c.metadata {
            if let Some(field) = key.strip_prefix(UNIT_PREFIX) {
                if field != "time" {
                    t.units.insert(field.to_string(), unit.clone());
                    t.channels.insert(field.to_string(), Vec::new());
                    fs.push((field.to_string(), unit_factor(unit).unwrap_or(1.0)));
                }
            }
        }
        factors.insert(name.to_string(), fs);
        let has_replies = info.channel(&InstrumentTopic::Reply.topic(name)).is_some();
        data.instruments.insert(
            name.to_string(),
            Instrument {
                name: name.to_string(),
                telemetry: t,
                has_replies,
                ..Instrument::default()
            },
        );
    }

    // Definitions: an attachment `instruments/*.toml` whose `twin` is the instrument's.
    for inst in data.instruments.values_mut() {
        let Some(spec) = spec_for(&inst.name) else {
            continue;
        };
        let attached = attachments.iter().find(|a| {
            a.name.starts_with("instruments/")
                && std::str::from_utf8(&a.data)
                    .ok()
                    .and_then(|text| toml::from_str::<toml::Table>(text).ok())
                    .and_then(|t| t.get("twin").and_then(|v| v.as_str()).map(str::to_string))
                    .is_some_and(|twin| twin == spec.twin)
        });
        inst.definition = match attached {
            Some(a) => {
                let text = String::from_utf8_lossy(&a.data);
                match InstrumentDefinition::parse(&a.name, &text, spec) {
                    Ok(def) => Some(def),
                    Err(e) => {
                        data.notes.push((
                            a.name.clone(),
                            format!(
                                "the attached definition does not parse ({e}); the built-in one \
                                 is used"
                            ),
                        ));
                        builtin(spec)
                    }
                }
            }
            None => builtin(spec),
        };
    }

    // Messages: one pass over every topic the checks read.
    let mut topics: Vec<String> = Vec::new();
    for name in data.instruments.keys() {
        for kind in InstrumentTopic::ALL {
            topics.push(kind.topic(name));
        }
    }
    topics.push(MARK_TOPIC.to_string());
    let wanted: Vec<&str> = topics.iter().map(String::as_str).collect();
    let mut replies: BTreeMap<String, BTreeMap<u64, (Real, Real)>> = BTreeMap::new();
    for m in record::messages(path, Some(&wanted))? {
        let m = m?;
        if m.topic == MARK_TOPIC {
            data.marks.push(Mark {
                time: number(&m.data["time"]),
                name: m.data["name"].as_str().unwrap_or_default().to_string(),
                values: m.data["values"].as_object().cloned().unwrap_or_default(),
            });
            continue;
        }
        let Some((name, kind)) = m.topic.strip_prefix('/').and_then(|t| t.split_once('/')) else {
            continue;
        };
        let Some(inst) = data.instruments.get_mut(name) else {
            continue;
        };
        let d = &m.data;
        match kind {
            "telemetry" => {
                let t = &mut inst.telemetry;
                t.seq.push(d["seq"].as_u64().unwrap_or(u64::MAX));
                t.time.push(number(&d["time"]));
                for (field, factor) in &factors[name] {
                    if let Some(values) = t.channels.get_mut(field) {
                        values.push(number(&d[field.as_str()]) * factor);
                    }
                }
            }
            "rate" => inst
                .telemetry
                .rate_changes
                .push((number(&d["time"]), number(&d["rate"]))),
            "command" => inst.exchanges.push(Exchange {
                request: d["request"].as_u64().unwrap_or(u64::MAX),
                line: d["line"].as_str().map(str::to_string),
                received: number(&d["time"]),
                answered: None,
            }),
            "reply" => {
                replies.entry(name.to_string()).or_default().insert(
                    d["request"].as_u64().unwrap_or(u64::MAX),
                    (number(&d["received"]), number(&d["answered"])),
                );
            }
            "event" => inst.events.push((
                number(&d["time"]),
                d["message"].as_str().unwrap_or_default().to_string(),
            )),
            _ => {}
        }
    }
    for (name, mut answers) in replies {
        if let Some(inst) = data.instruments.get_mut(&name) {
            for e in &mut inst.exchanges {
                if let Some((_, answered)) = answers.remove(&e.request) {
                    e.answered = Some(answered);
                }
            }
            // A reply whose command is not in the recording still shows its latency.
            for (request, (received, answered)) in answers {
                inst.exchanges.push(Exchange {
                    request,
                    line: None,
                    received,
                    answered: Some(answered),
                });
            }
        }
    }
    for inst in data.instruments.values_mut() {
        inst.telemetry
            .rate_changes
            .sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    data.marks.sort_by(|a, b| a.time.total_cmp(&b.time));
    Ok(data)
}
