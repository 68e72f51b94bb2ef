# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The reference simulator's truth: the forced linear equation, not the model's free Eq. 3.

The truth is integrated numerically (solve_ivp, DOP853) with the forcing evaluated from
the path itself (curvature.forcing_function); the WKB forced motion of predict() is the
model under test, so agreement between the two where the modes are trusted checks the
theory against an independent solution, and their parting near apogee is what the
truth must show.
"""

import math

import numpy as np
import pytest

from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.flight.simulation import (simulate, simulation_config_from_mapping,
                                             SimulationConfig, true_yaw)
from yaw_predictor.prediction.batch import predict


@pytest.fixture(scope='module')
def case():
    return load_case(default_case_path())


def test_forced_truth_is_the_default_and_carries_the_forcing(case):
    assert simulation_config_from_mapping(None).truth == 'forced'
    s = np.linspace(0.0, case.path.s_end, 3000)
    forced, free = true_yaw(case, s, 'forced'), true_yaw(case, s, 'free')
    h = case.path.state(s).altitude
    # Low down the forcing is a small share; near apogee it is most of the yaw.
    low = h < 30000.0
    assert np.max(np.abs(forced - free)[low]) < 0.02 * np.max(np.abs(free[low]))
    assert np.abs(forced[-1]) > 5.0 * np.abs(free[-1])


def test_forced_truth_is_predicts_forced_motion_where_the_modes_hold(case):
    """predict()'s WKB motion (free + forced) against the numerical truth, to 40 km."""
    cols, _ = predict(case)
    s = cols['s_m']
    truth = true_yaw(case, s, 'forced')
    wkb = cols['beta_rad'] + 1j * cols['alpha_rad']
    held = (cols['altitude_m'] < 40000.0) & (cols['forced_flag'] == 0)
    assert held.sum() > 300
    err = np.abs(wkb - truth)[held] / cols['yaw_upper_rad'][held]
    assert err.max() < 0.02, err.max()   # physics.md: ~1 % to 40 km


def test_simulated_yaw_measured_is_the_forced_truth(case):
    fl = simulate(case, SimulationConfig(rates_hz={'yaw_measured': 10.0}))
    ym = fl.series['yaw_measured']
    assert set(fl.series) == {'yaw_measured'}
    st = case.path.state(np.linspace(0.0, case.path.s_end, 4000))
    s = np.interp(ym.time, st.time, st.s)
    ref = true_yaw(case, s, 'forced')
    assert np.allclose(ym.values[:, 0] + 1j * ym.values[:, 1], ref, rtol=0,
                       atol=1e-6 * np.max(np.abs(ref)))


@pytest.mark.parametrize('truth', ['exact', 3])
def test_unknown_truth_is_refused_by_name(truth):
    with pytest.raises(InputError, match='simulation.truth'):
        simulation_config_from_mapping({'truth': truth})


def test_the_6dof_truth_is_not_flown_by_this_simulator(case):
    cfg = simulation_config_from_mapping({'truth': 'rocketpy'})
    with pytest.raises(InputError, match='--truth rocketpy'):
        simulate(case, cfg)


def test_truth_free_keeps_eq3_alone(case):
    cfg = simulation_config_from_mapping({'truth': 'free', 'rates_hz': {
        'altitude': 0.0, 'velocity': 0.0, 'roll_rate': 0.0, 'yaw_measured': 5.0}})
    fl = simulate(case, cfg)
    assert fl.config.truth == 'free'
    assert math.isfinite(float(np.abs(fl.truth_xi).max()))
