# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The figures' data reduction: what a decimated line keeps."""

import numpy as np

from yaw_predictor.plotting.replay import _decimate


def test_decimated_line_keeps_both_ends_and_every_bins_extremes():
    x = np.arange(10007.0)
    y = np.sin(0.7 * x) * np.exp(-x / 4000.0)
    xo, yo = _decimate(x, y, bins=2000)
    assert xo[0] == x[0] and xo[-1] == x[-1]          # the tail is not dropped
    assert np.all(np.diff(xo) > 0)
    assert len(xo) == 2 * 2000 + 10007 % 2000
    m = 10007 // 2000
    for b in (0, 999, 1999):                             # each bin's min and max kept
        seg = y[b * m:(b + 1) * m]
        assert seg.max() in yo and seg.min() in yo


def test_short_lines_are_left_alone():
    x = np.arange(100.0)
    xo, yo = _decimate(x, x, bins=2000)
    assert xo is x and yo is x
