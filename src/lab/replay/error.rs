//! What can go wrong opening or running a replay.

use std::net::SocketAddr;
use std::path::PathBuf;

use crate::record::RecordError;

/// Why a recording cannot be replayed, or why a replay stopped.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording cannot be read: missing, not MCAP, truncated (the message points at
    /// `granlab recover`), damaged.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The recording holds no message at all, so it has no time range to replay.
    #[error("{path}: the recording holds no messages")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The recording has no instrument telemetry or reply topic.
    #[error("{path}: nothing to replay: the recording has no instrument telemetry or reply topic")]
    NothingToReplay {
        /// The file.
        path: PathBuf,
    },
    /// The replay rate is not a positive finite number.
    #[error(
        "replay rate {rate}: it must be a positive number (1 = the recorded timing, 10 = ten \
         times faster)"
    )]
    BadRate {
        /// The rate asked for.
        rate: f64,
    },
    /// The start time is not within the recording.
    #[error(
        "start time {start} s is outside the recording, which runs from {first:.6} s to \
         {end:.6} s of simulation time"
    )]
    StartOutside {
        /// The start time asked for [s].
        start: f64,
        /// The recording's first message [s].
        first: f64,
        /// The recording's last message [s].
        end: f64,
    },
    /// Looping from a start time that leaves nothing to replay.
    #[error(
        "cannot loop from t = {start:.6} s: the recording ends there (it runs from {first:.6} \
         s to {start:.6} s)"
    )]
    EmptyLoop {
        /// The start time, which is the recording's end [s].
        start: f64,
        /// The recording's first message [s].
        first: f64,
    },
    /// A topic to re-serve that the recording does not have.
    #[error("no topic {topic} in the recording; its topics are: {}", topics.join(", "))]
    UnknownTopic {
        /// The topic asked for.
        topic: String,
        /// Every topic of the recording.
        topics: Vec<String>,
    },
    /// A topic of the recording that is not re-served on an instrument port.
    #[error(
        "topic {topic} is not replayed: only instrument telemetry and reply topics are ({})",
        replayable.join(", ")
    )]
    NotReplayable {
        /// The topic asked for.
        topic: String,
        /// The recording's topics that can be replayed.
        replayable: Vec<String>,
    },
    /// No replayed instrument has this name.
    #[error("no instrument called {name} in the replay; it replays: {}", instruments.join(", "))]
    UnknownInstrument {
        /// The name asked for.
        name: String,
        /// The instruments replayed.
        instruments: Vec<String>,
    },
    /// A port could not be bound.
    #[error("cannot listen on {addr} for {name}: {error}")]
    Bind {
        /// Instrument.
        name: String,
        /// Address.
        addr: SocketAddr,
        /// The system's message.
        error: std::io::Error,
    },
    /// A recorded message lacks a field the replay needs.
    #[error("{path}: a message on {topic} at t = {time:.9} s has no {field} field")]
    BadMessage {
        /// The file.
        path: PathBuf,
        /// Its topic.
        topic: String,
        /// Its log time [s].
        time: f64,
        /// The field that is missing or of the wrong type.
        field: &'static str,
    },
    /// The task reading the recording stopped unexpectedly (a bug).
    #[error("the recording reader stopped unexpectedly: {0}")]
    Reader(String),
}
