# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Timing helpers shared by the benchmark scripts (run as `python benchmarks/x.py`)."""

import statistics
import time


def median_time(fn, repeat, warmup=1):
    """Median wall time (s) of fn() over `repeat` calls after `warmup` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)
