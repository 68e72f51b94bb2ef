# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The two exact references agree: Kummer's solution (Eq. 18, mpmath) and solve_ivp.

They are independent: one evaluates confluent hypergeometric functions of complex
parameters at 30 digits, the other integrates Eq. 3 step by step (DOP853, rtol 1e-10).
Measured here: they agree to 4e-11 .. 1.3e-9 of the largest |xi| (30 points each).
The asserted 1e-6 (the issue's figure) leaves three orders of margin for the
integrator's accumulated error on other machines/BLAS; anything near 1e-6 would
mean a wrong sign or factor in one of them, which gives O(1) differences.
"""

import math

import numpy as np
import pytest
from stone_cases import constant_closure, ROCKET, vehicle

from yaw_predictor.environment.atmosphere import ExponentialAtmosphere
from yaw_predictor.flight.trajectory import StraightPath
from yaw_predictor.theory.coefficients import coefficient_function
from yaw_predictor.theory.reference import solve_kummer, solve_numerical

K = 1.47e-4  # 1/m: scale height 6.7 km, gamma 80 deg

# (label, rho0, k, D, M, T, G, length): spin of both signs, D of both signs,
# Magnus T of both signs, statically stable and unstable (gyroscopically stabilised).
CASES = [
    ('stable, damped, slow spin', 0.736, K, 2.93e-3, -3.51e-4, 9.75e-4, 7.65e-5, 20000.0),
    ('stable, damped, fast spin', 0.736, K, 2.93e-3, -3.51e-4, 9.75e-4, 7.65e-4, 20000.0),
    ('stable, D < 0, T < 0, G < 0', 0.736, K, -1.0e-3, -3.51e-4, -2.0e-3, -5.0e-4, 20000.0),
    ('unstable M > 0, gyroscopic', 0.1, K, 2.93e-3, 3.0e-5, 2.0e-3, 2.0e-2, 20000.0),
]


@pytest.mark.parametrize('label, rho0, k, D, M, T, G, length', CASES,
                         ids=[c[0] for c in CASES])
def test_kummer_matches_numerical(label, rho0, k, D, M, T, G, length):
    """Eq. 18 and the ODE agree to 1e-6 of max |xi| over 30 points of a 20 km path."""
    s = np.linspace(0.0, length, 30)
    xi0, dxi0 = 0.02j, 1e-5
    xk = solve_kummer(s, rho0, k, D, M, T, G, xi0, dxi0)
    xn, _ = solve_numerical(s, constant_closure(rho0, k, D, M, T, G), xi0, dxi0)
    scale = np.max(np.abs(xn))
    assert np.max(np.abs(xk - xn)) <= 1e-6 * scale
    # Not trivially small: the motion really oscillates and changes amplitude.
    assert np.ptp(np.abs(xn)) > 1e-3 * scale
    assert abs(xk[0] - xi0) <= 1e-9


def test_kummer_matches_numerical_through_vehicle_and_path():
    """Same check with D, M, T, G from a vehicle file and the path's own closure."""
    veh = vehicle(ROCKET, CMp_alpha=-5.0)
    atm = ExponentialAtmosphere(1.225, 6700.0, 300.0)
    gamma, p = math.radians(80.0), 2.0 * math.pi * 5.0
    path = StraightPath(5000.0, 1200.0, gamma, p, 30000.0)
    par = veh.parameters(4.0, p, 1200.0)
    k = math.sin(gamma) / 6700.0
    s = np.linspace(0.0, 15000.0, 25)
    xi0, dxi0 = 0.01 + 0.02j, -2e-5j
    xk = solve_kummer(s, float(atm.density(5000.0)), k, float(par.D), float(par.M),
                      float(par.T), float(par.G), xi0, dxi0)
    xn, _ = solve_numerical(s, coefficient_function(path, veh, atm), xi0, dxi0)
    assert np.max(np.abs(xk - xn)) <= 1e-6 * np.max(np.abs(xn))


def test_kummer_refuses_non_rolling():
    """G = 0 makes the two Kummer solutions coincide: refused, not silently wrong."""
    with pytest.raises(ValueError, match='G != 0'):
        solve_kummer([0.0, 1.0], 1.0, K, 1e-3, -1e-4, 0.0, 0.0, 0.01, 0.0)
