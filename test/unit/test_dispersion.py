# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Dispersion analysis (analysis/dispersion.py) in this process: the checks of issue 17.

The sample streams do not depend on how the work is split; a dispersion of the initial
yaw alone scales the peak quantiles exactly (the theory is linear in the yaw); bad
`dispersion:` sections are refused with one line naming the key (cli.main in-process,
exit 2). The brute-force `predict` of each sample and the documented example:
acceptance/test_dispersion_reference.py.
"""

import copy
import math

import numpy as np
import pytest
import yaml

from yaw_predictor.analysis import dispersion as D
from yaw_predictor.apps import cli
from yaw_predictor.flight.case import case_from_mapping, default_case_path, read_yaml
from yaw_predictor.prediction.batch import predict

DATA = default_case_path().parent
BASE = read_yaml(default_case_path())


def _case(dispersion, points=400, until=60000.0, **traj):
    data = copy.deepcopy(BASE)
    data['dispersion'] = dispersion
    data['output'] = {'until_altitude': until, 'points': points}
    data['trajectory'].update(traj)
    return case_from_mapping(data, DATA)


FULL = {k: v for k, v in BASE['dispersion'].items()}


def test_streams_do_not_depend_on_the_split():
    case = _case(FULL)
    job, d = D.make_job(case, 3000, seed=7)
    # Any range of samples is the same rows of the one stream, and N only truncates it.
    np.testing.assert_array_equal(D.draws(job.spec, 7, 1000, 2500), d[1000:2500])
    _, d2 = D.make_job(case, 1200, seed=7)
    np.testing.assert_array_equal(d2, d[:1200])
    _, d3 = D.make_job(case, 1200, seed=8)
    assert not np.any(d3 == d[:1200])
    # Chunks of one block against the default chunk: the same columns, bit for bit.
    a = D.run_local(job)
    job.chunk = D.BLOCK
    job.workers = 1
    b = D.run_local(job)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_distributions_and_correlations():
    spec = {'vehicle.mass': {'normal': 4.0}, 'trajectory.roll_rate0': {'uniform': [15, 22]},
            'vehicle.aero.CM_alpha': {'normal': {'rel': 0.1}},
            'vehicle.aero.CMq_plus_CMalphadot': {'uniform': {'rel': [0.5, 1.5]}},
            'correlations': [['vehicle.mass', 'vehicle.aero.CM_alpha', 0.8]]}
    job, d = D.make_job(_case(spec), 40000, seed=3)
    col = {p.key: d[:, j] for j, p in enumerate(job.spec.parameters)}
    n = len(d)
    tol = 5 / math.sqrt(n)     # five standard errors
    assert np.mean(col['vehicle.mass']) == pytest.approx(200.0, abs=5 * 4 / math.sqrt(n))
    assert np.std(col['vehicle.mass']) == pytest.approx(4.0, rel=tol)
    r = col['trajectory.roll_rate0']
    assert 15 <= r.min() and r.max() <= 22
    assert np.mean(r) == pytest.approx(18.5, abs=7 * tol)
    # A Mach table's rel draw is the factor on the table (mean 1, sigma 0.1).
    f = col['vehicle.aero.CM_alpha']
    assert np.mean(f) == pytest.approx(1.0, abs=0.1 * tol) and np.std(f) == pytest.approx(
        0.1, rel=tol)
    assert np.corrcoef(col['vehicle.mass'], f)[0, 1] == pytest.approx(0.8, abs=tol)
    q = col['vehicle.aero.CMq_plus_CMalphadot']
    assert -750 <= q.min() and q.max() <= -250   # factors 0.5-1.5 of the constant -500


def test_initial_yaw_alone_scales_the_peak_quantiles_exactly():
    # Linear theory: the free bound is |K0| e^.. + |K1| e^.., K0 and K1 linear in xi0, so
    # with beta = 0 and no rates the peak of every sample is |alpha| times one number. The
    # forced response (from rest at burnout) does not depend on xi0 at all.
    case = _case({'initial_yaw.alpha_deg': {'normal': 0.5}, 'altitudes_m': [30000.0]})
    full = D.run_dispersion(case, 2000, seed=11)
    alpha = np.radians(np.abs(full.draws[:, 0]))
    free_ratio = full.columns['peak_free_rad'] / alpha
    np.testing.assert_allclose(free_ratio, free_ratio[0], rtol=1e-12)
    forced = full.columns['peak_forced_rad']
    assert forced[0] > 0
    np.testing.assert_allclose(forced, forced[0], rtol=1e-12)
    case.path_curvature = False
    res = D.run_dispersion(case, 2000, seed=11)
    peak = res.columns['peak_yaw_rad']
    ratio = peak / alpha
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)
    _, nominal = predict(case, with_confidence=False)
    assert ratio[0] * abs(case.xi0) == pytest.approx(nominal['peak_upper_free_rad'], rel=1e-9)
    for k, q in D.quantiles(alpha).items():
        assert res.summary['peak_yaw_rad'][k] == pytest.approx(ratio[0] * q, rel=1e-12)
    at = res.columns['upper_at'][:, 0] / alpha
    np.testing.assert_allclose(at, at[0], rtol=1e-12)
    assert res.summary['sensitivity'] == {'initial_yaw.alpha_deg': 1.0}
    # Nothing else changes: the critical altitude is that of the case, every sample.
    assert np.ptp(res.columns['critical_altitude_m']) == 0.0


def test_sensitivity_sees_an_effect_that_is_not_monotonic():
    # beta about 0: the peak goes with |xi0| = sqrt(alpha^2 + beta^2), even in beta, so its
    # rank correlation is ~0 while it drives the spread; the roll rate's range is tiny.
    case = _case({'initial_yaw.beta_deg': {'normal': 2.0},
                  'trajectory.roll_rate0': {'uniform': [18.84, 18.86]}})
    res = D.run_dispersion(case, 4000, seed=2)
    s = res.summary
    assert list(s['sensitivity']) == ['initial_yaw.beta_deg', 'trajectory.roll_rate0']
    assert s['sensitivity']['initial_yaw.beta_deg'] > 0.95
    # (10 bins: the tails' bins are wide, so eta^2 is ~0.84 of the true share here.)
    assert s['sensitivity_variance_fraction']['initial_yaw.beta_deg'] > 0.75
    assert abs(s['sensitivity_rank_correlation']['initial_yaw.beta_deg']) < 0.1
    lo, hi = s['sensitivity_peak_deciles_rad']['initial_yaw.beta_deg']
    assert lo > s['peak_yaw_rad']['p50'] and hi > s['peak_yaw_rad']['p50']


def test_wilson_interval():
    lo, hi = D.wilson_interval(0, 100)
    assert lo == 0.0 and hi == pytest.approx(0.03699, abs=1e-5)
    lo, hi = D.wilson_interval(50, 100)
    assert lo == pytest.approx(0.40383, abs=1e-5) and hi == pytest.approx(0.59617, abs=1e-5)


def _bad(tmp_path, capsys, dispersion, **kw):
    data = copy.deepcopy(BASE)
    data['vehicle'] = str(DATA / 'sounding_rocket_9in.yaml')
    data['dispersion'] = dispersion
    data.update(kw)
    p = tmp_path / 'case.yaml'
    p.write_text(yaml.safe_dump(data))
    out = tmp_path / 'out'
    status = cli.main(['dispersion', str(p), '--samples', '100', '-o', str(out)])
    err = capsys.readouterr().err
    assert status == 2, err
    assert err.count('\n') == 1 and err.startswith('yaw-predictor: error: '), err
    assert not out.exists()
    return err


@pytest.mark.parametrize('section, key', [
    ({'vehicle.aero.CX': {'normal': 1.0}}, 'dispersion.vehicle.aero.CX'),
    ({'trajectory.speed': {'normal': 1.0}}, 'dispersion.trajectory.speed'),  # straight's key
    ({'vehicle.mass': {'gauss': 1.0}}, 'dispersion.vehicle.mass'),
    ({'vehicle.mass': {'normal': -1.0}}, 'dispersion.vehicle.mass'),
    ({'vehicle.mass': {'normal': 'x'}}, 'dispersion.vehicle.mass'),
    ({'vehicle.mass': {'uniform': [3.0, 2.0]}}, 'dispersion.vehicle.mass'),
    ({'vehicle.mass': {'normal': 150.0}}, 'dispersion.vehicle.mass'),  # draws a mass <= 0
    ({'vehicle.aero.CM_alpha': {'uniform': [-30, -10]}}, 'dispersion.vehicle.aero.CM_alpha'),
    ({'vehicle.aero.CMp_alpha': {'normal': {'rel': 0.1}}},
     'dispersion.vehicle.aero.CMp_alpha'),       # rel of a zero value
    ({'trajectory.gamma0_deg': {'uniform': [80.0, 95.0]}}, 'dispersion.trajectory.gamma0_deg'),
    ({'initial_yaw.alpha_deg': {'normal': 0.5},
      'correlations': [['initial_yaw.alpha_deg', 'vehicle.mass', 0.5]]},
     'dispersion.correlations'),
    ({'altitudes_m': [1.0e6], 'vehicle.mass': {'normal': 1.0}}, 'dispersion.altitudes_m'),
    ({'altitudes_m': [1000.0]}, 'dispersion: no parameter'),
    ({}, 'dispersion: the case has no dispersion'),
    ({'initial_yaw': {'alpha_deg': {'normal': 1.0}}}, 'dispersion.initial_yaw'),
    ([1, 2], 'dispersion: expected a mapping'),
])
def test_bad_sections_exit_2_naming_the_key(tmp_path, capsys, section, key):
    err = _bad(tmp_path, capsys, section)
    assert key in err
