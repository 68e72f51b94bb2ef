# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The ``offered_qos_profiles`` channel metadata, as rosbag2 (Jazzy) writes it.

rosbag2 ``rosbag2_storage/src/rosbag2_storage/qos.cpp`` encodes each offered profile
(metadata version 9) as a yaml-cpp map with the keys, in this order: ``history``,
``depth``, ``reliability``, ``durability``, ``deadline`` {sec, nsec}, ``lifespan``,
``liveliness``, ``liveliness_lease_duration``, ``avoid_ros_namespace_conventions``;
the policies as the rmw strings (``keep_last``, ``reliable``, ``volatile``,
``automatic`` ...), and a ``YAML::Dump`` of the list of them is the channel metadata.
A Jazzy recording of a default publisher reads (``mcap list channels``)::

    - history: keep_last
      depth: 7
      reliability: reliable
      durability: volatile
      deadline:
        sec: 9223372036
        nsec: 854775807
      ...
      avoid_ros_namespace_conventions: false

rosbag2 records what the middleware reports for the publisher, where the defaults
are already resolved: a duration that is 0 in rclpy (unspecified) is reported as
infinite ``{sec: 9223372036, nsec: 854775807}`` (RMW_DURATION_INFINITE), and the
``system_default`` policies as DDS's defaults (keep_last, reliable, volatile,
automatic). :func:`offered_qos_yaml` writes the same. On reading, rosbag2 accepts the
strings and the older integer form alike.
"""

from dataclasses import dataclass
from typing import Iterable, Union

# RMW_DURATION_INFINITE as rosbag2 writes it (sec, nsec).
INFINITE_SEC = 9223372036
INFINITE_NSEC = 854775807

_HISTORY = {0: 'keep_last', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'reliable', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                4: 'best_available'}
_DURABILITY = {0: 'volatile', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
               4: 'best_available'}
_LIVELINESS = {0: 'automatic', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
               5: 'best_available'}

_STRINGS = {
    'history': set(_HISTORY.values()) | {'system_default'},
    'reliability': set(_RELIABILITY.values()) | {'system_default'},
    'durability': set(_DURABILITY.values()) | {'system_default'},
    'liveliness': set(_LIVELINESS.values()) | {'system_default'},
}


@dataclass(frozen=True)
class OfferedQos:
    """One offered QoS profile, with rmw policy strings and durations in ns (0 = infinite)."""

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline_ns: int = 0
    lifespan_ns: int = 0
    liveliness: str = 'automatic'
    liveliness_lease_duration_ns: int = 0
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self):
        for key, allowed in _STRINGS.items():
            if getattr(self, key) not in allowed:
                raise ValueError('QoS %s %r is not one of %s'
                                 % (key, getattr(self, key), sorted(allowed)))
        if int(self.depth) < 0:
            raise ValueError('QoS depth must be >= 0, got %r' % (self.depth,))


# Presets matching rclpy: default publisher (reliable, depth 10) and sensor data
# (best effort, depth 5).
DEFAULT_QOS = OfferedQos()
SENSOR_DATA_QOS = OfferedQos(reliability='best_effort', depth=5)


def _duration_ns(value) -> int:
    if value is None:
        return 0
    if isinstance(value, int):
        return value
    return int(value.nanoseconds)


def from_rclpy(profile) -> OfferedQos:
    """Convert an ``rclpy.qos.QoSProfile`` (duck-typed) to the offered form."""
    return OfferedQos(
        history=_HISTORY.get(int(profile.history), 'unknown'),
        depth=int(profile.depth),
        reliability=_RELIABILITY.get(int(profile.reliability), 'unknown'),
        durability=_DURABILITY.get(int(profile.durability), 'unknown'),
        deadline_ns=_duration_ns(profile.deadline),
        lifespan_ns=_duration_ns(profile.lifespan),
        liveliness=_LIVELINESS.get(int(profile.liveliness), 'unknown'),
        liveliness_lease_duration_ns=_duration_ns(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def _resolved(value: str, default: str) -> str:
    return default if value == 'system_default' else value


def _duration_lines(key: str, ns: int):
    if ns <= 0 or ns >= INFINITE_SEC * 10**9 + INFINITE_NSEC:
        sec, nsec = INFINITE_SEC, INFINITE_NSEC
    else:
        sec, nsec = divmod(int(ns), 10**9)
    return ['  %s:' % key, '    sec: %d' % sec, '    nsec: %d' % nsec]


QosLike = Union[OfferedQos, object]


def _as_offered(profile: QosLike) -> OfferedQos:
    if isinstance(profile, OfferedQos):
        return profile
    return from_rclpy(profile)


def offered_qos_yaml(profiles: Union[QosLike, Iterable[QosLike]]) -> str:
    """
    Return the ``offered_qos_profiles`` YAML text for one profile or a list of them.

    The text is the one yaml-cpp's ``Dump`` gives rosbag2 (no trailing newline);
    an empty list gives ``'[]'``, as yaml-cpp writes an empty sequence.
    """
    if isinstance(profiles, OfferedQos) or hasattr(profiles, 'reliability'):
        profiles = [profiles]
    lines = []
    for raw in profiles:
        p = _as_offered(raw)
        lines.append('- history: %s' % _resolved(p.history, 'keep_last'))
        lines.append('  depth: %d' % int(p.depth))
        lines.append('  reliability: %s' % _resolved(p.reliability, 'reliable'))
        lines.append('  durability: %s' % _resolved(p.durability, 'volatile'))
        lines.extend(_duration_lines('deadline', p.deadline_ns))
        lines.extend(_duration_lines('lifespan', p.lifespan_ns))
        lines.append('  liveliness: %s' % _resolved(p.liveliness, 'automatic'))
        lines.extend(_duration_lines('liveliness_lease_duration',
                                     p.liveliness_lease_duration_ns))
        lines.append('  avoid_ros_namespace_conventions: %s'
                     % ('true' if p.avoid_ros_namespace_conventions else 'false'))
    if not lines:
        return '[]'
    return '\n'.join(lines)


_INT_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_INT_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'}
_INT_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'}
_INT_LIVELINESS = {0: 'system_default', 1: 'automatic', 2: 'manual_by_node',
                   3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'}


def parse_offered_qos_yaml(text: str):
    """
    Parse ``offered_qos_profiles`` text (v9 strings or the older integers) safely.

    Returns a list of dicts with string policies, ``depth`` and durations in ns
    (``None`` for infinite); raises ValueError on text that is not such a list.
    """
    import yaml
    try:
        data = yaml.safe_load(text) if text else []
    except yaml.YAMLError as err:
        raise ValueError('offered_qos_profiles is not YAML: %s' % err) from None
    if data is None:
        data = []
    if not isinstance(data, list):
        raise ValueError('offered_qos_profiles is not a YAML list')
    out = []
    for item in data:
        if not isinstance(item, dict):
            raise ValueError('offered_qos_profiles entry is not a mapping: %r' % (item,))
        entry = {}
        for key, table in (('history', _INT_HISTORY), ('reliability', _INT_RELIABILITY),
                           ('durability', _INT_DURABILITY), ('liveliness', _INT_LIVELINESS)):
            value = item.get(key)
            if isinstance(value, int) and not isinstance(value, bool):
                value = table.get(value, 'unknown')
            entry[key] = value
        entry['depth'] = item.get('depth')
        for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            value = item.get(key) or {}
            sec, nsec = int(value.get('sec', 0)), int(value.get('nsec', 0))
            infinite = (sec, nsec) in ((INFINITE_SEC, INFINITE_NSEC), (0, 0),
                                       (2147483647, 4294967295), (2147483647, 2147483647))
            entry[key + '_ns'] = None if infinite else sec * 10**9 + nsec
        entry['avoid_ros_namespace_conventions'] = bool(
            item.get('avoid_ros_namespace_conventions', False))
        out.append(entry)
    return out
