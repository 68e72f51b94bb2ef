# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The map engine (compiled) against its numpy oracle (test/maps_oracle.py).

Both call the same kernels (theory/kernels.py) in the same order; only exp, sin, cos,
sqrt and complex division round differently (the C library and numba's complex
arithmetic). The oracle carries the free motion: these cases run with
theory.path_curvature off, and with it on the compiled engine's free columns must still
equal the oracle's while its full bounds carry the forced response (test_maps.py holds
those to predict()). The tolerances leave room for another C library, and are far inside
the 1e-9 the engines must meet.
"""

import sys

import maps_oracle
import numpy as np
import pytest

from yaw_predictor.apps.progress import stderr_progress
from yaw_predictor.environment.atmosphere import us76
from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import case_from_mapping
from yaw_predictor.flight.vehicle import default_vehicle_path, load_yaml
from yaw_predictor.prediction.maps import coasts
from yaw_predictor.prediction.maps import grid as maps
from yaw_predictor.prediction.maps.sweep import parse_sweep
from yaw_predictor.theory import kernels as K

# The map's columns (maps_oracle.METRIC_KEYS) by how the engines are compared: the free
# motion's peak to 1e-12, and so the bounds (FULL) when the forcing is off (on, they are
# the full motion's, which the oracle does not carry); Eq. 28's error to 1e-10 (complex
# differences twice); altitudes to 1e-6 m; the rest exactly. The modes' flag (where the
# theory is not trusted) is the free motion's in both, forcing or not.
FREE = ('peak_upper_free_rad',)
FULL = ('start_upper_rad', 'peak_upper_rad', 'final_upper_rad', 'peak_upper_trusted_rad',
        'peak_forced_rad')
ALTITUDES = ('critical_altitude_m', 'non_oscillatory_altitude_m', 'end_altitude_m',
             'beyond_theory_altitude_m')
EXACT = ('regime_start', 'regime_end', 'regime_changes', 'non_oscillatory_fraction')


def _case(trajectory, until=80000.0, points=300, vehicle=None, initial=None,
          atmosphere=None):
    case = case_from_mapping({
        'vehicle': vehicle or str(default_vehicle_path()),
        'atmosphere': atmosphere or {'model': 'us76'}, 'trajectory': trajectory,
        'initial_yaw': initial or {'alpha_deg': 2.0, 'beta_rate_deg_s': 5.0},
        'output': {'until_altitude': until, 'points': points}}, '/')
    case.path_curvature = False   # the oracle's free motion
    return case


BALLISTIC = {'model': 'ballistic', 'altitude0': 8000.0, 'speed0': 1500.0,
             'gamma0_deg': 82.0, 'roll_rate0': 18.85, 'spin': 'constant_p_over_v'}
STRAIGHT = {'model': 'straight', 'altitude0': 15000.0, 'speed': 1200.0, 'gamma_deg': 80.0,
            'roll_rate': 18.85}


def _tabled_vehicle():
    # Every coefficient a Mach table (the embedded vehicle tabulates three of five).
    v = load_yaml(default_vehicle_path())
    v['aero']['CMq_plus_CMalphadot'] = {'mach': [0.5, 2.0, 4.0], 'value': [-650.0, -500.0,
                                                                           -380.0]}
    v['aero']['CMp_alpha'] = {'mach': [1.0, 3.0], 'value': [-15.0, 25.0]}
    return v


def _sweeps(*texts):
    return [parse_sweep(t) for t in texts]


def _assert_engines_agree(case, sweeps, **kw):
    a = maps.evaluate_grid(case, sweeps, **kw).columns
    b = maps_oracle.evaluate(case, sweeps)
    if not case.model.forced:
        np.testing.assert_array_equal(a['peak_upper_rad'], a['peak_upper_free_rad'])
    for k in FREE + (FULL if not case.model.forced else ()):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, err_msg=k)   # NaN = NaN
    np.testing.assert_allclose(a['wkb_delta_max'], b['wkb_delta_max'], rtol=1e-10)
    for k in ALTITUDES:
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-6, err_msg=k)
    for k in EXACT:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        assert a[k].dtype == b[k].dtype, k
    return a


def test_every_map_column_is_compared():
    # A column added to the engine's FLOAT_KEYS or INT_KEYS needs the oracle's and a rule here.
    assert sorted(FREE + FULL + ('wkb_delta_max',) + ALTITUDES + EXACT) == sorted(
        maps_oracle.METRIC_KEYS)


def test_ballistic_swept_path():
    # One coast per case (RK4 nodes, Hermite sampling), Mach tables along each coast.
    a = _assert_engines_agree(_case(BALLISTIC), _sweeps('gamma_deg=55:88:6',
                                                        'speed0=800:1700:5'))
    assert np.isfinite(a['critical_altitude_m']).any()
    # Apogee and until_altitude ends both occur on this grid.
    assert len(np.unique(np.round(a['end_altitude_m']))) > 10


def test_ballistic_shared_path_with_swept_aero_coefficients():
    # One shared coast; swept coefficients replace the embedded CM_alpha table.
    a = _assert_engines_agree(_case(BALLISTIC), _sweeps('roll_rate=5:40:4',
                                                        'CM_alpha=-30:4:6'))
    assert a['non_oscillatory'].any() and not a['non_oscillatory'].all()
    _assert_engines_agree(_case(dict(BALLISTIC, spin='constant_p')),
                          _sweeps('CMq_plus_CMalphadot=-800:50:7'))


def test_straight_path_and_magnus():
    _assert_engines_agree(_case(STRAIGHT, until=60000.0), _sweeps('gamma_deg=40:90:4',
                                                                  'speed0=600:1600:3'))
    a = _assert_engines_agree(_case(STRAIGHT, until=60000.0),
                              _sweeps('CM_alpha=-25:5:5', 'CMp_alpha=-40:40:3'))
    # Both oscillatory cases, whose regime changes on the path, and unstable ones.
    assert a['non_oscillatory'].any() and (a['regime_changes'] > 0).any()


def test_every_coefficient_tabulated_and_exponential_atmosphere():
    veh = _tabled_vehicle()
    _assert_engines_agree(_case(BALLISTIC, vehicle=veh), _sweeps('speed0=900:1600:4',
                                                                 'altitude0=3000:12000:3'))
    _assert_engines_agree(_case(BALLISTIC, vehicle=veh,
                                atmosphere={'model': 'exponential'}),
                          _sweeps('roll_rate=5:40:3', 'CMp_alpha=-20:20:3'))


def test_pure_rate_disturbance_and_chunking():
    # xi0 = 0: amplifications relative to the bound at S = 0; small chunks, 1 thread.
    case = _case(STRAIGHT, until=60000.0, initial={'beta_rate_deg_s': 5.0})
    a = _assert_engines_agree(case, _sweeps('roll_rate=0:40:5', 'CM_alpha=-20:-5:3'),
                              chunk_points=700, workers=1)
    np.testing.assert_allclose(a['peak_amplification'],
                               a['peak_upper_rad'] / a['start_upper_rad'])


def test_coast_nodes_identical():
    case = _case(BALLISTIC, until=120000.0)
    table = coasts.atmosphere_table(case.atmosphere)
    h0 = np.array([8000.0, 3000.0, 8000.0, 8000.0, 500.0])
    v0 = np.array([1500.0, 900.0, 300.0, 2500.0, 60.0])
    g0 = np.radians([82.0, 60.0, 45.0, 89.9, 90.0])
    a = coasts.integrate_coasts(case.vehicle, table, h0, v0, g0, 120000.0)
    b = maps_oracle.integrate_coasts(case.vehicle, table, h0, v0, g0, 120000.0)
    assert list(a.end_reason) == list(b.end_reason)
    assert set(a.end_reason) == {'apogee', 'until_altitude', 'min_speed'}
    for k in ('length', 'y', 'dy', 's_end'):
        np.testing.assert_allclose(getattr(a, k), getattr(b, k), rtol=1e-13, atol=0)


def test_one_engine_refuses_what_it_cannot_evaluate():
    with pytest.raises(TypeError):
        maps.evaluate_grid(_case(STRAIGHT), _sweeps('roll_rate=5:40:2'), engine='numpy')
    with pytest.raises(InputError, match='swept twice'):
        maps.evaluate_grid(_case(STRAIGHT), _sweeps('roll_rate=5:40:2', 'roll_rate=1:2:2'))


def test_forced_response_on_coasts_keeps_the_free_columns():
    # With the forcing on, the free columns still equal the oracle's; the full bounds
    # carry the forced response (never below the free ones at the peak on these coasts).
    case = _case(BALLISTIC, until=120000.0)
    case.path_curvature = True
    for sweeps in (_sweeps('gamma_deg=60:88:4', 'speed0=900:1600:3'),
                   _sweeps('roll_rate=5:40:3', 'CM_alpha=-30:-5:3')):
        a = _assert_engines_agree(case, sweeps)
        assert np.all(a['peak_forced_rad'] > 0)
        assert np.all(a['peak_upper_rad'] >= a['peak_upper_free_rad'])
        # Over apogee the modes fail near the top: flagged from an altitude on each coast.
        assert np.isfinite(a['beyond_theory_altitude_m']).any()
        ok = np.isfinite(a['peak_yaw_rad'])
        assert np.all(a['peak_yaw_rad'][ok] <= a['peak_yaw_all_rad'][ok])


def test_progress_note_is_one_prefixed_line(capsys):
    progress = stderr_progress(stream=sys.stderr)
    progress.note('compiling map kernels (first run only)...')
    assert capsys.readouterr().err == ('yaw-predictor map: compiling map kernels '
                                       '(first run only)...\n')


def test_us76_table_kernel_lookup_matches_numpy():
    # The kernel's table lookup against kernels.atmosphere_at, at and between nodes.
    from yaw_predictor.prediction.maps import compiled as maps_numba
    table = coasts.atmosphere_table(us76())
    h = np.concatenate([np.arange(0.0, 150000.0, 1234.5), [0.0, 10.0, 149990.0]])
    for g, r in zip(maps_numba.lookup(table, h), K.atmosphere_at(h, table)):
        np.testing.assert_allclose(g, r, rtol=1e-15)


def test_decaying_spin_engines_agree():
    # kernels.roll_rate with the time along the path: shared and per-case coasts.
    case = _case(dict(BALLISTIC, spin='decaying', roll_decay_time_s=5.0))
    _assert_engines_agree(case, _sweeps('roll_rate=5:40:3', 'CM_alpha=-30:-5:3'))
    case.gravity_damping = True
    _assert_engines_agree(case, _sweeps('gamma_deg=60:85:3', 'speed0=1000:1600:3'))


def test_non_rolling_static_margin_of_both_signs():
    # G = 0 with M < 0, = 0 and > 0 (kernels.oscillatory), both atmospheres.
    for atm in (None, {'model': 'exponential'}):
        a = _assert_engines_agree(_case(dict(STRAIGHT, roll_rate=0.0), until=60000.0,
                                        atmosphere=atm), _sweeps('CM_alpha=-20:20:5'))
        assert list(a['regime_overall'][2:]) == ['non-oscillatory'] * 3


def test_gravity_damping_engines_agree():
    # theory.gravity_damping on swept and shared coasts (the term off on straight paths).
    case = _case(BALLISTIC)
    case.gravity_damping = True
    a = _assert_engines_agree(case, _sweeps('gamma_deg=60:88:4', 'speed0=900:1600:3'))
    b = _assert_engines_agree(case, _sweeps('roll_rate=5:40:3', 'CM_alpha=-30:-5:3'))
    case.gravity_damping = False
    plain = maps.evaluate_grid(case, _sweeps('roll_rate=5:40:3', 'CM_alpha=-30:-5:3'))
    assert not np.allclose(b['final_upper_rad'], plain.columns['final_upper_rad'])
    assert a['non_oscillatory'].any()
    straight = _case(STRAIGHT, until=60000.0)
    straight.gravity_damping = True
    s = _assert_engines_agree(straight, _sweeps('CM_alpha=-25:5:3'))
    straight.gravity_damping = False
    s0 = maps.evaluate_grid(straight, _sweeps('CM_alpha=-25:5:3')).columns
    np.testing.assert_array_equal(s['final_upper_rad'], s0['final_upper_rad'])
