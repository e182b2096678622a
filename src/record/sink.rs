//! The writer thread: takes the recorder's calls off the queue, encodes them, writes them
//! through `mcap::Writer`, and flushes (closes the chunk, syncs the file) on time and on
//! request. See [`writer`](super::writer) for the behaviour callers see.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mcap::records::{MessageHeader, Metadata};

use super::commit::CommitFile;
use super::encode::{self, seconds_to_ns, sphere_count};
use super::error::RecordError;
use super::options::InstrumentInfo;
use super::payload::{LogLevel, ParticleSnapshot, StatsRecord};
use super::schema::{self, InstrumentTopic, SchemaDef};
use super::writer::RecordSummary;

/// How many rejected calls are described in [`RecordSummary::rejections`].
const REJECTIONS_KEPT: usize = 16;

/// One call, carried to the writer thread.
pub(super) enum Op {
    Command {
        instrument: usize,
        request: u64,
        client: u64,
        time: f64,
        line: String,
    },
    Reply {
        instrument: usize,
        request: u64,
        received: f64,
        answered: f64,
        reply: Option<String>,
    },
    Sample {
        instrument: usize,
        seq: u64,
        time: f64,
        values: Vec<f64>,
    },
    Event {
        instrument: usize,
        time: f64,
        message: String,
    },
    Rate {
        instrument: usize,
        time: f64,
        rate: f64,
    },
    Log {
        time: f64,
        level: LogLevel,
        name: String,
        message: String,
        file: String,
        line: u32,
    },
    Mark {
        time: f64,
        name: String,
        values: serde_json::Map<String, serde_json::Value>,
    },
    Stats {
        time: f64,
        stats: StatsRecord,
    },
    Snapshot {
        time: f64,
        snapshot: Box<ParticleSnapshot>,
    },
    Flush(SyncSender<()>),
    Finish,
}

/// Channel ids of one instrument.
struct InstrumentChannels {
    name: String,
    command: u16,
    reply: u16,
    telemetry: u16,
    event: u16,
    rate: u16,
    telemetry_channels: Vec<String>,
}

/// Every channel id, by what it carries.
pub(super) struct Channels {
    instruments: Vec<InstrumentChannels>,
    log: u16,
    mark: u16,
    stats: u16,
    particles: u16,
    bodies: u16,
    walls: u16,
    contacts: u16,
    /// Topic of each channel id.
    topics: BTreeMap<u16, String>,
}

impl Channels {
    /// Registers every schema and channel, instruments first.
    pub(super) fn register(
        w: &mut mcap::Writer<CommitFile>,
        instruments: &[InstrumentInfo],
    ) -> mcap::McapResult<Channels> {
        let mut topics = BTreeMap::new();
        let mut add = |w: &mut mcap::Writer<CommitFile>,
                       def: SchemaDef,
                       topic: String,
                       metadata: BTreeMap<String, String>|
         -> mcap::McapResult<u16> {
            let s = w.add_schema(&def.name, schema::SCHEMA_ENCODING, def.text.as_bytes())?;
            let c = w.add_channel(s, &topic, schema::MESSAGE_ENCODING, &metadata)?;
            topics.insert(c, topic);
            Ok(c)
        };
        let mut list = Vec::with_capacity(instruments.len());
        for i in instruments {
            let mut ids = [0u16; 5];
            for (slot, kind) in ids.iter_mut().zip(InstrumentTopic::ALL) {
                let def = match kind {
                    InstrumentTopic::Command => schema::command_schema(),
                    InstrumentTopic::Reply => schema::reply_schema(),
                    InstrumentTopic::Telemetry => schema::telemetry_schema(&i.name, &i.channels),
                    InstrumentTopic::Event => schema::event_schema(),
                    InstrumentTopic::Rate => schema::rate_schema(),
                };
                let metadata = schema::instrument_metadata(kind, &i.name, &i.channels, i.rate);
                *slot = add(w, def, kind.topic(&i.name), metadata)?;
            }
            list.push(InstrumentChannels {
                name: i.name.clone(),
                command: ids[0],
                reply: ids[1],
                telemetry: ids[2],
                event: ids[3],
                rate: ids[4],
                telemetry_channels: i.channels.iter().map(|(c, _)| c.clone()).collect(),
            });
        }
        let log = add(
            w,
            schema::log_schema(),
            schema::LOG_TOPIC.into(),
            BTreeMap::new(),
        )?;
        let mark = add(
            w,
            schema::mark_schema(),
            schema::MARK_TOPIC.into(),
            schema::mark_metadata(),
        )?;
        let stats = add(
            w,
            schema::stats_schema(),
            schema::STATS_TOPIC.into(),
            schema::stats_metadata(),
        )?;
        let particles = add(
            w,
            schema::scene_update_schema(),
            schema::PARTICLES_TOPIC.into(),
            schema::particles_metadata(),
        )?;
        let bodies = add(
            w,
            schema::bodies_schema(),
            schema::BODIES_TOPIC.into(),
            schema::bodies_metadata(),
        )?;
        let walls = add(
            w,
            schema::walls_schema(),
            schema::WALLS_TOPIC.into(),
            schema::walls_metadata(),
        )?;
        let contacts = add(
            w,
            schema::contacts_schema(),
            schema::CONTACTS_TOPIC.into(),
            schema::contacts_metadata(),
        )?;
        Ok(Channels {
            instruments: list,
            log,
            mark,
            stats,
            particles,
            bodies,
            walls,
            contacts,
            topics,
        })
    }
}

/// The writer thread's state.
pub(super) struct Sink {
    path: PathBuf,
    writer: mcap::Writer<CommitFile>,
    /// A second handle on the file, for `sync_data` (the writer owns the first).
    sync: File,
    channels: Channels,
    /// Next MCAP sequence number per channel.
    sequence: BTreeMap<u16, u32>,
    /// Messages written so far.
    written: u64,
    /// Reused JSON buffer.
    buf: Vec<u8>,
    /// The first error; once set, messages are no longer written.
    error: Option<RecordError>,
    failed: Arc<AtomicBool>,
    rejected: u64,
    rejections: Vec<String>,
    flush_every: Duration,
    /// When the oldest message not yet flushed was written.
    unflushed_since: Option<Instant>,
}

impl Sink {
    /// A sink writing to `writer`, with `sync` a second handle on the same file.
    pub(super) fn new(
        path: PathBuf,
        writer: mcap::Writer<CommitFile>,
        sync: File,
        channels: Channels,
        failed: Arc<AtomicBool>,
        flush_every: Duration,
    ) -> Sink {
        Sink {
            path,
            writer,
            sync,
            channels,
            sequence: BTreeMap::new(),
            written: 0,
            buf: Vec::with_capacity(1024),
            error: None,
            failed,
            rejected: 0,
            rejections: Vec::new(),
            flush_every,
            unflushed_since: None,
        }
    }

    pub(super) fn run(mut self, rx: Receiver<Op>) -> Result<RecordSummary, RecordError> {
        loop {
            let deadline = match (self.unflushed_since, self.flush_every.is_zero()) {
                (Some(t), false) => Some(t + self.flush_every),
                _ => None,
            };
            let op = match deadline {
                Some(deadline) => {
                    match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
                        Ok(op) => Some(op),
                        Err(RecvTimeoutError::Timeout) => None,
                        Err(RecvTimeoutError::Disconnected) => Some(Op::Finish),
                    }
                }
                None => Some(rx.recv().unwrap_or(Op::Finish)),
            };
            match op {
                Some(Op::Finish) => return self.finish(),
                Some(Op::Flush(ack)) => {
                    self.flush();
                    let _ = ack.send(());
                }
                Some(op) => {
                    self.handle(op);
                    // Checked after every message too: under a steady stream the queue is
                    // never empty long enough for the timeout to fire.
                    let due = self
                        .unflushed_since
                        .is_some_and(|t| t.elapsed() >= self.flush_every);
                    if due && !self.flush_every.is_zero() {
                        self.flush();
                    }
                }
                None => self.flush(),
            }
        }
    }

    fn fail(&mut self, error: RecordError) {
        if self.error.is_none() {
            self.error = Some(error);
            self.failed.store(true, Ordering::Relaxed);
        }
    }

    fn reject(&mut self, why: impl FnOnce() -> String) {
        self.rejected += 1;
        if self.rejections.len() < REJECTIONS_KEPT {
            self.rejections.push(why());
        }
    }

    /// Closes the open chunk, flushes the buffer and syncs the file.
    fn flush(&mut self) {
        self.unflushed_since = None;
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.writer.flush() {
            let e = RecordError::write(&self.path, e);
            return self.fail(e);
        }
        if let Err(e) = self.sync.sync_data() {
            let e = RecordError::io(&self.path, e);
            self.fail(e);
        }
    }

    /// Writes the JSON in `self.buf` on `channel` at `time` [s].
    fn emit(&mut self, channel: u16, log_time: u64) {
        if self.error.is_some() {
            return;
        }
        let sequence = self.sequence.entry(channel).or_insert(0);
        let header = MessageHeader {
            channel_id: channel,
            sequence: *sequence,
            log_time,
            publish_time: log_time,
        };
        *sequence = sequence.wrapping_add(1);
        if let Err(e) = self.writer.write_to_known_channel(&header, &self.buf) {
            let e = RecordError::write(&self.path, e);
            return self.fail(e);
        }
        self.written += 1;
        if self.unflushed_since.is_none() {
            self.unflushed_since = Some(Instant::now());
        }
    }

    /// The channels of instrument number `i`, or a rejection.
    fn instrument(&mut self, i: usize, what: &str) -> Option<usize> {
        if i < self.channels.instruments.len() {
            Some(i)
        } else {
            let n = self.channels.instruments.len();
            self.reject(|| format!("{what} for instrument {i}, but there are only {n}"));
            None
        }
    }

    fn handle(&mut self, op: Op) {
        if self.error.is_some() {
            return;
        }
        match op {
            Op::Command {
                instrument,
                request,
                client,
                time,
                line,
            } => {
                let Some(i) = self.instrument(instrument, "a command") else {
                    return;
                };
                encode::command(&mut self.buf, request, client, time, &line);
                self.emit(self.channels.instruments[i].command, seconds_to_ns(time));
            }
            Op::Reply {
                instrument,
                request,
                received,
                answered,
                reply,
            } => {
                let Some(i) = self.instrument(instrument, "a reply") else {
                    return;
                };
                encode::reply(&mut self.buf, request, received, answered, reply.as_deref());
                self.emit(self.channels.instruments[i].reply, seconds_to_ns(answered));
            }
            Op::Sample {
                instrument,
                seq,
                time,
                values,
            } => {
                let Some(i) = self.instrument(instrument, "a sample") else {
                    return;
                };
                let expected = self.channels.instruments[i].telemetry_channels.len();
                if values.len() != expected {
                    let name = self.channels.instruments[i].name.clone();
                    self.reject(|| {
                        format!(
                            "sample {seq} of {name} at t = {time} s has {} values for {expected} \
                             channels (missing ones written as null, extra ones dropped)",
                            values.len()
                        )
                    });
                }
                let ch = &self.channels.instruments[i];
                encode::telemetry(&mut self.buf, seq, time, &ch.telemetry_channels, &values);
                self.emit(ch.telemetry, seconds_to_ns(time));
            }
            Op::Event {
                instrument,
                time,
                message,
            } => {
                let Some(i) = self.instrument(instrument, "an event") else {
                    return;
                };
                encode::event(&mut self.buf, time, &message);
                self.emit(self.channels.instruments[i].event, seconds_to_ns(time));
            }
            Op::Rate {
                instrument,
                time,
                rate,
            } => {
                let Some(i) = self.instrument(instrument, "a rate change") else {
                    return;
                };
                encode::rate(&mut self.buf, time, rate);
                self.emit(self.channels.instruments[i].rate, seconds_to_ns(time));
            }
            Op::Log {
                time,
                level,
                name,
                message,
                file,
                line,
            } => {
                let t = seconds_to_ns(time);
                encode::log(&mut self.buf, t, level, &name, &message, &file, line);
                self.emit(self.channels.log, t);
            }
            Op::Mark { time, name, values } => {
                encode::mark(&mut self.buf, time, &name, &values);
                self.emit(self.channels.mark, seconds_to_ns(time));
            }
            Op::Stats { time, stats } => {
                encode::stats(&mut self.buf, time, &stats);
                self.emit(self.channels.stats, seconds_to_ns(time));
            }
            Op::Snapshot { time, snapshot } => {
                let s = &*snapshot;
                let n = s.positions.len();
                if s.radii.len() != n || s.body.len() != n {
                    let (r, b, k) = (s.radii.len(), s.body.len(), sphere_count(s));
                    self.reject(|| {
                        format!(
                            "snapshot at t = {time} s has {n} positions, {r} radii and {b} body \
                             indices: {k} spheres drawn"
                        )
                    });
                }
                if s.body_orientations.len() != s.body_positions.len() {
                    let (p, o) = (s.body_positions.len(), s.body_orientations.len());
                    self.reject(|| {
                        format!(
                            "snapshot at t = {time} s has {p} body positions and {o} orientations"
                        )
                    });
                }
                let (nb, nt) = (s.body_positions.len(), s.templates.len());
                if !s.body_template.is_empty()
                    && (s.body_template.len() != nb
                        || s.body_template.iter().any(|&k| k as usize >= nt))
                {
                    let k = s.body_template.len();
                    self.reject(|| {
                        format!(
                            "snapshot at t = {time} s has {k} body templates for {nb} bodies, \
                             some not among its {nt} templates"
                        )
                    });
                }
                let t = seconds_to_ns(time);
                encode::particles(&mut self.buf, t, s);
                self.emit(self.channels.particles, t);
                encode::bodies(&mut self.buf, time, s);
                self.emit(self.channels.bodies, t);
                encode::walls(&mut self.buf, time, s);
                self.emit(self.channels.walls, t);
                encode::contacts(&mut self.buf, time, s);
                self.emit(self.channels.contacts, t);
            }
            Op::Flush(_) | Op::Finish => {}
        }
    }

    /// The end of the file: `recording_end` metadata, summary, footer, magic, sync.
    fn finish(mut self) -> Result<RecordSummary, RecordError> {
        if let Some(e) = self.error.take() {
            // Try to leave a readable file all the same; the first error is what counts.
            let _ = self.writer.finish();
            return Err(e);
        }
        let path = self.path.clone();
        let werr = |e| RecordError::write(&path, e);
        let mut end = BTreeMap::new();
        end.insert("messages".to_string(), self.written.to_string());
        end.insert("rejected".to_string(), self.rejected.to_string());
        self.writer
            .write_metadata(&Metadata {
                name: schema::END_METADATA.into(),
                metadata: end,
            })
            .map_err(werr)?;
        let summary = self.writer.finish().map_err(werr)?;
        let Sink {
            writer,
            sync,
            channels,
            rejected,
            rejections,
            ..
        } = self;
        writer
            .into_inner()
            .into_file()
            .map_err(|e| RecordError::io(&path, e))?;
        sync.sync_all().map_err(|e| RecordError::io(&path, e))?;
        let bytes = sync
            .metadata()
            .map_err(|e| RecordError::io(&path, e))?
            .len();
        let stats = summary.stats.unwrap_or_default();
        let messages = channels
            .topics
            .iter()
            .map(|(id, topic)| {
                let n = stats.channel_message_counts.get(id).copied().unwrap_or(0);
                (topic.clone(), n)
            })
            .collect();
        let (start, end) = if stats.message_count == 0 {
            (0.0, 0.0)
        } else {
            (
                encode::ns_to_seconds(stats.message_start_time),
                encode::ns_to_seconds(stats.message_end_time),
            )
        };
        Ok(RecordSummary {
            path,
            messages,
            total_messages: stats.message_count,
            bytes,
            start,
            end,
            duration: end - start,
            chunks: stats.chunk_count,
            rejected,
            rejections,
        })
    }
}
