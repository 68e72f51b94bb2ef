# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: theory/coast.py's RK4 as the reference path in place of DOP853, compared.

Usage: .venv/bin/python benchmarks/bench_coast.py [--steps 256 1024 4096] [--repeat 5]

On the embedded default case: the coast of trajectory.BallisticCoast (scipy's DOP853,
rtol 1e-10, dense output) against the same coast from theory/coast.py's fixed-step
RK4 in sigma = S / L, as the maps integrate it (prediction/maps/coasts.py, `--steps`
steps, sampled by the cubic Hermite interpolant of the nodes). Reported per step
count: the largest state errors along the path at the case's points, the end's
error, and predict()'s outputs with the RK4 path in place of DOP853's (the summary
and the largest relative change of the upper bound); and the time to build each path.
"""

import argparse
from dataclasses import replace

import numpy as np

from timing import median_time
from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.flight.trajectory import BallisticCoast, PathState
from yaw_predictor.prediction.batch import predict
from yaw_predictor.prediction.maps import coasts
from yaw_predictor.theory import kernels as K

SUMMARY = ('critical_altitude_m', 'peak_upper_rad', 'peak_upper_altitude_m',
           'final_upper_rad', 'wkb_delta_max')


class Rk4Coast(BallisticCoast):
    """The reference coast's interface over theory/coast.py's RK4 nodes (Hermite)."""

    def __init__(self, ref, table, steps):
        self.__dict__.update(ref.__dict__)
        n = coasts.integrate_coasts(ref.vehicle, table, np.array([ref.altitude0]),
                                    np.array([ref.speed0]), np.array([ref.gamma0]),
                                    self._until, steps=steps, workers=1)
        self._length = float(n.length[0])
        self._y, self._dy = n.y[:, :, 0], n.dy[:, :, 0]
        self.s_end = float(n.s_end[0])
        self.end_reason = str(n.end_reason[0])

    def state(self, s):
        s = np.atleast_1d(np.asarray(s, dtype=float))
        k = self._y.shape[0] - 1
        pos = np.clip(s, 0.0, self.s_end) / self._length * k
        j = np.minimum(pos.astype(int), k - 1)
        t = (pos - j)[:, None]
        t2, t3 = t * t, t * t * t
        y0, y1, d0, d1 = self._y[j], self._y[j + 1], self._dy[j], self._dy[j + 1]
        y = ((1 - 3 * t2 + 2 * t3) * y0 + (3 * t2 - 2 * t3) * y1
             + (t3 - 2 * t2 + t) * d0 / k + (t3 - t2) * d1 / k)
        p = K.roll_rate(K.SPIN_MODELS.index(self.spin), self.roll_rate0, y[:, 2],
                        self.speed0, y[:, 0], self.roll_decay_time)
        return PathState(s=s, time=y[:, 0], altitude=y[:, 1], speed=y[:, 2],
                         gamma=y[:, 3], roll_rate=p)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--steps', type=int, nargs='+', default=[256, 1024, 4096])
    ap.add_argument('--repeat', type=int, default=5)
    args = ap.parse_args()
    case = load_case(default_case_path())
    ref = case.path
    ref._until = case.until_altitude
    table = coasts.atmosphere_table(case.atmosphere)
    s = np.linspace(0.0, ref.s_end, case.points)
    st = ref.state(s)
    cols, summary = predict(case, with_confidence=False)

    def build_ref():
        BallisticCoast(ref.vehicle, ref.atmosphere, ref.altitude0, ref.speed0, ref.gamma0,
                       ref.roll_rate0, spin=ref.spin, until_altitude=ref._until,
                       roll_decay_time=ref.roll_decay_time)

    print(f'default case: coast of {ref.s_end / 1e3:.1f} km to {ref.end_reason}, '
          f'{case.points} points; DOP853 path built in '
          f'{median_time(build_ref, args.repeat) * 1e3:.1f} ms')
    print(f'{"steps":>6} {"build ms":>9} {"|dt| s":>9} {"|dh| m":>9} {"|dV| m/s":>9} '
          f'{"|dgam| rad":>10} {"end m":>9} {"upper rel":>10}  summary (RK4 - DOP853)')
    for steps in args.steps:
        path = Rk4Coast(ref, table, steps)
        built = median_time(lambda: Rk4Coast(ref, table, steps), args.repeat)
        got = path.state(s)
        c2, s2 = predict(replace(case, path=path), with_confidence=False)
        rel = np.max(np.abs(c2['yaw_upper_rad'] - cols['yaw_upper_rad'])
                     / cols['yaw_upper_rad'])
        diffs = ', '.join(f'{k} {s2[k] - summary[k]:+.2e}' for k in SUMMARY
                          if summary[k] is not None and s2[k] is not None)
        print(f'{steps:>6} {built * 1e3:>9.2f} '
              f'{np.max(np.abs(got.time - st.time)):>9.1e} '
              f'{np.max(np.abs(got.altitude - st.altitude)):>9.1e} '
              f'{np.max(np.abs(got.speed - st.speed)):>9.1e} '
              f'{np.max(np.abs(got.gamma - st.gamma)):>10.1e} '
              f'{path.s_end - ref.s_end:>+9.1e} {rel:>10.1e}  {diffs}')


if __name__ == '__main__':
    main()
