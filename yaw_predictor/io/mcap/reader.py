# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Read rosbag2-style MCAP files, ours or foreign, in log-time order, and survive damage.

:class:`FlightReader` walks the file's records itself (the MCAP framing: opcode,
length, body) instead of trusting the footer and summary, so the same code reads an
intact file, one cut short by a crash (no summary, no footer, half a chunk at the
end) and one with garbage in the middle:

- the scan stops at the first record that runs past the end of the file or makes no
  sense (unknown opcode, impossible length); every complete chunk before it is read;
- if the footer and summary are still there, chunks past a damaged stretch are
  found through the summary's chunk indexes;
- a chunk whose CRC, size or decompression fails is skipped and reported;
- :attr:`FlightReader.report` says what happened, e.g. ``file truncated at byte
  180224: read 9000 messages in 9 complete chunks; summary missing``.

Nothing here raises for a damaged file; opening a path that is not a readable file
raises :class:`RecordingOpenError` (an :class:`~yaw_predictor.errors.InputError`).

Messages come out as :class:`RecordedMessage` (topic after remapping, type name
``pkg/msg/Type``, CDR bytes, log and publish time in ns, the :class:`ChannelInfo`)
in log-time order (chunks whose time ranges overlap are merged). Decode them with
:class:`MessageDecoder` (the installed rclpy types when their hash matches, else the
definition embedded in the file via mcap_ros2). :func:`bag_info` and
:func:`format_bag_info` give a ``ros2 bag info``-like summary.
"""

from dataclasses import dataclass, field
import heapq
import os
from pathlib import Path
import struct
from typing import Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple
import zlib

from yaw_predictor.errors import InputError
from yaw_predictor.io.rosbag2 import qos as qos_mod
from yaw_predictor.io.rosbag2 import schemas

MAGIC = b'\x89MCAP0\r\n'

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F
FOOTER_RECORD_SIZE = 9 + 20

_BQ = struct.Struct('<BQ')
_MSG_HEAD = struct.Struct('<HIQQ')
_CHUNK_HEAD = struct.Struct('<QQQII')  # start, end, uncompressed size, crc, len(compression)
_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')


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
    __slots__ = ('offset', 'data_offset', 'data_length', 'start', 'end', 'compression',
                 'uncompressed_size', 'crc', 'inline')

    def __init__(self, offset, data_offset, data_length, start, end, compression,
                 uncompressed_size, crc, inline=None):
        self.offset = offset
        self.data_offset = data_offset
        self.data_length = data_length
        self.start = start
        self.end = end
        self.compression = compression
        self.uncompressed_size = uncompressed_size
        self.crc = crc
        self.inline = inline  # list of (channel_id, log, pub, data) for top-level messages


class _Damage(Exception):
    pass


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


def _read_string(buf, pos: int, end: int) -> Tuple[str, int]:
    if pos + 4 > end:
        raise _Damage('string length past record end')
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > end:
        raise _Damage('string past record end')
    return bytes(buf[pos:pos + n]).decode('utf-8', errors='replace'), pos + n


def _read_bytes(buf, pos: int, end: int, size_struct=_U32) -> Tuple[bytes, int]:
    if pos + size_struct.size > end:
        raise _Damage('bytes length past record end')
    (n,) = size_struct.unpack_from(buf, pos)
    pos += size_struct.size
    if pos + n > end:
        raise _Damage('bytes past record end')
    return bytes(buf[pos:pos + n]), pos + n


def _read_string_map(buf, pos: int, end: int) -> Tuple[Dict[str, str], int]:
    if pos + 4 > end:
        raise _Damage('map length past record end')
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    stop = pos + n
    if stop > end:
        raise _Damage('map past record end')
    out = {}
    while pos < stop:
        key, pos = _read_string(buf, pos, stop)
        value, pos = _read_string(buf, pos, stop)
        out[key] = value
    return out, stop


def _parse_schema(buf, pos, end):
    if pos + 2 > end:
        raise _Damage('short schema record')
    (schema_id,) = _U16.unpack_from(buf, pos)
    name, pos = _read_string(buf, pos + 2, end)
    encoding, pos = _read_string(buf, pos, end)
    data, pos = _read_bytes(buf, pos, end)
    return schema_id, name, encoding, data


def _parse_channel(buf, pos, end):
    if pos + 4 > end:
        raise _Damage('short channel record')
    channel_id, schema_id = struct.unpack_from('<HH', buf, pos)
    topic, pos = _read_string(buf, pos + 4, end)
    encoding, pos = _read_string(buf, pos, end)
    metadata, pos = _read_string_map(buf, pos, end)
    return channel_id, schema_id, topic, encoding, metadata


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
        self._schemas: Dict[int, Tuple[str, str, bytes]] = {}
        self._channels: Dict[int, ChannelInfo] = {}
        self._raw_channels: Dict[int, Tuple[int, str, str, Dict[str, str]]] = {}
        self._chunks: List[_ChunkRef] = []
        self._statistics = None
        self._summary_chunks = None
        self.metadata: Dict[str, Dict[str, str]] = {}
        try:
            self._scan()
        except Exception as err:  # noqa: B902 - never let a bad file escape as a crash
            self._mark_damage(self.report.damage_offset or 0, 'scan failed: %s' % err)

    # ------------------------------------------------------------------ scanning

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
        r.problems.append('byte %d: %s' % (offset, why))

    def _add_schema(self, schema_id, name, encoding, data):
        if schema_id != 0:
            self._schemas.setdefault(schema_id, (name, encoding, data))

    def _add_channel(self, channel_id, schema_id, topic, encoding, metadata):
        if channel_id in self._raw_channels:
            return
        self._raw_channels[channel_id] = (schema_id, topic, encoding, metadata)
        self._resolve_channel(channel_id)

    def _resolve_channel(self, channel_id) -> Optional[ChannelInfo]:
        info = self._channels.get(channel_id)
        if info is not None:
            return info
        raw = self._raw_channels.get(channel_id)
        if raw is None:
            return None
        schema_id, topic, encoding, metadata = raw
        schema = self._schemas.get(schema_id)
        if schema_id != 0 and schema is None:
            return None  # the schema may come later (a summary)
        if schema is None:
            type_name, schema_encoding, text = '', '', ''
        else:
            type_name = schema[0]
            schema_encoding = schema[1]
            text = schema[2].decode('utf-8', errors='replace')
        try:
            type_name = schemas.full_type_name(type_name)
        except ValueError:
            pass
        info = ChannelInfo(channel_id, self._remap.get(topic, topic), topic, type_name,
                           encoding, schema_encoding, text, metadata, schema_id)
        self._channels[channel_id] = info
        return info

    def _scan(self) -> None:
        r = self.report
        size = self._size
        head = self._pread(0, 8)
        if len(head) < 8:
            if head == MAGIC[:len(head)]:
                self._mark_damage(0, 'file shorter than the MCAP magic', truncated=True)
            else:
                self._mark_damage(0, 'not an MCAP file (bad magic)')
            return
        if head != MAGIC:
            self._mark_damage(0, 'not an MCAP file (bad magic)')
            return
        pos = 8
        seen_header = False
        while True:
            if pos + 9 > size:
                if pos == size:
                    self._mark_damage(pos, 'file ends without a footer', truncated=True)
                else:
                    self._mark_damage(pos, 'record header cut', truncated=True)
                break
            op, length = _BQ.unpack(self._pread(pos, 9))
            end = pos + 9 + length
            if op == 0 or (OP_DATA_END < op < 0x80):
                self._mark_damage(pos, 'unknown record opcode 0x%02x' % op)
                break
            if not seen_header and op != OP_HEADER:
                self._mark_damage(pos, 'first record is not a header')
                break
            if end > size:
                self._mark_damage(pos, 'record (opcode 0x%02x, %d bytes) cut' % (op, length),
                                  truncated=True)
                break
            try:
                if op == OP_CHUNK:
                    self._scan_chunk(pos, length)
                elif op == OP_MESSAGE:
                    self._scan_inline_message(pos, length)
                elif op in (OP_HEADER, OP_SCHEMA, OP_CHANNEL, OP_METADATA, OP_STATISTICS,
                            OP_CHUNK_INDEX, OP_FOOTER):
                    body = self._pread(pos + 9, length)
                    self._scan_small(op, body, pos)
                    if op == OP_HEADER:
                        seen_header = True
                    elif op == OP_FOOTER:
                        r.footer_present = True
                        tail = self._pread(end, 8)
                        if tail != MAGIC:
                            r.footer_present = False
                            self._mark_damage(end, 'footer not followed by the magic',
                                              truncated=len(tail) < 8)
                        break
                elif op == OP_DATA_END:
                    pass
                # message indexes, attachments and their indexes, summary offsets: skip
            except _Damage as err:
                self._mark_damage(pos, str(err))
                break
            pos = end
        if not r.footer_present:
            self._salvage_from_summary()
        if not r.footer_present:
            r.summary_present = False
        r.chunks_found = len(self._chunks)
        if self._summary_chunks is not None:
            r.chunks_in_summary = self._summary_chunks
        if self._statistics is not None:
            r.messages_in_summary = self._statistics

    def _scan_small(self, op, body, pos) -> None:
        n = len(body)
        r = self.report
        if op == OP_HEADER:
            profile, p = _read_string(body, 0, n)
            library, p = _read_string(body, p, n)
            r.profile, r.library = profile, library
            if profile != 'ros2':
                r.problems.append('profile is %r, not ros2' % profile)
        elif op == OP_SCHEMA:
            self._add_schema(*_parse_schema(body, 0, n))
        elif op == OP_CHANNEL:
            self._add_channel(*_parse_channel(body, 0, n))
        elif op == OP_METADATA:
            name, p = _read_string(body, 0, n)
            values, p = _read_string_map(body, p, n)
            self.metadata[name] = values
        elif op == OP_STATISTICS:
            if n < 8:
                raise _Damage('short statistics record')
            (self._statistics,) = _U64.unpack_from(body, 0)
            r.summary_partial = True
        elif op == OP_CHUNK_INDEX:
            self._summary_chunks = (self._summary_chunks or 0) + 1
            r.summary_partial = True
        elif op == OP_FOOTER:
            if n >= 8:
                (summary_start,) = _U64.unpack_from(body, 0)
                if summary_start:
                    r.summary_present = True

    def _scan_chunk(self, pos: int, length: int) -> None:
        end = pos + 9 + length
        head = self._pread(pos + 9, _CHUNK_HEAD.size)
        if len(head) < _CHUNK_HEAD.size:
            raise _Damage('short chunk record')
        start, stop, usize, crc, clen = _CHUNK_HEAD.unpack(head)
        p = pos + 9 + _CHUNK_HEAD.size
        if p + clen + 8 > end:
            raise _Damage('chunk header past record end')
        compression = self._pread(p, clen).decode('utf-8', errors='replace')
        (records_length,) = _U64.unpack(self._pread(p + clen, 8))
        data_offset = p + clen + 8
        if data_offset + records_length > end:
            raise _Damage('chunk records past record end')
        self._chunks.append(_ChunkRef(pos, data_offset, records_length, start, stop,
                                      compression, usize, crc))

    def _scan_inline_message(self, pos: int, length: int) -> None:
        if length < _MSG_HEAD.size:
            raise _Damage('short message record')
        body = self._pread(pos + 9, length)
        channel_id, _seq, log_ns, pub_ns = _MSG_HEAD.unpack_from(body, 0)
        item = (channel_id, log_ns, pub_ns, body[_MSG_HEAD.size:])
        last = self._chunks[-1] if self._chunks else None
        if last is not None and last.inline is not None:
            last.inline.append(item)
            last.start = min(last.start, log_ns)
            last.end = max(last.end, log_ns)
        else:
            self._chunks.append(_ChunkRef(pos, 0, 0, log_ns, log_ns, '', 0, 0, [item]))

    def _salvage_from_summary(self) -> None:
        """Use an intact footer + summary to find chunks past a damaged stretch."""
        size = self._size
        if size < 8 + FOOTER_RECORD_SIZE + 8:
            return
        tail = self._pread(size - FOOTER_RECORD_SIZE - 8, FOOTER_RECORD_SIZE + 8)
        if tail[-8:] != MAGIC or tail[0] != OP_FOOTER:
            return
        (summary_start,) = _U64.unpack_from(tail, 9)
        footer_pos = size - FOOTER_RECORD_SIZE - 8
        if not 8 < summary_start < footer_pos:
            return
        known = {c.offset for c in self._chunks}
        pos = summary_start
        try:
            while pos + 9 <= footer_pos:
                op, length = _BQ.unpack(self._pread(pos, 9))
                end = pos + 9 + length
                if end > footer_pos or op == 0 or (OP_DATA_END < op < 0x80):
                    return
                if op in (OP_SCHEMA, OP_CHANNEL):
                    self._scan_small(op, self._pread(pos + 9, length), pos)
                elif op == OP_STATISTICS:
                    self._scan_small(op, self._pread(pos + 9, length), pos)
                elif op == OP_CHUNK_INDEX:
                    self._summary_chunks = (self._summary_chunks or 0) + 1
                    body = self._pread(pos + 9, 32)
                    if len(body) == 32:
                        _s, _e, offset, chunk_length = struct.unpack('<QQQQ', body)
                        if offset not in known and offset + chunk_length <= footer_pos:
                            head = self._pread(offset, 9)
                            if len(head) == 9:
                                cop, clen = _BQ.unpack(head)
                                if cop == OP_CHUNK and 9 + clen == chunk_length:
                                    try:
                                        self._scan_chunk(offset, clen)
                                        known.add(offset)
                                    except _Damage:
                                        pass
                pos = end
        except (_Damage, struct.error):
            return
        self.report.footer_present = True
        self.report.summary_present = True
        self._chunks.sort(key=lambda c: c.offset)

    # ------------------------------------------------------------------ reading

    @property
    def channels(self) -> Dict[int, ChannelInfo]:
        """Return the channels known so far (all of them once iteration finished)."""
        return dict(self._channels)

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
                    continue
                if wanted is None or ch.topic in wanted:
                    out.append(RecordedMessage(ch.topic, ch.type_name, data, log_ns, pub_ns,
                                               ch))
        else:
            raw = self._pread(ref.data_offset, ref.data_length)
            if len(raw) != ref.data_length:
                raise _Damage('chunk data cut')
            try:
                buf = _decompress(raw, ref.compression, ref.uncompressed_size)
            except _Damage:
                raise
            except Exception as err:  # noqa: B902 - any codec error
                raise _Damage('chunk does not decompress: %s' % err) from None
            if len(buf) != ref.uncompressed_size:
                raise _Damage('chunk size %d, header says %d'
                              % (len(buf), ref.uncompressed_size))
            if self._validate and ref.crc and zlib.crc32(buf) != ref.crc:
                raise _Damage('chunk CRC mismatch')
            n = len(buf)
            p = 0
            unpack_head = _BQ.unpack_from
            unpack_msg = _MSG_HEAD.unpack_from
            append = out.append
            new = tuple.__new__  # a NamedTuple without the Python-level __new__ frame
            cls = RecordedMessage
            last = -1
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
                elif op == OP_SCHEMA:
                    self._add_schema(*_parse_schema(buf, q, e))
                elif op == OP_CHANNEL:
                    self._add_channel(*_parse_channel(buf, q, e))
                p = e
        if unresolved:
            out.extend(self._late_channels(unresolved))
            disorder = True
        if disorder:
            out.sort(key=_log_time)  # stable: file order among equal times
        return out

    def _late_channels(self, unresolved):
        """Resolve messages whose channel was not seen yet (look through all chunks)."""
        if not getattr(self, '_full_meta_scan_done', False):
            self._full_meta_scan_done = True
            for ref in self._chunks:
                if ref.inline is not None:
                    continue
                try:
                    raw = self._pread(ref.data_offset, ref.data_length)
                    buf = _decompress(raw, ref.compression, ref.uncompressed_size)
                    n, p = len(buf), 0
                    while p + 9 <= n:
                        op, length = _BQ.unpack_from(buf, p)
                        e = p + 9 + length
                        if e > n:
                            break
                        if op == OP_SCHEMA:
                            self._add_schema(*_parse_schema(buf, p + 9, e))
                        elif op == OP_CHANNEL:
                            self._add_channel(*_parse_channel(buf, p + 9, e))
                        p = e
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
                continue
            if self._topics is None or ch.topic in self._topics:
                out.append(RecordedMessage(ch.topic, ch.type_name, data, log_ns, pub_ns, ch))
        if missing:
            self.report.messages_skipped += missing
            self._add_problem('%d messages on channels with no channel record skipped'
                              % missing)
        return out

    def _add_problem(self, text: str) -> None:
        if len(self.report.problems) < 50:
            self.report.problems.append(text)

    def _load_safe(self, ref: _ChunkRef):
        try:
            out = self._load(ref)
            self.report.chunks_read += ref.inline is None
            return out
        except (_Damage, struct.error, ValueError, MemoryError, OSError) as err:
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

    def read_all(self) -> List[RecordedMessage]:
        """Return every readable message (log-time order) as a list."""
        return list(self.messages())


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
    matches the recorded one (or none was recorded); otherwise decodes with the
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


__all__ = ['BagInfo', 'ChannelInfo', 'FlightReader', 'MessageDecoder', 'ReadReport',
           'RecordedMessage', 'RecordingOpenError', 'TopicInfo', 'bag_info',
           'format_bag_info', 'parse_remap', 'read_messages']
