# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The forecast on the kernels: decaying spin, the Python path, and threads.

test_streaming.py checks the forecast against BallisticCoast and predict() for the
default (p/V held) case; here the decaying spin model of the case schema, the same
source run uncompiled (the path without numba), and forecasts of two vehicles from
several threads at once (nothing shared between calls).
"""

from concurrent.futures import ThreadPoolExecutor
import math

import numpy as np
import pytest
import yaml

from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.trajectory import BallisticCoast
from yaw_predictor.prediction import forecast as F
from yaw_predictor.prediction.batch import predict
from yaw_predictor.prediction.streaming import StreamingPredictor
from yaw_predictor.theory import kernels as K

DECAY_S = 20.0


@pytest.fixture(scope='module')
def decaying_case():
    data = yaml.safe_load(default_case_path().read_text())
    data['trajectory'].update(spin='decaying', roll_decay_time_s=DECAY_S)
    data['theory'] = {'gravity_damping': False}   # the paper's Eq. 3, as the forecast's default
    return case_from_mapping(data, default_case_path().parent)


@pytest.fixture(scope='module')
def decaying_start(decaying_case, make_flight):
    """Return a StreamingPredictor fed the decaying-spin coast for 5 s (14 km)."""
    case = decaying_case
    flight = make_flight(case.path, 100.0, 5.0)
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                            initial_yaw_rate=case.xi_rate0)
    for i in range(len(flight)):
        sp.update(*flight.sample(i))
    return sp


def test_forecast_with_decaying_spin_matches_the_batch(decaying_case, decaying_start):
    """The forecast continues p0 exp(-t / tau) as predict() does; p/V held does not."""
    case, sp = decaying_case, decaying_start
    cols, summary = predict(case)
    err = {}
    for spin in ('decaying', 'constant_p_over_v'):
        fc = F.forecast(case.vehicle, case.atmosphere, sp.state(), sp.arms(), sp.rho_max,
                        spin=spin, roll_decay_time=DECAY_S)
        ref = np.interp(fc.path.time, cols['time_s'], cols['yaw_upper_rad'])
        ok = np.interp(fc.path.time, cols['time_s'], cols['wkb_delta_max']) < K.TRUST_LIMIT
        assert ok.sum() > 40
        err[spin] = np.max(np.abs(fc.upper - ref)[ok] / ref[ok])
        if spin == 'decaying':
            c = fc.crossing
            assert c is not None and c.upward
            assert c.altitude == pytest.approx(summary['critical_altitude_m'], abs=5.0)
    # test_streaming's tolerance for the forecast (5e-5 measured); p/V held: 6.5e-3.
    assert err['decaying'] < 2e-3 < err['constant_p_over_v']


def test_propagate_decaying_roll_rate(decaying_case):
    veh, atm = decaying_case.vehicle, decaying_case.atmosphere
    t0, p0 = 3.0, 15.0
    p = F.propagate(veh, atm, t0, 100.0, 8000.0, 1500.0, math.radians(82.0), p0,
                    spin='decaying', roll_decay_time=DECAY_S)
    np.testing.assert_allclose(p.roll_rate, p0 * np.exp(-(p.time - t0) / DECAY_S),
                               rtol=1e-12)
    ref = BallisticCoast(veh, atm, 8000.0, 1500.0, math.radians(82.0), p0, spin='decaying',
                         until_altitude=120e3, roll_decay_time=DECAY_S)
    # The RK4 path's times are within 0.02 s of the reference (test_streaming).
    np.testing.assert_allclose(p.roll_rate, ref.state(p.s - 100.0).roll_rate, rtol=2e-3)


@pytest.mark.parametrize('time', [None, 0.0, -5.0, math.nan])
def test_decaying_spin_without_a_decay_time_is_refused(decaying_case, time):
    veh, atm = decaying_case.vehicle, decaying_case.atmosphere
    with pytest.raises(ValueError, match="spin 'decaying': roll_decay_time"):
        F.propagate(veh, atm, 0.0, 0.0, 8000.0, 1500.0, 1.4, 15.0, spin='decaying',
                    roll_decay_time=time)
    with pytest.raises(ValueError, match="spin: 'spinning'"):
        F.propagate(veh, atm, 0.0, 0.0, 8000.0, 1500.0, 1.4, 15.0, spin='spinning')


@pytest.mark.skipif(not K.HAVE_NUMBA, reason='the compiled path needs numba')
def test_the_python_path_is_the_compiled_one(decaying_case, decaying_start):
    """Without numba the propagation's source runs as Python: the same numbers to rounding."""
    case, sp = decaying_case, decaying_start
    tables = F._tables(case.vehicle, case.atmosphere)
    table, mass_props, knots, values, counts, drag = tables
    t, s, h, v, g, p = sp.state()
    args = (t, s, h, v, g, 120e3, 1000.0, 5000.0, 2000, table, knots, values, counts, drag)
    fast, slow = F._propagate(*args), F._propagate.py_func(*args)
    n = fast[0]
    assert (n, fast[1]) == (slow[0], slow[1])
    np.testing.assert_allclose(slow[2][:n], fast[2][:n], rtol=1e-12)
    np.testing.assert_allclose(slow[3][:n], fast[3][:n], rtol=1e-12)


def test_forecasts_of_two_vehicles_from_several_threads(decaying_case, decaying_start):
    """Each call packs its own vehicle: concurrent calls give the sequential results."""
    case, sp = decaying_case, decaying_start
    vehicles = [case.vehicle, case.vehicle.with_aero(CM_alpha=-12.0)]

    def run(i):
        return F.forecast(vehicles[i % 2], case.atmosphere, sp.state(), sp.arms(),
                          sp.rho_max).upper

    alone = [run(0), run(1)]
    assert not np.allclose(alone[0][-1], alone[1][-1], rtol=1e-3)
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(run, range(40)))
    for i, up in enumerate(got):
        np.testing.assert_array_equal(up, alone[i % 2])


def test_consecutive_forecasts_hold_their_peak_near_apogee():
    """
    Forecasts 4 s apart on a smooth coast, nothing new in the inputs: the same peak.

    The embedded coast with the full model, fed to the streaming engine at 100 Hz; a
    forecast from each snapshot continues its free arms and forced response. The points
    follow the forcing (forecast.TURN_STEP, LNV_STEP), so the response that rises in the
    last seconds before apogee is sampled the same way from every start: successive
    peaks ahead within 5 % of each other (3 % measured over 20-132 s; equal steps of
    altitude put them 2.4-68 deg apart), and the forecast peak is where the streaming
    engine's own bound ends up at apogee (within 5 %).
    """
    from yaw_predictor.flight.case import load_case
    case = load_case(default_case_path())
    st = case.path.state(np.linspace(0.0, case.path.s_end, 20000))
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                            gravity_damping=True, path_curvature=True)
    t = np.arange(0.0, st.time[-1], 0.01)
    p = case.path.state(np.interp(t, st.time, st.s))
    marks = set(range(2000, len(t) - 400, 400))   # every 4 s, up to 4 s before apogee
    peaks = []
    for i in range(len(t)):
        e = sp.update(t[i], p.altitude[i], 0.0, p.speed[i] * np.cos(p.gamma[i]),
                      p.speed[i] * np.sin(p.gamma[i]), p.roll_rate[i])
        if i in marks:
            fc = F.forecast(case.vehicle, case.atmosphere, sp.state(), sp.arms(), sp.rho_max,
                            branch_sign=sp.branch_sign, gravity_damping=True,
                            path_curvature=True, delta_max=e.delta_max,
                            forced0=sp.forced_state())
            peaks.append(fc.peak_upper)
            assert fc.peak_altitude > 0.99 * np.max(p.altitude)   # the peak: at apogee
            # ... beyond the linear theory, which stops where Eq. 28's running max passes
            # 0.1: 72 km on this coast in predict (forced_flag_from_altitude_m), up to
            # 81 km in forecasts whose own, coarser path Eq. 28 is evaluated on.
            assert fc.peak_beyond_theory
            stop_t, stop_h = fc.theory_stops()
            if e.delta_max < 0.1:
                assert stop_t > t[i] and 70e3 < stop_h < 85e3
            else:
                assert stop_t == pytest.approx(t[i])
    peaks = np.array(peaks)
    assert len(peaks) > 20
    assert np.max(np.abs(np.diff(peaks)) / peaks[1:]) < 0.05
    assert peaks[-1] == pytest.approx(e.upper, rel=0.05)


@pytest.mark.parametrize('first_p', [-1.0, 0.0])
def test_forecast_continues_the_forced_response_whatever_the_mode_labels(first_p):
    """
    Continue the node's forced response on the forecast's own modes, whatever their labels.

    A flight spinning negative after a first sample at p = 0: the streaming engine labels
    its modes by the first sample's G (branch sign +1), the forecast by its own first
    point's (-1). The forced state is handed over as (xi_f, xi_f') and split on the
    forecast's own modes, so the forecast continues the node's bounds either way (with
    a_n, a_p handed over as they were, 22 % off at p = 0 here).
    """
    from yaw_predictor.flight.case import load_case
    case = load_case(default_case_path())
    st = case.path.state(np.linspace(0.0, case.path.s_end, 20000))
    t = np.arange(0.0, 60.0, 0.01)
    p = case.path.state(np.interp(t, st.time, st.s))
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                            gravity_damping=True, path_curvature=True)
    upper, fc = [], None
    for i in range(len(t)):
        roll = -p.roll_rate[i] if i else first_p * p.roll_rate[i]
        e = sp.update(t[i], p.altitude[i], 0.0, p.speed[i] * np.cos(p.gamma[i]),
                      p.speed[i] * np.sin(p.gamma[i]), roll)
        upper.append(e.upper)
        if i == 4000:
            fc = F.forecast(case.vehicle, case.atmosphere, sp.state(), sp.arms(), sp.rho_max,
                            branch_sign=sp.branch_sign, gravity_damping=True,
                            path_curvature=True, delta_max=e.delta_max,
                            forced0=sp.forced_state())
    ahead = (fc.path.time > 41.0) & (fc.path.time < 59.0)
    ref = np.interp(fc.path.time, t, upper)[ahead]
    assert np.max(np.abs(fc.upper[ahead] - ref) / ref) < 0.01
