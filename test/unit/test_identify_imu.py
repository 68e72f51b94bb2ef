# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
identify() from an IMU-only flight: D, M, T from the gyros and accelerometers.

The simulator flies test_identify's vehicles (the truth's static moment, damping and
Magnus moment off the prior's by 10-55 %) with a tactical-grade IMU (gyro 1e-4
rad/s/sqrt(Hz), accelerometer 1e-3 m/s^2/sqrt(Hz), biases the fit is not told, a roll
offset of the IMU's frame) and no yaw_measured; the fit must recover the truth's
D, M, T within 3 of its stated sigmas, from each source.

The disturbance is 0.25 deg: there the IMU's noise, not the WKB model's own error,
sets the scatter. At 2 deg the stated sigma of D is 0.03 % and the fit is 0.17 % off
(6 sigma): the model's error, which sigma does not carry (identify.py's docstring).
"""

import math

import numpy as np
import pytest
from test_identify import _truth_values, _vehicles

from yaw_predictor.analysis.identify import identify, IdentifyError
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.simulation import (
    simulate, SimulatedFlight, simulation_config_from_mapping)
from yaw_predictor.flight.vehicle import load_yaml, vehicle_from_mapping
from yaw_predictor.io.series import TopicSeries

GYRO, ACCEL = 1e-4, 1e-3   # noise densities, rad/s/sqrt(Hz) and m/s^2/sqrt(Hz)
RATE = 200.0               # Hz
GYRO_BIAS = (2e-4, 5e-4, -3e-4)     # rad/s, body x, y, z
ACCEL_BIAS = (0.02, 0.02, -0.01)    # m/s^2


def _imu_flight(vehicle, alpha_deg=0.25, until=45000.0):
    data = load_yaml(default_case_path())
    data['vehicle'] = vehicle
    data['trajectory'].update({'altitude0': 15000.0, 'roll_rate0': 40.0})
    data['initial_yaw'] = {'alpha_deg': alpha_deg}
    data['output'] = {'until_altitude': until, 'points': 2000}
    data['simulation'] = {
        'rates_hz': {'yaw_measured': 0.0}, 'seed': 1,
        'imu': {'rate_hz': RATE, 'gyro_noise_density': GYRO, 'accel_noise_density': ACCEL,
                'gyro_bias': list(GYRO_BIAS), 'accel_bias': list(ACCEL_BIAS),
                'roll_angle_deg': 30.0}}
    case = case_from_mapping(data, default_case_path().parent)
    return simulate(case, simulation_config_from_mapping(data['simulation']))


@pytest.fixture(scope='module')
def flight():
    prior, truth = _vehicles()
    fl = _imu_flight(truth)
    assert 'yaw_measured' not in fl.series and 'imu' in fl.series
    return vehicle_from_mapping(prior), vehicle_from_mapping(truth), fl


# Stated 1-sigma over the value, at most (measured: D 0.23, 0.48, 0.27 %; M 0.01-0.03 %;
# T 2.7, 5.5, 3.3 % for both, rates, accelerations).
SIGMA_BOUND = {'imu': 0.05, 'rates': 0.08, 'accelerations': 0.05}


@pytest.mark.parametrize('source', ['imu', 'rates', 'accelerations'])
def test_recovers_d_m_t_from_the_imu(flight, source):
    prior, truth, fl = flight
    res = identify(fl, prior, source=source)
    assert res.source == source and res.summary()['source'] == source
    true = _truth_values(truth, res.reference_mach)
    for name in ('D', 'M', 'T'):
        # A fit that stayed at the prior would be 6 sigma off or more (T by rates).
        assert abs(res.prior[name] - true[name]) > 6 * res.sigma[name]
        assert abs(res.values[name] - true[name]) < 3 * res.sigma[name], name
        assert res.sigma[name] < SIGMA_BOUND[source] * abs(true[name]), name
    sensors = res.imu['sensors']
    assert set(sensors) == ({'rates', 'accelerations'} if source == 'imu' else {source})
    # The noise the fit estimated from the readings is the simulated one, and the
    # residual is that noise: the model carries the whole signal.
    sigma = {'rates': GYRO * math.sqrt(RATE), 'accelerations': ACCEL * math.sqrt(RATE)}
    for name, s in sensors.items():
        assert s['noise_rms'] == pytest.approx(sigma[name], rel=0.1)
        assert s['residual_over_noise'] == pytest.approx(1.0, abs=0.05)
    # The nuisances: the IMU frame's roll offset (|c| = 1) and the transverse biases.
    c = complex(*res.imu['frame_rotation'])
    assert abs(c) == pytest.approx(1.0, abs=0.05)
    if source != 'accelerations':
        assert res.imu['gyro_bias_rad_s'] == pytest.approx(GYRO_BIAS[1:], abs=3e-5)
    assert res.imu['accel_bias_m_s2'] == pytest.approx(ACCEL_BIAS[1:], abs=1e-3)
    # The fitted motion is the truth's (in the model's frame) to a fraction of it.
    xt = np.interp(res.time, fl.truth_time, fl.truth_xi)
    err = np.sqrt(np.mean(np.abs(res.fitted - xt) ** 2))
    assert err < 0.05 * np.sqrt(np.mean(np.abs(xt) ** 2))


def test_yaw_measured_is_fitted_by_default_beside_the_imu(flight):
    prior, truth, fl = flight
    series = dict(fl.series)
    rng = np.random.default_rng(7)
    xi = fl.truth_xi + 2e-4 * (rng.standard_normal(len(fl.truth_xi))
                               + 1j * rng.standard_normal(len(fl.truth_xi)))
    series['yaw_measured'] = TopicSeries(time=fl.truth_time,
                                         values=np.stack([xi.real, xi.imag], axis=1))
    both = SimulatedFlight(series=series, config=fl.config, duration_s=fl.duration_s,
                           truth_time=fl.truth_time, truth_xi=fl.truth_xi)
    res = identify(both, prior)
    assert res.source == 'yaw_measured' and res.imu is None
    assert res.noise_rms == pytest.approx(2e-4, rel=0.1)
    assert identify(both, prior, source='imu').source == 'imu'


def test_imu_refusals_name_the_problem(flight):
    prior, truth, fl = flight
    with pytest.raises(IdentifyError, match='no .*yaw_measured'):
        identify(fl, prior, source='yaw_measured')
    bare = SimulatedFlight(series={k: v for k, v in fl.series.items() if k != 'imu'},
                           config=fl.config, duration_s=fl.duration_s, truth_time=None,
                           truth_xi=None)
    with pytest.raises(IdentifyError, match='no IMU readings'):
        identify(bare, prior)
    with pytest.raises(IdentifyError, match='cycles'):
        identify(fl, prior, window=(0.0, 0.3))
    # A disturbance whose coning is far below the gyros' and accelerometers' noise.
    quiet = _imu_flight(_vehicles()[1], alpha_deg=1e-4, until=25000.0)
    with pytest.raises(IdentifyError, match='no usable oscillation.*noise'):
        identify(quiet, prior)
