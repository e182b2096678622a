//! What a recording is told before it starts: where and how to write, what the run is, and
//! which instruments (with which telemetry channels) it will hear from.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

/// Where and how a [`Recorder`](super::Recorder) writes.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordOptions {
    /// The MCAP file to create (an existing file is replaced).
    pub path: PathBuf,
    /// Wall-clock time after which unflushed messages are flushed: the open chunk is closed
    /// and the file synced, so a killed process loses at most this much [s] (default: 1 s).
    /// `Duration::ZERO` turns the timer off: chunks then close only when they reach 1 MiB,
    /// on [`Recorder::flush`](super::Recorder::flush) and at the end, which makes the file
    /// byte-for-byte reproducible (timed flushes put chunk boundaries where the wall clock
    /// happens to be).
    pub flush_every: Duration,
    /// Compress chunks with zstd (default: true). Off, the file is larger and every record
    /// can be read with a hex dump.
    pub compression: bool,
    /// Length of the bounded queue in front of the writer thread, in messages (default:
    /// 4096; at least 1). When it is full a call blocks until the writer catches up:
    /// back-pressure, never a silent drop.
    pub queue: usize,
}

impl RecordOptions {
    /// Options for a recording at `path`, everything else at its default.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        RecordOptions {
            path: path.into(),
            flush_every: Duration::from_secs(1),
            compression: true,
            queue: 4096,
        }
    }
}

/// A named metadata record: (name, string map), e.g. `("run", {seed: "42", ...})`.
pub type MetadataRecord = (String, BTreeMap<String, String>);

/// What the run is: written first, as MCAP metadata records and attachments, so a recording
/// carries everything needed to reproduce it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunInfo {
    /// Named string maps, e.g. `("run", {procedure, seed, version, ...})`, one metadata
    /// record each, in this order.
    pub metadata: Vec<MetadataRecord>,
    /// Files to embed: the procedure script, instrument definitions, the scene.
    pub attachments: Vec<Attachment>,
}

/// A file embedded in a recording.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Attachment {
    /// File name, e.g. `instruments/instron-5800.toml`.
    pub name: String,
    /// Media type, e.g. `application/toml` or `text/plain`.
    pub media_type: String,
    /// The bytes.
    pub data: Vec<u8>,
}

/// One instrument as the recorder sees it: its name (the first part of its topics) and its
/// telemetry channels.
#[derive(Clone, Debug, PartialEq)]
pub struct InstrumentInfo {
    /// Instrument name, e.g. `instron`; its topics are `/<name>/command`, `/<name>/reply`,
    /// `/<name>/telemetry`, `/<name>/event` and `/<name>/rate`. Non-empty, without `/`,
    /// whitespace or control characters.
    pub name: String,
    /// Telemetry channels in sample order: (name, unit), e.g. `("load", "N")`. A channel
    /// named `time` is the sample's time and is written once, as the message's `time`;
    /// `seq` is reserved.
    pub channels: Vec<(String, String)>,
    /// Configured telemetry sample rate at the start [Hz]; changes are recorded with
    /// [`Recorder::rate_changed`](super::Recorder::rate_changed).
    pub rate: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_documented_ones() {
        let o = RecordOptions::new("a.mcap");
        assert_eq!(o.path, PathBuf::from("a.mcap"));
        assert_eq!(o.flush_every, Duration::from_secs(1));
        assert!(o.compression);
        assert_eq!(o.queue, 4096);
    }
}
