# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
A RocketPy 6-DOF coast built from a case's vehicle file against the project's truth.

analysis/sixdof/from_vehicle.py turns the case's vehicle, atmosphere and burnout state
into a RocketPy coast (generalized equations, one LinearGenericSurface). Its total yaw
in the non-rolling frame must follow the numerical linear truth of the same case
(simulation.true_yaw, 'forced': Eq. 3 with gravity's damping and the path's curvature,
integrated by solve_ivp) where the yaw is small, and its trajectory the case's
point-mass coast. Compared at RocketPy's own distance flown. Slow (acceptance);
skipped when RocketPy is not installed (requirements-rocketpy.txt).

Measured (rocketpy 1.13; relative figures, rms / max):

- default case to 40 km (26 s of flight, about 3 s to fly): |xi|'s envelope 0.12 % /
  0.35 %; nutation frequency 0.12 % / 0.33 %; | |xi| - |xi_ref| | and |xi - xi_ref|
  over the local envelope 4.4 % / 7.0 % and 4.6 % / 7.0 %. At the peaks the phase of
  xi agrees to 1e-3 rad: the pointwise figures are the peaks' timing, which drifts
  by 0.2 % of the elapsed time with the frequency. That offset is what Eq. 3 leaves
  out (products of coefficients, e.g. rho L rho h_q in Q: +0.27 % in Q at burnout),
  as is the yaw's own drag, which leaves RocketPy 0.06 % slower.
- the fast-spin Magnus variant to 15 km: envelope 0.10 % / 0.23 %, nutation 0.09 % /
  0.13 %, |xi - xi_ref| 3.1 % / 5.9 %; against a truth with CMp_alpha halved,
  doubled or reversed the envelope is off by 6.5 %, 31 %, 29 % (max) and xi by
  15 %, 28 %, 49 % (rms).

"""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.signal import find_peaks

from yaw_predictor.analysis.sixdof import compare as cmp
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.simulation import true_yaw
from yaw_predictor.flight.vehicle import default_vehicle_path, load_yaml

TOP_M = 40000.0   # the default case truncated: 26 s of a 137 s coast, the yaw below 2 deg


def _case(top, vehicle=None, trajectory=None, initial_yaw=None):
    data = load_yaml(default_case_path())
    data['output'] = {'until_altitude': top, 'points': 2000}
    if vehicle is not None:
        data['vehicle'] = vehicle
    data['trajectory'].update(trajectory or {})
    if initial_yaw is not None:
        data['initial_yaw'] = initial_yaw
    return case_from_mapping(data, default_case_path().parent)


def _fly(case):
    pytest.importorskip('rocketpy')
    from yaw_predictor.analysis.sixdof.from_vehicle import coast_history, rocketpy_coast
    coast = rocketpy_coast(case)
    hist = coast_history(coast)
    return coast, hist, true_yaw(case, hist['s'], 'forced')


def _envelope(t, x):
    """Peaks of |x| (times, values) and |x|'s envelope at t through them."""
    k, _ = find_peaks(np.abs(x))
    return t[k], np.abs(x[k]), np.interp(t, t[k], np.abs(x[k]))


def agreement(t, xi, ref, step=0.002):
    """
    Relative differences of xi from ref (complex, on the times t), as rms and max.

    'envelope': |xi| at its peaks against ref's, both enveloped through their own peaks;
    'abs': | |xi| - |ref| |, and 'complex': |xi - ref|, over ref's local envelope;
    'nutation': the fast modal frequency (compare.modal_analysis, windows of 1.5 cycles
    of ref's oscillation, the same for both records).
    """
    tu = np.arange(t[0], t[-1], step)
    x, r = CubicSpline(t, xi)(tu), CubicSpline(t, ref)(tu)
    tp, rp, env = _envelope(tu, r)
    xp_t, xp, _ = _envelope(tu, x)
    keep = (tu >= tp[0]) & (tu <= tp[-1])
    figures = {
        'envelope': np.interp(tp, xp_t, xp) / rp - 1.0,
        'abs': (np.abs(x) - np.abs(r))[keep] / env[keep],
        'complex': np.abs(x - r)[keep] / env[keep],
    }
    half = np.diff(tp)

    def window(tc):
        return float(np.clip(3.0 * np.interp(tc, tp[1:], half), 0.3, 8.0))
    fast = cmp.modal_analysis(tu, x, window).fast
    fast_ref = cmp.modal_analysis(tu, r, window).fast
    figures['nutation'] = fast / fast_ref - 1.0
    return {k: (float(np.sqrt(np.mean(v ** 2))), float(np.max(np.abs(v))))
            for k, v in figures.items()}


@pytest.fixture(scope='module')
def default_coast():
    case = _case(TOP_M)
    return (case,) + _fly(case)


@pytest.mark.slow
def test_default_coast_yaw_follows_the_linear_truth(default_coast):
    case, coast, hist, ref = default_coast
    assert coast.end_reason == 'until_altitude'
    assert hist['altitude'][-1] == pytest.approx(TOP_M, abs=15.0)   # the last node
    assert hist['xi'][0] == pytest.approx(case.xi0, abs=1e-12)
    assert np.max(np.abs(ref)) <= abs(case.xi0) + 1e-12   # small yaw throughout
    a = agreement(hist['t'], hist['xi'], ref)
    # Measured rms / max: module docstring. Tried once in the surface: cm_q = cn_r =
    # CMq (a per (q l / V) vs (q l / 2V) slip) gave an envelope off by 323 % rms,
    # CM_alpha x 2 a frequency off by 41 %, cn_beta = +CM_alpha 249 %: all far outside.
    assert a['envelope'][0] < 0.004 and a['envelope'][1] < 0.01
    assert a['abs'][0] < 0.08 and a['abs'][1] < 0.12
    assert a['complex'][0] < 0.08 and a['complex'][1] < 0.12
    assert a['nutation'][0] < 0.004 and a['nutation'][1] < 0.01


@pytest.mark.slow
def test_default_coast_trajectory_and_spin_follow_the_case(default_coast):
    from rocketpy import Flight
    case, coast, hist, _ = default_coast
    # 'standard' selects the generalized equations (body rates in the surface's flow).
    assert coast.flight.u_dot_generalized.__func__ is Flight.u_dot_generalized
    s = np.linspace(0.0, case.path.s_end, 20001)
    st = case.path.state(s)
    path = case.path.state(np.interp(hist['t'], st.time, s))
    # The yaw's drag (CN_alpha alpha^2, 2 % of CD at 2 deg) slows RocketPy by 0.6 m/s
    # in the first second; flat earth against the case's sphere: metres at 40 km.
    assert np.max(np.abs(hist['speed'] / path.speed - 1.0)) < 1e-3
    assert np.max(np.abs(hist['altitude'] - path.altitude)) < 30.0
    assert hist['t'][-1] == pytest.approx(float(st.time[-1]), rel=2e-3)
    # constant_p_over_v: p / V held on RocketPy's own speed by the spin drive.
    ratio = hist['roll_rate'] / hist['speed']
    assert ratio == pytest.approx(case.path.roll_rate0 / case.path.speed0, rel=2e-4)


@pytest.mark.slow
def test_default_coast_as_a_simulated_flight(default_coast):
    from yaw_predictor.analysis.sixdof.from_vehicle import coast_flight
    case, coast, hist, _ = default_coast
    sim = coast_flight(coast)
    assert set(sim.series) == {'altitude', 'velocity', 'roll_rate', 'yaw_measured'}
    assert sim.duration_s == pytest.approx(hist['t'][-1], abs=0.01)
    assert sim.series['altitude'].values[0, 0] == pytest.approx(case.path.altitude0)
    truth = CubicSpline(hist['t'], hist['xi'])(sim.truth_time)
    assert np.max(np.abs(sim.truth_xi - truth)) < 1e-6


@pytest.mark.slow
def test_magnus_and_fast_spin_with_an_initial_rate():
    # A fast-spinning variant: Magnus (CMp_alpha 20 per (p l / V)) moves the two modes'
    # amplitudes apart by e^(2 Int w dS) ~ 2.5 to 15 km, so its sign and its factor 2
    # show; constant_p (no spin drive) and an initial yaw rate.
    vehicle = load_yaml(default_vehicle_path())
    kwargs = {'trajectory': {'roll_rate0': 100.0, 'spin': 'constant_p'},
              'initial_yaw': {'alpha_deg': 1.0, 'beta_rate_deg_s': 5.0}}
    case = _case(15000.0, vehicle={**vehicle, 'aero': {**vehicle['aero'], 'CMp_alpha': 20.0}},
                 **kwargs)
    coast, hist, ref = _fly(case)
    assert [c.component.name for c in coast.rocket.aerodynamic_surfaces] == ['vehicle aero']
    assert hist['roll_rate'] == pytest.approx(100.0, rel=1e-9)
    a = agreement(hist['t'], hist['xi'], ref)
    assert a['envelope'][1] < 0.01
    assert a['complex'][0] < 0.06 and a['complex'][1] < 0.1
    assert a['nutation'][1] < 0.01
    # Against the truth with the Magnus moment halved (a per (p l / 2V) slip) or
    # reversed, the same figures fail: the test sees its factor and its sign.
    for cmp_alpha in (10.0, -20.0):
        other = _case(15000.0, vehicle={**vehicle, 'aero': {**vehicle['aero'],
                                                            'CMp_alpha': cmp_alpha}},
                      **kwargs)
        wrong = agreement(hist['t'], hist['xi'], true_yaw(other, hist['s'], 'forced'))
        assert wrong['envelope'][1] > 0.03 and wrong['complex'][0] > 0.1
