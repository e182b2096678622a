//! Recordings: every run writes one MCAP file, read back for `granlab info`, replay,
//! validation and analyses, and rescued by `granlab recover` when the run was killed.
//!
//! # Writing
//!
//! A [`Recorder`] owns a writer thread behind a bounded channel ([`writer`]): calls from
//! the simulation side are cheap and block only while the queue is full. The run's
//! metadata records and attachments ([`RunInfo`]) come first, then every schema and
//! channel, then the messages in zstd chunks, then a `recording_end` metadata record, the
//! summary and the footer.
//!
//! **Time.** `log_time` and `publish_time` of every message are simulation time in ns
//! ([`seconds_to_ns`]: rounded to the nearest ns, negative times as 0). Wall-clock time is
//! never written, so the Foxglove timeline is the simulation timeline.
//!
//! **Crash safety.** The writer closes the open chunk and syncs the file every
//! [`RecordOptions::flush_every`] (1 s of wall time by default) and on
//! [`Recorder::flush`]. Chunks are built in memory and written whole, each followed by a
//! provisional end (a footer without summary) that the next write replaces
//! (`record/commit.rs`). A process killed at any moment leaves a whole MCAP file
//! without a summary, holding every message up to the last closed chunk: the official
//! readers read it linearly (Python `mcap`'s `make_reader`, seeking or not, and
//! `StreamReader`, with their defaults; the `mcap` crate's `MessageStream`); our [`info`]
//! and [`messages`] need the summary and refuse the file with [`RecordError::Incomplete`],
//! which points at [`recover`]. That rebuilds a whole file from every valid record.
//! Dropping a `Recorder` (a panic that unwinds, a Ctrl-C handler that returns) finishes the
//! file; only a hard kill needs recovery.
//!
//! ```no_run
//! use granlab::record::{self, InstrumentInfo, RecordOptions, Recorder, RunInfo};
//!
//! # fn main() -> Result<(), record::RecordError> {
//! let instron = InstrumentInfo {
//!     name: "instron".into(),
//!     channels: vec![("time".into(), "s".into()), ("load".into(), "N".into())],
//!     rate: 100.0,
//! };
//! let rec = Recorder::create(RecordOptions::new("run.mcap"), RunInfo::default(), &[instron])?;
//! rec.command(0, 1, 0, 0.0, "*IDN?");
//! rec.reply(0, 1, 0.0, 0.0, Some("granlab,5800"));
//! rec.sample(0, 0, 0.01, &[0.01, 12.5]);
//! let summary = rec.finish()?;
//! assert_eq!(summary.messages["/instron/telemetry"], 1);
//! for m in record::messages("run.mcap", Some(&["/instron/telemetry"]))? {
//!     let m = m?;
//!     println!("{} s: {} N", m.time(), m.data["load"]);
//! }
//! # Ok(())
//! # }
//! ```
//!
//! # Topics
//!
//! Every channel has message encoding `json` and a `jsonschema` schema that describes its
//! messages exactly ([`schema`]); units are in the channel metadata as `unit.<field>`, the
//! instrument as `instrument`. `time` fields are simulation time [s]. A float that was not
//! finite is written as `null`.
//!
//! | Topic | Schema | Body |
//! |---|---|---|
//! | `/<instrument>/command` | `granlab.Command` | `{request, client, time, line}`: a line the instrument took up; log time = `time` |
//! | `/<instrument>/reply` | `granlab.Reply` | `{request, received, answered, latency, reply}`: `reply` is the line, or `null` for a command without reply (an ack); log time = `answered` |
//! | `/<instrument>/telemetry` | `granlab.Telemetry.<instrument>` | `{seq, time, <channel>: value, ...}`, one field per telemetry channel (a channel named `time` is the sample time, written once); metadata `rate` = configured rate at the start [Hz] |
//! | `/<instrument>/event` | `granlab.Event` | `{time, message}` |
//! | `/<instrument>/rate` | `granlab.Rate` | `{time, rate}`: the configured rate [Hz] from `time` on (before the first, the telemetry channel's `rate` metadata) |
//! | `/log` | `foxglove.Log` | `{timestamp: {sec, nsec}, level, message, name, file, line}`, level 1 debug .. 5 fatal |
//! | `/procedure/mark` | `granlab.Mark` | `{time, name, values: {key: number \| string \| bool}}`: a moment the procedure names ([`Recorder::mark`]); log time = `time` |
//! | `/dem/stats` | `granlab.DemStats` | `{time, step, dt, kinetic_energy, contacts, wall_contacts, max_overlap, max_overlap_fraction, bodies, spheres}` |
//! | `/dem/particles` | `foxglove.SceneUpdate` | one entity `particles` in frame `world` with a `SpherePrimitive` per sphere: pose, size = diameter, colour by body ([`body_color`]); for Foxglove's 3D panel |
//! | `/dem/bodies` | `granlab.Bodies` | `{time, positions: [[x, y, z]], orientations: [[x, y, z, w]]}` per body: what analyses read |
//! | `/dem/walls` | `granlab.Walls` | `{time, walls: [{name, kind, origin, active, force}]}` |
//!
//! Metadata records: those of [`RunInfo`] in order, then `recording_end` `{messages,
//! rejected}` (missing from a recovered file of a killed run). Attachments: those of
//! [`RunInfo`], log time 0.
//!
//! **Marks** (`/procedure/mark`, every recording has the channel) are what a procedure says
//! about its own progress, for the validator ([`crate::validate`]) to check against the
//! telemetry. The procedures write, values in these units:
//!
//! | name | values |
//! |---|---|
//! | `prestrain` | `target` (pre-strain, fraction), `height_mm` (column height before it), `extension_mm` (Instron extension at its end); at the moment pre-straining ended |
//! | `unmould` | `lost` (particles lost) |
//! | `test_start` | `test`: `compression`, `bending`, `vibration` or `pull`; `gravity` (the test's, a fraction of 9.81 m/s^2) and `young_mpa` (compression, bending); `hook` (the hook's particle index) and `bed_top_mm` (pull) |
//! | `schedule` | `frequency_hz`, `start_g`, `step_g`, `interval_s`, `nominal_interval_s` (the lab protocol's interval, 10); at the shaker's `INITiate` |
//! | `test_end` | `test`, `instrument` (`instron`, `shaker`), `criterion` (`strain`, `extension`, `contact`, `drop`, `load`), `target` (strain as a fraction, extension [mm], load [N]), `reason` (the instrument's reported reason) |
//!
//! A procedure describes itself in a `procedure` metadata record ([`schema::PROCEDURE_METADATA`]):
//! `name`, `time_scale` (1 for the lab's timing; more than 1 when the protocol was compressed
//! by that factor), and its parameters.
//!
//! # Reading and recovery
//!
//! [`info`], [`messages`], [`metadata`] and [`attachments`] read a whole recording
//! ([`read`]); [`recover`] rescues a damaged one ([`recover`](mod@recover)).

pub(crate) mod commit;
pub mod encode;
pub mod error;
pub mod options;
pub mod payload;
pub mod read;
pub mod recover;
pub mod schema;
mod sink;
pub mod writer;

#[cfg(test)]
pub(crate) mod testing;

pub use encode::{body_color, ns_to_seconds, seconds_to_ns};
pub use error::RecordError;
pub use options::{Attachment, InstrumentInfo, MetadataRecord, RecordOptions, RunInfo};
pub use payload::{
    ContactSnapshot, LogLevel, ParticleSnapshot, StatsRecord, TemplateSnapshot, WallSnapshot,
};
pub use read::{
    attachments, info, messages, metadata, AttachmentInfo, ChannelInfo, Messages, RecordedMessage,
    RecordingInfo,
};
pub use recover::{recover, Loss, RecoverReport};
pub use schema::InstrumentTopic;
pub use writer::{RecordSummary, Recorder};
