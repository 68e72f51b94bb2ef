# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Recorded flights in every form rosbag2 writes them, found and read the same way.

What a command that reads a flight is given (:func:`locate` says which, or refuses it
with one line naming the problem):

- a bare ``.mcap`` file, ours or any rosbag2 MCAP: the project's own reader
  (mcap/reader.py, the chunks as arrays), which also reads a damaged file up to the
  damage. The node's split recordings (``rec.mcap``, ``rec_part2.mcap``, ...) are one
  flight: giving the first part reads them all, in order.
- a bare ``.db3`` file (sqlite3 storage: Humble's default);
- a rosbag2 bag directory: ``metadata.yaml`` (versions 1 to 9) beside one or more
  storage files (split by size or duration, read in the order metadata.yaml lists
  them), MCAP or sqlite3 storage, zstd file or message compression;
- a directory without metadata.yaml holding .mcap files (the node's parts, a bag whose
  metadata.yaml was lost) or .db3 files, read in natural name order.

Which reader: MCAP storage, bare or in a bag directory (compressed by file: decompressed
to a temporary file first; by message: each decompressed), goes through the project's
reader; sqlite3 storage through rosbags (``rosbags.rosbag2.Reader``). Both hand over
the input messages grouped by topic and size, so that flight_io decodes them with the
same code: the same flight gives the same series, bit for bit, from any of them
(test_recordings.py also reads each MCAP bag through rosbags). The MCAP reader is kept
because it is several times faster with the same result (benchmarks/RESULTS.md);
``scan(..., reader='rosbags')`` takes the rosbags path anyway.

Message definitions: the input types are decoded by the layouts of io/messages.py,
which are the installed (Jazzy) ones, where the bag's type is the installed one by its
RIHS01 hash: in an MCAP file, the channel's ``topic_type_hash`` or the hash of its
schema; through rosbags, the type in a typestore for the bag's ROS distribution
(metadata.yaml's ``ros_distro``, the sqlite3 schema's; Jazzy where the bag does not
say) with the bag's own definitions registered over it. A topic whose type differs is
decoded message by message by rosbags with the bag's definition. The six input types
are the same from Foxy to Kilted, so a Humble or Iron bag decodes through the layouts.

A bag that cannot be opened is bad input (:class:`RecordingOpenError`, one line); one
that fails part way is read up to the failure and the read report says so (the MCAP
reader reads a cut file up to its last complete chunk; an MCAP bag that rosbags refuses
for it, when rosbags is asked to read one, is read by the MCAP reader).
"""

from contextlib import contextmanager, ExitStack
from dataclasses import dataclass, field
from functools import lru_cache
import heapq
from pathlib import Path, PurePath
import re
from typing import Dict, List, Optional

import numpy as np

from yaw_predictor.io.mcap.reader import parse_remap, RecordingOpenError
from yaw_predictor.io.messages import ns_to_s, TOPIC_NAMES, TOPICS, TYPES

SQLITE_MAGIC = b'SQLite format 3\x00'
ZSTD_MAGIC = b'\x28\xb5\x2f\xfd'
STORAGES = ('mcap', 'sqlite3')
# rosbags' typestores by the name rosbag2 writes as ros_distro.
DISTROS = ('foxy', 'galactic', 'humble', 'iron', 'jazzy', 'kilted')
DEFAULT_DISTRO = 'jazzy'
_PROGRESS_EVERY = 1 << 16


@dataclass
class Recording:
    """Where a flight is and how it is stored; what :func:`locate` found."""

    path: Path
    reader: str                 # 'mcap' (the project's reader) or 'rosbags'
    files: List[Path]           # storage files, in the order they are read
    storage: str                # 'mcap' or 'sqlite3'
    compression_mode: str = ''  # '', 'file' or 'message'
    compression_format: str = ''
    metadata: Optional[dict] = None   # metadata.yaml's rosbag2_bagfile_information

    @property
    def version(self) -> Optional[int]:
        """Return the version metadata.yaml gives (None without one)."""
        return None if self.metadata is None else self.metadata.get('version')

    @property
    def compression(self) -> str:
        """Return the compression as text: 'none', 'zstd (file)', 'zstd (message)'."""
        if not self.compression_mode:
            return 'none'
        return f'{self.compression_format} ({self.compression_mode})'

    @property
    def size_bytes(self) -> int:
        """Return the bytes of the storage files."""
        return sum(f.stat().st_size for f in self.files)


def _natural(path):
    """Return a sort key putting bag_2 before bag_10."""
    return [int(p) if p.isdigit() else p for p in re.split(r'(\d+)', path.name)]


def _head(path, n=16):
    try:
        with open(path, 'rb') as f:
            return f.read(n)
    except OSError as err:
        raise RecordingOpenError(f'cannot open recording {path}: '
                                 f'{err.strerror or err}') from None


def node_parts(path) -> List[Path]:
    """Return path and the parts the node's recorder split it into (stem_part2 ...)."""
    path = Path(path)
    parts = [path]
    n = 2
    while True:
        part = path.with_name(f'{path.stem}_part{n}{path.suffix}')
        if not part.is_file():
            return parts
        parts.append(part)
        n += 1


def locate(path) -> Recording:
    """
    Return the Recording at path, or raise RecordingOpenError naming what is wrong.

    Looks at the layout only (files, metadata.yaml, the first bytes of a bare file):
    the contents are read, and their damage reported, by :func:`scan`.
    """
    p = Path(path)
    if not p.exists():
        raise RecordingOpenError(f'{p}: no such file or directory')
    if p.is_dir():
        meta = p / 'metadata.yaml'
        if meta.exists():
            return _bag_directory(p, meta)
        return _storage_directory(p)
    if not p.is_file():
        raise RecordingOpenError(f'{p}: not a file')
    head = _head(p)
    if head.startswith(SQLITE_MAGIC):
        if p.suffix != '.db3':
            raise RecordingOpenError(f'{p}: an SQLite database: sqlite3 storage is read '
                                     'from a .db3 file or from its bag directory')
        return Recording(p, 'rosbags', [p], 'sqlite3')
    if p.suffix == '.db3':
        raise RecordingOpenError(f'{p}: not an SQLite database, which a .db3 file '
                                 '(rosbag2 sqlite3 storage) is: damaged, or not a bag')
    if p.suffix == '.zstd' or head.startswith(ZSTD_MAGIC):
        raise RecordingOpenError(f'{p}: a zstd-compressed storage file: give its bag '
                                 'directory, whose metadata.yaml says how it is compressed')
    return Recording(p, 'mcap', node_parts(p), 'mcap')


def _bag_directory(p, meta) -> Recording:
    import yaml

    try:
        doc = yaml.safe_load(meta.read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        what = ' '.join(str(err).split())
        raise RecordingOpenError(f'{meta}: not a readable metadata file ({what})') from None
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise RecordingOpenError(f'{meta}: no rosbag2_bagfile_information: not a rosbag2 '
                                 'metadata file')
    version = info.get('version')
    if type(version) is not int or not 1 <= version <= 9:
        raise RecordingOpenError(f'{meta}: version {version!r} is not supported (1 to 9)')
    storage = info.get('storage_identifier')
    if storage not in STORAGES:
        raise RecordingOpenError(f'{p}: storage {storage!r} is not supported (mcap or '
                                 'sqlite3)')
    mode = str(info.get('compression_mode') or '').lower()
    mode = '' if mode == 'none' else mode
    fmt = str(info.get('compression_format') or '')
    if mode not in ('', 'file', 'message'):
        raise RecordingOpenError(f'{p}: compression mode {mode!r} is not supported (file '
                                 'or message)')
    if mode and fmt != 'zstd':
        raise RecordingOpenError(f'{p}: compression format {fmt!r} is not supported (zstd)')
    rel = info.get('relative_file_paths')
    if not isinstance(rel, list) or not rel or not all(isinstance(x, str) for x in rel):
        raise RecordingOpenError(f'{meta}: relative_file_paths lists no storage file')
    # Before version 4 the paths included the bag's own directory: the name is what
    # counts (as rosbag2 and rosbags read them).
    files = [p / PurePath(x).name for x in rel]
    missing = [f.name for f in files if not f.is_file()]
    if missing:
        raise RecordingOpenError(f'{p}: {", ".join(missing)} listed in metadata.yaml '
                                 f'{"is" if len(missing) == 1 else "are"} missing')
    # MCAP storage, compressed or not, is read by the project's reader: the same series
    # bit for bit, many times faster (benchmarks/RESULTS.md); sqlite3 storage by rosbags.
    reader = 'mcap' if storage == 'mcap' else 'rosbags'
    return Recording(p, reader, files, storage, mode, fmt if mode else '', info)


def _storage_directory(p) -> Recording:
    try:
        names = sorted((f for f in p.iterdir() if f.is_file()), key=_natural)
    except OSError as err:
        raise RecordingOpenError(f'cannot open recording {p}: {err.strerror or err}') \
            from None
    mcaps = [f for f in names if f.suffix == '.mcap']
    db3s = [f for f in names if f.suffix == '.db3']
    if mcaps and db3s:
        raise RecordingOpenError(f'{p}: .mcap and .db3 files and no metadata.yaml: give '
                                 'one of the files')
    if mcaps:
        return Recording(p, 'mcap', mcaps, 'mcap')
    if db3s:
        return Recording(p, 'rosbags', db3s, 'sqlite3')
    if any(f.name.endswith(('.mcap.zstd', '.db3.zstd')) for f in names):
        raise RecordingOpenError(f'{p}: compressed storage files but no metadata.yaml, '
                                 'which says how they are compressed')
    raise RecordingOpenError(f'{p}: not a file, and not a bag: no metadata.yaml and no '
                             '.mcap or .db3 file in it')


# --------------------------------------------------------------------- read reports

@dataclass
class BagReadReport:
    """
    What reading a recording through rosbags (or several MCAP files) found.

    The same interface as mcap/reader.py's ReadReport where replay, identify and the
    live player use it: message, complete, messages_read, messages_in_summary.
    """

    path: str
    files: int
    storage: str
    compression: str = 'none'
    messages_read: int = 0
    messages_in_summary: Optional[int] = None
    finished: bool = False
    damage: Optional[str] = None
    parts: list = field(default_factory=list)   # per-file ReadReports (MCAP files)
    problems: List[str] = field(default_factory=list)
    only_inputs: bool = True   # messages_read counts the input topics' messages only

    @property
    def complete(self) -> bool:
        """Return True when everything was read without damage."""
        if self.parts:
            return all(r.complete for r in self.parts)
        return self.finished and self.damage is None and (
            self.messages_in_summary is None
            or self.messages_in_summary == self.messages_read)

    @property
    def message(self) -> str:
        """Return a one-line account, e.g. for the replay report."""
        files = '1 file' if self.files == 1 else f'{self.files} files'
        if self.parts:
            if self.complete:
                chunks = sum(r.chunks_read for r in self.parts)
                return (f'{files} complete: read {self.messages_read} messages in '
                        f'{chunks} complete chunks')
            bad = next(r for r in self.parts if not r.complete)
            return (f'{files}, read {self.messages_read} messages; '
                    f'{Path(bad.path).name}: {bad.message}')
        what = 'messages of the input topics' if self.only_inputs else 'messages'
        kind = f'{self.storage} storage, compression {self.compression}'
        if self.damage is not None:
            return (f'bag damaged ({self.damage}): read {self.messages_read} {what} from '
                    f'{files} ({kind}) up to the damage')
        text = f'bag complete: read {self.messages_read} {what} from {files} ({kind})'
        if self.messages_in_summary is not None \
                and self.messages_in_summary != self.messages_read:
            text = (f'bag incomplete: read {self.messages_read} {what} from {files} ({kind}); '
                    f'the bag lists {self.messages_in_summary}')
        return text


# --------------------------------------------------------------------------- scanning

@dataclass
class TopicStat:
    """One topic of a recording as read: type, message count, first and last log time."""

    topic: str
    type_name: str
    encoding: str = 'cdr'
    count: int = 0
    first_ns: Optional[int] = None
    last_ns: Optional[int] = None

    def add(self, count, first_ns, last_ns):
        """Count `count` more messages logged between first_ns and last_ns."""
        self.count += int(count)
        if count:
            self.first_ns = int(first_ns) if self.first_ns is None else min(
                self.first_ns, int(first_ns))
            self.last_ns = int(last_ns) if self.last_ns is None else max(
                self.last_ns, int(last_ns))


@dataclass
class Scan:
    """
    A recording's input messages, grouped for flight_io's decoder, and what was read.

    groups: (topic key, type name, size) -> [(rows (n, size) uint8, log times ns)];
    decoded: topic key -> [(times s, values)] decoded message by message (a recorded
    definition that differs from the installed one); topics: {topic: TopicStat} of the
    topics read; inputs: {topic key: (topic, type name)}; unsupported: the same for the
    input topics whose type is not one the predictor takes (only when not strict).
    """

    recording: Recording
    report: object
    groups: dict = field(default_factory=dict)
    decoded: dict = field(default_factory=dict)
    topics: Dict[str, TopicStat] = field(default_factory=dict)
    inputs: dict = field(default_factory=dict)
    unsupported: dict = field(default_factory=dict)
    ros_distro: Optional[str] = None
    definitions: dict = field(default_factory=dict)   # key -> 'installed' or 'recorded'


def _key_of():
    by_name = {}
    for key, name in TOPIC_NAMES.items():
        by_name[name] = key
        by_name[name.lstrip('/')] = key
    return by_name.get


def _check_type(key, topic, type_name, strict, scan):
    """Return True when type_name is one the predictor takes on key's topic."""
    if type_name in TOPICS[key].types:
        scan.inputs.setdefault(key, (topic, type_name))
        return True
    if strict:
        raise RecordingOpenError(f'{topic}: message type {type_name} is not supported for '
                                 f'{key} (supported: {", ".join(TOPICS[key].types)})')
    scan.unsupported.setdefault(key, (topic, type_name))
    return False


def scan(path_or_recording, remap=None, progress=None, every_topic=False, strict=True,
         reader=None) -> Scan:
    """
    Read a recording's input topics (every topic with every_topic) into a Scan.

    strict: an input topic of a type the predictor does not take is refused
    (RecordingOpenError names it); else it is listed in Scan.unsupported. progress(read,
    total) is called now and then. reader: 'mcap' or 'rosbags' to force a reader
    (tests, benchmarks); by default the Recording's.
    """
    rec = path_or_recording if isinstance(path_or_recording, Recording) \
        else locate(path_or_recording)
    remap = parse_remap(remap)
    use = reader or rec.reader
    if use == 'mcap':
        if rec.storage != 'mcap':
            raise ValueError(f'{rec.path}: the MCAP reader reads MCAP storage only')
        return _scan_mcap(rec, remap, progress, strict)
    try:
        return _scan_rosbags(rec, remap, progress, every_topic, strict)
    except _Unopenable as err:
        if rec.storage == 'mcap':
            # A cut MCAP file (no footer) is refused by rosbags; ours reads it up to the
            # cut, and the report says so.
            out = _scan_mcap(rec, remap, progress, strict)
            out.report.problems.insert(0, f'rosbags could not open it: {err.why}')
            return out
        raise RecordingOpenError(str(err)) from None


class _Unopenable(Exception):
    def __init__(self, text, why):
        super().__init__(text)
        self.why = why


def _storage_files(rec, stack):
    """
    Return the MCAP files to read: rec.files, or their decompressed copies.

    A file-compressed bag's files are whole MCAP files compressed with zstd: they are
    decompressed into a temporary directory that the stack removes, as rosbags does.
    """
    if rec.compression_mode != 'file':
        return list(rec.files)
    import tempfile

    import zstandard

    tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix='yaw_predictor_')))
    out = []
    for f in rec.files:
        dst = tmp / (f.stem if f.suffix == '.zstd' else f.name)
        try:
            with open(f, 'rb') as src, open(dst, 'wb') as sink:
                zstandard.ZstdDecompressor().copy_stream(src, sink)
        except zstandard.ZstdError as err:
            raise RecordingOpenError(f'{f}: does not decompress as zstd ({err})') from None
        except OSError as err:
            raise RecordingOpenError(f'cannot decompress {f}: {err.strerror or err}') \
                from None
        out.append(dst)
    return out


def _scan_mcap(rec, remap, progress, strict) -> Scan:
    """
    Read MCAP files with the project's reader (chunks as arrays), one after the other.

    The input messages are grouped by size straight from the chunks' bytes; compressed
    messages (zstd message compression), and those of a type whose recorded definition
    differs from the installed one, are taken one by one (:func:`_add_messages`).
    """
    from yaw_predictor.io.mcap.reader import FlightReader

    key_of = _key_of()
    per_message = rec.compression_mode == 'message'
    if per_message:
        import zstandard
        unzip = zstandard.ZstdDecompressor().decompress
    pending = {}   # (key, type name) -> ([bytes], [log ns arrays]) taken one by one
    stores = {}    # (key, type name) -> typestore of a recorded definition
    with ExitStack() as stack:
        readers = [stack.enter_context(FlightReader(f, remap=remap))
                   for f in _storage_files(rec, stack)]
        _refuse_non_mcap(rec, readers)
        if len(readers) == 1:
            out = Scan(rec, readers[0].report)
        else:
            out = Scan(rec, BagReadReport(str(rec.path), len(readers), 'mcap',
                                          rec.compression, parts=[r.report for r in readers],
                                          only_inputs=False))
        out.ros_distro = bag_distro(rec, readers)
        total = sum(r.report.messages_in_summary or 0 for r in readers)
        done = 0
        for reader in readers:
            keys = {}   # channel id -> (key, type name), or None: not an input topic
            channels = {}
            for block in reader.message_blocks():
                if progress is not None:
                    progress(done + reader.report.messages_read, total)
                if not len(block.channel):
                    continue
                ids, counts = np.unique(block.channel, return_counts=True)
                for channel_id, count in zip(ids.tolist(), counts.tolist()):
                    ch = channels.get(channel_id)
                    if ch is None:
                        ch = channels[channel_id] = reader.channels[channel_id]
                    on = block.channel == channel_id
                    log_ns = block.log_time[on]
                    stat = out.topics.get(ch.topic)
                    if stat is None:
                        stat = out.topics[ch.topic] = TopicStat(ch.topic, ch.type_name,
                                                                ch.message_encoding)
                    stat.add(count, log_ns.min(), log_ns.max())
                    kt = keys.get(channel_id, 0)
                    if kt == 0:
                        kt = keys[channel_id] = _mcap_input(ch, key_of, strict, out, stores)
                    if kt is None:
                        continue
                    start, length = block.start[on], block.length[on]
                    if per_message or kt in stores:
                        records = memoryview(block.records)
                        datas = [records[a:a + n]
                                 for a, n in zip(start.tolist(), length.tolist())]
                        if per_message:
                            datas = _unzipped(unzip, datas)
                        entry = pending.setdefault(kt, ([], []))
                        entry[0].extend(datas)
                        entry[1].append(log_ns)
                        continue
                    for size in np.unique(length).tolist():
                        same = length == size
                        rows = block.records[start[same, None] + np.arange(size)]
                        out.groups.setdefault(kt + (size,), []).append((rows, log_ns[same]))
            done += reader.report.messages_read
        if len(readers) > 1:
            out.report.messages_read = done
            out.report.messages_in_summary = total or None
            out.report.finished = all(r.report.finished for r in readers)
    for (key, type_name), (datas, log_ns) in pending.items():
        _add_messages(out, key, type_name, datas, np.concatenate(log_ns),
                      stores.get((key, type_name)))
    return out


def _refuse_non_mcap(rec, readers):
    """Raise RecordingOpenError for a file the MCAP reader found no MCAP in at all."""
    for f, r in zip(rec.files, readers):
        if r.report.damage_offset == 0 and 'bad magic' in (r.report.damage or ''):
            # Said here: replay would otherwise end with "no samples on required
            # topics", which does not say that the file is no recording at all.
            raise RecordingOpenError(f'{f}: not a recording: neither MCAP nor SQLite (the '
                                     'storage rosbag2 writes)')


def _unzipped(unzip, datas):
    """
    Return the messages decompressed (b'' for one that does not decompress).

    b'' is refused by the decoder as any malformed message is. A frame that does not
    record its size (zstd's one-shot call needs it) is streamed.
    """
    import zstandard

    out = []
    for d in datas:
        try:
            out.append(unzip(d))
        except zstandard.ZstdError:
            try:
                out.append(zstandard.ZstdDecompressor().decompressobj().decompress(d))
            except zstandard.ZstdError:
                out.append(b'')
    return out


def _mcap_input(ch, key_of, strict, out, stores):
    """Return (key, type name) of an MCAP channel that feeds an input, else None."""
    from yaw_predictor.io.rosbag2 import schemas

    key = key_of(ch.topic)
    if key is None or not _check_type(key, ch.topic, ch.type_name, strict, out):
        return None
    kt = (key, ch.type_name)
    recorded = ch.type_hash
    if recorded is None and ch.schema_encoding == 'ros2msg' and ch.schema_text:
        recorded = schemas.definition_hash(ch.type_name, ch.schema_text)
    if recorded is not None and recorded != schemas.type_hash(ch.type_name) \
            and ch.schema_encoding == 'ros2msg' and ch.schema_text:
        from rosbags.typesys import get_types_from_msg, get_typestore, Stores

        store = get_typestore(Stores.EMPTY)
        try:
            store.register(get_types_from_msg(ch.schema_text, ch.type_name))
            stores[kt] = store
        except Exception:  # noqa: B902 - a definition rosbags cannot parse: the layout
            pass
    out.definitions.setdefault(key, 'recorded' if kt in stores else 'installed')
    return kt


def _add_messages(out, key, type_name, datas, log_ns, store=None):
    """
    Add one topic's messages (bytes each) to a Scan: grouped by size, or decoded.

    With a store (a recorded definition that differs from the installed one) they are
    decoded one by one by rosbags; else grouped by size for flight_io's bulk decoder,
    as the MCAP reader's chunks are.
    """
    if store is not None:
        out.decoded.setdefault(key, []).append(
            _decode_objects(store, key, type_name, datas, log_ns))
        return
    sizes = np.fromiter(map(len, datas), np.int64, len(datas))
    for size in np.unique(sizes).tolist():
        idx = np.flatnonzero(sizes == size)
        blob = b''.join(datas) if len(idx) == len(datas) else \
            b''.join([datas[i] for i in idx.tolist()])
        rows = np.frombuffer(blob, np.uint8).reshape(len(idx), size)
        out.groups.setdefault((key, type_name, size), []).append((rows, log_ns[idx]))


@contextmanager
def _rosbags_readers(rec):
    """Open rosbags Readers: the bag directory, or each bare .db3 file."""
    from rosbags.rosbag2 import Reader

    paths = [rec.path] if rec.metadata is not None else rec.files
    with ExitStack() as stack:
        readers = []
        for p in paths:
            try:
                r = Reader(p)
                r.open()
            except Exception as err:  # noqa: B902 - rosbags, apsw, zstd: an unreadable bag
                why = f'{type(err).__name__}: {" ".join(str(err).split())}'
                raise _Unopenable(f'{p}: cannot read the bag ({why})', why) from None
            stack.callback(r.close)
            readers.append(r)
        yield readers


def _sqlite_distro(path) -> Optional[str]:
    """Return the ros_distro a rosbag2 sqlite3 file records in its schema table."""
    import sqlite3

    try:
        con = sqlite3.connect(f'file:{path}?mode=ro', uri=True)
        try:
            row = con.execute('SELECT ros_distro FROM schema').fetchone()
        finally:
            con.close()
    except sqlite3.Error:
        return None
    return row[0] if row and isinstance(row[0], str) else None


def bag_distro(rec, readers) -> Optional[str]:
    """Return the ROS distribution the bag says it was recorded with, or None."""
    if rec.metadata is not None and isinstance(rec.metadata.get('ros_distro'), str):
        return rec.metadata['ros_distro']
    if rec.storage == 'sqlite3':
        return _sqlite_distro(rec.files[0])
    return None


def typestore_for(distro, connections):
    """
    Return a rosbags typestore for the distro (Jazzy if unknown) with the bag's types.

    The definitions the bag carries (ros2msg or ros2idl) are registered over the
    distro's; one rosbags cannot parse is left out (the distro's is used).
    """
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores

    name = (distro or '').lower()
    base = _distro_store(name if name in DISTROS else DEFAULT_DISTRO)
    types = {}
    for c in connections:
        try:
            if c.msgdef.format == MessageDefinitionFormat.MSG and c.msgdef.data:
                types.update(get_types_from_msg(c.msgdef.data, c.msgtype))
            elif c.msgdef.format == MessageDefinitionFormat.IDL and c.msgdef.data:
                sep = '=' * 80 + '\n'
                for part in c.msgdef.data.split(sep):
                    idl = part.split('\n', 1)[1] if part.startswith('IDL: ') else part
                    if idl.strip():
                        types.update(get_types_from_idl(idl))
        except Exception:  # noqa: B902 - a definition rosbags cannot parse: the distro's
            continue
    if all(base.fielddefs.get(k) == v for k, v in types.items()):
        return base   # the bag's definitions are the distro's: the store as it is
    merged = dict(base.fielddefs)
    merged.update(types)
    out = get_typestore(Stores.EMPTY)
    try:
        out.register({k: v for k, v in merged.items() if k not in out.fielddefs})
    except Exception:  # noqa: B902 - inconsistent definitions: the distro's alone
        return base
    return out


@lru_cache(maxsize=None)
def _distro_store(name):
    """Return rosbags' typestore of a distro (built once: it takes a tenth of a second)."""
    from rosbags.typesys import get_typestore, Stores

    return get_typestore(getattr(Stores, 'ROS2_' + name.upper()))


def _same_layout(store, type_name) -> bool:
    """Return True when store's type_name is the installed one (io/messages.py's layout)."""
    from yaw_predictor.io.rosbag2 import schemas

    try:
        return store.hash_rihs01(type_name) == schemas.type_hash(type_name)
    except Exception:  # noqa: B902 - the store cannot hash it: trust the installed layout
        return True


def _scan_rosbags(rec, remap, progress, every_topic, strict) -> Scan:
    """Read a bag directory or .db3 files through rosbags into a Scan."""
    key_of = _key_of()
    report = BagReadReport(str(rec.path), len(rec.files), rec.storage, rec.compression,
                           only_inputs=not every_topic)
    out = Scan(rec, report)
    with _rosbags_readers(rec) as readers:
        all_conns = [c for r in readers for c in r.connections]
        out.ros_distro = bag_distro(rec, readers)
        store = typestore_for(out.ros_distro, all_conns)
        wanted = []   # per reader, its connections to read
        sinks = {}    # id(connection) -> (topic, key or None, type name, data, times)
        for r in readers:
            conns = []
            for c in r.connections:
                topic = remap.get(c.topic, c.topic)
                key = key_of(topic)
                if key is not None and not _check_type(key, topic, c.msgtype, strict, out):
                    key = None
                if key is None and not every_topic:
                    continue
                conns.append(c)
                sinks[id(c)] = (topic, key, c.msgtype, _encoding(c), [], [])
                if key is not None:
                    out.definitions.setdefault(
                        key, 'installed' if _same_layout(store, c.msgtype) else 'recorded')
            wanted.append(conns)
        report.messages_in_summary = sum(
            c.msgcount for conns in wanted for c in conns) if rec.metadata is not None \
            or rec.storage == 'sqlite3' else None
        total = report.messages_in_summary or 0
        its = [r.messages(connections=conns) for r, conns in zip(readers, wanted) if conns]
        n = 0
        try:
            # The readers of one directory read its files in order; .db3 files given
            # without metadata.yaml are merged by time.
            stream = its[0] if len(its) == 1 else heapq.merge(*its, key=_stamp)
            for conn, ns, data in stream:
                sink = sinks[id(conn)]
                sink[4].append(data)
                sink[5].append(ns)
                n += 1
                if progress is not None and not n % _PROGRESS_EVERY:
                    progress(n, total)
            report.finished = True
        except Exception as err:  # noqa: B902 - damage part way: keep what was read
            report.damage = f'{type(err).__name__}: {" ".join(str(err).split())}'
        report.messages_read = n
    for topic, key, type_name, encoding, datas, times in sinks.values():
        stat = out.topics.setdefault(topic, TopicStat(topic, type_name, encoding))
        if not datas:
            continue
        log_ns = np.array(times, dtype=np.int64)
        stat.add(len(log_ns), log_ns.min(), log_ns.max())
        if key is None:
            continue
        _add_messages(out, key, type_name, datas, log_ns,
                      store if out.definitions.get(key) == 'recorded' else None)
    return out


def _stamp(item):
    return item[1]


def _encoding(connection):
    return getattr(connection.ext, 'serialization_format', None) or 'cdr'


def _decode_objects(store, key, type_name, datas, log_ns):
    """
    Return (times s, values) of messages decoded one by one with the bag's definition.

    For a recorded definition that differs from the installed one: the fields are
    taken by name from rosbags' message objects (io/messages.py's field rule), and
    messages rosbags cannot decode are refused, as the node refuses malformed bytes.
    """
    kind, width = TYPES[type_name], TOPICS[key].width
    times, values = [], []
    for data, ns in zip(datas, log_ns.tolist()):
        try:
            stamp, v = kind.decode_message(store.deserialize_cdr(bytes(data), type_name),
                                           width)
        except Exception:  # noqa: B902 - malformed for its definition: refused
            continue
        times.append(stamp if stamp else ns)
        values.append(v)
    t = ns_to_s(np.array(times, dtype=np.int64))
    v = np.array(values, dtype=float).reshape(len(values), width)
    keep = np.isfinite(v).all(axis=1)
    return t[keep], v[keep]


# --------------------------------------------------------------------------- playback

class Playback:
    """The input topics of a recording as ``replay --live`` publishes them."""

    def __init__(self, types, messages, report):
        self.types = types            # {topic (remapped): type name}
        self._messages = messages
        self._report = report

    @property
    def report(self):
        """Return the read report; it is complete once every message was taken."""
        return self._report()

    def messages(self):
        """Yield (topic, CDR bytes, log time ns) in log-time order."""
        return self._messages()


@contextmanager
def playback(path, remap=None, topics=tuple(TOPIC_NAMES.values())):
    """
    Open a recording for live playback of `topics`; yields a Playback.

    The CDR bytes are published as recorded, so a topic whose recorded definition
    differs from the installed one is refused (offline replay decodes it).
    """
    rec = path if isinstance(path, Recording) else locate(path)
    remap = parse_remap(remap)
    topics = set(topics)
    with ExitStack() as stack:
        readers = None
        # Compressed messages are published decompressed: rosbags does that.
        if rec.reader == 'rosbags' or rec.compression_mode == 'message':
            try:
                readers = stack.enter_context(_rosbags_readers(rec))
            except _Unopenable as err:
                if rec.storage != 'mcap' or rec.compression_mode:
                    raise RecordingOpenError(str(err)) from None
                # A cut MCAP file: the project's reader plays it up to the cut.
        if readers is None:
            yield _mcap_playback(rec, remap, topics, stack)
        else:
            yield _rosbags_playback(rec, remap, topics, readers)


def _rosbags_playback(rec, remap, topics, readers):
    store = typestore_for(bag_distro(rec, readers), [c for r in readers
                                                     for c in r.connections])
    report = BagReadReport(str(rec.path), len(rec.files), rec.storage, rec.compression)
    types, wanted = {}, []
    for r in readers:
        conns = [c for c in r.connections if remap.get(c.topic, c.topic) in topics]
        for c in conns:
            topic = remap.get(c.topic, c.topic)
            if c.msgtype in TYPES and not _same_layout(store, c.msgtype):
                raise RecordingOpenError(
                    f'{topic}: the recorded definition of {c.msgtype} differs from the '
                    'installed one: --live cannot publish it as recorded (offline replay '
                    'decodes it)')
            types[topic] = c.msgtype
        wanted.append(conns)
    report.messages_in_summary = sum(c.msgcount for conns in wanted for c in conns)

    def messages():
        its = [r.messages(connections=c) for r, c in zip(readers, wanted) if c]
        if not its:
            report.finished = True
            return
        n = 0
        try:
            stream = its[0] if len(its) == 1 else heapq.merge(*its, key=_stamp)
            for conn, ns, data in stream:
                n += 1
                report.messages_read = n
                yield remap.get(conn.topic, conn.topic), data, ns
            report.finished = True
        except Exception as err:  # noqa: B902 - damage part way: stop there, say so
            report.damage = f'{type(err).__name__}: {" ".join(str(err).split())}'

    return Playback(types, messages, lambda: report)


def _mcap_playback(rec, remap, topics, stack):
    from yaw_predictor.io.mcap.reader import FlightReader

    readers = [stack.enter_context(FlightReader(f, remap=remap, topics=topics))
               for f in _storage_files(rec, stack)]
    _refuse_non_mcap(rec, readers)
    types = {}
    for r in readers:
        for ch in r.channels.values():
            if ch.topic in topics:
                types.setdefault(ch.topic, ch.type_name)
    if len(readers) == 1:
        return Playback(types, lambda: _mcap_messages(readers), lambda: readers[0].report)
    report = BagReadReport(str(rec.path), len(readers), 'mcap',
                           parts=[r.report for r in readers], only_inputs=False)

    def current():
        report.messages_read = sum(r.report.messages_read for r in readers)
        return report

    return Playback(types, lambda: _mcap_messages(readers), current)


def _mcap_messages(readers):
    """Yield (topic, data, log ns) of MCAP readers, merged in log-time order."""
    for m in heapq.merge(*[r.messages() for r in readers], key=_log_time):
        yield m.topic, m.data, m.log_time_ns


def _log_time(m):
    return m.log_time_ns


__all__ = ['BagReadReport', 'Playback', 'Recording', 'RecordingOpenError', 'Scan',
           'TopicStat', 'locate', 'node_parts', 'playback', 'scan', 'typestore_for']
