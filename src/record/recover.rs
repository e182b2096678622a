//! Recovery: rescue every valid record of a damaged or truncated recording into a new,
//! whole file.
//!
//! The input is walked record by record from its magic, with the framing checked by hand
//! (opcode, length, does it fit in the file), so that the report can say exactly where the
//! valid part ends. Each chunk is decompressed and its CRC checked before any of its
//! records is kept: a chunk is kept whole or not at all, and a damaged chunk in the middle
//! costs only itself (the walk goes on after it). A killed recorder leaves whole records
//! and the provisional end it writes after every commit (a data end, a footer that points
//! at no summary, the end magic: `record/commit.rs`); that is reported as
//! [`Loss::NoSummary`]: every record on disk is kept, but what the writer held in memory is
//! lost. Files of granlab before that, and of writers straight to a file, end instead in
//! the chunk that was open when the writer was killed, still with the placeholder header
//! the writer patches when it closes a chunk (all lengths `!0`); it is reported as lost,
//! with its bytes. Schemas and channels keep their ids; messages, metadata and attachments
//! are copied in file order; indexes, statistics and the summary are rebuilt by the
//! writer.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read};
use std::path::{Path, PathBuf};

use mcap::records::{op, MessageHeader, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::MAGIC;

use super::error::RecordError;
use super::writer::write_options;

/// The largest decompressed chunk, or record inside one, that recovery accepts [bytes]:
/// far above the 1 MiB chunks granlab writes (a chunk grows past that only to hold one
/// large message, such as a snapshot of many particles).
pub const CHUNK_LIMIT: usize = 1 << 30;

/// Something of the input that did not make it into the output.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Loss {
    /// The chunk that was open when the writer stopped: its header is still the
    /// placeholder, so its length is unknown. Holds the messages after the last flush.
    /// Only in files whose writer wrote chunks straight to the file (granlab before its
    /// recorder committed whole records, other writers).
    UnfinishedChunk {
        /// Where it starts [byte offset].
        offset: u64,
        /// Its bytes, to the end of the file.
        bytes: u64,
    },
    /// A chunk that does not decompress or whose CRC does not match; skipped whole.
    BadChunk {
        /// Where it starts [byte offset].
        offset: u64,
        /// Its length [bytes].
        bytes: u64,
        /// What was wrong.
        reason: String,
    },
    /// A record whose length runs past the end of the file.
    TruncatedRecord {
        /// Where it starts [byte offset].
        offset: u64,
        /// Its opcode.
        opcode: u8,
        /// The length it claims [bytes].
        length: u64,
        /// The bytes there were, to the end of the file.
        available: u64,
    },
    /// A record that fits but does not parse (or an attachment whose CRC does not match).
    BadRecord {
        /// Where it starts [byte offset].
        offset: u64,
        /// Its opcode.
        opcode: u8,
        /// What was wrong.
        reason: String,
    },
    /// Messages whose channel record is lost, so they cannot be written.
    OrphanMessages {
        /// The channel id they name.
        channel: u16,
        /// How many.
        count: u64,
    },
    /// Bytes after the end magic, or too few to frame a record.
    TrailingBytes {
        /// Where they start [byte offset].
        offset: u64,
        /// How many.
        bytes: u64,
    },
    /// The file has no footer (nor, usually, data end or summary): the writer never
    /// finished. The output's summary and indexes are rebuilt; no data is lost by this.
    NoFooter,
    /// A footer that points at no summary: the provisional end a recorder writes after
    /// every commit, so the writer never finished (killed after its last flush). Every
    /// record on disk is kept and the summary rebuilt, but what the writer held in memory
    /// (the messages after its last flush, at most `flush_every` of wall time) never
    /// reached the file: counted as lost data, since a killed run almost always held some.
    NoSummary,
    /// A footer, but not the end magic after it.
    NoEndMagic,
}

impl Loss {
    /// Whether recorded data (messages, metadata, attachments, channels) was lost, as
    /// opposed to only the structure the writer rebuilds.
    pub fn loses_data(&self) -> bool {
        !matches!(self, Loss::NoFooter | Loss::NoEndMagic)
    }
}

impl fmt::Display for Loss {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Loss::UnfinishedChunk { offset, bytes } => write!(
                f,
                "an unfinished chunk at byte {offset} ({bytes} bytes, still with its \
                 placeholder header): the messages after the last flush"
            ),
            Loss::BadChunk {
                offset,
                bytes,
                reason,
            } => write!(
                f,
                "a damaged chunk at byte {offset} ({bytes} bytes): {reason}"
            ),
            Loss::TruncatedRecord {
                offset,
                opcode,
                length,
                available,
            } => write!(
                f,
                "a record (opcode {opcode:#04x}) at byte {offset} that claims {length} bytes \
                 where the file has {available}"
            ),
            Loss::BadRecord {
                offset,
                opcode,
                reason,
            } => write!(
                f,
                "a record (opcode {opcode:#04x}) at byte {offset}: {reason}"
            ),
            Loss::OrphanMessages { channel, count } => write!(
                f,
                "{count} messages on channel {channel}, whose channel record is lost"
            ),
            Loss::TrailingBytes { offset, bytes } => {
                write!(f, "{bytes} bytes at byte {offset} that are not a record")
            }
            Loss::NoFooter => write!(
                f,
                "no summary, footer or end magic: the writer never finished (rebuilt)"
            ),
            Loss::NoSummary => write!(
                f,
                "no summary (the footer points at none): the writer never finished; what \
                 it held after its last flush never reached the file (summary rebuilt)"
            ),
            Loss::NoEndMagic => write!(f, "no end magic after the footer (rebuilt)"),
        }
    }
}

/// What [`recover`] kept and what it lost.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecoverReport {
    /// The damaged file.
    pub input: PathBuf,
    /// The new file.
    pub output: PathBuf,
    /// Size of the input [bytes].
    pub input_bytes: u64,
    /// Bytes of the input up to the end of the last record kept (or skipped whole).
    pub valid_bytes: u64,
    /// Messages kept per topic (every channel kept is listed, 0 for none).
    pub messages: BTreeMap<String, u64>,
    /// Messages kept in all.
    pub total_messages: u64,
    /// Earliest log time kept [ns].
    pub first_log_time_ns: Option<u64>,
    /// Latest log time kept [ns]: the recording is whole up to here.
    pub last_log_time_ns: Option<u64>,
    /// Schemas kept.
    pub schemas: usize,
    /// Names of the metadata records kept, in order.
    pub metadata: Vec<String>,
    /// Names of the attachments kept, in order.
    pub attachments: Vec<String>,
    /// What was lost, in file order.
    pub lost: Vec<Loss>,
}

impl RecoverReport {
    /// Whether nothing recorded was lost (a missing footer alone is not a loss).
    pub fn lossless(&self) -> bool {
        !self.lost.iter().any(Loss::loses_data)
    }
}

impl fmt::Display for RecoverReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "recovered {} -> {}: {} messages on {} topics, {} metadata records, {} attachments",
            self.input.display(),
            self.output.display(),
            self.total_messages,
            self.messages.len(),
            self.metadata.len(),
            self.attachments.len()
        )?;
        if let Some(t) = self.last_log_time_ns {
            writeln!(f, "  complete up to log time {:.9} s", t as f64 * 1e-9)?;
        }
        writeln!(
            f,
            "  {} of {} input bytes valid",
            self.valid_bytes, self.input_bytes
        )?;
        for (topic, n) in &self.messages {
            writeln!(f, "  {topic}: {n}")?;
        }
        if self.lost.is_empty() {
            writeln!(f, "  nothing lost")?;
        }
        for l in &self.lost {
            writeln!(f, "  lost: {l}")?;
        }
        Ok(())
    }
}

/// The output being built.
struct Out {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    schemas: HashSet<u16>,
    /// Topic of each channel written.
    channels: HashMap<u16, String>,
    orphans: BTreeMap<u16, u64>,
    report: RecoverReport,
}

impl Out {
    fn werr(&self, e: mcap::McapError) -> RecordError {
        RecordError::write(&self.path, e)
    }

    /// Takes one record (from a chunk or not). A record the writer refuses because the
    /// input contradicts itself (a channel redefined) is a loss; an I/O failure is an error.
    fn take(&mut self, offset: u64, record: Record<'_>) -> Result<(), RecordError> {
        let refused = |e: &mcap::McapError| {
            matches!(
                e,
                mcap::McapError::ConflictingSchemas(_)
                    | mcap::McapError::ConflictingChannels(_)
                    | mcap::McapError::InvalidSchemaId
                    | mcap::McapError::UnknownSchema(..)
            )
        };
        match record {
            Record::Schema { header, data } => {
                match self.writer.add_schema_with_id(
                    header.id,
                    &header.name,
                    &header.encoding,
                    &data,
                ) {
                    Ok(_) => {
                        self.schemas.insert(header.id);
                    }
                    Err(e) if refused(&e) => self.report.lost.push(Loss::BadRecord {
                        offset,
                        opcode: op::SCHEMA,
                        reason: e.to_string(),
                    }),
                    Err(e) => return Err(self.werr(e)),
                }
            }
            Record::Channel(c) => {
                match self.writer.add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                ) {
                    Ok(_) => {
                        self.report.messages.entry(c.topic.clone()).or_insert(0);
                        self.channels.insert(c.id, c.topic);
                    }
                    Err(e) if refused(&e) => self.report.lost.push(Loss::BadRecord {
                        offset,
                        opcode: op::CHANNEL,
                        reason: e.to_string(),
                    }),
                    Err(e) => return Err(self.werr(e)),
                }
            }
            Record::Message { header, data } => self.message(&header, &data)?,
            Record::Metadata(m) => {
                let name = m.name.clone();
                self.writer.write_metadata(&m).map_err(|e| self.werr(e))?;
                self.report.metadata.push(name);
            }
            Record::Attachment { header, data, .. } => {
                let name = header.name.clone();
                self.writer
                    .attach(&mcap::Attachment {
                        log_time: header.log_time,
                        create_time: header.create_time,
                        name: header.name,
                        media_type: header.media_type,
                        data,
                    })
                    .map_err(|e| self.werr(e))?;
                self.report.attachments.push(name);
            }
            // Indexes, statistics and summary offsets are rebuilt; the header is written
            // anew; unknown and private records are not ours to copy.
            _ => {}
        }
        Ok(())
    }

    fn message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), RecordError> {
        let Some(topic) = self.channels.get(&header.channel_id) else {
            *self.orphans.entry(header.channel_id).or_insert(0) += 1;
            return Ok(());
        };
        *self.report.messages.entry(topic.clone()).or_insert(0) += 1;
        self.writer
            .write_to_known_channel(header, data)
            .map_err(|e| self.werr(e))?;
        let r = &mut self.report;
        r.total_messages += 1;
        r.first_log_time_ns = Some(
            r.first_log_time_ns
                .map_or(header.log_time, |t| t.min(header.log_time)),
        );
        r.last_log_time_ns = Some(
            r.last_log_time_ns
                .map_or(header.log_time, |t| t.max(header.log_time)),
        );
        Ok(())
    }

    /// Decompresses and checks a chunk; keeps all its records or none.
    fn chunk(&mut self, offset: u64, head: &[u8; 9], body: &[u8]) -> Result<(), RecordError> {
        match chunk_records(head, body) {
            Ok(records) => {
                for r in records {
                    self.take(offset, r)?;
                }
            }
            Err(e) => self.report.lost.push(Loss::BadChunk {
                offset,
                bytes: 9 + body.len() as u64,
                reason: e.to_string(),
            }),
        }
        Ok(())
    }
}

/// The records of one chunk record (`head` = opcode and length, then `body`), after its
/// CRC is checked over the whole decompressed content. The sizes a damaged chunk claims
/// are capped at [`CHUNK_LIMIT`], so garbage cannot ask for an absurd allocation (the
/// `mcap` crate's `ChunkReader` has no such cap).
fn chunk_records(head: &[u8; 9], body: &[u8]) -> mcap::McapResult<Vec<Record<'static>>> {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(CHUNK_LIMIT),
    );
    let mut input = head.iter().chain(body).copied();
    let mut records = Vec::new();
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(n) => {
                let buf = reader.insert(n);
                let mut got = 0;
                for (slot, byte) in buf.iter_mut().zip(input.by_ref()) {
                    *slot = byte;
                    got += 1;
                }
                reader.notify_read(got);
            }
            LinearReadEvent::Record { opcode, data } => {
                records.push(mcap::parse_record(opcode, data)?.into_owned());
            }
        }
    }
    Ok(records)
}

/// Reads `input`, damaged or cut short, as far as it is valid and writes what survives to
/// `output` (replaced if it exists) as a whole recording (zstd chunks, summary, footer).
/// The input is never changed. The report says what was
/// kept and what was lost. Fails only if `input` is not an MCAP file at all, or a file
/// cannot be read or written. Memory is bounded by the largest record.
pub fn recover(
    input: impl AsRef<Path>,
    output: impl AsRef<Path>,
) -> Result<RecoverReport, RecordError> {
    let (input, output) = (input.as_ref(), output.as_ref());
    let same = match (input.canonicalize(), output.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(RecordError::SameFile { path: input.into() });
    }
    let file = File::open(input).map_err(|e| RecordError::io(input, e))?;
    let len = file
        .metadata()
        .map_err(|e| RecordError::io(input, e))?
        .len();
    let mut src = BufReader::with_capacity(1 << 16, file);
    let mut magic = [0u8; 8];
    if src.read_exact(&mut magic).is_err() || magic != *MAGIC {
        return Err(RecordError::NotMcap { path: input.into() });
    }
    let out_file = File::create(output).map_err(|e| RecordError::io(output, e))?;
    let writer = write_options(true)
        .create(BufWriter::new(out_file))
        .map_err(|e| RecordError::write(output, e))?;
    let mut out = Out {
        path: output.into(),
        writer,
        schemas: HashSet::new(),
        channels: HashMap::new(),
        orphans: BTreeMap::new(),
        report: RecoverReport {
            input: input.into(),
            output: output.into(),
            input_bytes: len,
            ..RecoverReport::default()
        },
    };
    let rio = |e| RecordError::io(input, e);
    let mut pos = MAGIC.len() as u64;
    let mut footer = false;
    while pos < len {
        let remaining = len - pos;
        if remaining < 9 {
            out.report.lost.push(Loss::TrailingBytes {
                offset: pos,
                bytes: remaining,
            });
            break;
        }
        let mut head = [0u8; 9];
        src.read_exact(&mut head).map_err(rio)?;
        let opcode = head[0];
        let length = u64::from_le_bytes(head[1..].try_into().unwrap_or_default());
        if length > remaining - 9 {
            out.report
                .lost
                .push(if opcode == op::CHUNK && length == u64::MAX {
                    Loss::UnfinishedChunk {
                        offset: pos,
                        bytes: remaining,
                    }
                } else {
                    Loss::TruncatedRecord {
                        offset: pos,
                        opcode,
                        length,
                        available: remaining - 9,
                    }
                });
            break;
        }
        let mut body = vec![0u8; length as usize];
        src.read_exact(&mut body).map_err(rio)?;
        match opcode {
            op::CHUNK => out.chunk(pos, &head, &body)?,
            op::FOOTER => {
                footer = true;
                // Summary start 0: no summary (a recorder's provisional end).
                if body
                    .get(..8)
                    .is_some_and(|start| start.iter().all(|&b| b == 0))
                {
                    out.report.lost.push(Loss::NoSummary);
                }
            }
            _ => match mcap::parse_record(opcode, &body) {
                Ok(record) => out.take(pos, record)?,
                Err(e) => out.report.lost.push(Loss::BadRecord {
                    offset: pos,
                    opcode,
                    reason: e.to_string(),
                }),
            },
        }
        pos += 9 + length;
        out.report.valid_bytes = pos;
        if footer {
            let remaining = len - pos;
            let mut end = [0u8; 8];
            if remaining >= 8 && src.read_exact(&mut end).is_ok() && end == *MAGIC {
                pos += 8;
                out.report.valid_bytes = pos;
                if len > pos {
                    out.report.lost.push(Loss::TrailingBytes {
                        offset: pos,
                        bytes: len - pos,
                    });
                }
            } else {
                out.report.lost.push(Loss::NoEndMagic);
            }
            break;
        }
    }
    if !footer {
        out.report.lost.push(Loss::NoFooter);
    }
    for (&channel, &count) in &out.orphans {
        out.report
            .lost
            .push(Loss::OrphanMessages { channel, count });
    }
    out.report.schemas = out.schemas.len();
    let Out {
        path,
        mut writer,
        report,
        ..
    } = out;
    writer.finish().map_err(|e| RecordError::write(&path, e))?;
    let file = writer
        .into_inner()
        .into_inner()
        .map_err(|e| RecordError::io(&path, e.into_error()))?;
    file.sync_all().map_err(|e| RecordError::io(&path, e))?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::testing::{instruments, write_small, TempDir};
    use crate::record::{info, messages, RecordOptions, Recorder, RunInfo};

    #[test]
    fn a_whole_file_is_copied_without_loss() {
        let dir = TempDir::new("whole");
        let (a, b) = (dir.file("a.mcap"), dir.file("b.mcap"));
        let s = write_small(&a, true, 20);
        let r = recover(&a, &b).unwrap();
        assert!(r.lost.is_empty(), "{r}");
        assert_eq!(r.messages, s.messages);
        assert_eq!(r.valid_bytes, r.input_bytes);
        assert_eq!(r.metadata, ["recording_end"]);
        let (ia, ib) = (info(&a).unwrap(), info(&b).unwrap());
        assert_eq!(ia.channels, ib.channels);
        let ma: Vec<_> = messages(&a, None).unwrap().map(Result::unwrap).collect();
        let mb: Vec<_> = messages(&b, None).unwrap().map(Result::unwrap).collect();
        assert_eq!(ma, mb);
    }

    #[test]
    fn refuses_to_overwrite_its_input() {
        let dir = TempDir::new("same");
        let a = dir.file("a.mcap");
        write_small(&a, true, 1);
        let e = recover(&a, &a).unwrap_err();
        assert!(matches!(e, RecordError::SameFile { .. }), "{e:?}");
    }

    /// Cut a recording of several chunks at many offsets: recovery never fails, always
    /// writes a readable file, and keeps a prefix of the messages that grows with the cut.
    #[test]
    fn every_cut_recovers_a_readable_prefix() {
        let dir = TempDir::new("cuts");
        let a = dir.file("a.mcap");
        let mut options = RecordOptions::new(&a);
        options.flush_every = std::time::Duration::ZERO;
        let rec = Recorder::create(options, RunInfo::default(), &instruments()).unwrap();
        for k in 0..400u64 {
            let t = k as f64 * 0.01;
            rec.sample(0, k, t, &[t, t * t]);
            if k % 100 == 99 {
                rec.flush();
            }
        }
        rec.finish().unwrap();
        let all: Vec<_> = messages(&a, None).unwrap().map(Result::unwrap).collect();
        let bytes = std::fs::read(&a).unwrap();
        let (cut_path, out) = (dir.file("cut.mcap"), dir.file("out.mcap"));
        let mut previous = 0;
        for cut in (8..=bytes.len()).step_by(61).chain([bytes.len() - 1]) {
            std::fs::write(&cut_path, &bytes[..cut]).unwrap();
            let r = recover(&cut_path, &out).unwrap_or_else(|e| panic!("cut {cut}: {e}"));
            let kept: Vec<_> = messages(&out, None).unwrap().map(Result::unwrap).collect();
            assert_eq!(kept[..], all[..kept.len()], "cut {cut}");
            assert_eq!(kept.len() as u64, r.total_messages);
            assert!(
                kept.len() >= previous || cut == bytes.len() - 1,
                "cut {cut}"
            );
            assert_eq!(kept.len() % 100, 0, "whole chunks only (cut {cut})");
            if cut < bytes.len() {
                assert!(!r.lost.is_empty(), "cut {cut}");
            }
            previous = kept.len();
        }
        assert_eq!(previous, 400);
    }

    #[test]
    fn a_damaged_chunk_costs_only_itself() {
        let dir = TempDir::new("badchunk");
        let a = dir.file("a.mcap");
        let mut options = RecordOptions::new(&a);
        options.compression = false;
        let rec = Recorder::create(options, RunInfo::default(), &instruments()).unwrap();
        for k in 0..30u64 {
            rec.event(1, k as f64, &format!("event {k:02}"));
            if k % 10 == 9 {
                rec.flush();
            }
        }
        rec.finish().unwrap();
        let mut bytes = std::fs::read(&a).unwrap();
        let at = bytes.windows(8).position(|w| w == b"event 15").unwrap();
        bytes[at + 7] = b'X';
        let damaged = dir.file("damaged.mcap");
        std::fs::write(&damaged, &bytes).unwrap();
        let r = recover(&damaged, dir.file("out.mcap")).unwrap();
        assert_eq!(r.messages["/door/event"], 20, "{r}");
        assert!(!r.lossless());
        assert!(
            matches!(&r.lost[..], [Loss::BadChunk { reason, .. }] if reason.contains("CRC")),
            "{r}"
        );
        assert_eq!(r.last_log_time_ns, Some(29_000_000_000));
    }

    /// What a killed writer straight to a file leaves (granlab's recorder before it
    /// committed whole records): the open chunk with its placeholder header, written with
    /// the `mcap` crate and abandoned (`mem::forget`) mid-chunk.
    #[test]
    fn the_placeholder_chunk_of_a_killed_writer_is_reported_lost() {
        let dir = TempDir::new("placeholder");
        let a = dir.file("a.mcap");
        let file = File::create(&a).unwrap();
        let mut w = write_options(false)
            .create(BufWriter::with_capacity(64, file))
            .unwrap();
        let s = w.add_schema("s", "jsonschema", b"{}").unwrap();
        let c = w.add_channel(s, "/x", "json", &BTreeMap::new()).unwrap();
        let header = |k: u32| MessageHeader {
            channel_id: c,
            sequence: k,
            log_time: u64::from(k),
            publish_time: u64::from(k),
        };
        for k in 0..10 {
            w.write_to_known_channel(&header(k), b"{}").unwrap();
        }
        w.flush().unwrap();
        for k in 10..200 {
            w.write_to_known_channel(&header(k), b"{\"padding\": 12345678}")
                .unwrap();
        }
        std::mem::forget(w);
        let r = recover(&a, dir.file("out.mcap")).unwrap();
        assert_eq!(r.total_messages, 10);
        assert_eq!(r.last_log_time_ns, Some(9));
        assert!(
            matches!(r.lost[..], [Loss::UnfinishedChunk { .. }, Loss::NoFooter]),
            "{r}"
        );
        assert!(r.to_string().contains("placeholder header"), "{r}");
    }
}
