//! The recorded telemetry as lines, read from the file in batches: memory stays bounded by
//! a batch and a chunk of the file, whatever the recording's length.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::protocol::TelemetryFormat;
use crate::record::{self, Messages, RecordedMessage};

use super::error::ReplayError;

/// One telemetry line to write when the replay clock reaches `t_ns`.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct SampleLine {
    /// Index of the instrument in the reader's list.
    pub instrument: usize,
    /// The sample's log time [ns].
    pub t_ns: u64,
    /// The line, formatted as live telemetry is, without LF.
    pub line: Arc<str>,
}

/// One instrument's telemetry as the reader formats it.
#[derive(Clone, Debug)]
pub(super) struct SampleSource {
    /// Its telemetry topic.
    pub topic: String,
    /// The line format.
    pub format: TelemetryFormat,
    /// The JSON field of each column, in order.
    pub fields: Vec<String>,
}

/// Reads the samples of some telemetry topics from `start_ns` on, in file order (the order
/// they were recorded in).
pub(super) struct SampleReader {
    path: PathBuf,
    sources: Vec<SampleSource>,
    start_ns: u64,
    messages: Messages,
    values: Vec<f64>,
}

impl SampleReader {
    /// Opens the recording at `path` for the telemetry of `sources`.
    pub fn open(
        path: &Path,
        sources: Vec<SampleSource>,
        start_ns: u64,
    ) -> Result<SampleReader, ReplayError> {
        let topics: Vec<&str> = sources.iter().map(|s| s.topic.as_str()).collect();
        let messages = record::messages(path, Some(&topics))?;
        Ok(SampleReader {
            path: path.into(),
            sources,
            start_ns,
            messages,
            values: Vec::new(),
        })
    }

    /// Up to `max` further lines; empty at the end of the file.
    pub fn next_batch(&mut self, max: usize) -> Result<Vec<SampleLine>, ReplayError> {
        let mut out = Vec::with_capacity(max.min(4096));
        while out.len() < max {
            let Some(m) = self.messages.next() else {
                break;
            };
            let m = m?;
            if m.log_time_ns < self.start_ns {
                continue;
            }
            let Some(instrument) = self.sources.iter().position(|s| s.topic == m.topic) else {
                continue;
            };
            let line = self.line(instrument, &m)?;
            out.push(SampleLine {
                instrument,
                t_ns: m.log_time_ns,
                line: Arc::from(line),
            });
        }
        Ok(out)
    }

    /// A recorded sample as a telemetry line: its `seq` and `time` as recorded, then each
    /// column's value bit for bit; a value recorded as `null` (it was not finite, and JSON
    /// cannot say which) or missing is written `nan`.
    fn line(&mut self, instrument: usize, m: &RecordedMessage) -> Result<String, ReplayError> {
        let bad = |field| ReplayError::BadMessage {
            path: self.path.clone(),
            topic: m.topic.clone(),
            time: m.time(),
            field,
        };
        let seq = m
            .data
            .get("seq")
            .and_then(|v| v.as_u64())
            .ok_or_else(|| bad("seq"))?;
        let time = m
            .data
            .get("time")
            .and_then(|v| v.as_f64())
            .ok_or_else(|| bad("time"))?;
        let source = &self.sources[instrument];
        self.values.clear();
        self.values.extend(source.fields.iter().map(|f| {
            m.data
                .get(f.as_str())
                .and_then(|v| v.as_f64())
                .unwrap_or(f64::NAN)
        }));
        Ok(source.format.line(seq, time, &self.values))
    }
}
