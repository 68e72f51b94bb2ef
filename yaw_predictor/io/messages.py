# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The one table of the input message types: how each is decoded, live and in replay.

TYPES[type_name] is a :class:`MessageType`: the message class, whether it has a
std_msgs/Header, the CDR layout (the byte offsets of the float64 fields used, as a
function of the frame_id's length), the same fields from a message object, and the
validity rule. TOPICS[topic] names the types accepted on each input topic and how
many of those fields are its value (altitude 1, velocity 3, roll_rate 1,
yaw_measured 2: beta, alpha). Every user of input messages goes through it:

- the node's raw subscriptions: :func:`adapter` (``decode(data) -> (header stamp in
  ns or 0, value)`` from the CDR bytes, ``msg_class`` to subscribe with);
- replay (flight_io): :meth:`MessageType.decode_rows`, the same fields and rule on
  many same-size messages at once with numpy;
- the parameters' choices (ros/params.py): ADAPTERS, DEFAULT_TYPES.

The node subscribes raw: that spares rclpy's conversion of every message to a Python
object and gives the recorder the bytes as they came. Bytes that are not
little-endian CDR are handed to rclpy's deserializer and the message-object fields
instead (replay does the same for such rows).

Validity: a sample a type's rule refuses (a NavSatFix without a fix, status -1) gives
NaN, which the node refuses like any other non-finite sample and replay drops with
them: live and replay accept the same samples. A message without a header
(std_msgs/Float64), or with an all-zero header stamp, is stamped with its receive
time (live) or log time (replay). NavSatFix reports the altitude above the WGS 84
ellipsoid (the geoid is within about 100 m of it, i.e. about 1.5 % in density).
"""

import struct
from typing import Callable, NamedTuple, Optional

from geometry_msgs.msg import PointStamped, TwistStamped, Vector3Stamped
import numpy as np
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import Float64

from yaw_predictor.io.mcap.cdr import after_header, align8, ENCAPSULATION

_D = struct.Struct('<d')
_HEADER_HEAD = struct.Struct('<iII')   # stamp sec, nanosec, frame_id length (with NUL)
_I8 = struct.Struct('<b')
_LITTLE_ENDIAN = ENCAPSULATION[:2]


# -- CDR layouts: offsets(frame_id length with NUL) -> offsets of the float64 fields ------

def _vector3_fields(flen):
    o = align8(after_header(flen))
    return (o, o + 8, o + 16)


def _point_z_field(flen):
    return (align8(after_header(flen)) + 16,)


def _navsatfix_status(flen):
    return after_header(flen)             # NavSatStatus.status, int8


def _navsatfix_altitude_field(flen):
    off = after_header(flen) + 1          # after NavSatStatus.status (int8)
    off = 4 + ((off - 4 + 1) & ~1) + 2    # service uint16, 2-aligned
    return (align8(off) + 16,)            # after latitude, longitude


def _imu_roll_field(flen):
    return (align8(after_header(flen)) + 32 + 72,)   # quaternion + covariance[9]


def _imu_reading_fields(flen):
    # angular_velocity x, y, z, its covariance[0], then (after the rest of that
    # covariance) linear_acceleration x, y, z and its covariance[0].
    o = _imu_roll_field(flen)[0]
    return (o, o + 8, o + 16, o + 24, o + 96, o + 104, o + 112, o + 120)


# -- validity rules, on a message object and on little-endian CDR bytes ------------------

def _has_fix(msg):
    return msg.status.status != NavSatStatus.STATUS_NO_FIX


def _has_fix_cdr(data, flen):
    return _I8.unpack_from(data, _navsatfix_status(flen))[0] != NavSatStatus.STATUS_NO_FIX


def _has_fix_rows(raw, flen):
    return raw[:, _navsatfix_status(flen)].view(np.int8) != NavSatStatus.STATUS_NO_FIX


class MessageType(NamedTuple):
    """One input message type: its class, CDR layout, fields and validity rule."""

    name: str
    msg_class: type
    has_header: bool
    offsets: Optional[Callable]   # frame_id length -> float64 offsets; None: no header
    fields: Callable              # message object -> the same fields, in that order
    valid: Optional[Callable] = None        # message object -> bool
    valid_cdr: Optional[Callable] = None    # (data, frame_id length) -> bool
    valid_rows: Optional[Callable] = None   # (rows, frame_id length) -> bool array

    def decode(self, data, width):
        """
        Return (header stamp in ns or 0, first `width` fields) of one message's bytes.

        NaN fields where the validity rule refuses the sample; ValueError for bytes
        that are not a message of this type.
        """
        if data[:2] != _LITTLE_ENDIAN:   # big-endian CDR, or not CDR: rclpy decides
            from rclpy.serialization import deserialize_message
            try:
                msg = deserialize_message(bytes(data), self.msg_class)
            except Exception as err:  # noqa: B902 - whatever rclpy raises: a bad input
                raise ValueError('%d bytes are not a %s (%s)' % (len(data), self.name,
                                                                 err)) from None
            return self.decode_message(msg, width)
        try:
            if self.offsets is None:
                return 0, (_D.unpack_from(data, 4)[0],)[:width]
            sec, nsec, flen = _HEADER_HEAD.unpack_from(data, 4)
            values = tuple([_D.unpack_from(data, o)[0] for o in self.offsets(flen)[:width]])
            if self.valid_cdr is not None and not self.valid_cdr(data, flen):
                values = (float('nan'),) * width
            return sec * 1_000_000_000 + nsec, values
        except struct.error:
            raise ValueError('%d bytes are not a %s' % (len(data), self.name)) from None

    def decode_message(self, msg, width):
        """Return (header stamp in ns or 0, first `width` fields) of a message object."""
        values = tuple(self.fields(msg)[:width])
        if self.valid is not None and not self.valid(msg):
            values = (float('nan'),) * width
        return (stamp_ns(msg) if self.has_header else 0), values

    def decode_rows(self, raw, width):
        """
        Decode same-size little-endian messages at once: (stamps s or None, values), or None.

        raw: (n, size) uint8, a message a row. None when the rows do not share one
        layout (frame_id lengths differ) or are too short: decode them one by one.
        Refused samples (the validity rule) are NaN rows. Stamps are None for a type
        without a header.
        """
        size = raw.shape[1]
        if self.offsets is None:
            return (None, raw[:, 4:12].copy().view('<f8')[:, :width]) if size >= 12 else None
        if size < 16:
            return None
        flen = raw[:, 12:16].copy().view('<u4')[:, 0]
        if not np.all(flen == flen[0]):
            return None
        offs = self.offsets(int(flen[0]))[:width]
        if offs[-1] + 8 > size:
            return None
        values = np.stack([raw[:, o:o + 8].copy().view('<f8')[:, 0] for o in offs], axis=1)
        if self.valid_rows is not None:
            values[~self.valid_rows(raw, int(flen[0]))] = np.nan
        sec = raw[:, 4:8].copy().view('<i4')[:, 0]
        nsec = raw[:, 8:12].copy().view('<u4')[:, 0]
        return sec + nsec * 1e-9, values


def stamp_ns(msg):
    """Return the header stamp of a message in ns (0 for an all-zero stamp)."""
    st = msg.header.stamp
    return st.sec * 1_000_000_000 + st.nanosec


def ns_to_s(ns):
    """
    Nanoseconds to seconds as a header stamp is converted (sec + nanosec * 1e-9).

    The same rounding as stamped messages, so that equal instants compare equal
    (1e12 * 1e-9 is not 1000.0 in floating point).
    """
    ns = np.asarray(ns, dtype=np.int64)
    return (ns // 1_000_000_000).astype(float) + (ns % 1_000_000_000) * 1e-9


def _type(cls, offsets, fields, **rule):
    name = cls.__module__.split('.')[0] + '/msg/' + cls.__name__
    return name, MessageType(name, cls, offsets is not None, offsets, fields, **rule)


TYPES = dict([
    _type(Float64, None, lambda m: (m.data,)),
    _type(Vector3Stamped, _vector3_fields, lambda m: (m.vector.x, m.vector.y, m.vector.z)),
    # twist.linear comes first in a TwistStamped: the offsets of a Vector3Stamped
    _type(TwistStamped, _vector3_fields,
          lambda m: (m.twist.linear.x, m.twist.linear.y, m.twist.linear.z)),
    _type(PointStamped, _point_z_field, lambda m: (m.point.z,)),
    _type(NavSatFix, _navsatfix_altitude_field, lambda m: (m.altitude,), valid=_has_fix,
          valid_cdr=_has_fix_cdr, valid_rows=_has_fix_rows),
    _type(Imu, _imu_roll_field, lambda m: (m.angular_velocity.x,)),
])


class Topic(NamedTuple):
    """An input topic: the types accepted on it, the default one, the value's width."""

    types: tuple
    default: str
    width: int


TOPICS = {
    'altitude': Topic(('std_msgs/msg/Float64', 'sensor_msgs/msg/NavSatFix',
                       'geometry_msgs/msg/PointStamped'), 'std_msgs/msg/Float64', 1),
    'velocity': Topic(('geometry_msgs/msg/Vector3Stamped', 'geometry_msgs/msg/TwistStamped'),
                      'geometry_msgs/msg/Vector3Stamped', 3),
    'roll_rate': Topic(('std_msgs/msg/Float64', 'sensor_msgs/msg/Imu'),
                       'std_msgs/msg/Float64', 1),
    # x = beta, y = alpha (rad) in a non-rolling frame.
    'yaw_measured': Topic(('geometry_msgs/msg/Vector3Stamped',),
                          'geometry_msgs/msg/Vector3Stamped', 2),
}
DEFAULT_TYPES = {topic: t.default for topic, t in TOPICS.items()}
IMU_TYPE = 'sensor_msgs/msg/Imu'
# The whole reading of an Imu on the roll_rate topic, for the IMU fit (prediction/imu.py):
# decode(data, IMU_WIDTH) and decode_rows(raw, IMU_WIDTH) give the 8 fields of
# _imu_reading_fields; imu_values makes them the fit's 6.
IMU_READING = MessageType(IMU_TYPE, Imu, True, _imu_reading_fields, lambda m: (
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z,
    m.angular_velocity_covariance[0], m.linear_acceleration.x, m.linear_acceleration.y,
    m.linear_acceleration.z, m.linear_acceleration_covariance[0]))
IMU_WIDTH = 8


def imu_values(fields):
    """
    Return (omega x, y, z, f x, y, z) of IMU_READING fields (a row or an n x 8 array).

    A part whose covariance[0] is -1 (the message's "not provided") is NaN; the roll
    rate is kept (the roll_rate topic's own value).
    """
    f = np.asarray(fields, dtype=float)
    out = f[..., [0, 1, 2, 4, 5, 6]].copy()
    out[..., 1:3] = np.where((f[..., 3] == -1.0)[..., None], np.nan, out[..., 1:3])
    out[..., 3:6] = np.where((f[..., 7] == -1.0)[..., None], np.nan, out[..., 3:6])
    return out


TOPIC_NAMES = {topic: '/' + topic for topic in TOPICS}   # the node's input topics


class Adapter(NamedTuple):
    """One (topic, type) as the node uses it: a value of the topic's width."""

    msg_class: type
    has_header: bool
    decode: Callable      # CDR bytes -> (header stamp ns or 0, value); ValueError
    # value: a float for a width of 1, else a tuple (velocity x, y, z; beta, alpha)


def _adapter(topic, type_name):
    kind, width = TYPES[type_name], TOPICS[topic].width

    def decode(data):
        """Return (header stamp ns or 0, value); ValueError if the bytes are too short."""
        ns, values = kind.decode(data, width)
        return ns, (values[0] if width == 1 else values)

    return Adapter(kind.msg_class, kind.has_header, decode)


ADAPTERS = {topic: {name: _adapter(topic, name) for name in t.types}
            for topic, t in TOPICS.items()}


def adapter(topic, type_name):
    """Return the Adapter of a topic and type name, or raise ValueError naming the choices."""
    table = ADAPTERS[topic]
    if type_name not in table:
        raise ValueError(f'{topic}_msg_type: {type_name!r} is not supported (expected one '
                         f'of {", ".join(table)})')
    return table[type_name]


def imu_sample(fields):
    """Return ((omega x, y, z), (f x, y, z)) of one IMU_READING's fields: imu_values, scalar."""
    wx, wy, wz, wc, fx, fy, fz, fc = fields
    nan = float('nan')
    if wc == -1.0:
        wy = wz = nan
    if fc == -1.0:
        fx = fy = fz = nan
    return (wx, wy, wz), (fx, fy, fz)
