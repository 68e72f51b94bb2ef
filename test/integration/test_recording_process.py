# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The MCAP writer process (ProcessRecorder): same files as McapRecorder, new failure modes.

Real child processes, real pipes, real files read back by rosbags and mcap; the child
is killed, stopped and starved with real signals and rlimits. The file checks that
test_recording.py makes on McapRecorder are repeated here on the same samples.
"""

import fcntl
import json
import os
from pathlib import Path
import signal
import struct
import subprocess
import sys
import termios
import textwrap
import time

from mcap.reader import make_reader
import pytest
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as RosbagsReader
from std_msgs.msg import Float64
from test_recording import EXPECTED_TYPES, sample_messages, T0
import yaml
from yaw_predictor.io.mcap.reader import bag_info, FlightReader, read_messages
from yaw_predictor.io.mcap.writer_process import ProcessRecorder
from yaw_predictor.io.rosbag2 import schemas

REPO = Path(__file__).resolve().parents[2]
F64 = 'std_msgs/msg/Float64'


def _f64(x):
    return serialize_message(Float64(data=float(x)))


def _values(messages):
    return [struct.unpack('<d', bytes(m.data)[4:])[0] for m in messages]


def _wait_dead(pid, timeout=10.0):
    """Wait until `pid` (not our child) has exited; return True if it did."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        try:   # a zombie of ours counts as dead
            if os.waitpid(pid, os.WNOHANG)[0] == pid:
                return True
        except ChildProcessError:
            pass
        time.sleep(0.02)
    return False


@pytest.fixture(scope='module')
def process_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('prec') / 'flight.mcap'
    rec = ProcessRecorder(path)
    assert rec.ok and rec.pid and rec.pid != os.getpid()
    rec.register_topic('/imu', 'sensor_msgs/msg/Imu', qos=qos_profile_sensor_data)
    sent = {}
    for i in range(20):
        for k, (topic, msg) in enumerate(sample_messages(i, T0 + i * 10**7)):
            log_ns = T0 + i * 10**7 + k * 1000
            cdr = serialize_message(msg)
            assert rec.write(topic, schemas.type_name_of(msg), cdr, log_ns, log_ns - 500)
            sent.setdefault(topic, []).append((log_ns, log_ns - 500, cdr))
    status = rec.close()
    assert status.ok and status.state == 'closed', status
    assert status.written == 20 * len(EXPECTED_TYPES) and status.dropped == 0
    assert status.queued == 0
    return rec, sent


def test_same_file_as_mcap_recorder(process_file):
    rec, sent = process_file
    got = {}
    with RosbagsReader(rec.path) as reader:   # a bare .mcap, no metadata.yaml
        types = {c.topic: c.msgtype for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            got.setdefault(connection.topic, []).append((timestamp, bytes(raw)))
    assert types == EXPECTED_TYPES
    for topic, items in sent.items():   # identical CDR bytes, log times
        assert got[topic] == [(log, cdr) for log, _pub, cdr in items], topic
    with AnyReader([Path(rec.path)]) as reader:   # types from the embedded definitions
        decoded = [reader.deserialize(raw, c.msgtype) for c, _t, raw in reader.messages()
                   if c.topic == '/roll_rate']
    assert [m.data for m in decoded] == [60.0 + i for i in range(20)]
    with open(rec.path, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        pubs = sorted((c.topic, m.log_time, m.publish_time)
                      for _s, c, m in reader.iter_messages())
    assert header.profile == 'ros2'
    assert summary.statistics.message_count == 180 and summary.chunk_indexes
    assert pubs == sorted((t, log, pub) for t, items in sent.items() for log, pub, _ in items)
    assert len(metadata) == 2
    final = yaml.safe_load(metadata[-1].metadata['serialized_metadata'])
    assert final['message_count'] == 180 and final['relative_file_paths'] == ['flight.mcap']
    channels = {c.topic: c for c in summary.channels.values()}
    imu = yaml.safe_load(channels['/imu'].metadata['offered_qos_profiles'])[0]
    assert imu['reliability'] == 'best_effort' and imu['depth'] == 5   # as registered
    roll = yaml.safe_load(channels['/roll_rate'].metadata['offered_qos_profiles'])[0]
    assert roll['reliability'] == 'reliable'   # the default
    assert channels['/imu'].metadata['topic_type_hash'] == schemas.type_hash(
        'sensor_msgs/msg/Imu')
    assert read_messages(rec.path)[1].complete


def test_never_overwrites_and_unwritable_paths(tmp_path):
    target = tmp_path / 'flight.mcap'
    target.write_text('not mine')
    rec = ProcessRecorder(target)
    assert rec.write('/roll_rate', F64, _f64(1), T0)
    rec.close()
    assert target.read_text() == 'not mine' and rec.path == tmp_path / 'flight_1.mcap'
    assert bag_info(rec.path).message_count == 1

    blocker = tmp_path / 'a_file'
    blocker.write_text('x')
    for bad in (blocker / 'flight.mcap', Path('/proc/yaw_predictor_test/flight.mcap')):
        rec = ProcessRecorder(bad)
        assert not rec.ok and str(bad) in rec.error and rec.pid is None   # no child
        assert rec.write('/roll_rate', F64, _f64(1), T0) is False
        assert rec.flush() is False
        status = rec.close()
        assert status.state == 'error' and status.dropped == 1 and status.written == 0
        rec.close()   # twice is fine


def test_bad_messages_are_rejected(tmp_path):
    rec = ProcessRecorder(tmp_path / 'bad.mcap')
    good = _f64(0)
    with pytest.raises(ValueError, match='pkg/msg/Type'):
        rec.register_topic('/a', 'Float64')
    assert rec.write('/a', F64, 'not bytes', T0)
    assert rec.write('/a', F64, good, -5)
    assert rec.write('/a', F64, good, 1.5)
    assert rec.write('/a', 'Float64', good, T0)   # rejected by the writer in the child
    assert rec.write('/a', F64, bytearray(good), T0)
    status = rec.close()
    assert status.ok and status.rejected == 4 and status.written == 1, status
    assert not rec.write('/a', F64, good, T0)   # closed: dropped
    assert rec.status().dropped == 1


def test_split_by_size_and_duration(tmp_path):
    rec = ProcessRecorder(tmp_path / 'long.mcap', split_bytes=20000, chunk_size=4096,
                          flush_period=0.01)
    n = 3000
    for i in range(n):
        rec.write('/roll_rate', F64, _f64(i), T0 + i * 10**6)
        if i % 300 == 0:
            assert rec.flush()
    status = rec.close()
    assert len(status.paths) >= 3 and Path(status.paths[1]).name == 'long_part2.mcap'
    assert rec.paths == [Path(p) for p in status.paths]
    values = []
    for p in status.paths:
        with RosbagsReader(p) as reader:
            values += [struct.unpack('<d', bytes(raw)[4:])[0] for _c, _t, raw in
                       reader.messages()]
    assert values == [float(i) for i in range(n)]

    rec = ProcessRecorder(tmp_path / 'span.mcap', split_duration_s=1.0)
    for i in range(35):   # 3.4 s of log time at 10 Hz
        rec.write('/roll_rate', F64, _f64(i), T0 + i * 10**8)
    status = rec.close()
    assert [bag_info(p).message_count for p in status.paths] == [10, 10, 10, 5]


def test_flush_makes_the_open_file_readable(tmp_path):
    rec = ProcessRecorder(tmp_path / 'live.mcap')
    for i in range(100):
        rec.write('/roll_rate', F64, _f64(i), T0 + i)
    assert rec.flush()
    messages, report = read_messages(rec.path)
    assert _values(messages) == [float(i) for i in range(100)] and report.truncated
    assert rec.status().written == 100 and rec.status().last_flush_age_s < 5.0
    rec.close()


def test_disk_full_in_the_child_is_an_error_state(tmp_path):
    # The file size limit is inherited by the writer process, whose writes then fail
    # as on a full disk (EFBIG); in a script so that the limit stays there.
    script = textwrap.dedent("""
        import json, resource, signal, sys, time
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (150000, resource.RLIM_INFINITY))
        from rclpy.serialization import serialize_message
        from std_msgs.msg import Float64
        from yaw_predictor.io.mcap.writer_process import ProcessRecorder
        rec = ProcessRecorder(sys.argv[1], chunk_size=16384, flush_period=0.05)
        accepted = 0
        for i in range(20000):
            accepted += rec.write('/roll_rate', 'std_msgs/msg/Float64',
                                  serialize_message(Float64(data=float(i))),
                                  10**18 + i * 10**6)
            if i % 500 == 0:
                rec.flush()
        end = time.monotonic() + 10
        while rec.ok and time.monotonic() < end:
            time.sleep(0.05)
        s = rec.status()
        c = rec.close()
        print(json.dumps({'state': s.state, 'error': s.error, 'accepted': accepted,
                          'written': c.written, 'dropped': c.dropped, 'path': c.path,
                          'queued': c.queued}))
    """)
    out = subprocess.run([sys.executable, '-c', script, str(tmp_path / 'full.mcap')],
                         capture_output=True, text=True, timeout=90, cwd=REPO)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result['state'] == 'error' and 'File too large' in result['error'], result
    assert result['written'] > 0 and result['dropped'] > 0
    assert result['written'] + result['dropped'] == 20000 and result['queued'] == 0
    messages, report = read_messages(result['path'])
    assert not report.complete and 0 < len(messages) <= result['written']
    assert _values(messages) == [float(i) for i in range(len(messages))]


def test_writer_killed_is_an_error_and_writes_go_on_returning(tmp_path):
    rec = ProcessRecorder(tmp_path / 'killed.mcap', flush_period=0.05)
    for i in range(1000):
        assert rec.write('/roll_rate', F64, _f64(i), T0 + i * 10**6)
    assert rec.flush()
    os.kill(rec.pid, signal.SIGKILL)
    end = time.monotonic() + 10.0
    i = 1000
    while rec.ok:   # the caller keeps writing, as the node does, and is never held up
        rec.write('/roll_rate', F64, _f64(i), T0 + i * 10**6)
        i += 1
        time.sleep(0.001)
        assert time.monotonic() < end, 'the death of the writer was not noticed'
    assert 'recording writer process' in rec.error and 'exit status -9' in rec.error
    assert rec.write('/roll_rate', F64, _f64(i), T0) is False
    assert rec.flush() is False
    status = rec.close()
    assert status.state == 'error' and status.written >= 1000
    assert status.written + status.dropped == i + 1, status
    messages, report = read_messages(rec.path)   # what was flushed is there
    assert report.truncated and _values(messages)[:1000] == [float(k) for k in range(1000)]


def _pipe_free(fd):
    """Return the bytes a pipe has room for, from a descriptor of either end."""
    queued = struct.unpack('i', fcntl.ioctl(fd, termios.FIONREAD, bytes(4)))[0]
    return fcntl.fcntl(fd, fcntl.F_GETPIPE_SZ) - queued


def test_a_stuck_writer_never_blocks_the_caller(tmp_path):
    # SIGSTOP the child: the pipe fills, then the bounded buffer; the rest is dropped
    # and counted, and every write returns.
    buffer_bytes, payload = 200_000, bytes(4) + bytes(996)   # 1 kB messages
    rec = ProcessRecorder(tmp_path / 'stuck.mcap', buffer_bytes=buffer_bytes)
    os.kill(rec.pid, signal.SIGSTOP)
    # The child's end of its data pipe, opened to see how full the pipe is (never read).
    pipe = os.open(f'/proc/{rec.pid}/fd/0', os.O_RDONLY | os.O_NONBLOCK)
    try:
        results = []
        end = time.monotonic() + 30.0
        # The flusher moves the batch into the pipe until it is full: pages fill one
        # by one, so full is less than a page free.
        while _pipe_free(pipe) >= 4096:
            assert time.monotonic() < end, f'the pipe never filled: {_pipe_free(pipe)} free'
            results += [rec.write('/blob', 'std_msgs/msg/UInt8MultiArray', payload,
                                  T0 + len(results) + k) for k in range(100)]
        # Now the buffer alone holds what comes: at most buffer_bytes of it.
        more = [rec.write('/blob', 'std_msgs/msg/UInt8MultiArray', payload,
                          T0 + len(results) + k) for k in range(1000)]
        assert more.count(True) <= buffer_bytes // (25 + len(payload)) and more[-1] is False
        results += more
        status = rec.status()
        assert status.ok and status.state == 'recording'
        assert status.dropped == results.count(False)
        assert 0 < results.count(True) < len(results)
    finally:
        os.close(pipe)   # a reader left open would hide the child's death (no EPIPE)
        os.kill(rec.pid, signal.SIGCONT)
    status = rec.close()
    assert status.ok and status.written == results.count(True)
    assert status.dropped == results.count(False)
    assert read_messages(rec.path)[1].messages_read == status.written


CRASH_AFTER = 2700   # messages written before the crash (2.7 s)
CRASH_PARENT = f'CRASH_AFTER = {CRASH_AFTER}\n' + textwrap.dedent("""
    import sys, time
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64
    from yaw_predictor.io.mcap.writer_process import ProcessRecorder
    rec = ProcessRecorder(sys.argv[1])
    print(rec.path, rec.pid, flush=True)
    i = 0
    next_t = time.monotonic()
    while True:
        # 1 kHz roll rate, sequence number in the payload, wall-clock log time
        rec.write('/roll_rate', 'std_msgs/msg/Float64',
                  serialize_message(Float64(data=float(i))), time.time_ns())
        i += 1
        if i == CRASH_AFTER:
            print('written', i, flush=True)
        next_t += 0.001
        delay = next_t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
""")


def _crash(tmp_path, name, kill_writer_too):
    proc = subprocess.Popen([sys.executable, '-c', CRASH_PARENT, str(tmp_path / name)],
                            stdout=subprocess.PIPE, text=True, cwd=REPO)
    try:
        path, pid = proc.stdout.readline().split()
        # Crashed once it has written CRASH_AFTER messages (EOF: it died first).
        assert proc.stdout.readline().split() == ['written', str(CRASH_AFTER)]
        kill_ns = time.time_ns()
        if kill_writer_too:   # as a power cut would: the writer gets no EOF
            os.kill(int(pid), signal.SIGKILL)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert _wait_dead(int(pid)), 'the writer process did not exit after its parent'
    messages, report = read_messages(path)
    values = _values(messages)
    assert values == [float(i) for i in range(len(values))]   # a gap-free prefix
    assert len(messages) > 1500
    return messages, report, (kill_ns - messages[-1].log_time_ns) * 1e-9


def test_node_side_sigkill_the_writer_finishes_the_file(tmp_path):
    messages, report, loss_s = _crash(tmp_path, 'parent_killed.mcap', False)
    assert report.complete and report.summary_present and report.finished, report.message
    with RosbagsReader(tmp_path / 'parent_killed.mcap') as reader:
        assert reader.message_count == len(messages)   # rosbags needs the summary
    print('parent SIGKILLed: file complete, %d messages, the last %.3f s before the kill'
          % (len(messages), loss_s))
    assert 0 <= loss_s <= 0.1   # only the last batch (5 ms) can be lost


def test_both_sigkilled_lose_at_most_the_documented_bound(tmp_path):
    messages, report, loss_s = _crash(tmp_path, 'both_killed.mcap', True)
    assert report.truncated and not report.summary_present, report.message
    assert not report.damaged and report.chunks_skipped == 0
    print('both SIGKILLed: %d messages in %d chunks, the last %.3f s before the kill '
          '(bound 1 s)' % (len(messages), report.chunks_read, loss_s))
    assert 0 <= loss_s <= 1.0
    with FlightReader(tmp_path / 'both_killed.mcap') as reader:
        assert len(list(reader.messages())) == len(messages)


def _priority_soon(pid, expected, timeout=10.0):
    """Return the nice value of `pid` once it is `expected` (it sets it as it starts)."""
    end = time.monotonic() + timeout
    while os.getpriority(os.PRIO_PROCESS, pid) != expected and time.monotonic() < end:
        time.sleep(0.02)
    return os.getpriority(os.PRIO_PROCESS, pid)


def test_the_writer_runs_only_on_idle_cpu(tmp_path):
    # SCHED_IDLE by default: it takes no CPU a node thread wants.
    rec = ProcessRecorder(tmp_path / 'idle.mcap')
    try:
        assert rec.write('/roll_rate', F64, _f64(1), T0) and rec.flush()
        assert os.sched_getscheduler(rec.pid) == os.SCHED_IDLE
    finally:
        rec.close()
    # Without it (idle=False, or where the policy is refused): nice +10.
    ours = os.getpriority(os.PRIO_PROCESS, 0)
    rec = ProcessRecorder(tmp_path / 'nice.mcap', idle=False)
    try:
        assert _priority_soon(rec.pid, min(19, ours + 10)) == min(19, ours + 10)
        assert rec.write('/roll_rate', F64, _f64(1), T0) and rec.flush()
        assert os.getpriority(os.PRIO_PROCESS, rec.pid) == min(19, ours + 10)
        assert os.sched_getscheduler(rec.pid) == os.SCHED_OTHER
    finally:
        rec.close()
    rec = ProcessRecorder(tmp_path / 'not_nice.mcap', idle=False, nice=0)
    try:
        assert rec.flush()   # up and running: its nice value is final
        assert os.getpriority(os.PRIO_PROCESS, rec.pid) == ours
    finally:
        rec.close()
