# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: the dispersion Monte Carlo of the embedded default case (issue 17).

Usage: .venv/bin/python benchmarks/bench_dispersion.py [--samples 100000] [--repeat 3]
       [--workers 2] [--shared] [--free] [--vs-rocketpy 3]

The embedded case's own dispersion: section (13 parameters, a coast per sample since
burnout altitude, speed, flight-path angle, mass and CD are dispersed), 2,000 points a
coast, in this process (no scheduler). One warm-up run of a chunk first (the numba
cache loaded, or compiled on a first run), then `--repeat` timed runs of `--samples`
samples: the median wall time, the CPU time of this process (all threads) and the
stages summed over chunks (draws and checks, coasts, grid kernel; the rest is
collection, statistics and the validation pass). --shared: only the values that do
not change the path (aero moments, inertias, roll rate, initial yaw): one shared coast.
--free: the free motion (theory.path_curvature false), the baseline of the full
model's cost. --vs-rocketpy N (the RocketPy extra): the embedded case's own coast flown
N times by RocketPy's 6-DOF as `simulate --truth rocketpy` flies it
(analysis/sixdof/from_vehicle.py), side by side with the dispersion's cost per coast.
The machine is shared: the CPU seconds are the load-independent figure.
"""

import argparse
import copy
import os
import statistics
import sys
import time

from yaw_predictor.analysis import dispersion as D
from yaw_predictor.flight.case import case_from_mapping, default_case_path, read_yaml


def _case(shared, free=False):
    data = read_yaml(default_case_path())
    if free:
        data = copy.deepcopy(data)
        data.setdefault('theory', {})['path_curvature'] = False
    if shared:
        data = copy.deepcopy(data)
        data['dispersion'] = {k: v for k, v in data['dispersion'].items()
                              if not k.startswith('trajectory.') or k.endswith('roll_rate0')}
        for k in ('vehicle.mass', 'vehicle.aero.CD'):
            data['dispersion'].pop(k)
    return case_from_mapping(data, default_case_path().parent)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--samples', type=int, default=100000)
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--workers', type=int, default=None, help='numba threads (default 2)')
    ap.add_argument('--shared', action='store_true')
    ap.add_argument('--free', action='store_true', help='the free motion only')
    ap.add_argument('--vs-rocketpy', type=int, default=0, metavar='N',
                    help='also fly the case in RocketPy N times (the RocketPy extra)')
    args = ap.parse_args(argv)
    case = _case(args.shared, args.free)
    t0 = time.perf_counter()
    D.run_dispersion(case, D.BLOCK, seed=0, workers=args.workers)
    print(f'warm-up ({D.BLOCK} samples, numba cache or compile): '
          f'{time.perf_counter() - t0:.2f} s', flush=True)
    walls, cpus, stages = [], [], []
    for i in range(args.repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        res = D.run_dispersion(case, args.samples, seed=i, workers=args.workers)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        stages.append(res.timing)
        print(f'run {i}: {walls[-1]:.2f} s wall, {cpus[-1]:.2f} s CPU; stages '
              + ', '.join(f'{k} {v:.2f} s' for k, v in res.timing.items()), flush=True)
    pts = args.samples * case.points
    w, c = statistics.median(walls), statistics.median(cpus)
    med = {k: statistics.median(s[k] for s in stages) for k in stages[0]}
    print(f'dispersion of the embedded case ({res.summary["path"]}, '
          f'{len(res.job.spec.parameters)} parameters): {args.samples} samples x '
          f'{case.points} points, median of {args.repeat}: {w:.2f} s wall '
          f'({1e9 * w / pts:.0f} ns a point), {c:.2f} s CPU ({1e9 * c / pts:.0f} ns a point); '
          'stages ' + ', '.join(f'{k} {v:.2f} s' for k, v in med.items())
          + f'; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; model '
          f'{res.summary["model"]}')
    if args.vs_rocketpy:
        _vs_rocketpy(args.vs_rocketpy, w / args.samples)
    return 0


def _vs_rocketpy(n, per_coast):
    """Fly the embedded case's coast in RocketPy n times; print the ratio per coast."""
    from yaw_predictor.analysis.sixdof.from_vehicle import rocketpy_coast
    from yaw_predictor.flight.case import load_case
    case = load_case(default_case_path())
    walls = []
    for i in range(n):
        t0 = time.perf_counter()
        coast = rocketpy_coast(case)
        walls.append(time.perf_counter() - t0)
        print(f'RocketPy run {i}: {walls[-1]:.2f} s ({coast.end_reason} at '
              f'{coast.t_end - coast.t0:.1f} s of coast)', flush=True)
    med = statistics.median(walls)
    print(f'per coast: dispersion {1e3 * per_coast:.3f} ms (wall, median), RocketPy 6-DOF '
          f'{med:.2f} s (median of {n}): {med / per_coast:,.0f} times')


if __name__ == '__main__':
    sys.exit(main())
