# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""theory/coast.py, the one coast integrator: its step, its rates and its end location."""

import math

import numpy as np
import pytest

from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.flight.trajectory import BallisticCoast
from yaw_predictor.flight.vehicle import AERO_KEYS
from yaw_predictor.theory import coast, kernels as K


@pytest.fixture(scope='module')
def setup():
    case = load_case(default_case_path())
    veh, atm = case.vehicle, case.atmosphere
    _, (knots, values, counts) = veh.pack()
    j = AERO_KEYS.index('CD')
    cd = (knots[j], values[j], int(counts[j]), 1.0, 0.0)
    drag = veh.reference_area / (2.0 * veh.mass)
    table = atm.table
    return veh, atm, (drag, cd, table, coast.table_params(table))


def test_rates_are_the_kernel_with_the_atmosphere_lookups(setup):
    veh, atm, (drag, cd, table, tabp) = setup
    y = (3.0, 12000.0, 1300.0, 1.2)
    got = coast.rates(y, 1.0, drag, cd, table, tabp)
    rho, _, _, a = K.atmosphere_at(y[1], table)
    want = K.coast_rhs(y[1], y[2], y[3], rho, veh.aero['CD'](y[2] / a), drag)
    np.testing.assert_allclose(got, want, rtol=1e-12)
    # x = S / scale: every rate scaled.
    np.testing.assert_allclose(coast.rates(y, 250.0, drag, cd, table, tabp),
                               250.0 * np.asarray(got), rtol=1e-15)


def test_a_step_of_length_zero_gives_the_rates_at_its_start(setup):
    _, _, (drag, cd, table, tabp) = setup
    y = (1.0, 8000.0, 1500.0, 1.4)
    y1, k = coast.rk4_step(y, (0.0,) * 4, 0.0, 1.0, drag, cd, table, tabp)
    assert y1 == y
    assert k == coast.rates(y, 1.0, drag, cd, table, tabp)


def test_steps_to_apogee_match_dop853_and_the_end_is_located(setup):
    veh, atm, (drag, cd, table, tabp) = setup
    h0, v0, g0 = 8000.0, 1500.0, math.radians(82.0)
    ref = BallisticCoast(veh, atm, h0, v0, g0, 15.0)
    y = (0.0, h0, v0, g0)
    k = coast.rates(y, 1.0, drag, cd, table, tabp)
    ds, s = 500.0, 0.0
    ends = (K.COAST_APOGEE, K.COAST_UNTIL_ALTITUDE, K.COAST_MIN_SPEED)
    for _ in range(2000):
        y1, k1 = coast.rk4_step(y, k, ds, 1.0, drag, cd, table, tabp)
        code, f = coast.locate_end(ends, y, y1, k, k1, ds, 120e3)
        if code >= 0:
            break
        assert code == -1 and f == np.inf
        y, k, s = y1, k1, s + ds
    assert K.COAST_END_REASONS[code] == 'apogee' == ref.end_reason
    assert 0.0 < f <= 1.0
    assert s + f * ds == pytest.approx(ref.s_end, abs=0.5)
    end, _ = coast.rk4_step(y, k, f * ds, 1.0, drag, cd, table, tabp)
    st = ref.state(np.array([ref.s_end]))
    assert end[1] == pytest.approx(st.altitude[0], abs=1.0)
    assert abs(end[3]) < 1e-6


def test_the_earliest_end_within_a_step_is_the_one_reported():
    # A step from h = 900 m to 1100 m and V from 12 m/s to 8 m/s, both linear (the
    # Hermite interpolant is exact): the minimum speed 10 m/s is at f = 0.5, a ceiling
    # at 950 m at f = 0.25 (reported), one at 1090 m at f = 0.95 (not).
    y0, y1 = (0.0, 900.0, 12.0, 0.5), (1.0, 1100.0, 8.0, 0.4)
    k = (1.0, 200.0, -4.0, -0.1)
    code, f = coast.locate_end((K.COAST_APOGEE, K.COAST_UNTIL_ALTITUDE, K.COAST_MIN_SPEED),
                               y0, y1, k, k, 1.0, 950.0)
    assert code == K.COAST_UNTIL_ALTITUDE
    assert f == pytest.approx(0.25, abs=1e-12)
    code, f = coast.locate_end((K.COAST_APOGEE, K.COAST_UNTIL_ALTITUDE, K.COAST_MIN_SPEED),
                               y0, y1, k, k, 1.0, 1090.0)
    assert code == K.COAST_MIN_SPEED
    assert f == pytest.approx(0.5, abs=1e-12)
