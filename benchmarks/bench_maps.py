# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: a 100 x 100 stability map of ascents: full and free model, against case by case.

Usage: .venv/bin/python benchmarks/bench_maps.py [--repeat 5] [--loop-cases 200]
       [--no-cold]

In one run, on the embedded default case (ballistic coast, 2,000 points a case):
- the grid: `maps.evaluate_grid` over gamma_deg x speed0 (10,000 distinct coasts,
  integrated together) and over roll_rate x CM_alpha (one shared coast), with the
  full model (the forced response to the path's curvature, the default) and the free
  motion (theory.path_curvature false: the baseline, what maps computed before the
  forcing), two threads and one; the numpy test oracle (test/maps_oracle.py) of the
  free motion on the shared coast, for the compiled engine's gain;
- the numba kernels' cold compile: the first map in a fresh process with an empty
  numba cache, against the same with the cache filled (--no-cold skips it);
- the same grid case by case through the batch API: for each case its own
  BallisticCoast, sample_path, wkb.evaluate(motion=False) and the critical root,
  timed on `--loop-cases` cases spread over the grid and extrapolated to 10,000;
- the exact method (predict(case, 'exact'), the numerical solution of Eq. 3) on 10
  grid points, extrapolated likewise.
Prints medians (wall and CPU seconds of this process, all its threads) and ratios.
"""

import argparse
from dataclasses import replace
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.prediction.batch import predict
from yaw_predictor.prediction.maps import grid as maps
from yaw_predictor.prediction.maps.sweep import build_grid, case_at, parse_sweep
from yaw_predictor.theory import critical, wkb
from yaw_predictor.theory.coefficients import sample_path

ASCENTS = ('gamma_deg=60:88:100', 'speed0=900:1600:100')
SHARED = ('roll_rate=5:40:100', 'CM_alpha=-30:-5:100')


def _median_time(fn, repeat):
    """Median wall time and median CPU time of this process (all its threads)."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def _loop_case(ci):
    s = np.linspace(0.0, ci.path.s_end, ci.points)
    c = sample_path(ci.path, ci.vehicle, ci.atmosphere, s)
    r = wkb.evaluate(c, ci.xi0, ci.dxi0_ds, motion=False)
    rho_cr = critical.physical_root(c.k, c.D, c.M, c.G, c.T, rho_max=float(c.density.max()))
    critical.first_crossing(s, c.density, rho_cr)
    return float(r.upper.max()), float(r.delta_max[-1])


_COLD = """
import time
t0 = time.perf_counter()
from yaw_predictor.prediction.maps import grid as maps
from yaw_predictor.prediction.maps.sweep import parse_sweep
from yaw_predictor.flight.case import default_case_path, load_case
case = load_case(default_case_path())
case.points = 50
t1 = time.perf_counter()
maps.evaluate_grid(case, [parse_sweep('gamma_deg=60:88:2')])
print(t1 - t0, time.perf_counter() - t1)
"""


def _first_map_seconds(cache_dir):
    """(import seconds, first tiny coast map seconds) in a fresh process."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, '-c', _COLD], capture_output=True, text=True,
                         env=env, check=True).stdout.split()
    return float(out[0]), float(out[1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--repeat', type=int, default=5)
    ap.add_argument('--loop-cases', type=int, default=200)
    ap.add_argument('--exact-cases', type=int, default=10)
    ap.add_argument('--no-cold', action='store_true', help='skip the cold-compile timing')
    args = ap.parse_args()

    case = load_case(default_case_path())
    free = replace(case, path_curvature=False)
    models = {'full': case, 'free': free}
    ascents = [parse_sweep(t) for t in ASCENTS]
    shared = [parse_sweep(t) for t in SHARED]
    for c in models.values():   # warm up: tables, the numba kernels (cache or compile)
        maps.evaluate_grid(c, [parse_sweep('gamma_deg=60:88:3')])
        maps.evaluate_grid(c, [parse_sweep('roll_rate=5:40:3')])
    n = build_grid(case, ascents).size
    print(f'grid {n} cases x {case.points} points, default case ({case.vehicle.name}); '
          f'{os.cpu_count()} CPUs, numba threading layer: {_layer()}')

    timing = {}
    for name, c in models.items():
        timing[name] = (
            _median_time(lambda: maps.evaluate_grid(c, ascents), args.repeat),
            _median_time(lambda: maps.evaluate_grid(c, ascents, workers=1), args.repeat),
            _median_time(lambda: maps.evaluate_grid(c, shared), args.repeat))
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
    import maps_oracle
    oracle = _median_time(lambda: maps_oracle.evaluate(free, shared), 1)
    result = maps.evaluate_grid(free, shared)
    base = maps_oracle.evaluate(free, shared)
    agree = float(np.max(np.abs(result.columns['peak_upper_rad'] / base['peak_upper_rad']
                                - 1.0)))
    grid = maps.evaluate_grid(case, ascents).grid

    pick = np.linspace(0, n - 1, args.loop_cases).round().astype(int)
    cases = []
    t0 = time.perf_counter()
    for f in pick:
        cases.append(case_at(free, grid, f))   # BallisticCoast (DOP853) per case
    t_paths = time.perf_counter() - t0
    per_eval = []
    for ci in cases:
        t1 = time.perf_counter()
        _loop_case(ci)
        per_eval.append(time.perf_counter() - t1)
    t_loop = (t_paths + sum(per_eval)) / len(pick) * n
    t_loop_eval = sum(per_eval) / len(pick) * n

    epick = np.linspace(0, n - 1, args.exact_cases).round().astype(int)
    per_exact = []
    for f in epick:
        ci = case_at(case, grid, f)
        t1 = time.perf_counter()
        predict(ci, method='exact')
        per_exact.append(time.perf_counter() - t1)
    t_exact_med = statistics.median(per_exact)

    print(f'median of {args.repeat}; wall and CPU seconds (CPU: all threads of this process; '
          'the machine may be shared)')
    print(f'{"map":44s} {"model":>6s} {"wall":>7s} {"CPU":>7s} {"full/free":>10s}')
    names = ('gamma_deg x speed0, 2 threads', 'gamma_deg x speed0, 1 thread',
             'roll_rate x CM_alpha (shared coast), 2 thr.')
    for k, label in enumerate(names):
        for name in models:
            wall, cpu = timing[name][k]
            ratio = wall / timing['free'][k][0]
            print(f'{label:44s} {name:>6s} {wall:7.2f} {cpu:7.2f} '
                  + (f'{ratio:9.2f}x' if name == 'full' else ''))
    points = n * case.points
    print('ns per point (wall, 2 threads | 1 thread | shared coast, 2 threads):')
    for name in models:
        print(f'  {name:6s} ' + ' | '.join(f'{1e9 * timing[name][k][0] / points:7.1f}'
                                           for k in range(3)))
    print(f'numpy oracle, free motion, shared coast: {oracle[0]:.2f} s wall, '
          f'{oracle[0] / timing["free"][2][0]:.1f}x the compiled engine; peaks within '
          f'{agree:.1e} relative')
    if not args.no_cold:
        with tempfile.TemporaryDirectory() as d:
            imp, cold = _first_map_seconds(d)
            _, warm = _first_map_seconds(d)
        print(f'numba kernels: first map in a fresh process {cold:.1f} s with an empty '
              f'cache (the compile), {warm:.2f} s with it filled; import {imp:.2f} s')

    t_grid = timing['full'][0][0]
    print(f'{"method":58s} {"seconds":>10s} {"vs grid":>9s}')
    rows = [
        ('map grid gamma_deg x speed0, full model, 2 threads', t_grid),
        ('  same, free motion', timing['free'][0][0]),
        (f'loop per case, coast+sample+evaluate (x{n / len(pick):.0f} from {len(pick)})',
         t_loop),
        ('  of which sample_path+wkb.evaluate+critical only (free motion)', t_loop_eval),
        (f'exact method, 10 points ({sum(per_exact):.1f} s measured)', sum(per_exact)),
        (f'exact method, whole grid (median {t_exact_med:.2f} s a case x {n})',
         t_exact_med * n),
    ]
    for name, t in rows:
        print(f'{name:58s} {t:10.2f} {t / t_grid:9.1f}')
    print(f'per case: grid {1e3 * t_grid / n:.3f} ms, loop {1e3 * t_loop / n:.2f} ms, '
          f'exact {t_exact_med:.2f} s; goal: whole grid < 2 s: '
          f'{"met" if t_grid < 2.0 else "missed"} ({t_grid:.2f} s wall, '
          f'{timing["full"][0][1]:.2f} s CPU)')


def _layer():
    try:
        import numba
        return numba.threading_layer()
    except (ImportError, ValueError):
        return 'none'


if __name__ == '__main__':
    main()
