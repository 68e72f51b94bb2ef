# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Read rosbag2-style MCAP files, ours or foreign, in log-time order, and survive damage.

The records are mcap's (``mcap.records``, read by ``mcap.stream_reader.StreamReader``);
what is added here is what mcap's Go ``recover`` command does and mcap-python does
not: read up to the damage, keep every complete message, say what was lost.

- An intact file (footer, summary with chunk indexes, summary CRC right) is read
  through its summary: the chunk indexes say where the chunks are, so damage in
  the data section costs only the chunks it hits.
- Otherwise the records are read in file order by mcap's StreamReader until the
  first one that runs past the end of the file or makes no sense (impossible
  length, unreadable body); every complete chunk and message before it is kept.
- A chunk whose CRC, size or decompression fails is skipped and reported.
- :attr:`FlightReader.report` says what happened, e.g. ``file truncated at byte
  180224: read 9000 messages in 9 complete chunks; summary missing``.

Nothing here raises for a damaged file; opening a path that is not a readable file
raises :class:`RecordingOpenError` (an :class:`~yaw_predictor.errors.InputError`).

Messages come out as :class:`RecordedMessage` (topic after remapping, type name
``pkg/msg/Type``, CDR bytes, log and publish time in ns, the :class:`ChannelInfo`)
in log-time order (chunks whose time ranges overlap are merged). Inside a chunk the
message records are split here, without one mcap ``Message`` object each: replay
reads ~1 M messages a flight and groups their bytes for numpy (flight_io). Decode
them with :class:`MessageDecoder` (the installed rclpy types when their hash
matches, else the definition embedded in the file via mcap_ros2). :func:`bag_info`
and :func:`format_bag_info` give a ``ros2 bag info``-like summary.
"""

from dataclasses import dataclass, field
import heapq
from io import BytesIO
import os
from pathlib import Path
import struct
from typing import Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple
import zlib

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, InvalidMagic
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, Footer, Header, Message, MessageIndex,
                          Schema, Statistics)
from mcap.stream_reader import StreamReader
import numpy as np

from yaw_predictor.errors import InputError
from yaw_predictor.io.rosbag2 import qos as qos_mod
from yaw_predictor.io.rosbag2 import schemas

MAGIC = b'\x89MCAP0\r\n'
_FOOTER_RECORD = 9 + 8 + 8 + 4
_BQ = struct.Struct('<BQ')
_MSG_HEAD = struct.Struct('<HIQQ')
_INDEX_HEAD = struct.Struct('<HI')   # MessageIndex: channel id, byte length of the pairs


class RecordingOpenError(InputError):
    """The recording cannot be opened at all (missing, a directory, unreadable)."""


class ChannelInfo:
    """One MCAP channel with its schema, as the reader knows it."""

    __slots__ = ('id', 'topic', 'original_topic', 'type_name', 'message_encoding',
                 'schema_encoding', 'schema_text', 'metadata', 'schema_id')

    def __init__(self, channel_id, topic, original_topic, type_name, message_encoding,
                 schema_encoding, schema_text, metadata, schema_id):
        self.id = channel_id
        self.topic = topic
        self.original_topic = original_topic
        self.type_name = type_name
        self.message_encoding = message_encoding
        self.schema_encoding = schema_encoding
        self.schema_text = schema_text
        self.metadata = metadata
        self.schema_id = schema_id

    @property
    def offered_qos(self) -> list:
        """Return the parsed ``offered_qos_profiles`` ([] when absent or unreadable)."""
        try:
            return qos_mod.parse_offered_qos_yaml(self.metadata.get('offered_qos_profiles', ''))
        except ValueError:
            return []

    @property
    def type_hash(self) -> Optional[str]:
        """Return the recorded ``topic_type_hash`` or None."""
        return self.metadata.get('topic_type_hash') or None

    def __repr__(self):
        return 'ChannelInfo(%d, %r, %r)' % (self.id, self.topic, self.type_name)


class RecordedMessage(NamedTuple):
    """One message as recorded: CDR bytes, times in ns, and its channel."""

    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    channel: ChannelInfo


@dataclass
class ReadReport:
    """What reading a file found: completeness, damage and counts."""

    path: str
    size_bytes: int = 0
    profile: Optional[str] = None
    library: Optional[str] = None
    footer_present: bool = False
    summary_present: bool = False
    truncated: bool = False
    damaged: bool = False
    damage_offset: Optional[int] = None
    damage: Optional[str] = None
    chunks_found: int = 0
    chunks_read: int = 0
    chunks_skipped: int = 0
    chunks_in_summary: Optional[int] = None
    messages_read: int = 0
    messages_in_summary: Optional[int] = None
    messages_skipped: int = 0
    summary_partial: bool = False
    filtered: bool = False
    finished: bool = False
    problems: List[str] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """Return True when the file was intact and everything in it was read."""
        return (self.footer_present and self.summary_present and not self.truncated
                and not self.damaged and self.chunks_skipped == 0
                and self.messages_skipped == 0
                and (not self.finished or self.filtered
                     or self.messages_in_summary in (None, self.messages_read)))

    @property
    def message(self) -> str:
        """Return a one-line account, e.g. for the replay report."""
        counts = 'read %d messages in %d complete chunks' % (
            self.messages_read, self.chunks_read)
        if not self.finished:
            counts = '%d complete chunks found' % self.chunks_found
        parts = []
        if self.truncated:
            parts.append('file truncated at byte %d' % self.damage_offset)
        elif self.damaged:
            parts.append('file damaged at byte %d (%s)' % (self.damage_offset, self.damage))
        elif not self.footer_present:
            parts.append('file has no footer')
        if not parts and self.complete:
            return 'file complete: ' + counts
        text = (parts[0] + ': ' if parts else 'file incomplete: ') + counts
        if not self.summary_present:
            text += '; summary incomplete' if self.summary_partial else '; summary missing'
        if self.chunks_skipped:
            text += '; %d damaged chunks skipped' % self.chunks_skipped
        if self.messages_skipped:
            text += '; %d messages skipped' % self.messages_skipped
        if self.finished and not self.filtered and self.messages_in_summary is not None \
                and self.messages_in_summary != self.messages_read:
            text += '; summary lists %d messages' % self.messages_in_summary
        return text


class _ChunkRef:
    """Where a chunk is; ``inline`` instead holds top-level messages (unchunked files)."""

    __slots__ = ('offset', 'length', 'start', 'end', 'inline', 'index')

    def __init__(self, offset, length, start, end, inline=None, index=None):
        self.offset = offset      # of the chunk record (its opcode byte)
        self.length = length      # of the whole record, opcode and length included
        self.start = start
        self.end = end
        self.inline = inline      # [(channel_id, log, pub, data)] of top-level messages
        # The message index: (file offset, byte length) of its records (a summary's
        # chunk index says), or the MessageIndex records read after the chunk.
        self.index = index


class MessageBlock(NamedTuple):
    """
    The messages of one chunk as arrays over its records (FlightReader.message_blocks).

    Message k is ``records[start[k]:start[k] + length[k]]`` on channel ``channel[k]``,
    logged at ``log_time[k]`` ns; ``records`` is a uint8 array. In file order.
    """

    records: np.ndarray
    channel: np.ndarray
    log_time: np.ndarray
    start: np.ndarray
    length: np.ndarray


class _Damage(Exception):
    pass


class _Cut(Exception):
    """A read ran past the end of the file."""


class _StrictFile:
    """
    A file for mcap's ReadDataStream whose reads are all or nothing.

    mcap's stream returns what a short read gave, so a record cut by the end of the
    file would be parsed from too few bytes; here it raises _Cut. ``pos`` is the file
    offset of the next byte.
    """

    def __init__(self, f, size, pos=0):
        self._read = f.read
        self._size = size
        self.pos = pos

    def read(self, n):
        if self.pos + n > self._size:   # a length past the end: never read (or allocated)
            raise _Cut()
        data = self._read(n)
        if len(data) < n:
            raise _Cut()
        self.pos += n
        return data


def parse_remap(rules) -> Dict[str, str]:
    """Return {from: to} from 'from:=to' strings (or pass a mapping through)."""
    if rules is None:
        return {}
    if isinstance(rules, dict):
        return dict(rules)
    out = {}
    for rule in rules:
        if ':=' not in rule:
            raise InputError('remap rule %r is not of the form from:=to' % (rule,))
        src, dst = rule.split(':=', 1)
        src, dst = src.strip(), dst.strip()
        if not src or not dst:
            raise InputError('remap rule %r has an empty side' % (rule,))
        out[src] = dst
    return out


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    raise _Damage('unsupported chunk compression %r' % (compression,))


class FlightReader:
    """
    Read one MCAP file robustly; see the module doc.

    ``remap``: {'from': 'to'} or ['from:=to', ...] applied to topic names.
    ``topics``: only yield these (remapped) topics (None: all).
    ``validate_crcs``: check chunk CRCs where the writer stored them (a bad chunk is
    skipped and reported).
    """

    def __init__(self, path, remap=None, topics: Optional[Iterable[str]] = None,
                 validate_crcs: bool = True):
        self.path = Path(path)
        self._remap = parse_remap(remap)
        self._topics = None if topics is None else set(topics)
        self._validate = bool(validate_crcs)
        try:
            self._f = open(self.path, 'rb')
        except IsADirectoryError:
            raise RecordingOpenError(
                '%s is a directory: give the .mcap file itself' % self.path) from None
        except OSError as err:
            raise RecordingOpenError('cannot open recording %s: %s'
                                     % (self.path, err.strerror or err)) from None
        self._size = os.fstat(self._f.fileno()).st_size
        self.report = ReadReport(path=str(self.path), size_bytes=self._size,
                                 filtered=self._topics is not None)
        self._schemas: Dict[int, Schema] = {}
        self._raw_channels: Dict[int, Channel] = {}
        self._channels: Dict[int, ChannelInfo] = {}
        self._chunks: List[_ChunkRef] = []
        self._meta_scan_done = False
        try:
            if not self._read_summary():
                self._scan()
        except Exception as err:  # noqa: B902 - never let a bad file escape as a crash
            self._mark_damage(self.report.damage_offset or 0, 'scan failed: %s' % err)
        r = self.report
        r.chunks_found = sum(c.inline is None for c in self._chunks)

    def close(self) -> None:
        """Close the file."""
        try:
            self._f.close()
        except OSError:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _pread(self, offset: int, size: int) -> bytes:
        self._f.seek(offset)
        return self._f.read(size)

    def _mark_damage(self, offset: int, why: str, truncated: bool = False) -> None:
        r = self.report
        if r.damage_offset is None:
            r.damage_offset = offset
            r.damage = why
            if truncated:
                r.truncated = True
            else:
                r.damaged = True
        self._add_problem('byte %d: %s' % (offset, why))

    def _add_problem(self, text: str) -> None:
        if len(self.report.problems) < 50:
            self.report.problems.append(text)

    # ------------------------------------------------------------------ channels

    def _add_schema(self, schema: Schema) -> None:
        if schema.id != 0:
            self._schemas.setdefault(schema.id, schema)

    def _add_channel(self, channel: Channel) -> None:
        if channel.id not in self._raw_channels:
            self._raw_channels[channel.id] = channel
            self._resolve_channel(channel.id)

    def _resolve_channel(self, channel_id) -> Optional[ChannelInfo]:
        info = self._channels.get(channel_id)
        if info is not None:
            return info
        raw = self._raw_channels.get(channel_id)
        if raw is None:
            return None
        schema = self._schemas.get(raw.schema_id)
        if raw.schema_id != 0 and schema is None:
            return None  # the schema may come later (another chunk)
        if schema is None:
            type_name, schema_encoding, text = '', '', ''
        else:
            type_name, schema_encoding = schema.name, schema.encoding
            text = bytes(schema.data).decode('utf-8', errors='replace')
        try:
            type_name = schemas.full_type_name(type_name)
        except ValueError:
            pass
        info = ChannelInfo(raw.id, self._remap.get(raw.topic, raw.topic), raw.topic,
                           type_name, raw.message_encoding, schema_encoding, text,
                           dict(raw.metadata), raw.schema_id)
        self._channels[channel_id] = info
        return info

    @property
    def channels(self) -> Dict[int, ChannelInfo]:
        """Return the channels known so far (all of them once iteration finished)."""
        return dict(self._channels)

    # ------------------------------------------------------------------ finding chunks

    def _header(self, record) -> None:
        r = self.report
        r.profile, r.library = record.profile, record.library
        if record.profile != 'ros2':
            self._add_problem('profile is %r, not ros2' % record.profile)

    def _read_summary(self) -> bool:
        """
        Find the chunks through an intact footer and summary; False: scan instead.

        Used when the summary's CRC (if the writer stored one) matches and it indexes
        chunks; a file of top-level messages is scanned, as is one whose end is gone.
        """
        size = self._size
        if size < 2 * len(MAGIC) + _FOOTER_RECORD:
            return False
        footer_at = size - len(MAGIC) - _FOOTER_RECORD
        tail = self._pread(footer_at, _FOOTER_RECORD + len(MAGIC))
        if tail[-len(MAGIC):] != MAGIC or _BQ.unpack_from(tail) != (Opcode.FOOTER, 20):
            return False
        footer = Footer.read(ReadDataStream(BytesIO(tail[9:_FOOTER_RECORD])))
        if not len(MAGIC) < footer.summary_start < footer_at:
            return False
        blob = self._pread(footer.summary_start, footer_at - footer.summary_start)
        if footer.summary_crc and footer.summary_crc != zlib.crc32(tail[:9 + 16], zlib.crc32(
                blob)):
            self._add_problem('summary CRC mismatch: the file is read record by record')
            return False
        stats, chunk_indexes = None, []
        try:
            for record in StreamReader(BytesIO(blob), skip_magic=True,
                                       record_size_limit=len(blob)).records:
                if isinstance(record, Schema):
                    self._add_schema(record)
                elif isinstance(record, Channel):
                    self._raw_channels.setdefault(record.id, record)
                elif isinstance(record, Statistics):
                    stats = record
                elif isinstance(record, ChunkIndex):
                    chunk_indexes.append(record)
        except EndOfFile:
            pass   # the summary's end: the footer follows it
        except Exception as err:  # noqa: B902 - whatever mcap raises for a bad record
            self._add_problem('summary unreadable (%s): the file is read record by record'
                              % err)
            return False
        if not chunk_indexes:
            return False
        for index in chunk_indexes:
            at = index.chunk_start_offset + index.chunk_length
            self._chunks.append(_ChunkRef(
                index.chunk_start_offset, index.chunk_length, index.message_start_time,
                index.message_end_time,
                index=(at, index.message_index_length) if index.message_index_offsets
                and min(index.message_index_offsets.values()) == at else None))
        for channel_id in self._raw_channels:
            self._resolve_channel(channel_id)
        try:
            self._f.seek(0)
            header = next(StreamReader(_StrictFile(self._f, size)).records)
            if isinstance(header, Header):
                self._header(header)
        except Exception:  # noqa: B902 - a damaged start: the chunks are known anyway
            self._f.seek(0)
            self._add_problem('no readable header record')
        r = self.report
        r.footer_present = r.summary_present = True
        r.chunks_in_summary = len(chunk_indexes)
        r.messages_in_summary = None if stats is None else stats.message_count
        return True

    def _scan(self) -> None:
        """Read the records in file order with mcap's StreamReader, up to the damage."""
        r = self.report
        f = _StrictFile(self._f, self._size)
        self._f.seek(0)
        records = StreamReader(f, emit_chunks=True, record_size_limit=None).records
        first = True
        while True:
            at = f.pos if f.pos else len(MAGIC)
            try:
                record = next(records)
            except StopIteration:
                break
            except _Cut:
                if f.pos == 0 and MAGIC.startswith(self._pread(0, len(MAGIC))):
                    self._mark_damage(0, 'file shorter than the MCAP magic', truncated=True)
                elif f.pos == 0:
                    self._mark_damage(0, 'not an MCAP file (bad magic)')
                elif f.pos == at and not r.footer_present:
                    self._mark_damage(at, 'file ends without a footer', truncated=True)
                elif r.footer_present:
                    r.footer_present = False
                    self._mark_damage(f.pos, 'footer not followed by the magic',
                                      truncated=True)
                else:
                    self._mark_damage(at, 'record cut by the end of the file',
                                      truncated=True)
                break
            except InvalidMagic:
                self._mark_damage(0, 'not an MCAP file (bad magic)')
                break
            except Exception as err:  # noqa: B902 - a record mcap cannot parse
                self._mark_damage(at, 'unreadable record: %s: %s' % (type(err).__name__, err))
                break
            if first and not isinstance(record, Header):
                self._mark_damage(at, 'first record is not a header')
                break
            first = False
            if isinstance(record, Chunk):
                self._chunks.append(_ChunkRef(at, f.pos - at, record.message_start_time,
                                              record.message_end_time))
            elif isinstance(record, MessageIndex):
                last = self._chunks[-1] if self._chunks else None
                if last is not None and last.inline is None and last.offset + last.length \
                        + self._index_bytes(last) == at:
                    last.index = (last.index or []) + [record]
            elif isinstance(record, Message):
                self._inline(record)
            elif isinstance(record, Schema):
                self._add_schema(record)
            elif isinstance(record, Channel):
                self._add_channel(record)
            elif isinstance(record, Header):
                self._header(record)
            elif isinstance(record, Statistics):
                r.messages_in_summary = record.message_count
                r.summary_partial = True
            elif isinstance(record, ChunkIndex):
                r.chunks_in_summary = (r.chunks_in_summary or 0) + 1
                r.summary_partial = True
            elif isinstance(record, Footer):
                r.footer_present = True
                r.summary_present = record.summary_start != 0
        if not r.footer_present:
            r.summary_present = False

    @staticmethod
    def _index_bytes(ref) -> int:
        """Return the bytes of the MessageIndex records kept for a chunk so far."""
        return sum(9 + 2 + 4 + 16 * len(m.records) for m in ref.index or ())

    def _inline(self, m: Message) -> None:
        item = (m.channel_id, m.log_time, m.publish_time, m.data)
        last = self._chunks[-1] if self._chunks else None
        if last is not None and last.inline is not None:
            last.inline.append(item)
            last.start = min(last.start, m.log_time)
            last.end = max(last.end, m.log_time)
        else:
            self._chunks.append(_ChunkRef(0, 0, m.log_time, m.log_time, [item]))

    # ------------------------------------------------------------------ reading

    def _chunk_records(self, ref: _ChunkRef) -> bytes:
        """Return the chunk's records, decompressed and checked; _Damage if they are not."""
        raw = self._pread(ref.offset, ref.length)
        if len(raw) != ref.length:
            raise _Damage('chunk cut by the end of the file')
        op, length = _BQ.unpack_from(raw)
        if op != Opcode.CHUNK or 9 + length != ref.length:
            raise _Damage('no chunk record where the index says (opcode 0x%02x)' % op)
        chunk = Chunk.read(ReadDataStream(BytesIO(raw[9:])))
        try:
            buf = _decompress(chunk.data, chunk.compression, chunk.uncompressed_size)
        except _Damage:
            raise
        except Exception as err:  # noqa: B902 - any codec error
            raise _Damage('chunk does not decompress: %s' % err) from None
        if len(buf) != chunk.uncompressed_size:
            raise _Damage('chunk size %d, header says %d' % (len(buf), chunk.uncompressed_size))
        if self._validate and chunk.uncompressed_crc and zlib.crc32(buf) != \
                chunk.uncompressed_crc:
            raise _Damage('chunk CRC mismatch')
        return buf

    def _load(self, ref: _ChunkRef):
        """Return the chunk's messages as RecordedMessage tuples sorted by log time."""
        wanted = self._topics
        channels = self._channels
        out = []
        unresolved = []
        disorder = False
        if ref.inline is not None:
            disorder = True  # few and rare: just sort
            for channel_id, log_ns, pub_ns, data in ref.inline:
                ch = channels.get(channel_id) or self._resolve_channel(channel_id)
                if ch is None:
                    unresolved.append((channel_id, log_ns, pub_ns, data))
                elif wanted is None or ch.topic in wanted:
                    out.append(RecordedMessage(ch.topic, ch.type_name, data, log_ns, pub_ns,
                                               ch))
        else:
            buf = self._chunk_records(ref)
            n = len(buf)
            p = 0
            unpack_head = _BQ.unpack_from
            unpack_msg = _MSG_HEAD.unpack_from
            append = out.append
            new = tuple.__new__  # a NamedTuple without the Python-level __new__ frame
            cls = RecordedMessage
            last = -1
            # The records of a chunk, split here (a message is most of them); schemas
            # and channels are read by mcap's record classes.
            while p < n:
                if p + 9 > n:
                    raise _Damage('record header cut inside chunk')
                op, length = unpack_head(buf, p)
                q = p + 9
                e = q + length
                if e > n:
                    raise _Damage('record cut inside chunk')
                if op == 5:
                    if length < 22:
                        raise _Damage('short message record inside chunk')
                    channel_id, _seq, log_ns, pub_ns = unpack_msg(buf, q)
                    ch = channels.get(channel_id)
                    if ch is None:
                        ch = self._resolve_channel(channel_id)
                        if ch is None:
                            unresolved.append((channel_id, log_ns, pub_ns, buf[q + 22:e]))
                            p = e
                            continue
                    if wanted is None or ch.topic in wanted:
                        append(new(cls, (ch.topic, ch.type_name, buf[q + 22:e], log_ns,
                                         pub_ns, ch)))
                        if log_ns < last:
                            disorder = True
                        last = log_ns
                elif op == Opcode.SCHEMA or op == Opcode.CHANNEL:
                    self._chunk_meta(op, buf[q:e])
                p = e
        if unresolved:
            out.extend(self._late_channels(unresolved))
            disorder = True
        if disorder:
            out.sort(key=_log_time)  # stable: file order among equal times
        return out

    def _chunk_meta(self, op, body) -> None:
        stream = ReadDataStream(BytesIO(body))
        try:
            if op == Opcode.SCHEMA:
                self._add_schema(Schema.read(stream))
            else:
                self._add_channel(Channel.read(stream))
        except (EndOfFile, struct.error, UnicodeDecodeError) as err:
            raise _Damage('unreadable %s record inside chunk: %s'
                          % ('schema' if op == Opcode.SCHEMA else 'channel', err)) from None

    def _late_channels(self, unresolved):
        """Resolve messages whose channel was not seen yet (look through all chunks)."""
        if not self._meta_scan_done:
            self._meta_scan_done = True
            for ref in self._chunks:
                if ref.inline is not None:
                    continue
                try:
                    self._scan_chunk_meta(self._chunk_records(ref))
                except Exception:  # noqa: B902 - damaged chunks are reported when read
                    continue
            for channel_id in list(self._raw_channels):
                self._resolve_channel(channel_id)
        out = []
        missing = 0
        for channel_id, log_ns, pub_ns, data in unresolved:
            ch = self._channels.get(channel_id)
            if ch is None:
                missing += 1
            elif self._topics is None or ch.topic in self._topics:
                out.append(RecordedMessage(ch.topic, ch.type_name, data, log_ns, pub_ns, ch))
        if missing:
            self.report.messages_skipped += missing
            self._add_problem('%d messages on channels with no channel record skipped'
                              % missing)
        return out

    def _load_safe(self, ref: _ChunkRef):
        try:
            out = self._load(ref)
            self.report.chunks_read += ref.inline is None
            return out
        except (_Damage, EndOfFile, struct.error, ValueError, MemoryError, OSError) as err:
            self.report.chunks_skipped += 1
            self.report.damaged = True
            if self.report.damage_offset is None:
                self.report.damage_offset = ref.offset
                self.report.damage = str(err)
            self._add_problem('chunk at byte %d skipped: %s' % (ref.offset, err))
            return []

    def messages(self) -> Iterator[RecordedMessage]:
        """Yield every readable message in log-time order; fills :attr:`report`."""
        refs = sorted(self._chunks, key=lambda c: (c.start, c.offset))
        r = self.report
        r.messages_read = 0
        r.chunks_read = 0
        r.chunks_skipped = 0
        r.finished = False
        count = 0
        i, n = 0, len(refs)
        try:
            while i < n:
                j = i + 1
                cluster_end = refs[i].end
                while j < n and refs[j].start <= cluster_end:
                    cluster_end = max(cluster_end, refs[j].end)
                    j += 1
                if j == i + 1:
                    batch = self._load_safe(refs[i])
                    count += len(batch)
                    r.messages_read = count
                    yield from batch
                else:
                    lists = [self._load_safe(ref) for ref in refs[i:j]]
                    for msg in heapq.merge(*lists, key=_log_time):
                        count += 1
                        r.messages_read = count
                        yield msg
                i = j
        finally:
            r.messages_read = count
        r.finished = True

    def __iter__(self):
        return self.messages()

    def _index_arrays(self, ref):
        """Return (channel, log_time, offset) arrays from a chunk's message index, or None."""
        if isinstance(ref.index, tuple):
            at, length = ref.index
            raw = self._pread(at, length)
            if len(raw) != length:
                return None
            parts, p = [], 0
            try:
                while p < length:   # one MessageIndex record per channel of the chunk
                    op, n = _BQ.unpack_from(raw, p)
                    channel_id, pairs = _INDEX_HEAD.unpack_from(raw, p + 9)
                    if op != Opcode.MESSAGE_INDEX or pairs != n - 6 or pairs % 16:
                        return None
                    entries = np.frombuffer(raw, '<u8', pairs // 8, p + 15).reshape(-1, 2)
                    parts.append((channel_id, entries))
                    p += 9 + n
            except (struct.error, ValueError):
                return None
        else:
            parts = [(m.channel_id, np.array(m.records, dtype=np.uint64).reshape(-1, 2))
                     for m in ref.index]
        if not parts:
            return None
        channel = np.concatenate([np.full(len(e), c, np.uint16) for c, e in parts])
        pairs = np.concatenate([e for _c, e in parts])
        order = np.argsort(pairs[:, 1], kind='stable')   # file order in the chunk
        return channel[order], pairs[order, 0].astype(np.int64), pairs[order, 1].astype(
            np.int64)

    def _block(self, ref) -> Optional[MessageBlock]:
        """Return a chunk's messages as a MessageBlock through its index; None: no index."""
        if ref.inline is not None or not ref.index:
            return None
        arrays = self._index_arrays(ref)
        if arrays is None:
            return None
        channel, log_time, offset = arrays
        buf = self._chunk_records(ref)
        raw = np.frombuffer(buf, np.uint8)
        n = len(raw)
        if len(offset) and (offset[-1] + 9 + 22 > n or offset[0] < 0):
            return None
        # Every indexed offset must hold a message record of that channel and time,
        # inside the chunk: else the index is not trusted.
        op = raw[offset]
        head = raw[offset[:, None] + np.arange(1, 9 + 2 + 4 + 8)]
        length = head[:, :8].copy().view('<u8')[:, 0].astype(np.int64)
        if not (np.all(op == Opcode.MESSAGE) and np.all(length >= 22)
                and np.all(offset + 9 + length <= n)
                and np.array_equal(head[:, 8:10].copy().view('<u2')[:, 0], channel)
                and np.array_equal(head[:, 14:22].copy().view('<i8')[:, 0], log_time)):
            return None
        if channel.size and not self._meta_done_for(ref, buf, channel):
            return None
        return MessageBlock(raw, channel, log_time, offset + 9 + 22, length - 22)

    def _scan_chunk_meta(self, buf):
        """Take the schema and channel records among a chunk's decompressed records."""
        n, p = len(buf), 0
        while p + 9 <= n:
            op, length = _BQ.unpack_from(buf, p)
            e = p + 9 + length
            if e > n:
                break
            if op == Opcode.SCHEMA or op == Opcode.CHANNEL:
                self._chunk_meta(op, buf[p + 9:e])
            p = e

    def _meta_done_for(self, ref, buf, channel) -> bool:
        """Make sure the channels of ``channel`` are known (their records may be here)."""
        missing = [c for c in np.unique(channel).tolist() if self._resolve_channel(c) is None]
        if missing:
            self._scan_chunk_meta(buf)
            for c in missing:
                if self._resolve_channel(c) is None:
                    self._late_channels([])
                    break
        return all(self._resolve_channel(c) is not None for c in missing)

    def message_blocks(self) -> Iterator[MessageBlock]:
        """
        Yield every readable message as MessageBlocks, a chunk at a time; fills report.

        Through the chunks' message indexes, without an object per message (replay's
        bulk decoding); a chunk without a usable index, and top-level messages, are
        split as :meth:`messages` does. Not in log-time order across chunks.
        """
        r = self.report
        r.messages_read = r.chunks_read = r.chunks_skipped = 0
        r.finished = False
        wanted = self._topics
        for ref in sorted(self._chunks, key=lambda c: (c.start, c.offset)):
            try:
                block = self._block(ref)
            except (_Damage, EndOfFile, struct.error, ValueError, MemoryError, OSError):
                block = None   # _load_safe reports it
            if block is None:
                block = _as_block(self._load_safe(ref))
            else:
                r.chunks_read += 1
            if wanted is not None and len(block.channel):
                keep = np.isin(block.channel, [c for c, ch in self._channels.items()
                                               if ch.topic in wanted])
                block = MessageBlock(block.records, block.channel[keep], block.log_time[keep],
                                     block.start[keep], block.length[keep])
            r.messages_read += len(block.channel)
            yield block
        r.finished = True

    def read_all(self) -> List[RecordedMessage]:
        """Return every readable message (log-time order) as a list."""
        return list(self.messages())


def _as_block(messages) -> MessageBlock:
    """Return RecordedMessages as a MessageBlock over their joined bytes."""
    length = np.array([len(m.data) for m in messages], dtype=np.int64)
    start = np.cumsum(length) - length
    return MessageBlock(np.frombuffer(b''.join(m.data for m in messages), np.uint8),
                        np.array([m.channel.id for m in messages], dtype=np.uint16),
                        np.array([m.log_time_ns for m in messages], dtype=np.int64),
                        start, length)


def _log_time(msg) -> int:
    return msg.log_time_ns


def read_messages(path, remap=None, topics=None) -> Tuple[List[RecordedMessage], ReadReport]:
    """Read a whole file; return (messages in log-time order, report)."""
    with FlightReader(path, remap=remap, topics=topics) as reader:
        messages = reader.read_all()
        return messages, reader.report


class MessageDecoder:
    """
    Turn :class:`RecordedMessage` CDR bytes into message objects.

    Uses the installed rclpy class when the type is installed and its RIHS01 hash
    matches the recorded one (the channel's ``topic_type_hash``, else the hash of the
    recorded definition, else none); otherwise decodes with the
    definition embedded in the file (mcap_ros2's dynamic decoder, attribute access
    like the real message). Raises ValueError for a message it cannot decode.
    """

    def __init__(self, prefer_installed: bool = True):
        self._prefer_installed = prefer_installed
        self._by_channel: Dict[int, object] = {}

    def _decoder_for(self, channel: ChannelInfo):
        if channel.message_encoding != 'cdr':
            raise ValueError('%s: message encoding %r is not cdr'
                             % (channel.topic, channel.message_encoding))
        if self._prefer_installed:
            try:
                cls = schemas.message_class(channel.type_name)
                installed = schemas.type_hash(channel.type_name)
                recorded = channel.type_hash
                if recorded is None and channel.schema_encoding == 'ros2msg' \
                        and channel.schema_text:
                    recorded = schemas.definition_hash(channel.type_name, channel.schema_text)
                if recorded is None or installed is None or recorded == installed:
                    from rclpy.serialization import deserialize_message
                    return lambda data: deserialize_message(data, cls)
            except (schemas.DefinitionNotFoundError, ValueError):
                pass
        if channel.schema_encoding != 'ros2msg' or not channel.schema_text:
            raise ValueError('%s: type %s is not installed and the file has no ros2msg '
                             'definition' % (channel.topic, channel.type_name))
        from mcap.records import Schema
        from mcap_ros2.decoder import DecoderFactory
        schema = Schema(id=channel.schema_id, name=channel.type_name,
                        encoding='ros2msg', data=channel.schema_text.encode('utf-8'))
        try:
            decoder = DecoderFactory().decoder_for('cdr', schema)
        except Exception as err:  # noqa: B902 - a definition mcap_ros2 cannot parse
            raise ValueError('%s: cannot use the recorded definition of %s: %s'
                             % (channel.topic, channel.type_name, err)) from None
        if decoder is None:
            raise ValueError('%s: no decoder for %s' % (channel.topic, channel.type_name))
        return decoder

    def decode(self, message: RecordedMessage):
        """Return the decoded message object."""
        channel = message.channel
        decoder = self._by_channel.get(id(channel))
        if decoder is None:
            decoder = self._decoder_for(channel)
            self._by_channel[id(channel)] = decoder
        try:
            return decoder(message.data)
        except Exception as err:  # noqa: B902 - malformed CDR
            raise ValueError('%s: cannot decode a %s message at %d ns: %s'
                             % (message.topic, message.type_name, message.log_time_ns,
                                err)) from None


@dataclass
class TopicInfo:
    """One topic of a recording (after remapping)."""

    topic: str
    type_name: str
    count: int
    message_encoding: str
    schema_encoding: str
    offered_qos: list
    type_hash: Optional[str]


@dataclass
class BagInfo:
    """A ``ros2 bag info``-like summary of one file."""

    path: str
    size_bytes: int
    profile: Optional[str]
    library: Optional[str]
    message_count: int
    start_ns: Optional[int]
    end_ns: Optional[int]
    chunk_count: int
    topics: List[TopicInfo]
    report: ReadReport

    @property
    def duration_s(self) -> float:
        """Return end - start in seconds (0 without messages)."""
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9


def bag_info(path, remap=None) -> BagInfo:
    """
    Return topics, types, counts, time span of a recording.

    Reads every message (the counts are what a replay would get, also for damaged
    files); a 600 s flight takes about a second.
    """
    counts: Dict[int, int] = {}
    start = end = None
    total = 0
    with FlightReader(path, remap=remap) as reader:
        for msg in reader.messages():
            cid = msg.channel.id
            counts[cid] = counts.get(cid, 0) + 1
            t = msg.log_time_ns
            if start is None or t < start:
                start = t
            if end is None or t > end:
                end = t
            total += 1
        topics = []
        for cid, ch in sorted(reader.channels.items()):
            topics.append(TopicInfo(ch.topic, ch.type_name, counts.get(cid, 0),
                                    ch.message_encoding, ch.schema_encoding,
                                    ch.offered_qos, ch.type_hash))
        report = reader.report
        return BagInfo(str(reader.path), report.size_bytes, report.profile, report.library,
                       total, start, end, report.chunks_read, topics, report)


def format_bag_info(info: BagInfo) -> str:
    """Return the summary as text, laid out like ``ros2 bag info``."""
    lines = [
        'Files:             %s' % os.path.basename(info.path),
        'Bag size:          %s' % _human_size(info.size_bytes),
        'Storage id:        mcap (profile %s)' % (info.profile or '?'),
        'Duration:          %.9fs' % info.duration_s,
    ]
    if info.start_ns is not None:
        lines.append('Start:             %d.%09d' % divmod(info.start_ns, 10**9))
        lines.append('End:               %d.%09d' % divmod(info.end_ns, 10**9))
    lines.append('Messages:          %d' % info.message_count)
    lines.append('Chunks:            %d' % info.chunk_count)
    for i, t in enumerate(sorted(info.topics, key=lambda t: t.topic)):
        prefix = 'Topic information: ' if i == 0 else '                   '
        lines.append('%sTopic: %s | Type: %s | Count: %d | Serialization Format: %s'
                     % (prefix, t.topic, t.type_name, t.count, t.message_encoding))
    lines.append('Status:            %s' % info.report.message)
    return '\n'.join(lines)


def _human_size(n: int) -> str:
    value = float(n)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if value < 1024 or unit == 'GiB':
            return ('%d %s' % (value, unit)) if unit == 'B' else ('%.1f %s' % (value, unit))
        value /= 1024.0
    return '%d B' % n  # pragma: no cover


__all__ = ['BagInfo', 'ChannelInfo', 'FlightReader', 'MessageBlock', 'MessageDecoder',
           'ReadReport',
           'RecordedMessage', 'RecordingOpenError', 'TopicInfo', 'bag_info',
           'format_bag_info', 'parse_remap', 'read_messages']
