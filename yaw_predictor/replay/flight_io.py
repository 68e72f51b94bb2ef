# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Flights as MCAP files: write a sample series as the node's input topics, read one back.

Reading decodes the few input message types with fixed CDR layouts by offset
(struct), about a microsecond a message, since replay must run hundreds of times
faster than real time; any other type is refused with a message naming it. The
decoders are checked against rclpy's deserializer in test/test_flight_io.py.

Times: a sample's time is its header stamp where the type has one, else the
message's log time (std_msgs/Float64 carries no stamp). Series times are in seconds
of the recording's clock (sim time for simulated flights).
"""

import struct

import numpy as np

from ..physics.errors import InputError
from ..simulation import TopicSeries

TOPIC_NAMES = {'altitude': '/altitude', 'velocity': '/velocity', 'roll_rate': '/roll_rate',
               'yaw_measured': '/yaw_measured'}
_D = struct.Struct('<d')
_3D = struct.Struct('<3d')
_STAMP = struct.Struct('<iI')
_U32 = struct.Struct('<I')


def _after_header(data):
    """Return (stamp_s, payload offset just after std_msgs/Header) of a CDR message."""
    sec, nsec = _STAMP.unpack_from(data, 4)
    n, = _U32.unpack_from(data, 12)
    return sec + nsec * 1e-9, 16 + n   # 4-byte encapsulation + stamp + length + chars


def _align8(off):
    # CDR aligns relative to the payload, which starts after the 4-byte encapsulation.
    return 4 + ((off - 4 + 7) & ~7)


def _float64(data):
    return None, (_D.unpack_from(data, 4)[0],)


def _vector3_stamped(data):
    t, off = _after_header(data)
    return t, _3D.unpack_from(data, _align8(off))


def _navsatfix_altitude(data):
    t, off = _after_header(data)
    off += 1                             # NavSatStatus.status int8
    off = 4 + ((off - 4 + 1) & ~1) + 2   # service uint16, 2-aligned
    off = _align8(off) + 16              # latitude, longitude
    return t, (_D.unpack_from(data, off)[0],)


def _point_stamped_z(data):
    t, off = _after_header(data)
    return t, (_3D.unpack_from(data, _align8(off))[2],)


def _imu_roll(data):
    t, off = _after_header(data)
    off = _align8(off) + 32 + 72         # orientation quaternion + covariance[9]
    return t, (_D.unpack_from(data, off)[0],)


# topic key -> {ROS type: decoder(cdr) -> (stamp_s or None, values tuple)}
DECODERS = {
    'altitude': {'std_msgs/msg/Float64': _float64,
                 'sensor_msgs/msg/NavSatFix': _navsatfix_altitude,
                 'geometry_msgs/msg/PointStamped': _point_stamped_z},
    'velocity': {'geometry_msgs/msg/Vector3Stamped': _vector3_stamped,
                 'geometry_msgs/msg/TwistStamped': _vector3_stamped},  # linear comes first
    'roll_rate': {'std_msgs/msg/Float64': _float64, 'sensor_msgs/msg/Imu': _imu_roll},
    'yaw_measured': {'geometry_msgs/msg/Vector3Stamped': _vector3_stamped},
}
WIDTH = {'altitude': 1, 'velocity': 3, 'roll_rate': 1, 'yaw_measured': 2}


def read_flight(path, remap=None, progress=None):
    """
    Read a flight MCAP into {topic key: TopicSeries}; returns (series, read report).

    Topics are matched by name after `remap` ({from: to} or ['from:=to']): '/altitude'
    (or 'altitude') etc. A truncated or damaged file is read up to the damage; the
    report says what happened.
    """
    from ..recording.reader import FlightReader

    by_name = {}
    for key, name in TOPIC_NAMES.items():
        by_name[name] = key
        by_name[name.lstrip('/')] = key
    times = {k: [] for k in TOPIC_NAMES}
    values = {k: [] for k in TOPIC_NAMES}
    decoders = {}
    with FlightReader(path, remap=remap) as reader:
        total = reader.report.messages_in_summary or 0
        for i, m in enumerate(reader.messages()):
            key = by_name.get(m.topic)
            if key is None:
                continue
            dec = decoders.get((key, m.type_name))
            if dec is None:
                dec = DECODERS[key].get(m.type_name)
                if dec is None:
                    raise InputError(f'{m.topic}: message type {m.type_name} is not supported '
                                     f'for {key} (supported: '
                                     f'{", ".join(DECODERS[key])})')
                decoders[(key, m.type_name)] = dec
            try:
                t, v = dec(m.data)
            except struct.error:
                continue   # a short message: skip it, as the node would
            times[key].append(m.log_time_ns * 1e-9 if t is None else t)
            values[key].append(v[:WIDTH[key]])
            if progress is not None and i % 50000 == 0:
                progress(i, total)
        report = reader.report
    series = {k: TopicSeries(time=np.asarray(times[k], float),
                             values=np.asarray(values[k], float).reshape(-1, WIDTH[k]))
              for k in TOPIC_NAMES if times[k]}
    return series, report


_CDR_LE = b'\x00\x01\x00\x00'


def encode_float64(value):
    """CDR bytes of std_msgs/msg/Float64."""
    return _CDR_LE + _D.pack(value)


def encode_vector3_stamped(stamp_ns, frame_id, x, y, z):
    """CDR bytes of geometry_msgs/msg/Vector3Stamped."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    fid = frame_id.encode() + b'\x00'
    head = _CDR_LE + _STAMP.pack(sec, nsec) + _U32.pack(len(fid)) + fid
    pad = b'\x00' * (_align8(len(head)) - len(head))
    return head + pad + _3D.pack(x, y, z)


TYPE_OF = {'altitude': 'std_msgs/msg/Float64', 'roll_rate': 'std_msgs/msg/Float64',
           'velocity': 'geometry_msgs/msg/Vector3Stamped',
           'yaw_measured': 'geometry_msgs/msg/Vector3Stamped'}
FRAME_OF = {'velocity': 'enu', 'yaw_measured': 'aeroballistic'}


def flight_records(flight, start_stamp_s=None):
    """Yield (log_time_ns, topic key, cdr bytes) of a simulated flight in time order."""
    t0 = flight.config.start_stamp_s if start_stamp_s is None else start_stamp_s
    streams = []
    for key, ser in flight.series.items():
        streams.append((key, np.round((ser.time + t0) * 1e9).astype(np.int64), ser.values))
    order = np.argsort(np.concatenate([st[1] for st in streams]), kind='stable')
    which = np.concatenate([np.full(len(st[1]), i) for i, st in enumerate(streams)])
    index = np.concatenate([np.arange(len(st[1])) for st in streams])
    values = [st[2].tolist() for st in streams]
    stamps = [st[1].tolist() for st in streams]
    keys = [st[0] for st in streams]
    for w, i in zip(which[order].tolist(), index[order].tolist()):
        key, t, v = keys[w], stamps[w][i], values[w][i]
        if key in ('altitude', 'roll_rate'):
            yield t, key, encode_float64(v[0])
        else:
            yield t, key, encode_vector3_stamped(t, FRAME_OF[key], v[0], v[1],
                                                 v[2] if len(v) > 2 else 0.0)


def write_flight(flight, path, progress=None):
    """Write a simulated flight's topics to a new MCAP file; returns the path written."""
    from rclpy.qos import qos_profile_sensor_data

    from ..recording.writer import McapRecorder

    total = sum(len(st.time) for st in flight.series.values())
    # A large queue: this producer is far faster than any sensor, and must lose nothing.
    # Chunks of 128 KiB: a damaged file loses little more than the chunk it was cut in.
    rec = McapRecorder(path, queue_size=max(total + 16, 1024), chunk_size=128 << 10)
    for key in flight.series:
        rec.register_topic(TOPIC_NAMES[key], TYPE_OF[key], qos=qos_profile_sensor_data)
    for i, (t, key, data) in enumerate(flight_records(flight)):
        rec.write(TOPIC_NAMES[key], TYPE_OF[key], data, t, t)
        if progress is not None and i % 50000 == 0:
            progress(i, total)
    status = rec.close()
    if not status.ok:
        raise InputError(f'{path}: recording failed ({status.error})')
    return rec.path
