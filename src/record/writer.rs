//! The recorder: cheap calls on the simulation side, one writer thread behind a bounded
//! channel on the other.
//!
//! Each call packs its arguments into a message and sends it on a
//! `std::sync::mpsc::sync_channel`; when the queue is full the call blocks until the writer
//! has caught up (back-pressure: nothing is dropped). The writer thread encodes the JSON,
//! writes it through `mcap::Writer` into zstd chunks, and closes the open chunk and syncs
//! the file (`File::sync_data` on a `try_clone` of the handle) every
//! [`RecordOptions::flush_every`] of wall time and on [`Recorder::flush`].
//!
//! The `mcap` writer does not write to the file itself but to a `CommitFile`
//! (`record/commit.rs`), which keeps the open chunk in memory and writes each chunk
//! whole, in one write, once it is closed (by a flush or on reaching 1 MiB), followed by a
//! provisional end: a data end and a footer without summary, overwritten by the next
//! commit. A process that is killed therefore leaves a whole MCAP file without a summary:
//! every chunk closed by then, with its message indexes once flushed, and the provisional
//! end. What is lost is what never left memory: the open chunk (the messages since a chunk
//! last closed, at most [`RecordOptions::flush_every`] of wall time's worth) and the
//! summary. (A kill in the middle of that one write can leave part of it, at whose start
//! readers stop.) The official readers read the file linearly (Python `mcap`'s
//! `make_reader` and `StreamReader` with their defaults); ours need the summary and point
//! at `granlab recover`, which rebuilds a whole file from it. Before the first chunk closes
//! the file is empty. A finished file holds exactly the bytes the `mcap` writer produced.
//!
//! An error on the writer thread (a full disk) is kept, later calls become no-ops, and
//! [`Recorder::finish`] returns it. A call that names an instrument the recorder was not
//! given, or passes the wrong number of telemetry values, is not an error of the file: it
//! is counted in [`RecordSummary::rejected`] and the rest goes on.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;

use mcap::records::Metadata;
use mcap::{Compression, WriteOptions};

use super::commit::CommitFile;
use super::error::RecordError;
use super::options::{InstrumentInfo, RecordOptions, RunInfo};
use super::payload::{LogLevel, ParticleSnapshot, StatsRecord};
use super::sink::{Channels, Op, Sink};

/// Target uncompressed chunk size [bytes]: a chunk closes at this size even between
/// flushes.
const CHUNK_SIZE: u64 = 1 << 20;

/// The `mcap` writer options every granlab file is written with (the recorder and
/// recovery): zstd or no compression, 1 MiB chunks, no profile, a fixed library string
/// (so a crate update does not change the bytes) and one compression thread (the same
/// bytes on any machine).
pub(crate) fn write_options(compression: bool) -> WriteOptions {
    WriteOptions::new()
        .compression(compression.then_some(Compression::Zstd))
        .chunk_size(Some(CHUNK_SIZE))
        .profile("")
        .library(concat!("granlab/", env!("CARGO_PKG_VERSION")))
        .compression_threads(1)
}

/// What a finished recording holds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordSummary {
    /// The file.
    pub path: PathBuf,
    /// Messages per topic, every topic listed (0 for a topic that got none).
    pub messages: BTreeMap<String, u64>,
    /// Messages in all.
    pub total_messages: u64,
    /// File size [bytes].
    pub bytes: u64,
    /// Earliest log time [s], 0 without messages.
    pub start: f64,
    /// Latest log time [s], 0 without messages.
    pub end: f64,
    /// `end - start` [s].
    pub duration: f64,
    /// Chunks written.
    pub chunks: u32,
    /// Calls that could not be recorded (an unknown instrument index, a snapshot whose
    /// lists disagree in length, the wrong number of telemetry values).
    pub rejected: u64,
    /// The first few of those, described.
    pub rejections: Vec<String>,
}

/// Records a run into one MCAP file. Every method but [`flush`](Self::flush) and
/// [`finish`](Self::finish) returns at once (or blocks while the queue is full); see the
/// [module docs](self).
///
/// Dropping a recorder without calling `finish` finishes the file all the same (the Ctrl-C
/// path), but any error is then lost.
pub struct Recorder {
    path: PathBuf,
    tx: Option<SyncSender<Op>>,
    thread: Option<JoinHandle<Result<RecordSummary, RecordError>>>,
    failed: Arc<AtomicBool>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("failed", &self.failed.load(Ordering::Relaxed))
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Creates the file, writes the run's metadata and attachments, registers every topic,
    /// and starts the writer thread. Errors here (a path that cannot be created, a bad
    /// instrument name) are returned at once.
    pub fn create(
        options: RecordOptions,
        info: RunInfo,
        instruments: &[InstrumentInfo],
    ) -> Result<Recorder, RecordError> {
        check_instruments(instruments)?;
        let path = options.path.clone();
        let file = File::create(&path).map_err(|e| RecordError::io(&path, e))?;
        let sync = file.try_clone().map_err(|e| RecordError::io(&path, e))?;
        let mut writer = write_options(options.compression)
            .create(CommitFile::new(file))
            .map_err(|e| RecordError::write(&path, e))?;
        let werr = |e| RecordError::write(&path, e);
        // Metadata and attachments first: each closes the open chunk, and written after a
        // schema they would leave a chunk of nothing but schema records.
        for (name, values) in info.metadata {
            writer
                .write_metadata(&Metadata {
                    name,
                    metadata: values,
                })
                .map_err(werr)?;
        }
        for a in info.attachments {
            writer
                .attach(&mcap::Attachment {
                    log_time: 0,
                    create_time: 0,
                    name: a.name,
                    media_type: a.media_type,
                    data: a.data.into(),
                })
                .map_err(werr)?;
        }
        let channels = Channels::register(&mut writer, instruments).map_err(werr)?;
        let (tx, rx) = mpsc::sync_channel(options.queue.max(1));
        let failed = Arc::new(AtomicBool::new(false));
        let sink = Sink::new(
            path.clone(),
            writer,
            sync,
            channels,
            failed.clone(),
            options.flush_every,
        );
        let thread = std::thread::Builder::new()
            .name("granlab-record".into())
            .spawn(move || sink.run(rx))
            .map_err(|e| RecordError::io(&path, e))?;
        Ok(Recorder {
            path,
            tx: Some(tx),
            thread: Some(thread),
            failed,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn send(&self, op: Op) {
        if self.failed.load(Ordering::Relaxed) {
            return;
        }
        if let Some(tx) = &self.tx {
            // A closed channel means the thread is gone; `finish` reports why.
            let _ = tx.send(op);
        }
    }

    /// A command line that instrument number `instrument` (its index in the list given to
    /// [`create`](Self::create)) took up at simulation time `time` [s], as request number
    /// `request` from connection `client`.
    pub fn command(&self, instrument: usize, request: u64, client: u64, time: f64, line: &str) {
        self.send(Op::Command {
            instrument,
            request,
            client,
            time,
            line: line.to_string(),
        });
    }

    /// The answer to request `request`: taken up at `received` [s], answered at `answered`
    /// [s] (the message's log time), with reply line `reply`, or `None` for a command that
    /// has no reply (recorded as an ack with a `null` reply).
    pub fn reply(
        &self,
        instrument: usize,
        request: u64,
        received: f64,
        answered: f64,
        reply: Option<&str>,
    ) {
        self.send(Op::Reply {
            instrument,
            request,
            received,
            answered,
            reply: reply.map(str::to_string),
        });
    }

    /// Telemetry sample number `seq` taken at `time` [s]: one value per channel of the
    /// instrument, in its order, in the channel's unit.
    pub fn sample(&self, instrument: usize, seq: u64, time: f64, values: &[f64]) {
        self.send(Op::Sample {
            instrument,
            seq,
            time,
            values: values.to_vec(),
        });
    }

    /// Something the instrument did or noticed at `time` [s] (a state change, a limit).
    pub fn event(&self, instrument: usize, time: f64, message: &str) {
        self.send(Op::Event {
            instrument,
            time,
            message: message.to_string(),
        });
    }

    /// A procedure log line at `time` [s], from `file`:`line` of the script `name`.
    pub fn log(
        &self,
        time: f64,
        level: LogLevel,
        name: &str,
        message: &str,
        file: &str,
        line: u32,
    ) {
        self.send(Op::Log {
            time,
            level,
            name: name.to_string(),
            message: message.to_string(),
            file: file.to_string(),
            line,
        });
    }

    /// A mark of the procedure at `time` [s] (the message's log time) on `/procedure/mark`:
    /// a moment it names (`prestrain`, `test_start`, `test_end`, ...) with the values that
    /// describe it, each a number, a string or a boolean. The values are copied.
    pub fn mark(&self, time: f64, name: &str, values: &serde_json::Map<String, serde_json::Value>) {
        self.send(Op::Mark {
            time,
            name: name.to_string(),
            values: values.clone(),
        });
    }

    /// Engine statistics at `time` [s].
    pub fn stats(&self, time: f64, stats: &StatsRecord) {
        self.send(Op::Stats {
            time,
            stats: stats.clone(),
        });
    }

    /// The particles and walls at `time` [s]: one message each on `/dem/particles`,
    /// `/dem/bodies` and `/dem/walls`. The snapshot is copied; budget snapshots by strain
    /// or a few per second, not per step.
    pub fn snapshot(&self, time: f64, snapshot: &ParticleSnapshot) {
        self.send(Op::Snapshot {
            time,
            snapshot: Box::new(snapshot.clone()),
        });
    }

    /// The instrument's configured telemetry rate became `rate` [Hz] at `time` [s].
    pub fn rate_changed(&self, instrument: usize, time: f64, rate: f64) {
        self.send(Op::Rate {
            instrument,
            time,
            rate,
        });
    }

    /// Closes the open chunk and syncs the file now; returns once that is done (or at once
    /// if the writer has failed), so everything recorded before the call survives a crash
    /// after it.
    pub fn flush(&self) {
        if self.failed.load(Ordering::Relaxed) {
            return;
        }
        let Some(tx) = &self.tx else { return };
        let (ack, done) = mpsc::sync_channel(1);
        if tx.send(Op::Flush(ack)).is_ok() {
            let _ = done.recv();
        }
    }

    /// Writes everything still queued, the `recording_end` metadata record, the summary,
    /// the footer and the end magic, syncs the file, and says what it holds. The first
    /// error of the writer thread, if any, is returned instead.
    pub fn finish(mut self) -> Result<RecordSummary, RecordError> {
        self.close()
    }

    fn close(&mut self) -> Result<RecordSummary, RecordError> {
        if let Some(tx) = self.tx.take() {
            // Sent even after a failure: the thread drains the queue and stops.
            let _ = tx.send(Op::Finish);
        }
        match self.thread.take() {
            Some(thread) => thread.join().unwrap_or_else(|_| {
                Err(RecordError::WriterGone {
                    path: self.path.clone(),
                })
            }),
            None => Err(RecordError::WriterGone {
                path: self.path.clone(),
            }),
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.close();
        }
    }
}

/// Rejects instrument lists whose topics or telemetry fields would be ambiguous.
fn check_instruments(instruments: &[InstrumentInfo]) -> Result<(), RecordError> {
    let mut names = std::collections::BTreeSet::new();
    for i in instruments {
        let bad = |c: char| c == '/' || c.is_whitespace() || c.is_control();
        if i.name.is_empty() || i.name.chars().any(bad) {
            return Err(RecordError::InstrumentName {
                name: i.name.clone(),
            });
        }
        if !names.insert(i.name.as_str()) {
            return Err(RecordError::DuplicateInstrument {
                name: i.name.clone(),
            });
        }
        let mut channels = std::collections::BTreeSet::new();
        for (c, _) in &i.channels {
            let why = if c.is_empty() {
                Some("is empty")
            } else if c == "seq" {
                Some("is reserved")
            } else if !channels.insert(c.as_str()) {
                Some("is given twice")
            } else {
                None
            };
            if let Some(why) = why {
                return Err(RecordError::TelemetryChannel {
                    instrument: i.name.clone(),
                    channel: c.clone(),
                    why,
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;
    use crate::record::commit::PROVISIONAL_END;
    use crate::record::schema;
    use crate::record::testing::{instruments, write_small, TempDir};
    use crate::record::{info, messages, recover, InstrumentInfo};

    #[test]
    fn a_finished_recording_says_what_it_holds() {
        let dir = TempDir::new("summary");
        let path = dir.file("a.mcap");
        let s = write_small(&path, true, 50);
        assert_eq!(s.messages["/press/telemetry"], 50);
        assert_eq!(s.messages["/press/command"], 1);
        assert_eq!(s.messages["/press/reply"], 1);
        assert_eq!(s.messages["/door/telemetry"], 0);
        assert_eq!(s.messages["/log"], 1);
        assert_eq!(s.messages["/procedure/mark"], 0);
        for t in [
            "/dem/particles",
            "/dem/bodies",
            "/dem/walls",
            "/dem/contacts",
        ] {
            assert_eq!(s.messages[t], 1, "{t}");
        }
        assert_eq!(s.messages.len(), 2 * 5 + 7);
        assert_eq!(s.total_messages, 50 + 2 + 1 + 4);
        assert_eq!((s.start, s.end), (0.0, 0.5));
        assert_eq!(s.rejected, 0);
        assert_eq!(s.bytes, std::fs::metadata(&path).unwrap().len());
        let i = info(&path).unwrap();
        assert!(i.finished);
        assert_eq!(i.messages, s.total_messages);
        assert_eq!(i.metadata.last().unwrap().0, schema::END_METADATA);
        assert_eq!(i.metadata.last().unwrap().1["messages"], "57");
    }

    #[test]
    fn bad_instrument_lists_are_refused_before_any_file_is_written() {
        let dir = TempDir::new("names");
        let path = dir.file("a.mcap");
        let with = |name: &str, channels: &[&str]| InstrumentInfo {
            name: name.into(),
            channels: channels
                .iter()
                .map(|c| (c.to_string(), "1".into()))
                .collect(),
            rate: 1.0,
        };
        let cases = [
            (vec![with("a/b", &[])], "cannot name a topic"),
            (vec![with("", &[])], "cannot name a topic"),
            (vec![with("two words", &[])], "cannot name a topic"),
            (
                vec![with("x", &[]), with("x", &[])],
                "two instruments are named \"x\"",
            ),
            (vec![with("x", &["seq"])], "\"seq\" is reserved"),
            (vec![with("x", &["a", "a"])], "\"a\" is given twice"),
            (vec![with("x", &[""])], "is empty"),
        ];
        for (list, expected) in cases {
            let e = Recorder::create(RecordOptions::new(&path), RunInfo::default(), &list)
                .unwrap_err()
                .to_string();
            assert!(e.contains(expected), "{e}");
            assert!(!path.exists());
        }
    }

    #[test]
    fn a_path_that_cannot_be_created_is_an_io_error() {
        let dir = TempDir::new("nodir");
        let path = dir.file("missing/dir/a.mcap");
        let e = Recorder::create(
            RecordOptions::new(&path),
            RunInfo::default(),
            &instruments(),
        )
        .unwrap_err();
        assert!(matches!(e, RecordError::Io { .. }), "{e:?}");
    }

    #[test]
    fn calls_that_cannot_be_recorded_are_counted_not_fatal() {
        let dir = TempDir::new("reject");
        let path = dir.file("a.mcap");
        let rec = Recorder::create(
            RecordOptions::new(&path),
            RunInfo::default(),
            &instruments(),
        )
        .unwrap();
        rec.command(5, 1, 0, 0.0, "*RST");
        rec.sample(0, 0, 0.0, &[0.0]);
        rec.sample(0, 1, 0.01, &[0.01, 1.0]);
        rec.snapshot(
            0.0,
            &ParticleSnapshot {
                positions: vec![[0.0; 3]; 2],
                radii: vec![0.001],
                ..ParticleSnapshot::default()
            },
        );
        let s = rec.finish().unwrap();
        assert_eq!(s.rejected, 3);
        assert!(s.rejections[0].contains("instrument 5, but there are only 2"));
        assert!(s.rejections[1].contains("1 values for 2 channels"));
        assert!(s.rejections[2].contains("2 positions, 1 radii and 0 body indices"));
        assert_eq!(s.messages["/press/telemetry"], 2);
        let first = messages(&path, Some(&["/press/telemetry"]))
            .unwrap()
            .next()
            .unwrap()
            .unwrap();
        assert_eq!(
            first.data,
            serde_json::json!({"seq": 0, "time": 0.0, "load": null})
        );
    }

    #[test]
    fn dropping_a_recorder_finishes_the_file() {
        let dir = TempDir::new("drop");
        let path = dir.file("a.mcap");
        {
            let rec = Recorder::create(
                RecordOptions::new(&path),
                RunInfo::default(),
                &instruments(),
            )
            .unwrap();
            rec.event(1, 0.25, "closed");
        }
        let i = info(&path).unwrap();
        assert!(i.finished);
        assert_eq!(i.channel("/door/event").unwrap().messages, 1);
    }

    #[test]
    fn a_queue_of_one_blocks_but_loses_nothing() {
        let dir = TempDir::new("queue");
        let path = dir.file("a.mcap");
        let mut options = RecordOptions::new(&path);
        options.queue = 1;
        let rec = Recorder::create(options, RunInfo::default(), &instruments()).unwrap();
        for k in 0..2000u64 {
            rec.sample(1, k, k as f64 * 0.1, &[(k % 5) as f64]);
        }
        assert_eq!(rec.finish().unwrap().messages["/door/telemetry"], 2000);
    }

    #[test]
    fn without_timed_flushes_the_same_calls_give_the_same_bytes() {
        let dir = TempDir::new("determinism");
        let write = |name: &str| {
            let path = dir.file(name);
            let mut options = RecordOptions::new(&path);
            options.flush_every = Duration::ZERO;
            let rec = Recorder::create(options, RunInfo::default(), &instruments()).unwrap();
            for k in 0..3000u64 {
                let t = k as f64 * 0.01;
                rec.sample(0, k, t, &[t, t.sin()]);
                if k % 1000 == 999 {
                    rec.flush();
                }
            }
            rec.finish().unwrap();
            std::fs::read(path).unwrap()
        };
        assert_eq!(write("a.mcap"), write("b.mcap"));
    }

    #[test]
    fn flush_puts_everything_before_it_on_disk() {
        let dir = TempDir::new("flush");
        let path = dir.file("a.mcap");
        let mut options = RecordOptions::new(&path);
        options.flush_every = Duration::ZERO;
        let rec = Recorder::create(options, RunInfo::default(), &instruments()).unwrap();
        for k in 0..300u64 {
            rec.sample(0, k, k as f64 * 0.01, &[k as f64 * 0.01, 1.0]);
        }
        rec.flush();
        // What a crash right now would leave behind.
        let crashed = dir.file("crashed.mcap");
        std::fs::copy(&path, &crashed).unwrap();
        rec.sample(0, 300, 3.0, &[3.0, 1.0]);
        rec.finish().unwrap();
        // On disk: the finished file's first bytes (the chunk and its indexes), then the
        // provisional end.
        let (crashed_bytes, whole) = (
            std::fs::read(&crashed).unwrap(),
            std::fs::read(&path).unwrap(),
        );
        let (kept, end) = crashed_bytes.split_at(crashed_bytes.len() - PROVISIONAL_END.len());
        assert_eq!(end, PROVISIONAL_END);
        assert!(whole.starts_with(kept) && whole.len() > crashed_bytes.len());
        let e = info(&crashed).unwrap_err().to_string();
        assert!(e.contains("granlab recover"), "{e}");
        let report = recover(&crashed, dir.file("recovered.mcap")).unwrap();
        assert_eq!(report.messages["/press/telemetry"], 300);
        assert_eq!(report.last_log_time_ns, Some(2_990_000_000));
        // Every record on disk is kept; a writer that never finished counts as a loss (what
        // it held in memory), although this one held nothing at the copy.
        assert!(!report.lossless(), "{report}");
        assert_eq!(report.lost, [crate::record::Loss::NoSummary]);
        assert_eq!(report.valid_bytes, report.input_bytes);
    }

    #[test]
    fn the_flush_timer_closes_chunks_without_being_asked() {
        let dir = TempDir::new("timer");
        let path = dir.file("a.mcap");
        let mut options = RecordOptions::new(&path);
        // Past due as soon as a message is written: every message gets its own chunk.
        options.flush_every = Duration::from_nanos(1);
        let rec = Recorder::create(options, RunInfo::default(), &instruments()).unwrap();
        for k in 0..20u64 {
            rec.event(0, k as f64, "tick");
        }
        let s = rec.finish().unwrap();
        assert_eq!(s.messages["/press/event"], 20);
        assert_eq!(s.chunks, 20);
    }

    #[test]
    fn a_recorder_can_be_shared_between_threads() {
        fn shared<T: Send + Sync>() {}
        shared::<Recorder>();
    }

    /// `/dev/full` accepts the open and fails every write with "no space left".
    #[cfg(target_os = "linux")]
    #[test]
    fn a_full_disk_is_reported_by_finish() {
        let mut options = RecordOptions::new("/dev/full");
        options.flush_every = Duration::ZERO;
        let rec = match Recorder::create(options, RunInfo::default(), &instruments()) {
            Ok(rec) => rec,
            Err(e) => {
                assert!(matches!(e, RecordError::Io { .. }), "{e:?}");
                return;
            }
        };
        for k in 0..100u64 {
            rec.sample(0, k, k as f64, &[k as f64, 0.0]);
        }
        rec.flush();
        rec.sample(0, 100, 100.0, &[100.0, 0.0]);
        let e = rec.finish().unwrap_err();
        assert!(
            matches!(&e, RecordError::Io { source, .. } if source.raw_os_error() == Some(28)),
            "{e:?}"
        );
        assert!(e.to_string().starts_with("/dev/full: "), "{e}");
    }
}
