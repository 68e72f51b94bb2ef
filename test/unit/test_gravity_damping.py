# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Gravity's share of the damping (theory.gravity_damping): physics and plumbing.

The independent check is angular momentum: above the atmosphere no moment acts, so a
spinning body's coning angle stays constant in TIME while gravity slows the coast.
Eq. 3 with P = rho D + pg (pg = -g sin(gamma)/V^2) must reproduce that, the paper's
P = rho D must not (its envelope shrinks like sqrt(V) there). That the WKB solution with
pg follows the numerical solution of the same equation through the atmosphere:
acceptance/test_gravity_damping_reference.py.
"""

import math

import numpy as np
import pytest

from yaw_predictor.environment.atmosphere import us76
from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.trajectory import BallisticCoast, StraightPath
from yaw_predictor.flight.vehicle import default_vehicle_path, load_vehicle
from yaw_predictor.prediction.batch import predict
from yaw_predictor.theory import wkb
from yaw_predictor.theory.coefficients import coefficient_function, gravity_damping, sample_path
from yaw_predictor.theory.reference import solve_numerical


@pytest.fixture(scope='module')
def vacuum_coast():
    """Return a 10 Hz coast from 300 to 400 km (rho M < 1e-6 G^2/4), 1500 -> ~700 m/s."""
    veh = load_vehicle(default_vehicle_path())
    atm = us76()
    path = BallisticCoast(veh, atm, 300e3, 1500.0, math.radians(80.0), 2 * math.pi * 10.0,
                          spin='constant_p', until_altitude=400e3)
    s = np.linspace(0.0, path.s_end, 3000)
    return veh, atm, path, s


@pytest.mark.parametrize('with_gravity', [True, False])
def test_vacuum_coning_angle_constant_in_time_only_with_gravity(vacuum_coast, with_gravity):
    veh, atm, path, s = vacuum_coast
    c = sample_path(path, veh, atm, s, with_gravity=with_gravity)
    # Both modes of about 0.01 rad: xi0 and a rate of the nutation's size.
    r = wkb.evaluate(c, 0.02j, 0.01j * c.G[0])
    at = coefficient_function(path, veh, atm, with_gravity=with_gravity)
    exact = [np.abs(solve_numerical(s, at, *r.mode_start[i])[0]) for i in (0, 1)]
    speed_ratio = c.speed[-1] / c.speed[0]
    assert speed_ratio < 0.5
    assert r.delta_max[-1] < 5e-3
    # WKB follows the exact solution of its own equation either way (measured 1.2e-3).
    for amp, ex in ((r.nutation_amp, exact[0]), (r.precession_amp, exact[1])):
        np.testing.assert_allclose(amp, ex, rtol=3e-3)
    nut = [x[-1] / x[0] for x in (r.nutation_amp, exact[0])]
    prec = [x[-1] / x[0] for x in (r.precession_amp, exact[1])]
    if with_gravity:
        # Angular momentum: both modes keep their size while the coast slows
        # (measured 6.9e-4 WKB, 4.8e-4 exact).
        np.testing.assert_allclose(nut + prec, 1.0, atol=2e-3)
    else:
        # Eq. 3 as printed: the nutation shrinks in proportion to V.
        np.testing.assert_allclose(nut, speed_ratio, rtol=5e-3)
        np.testing.assert_allclose(prec, 1.0, atol=2e-3)


def test_gravity_term_is_minus_g_sin_gamma_over_v_squared():
    pg = gravity_damping(np.array([0.0, 100e3]), np.array([1000.0, 500.0]),
                         np.array([math.pi / 2, math.radians(30.0)]))
    g100 = 9.80665 * (6371008.8 / (6371008.8 + 100e3)) ** 2
    np.testing.assert_allclose(pg, [-9.80665e-6, -g100 * 0.5 / 500.0 ** 2], rtol=1e-4)


def test_straight_path_has_no_gravity_share():
    veh = load_vehicle(default_vehicle_path())
    path = StraightPath(5e3, 1200.0, math.radians(80.0), 10.0, 60e3)
    s = np.linspace(0.0, path.s_end, 50)
    c = sample_path(path, veh, us76(), s, with_gravity=True)
    assert c.P_gravity is None
    assert coefficient_function(path, veh, us76(), with_gravity=True)(100.0)[-1] == 0.0


def _case_mapping(**theory):
    data = load_case_mapping()
    if theory:
        data['theory'] = theory
    return data


def load_case_mapping():
    import yaml
    return yaml.safe_load(default_case_path().read_text())


def test_case_theory_section_switches_the_term():
    base = default_case_path().parent
    on = case_from_mapping(_case_mapping(gravity_damping=True), base)
    off = case_from_mapping(_case_mapping(gravity_damping=False), base)
    assert on.gravity_damping and not off.gravity_damping
    # On by default (issue 15): the theory that predicts real coasts best.
    assert case_from_mapping(_case_mapping(), base).gravity_damping
    on.points = off.points = 300
    cols_on, sum_on = predict(on)
    cols_off, sum_off = predict(off)
    assert sum_on['gravity_damping'] and not sum_off['gravity_damping']
    assert sum_on['final_upper_rad'] > sum_off['final_upper_rad']
    with pytest.raises(InputError, match='theory.gravity_damping'):
        case_from_mapping(_case_mapping(gravity_damping='yes'), base)
    with pytest.raises(InputError, match='theory: unknown key'):
        case_from_mapping(_case_mapping(gravity=True), base)


@pytest.fixture(scope='module')
def gravity_case():
    data = load_case_mapping()
    data['theory'] = {'gravity_damping': True}
    return case_from_mapping(data, default_case_path().parent)


@pytest.fixture(scope='module')
def gravity_batch(gravity_case):
    return predict(gravity_case)


def test_streaming_and_forecast_with_gravity_match_the_batch(gravity_case, gravity_batch,
                                                             default_flight):
    """The node's path (streaming, knots for dpg/dS) and its forecast, with the term."""
    from yaw_predictor.prediction.forecast import forecast
    from yaw_predictor.prediction.streaming import StreamingPredictor
    case, (cols, _) = gravity_case, gravity_batch
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                            initial_yaw_rate=case.xi_rate0, gravity_damping=True)
    est = [sp.update(*default_flight.sample(i)) for i in range(len(default_flight))]
    t = np.array([e.t for e in est])
    up = np.array([e.upper for e in est])
    # The streaming node's free motion (no path-curvature forcing, docs/curvature.md).
    ref = np.interp(t, cols['time_s'], cols['yaw_upper_free_rad'])
    # Where the theory is trusted, as test_streaming's 1e-3 for the printed equation
    # (1.8e-4 measured). Near apogee |pg| outgrows G (the slow coning of a slow spin
    # over a slowing coast), u^2 turns negative and delta reaches 1e2: there the two
    # discretisations of dpg/dS may differ (3 % measured) but stay finite.
    trusted = np.interp(t, cols['time_s'], cols['wkb_delta_max']) < 0.1
    assert trusted.mean() > 0.4
    assert np.max(np.abs(up - ref)[trusted] / ref[trusted]) < 1e-3
    assert all(e.finite for e in est)
    plain = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                               initial_yaw_rate=case.xi_rate0)
    j = np.flatnonzero(trusted)[-1]
    for i in range(j + 1):
        last = plain.update(*default_flight.sample(i))
    assert est[j].upper > 1.1 * last.upper
    # Rebuilding keeps the option.
    assert sp.rebuilt().gravity_damping
    # Forecast from 5 s in, continuing the arms with the same P.
    sp2 = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                             initial_yaw_rate=case.xi_rate0, gravity_damping=True)
    for i in range(500):
        sp2.update(*default_flight.sample(i))
    fc = forecast(case.vehicle, case.atmosphere, sp2.state(), sp2.arms(), sp2.rho_max,
                  gravity_damping=True, path_curvature=False)
    ref = np.interp(fc.path.time, cols['time_s'], cols['yaw_upper_free_rad'])
    ok = np.interp(fc.path.time, cols['time_s'], cols['wkb_delta_max']) < 0.1
    assert ok.sum() > 40
    assert np.max(np.abs(fc.upper - ref)[ok] / ref[ok]) < 2e-3


def test_offline_replay_with_gravity_covers_a_gravity_truth(gravity_case):
    """A flight simulated with the term is covered by a replay with it, not without."""
    from yaw_predictor.analysis.replay.offline import flight_metrics, predict_flight
    from yaw_predictor.flight.simulation import simulate
    flight = simulate(gravity_case)
    on = predict_flight(flight.series, gravity_case.vehicle, gravity_case.atmosphere,
                        gravity_damping=True)
    off = predict_flight(flight.series, gravity_case.vehicle, gravity_case.atmosphere,
                         gravity_damping=False)
    m_on = flight_metrics(flight.series, on)
    m_off = flight_metrics(flight.series, off)
    assert m_on['coverage_trusted'] >= 0.99
    assert 1.0 <= m_on['upper_bound_ratio_median'] <= 1.02
    assert m_off['upper_bound_ratio_median'] < m_on['upper_bound_ratio_median'] - 0.01


def test_critical_density_with_gravity_moves_with_the_envelope_minimum():
    """
    The cubic's root (critical.py) follows the WKB envelope's minimum when pg is added.

    Default coast, measured: Eq. 41 at 27.634 km, envelope minimum 27.774 km; with
    the term the cubic's root at 27.075 km, the minimum at 27.204 km: both move down
    by 560-570 m and keep the same 130-140 m offset (the terms Eq. 36/41 neglect:
    dk/dS and the Mach variation of D along the coast).
    """
    case = case_from_mapping(_case_mapping(), default_case_path().parent)
    found = {}
    for gravity in (False, True):
        case.gravity_damping = gravity
        cols, summary = predict(case)
        # The free motion's envelope (the forcing is a response of its own).
        found[gravity] = (summary['critical_altitude_m'],
                          cols['altitude_m'][np.argmin(cols['yaw_upper_free_rad'])])
    (crit0, min0), (crit1, min1) = found[False], found[True]
    assert crit1 < crit0 - 300.0 and min1 < min0 - 300.0
    assert (crit1 - crit0) == pytest.approx(min1 - min0, rel=0.1)
    assert abs(crit1 - min1) < abs(crit0 - min0) + 30.0


def test_scalar_critical_root_with_gravity_matches_the_vectorised_one():
    from yaw_predictor.prediction.streaming import physical_root_scalar
    from yaw_predictor.theory import critical
    rng = np.random.default_rng(3)
    n = 400
    k = rng.uniform(1e-5, 2e-4, n)
    D = rng.uniform(-2e-3, 5e-3, n)
    M = rng.uniform(-30.0, 5.0, n) * 1e-3
    G = rng.uniform(-2e-4, 2e-4, n) * (rng.uniform(size=n) > 0.2)
    T = rng.uniform(-1e-3, 1e-3, n)
    pg = -rng.uniform(0.0, 3e-5, n)
    ref = critical.physical_root(k, D, M, G, T, rho_max=2.0, pg=pg)
    got = np.array([physical_root_scalar(*x, rho_max=2.0, pg=p)
                    for *x, p in zip(k, D, M, G, T, pg)])
    ok = np.isfinite(ref)
    assert ok.sum() > 50
    np.testing.assert_array_equal(np.isfinite(got), ok)
    np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-12)
    # The polished roots solve the cubic of the module docstring.
    a2, a1, a0 = critical.quadratic_coefficients(k, D, M, G, pg=pg)
    r = ref[ok]
    res = ((a2[ok] * r + a1[ok]) * r + a0[ok]) * r - 0.5 * pg[ok] * G[ok] ** 2
    scale = np.abs(a0[ok] * r) + np.abs(0.5 * pg[ok] * G[ok] ** 2)
    assert np.max(np.abs(res) / scale) < 1e-10
