# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Dispersion analysis against brute force, and the documented example (slow: acceptance).

The per-sample results and their quantiles agree with brute-force `predict` of each
sample's own case (200 cases, each its own DOP853 coast); the documented example runs
from the embedded case (3000 samples, plots). The quick checks: unit/test_dispersion.py.
"""

import copy
import json

import numpy as np
import pytest

from yaw_predictor.analysis import dispersion as D
from yaw_predictor.apps import cli
from yaw_predictor.flight.case import case_from_mapping, default_case_path, read_yaml
from yaw_predictor.prediction.batch import predict

DATA = default_case_path().parent
BASE = read_yaml(default_case_path())
FULL = {k: v for k, v in BASE['dispersion'].items()}


def _case(dispersion, points=400, until=60000.0):
    data = copy.deepcopy(BASE)
    data['dispersion'] = dispersion
    data['output'] = {'until_altitude': until, 'points': points}
    return case_from_mapping(data, DATA)


@pytest.mark.parametrize('straight', [False, True])
def test_agrees_with_brute_force_predict(straight):
    # Every dispersed value at once, each sample's own Case through predict()
    # (BallisticCoast's DOP853 path and the batch engine) against the map engine's RK4
    # coasts: the maps' own tolerances against predict (test_maps: 1e-4 on the bounds,
    # 5 % on wkb_delta_max, 0.05 m on the critical altitude).
    spec = dict(FULL)
    if straight:
        for k in ('trajectory.speed0', 'trajectory.gamma0_deg', 'trajectory.roll_rate0'):
            spec.pop(k)
        spec.update({'trajectory.speed': {'normal': 15.0},
                     'trajectory.gamma_deg': {'normal': 0.5},
                     'trajectory.roll_rate': {'uniform': [15.0, 22.0]}})
        data = copy.deepcopy(BASE)
        data['trajectory'] = {'model': 'straight', 'altitude0': 8000.0, 'speed': 1200.0,
                              'gamma_deg': 80.0, 'roll_rate': 18.85}
        data['output'] = {'until_altitude': 60000.0, 'points': 400}
        data['dispersion'] = spec
        case = case_from_mapping(data, DATA)
    else:
        case = _case(spec)
    n = 200
    res = D.run_dispersion(case, n, seed=5)
    cols = res.columns
    ref = {k: np.empty(n) for k in ('peak', 'peak_all', 'free', 'final', 'crit', 'delta', 'at',
                                    'peak_delta', 'beyond')}
    for i in range(n):
        ci = D.sample_case(case, res.job, res.draws, i)
        c, s = predict(ci, with_confidence=False)
        # The full motion's bounds (the forced response where the model carries it, on
        # the coasts), where the linear theory holds and over the whole path; the free
        # motion's beside them.
        up = c['yaw_upper_rad']
        flag = c['forced_flag'].astype(bool)
        ref['peak'][i] = up[~flag].max() if (~flag).any() else np.nan
        ref['peak_all'][i] = up.max()
        ref['free'][i] = s['peak_upper_free_rad']
        ref['final'][i] = up[-1]
        ref['crit'][i] = np.nan if s['critical_altitude_m'] is None else s['critical_altitude_m']
        ref['delta'][i] = s['wkb_delta_max']
        ref['at'][i] = np.interp(40000.0, c['altitude_m'], up)
        ref['peak_delta'][i] = c['wkb_delta_max'][np.argmax(up)]
        ref['beyond'][i] = (np.nan if not flag.any()
                            else c['altitude_m'][np.argmax(flag)])
    rtol = 1e-9 if straight else 1e-4
    np.testing.assert_allclose(cols['peak_yaw_rad'], ref['peak'], rtol=rtol)
    np.testing.assert_allclose(cols['peak_yaw_all_rad'], ref['peak_all'], rtol=rtol)
    np.testing.assert_allclose(cols['peak_free_rad'], ref['free'], rtol=rtol)
    assert (np.all(cols['peak_forced_rad'] == 0) if straight
            else np.all(cols['peak_forced_rad'] > 0))
    # Where the theory stops: within two samples of predict's (the paths' sampling).
    np.testing.assert_allclose(cols['beyond_theory_altitude_m'], ref['beyond'],
                               atol=2 * 120000.0 / case.points)
    np.testing.assert_allclose(cols['final_yaw_rad'], ref['final'], rtol=rtol)
    np.testing.assert_allclose(cols['wkb_delta_max'], ref['delta'], rtol=0.05)
    # The running error at the peak decides `trusted` (the peak's own error).
    np.testing.assert_allclose(cols['peak_wkb_delta_max'], ref['peak_delta'], rtol=0.05)
    assert np.array_equal(cols['trusted'], ref['peak_delta'] <= D.TRUST_LIMIT)
    np.testing.assert_allclose(cols['critical_altitude_m'], ref['crit'],
                               atol=1e-6 if straight else 0.05)
    np.testing.assert_allclose(cols['upper_at'][:, 1], ref['at'], rtol=rtol)
    for k, q in D.quantiles(ref['peak']).items():
        assert res.summary['peak_yaw_rad'][k] == pytest.approx(q, rel=rtol)
    for k, q in D.quantiles(ref['peak_all']).items():
        assert res.summary['peak_yaw_all_rad'][k] == pytest.approx(q, rel=rtol)
    assert res.summary['path_curvature'] is (not straight)
    assert res.summary['model'] == case.model.record(applies=not straight)
    assert res.summary['model']['path_curvature'] is (not straight)
    for k, q in D.quantiles(ref['crit']).items():
        assert res.summary['critical_altitude_m'][k] == pytest.approx(q, abs=0.05)


def test_documented_example_runs_from_the_embedded_case(tmp_path, capsys):
    # docs/dispersion.md's example, smaller: the embedded case's own dispersion: section.
    out = tmp_path / 'disp'
    argv = ['dispersion', '--samples', '3000', '--seed', '1', '--limit-deg', '2.5', '-o',
            str(out)]
    assert cli.main(argv) == 0
    printed = capsys.readouterr()
    assert 'P(peak > 2.5 deg)' in printed.out and '3000/3000' in printed.err
    s = json.loads((out / 'summary.json').read_text())
    for key in ('samples', 'seed', 'peak_yaw_rad', 'peak_yaw_all_rad', 'beyond_theory_fraction',
                'critical_altitude_m', 'p_exceed', 'p_exceed_ci', 'p_exceed_all',
                'p_exceed_all_ci', 'untrusted_fraction', 'sensitivity', 'model'):
        assert key in s
    assert s['samples'] == 3000 and s['seed'] == 1
    q = s['peak_yaw_rad']
    assert q['p01'] <= q['p05'] <= q['p50'] <= q['p95'] <= q['p99']
    lo, hi = s['p_exceed_ci']
    assert lo <= s['p_exceed'] <= hi
    assert sum(s['sensitivity'].values()) == pytest.approx(1.0)
    assert set(s['sensitivity']) == set(BASE['dispersion']) - set(D.RESERVED)
    rows = (out / 'samples.csv').read_text().splitlines()
    assert len(rows) == 3001
    assert rows[0].split(',')[:2] == ['sample', 'initial_yaw.alpha_deg']
    for png in ('peak_yaw.png', 'tornado.png'):
        assert (out / png).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    # Existing outputs are refused without --force.
    assert cli.main(argv) == 2
    assert 'exists' in capsys.readouterr().err
