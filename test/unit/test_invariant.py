# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Eq. 15, the exact non-rolling invariant E^2 dphi/dS = K exp(-Int rho D dS).

For G = 0 it holds for every solution of Eq. 3 (it is the Wronskian of Re xi and
Im xi), along any rho(S) and with D varying along the path (Eq. 14 needs nothing
else). Checked three ways on the US76 atmosphere with the embedded vehicle's Mach
tables along a straight climb (so rho is not exponential and D, M, T vary):

- the WKB single mode from its own arrays: nutation_amp^2 * nutation_rate *
  exp(int_rho_D) is constant to rounding (1e-12), as Eq. 34 says it must be;
- the same from the motion xi itself, with dphi/dS from its unwrapped phase by
  central differences (measured 1.5e-6, asserted 1e-5: the differences' own error on
  2.8 m steps where US76's slope varies over its 200 m smoothing length);
- the numerical solution of a two-mode motion through reference.nonrolling_invariant,
  an independent check of the ODE solver: constant to 1e-8 in the exponential
  atmosphere (measured 1.9e-9 with rtol 1e-10) and to 2e-6 on US76 (measured 4.8e-7,
  the same for 4001 or 20001 samples: the integrator's error on a density table whose
  ln rho is piecewise linear on 10 m steps, so rho' jumps at every row; far below any
  WKB error it is used to measure). With 3 Hz of spin the same quantity changes by
  100 %, so the check can fail.
"""

import math

import numpy as np
import pytest
from stone_cases import constant_coefficients

from yaw_predictor.environment.atmosphere import ExponentialAtmosphere, us76
from yaw_predictor.flight.trajectory import StraightPath
from yaw_predictor.flight.vehicle import default_vehicle_path, load_vehicle
from yaw_predictor.theory import wkb
from yaw_predictor.theory.coefficients import coefficient_function, sample_path
from yaw_predictor.theory.reference import nonrolling_invariant, solve_numerical


def _path(spin_hz):
    return StraightPath(5000.0, 1000.0, math.radians(85.0), 2.0 * math.pi * spin_hz, 60000.0)


@pytest.fixture(scope='module')
def vehicle():
    return load_vehicle(default_vehicle_path())


def _spread(q):
    return float(np.ptp(q) / np.max(np.abs(q)))


def test_wkb_single_mode_satisfies_eq15_to_rounding(vehicle):
    """|K0 xi_n|^2 (G/2 + Re u) exp(Int rho D) is one number along the whole path."""
    path = _path(0.0)
    c = sample_path(path, vehicle, us76(), np.linspace(0.0, path.s_end, 20001))
    # D and M really vary (Mach 3.0-3.4 through the tables: by 0.7 % and 2.5 %).
    assert np.ptp(c.D) > 0.005 * np.max(c.D) and np.ptp(c.M) > 0.02 * np.max(np.abs(c.M))
    r = wkb.evaluate(c, 0.03j, 0.0)
    x0, dx0 = r.mode_start[0]
    single = wkb.evaluate(c, x0, dx0)
    q = single.nutation_amp ** 2 * single.nutation_rate * np.exp(single.int_rho_D)
    assert _spread(q) < 1e-12
    # ...and from the motion itself: E = |xi|, dphi/dS from the phase of xi.
    phase = np.unwrap(np.angle(single.xi))
    q2 = np.abs(single.xi) ** 2 * np.gradient(phase, c.s) * np.exp(single.int_rho_D)
    assert _spread(q2[1:-1]) < 1e-5
    # While E and dphi/dS themselves change by orders of magnitude.
    assert np.ptp(np.log(np.abs(single.xi))) > 1.0


def test_wkb_eq15_exponential_form():
    """In the exponential atmosphere Int rho D dS = (rho0 - rho) D / k: Eq. 15 as printed."""
    k, D, M = 1.5e-4, 2.9e-3, -3.5e-4
    c = constant_coefficients(np.linspace(0.0, 4.0e4, 8001), 0.7, k, D, M, 0.0, 0.0)
    r = wkb.evaluate(c, 0.02 + 0.01j, 1e-5)
    np.testing.assert_allclose(r.int_rho_D, (0.7 - c.density) * D / k, rtol=1e-9,
                               atol=1e-12)
    x0, dx0 = r.mode_start[1]
    single = wkb.evaluate(c, x0, dx0)
    q = single.precession_amp ** 2 * np.abs(single.precession_rate) * np.exp(
        -c.density * D / k)
    assert _spread(q) < 1e-8


@pytest.mark.parametrize('atmosphere, bound', [(ExponentialAtmosphere(), 1e-8), (us76(), 2e-6)],
                         ids=['exponential', 'us76'])
def test_numerical_solution_keeps_the_invariant(vehicle, atmosphere, bound):
    """nonrolling_invariant of a two-mode numerical solution is constant (G = 0 only)."""
    spreads = {}
    for hz in (0.0, 3.0):
        path = _path(hz)
        s = np.linspace(0.0, path.s_end, 4001)
        c = sample_path(path, vehicle, atmosphere, s)
        xi, dxi = solve_numerical(s, coefficient_function(path, vehicle, atmosphere),
                                  0.01 + 0.02j, 1e-5 - 3e-5j)
        q = nonrolling_invariant(s, xi, dxi, c.density * c.D)
        spreads[hz] = _spread(q)
    assert spreads[0.0] < bound, spreads
    assert spreads[3.0] > 1e-2, spreads
