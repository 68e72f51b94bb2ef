# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The one message-type table (io/messages.py) against rclpy, and live against replay.

Every adapter reads its value and stamp from CDR bytes (the node's raw
subscriptions); rclpy serializes random messages with frame ids of every length mod 8
(the field offsets move with it), and the adapter's value from the bytes must equal
its value from the message object rclpy deserializes from the same bytes. Then the
same samples go through the node's decoding and through replay's (an MCAP file read
by read_flight): both refuse and accept the same ones.
"""

import math
import random
import struct

from geometry_msgs.msg import PointStamped, TwistStamped, Vector3Stamped
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import Float64

from yaw_predictor.io.flight_io import read_flight
from yaw_predictor.io.mcap.writer import McapRecorder
from yaw_predictor.io.messages import ADAPTERS, stamp_ns, TOPICS, TYPES

CASES = [(topic, type_name) for topic, table in ADAPTERS.items() for type_name in table]


def _random_message(cls, rnd, frame):
    m = cls()
    if hasattr(m, 'header'):
        m.header.stamp.sec = rnd.randint(0, 2**31 - 1)
        m.header.stamp.nanosec = rnd.randint(0, 999_999_999)
        m.header.frame_id = frame
    u = lambda: rnd.uniform(-1e4, 1e4)  # noqa: E731
    if cls is Float64:
        m.data = u()
    elif cls is Vector3Stamped:
        m.vector.x, m.vector.y, m.vector.z = u(), u(), u()
    elif cls is TwistStamped:
        m.twist.linear.x, m.twist.linear.y, m.twist.linear.z = u(), u(), u()
        m.twist.angular.x = u()
    elif cls is PointStamped:
        m.point.x, m.point.y, m.point.z = u(), u(), u()
    elif cls is NavSatFix:
        m.status.status = rnd.choice([-1, 0, 1, 2])
        m.status.service = rnd.randint(0, 15)
        m.latitude, m.longitude, m.altitude = u(), u(), u()
        m.position_covariance = [u() for _ in range(9)]
    elif cls is Imu:
        m.orientation.w = u()
        m.orientation_covariance = [u() for _ in range(9)]
        m.angular_velocity.x, m.angular_velocity.y = u(), u()
        m.linear_acceleration.z = u()
    return m


def _same(a, b):
    if isinstance(a, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.mark.parametrize('topic,type_name', CASES)
def test_decode_matches_rclpy(topic, type_name):
    ad = ADAPTERS[topic][type_name]
    rnd = random.Random(hash((topic, type_name)) & 0xffff)
    for k in range(40):
        frame = 'f' * (k % 11)   # every alignment of what follows the frame id
        data = serialize_message(_random_message(ad.msg_class, rnd, frame))
        ns, value = ad.decode(data)
        msg = deserialize_message(data, ad.msg_class)
        width = TOPICS[topic].width
        ns_msg, fields = TYPES[type_name].decode_message(msg, width)
        assert ns == ns_msg == (stamp_ns(msg) if ad.has_header else 0)
        expected = fields[0] if width == 1 else fields
        assert _same(value, expected), (value, expected)


def test_navsatfix_without_a_fix_is_nan():
    ad = ADAPTERS['altitude']['sensor_msgs/msg/NavSatFix']
    m = NavSatFix(altitude=1200.0)
    m.header.frame_id = 'gps'
    m.status.status = NavSatStatus.STATUS_NO_FIX
    assert math.isnan(ad.decode(serialize_message(m))[1])
    m.status.status = NavSatStatus.STATUS_FIX
    assert ad.decode(serialize_message(m))[1] == 1200.0


@pytest.mark.parametrize('topic,type_name', CASES)
def test_short_bytes_are_a_clear_error(topic, type_name):
    # Only the fields used are read: bytes cut anywhere before the end of the last
    # of them are refused (DDS delivers whole samples; this is a raw publisher's bug).
    ad = ADAPTERS[topic][type_name]
    data = serialize_message(_random_message(ad.msg_class, random.Random(1), 'base_link'))
    fields = TYPES[type_name].offsets
    end = 12 if fields is None else max(fields(len('base_link') + 1)[:TOPICS[topic].width]) + 8
    for cut in (0, 3, 4, 11, end // 2, end - 1):
        with pytest.raises(ValueError, match='bytes are not a'):
            ad.decode(data[:cut])
    ad.decode(data[:end])


def test_big_endian_cdr_goes_to_rclpy():
    # Encapsulation 00 00 is big-endian CDR: not read by offsets, but by rclpy.
    ad = ADAPTERS['roll_rate']['std_msgs/msg/Float64']
    ns, value = ad.decode(b'\x00\x00\x00\x00' + struct.pack('>d', 61.5))
    assert (ns, value) == (0, 61.5)


def _node_accepts(ad, data):
    """Return the value the node takes from these bytes, or None where it refuses them."""
    try:
        _ns, value = ad.decode(data)
    except ValueError:
        return None   # a malformed input
    values = value if isinstance(value, tuple) else (value,)
    return values if all(math.isfinite(v) for v in values) else None   # fusion's rule


@pytest.mark.parametrize('topic,type_name', CASES)
def test_live_and_replay_refuse_and_accept_the_same_samples(topic, type_name, tmp_path):
    ad = ADAPTERS[topic][type_name]
    rnd = random.Random(7)
    samples = []
    for k in range(60):
        msg = _random_message(ad.msg_class, rnd, 'f' * (k % 5))
        if ad.has_header:
            msg.header.stamp.sec, msg.header.stamp.nanosec = 1000 + k, 0
        if k % 7 == 3:   # a non-finite value where the topic's value is read
            if type_name == 'std_msgs/msg/Float64':
                msg.data = math.nan
            elif type_name == 'sensor_msgs/msg/NavSatFix':
                msg.altitude = math.inf
            elif type_name == 'sensor_msgs/msg/Imu':
                msg.angular_velocity.x = math.nan
            elif type_name == 'geometry_msgs/msg/PointStamped':
                msg.point.z = -math.inf
            elif type_name == 'geometry_msgs/msg/TwistStamped':
                msg.twist.linear.y = math.nan
            else:
                msg.vector.y = math.nan
        data = serialize_message(msg)
        if k % 11 == 5:
            data = data[:9]   # malformed: too short for any input type
        samples.append((1000 + k, data))
    live = [(t, v) for t, data in samples
            for v in [_node_accepts(ad, data)] if v is not None]
    path = tmp_path / 'samples.mcap'
    rec = McapRecorder(path)
    for t, data in samples:
        rec.write('/' + topic, type_name, data, t * 10**9)
    assert rec.close().ok
    series, report = read_flight(path)
    assert report.complete
    got = series[topic] if topic in series else None
    replay = [] if got is None else [
        (round(t), tuple(v)) for t, v in zip(got.time, got.values.tolist())]
    assert replay == [(t, tuple(v)) for t, v in live]
    refused = len(samples) - len(live)
    assert 0 < refused < len(samples)
    if type_name == 'sensor_msgs/msg/NavSatFix':   # the validity rule took part
        assert any(_node_accepts(ad, d) is None and len(d) > 9 and np.isfinite(
            deserialize_message(d, NavSatFix).altitude) for _t, d in samples)
