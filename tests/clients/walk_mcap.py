#!/usr/bin/env python3
"""Walk an MCAP file record by record, independently of any MCAP library.

    walk_mcap.py FILE

Standard library only. Written from the MCAP specification (mcap.dev/spec), not from a
reader's code, so that a bug shared by our writer and the official readers still shows:

- the magic at both ends, and no byte after the end magic;
- every record's framing (opcode, u64 length, fields that exactly fill it), the Header
  first, only data-section records before Data End and only summary records after it;
- each chunk: its fields, decompressed (no compression always; zstd when the `zstandard`
  module, a dependency of `mcap`, is importable; lz4 when `lz4` is), its size and CRC
  (zlib.crc32), and its inner records (schemas, channels, messages only, log times inside
  the chunk's range);
- each message index: every entry points at a message of its channel with its log time;
- attachment CRCs, the data-section CRC, the summary CRC;
- the statistics against the messages counted (from the chunks, or from the message
  indexes of a chunk it could not decompress), the chunk indexes against the chunks, the
  summary offsets against the summary, the footer's offsets.

Prints one JSON object: record counts, messages per topic, chunks; exit 1 on the first
problem, naming its byte offset.
"""

import json
import struct
import sys
import zlib
from collections import Counter

MAGIC = b"\x89MCAP0\r\n"
NAMES = {
    0x01: "Header",
    0x02: "Footer",
    0x03: "Schema",
    0x04: "Channel",
    0x05: "Message",
    0x06: "Chunk",
    0x07: "MessageIndex",
    0x08: "ChunkIndex",
    0x09: "Attachment",
    0x0A: "AttachmentIndex",
    0x0B: "Statistics",
    0x0C: "Metadata",
    0x0D: "MetadataIndex",
    0x0E: "SummaryOffset",
    0x0F: "DataEnd",
}
DATA_RECORDS = {0x01, 0x03, 0x04, 0x05, 0x06, 0x07, 0x09, 0x0C, 0x0F}
SUMMARY_RECORDS = {0x03, 0x04, 0x08, 0x0A, 0x0B, 0x0D, 0x0E}

try:
    import zstandard
except ImportError:
    zstandard = None
try:
    import lz4.frame as lz4frame
except ImportError:
    lz4frame = None


class Bad(Exception):
    pass


class Fields:
    """Reads little-endian fields from one record's content, with bounds checks."""

    def __init__(self, data, where):
        self.data, self.pos, self.where = data, 0, where

    def take(self, n):
        if self.pos + n > len(self.data):
            raise Bad(f"{self.where}: field runs past the end of the record")
        out = self.data[self.pos : self.pos + n]
        self.pos += n
        return out

    def u8(self):
        return self.take(1)[0]

    def u16(self):
        return struct.unpack("<H", self.take(2))[0]

    def u32(self):
        return struct.unpack("<I", self.take(4))[0]

    def u64(self):
        return struct.unpack("<Q", self.take(8))[0]

    def string(self):
        raw = self.take(self.u32())
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise Bad(f"{self.where}: a string is not UTF-8")

    def bytes32(self):
        return self.take(self.u32())

    def bytes64(self):
        return self.take(self.u64())

    def map(self, key, value):
        body = Fields(self.take(self.u32()), self.where)
        out = {}
        while body.pos < len(body.data):
            k = key(body)
            out[k] = value(body)
        return out

    def rest(self):
        return self.take(len(self.data) - self.pos)

    def end(self):
        if self.pos != len(self.data):
            raise Bad(f"{self.where}: {len(self.data) - self.pos} bytes left over in the record")


def records(buf, start, end, where):
    """Yields (offset, opcode, content) of the records in buf[start:end]."""
    pos = start
    while pos < end:
        if end - pos < 9:
            raise Bad(f"{where} byte {pos}: {end - pos} bytes, too few for a record header")
        opcode = buf[pos]
        (length,) = struct.unpack_from("<Q", buf, pos + 1)
        if length > end - pos - 9:
            raise Bad(
                f"{where} byte {pos}: record {opcode:#04x} claims {length} bytes, "
                f"{end - pos - 9} left"
            )
        if opcode not in NAMES and opcode < 0x80:
            raise Bad(f"{where} byte {pos}: unknown opcode {opcode:#04x}")
        yield pos, opcode, buf[pos + 9 : pos + 9 + length]
        pos += 9 + length


def decompress(compression, data, size, where):
    if compression == "":
        return data
    if compression == "zstd" and zstandard is not None:
        try:
            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        except zstandard.ZstdError as e:
            raise Bad(f"{where}: zstd: {e}")
    if compression == "lz4" and lz4frame is not None:
        return lz4frame.decompress(data)
    if compression not in ("zstd", "lz4"):
        raise Bad(f"{where}: unknown compression {compression!r}")
    return None


def walk(path):
    with open(path, "rb") as f:
        buf = f.read()
    if len(buf) < 2 * len(MAGIC) or buf[:8] != MAGIC:
        raise Bad("no MCAP magic at the start")
    if buf[-8:] != MAGIC:
        raise Bad(f"no end magic: the file stops at byte {len(buf)}")

    counts = Counter()
    schemas, channels = {}, {}
    messages = Counter()  # per channel id
    chunks = {}  # offset -> (total length, {channel: [(log_time, offset)]} or None)
    message_indexes = {}  # offset -> channel id
    last_chunk = None
    compressions = set()
    decompressed = 0
    attachments = metadata = 0
    stats = None
    phase = "data"
    summary_start = None
    summary_offsets_start = None
    summary_offsets = []
    summary_records = {}  # offset -> opcode
    footer = None
    first = True

    def add_schema(f):
        sid, name, encoding, data = f.u16(), f.string(), f.string(), f.bytes32()
        f.end()
        if sid == 0:
            raise Bad(f"{f.where}: schema id 0")
        if sid in schemas and schemas[sid] != (name, encoding, data):
            raise Bad(f"{f.where}: schema {sid} redefined differently")
        schemas[sid] = (name, encoding, data)

    def add_channel(f):
        cid, sid, topic, encoding = f.u16(), f.u16(), f.string(), f.string()
        meta = f.map(Fields.string, Fields.string)
        f.end()
        if sid != 0 and sid not in schemas:
            raise Bad(f"{f.where}: channel {cid} names unknown schema {sid}")
        if cid in channels and channels[cid] != (sid, topic, encoding, meta):
            raise Bad(f"{f.where}: channel {cid} redefined differently")
        channels[cid] = (sid, topic, encoding, meta)

    def message_header(f):
        cid, _seq, log_time, publish_time = f.u16(), f.u32(), f.u64(), f.u64()
        if cid not in channels:
            raise Bad(f"{f.where}: message on unknown channel {cid}")
        return cid, log_time

    for pos, opcode, content in records(buf, 8, len(buf) - 8, "file"):
        where = f"byte {pos} ({NAMES.get(opcode, hex(opcode))})"
        f = Fields(content, where)
        counts[NAMES.get(opcode, "private")] += 1
        if first:
            if opcode != 0x01:
                raise Bad(f"{where}: the first record is not a Header")
            f.string(), f.string()
            f.end()
            first = False
            continue
        if opcode == 0x02:
            footer = (pos, f.u64(), f.u64(), f.u32())
            f.end()
            if pos + 9 + len(content) != len(buf) - 8:
                raise Bad(f"{where}: the footer is not the last record before the end magic")
            break
        if phase == "data" and opcode not in DATA_RECORDS and opcode < 0x80:
            raise Bad(f"{where}: not a data-section record")
        if phase == "summary":
            if opcode not in SUMMARY_RECORDS and opcode < 0x80:
                raise Bad(f"{where}: not a summary-section record")
            if summary_start is None:
                summary_start = pos
            summary_records[pos] = opcode
        if opcode == 0x01:
            raise Bad(f"{where}: a second Header")
        elif opcode == 0x03:
            add_schema(f)
        elif opcode == 0x04:
            add_channel(f)
        elif opcode == 0x05:
            cid, _ = message_header(f)
            messages[cid] += 1
        elif opcode == 0x06:
            start, end, size, crc = f.u64(), f.u64(), f.u64(), f.u32()
            compression = f.string()
            data = f.bytes64()
            f.end()
            compressions.add(compression)
            raw = decompress(compression, data, size, where)
            found = None
            if raw is not None:
                decompressed += 1
                if len(raw) != size:
                    raise Bad(f"{where}: decompresses to {len(raw)} bytes, header says {size}")
                if crc != 0 and zlib.crc32(raw) != crc:
                    raise Bad(f"{where}: chunk CRC {zlib.crc32(raw):08x}, header says {crc:08x}")
                found = {}
                for ipos, iop, icontent in records(raw, 0, len(raw), f"{where} inner"):
                    g = Fields(icontent, f"{where} inner byte {ipos}")
                    if iop == 0x03:
                        add_schema(g)
                    elif iop == 0x04:
                        add_channel(g)
                    elif iop == 0x05:
                        cid, log_time = message_header(g)
                        if not start <= log_time <= end:
                            raise Bad(f"{g.where}: log time {log_time} outside [{start}, {end}]")
                        messages[cid] += 1
                        found.setdefault(cid, []).append((log_time, ipos))
                    else:
                        raise Bad(f"{g.where}: record {iop:#04x} inside a chunk")
            last_chunk = pos
            chunks[pos] = (9 + len(content), found)
        elif opcode == 0x07:
            cid = f.u16()
            entries_raw = Fields(f.bytes32(), where)
            f.end()
            entries = []
            while entries_raw.pos < len(entries_raw.data):
                entries.append((entries_raw.u64(), entries_raw.u64()))
            if last_chunk is None:
                raise Bad(f"{where}: a message index before any chunk")
            found = chunks[last_chunk][1]
            if found is None:  # not decompressed: count from the index
                messages[cid] += len(entries)
            elif sorted(entries) != sorted(found.get(cid, [])):
                raise Bad(f"{where}: the index of channel {cid} does not match the chunk")
            message_indexes[pos] = cid
        elif opcode == 0x08:
            f.u64(), f.u64()
            chunk_start, chunk_length = f.u64(), f.u64()
            offsets = f.map(Fields.u16, Fields.u64)
            f.u64()
            f.string()
            f.u64(), f.u64()
            f.end()
            if chunks.get(chunk_start, (None,))[0] != chunk_length:
                raise Bad(f"{where}: names no chunk of {chunk_length} bytes at {chunk_start}")
            for cid, offset in offsets.items():
                if message_indexes.get(offset) != cid:
                    raise Bad(f"{where}: no message index of channel {cid} at {offset}")
        elif opcode == 0x09:
            f.u64(), f.u64(), f.string(), f.string(), f.bytes64()
            body_end = f.pos
            crc = f.u32()
            f.end()
            if crc != 0 and zlib.crc32(content[:body_end]) != crc:
                raise Bad(f"{where}: attachment CRC does not match")
            attachments += 1
        elif opcode == 0x0A:
            offset, length = f.u64(), f.u64()
            f.u64(), f.u64(), f.u64(), f.string(), f.string()
            f.end()
            if buf[offset] != 0x09 or struct.unpack_from("<Q", buf, offset + 1)[0] + 9 != length:
                raise Bad(f"{where}: does not point at an attachment of {length} bytes")
        elif opcode == 0x0B:
            stats = dict(
                message_count=f.u64(),
                schema_count=f.u16(),
                channel_count=f.u32(),
                attachment_count=f.u32(),
                metadata_count=f.u32(),
                chunk_count=f.u32(),
                start=f.u64(),
                end=f.u64(),
                per_channel=f.map(Fields.u16, Fields.u64),
            )
            f.end()
        elif opcode == 0x0C:
            f.string(), f.map(Fields.string, Fields.string)
            f.end()
            metadata += 1
        elif opcode == 0x0D:
            offset, length = f.u64(), f.u64()
            f.string()
            f.end()
            if buf[offset] != 0x0C or struct.unpack_from("<Q", buf, offset + 1)[0] + 9 != length:
                raise Bad(f"{where}: does not point at a metadata record of {length} bytes")
        elif opcode == 0x0E:
            group = (f.u8(), f.u64(), f.u64())
            f.end()
            if summary_offsets_start is None:
                summary_offsets_start = pos
            summary_offsets.append(group)
        elif opcode == 0x0F:
            crc = f.u32()
            f.end()
            if crc != 0 and zlib.crc32(buf[:pos]) != crc:
                raise Bad(f"{where}: data-section CRC {zlib.crc32(buf[:pos]):08x}, says {crc:08x}")
            phase = "summary"

    if footer is None:
        raise Bad("no footer")
    if phase != "summary":
        raise Bad("no Data End record")
    fpos, f_summary_start, f_offsets_start, f_crc = footer
    if f_summary_start != (summary_start or 0):
        raise Bad(f"footer: summary_start {f_summary_start}, the summary starts at {summary_start}")
    if f_offsets_start != (summary_offsets_start or 0):
        raise Bad(f"footer: summary_offset_start {f_offsets_start}, found {summary_offsets_start}")
    if f_crc != 0:
        crc_from = f_summary_start or fpos
        if zlib.crc32(buf[crc_from : fpos + 9 + 16]) != f_crc:
            raise Bad("footer: summary CRC does not match")
    for group, start, length in summary_offsets:
        inside = [p for p in summary_records if start <= p < start + length]
        if not inside or any(summary_records[p] != group for p in inside) or inside[0] != start:
            raise Bad(f"summary offset of group {group:#04x} does not match the summary")
    total = sum(messages.values())
    if stats is None:
        raise Bad("no Statistics record")
    checks = [
        ("message_count", total),
        ("schema_count", len(schemas)),
        ("channel_count", len(channels)),
        ("attachment_count", attachments),
        ("metadata_count", metadata),
        ("chunk_count", len(chunks)),
    ]
    for key, value in checks:
        if stats[key] != value:
            raise Bad(f"statistics: {key} {stats[key]}, counted {value}")
    nonzero = {k: v for k, v in stats["per_channel"].items() if v}
    if nonzero != dict(messages):
        raise Bad(f"statistics: per-channel counts {nonzero}, counted {dict(messages)}")
    return {
        "ok": True,
        "records": dict(sorted(counts.items())),
        "messages": {
            channels[c][1]: messages.get(c, 0) for c in sorted(channels, key=lambda c: channels[c][1])
        },
        "message_count": total,
        "chunks": len(chunks),
        "chunks_decompressed": decompressed,
        "compression": sorted(compressions),
        "attachments": attachments,
        "metadata": metadata,
    }


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    try:
        out = walk(sys.argv[1])
    except Bad as e:
        print(json.dumps({"ok": False, "error": str(e)}))
        sys.exit(1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
