# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: a 100 x 100 stability map of ascents, both engines, against case by case.

Usage: .venv/bin/python benchmarks/bench_maps.py [--repeat 5] [--loop-cases 200]
       [--no-cold]

In one run, on the embedded default case (ballistic coast, 2,000 points a case):
- the grid: `maps.evaluate_grid` over gamma_deg x speed0 (10,000 distinct coasts,
  integrated together) and over roll_rate x CM_alpha (one shared coast), with the
  numba engine and with the numpy engine (the baseline), two threads and one;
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
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.prediction.batch import predict
from yaw_predictor.prediction.maps import grid as maps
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
from yaw_predictor.flight.case import default_case_path, load_case
case = load_case(default_case_path())
case.points = 50
t1 = time.perf_counter()
maps.evaluate_grid(case, [maps.parse_sweep('gamma_deg=60:88:2')], engine='numba')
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
    ascents = [maps.parse_sweep(t) for t in ASCENTS]
    shared = [maps.parse_sweep(t) for t in SHARED]
    for engine in maps.ENGINES:   # warm up: tables, the numba kernels (cache or compile)
        maps.evaluate_grid(case, [maps.parse_sweep('gamma_deg=60:88:3')], engine=engine)
        maps.evaluate_grid(case, [maps.parse_sweep('roll_rate=5:40:3')], engine=engine)
    n = maps.build_grid(case, ascents).size
    print(f'grid {n} cases x {case.points} points, default case ({case.vehicle.name}); '
          f'{os.cpu_count()} CPUs, numba threading layer: {_layer()}')

    timing = {}
    for engine in maps.ENGINES:
        timing[engine] = (
            _median_time(lambda: maps.evaluate_grid(case, ascents, engine=engine),
                         args.repeat),
            _median_time(lambda: maps.evaluate_grid(case, ascents, workers=1, engine=engine),
                         args.repeat),
            _median_time(lambda: maps.evaluate_grid(case, shared, engine=engine),
                         args.repeat))
    result = maps.evaluate_grid(case, ascents)
    grid = result.grid
    base = maps.evaluate_grid(case, ascents, engine='numpy').columns
    agree = max(float(np.max(np.abs(result.columns[k] / base[k] - 1.0)))
                for k in ('peak_amplification', 'final_amplification'))

    pick = np.linspace(0, n - 1, args.loop_cases).round().astype(int)
    cases = []
    t0 = time.perf_counter()
    for f in pick:
        cases.append(maps.case_at(case, grid, f))   # BallisticCoast (DOP853) per case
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
        ci = maps.case_at(case, grid, f)
        t1 = time.perf_counter()
        predict(ci, method='exact')
        per_exact.append(time.perf_counter() - t1)
    t_exact_med = statistics.median(per_exact)

    print(f'median of {args.repeat}; wall and CPU seconds (CPU: all threads of this process; '
          'the machine may be shared)')
    print(f'{"map":44s} {"engine":>6s} {"wall":>7s} {"CPU":>7s} {"numpy/numba":>12s}')
    names = ('gamma_deg x speed0, 2 threads', 'gamma_deg x speed0, 1 thread',
             'roll_rate x CM_alpha (shared coast), 2 thr.')
    for k, name in enumerate(names):
        for engine in maps.ENGINES:
            wall, cpu = timing[engine][k]
            ratio = wall / timing['numba'][k][0]
            print(f'{name:44s} {engine:>6s} {wall:7.2f} {cpu:7.2f} '
                  + (f'{ratio:11.1f}x' if engine == 'numpy' else ''))
    points = n * case.points
    print('ns per point (wall, 2 threads | 1 thread | shared coast, 2 threads):')
    for engine in maps.ENGINES:
        print(f'  {engine:6s} ' + ' | '.join(f'{1e9 * timing[engine][k][0] / points:7.1f}'
                                             for k in range(3)))
    print(f'numba vs numpy on the grid: amplifications within {agree:.1e} relative')
    if not args.no_cold:
        with tempfile.TemporaryDirectory() as d:
            imp, cold = _first_map_seconds(d)
            _, warm = _first_map_seconds(d)
        print(f'numba kernels: first map in a fresh process {cold:.1f} s with an empty '
              f'cache (the compile), {warm:.2f} s with it filled; import {imp:.2f} s')

    t_grid = timing['numba'][0][0]
    print(f'{"method":58s} {"seconds":>10s} {"vs grid":>9s}')
    rows = [
        ('map grid gamma_deg x speed0, numba, 2 threads', t_grid),
        ('  same, numpy engine', timing['numpy'][0][0]),
        (f'loop per case, coast+sample+evaluate (x{n / len(pick):.0f} from {len(pick)})',
         t_loop),
        ('  of which sample_path+wkb.evaluate+critical only', t_loop_eval),
        (f'exact method, 10 points ({sum(per_exact):.1f} s measured)', sum(per_exact)),
        (f'exact method, whole grid (median {t_exact_med:.2f} s a case x {n})',
         t_exact_med * n),
    ]
    for name, t in rows:
        print(f'{name:58s} {t:10.2f} {t / t_grid:9.1f}')
    print(f'per case: grid {1e3 * t_grid / n:.3f} ms, loop {1e3 * t_loop / n:.2f} ms, '
          f'exact {t_exact_med:.2f} s; goal: whole grid < 2 s: '
          f'{"met" if t_grid < 2.0 else "missed"} ({t_grid:.2f} s wall, '
          f'{timing["numba"][0][1]:.2f} s CPU)')


def _layer():
    try:
        import numba
        return numba.threading_layer()
    except (ImportError, ValueError):
        return 'none'


if __name__ == '__main__':
    main()
