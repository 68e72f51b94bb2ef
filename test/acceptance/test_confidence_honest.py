# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Is the stated confidence honest? Simulated flights with the errors drawn from it.

Each flight is the reference simulator's (Eq. 3 integrated numerically along a coast)
for a vehicle drawn from the uncertainty block, with white noise on yaw_measured; the
replay fits the mode amplitudes over the first 2 s with the nominal vehicle and
predicts the rest. The model is exact here, so model_error is 0; what is tested is
the fit's covariance (a), the WKB term (b) and the coefficient propagation (c). Over
the flights, the fraction of the true yaw's beat peaks at or below the upper bound at
p (and of its troughs at or above the lower one) must be close to p: not less (the
bound would not be one), not much more (a band too wide says nothing).
"""

from dataclasses import replace

import numpy as np
import pytest

from yaw_predictor.analysis.replay.offline import local_peak, predict_flight
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.simulation import simulate, simulation_config_from_mapping
from yaw_predictor.flight.vehicle import load_yaml
from yaw_predictor.prediction import confidence
from yaw_predictor.prediction.batch import predict
from yaw_predictor.theory import kernels as K

FLIGHTS = 40
NOISE = 2e-3   # rad per axis: the fit's covariance matters (a few % of the amplitudes)
UNCERTAINTY = {'CM_alpha': {'rel': 0.05}, 'CMq_plus_CMalphadot': {'rel': 0.1},
               'CMp_alpha': 0.5, 'CD': {'rel': 0.05}}


def _case(until=20000.0, points=1200):
    data = load_yaml(default_case_path())
    data.pop('dispersion', None)
    vehicle = load_yaml(default_case_path().parent / 'sounding_rocket_9in.yaml')
    vehicle['uncertainty'] = UNCERTAINTY
    data['vehicle'] = vehicle
    data['output'] = {'until_altitude': until, 'points': points}
    return case_from_mapping(data, default_case_path().parent)


@pytest.fixture(scope='module')
def flights():
    """Return the case and FLIGHTS simulated flights of vehicles drawn from its block."""
    case = _case()
    rates = {'altitude': 10.0, 'velocity': 50.0, 'roll_rate': 50.0, 'yaw_measured': 100.0}
    out = []
    for seed in range(FLIGHTS):
        rng = np.random.default_rng(1000 + seed)
        v = case.vehicle
        for key in confidence.uncertain_keys(v):
            v = v.shifted(key, rng.standard_normal())
        cfg = simulation_config_from_mapping({'rates_hz': rates, 'seed': seed,
                                              'noise': {'yaw_measured': NOISE}})
        out.append(simulate(replace(case, vehicle=v), cfg))
    return case, out


@pytest.mark.slow
@pytest.mark.parametrize('p', [0.8, 0.95])
def test_bounds_at_p_hold_the_true_yaw_in_a_fraction_p_of_the_flights(flights, p):
    case, fls = flights
    peaks_in, troughs_in, nominal_in = [], [], []
    for fl in fls:
        pred = predict_flight(fl.series, case.vehicle, case.atmosphere, bound_confidence=p,
                              model_error=0.0)
        t, mag = fl.truth_time, np.abs(fl.truth_xi)
        after = t > pred.fit['window_end_s'] + 1.0
        nut = np.interp(t, pred.time, pred.nutation_rate)
        prec = np.interp(t, pred.time, pred.precession_rate)
        beat = 2.0 * np.pi / np.maximum(np.abs(nut - prec), 1e-3)
        at_peak = after & (mag >= local_peak(t, mag, beat))
        at_trough = after & (mag <= -local_peak(t, -mag, beat))
        up = np.interp(t, pred.time, pred.upper_conf)
        lo = np.interp(t, pred.time, pred.lower_conf)
        peaks_in.append(np.mean(mag[at_peak] <= up[at_peak]))
        troughs_in.append(np.mean(mag[at_trough] >= lo[at_trough]))
        nominal_in.append(np.mean(mag[at_peak] <= np.interp(t, pred.time, pred.upper)[at_peak]))
    # The flights are independent; the peaks of one flight are not (one vehicle each).
    se = np.sqrt(p * (1.0 - p) / len(fls))
    assert np.mean(peaks_in) >= p - 2.5 * se, np.mean(peaks_in)
    assert np.mean(peaks_in) <= min(p + 3.0 * se + 0.05, 1.0), np.mean(peaks_in)
    assert np.mean(troughs_in) >= p - 2.5 * se, np.mean(troughs_in)
    assert np.mean(nominal_in) < 0.75   # the nominal bound alone is no bound


@pytest.mark.slow
def test_wkb_term_bounds_the_wkb_error_against_the_numerical_solution():
    """(b): the exact Eq. 3's free bounds stay within c_w delta_max of the WKB ones."""
    case = _case(until=100000.0)
    wkb_cols, _ = predict(case, with_confidence=False)
    exact, _ = predict(case, 'exact', with_confidence=False)
    dmax = wkb_cols['wkb_delta_max']
    ok = (dmax > 1e-3) & (dmax <= K.TRUST_LIMIT)
    assert ok.sum() > 100
    # The free motion (Eq. 28 is of the modes; the path's forcing is added to both alike).
    err = np.abs(exact['yaw_upper_free_rad'] / wkb_cols['yaw_upper_free_rad'] - 1.0)[ok]
    assert np.all(err <= confidence.WKB_ERROR_FACTOR * dmax[ok])
    assert np.max(err / dmax[ok]) > 0.2 * confidence.WKB_ERROR_FACTOR   # not vastly wide
