# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Record to MCAP from a writer process, so that the file writing never holds the caller's GIL.

:class:`ProcessRecorder` has the interface of :class:`.writer.McapRecorder`
(``register_topic``, ``write``, ``flush``, ``close``, ``status``, ``path``...) and
writes the same files, but the MCAP writer runs in a child process (``python -c``
calling :func:`main` here, no rclpy) that holds a McapRecorder (mcap's Writer). The
caller only frames the bytes it already has: this is the node's recorder.

Caller side. ``write`` appends a 25-byte header (kind, length, channel id, log and
publish time in ns) and the CDR bytes to an in-memory batch under a lock and returns;
a flusher thread writes the batch to the child's stdin pipe every ``batch_period``
(20 ms) in one non-blocking ``os.write``. A full pipe never blocks anyone: the bytes
wait in the batch, bounded by ``buffer_bytes``; past that, new messages are dropped
and counted. Topic registrations and flush/close requests travel in the same stream
(pickled), so they stay in order with the messages. The batch period trades the
wake-ups of both processes (each batch wakes the flusher here and the child there)
against the loss bound. The child runs under SCHED_IDLE, i.e. only on CPU time the
node and its publishers leave; the pipe is written by the flusher thread, never by
a caller, so a starved child can only delay that thread.

Child side. One thread reads the pipe and hands each message, as a view of what it
read, straight to the McapRecorder through ``write_trusted`` (the parent's u64 header
already checked the times): no queue and no second thread, whose hand-over would
cost a thread switch a message on the node's cores. benchmarks/bench_recording.py
measures the child's CPU a message (benchmarks/RESULTS.md).

The parent creates the file (``O_EXCL``, never overwriting, as McapRecorder does) and
hands the open descriptor to the child: a bad path is known at once, without the
child. The child reports its status (McapRecorder.status fields, as a pickled dict)
on its stdout every 0.25 s, on every change of state and after each flush.

Failures. An I/O error in the child (disk full) arrives as the child's error state;
the child dying or its pipe breaking puts the recorder in the ``error`` state with
the exit status; in both cases later messages are dropped and counted, and the
caller never blocks or raises.

Crashes. The child ignores SIGINT (the parent decides when to stop) and is in its own
session, so a signal to the node's process group does not reach it. When the parent
exits in any way, SIGKILL included, the child reads EOF, writes what it received and
finalizes the file (summary, indexes). If both die at once (or the power goes), the
loss is the child's bound (McapRecorder: flush_period + 0.5 s) plus at most one
``batch_period`` still in the parent.
"""

import atexit
from collections import deque
from dataclasses import asdict
import errno
import os
from pathlib import Path
import pickle
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from typing import Dict, Optional, Tuple
import weakref

from yaw_predictor.io.mcap.writer import _open_exclusive, ClosingContext, RecorderStatus
from yaw_predictor.io.rosbag2 import qos as qos_mod
from yaw_predictor.io.rosbag2 import schemas

# One header for every record: kind, payload length, channel id, log ns, publish ns.
_HEAD = struct.Struct('<BIIQQ')
_MESSAGE, _CONTROL = 1, 2
_REPORT = struct.Struct('<I')   # child -> parent: length of a pickled status dict
_READ_SIZE = 1 << 20
_PIPE_SIZE = 1 << 20            # asked of the kernel for the data pipe (default 64 KiB)
_STATUS_PERIOD_S = 0.25


def _package_root() -> str:
    """Return the directory that holds the yaw_predictor package (for the child's path)."""
    return str(Path(__file__).resolve().parents[3])


def _close_at_exit(ref):
    recorder = ref()
    if recorder is not None:
        recorder.close()


class ProcessRecorder(ClosingContext):
    """
    Record messages to a rosbag2-style MCAP file written by a child process.

    ``path`` and the McapRecorder options (``flush_period``, ``chunk_size``,
    ``compression``, ``split_bytes``, ``split_duration_s``, ``fsync``, ``default_qos``)
    as for :class:`.writer.McapRecorder`; they apply in the child.
    ``batch_period``: seconds between writes of the batch to the pipe.
    ``buffer_bytes``: bytes waiting in this process (batch + what the pipe did not
    take) before new messages are dropped.
    ``idle``: run the writer under SCHED_IDLE (Linux), i.e. on CPU time nobody else
    wants; while it is starved, the pipe and ``buffer_bytes`` hold the messages (tens
    of seconds of them at the node's ~3.4k messages/s). ``nice``: added to the
    writer's nice value where SCHED_IDLE is not available (or ``idle`` is False).
    """

    def __init__(self, path, *, batch_period: float = 0.02,
                 buffer_bytes: int = 16 << 20, idle: bool = True, nice: int = 10,
                 **options):
        if not batch_period > 0:
            raise ValueError('batch_period must be > 0 s, got %r' % (batch_period,))
        self._requested = Path(path)
        self.batch_period = float(batch_period)
        self._flush_period = float(options.get('flush_period', 0.5))
        self._buffer_bytes = int(buffer_bytes)
        self._nice = int(nice)
        self._idle = bool(idle)
        if 'default_qos' in options:
            options['default_qos'] = self._offered(options['default_qos'])

        self._lock = threading.Lock()          # the batch and its counters
        self._batch = []
        self._pending = 0                      # bytes in the batch and in _chunks
        self._chunks = deque()                 # joined batches the pipe did not take yet
        self._io_lock = threading.Lock()       # one writer of the pipe at a time
        self._channels: Dict[Tuple[str, str], int] = {}
        self._accepted = 0
        self._dropped = 0
        self._rejected = 0
        self._error: Optional[str] = None
        self._refuse = False
        self._closed = False
        self._close_lock = threading.Lock()
        self._report: Dict = {}                # the child's newest status
        self._report_time = None
        self._report_cond = threading.Condition()
        self._tokens = 0
        self._paths = []
        self._proc = None
        self._fd = None
        self._stop = threading.Event()

        try:
            path, f = _open_exclusive(self._requested, '{stem}_{n}{suffix}')
        except Exception as err:  # noqa: B902 - any failure becomes the error state
            self._fail('cannot create recording %s: %s' % (self._requested, err))
            return
        self._paths = [path]
        try:
            self._start_child(path, f, options)
        except Exception as err:  # noqa: B902 - no child: the error state, not a crash
            self._fail('cannot start the recording writer process: %s: %s'
                       % (type(err).__name__, err))
            return
        finally:
            f.close()   # the child has its own copy of the descriptor
        self._flusher = threading.Thread(target=self._flush_loop, daemon=True,
                                         name='mcap-recorder-pipe')
        self._reader = threading.Thread(target=self._read_loop, daemon=True,
                                        name='mcap-recorder-status')
        self._flusher.start()
        self._reader.start()
        atexit.register(_close_at_exit, weakref.ref(self))

    def _start_child(self, path, f, options):
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(
            [_package_root()] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
        config = pickle.dumps({'path': str(path), 'fd': f.fileno(), 'options': options,
                               'nice': self._nice, 'idle': self._idle})
        self._proc = subprocess.Popen(
            # -c, not -m: the package's __init__ imports this module already
            [sys.executable, '-c', 'import sys; from yaw_predictor.io.mcap.writer_process '
             'import main; sys.exit(main())', config.hex()],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, pass_fds=(f.fileno(),),
            env=env, start_new_session=True)
        self._fd = self._proc.stdin.fileno()
        try:
            import fcntl
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, _PIPE_SIZE)
        except (ImportError, AttributeError, OSError):
            pass  # the default pipe size: the batch holds what it does not take
        os.set_blocking(self._fd, False)

    # ---------------------------------------------------------------- caller side

    @property
    def path(self) -> Optional[Path]:
        """Return the file being written (the first one when split), None if none opened."""
        return self._paths[0] if self._paths else None

    @property
    def paths(self):
        """Return every file written so far, in order."""
        reported = self._report.get('paths')
        return [Path(p) for p in reported] if reported else list(self._paths)

    @property
    def error(self) -> Optional[str]:
        """Return the error that stopped recording (here or in the child), or None."""
        return self._error or self._report.get('error')

    @property
    def ok(self) -> bool:
        """Return True while no error has happened."""
        return self.error is None

    @property
    def pid(self) -> Optional[int]:
        """Return the process id of the writer (None if it was never started)."""
        return None if self._proc is None else self._proc.pid

    @staticmethod
    def _offered(qos):
        """Return ``qos`` in a picklable form (rclpy profiles become OfferedQos)."""
        if qos is None or isinstance(qos, qos_mod.OfferedQos):
            return qos
        if hasattr(qos, 'reliability'):
            return qos_mod.from_rclpy(qos)
        return [ProcessRecorder._offered(q) for q in qos]

    def register_topic(self, topic: str, type_name: str, qos=None,
                       definition: Optional[str] = None) -> None:
        """Declare a topic's type, offered QoS and ros2msg definition (see McapRecorder)."""
        schemas.split_type_name(type_name)  # a bad name is the caller's bug: raise
        self._control(('topic', topic, schemas.full_type_name(type_name),
                       self._offered(qos), definition))

    def write(self, topic: str, type_name: str, data, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> bool:
        """
        Append one serialized message to the batch; return False if it was dropped.

        Never blocks on the pipe and never raises for I/O problems: a full buffer, a
        closed recorder or an error count the message as dropped; malformed arguments
        (not bytes, times not integers in [0, 2**64)) as rejected.
        """
        if self._refuse:
            with self._lock:
                self._dropped += 1
            return False
        channel = self.channel(topic, type_name)
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        if type(data) is not bytes:
            data = bytes(data) if isinstance(data, (bytearray, memoryview)) else None
        if data is None or type(log_time_ns) is not int or type(publish_time_ns) is not int:
            with self._lock:
                self._rejected += 1
            return True   # accepted and rejected, as McapRecorder counts it
        return self.put(channel, data, log_time_ns, publish_time_ns)

    def channel(self, topic: str, type_name: str) -> int:
        """Return the channel number of a topic, for :meth:`put` (registered on first use)."""
        key = (topic, type_name)
        channel = self._channels.get(key)
        return self._new_channel(key) if channel is None else channel

    def put(self, channel: int, data: bytes, log_ns: int, pub_ns: int) -> bool:
        """
        Append one message to the batch, as :meth:`write`; False if it was dropped.

        The fast path for a caller that always gives ``bytes`` and integer times (the
        node's tap), on a channel from :meth:`channel`: no topic lookup, no type checks.
        """
        if self._refuse:
            with self._lock:
                self._dropped += 1
            return False
        try:
            head = _HEAD.pack(_MESSAGE, len(data), channel, log_ns, pub_ns)
        except struct.error:   # a time outside [0, 2**64), not an integer
            with self._lock:
                self._rejected += 1
            return True
        n = _HEAD.size + len(data)
        with self._lock:
            if self._pending + n > self._buffer_bytes:
                self._dropped += 1
                return False
            batch = self._batch
            batch.append(head)
            batch.append(data)
            self._pending += n
            self._accepted += 1
        return True

    def _new_channel(self, key):
        with self._lock:
            channel = self._channels.get(key)
            if channel is None:
                channel = len(self._channels) + 1
                self._append_control(('channel', channel) + key)
                self._channels[key] = channel
        return channel

    def _append_control(self, item):
        payload = pickle.dumps(item, protocol=pickle.HIGHEST_PROTOCOL)
        self._batch.append(_HEAD.pack(_CONTROL, len(payload), 0, 0, 0))
        self._batch.append(payload)
        self._pending += _HEAD.size + len(payload)

    def _control(self, item) -> None:
        # Control records are never dropped (they are tiny and rare): a dropped topic
        # registration would change what later messages are recorded as.
        with self._lock:
            if not self._refuse:
                self._append_control(item)

    def flush(self, timeout: Optional[float] = 10.0) -> bool:
        """Write everything given so far to disk (chunk closed, fsync); wait for it."""
        if self._refuse or self._proc is None:
            return False
        with self._report_cond:
            self._tokens += 1
            token = self._tokens
        self._control(('flush', token))
        self._send(wait=True, timeout=timeout)
        end = None if timeout is None else time.monotonic() + timeout
        with self._report_cond:
            while self._report.get('ack', 0) < token and self.ok:
                left = None if end is None else end - time.monotonic()
                if left is not None and left <= 0:
                    return False
                self._report_cond.wait(left)
            return self._report.get('ack', 0) >= token

    def close(self, timeout: Optional[float] = 30.0) -> RecorderStatus:
        """Finish the file (summary, indexes) after the queued messages; safe to repeat."""
        with self._close_lock:
            if self._closed:
                return self.status()
            with self._lock:
                self._refuse = True   # from now on write() drops
            self._stop.set()
            if self._proc is not None:
                self._flusher.join()
                end = None if timeout is None else time.monotonic() + timeout
                # The rest of the batch, then EOF: the child finishes the file.
                self._send(wait=True, timeout=timeout)
                with self._io_lock:
                    try:
                        self._proc.stdin.close()
                    except OSError:
                        pass
                try:
                    self._proc.wait(None if end is None else max(0.0, end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    # Still finishing (a slow disk): it completes the file on its own.
                    self._fail_soft('the recording writer process did not finish within '
                                    '%g s' % timeout)
                self._reader.join(1.0)
                if not self._reader.is_alive():
                    self._proc.stdout.close()
            self._closed = True
        return self.status()

    def status(self) -> RecorderStatus:
        """Return a snapshot of the state and counters (the child's, plus this side's)."""
        r = self._report
        with self._lock:
            dropped, rejected, accepted = self._dropped, self._rejected, self._accepted
        error = self.error
        if error is not None:
            state = 'error'
        elif self._closed:
            state = 'closed'
        else:
            state = 'recording'
        # Messages this side took that the child has not reported: on their way while
        # recording, lost once the child is gone or has stopped.
        in_flight = max(0, accepted - r.get('received', 0))
        lost = 0 if state == 'recording' else in_flight
        age = r.get('last_flush_age_s')
        if age is not None and self._report_time is not None:
            age += time.monotonic() - self._report_time
        return RecorderStatus(
            path=str(self.path) if self.path else None,
            paths=[str(p) for p in self.paths], state=state, error=error,
            written=r.get('written', 0), dropped=dropped + r.get('dropped', 0) + lost,
            rejected=rejected + r.get('rejected', 0),
            queued=in_flight - lost + r.get('queued', 0),
            flushes=r.get('flushes', 0), bytes_written=r.get('bytes_written', 0),
            last_flush_age_s=age, warnings=list(r.get('warnings', [])))

    # ---------------------------------------------------------------- the threads

    def _fail(self, message: str) -> None:
        if self._error is None:
            self._error = message
        with self._lock:
            self._refuse = True
            self._batch = []
            self._pending = 0
        self._chunks.clear()

    def _fail_soft(self, message: str) -> None:
        if self._error is None:
            self._error = message

    def _send(self, wait: bool = False, timeout: Optional[float] = None) -> None:
        """
        Write the batch to the pipe, as much as it takes now.

        With ``wait``, until all is taken (or ``timeout`` s). The batch is joined
        once into a chunk; a chunk the pipe took only in part stays as a view, so a
        stuck pipe costs no copying.
        """
        end = None if timeout is None else time.monotonic() + timeout
        with self._io_lock:
            chunks = self._chunks
            while True:
                with self._lock:
                    batch, self._batch = self._batch, []
                if batch:
                    chunks.append(b''.join(batch))
                while chunks:
                    head = chunks[0]
                    try:
                        n = os.write(self._fd, head)
                    except BlockingIOError:
                        break
                    except (OSError, ValueError) as err:   # EPIPE: the child is gone
                        chunks.clear()
                        self._child_gone('gone: writing to its pipe failed with %s' % (
                            errno.errorcode.get(getattr(err, 'errno', None),
                                                type(err).__name__),))
                        return
                    with self._lock:
                        self._pending -= n
                    if n < len(head):
                        chunks[0] = memoryview(head)[n:]
                        break
                    chunks.popleft()
                if not chunks or not wait:
                    return
                if end is not None and time.monotonic() >= end:
                    return
                select.select([], [self._fd], [], 0.05)

    def _flush_loop(self) -> None:
        period = self.batch_period
        while not self._stop.wait(period):
            if self._batch or self._chunks:
                self._send()

    def _child_gone(self, how: str) -> None:
        if self._stop.is_set() and self._error is None and self._report.get('closed'):
            return   # closing: EOF after the final report is the normal end
        code = self._proc.poll()
        if code is None:
            try:
                code = self._proc.wait(1.0)
            except subprocess.TimeoutExpired:
                code = None
        if code is None:
            end = 'still running'
        elif code < 0:
            try:
                end = 'exit status %d, %s' % (code, signal.Signals(-code).name)
            except ValueError:
                end = 'exit status %d' % code
        else:
            end = 'exit status %d' % code
        self._fail('recording writer process %s (%s)' % (how, end))
        with self._report_cond:
            self._report_cond.notify_all()

    def _read_loop(self) -> None:
        f = self._proc.stdout
        while True:
            head = f.read(_REPORT.size)
            if len(head) < _REPORT.size:
                break
            (n,) = _REPORT.unpack(head)
            body = f.read(n)
            if len(body) < n:
                break
            report = pickle.loads(body)
            if report.get('error') is not None:
                with self._lock:
                    self._refuse = True   # the child drops everything now: count it here
            with self._report_cond:
                self._report = report
                self._report_time = time.monotonic()
                self._report_cond.notify_all()
        if self._stop.is_set() and self._report.get('closed'):
            with self._report_cond:
                self._report_cond.notify_all()   # the normal end: close() asked for it
        else:
            self._child_gone('finished by itself' if self._report.get('closed')
                             else 'died')


# -------------------------------------------------------------------- the child


def _report(out_fd: int, rec, received: int, ack: int, closed: bool = False) -> None:
    status = asdict(rec.status())
    status.update(received=received, ack=ack, closed=closed)
    body = pickle.dumps(status, protocol=pickle.HIGHEST_PROTOCOL)
    data = _REPORT.pack(len(body)) + body
    while data:
        data = data[os.write(out_fd, data):]


def serve(config: Dict) -> int:
    """Run in the child: read records from stdin into a McapRecorder until EOF."""
    from yaw_predictor.io.mcap.writer import McapRecorder

    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent decides when to stop

    def _terminate(signum, frame):
        raise SystemExit(0)   # finish the file, then exit

    signal.signal(signal.SIGTERM, _terminate)
    try:
        # Only idle CPU: a waking node thread preempts it at once. At nice +10 its
        # bursts (a batch every 20 ms) still delayed the node's tail (benchmarks/RESULTS.md).
        if not config.get('idle', True):
            raise OSError('not asked for')
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        if config.get('nice'):
            try:
                os.nice(config['nice'])
            except OSError:
                pass   # not allowed here: the default priority
    # The status stream gets its own descriptor; fd 1 goes to stderr, so that a stray
    # print cannot corrupt it.
    out_fd = os.dup(1)
    os.dup2(2, 1)
    path = Path(config['path'])
    rec = McapRecorder(path, file=(path, os.fdopen(config['fd'], 'wb')), **config['options'])
    channels = {}
    received = ack = 0
    rest = b''   # the start of a record cut by the end of the last read
    head_size = _HEAD.size
    unpack = _HEAD.unpack_from
    write = rec.write_trusted   # checked here by the parent's u64 header
    last_report = 0.0
    last_key = None
    try:
        while True:
            due = rec.poll()   # the timed sync of the chunk in progress (loss bound)
            wait = _STATUS_PERIOD_S if due is None else min(due, _STATUS_PERIOD_S)
            ready, _, _ = select.select([0], [], [], wait)
            if ready:
                chunk = os.read(0, _READ_SIZE)
                if not chunk:
                    break
                buf = rest + chunk if rest else chunk
                view = memoryview(buf)   # payloads are views: copied once, by the writer
                pos, end = 0, len(buf)
                while end - pos >= head_size:
                    kind, n, channel, log_ns, pub_ns = unpack(buf, pos)
                    stop = pos + head_size + n
                    if stop > end:
                        break
                    data = view[pos + head_size:stop]
                    pos = stop
                    if kind == _MESSAGE:
                        received += 1
                        write(channels[channel], data, log_ns, pub_ns)
                        continue
                    item = pickle.loads(data)
                    if item[0] == 'channel':
                        channels[item[1]] = (item[2], item[3])
                    elif item[0] == 'topic':
                        rec.register_topic(*item[1:])
                    elif item[0] == 'flush':
                        rec.flush()
                        ack = item[1]
                        last_report = 0.0   # answer at once
                rest = buf[pos:]
            now = time.monotonic()
            st = rec.status()
            key = (st.error, len(st.paths), st.dropped, st.rejected, len(st.warnings), ack)
            if key != last_key or now - last_report >= _STATUS_PERIOD_S:
                _report(out_fd, rec, received, ack)
                last_key, last_report = key, now
    except SystemExit:
        pass
    finally:
        rec.close()
        try:
            _report(out_fd, rec, received, ack, closed=True)
        except OSError:
            pass   # the parent is gone: the file is what matters
    return 0


def main(argv=None) -> int:
    """Run the writer process; argv[0] is the hex of the pickled configuration."""
    argv = sys.argv[1:] if argv is None else argv
    return serve(pickle.loads(bytes.fromhex(argv[0])))


if __name__ == '__main__':
    sys.exit(main())
