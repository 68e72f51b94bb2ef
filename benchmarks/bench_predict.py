# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: `predict` (the closed form) against `predict(method='exact')`, same process.

Run:  .venv/bin/python benchmarks/bench_predict.py [--points 10000] [--repeat 50]

The embedded default case (ballistic coast, US76, Mach tables) at `--points` points.
Timed: predict(case) with each engine (numba, numpy), path sampling included (the
coast's states at the points, the atmosphere, Eq. 4, the WKB solution, the critical
density); load_case (which integrates the coast) on its own; and
predict(case, method='exact') (the numerical solution of Eq. 3 for both modes).
Medians of repeated timings; the exact method is timed `--exact-repeat` times.
Goal (issue 13): the closed form at least 1000x faster than the exact solution.
"""

import argparse
from dataclasses import replace
import datetime
import os
import sys
import time

from timing import median_time
from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.predict.batch import predict


def main(argv=None):
    """Print the figures and the ratios against the exact method."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--points', type=int, default=10000)
    ap.add_argument('--repeat', type=int, default=50)
    ap.add_argument('--exact-repeat', type=int, default=3)
    args = ap.parse_args(argv)
    print(f'# bench_predict {datetime.date.today()}: {" ".join(sys.argv)}')
    print(f'# load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    t0 = time.perf_counter()
    predict(load_case(default_case_path()), engine='numba')
    print(f'first predict in this process (compile or cache load): '
          f'{time.perf_counter() - t0:.2f} s')
    t_load = median_time(lambda: load_case(default_case_path()), 5)
    case = replace(load_case(default_case_path()), points=args.points)
    t_numba = median_time(lambda: predict(case, engine='numba'), args.repeat)
    t_numpy = median_time(lambda: predict(case, engine='numpy'), max(5, args.repeat // 5))
    t_exact = median_time(lambda: predict(case, method='exact'), args.exact_repeat, warmup=0)
    print(f'points: {args.points}')
    print(f'load_case (coast integration), median: {t_load * 1e3:9.2f} ms')
    print(f'predict wkb, numba engine, median:     {t_numba * 1e3:9.3f} ms')
    print(f'predict wkb, numpy engine, median:     {t_numpy * 1e3:9.3f} ms')
    print(f'predict exact, median:                 {t_exact * 1e3:9.1f} ms')
    print(f'ratio exact / wkb (numba): {t_exact / t_numba:8.0f}x   (goal >= 1000x)')
    print(f'ratio exact / wkb (numpy): {t_exact / t_numpy:8.0f}x')
    print(f'ratio numpy / numba:       {t_numpy / t_numba:8.1f}x')


if __name__ == '__main__':
    main()
