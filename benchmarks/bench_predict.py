# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: `predict` (the closed form) against `predict(method='exact')`, same process.

Run:  .venv/bin/python benchmarks/bench_predict.py [--points 10000] [--rounds 5]
                                                   [--gravity-damping case|on|off]

The embedded default case at `--points` points. Timed: predict(case) (the compiled
batch engine), path sampling included (the coast's states at the points, the
atmosphere, Eq. 4, the WKB solution, the critical density and whatever else predict
adds); load_case (which integrates the coast) on its own; predict(case,
method='exact') (the numerical solution of Eq. 3). The machine is shared, so the
methods are interleaved: each round times the exact method once and the closed form
`--repeat` times around it, and prints the load beside its figures. The summary takes
medians over the rounds. Then the compiled predict's parts: the path's states, the
batch engine (wkb_compiled.evaluate_path) without and with its forced-response stages,
on one and on two threads, predict on one, two and as `two_threads` chooses by the
machine's load, and predict without the confidence band, as wall and CPU (thread)
time medians.
Goal (issue 13): the closed form at least 1000x faster than the exact solution.
"""

import argparse
from dataclasses import replace
import datetime
import os
import statistics
import sys
import time

from timing import median_time
from yaw_predictor.flight.case import default_case_path, load_case, sample_distances
from yaw_predictor.prediction.batch import predict
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory import wkb_compiled
from yaw_predictor.theory.coefficients import path_has_gravity


def load():
    """Return 'load average L1 L5, R running' (R: runnable tasks now, /proc/loadavg)."""
    try:
        with open('/proc/loadavg', encoding='ascii') as f:
            fields = f.read().split()
        return f'load {fields[0]} {fields[1]}, {fields[3].split("/")[0]} running'
    except OSError:
        return f'load {os.getloadavg()[0]:.2f}'


def medians(fns, repeat):
    """Time the functions interleaved, `repeat` calls each; return (wall, cpu) medians."""
    for fn in fns:
        fn()
    wall = [[] for _ in fns]
    cpu = [[] for _ in fns]
    for _ in range(repeat):
        for j, fn in enumerate(fns):
            t0, c0 = time.perf_counter(), time.thread_time()
            fn()
            cpu[j].append(time.thread_time() - c0)
            wall[j].append(time.perf_counter() - t0)
    return ([statistics.median(w) for w in wall], [statistics.median(c) for c in cpu])


def parts(case, repeat):
    """Print the compiled predict's parts: states, the engine (1 and 2 threads), the rest."""
    s = sample_distances(case)
    st = case.path.state(s)
    gravity = bool(case.gravity_damping and path_has_gravity(case.path))
    dxi0 = case.dxi0_ds

    def threads(fn, count):
        def run():
            wkb_compiled.THREADS = count
            try:
                fn()
            finally:
                wkb_compiled.THREADS = None
        return run

    def engine(forced):
        def run():
            wkb_compiled.evaluate_path(st, case.atmosphere, case.vehicle, K.KD_CORRECTED,
                                       gravity, case.xi0, dxi0, forced=forced)
        return run

    def whole():
        predict(case)

    def confidence_off():
        predict(case, with_confidence=False)

    # predict's engine call: with the forced response where the case has it.
    names = ('path states (path.state)', 'engine, 1 thread', 'engine, 2 threads',
             'engine + forced, 1 thread', 'engine + forced, 2 threads',
             'predict, 1 thread', 'predict, 2 threads', 'predict, threads by load',
             'predict, no confidence, 1 th')
    wall, cpu = medians((lambda: case.path.state(s), threads(engine(False), 1),
                         threads(engine(False), 2), threads(engine(gravity), 1),
                         threads(engine(gravity), 2), threads(whole, 1), threads(whole, 2),
                         whole, threads(confidence_off, 1)), repeat)
    print(f'parts of the compiled predict at {len(s)} points, medians of {repeat} '
          f'interleaved calls ({load()}):')
    for name, w, c in zip(names, wall, cpu):
        print(f'  {name:28s} wall {w * 1e3:8.3f} ms   cpu (this thread) {c * 1e3:8.3f} ms')
    print(f'  {"forced stages":28s} cpu {(cpu[3] - cpu[1]) * 1e3:8.3f} ms (1 thread: engine'
          ' + forced - engine)')
    rest = cpu[5] - cpu[0] - cpu[3]
    print(f'  {"predict beyond the engine":28s} cpu {rest * 1e3:8.3f} ms (1 thread: predict'
          ' - states - engine + forced)')
    print(f'  {"confidence band":28s} cpu {(cpu[5] - cpu[8]) * 1e3:8.3f} ms (1 thread: predict'
          ' - predict without it)')


def main(argv=None):
    """Print the figures and the ratios against the exact method."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--points', type=int, default=10000)
    ap.add_argument('--repeat', type=int, default=30, help='closed-form calls a round')
    ap.add_argument('--rounds', type=int, default=5, help='exact solutions, one a round')
    ap.add_argument('--gravity-damping', choices=('case', 'on', 'off'), default='case',
                    help="theory.gravity_damping: the case's, or on / off (off: the paper's "
                         'Eq. 3, without the path-curvature forcing)')
    args = ap.parse_args(argv)
    print(f'# bench_predict {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} '
          f'UTC: {" ".join(sys.argv)}')
    print(f'# {os.cpu_count()} cores, {load()}')
    t0 = time.perf_counter()
    predict(load_case(default_case_path()))
    print(f'first predict in this process (compile or cache load): '
          f'{time.perf_counter() - t0:.2f} s')
    t_load = median_time(lambda: load_case(default_case_path()), 5)
    case = replace(load_case(default_case_path()), points=args.points)
    if args.gravity_damping != 'case':
        case = replace(case, gravity_damping=args.gravity_damping == 'on')
    print(f'points: {args.points}; gravity_damping {case.gravity_damping}; load_case (coast '
          f'integration), median: {t_load * 1e3:.2f} ms')
    rows = []
    for r in range(args.rounds):
        (t_before,), _ = medians((lambda: predict(case),), max(1, args.repeat // 2))
        t_exact = median_time(lambda: predict(case, method='exact'), 1, warmup=int(r == 0))
        (t_after,), _ = medians((lambda: predict(case),), args.repeat)
        t_wkb = statistics.median((t_before, t_after))
        rows.append((t_wkb, t_exact))
        print(f'round {r + 1}: wkb {t_wkb * 1e3:8.3f} ms  exact {t_exact * 1e3:9.1f} ms  '
              f'exact/wkb {t_exact / t_wkb:6.0f}x  ({load()})')
    t_wkb, t_exact = (statistics.median(c) for c in zip(*rows))
    print(f'predict wkb, median:                   {t_wkb * 1e3:9.3f} ms')
    print(f'predict exact, median:                 {t_exact * 1e3:9.1f} ms')
    print(f'ratio exact / wkb: {t_exact / t_wkb:8.0f}x   (goal >= 1000x; rounds '
          f'{min(e / n for n, e in rows):.0f}-{max(e / n for n, e in rows):.0f}x)')
    parts(case, args.repeat)


if __name__ == '__main__':
    main()
