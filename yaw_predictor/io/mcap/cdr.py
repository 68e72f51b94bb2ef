# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Little-endian CDR (XCDR1, encapsulation ``00 01 00 00``) as rmw_fastrtps writes it.

The offsets a std_msgs/Header moves the fields after it to (:func:`after_header`,
:func:`align8`; io/messages.py's layouts of the input types are built on them) and the
packer of the node's per-update output, a Vector3Stamped with a fixed frame_id
(:func:`vector3_stamped_packer`). Every other message is serialized by rclpy.
"""

from functools import lru_cache
import struct
from typing import Callable

ENCAPSULATION = b'\x00\x01\x00\x00'   # CDR, little endian


def align8(off):
    """Return ``off`` aligned to 8 bytes of the payload (after the 4-byte encapsulation)."""
    return 4 + ((off - 4 + 7) & ~7)


def after_header(flen):
    """Return the byte offset just after a std_msgs/Header whose frame_id has flen bytes."""
    return 16 + flen   # 4-byte encapsulation + stamp (8) + length (4) + chars with the NUL


@lru_cache(maxsize=64)
def vector3_stamped_packer(frame_id: str) -> Callable:
    """
    Return ``pack(sec, nanosec, x, y, z) -> bytes``: a Vector3Stamped with ``frame_id``.

    One precompiled struct for the whole message (the frame_id is fixed), in place of
    rclpy's publish of a message object (its Python -> C conversion of every field);
    the node publishes these bytes. Zero bytes where Fast-CDR leaves its alignment
    padding uninitialised. Raises struct.error for a sec outside int32 or a nanosec
    outside uint32, as rclpy refuses such a stamp.
    """
    fid = frame_id.encode()
    n = len(fid) + 1                      # with the NUL
    pad = -(12 + n) & 7                   # the doubles start 8-aligned in the payload
    whole = struct.Struct('<4siII%ds%dx3d' % (n, pad))
    pack = whole.pack

    def pack_vector3_stamped(sec, nanosec, x, y, z):
        return pack(ENCAPSULATION, sec, nanosec, n, fid, x, y, z)

    return pack_vector3_stamped
