# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
A chunked, indexed MCAP writer whose per-message cost is one struct pack and two appends.

:class:`ChunkedWriter` writes the files ``mcap.writer.Writer`` writes with the
options the recorder uses (chunked, every index, statistics, schemas and channels
repeated in the summary, summary offsets, chunk and summary CRCs, no data-section
CRC), and has the part of its interface the recorder calls: ``start``,
``register_schema``, ``register_channel``, ``add_message``, ``add_metadata``,
``flush``, ``finish``. Why a second writer: mcap-python builds a dataclass and does
six small BytesIO writes and two seeks per message (~14 us here); in the node's
writer process that was 0.05 core at the node's 3k messages/s, and that alone put
the node benchmark's p99 up by half (issue #4). Here a message is packed into the
open chunk (a bytearray) in one call; the message index is an ``array('Q')`` per
channel and the statistics are summed per chunk.

Everything but the messages (header, schemas, channels, chunks, indexes, summary,
footer) is encoded by mcap's own record classes (``mcap.records``), so the layout
of those records is the library's. The files are read back in the tests by mcap's
reader (CRCs checked), by rosbags and by this package's reader.
"""

from array import array
import struct
import sys
from typing import Dict
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata,
                          MetadataIndex, Schema, Statistics, SummaryOffset)

MAGIC = b'\x89MCAP0\r\n'
# Message record: opcode, record length, channel id, sequence, log time, publish time.
_MESSAGE = struct.Struct('<BQHIQQ')
_MESSAGE_FIXED = 2 + 4 + 8 + 8
# Message index record head: opcode, record length, channel id, byte length of pairs.
_INDEX_HEAD = struct.Struct('<BQHI')
_COMPRESSIONS = ('', 'zstd', 'lz4')
_BIG_ENDIAN = sys.byteorder == 'big'


def _compressor(compression: str):
    if compression == 'zstd':
        import zstandard
        return zstandard.compress
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.compress
    if compression == '':
        return None
    raise ValueError('compression must be one of %r, got %r' % (_COMPRESSIONS, compression))


class ChunkedWriter:
    """
    Write an MCAP stream to a binary file object (it is not closed by :meth:`finish`).

    ``chunk_size``: bytes of records in a chunk before it is closed (after the
    message that passes it, as mcap-python does). ``compression``: '' (none),
    'zstd' or 'lz4'.
    """

    def __init__(self, stream, chunk_size: int = 1 << 20, compression: str = ''):
        self._stream = stream
        self._chunk_size = int(chunk_size)
        self._compress = _compressor(compression)
        self._compression = compression
        self._schemas: Dict[int, Schema] = {}
        self._channels: Dict[int, Channel] = {}
        self._chunk = bytearray()          # records of the open chunk
        self._index: Dict[int, array] = {}  # channel -> log time, offset, log time, ...
        self._chunk_start = 0              # min / max log time of the open chunk
        self._chunk_end = 0
        self._chunk_messages = 0
        self._chunk_indexes = []
        self._metadata_indexes = []
        self._counts: Dict[int, int] = {}
        self._messages = 0
        self._start = 0
        self._end = 0
        self._metadata_count = 0

    def _write_records(self, *records) -> int:
        """Write records at the stream's end; return the offset of the first."""
        builder = RecordBuilder()
        for record in records:
            record.write(builder)
        offset = self._stream.tell()
        self._stream.write(builder.end())
        return offset

    def start(self, profile: str = '', library: str = '') -> None:
        """Write the magic and the header record."""
        self._stream.write(MAGIC)
        self._write_records(Header(profile=profile, library=library))

    def _add_to_chunk(self, record) -> None:
        builder = RecordBuilder()
        record.write(builder)
        self._chunk += builder.end()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Add a schema (into the open chunk, as mcap-python does); return its id."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas[schema.id] = schema
        self._add_to_chunk(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Dict[str, str] = None) -> int:
        """Add a channel (into the open chunk); return its id."""
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata or {}))
        self._channels[channel.id] = channel
        self._add_to_chunk(channel)
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """Append one message record to the open chunk; close the chunk when full."""
        chunk = self._chunk
        offset = len(chunk)
        chunk += _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id,
                               sequence, log_time, publish_time)
        chunk += data
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = array('Q')
        index.append(log_time)
        index.append(offset)
        if self._chunk_messages:
            if log_time < self._chunk_start:
                self._chunk_start = log_time
            elif log_time > self._chunk_end:
                self._chunk_end = log_time
        else:
            self._chunk_start = self._chunk_end = log_time
        self._chunk_messages += 1
        if len(chunk) > self._chunk_size:
            self._finish_chunk()

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        """Write a metadata record (outside any chunk) and index it."""
        record = Metadata(name=name, metadata=data)
        builder = RecordBuilder()
        record.write(builder)
        body = builder.end()
        offset = self._stream.tell()
        self._stream.write(body)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(body),
                                                    name=name))
        self._metadata_count += 1

    def _finish_chunk(self) -> None:
        if not self._chunk_messages:
            return   # schemas or channels alone wait for the first message, as in mcap
        data = bytes(self._chunk)
        packed = data if self._compress is None else self._compress(data)
        chunk = Chunk(compression=self._compression, data=packed,
                      message_start_time=self._chunk_start,
                      message_end_time=self._chunk_end,
                      uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))
        builder = RecordBuilder()
        chunk.write(builder)
        body = builder.end()
        stream = self._stream
        chunk_offset = stream.tell()
        stream.write(body)
        index_start = chunk_offset + len(body)
        offsets = {}
        pieces = []
        position = index_start
        for channel_id, pairs in self._index.items():
            n = len(pairs)
            offsets[channel_id] = position
            head = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + 8 * n, channel_id, 8 * n)
            if _BIG_ENDIAN:
                pairs = array('Q', pairs)
                pairs.byteswap()   # MCAP is little-endian
            pieces.append(head)
            pieces.append(pairs.tobytes())
            position += len(head) + 8 * n
            self._counts[channel_id] = self._counts.get(channel_id, 0) + n // 2
        indexes = b''.join(pieces)
        stream.write(indexes)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=chunk_offset, chunk_length=len(body),
            message_index_offsets=offsets, message_index_length=len(indexes),
            compression=self._compression, compressed_size=len(packed),
            uncompressed_size=len(data)))
        if self._messages:
            self._start = min(self._start, self._chunk_start)
            self._end = max(self._end, self._chunk_end)
        else:
            self._start, self._end = self._chunk_start, self._chunk_end
        self._messages += self._chunk_messages
        self._chunk = bytearray()
        self._index = {}
        self._chunk_messages = 0

    @property
    def message_count(self) -> int:
        """Return the number of messages added so far (the open chunk's included)."""
        return self._messages + self._chunk_messages

    def time_range(self):
        """Return (min, max) log time of the messages so far, or None if there are none."""
        if not self._chunk_messages:
            return (self._start, self._end) if self._messages else None
        if not self._messages:
            return self._chunk_start, self._chunk_end
        return (min(self._start, self._chunk_start), max(self._end, self._chunk_end))

    def channel_message_counts(self) -> Dict[int, int]:
        """Return messages per channel id so far (the open chunk's included)."""
        counts = dict(self._counts)
        for channel_id, pairs in self._index.items():
            counts[channel_id] = counts.get(channel_id, 0) + len(pairs) // 2
        return counts

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) and flush the stream."""
        self._finish_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """Close the chunk, write data end, the summary, the footer and the magic."""
        self._finish_chunk()
        self._write_records(DataEnd(data_section_crc=0))
        summary_start = self._stream.tell()
        builder = RecordBuilder()
        offsets = []

        def group(opcode, records):
            begin = builder.count
            for record in records:
                record.write(builder)
            offsets.append(SummaryOffset(group_opcode=opcode,
                                         group_start=summary_start + begin,
                                         group_length=builder.count - begin))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [Statistics(
            message_count=self._messages, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0,
            metadata_count=self._metadata_count, chunk_count=len(self._chunk_indexes),
            message_start_time=self._start, message_end_time=self._end,
            channel_message_counts=dict(self._counts))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 8 + 8 + 4, summary_start,
                                     summary_offset_start), crc)
        self._stream.write(summary)
        self._write_records(Footer(summary_start=summary_start,
                                   summary_offset_start=summary_offset_start,
                                   summary_crc=crc))
        self._stream.write(MAGIC)
