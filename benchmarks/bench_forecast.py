# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: the node's forecast (physics/forecast.py) from mid-flight of the default case.

Run:  .venv/bin/python benchmarks/bench_forecast.py [--repeat 200] [--at 5] [--model full]

--model full (the node's default: gravity's damping and the path-curvature forcing, the
forecast continuing the predictor's forced response) or free (Eq. 3's free motion).
Arguments the forecast of an older tree does not take are left out, so the same script
measures a tree before and after a change (PYTHONPATH=that tree).

The state and mode arms come from a StreamingPredictor fed the embedded default coast
at 100 Hz for `--at` seconds (5 s: 14 km, below the critical crossing, so the forecast
runs to apogee and finds it). Reported: the median wall time of forecast() and of
propagate() alone, and of the compiled stages that run without the GIL (the node's
worker thread holds the interpreter only for the rest).
"""

import argparse
import inspect
import math
import time

import numpy as np

from timing import median_time
from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.prediction import forecast as fc_mod
from yaw_predictor.prediction.streaming import StreamingPredictor


def _accepted(fn, **kwargs):
    """Return the keyword arguments among kwargs that fn takes."""
    names = inspect.signature(fn).parameters
    return {k: v for k, v in kwargs.items() if k in names}


def state_at(case, seconds, rate=100.0, full=True):
    """Return a StreamingPredictor fed the case's coast for `seconds` at `rate` Hz."""
    path = case.path
    s = np.linspace(0.0, path.s_end, 200001)
    st = path.state(s)
    t = np.arange(0.0, seconds, 1.0 / rate)
    ss = path.state(np.interp(t, st.time, s))
    horiz = ss.speed * np.cos(ss.gamma)
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0, **_accepted(
        StreamingPredictor, gravity_damping=full, path_curvature=full))
    for i in range(len(t)):
        sp.update(float(t[i]), float(ss.altitude[i]), float(horiz[i]), 0.0,
                  float(ss.speed[i] * math.sin(ss.gamma[i])), float(ss.roll_rate[i]))
    return sp


def nogil_share(fc_mod, veh, atm, sp, repeat):
    """
    Median time (s) of the forecast's compiled stages, which run without the GIL.

    None where the forecast has none (before the kernels port, or without numba): then
    it holds the GIL for all of its wall time.
    """
    stages = [getattr(fc_mod, name, None) for name in ('_propagate', '_bounds')]
    if not all(hasattr(f, 'py_func') for f in stages):
        return None
    tables = fc_mod._tables(veh, atm)
    table, mass_props, knots, values, counts, drag = tables
    t, s, h, v, g, p = sp.state()
    (m_n, _), (m_p, _) = sp.arms()
    path = fc_mod.propagate(veh, atm, t, s, h, v, g, p)
    a = (t, s, h, v, g, 120e3, 1000.0, 5000.0, 2000, table, knots, values, counts, drag)
    b = (path.s, path.altitude, path.speed, path.gamma, path.roll_rate, table, mass_props,
         knots, values, counts, sp.rho_max, 0.5, False, abs(m_n), abs(m_p), 0.0)
    return median_time(lambda: (stages[0](*a), stages[1](*b)), repeat, warmup=3)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeat', type=int, default=200)
    ap.add_argument('--at', type=float, default=5.0, help='forecast start (s of flight)')
    ap.add_argument('--model', choices=('full', 'free'), default='full')
    args = ap.parse_args()
    full = args.model == 'full'
    case = load_case(default_case_path())
    sp = state_at(case, args.at, full=full)
    veh, atm = case.vehicle, case.atmosphere
    extra = {'gravity_damping': full, 'path_curvature': full,
             'branch_sign': sp.branch_sign}
    if full and hasattr(sp, 'forced_response'):
        extra.update(delta_max=sp.estimate.delta_max, forced0=sp.forced_state())
    extra = _accepted(fc_mod.forecast, **extra)

    def one():
        return fc_mod.forecast(veh, atm, sp.state(), sp.arms(), sp.rho_max, **extra)

    t0 = time.perf_counter()
    first = one()
    t_first = time.perf_counter() - t0

    def prop():
        t, s, h, v, g, p = sp.state()
        return fc_mod.propagate(veh, atm, t, s, h, v, g, p)

    t_fc = median_time(one, args.repeat, warmup=3)
    t_prop = median_time(prop, args.repeat, warmup=3)
    t_nogil = nogil_share(fc_mod, veh, atm, sp, args.repeat)
    print(f'forecast ({args.model} model) from t = {args.at:g} s: {len(first.path.s)} points, '
          f'end {first.path.end_reason}, crossing '
          f'{"none" if first.crossing is None else f"{first.crossing.altitude:.0f} m"}')
    print(f'first call (compile or cache load included): {t_first * 1e3:.1f} ms')
    print(f'forecast(): median {t_fc * 1e3:.3f} ms over {args.repeat}')
    print(f'propagate(): median {t_prop * 1e3:.3f} ms')
    if t_nogil is None:
        print('GIL held: all of it (no compiled stages)')
    else:
        print(f'compiled stages (no GIL): {t_nogil * 1e3:.3f} ms; GIL held about '
              f'{max(t_fc - t_nogil, 0.0) * 1e3:.3f} ms a call')


if __name__ == '__main__':
    main()
