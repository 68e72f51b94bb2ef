# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The simulator's IMU against the kinematics, from its own readings back to the truth.

Independent pieces: the roll angle integrated from the Imu's x rate (trapezoid on the
readings), the path's turn rate from the velocity topic (its flight-path angle
differenced), and the truth's rate d xi/dt from a spline of the truth's yaw samples,
not the ODE's state that the simulator reads.
"""

import math

from case_files import case_data, mutated
import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from yaw_predictor.flight.case import case_from_mapping
from yaw_predictor.flight.simulation import simulate, simulation_config_from_mapping
from yaw_predictor.theory import kernels as K


@pytest.fixture(scope='module')
def flown():
    data = mutated(case_data(), ('output',), {'until_altitude': 14000.0, 'points': 50})
    case = case_from_mapping(data, '.', 'imu')
    cfg = simulation_config_from_mapping({
        'rates_hz': {'yaw_measured': 500.0, 'velocity': 500.0},
        'imu': {'rate_hz': 500.0, 'roll_angle_deg': 37.0}})
    return case, simulate(case, cfg)


def _roll_angle(flight):
    """Phi from the Imu's own roll rate, by the trapezoid rule, from the case's 37 deg."""
    imu = flight.series['imu']
    t, p = imu.time, imu.values[:, 0]
    return math.radians(37.0) + np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t)
                                                                 * (p[1:] + p[:-1]))])


def _turned_back(case, flight):
    """Return the Imu's transverse readings in the non-rolling frame, and the path there."""
    imu = flight.series['imu']
    t, r = imu.time, imu.values
    rot = np.exp(1j * _roll_angle(flight))
    w_nr = (r[:, 1] + 1j * r[:, 2]) * rot
    f_nr = (r[:, 4] + 1j * r[:, 5]) * rot
    vel = flight.series['velocity']
    v = vel.values
    speed = np.linalg.norm(v, axis=1)
    gamma = np.arctan2(v[:, 2], np.hypot(v[:, 0], v[:, 1]))
    dgamma_dt = CubicSpline(vel.time, gamma).derivative()(t)
    alt = CubicSpline(flight.series['altitude'].time,
                      flight.series['altitude'].values[:, 0])(t)
    V = np.interp(t, vel.time, speed)
    g = np.interp(t, vel.time, gamma)
    omega = -(dgamma_dt / V - np.cos(g) / (K.EARTH_RADIUS + alt))
    veh, atm = case.vehicle, case.atmosphere
    rho, _, _, sound = atm.at(alt)
    mach = V / sound
    cna, cd = veh.aero['CN_alpha'](mach), veh.aero['CD'](mach)
    half = veh.reference_area / (2.0 * veh.mass)
    return t, w_nr, f_nr, V, rho * half * (cna - cd), rho * V * V * half * cna, omega


def test_rates_turned_back_give_the_truth_rate(flown):
    case, flight = flown
    t, w_nr, _, V, rho_l, _, omega = _turned_back(case, flight)
    xi_t = CubicSpline(flight.truth_time, flight.truth_xi)
    inner = (t > 0.05) & (t < t[-1] - 0.05)
    xi = xi_t(t)
    # omega_nr = -i V (xi' + rho L xi - i Omega)  =>  xi' = i omega / V - rho L xi + i Omega
    rate = 1j * w_nr / V - rho_l * xi + 1j * omega
    truth = xi_t.derivative()(t) / V
    err = np.abs(rate - truth)[inner]
    scale = np.max(np.abs(truth[inner]))
    print(f'max error {err.max() / scale:.2e} of the largest rate')
    assert err.max() < 1e-5 * scale, (err.max(), scale)
    # Each piece matters: without the turn rate or the lift's turn it is far off.
    assert np.max(np.abs(rate - 1j * omega - truth)[inner]) > 100 * err.max()
    assert np.max(np.abs(rate + rho_l * xi - truth)[inner]) > 100 * err.max()
    # The roll angle turned the wrong way does not give it either.
    wrong = w_nr * np.exp(-2j * _roll_angle(flight))
    assert np.max(np.abs(1j * wrong / V - rho_l * xi + 1j * omega - truth)[inner]) > \
        0.1 * scale


def test_specific_force_turned_back_gives_the_truth_yaw(flown):
    case, flight = flown
    t, _, f_nr, _, _, kappa, _ = _turned_back(case, flight)
    xi = CubicSpline(flight.truth_time, flight.truth_xi)(t)
    err = np.abs(-f_nr / kappa - xi)
    assert err.max() < 1e-6 * np.max(np.abs(xi)), err.max()
