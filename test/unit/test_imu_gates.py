# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The IMU fit's gates: what a real IMU can send wrong is refused, and said."""

import math

import pytest

from yaw_predictor.prediction.imu import ImuFit, ImuNoise, STUCK_COUNT


def test_gates():
    fit = ImuFit('both', ImuNoise(gyro_range=10.0, accel_range=50.0))
    assert fit.gate(0.0, (1.0, 0.1, 0.2), (0.0, 1.0, 2.0)) == (1.0, True, True)
    fit.advance_roll(0.0, 1.0)
    assert 'out-of-order' in fit.gate(0.0, (1.0, 0.1, 0.2), (0.0, 1.0, 2.0))
    assert 'non-finite' in fit.gate(1.0, (math.nan, 0.1, 0.2), (0.0, 1.0, 2.0))
    assert fit.gate(1.0, (1.0, math.inf, 0.2), (0.0, 1.0, 2.0)) == (1.0, False, True)
    assert fit.gate(1.0, (1.0, 0.1, 0.2), (0.0, 60.0, 2.0)) == (1.0, True, False)
    assert 'saturated' in fit.gate(1.0, (1.0, 11.0, 0.2), (0.0, 60.0, 2.0))
    assert 'roll gyro saturated' in fit.gate(1.0, (10.0, 0.1, 0.2), (0.0, 1.0, 2.0))
    for k in range(STUCK_COUNT + 1):
        got = fit.gate(2.0 + 0.01 * k, (1.0, 0.3, 0.4), (0.0, 1.0 + k, 2.0))
        fit.advance_roll(2.0 + 0.01 * k, 1.0)
    assert got == (1.0, False, True) and 'stuck' in fit.status
    # A gap longer than max_gap breaks the roll angle: the window restarts.
    fit.advance_roll(5.0, 1.0)
    assert 'gap' in fit.status and fit.phi == 0.0
    with pytest.raises(ValueError, match='gyro_density'):
        ImuNoise(gyro_density=0.0).check()
    with pytest.raises(ValueError, match='source'):
        ImuFit('gps')
