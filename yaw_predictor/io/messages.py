# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The one table that maps each input topic's message types to the values the node uses.

ADAPTERS[topic][type_name] is an Adapter: the message class, a function returning the
value (float, or a tuple for vectors) from a message object, whether the message has
a std_msgs/Header, and ``decode(data) -> (header stamp in ns or 0, value)`` reading
the same from the message's CDR bytes. The node subscribes raw: that spares rclpy's
conversion of every message to a Python object (~75 us an Imu here, at 1 kHz) and
gives the recorder the bytes as they came. The field offsets are recording/cdr.py's
LAYOUTS (checked against rclpy's serializer); bytes that are not little-endian CDR are
handed to rclpy's deserializer and the message-object function instead.

A message without a header (std_msgs/Float64), or with an all-zero header stamp (a
publisher that did not fill it in), is stamped with its receive time on the node
clock. NavSatFix reports the altitude above the WGS 84 ellipsoid (the geoid is within
about 100 m of it, i.e. about 1.5 % in density); a NavSatFix without a fix
(status -1) gives NaN and is refused like any other non-finite sample.
"""

from typing import Callable, NamedTuple

from geometry_msgs.msg import PointStamped, TwistStamped, Vector3Stamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import Float64

from yaw_predictor.io.mcap import cdr


class Adapter(NamedTuple):
    msg_class: type
    extract: Callable
    has_header: bool
    decode: Callable


def stamp_ns(msg):
    """Return the header stamp of a message in ns, or 0 if it has none (or it is zero)."""
    st = msg.header.stamp
    return st.sec * 1_000_000_000 + st.nanosec


def _navsat_altitude(m):
    return m.altitude if m.status.status != NavSatStatus.STATUS_NO_FIX else float('nan')


# From the float64 fields LAYOUTS reads (and the bytes), the value the node uses.
def _first(fields, data):
    return fields[0]


def _all(fields, data):
    return fields


def _beta_alpha(fields, data):
    return fields[0], fields[1]


def _navsat_fields(fields, data):
    no_fix = cdr.navsat_status(data) == NavSatStatus.STATUS_NO_FIX
    return float('nan') if no_fix else fields[0]


def _adapter(cls, extract, pick):
    type_name = cls.__module__.split('.')[0] + '/msg/' + cls.__name__
    fields = cdr.input_decoder(type_name)
    has_header = cdr.LAYOUTS[type_name] is not None
    little_endian = cdr.ENCAPSULATION[:2]

    def decode(data):
        """Return (header stamp ns or 0, value); ValueError if the bytes are too short."""
        if data[:2] != little_endian:   # big-endian CDR, or not CDR: rclpy decides
            try:
                msg = deserialize_message(bytes(data), cls)
            except Exception as err:  # noqa: B902 - whatever rclpy raises: a bad input
                raise ValueError('%d bytes are not a %s (%s)' % (len(data), type_name,
                                                                 err)) from None
            return (stamp_ns(msg) if has_header else 0), extract(msg)
        ns, values = fields(data)
        return ns, pick(values, data)

    return Adapter(cls, extract, has_header, decode)


ADAPTERS = {
    'altitude': {
        'std_msgs/msg/Float64': _adapter(Float64, lambda m: m.data, _first),
        'sensor_msgs/msg/NavSatFix': _adapter(NavSatFix, _navsat_altitude, _navsat_fields),
        'geometry_msgs/msg/PointStamped': _adapter(PointStamped, lambda m: m.point.z,
                                                   _first),
    },
    'velocity': {
        'geometry_msgs/msg/Vector3Stamped': _adapter(
            Vector3Stamped, lambda m: (m.vector.x, m.vector.y, m.vector.z), _all),
        'geometry_msgs/msg/TwistStamped': _adapter(
            TwistStamped, lambda m: (m.twist.linear.x, m.twist.linear.y, m.twist.linear.z),
            _all),
    },
    'roll_rate': {
        'std_msgs/msg/Float64': _adapter(Float64, lambda m: m.data, _first),
        'sensor_msgs/msg/Imu': _adapter(Imu, lambda m: m.angular_velocity.x, _first),
    },
    # x = beta, y = alpha (rad) in a non-rolling frame.
    'yaw_measured': {
        'geometry_msgs/msg/Vector3Stamped': _adapter(
            Vector3Stamped, lambda m: (m.vector.x, m.vector.y), _beta_alpha),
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
