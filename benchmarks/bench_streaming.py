# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: the streaming update's cost per input sample (the node's hot path).

Run:  .venv/bin/python benchmarks/bench_streaming.py [--rate 1000] [--repeat 5] [--model full]

The embedded default case (ballistic coast to apogee, US76, Mach tables) sampled in
time at `--rate` Hz like a recorded flight (test/conftest.py's Flight), fed sample by
sample to StreamingPredictor.update. Reported, all measured in this run:

- update(): median over `--repeat` whole-flight runs of the mean cost per sample, and
  the median and 99th percentile of single calls in one run;
- the compiled step alone (the numba call, without building the Estimate);
- the same step as plain Python calling the same kernels (the path without numba),
  on the first `--plain` samples: the ratio of the two is the gain of compiling;
- the first-run compile and the cached load, each in a fresh process with its own
  NUMBA_CACHE_DIR (an empty one for the compile);
- with `--imu-rate R` (default 200, 0: skip): the IMU fit (prediction/imu.py) on the
  simulator's Imu of the same case at R Hz, no yaw_measured: the mean cost per Imu
  sample of measure_imu (gates, roll angle, rows, a solve every refit_interval) beside
  the update() it follows.

Goal (issue 13): at most 20 us per sample here; first-run compile at most 20 s.
"""

import argparse
import datetime
import inspect
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.prediction import streaming
from yaw_predictor.prediction.streaming import StreamingPredictor
from yaw_predictor.theory import jit

HEADING_DEG = 30.0


def flight_samples(path, rate_hz):
    """Return the path sampled every 1/rate_hz s as (t, h, vx, vy, vz, p) tuples."""
    s = np.linspace(0.0, path.s_end, 400001)
    st = path.state(s)
    t = np.arange(0.0, float(st.time[-1]), 1.0 / rate_hz)
    ss = path.state(np.interp(t, st.time, s))
    horizontal = ss.speed * np.cos(ss.gamma)
    cols = (t, ss.altitude, horizontal * math.cos(math.radians(HEADING_DEG)),
            horizontal * math.sin(math.radians(HEADING_DEG)), ss.speed * np.sin(ss.gamma),
            np.broadcast_to(ss.roll_rate, t.shape))
    return list(zip(*(c.tolist() for c in cols)))


MODEL = {'gravity_damping': True, 'path_curvature': True}   # --model full (the node's)


def predictor(case):
    """Return a StreamingPredictor of the case's vehicle, atmosphere and disturbance."""
    # The model's options this tree's predictor takes (an older tree: fewer).
    names = inspect.signature(StreamingPredictor).parameters
    return StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                              initial_yaw_rate=case.xi_rate0,
                              **{k: v for k, v in MODEL.items() if k in names})


def run_update(case, samples):
    """Return the wall time (s) of feeding every sample to a fresh predictor."""
    up = predictor(case).update
    t0 = time.perf_counter()
    for x in samples:
        up(*x)
    return time.perf_counter() - t0


def single_calls(case, samples):
    """Return the wall time (s) of each update() call of one run."""
    up = predictor(case).update
    clock = time.perf_counter
    out = []
    for x in samples:
        t0 = clock()
        up(*x)
        out.append(clock() - t0)
    return out


def run_step(case, samples, step):
    """Return the wall time (s) of the bare step over the samples (no Estimate)."""
    sp = predictor(case)
    st, out, tables = sp._st, sp._out, sp._tables
    t0 = time.perf_counter()
    for x in samples:
        step(*x, st, out, *tables)
    return time.perf_counter() - t0


def run_imu(case, rate):
    """Return (update s, measure_imu s, Imu samples, solves) over the simulator's Imu."""
    from yaw_predictor.flight.simulation import simulate, simulation_config_from_mapping
    cfg = simulation_config_from_mapping({'rates_hz': {'yaw_measured': 0.0},
                                          'imu': {'rate_hz': rate,
                                                  'gyro_noise_density': 1e-4,
                                                  'accel_noise_density': 1e-3}})
    fl = simulate(case, cfg)
    imu, vel, alt = (fl.series[k] for k in ('imu', 'velocity', 'altitude'))
    t = imu.time
    v = np.stack([np.interp(t, vel.time, vel.values[:, j]) for j in range(3)], 1).tolist()
    h = np.interp(t, alt.time, alt.values[:, 0]).tolist()
    readings = imu.values.tolist()
    sp = predictor(case)
    sp.enable_imu('both')
    clock = time.perf_counter
    up_s = imu_s = 0.0
    fits = 0
    for i, ti in enumerate(t.tolist()):
        r = readings[i]
        t0 = clock()
        sp.update(ti, h[i], *v[i], r[0])
        t1 = clock()
        got = sp.measure_imu(ti, r[:3], r[3:])
        t2 = clock()
        up_s += t1 - t0
        imu_s += t2 - t1
        fits += got is None
    return up_s, imu_s, len(t), fits


# A fresh process whose numba cache is NUMBA_CACHE_DIR (an empty one: a compile; theory/jit
# honours it): prints compile_step()'s seconds and the cache hits.
_COLD = """
from yaw_predictor.prediction import streaming
print(streaming.compile_step(), sum(streaming._step_c.stats.cache_hits.values()))
"""


def fresh_process_compile(cache_dir):
    """
    Return (wall s, CPU s, stderr, cache hits) of compile_step() in a new process.

    The CPU time (user + system of the child) is the figure that does not depend on
    what else the shared machine runs at the time.
    """
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    r = subprocess.run([sys.executable, '-c', _COLD], env=env, capture_output=True,
                       text=True, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    seconds, hits = r.stdout.split()
    return float(seconds), cpu, r.stderr.strip(), int(hits)


def main():
    """Run the timings and print them with the command and the date."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--rate', type=float, default=1000.0, help='sample rate, Hz')
    ap.add_argument('--repeat', type=int, default=5, help='whole-flight runs')
    ap.add_argument('--plain', type=int, default=3000,
                    help='samples for the plain-Python step')
    ap.add_argument('--imu-rate', type=float, default=200.0,
                    help='Imu rate of the IMU fit timing, Hz (0: skip)')
    ap.add_argument('--model', choices=('full', 'free'), default='full',
                    help="full: gravity's damping and the forced response (the node's "
                    "default); free: Eq. 3's free motion")
    args = ap.parse_args()
    if args.model == 'free':
        MODEL.update(gravity_damping=False, path_curvature=False)
    print(f'command: {" ".join([os.path.basename(sys.executable)] + sys.argv)}')
    print(f'date: {datetime.datetime.now().astimezone().isoformat(timespec="seconds")}')
    print(f'numba: {jit.numba.__version__ if jit.AVAILABLE else "absent"}; '
          f'cpus: {os.cpu_count()}')

    with tempfile.TemporaryDirectory() as cache:
        first, first_cpu, said, hits0 = fresh_process_compile(cache)
        cached, cached_cpu, said_again, hits1 = fresh_process_compile(cache)
    print(f'first-run compile (fresh process, empty cache): {first:.2f} s wall in '
          f'compile_step (process CPU incl. imports {first_cpu:.2f} s, cache hits {hits0}); '
          f'stderr: {said!r}')
    print(f'cached load (fresh process): {cached:.2f} s wall (process CPU '
          f'{cached_cpu:.2f} s, cache hits {hits1}); stderr: {said_again!r}')

    case = load_case(default_case_path())
    samples = flight_samples(case.path, args.rate)
    n = len(samples)
    print(f'flight: default case, {n} samples at {args.rate:g} Hz '
          f'({samples[-1][0]:.1f} s of coast)')
    streaming.compile_step()
    run_update(case, samples[:1000])   # warm
    per = [run_update(case, samples) / n for _ in range(args.repeat)]
    calls = np.array(single_calls(case, samples))
    step = statistics.median(run_step(case, samples, streaming._step_c) / n
                             for _ in range(args.repeat))
    m = min(args.plain, n)
    with np.errstate(all='ignore'):
        plain = statistics.median(run_step(case, samples[:m], streaming._step) / m
                                  for _ in range(3))
    compiled_head = statistics.median(run_step(case, samples[:m], streaming._step_c) / m
                                      for _ in range(3))
    us = 1e6
    print(f'update(): {statistics.median(per) * us:.2f} us/sample (median of {args.repeat} '
          f'runs; min {min(per) * us:.2f}, max {max(per) * us:.2f})')
    print(f'update() single calls: median {np.median(calls) * us:.2f} us, '
          f'p99 {np.percentile(calls, 99) * us:.2f} us, max {calls.max() * us:.1f} us')
    print(f'compiled step alone: {step * us:.2f} us/sample '
          f'(Estimate and Python side: {(statistics.median(per) - step) * us:.2f} us)')
    print(f'plain-Python step (same kernels, no numba), first {m} samples: '
          f'{plain * us:.1f} us/sample; compiled on the same samples '
          f'{compiled_head * us:.2f} us: {plain / compiled_head:.0f}x')
    print(f'update() vs plain-Python step: {plain / statistics.median(per):.0f}x')
    if args.imu_rate > 0 and hasattr(StreamingPredictor, 'measure_imu'):
        up_s, imu_s, m_imu, fits = run_imu(case, args.imu_rate)
        print(f'IMU fit at {args.imu_rate:g} Hz ({m_imu} Imu samples, {fits} fits taken): '
              f'measure_imu {imu_s / m_imu * us:.2f} us/sample beside update() '
              f'{up_s / m_imu * us:.2f} us/sample')
    goal = statistics.median(per) * us <= 20.0 and first <= 20.0
    print(f'goal (<= 20 us/sample, first compile <= 20 s): {"met" if goal else "NOT met"}')


if __name__ == '__main__':
    main()
