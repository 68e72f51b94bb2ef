# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Record serialized ROS 2 messages to a rosbag2-style MCAP file with mcap's Writer.

:class:`McapRecorder` takes ``write(topic, type_name, cdr_bytes, log_time_ns,
publish_time_ns)`` and writes at once, in the caller's thread: it serves the writer
process (``writer_process``, the node's recorder, which keeps the file writing out of
the node's interpreter) and the offline tools, which do nothing but write. What it
writes is what ``ros2 bag record`` (Jazzy, MCAP storage) writes: profile ``ros2``,
schemas ``pkg/msg/Type`` with the full ``ros2msg`` text (:mod:`..rosbag2.schemas`),
channels ``cdr`` with the ``offered_qos_profiles`` YAML and ``topic_type_hash``
metadata (:mod:`..rosbag2.qos`), a ``rosbag2`` metadata record
(``serialized_metadata``, version 9), chunks of ``chunk_size`` (1 MiB, far above any
message here) with message indexes, and on close the summary: statistics, schemas,
channels, chunk and metadata indexes (``mcap.writer.Writer`` with every index).

Loss bound. Every message is in a chunk written to the file and ``fsync``-ed at most
``flush_period`` seconds (default 0.5 s) after it was written: the first message of
a chunk arms a deadline, at which the chunk is closed (the Writer's ``flush``) and
the file synced, by the next :meth:`McapRecorder.write` or :meth:`McapRecorder.poll`
(a caller that may go quiet calls poll, as the writer process does). A SIGKILL or a
power cut therefore loses at most the messages of the last ``flush_period`` plus
0.5 s: everything before that stays readable, a file without its summary is read up
to the last complete chunk by :mod:`.reader`. test/integration/test_recording.py
checks it with a SIGKILL of a 1 kHz recording.

Failures never reach the caller: a path that cannot be created, a full disk or any
other I/O error puts the recorder in the ``error`` state (:attr:`McapRecorder.error`
holds the message; :meth:`McapRecorder.status` the counters); later messages are
counted as dropped.

An existing file is never overwritten: ``flight.mcap`` taken gives ``flight_1.mcap``
(then ``_2`` ...), created with ``O_EXCL``; :attr:`McapRecorder.path` says which.
Optional splitting (``split_bytes``, ``split_duration_s``) starts a new numbered file
``<stem>_part2.mcap``, ``_part3`` ... each complete in itself.
"""

import atexit
from dataclasses import dataclass, field
import os
from pathlib import Path
import time
from typing import Dict, List, Optional, Tuple
import weakref

from mcap.writer import CompressionType, IndexType, Writer
import yaml

from yaw_predictor.io.rosbag2 import qos as qos_mod
from yaw_predictor.io.rosbag2 import schemas

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
ROS_DISTRO = 'jazzy'
_MAX_U64 = 2**64 - 1
_MAX_I64 = 2**63 - 1


def _library_string() -> str:
    try:
        from mcap.writer import __version__ as version
    except ImportError:  # pragma: no cover - older mcap
        version = '?'
    return 'yaw_predictor recorder; mcap-python/%s' % version


def unique_path(path, suffix_format: str = '{stem}_{n}{suffix}') -> Path:
    """Return ``path`` if it does not exist, else the first free ``<stem>_<n><suffix>``."""
    path = Path(path)
    if not os.path.lexists(path):
        return path
    n = 1
    while True:
        candidate = path.with_name(
            suffix_format.format(stem=path.stem, n=n, suffix=path.suffix))
        if not os.path.lexists(candidate):
            return candidate
        n += 1


def _open_exclusive(path: Path, suffix_format: str):
    """Create a new file next to ``path`` without ever replacing one; return (path, file)."""
    for _ in range(10000):
        candidate = unique_path(path, suffix_format)
        try:
            return candidate, open(candidate, 'xb')
        except FileExistsError:
            continue  # someone took the name between the check and the open
    raise FileExistsError('no free file name next to %s' % path)


@dataclass
class RecorderStatus:
    """
    A snapshot of a recorder's state and counters (all counts are messages).

    ``written``: handed to the MCAP writer (after an I/O error, the ones of the
    chunk being written may be lost too); ``dropped``: refused (buffer full, closed,
    error); ``rejected``: malformed (not bytes, bad time, bad type name); ``queued``:
    on their way to the writer (ProcessRecorder).
    """

    path: Optional[str]
    paths: List[str]
    state: str  # 'recording', 'error' or 'closed'
    error: Optional[str]
    written: int
    dropped: int
    rejected: int
    queued: int
    flushes: int
    bytes_written: int
    last_flush_age_s: Optional[float]
    warnings: List[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """Return True unless the recorder hit an I/O error."""
        return self.error is None


@dataclass
class _Topic:
    type_name: str
    qos: object
    definition: Optional[str]


def _close_at_exit(ref):
    recorder = ref()
    if recorder is not None:
        recorder.close()


_COMPRESSIONS = {'none': CompressionType.NONE, '': CompressionType.NONE,
                 'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4}


class ClosingContext:
    """`with recorder:` closes it on the way out (exceptions pass through)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class McapRecorder(ClosingContext):
    """
    Write messages to a rosbag2-style MCAP file, at once, in the caller's thread.

    ``path``: the wanted file (never overwritten; see :attr:`path` for the one used).
    ``flush_period``: seconds between forced chunk boundaries + fsync (the loss bound).
    ``chunk_size``: bytes of a chunk before it is closed by size.
    ``compression``: 'none' (rosbag2's default), 'zstd' or 'lz4'.
    ``split_bytes`` / ``split_duration_s``: start a new file past this size / span of
    log time (None: never).
    ``fsync``: sync the file at each flush (power-loss safety), default True.
    ``default_qos``: offered QoS written for topics not given one in
    :meth:`register_topic` (an :class:`~.qos.OfferedQos` or an rclpy QoSProfile).
    ``file``: ``(path, binary file)`` already created for the first file, instead of
    creating one next to ``path`` (the writer process gets the one its parent made).

    Not thread-safe: one thread writes (the node records through ProcessRecorder).
    """

    def __init__(self, path, *, flush_period: float = 0.5, chunk_size: int = 1 << 20,
                 compression: str = 'none', split_bytes: Optional[int] = None,
                 split_duration_s: Optional[float] = None, fsync: bool = True,
                 default_qos=qos_mod.DEFAULT_QOS, ros_distro: str = ROS_DISTRO,
                 file: Optional[Tuple[Path, object]] = None):
        if not flush_period > 0:
            raise ValueError('flush_period must be > 0 s, got %r' % (flush_period,))
        if int(chunk_size) < 1024:
            raise ValueError('chunk_size must be >= 1024 bytes, got %r' % (chunk_size,))
        if compression not in _COMPRESSIONS:
            raise ValueError('compression must be none, zstd or lz4, got %r' % (compression,))
        if split_bytes is not None and int(split_bytes) < 4096:
            raise ValueError('split_bytes must be >= 4096, got %r' % (split_bytes,))
        if split_duration_s is not None and not split_duration_s > 0:
            raise ValueError('split_duration_s must be > 0, got %r' % (split_duration_s,))
        self._requested = Path(path)
        self.flush_period = float(flush_period)
        self._chunk_size = int(chunk_size)
        self._compression = _COMPRESSIONS[compression]
        self._split_bytes = None if split_bytes is None else int(split_bytes)
        self._split_ns = None if split_duration_s is None else int(split_duration_s * 1e9)
        self._fsync = bool(fsync)
        self._default_qos = default_qos
        self._ros_distro = ros_distro

        self._deadline: Optional[float] = None   # when the oldest unsynced message is due
        self._dropped = 0
        self._rejected = 0
        self._written = 0
        self._flushes = 0
        self._bytes_done = 0  # bytes of the files already finished
        self._last_flush: Optional[float] = None
        self._warnings: List[str] = []
        self._error: Optional[str] = None
        self._closed = False

        self._topics: Dict[str, _Topic] = {}
        self._paths: List[Path] = []
        self._file = None
        self._writer: Optional[Writer] = None
        self._schema_ids: Dict[str, int] = {}
        self._channel_ids: Dict[Tuple[str, str], int] = {}
        # Per file, for rosbag2's metadata record: messages per channel, log time span.
        self._counts: Dict[int, int] = {}
        self._span: Optional[List[int]] = None
        self._file_start_ns: Optional[int] = None   # tracked only to split by duration
        self._part = 1

        try:
            self._open_file(self._requested, '{stem}_{n}{suffix}', file)
        except Exception as err:  # noqa: B902 - any failure becomes the error state
            self._fail('cannot create recording %s: %s' % (self._requested, err))
        atexit.register(_close_at_exit, weakref.ref(self))

    # ---------------------------------------------------------------- caller side

    @property
    def path(self) -> Optional[Path]:
        """Return the file being written (the first one when split), None if none opened."""
        return self._paths[0] if self._paths else None

    @property
    def paths(self) -> List[Path]:
        """Return every file written so far, in order."""
        return list(self._paths)

    @property
    def error(self) -> Optional[str]:
        """Return the I/O error message that stopped recording, or None."""
        return self._error

    @property
    def ok(self) -> bool:
        """Return True while no error has happened."""
        return self._error is None

    def register_topic(self, topic: str, type_name: str, qos=None,
                       definition: Optional[str] = None) -> None:
        """
        Declare a topic's type, offered QoS and (optionally) its ros2msg definition.

        Optional: the first :meth:`write` of a topic registers it with the default QoS
        and the installed definition. Call this before the first write to set them.
        """
        schemas.split_type_name(type_name)  # a bad name is the caller's bug: raise
        self._topics[topic] = _Topic(schemas.full_type_name(type_name), qos, definition)

    def write(self, topic: str, type_name: str, data, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> bool:
        """
        Write one serialized message; return False if it was dropped.

        Never raises for I/O problems: a closed recorder or an earlier error count the
        message as dropped; a malformed one (not bytes, a time not an integer in
        [0, 2**64), a bad type name) is taken and counted as rejected.
        """
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        if self._writer is not None and not self._valid(topic, data, log_time_ns,
                                                        publish_time_ns):
            return True
        return self.write_trusted((topic, type_name), data, log_time_ns, publish_time_ns)

    def write_trusted(self, key: Tuple[str, str], data, log_time_ns: int,
                      publish_time_ns: int) -> bool:
        """
        Write one message without write()'s checks; False if it was dropped.

        For a caller that guarantees them: ``key`` is (topic, type_name), ``data``
        bytes-like, both times integers in [0, 2**64) -- the writer process, whose
        parent packed the times as u64.
        """
        if self._writer is None:
            self._dropped += 1
            return False
        try:
            self._append(key, data, log_time_ns, publish_time_ns)
            if self._deadline is None:
                self._deadline = time.monotonic() + self.flush_period
            elif self._written & 63 == 0 and time.monotonic() >= self._deadline:
                self._sync_due()
        except Exception as err:  # noqa: B902 - any I/O failure: error state, not a crash
            self._dropped += 1
            self._io_failed(err)
            return False
        return True

    def flush(self, timeout: Optional[float] = None) -> bool:
        """Write everything so far to disk (chunk closed, fsync); False if not recording."""
        if self._writer is None:
            return False
        try:
            self._deadline = None
            self._sync()
            self._maybe_split_by_size()
        except Exception as err:  # noqa: B902 - as in write_trusted
            self._io_failed(err)
        return self.ok

    def poll(self) -> Optional[float]:
        """
        Sync the chunk in progress if its flush_period is up.

        Return the seconds until the next sync is due, or None if nothing waits. A
        caller that may stop writing for a while calls this at least that often: the
        loss bound holds only then.
        """
        if self._deadline is None:
            return None
        left = self._deadline - time.monotonic()
        if left > 0:
            return left
        try:
            self._sync_due()
        except Exception as err:  # noqa: B902 - as in write_trusted
            self._io_failed(err)
        return None

    def close(self, timeout: Optional[float] = None) -> RecorderStatus:
        """Finish the file (summary, indexes); safe to repeat."""
        if not self._closed:
            self._closed = True
            try:
                self._finish_file()
            except Exception as err:  # noqa: B902 - as in write_trusted
                self._io_failed(err)
            self._deadline = None
        return self.status()

    def status(self) -> RecorderStatus:
        """Return a snapshot of the state and counters."""
        if self._error is not None:
            state = 'error'
        elif self._closed:
            state = 'closed'
        else:
            state = 'recording'
        current = 0
        f = self._file
        if f is not None:
            try:
                current = f.tell()
            except (OSError, ValueError):
                current = 0
        last = self._last_flush
        return RecorderStatus(
            path=str(self.path) if self.path else None,
            paths=[str(p) for p in self._paths],
            state=state, error=self._error, written=self._written, dropped=self._dropped,
            rejected=self._rejected, queued=0, flushes=self._flushes,
            bytes_written=self._bytes_done + current,
            last_flush_age_s=None if last is None else time.monotonic() - last,
            warnings=list(self._warnings))

    # ---------------------------------------------------------------- the file

    def _fail(self, message: str) -> None:
        if self._error is None:
            self._error = message
        writer, f = self._writer, self._file
        self._writer = None
        self._file = None
        if writer is not None:
            try:
                writer.finish()
            except Exception:  # noqa: B902 - the disk is already failing
                pass
        if f is not None:
            try:
                f.close()
            except Exception:  # noqa: B902
                pass

    def _io_failed(self, err) -> None:
        self._fail('recording to %s failed: %s: %s' % (
            self._paths[-1] if self._paths else self._requested, type(err).__name__, err))
        self._deadline = None

    def _warn(self, message: str) -> None:
        if len(self._warnings) < 20 and message not in self._warnings:
            self._warnings.append(message)

    def _open_file(self, path: Path, suffix_format: str, opened=None) -> None:
        path, f = _open_exclusive(path, suffix_format) if opened is None else opened
        path = Path(path)
        self._paths.append(path)
        self._file = f
        writer = Writer(f, chunk_size=self._chunk_size, compression=self._compression,
                        index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
                        use_chunking=True, use_statistics=True, use_summary_offsets=True,
                        enable_crcs=True, enable_data_crcs=False)
        writer.start(profile=PROFILE, library=_library_string())
        self._writer = writer
        self._schema_ids = {}
        self._channel_ids = {}
        self._counts = {}
        self._span = None
        self._file_start_ns = None
        # rosbag2 writes this record when it opens a file (and again on close).
        writer.add_metadata('rosbag2', {'serialized_metadata': self._bag_metadata(path)})
        f.flush()

    def _new_channel(self, key) -> int:
        topic, type_name = key
        full = schemas.full_type_name(type_name)
        info = self._topics.get(topic)
        if info is None or info.type_name != full:
            info = _Topic(full, None, None)
            self._topics.setdefault(topic, info)
        schema_id = self._schema_ids.get(full)
        if schema_id is None:
            definition = info.definition
            encoding = SCHEMA_ENCODING
            if definition is None:
                try:
                    definition = schemas.message_definition(full)
                except schemas.DefinitionNotFoundError as err:
                    self._warn('%s: recorded without a definition (%s)' % (full, err))
                    definition, encoding = '', ''
            schema_id = self._writer.register_schema(
                name=full, encoding=encoding, data=definition.encode('utf-8'))
            self._schema_ids[full] = schema_id
        offered = info.qos if info.qos is not None else self._default_qos
        metadata = {'offered_qos_profiles': qos_mod.offered_qos_yaml(offered)}
        type_hash = schemas.type_hash(full)
        if type_hash:
            metadata['topic_type_hash'] = type_hash
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id,
            metadata=metadata)
        self._channel_ids[key] = channel_id
        return channel_id

    def _bag_metadata(self, path: Path, final: bool = False) -> str:
        """Return rosbag2's ``serialized_metadata`` YAML (BagMetadata, version 9)."""
        span = self._span if final else None
        count = sum(self._counts.values()) if final else 0
        start = _MAX_I64 if span is None else span[0]
        duration = 0 if span is None else span[1] - span[0]
        topics = []
        if final:
            for (topic, type_name), channel_id in self._channel_ids.items():
                info = self._topics.get(topic)
                offered = info.qos if (info is not None and info.qos is not None) \
                    else self._default_qos
                topics.append({
                    'topic_metadata': {
                        'name': topic,
                        'type': schemas.full_type_name(type_name),
                        'serialization_format': MESSAGE_ENCODING,
                        'offered_qos_profiles': yaml.safe_load(
                            qos_mod.offered_qos_yaml(offered)),
                        'type_description_hash': schemas.type_hash(type_name) or '',
                    },
                    'message_count': self._counts.get(channel_id, 0),
                })
        meta = {
            'version': 9,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': topics,
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [path.name],
            'files': [{'path': path.name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': count}],
            'custom_data': None,
            'ros_distro': self._ros_distro,
        }
        return yaml.safe_dump(meta, sort_keys=False, default_flow_style=False, width=1 << 20)

    def _sync(self) -> None:
        self._writer.flush()  # closes the chunk in progress and flushes the stream
        if self._fsync:
            os.fsync(self._file.fileno())
        self._flushes += 1
        self._last_flush = time.monotonic()

    def _sync_due(self) -> None:
        self._deadline = None
        if self._writer is not None:
            self._sync()
            self._maybe_split_by_size()

    def _finish_file(self) -> None:
        writer, f = self._writer, self._file
        if writer is None:
            return
        writer.flush()
        writer.add_metadata('rosbag2', {
            'serialized_metadata': self._bag_metadata(self._paths[-1], final=True)})
        writer.finish()
        f.flush()
        if self._fsync:
            os.fsync(f.fileno())
        self._bytes_done += f.tell()
        f.close()
        self._writer = None
        self._file = None

    def _maybe_split_by_size(self) -> None:
        if self._split_bytes is not None and self._writer is not None \
                and self._file.tell() >= self._split_bytes:
            self._split()

    def _split(self) -> None:
        self._finish_file()
        self._part += 1
        first = self._paths[0]
        wanted = first.with_name('%s_part%d%s' % (first.stem, self._part, first.suffix))
        self._open_file(wanted, '{stem}_{n}{suffix}')

    def _valid(self, topic, data, log_ns, pub_ns) -> bool:
        """Return True for a writable message; else count it as rejected and warn."""
        if (type(log_ns) is int and type(pub_ns) is int
                and 0 <= log_ns <= _MAX_U64 and 0 <= pub_ns <= _MAX_U64
                and isinstance(data, (bytes, bytearray, memoryview))
                and isinstance(topic, str)):
            return True
        self._rejected += 1
        self._warn('message on %r rejected: needs bytes and integer ns times >= 0'
                   % (topic,))
        return False

    def _append(self, key, data, log_ns, pub_ns) -> None:
        channel_id = self._channel_ids.get(key)
        if channel_id is None:
            try:
                channel_id = self._new_channel(key)
            except ValueError as err:  # a malformed type name
                self._rejected += 1
                self._warn('message on %r rejected: %s' % (key[0], err))
                return
        if self._split_ns is not None:
            if self._file_start_ns is not None \
                    and log_ns - self._file_start_ns >= self._split_ns:
                self._split()
                channel_id = self._channel_ids.get(key) or self._new_channel(key)
            if self._file_start_ns is None or log_ns < self._file_start_ns:
                self._file_start_ns = log_ns
        self._writer.add_message(channel_id, log_ns, data, pub_ns)
        counts = self._counts
        counts[channel_id] = counts.get(channel_id, 0) + 1
        span = self._span
        if span is None:
            self._span = [log_ns, log_ns]
        elif log_ns < span[0]:
            span[0] = log_ns
        elif log_ns > span[1]:
            span[1] = log_ns
        self._written += 1
        if self._written & 1023 == 0 and self._split_bytes is not None:
            self._maybe_split_by_size()
