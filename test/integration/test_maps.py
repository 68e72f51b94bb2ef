# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Stability maps: the vectorised grid against independent per-case evaluations.

References: predict() per grid point (a scalar case through sample_path, the
trajectory classes and wkb.evaluate; the forced response by its own compiled stages),
trajectory.BallisticCoast (DOP853) for the RK4 coasts, and the numerical solution of
Eq. 3 for the spot checks. The numpy oracle of the engine (test/maps_oracle.py) against
wkb.evaluate and the quadrature.
"""

import csv
from dataclasses import replace
import json
import os
from pathlib import Path
import subprocess
from types import SimpleNamespace

import maps_oracle
import numpy as np
import pytest

from yaw_predictor.environment.atmosphere import ExponentialAtmosphere, us76
from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import case_from_mapping
from yaw_predictor.flight.trajectory import BallisticCoast, StraightPath
from yaw_predictor.flight.vehicle import default_vehicle_path
from yaw_predictor.plotting import maps as map_plots
from yaw_predictor.prediction.batch import predict
from yaw_predictor.prediction.maps import coasts, compiled
from yaw_predictor.prediction.maps import grid as maps
from yaw_predictor.prediction.maps.sweep import build_grid, case_arrays, case_at, parse_sweep
from yaw_predictor.theory import wkb
from yaw_predictor.theory.coefficients import PathCoefficients

ROOT = Path(__file__).resolve().parents[2]
EXE = ROOT / '.venv' / 'bin' / 'yaw-predictor'


EXPONENTIAL = {'model': 'exponential'}


def _straight(atmosphere=None, **traj):
    t = {'model': 'straight', 'altitude0': 15000.0, 'speed': 1200.0, 'gamma_deg': 80.0,
         'roll_rate': 18.85}
    t.update(traj)
    return case_from_mapping({
        'vehicle': str(default_vehicle_path()), 'atmosphere': atmosphere or {'model': 'us76'},
        'trajectory': t, 'initial_yaw': {'alpha_deg': 2.0, 'beta_rate_deg_s': 5.0},
        'output': {'until_altitude': 60000.0, 'points': 400}}, '/')


def _ballistic(spin='constant_p_over_v', until=80000.0, atmosphere=None, **traj):
    t = {'model': 'ballistic', 'altitude0': 8000.0, 'speed0': 1500.0, 'gamma0_deg': 82.0,
         'roll_rate0': 18.85, 'spin': spin}
    t.update(traj)
    # The paper's Eq. 3 unless a test sets gravity_damping: with it the forced response
    # to the path's curvature comes in (theory.path_curvature, on by default).
    return case_from_mapping({
        'vehicle': str(default_vehicle_path()), 'atmosphere': atmosphere or {'model': 'us76'},
        'trajectory': t, 'initial_yaw': {'alpha_deg': 2.0, 'beta_rate_deg_s': 5.0},
        'output': {'until_altitude': until, 'points': 400},
        'theory': {'gravity_damping': False}}, '/')


def _sweeps(*texts):
    return [parse_sweep(t) for t in texts]


# --- parsing and validation ---------------------------------------------------------

def test_parse_sweep_values():
    sw = parse_sweep('CM_alpha=-30:-10:5')
    assert sw.name == 'CM_alpha'
    np.testing.assert_allclose(sw.values, [-30, -25, -20, -15, -10])
    assert list(parse_sweep('roll_rate=7:7:1').values) == [7.0]


@pytest.mark.parametrize('text, words', [
    ('spin_rate=0:1:3', ['unknown parameter', 'spin_rate', 'roll_rate', 'CMp_alpha']),
    ('roll_rate=0:1:0', ['empty range', 'N = 0']),
    ('roll_rate=0:1:-2', ['empty range']),
    ('roll_rate=5:5:3', ['empty range', 'START = STOP']),
    ('roll_rate=nan:1:3', ['finite']),
    ('roll_rate=0:inf:3', ['finite']),
    ('roll_rate=0:1', ['START:STOP:N']),
    ('roll_rate=a:1:3', ['numbers']),
    ('roll_rate=0:1:2.5', ['integer']),
    ('roll_rate', ['NAME=START:STOP:N']),
])
def test_parse_sweep_errors(text, words):
    with pytest.raises(InputError) as e:
        parse_sweep(text)
    for w in words:
        assert w in str(e.value)


@pytest.mark.parametrize('sweeps, word', [
    (['gamma_deg=0:60:3'], 'gamma'),
    (['gamma_deg=60:95:3'], 'gamma'),
    (['speed0=-10:100:3'], 'positive'),
    (['altitude0=0:70000:3'], 'until_altitude'),
    (['roll_rate=0:1:2', 'roll_rate=0:2:2'], 'twice'),
    (['roll_rate=0:1:2', 'CM_alpha=0:2:2', 'CMp_alpha=0:1:2'], 'one or two'),
])
def test_grid_rejects_bad_sweeps(sweeps, word):
    with pytest.raises(InputError, match=word):
        build_grid(_straight(), _sweeps(*sweeps))


# --- the grid against per-case predictions --------------------------------------------

def _compare_with_predict(case, sweeps, rtol_final=1e-9, rtol_delta=1e-8, atol_alt=1e-6):
    r = maps.evaluate_grid(case, sweeps)
    assert r.grid.size == int(np.prod([len(s.values) for s in sweeps]))
    # The model recorded as it applies: on a straight path neither gravity's share nor
    # the forcing is carried, whatever the case's options.
    assert r.model == case.model.record(applies=not isinstance(case.path, StraightPath))
    assert r.model['path_curvature'] == (case.model.forced
                                         and not isinstance(case.path, StraightPath))
    for f in range(r.grid.size):
        ci = case_at(case, r.grid, f)
        cols, s = predict(ci)
        _check_case(r.columns, f, ci, cols, s, rtol_final, rtol_delta, atol_alt)
    return r


def _check_case(c, f, ci, cols, s, rtol_final, rtol_delta, atol_alt):
    """
    Check grid point f of columns c against predict()'s rows and summary.

    The maps' bounds are the full motion's, as predict()'s yaw_upper_rad (the forced
    response included where the model carries it), and their free columns predict's
    free bounds.
    """
    ref = abs(ci.xi0)
    up = cols['yaw_upper_rad']
    assert c['peak_amplification'][f] == pytest.approx(up.max() / ref, rel=rtol_final)
    assert c['final_amplification'][f] == pytest.approx(up[-1] / ref, rel=rtol_final)
    assert c['peak_upper_free_rad'][f] == pytest.approx(s['peak_upper_free_rad'],
                                                        rel=rtol_final)
    flag = cols['forced_flag'].astype(bool)
    forced = s['path_curvature']   # the forcing applied (a coast with the full model)
    assert c['peak_forced_rad'][f] > 0 if forced else c['peak_forced_rad'][f] == 0
    if forced and flag.any():
        # Where the linear theory stops: within a sample of predict's first flagged one.
        step = np.max(np.abs(np.diff(cols['altitude_m'])))
        assert c['beyond_theory_altitude_m'][f] == pytest.approx(
            s['forced_flag_from_altitude_m'], abs=1.01 * step)
    if forced and (~flag).any():
        assert c['peak_yaw_rad'][f] == pytest.approx(up[~flag].max(), rel=rtol_final)
    assert c['wkb_delta_max'][f] == pytest.approx(s['wkb_delta_max'], rel=rtol_delta)
    if s['critical_altitude_m'] is None:
        assert np.isnan(c['critical_altitude_m'][f])
    else:
        assert c['critical_altitude_m'][f] == pytest.approx(s['critical_altitude_m'],
                                                            abs=atol_alt)
    assert maps.REGIMES[c['regime_start'][f]] == cols['regime'][0]
    assert maps.REGIMES[c['regime_end'][f]] == cols['regime'][-1]
    assert c['non_oscillatory_fraction'][f] == pytest.approx(
        s['non_oscillatory_rows'] / ci.points)
    assert c['trusted'][f] == (s['wkb_delta_max'] <= maps.TRUST_LIMIT)
    assert maps.TRUST_LIMIT == 0.1   # kernels.TRUST_LIMIT, as replay's


def test_straight_path_sweeps_match_predict():
    # Analytic paths: the grid and predict() must agree to rounding.
    _compare_with_predict(_straight(), _sweeps('gamma_deg=40:90:5', 'speed0=600:1600:4'))
    r = _compare_with_predict(_straight(), _sweeps('CM_alpha=-25:5:5', 'CMp_alpha=-20:20:4'))
    # The sweep reaches statically unstable vehicles: some must be non-oscillatory.
    assert r.columns['non_oscillatory'].any() and not r.columns['non_oscillatory'].all()


def test_shared_coast_sweeps_match_predict():
    # Roll rate and aero coefficients share one coast (sampled once).
    _compare_with_predict(_ballistic(), _sweeps('roll_rate=5:40:5',
                                                'CMq_plus_CMalphadot=-800:0:4'))
    _compare_with_predict(_ballistic('constant_p'), _sweeps('roll_rate=-10:40:4'))


def test_per_case_coasts_match_predict():
    # Vectorised RK4 coasts against BallisticCoast's DOP853 inside predict(). Measured
    # here: amplifications within 2e-5, wkb_delta_max (a second derivative of the
    # coefficients) within 3 %, critical altitude within 1 mm.
    _compare_with_predict(_ballistic(), _sweeps('gamma_deg=50:85:5', 'speed0=800:1600:4'),
                          rtol_final=1e-4, rtol_delta=0.05, atol_alt=0.05)


def test_gravity_damping_maps_match_predict():
    # theory.gravity_damping: the map carries pg = -g sin(gamma)/V^2 as predict()
    # does (normal form, envelope, fit, the cubic's critical density), shared and
    # per-case coasts; and it changes the map. The forcing off here (its own test).
    case = _ballistic()
    case.gravity_damping = True
    case.path_curvature = False
    r = _compare_with_predict(case, _sweeps('roll_rate=5:40:3', 'CM_alpha=-30:-10:3'))
    # (At 85 deg and 1000 m/s the coast's apogee comes at 47 km, where |pg| outgrows G:
    # u^2 < 0, delta_max ~1e4 and the end of the bound depends on the last samples' pg
    # at the 2e-3 level between the RK4 and DOP853 paths; kept out of this grid.)
    _compare_with_predict(case, _sweeps('gamma_deg=60:80:3', 'speed0=1200:1600:2'),
                          rtol_final=1e-4, rtol_delta=0.05, atol_alt=0.05)
    case.gravity_damping = False
    plain = maps.evaluate_grid(case, _sweeps('roll_rate=5:40:3', 'CM_alpha=-30:-10:3'))
    assert np.all(r.columns['final_amplification'] > plain.columns['final_amplification'])
    assert np.all(r.columns['critical_altitude_m'] < plain.columns['critical_altitude_m'])


def test_forced_maps_match_predict():
    # The full model (gravity's damping and the forced response to the path's
    # curvature) over apogee: the map's full, free and trusted peaks and where the theory
    # stops, against predict() case by case. Both take Omega' of the coast in closed
    # form (kernels.coast_turn_rate_ds), so on the shared coast they agree to rounding;
    # per-case coasts to the RK4 against DOP853 paths' tolerance.
    case = _ballistic(until=120000.0)
    case.gravity_damping = True
    assert case.model.forced
    r = _compare_with_predict(case, _sweeps('roll_rate=10:30:3', 'CM_alpha=-30:-10:2'),
                              rtol_final=1e-9, rtol_delta=1e-8)
    assert np.all(r.columns['peak_forced_rad'] > 0)
    assert r.columns['beyond_theory'].any()
    _compare_with_predict(case, _sweeps('gamma_deg=70:84:3', 'speed0=1300:1600:2'),
                          rtol_final=1e-4, rtol_delta=0.05, atol_alt=0.05)


# --- one-point maps against predict: every model of the case schema ---------------------

@pytest.mark.parametrize('cma', [1e-4, 1e-2])
def test_non_rolling_without_restoring_moment_is_non_oscillatory(cma):
    # Issue 13: G = 0 and M >= 0 is non-oscillatory (kernels.oscillatory), whatever the
    # sign of u^2; predict said 100 %, the map 21 % and 57 %.
    r = _compare_with_predict(_straight(roll_rate=0.0), _sweeps(f'CM_alpha={cma}:{cma}:1'))
    assert r.columns['non_oscillatory_fraction'][0] == 1.0
    assert r.columns['regime_overall'][0] == 'non-oscillatory'


def test_non_rolling_with_restoring_moment_oscillates():
    # The same path with M < 0 (and M = 0 exactly, no restoring moment) beside it.
    r = _compare_with_predict(_straight(roll_rate=0.0), _sweeps('CM_alpha=-20:0:3'))
    frac = r.columns['non_oscillatory_fraction']
    assert frac[0] == 0.0 and frac[-1] == 1.0


def test_decaying_spin_one_point_map_equals_predict():
    # Issue 13: the maps took a decaying roll rate as constant and dropped
    # roll_decay_time_s. A shared coast (the case's own path, as predict samples it).
    case = _ballistic('decaying', until=60000.0, roll_decay_time_s=5.0)
    r = _compare_with_predict(case, _sweeps('roll_rate=18.85:18.85:1'))
    held = maps.evaluate_grid(_ballistic('constant_p', until=60000.0),
                              _sweeps('roll_rate=18.85:18.85:1'))
    # The decay matters on this coast: the bounds are not those of a held roll rate.
    assert abs(r.columns['final_amplification'][0]
               / held.columns['final_amplification'][0] - 1.0) > 1e-3


def test_decaying_spin_per_case_coasts_match_predict():
    # The time along each RK4 coast drives the decay (tolerances of the per-case coasts).
    case = _ballistic('decaying', roll_decay_time_s=8.0)
    _compare_with_predict(case, _sweeps('gamma_deg=60:85:3', 'speed0=1200:1600:2'),
                          rtol_final=1e-4, rtol_delta=0.05, atol_alt=0.05)


@pytest.mark.parametrize('gravity', [False, True])
@pytest.mark.parametrize('atmosphere', [None, EXPONENTIAL])
def test_one_point_maps_equal_predict_gravity_and_atmospheres(gravity, atmosphere):
    # To rounding: the forcing off (its discretisation: test_forced_maps_match_predict).
    for case in (_ballistic(atmosphere=atmosphere), _straight(atmosphere=atmosphere)):
        case.gravity_damping = gravity
        case.path_curvature = False
        _compare_with_predict(case, _sweeps('roll_rate=18.85:18.85:1'))


def test_atmosphere_without_kernel_table_is_refused():
    class Plain:
        name = 'plain-callable'
    case = _straight()
    case.atmosphere = Plain()
    with pytest.raises(InputError, match='plain-callable'):
        maps.evaluate_grid(case, _sweeps('roll_rate=5:10:2'))


def test_grid_metrics_equal_wkb_evaluate():
    # grid_metrics re-evaluates the WKB solution with real arithmetic; compare it with
    # wkb.evaluate (the batch engine, one path at a time) on the same coefficients (a
    # Magnus-driven, partly unstable set).
    case = _straight()
    grid = build_grid(case, _sweeps('CM_alpha=-25:5:4', 'CMp_alpha=-40:40:3'))
    arr = case_arrays(case, grid)
    n = case.points
    s = (45000.0 / np.sin(case.path.gamma0)) * np.linspace(0.0, 1.0, n)[None]
    table = coasts.atmosphere_table(case.atmosphere)
    c = maps_oracle._coefficients(case.vehicle, table, s, s[:, 1:2] - s[:, :1],
                                  15000.0 + s * np.sin(case.path.gamma0), 1200.0,
                                  case.path.gamma0, 18.85, aero=arr.aero)
    m = grid.size
    b = {k: np.broadcast_to(getattr(c, k), (m, n)) for k in
         ('s', 'altitude', 'density', 'k', 'D', 'M', 'T', 'G', 'dD_ds', 'dG_ds')}
    zeros = np.zeros((m, n))
    pc = PathCoefficients(time=zeros, speed=zeros + 1200.0, gamma=zeros, roll_rate=zeros,
                          mach=zeros, **b)
    dxi = np.full(m, case.dxi0_ds)
    per_case = (*b, 'time', 'speed', 'gamma', 'roll_rate', 'mach')
    rows = [wkb.evaluate(replace(pc, **{k: getattr(pc, k)[i] for k in per_case}),
                         case.xi0, dxi[i], motion=False) for i in range(m)]
    ref = SimpleNamespace(**{k: np.stack([getattr(r, k) for r in rows])
                             for k in ('upper', 'delta_max', 'regime', 'oscillatory')})
    got = maps_oracle.grid_metrics(c, case.xi0, dxi)
    np.testing.assert_allclose(got['peak_upper_rad'], ref.upper.max(axis=-1), rtol=1e-11)
    np.testing.assert_allclose(got['final_upper_rad'], ref.upper[:, -1], rtol=1e-11)
    np.testing.assert_allclose(got['wkb_delta_max'], ref.delta_max[:, -1], rtol=1e-9)
    np.testing.assert_array_equal(got['regime_start'], ref.regime[:, 0])
    np.testing.assert_array_equal(got['regime_end'], ref.regime[:, -1])
    np.testing.assert_allclose(got['non_oscillatory_fraction'],
                               np.mean(~ref.oscillatory, axis=-1))
    assert 0 < np.mean(got['non_oscillatory_fraction'] > 0) < 1


def test_coast_integrator_against_ballistic_coast():
    # The RK4 coasts sampled at their own points against BallisticCoast (DOP853,
    # rtol 1e-10). Measured: s_end within 2e-6, altitude within 0.11 m, speed within
    # 1.6e-5, gamma within 4e-5 rad. (Near-vertical shots turn over at apogee within
    # less than a step and are less accurate there: 8 m and 2 % at 88 deg, 1600 m/s.)
    case = _ballistic(until=120000.0)
    h0 = np.array([8000.0, 3000.0, 8000.0, 8000.0])
    v0 = np.array([1500.0, 900.0, 300.0, 2500.0])
    g0 = np.radians([82.0, 60.0, 45.0, 89.9])
    table = coasts.atmosphere_table(case.atmosphere)
    nodes = coasts.integrate_coasts(case.vehicle, table, h0, v0, g0, 120000.0)
    s, t, h, v, gam = maps_oracle.sample_nodes(nodes, np.arange(len(h0)), 1000,
                                               with_time=True)
    for i in range(len(h0)):
        bc = BallisticCoast(case.vehicle, case.atmosphere, h0[i], v0[i], g0[i], 0.0,
                            until_altitude=120000.0)
        assert nodes.end_reason[i] == bc.end_reason
        assert nodes.s_end[i] == pytest.approx(bc.s_end, rel=1e-5)
        st = bc.state(s[i])
        # The time along the coast (for the decaying spin model), as the speed.
        np.testing.assert_allclose(t[i], st.time, rtol=5e-5, atol=1e-6)
        np.testing.assert_allclose(h[i], st.altitude, atol=0.5)
        np.testing.assert_allclose(v[i], st.speed, rtol=5e-5)
        np.testing.assert_allclose(gam[i], st.gamma, atol=1e-4)
    assert list(nodes.end_reason) == ['apogee', 'apogee', 'apogee', 'until_altitude']


@pytest.mark.parametrize('atm', [us76(), ExponentialAtmosphere(1.225, 6700.0, 300.0)])
def test_map_kernels_read_the_atmosphere(atm):
    # The compiled engine's lookup in the maps' table against the atmosphere's own
    # methods, held below and above the table's nodes as they are.
    h = np.concatenate([np.random.default_rng(1).uniform(-100.0, 150000.0, 5000),
                        [-2.0e5, 0.0, 7.0e6]])
    rho, slope, curv, a = compiled.lookup(coasts.atmosphere_table(atm), h)
    np.testing.assert_allclose(rho, atm.density(h), rtol=1e-15)
    np.testing.assert_allclose(slope, atm.log_density_slope(h), rtol=1e-15)
    np.testing.assert_allclose(curv, atm.log_density_curvature(h), rtol=1e-15)
    np.testing.assert_allclose(a, atm.speed_of_sound(h), rtol=1e-15)


def test_map_refuses_an_atmosphere_without_a_kernel_table():
    with pytest.raises(InputError, match="atmosphere model 'bare' has no kernel table"):
        coasts.atmosphere_table(SimpleNamespace(name='bare'))


def test_progress_reports_chunks():
    seen = []
    maps.evaluate_grid(_straight(), _sweeps('roll_rate=0:40:9', 'CM_alpha=-20:-5:7'),
                       progress=lambda d, t: seen.append((d, t)), chunk_points=4000)
    assert len(seen) > 3 and seen[-1] == (63, 63)
    assert all(b[0] > a[0] for a, b in zip(seen, seen[1:]))


# --- exact spot checks ----------------------------------------------------------------

def test_exact_spot_checks_agree_where_trusted():
    # Low damping makes the yaw grow after the critical altitude, so the peak is not the
    # start. Measured on this grid (400 points, 20-60 km): |wkb/exact - 1| was 0.07 %
    # at wkb_delta_max 0.009, 0.47 % at 0.015 and 1.08 % at 0.045 (at most 0.31 times
    # wkb_delta_max): the tolerance is 0.5 * wkb_delta_max, 2.5 % at the trust limit.
    case = _straight(altitude0=20000.0)
    r = maps.evaluate_grid(case, _sweeps('CMq_plus_CMalphadot=-400:0:3',
                                         'CM_alpha=-10:-5:2'))
    rows = maps.exact_spot_checks(case, r, [(0, 0), (1, 1), (2, 0), (2, 1)])
    assert len(rows) == 4
    checked = 0
    for row in rows:
        assert row['exact_peak_amplification'] > 1.02  # the yaw grows: a real test
        if row['wkb_delta_max'] < maps.TRUST_LIMIT:
            assert abs(row['peak_rel_diff']) <= 0.5 * row['wkb_delta_max']
            checked += 1
    assert checked >= 3


# --- command line -----------------------------------------------------------------------

def _run(*args):
    env = dict(os.environ, MPLBACKEND='Agg')
    return subprocess.run([str(EXE), *args], capture_output=True, text=True, env=env,
                          timeout=120)


@pytest.mark.parametrize('sweep, words', [
    ('spin=0:1:3', ['unknown parameter', 'roll_rate, gamma_deg']),
    ('roll_rate=0:10:0', ['empty range']),
])
def test_cli_bad_sweep_exits_2_with_one_line(tmp_path, sweep, words):
    p = _run('map', '--sweep', sweep, '-o', str(tmp_path / 'm'))
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('yaw-predictor: error:')
    for w in words:
        assert w in lines[0]
    assert not (tmp_path / 'm').exists()


def test_cli_map_writes_csv_and_plots(tmp_path):
    out = tmp_path / 'm'
    p = _run('map', '--sweep', 'roll_rate=5:40:5', '--sweep', 'CM_alpha=-30:-5:4',
             '--points', '400', '-o', str(out))
    assert p.returncode == 0, p.stderr
    assert '20/20 cases (100 %)' in p.stderr
    with open(out / 'map.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 20
    assert list(rows[0])[:4] == ['i', 'j', 'roll_rate', 'CM_alpha']
    assert float(rows[-1]['roll_rate']) == 40.0 and float(rows[-1]['CM_alpha']) == -5.0
    for r in rows:
        assert r['trusted'] in ('0', '1')
        assert float(r['peak_amplification']) >= 1.0
        # The embedded case is the full model over apogee: the forced response is in
        # the peak, which lies beyond the linear theory (where the theory holds, smaller).
        assert float(r['peak_forced_rad']) > 0 and r['beyond_theory'] == '1'
        assert float(r['peak_yaw_rad']) < float(r['peak_yaw_all_rad'])
        assert float(r['beyond_theory_altitude_m']) > 0
    assert 'forced response on' in p.stdout
    # map.json says what the map is of and which model made it.
    summary = json.loads((out / 'map.json').read_text())
    assert [sw['name'] for sw in summary['sweeps']] == ['roll_rate', 'CM_alpha']
    assert summary['sweeps'][0] == {'name': 'roll_rate', 'start': 5.0, 'stop': 40.0,
                                    'count': 5}
    assert summary['cases'] == 20 and summary['points'] == 400
    assert summary['model']['path_curvature'] is True
    assert summary['beyond_theory'] == sum(r['beyond_theory'] == '1' for r in rows)
    assert summary['trusted'] == sum(r['trusted'] == '1' for r in rows)
    for name in map_plots.PLOTS + ('overview',):
        png = out / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_cli_one_d_sweep_and_exact(tmp_path):
    case = tmp_path / 'case.yaml'
    case.write_text(f"""
vehicle: {default_vehicle_path()}
atmosphere: {{model: us76}}
trajectory: {{model: straight, altitude0: 20000.0, speed: 1200.0, gamma_deg: 80.0,
             roll_rate: 18.85}}
initial_yaw: {{alpha_deg: 2.0}}
output: {{until_altitude: 60000.0, points: 300}}
""")
    out = tmp_path / 'm'
    p = _run('map', str(case), '--sweep', 'CMq_plus_CMalphadot=-400:0:5', '--exact', '4',
             '--no-plots', '-o', str(out))
    assert p.returncode == 0, p.stderr
    with open(out / 'map.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 5 and 'j' not in rows[0]
    with open(out / 'exact.csv', newline='') as f:
        ex = list(csv.DictReader(f))
    assert len(ex) == 1 and ex[0]['i'] == '4'
    assert float(ex[0]['exact_peak_amplification']) > 1.5
    assert abs(float(ex[0]['peak_rel_diff'])) < 0.5 * float(ex[0]['wkb_delta_max'])
    assert 'exact at [4]' in p.stdout
    p = _run('map', str(case), '--sweep', 'CMq_plus_CMalphadot=-400:0:5', '--exact', '5',
             '-o', str(out))
    assert p.returncode == 2 and 'outside the grid' in p.stderr


def test_one_d_plots(tmp_path):
    r = maps.evaluate_grid(_straight(), _sweeps('CM_alpha=-25:5:7'))
    assert r.columns['non_oscillatory'].any()
    paths = map_plots.plot_maps(r, str(tmp_path))
    assert len(paths) == len(map_plots.PLOTS) + 1
    for p in paths:
        assert Path(p).read_bytes()[:4] == b'\x89PNG'


def test_uniform_cumulative_equals_quadrature():
    from yaw_predictor.theory.quadrature import cumulative_integral
    s = np.linspace(0.0, 3.0e4, 500)
    f = np.stack([np.exp(-s / 7000.0), np.sin(s / 900.0) + 0.1 * (s / 1e4) ** 3])
    got = maps_oracle._uniform_cumulative(f, np.array([[s[1] - s[0]]]))
    np.testing.assert_allclose(got, cumulative_integral(f, s), rtol=1e-12, atol=1e-9)


def test_threads_give_the_same_map():
    case, sweeps = _ballistic(), _sweeps('gamma_deg=60:85:4', 'roll_rate=5:30:5')
    a = maps.evaluate_grid(case, sweeps, workers=1, chunk_points=2000).columns
    b = maps.evaluate_grid(case, sweeps, workers=2, chunk_points=2000).columns
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
