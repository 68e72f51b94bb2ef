# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
A topic's samples: the series, and how regularly they came (period, expected count, gaps).

What replay, `yaw-predictor info` and the node's /diagnostics report of each input
topic, counted the same way in bulk (`topic_statistics`) and one stamp at a time
(`TopicCounter`). No ROS here.
"""

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass
class TopicSeries:
    """Samples of one topic: times (s) and values (n, width)."""

    time: np.ndarray
    values: np.ndarray


def nominal_period(t):
    """
    Return a topic's sample period estimated from its stamps (s), or None.

    The median of the intervals no longer than 1.5 times their 10th percentile: the
    sensor's own spacing, unaffected by lost samples (longer intervals).
    """
    return period_of_intervals(np.diff(np.asarray(t, dtype=float)))


def period_of_intervals(d):
    """`nominal_period` from the intervals between successive stamps (s), or None."""
    d = np.asarray(d, dtype=float)
    d = d[d > 0]
    if len(d) == 0:
        return None
    short = d[d <= 1.5 * np.percentile(d, 10)]
    return float(np.median(short))


class TopicCounter:
    """
    `topic_statistics` kept up to date one stamp at a time (the node's /diagnostics).

    The period comes from the last RECENT intervals (`period_of_intervals`), the
    expected count from the span of the stamps and that period.
    """

    RECENT = 256

    def __init__(self):
        self.received = 0
        self.first = self.last = None
        self.largest_gap = 0.0
        self._recent = deque(maxlen=self.RECENT)

    def add(self, t):
        """Count a sample stamped t (s)."""
        self.received += 1
        if self.last is None:
            self.first = self.last = t
            return
        d = t - self.last
        if d > 0:
            self._recent.append(d)
            if d > self.largest_gap:
                self.largest_gap = d
            self.last = t

    def summary(self):
        """Return {'received', 'expected', 'largest_gap_s', 'period_s'} so far."""
        period = period_of_intervals(self._recent) if self._recent else None
        out = {'received': self.received, 'expected': self.received,
               'largest_gap_s': None, 'period_s': period}
        if period is not None:
            out.update(expected=int(round((self.last - self.first) / period)) + 1,
                       largest_gap_s=self.largest_gap)
        return out


def topic_statistics(t):
    """Return {'received', 'expected', 'largest_gap_s', 'period_s'} of sample times t."""
    t = np.asarray(t, dtype=float)
    t = t[np.isfinite(t)]
    out = {'received': int(len(t)), 'expected': int(len(t)), 'largest_gap_s': None,
           'period_s': None}
    period = nominal_period(t) if len(t) > 1 else None
    if period is None:
        return out
    span = float(t.max() - t.min())
    out.update(expected=int(round(span / period)) + 1,
               largest_gap_s=float(np.max(np.diff(np.sort(t)))), period_s=period)
    return out
