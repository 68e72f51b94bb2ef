# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: the batch engine alone (wkb_compiled.evaluate_path), one thread, CPU.

Run:  .venv/bin/python benchmarks/bench_batch_engine.py [--points 10000] [--repeat 300]

The embedded default case's path states at `--points` points, sampled once; timed:
evaluate_path without and with the forced response, thread CPU time medians. Small
and quick, so that two trees can be alternated (PYTHONPATH=that tree) on a shared
machine.
"""

import argparse
from dataclasses import replace
import statistics
import time

from yaw_predictor.flight.case import default_case_path, load_case, sample_distances
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory import wkb_compiled


def main(argv=None):
    """Print the engine's CPU time medians, free and with the forcing."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--points', type=int, default=10000)
    ap.add_argument('--repeat', type=int, default=300)
    args = ap.parse_args(argv)
    case = replace(load_case(default_case_path()), points=args.points)
    st = case.path.state(sample_distances(case))
    wkb_compiled.THREADS = 1
    for forced in (False, True):
        def run():
            wkb_compiled.evaluate_path(st, case.atmosphere, case.vehicle, K.KD_CORRECTED,
                                       True, case.xi0, case.dxi0_ds, forced=forced)
        run()
        times = []
        for _ in range(args.repeat):
            c0 = time.thread_time()
            run()
            times.append(time.thread_time() - c0)
        print(f'evaluate_path, {args.points} points, forced={forced}: cpu median '
              f'{statistics.median(times) * 1e3:.3f} ms over {args.repeat}')


if __name__ == '__main__':
    main()
