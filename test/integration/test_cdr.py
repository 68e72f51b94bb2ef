# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The recorder's fast CDR packers against rclpy's serializer and rosbags' own CDR parser.

Every type the node reads or publishes at a high rate, with random values and frame
ids of every length from 0 to 17 bytes (each alignment of the fields after the
string) and non-ASCII text: rclpy deserializes the packed bytes back to an equal
message, the length is rclpy's, and the bytes are rclpy's wherever rclpy writes no
padding.
"""

import math
import random
import struct

from geometry_msgs.msg import PointStamped, TwistStamped, Vector3Stamped
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension
from yaw_predictor.io.mcap import cdr
from yaw_predictor.io.rosbag2.schemas import type_name_of

FAST = (Float64, Vector3Stamped, PointStamped, TwistStamped, Imu, NavSatFix)


def _fill(msg, rng, frame_id):
    """Set every field of `msg` (recursively) to a random value of its type."""
    for name, kind in msg.get_fields_and_field_types().items():
        if kind in ('double', 'float64'):
            setattr(msg, name, rng.choice([rng.uniform(-1e6, 1e6), 0.0, -0.0, 1e-300,
                                           math.inf, 1.5]))
        elif kind in ('int32',):
            setattr(msg, name, rng.randrange(-2**31, 2**31))
        elif kind in ('uint32',):
            setattr(msg, name, rng.randrange(2**32))
        elif kind in ('int8',):
            setattr(msg, name, rng.randrange(-128, 128))
        elif kind in ('uint8',):
            setattr(msg, name, rng.randrange(256))
        elif kind in ('uint16',):
            setattr(msg, name, rng.randrange(2**16))
        elif kind == 'string':
            setattr(msg, name, frame_id)
        elif kind == 'double[9]':
            setattr(msg, name, [rng.uniform(-10, 10) for _ in range(9)])
        else:
            _fill(getattr(msg, name), rng, frame_id)
    return msg


def _frame_ids():
    ids = ['x' * n for n in range(18)]
    return ids + ['b\u00e4se_l\u00efnk', 'imu/\u65e5\u672c']


@pytest.mark.parametrize('cls', FAST, ids=lambda c: c.__name__)
def test_packed_bytes_deserialize_to_the_same_message(cls):
    rng = random.Random(cls.__name__)
    assert cdr.serializer(cls) is not None
    for frame_id in _frame_ids():
        for _ in range(5):
            msg = _fill(cls(), rng, frame_id)
            ours, theirs = cdr.serialize(msg), serialize_message(msg)
            assert len(ours) == len(theirs), frame_id
            assert ours[:4] == b'\x00\x01\x00\x00'
            back = deserialize_message(ours, cls)
            assert back == msg, (frame_id, back, msg)


def test_bytes_equal_rclpy_where_there_is_no_padding():
    # 'abc' + NUL after the 8-byte stamp and the length: the doubles start aligned,
    # so rclpy writes no padding byte and the two must agree byte for byte.
    rng = random.Random(7)
    for cls in (Vector3Stamped, PointStamped, TwistStamped):
        msg = _fill(cls(), rng, 'abc')
        assert cdr.serialize(msg) == serialize_message(msg), cls.__name__
    f = Float64(data=-2.75)
    assert cdr.serialize(f) == serialize_message(f) == b'\x00\x01\x00\x00' + \
        np.array([-2.75]).tobytes()


def test_rosbags_reads_the_packed_bytes():
    store = get_typestore(Stores.ROS2_JAZZY)
    rng = random.Random(3)
    imu = _fill(Imu(), rng, 'imu_link')
    got = store.deserialize_cdr(cdr.serialize(imu), 'sensor_msgs/msg/Imu')
    assert got.header.frame_id == 'imu_link'
    assert got.header.stamp.sec == imu.header.stamp.sec
    assert got.angular_velocity.x == imu.angular_velocity.x
    assert list(got.linear_acceleration_covariance) == list(imu.linear_acceleration_covariance)
    fix = _fill(NavSatFix(), rng, 'gps\u00e9')
    fix.status.status = NavSatStatus.STATUS_GBAS_FIX
    got = store.deserialize_cdr(cdr.serialize(fix), 'sensor_msgs/msg/NavSatFix')
    assert got.header.frame_id == 'gps\u00e9' and got.status.status == 2
    assert got.position_covariance_type == fix.position_covariance_type
    assert got.altitude == fix.altitude


def test_other_types_fall_back_to_rclpy():
    arr = Float64MultiArray(data=[1.0, 2.0])   # sequences: not packed here
    arr.layout.dim = [MultiArrayDimension(label='a', size=2, stride=2)]
    assert cdr.serializer(Float64MultiArray) is None
    assert deserialize_message(cdr.serialize(arr), Float64MultiArray) == arr
    from diagnostic_msgs.msg import DiagnosticArray
    assert cdr.serializer(DiagnosticArray) is None
    assert type_name_of(arr) == 'std_msgs/msg/Float64MultiArray'


def test_vector3_stamped_packer_agrees_with_the_message_packer_and_rclpy():
    # The node publishes these bytes: they must be what the packer of the message
    # object writes (zero padding included) and decode with rclpy to the same message.
    rng = random.Random(11)
    for frame_id in _frame_ids():
        pack = cdr.vector3_stamped_packer(frame_id)
        for sec, nanosec in ((0, 0), (-2**31, 999_999_999), (2**31 - 1, 1)):
            msg = Vector3Stamped()
            msg.header.frame_id = frame_id
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
            xyz = [rng.uniform(-1e3, 1e3) for _ in range(3)]
            msg.vector.x, msg.vector.y, msg.vector.z = xyz
            ours = pack(sec, nanosec, *xyz)
            assert ours == cdr.serializer(Vector3Stamped)(msg), frame_id
            assert deserialize_message(ours, Vector3Stamped) == msg


def test_vector3_stamped_packer_refuses_a_stamp_outside_ros_time():
    pack = cdr.vector3_stamped_packer('base_link')
    with pytest.raises(struct.error):
        pack(2**31, 0, 0.0, 0.0, 0.0)
    with pytest.raises(struct.error):
        pack(0, -1, 0.0, 0.0, 0.0)
