//! Opening a recording for replay: the options checked against it, the instruments and
//! topics to re-serve, each one's telemetry columns, and its recorded exchanges.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::protocol::TelemetryFormat;
use crate::record::{self, ns_to_seconds, seconds_to_ns, InstrumentTopic, RecordingInfo};
use crate::twin::{InstrumentDefinition, TwinSpec};

use super::answers::Answers;
use super::error::ReplayError;

/// How a recording is replayed.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayOptions {
    /// Replay speed: recorded seconds per wall second (default: 1, the recorded timing; 10
    /// replays ten times faster, 0.5 at half speed). Must be positive.
    pub rate: f64,
    /// Recorded simulation time to start from [s] (default: `None`, the recording's first
    /// message). Must lie between 0 and the recording's last message.
    pub start: Option<f64>,
    /// The topics to re-serve, e.g. `/instron/telemetry`, `/shaker/reply` (default: empty,
    /// every instrument telemetry and reply topic of the recording). An instrument none of
    /// whose topics is listed is not served.
    pub topics: Vec<String>,
    /// Start over at `start` when the recording's end is reached, until stopped (default:
    /// false, the replay ends there).
    pub looping: bool,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            rate: 1.0,
            start: None,
            topics: Vec::new(),
            looping: false,
        }
    }
}

/// One instrument as it is replayed.
#[derive(Debug)]
pub(super) struct InstrumentPlan {
    /// Instrument name (the first part of its topics).
    pub name: String,
    /// Its telemetry topic, `/<name>/telemetry`.
    pub telemetry_topic: String,
    /// Whether its telemetry is re-served.
    pub telemetry: bool,
    /// The telemetry line format: the header's twin is the instrument name, as live.
    pub format: TelemetryFormat,
    /// The JSON field of each column of `format`, in order.
    pub fields: Vec<String>,
    /// Its recorded exchanges (none loaded when its reply topic is not re-served).
    pub answers: Answers,
}

/// A recording checked against the options, ready to replay.
#[derive(Debug)]
pub(super) struct Plan {
    /// The recording.
    pub path: PathBuf,
    /// The recording's first message [ns].
    pub first_ns: u64,
    /// Where the replay starts [ns].
    pub start_ns: u64,
    /// The recording's last message [ns]: where the replay ends (or wraps).
    pub end_ns: u64,
    /// The instruments served, in the order of their topics.
    pub instruments: Vec<InstrumentPlan>,
}

/// The definitions granlab's twins are written against: a recording's attachment is parsed
/// with the one its `twin` key names.
fn specs() -> [&'static TwinSpec; 3] {
    [
        &crate::twin::instron::SPEC,
        &crate::twin::shaker::SPEC,
        &crate::twin::clamshell::SPEC,
    ]
}

/// The instrument definitions attached to the recording (`instruments/*.toml`) that parse
/// against a known twin; others are left out (the replay then works without them).
fn attached_definitions(path: &Path) -> Result<Vec<InstrumentDefinition>, ReplayError> {
    let mut out = Vec::new();
    for a in record::attachments(path)? {
        if !(a.name.starts_with("instruments/") && a.name.ends_with(".toml")) {
            continue;
        }
        let Ok(text) = String::from_utf8(a.data) else {
            continue;
        };
        let twin = toml::from_str::<toml::Table>(&text)
            .ok()
            .and_then(|t| t.get("twin").and_then(|v| v.as_str()).map(str::to_string));
        let Some(spec) = specs()
            .into_iter()
            .find(|s| Some(s.twin) == twin.as_deref())
        else {
            continue;
        };
        let origin = format!("{} in {}", a.name, path.display());
        if let Ok(def) = InstrumentDefinition::parse(&origin, &text, spec) {
            out.push(def);
        }
    }
    Ok(out)
}

/// The instrument a topic belongs to and which of its topics it is, e.g. `/instron/reply`
/// is `("instron", Reply)`.
fn instrument_topic(topic: &str) -> Option<(&str, InstrumentTopic)> {
    let (name, suffix) = topic.strip_prefix('/')?.split_once('/')?;
    let kind = InstrumentTopic::ALL
        .into_iter()
        .find(|k| k.suffix() == suffix)?;
    (!name.is_empty()).then_some((name, kind))
}

/// Which topics are re-served: every replayable one by default, else those asked for,
/// each checked against the recording.
fn selected_topics(info: &RecordingInfo, asked: &[String]) -> Result<Vec<String>, ReplayError> {
    let replayable: Vec<String> = info
        .channels
        .iter()
        .filter(|c| {
            matches!(
                instrument_topic(&c.topic),
                Some((_, InstrumentTopic::Telemetry | InstrumentTopic::Reply))
            )
        })
        .map(|c| c.topic.clone())
        .collect();
    if asked.is_empty() {
        return Ok(replayable);
    }
    for topic in asked {
        if info.channel(topic).is_none() {
            return Err(ReplayError::UnknownTopic {
                topic: topic.clone(),
                topics: info.channels.iter().map(|c| c.topic.clone()).collect(),
            });
        }
        if !replayable.contains(topic) {
            return Err(ReplayError::NotReplayable {
                topic: topic.clone(),
                replayable,
            });
        }
    }
    Ok(replayable
        .into_iter()
        .filter(|t| asked.contains(t))
        .collect())
}

/// The units of the telemetry fields of `topic`, from its `unit.<field>` channel metadata,
/// `time` left out (the line format carries it).
fn telemetry_units(info: &RecordingInfo, topic: &str) -> BTreeMap<String, String> {
    info.channel(topic)
        .map(|c| {
            c.metadata
                .iter()
                .filter_map(|(k, v)| Some((k.strip_prefix(record::schema::UNIT_PREFIX)?, v)))
                .filter(|(k, _)| *k != "time")
                .map(|(k, v)| (k.to_string(), v.clone()))
                .collect()
        })
        .unwrap_or_default()
}

/// The channel names of a definition, `time` left out.
fn channel_names(d: &InstrumentDefinition) -> Vec<&str> {
    d.telemetry
        .channels
        .iter()
        .map(|c| c.name.as_str())
        .filter(|n| *n != "time")
        .collect()
}

/// The one definition whose telemetry channels are exactly the fields of `units`, if
/// exactly one is.
fn definition_for<'a>(
    units: &BTreeMap<String, String>,
    definitions: &'a [InstrumentDefinition],
) -> Option<&'a InstrumentDefinition> {
    let mut found = definitions.iter().filter(|d| {
        let names = channel_names(d);
        names.len() == units.len() && names.iter().all(|n| units.contains_key(*n))
    });
    match (found.next(), found.next()) {
        (Some(d), None) => Some(d),
        _ => None,
    }
}

/// The telemetry columns (field, unit): in the order of the instrument's definition when
/// there is one, else in alphabetical order (the recording keeps no order of its own).
fn columns(
    units: &BTreeMap<String, String>,
    definition: Option<&InstrumentDefinition>,
) -> Vec<(String, String)> {
    match definition {
        Some(d) => channel_names(d)
            .into_iter()
            .map(|n| (n.to_string(), units[n].clone()))
            .collect(),
        None => units.iter().map(|(n, u)| (n.clone(), u.clone())).collect(),
    }
}

/// Loads the recorded exchanges (`/<i>/command` joined with `/<i>/reply` by request
/// number) of the instruments whose replies are re-served, in one pass over the file.
fn load_exchanges(path: &Path, plans: &mut [(InstrumentPlan, bool)]) -> Result<(), ReplayError> {
    let mut topics: Vec<String> = Vec::new();
    for (p, replies) in plans.iter() {
        if *replies {
            topics.push(InstrumentTopic::Command.topic(&p.name));
            topics.push(InstrumentTopic::Reply.topic(&p.name));
        }
    }
    if topics.is_empty() {
        return Ok(());
    }
    let refs: Vec<&str> = topics.iter().map(String::as_str).collect();
    // Lines taken up and not yet answered, by instrument and request number.
    let mut open: BTreeMap<(usize, u64), (u64, String)> = BTreeMap::new();
    for m in record::messages(path, Some(&refs))? {
        let m = m?;
        let Some((name, kind)) = instrument_topic(&m.topic) else {
            continue;
        };
        let Some(k) = plans.iter().position(|(p, _)| p.name == name) else {
            continue;
        };
        let bad = |field: &'static str| ReplayError::BadMessage {
            path: path.into(),
            topic: m.topic.clone(),
            time: m.time(),
            field,
        };
        let request = m
            .data
            .get("request")
            .and_then(Value::as_u64)
            .ok_or_else(|| bad("request"))?;
        match kind {
            InstrumentTopic::Command => {
                let line = m
                    .data
                    .get("line")
                    .and_then(Value::as_str)
                    .ok_or_else(|| bad("line"))?;
                open.insert((k, request), (m.log_time_ns, line.to_string()));
            }
            InstrumentTopic::Reply => {
                let reply = match m.data.get("reply") {
                    Some(Value::Null) => None,
                    Some(Value::String(s)) => Some(s.as_str()),
                    _ => return Err(bad("reply")),
                };
                // A reply whose command is not in the file (a recording cut between the
                // two) cannot be matched to a line: it is left out.
                if let Some((received_ns, line)) = open.remove(&(k, request)) {
                    plans[k]
                        .0
                        .answers
                        .record(&line, received_ns, m.log_time_ns, reply);
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// Checks `options` against the recording at `path` and gathers what the replay serves.
pub(super) fn open(path: &Path, options: &ReplayOptions) -> Result<Plan, ReplayError> {
    if !(options.rate > 0.0 && options.rate.is_finite()) {
        return Err(ReplayError::BadRate { rate: options.rate });
    }
    let info = record::info(path)?;
    let (Some(first_ns), Some(end_ns)) = (info.start_ns, info.end_ns) else {
        return Err(ReplayError::Empty { path: path.into() });
    };
    let start = options.start.unwrap_or(ns_to_seconds(first_ns));
    let (first, end) = (ns_to_seconds(first_ns), ns_to_seconds(end_ns));
    if !(start >= 0.0 && start <= end) {
        return Err(ReplayError::StartOutside { start, first, end });
    }
    let start_ns = seconds_to_ns(start).min(end_ns);
    if options.looping && start_ns >= end_ns {
        return Err(ReplayError::EmptyLoop { start: end, first });
    }
    let selected = selected_topics(&info, &options.topics)?;
    let mut names: Vec<&str> = Vec::new();
    for topic in &selected {
        if let Some((name, _)) = instrument_topic(topic) {
            if !names.contains(&name) {
                names.push(name);
            }
        }
    }
    if names.is_empty() {
        return Err(ReplayError::NothingToReplay { path: path.into() });
    }
    let definitions = attached_definitions(path)?;
    let mut plans: Vec<(InstrumentPlan, bool)> = names
        .iter()
        .map(|&name| {
            let telemetry_topic = InstrumentTopic::Telemetry.topic(name);
            let reply_topic = InstrumentTopic::Reply.topic(name);
            let units = telemetry_units(&info, &telemetry_topic);
            let definition = definition_for(&units, &definitions);
            let columns = columns(&units, definition);
            let replies = selected.contains(&reply_topic);
            let answers = Answers::new(&reply_topic, replies, definition.cloned());
            let plan = InstrumentPlan {
                name: name.to_string(),
                telemetry: selected.contains(&telemetry_topic),
                telemetry_topic,
                fields: columns.iter().map(|(f, _)| f.clone()).collect(),
                format: TelemetryFormat {
                    twin: name.to_string(),
                    channels: columns,
                },
                answers,
            };
            (plan, replies)
        })
        .collect();
    load_exchanges(path, &mut plans)?;
    Ok(Plan {
        path: path.into(),
        first_ns,
        start_ns,
        end_ns,
        instruments: plans.into_iter().map(|(p, _)| p).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instrument_topics_are_told_apart_from_the_others() {
        assert_eq!(
            instrument_topic("/instron/reply"),
            Some(("instron", InstrumentTopic::Reply))
        );
        assert_eq!(
            instrument_topic("/shaker/telemetry"),
            Some(("shaker", InstrumentTopic::Telemetry))
        );
        assert_eq!(instrument_topic("/log"), None);
        assert_eq!(instrument_topic("/dem/stats"), None);
        assert_eq!(instrument_topic("//reply"), None);
    }
}
