# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The newest sample of each input topic, validated and fused into one path sample."""

from collections import Counter
import math
from typing import NamedTuple

from yaw_predictor.flight.trajectory import MIN_SPEED


class Gates(NamedTuple):
    """
    Plausibility limits of the inputs of a coast (SI units).

    Ranges: altitude within [min_altitude, max_altitude] (m), speed at most max_speed
    (m/s), |roll rate| at most max_roll_rate (rad/s). Rates of change against the
    previous accepted sample of the same topic, over w = dt + gate_slack (s; the slack
    covers sensor noise and the jitter of receive-time stamps): |dv| <= max_acceleration
    w (vector velocity change, m/s^2), |dh| <= (V + max_acceleration w) w with V the
    newest accepted speed (max_speed before any), |dp| <= max_roll_acceleration w
    (rad/s^2). The defaults pass every sounding-rocket coast: -1 km .. 1000 km, up to
    12 km/s (escape speed), 1000 rad/s of spin, 500 m/s^2 (drag and gravity of a coast
    are below ~150 m/s^2), 500 rad/s^2.
    """

    min_altitude: float = -1000.0
    max_altitude: float = 1.0e6
    max_speed: float = 12000.0
    max_roll_rate: float = 1000.0
    max_acceleration: float = 500.0
    max_roll_acceleration: float = 500.0
    gate_slack: float = 0.5


class InputFusion:
    """
    The newest sample of each input, validated, fused into one path sample.

    Inputs: 'altitude' (m), 'velocity' ((vx, vy, vz) ENU, m/s), 'roll_rate' (rad/s),
    each with its stamp t (s). `offer` refuses (and counts per topic and reason)
    non-finite values or stamps, a speed below min_speed (zero speed included), values
    outside the ranges of `gates` (a Gates), a velocity reversed against the previous
    one within a second (a negative speed along the path: a coasting vehicle cannot
    turn round that fast, so it is a sign or frame error), stamps not after the
    previous one of the same topic, and changes faster than the gates' rates of change
    allow. A refused sample leaves the state as it was. A run of REANCHOR_COUNT
    samples refused only for their rate of change, each consistent with the one before,
    is a real step (the previous accepted value was the odd one): the last of them is
    accepted and the count `reanchored` raised.
    `sample()` is the fused sample at the newest stamp: velocity and roll rate held,
    altitude carried forward with the vertical velocity.
    """

    TOPICS = ('altitude', 'velocity', 'roll_rate')
    REVERSAL_WINDOW_S = 1.0
    REANCHOR_COUNT = 5
    RATE_KEYS = {'altitude': 'altitude-rate', 'velocity': 'acceleration',
                 'roll_rate': 'roll-acceleration'}

    def __init__(self, min_speed=MIN_SPEED, gates=None):
        self.min_speed = float(min_speed)
        self.gates = Gates() if gates is None else gates
        self.latest = dict.fromkeys(self.TOPICS)
        self.rejected = Counter()
        self.accepted = Counter()
        self.reanchored = Counter()
        self.last_rejection = None
        self.fused_t = -math.inf
        self._candidate = {}   # topic -> (t, value, run length) of rate-refused samples

    def _reject(self, topic, key, reason):
        self.rejected[(topic, key)] += 1
        self.last_rejection = f'{topic}: {reason}'
        return self.last_rejection

    def _rate_excess(self, topic, t, value, ref):
        """Return why `value` at t is too far from `ref` (t, value), or None."""
        g = self.gates
        w = max(t - ref[0], 0.0) + g.gate_slack
        if topic == 'velocity':
            d = math.dist(value, ref[1])
            lim = g.max_acceleration * w
            unit = 'm/s'
        elif topic == 'altitude':
            v = self.latest['velocity']
            speed = g.max_speed if v is None else math.hypot(*v[1])
            d = abs(value - ref[1])
            lim = (speed + g.max_acceleration * w) * w
            unit = 'm'
        else:
            d = abs(value - ref[1])
            lim = g.max_roll_acceleration * w
            unit = 'rad/s'
        if d <= lim:
            return None
        return (f'changed by {d:.4g} {unit} in {t - ref[0]:.3g} s (limit {lim:.4g} {unit} '
                f'with gate_slack {g.gate_slack:g} s)')

    def offer(self, topic, t, value, same_stamp_ok=False):
        """
        Store a sample; return None if accepted, else the reason it was refused.

        same_stamp_ok: the stamp is a receive time (no header stamp), so a sample with
        the same stamp as the previous one is a newer reading that arrived within one
        clock tick (under sim time /clock ticks every 10 ms or so): it replaces the
        previous value instead of being refused as out of order.
        """
        if not math.isfinite(t):
            return self._reject(topic, 'non-finite', f'non-finite stamp {t!r}')
        g = self.gates
        if topic == 'velocity':
            vx, vy, vz = value
            if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(vz)):
                return self._reject(topic, 'non-finite', f'non-finite value {tuple(value)!r}')
            # hypot: no overflow for components up to the float maximum.
            speed = math.hypot(vx, vy, vz)
            if speed == 0.0:
                return self._reject(topic, 'zero-speed', 'zero speed')
            if speed < self.min_speed:
                return self._reject(topic, 'low-speed', f'speed {speed:.3g} m/s below '
                                    f'min_speed {self.min_speed:g} m/s')
            if speed > g.max_speed:
                return self._reject(topic, 'speed-range', f'speed {speed:.4g} m/s above '
                                    f'max_speed {g.max_speed:g} m/s')
            last = self.latest['velocity']
            if (last is not None and 0.0 <= t - last[0] < self.REVERSAL_WINDOW_S
                    and vx * last[1][0] + vy * last[1][1] + vz * last[1][2] < 0.0):
                return self._reject(topic, 'negative-speed', 'negative speed along the path '
                                    '(velocity reversed against the previous sample)')
            value = (vx, vy, vz)
        else:
            value = float(value)
            if not math.isfinite(value):
                return self._reject(topic, 'non-finite', f'non-finite value {value!r}')
            if topic == 'altitude' and not g.min_altitude <= value <= g.max_altitude:
                return self._reject(topic, 'altitude-range', f'altitude {value:.6g} m outside '
                                    f'[{g.min_altitude:g}, {g.max_altitude:g}] m')
            if topic == 'roll_rate' and not abs(value) <= g.max_roll_rate:
                return self._reject(topic, 'roll-rate-range', f'roll rate {value:.4g} rad/s '
                                    f'beyond +-max_roll_rate {g.max_roll_rate:g} rad/s')
        last = self.latest[topic]
        if last is not None and not (t > last[0] or (same_stamp_ok and t == last[0])):
            return self._reject(topic, 'out-of-order', f'out-of-order stamp {t:.9f} s '
                                f'(previous {last[0]:.9f} s)')
        if last is not None:
            why = self._rate_excess(topic, t, value, last)
            if why is not None and not self._reanchor(topic, t, value):
                return self._reject(topic, self.RATE_KEYS[topic], why)
        self._candidate.pop(topic, None)
        self.latest[topic] = (t, value)
        self.accepted[topic] += 1
        return None

    def _reanchor(self, topic, t, value):
        """Track a run of rate-refused samples; tell whether this one ends it (accepted)."""
        c = self._candidate.get(topic)
        if c is not None and t >= c[0] and self._rate_excess(topic, t, value, c) is None:
            n = c[2] + 1
        else:
            n = 1
        if n >= self.REANCHOR_COUNT:
            self.reanchored[topic] += 1
            return True
        self._candidate[topic] = (t, value, n)
        return False

    def missing(self):
        """Return the inputs never received."""
        return [k for k in self.TOPICS if self.latest[k] is None]

    def newest(self):
        """Return the newest stamp of all inputs (-inf if none)."""
        return max((v[0] for v in self.latest.values() if v is not None), default=-math.inf)

    def ages(self, now):
        """Return {topic: now - stamp} (None for a topic never received)."""
        return {k: (None if v is None else now - v[0]) for k, v in self.latest.items()}

    def stale(self, now, timeout):
        """Return the inputs missing or older than `timeout` at time `now`."""
        return [k for k, v in self.latest.items() if v is None or now - v[0] > timeout]

    def sample(self):
        """Return (t, altitude, vx, vy, vz, roll_rate) at the newest stamp, and mark it used."""
        (th, h), (_, (vx, vy, vz)), (_, p) = (self.latest[k] for k in self.TOPICS)
        t = self.newest()
        self.fused_t = t
        return t, h + vz * (t - th), vx, vy, vz, p

    def advanced(self):
        """Tell whether every input is present and the newest stamp is after the last used."""
        return None not in self.latest.values() and self.newest() > self.fused_t
