# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The mode amplitudes fitted to the simulator's IMU, with no yaw_measured.

Checked against the simulator's truth (the forced Eq. 3 integrated numerically): the
amplitudes the node and replay fit to the Imu alone give the true motion's bounds,
from rates, accelerations or both, noiseless and with tactical-grade MEMS noise; and
the gates refuse what a real IMU can send wrong.
"""

import math

from case_files import case_data, mutated
import numpy as np
import pytest

from yaw_predictor.analysis.replay.offline import predict_flight
from yaw_predictor.flight.case import case_from_mapping
from yaw_predictor.flight.simulation import simulate, simulation_config_from_mapping
from yaw_predictor.prediction.streaming import StreamingPredictor

TACTICAL = {'gyro_noise_density': 1e-4, 'accel_noise_density': 1e-3,
            'gyro_bias': [0.0, 5e-4, -3e-4], 'accel_bias': [0.0, 0.02, -0.01]}


def _flight(noise):
    data = mutated(case_data(), ('output',), {'until_altitude': 30000.0, 'points': 50})
    case = case_from_mapping(data, '.', 'imu')
    imu = {'rate_hz': 200.0, 'roll_angle_deg': 30.0, **(TACTICAL if noise else {})}
    cfg = simulation_config_from_mapping({'rates_hz': {'yaw_measured': 0.0}, 'imu': imu})
    return case, simulate(case, cfg)


@pytest.fixture(scope='module')
def quiet():
    return _flight(False)


@pytest.fixture(scope='module')
def noisy():
    return _flight(True)


def _peaks(t, mag, after):
    i = np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])) + 1
    return i[t[i] > after]


def _stream(case, flight, source):
    sp = StreamingPredictor(case.vehicle, case.atmosphere, gravity_damping=True,
                            path_curvature=True)
    sp.enable_imu(source)
    imu, vel, alt = (flight.series[k] for k in ('imu', 'velocity', 'altitude'))
    v = np.stack([np.interp(imu.time, vel.time, vel.values[:, j]) for j in range(3)], 1)
    h = np.interp(imu.time, alt.time, alt.values[:, 0])
    t_out, upper = [], []
    for i, t in enumerate(imu.time.tolist()):
        r = imu.values[i].tolist()
        est = sp.update(t, h[i], *v[i], r[0])
        sp.measure_imu(t, r[:3], r[3:])
        if est is not None:
            t_out.append(t)
            upper.append(est.upper)
    return sp, np.array(t_out), np.array(upper)


@pytest.mark.parametrize('source', ['rates', 'accelerations', 'both'])
def test_streaming_fit_gives_the_true_bounds(quiet, source):
    case, flight = quiet
    sp, t, upper = _stream(case, flight, source)
    assert sp.fit_source == 'imu'
    # The simulator's frame is rolled 30 deg from the model's: the fit finds it.
    assert abs(np.angle(sp.imu.held.c) - math.radians(-30.0)) < 0.02
    mag = np.abs(flight.truth_xi)
    pk = _peaks(flight.truth_time, mag, 2.5)
    ratio = np.interp(flight.truth_time[pk], t, upper) / mag[pk]
    assert abs(np.median(ratio) - 1.0) < 0.005, np.median(ratio)
    assert np.percentile(ratio, 95) < 1.01 and np.percentile(ratio, 5) > 0.99


def test_streaming_fit_with_tactical_noise(noisy):
    case, flight = noisy
    sp, t, upper = _stream(case, flight, 'both')
    mag = np.abs(flight.truth_xi)
    pk = _peaks(flight.truth_time, mag, 2.5)
    ratio = np.interp(flight.truth_time[pk], t, upper) / mag[pk]
    assert abs(np.median(ratio) - 1.0) < 0.02, np.median(ratio)
    # The gyro bias is found in body axes (y + i z) as the simulator put it.
    assert abs(sp.imu.held.gyro_bias - complex(5e-4, -3e-4)) < 2e-4
    cov, e_n, e_p = sp.fit_covariance()
    assert cov.shape == (2, 2) and np.all(np.isfinite(cov)) and cov[0, 0].real > 0


@pytest.mark.parametrize('source', ['rates', 'accelerations', 'both'])
def test_replay_fit_covers_the_truth_at_the_confidence(noisy, source):
    case, flight = noisy
    pred = predict_flight(flight.series, case.vehicle, case.atmosphere, imu_source=source)
    assert pred.fit['method'] == f'least_squares_imu_{source}'
    tt, mag = flight.truth_time, np.abs(flight.truth_xi)
    m = tt > pred.fit['window_end_s']
    lo = np.interp(tt, pred.time, pred.lower_conf)
    up = np.interp(tt, pred.time, pred.upper_conf)
    assert np.mean(((mag >= lo) & (mag <= up))[m]) >= 0.95
    pk = _peaks(tt, mag, pred.fit['window_end_s'])
    assert 1.0 <= np.median(up[pk] / mag[pk]) <= 1.05


def test_roll_only_imu_leaves_the_initial_disturbance(quiet):
    case, flight = quiet
    sp = StreamingPredictor(case.vehicle, case.atmosphere)
    sp.enable_imu('both')
    imu, vel, alt = (flight.series[k] for k in ('imu', 'velocity', 'altitude'))
    nan = float('nan')
    for i, t in enumerate(imu.time[:400].tolist()):
        sp.update(t, float(np.interp(t, alt.time, alt.values[:, 0])),
                  *(float(np.interp(t, vel.time, vel.values[:, j])) for j in range(3)),
                  float(imu.values[i, 0]))
        why = sp.measure_imu(t, (imu.values[i, 0], 0.0, 0.0), (nan, nan, nan))
    assert sp.fit_source == 'initial'
    assert 'roll rate only' in why
