# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The layout of the node's ~/forecast (std_msgs/Float64MultiArray), for its writer and readers.

The message is k x n row-major: one row per label of dim[0], one column per forecast
point. dim[0].label names the rows, comma-separated, in ROWS order (ROWS_CONF when
the bounds at bound_confidence are there: 6 rows); dim[1].label is
'points t0=<sec>.<nanosec>', the stamp of the state the forecast starts from (the
message has no header, so the stamp travels in that label).

No ROS imports: the node builds its MultiArrayDimension objects from `dims`, the
rclpy-free supervisor takes `rows`, and `parse` reads any object with
`layout.dim[i].label/size` and `data` (rclpy's message, rosbags' deserialized one).
"""

from typing import Dict, List, NamedTuple, Tuple

import numpy as np

# (label, the values of a prediction.forecast.Forecast) in row order.
_NOMINAL = (
    ('altitude_m', lambda fc: fc.path.altitude),
    ('time_to_go_s', lambda fc: fc.time_to_go),
    ('yaw_lower_rad', lambda fc: fc.lower),
    ('yaw_upper_rad', lambda fc: fc.upper),
)
_CONFIDENCE = (
    ('yaw_lower_conf_rad', lambda fc: fc.lower_conf),
    ('yaw_upper_conf_rad', lambda fc: fc.upper_conf),
)
ROWS = tuple(label for label, _ in _NOMINAL)
ROWS_CONF = ROWS + tuple(label for label, _ in _CONFIDENCE)
T0_PREFIX = 'points t0='
TYPE_NAME = 'std_msgs/msg/Float64MultiArray'


class ForecastMessage(NamedTuple):
    """A parsed ~/forecast: the stamp of its start (ns) and each row by its label."""

    t0_ns: int
    rows: Dict[str, np.ndarray]

    @property
    def t0(self):
        """Return the stamp of the start in s."""
        return self.t0_ns * 1e-9


def rows(fc):
    """Return the k x n rows of a Forecast in ROWS (or ROWS_CONF) order."""
    table = _NOMINAL + (_CONFIDENCE if fc.upper_conf is not None else ())
    return np.vstack([np.asarray(get(fc), dtype=float) for _, get in table])


def dims(shape, stamp_ns) -> List[Tuple[str, int, int]]:
    """Return (label, size, stride) of dim[0] and dim[1] for rows of `shape` at stamp_ns."""
    k, n = shape
    labels = {len(ROWS): ROWS, len(ROWS_CONF): ROWS_CONF}.get(k)
    if labels is None:
        raise ValueError(f'a forecast has {len(ROWS)} or {len(ROWS_CONF)} rows, not {k}')
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return [(','.join(labels), k, k * n), (f'{T0_PREFIX}{sec}.{nanosec:09d}', n, n)]


def parse(msg) -> ForecastMessage:
    """Return the ForecastMessage of a ~/forecast message; ValueError if it is not one."""
    d = msg.layout.dim
    if len(d) != 2 or not d[1].label.startswith(T0_PREFIX):
        raise ValueError('not a ~/forecast layout: dims '
                         + repr([(x.label, x.size) for x in d]))
    labels = d[0].label.split(',')
    k, n = int(d[0].size), int(d[1].size)
    if len(labels) != k or tuple(labels) not in (ROWS, ROWS_CONF):
        raise ValueError(f'~/forecast rows {d[0].label!r} (size {k}): expected '
                         f'{",".join(ROWS)!r} or {",".join(ROWS_CONF)!r}')
    data = np.asarray(msg.data, dtype=float)
    if data.size != k * n:
        raise ValueError(f'~/forecast holds {data.size} values, not {k} x {n}')
    sec, _, nanosec = d[1].label[len(T0_PREFIX):].partition('.')
    t0_ns = int(sec) * 1_000_000_000 + int(nanosec)
    return ForecastMessage(t0_ns, dict(zip(labels, data.reshape(k, n))))
