# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The MCAP recorder and reader, checked on real files read back by independent readers.

rosbags (PyPI, pure Python, its own MCAP parser and its own CDR/msg-definition
parser) and mcap's own reader check what the recorder writes; truncated, damaged and
SIGKILLed files check the reader. No mocks: real rclpy serialization, real files.
"""

import json
import os
from pathlib import Path
import random
import signal
import struct
import subprocess
import sys
import textwrap
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, TwistStamped, Vector3Stamped
from mcap.reader import make_reader, NonSeekingReader
from mcap.records import Chunk
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer as RawMcapWriter
from mcap_ros2.writer import Writer as Ros2McapWriter
import pytest
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as RosbagsReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension
import yaml
from yaw_predictor.io.mcap.reader import (
    bag_info, FlightReader, format_bag_info, MessageDecoder, parse_remap, read_messages,
    RecordingOpenError)
from yaw_predictor.io.mcap.writer import McapRecorder
from yaw_predictor.io.rosbag2 import qos as qos_mod
from yaw_predictor.io.rosbag2 import schemas

REPO = Path(__file__).resolve().parents[2]
T0 = 1_700_000_000_000_000_000
SEP = '=' * 80


def record_message(recorder, topic, msg, log_time_ns):
    """Serialize a ROS 2 message (rclpy) and write it under its own type name."""
    return recorder.write(topic, schemas.type_name_of(msg), serialize_message(msg),
                          log_time_ns)


def _stamp(ns):
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def sample_messages(i, t_ns):
    """Return [(topic, msg)] with one message of every supported type, varied by i."""
    v = Vector3Stamped()
    v.header.stamp = _stamp(t_ns)
    v.header.frame_id = 'base_link'
    v.vector.x, v.vector.y, v.vector.z = 0.1 * i, -0.2 * i, 0.3
    tw = TwistStamped()
    tw.header.stamp = _stamp(t_ns)
    tw.header.frame_id = 'base_link'
    tw.twist.linear.x = 300.0 + i
    tw.twist.angular.x = 12.5
    pt = PointStamped()
    pt.header.stamp = _stamp(t_ns)
    pt.header.frame_id = 'map'
    pt.point.z = 1000.0 - i
    fix = NavSatFix()
    fix.header.stamp = _stamp(t_ns)
    fix.header.frame_id = 'gps'
    fix.status.status = NavSatStatus.STATUS_FIX
    fix.status.service = NavSatStatus.SERVICE_GPS
    fix.latitude, fix.longitude, fix.altitude = 47.0 + 1e-6 * i, 8.5, 1200.0 - i
    fix.position_covariance = [float(k) for k in range(9)]
    fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
    imu = Imu()
    imu.header.stamp = _stamp(t_ns)
    imu.header.frame_id = 'imu'
    imu.orientation.w = 1.0
    imu.angular_velocity.x = 60.0 + 0.01 * i
    imu.linear_acceleration.z = -9.81
    imu.orientation_covariance[0] = -1.0
    arr = Float64MultiArray()
    arr.layout.dim = [MultiArrayDimension(label='state', size=3, stride=3)]
    arr.layout.data_offset = 0
    arr.data = [1.0 * i, 2.5, -3.25]
    diag = DiagnosticArray()
    diag.header.stamp = _stamp(t_ns)
    diag.status = [
        DiagnosticStatus(level=DiagnosticStatus.WARN, name='yaw_predictor: bounds',
                         message='near resonance \u00e9', hardware_id='sim',
                         values=[KeyValue(key='rho', value='%d' % i),
                                 KeyValue(key='k', value='0.5')]),
        DiagnosticStatus(level=DiagnosticStatus.OK, name='recorder', message='ok'),
    ]
    clock = Clock(clock=_stamp(t_ns))
    return [
        ('/roll_rate', Float64(data=60.0 + i)),
        ('/yaw_measured', v), ('/velocity', tw), ('/position', pt), ('/fix', fix),
        ('/imu', imu), ('/yaw_bounds', arr), ('/diagnostics', diag), ('/clock', clock),
    ]


EXPECTED_TYPES = {
    '/roll_rate': 'std_msgs/msg/Float64',
    '/yaw_measured': 'geometry_msgs/msg/Vector3Stamped',
    '/velocity': 'geometry_msgs/msg/TwistStamped',
    '/position': 'geometry_msgs/msg/PointStamped',
    '/fix': 'sensor_msgs/msg/NavSatFix',
    '/imu': 'sensor_msgs/msg/Imu',
    '/yaw_bounds': 'std_msgs/msg/Float64MultiArray',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
}


def record_samples(path, rounds=20, **kwargs):
    """Record `rounds` of every sample type; return (recorder, {topic: [(log, pub, cdr)]})."""
    rec = McapRecorder(path, **kwargs)
    sent = {}
    for i in range(rounds):
        for k, (topic, msg) in enumerate(sample_messages(i, T0 + i * 10**7)):
            log_ns = T0 + i * 10**7 + k * 1000
            pub_ns = log_ns - 500
            # serialize once: rclpy leaves CDR alignment padding uninitialized, so two
            # serializations of one message may differ in those bytes
            cdr = serialize_message(msg)
            assert rec.write(topic, schemas.type_name_of(msg), cdr, log_ns, pub_ns)
            sent.setdefault(topic, []).append((log_ns, pub_ns, cdr))
    status = rec.close()
    assert status.ok and status.state == 'closed', status
    assert status.written == rounds * len(EXPECTED_TYPES)
    return rec, sent


@pytest.fixture(scope='module')
def sample_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('rec') / 'flight.mcap'
    rec, sent = record_samples(path, rounds=20)
    return rec.path, sent


# ------------------------------------------------------------------ the recorded file


def test_rosbags_reads_identical_cdr_bytes(sample_file):
    path, sent = sample_file
    got = {}
    with RosbagsReader(path) as reader:  # a bare .mcap, no metadata.yaml
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            got.setdefault(connection.topic, []).append((timestamp, bytes(raw)))
    assert types == EXPECTED_TYPES
    assert counts == {t: len(v) for t, v in sent.items()}
    for topic, items in sent.items():
        assert got[topic] == [(log_ns, cdr) for log_ns, _pub, cdr in items], topic


def test_rosbags_deserializes_with_embedded_definitions_only(sample_file):
    path, sent = sample_file
    seen = {}
    with AnyReader([Path(path)]) as reader:  # typestore built from the file's schemas
        for connection, _t, raw in reader.messages():
            seen.setdefault(connection.topic, []).append(
                reader.deserialize(raw, connection.msgtype))
    assert set(seen) == set(EXPECTED_TYPES)
    assert [m.data for m in seen['/roll_rate']] == [60.0 + i for i in range(20)]
    diag = seen['/diagnostics'][3]
    assert diag.status[0].values[0].value == '3'
    assert diag.status[0].message == 'near resonance \u00e9'
    assert diag.status[0].level == DiagnosticStatus.WARN[0]
    fix = seen['/fix'][5]
    assert fix.latitude == pytest.approx(47.0 + 5e-6, abs=0)
    assert list(fix.position_covariance) == [float(k) for k in range(9)]
    assert fix.status.service == NavSatStatus.SERVICE_GPS
    arr = seen['/yaw_bounds'][2]
    assert list(arr.data) == [2.0, 2.5, -3.25] and arr.layout.dim[0].label == 'state'
    clock = seen['/clock'][7]
    assert clock.clock.sec * 10**9 + clock.clock.nanosec == T0 + 7 * 10**7
    imu = seen['/imu'][1]
    assert imu.angular_velocity.x == pytest.approx(60.01) and imu.header.frame_id == 'imu'


def test_mcap_summary_statistics_and_indexes(sample_file):
    path, sent = sample_file
    with open(path, 'rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
        order = [(c.topic, m.log_time, m.publish_time, m.data)
                 for _s, c, m in reader.iter_messages()]
    assert header.profile == 'ros2'
    stats = summary.statistics
    assert stats.message_count == 20 * len(EXPECTED_TYPES)
    assert stats.channel_count == len(EXPECTED_TYPES)
    assert stats.chunk_count == len(summary.chunk_indexes) >= 1
    assert stats.message_start_time == T0
    for index in summary.chunk_indexes:
        assert index.message_index_offsets, 'chunk without message indexes'
        assert index.compression == ''
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        schema = summary.schemas[channel.schema_id]
        assert schema.encoding == 'ros2msg'
        assert schema.name == EXPECTED_TYPES[channel.topic]
        assert set(channel.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
    expected = sorted((t, log, pub, cdr) for t, items in sent.items()
                      for log, pub, cdr in items)
    assert sorted(order) == expected
    assert [o[1] for o in order] == sorted(o[1] for o in order)
    rosbag2 = [m for m in metadata if m.name == 'rosbag2']
    assert len(rosbag2) == 2  # at open and on close, as rosbag2 writes it
    final = yaml.safe_load(rosbag2[-1].metadata['serialized_metadata'])
    for key in ('version', 'storage_identifier', 'duration', 'starting_time',
                'message_count', 'topics_with_message_count', 'compression_format',
                'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                'ros_distro'):
        assert key in final, key
    assert final['version'] == 9 and final['storage_identifier'] == 'mcap'
    assert final['message_count'] == stats.message_count
    assert final['relative_file_paths'] == [Path(path).name]
    topics = {t['topic_metadata']['name']: t for t in final['topics_with_message_count']}
    assert topics['/imu']['message_count'] == 20
    imu_meta = topics['/imu']['topic_metadata']
    assert imu_meta['type'] == 'sensor_msgs/msg/Imu'
    assert imu_meta['type_description_hash'].startswith('RIHS01_')
    assert imu_meta['offered_qos_profiles'][0]['reliability'] == 'reliable'


def test_our_reader_matches_what_was_sent(sample_file):
    path, sent = sample_file
    messages, report = read_messages(path)
    assert report.complete and report.finished, report.message
    assert report.message.startswith('file complete: read 180 messages')
    got = {}
    for m in messages:
        got.setdefault(m.topic, []).append((m.log_time_ns, m.publish_time_ns, m.data))
        assert m.type_name == EXPECTED_TYPES[m.topic]
    assert got == sent
    assert [m.log_time_ns for m in messages] == sorted(m.log_time_ns for m in messages)
    decoder = MessageDecoder()
    dynamic = MessageDecoder(prefer_installed=False)
    for m in messages:
        real = decoder.decode(m)
        assert type(real).__name__ == m.type_name.split('/')[-1]
        dyn = dynamic.decode(m)  # decoded from the embedded definition (mcap_ros2)
        if m.topic == '/fix':
            assert dyn.latitude == real.latitude and dyn.header.frame_id == 'gps'
        if m.topic == '/diagnostics':
            assert dyn.status[0].values[1].key == 'k'


def test_record_message_picks_type_and_schema(tmp_path):
    rec = McapRecorder(tmp_path / 'auto.mcap')
    originals = sample_messages(3, T0)
    for k, (topic, msg) in enumerate(originals):
        assert record_message(rec, topic, msg, T0 + k)
    rec.close()
    with AnyReader([Path(rec.path)]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
    assert types == EXPECTED_TYPES
    messages, report = read_messages(rec.path)
    assert report.complete
    decoder = MessageDecoder()
    assert [(m.topic, decoder.decode(m)) for m in messages] == originals


def test_offered_qos_metadata_is_rosbag2_yaml(sample_file, tmp_path):
    path, _ = sample_file
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    keys = ['history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions']
    for channel in summary.channels.values():
        profiles = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert isinstance(profiles, list) and len(profiles) == 1
        assert list(profiles[0]) == keys
        assert profiles[0]['history'] == 'keep_last'
        assert profiles[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
        assert channel.metadata['topic_type_hash'] == schemas.type_hash(
            EXPECTED_TYPES[channel.topic])

    # Byte for byte what a Jazzy-era `ros2 bag record` wrote for a default publisher
    # (mcap list channels of a real recording, /chatter, depth 7).
    real = ('- history: keep_last\n  depth: 7\n  reliability: reliable\n'
            '  durability: volatile\n  deadline:\n    sec: 9223372036\n'
            '    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n'
            '  liveliness: automatic\n  liveliness_lease_duration:\n    sec: 9223372036\n'
            '    nsec: 854775807\n  avoid_ros_namespace_conventions: false')
    assert qos_mod.offered_qos_yaml(qos_mod.OfferedQos(depth=7)) == real
    # the same real recording's hash for std_msgs/msg/String
    assert schemas.type_hash('std_msgs/msg/String') == (
        'RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18')

    # an rclpy profile given per topic is written as offered (sensor data: best effort)
    from rclpy.qos import qos_profile_sensor_data, QoSProfile
    rec = McapRecorder(tmp_path / 'qos.mcap')
    rec.register_topic('/imu', 'sensor_msgs/msg/Imu', qos=qos_profile_sensor_data)
    rec.register_topic('/bounds', 'std_msgs/Float64MultiArray',
                       qos=[QoSProfile(depth=1, lifespan=__import__(
                           'rclpy.duration').duration.Duration(seconds=2))])
    record_message(rec, '/imu', Imu(), T0)
    record_message(rec, '/bounds', Float64MultiArray(), T0 + 1)
    rec.close()
    with FlightReader(rec.path) as reader:
        list(reader.messages())
        by_topic = {c.topic: c for c in reader.channels.values()}
    imu_qos = by_topic['/imu'].offered_qos[0]
    assert imu_qos['reliability'] == 'best_effort' and imu_qos['depth'] == 5
    bounds_qos = by_topic['/bounds'].offered_qos[0]
    assert bounds_qos['lifespan_ns'] == 2 * 10**9 and bounds_qos['depth'] == 1
    # and the older integer form rosbag2 < 9 wrote parses to the same strings
    old = qos_mod.parse_offered_qos_yaml(real.replace('keep_last', '1').replace(
        'reliable', '1').replace('volatile', '2').replace('automatic', '1'))
    assert old == qos_mod.parse_offered_qos_yaml(real)


# ------------------------------------------------------------------ definitions


@pytest.mark.parametrize('type_name, deps', [
    ('diagnostic_msgs/msg/DiagnosticArray',
     ['diagnostic_msgs/DiagnosticStatus', 'diagnostic_msgs/KeyValue', 'std_msgs/Header',
      'builtin_interfaces/Time']),
    ('sensor_msgs/msg/NavSatFix',
     ['sensor_msgs/NavSatStatus', 'std_msgs/Header', 'builtin_interfaces/Time']),
    ('std_msgs/msg/Float64MultiArray',
     ['std_msgs/MultiArrayLayout', 'std_msgs/MultiArrayDimension']),
    ('rosgraph_msgs/msg/Clock', ['builtin_interfaces/Time']),
    ('std_msgs/msg/Float64', []),
])
def test_definitions_have_every_dependency_once(type_name, deps):
    text = schemas.message_definition(type_name)
    lines = text.split('\n')
    headers = [line[len('MSG: '):] for line in lines if line.startswith('MSG: ')]
    assert headers == deps
    assert lines.count(SEP) == len(deps)
    for i, line in enumerate(lines):
        if line.startswith('MSG: '):
            assert lines[i - 1] == SEP and lines[i - 2] == ''  # '\n' + sep + '\nMSG: '
        if set(line) == {'='}:
            assert len(line) == 80
    assert text.startswith(schemas.msg_file_text(type_name).rstrip('\n'))
    # rosbags hashes the text as rosidl did when it installed the type (its .json)
    package, name = type_name.split('/msg/')
    rosidl = json.loads((schemas.share_directory(package) / 'msg' / (name + '.json'))
                        .read_text())
    assert schemas.type_hash(type_name) == next(
        e['hash_string'] for e in rosidl['type_hashes'] if e['type_name'] == type_name)
    assert schemas.definition_hash(type_name, text) == schemas.type_hash(type_name)
    assert schemas.definition_hash(type_name, text + '\nfloat64 extra') != \
        schemas.type_hash(type_name)


def test_definition_layout_matches_a_real_rosbag2_recording():
    # rosbag2's own test bag rosbag2_cpp/test/rosbag2_cpp/bags/only_topics.mcap (written
    # by rosbag2 with libmcap 1.1.0) holds rcl_interfaces/msg/ParameterEvent with its
    # dependency blocks in this order; only the comments of Time.msg changed since.
    text = schemas.message_definition('rcl_interfaces/msg/ParameterEvent')
    headers = [line for line in text.split('\n') if line.startswith('MSG: ')]
    assert headers == ['MSG: builtin_interfaces/Time', 'MSG: rcl_interfaces/Parameter',
                       'MSG: rcl_interfaces/ParameterValue']
    assert text.startswith('# This message contains a parameter event.\n')
    assert '\n\n' + SEP + '\nMSG: rcl_interfaces/Parameter\n' in text


def test_type_names_and_errors():
    assert schemas.type_name_of(Float64()) == 'std_msgs/msg/Float64'
    assert schemas.type_name_of(DiagnosticArray) == 'diagnostic_msgs/msg/DiagnosticArray'
    assert schemas.full_type_name('std_msgs/Header') == 'std_msgs/msg/Header'
    with pytest.raises(ValueError, match='pkg/msg/Type'):
        schemas.split_type_name('Header')
    with pytest.raises(schemas.DefinitionNotFoundError, match='no_such_msgs'):
        schemas.message_definition('no_such_msgs/msg/Thing')
    assert schemas.type_hash('no_such_msgs/msg/Thing') is None
    with pytest.raises(ValueError):
        schemas.type_name_of(object())


def test_unknown_type_is_recorded_without_definition(tmp_path):
    rec = McapRecorder(tmp_path / 'x.mcap')
    assert rec.write('/custom', 'no_such_msgs/msg/Thing', b'\x00\x01\x00\x00', T0)
    status = rec.close()
    assert status.ok and status.written == 1
    assert any('no_such_msgs/msg/Thing' in w for w in status.warnings)
    messages, report = read_messages(rec.path)
    assert report.complete and messages[0].channel.schema_encoding == ''
    with pytest.raises(ValueError, match='not installed'):
        MessageDecoder().decode(messages[0])


# ------------------------------------------------------------------ file names


def test_never_overwrites(tmp_path):
    target = tmp_path / 'flight.mcap'
    first, _ = record_samples(target, rounds=2)
    before = target.read_bytes()
    second, _ = record_samples(target, rounds=3)
    assert first.path == target
    assert second.path == tmp_path / 'flight_1.mcap'
    assert target.read_bytes() == before
    assert read_messages(first.path)[1].messages_read == 18
    assert read_messages(second.path)[1].messages_read == 27
    other = tmp_path / 'notes.mcap'
    other.write_text('not mine')
    third = McapRecorder(other)
    third.close()
    assert other.read_text() == 'not mine' and third.path.name == 'notes_1.mcap'


def test_split_by_size_and_duration(tmp_path):
    rec = McapRecorder(tmp_path / 'long.mcap', split_bytes=20000, chunk_size=4096,
                       flush_period=0.01)
    n = 3000
    for i in range(n):
        rec.write('/roll_rate', 'std_msgs/msg/Float64',
                  serialize_message(Float64(data=float(i))), T0 + i * 10**6)
        if i % 300 == 0:
            rec.flush()  # the size check runs at each flush
    rec.close()
    paths = rec.paths
    assert len(paths) >= 3 and paths[1].name == 'long_part2.mcap'
    values = []
    for p in paths:
        with RosbagsReader(p) as reader:
            values += [struct.unpack('<d', bytes(raw)[4:])[0]
                       for _c, _t, raw in reader.messages()]
    assert values == [float(i) for i in range(n)]

    rec = McapRecorder(tmp_path / 'span.mcap', split_duration_s=1.0)
    for i in range(35):  # 3.4 s of log time at 10 Hz
        record_message(rec, '/roll_rate', Float64(data=float(i)), T0 + i * 10**8)
    rec.close()
    spans = [bag_info(p) for p in rec.paths]
    assert [s.message_count for s in spans] == [10, 10, 10, 5]
    assert all(s.duration_s < 1.0 for s in spans)


# ------------------------------------------------------------------ failures


def test_unwritable_path_is_an_error_state_not_an_exception(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('x')
    for bad in (blocker / 'flight.mcap', Path('/proc/yaw_predictor_test/flight.mcap')):
        rec = McapRecorder(bad)
        assert not rec.ok and rec.error and str(bad) in rec.error
        assert rec.write('/roll_rate', 'std_msgs/msg/Float64', b'\x00\x01\x00\x00', T0) \
            is False
        assert record_message(rec, '/roll_rate', Float64(), T0) is False
        status = rec.close()
        assert status.state == 'error' and status.dropped == 2 and status.written == 0
        rec.close()  # twice is fine
    assert not (blocker / 'flight.mcap').exists()


def test_disk_full_is_an_error_state(tmp_path):
    # A file size limit makes writes fail like a full disk (EFBIG instead of ENOSPC),
    # in a child process so the limit stays there.
    script = textwrap.dedent("""
        import json, resource, signal, sys
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (150000, resource.RLIM_INFINITY))
        from rclpy.serialization import serialize_message
        from std_msgs.msg import Float64
        from yaw_predictor.io.mcap.writer import McapRecorder
        rec = McapRecorder(sys.argv[1], chunk_size=16384, flush_period=0.05)
        raised = None
        try:
            for i in range(20000):
                rec.write('/roll_rate', 'std_msgs/msg/Float64',
                          serialize_message(Float64(data=float(i))), 10**18 + i * 10**6)
                if i % 500 == 0:
                    rec.flush()
        except Exception as err:
            raised = repr(err)
        s = rec.close()
        print(json.dumps({'raised': raised, 'state': s.state, 'error': s.error,
                          'written': s.written, 'dropped': s.dropped, 'path': s.path}))
    """)
    out = subprocess.run([sys.executable, '-c', script, str(tmp_path / 'full.mcap')],
                         capture_output=True, text=True, timeout=60, cwd=REPO)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result['raised'] is None
    assert result['state'] == 'error' and 'File too large' in result['error'], result
    assert result['written'] > 0 and result['dropped'] > 0
    assert result['written'] + result['dropped'] == 20000
    messages, report = read_messages(result['path'])
    assert not report.complete and 0 < len(messages) <= result['written']
    assert [struct.unpack('<d', m.data[4:])[0] for m in messages] == \
        [float(i) for i in range(len(messages))]


def test_bad_messages_are_rejected_and_recording_goes_on(tmp_path):
    rec = McapRecorder(tmp_path / 'bad.mcap')
    assert rec.write('/a', 'std_msgs/msg/Float64', 'not bytes', T0)
    assert rec.write('/a', 'std_msgs/msg/Float64', b'\x00\x01\x00\x00' + bytes(8), -5)
    assert rec.write('/a', 'std_msgs/msg/Float64', b'\x00\x01\x00\x00' + bytes(8), 1.5)
    assert rec.write('/a', 'Float64', b'\x00\x01\x00\x00' + bytes(8), T0)
    assert rec.write('/a', 'std_msgs/msg/Float64', b'\x00\x01\x00\x00' + bytes(8), T0)
    status = rec.close()
    assert status.ok and status.rejected == 4 and status.written == 1
    assert not rec.write('/a', 'std_msgs/msg/Float64', b'', T0)  # closed: dropped
    assert rec.status().dropped == 1
    with RosbagsReader(rec.path) as reader:
        assert reader.message_count == 1


# ------------------------------------------------------------------ flushing


def test_flush_makes_an_open_file_readable(tmp_path):
    rec = McapRecorder(tmp_path / 'live.mcap')
    for i in range(100):
        record_message(rec, '/roll_rate', Float64(data=float(i)), T0 + i)
    assert rec.flush()
    messages, report = read_messages(rec.path)  # still being written: no summary yet
    assert len(messages) == 100 and report.truncated and not report.summary_present
    assert 'summary missing' in report.message
    record_message(rec, '/roll_rate', Float64(data=100.0), T0 + 100)
    rec.close()
    assert read_messages(rec.path)[1].messages_read == 101


# ------------------------------------------------------------------ timed syncs


def test_poll_syncs_when_the_flush_period_is_up(tmp_path):
    rec = McapRecorder(tmp_path / 'poll.mcap', flush_period=0.05)
    assert rec.poll() is None   # nothing written: nothing due
    for i in range(50):
        record_message(rec, '/roll_rate', Float64(data=float(i)), T0 + i)
    start = time.monotonic()
    left = rec.poll()
    assert left is not None and 0 < left <= 0.05
    assert read_messages(rec.path)[0] == []   # the chunk is still open
    end = start + left + 5.0
    while (due := rec.poll()) is not None:   # syncs once the period is up, not before
        assert read_messages(rec.path)[0] == [] and time.monotonic() < end
        time.sleep(min(due, 0.01))
    assert time.monotonic() - start >= left   # synced now, not before
    assert rec.status().flushes == 1
    messages, report = read_messages(rec.path)
    assert len(messages) == 50 and not report.summary_present
    assert rec.flush() and rec.close().state == 'closed'
    assert not rec.flush() and rec.write('/roll_rate', 'std_msgs/msg/Float64', b'', T0) \
        is False
    assert read_messages(rec.path)[1].messages_read == 50


def test_split_and_bad_messages(tmp_path):
    rec = McapRecorder(tmp_path / 'span.mcap', split_duration_s=1.0)
    for i in range(35):
        record_message(rec, '/roll_rate', Float64(data=float(i)), T0 + i * 10**8)
    assert rec.write('/a', 'std_msgs/msg/Float64', 'not bytes', T0)
    assert rec.close().rejected == 1
    assert [bag_info(p).message_count for p in rec.paths] == [10, 10, 10, 5]


def test_write_trusted_writes_what_write_writes(tmp_path):
    # The writer process's path: no argument checks, the same file content; it still
    # splits, refuses a malformed type name, and drops once closed.
    a = McapRecorder(tmp_path / 'checked.mcap', split_duration_s=1.0)
    b = McapRecorder(tmp_path / 'trusted.mcap', split_duration_s=1.0)
    key = ('/roll_rate', 'std_msgs/msg/Float64')
    for i in range(25):
        data = serialize_message(Float64(data=float(i)))
        assert a.write(*key, data, T0 + i * 10**8, T0 + i)
        assert b.write_trusted(key, memoryview(data), T0 + i * 10**8, T0 + i)
    assert b.write_trusted(('/x', 'no_such_type'), b'', T0, T0)   # taken, then rejected
    sa, sb = a.close(), b.close()
    assert (sb.written, sb.rejected, sb.dropped) == (sa.written, sa.rejected + 1, 0) \
        == (25, 1, 0)
    assert [bag_info(p).message_count for p in b.paths] == [10, 10, 5]

    def content(path):
        return [(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns)
                for m in read_messages(path)[0]]
    for pa, pb in zip(a.paths, b.paths):
        assert content(pa) == content(pb) != []
    assert b.write_trusted(key, b'', T0, T0) is False and b.status().dropped == 1


# ------------------------------------------------------------------ crash safety

CRASH_AFTER = 2700   # messages written before the crash (2.7 s)
CRASH_CHILD = f'CRASH_AFTER = {CRASH_AFTER}\n' + textwrap.dedent("""
    import sys, time
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64
    from yaw_predictor.io.mcap.writer import McapRecorder
    rec = McapRecorder(sys.argv[1])
    print(rec.path, flush=True)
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


def test_sigkill_loses_at_most_the_documented_bound(tmp_path):
    proc = subprocess.Popen([sys.executable, '-c', CRASH_CHILD, str(tmp_path / 'crash.mcap')],
                            stdout=subprocess.PIPE, text=True, cwd=REPO)
    try:
        path = Path(proc.stdout.readline().strip())
        # Killed once it has written CRASH_AFTER messages (EOF: it died first).
        assert proc.stdout.readline().split() == ['written', str(CRASH_AFTER)]
        kill_ns = time.time_ns()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    messages, report = read_messages(path)
    assert report.truncated and not report.summary_present, report.message
    assert not report.damaged and report.chunks_skipped == 0
    values = [struct.unpack('<d', m.data[4:])[0] for m in messages]
    assert values == [float(i) for i in range(len(values))]  # a gap-free prefix
    loss_s = (kill_ns - messages[-1].log_time_ns) * 1e-9
    print('SIGKILL after %.1f s at ~1 kHz: recovered %d messages in %d chunks, last one '
          '%.3f s before the kill (bound 1 s); %s'
          % ((kill_ns - messages[0].log_time_ns) * 1e-9, len(messages), report.chunks_read,
             loss_s, report.message))
    assert len(messages) > 1500
    assert 0 <= loss_s <= 1.0  # every message logged more than 1 s before the kill is there

    # mcap's own stream reader reads the same messages, then stops at the cut
    with open(path, 'rb') as f:
        theirs = []
        with pytest.raises(Exception):
            for _s, _c, m in NonSeekingReader(f).iter_messages(log_time_order=False):
                theirs.append(m.data)
    assert theirs == [m.data for m in messages]
    # rosbags needs the footer: it refuses the file with an error, it does not crash
    from rosbags.rosbag2 import ReaderError
    with pytest.raises(ReaderError):
        with RosbagsReader(path) as reader:
            list(reader.messages())


# ------------------------------------------------------------------ damaged files


@pytest.fixture(scope='module')
def chunked_file(tmp_path_factory):
    """Return (bytes, [(chunk_start, chunk_end, [(topic, log, data)])]) of an intact file."""
    path = tmp_path_factory.mktemp('cut') / 'chunked.mcap'
    rec = McapRecorder(path, chunk_size=4096)
    for i in range(400):
        for topic, msg in sample_messages(i, T0 + i * 10**6)[:3]:
            record_message(rec, topic, msg, T0 + i * 10**6)
    rec.close()
    blob = Path(rec.path).read_bytes()
    chunks = []
    with open(rec.path, 'rb') as f:
        summary = make_reader(f).get_summary()
        topics = {c.id: c.topic for c in summary.channels.values()}
        for index in summary.chunk_indexes:
            f.seek(index.chunk_start_offset + 9)
            from mcap.data_stream import ReadDataStream
            chunk = Chunk.read(ReadDataStream(f))
            msgs = [(topics[r.channel_id], r.log_time, r.data)
                    for r in breakup_chunk(chunk) if hasattr(r, 'log_time')]
            chunks.append((index.chunk_start_offset,
                           index.chunk_start_offset + index.chunk_length, msgs))
    assert len(chunks) >= 20
    return blob, chunks, summary


def _cut_offsets(blob, chunks):
    size = len(blob)
    rng = random.Random(20260501)
    first_chunk = chunks[0][0]
    special = [0, 1, 7, 8, 9, 16, first_chunk - 3, first_chunk, first_chunk + 5,
               chunks[0][1], chunks[0][1] + 3, chunks[5][1] - 1, chunks[5][1],
               chunks[-1][1], chunks[-1][1] + 20, size - 37, size - 30, size - 9, size - 1]
    summary_like = [rng.randrange(chunks[-1][1], size) for _ in range(4)]
    inside = [rng.randrange(first_chunk, chunks[-1][1]) for _ in range(14)]
    return sorted(set(special + summary_like + inside))


def test_cuts_at_any_offset_yield_every_complete_chunk(chunked_file, tmp_path):
    blob, chunks, _summary = chunked_file
    offsets = _cut_offsets(blob, chunks)
    assert len(offsets) >= 30
    for cut in offsets:
        path = tmp_path / ('cut_%d.mcap' % cut)
        path.write_bytes(blob[:cut])
        with FlightReader(path) as reader:
            got = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
            report = reader.report
        expected = sorted((m for start, end, msgs in chunks if end <= cut for m in msgs),
                          key=lambda m: m[1])
        assert got == expected, 'cut at %d: %s' % (cut, report.message)
        assert report.truncated, cut
        assert report.chunks_read == sum(1 for _s, end, _m in chunks if end <= cut)
        assert ('file truncated at byte' in report.message) or cut < 8, report.message
        path.unlink()


def test_corruption_inside_a_chunk_skips_only_that_chunk(chunked_file, tmp_path):
    blob, chunks, _summary = chunked_file
    start, end, lost = chunks[7]
    bad = bytearray(blob)
    for k in range(end - 40, end - 30):
        bad[k] ^= 0xFF  # message bytes: the chunk CRC catches it
    path = tmp_path / 'flipped.mcap'
    path.write_bytes(bytes(bad))
    messages, report = read_messages(path)
    assert report.damaged and report.chunks_skipped == 1 and not report.complete
    assert '1 damaged chunks skipped' in report.message
    expected = sorted((m for k, (_s, _e, msgs) in enumerate(chunks) if k != 7 for m in msgs),
                      key=lambda m: m[1])
    assert [(m.topic, m.log_time_ns, m.data) for m in messages] == expected


def test_broken_record_framing_recovers_later_chunks_from_the_summary(chunked_file, tmp_path):
    blob, chunks, _summary = chunked_file
    start, _end, _lost = chunks[4]
    bad = bytearray(blob)
    bad[start] = 0x55  # an opcode that does not exist: the linear scan must stop here
    bad[start + 1:start + 9] = struct.pack('<Q', 2**62)
    path = tmp_path / 'framing.mcap'
    path.write_bytes(bytes(bad))
    messages, report = read_messages(path)
    assert report.damaged and report.damage_offset == start and report.summary_present
    expected = sorted((m for k, (_s, _e, msgs) in enumerate(chunks) if k != 4 for m in msgs),
                      key=lambda m: m[1])
    assert [(m.topic, m.log_time_ns, m.data) for m in messages] == expected
    assert 'file damaged at byte %d' % start in report.message


def test_not_an_mcap_file_and_missing_files(tmp_path):
    text = tmp_path / 'notes.mcap'
    text.write_text('hello, not a recording\n' * 10)
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    for path, words in ((text, 'not an MCAP file'), (empty, 'truncated at byte 0')):
        messages, report = read_messages(path)
        assert messages == [] and words in report.message
    with pytest.raises(RecordingOpenError, match='cannot open'):
        FlightReader(tmp_path / 'missing.mcap')
    with pytest.raises(RecordingOpenError, match='directory'):
        FlightReader(tmp_path)


# ------------------------------------------------------------------ foreign files


def test_reads_foreign_files_in_log_time_order(tmp_path):
    # mcap-ros2-support's writer: zstd chunks, no QoS metadata, its own library string
    path = tmp_path / 'foreign.mcap'
    with open(path, 'wb') as f:
        writer = Ros2McapWriter(f, chunk_size=2048)
        schema = writer.register_msgdef('std_msgs/msg/Float64', 'float64 data')
        rng = random.Random(3)
        times = [T0 + rng.randrange(0, 10**9) for _ in range(500)]  # out of order
        for k, t in enumerate(times):
            writer.write_message('/vehicle/p', schema, {'data': float(k)}, log_time=t,
                                 publish_time=t)
        writer.finish()
    with open(path, 'rb') as f:
        reference = [(c.topic, m.log_time, m.data)
                     for _s, c, m in make_reader(f).iter_messages(log_time_order=True)]
    with FlightReader(path, remap=['/vehicle/p:=/roll_rate']) as reader:
        got = [(m.topic, m.log_time_ns, m.data) for m in reader.messages()]
        assert reader.report.complete
    assert [g[1:] for g in got] == [r[1:] for r in reference]
    assert {g[0] for g in got} == {'/roll_rate'}
    first = read_messages(path, remap={'/vehicle/p': '/roll_rate'})[0][0]
    assert first.channel.original_topic == '/vehicle/p' and first.channel.offered_qos == []
    assert MessageDecoder().decode(first).data == float(times.index(first.log_time_ns))

    # no chunks at all (a rosbag2 'fastwrite'-style file): top-level messages
    flat = tmp_path / 'flat.mcap'
    with open(flat, 'wb') as f:
        writer = RawMcapWriter(f, use_chunking=False, compression=CompressionType.NONE)
        writer.start(profile='ros2', library='test')
        sid = writer.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data\n')
        cid = writer.register_channel('/roll_rate', 'cdr', sid)
        for k in (3, 1, 2, 0):
            writer.add_message(cid, T0 + k, serialize_message(Float64(data=float(k))), T0 + k)
        writer.finish()
    messages, report = read_messages(flat)
    assert report.complete
    assert [MessageDecoder().decode(m).data for m in messages] == [0.0, 1.0, 2.0, 3.0]


def test_topic_filter_remap_and_info(sample_file):
    path, sent = sample_file
    with FlightReader(path, remap=parse_remap(['/velocity:=/v']),
                      topics=['/v', '/roll_rate']) as reader:
        topics = {m.topic for m in reader.messages()}
        assert reader.report.complete
    assert topics == {'/v', '/roll_rate'}
    with pytest.raises(ValueError, match='from:=to'):
        parse_remap(['/a=/b'])
    info = bag_info(path)
    assert info.message_count == 180 and info.chunk_count >= 1
    assert {t.topic: t.count for t in info.topics} == {t: 20 for t in EXPECTED_TYPES}
    assert info.duration_s == pytest.approx((19 * 10**7 + 8000) * 1e-9)
    text = format_bag_info(info)
    assert 'Topic: /imu | Type: sensor_msgs/msg/Imu | Count: 20 | Serialization Format: cdr' \
        in text
    assert 'Messages:          180' in text and 'file complete' in text


def _block_messages(path, **kwargs):
    """Return (sorted [(channel, log ns, bytes)] from message_blocks, report)."""
    out = []
    with FlightReader(path, **kwargs) as reader:
        for b in reader.message_blocks():
            out += [(int(c), int(t), b.records[s:s + n].tobytes())
                    for c, t, s, n in zip(b.channel, b.log_time, b.start, b.length)]
        return sorted(out), reader.report


def test_message_blocks_hold_what_messages_yields(chunked_file, sample_file, tmp_path):
    # The bulk path (replay's) reads the chunks through their message indexes; on an
    # intact, a cut and a damaged file it gives the messages and the report of messages().
    blob, chunks, _summary = chunked_file
    flipped = bytearray(blob)
    flipped[chunks[3][1] - 35] ^= 0xFF
    cases = {'intact': blob, 'cut': blob[:chunks[9][1] + 100], 'flipped': bytes(flipped)}
    for name, data in cases.items():
        path = tmp_path / (name + '.mcap')
        path.write_bytes(data)
        ours, report = _block_messages(path)
        messages, expected = read_messages(path)
        assert ours == sorted((m.channel.id, m.log_time_ns, m.data) for m in messages), name
        assert len(ours) > 0 and report.message == expected.message, name
    assert 'truncated' in read_messages(tmp_path / 'cut.mcap')[1].message
    assert read_messages(tmp_path / 'flipped.mcap')[1].chunks_skipped == 1
    # a topic filter applies to the blocks too
    ours, report = _block_messages(sample_file[0], topics=['/imu'])
    assert len(ours) == 20 and report.messages_read == 20
