# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Fast CDR serialization of the node's small fixed-layout messages, for the recorder.

``rclpy.serialization.serialize_message`` costs 11 us for a Vector3Stamped and 16 us
for an Imu here (the Python -> C conversion of every field); at the node's ~3k
recorded messages a second that was most of what recording still cost its
executor thread once the file writing had moved to a process. :func:`serializer`
builds, per message class, a packer from the class's field table: the fields
flattened in declaration order into runs of primitives packed by one precompiled
``struct`` (one per alignment of the run's start, since a string before it moves
it), strings (uint32 length with the NUL, bytes, NUL) and fixed numeric arrays
(numpy ``tobytes``). The result is plain little-endian CDR (XCDR1, encapsulation
``00 01 00 00``) as rmw_fastrtps writes it, with zero bytes where Fast-CDR leaves its
alignment padding uninitialised; test/test_cdr.py checks it against rclpy's
deserializer and rosbags.

Types with sequences, bounded or wide strings, char/byte fields fall back to
``serialize_message`` (the forecast and /diagnostics, at 10 Hz and 1 Hz).

Reading goes the other way for the input types only: LAYOUTS gives, per type, the
offsets of the float64 fields the node and the replay use as a function of the
frame_id's length; :func:`input_decoder` reads a stamp and those fields from one
message (the node's raw subscriptions), :func:`decode` the same in seconds (replay).
"""

from functools import lru_cache
import re
import struct
from typing import Callable, List, Optional, Tuple

import numpy as np

ENCAPSULATION = b'\x00\x01\x00\x00'   # CDR, little endian

# ROS primitive -> (struct code, size = CDR alignment)
_PRIMITIVES = {
    'bool': ('?', 1), 'boolean': ('?', 1),
    'int8': ('b', 1), 'uint8': ('B', 1), 'int16': ('h', 2), 'uint16': ('H', 2),
    'int32': ('i', 4), 'uint32': ('I', 4), 'int64': ('q', 8), 'uint64': ('Q', 8),
    'float': ('f', 4), 'float32': ('f', 4), 'double': ('d', 8), 'float64': ('d', 8),
}
_NUMPY = {'b': 'i1', 'B': 'u1', 'h': '<i2', 'H': '<u2', 'i': '<i4', 'I': '<u4',
          'q': '<i8', 'Q': '<u8', 'f': '<f4', 'd': '<f8'}
_ARRAY_RE = re.compile(r'^([a-z0-9]+)\[(\d+)\]$')


class Unsupported(TypeError):
    """The message type has a field this packer does not handle."""


def _message_class(type_string: str):
    from yaw_predictor.io.rosbag2.schemas import message_class
    package, name = type_string.split('/')[0], type_string.split('/')[-1]
    return message_class('%s/msg/%s' % (package, name))


def _leaves(cls, prefix: str = '') -> List[Tuple]:
    """Return the fields of ``cls`` flattened: ('prim', path, code, size) etc."""
    out = []
    slots = set(getattr(cls, '__slots__', ()))
    for name, kind in cls.get_fields_and_field_types().items():
        # The generated classes keep field x in slot _x behind a checking property:
        # reading the slot is several times faster and reads the same value.
        path = prefix + ('_' + name if '_' + name in slots else name)
        if kind in _PRIMITIVES:
            code, size = _PRIMITIVES[kind]
            out.append(('prim', path, code, size))
        elif kind == 'string':
            out.append(('string', path))
        elif _ARRAY_RE.match(kind):
            base, n = _ARRAY_RE.match(kind).groups()
            if base not in _PRIMITIVES or _PRIMITIVES[base][0] == '?':
                raise Unsupported('%s: %s' % (path, kind))
            code, size = _PRIMITIVES[base]
            out.append(('array', path, code, size, int(n)))
        elif '/' in kind and '<' not in kind and '[' not in kind:
            out.extend(_leaves(_message_class(kind), path + '.'))
        else:   # sequence<...>, string<=N, wstring, char, byte, arrays of messages
            raise Unsupported('%s: %s' % (path, kind))
    return out


def _prim_structs(codes_sizes) -> List[struct.Struct]:
    """Return, for each start offset mod 8, the Struct of a run with its padding."""
    structs = []
    for start in range(8):
        fmt, off = ['<'], start
        for code, size in codes_sizes:
            pad = -off % size
            if pad:
                fmt.append('%dx' % pad)
            fmt.append(code)
            off += pad + size
        structs.append(struct.Struct(''.join(fmt)))
    return structs


_PATH_RE = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$')


def _compile(cls) -> Callable:
    """
    Generate the packer of ``cls`` as straight-line code.

    A loop over the fields cost twice as much in interpreter overhead. The offset
    is known at build time up to the first string; after it, each run of primitives
    picks its Struct by the offset mod 8 at run time.
    """
    leaves = _leaves(cls)
    env = {'ENC': ENCAPSULATION, 'PADS': [bytes(k) for k in range(8)],
           'U32': struct.Struct('<I').pack, 'ndarray': np.ndarray, 'asarray': np.asarray}
    lines = ['def pack(m):', '    parts = [ENC]']
    off = 0          # the offset, while it is known here; None once a string passed
    k = 0
    i = 0
    while i < len(leaves):
        leaf = leaves[i]
        if not _PATH_RE.match(leaf[1]):
            raise Unsupported(leaf[1])
        if leaf[0] == 'prim':
            j = i
            while j < len(leaves) and leaves[j][0] == 'prim':
                j += 1
            run = leaves[i:j]
            structs = _prim_structs([(c, sz) for _t, _p, c, sz in run])
            args = ', '.join('m.' + p for _t, p, _c, _s in run)
            if off is None:
                env['S%d' % k] = structs
                lines += ['    st = S%d[off & 7]' % k, '    parts.append(st.pack(%s))' % args,
                          '    off += st.size']
            else:
                env['S%d' % k] = structs[off & 7]
                lines.append('    parts.append(S%d.pack(%s))' % (k, args))
                off += structs[off & 7].size
            i = j
        elif leaf[0] == 'string':
            if off is not None:
                lines.append('    off = %d' % off)
                off = None
            lines += ['    t = m.%s.encode()' % leaf[1], '    pad = -off & 3',
                      "    parts.append(PADS[pad] + U32(len(t) + 1) + t + b'\\x00')",
                      '    off += pad + 5 + len(t)']
            i += 1
        else:
            _kind, path, code, size, n = leaf
            env['D%d' % k] = np.dtype(_NUMPY[code])
            lines += ['    a = m.%s' % path,
                      '    if type(a) is not ndarray or a.dtype != D%d:' % k,
                      '        a = asarray(a, D%d)' % k,
                      '    b = a.tobytes()',
                      '    if len(b) != %d:' % (n * size),
                      "        raise ValueError('%s: %d values expected')" % (path, n)]
            if off is None:
                lines += ['    pad = -off %% %d' % size, '    parts.append(PADS[pad] + b)',
                          '    off += pad + %d' % (n * size)]
            else:
                pad = -off % size
                lines.append('    parts.append(PADS[%d] + b)' % pad)
                off += pad + n * size
            i += 1
        k += 1
    lines.append("    return b''.join(parts)")
    exec(compile('\n'.join(lines), '<cdr packer %s>' % cls.__name__, 'exec'), env)
    return env['pack']


@lru_cache(maxsize=None)
def serializer(cls) -> Optional[Callable]:
    """Return a fast packer ``f(msg) -> bytes`` for a message class, None if unsupported."""
    try:
        return _compile(cls)
    except (Unsupported, LookupError, ValueError, AttributeError, ImportError):
        return None


def serialize(msg) -> bytes:
    """Return the CDR bytes of ``msg``: the fast packer where there is one, else rclpy's."""
    pack = serializer(type(msg))
    if pack is not None:
        try:
            return pack(msg)
        except (struct.error, ValueError, TypeError, OverflowError):
            pass   # e.g. a float32 beyond its range: rclpy's own rules decide
    from rclpy.serialization import serialize_message
    return serialize_message(msg)


@lru_cache(maxsize=64)
def vector3_stamped_packer(frame_id: str) -> Callable:
    """
    Return ``pack(sec, nanosec, x, y, z) -> bytes``: a Vector3Stamped with ``frame_id``.

    One precompiled struct for the whole message (the frame_id is fixed): 0.3 us,
    against 2.4 for :func:`serializer`'s packer from a message object and 18 us for
    rclpy's publish of the object (its Python -> C conversion); the node publishes
    these bytes. Raises struct.error for a sec outside int32 or a nanosec outside
    uint32, as rclpy refuses such a stamp.
    """
    fid = frame_id.encode()
    n = len(fid) + 1                      # with the NUL
    pad = -(12 + n) & 7                   # the doubles start 8-aligned in the payload
    whole = struct.Struct('<4siII%ds%dx3d' % (n, pad))
    pack = whole.pack

    def pack_vector3_stamped(sec, nanosec, x, y, z):
        return pack(ENCAPSULATION, sec, nanosec, n, fid, x, y, z)

    return pack_vector3_stamped


# -- reading: where the input types keep the fields the node and the replay use ---------

_D = struct.Struct('<d')
_STAMP = struct.Struct('<iI')
_U32 = struct.Struct('<I')


def align8(off):
    """Return ``off`` aligned to 8 bytes of the payload (after the 4-byte encapsulation)."""
    return 4 + ((off - 4 + 7) & ~7)


def _after_header(flen):
    """Byte offset just after a std_msgs/Header whose frame_id has flen bytes (with NUL)."""
    return 16 + flen   # 4-byte encapsulation + stamp (8) + length (4) + chars


def _vector3_fields(flen):
    o = align8(_after_header(flen))
    return [o, o + 8, o + 16]


def _point_z_field(flen):
    return [align8(_after_header(flen)) + 16]


def _navsatfix_altitude_field(flen):
    off = _after_header(flen) + 1          # NavSatStatus.status int8
    off = 4 + ((off - 4 + 1) & ~1) + 2     # service uint16, 2-aligned
    return [align8(off) + 16]             # after latitude, longitude


def _imu_roll_field(flen):
    return [align8(_after_header(flen)) + 32 + 72]   # quaternion + covariance[9]


# ROS type -> offsets(frame_id length) of the float64 fields read; None: no Header.
# Checked against rclpy's serializer in test/test_flight_io.py.
LAYOUTS = {
    'std_msgs/msg/Float64': None,
    'geometry_msgs/msg/Vector3Stamped': _vector3_fields,
    'geometry_msgs/msg/TwistStamped': _vector3_fields,    # twist.linear comes first
    'geometry_msgs/msg/PointStamped': _point_z_field,
    'sensor_msgs/msg/NavSatFix': _navsatfix_altitude_field,
    'sensor_msgs/msg/Imu': _imu_roll_field,
}


def decode(type_name, data):
    """Return (stamp in s or None, float64 fields) of one CDR message of a LAYOUTS type."""
    fields = LAYOUTS[type_name]
    if fields is None:
        return None, (_D.unpack_from(data, 4)[0],)
    sec, nsec = _STAMP.unpack_from(data, 4)
    flen, = _U32.unpack_from(data, 12)
    return sec + nsec * 1e-9, tuple(_D.unpack_from(data, o)[0] for o in fields(flen))


_HEADER_HEAD = struct.Struct('<iII')   # stamp sec, nanosec, frame_id length (with NUL)
_I8 = struct.Struct('<b')


def input_decoder(type_name: str) -> Callable:
    """
    Return ``decode(data) -> (header stamp in ns or 0, float64 fields)`` for a LAYOUTS type.

    For little-endian CDR (what rmw_fastrtps sends here); the node's raw subscriptions
    use it instead of rclpy's conversion to a message object (~75 us an Imu here).
    Raise ValueError for bytes too short for the layout.
    """
    fields = LAYOUTS[type_name]
    unpack = _D.unpack_from
    if fields is None:
        def decode(data):
            try:
                return 0, (unpack(data, 4)[0],)
            except struct.error:
                raise ValueError('%d bytes are not a %s' % (len(data), type_name)) from None
        return decode
    offsets = {}   # frame_id length -> field offsets (one or two lengths in practice)

    def decode(data):
        try:
            sec, nsec, flen = _HEADER_HEAD.unpack_from(data, 4)
            at = offsets.get(flen)
            if at is None:
                if len(offsets) > 64:
                    offsets.clear()
                at = offsets[flen] = tuple(fields(flen))
            return sec * 1_000_000_000 + nsec, tuple([unpack(data, o)[0] for o in at])
        except struct.error:
            raise ValueError('%d bytes are not a %s' % (len(data), type_name)) from None
    return decode


def navsat_status(data) -> int:
    """Return NavSatFix.status.status (int8) of a little-endian CDR NavSatFix."""
    flen, = _U32.unpack_from(data, 12)
    return _I8.unpack_from(data, _after_header(flen))[0]
