# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The newest sample of each input topic, validated and fused into one path sample."""

from collections import Counter
import math

from .trajectory import MIN_SPEED


class InputFusion:
    """
    The newest sample of each input, validated, fused into one path sample.

    Inputs: 'altitude' (m), 'velocity' ((vx, vy, vz) ENU, m/s), 'roll_rate' (rad/s),
    each with its stamp t (s). `offer` refuses (and counts per topic and reason)
    non-finite values or stamps, a speed below min_speed (zero speed included), a
    velocity reversed against the previous one within a second (a negative speed
    along the path: a coasting vehicle cannot turn round that fast, so it is a sign
    or frame error), and stamps not after the previous one of the same topic.
    `sample()` is the fused sample at the newest stamp: velocity and roll rate held,
    altitude carried forward with the vertical velocity.
    """

    TOPICS = ('altitude', 'velocity', 'roll_rate')
    REVERSAL_WINDOW_S = 1.0

    def __init__(self, min_speed=MIN_SPEED):
        self.min_speed = float(min_speed)
        self.latest = dict.fromkeys(self.TOPICS)
        self.rejected = Counter()
        self.accepted = Counter()
        self.last_rejection = None
        self.fused_t = -math.inf

    def _reject(self, topic, key, reason):
        self.rejected[(topic, key)] += 1
        self.last_rejection = f'{topic}: {reason}'
        return self.last_rejection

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
        if topic == 'velocity':
            vx, vy, vz = value
            if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(vz)):
                return self._reject(topic, 'non-finite', f'non-finite value {tuple(value)!r}')
            speed = math.sqrt(vx * vx + vy * vy + vz * vz)
            if speed == 0.0:
                return self._reject(topic, 'zero-speed', 'zero speed')
            if speed < self.min_speed:
                return self._reject(topic, 'low-speed', f'speed {speed:.3g} m/s below '
                                    f'min_speed {self.min_speed:g} m/s')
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
        last = self.latest[topic]
        if last is not None and not (t > last[0] or (same_stamp_ok and t == last[0])):
            return self._reject(topic, 'out-of-order', f'out-of-order stamp {t:.9f} s '
                                f'(previous {last[0]:.9f} s)')
        self.latest[topic] = (t, value)
        self.accepted[topic] += 1
        return None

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
