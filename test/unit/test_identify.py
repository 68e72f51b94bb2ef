# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Coefficients from flights: identify() on flights of the reference simulator.

The truth is the forced Eq. 3 integrated numerically (yaw_predictor.flight.simulation,
`truth: forced`, the default: the free motion plus the response to the path's
curvature) for a vehicle whose static moment, damping and Magnus moment differ from the
prior's; the fit, whose model carries the forced response too, must recover them within
its stated uncertainty, over several noise draws, and refuse a flight with no usable
oscillation.
"""

import copy
import math

import numpy as np
import pytest

from yaw_predictor.analysis.identify import identify, IdentifyError
from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.simulation import (
    simulate, SimulatedFlight, simulation_config_from_mapping)
from yaw_predictor.flight.vehicle import load_yaml, vehicle_from_mapping
from yaw_predictor.io.series import TopicSeries
from yaw_predictor.plotting.identify import plot_identify

NOISE = 5e-4   # rad, 1-sigma per axis (0.03 deg)


def _vehicles():
    base = load_yaml(default_case_path().parent / 'sounding_rocket_9in.yaml')
    base['axial_inertia'] = 13.0         # spin matters: G about 1e-3 1/m
    truth = copy.deepcopy(base)
    cma = base['aero']['CM_alpha']
    truth['aero']['CM_alpha'] = {'mach': cma['mach'], 'value': [1.1 * v for v in cma['value']]}
    truth['aero']['CMq_plus_CMalphadot'] = -650.0
    truth['aero']['CMp_alpha'] = 6.0
    return base, truth


def _case(vehicle, alpha_deg=2.0, until=45000.0, noise=NOISE):
    data = load_yaml(default_case_path())
    data['vehicle'] = vehicle
    data['trajectory'].update({'altitude0': 15000.0, 'roll_rate0': 40.0})
    data['initial_yaw'] = {'alpha_deg': alpha_deg}
    data['output'] = {'until_altitude': until, 'points': 2000}
    data['simulation'] = {'rates_hz': {'yaw_measured': 100.0},
                          'noise': {'yaw_measured': noise}, 'seed': 1}
    case = case_from_mapping(data, default_case_path().parent)
    return case, simulate(case, simulation_config_from_mapping(data['simulation']))


@pytest.fixture(scope='module')
def flight():
    prior, truth = _vehicles()
    _, fl = _case(truth)
    return vehicle_from_mapping(prior), vehicle_from_mapping(truth), fl


def _with_noise(fl, seed):
    clean = np.stack([fl.truth_xi.real, fl.truth_xi.imag], axis=1)
    rng = np.random.default_rng(seed)
    series = dict(fl.series)
    series['yaw_measured'] = TopicSeries(time=fl.truth_time,
                                         values=clean + NOISE * rng.standard_normal(clean.shape))
    return SimulatedFlight(series=series, config=fl.config, duration_s=fl.duration_s,
                           truth_time=fl.truth_time, truth_xi=fl.truth_xi)


def _truth_values(truth, mach):
    p = truth.parameters(mach, 0.0, 1.0)
    return {'D': float(p.D), 'M': float(p.M), 'T': float(p.T)}


def test_recovers_d_m_t_within_the_stated_uncertainty(flight, tmp_path):
    prior, truth, fl = flight
    res = identify(fl, prior)
    true = _truth_values(truth, res.reference_mach)
    for name in ('D', 'M', 'T'):
        # The prior is off by 10-55 %: a fit that stayed there would fail.
        assert abs(res.prior[name] - true[name]) > 20 * res.sigma[name]
        assert abs(res.values[name] - true[name]) < 3 * res.sigma[name], name
        assert res.sigma[name] < 0.05 * abs(true[name])
    # The residual is the noise (complex: sqrt(2) per-axis sigma), and the noise
    # estimate from the data agrees with the simulated one.
    assert res.noise_rms == pytest.approx(NOISE, rel=0.1)
    assert res.residual_rms == pytest.approx(math.sqrt(2) * NOISE, rel=0.1)
    # The updated vehicle file carries the fitted values.
    veh = vehicle_from_mapping(res.vehicle_mapping())
    got = _truth_values(veh, res.reference_mach)
    for name in ('D', 'M', 'T'):
        assert got[name] == pytest.approx(res.values[name], rel=1e-5)
    assert plot_identify(res, tmp_path / 'identify.png').stat().st_size > 10000


def test_forced_response_is_in_the_fitted_model(flight):
    # The measured yaw of a coast carries the forced response; fitted without it
    # (--no-path-curvature) the residual is above the noise and the static moment is
    # pulled off the truth to follow it (measured: 4.6 sigma, against 2.2 with it).
    prior, truth, fl = flight
    full = identify(fl, prior)
    free = identify(fl, prior, path_curvature=False)
    assert full.summary()['path_curvature'] and not free.summary()['path_curvature']
    assert full.residual_rms < 1.1 * math.sqrt(2) * full.noise_rms
    assert free.residual_rms > 1.2 * full.residual_rms
    true = _truth_values(truth, full.reference_mach)
    err_full, err_free = (abs(r.values['M'] - true['M']) / r.sigma['M'] for r in (full, free))
    assert err_free > 3.0 > err_full
    # With the paper's Eq. 3 (no gravity share) there is no forcing to carry.
    assert not identify(fl, prior, gravity=None).summary()['path_curvature']


def test_uncertainty_is_calibrated_over_noise_draws(flight):
    prior, truth, fl = flight
    z = []
    for seed in range(6):
        res = identify(_with_noise(fl, 100 + seed), prior)
        true = _truth_values(truth, res.reference_mach)
        z.append([(res.values[n] - true[n]) / res.sigma[n] for n in res.names])
    z = np.array(z)
    assert np.all(np.abs(z) < 3.5)
    # Mean z^2 near 1 for a calibrated sigma (here 1.0-1.8 with the WKB model's own
    # small bias); a sigma too small by 3x would give about 9.
    assert np.all(np.mean(z ** 2, axis=0) < 3.0)


def test_subset_fit_keeps_the_rest_at_the_prior(flight):
    prior, truth, fl = flight
    res = identify(fl, prior, fit=('M',))
    assert res.names == ('M',)
    true = _truth_values(truth, res.reference_mach)
    # With D and T held wrong, M is still found to well under 1 %.
    assert res.values['M'] == pytest.approx(true['M'], rel=5e-3)
    veh = vehicle_from_mapping(res.vehicle_mapping())
    assert _truth_values(veh, 3.0)['D'] == pytest.approx(_truth_values(prior, 3.0)['D'])
    with pytest.raises(InputError, match='subset'):
        identify(fl, prior, fit=('M', 'X'))


def test_refuses_a_flight_without_usable_oscillation(flight):
    prior = flight[0]
    _, truth = _vehicles()
    # A disturbance far below the noise: nothing to fit.
    _, quiet = _case(truth, alpha_deg=1e-4, until=25000.0)
    with pytest.raises(IdentifyError, match='no usable oscillation.*noise'):
        identify(quiet, prior)
    # A clear oscillation, but a record too short to hold two cycles.
    _, short = _case(truth, until=20000.0)
    with pytest.raises(IdentifyError, match='cycles'):
        identify(short, prior, window=(0.0, 0.3))


def test_a_coast_to_apogee_is_fitted_up_to_where_the_modes_hold():
    # The embedded vehicle coasting to apogee: its top stops oscillating and the WKB error
    # grows; without a window, identify fits the record up to there (it refused the
    # whole record before) and recovers the vehicle it was flown with.
    base, _ = _vehicles()
    case, fl = _case(base, until=200000.0, noise=1e-5)
    assert case.path.end_reason == 'apogee'
    res = identify(fl, vehicle_from_mapping(base))
    t_end = float(fl.series['yaw_measured'].time[-1])
    assert res.time[-1] < t_end - 1.0            # the top of the coast was left out
    want = _truth_values(vehicle_from_mapping(base), res.reference_mach)
    for n in ('D', 'M'):
        assert res.values[n] == pytest.approx(want[n], rel=0.02)
