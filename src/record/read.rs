//! Reading a recording back: what it holds ([`info`]), its messages as JSON
//! ([`messages`]), its metadata and attachments.
//!
//! Every reader first checks that the file is whole (footer and end magic present, summary
//! readable) and fails with [`RecordError::Incomplete`], which suggests `granlab recover`,
//! when it is not. Memory stays bounded by the largest chunk: the summary is found by
//! seeking, messages are streamed chunk by chunk with chunk and data-section CRCs checked.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::{op, ChunkIndex, Record};
use mcap::sans_io::{LinearReaderOptions, SummaryReadEvent, SummaryReader, SummaryReaderOptions};
use mcap::{Summary, MAGIC};

use super::encode::ns_to_seconds;
use super::error::RecordError;
use super::options::{Attachment, MetadataRecord};

/// Bytes of the footer record (opcode, length, 20 bytes of fields) plus the end magic.
const FOOTER_AND_MAGIC: u64 = 1 + 8 + 20 + 8;

/// One channel of a recording.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelInfo {
    /// Topic, e.g. `/instron/telemetry`.
    pub topic: String,
    /// Schema name, e.g. `granlab.Telemetry.instron` (empty for none).
    pub schema: String,
    /// Message encoding (`json` for every granlab channel).
    pub message_encoding: String,
    /// Channel metadata: `unit.<field>`, `rate`, `instrument`.
    pub metadata: BTreeMap<String, String>,
    /// Messages on it.
    pub messages: u64,
    /// Earliest log time [ns], from the message indexes (`None` without messages).
    pub first_log_time_ns: Option<u64>,
    /// Latest log time [ns].
    pub last_log_time_ns: Option<u64>,
}

/// An attachment's name, type and size, without its bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AttachmentInfo {
    /// File name.
    pub name: String,
    /// Media type.
    pub media_type: String,
    /// Size [bytes].
    pub size: u64,
}

/// What a recording holds, from its summary.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordingInfo {
    /// The file.
    pub path: PathBuf,
    /// File size [bytes].
    pub bytes: u64,
    /// Channels, by topic.
    pub channels: Vec<ChannelInfo>,
    /// Metadata records in file order: (name, values).
    pub metadata: Vec<MetadataRecord>,
    /// Attachments in file order.
    pub attachments: Vec<AttachmentInfo>,
    /// Messages in all.
    pub messages: u64,
    /// Chunks.
    pub chunks: u32,
    /// Earliest log time [ns] (`None` without messages).
    pub start_ns: Option<u64>,
    /// Latest log time [ns].
    pub end_ns: Option<u64>,
    /// Latest minus earliest log time [s].
    pub duration: f64,
    /// Whether the `recording_end` metadata record is there: the recorder finished the
    /// run normally (a recovered file of a killed run lacks it).
    pub finished: bool,
}

impl RecordingInfo {
    /// The channel on `topic`.
    pub fn channel(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.iter().find(|c| c.topic == topic)
    }
}

/// One message, its body parsed.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedMessage {
    /// Topic.
    pub topic: String,
    /// Log time = simulation time [ns].
    pub log_time_ns: u64,
    /// The JSON body.
    pub data: serde_json::Value,
}

impl RecordedMessage {
    /// Log time [s].
    pub fn time(&self) -> f64 {
        ns_to_seconds(self.log_time_ns)
    }
}

/// An open, whole recording: the file and its summary.
struct Opened {
    file: File,
    len: u64,
    summary: Summary,
}

/// Opens `path` and reads its summary, or says why the file is not whole.
fn open(path: &Path) -> Result<Opened, RecordError> {
    let mut file = File::open(path).map_err(|e| RecordError::io(path, e))?;
    let len = file.metadata().map_err(|e| RecordError::io(path, e))?.len();
    let mut head = [0u8; 8];
    let got = read_up_to(&mut file, &mut head).map_err(|e| RecordError::io(path, e))?;
    let incomplete = |reason: String| RecordError::Incomplete {
        path: path.into(),
        reason,
    };
    if head[..got] != MAGIC[..got] {
        return Err(RecordError::NotMcap { path: path.into() });
    }
    if len < MAGIC.len() as u64 + FOOTER_AND_MAGIC {
        return Err(incomplete(format!("the file is only {len} bytes long")));
    }
    let mut tail = [0u8; FOOTER_AND_MAGIC as usize];
    file.seek(SeekFrom::Start(len - FOOTER_AND_MAGIC))
        .and_then(|_| file.read_exact(&mut tail))
        .map_err(|e| RecordError::io(path, e))?;
    if tail[tail.len() - 8..] != *MAGIC {
        return Err(incomplete(format!(
            "no end magic: the file stops at byte {len} without its summary and footer"
        )));
    }
    if tail[0] != op::FOOTER {
        return Err(incomplete("no footer before the end magic".into()));
    }
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(len)
            .with_record_length_limit(usize::try_from(len).unwrap_or(usize::MAX)),
    );
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| RecordError::read(path, e))? {
            SummaryReadEvent::ReadRequest(n) => {
                let got = file
                    .read(reader.insert(n))
                    .map_err(|e| RecordError::io(path, e))?;
                reader.notify_read(got);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).map_err(|e| RecordError::io(path, e))?;
                reader.notify_seeked(pos);
            }
        }
    }
    let summary = reader.finish().ok_or_else(|| {
        incomplete(
            "the footer points at no summary section: the provisional end a recorder leaves \
                 after each flush"
                .into(),
        )
    })?;
    Ok(Opened { file, len, summary })
}

/// Reads into `buf` until it is full or the file ends; returns the bytes read.
fn read_up_to(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match file.read(&mut buf[got..])? {
            0 => break,
            n => got += n,
        }
    }
    Ok(got)
}

/// Reads the body of the record at `offset`, which must have opcode `expected` and fit in
/// the file.
fn record_at(
    opened: &mut Opened,
    path: &Path,
    offset: u64,
    expected: u8,
) -> Result<Vec<u8>, RecordError> {
    let bad = || RecordError::Corrupt {
        path: path.into(),
        source: mcap::McapError::BadIndex,
    };
    let mut head = [0u8; 9];
    opened
        .file
        .seek(SeekFrom::Start(offset))
        .and_then(|_| opened.file.read_exact(&mut head))
        .map_err(|_| bad())?;
    let len = u64::from_le_bytes(head[1..].try_into().unwrap_or_default());
    if head[0] != expected || len > opened.len.saturating_sub(offset + 9) {
        return Err(bad());
    }
    let mut body = vec![0u8; len as usize];
    opened.file.read_exact(&mut body).map_err(|_| bad())?;
    Ok(body)
}

/// Metadata records in file order: (name, values).
fn read_metadata(opened: &mut Opened, path: &Path) -> Result<Vec<MetadataRecord>, RecordError> {
    let indexes = opened.summary.metadata_indexes.clone();
    let mut out = Vec::with_capacity(indexes.len());
    for index in indexes {
        let body = record_at(opened, path, index.offset, op::METADATA)?;
        match mcap::parse_record(op::METADATA, &body).map_err(|e| RecordError::read(path, e))? {
            Record::Metadata(m) => out.push((m.name, m.metadata)),
            _ => {
                return Err(RecordError::Corrupt {
                    path: path.into(),
                    source: mcap::McapError::BadIndex,
                })
            }
        }
    }
    Ok(out)
}

/// Earliest and latest log time of each channel, from the message indexes. Chunks are
/// visited in time order and only while they could hold an earlier (later) message, so a
/// recording in time order costs one or two index reads per channel.
fn channel_time_ranges(
    opened: &mut Opened,
    path: &Path,
) -> Result<HashMap<u16, (u64, u64)>, RecordError> {
    let chunks: Vec<ChunkIndex> = opened.summary.chunk_indexes.clone();
    let mut cache: HashMap<u64, Option<(u64, u64)>> = HashMap::new();
    let mut index_range = |opened: &mut Opened, offset: u64| -> Result<_, RecordError> {
        if let Some(r) = cache.get(&offset) {
            return Ok(*r);
        }
        let body = record_at(opened, path, offset, op::MESSAGE_INDEX)?;
        let range = match mcap::parse_record(op::MESSAGE_INDEX, &body)
            .map_err(|e| RecordError::read(path, e))?
        {
            Record::MessageIndex(index) => index.records.iter().fold(None, |r, e| match r {
                None => Some((e.log_time, e.log_time)),
                Some((lo, hi)) => Some((e.log_time.min(lo), e.log_time.max(hi))),
            }),
            _ => None,
        };
        cache.insert(offset, range);
        Ok(range)
    };
    let channels: HashSet<u16> = chunks
        .iter()
        .flat_map(|c| c.message_index_offsets.keys().copied())
        .collect();
    let mut by_start: Vec<&ChunkIndex> = chunks.iter().collect();
    by_start.sort_by_key(|c| c.message_start_time);
    let mut by_end: Vec<&ChunkIndex> = chunks.iter().collect();
    by_end.sort_by_key(|c| std::cmp::Reverse(c.message_end_time));
    let mut out = HashMap::new();
    for channel in channels {
        let mut first: Option<u64> = None;
        for c in &by_start {
            if first.is_some_and(|f| c.message_start_time >= f) {
                break;
            }
            if let Some(&offset) = c.message_index_offsets.get(&channel) {
                if let Some((lo, _)) = index_range(opened, offset)? {
                    first = Some(first.map_or(lo, |f| f.min(lo)));
                }
            }
        }
        let mut last: Option<u64> = None;
        for c in &by_end {
            if last.is_some_and(|l| c.message_end_time <= l) {
                break;
            }
            if let Some(&offset) = c.message_index_offsets.get(&channel) {
                if let Some((_, hi)) = index_range(opened, offset)? {
                    last = Some(last.map_or(hi, |l| l.max(hi)));
                }
            }
        }
        if let (Some(f), Some(l)) = (first, last) {
            out.insert(channel, (f, l));
        }
    }
    Ok(out)
}

/// What the recording at `path` holds: channels with counts and time ranges, metadata,
/// attachments, duration.
pub fn info(path: impl AsRef<Path>) -> Result<RecordingInfo, RecordError> {
    let path = path.as_ref();
    let mut opened = open(path)?;
    let metadata = read_metadata(&mut opened, path)?;
    let ranges = channel_time_ranges(&mut opened, path)?;
    let summary = &opened.summary;
    let stats = summary.stats.clone().unwrap_or_default();
    let mut channels: Vec<ChannelInfo> = summary
        .channels
        .values()
        .map(|c| ChannelInfo {
            topic: c.topic.clone(),
            schema: c
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            message_encoding: c.message_encoding.clone(),
            metadata: c.metadata.clone(),
            messages: stats
                .channel_message_counts
                .get(&c.id)
                .copied()
                .unwrap_or(0),
            first_log_time_ns: ranges.get(&c.id).map(|r| r.0),
            last_log_time_ns: ranges.get(&c.id).map(|r| r.1),
        })
        .collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    let mut attachments: Vec<_> = summary.attachment_indexes.clone();
    attachments.sort_by_key(|a| a.offset);
    let (start_ns, end_ns) = if stats.message_count > 0 {
        (Some(stats.message_start_time), Some(stats.message_end_time))
    } else {
        (None, None)
    };
    Ok(RecordingInfo {
        path: path.into(),
        bytes: opened.len,
        channels,
        finished: metadata
            .iter()
            .any(|(n, _)| n == super::schema::END_METADATA),
        metadata,
        attachments: attachments
            .into_iter()
            .map(|a| AttachmentInfo {
                name: a.name,
                media_type: a.media_type,
                size: a.data_size,
            })
            .collect(),
        messages: stats.message_count,
        chunks: stats.chunk_count,
        start_ns,
        end_ns,
        duration: match (start_ns, end_ns) {
            (Some(s), Some(e)) => ns_to_seconds(e - s),
            _ => 0.0,
        },
    })
}

/// The metadata records of the recording at `path`, in file order: (name, values).
pub fn metadata(path: impl AsRef<Path>) -> Result<Vec<MetadataRecord>, RecordError> {
    let path = path.as_ref();
    let mut opened = open(path)?;
    read_metadata(&mut opened, path)
}

/// The attachments of the recording at `path`, with their bytes (CRCs checked), in file
/// order.
pub fn attachments(path: impl AsRef<Path>) -> Result<Vec<Attachment>, RecordError> {
    let path = path.as_ref();
    let mut opened = open(path)?;
    let mut indexes = opened.summary.attachment_indexes.clone();
    indexes.sort_by_key(|a| a.offset);
    let mut out = Vec::with_capacity(indexes.len());
    for index in indexes {
        let body = record_at(&mut opened, path, index.offset, op::ATTACHMENT)?;
        match mcap::parse_record(op::ATTACHMENT, &body).map_err(|e| RecordError::read(path, e))? {
            Record::Attachment { header, data, .. } => out.push(Attachment {
                name: header.name,
                media_type: header.media_type,
                data: data.into_owned(),
            }),
            _ => {
                return Err(RecordError::Corrupt {
                    path: path.into(),
                    source: mcap::McapError::BadIndex,
                })
            }
        }
    }
    Ok(out)
}

/// The messages of the recording at `path` in file order (which for a granlab recording
/// is the order they were recorded in), only those on `topics` if given, their JSON
/// bodies parsed. The iterator ends after its first error.
pub fn messages(path: impl AsRef<Path>, topics: Option<&[&str]>) -> Result<Messages, RecordError> {
    let path = path.as_ref();
    let opened = open(path)?;
    let mut file = opened.file;
    file.seek(SeekFrom::Start(0))
        .map_err(|e| RecordError::io(path, e))?;
    // A record inside a chunk is bounded by the chunk's decompressed size, not by the file:
    // a DEM snapshot of the full rig (20,000 spheres) is a 5 MB message in a chunk that
    // compresses it to 1 MB. The cap keeps garbage from asking for an absurd allocation.
    let options = LinearReaderOptions::default()
        .with_validate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_record_length_limit(super::recover::CHUNK_LIMIT);
    Ok(Messages {
        path: path.into(),
        reader: mcap::io::MessageReader::new_with_options(BufReader::new(file), options),
        topics: topics.map(|t| t.iter().map(|s| s.to_string()).collect()),
        done: false,
    })
}

/// The iterator [`messages`] returns.
pub struct Messages {
    path: PathBuf,
    reader: mcap::io::MessageReader<BufReader<File>>,
    topics: Option<HashSet<String>>,
    done: bool,
}

impl std::fmt::Debug for Messages {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Messages")
            .field("path", &self.path)
            .field("topics", &self.topics)
            .finish_non_exhaustive()
    }
}

impl Iterator for Messages {
    type Item = Result<RecordedMessage, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        for item in self.reader.by_ref() {
            let m = match item {
                Ok(m) => m,
                Err(e) => {
                    self.done = true;
                    return Some(Err(RecordError::read(&self.path, e)));
                }
            };
            if self
                .topics
                .as_ref()
                .is_some_and(|t| !t.contains(&m.channel.topic))
            {
                continue;
            }
            let topic = m.channel.topic.clone();
            if m.channel.message_encoding != "json" {
                self.done = true;
                return Some(Err(RecordError::NotJson {
                    path: self.path.clone(),
                    topic,
                    encoding: m.channel.message_encoding.clone(),
                }));
            }
            return Some(match serde_json::from_slice(&m.data) {
                Ok(data) => Ok(RecordedMessage {
                    topic,
                    log_time_ns: m.log_time,
                    data,
                }),
                Err(source) => {
                    self.done = true;
                    Err(RecordError::Json {
                        path: self.path.clone(),
                        topic,
                        log_time_ns: m.log_time,
                        source,
                    })
                }
            });
        }
        self.done = true;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::testing::{write_small, TempDir};

    #[test]
    fn info_lists_channels_with_counts_units_and_time_ranges() {
        let dir = TempDir::new("info");
        let path = dir.file("a.mcap");
        write_small(&path, true, 40);
        let i = info(&path).unwrap();
        let t = i.channel("/press/telemetry").unwrap();
        assert_eq!(t.schema, "granlab.Telemetry.press");
        assert_eq!(t.messages, 40);
        assert_eq!(t.first_log_time_ns, Some(0));
        assert_eq!(t.last_log_time_ns, Some(390_000_000));
        assert_eq!(t.metadata["unit.load"], "N");
        assert_eq!(t.metadata["rate"], "100");
        let d = i.channel("/door/telemetry").unwrap();
        assert_eq!((d.messages, d.first_log_time_ns), (0, None));
        assert_eq!(i.channel("/log").unwrap().schema, "foxglove.Log");
        assert_eq!(
            i.channel("/dem/particles").unwrap().schema,
            "foxglove.SceneUpdate"
        );
        assert_eq!(i.start_ns, Some(0));
        assert_eq!(i.end_ns, Some(500_000_000));
        assert_eq!(i.duration, 0.5);
    }

    #[test]
    fn messages_come_in_order_filtered_by_topic() {
        let dir = TempDir::new("messages");
        let path = dir.file("a.mcap");
        write_small(&path, false, 30);
        let all: Vec<_> = messages(&path, None).unwrap().map(Result::unwrap).collect();
        assert_eq!(all.len(), 30 + 2 + 1 + 4);
        let samples: Vec<_> = messages(&path, Some(&["/press/telemetry"]))
            .unwrap()
            .map(Result::unwrap)
            .collect();
        assert_eq!(samples.len(), 30);
        for (k, m) in samples.iter().enumerate() {
            let t = k as f64 * 0.01;
            assert_eq!(m.data["seq"], k as u64);
            assert_eq!(m.data["time"].as_f64(), Some(t));
            assert_eq!(m.data["load"].as_f64(), Some(2.0 * t));
            assert_eq!(m.log_time_ns, crate::record::seconds_to_ns(t));
        }
    }

    #[test]
    fn a_cut_file_is_incomplete_and_points_at_recover() {
        let dir = TempDir::new("cut");
        let path = dir.file("a.mcap");
        write_small(&path, true, 30);
        let bytes = std::fs::read(&path).unwrap();
        for cut in [0, 5, 8, 100, bytes.len() / 2, bytes.len() - 1] {
            let cut_path = dir.file("cut.mcap");
            std::fs::write(&cut_path, &bytes[..cut]).unwrap();
            let errors = [
                info(&cut_path).map(|_| ()).unwrap_err(),
                messages(&cut_path, None).map(|_| ()).unwrap_err(),
                metadata(&cut_path).map(|_| ()).unwrap_err(),
                attachments(&cut_path).map(|_| ()).unwrap_err(),
            ];
            for e in errors {
                assert!(
                    matches!(e, RecordError::Incomplete { .. }),
                    "cut {cut}: {e:?}"
                );
                assert!(e.to_string().contains("granlab recover"), "{e}");
            }
        }
    }

    #[test]
    fn a_file_that_is_not_mcap_says_so() {
        let dir = TempDir::new("notmcap");
        let path = dir.file("a.mcap");
        std::fs::write(&path, b"time,load\n0,1\n").unwrap();
        let e = info(&path).unwrap_err();
        assert!(matches!(e, RecordError::NotMcap { .. }), "{e:?}");
    }

    #[test]
    fn a_damaged_chunk_fails_its_crc() {
        let dir = TempDir::new("crc");
        let path = dir.file("a.mcap");
        write_small(&path, false, 30);
        let mut bytes = std::fs::read(&path).unwrap();
        let at = bytes
            .windows(8)
            .position(|w| w == b"half way")
            .expect("uncompressed log line");
        bytes[at + 7] = b'x';
        std::fs::write(&path, &bytes).unwrap();
        assert!(info(&path).is_ok(), "the summary is intact");
        let last = messages(&path, None).unwrap().last().unwrap();
        let e = last.unwrap_err();
        assert!(
            matches!(
                e,
                RecordError::Corrupt {
                    source: mcap::McapError::BadChunkCrc { .. },
                    ..
                }
            ),
            "{e:?}"
        );
    }
}
