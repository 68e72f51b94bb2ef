# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's Vector3Stamped packer (cdr.py) against rclpy and rosbags' own CDR serializer.

Frame ids of every length from 0 to 17 bytes (each alignment of the fields after the
string) and non-ASCII text: rclpy deserializes the packed bytes back to an equal
message, and they are byte for byte what rosbags writes (which zeroes the padding).
"""

import random
import struct

from geometry_msgs.msg import Vector3Stamped
import pytest
from rclpy.serialization import deserialize_message
from rosbags.typesys import get_typestore, Stores
from yaw_predictor.io.mcap import cdr


def _frame_ids():
    ids = ['x' * n for n in range(18)]
    return ids + ['b\u00e4se_l\u00efnk', 'imu/\u65e5\u672c']


def test_vector3_stamped_packer_agrees_with_rosbags_and_rclpy():
    store = get_typestore(Stores.ROS2_JAZZY)
    v3, header, time, vector = (store.types[n] for n in (
        'geometry_msgs/msg/Vector3Stamped', 'std_msgs/msg/Header',
        'builtin_interfaces/msg/Time', 'geometry_msgs/msg/Vector3'))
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
            theirs = store.serialize_cdr(v3(header(time(sec, nanosec), frame_id),
                                            vector(*xyz)), v3.__msgtype__)
            assert ours == bytes(theirs), frame_id
            assert deserialize_message(ours, Vector3Stamped) == msg


def test_vector3_stamped_packer_refuses_a_stamp_outside_ros_time():
    pack = cdr.vector3_stamped_packer('base_link')
    with pytest.raises(struct.error):
        pack(2**31, 0, 0.0, 0.0, 0.0)
    with pytest.raises(struct.error):
        pack(0, -1, 0.0, 0.0, 0.0)
