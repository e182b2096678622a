//! What can go wrong writing, reading or recovering a recording.
//!
//! A file that ends early (a run that was killed) is told apart from a file that is damaged
//! inside (a CRC that does not match); both messages point at `granlab recover`, which
//! rescues what is still valid.

use std::path::PathBuf;

/// The advice every "this file is not whole" message ends with.
const RECOVER_HINT: &str = "`granlab recover <input> <output>` rescues every record up to the \
                            last valid one";

/// An error of the recorder, the readers or recovery.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file could not be created, opened, read, written or synced.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The MCAP library refused a write.
    #[error("{path}: writing the MCAP file failed: {source}")]
    Write {
        /// The file being written.
        path: PathBuf,
        /// What the MCAP library said.
        source: mcap::McapError,
    },
    /// The file ends before its footer: the run that wrote it was probably killed.
    #[error(
        "{path}: not a complete recording ({reason}); the run that wrote it may have been \
         killed. {RECOVER_HINT}"
    )]
    Incomplete {
        /// The file.
        path: PathBuf,
        /// What is missing, e.g. "no end magic: the file stops at byte 81234".
        reason: String,
    },
    /// The file is whole but a record inside it is damaged (a CRC mismatch, a bad record).
    #[error("{path}: the recording is damaged: {source}. {RECOVER_HINT}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What the MCAP library found.
        source: mcap::McapError,
    },
    /// The file does not start with the MCAP magic bytes.
    #[error("{path}: not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// A message's channel does not use the JSON message encoding the readers decode.
    #[error("{path}: topic {topic} uses message encoding {encoding:?}, not \"json\"")]
    NotJson {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// Its message encoding.
        encoding: String,
    },
    /// A message that should be JSON does not parse.
    #[error(
        "{path}: the message on {topic} at log time {log_time_ns} ns is not valid JSON: {source}"
    )]
    Json {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// The message's log time [ns].
        log_time_ns: u64,
        /// What the JSON parser said.
        source: serde_json::Error,
    },
    /// An instrument name that cannot be part of a topic.
    #[error(
        "instrument name {name:?} cannot name a topic: use a non-empty name without '/', \
         whitespace or control characters"
    )]
    InstrumentName {
        /// The name given.
        name: String,
    },
    /// Two instruments with the same name would share topics.
    #[error("two instruments are named {name:?}; their topics would collide")]
    DuplicateInstrument {
        /// The name given twice.
        name: String,
    },
    /// A telemetry channel whose name the recorder uses itself, or given twice.
    #[error(
        "instrument {instrument:?}: telemetry channel {channel:?} {why}; telemetry messages \
         hold `seq`, `time` and one field per channel"
    )]
    TelemetryChannel {
        /// The instrument.
        instrument: String,
        /// The channel name.
        channel: String,
        /// Why it cannot be used ("is reserved", "is given twice", "is empty").
        why: &'static str,
    },
    /// Recovery was asked to write over its own input.
    #[error("{path}: recovery would overwrite its own input; name another output file")]
    SameFile {
        /// The input (and output) path.
        path: PathBuf,
    },
    /// The writer thread stopped without a result (it panicked).
    #[error("{path}: the recording thread stopped unexpectedly; the file may be incomplete")]
    WriterGone {
        /// The file being written.
        path: PathBuf,
    },
}

impl RecordError {
    /// An I/O error on `path`.
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        RecordError::Io {
            path: path.into(),
            source,
        }
    }

    /// A write error of the MCAP library on `path`; I/O errors keep their own variant.
    pub(crate) fn write(path: impl Into<PathBuf>, source: mcap::McapError) -> Self {
        match source {
            mcap::McapError::Io(source) => RecordError::Io {
                path: path.into(),
                source,
            },
            source => RecordError::Write {
                path: path.into(),
                source,
            },
        }
    }

    /// A read error of the MCAP library on `path`: the end of the file means incomplete,
    /// anything else damaged.
    pub(crate) fn read(path: impl Into<PathBuf>, source: mcap::McapError) -> Self {
        let path = path.into();
        match source {
            mcap::McapError::UnexpectedEof => RecordError::Incomplete {
                path,
                reason: "the file ends in the middle of a record".into(),
            },
            mcap::McapError::Io(source) => RecordError::Io { path, source },
            source => RecordError::Corrupt { path, source },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn incomplete_and_corrupt_files_point_at_recover() {
        let incomplete = RecordError::Incomplete {
            path: "run.mcap".into(),
            reason: "no footer".into(),
        };
        let corrupt = RecordError::read(
            "run.mcap",
            mcap::McapError::BadChunkCrc {
                saved: 1,
                calculated: 2,
            },
        );
        for e in [incomplete, corrupt] {
            let text = e.to_string();
            assert!(text.starts_with("run.mcap: "), "{text}");
            assert!(text.contains("granlab recover"), "{text}");
        }
    }

    #[test]
    fn the_end_of_the_file_reads_as_incomplete() {
        let e = RecordError::read("a.mcap", mcap::McapError::UnexpectedEof);
        assert!(matches!(e, RecordError::Incomplete { .. }), "{e:?}");
    }
}
