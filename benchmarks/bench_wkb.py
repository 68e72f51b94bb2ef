# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: WKB batch evaluation against the numerical ODE and Kummer references.

Run:  .venv/bin/python benchmarks/bench_wkb.py [--points 10000] [--repeat 200]

Two cases, each timed in this one run (medians of repeated timings, ratios against
the references measured here and now, never against stored numbers):

A. The embedded default case (ballistic coast, US76, Mach tables): sample_path,
   wkb.evaluate(motion=True / False) on 10,000 points, against solve_numerical on the
   same points with the path's own coefficient function (as `predict --method exact`
   does). WKB error against the ODE where delta_max < 1e-3 (and other thresholds),
   measured as |xi_wkb - xi_num| / (|x_n| + |x_p|) with both modes integrated.
B. The same vehicle frozen at its burnout Mach on a straight path in the exponential
   atmosphere (constant coefficients, so Kummer's Eq. 18 applies): WKB on 10,000
   points, the ODE with a plain-math closure (its cheapest form), and Kummer with
   mpmath on fewer points, reported per point and extrapolated to 10,000.

Case A is timed again after glibc_keep_freed_memory() (see there): with default
malloc settings most of the WKB time goes to page faults on fresh temporaries.

Goals reported against: WKB >= 1000x faster than the ODE, <= 1 % error where
delta_max < 1e-3, a 10,000-point evaluation under 2 ms.
"""

import argparse
import math
import os
import statistics
import sys
import time

import numpy as np

from timing import median_time
from yaw_predictor.environment.atmosphere import ExponentialAtmosphere
from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.flight.trajectory import StraightPath
from yaw_predictor.theory import wkb
from yaw_predictor.theory.coefficients import coefficient_function, sample_path
from yaw_predictor.theory.reference import solve_kummer, solve_numerical


def error_table(r, xn, xp, thresholds=(1e-4, 1e-3, 1e-2, 0.05, 0.1)):
    """Max relative WKB error where delta_max <= each threshold (NaN if never)."""
    e = np.abs(r.xi - (xn + xp)) / (np.abs(xn) + np.abs(xp))
    return {t: (float(np.max(e[r.delta_max <= t])) if np.any(r.delta_max <= t)
                else float('nan')) for t in thresholds}


def ms(t):
    return f'{t * 1e3:9.3f} ms'


def glibc_keep_freed_memory():
    """
    Tell glibc malloc to keep freed memory (no trimming, no per-array mmap).

    By default glibc returns the top of the heap to the kernel once more than about
    twice the largest recently freed block is free, and maps blocks above its mmap
    threshold one by one: a numpy pass over 10,000 points allocates 80-160 kB
    temporaries, so nearly every pass page-faults its output in again. Same effect as
    MALLOC_TRIM_THRESHOLD_ / MALLOC_MMAP_THRESHOLD_ in the environment. Returns False
    where this is not glibc.
    """
    try:
        import ctypes
        libc = ctypes.CDLL('libc.so.6')
        m_trim_threshold, m_mmap_threshold = -1, -3
        return bool(libc.mallopt(m_trim_threshold, 512 << 20)
                    and libc.mallopt(m_mmap_threshold, 64 << 20))
    except (OSError, AttributeError):
        return False


def machine_notes():
    feats = {}
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as feats
    except ImportError:  # older numpy
        pass
    simd = [k for k in ('AVX2', 'FMA3', 'AVX512F', 'AVX512_SKX') if feats.get(k)]
    load = os.getloadavg() if hasattr(os, 'getloadavg') else (float('nan'),) * 3
    blas = {k: os.environ[k] for k in ('OPENBLAS_CORETYPE', 'OPENBLAS_L2_SIZE')
            if k in os.environ}
    print(f'python {sys.version.split()[0]}, numpy {np.__version__}, SIMD {simd}, '
          f'cores {os.cpu_count()}, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}')
    print(f'OpenBLAS overrides: {blas or "none set"} (WKB makes no BLAS calls; '
          'float64 exp/log/sin/cos are SIMD in numpy only with AVX512F)')


def case_a(points, repeat):
    print(f'\nA. default case (ballistic coast, US76, Mach tables), {points} points')
    case = load_case(default_case_path())
    s = np.linspace(0.0, case.path.s_end, points)
    xi0, dxi0 = case.xi0, case.dxi0_ds
    t_sample = median_time(lambda: sample_path(case.path, case.vehicle, case.atmosphere, s),
                           max(5, repeat // 10))
    c = sample_path(case.path, case.vehicle, case.atmosphere, s)
    t_wkb = median_time(lambda: wkb.evaluate(c, xi0, dxi0), repeat)
    t_wkb_nm = median_time(lambda: wkb.evaluate(c, xi0, dxi0, motion=False), repeat)
    r = wkb.evaluate(c, xi0, dxi0)
    tuned = None
    if glibc_keep_freed_memory():
        tuned = (median_time(lambda: wkb.evaluate(c, xi0, dxi0), repeat),
                 median_time(lambda: wkb.evaluate(c, xi0, dxi0, motion=False), repeat),
                 median_time(lambda: sample_path(case.path, case.vehicle, case.atmosphere,
                                                 s), max(5, repeat // 10)))
    at = coefficient_function(case.path, case.vehicle, case.atmosphere)
    ode_times, sols = [], []
    for start in (r.mode_start[0], r.mode_start[1], (xi0, dxi0)):
        t0 = time.perf_counter()
        sols.append(solve_numerical(s, at, *start)[0])
        ode_times.append(time.perf_counter() - t0)
    t_ode = statistics.median(ode_times)
    errs = error_table(r, sols[0], sols[1])
    total_gap = np.max(np.abs(sols[0] + sols[1] - sols[2])) / np.max(np.abs(sols[2]))
    print(f'  sample_path                {ms(t_sample)}')
    print(f'  wkb.evaluate motion=True   {ms(t_wkb)}   ({t_wkb / points * 1e9:.0f} ns/point)')
    print(f'  wkb.evaluate motion=False  {ms(t_wkb_nm)}')
    if tuned:
        print('  after glibc_keep_freed_memory() (mallopt, same process):')
        print(f'    wkb.evaluate motion=True   {ms(tuned[0])}')
        print(f'    wkb.evaluate motion=False  {ms(tuned[1])}')
        print(f'    sample_path                {ms(tuned[2])}')
    print(f'  solve_numerical (median 3) {ms(t_ode)}   (runs: '
          + ', '.join(f'{t:.2f}' for t in ode_times) + ' s)')
    print(f'  ratio ODE / evaluate       {t_ode / t_wkb:9.0f} x   '
          f'(ODE / (sample + evaluate) {t_ode / (t_sample + t_wkb):.0f} x)')
    if tuned:
        print(f'  ratio ODE / evaluate, mallopt {t_ode / tuned[0]:6.0f} x   '
              f'(ODE / (sample + evaluate) {t_ode / (tuned[2] + tuned[0]):.0f} x)')
    print('  WKB error vs ODE, max over rows with delta_max <= threshold:')
    for t, e in errs.items():
        n = int(np.count_nonzero(r.delta_max <= t))
        h = c.altitude[n - 1] / 1e3 if n else float('nan')
        print(f'     <= {t:7.0e}: {e:8.2e}   ({n} rows, up to {h:.1f} km)')
    print(f'  (linearity check: modes summed vs total solve {total_gap:.1e})')
    return dict(t_wkb=t_wkb, t_wkb_nm=t_wkb_nm, t_sample=t_sample, t_ode=t_ode,
                err_1e3=errs[1e-3], tuned=tuned)


def case_b(points, repeat, kummer_points):
    print(f'\nB. constant coefficients, exponential atmosphere (Kummer applies), {points} '
          'points')
    case = load_case(default_case_path())
    st = case.path.state(0.0)
    mach = float(st.speed / case.atmosphere.speed_of_sound(st.altitude))
    frozen = case.vehicle.with_aero(**{k: float(case.vehicle.aero[k](mach))
                                       for k in case.vehicle.aero})
    atm = ExponentialAtmosphere(1.225, 6700.0, 300.0)
    h0, speed, gamma, p = float(st.altitude), float(st.speed), float(st.gamma), \
        float(st.roll_rate)
    path = StraightPath(h0, speed, gamma, p, 100e3)
    s = np.linspace(0.0, path.s_end, points)
    c = sample_path(path, frozen, atm, s)
    xi0, dxi0 = case.xi0, case.dxi0_ds
    t_wkb = median_time(lambda: wkb.evaluate(c, xi0, dxi0), repeat)
    par = frozen.parameters(mach, p, speed)
    D, M, T, G = (float(x) for x in (par.D, par.M, par.T, par.G))
    rho0, k = float(atm.density(h0)), math.sin(gamma) / atm.scale_height

    def at(si):
        return rho0 * math.exp(-k * si), D, M, T, G
    ode_times = []
    for _ in range(3):
        t0 = time.perf_counter()
        xi_num = solve_numerical(s, at, xi0, dxi0)[0]
        ode_times.append(time.perf_counter() - t0)
    t_ode = statistics.median(ode_times)
    sk = s[::max(1, points // kummer_points)][:kummer_points]
    t0 = time.perf_counter()
    xk = solve_kummer(sk, rho0, k, D, M, T, G, xi0, dxi0)
    t_kummer = time.perf_counter() - t0
    per_point = t_kummer / len(sk)
    idx = np.searchsorted(s, sk)
    kum_err = np.max(np.abs(xk - xi_num[idx])) / np.max(np.abs(xi_num))
    r = wkb.evaluate(c, xi0, dxi0)
    m = r.delta_max < 1e-3
    wkb_err = np.max(np.abs(r.xi - xi_num)[m] / r.upper[m]) if np.any(m) else float('nan')
    print(f'  D={D:.3e} M={M:.3e} T={T:.3e} G={G:.3e} (Mach {mach:.2f} frozen), '
          f'path {path.s_end / 1e3:.1f} km')
    print(f'  wkb.evaluate motion=True   {ms(t_wkb)}')
    print(f'  solve_numerical (median 3) {ms(t_ode)}   ratio ODE / WKB {t_ode / t_wkb:.0f} x')
    print(f'  solve_kummer, {len(sk)} points  {ms(t_kummer)}   ({per_point * 1e3:.2f} ms/point; '
          f'{points} points would take ~{per_point * points:.0f} s, '
          f'{per_point * points / t_wkb:.1e} x WKB, {per_point * points / t_ode:.0f} x ODE)')
    print(f'  Kummer vs ODE on its points: {kum_err:.1e} of max |xi|;  WKB vs ODE where '
          f'delta_max < 1e-3: {wkb_err:.2e} (error / WKB upper bound)')
    return dict(t_wkb=t_wkb, t_ode=t_ode, t_kummer_10k=per_point * points)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument('--points', type=int, default=10000)
    ap.add_argument('--repeat', type=int, default=200, help='WKB timing repeats')
    ap.add_argument('--kummer-points', type=int, default=40)
    args = ap.parse_args(argv)
    machine_notes()
    # B first: A ends by changing malloc's settings for the rest of the process.
    b = case_b(args.points, args.repeat, args.kummer_points)
    a = case_a(args.points, args.repeat)
    print('\nGoals:')
    rows = [
        ('WKB >= 1000x faster than the ODE (case A)', a['t_ode'] / a['t_wkb'] >= 1000,
         f'{a["t_ode"] / a["t_wkb"]:.0f}x'),
        ('WKB >= 1000x faster than the ODE (case B)', b['t_ode'] / b['t_wkb'] >= 1000,
         f'{b["t_ode"] / b["t_wkb"]:.0f}x'),
        ('<= 1 % error where delta_max < 1e-3 (case A)', a['err_1e3'] <= 0.01,
         f'{a["err_1e3"] * 100:.2f} %'),
        (f'{args.points}-point evaluation < 2 ms (motion=True)', a['t_wkb'] < 2e-3,
         f'{a["t_wkb"] * 1e3:.2f} ms'),
        (f'{args.points}-point evaluation < 2 ms (motion=False)', a['t_wkb_nm'] < 2e-3,
         f'{a["t_wkb_nm"] * 1e3:.2f} ms'),
    ]
    if a['tuned']:
        rows += [
            ('WKB >= 1000x faster than the ODE (case A, mallopt)',
             a['t_ode'] / a['tuned'][0] >= 1000, f'{a["t_ode"] / a["tuned"][0]:.0f}x'),
            (f'{args.points}-point evaluation < 2 ms (motion=True, mallopt)',
             a['tuned'][0] < 2e-3, f'{a["tuned"][0] * 1e3:.2f} ms'),
            (f'{args.points}-point evaluation < 2 ms (motion=False, mallopt)',
             a['tuned'][1] < 2e-3, f'{a["tuned"][1] * 1e3:.2f} ms'),
        ]
    for text, ok, value in rows:
        print(f'  [{"met " if ok else "MISS"}] {text}: {value}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
