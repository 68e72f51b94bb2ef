# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: a 100 x 100 stability map of ascents against case-by-case evaluation.

Usage: .venv/bin/python benchmarks/bench_maps.py [--repeat 3] [--loop-cases 200]

In one run, on the embedded default case (ballistic coast, 2,000 points a case):
- the grid: `maps.evaluate_grid` over gamma_deg x speed0 (10,000 distinct coasts,
  integrated together) and over roll_rate x CM_alpha (one shared coast);
- the same grid case by case through the batch API: for each case its own
  BallisticCoast, sample_path, wkb.evaluate(motion=False) and the critical root,
  timed on `--loop-cases` cases spread over the grid and extrapolated to 10,000;
- the exact method (predict(case, 'exact'), the numerical solution of Eq. 3) on 10
  grid points, extrapolated likewise.
Prints medians and ratios.
"""

import argparse
import statistics
import time

import numpy as np

from yaw_predictor import maps
from yaw_predictor.case import default_case_path, load_case
from yaw_predictor.physics import critical, wkb
from yaw_predictor.physics.coefficients import sample_path
from yaw_predictor.predict import predict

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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--repeat', type=int, default=3)
    ap.add_argument('--loop-cases', type=int, default=200)
    ap.add_argument('--exact-cases', type=int, default=10)
    args = ap.parse_args()

    case = load_case(default_case_path())
    ascents = [maps.parse_sweep(t) for t in ASCENTS]
    shared = [maps.parse_sweep(t) for t in SHARED]
    maps.evaluate_grid(case, [maps.parse_sweep('roll_rate=5:40:3')])  # warm up tables
    n = maps.build_grid(case, ascents).size
    print(f'grid {n} cases x {case.points} points, default case ({case.vehicle.name})')

    t_grid, c_grid = _median_time(lambda: maps.evaluate_grid(case, ascents), args.repeat)
    t_grid1, c_grid1 = _median_time(lambda: maps.evaluate_grid(case, ascents, workers=1),
                                    args.repeat)
    t_shared, c_shared = _median_time(lambda: maps.evaluate_grid(case, shared), args.repeat)
    result = maps.evaluate_grid(case, ascents)
    grid = result.grid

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

    print(f'CPU seconds of this process (the machine may be shared): grid {c_grid:.2f} '
          f'(2 threads), {c_grid1:.2f} (1 thread), shared coast {c_shared:.2f}')
    print(f'{"method":58s} {"seconds":>10s} {"vs grid":>9s}')
    rows = [
        (f'map grid gamma_deg x speed0 (median of {args.repeat})', t_grid),
        ('  same, one thread', t_grid1),
        (f'map grid roll_rate x CM_alpha, shared coast (median of {args.repeat})', t_shared),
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
          f'{"met" if t_grid < 2.0 else "missed"} ({t_grid:.2f} s)')


if __name__ == '__main__':
    main()
