# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: the node's forecast (physics/forecast.py) from mid-flight of the default case.

Run:  .venv/bin/python benchmarks/bench_forecast.py [--repeat 200]

The state and mode arms come from a StreamingPredictor fed the embedded default coast
at 100 Hz for `--at` seconds (5 s: 14 km, below the critical crossing, so the forecast
runs to apogee and finds it). Reported: the median wall time of forecast() and of
propagate() alone, and how much a second Python thread progresses while a worker thread
forecasts at 10 Hz, as the node's does, against its progress alone (1.0: the forecast
never holds the GIL), with its longest stall.
"""

import argparse
import math
import statistics
import threading
import time

import numpy as np

from yaw_predictor.case import default_case_path, load_case
from yaw_predictor.physics import forecast as fc_mod
from yaw_predictor.physics.streaming import StreamingPredictor


def median_time(fn, repeat, warmup=3):
    """Median wall time (s) of fn() over `repeat` calls after `warmup` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def state_at(case, seconds, rate=100.0):
    """Return a StreamingPredictor fed the case's coast for `seconds` at `rate` Hz."""
    path = case.path
    s = np.linspace(0.0, path.s_end, 200001)
    st = path.state(s)
    t = np.arange(0.0, seconds, 1.0 / rate)
    ss = path.state(np.interp(t, st.time, s))
    horiz = ss.speed * np.cos(ss.gamma)
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0)
    for i in range(len(t)):
        sp.update(float(t[i]), float(ss.altitude[i]), float(horiz[i]), 0.0,
                  float(ss.speed[i] * math.sin(ss.gamma[i])), float(ss.roll_rate[i]))
    return sp


def ticks(seconds):
    """Return the iterations of a tiny Python loop over `seconds`, and its longest gap (s)."""
    n, gap = 0, 0.0
    now = time.perf_counter()
    end = now + seconds
    while now < end:
        last, now = now, time.perf_counter()
        gap = max(gap, now - last)
        n += 1
    return n, gap


def concurrent_share(run, seconds, rate_hz=10.0):
    """
    Return a Python loop's progress with `run` at rate_hz in a worker thread, over alone.

    The node's forecast worker does the same at ~10 Hz: what the GIL-holding part of
    each run costs the executor thread shows as lost progress and as its longest stall.
    """
    alone, gap_alone = ticks(seconds)
    stop = threading.Event()

    def worker():
        while not stop.wait(1.0 / rate_hz):
            run()

    th = threading.Thread(target=worker)
    th.start()
    shared, gap = ticks(seconds)
    stop.set()
    th.join()
    return shared / alone, gap_alone, gap


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeat', type=int, default=200)
    ap.add_argument('--at', type=float, default=5.0, help='forecast start (s of flight)')
    args = ap.parse_args()
    case = load_case(default_case_path())
    sp = state_at(case, args.at)
    veh, atm = case.vehicle, case.atmosphere
    t0 = time.perf_counter()
    first = fc_mod.forecast(veh, atm, sp.state(), sp.arms(), sp.rho_max)
    t_first = time.perf_counter() - t0

    def one():
        return fc_mod.forecast(veh, atm, sp.state(), sp.arms(), sp.rho_max)

    def prop():
        t, s, h, v, g, p = sp.state()
        return fc_mod.propagate(veh, atm, t, s, h, v, g, p)

    t_fc = median_time(one, args.repeat)
    t_prop = median_time(prop, args.repeat)
    share, gap_alone, gap = concurrent_share(one, 3.0)
    print(f'forecast from t = {args.at:g} s: {len(first.path.s)} points, '
          f'end {first.path.end_reason}, crossing '
          f'{"none" if first.crossing is None else f"{first.crossing.altitude:.0f} m"}')
    print(f'first call (compile or cache load included): {t_first * 1e3:.1f} ms')
    print(f'forecast(): median {t_fc * 1e3:.3f} ms over {args.repeat}')
    print(f'propagate(): median {t_prop * 1e3:.3f} ms')
    print(f'a Python thread while a worker thread forecasts at 10 Hz: {share:.3f} of its '
          f'progress alone; longest stall {gap * 1e3:.2f} ms ({gap_alone * 1e3:.2f} alone)')


if __name__ == '__main__':
    main()
