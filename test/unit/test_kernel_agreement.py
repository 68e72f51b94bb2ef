# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Property test (issue 13): every engine built on the one kernel agrees on the same case.

Random cases (hypothesis) over the case schema: straight and ballistic paths, G = 0
with M of both signs (CM_alpha from -30 to +1e-2, and exactly 0), every spin model,
gravity's damping on and off, both atmospheres, constant coefficients and Mach tables.
On each:

- batch: the compiled engine (numba) and its numpy oracle (test/wkb_oracle.py) give
  every column of the CSV to 1e-9 of the column's scale (|a - b| <= 1e-9 (|b| +
  max|b|); for beta, alpha and the lower bound the scale is that of the motion, the
  upper bound) and identical regimes;
- map: a one-point map of the same case (a roll-rate sweep at its own value, so the
  case's own path), in both map engines, gives predict's peak and final bound, WKB
  error, critical altitude, regimes and non-oscillatory share to 1e-9;
- streaming: fed the batch's samples, the node's engine gives the same density, k,
  Mach number and critical density (1e-9), and the same verdict where the rule of the
  kernel is decisive (G = 0 and M >= 0: non-oscillatory everywhere). Its integrals are
  trapezoidal and its derivatives come from knots, so its bounds agree only to the
  discretisation (test_streaming.py holds those tolerances), not to rounding.
"""

import math

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
import wkb_oracle as oracle

from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.prediction.batch import COLUMNS, predict
from yaw_predictor.prediction.maps import grid as maps
from yaw_predictor.prediction.maps.sweep import parse_sweep
from yaw_predictor.prediction.streaming import StreamingPredictor
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory.coefficients import path_has_gravity

RTOL = 1e-9
TABLE_CD = {'mach': [0.8, 1.2, 3.0, 5.0], 'value': [0.4, 0.62, 0.45, 0.35]}
TABLE_CNA = {'mach': [0.8, 2.0, 5.0], 'value': [11.0, 11.0, 8.8]}


@st.composite
def cases(draw):
    """Case mappings over the schema (see the module docstring)."""
    cma = draw(st.one_of(st.sampled_from([0.0, 1e-4, 1e-2, -20.0]),
                         st.floats(-30.0, -1.0)))
    tables = draw(st.booleans())
    aero = {'CN_alpha': TABLE_CNA if tables else 10.0,
            'CD': TABLE_CD if tables else 0.4, 'CM_alpha': cma,
            'CMq_plus_CMalphadot': draw(st.floats(-800.0, 0.0)),
            'CMp_alpha': draw(st.floats(-20.0, 20.0))}
    vehicle = {'name': 'property', 'reference_area': 0.04104, 'reference_length': 0.2286,
               'mass': draw(st.floats(100.0, 300.0)), 'axial_inertia': 1.3,
               'transverse_inertia': 267.0, 'aero': aero}
    roll = draw(st.one_of(st.just(0.0), st.floats(3.0, 40.0)))
    if draw(st.booleans()):
        trajectory = {'model': 'straight', 'altitude0': draw(st.floats(0.0, 20000.0)),
                      'speed': draw(st.floats(400.0, 2000.0)),
                      'gamma_deg': draw(st.floats(20.0, 90.0)), 'roll_rate': roll}
    else:
        trajectory = {'model': 'ballistic', 'altitude0': draw(st.floats(3000.0, 15000.0)),
                      'speed0': draw(st.floats(900.0, 2000.0)),
                      'gamma0_deg': draw(st.floats(55.0, 88.0)), 'roll_rate0': roll,
                      'spin': draw(st.sampled_from(K.SPIN_MODELS)),
                      'roll_decay_time_s': draw(st.floats(2.0, 60.0))}
    atmosphere = draw(st.sampled_from([{'model': 'us76'},
                                       {'model': 'exponential', 'rho0': 1.225,
                                        'scale_height': 7000.0}]))
    return {'vehicle': vehicle, 'atmosphere': atmosphere, 'trajectory': trajectory,
            'initial_yaw': {'alpha_deg': draw(st.floats(0.5, 3.0)),
                            'beta_rate_deg_s': draw(st.floats(-5.0, 5.0))},
            'output': {'until_altitude': draw(st.floats(50000.0, 100000.0)),
                       'points': draw(st.integers(120, 400))},
            'theory': {'gravity_damping': draw(st.booleans())}}


def _close(a, b, what, scale_of=None):
    """Assert |a - b| <= RTOL (|b| + max|c|), c being b or the column of b's scale."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.array_equal(np.isfinite(a), np.isfinite(b)), what
    ok = np.isfinite(b)
    if not ok.any():
        return
    c = np.abs(b[ok] if scale_of is None else np.asarray(scale_of, float)[ok])
    scale = np.abs(b[ok]) + np.max(c)
    err = np.abs(a[ok] - b[ok])
    assert np.all(err <= RTOL * scale), (what, float(np.max(err / scale)))


def _relative(a, b, what):
    if b is None or (isinstance(b, float) and math.isnan(b)):
        assert a is None or not np.isfinite(a), what
        return
    assert a == pytest.approx(b, rel=RTOL, abs=1e-300), what


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=cases())
def test_engines_agree_on_the_same_case(data):
    """Batch (engine, oracle), map (engine, predict) and streaming on one random case."""
    case = case_from_mapping(data, default_case_path().parent, name='property')
    fast, s_fast = predict(case)
    ref, s_ref = oracle.predict(case)
    for key in COLUMNS:
        if key == 'regime':
            assert list(fast[key]) == list(ref[key])
        else:
            # The motion's components and the lower bound on the scale of the motion.
            big = ref['yaw_upper_rad'] if key in ('beta_rad', 'alpha_rad', 'yaw_lower_rad',
                                                  'yaw_lower_free_rad') else None
            _close(fast[key], ref[key], key, big)

    # One-point maps share the case's own path: the same samples as predict.
    p0 = data['trajectory'].get('roll_rate', data['trajectory'].get('roll_rate0'))
    sweep = [parse_sweep(f'roll_rate={p0!r}:{p0!r}:1')]
    c = maps.evaluate_grid(case, sweep).columns
    # The free motion and the full one (the forced response where the model carries it:
    # every engine takes Omega' in closed form, kernels.coast_turn_rate_ds) to rounding.
    _relative(c['peak_upper_free_rad'][0], s_ref['peak_upper_free_rad'], 'peak free')
    _relative(c['peak_upper_rad'][0], s_ref['peak_upper_rad'], 'peak')
    _relative(c['final_upper_rad'][0], s_ref['final_upper_rad'], 'final')
    _relative(c['wkb_delta_max'][0], s_ref['wkb_delta_max'], 'delta_max')
    _relative(c['critical_altitude_m'][0], s_ref['critical_altitude_m'], 'critical')
    assert maps.REGIMES[c['regime_start'][0]] == ref['regime'][0]
    assert maps.REGIMES[c['regime_end'][0]] == ref['regime'][-1]
    assert c['non_oscillatory_fraction'][0] == pytest.approx(
        s_ref['non_oscillatory_rows'] / case.points, abs=1e-12)

    # Streaming, fed the same samples (a time series as a sensor would give it); gravity's
    # damping as the batch has it (a straight path prescribes its speed: no gravity term).
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                            initial_yaw_rate=case.xi_rate0,
                            gravity_damping=case.gravity_damping
                            and path_has_gravity(case.path))
    V, gam = ref['speed_m_s'], ref['gamma_rad']
    got = {k: [] for k in ('density', 'k', 'mach', 'critical_density', 'regime')}
    for i in range(case.points):
        e = sp.update(float(ref['time_s'][i]), float(ref['altitude_m'][i]),
                      float(V[i] * math.cos(gam[i])), 0.0, float(V[i] * math.sin(gam[i])),
                      float(ref['roll_rate_rad_s'][i]))
        assert e is not None and e.finite
        for key in got:
            v = getattr(e, key)
            got[key].append(np.nan if v is None else v)
    _close(got['density'], ref['density_kg_m3'], 'streaming density')
    _close(got['k'], ref['k_1_m'], 'streaming k')
    _close(got['mach'], ref['mach'], 'streaming mach')
    _close(got['critical_density'], ref['critical_density_kg_m3'], 'streaming rho_cr')
    if p0 == 0.0 and data['vehicle']['aero']['CM_alpha'] >= 0.0:
        assert set(ref['regime']) == {'non-oscillatory'}
        assert set(got['regime']) == {'non-oscillatory'}


# Streaming (trapezoid integrals, derivatives between knots 50 m of path apart) against
# the numpy batch engine (fourth-order quadrature, derivatives by differences), both
# with the forced response and Omega' of the coast in closed form, on 1600 points (the
# reference converged: on a coast to apogee its forced peak moves by 0.2 % from 400 to
# 1600 points, the streaming engine's by 2 %: on 400 points the two part by 4 % at the
# top, on 1600 by 2.3 %, the knots' lag, which does not shrink further), where
# both trust the modes. Beyond, each engine's numerical forced response starts where
# its own Eq. 28 passes 0.1, a sample or more apart, so the two part there by up to
# 15 %; the default coast (test_streaming.py) checks that region at 100 Hz. Where
# both trust the modes: mostly below 1e-2, 1.5e-2 on the worst coasts hypothesis found
# (weakly stable, unspun: the knots' lag, which does not shrink with more points).
FORCED_RTOL = 2.5e-2


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=cases(), start=st.tuples(st.floats(3000.0, 15000.0), st.floats(900.0, 2000.0),
                                     st.floats(55.0, 88.0), st.floats(0.0, 30.0),
                                     st.floats(-30.0, -5.0)))
def test_streaming_carries_the_forced_response_of_predict(data, start):
    """
    Streaming fed predict's samples gives predict's full bounds, forced part included.

    Statically stable vehicles (CM_alpha <= -5). Nearly neutral ones (CM_alpha -1, no
    pitch damping) grow their yaw sevenfold per 2 km; there the knots' lag parts the
    engines by 2-4 % and does not shrink with the points (1.8 % on 400, 1.0 % on 4000).
    """
    h0, v0, g0, p0, cma = start
    data['vehicle']['aero']['CM_alpha'] = cma
    data['trajectory'] = {'model': 'ballistic', 'altitude0': h0, 'speed0': v0,
                          'gamma0_deg': g0, 'roll_rate0': p0}
    data['theory'] = {'gravity_damping': True}
    # The node is fed at sensor rates, denser still (see FORCED_RTOL).
    data['output']['points'] = 1600
    case = case_from_mapping(data, default_case_path().parent, name='property')
    ref, _ = oracle.predict(case)
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                            initial_yaw_rate=case.xi_rate0, gravity_damping=True,
                            path_curvature=True)
    V, gam = ref['speed_m_s'], ref['gamma_rad']
    upper, lower, share, flag = [], [], [], []
    for i in range(case.points):
        e = sp.update(float(ref['time_s'][i]), float(ref['altitude_m'][i]),
                      float(V[i] * math.cos(gam[i])), 0.0, float(V[i] * math.sin(gam[i])),
                      float(ref['roll_rate_rad_s'][i]))
        assert e is not None and e.finite
        upper.append(e.upper)
        lower.append(e.lower)
        share.append(e.forced)
        flag.append(e.forced_flag)
    flag = np.array(flag)
    assert np.max(ref['yaw_forced_rad']) > 0.0   # the forcing is there to be carried
    osc = ref['regime'] != 'non-oscillatory'
    # Relative to the bound, floored at 1 % of its peak: where the free motion and the
    # forced response nearly cancel (a bound of 1e-5 of the 2 deg start) the two
    # discretisations part in relative terms on a coarse path, not in yaw.
    scale = np.maximum(ref['yaw_upper_rad'], 0.01 * np.max(ref['yaw_upper_rad']))
    both = (ref['forced_flag'] == 0) & ~flag & osc & (ref['wkb_delta_max'] <= K.TRUST_LIMIT)
    for got, want in ((upper, 'yaw_upper_rad'), (lower, 'yaw_lower_rad'),
                      (share, 'yaw_forced_rad')):
        err = np.abs(np.asarray(got) - ref[want])[both] / scale[both]
        assert err.size == 0 or err.max() < FORCED_RTOL, (want, err.max())
    assert np.all(np.isfinite(share))
    # Where the modes start to fail: the streaming engine's Eq. 28 is the local form (k, k'
    # of the atmosphere model), the batch's differences F'' on the path, so the running
    # maxima pass 0.1 at nearby, not equal, samples: 0-60 of 400 apart over 60 random
    # coasts, or one of them only in the last 7 % of the path.
    first = [np.flatnonzero(f) for f in (flag, ref['forced_flag'] == 1)]
    n = case.points
    if len(first[0]) and len(first[1]):
        assert abs(int(first[0][0]) - int(first[1][0])) <= 0.2 * n
    else:
        assert all(int(f[0]) >= 0.9 * n for f in first if len(f))


@pytest.mark.parametrize('fit_index, delta', [(0, 'numeric'), (137, 'numeric'),
                                              (399, 'local'), (60, 'local')])
def test_evaluate_on_coefficients_equals_the_oracle(fit_index, delta):
    """
    wkb.evaluate (the engine's coefficients entry) is the oracle's, with the forcing.

    On the default coast's coefficients: the fit at any sample, Eq. 28 numeric or local
    (replay's, whose flags the forced response then follows), the free motion's
    columns and the forced response to 1e-9 of their scale, flags identical.
    """
    from yaw_predictor.flight.case import load_case, sample_distances
    from yaw_predictor.theory import wkb
    from yaw_predictor.theory.coefficients import sample_path
    case = load_case(default_case_path())
    c = sample_path(case.path, case.vehicle, case.atmosphere,
                    sample_distances(case)[:400], with_gravity=True)
    got = wkb.evaluate(c, case.xi0, case.dxi0_ds, fit_index=fit_index, delta=delta,
                       forcing=case.vehicle)
    ref = oracle.evaluate(c, case.xi0, case.dxi0_ds, fit_index=fit_index, delta=delta)
    fr = oracle.forced(c, ref, case.vehicle)
    scale = np.max(ref.upper)
    for name in ('upper', 'lower', 'nutation_amp', 'precession_amp', 'xi'):
        np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=0,
                                   atol=RTOL * scale, err_msg=name)
    for name in ('nutation_rate', 'delta', 'delta_max', 'int_rho_D', 'int_u'):
        b = getattr(ref, name)
        np.testing.assert_allclose(getattr(got, name), b, rtol=RTOL,
                                   atol=RTOL * np.max(np.abs(b)), err_msg=name)
    np.testing.assert_array_equal(got.regime, ref.regime)
    assert abs(got.K0 - ref.K0) <= RTOL * abs(ref.K0)
    np.testing.assert_array_equal(got.forced.flag, fr.flag)
    f_scale = np.max(np.abs(fr.xi))
    assert f_scale > 0
    for name in ('a_n', 'a_p', 'xi', 'forcing'):
        b = getattr(fr, name)
        np.testing.assert_allclose(getattr(got.forced, name), b, rtol=0,
                                   atol=RTOL * np.max(np.abs(b)), err_msg=name)


@pytest.mark.skipif(not K.HAVE_NUMBA, reason='compares the compiled stages with their source')
def test_the_batch_engine_source_runs_as_python(monkeypatch):
    """
    Without numba the batch engine's source runs as Python: the same numbers to rounding.

    Every stage (the forced ones too) swapped for its Python source (`py_func`, what an
    install without numba runs) on a short coast to apogee; one thread.
    """
    from dataclasses import replace
    from yaw_predictor.flight.case import load_case, sample_distances
    from yaw_predictor.theory import curvature, wkb_compiled
    case = replace(load_case(default_case_path()), points=60)
    st = case.path.state(sample_distances(case))
    monkeypatch.setattr(wkb_compiled, 'THREADS', 1)

    def run():
        cols, k0, k1 = wkb_compiled.evaluate_path(st, case.atmosphere, case.vehicle,
                                                  K.KD_CORRECTED, True, case.xi0,
                                                  case.dxi0_ds, forced=True)
        return cols, k0, k1

    fast = run()
    for module, names in ((wkb_compiled, ('_coefficients_and_normal_form', '_coefficients',
                                          '_normal_form', '_integrals', '_fit', '_bounds')),
                          (curvature, ('_forced_steps', '_forced_recursion',
                                       '_forced_bounds'))):
        for name in names:
            monkeypatch.setattr(module, name, getattr(module, name).py_func)
    slow = run()
    assert slow[1] == pytest.approx(fast[1], rel=1e-12)
    assert np.array_equal(slow[0]['forced_flag'], fast[0]['forced_flag'])
    for key in ('upper', 'lower', 'forced', 'delta', 'critical_density', 'nutation_rate'):
        a, b = slow[0][key], fast[0][key]
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.nanmax(np.abs(b)),
                                   err_msg=key)
    assert np.array_equal(slow[0]['regime'], fast[0]['regime'])
