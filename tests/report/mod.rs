//! `granlab report`: analyses of recordings written as CSV, figures and an HTML page.
//!
//! - [`synthetic`]: constructed recordings whose answers are known (an exact quadratic
//!   stress-strain curve, vertical rods, a known force list, a known packing, lost bodies,
//!   two trials averaged), and a bad file refused with its name;
//! - [`results`]: constructed bending, vibration and pull recordings: peak, slope and
//!   failure; failure Gamma and the level in effect; the cluster on the hook;
//! - [`real`]: a report from a real (small) compression run, through the command line.

mod real;
mod results;
mod synthetic;

use std::collections::BTreeMap;
use std::path::Path;

use granlab::record::{InstrumentInfo, RecordOptions, Recorder, RunInfo};

pub use crate::record::TempDir;

/// An instrument as the recorder sees it.
pub fn instrument(name: &str, channels: &[(&str, &str)], rate: f64) -> InstrumentInfo {
    InstrumentInfo {
        name: name.into(),
        channels: channels
            .iter()
            .map(|(n, u)| (n.to_string(), u.to_string()))
            .collect(),
        rate,
    }
}

/// The Instron's channels, as its definition names them, at 100 Hz.
pub fn instron() -> InstrumentInfo {
    instrument(
        "instron",
        &[
            ("time", "s"),
            ("extension", "mm"),
            ("load", "N"),
            ("strain", "%"),
            ("stress", "kPa"),
            ("contact", "1"),
        ],
        100.0,
    )
}

/// A recorder for a run of `procedure` with `params`, as `granlab run` writes its metadata.
pub fn recorder(
    path: &Path,
    procedure: &str,
    params: &[(&str, &str)],
    inst: &[InstrumentInfo],
) -> Recorder {
    let params: BTreeMap<String, String> = params
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    let mut p = BTreeMap::new();
    p.insert("name".to_string(), procedure.to_string());
    let info = RunInfo {
        metadata: vec![("procedure".into(), p), ("params".into(), params)],
        attachments: Vec::new(),
    };
    Recorder::create(RecordOptions::new(path), info, inst).unwrap()
}

/// A JSON object's map (mark values).
pub fn map(v: serde_json::Value) -> serde_json::Map<String, serde_json::Value> {
    v.as_object().unwrap().clone()
}
