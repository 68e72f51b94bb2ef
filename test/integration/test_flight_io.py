# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Replay's CDR codecs (flight_io, io/messages.py's table) against rclpy's (de)serializer."""

from geometry_msgs.msg import PointStamped, TwistStamped, Vector3Stamped
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, NavSatFix
from std_msgs.msg import Float64

from yaw_predictor.flight.simulation import SimulatedFlight, SimulationConfig
from yaw_predictor.io import flight_io
from yaw_predictor.io.messages import TYPES
from yaw_predictor.io.series import TopicSeries

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
frame = st.text(alphabet='abcdefghijklmnopqrstuvwxyz_/', max_size=13)
stamp = st.tuples(st.integers(0, 2**31 - 1), st.integers(0, 999_999_999))


def _type_name(name):
    pkg = {'Float64': 'std_msgs', 'NavSatFix': 'sensor_msgs', 'Imu': 'sensor_msgs'}.get(
        name, 'geometry_msgs')
    return f'{pkg}/msg/{name}'


def _dec(name, msg, width=3):
    return TYPES[_type_name(name)].decode(serialize_message(msg), width)


def _header(msg, t, frame_id):
    msg.header.stamp.sec, msg.header.stamp.nanosec = t
    msg.header.frame_id = frame_id
    return t[0] * 1_000_000_000 + t[1]


@settings(max_examples=60, deadline=None)
@given(finite, finite, finite, stamp, frame)
def test_decoders_match_rclpy_layouts(x, y, z, t, frame_id):
    """Every supported input type decodes to the fields rclpy serialized."""
    v3 = Vector3Stamped()
    ts = _header(v3, t, frame_id)
    v3.vector.x, v3.vector.y, v3.vector.z = x, y, z
    assert _dec('Vector3Stamped', v3) == (ts, (x, y, z))
    tw = TwistStamped()
    _header(tw, t, frame_id)
    tw.twist.linear.x, tw.twist.linear.y, tw.twist.linear.z = x, y, z
    tw.twist.angular.x = 1.5
    assert _dec('TwistStamped', tw) == (ts, (x, y, z))
    nav = NavSatFix()
    _header(nav, t, frame_id)
    nav.status.status, nav.status.service = 0, 3
    nav.latitude, nav.longitude, nav.altitude = y, z, x
    assert _dec('NavSatFix', nav) == (ts, (x,))
    pt = PointStamped()
    _header(pt, t, frame_id)
    pt.point.x, pt.point.y, pt.point.z = y, y, x
    assert _dec('PointStamped', pt) == (ts, (x,))
    imu = Imu()
    _header(imu, t, frame_id)
    imu.orientation.w = 0.5
    imu.orientation_covariance[8] = 7.0
    imu.angular_velocity.x, imu.angular_velocity.y = x, y
    assert _dec('Imu', imu) == (ts, (x,))
    assert _dec('Float64', Float64(data=x)) == (0, (x,))


@settings(max_examples=60, deadline=None)
@given(finite, finite, finite, st.integers(0, 2**62), frame)
def test_encoders_match_rclpy(x, y, z, ns, frame_id):
    v3 = Vector3Stamped()
    v3.header.stamp.sec, v3.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    if v3.header.stamp.sec >= 2**31:
        return
    v3.header.frame_id = frame_id
    v3.vector.x, v3.vector.y, v3.vector.z = x, y, z
    # rclpy leaves whatever was in memory in CDR padding bytes, so compare by decoding
    # with rclpy, and the bytes outside the padding.
    ours = flight_io.encode_vector3_stamped(ns, frame_id, x, y, z)
    assert deserialize_message(ours, Vector3Stamped) == v3
    theirs = serialize_message(v3)
    assert len(ours) == len(theirs) and ours[-24:] == theirs[-24:]
    assert flight_io.encode_float64(x) == serialize_message(Float64(data=x))


def test_write_then_read_round_trip(tmp_path):
    """A flight written to MCAP reads back sample for sample, and never overwrites."""
    t = np.arange(0.0, 2.0, 0.01)
    series = {'altitude': TopicSeries(t[::5], (1000 + 900 * t[::5])[:, None]),
              'velocity': TopicSeries(t, np.stack([0 * t, 10 + t, 900 + 0 * t], 1)),
              'roll_rate': TopicSeries(t, (18.0 - t)[:, None]),
              'yaw_measured': TopicSeries(t, np.stack([np.sin(t), np.cos(t)], 1) * 1e-2)}
    flight = SimulatedFlight(series=series, config=SimulationConfig(start_stamp_s=50.0),
                             duration_s=2.0, truth_time=t, truth_xi=None)
    p1 = flight_io.write_flight(flight, tmp_path / 'f.mcap')
    p2 = flight_io.write_flight(flight, tmp_path / 'f.mcap')
    assert p1 != p2 and p1.exists() and p2.exists()
    back, report = flight_io.read_flight(p1)
    assert report.complete
    for key, ser in series.items():
        np.testing.assert_allclose(back[key].time, ser.time + 50.0, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(back[key].values, ser.values)
    # Remapping a foreign topic name onto ours.
    back2, _ = flight_io.read_flight(p1, remap=['/roll_rate:=/spin'])
    assert 'roll_rate' not in back2 and len(back2['velocity'].time) == len(t)


def test_unsupported_type_is_refused(tmp_path):
    from yaw_predictor.errors import InputError
    from yaw_predictor.io.mcap.writer import McapRecorder
    from std_msgs.msg import String
    rec = McapRecorder(tmp_path / 'x.mcap')
    rec.write('/altitude', 'std_msgs/msg/String', serialize_message(String(data='hi')), 1, 1)
    rec.close()
    with pytest.raises(InputError, match='std_msgs/msg/String'):
        flight_io.read_flight(tmp_path / 'x.mcap')


def _rows(blobs):
    """Return same-size messages as the (n, size) uint8 rows read_flight decodes."""
    return np.frombuffer(b''.join(blobs), np.uint8).reshape(len(blobs), -1)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.tuples(finite, finite, finite), min_size=1, max_size=20), frame)
def test_bulk_decode_equals_scalar_decode(rows, frame_id):
    """The numpy group decoder reads exactly what the scalar decoder reads."""
    for type_name, cls in (('geometry_msgs/msg/TwistStamped', TwistStamped),
                           ('sensor_msgs/msg/Imu', Imu), ('sensor_msgs/msg/NavSatFix',
                                                          NavSatFix),
                           ('geometry_msgs/msg/PointStamped', PointStamped)):
        blobs = []
        for i, (x, y, z) in enumerate(rows):
            m = cls()
            m.header.stamp.sec = i
            m.header.frame_id = frame_id
            if cls is TwistStamped:
                m.twist.linear.x, m.twist.linear.y, m.twist.linear.z = x, y, z
            elif cls is Imu:
                m.angular_velocity.x = x
            elif cls is NavSatFix:
                m.altitude = x
                m.status.status = -1 if i % 3 == 0 else 0   # no fix: refused (NaN)
            else:
                m.point.z = x
            blobs.append(serialize_message(m))
        width = 3 if cls is TwistStamped else 1
        t, vals = TYPES[type_name].decode_rows(_rows(blobs), width)
        for i, b in enumerate(blobs):
            ns, v = TYPES[type_name].decode(b, width)
            assert t[i] == ns // 10**9 + ns % 10**9 * 1e-9
            assert np.array_equal(vals[i], v, equal_nan=True)
    # Float64 has no header: its 12 bytes are decoded in bulk too, timed by log time.
    blobs = [serialize_message(Float64(data=x)) for x, _y, _z in rows]
    log_ns = np.arange(len(blobs), dtype=np.int64) * 999_999_937 + 10**12
    t, vals = flight_io._decode_group('std_msgs/msg/Float64', _rows(blobs), log_ns, 1)
    assert list(vals[:, 0]) == [x for x, _y, _z in rows]
    assert list(t) == [ln // 10**9 + ln % 10**9 * 1e-9 for ln in log_ns.tolist()]


def test_records_are_in_time_order():
    t = np.arange(0.0, 1.0, 0.1)
    series = {'altitude': TopicSeries(t[::2], t[::2, None]),
              'roll_rate': TopicSeries(t + 0.05, t[:, None])}
    flight = SimulatedFlight(series=series, config=SimulationConfig(start_stamp_s=0.0),
                             duration_s=1.0, truth_time=t, truth_xi=None)
    stamps = [r[0] for r in flight_io.flight_records(flight)]
    assert stamps == sorted(stamps) and len(stamps) == 15
