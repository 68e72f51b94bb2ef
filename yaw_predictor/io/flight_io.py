# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Flights as recordings: write a sample series as the node's input topics, read one back.

Reading decodes the input message types of io/messages.py's table (TOPICS, TYPES):
the same fields and validity rule as the node's subscriptions, in bulk with numpy
for each group of same-size messages, since replay must run hundreds of times faster
than real time; any other type is refused with a message naming it. Samples the node
would refuse (a NavSatFix without a fix, non-finite values, malformed bytes) are
dropped. The offsets are checked against rclpy's serializer in test_flight_io.py and
test_adapters.py.

Times: a sample's time is its header stamp where the type has one (and it is not
all zero), else the message's log time (std_msgs/Float64 carries no stamp). Series
times are in seconds of the recording's clock (sim time for simulated flights).
"""

from functools import lru_cache
import struct

import numpy as np

from yaw_predictor.errors import InputError
from yaw_predictor.io.mcap.cdr import ENCAPSULATION, vector3_stamped_packer
from yaw_predictor.io.messages import (IMU_READING, IMU_TYPE, imu_values, IMU_WIDTH, ns_to_s,
                                       TOPIC_NAMES, TOPICS, TYPES)
from yaw_predictor.io.series import TopicSeries

_D = struct.Struct('<d')


def _decode_group(type_name, raw, log_ns, width, kind=None):
    """
    Return (times s, values) of one group of same-size messages (rows of raw).

    The samples the node would refuse are left out: the validity rule's (NaN), other
    non-finite values, bytes too short for the type. kind: a MessageType other than
    the type's own (IMU_READING: the whole Imu reading).
    """
    kind = kind or TYPES[type_name]
    little = (raw[:, 0] == ENCAPSULATION[0]) & (raw[:, 1] == ENCAPSULATION[1]) \
        if raw.shape[1] >= 2 else np.zeros(len(raw), bool)
    out = kind.decode_rows(raw, width) if little.all() else None
    if out is not None:
        stamps, values = out
        times = ns_to_s(log_ns) if stamps is None else stamps
        if stamps is not None:
            zero = stamps == 0
            times[zero] = ns_to_s(log_ns[zero])
    else:   # one by one: mixed layouts, big-endian CDR (rclpy), short messages
        times, values = np.empty(len(raw)), np.full((len(raw), width), np.nan)
        for i, row in enumerate(raw):
            try:
                ns, v = kind.decode(row.tobytes(), width)
            except ValueError:
                continue   # malformed: refused, as the node does
            times[i] = ns_to_s(ns if ns else log_ns[i])
            values[i] = v
    keep = np.isfinite(values).all(axis=1)
    return times[keep], values[keep]


def read_flight(path, remap=None, progress=None):
    """
    Read a recorded flight into {topic key: TopicSeries}; returns (series, read report).

    path: a bare .mcap or .db3 file, or a rosbag2 bag directory (recordings.py says
    which forms, and refuses the rest with a RecordingOpenError). Topics are matched
    by name after `remap` ({from: to} or ['from:=to']): '/altitude' (or 'altitude')
    etc. A truncated or damaged recording is read up to the damage; the report says
    what happened. The messages come grouped by topic and size (recordings.scan: an
    MCAP file's chunks as arrays, a bag's messages through rosbags) and are decoded
    in bulk (numpy); a group that does not share one layout is decoded message by
    message.
    """
    from yaw_predictor.io import recordings

    found = recordings.scan(path, remap=remap, progress=progress)
    return series_of(found), found.report


def series_of(found):
    """Return {topic key: TopicSeries} of a recordings.Scan (its samples in time order)."""
    times = {k: [] for k in TOPIC_NAMES}
    values = {k: [] for k in TOPIC_NAMES}
    imu = []
    for (key, type_name, _), parts in found.groups.items():
        raw = np.concatenate([p[0] for p in parts])
        log_ns = np.concatenate([p[1] for p in parts])
        t, v = _decode_group(type_name, raw, log_ns, TOPICS[key].width)
        times[key].append(t)
        values[key].append(v)
        if key == 'roll_rate' and type_name == IMU_TYPE:   # the IMU fit's readings too
            t, v = _decode_group(type_name, raw, log_ns, IMU_WIDTH, IMU_READING)
            imu.append((t, imu_values(v)))
    for key, parts in found.decoded.items():
        for t, v in parts:
            times[key].append(t)
            values[key].append(v)
    series = {}
    for k in TOPIC_NAMES:
        if not times[k]:
            continue
        t = np.concatenate(times[k])
        v = np.concatenate(values[k])
        order = np.argsort(t, kind='stable')
        series[k] = TopicSeries(time=t[order], values=v[order])
    if imu:   # 'imu': (omega x, y, z, f x, y, z), NaN where the Imu does not give them
        t = np.concatenate([p[0] for p in imu])
        v = np.concatenate([p[1] for p in imu])
        order = np.argsort(t, kind='stable')
        series['imu'] = TopicSeries(time=t[order], values=v[order])
    return series


def encode_float64(value):
    """CDR bytes of std_msgs/msg/Float64."""
    return ENCAPSULATION + _D.pack(value)


def encode_vector3_stamped(stamp_ns, frame_id, x, y, z):
    """CDR bytes of geometry_msgs/msg/Vector3Stamped."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return vector3_stamped_packer(frame_id)(sec, nsec, x, y, z)


def encode_point_stamped(stamp_ns, frame_id, x, y, z):
    """CDR bytes of geometry_msgs/msg/PointStamped (the layout of a Vector3Stamped)."""
    return encode_vector3_stamped(stamp_ns, frame_id, x, y, z)


@lru_cache(maxsize=16)
def _imu_struct(frame_id):
    fid = frame_id.encode()
    n = len(fid) + 1
    pad = -(12 + n) & 7        # the doubles start 8-aligned in the payload
    return struct.Struct('<4siII%ds%dx37d' % (n, pad)), fid, n


# Imu fields after angular_velocity.x: the other two rates (unknown, 0), their
# covariance (0: unknown), linear_acceleration (0) with covariance[0] = -1 (not given).
_IMU_TAIL = (0.0, 0.0) + (0.0,) * 9 + (0.0, 0.0, 0.0, -1.0) + (0.0,) * 8


def encode_imu(stamp_ns, frame_id, omega, accel):
    """
    CDR bytes of sensor_msgs/msg/Imu: angular_velocity omega, linear_acceleration accel.

    x, y, z each, body axes; their covariances 0 (unknown), no orientation (its
    covariance[0] -1).
    """
    packer, fid, n = _imu_struct(frame_id)
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return packer.pack(ENCAPSULATION, sec, nsec, n, fid, 0.0, 0.0, 0.0, 1.0,
                       -1.0, *((0.0,) * 8), *omega, *((0.0,) * 9), *accel, *((0.0,) * 9))


def encode_imu_roll_rate(stamp_ns, frame_id, roll_rate):
    """
    CDR bytes of sensor_msgs/msg/Imu carrying only angular_velocity.x = roll_rate.

    No orientation and no linear acceleration: their covariance[0] is -1, as the
    message definition asks for a field that is not provided.
    """
    packer, fid, n = _imu_struct(frame_id)
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    return packer.pack(ENCAPSULATION, sec, nsec, n, fid, 0.0, 0.0, 0.0, 1.0,
                       -1.0, *((0.0,) * 8), roll_rate, *_IMU_TAIL)


# The types `simulate` writes (the node's default input types).
TYPE_OF = {'altitude': 'std_msgs/msg/Float64', 'roll_rate': 'std_msgs/msg/Float64',
           'velocity': 'geometry_msgs/msg/Vector3Stamped',
           'yaw_measured': 'geometry_msgs/msg/Vector3Stamped'}
# The types flight_simulator_node publishes by default: every sample carries its stamp.
STAMPED_TYPE_OF = dict(TYPE_OF, altitude='geometry_msgs/msg/PointStamped',
                       roll_rate='sensor_msgs/msg/Imu')
FRAME_OF = {'altitude': 'enu', 'velocity': 'enu', 'roll_rate': 'base_link',
            'yaw_measured': 'aeroballistic'}


def _encoder(key, type_name):
    """Return enc(stamp_ns, values) -> CDR bytes of one sample of `key` as type_name."""
    frame = FRAME_OF[key]
    if type_name not in TOPICS[key].types or type_name == 'sensor_msgs/msg/NavSatFix' \
            or type_name == 'geometry_msgs/msg/TwistStamped':
        raise InputError(f'{key}: cannot write {type_name} (writes '
                         f'{", ".join(sorted({TYPE_OF[key], STAMPED_TYPE_OF[key]}))})')
    if type_name == 'std_msgs/msg/Float64':
        return lambda t, v: encode_float64(v[0])
    if type_name == 'geometry_msgs/msg/PointStamped':
        return lambda t, v: encode_point_stamped(t, frame, 0.0, 0.0, v[0])
    if type_name == 'sensor_msgs/msg/Imu':   # the whole reading where the flight has one
        return lambda t, v: (encode_imu(t, frame, v[:3], v[3:6]) if len(v) >= 6
                             else encode_imu_roll_rate(t, frame, v[0]))
    return lambda t, v: encode_vector3_stamped(t, frame, v[0], v[1],
                                               v[2] if len(v) > 2 else 0.0)


def written_series(flight, types=None):
    """
    Return ({topic key: TopicSeries}, {topic key: type}) as a flight is written.

    A flight with an `imu` series (the simulator's Imu readings) writes them as the
    sensor_msgs/Imu of roll_rate, its type unless `types` says otherwise (a roll_rate
    of another type then drops them).
    """
    given = types or {}
    series = dict(flight.series)
    imu = series.pop('imu', None)
    types = dict(TYPE_OF, **given)
    if imu is not None:
        if 'roll_rate' not in given:
            types['roll_rate'] = IMU_TYPE
        if types['roll_rate'] == IMU_TYPE:
            series['roll_rate'] = imu
    return series, types


def flight_records(flight, start_stamp_s=None, types=None):
    """
    Yield (log_time_ns, topic key, cdr bytes) of a simulated flight in time order.

    types: {topic key: type name}, TYPE_OF where not given (STAMPED_TYPE_OF: stamped).
    """
    t0 = flight.config.start_stamp_s if start_stamp_s is None else start_stamp_s
    series, types = written_series(flight, types)
    streams = []
    for key, ser in series.items():
        streams.append((key, np.round((ser.time + t0) * 1e9).astype(np.int64), ser.values))
    order = np.argsort(np.concatenate([st[1] for st in streams]), kind='stable')
    which = np.concatenate([np.full(len(st[1]), i) for i, st in enumerate(streams)])
    index = np.concatenate([np.arange(len(st[1])) for st in streams])
    values = [st[2].tolist() for st in streams]
    stamps = [st[1].tolist() for st in streams]
    keys = [st[0] for st in streams]
    encoders = [_encoder(k, types[k]) for k in keys]
    for w, i in zip(which[order].tolist(), index[order].tolist()):
        t = stamps[w][i]
        yield t, keys[w], encoders[w](t, values[w][i])


def write_flight(flight, path, progress=None, types=None):
    """
    Write a simulated flight's topics to a new MCAP file; returns the path written.

    types: {topic key: type name} as flight_records takes (default TYPE_OF).
    """
    from rclpy.qos import qos_profile_sensor_data

    from yaw_predictor.io.mcap.writer import McapRecorder

    series, types = written_series(flight, types)
    total = sum(len(st.time) for st in series.values())
    # Chunks of 128 KiB: a damaged file loses little more than the chunk it was cut in.
    rec = McapRecorder(path, chunk_size=128 << 10)
    for key in series:
        rec.register_topic(TOPIC_NAMES[key], types[key], qos=qos_profile_sensor_data)
    for i, (t, key, data) in enumerate(flight_records(flight, types=types)):
        rec.write(TOPIC_NAMES[key], types[key], data, t, t)
        if progress is not None and i % 50000 == 0:
            progress(i, total)
    status = rec.close()
    if not status.ok:
        raise InputError(f'{path}: recording failed ({status.error})')
    return rec.path
