//! The recording's file: whole records on disk, the unfinished tail in memory.
//!
//! `mcap::Writer` (0.26) writes a chunk's header with placeholder lengths (all `!0`),
//! streams the compressed records after it, and when the chunk closes (by size, on
//! `flush`, before a metadata record or an attachment, at the end) seeks back to patch the
//! header, returns to the end and writes the chunk's message indexes. Written straight to a
//! file, a kill in the middle of a chunk leaves the placeholder on disk, and the official
//! readers stop dead at it. [`CommitFile`] is the `Write + Seek` the writer gets instead:
//! everything past the last committed byte (the open chunk, the message indexes of the
//! chunk before it) is held in memory, where the writer may seek and patch; the file gets
//! only whole records, each commit in one `write_all`.
//!
//! **When it commits.** (a) When the writer returns to the end after writing behind it:
//! in this crate that is the end of a chunk's patch, so the chunk just closed is whole; (b)
//! on `flush`, which `Writer::flush` calls once it has closed the chunk and written its
//! indexes, and `Writer::finish` after the end magic. Either way the tail is walked by its
//! record framing (opcode, length) and only whole records go to disk: a placeholder
//! length runs past the tail, so an open chunk never does. On `flush` the whole tail must
//! be whole records, else the flush fails ([`io::ErrorKind::InvalidData`]), as does a seek
//! to a byte already committed ([`io::ErrorKind::InvalidInput`]): either would mean the
//! writer works otherwise than this file assumes, and the recording must not be silently
//! wrong. Memory held is about one chunk (1 MiB uncompressed target, more only for a
//! single larger message) plus one chunk's message indexes.
//!
//! **A provisional end.** A file that stops after its last whole record is still not one
//! the official Python reader streams by default: its `StreamReader` raises at the end of a
//! file that has no footer, and `iter_messages()` sorts what it read into log-time order
//! first, so it yields nothing at all. So each commit writes after its records, in the
//! same `write_all`, a provisional end ([`PROVISIONAL_END`]): a data end record (CRC 0,
//! "not computed"), a footer that points at no summary, the end magic. The next commit
//! writes over it. Between commits the file on disk is therefore a whole MCAP file without
//! a summary, which every reader reads linearly (ours, which needs the summary, refuses it
//! and points at `granlab recover`). The final commit ends in the writer's own footer and
//! end magic and gets no provisional end; it is at least as long as the provisional end it
//! replaces, so the finished file holds exactly the bytes the writer produced, the same
//! file as one written straight to disk.
//!
//! A kill between commits loses the tail in memory (the messages since the chunk closed)
//! and nothing on disk. A kill during a commit's single write (rare: one system call) can
//! leave part of it: streaming readers then stop at the torn record, and `granlab recover`
//! keeps every record before it.

use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};

use mcap::records::op;
use mcap::MAGIC;

/// What a commit writes after its records unless they end the file: a data end record
/// (opcode, length 4, data section CRC 0 = not computed), a footer (opcode, length 20,
/// summary start 0 = no summary, summary offset start 0, summary CRC 0), the end magic.
pub(crate) const PROVISIONAL_END: [u8; 50] = provisional_end();

const fn provisional_end() -> [u8; 50] {
    let mut end = [0u8; 50];
    end[0] = op::DATA_END;
    end[1] = 4;
    end[13] = op::FOOTER;
    end[14] = 20;
    let mut k = 0;
    while k < MAGIC.len() {
        end[42 + k] = MAGIC[k];
        k += 1;
    }
    end
}

/// A file that an `mcap::Writer` writes through, which receives only whole records (see
/// the [module docs](self)).
#[derive(Debug)]
pub(crate) struct CommitFile {
    file: File,
    /// Bytes committed: the file up to here holds the magic and whole records.
    committed: u64,
    /// Length of the file on disk [bytes]: `committed`, plus a provisional end after it.
    on_disk: u64,
    /// Everything written past `committed`.
    tail: Vec<u8>,
    /// The writer's position [byte offset in the file], within `committed..=end`.
    pos: u64,
}

impl CommitFile {
    /// Writes through to `file`, which must be empty.
    pub(crate) fn new(file: File) -> CommitFile {
        CommitFile {
            file,
            committed: 0,
            on_disk: 0,
            tail: Vec::new(),
            pos: 0,
        }
    }

    /// The end of what was written [byte offset].
    fn end(&self) -> u64 {
        self.committed + self.tail.len() as u64
    }

    /// Writes the whole records at the start of the tail to the file, and after them the
    /// provisional end unless they end the file; `all`: every byte of the tail must go.
    fn commit(&mut self, all: bool) -> io::Result<()> {
        let (whole, finished) = whole_records(&self.tail, self.committed == 0);
        if all && (whole < self.tail.len() || self.pos != self.end()) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "flush with an unfinished record at byte {} (bytes {}..{} not yet whole, \
                     writer at {}): not committed",
                    self.committed + whole as u64,
                    self.committed,
                    self.end(),
                    self.pos
                ),
            ));
        }
        if whole == 0 {
            return Ok(());
        }
        // The rest (nothing, with this writer) waits for the next commit; the records and
        // the provisional end go in one write.
        let rest: Vec<u8> = self.tail.drain(whole..).collect();
        if !finished {
            self.tail.extend_from_slice(&PROVISIONAL_END);
        }
        let written = self
            .file
            .seek(SeekFrom::Start(self.committed))
            .and_then(|_| self.file.write_all(&self.tail));
        if let Err(e) = written {
            self.tail.truncate(whole);
            self.tail.extend_from_slice(&rest);
            return Err(e);
        }
        self.on_disk = self.on_disk.max(self.committed + self.tail.len() as u64);
        self.committed += whole as u64;
        self.tail.clear();
        self.tail.extend_from_slice(&rest);
        if finished && self.on_disk > self.committed {
            // Never with this writer: its summary and footer outgrow the provisional end.
            self.file.set_len(self.committed)?;
            self.on_disk = self.committed;
        }
        Ok(())
    }

    /// The file, once everything written is committed; an error while a tail is left (the
    /// writer was not finished or flushed).
    pub(crate) fn into_file(self) -> io::Result<File> {
        if self.tail.is_empty() {
            Ok(self.file)
        } else {
            Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "{} bytes from byte {} were never committed",
                    self.tail.len(),
                    self.committed
                ),
            ))
        }
    }
}

/// How many bytes at the start of `bytes` are whole records (after the start magic if
/// `at_start`), and whether they end with the footer and the end magic: the end of the
/// file, after which nothing more comes.
fn whole_records(bytes: &[u8], at_start: bool) -> (usize, bool) {
    let mut at = 0;
    if at_start {
        if bytes.len() < MAGIC.len() {
            return (0, false);
        }
        at = MAGIC.len();
    }
    while let Some(head) = bytes.get(at..at + 9) {
        let length = u64::from_le_bytes(head[1..].try_into().unwrap_or([0xff; 8]));
        let end = match usize::try_from(length)
            .ok()
            .and_then(|n| (at + 9).checked_add(n))
        {
            Some(end) if end <= bytes.len() => end,
            _ => break,
        };
        if head[0] == op::FOOTER {
            if bytes.get(end..end + MAGIC.len()) == Some(MAGIC) {
                return (end + MAGIC.len(), true);
            }
            break;
        }
        at = end;
    }
    (at, false)
}

impl Write for CommitFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let at = (self.pos - self.committed) as usize;
        let over = buf.len().min(self.tail.len() - at);
        self.tail[at..at + over].copy_from_slice(&buf[..over]);
        self.tail.extend_from_slice(&buf[over..]);
        self.pos += buf.len() as u64;
        Ok(buf.len())
    }

    /// Commits the tail, which must be whole records; does not sync (the recorder syncs).
    fn flush(&mut self) -> io::Result<()> {
        self.commit(true)
    }
}

impl Seek for CommitFile {
    /// Moves within the tail: from the committed offset to the end. A seek outside is
    /// refused. Returning to the end from behind it commits the records that are whole.
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        let end = self.end();
        let target = match to {
            SeekFrom::Start(p) => Some(p),
            SeekFrom::End(d) => end.checked_add_signed(d),
            SeekFrom::Current(d) => self.pos.checked_add_signed(d),
        };
        let target = match target {
            Some(t) if (self.committed..=end).contains(&t) => t,
            _ => {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!(
                        "seek {to:?} from byte {} refused: only bytes {}..={end} are still in \
                         memory (those before are committed to the file)",
                        self.pos, self.committed
                    ),
                ))
            }
        };
        let returned = self.pos < end && target == end;
        self.pos = target;
        if returned {
            self.commit(false)?;
        }
        Ok(target)
    }

    fn stream_position(&mut self) -> io::Result<u64> {
        Ok(self.pos)
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;
    use std::io::Cursor;

    use mcap::records::{MessageHeader, Metadata};

    use super::*;
    use crate::record::testing::TempDir;

    /// The same calls on an `mcap::Writer` over `out`: metadata and an attachment, schemas
    /// and channels, messages of varied sizes on two channels (chunks closed by size at
    /// `chunk_size`), a flush, more messages, metadata between chunks, the end.
    /// `after_message` sees the message count after each message.
    fn write_calls<W: Write + Seek>(
        out: W,
        compression: bool,
        chunk_size: u64,
        mut after_message: impl FnMut(u64),
    ) -> W {
        let options =
            crate::record::writer::write_options(compression).chunk_size(Some(chunk_size));
        let mut w = options.create(out).unwrap();
        w.write_metadata(&Metadata {
            name: "run".into(),
            metadata: [("seed".to_string(), "7".to_string())].into(),
        })
        .unwrap();
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: "a.txt".into(),
            media_type: "text/plain".into(),
            data: b"attached".to_vec().into(),
        })
        .unwrap();
        let s = w.add_schema("s", "jsonschema", b"{}").unwrap();
        let a = w.add_channel(s, "/a", "json", &BTreeMap::new()).unwrap();
        let b = w.add_channel(s, "/b", "json", &BTreeMap::new()).unwrap();
        let mut n = 0;
        let mut message = |w: &mut mcap::Writer<W>, k: u32| {
            let channel = if k.is_multiple_of(3) { b } else { a };
            let header = MessageHeader {
                channel_id: channel,
                sequence: k,
                log_time: u64::from(k) * 1000,
                publish_time: u64::from(k) * 1000,
            };
            let body = format!(
                "{{\"k\": {k}, \"pad\": \"{}\"}}",
                "x".repeat((k % 50) as usize)
            );
            w.write_to_known_channel(&header, body.as_bytes()).unwrap();
            n += 1;
            after_message(n);
        };
        for k in 0..1500 {
            message(&mut w, k);
        }
        w.flush().unwrap();
        for k in 1500..2500 {
            message(&mut w, k);
        }
        w.write_metadata(&Metadata {
            name: "between".into(),
            metadata: BTreeMap::new(),
        })
        .unwrap();
        for k in 2500..2600 {
            message(&mut w, k);
        }
        w.finish().unwrap();
        w.into_inner()
    }

    #[test]
    fn a_finished_file_has_the_bytes_the_writer_wrote() {
        let dir = TempDir::new("commit-same");
        for compression in [false, true] {
            for chunk_size in [4096, 1 << 20] {
                let plain = write_calls(Cursor::new(Vec::new()), compression, chunk_size, |_| {})
                    .into_inner();
                let path = dir.file("a.mcap");
                let file = File::create(&path).unwrap();
                let out = write_calls(CommitFile::new(file), compression, chunk_size, |_| {});
                assert_eq!(out.on_disk, plain.len() as u64);
                out.into_file().unwrap();
                let bytes = std::fs::read(&path).unwrap();
                assert!(
                    bytes == plain,
                    "compression {compression}, chunk size {chunk_size}: {} bytes, {} written \
                     straight",
                    bytes.len(),
                    plain.len()
                );
            }
        }
    }

    /// After every message the file on disk is a whole MCAP file (with the provisional
    /// end) holding a prefix of the messages, and no more than about a chunk of them are
    /// held back in memory.
    #[test]
    fn after_every_message_the_file_is_a_readable_prefix() {
        let dir = TempDir::new("commit-prefix");
        let path = dir.file("a.mcap");
        let file = File::create(&path).unwrap();
        let mut seen = 0;
        let mut closed = 0;
        write_calls(CommitFile::new(file), false, 4096, |written| {
            let bytes = std::fs::read(&path).unwrap();
            if bytes.is_empty() {
                // Nothing is committed before the first chunk closes.
                assert_eq!(seen, 0, "after {written}");
                return;
            }
            assert_eq!(
                bytes[bytes.len() - 50..],
                PROVISIONAL_END,
                "after {written}"
            );
            let on_disk: Vec<_> = mcap::MessageStream::new(&bytes)
                .unwrap()
                .map(|m| m.unwrap_or_else(|e| panic!("after {written}: {e}")))
                .collect();
            for (k, m) in on_disk.iter().enumerate() {
                assert_eq!(m.sequence, k as u32, "after {written}");
            }
            let n = on_disk.len() as u64;
            assert!(n >= seen, "after {written}: {n} on disk, {seen} before");
            if n > seen {
                closed += 1;
            }
            seen = n;
            // Records of 31 + 23..73 bytes: a 4 KiB chunk holds at least 40 messages.
            assert!(written - n <= 4096 / 54 + 2, "after {written}: {n} on disk");
        });
        assert!(
            closed > 20,
            "{closed} chunks reached the disk before the end"
        );
    }

    #[test]
    fn a_seek_outside_the_tail_is_refused() {
        let dir = TempDir::new("commit-seek");
        let path = dir.file("a.mcap");
        let mut f = CommitFile::new(File::create(&path).unwrap());
        f.write_all(MAGIC).unwrap();
        let header = [op::HEADER, 2, 0, 0, 0, 0, 0, 0, 0, 0xaa, 0xbb];
        f.write_all(&header).unwrap();
        f.flush().unwrap();
        assert_eq!(std::fs::read(&path).unwrap().len(), 8 + 11 + 50);
        f.write_all(&[op::HEADER, 1, 0, 0, 0, 0, 0, 0, 0, 0xcc])
            .unwrap();
        for to in [SeekFrom::Start(0), SeekFrom::Start(18), SeekFrom::End(1)] {
            let e = f.seek(to).unwrap_err();
            assert_eq!(e.kind(), io::ErrorKind::InvalidInput, "{to:?}");
            assert!(e.to_string().contains("refused: only bytes 19..=29"), "{e}");
        }
        assert_eq!(f.seek(SeekFrom::Start(19)).unwrap(), 19);
        f.write_all(&[op::HEADER]).unwrap();
        // Moving within the tail, not back to its end, commits nothing.
        assert_eq!(f.seek(SeekFrom::Current(2)).unwrap(), 22);
        assert_eq!(std::fs::read(&path).unwrap().len(), 8 + 11 + 50);
        // Back at the end: the patched record is whole and committed.
        assert_eq!(f.seek(SeekFrom::End(0)).unwrap(), 29);
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes.len(), 8 + 11 + 10 + 50);
        assert_eq!(bytes[19..29], [op::HEADER, 1, 0, 0, 0, 0, 0, 0, 0, 0xcc]);
        f.into_file().unwrap();
    }

    #[test]
    fn an_unfinished_record_is_never_committed() {
        let dir = TempDir::new("commit-open");
        let path = dir.file("a.mcap");
        let mut f = CommitFile::new(File::create(&path).unwrap());
        f.write_all(MAGIC).unwrap();
        // A chunk with its placeholder length, as the writer opens one.
        f.write_all(&[op::CHUNK, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff])
            .unwrap();
        f.write_all(&[0u8; 100]).unwrap();
        let e = f.flush().unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("unfinished record at byte 8"), "{e}");
        // Back at the end from behind it: only the magic is whole.
        f.seek(SeekFrom::Start(20)).unwrap();
        f.seek(SeekFrom::End(0)).unwrap();
        let mut expected = MAGIC.to_vec();
        expected.extend_from_slice(&PROVISIONAL_END);
        assert_eq!(std::fs::read(&path).unwrap(), expected);
        let e = f.into_file().unwrap_err();
        assert!(e.to_string().contains("109 bytes from byte 8"), "{e}");
    }
}
