# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Table 1 (non-rolling body, G = 0) against the numerical solution of Eq. 3.

What Table 1 really says, derived here so that the test can be exact. With
P = exp(Int rho D dS), Eq. 3 for G = 0 is (P xi')' = rho M P xi. Its Sonine
function V = xi^2 - xi'^2 / (rho M) obeys, for every real solution and any rho(S),

    dV/dS = (2 rho D - k) xi'^2 / (rho M),

so V turns exactly at rho D = k/2, Eq. 22, whatever M is (this is the Sonine-Polya
theorem that the paper's Ref. 10 applies to Kummer's equation). For M < 0 the
motion oscillates and V = xi^2 at every extremum of xi: successive maxima of |xi|
shrink exactly where V falls. That gives the M < 0 rows with no tolerance at all:
convergent above rho_cr and divergent below for D > 0, divergent everywhere for
D < 0. For M > 0, the same form (P xi')' = (positive) xi forbids two zeros of any
real solution (at a positive maximum between two zeros (P xi')' would have to be
negative): there is NO oscillatory motion, whatever k D/2 - M is, so Table 1's
footnote ("applicable only for oscillatory motion") leaves those two rows empty.
The WKB's u^2 = rho (k D/2 - M) - rho^2 D^2/4 can still be positive for
0 < M < k D/2, but there |delta| >= 0.71 everywhere (minimised analytically over
rho), i.e. the WKB "oscillation" is not real; the test checks both facts. The M > 0
rows remain true of V (not an amplitude there), which the test also checks.

Parameters: k = 1.5e-4 1/m, |D| = 2.9e-3 m^2/kg (the 9-inch rocket's), M = a k D with
a = -200 for the oscillatory rows (10 cycles from 10 rho_cr down to rho_cr / 20) and
M = 0.1 k |D| for M > 0 (so that the WKB's u^2 > 0 somewhere).
"""

import math

import numpy as np
import pytest
from scipy.signal import argrelextrema
from stone_cases import constant_closure, constant_coefficients

from yaw_predictor.theory import critical, wkb
from yaw_predictor.theory.reference import solve_numerical

K, DABS = 1.5e-4, 2.9e-3
RHO_CR = K / (2.0 * DABS)

# (M sign, D sign) -> (M, D)
ROWS = {
    ('M<0', 'D>0'): (-200.0 * K * DABS, DABS),
    ('M>0', 'D>0'): (0.1 * K * DABS, DABS),
    ('M<0', 'D<0'): (-200.0 * K * DABS, -DABS),
    ('M>0', 'D<0'): (0.1 * K * DABS, -DABS),
}


def _solve(M, D, xi0=0.01, dxi0=0.0, n=20001):
    rho0 = 10.0 * RHO_CR
    s = np.linspace(0.0, math.log(200.0) / K, n)
    xi, dxi = solve_numerical(s, constant_closure(rho0, K, D, M, 0.0, 0.0), xi0, dxi0)
    return s, rho0 * np.exp(-K * s), xi, dxi


@pytest.mark.parametrize('row', list(ROWS), ids=['/'.join(r) for r in ROWS])
def test_sonine_function_turns_where_table1_says(row):
    """V falls where Table 1 says convergent and rises where it says divergent."""
    M, D = ROWS[row]
    s, rho, xi, dxi = _solve(M, D, 0.01, 2e-5)
    assert np.max(np.abs(xi.imag)) == 0.0          # planar motion stays planar
    xi, dxi = xi.real, dxi.real
    V = xi * xi - dxi * dxi / (rho * M)
    words = critical.table1_regime(M, D, rho, critical.eq22(K, D))
    dV = np.diff(V)
    mid = 0.5 * (rho[1:] + rho[:-1])
    away = np.abs(mid / RHO_CR - 1.0) > 0.02       # the turning point itself
    conv = (words[1:] == 'convergent') & (words[:-1] == 'convergent') & away
    div = (words[1:] == 'divergent') & (words[:-1] == 'divergent') & away
    tol = 1e-8 * np.max(np.abs(V))                 # integrator noise where xi' = 0
    assert np.all(dV[conv] <= tol) and np.all(dV[div] >= -tol)
    # Each side that the table speaks of changes V by far more than the noise.
    for side in (conv, div):
        if np.any(side):
            assert abs(np.sum(dV[side])) > 1e3 * tol
    expected = {('M<0', 'D>0'): (True, True), ('M>0', 'D>0'): (True, True),
                ('M<0', 'D<0'): (False, True), ('M>0', 'D<0'): (True, False)}[row]
    assert (bool(np.any(conv)), bool(np.any(div))) == expected


@pytest.mark.parametrize('row', [('M<0', 'D>0'), ('M<0', 'D<0')], ids=['M<0/D>0', 'M<0/D<0'])
def test_successive_maxima_follow_table1(row):
    """Oscillatory rows: the local maxima of |beta| shrink/grow on the right side."""
    M, D = ROWS[row]
    s, rho, xi, _ = _solve(M, D)
    y = np.abs(xi.real)
    peaks = argrelextrema(y, np.greater)[0]
    assert len(peaks) >= 10
    rho_cr = critical.eq22(K, D)
    checked = 0
    for i, j in zip(peaks[:-1], peaks[1:]):
        words = critical.table1_regime(M, D, np.array([rho[i], rho[j]]), rho_cr)
        if words[0] != words[1]:
            continue                                # the pair straddles rho_cr
        grows = y[j] > y[i]
        assert grows == (words[0] == 'divergent'), (rho[i] / RHO_CR, rho[j] / RHO_CR)
        checked += 1
    assert checked >= len(peaks) - 2
    if D > 0:
        # The smallest maximum is the last one above rho_cr or the first below it.
        k = int(np.argmin(y[peaks]))
        assert rho[peaks[k - 1]] > RHO_CR > rho[peaks[k + 1]]


@pytest.mark.parametrize('row', [('M>0', 'D>0'), ('M>0', 'D<0')], ids=['M>0/D>0', 'M>0/D<0'])
def test_statically_unstable_non_rolling_never_oscillates(row):
    """M > 0, G = 0: every real solution has at most one zero (so Table 1 is silent)."""
    M, D = ROWS[row]
    for xi0, dxi0 in ((0.01, 0.0), (0.01, -1e-5), (0.01, -1e-3), (0.0, 1e-5), (0.01, 1e-4)):
        s, rho, xi, _ = _solve(M, D, xi0, dxi0, n=4001)
        y = xi.real
        assert np.count_nonzero(np.diff(np.sign(y[np.abs(y) > 0])) != 0) <= 1
    # The WKB agrees that this is not oscillatory motion it can describe.
    s = np.linspace(0.0, math.log(200.0) / K, 4001)
    c = constant_coefficients(s, 10.0 * RHO_CR, K, D, M, 0.0, 0.0)
    r = wkb.evaluate(c, 0.01, 0.0, motion=False) if D > 0 else None
    re, _ = wkb.normal_form_u2(c.density, c.k, c.D, c.M, c.T, c.G)
    if D < 0:
        assert np.all(re < 0)                       # k D/2 - M < 0: u^2 < 0 everywhere
    else:
        osc = re > 0
        assert np.any(osc)
        inner = osc & np.roll(osc, 2) & np.roll(osc, -2)    # clear of the F = 0 ends
        assert np.min(np.abs(r.delta[inner])) >= 0.7
