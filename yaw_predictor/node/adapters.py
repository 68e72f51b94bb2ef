# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The one table that maps each input topic's message types to the values the node uses.

ADAPTERS[topic][type_name] is an Adapter: the message class, a function returning the
value (float, or a tuple for vectors) and whether the message has a std_msgs/Header.
A message without a header (std_msgs/Float64), or with an all-zero header stamp (a
publisher that did not fill it in), is stamped with its receive time on the node
clock. NavSatFix reports the altitude above the WGS 84 ellipsoid (the geoid is within
about 100 m of it, i.e. about 1.5 % in density); a NavSatFix without a fix
(status -1) gives NaN and is refused like any other non-finite sample.
"""

from typing import Callable, NamedTuple

from geometry_msgs.msg import PointStamped, TwistStamped, Vector3Stamped
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import Float64


class Adapter(NamedTuple):
    msg_class: type
    extract: Callable
    has_header: bool


def _navsat_altitude(m):
    return m.altitude if m.status.status != NavSatStatus.STATUS_NO_FIX else float('nan')


ADAPTERS = {
    'altitude': {
        'std_msgs/msg/Float64': Adapter(Float64, lambda m: m.data, False),
        'sensor_msgs/msg/NavSatFix': Adapter(NavSatFix, _navsat_altitude, True),
        'geometry_msgs/msg/PointStamped': Adapter(PointStamped, lambda m: m.point.z, True),
    },
    'velocity': {
        'geometry_msgs/msg/Vector3Stamped': Adapter(
            Vector3Stamped, lambda m: (m.vector.x, m.vector.y, m.vector.z), True),
        'geometry_msgs/msg/TwistStamped': Adapter(
            TwistStamped, lambda m: (m.twist.linear.x, m.twist.linear.y, m.twist.linear.z),
            True),
    },
    'roll_rate': {
        'std_msgs/msg/Float64': Adapter(Float64, lambda m: m.data, False),
        'sensor_msgs/msg/Imu': Adapter(Imu, lambda m: m.angular_velocity.x, True),
    },
    # x = beta, y = alpha (rad) in a non-rolling frame.
    'yaw_measured': {
        'geometry_msgs/msg/Vector3Stamped': Adapter(
            Vector3Stamped, lambda m: (m.vector.x, m.vector.y), True),
    },
}

DEFAULT_TYPES = {
    'altitude': 'std_msgs/msg/Float64',
    'velocity': 'geometry_msgs/msg/Vector3Stamped',
    'roll_rate': 'std_msgs/msg/Float64',
    'yaw_measured': 'geometry_msgs/msg/Vector3Stamped',
}


def adapter(topic, type_name):
    """Return the Adapter of a topic and type name, or raise ValueError naming the choices."""
    table = ADAPTERS[topic]
    if type_name not in table:
        raise ValueError(f'{topic}_msg_type: {type_name!r} is not supported (expected one '
                         f'of {", ".join(table)})')
    return table[type_name]


def stamp_ns(msg):
    """Return the header stamp of a message in ns, or 0 if it has none (or it is zero)."""
    st = msg.header.stamp
    return st.sec * 1_000_000_000 + st.nanosec
