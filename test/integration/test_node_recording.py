# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's recording (record_path) through its writer process, over real DDS.

In process (test_node's Rig: the node and a driver in one executor, sim time): what
is recorded, and the writer process dying under the node. As a process (the venv
entry point): the node SIGKILLed while recording leaves a finished file.
"""

import os
from pathlib import Path
import signal
import subprocess
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from node_process_helpers import wait_for_node_process
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from rosbags.highlevel import AnyReader
from std_msgs.msg import Float64
from test_node import fly, NS, Rig
from test_recording_process import _wait_dead
from yaw_predictor.io.mcap.reader import MessageDecoder, read_messages

REPO = Path(__file__).resolve().parents[2]
ERROR = DiagnosticStatus.ERROR[0]


@pytest.fixture(scope='module')
def flight25(default_case, make_flight):
    return make_flight(default_case.path, 25.0, t_end=25.0)


def _level(status):
    return status.level[0] if isinstance(status.level, bytes) else status.level


def test_node_records_inputs_outputs_and_diagnostics(flight25, tmp_path):
    rig = Rig((('record_path', str(tmp_path / 'rec.mcap')), ('forecast_worker', 'inline')))
    try:
        tap = rig.node.recorder
        assert tap is not None and tap.recorder.pid and tap.recorder.pid != os.getpid()
        fly(rig, flight25, 0, 40)
        rig.node.publish_diagnostics()
        rig.spin_until(lambda: rig.diags)
        published = rig.node.supervisor.published
        bounds_seen = list(rig.bounds)
    finally:
        rig.close()
    messages, report = read_messages(tmp_path / 'rec.mcap')
    assert report.complete and report.finished, report.message
    by_topic = {}
    for m in messages:
        by_topic.setdefault(m.topic, []).append(m)
    assert {'/altitude', '/velocity', '/roll_rate', NS + 'yaw_bounds',
            NS + 'modal_frequencies', '/diagnostics'} <= set(by_topic)
    assert len(by_topic['/velocity']) == len(by_topic['/roll_rate']) == 40
    decoder = MessageDecoder()
    bounds = [decoder.decode(m) for m in by_topic[NS + 'yaw_bounds']]
    assert len(bounds) == published
    assert bounds == bounds_seen   # what the subscriber got, field for field
    for m, b in zip(by_topic[NS + 'yaw_bounds'], bounds):   # log time = output stamp
        assert m.log_time_ns == b.header.stamp.sec * 10**9 + b.header.stamp.nanosec
    assert by_topic['/roll_rate'][0].type_name == 'sensor_msgs/msg/Imu'
    # An input's log time is its receive time on the node clock: here sim time, the
    # /clock of its tick, which is the velocity's stamp.
    for m in by_topic['/velocity']:
        v = decoder.decode(m)
        assert m.log_time_ns == v.header.stamp.sec * 10**9 + v.header.stamp.nanosec
    inputs = {c.topic: c for c in (m.channel for m in messages)}
    assert inputs['/roll_rate'].offered_qos[0]['reliability'] == 'best_effort'
    assert inputs[NS + 'yaw_bounds'].offered_qos[0]['reliability'] == 'reliable'
    with AnyReader([tmp_path / 'rec.mcap']) as reader:   # an independent reader agrees
        assert reader.message_count == len(messages)


def test_without_sim_time_inputs_are_logged_at_system_time(flight25, tmp_path):
    rig = Rig((('record_path', str(tmp_path / 'wall.mcap')), ('use_sim_time', False),
               ('forecast_worker', 'inline')))
    try:
        before = time.time_ns()
        for i in range(10):
            t, h, vx, vy, vz, p = flight25.sample(i)
            ns = int(t * 1e9) + 10**9
            rig.send('altitude', h, ns)
            rig.send('roll_rate', p, ns)
            rig.send('velocity', (vx, vy, vz), ns)
        after = time.time_ns()
    finally:
        rig.close()
    messages, report = read_messages(tmp_path / 'wall.mcap')
    inputs = [m for m in messages if m.topic in ('/altitude', '/roll_rate', '/velocity')]
    assert report.complete and len(inputs) == 30
    assert all(before <= m.log_time_ns <= after for m in inputs)


def test_writer_process_death_is_an_error_and_the_node_keeps_predicting(flight25, tmp_path):
    rig = Rig((('record_path', str(tmp_path / 'dies.mcap')),
               ('forecast_worker', 'inline')))
    try:
        node = rig.node
        fly(rig, flight25, 0, 20)
        assert _level(node.diagnose()) != ERROR, node.diagnose().message
        recorder = node.recorder.recorder
        os.kill(recorder.pid, signal.SIGKILL)
        # Inputs keep coming; the node notices the death when it writes to the pipe
        # or reads EOF on the status stream, and never stops predicting.
        n0 = node.supervisor.published
        i = 20
        end = time.monotonic() + 10.0
        while recorder.ok or i < 30:
            assert time.monotonic() < end, 'the death of the writer was not noticed'
            fly(rig, flight25, i, i + 1)
            i += 1
        fly(rig, flight25, i, i + 5)
        assert node.supervisor.published >= n0 + (i + 5 - 20)   # at least one update a tick
        nd = len(rig.diags)
        node.publish_diagnostics()
        rig.spin_until(lambda: len(rig.diags) > nd)
        status = rig.status()
        assert _level(status) == ERROR, status.message
        assert 'recording failed' in status.message and 'exit status -9' in status.message
        assert 'still predicting' in status.message
        assert rig.bounds[-1].header.stamp.sec * 10**9 + rig.bounds[-1].header.stamp.nanosec \
            == rig.t_ns
    finally:
        rig.close()
    messages, report = read_messages(tmp_path / 'dies.mcap')
    assert not report.complete and report.truncated   # killed: no summary
    assert len([m for m in messages if m.topic == '/roll_rate']) <= 20 + 10


def _count(messages, topic):
    return sum(1 for m in messages if m.topic == topic)


def _writer_children(pid):
    kids = []
    for d in os.listdir('/proc'):
        if not d.isdigit():
            continue
        try:
            with open(f'/proc/{d}/stat') as f:
                ppid = int(f.read().rsplit(')', 1)[1].split()[1])
            with open(f'/proc/{d}/cmdline', 'rb') as f:
                cmd = f.read()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b'writer_process' in cmd:
            kids.append(int(d))
    return kids


def test_node_sigkill_leaves_a_finished_recording(tmp_path):
    path = tmp_path / 'killed_node.mcap'
    exe = REPO / '.venv' / 'bin' / 'yaw_predictor_node'
    proc = subprocess.Popen([str(exe), '--ros-args', '-p', 'stale_timeout:=5.0',
                             '-p', f'record_path:={path}'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = Context()
    rclpy.init(context=ctx)
    drv = rclpy.create_node('kill_test_driver', context=ctx)
    writer = None
    try:
        got = []
        drv.create_subscription(Vector3Stamped, NS + 'yaw_bounds', got.append, 100)
        pa = drv.create_publisher(Float64, 'altitude', qos_profile_sensor_data)
        pv = drv.create_publisher(Vector3Stamped, 'velocity', qos_profile_sensor_data)
        pr = drv.create_publisher(Float64, 'roll_rate', qos_profile_sensor_data)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(drv)
        # (the node starts its writer process after it subscribes)
        wait_for_node_process(ex, drv, proc, (pa, pv, pr), NS + 'yaw_bounds',
                              ready=lambda: _writer_children(proc.pid))
        (writer,) = _writer_children(proc.pid)
        end = time.monotonic() + 30.0
        i = 0
        while len(got) < 30:
            assert time.monotonic() < end, f'{len(got)} outputs'
            v = Vector3Stamped()
            v.header.stamp = drv.get_clock().now().to_msg()
            v.vector.x, v.vector.z = 200.0, 1480.0 - i
            pa.publish(Float64(data=8000.0 + 30.0 * i))
            pr.publish(Float64(data=18.85))
            pv.publish(v)
            ex.spin_once(timeout_sec=0.02)
            i += 1
        # Killed once every output received is in the file (the writer's timed sync):
        # the finished file must then hold at least those.
        n = len(got)
        end = time.monotonic() + 20.0
        while _count(read_messages(path)[0], NS + 'yaw_bounds') < n:
            assert time.monotonic() < end, f'{n} outputs received, not all in the file'
            ex.spin_once(timeout_sec=0.05)
        synced = read_messages(path)[0]
        proc.kill()   # SIGKILL: no shutdown code runs in the node
        proc.wait(timeout=10)
    finally:
        drv.destroy_node()
        rclpy.shutdown(context=ctx)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert writer is not None and _wait_dead(writer, 20.0), 'the writer did not finish'
    messages, report = read_messages(path)
    assert report.complete and report.finished and report.summary_present, report.message
    topics = {m.topic for m in messages}
    assert {'/altitude', '/velocity', '/roll_rate', NS + 'yaw_bounds'} <= topics
    assert _count(messages, NS + 'yaw_bounds') >= n
    # What was on disk before the kill is in the finished file, unchanged and in the same
    # order: a subsequence of it in log-time order. Not its first part: ~/forecast is
    # logged at its snapshot's stamp when the worker finishes, so one written after the
    # read can sort before the read's last messages.
    rest = iter([(m.topic, bytes(m.data)) for m in messages])
    assert all(any(x == y for y in rest) for x in [(m.topic, bytes(m.data)) for m in synced])
    with AnyReader([path]) as reader:   # rosbags needs the summary the writer wrote
        assert reader.message_count == len(messages)
