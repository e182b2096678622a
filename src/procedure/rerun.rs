//! Running a recorded procedure again and comparing the two recordings.
//!
//! A recording carries everything its run needs ([`crate::procedure`]): the script and its
//! library as attachments (`procedure/<name>.rhai`, `procedure/lib/<module>.rhai`), the
//! parameter values (the `params` metadata record), the instrument definitions
//! (`instruments/*.toml`) and the thread count (`run`). [`from_recording`] reads them
//! back; [`compare`] then checks the new recording against the old one, topic by topic,
//! message by message: the DEM is deterministic (bitwise, for any thread count), so a
//! faithful rerun reproduces every command, reply, sample, event, mark, statistic and
//! snapshot exactly, and every log line.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::lab::setup::InstrumentFiles;
use crate::record::{self, RecordError};

use super::runner::Procedure;

/// What a recording says about how to run it again.
#[derive(Clone, Debug)]
pub struct Recorded {
    /// The procedure, with the library it ran with.
    pub procedure: Procedure,
    /// Its parameter values as `key=value`.
    pub sets: Vec<String>,
    /// The instrument definitions it ran with.
    pub instruments: InstrumentFiles,
    /// DEM threads it ran with.
    pub threads: usize,
    /// Its `/dem/stats` and snapshot rates [Hz].
    pub stats_rate: f64,
    /// See `stats_rate`.
    pub snapshot_rate: f64,
}

/// Why a recording cannot be run again.
#[derive(Debug, thiserror::Error)]
pub enum RerunError {
    /// The file cannot be read.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// It is not the recording of a procedure (a `serve` session, say), or lacks a part.
    #[error("{file}: {message}")]
    Missing {
        /// The file.
        file: String,
        /// What is missing.
        message: String,
    },
}

/// Reads the procedure, parameters, definitions and threads of the recording at `path`.
pub fn from_recording(path: &Path) -> Result<Recorded, RerunError> {
    let file = path.display().to_string();
    let missing = |message: String| RerunError::Missing {
        file: file.clone(),
        message,
    };
    let metadata: BTreeMap<String, BTreeMap<String, String>> =
        record::metadata(path)?.into_iter().collect();
    let proc_meta = metadata.get("procedure").ok_or_else(|| {
        missing(
            "no `procedure` metadata: this is not the recording of a procedure run (granlab run)"
                .into(),
        )
    })?;
    let name = proc_meta
        .get("name")
        .ok_or_else(|| missing("the `procedure` metadata has no name".into()))?
        .clone();
    let source = proc_meta
        .get("file")
        .cloned()
        .unwrap_or_else(|| name.clone());
    let attachments = record::attachments(path)?;
    let text_of = |a: &record::Attachment| String::from_utf8_lossy(&a.data).into_owned();
    let script = attachments
        .iter()
        .find(|a| a.name == format!("procedure/{name}.rhai"))
        .ok_or_else(|| missing(format!("no attachment procedure/{name}.rhai")))?;
    let mut procedure = Procedure::new(&name, &source, &text_of(script));
    procedure.library = attachments
        .iter()
        .filter_map(|a| {
            let module = a
                .name
                .strip_prefix("procedure/lib/")?
                .strip_suffix(".rhai")?;
            Some((
                module.to_string(),
                format!("procedures/lib/{module}.rhai"),
                text_of(a),
            ))
        })
        .collect();
    let instruments = InstrumentFiles::from_texts(
        attachments
            .iter()
            .filter(|a| a.name.starts_with("instruments/"))
            .map(|a| (PathBuf::from(format!("{file}#{}", a.name)), text_of(a)))
            .collect(),
    )
    .map_err(|e| missing(format!("its instrument definitions: {e}")))?;
    let sets = metadata
        .get("params")
        .map(|p| p.iter().map(|(k, v)| format!("{k}={v}")).collect())
        .unwrap_or_default();
    let run = |key: &str| metadata.get("run").and_then(|r| r.get(key));
    let threads = run("threads").and_then(|t| t.parse().ok()).unwrap_or(2);
    let rate = |key: &str, default: f64| run(key).and_then(|t| t.parse().ok()).unwrap_or(default);
    Ok(Recorded {
        procedure,
        sets,
        instruments,
        threads,
        stats_rate: rate("stats_rate", 100.0),
        snapshot_rate: rate("snapshot_rate", 10.0),
    })
}

/// One topic of the comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicDiff {
    /// The topic.
    pub topic: String,
    /// Messages in the original and in the rerun.
    pub counts: (u64, u64),
    /// The first difference: index of the message, its time [s] and what differs; `None`
    /// when the topic is the same.
    pub first_difference: Option<(u64, f64, String)>,
}

/// The first field where two JSON bodies differ, as a path and the two values.
fn difference(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> Option<String> {
    use serde_json::Value as V;
    match (a, b) {
        (V::Object(x), V::Object(y)) => {
            for (k, va) in x {
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = difference(va, vb, &format!("{path}.{k}")) {
                            return Some(d);
                        }
                    }
                    None => return Some(format!("{path}.{k}: only in the original")),
                }
            }
            y.keys()
                .find(|k| !x.contains_key(*k))
                .map(|k| format!("{path}.{k}: only in the rerun"))
        }
        (V::Array(x), V::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (va, vb))| difference(va, vb, &format!("{path}[{i}]"))),
        _ if a == b => None,
        _ => {
            let show = |v: &serde_json::Value| {
                let t = v.to_string();
                if t.chars().count() > 80 {
                    format!("{}...", t.chars().take(80).collect::<String>())
                } else {
                    t
                }
            };
            Some(format!("{path}: {} against {}", show(a), show(b)))
        }
    }
}

/// Compares two recordings topic by topic (every topic of either).
pub fn compare(original: &Path, rerun: &Path) -> Result<Vec<TopicDiff>, RecordError> {
    let counts = |path: &Path| -> Result<BTreeMap<String, u64>, RecordError> {
        Ok(record::info(path)?
            .channels
            .into_iter()
            .map(|c| (c.topic, c.messages))
            .collect())
    };
    let a = counts(original)?;
    let b = counts(rerun)?;
    let mut topics: Vec<String> = a.keys().chain(b.keys()).cloned().collect();
    topics.sort();
    topics.dedup();
    let mut out = Vec::new();
    for topic in topics {
        let ca = a.get(&topic).copied().unwrap_or(0);
        let cb = b.get(&topic).copied().unwrap_or(0);
        let mut first = None;
        let mut xs = record::messages(original, Some(&[topic.as_str()]))?;
        let mut ys = record::messages(rerun, Some(&[topic.as_str()]))?;
        let mut k = 0u64;
        loop {
            match (xs.next(), ys.next()) {
                (None, None) => break,
                (Some(x), Some(y)) => {
                    let (x, y) = (x?, y?);
                    let what = if x.log_time_ns != y.log_time_ns {
                        Some(format!(
                            "log time {} ns against {} ns",
                            x.log_time_ns, y.log_time_ns
                        ))
                    } else {
                        difference(&x.data, &y.data, "")
                    };
                    if let Some(what) = what {
                        first = Some((k, x.time(), what));
                        break;
                    }
                }
                (Some(x), None) => {
                    let x = x?;
                    first = Some((k, x.time(), "the rerun ends here".into()));
                    break;
                }
                (None, Some(y)) => {
                    let y = y?;
                    first = Some((k, y.time(), "the original ends here".into()));
                    break;
                }
            }
            k += 1;
        }
        out.push(TopicDiff {
            topic,
            counts: (ca, cb),
            first_difference: first,
        });
    }
    Ok(out)
}
