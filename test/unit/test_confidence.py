# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Bounds at a stated confidence (predict.confidence): the parts, and whether p is honest.

Honest: where the errors are drawn from the stated uncertainty, the true envelope lies
below the upper bound at p (and above the lower one) in a fraction p of the draws, not
far more (a band too wide says nothing) and not less. The truths here are exact for
their part (the fit's noise; the WKB motion of a vehicle drawn from the uncertainty
block); test/acceptance/test_confidence_honest.py flies the whole chain in the
reference simulator.
"""

import copy
from dataclasses import replace

import numpy as np
import pytest

from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.vehicle import load_yaml, vehicle_from_mapping
from yaw_predictor.prediction import confidence
from yaw_predictor.prediction.batch import predict

UNCERTAINTY = {'CM_alpha': {'rel': 0.05}, 'CMq_plus_CMalphadot': {'rel': 0.1},
               'CMp_alpha': 0.5, 'transverse_inertia': {'rel': 0.03}}


def _vehicle_mapping(block=None):
    data = load_yaml(default_case_path().parent / 'sounding_rocket_9in.yaml')
    if block is not None:
        data['uncertainty'] = block
    return data


def _case_mapping(until=40000.0, points=600, **output):
    data = load_yaml(default_case_path())
    data.pop('dispersion', None)
    data['vehicle'] = _vehicle_mapping(UNCERTAINTY)
    data['output'] = {'until_altitude': until, 'points': points, **output}
    return data


@pytest.mark.parametrize('block, key', [
    ({'CM_alpah': 0.1}, 'uncertainty: unknown key'),
    ({'CD': -0.1}, 'uncertainty.CD'),
    ({'CD': {'rel': 'ten'}}, 'uncertainty.CD.rel'),
    ({'CD': {'abs': 0.1}}, 'uncertainty.CD'),
    ({'CD': float('nan')}, 'uncertainty.CD'),
    ({'mass': 250.0}, 'uncertainty.mass'),
    ({'transverse_inertia': {'rel': 1.0}}, 'uncertainty.transverse_inertia'),
    ([0.1], 'uncertainty: expected a mapping'),
])
def test_bad_uncertainty_block_is_refused_naming_the_key(block, key):
    with pytest.raises(InputError, match=key):
        vehicle_from_mapping(_vehicle_mapping(block))


def test_uncertainty_block_shifts_the_vehicle():
    v = vehicle_from_mapping(_vehicle_mapping({'CM_alpha': {'rel': 0.1}, 'mass': 2.0,
                                               'CMp_alpha': 0.5, 'CD': 0}))
    assert confidence.uncertain_keys(v) == ('CM_alpha', 'CMp_alpha', 'mass')   # 0: none
    cma = v.aero['CM_alpha']
    assert v.shifted('CM_alpha', -1.0).aero['CM_alpha'].value == pytest.approx(0.9 * cma.value)
    assert v.shifted('CMp_alpha', 2.0).aero['CMp_alpha'].value == pytest.approx(
        v.aero['CMp_alpha'].value + 1.0)
    assert v.shifted('mass', 1.0).mass == v.mass + 2.0
    assert v.shifted('mass', 1.0).uncertainty == v.uncertainty


def test_case_options_are_validated():
    base = default_case_path().parent
    case = case_from_mapping(_case_mapping(), base)
    assert case.bound_confidence == 0.95 and case.model_error == confidence.MODEL_ERROR
    for section, key, bad in (('output', 'bound_confidence', 1.0),
                              ('output', 'bound_confidence', 'high'),
                              ('theory', 'model_error', -0.1)):
        data = _case_mapping()
        data.setdefault(section, {})[key] = bad
        with pytest.raises(InputError, match=f'{section}.{key}'):
            case_from_mapping(data, base)


def test_fit_variance_is_that_of_the_fitted_amplitudes():
    """(a): over noise draws, var U from the covariance matches, and U_p covers p."""
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 2.0, 201)          # the fit window, 100 Hz
    xn = np.exp((-0.3 + 12.0j) * t)
    xp = np.exp((-0.1 - 2.0j) * t)
    a = np.stack([xn, xp], axis=1)
    k_true = np.array([0.01 + 0.004j, -0.006j])
    e_n, e_p = abs(np.exp(-0.3 * 3.0)), abs(np.exp(-0.1 * 3.0))   # 1 s after the window
    u_true = abs(k_true[0]) * e_n + abs(k_true[1]) * e_p
    l_true = abs(abs(k_true[0]) * e_n - abs(k_true[1]) * e_p)
    sigma = 2e-3
    draws, var_u, hit_u, hit_l = [], [], 0, 0
    for _ in range(2000):
        y = a @ k_true + sigma * (rng.standard_normal(len(t)) + 1j * rng.standard_normal(len(t)))
        k, *_ = np.linalg.lstsq(a, y, rcond=None)
        cov = confidence.least_squares_covariance(a, y - a @ k)
        vu, vl = confidence.fit_variance(cov, k[0], k[1], e_n, e_p)
        u, lo = abs(k[0]) * e_n + abs(k[1]) * e_p, abs(abs(k[0]) * e_n - abs(k[1]) * e_p)
        lo_p, up_p = confidence.combine(u, lo, 0.0, 0.9, vu, vl, model_error=0.0)
        draws.append(u)
        var_u.append(vu)
        hit_u += u_true <= up_p
        hit_l += l_true >= lo_p
    assert np.mean(var_u) == pytest.approx(np.var(draws), rel=0.1)
    assert hit_u / 2000 == pytest.approx(0.9, abs=0.025)
    assert hit_l / 2000 == pytest.approx(0.9, abs=0.025)


@pytest.fixture(scope='module')
def drawn_truths():
    """Return the WKB bounds of 80 vehicles drawn from the uncertainty block, on one path."""
    case = case_from_mapping(_case_mapping(), default_case_path().parent)
    rng = np.random.default_rng(11)
    ups, los = [], []
    for _ in range(80):
        v = case.vehicle
        for key in confidence.uncertain_keys(v):
            v = v.shifted(key, rng.standard_normal())
        cols, _ = predict(replace(case, vehicle=v), with_confidence=False)
        ups.append(cols['yaw_upper_rad'])
        los.append(cols['yaw_lower_rad'])
    return case, np.array(ups), np.array(los)


@pytest.mark.parametrize('p', [0.8, 0.95])
def test_coefficient_uncertainty_covers_p_of_the_drawn_vehicles(drawn_truths, p):
    """(c): the fraction of drawn vehicles whose envelope the band holds is close to p."""
    case, ups, los = drawn_truths
    cols, summary = predict(replace(case, bound_confidence=p, model_error=0.0))
    assert summary['bound_confidence'] == p
    later = cols['s_m'] > 0.1 * cols['s_m'][-1]     # the spread grows from 0 at the start
    up_p, lo_p = cols['yaw_upper_conf_rad'][later], cols['yaw_lower_conf_rad'][later]
    cover_u = np.mean(ups[:, later] <= up_p)
    cover_l = np.mean(los[:, later] >= lo_p)
    assert cover_u == pytest.approx(p, abs=0.08), cover_u
    assert cover_l >= p - 0.08, cover_l
    # The nominal bound alone covers about half of them: the band is what makes it a bound.
    assert np.mean(ups[:, later] <= cols['yaw_upper_rad'][later]) < 0.75


def test_model_error_widens_by_its_quantile():
    """(d): with nothing else uncertain the band is U exp(z m) (and L - z m U)."""
    data = _case_mapping()
    data['vehicle'] = _vehicle_mapping()
    case = case_from_mapping(data, default_case_path().parent)
    cols, _ = predict(case)
    z = confidence.z_value(0.95)
    ratio = cols['yaw_upper_conf_rad'] / cols['yaw_upper_rad']
    expect = np.exp(z * confidence.MODEL_ERROR) * (
        1.0 + confidence.WKB_ERROR_FACTOR * cols['wkb_delta_max'])
    assert ratio == pytest.approx(expect, rel=1e-12)
    assert np.all(cols['yaw_lower_conf_rad'] <= cols['yaw_lower_rad'])


def test_identify_block_round_trips_through_the_vehicle_file():
    """The block identify writes is a valid vehicle file's, one sigma of D through CMq."""
    from yaw_predictor.analysis.identify import IdentifyResult
    prior = vehicle_from_mapping(_vehicle_mapping({'CD': {'rel': 0.05}}))
    mach = 3.0
    ref = prior.parameters(mach, 0.0, 1.0)
    res = IdentifyResult(
        names=('D', 'M'), values={'D': float(ref.D) * 1.1, 'M': float(ref.M)},
        sigma={'D': 0.02 * abs(float(ref.D)), 'M': 0.01 * abs(float(ref.M))},
        scale={'D': 1.1, 'M': 1.0}, scale_sigma={'D': 0.02, 'M': 0.01},
        prior={'D': float(ref.D), 'M': float(ref.M)}, covariance=np.eye(2),
        correlation=np.eye(2), reference_mach=mach, residual_rms=0.0, noise_rms=0.0,
        cycles=5.0, samples=100, xi0=0j, dxi0_ds=0j, time=None, measured=None,
        fitted=None, prior_fitted=None, altitude=None, vehicle=prior)
    mapping = copy.deepcopy(res.vehicle_mapping())
    v = vehicle_from_mapping(mapping)
    assert v.sigma('CD') == ('rel', 0.05)                  # the prior's, kept
    assert v.sigma('CM_alpha') == ('rel', 0.01)
    assert 'CMp_alpha' not in v.uncertainty               # T not fitted
    d0 = float(v.parameters(mach, 0.0, 1.0).D)
    d1 = float(v.shifted('CMq_plus_CMalphadot', 1.0).parameters(mach, 0.0, 1.0).D)
    assert abs(d1 - d0) == pytest.approx(res.sigma['D'], rel=1e-3)


def test_a_zero_bound_stays_finite_at_any_confidence():
    # A bound of exactly 0 (no disturbance, no forcing) with and without variance: the
    # bounds at p are finite (the node must never publish NaN), 0 where nothing spreads.
    C = confidence
    upper = np.array([0.0, 0.0, 1e-3])
    lower = np.zeros(3)
    for var in (0.0, np.array([0.0, 1e-10, 1e-10])):
        lo, up = C.combine(upper, lower, np.zeros(3), 0.95, var_upper=var, var_lower=var)
        assert np.all(np.isfinite(lo)) and np.all(np.isfinite(up))
        assert up[0] == 0.0 and up[2] > 1e-3


def test_forecast_band_widens_with_the_time_ahead_by_the_forced_share():
    """(e): the forced share's drift, 0 now, FORECAST_DRIFT per second ahead (1-sigma)."""
    from types import SimpleNamespace

    C = confidence
    ttg = np.array([0.0, 10.0, 20.0, 40.0])
    upper, lower = np.full(4, 0.01), np.full(4, 0.004)
    forced = np.array([0.0, 0.005, 0.01, 0.01])
    up_p, up_m = C.forced_drift(SimpleNamespace(upper=upper, lower=lower, forced=forced,
                                                time_to_go=ttg))[0::2]
    lo_c, up_c = C.combine(upper, lower, np.zeros(4), 0.95, shifted=[
        C.forced_drift(SimpleNamespace(upper=upper, lower=lower, forced=forced, time_to_go=ttg))],
        model_error=0.0)
    z = C.z_value(0.95)
    sigma = C.FORECAST_DRIFT * ttg * forced
    assert up_c == pytest.approx(upper * np.exp(z * sigma / upper), rel=1e-12)
    assert lo_c == pytest.approx(np.maximum(lower - z * sigma, 0.0), rel=1e-12, abs=1e-15)
    assert up_c[0] == upper[0] and np.all(np.diff(up_c) >= 0.0)
    assert np.all(up_p >= upper) and np.all(up_m <= upper)
