#!/usr/bin/env python3
"""Check a granlab recording with the official Python reader (`pip install mcap`).

    check_mcap.py FILE           a whole file: indexed read with chunk CRCs, a linear read
                                 with the data-section CRC, the summary's statistics against
                                 what was read, every JSON body parsed (and checked against
                                 its channel's JSON schema when the `jsonschema` module is
                                 there); exit 1 on any mismatch.
    check_mcap.py --stream FILE  a possibly truncated file: the streaming reader, which
                                 needs no summary, reads as far as it can; also says whether
                                 the indexed reader can open the file, and what a user's
                                 first try gets: `make_reader(f).iter_messages()` with its
                                 defaults (log-time order) on a stream that cannot seek
                                 ("default_stream") and on the file ("seeking"). Exit 0
                                 either way.

Prints one JSON object on stdout: messages per topic, schema name per topic, metadata and
attachment names, and for --stream where and why reading stopped.
"""

import io
import json
import sys
from collections import Counter

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

try:
    import jsonschema  # optional
except ImportError:
    jsonschema = None


def fail(why):
    print(json.dumps({"ok": False, "error": why}))
    sys.exit(1)


def stream(path):
    """Linear read with every CRC the stream reader checks; stops at the first error."""
    schemas, channels = {}, {}
    counts = Counter()
    metadata, attachments = [], []
    error = None
    last_log_time = None
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    counts[channels[record.channel_id].topic] += 1
                    last_log_time = record.log_time
                elif isinstance(record, Metadata):
                    metadata.append(record.name)
                elif isinstance(record, Attachment):
                    attachments.append(record.name)
        except Exception as e:  # the reader raises several kinds at a truncation
            error = f"{type(e).__name__}: {e}"
    return schemas, channels, counts, metadata, attachments, last_log_time, error


def check_whole(path):
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            fail("no summary or no statistics")
        stats = summary.statistics
        if not summary.chunk_indexes:
            # Without chunk indexes the seeking reader silently drops CRC checks.
            fail("no chunk indexes")
        counts = Counter()
        per_channel = Counter()
        validators = {}
        checked = 0
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] += 1
            per_channel[channel.id] += 1
            if message.log_time != message.publish_time:
                fail(f"{channel.topic}: publish_time {message.publish_time} != log_time")
            if channel.message_encoding == "json":
                try:
                    body = json.loads(message.data)
                except ValueError as e:
                    fail(f"{channel.topic} at {message.log_time}: not JSON: {e}")
                if jsonschema is not None and schema is not None:
                    if schema.id not in validators:
                        validators[schema.id] = jsonschema.Draft7Validator(
                            json.loads(schema.data)
                        )
                    errors = list(validators[schema.id].iter_errors(body))
                    if errors:
                        fail(f"{channel.topic}: {errors[0].message}")
                    checked += 1
        attachments = [a.name for a in reader.iter_attachments()]
        metadata = [m.name for m in reader.iter_metadata()]
    total = sum(counts.values())
    if total != stats.message_count:
        fail(f"read {total} messages, statistics say {stats.message_count}")
    if dict(per_channel) != {k: v for k, v in stats.channel_message_counts.items() if v}:
        fail(f"per-channel counts {dict(per_channel)} != {stats.channel_message_counts}")
    if len(attachments) != stats.attachment_count:
        fail(f"{len(attachments)} attachments, statistics say {stats.attachment_count}")
    if len(metadata) != stats.metadata_count:
        fail(f"{len(metadata)} metadata records, statistics say {stats.metadata_count}")
    if len(summary.chunk_indexes) != stats.chunk_count:
        fail(f"{len(summary.chunk_indexes)} chunk indexes, statistics say {stats.chunk_count}")
    if len(summary.channels) != stats.channel_count or len(summary.schemas) != stats.schema_count:
        fail("channel or schema count does not match the statistics")
    # The linear pass checks the data-section CRC, which the indexed reader skips.
    _, channels, stream_counts, _, _, _, error = stream(path)
    if error is not None:
        fail(f"linear read: {error}")
    if stream_counts != counts:
        fail(f"linear read counted {dict(stream_counts)}, indexed {dict(counts)}")
    topics = {c.topic: c for c in summary.channels.values()}
    print(
        json.dumps(
            {
                "ok": True,
                "library": header.library,
                "message_count": total,
                "messages": {t: counts.get(t, 0) for t in sorted(topics)},
                "schemas": {
                    t: summary.schemas[c.schema_id].name if c.schema_id else ""
                    for t, c in sorted(topics.items())
                },
                "metadata": metadata,
                "attachments": attachments,
                "start_time": stats.message_start_time,
                "end_time": stats.message_end_time,
                "chunks": stats.chunk_count,
                "jsonschema_checked": checked,
            }
        )
    )


class NoSeek(io.RawIOBase):
    """A file read as a pipe would be: `make_reader` then picks its non-seeking reader."""

    def __init__(self, f):
        self._f = f

    def readable(self):
        return True

    def seekable(self):
        return False

    def readinto(self, buf):
        data = self._f.read(len(buf))
        buf[: len(data)] = data
        return len(data)


def default_read(path, seekable):
    """`make_reader(f).iter_messages()` with every default: what it yields, where it stops."""
    counts = Counter()
    last_log_time = None
    error = None
    with open(path, "rb") as f:
        source = f if seekable else io.BufferedReader(NoSeek(f))
        try:
            for _, channel, message in make_reader(source).iter_messages():
                counts[channel.topic] += 1
                last_log_time = message.log_time
        except Exception as e:  # a verdict, not a crash of the checker
            error = f"{type(e).__name__}: {e}"
    return {
        "ok": error is None,
        "messages": dict(sorted(counts.items())),
        "message_count": sum(counts.values()),
        "last_log_time": last_log_time,
        "error": error,
    }


def check_stream(path):
    schemas, channels, counts, metadata, attachments, last, error = stream(path)
    indexed_error = None
    try:
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
            if summary is None:
                indexed_error = "no summary"
    except (McapError, Exception) as e:
        indexed_error = f"{type(e).__name__}: {e}"
    print(
        json.dumps(
            {
                "ok": error is None,
                "messages": dict(sorted(counts.items())),
                "message_count": sum(counts.values()),
                "last_log_time": last,
                "schemas": sorted({s.name for s in schemas.values()}),
                "metadata": metadata,
                "attachments": attachments,
                "error": error,
                "indexed_error": indexed_error,
                "default_stream": default_read(path, seekable=False),
                "seeking": default_read(path, seekable=True),
            }
        )
    )


def main():
    args = sys.argv[1:]
    if args[:1] == ["--stream"] and len(args) == 2:
        check_stream(args[1])
    elif len(args) == 1:
        try:
            check_whole(args[0])
        except Exception as e:  # a reader error is a verdict too
            fail(f"{type(e).__name__}: {e}")
    else:
        print(__doc__, file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
