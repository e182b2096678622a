//! Procedures: scripts run against the twins in simulation time, their errors, their
//! parameters and their recordings.
//!
//! - [`errors`]: every script error names its file, line and column; the messages are
//!   pinned by fixtures (`tests/fixtures/procedures/*.rhai` and `*.expected`), and the
//!   recording of a run that failed holds everything up to the error.
//! - [`cli`]: `granlab run` from the command line: bad parameters, a killed run.
//! - [`runs`]: shipped procedures run end to end on small scenes (pull, the column build,
//!   vibration clamped between its caps).

mod cli;
mod default_column;
mod errors;
mod runs;

use std::path::PathBuf;

/// The recording test helpers (temp dirs, the independent readers).
pub use crate::record::{check_stream, check_whole, TempDir};

/// The fixtures folder, as messages name it (relative to the package root, where tests run).
pub fn fixture(name: &str) -> String {
    format!("tests/fixtures/procedures/{name}")
}

/// The `granlab` binary.
pub fn granlab() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_granlab"))
}

/// Messages per topic of a whole recording.
pub fn counts(path: &std::path::Path) -> std::collections::BTreeMap<String, u64> {
    granlab::record::info(path)
        .unwrap()
        .channels
        .into_iter()
        .map(|c| (c.topic, c.messages))
        .collect()
}
