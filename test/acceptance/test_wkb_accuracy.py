# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
WKB total motion (beta, alpha) against the numerical solution of Eq. 3.

Error measure: e(S) = |xi_wkb - xi_num| / (|x_n| + |x_p|), where x_n, x_p are the
two fitted WKB modes' start states integrated exactly (so x_n + x_p = xi_num and
|x_n| + |x_p| is the exact motion's own upper bound: the local amplitude scale).
Tabulated: max e over the rows where the running max of |delta| (Eq. 28) is below
each threshold. Measured on this machine (4000 WKB points per path):

    case                          dmax<1e-4  <1e-3    <1e-2    <0.05    <0.1
    stable damped 0 Hz            1.8e-03  6.8e-03  1.8e-02  3.0e-02  7.0e-02
    stable damped 3 Hz            1.8e-03  6.8e-03  2.2e-02  6.2e-02  6.2e-02
    stable damped -5 Hz Magnus+   1.8e-03  6.8e-03  2.6e-02  4.5e-02  4.5e-02
    stable undamped 10 Hz         1.8e-03  6.6e-03  2.0e-02  2.0e-02  2.0e-02
    stable D<0 5 Hz               1.8e-03  6.7e-03  2.5e-02  4.6e-02  4.6e-02
    stable Magnus+ 10 Hz          8.2e-04  3.7e-03  3.7e-03  3.7e-03  3.7e-03
    stable Magnus- 10 Hz          8.2e-04  3.7e-03  3.7e-03  3.7e-03  3.7e-03
    unstable gyro Magnus+ 10 Hz   9.6e-04  9.6e-04  9.6e-04  9.6e-04  9.6e-04
    unstable gyro Magnus- 10 Hz   9.8e-04  9.8e-04  9.8e-04  9.8e-04  9.8e-04
    US76, Mach tables, 3 Hz       3.1e-04  4.2e-03  1.0e-02  2.6e-02  2.6e-02

(a column repeats once delta_max never exceeds its threshold on that path).
Asserted bounds: 1 % where delta_max < 1e-3, 3 % below 1e-2, 8 % below 0.05.

Why the error is what it is (investigated before setting any bound): it is almost
all PHASE drift, and exactly the next WKB order. U = u^(-1/2) exp(i Int u) solves
U'' + u^2 (1 - delta) U = 0 (the paper's Eq. 27), so the true local wavenumber is
u (1 + delta/2 + ...): each mode's phase drifts by Int u delta/2 dS, which
accumulates over the cycles while the amplitude error stays O(delta) locally
(2.5e-4 where delta_max < 1e-3 in the 3 Hz case, against 7e-3 of phase). The
tests below check that the measured phase error IS Re Int u delta / 2 dS (to 10 %),
and that e(S) <= Int |u delta| / 2 dS + delta_max(S) everywhere delta_max < 0.1
(measured ratio 0.94 .. 0.98 in every case): a running error estimate that also
explains the paper-notes' observation that the error is carried forward.
Adding that phase term to the WKB phase cut e by 30x (2.4e-4 where
delta_max < 1e-3, < 0.8 % where < 0.05) in these cases.
"""

import math

import numpy as np
import pytest
from stone_cases import ROCKET, SPINNER, vehicle

from yaw_predictor.environment.atmosphere import ExponentialAtmosphere, us76
from yaw_predictor.flight.trajectory import StraightPath
from yaw_predictor.flight.vehicle import default_vehicle_path, load_vehicle
from yaw_predictor.theory import wkb
from yaw_predictor.theory.coefficients import coefficient_function, sample_path
from yaw_predictor.theory.quadrature import cumulative_integral
from yaw_predictor.theory.reference import solve_numerical

EXP = ExponentialAtmosphere(1.225, 6700.0, 300.0)
THRESHOLDS = (1e-4, 1e-3, 1e-2, 0.05, 0.1)
BOUNDS = {1e-3: 0.01, 1e-2: 0.03, 0.05: 0.08}
N_POINTS = 4000

# name: (vehicle, atmosphere, altitude0, altitude1 (m), speed (m/s), gamma (deg), spin (Hz))
CASES = {
    'stable damped 0 Hz': (vehicle(ROCKET), EXP, 5e3, 70e3, 1200.0, 80.0, 0.0),
    'stable damped 3 Hz': (vehicle(ROCKET), EXP, 5e3, 70e3, 1200.0, 80.0, 3.0),
    'stable damped -5 Hz Magnus+': (vehicle(ROCKET, CMp_alpha=3.0), EXP, 5e3, 70e3,
                                    1200.0, 80.0, -5.0),
    'stable undamped 10 Hz': (vehicle(ROCKET, CN_alpha=1.0, CMq=0.0), EXP, 5e3, 70e3,
                              1200.0, 80.0, 10.0),
    'stable D<0 5 Hz': (vehicle(ROCKET, CN_alpha=1.0, CMq=10.0), EXP, 5e3, 70e3, 1200.0,
                        80.0, 5.0),
    'stable Magnus+ 10 Hz': (vehicle(dict(ROCKET, axial_inertia=13.0), CMp_alpha=30.0),
                             EXP, 5e3, 60e3, 800.0, 80.0, 10.0),
    'stable Magnus- 10 Hz': (vehicle(dict(ROCKET, axial_inertia=13.0), CMp_alpha=-30.0),
                             EXP, 5e3, 60e3, 800.0, 80.0, 10.0),
    'unstable gyro Magnus+ 10 Hz': (vehicle(SPINNER, CN_alpha=3.0, CD=0.3, CM_alpha=0.3,
                                            CMq=-20.0, CMp_alpha=2.0),
                                    EXP, 20e3, 60e3, 600.0, 80.0, 10.0),
    'unstable gyro Magnus- 10 Hz': (vehicle(SPINNER, CN_alpha=3.0, CD=0.3, CM_alpha=0.3,
                                            CMq=-20.0, CMp_alpha=-2.0),
                                    EXP, 20e3, 60e3, 600.0, 80.0, 10.0),
    'US76, Mach tables, 3 Hz': (load_vehicle(default_vehicle_path()), us76(), 5e3, 100e3,
                                1500.0, 85.0, 3.0),
}


def _closure(veh, atm, path, speed, p, h0, gamma):
    """Plain-math coefficients for the exponential cases, the path's own otherwise."""
    if atm is not EXP or not veh.is_constant:
        return coefficient_function(path, veh, atm)
    par = veh.parameters(1.0, p, speed)
    D, M, T, G = (float(x) for x in (par.D, par.M, par.T, par.G))
    rho0, k = float(atm.density(h0)), math.sin(gamma) / atm.scale_height

    def at(s):
        return rho0 * math.exp(-k * s), D, M, T, G
    return at


def _run(name):
    veh, atm, h0, h1, speed, gamma_deg, hz = CASES[name]
    gamma, p = math.radians(gamma_deg), 2.0 * math.pi * hz
    path = StraightPath(h0, speed, gamma, p, h1)
    s = np.linspace(0.0, path.s_end, N_POINTS)
    c = sample_path(path, veh, atm, s)
    r = wkb.evaluate(c, 0.03j, 0.0)
    at = _closure(veh, atm, path, speed, p, h0, gamma)
    modes = [solve_numerical(s, at, *r.mode_start[i])[0] for i in (0, 1)]
    return dict(s=s, c=c, r=r, modes=modes, at=at)


@pytest.fixture(scope='module')
def runs():
    return {name: _run(name) for name in CASES}


def _error(run):
    xn, xp = run['modes']
    return np.abs(run['r'].xi - (xn + xp)) / (np.abs(xn) + np.abs(xp))


def _table(runs):
    lines = []
    for name, run in runs.items():
        e, dm = _error(run), run['r'].delta_max
        row = [np.max(e[dm <= t]) if np.any(dm <= t) else np.nan for t in THRESHOLDS]
        lines.append(f'{name:30s}' + ' '.join(f'{x:8.1e}' for x in row))
    return '\n'.join(lines)


def test_cases_span_the_requested_spread(runs):
    """The spread really contains each kind of vehicle the issue asks for."""
    par = {n: (r['c'].D[0], r['c'].M[0], r['c'].T[0], r['c'].G[0]) for n, r in runs.items()}
    assert any(m < 0 for _, m, _, _ in par.values())
    assert any(m > 0 and g != 0 for _, m, _, g in par.values())   # gyroscopic
    assert any(d > 0 for d, *_ in par.values()) and any(d <= 0 for d, *_ in par.values())
    assert any(g == 0 for *_, g in par.values()) and any(g < 0 for *_, g in par.values())
    # Magnus of both signs relative to D/2 with a visible effect: |w| > rho D / 2 / 10.
    signs = set()
    for run in runs.values():
        c, r = run['c'], run['r']
        if np.max(np.abs(r.u.imag) / (0.5 * c.density * np.abs(c.D) + 1e-30)) > 0.1:
            signs.add(np.sign(c.T[0] - 0.5 * c.D[0]))
    assert signs == {-1.0, 1.0}
    for run in runs.values():
        assert np.all(run['r'].oscillatory)


@pytest.mark.parametrize('name', list(CASES))
def test_wkb_error_bounded_by_delta_max(runs, name):
    """Error <= 1 % where delta_max < 1e-3, 3 % below 1e-2, 8 % below 0.05."""
    run = runs[name]
    e, dm = _error(run), run['r'].delta_max
    for threshold, bound in BOUNDS.items():
        m = dm <= threshold
        if np.any(m):
            assert np.max(e[m]) <= bound, f'{name}: delta_max < {threshold}\n' + _table(runs)


@pytest.mark.parametrize('name', list(CASES))
def test_running_error_estimate_holds(runs, name):
    """e(S) <= Int |u delta| / 2 dS + delta_max(S) (times 1.1) wherever delta_max < 0.1."""
    run = runs[name]
    r = run['r']
    est = cumulative_integral(0.5 * np.abs(r.u * r.delta), run['s']) + r.delta_max
    m = r.delta_max < 0.1
    assert np.all(_error(run)[m] <= 1.1 * est[m])


@pytest.mark.parametrize('name', ['stable damped 3 Hz', 'stable Magnus+ 10 Hz',
                                  'unstable gyro Magnus+ 10 Hz'])
def test_phase_error_is_the_next_wkb_order(runs, name):
    """
    Each mode's measured error is the second-order term exp(+-i Int u delta/2 dS).

    Compared where delta_max < 1e-2 and the predicted drift exceeds 1e-5 rad: the
    measured log-ratio (phase and amplitude) of exact over WKB mode equals the predicted
    one to 10 % of its size plus 3 delta_max (the O(delta) amplitude term, not modelled),
    and the predicted term accounts for at least 80 % of the largest measured error.
    A decaying mode is compared only while it has lost less than 10x against the other
    mode: its exact solution carries the other mode at the level of the O(delta) initial
    fit mismatch, and that part grows with the amplitude ratio (the gyro Magnus- case
    loses 1500x, so it is left out here; test_magnus checks its modes' growth).
    """
    run = runs[name]
    r, s, c = run['r'], run['s'], run['c']
    drift = cumulative_integral(0.5 * r.u * r.delta, s)
    m = (r.delta_max < 1e-2) & (np.abs(drift) > 1e-5)
    assert np.count_nonzero(m) > N_POINTS // 10
    amps = (r.nutation_amp, r.precession_amp)
    for i, sign in ((0, 1.0), (1, -1.0)):
        other = amps[1 - i] / amps[i]
        mi = m & (other <= 10.0 * other[0])
        assert np.count_nonzero(mi) > N_POINTS // 10
        single = wkb.evaluate(c, *r.mode_start[i])
        ratio = run['modes'][i] / single.xi
        measured = np.log(np.abs(ratio)) + 1j * np.unwrap(np.angle(ratio))
        predicted = 1j * sign * drift
        miss = np.abs(measured - predicted)[mi]
        assert np.all(miss <= 0.1 * np.abs(predicted[mi]) + 3.0 * r.delta_max[mi])
        assert np.max(miss) <= 0.2 * np.max(np.abs(measured[mi]))


def test_printed_kd_is_measurably_worse(runs):
    """
    The paper's k D (Eq. 24 as printed) against the corrected k D / 2.

    Even at this realistic k D / |M| = 1.2e-3, the extra rho k D / 2 in u^2 shifts the
    phase rate by about k D / (4 |M|) and that accumulates over 31 cycles: measured
    4.8 % error (printed) against 0.68 % (corrected) where delta_max < 1e-3, and
    4.2 % against 0.18 % below 1e-4. Asserted: printed at least 3x worse.
    """
    run = runs['stable damped 3 Hz']
    c, s = run['c'], run['s']
    x0, dx0 = 0.03j, 0.0
    num = run['modes'][0] + run['modes'][1]
    errs = []
    for printed in (False, True):
        r = wkb.evaluate(c, x0, dx0, printed=printed)
        m = r.delta_max < 1e-3
        errs.append(np.max(np.abs(r.xi - num)[m] / r.upper[m]))
    assert errs[1] > 3.0 * errs[0]
    # normal_form_u2 differs by exactly rho k D / 2 in its real part.
    a = wkb.normal_form_u2(c.density, c.k, c.D, c.M, c.T, c.G, printed=True)
    b = wkb.normal_form_u2(c.density, c.k, c.D, c.M, c.T, c.G)
    np.testing.assert_allclose(a[0] - b[0], 0.5 * c.density * c.k * c.D, rtol=1e-9)
    np.testing.assert_array_equal(a[1], b[1])
    assert s[-1] > 0
