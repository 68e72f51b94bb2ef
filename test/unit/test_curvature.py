# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The path's curvature as a forcing of Eq. 3 (theory/curvature.py, docs/curvature.md).

The forced response by variation of parameters on the WKB modes against the numerical
solution of the forced Eq. 3 (reference.solve_numerical with forcing_at), its
quasi-steady limit (the yaw of repose), the exact step of the recursion, and the
engines that carry it (the batch engine against its numpy oracle, the forecast). The full coast to
apogee, through the non-oscillatory end, is in test/acceptance/test_curvature_reference.py.
"""

import math

import numpy as np
import pytest
import wkb_oracle as oracle
import yaml

from yaw_predictor.flight.case import case_from_mapping, default_case_path, sample_distances
from yaw_predictor.prediction import forecast as F
from yaw_predictor.prediction.batch import predict
from yaw_predictor.prediction.streaming import StreamingPredictor
from yaw_predictor.theory import curvature, wkb, wkb_compiled
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory.coefficients import coefficient_function, sample_path
from yaw_predictor.theory.reference import solve_numerical


def _case(gravity=True, **trajectory):
    data = yaml.safe_load(default_case_path().read_text())
    data['trajectory'].update(trajectory)
    data['output'].update(points=300, until_altitude=40000.0)
    data['theory'] = {'gravity_damping': gravity}
    return case_from_mapping(data, default_case_path().parent)


@pytest.fixture(scope='module')
def forced_case():
    case = _case()
    s = sample_distances(case)
    c = sample_path(case.path, case.vehicle, case.atmosphere, s, with_gravity=True)
    # The product's forced response (the batch engine's stages), against the references.
    r = wkb.evaluate(c, case.xi0, case.dxi0_ds, forcing=case.vehicle)
    return case, s, c, r, r.forced


def test_phi_functions_series_and_closed_form_agree():
    """The Taylor branch (|z| < 0.2) meets the closed forms, and both are right."""
    mp = pytest.importorskip('mpmath')
    z = np.array([1e-7 + 0j, 0.1j, -0.15 + 0.1j, 0.199, 0.201j, 3 + 40j, -5j])
    ez, p1, p2 = K.phi_functions(z)
    with mp.workdps(40):
        for zi, e, a, b in zip(z, ez, p1, p2):
            w = mp.mpc(zi.real, zi.imag)
            e0 = complex(mp.exp(w))
            e1 = complex((mp.exp(w) - 1) / w)
            e2 = complex((mp.exp(w) * (w - 1) + 1) / w ** 2)
            assert abs(e - e0) <= 1e-15 * abs(e0)
            assert abs(a - e1) <= 1e-14 * abs(e1)
            assert abs(b - e2) <= 1e-14 * abs(e2)


def test_phi_functions_compiled_branch_equals_the_arrays():
    """The compiled form (one branch evaluated) gives the array form's values, to rounding."""
    numba = pytest.importorskip('numba')
    z = np.array([1e-7 + 0j, 0.1j, -0.15 + 0.1j, 0.199, 0.2, 0.201j, 3 + 40j, -5j])

    @numba.njit
    def each(z, out):
        for i in range(z.shape[0]):
            out[0, i], out[1, i], out[2, i] = K.phi_functions(z[i])

    out = np.empty((3, len(z)), complex)
    each(z, out)
    np.testing.assert_allclose(out, np.array(K.phi_functions(z)), rtol=1e-15, atol=0.0)


def test_forced_step_is_exact_over_many_cycles():
    """One step spanning ~6 cycles equals the integral of exp(L(S) - L(s)) g(s)."""
    h, z, g0, g1, a0 = 500.0, -0.3 + 40.0j, 1.0 + 2.0j, -0.5 + 1.0j, 0.2 - 0.1j
    t = np.linspace(0.0, h, 400001)
    integrand = np.exp(z * (1.0 - t / h)) * (g0 + (g1 - g0) * t / h)
    ref = np.exp(z) * a0 + np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(t))
    assert abs(K.forced_step(a0, z, g0, g1, h) - ref) < 1e-8 * abs(ref)


def test_forced_response_matches_the_forced_equation(forced_case):
    """Variation of parameters on the WKB modes = solve_ivp of the forced Eq. 3."""
    case, s, c, r, fr = forced_case
    at = coefficient_function(case.path, case.vehicle, case.atmosphere, with_gravity=True)
    fa = curvature.forcing_function(case.path, case.vehicle, case.atmosphere)
    xf, _ = solve_numerical(s, at, 0j, 0j, forcing_at=fa, scale=1e-5, rtol=1e-8)
    assert not fr.flag.any()
    beyond = s > 1000.0
    err = np.abs(fr.xi - xf)[beyond] / np.abs(xf)[beyond]
    # The WKB modes' own accuracy (|delta| stays near 1e-3 to 40 km).
    assert np.max(err) < 1e-3
    assert np.max(np.abs(xf)) > 1e-5   # a response worth comparing


def test_quasi_steady_limit_is_the_yaw_of_repose(forced_case):
    """Where the forcing is slow against the modal rates xi_f -> f / Q."""
    _, _, c, _, fr = forced_case
    sel = (c.altitude > 25e3) & (c.altitude < 40e3)
    rel = np.abs(fr.xi[sel] - fr.repose[sel]) / np.abs(fr.repose[sel])
    assert np.max(rel) < 0.05


@pytest.mark.parametrize('roll_rate0', [0.0, 300.0])
def test_repose_direction(roll_rate0):
    """
    No spin: the body lags the downward turn in the trajectory plane (alpha > 0, nose up).

    Fast spin (48 Hz): the classical yaw of repose, across the plane (f ~ G Omega real,
    Q ~ -rho M > 0, so beta > 0) where G Omega / (rho M) has outgrown the in-plane lag
    h_q Omega / M, which does not change with the density (above about 20 km here).
    """
    case = _case(roll_rate0=roll_rate0)
    s = sample_distances(case)
    c = sample_path(case.path, case.vehicle, case.atmosphere, s, with_gravity=True)
    rep = K.repose_yaw(oracle.forcing(c, case.vehicle), c.density, c.M, c.T, c.G)
    sel = (c.altitude > 20e3) & (c.altitude < 40e3)
    if roll_rate0 == 0.0:
        assert np.all(rep[sel].imag > 0) and np.all(rep[sel].real == 0)
    else:
        assert np.all(rep[sel].real > 3 * np.abs(rep[sel].imag))


def test_curvature_forcing_on_the_coast_is_g_cos_gamma_over_v2():
    """Omega = g cos(gamma) / V^2 from the coast's gravity turn (inertial rate)."""
    h, v, gam = 30000.0, 900.0, math.radians(70.0)
    cg = math.cos(gam)
    omega = K.path_turn_rate(K.gravity_turn(h, v, cg), h, cg)
    assert omega == pytest.approx(K.gravity(h) * cg / v ** 2, rel=1e-12)


def test_closed_form_omega_rate_is_the_derivative_along_the_flown_coast():
    """
    kernels.coast_turn_rate_ds (the streaming engine's Omega') against differences.

    The reference: Omega = g cos(gamma) / V^2 along the coast that BallisticCoast
    integrates (solve_ivp, drag with CD over Mach, inverse-square gravity), differenced
    by np.gradient on a fine grid in S; the closed form uses only the local state and
    V'/V = -rho (A/2m) CD + pg, so a sign or a factor of 2 in any of its three terms
    shows here.
    """
    case = _case()
    s = np.linspace(0.0, case.path.s_end, 20001)
    st = case.path.state(s)
    cg, sg = np.cos(st.gamma), np.sin(st.gamma)
    omega = K.path_turn_rate(K.gravity_turn(st.altitude, st.speed, cg), st.altitude, cg)
    ref = np.gradient(omega, s, edge_order=2)
    mass_props, aero = case.vehicle.pack()
    rho, _, _, sound = case.atmosphere.at(st.altitude)
    cd = K.aero_at(st.speed / sound, aero)[1]
    drag = K.half_area_per_mass(mass_props)
    dlnv = K.coast_speed_log_rate(rho, cd, drag, K.gravity_damping(st.altitude, st.speed, sg))
    got = K.coast_turn_rate_ds(st.altitude, st.speed, sg, cg, dlnv)
    inner = slice(10, -10)
    err = np.abs(got - ref)[inner] / np.max(np.abs(ref))
    assert err.max() < 1e-4, err.max()
    # V'/V of the coast itself, differenced, is the closed form's too.
    dv = np.gradient(np.log(st.speed), s, edge_order=2)
    assert np.max(np.abs(dlnv - dv)[inner]) < 1e-4 * np.max(np.abs(dv))


def test_batch_engines_agree_and_no_forcing_without_gravity():
    case = _case()
    a, sa = predict(case)
    b, sb = oracle.predict(case)
    assert sa['path_curvature_forcing'] and sb['path_curvature_forcing']
    for key in ('yaw_forced_rad', 'yaw_upper_rad', 'yaw_lower_rad', 'beta_rad', 'alpha_rad',
                'nutation_amp_rad'):
        assert np.allclose(a[key], b[key], rtol=1e-9, atol=1e-15), key
    assert np.max(a['yaw_forced_rad']) > 0
    assert np.all(a['yaw_upper_rad'] >= a['yaw_lower_rad'])
    off, so = predict(_case(gravity=False))
    assert not so['path_curvature_forcing']
    assert np.all(off['yaw_forced_rad'] == 0.0) and np.all(off['forced_flag'] == 0)


def test_compiled_forced_stages_equal_the_numpy_engine():
    """
    The compiled engine's forced response (its own stages) is the numpy oracle's.

    To apogee, through the flagged non-oscillatory end (the numerical steps), on one
    and on two threads (the shares' seam in the mode log steps): the forced columns to
    1e-9 of their scale, the flags identical, and the two thread counts bit for bit.
    """
    data = yaml.safe_load(default_case_path().read_text())
    data['output'].update(points=1500)
    data['theory'] = {'gravity_damping': True}
    case = case_from_mapping(data, default_case_path().parent)
    b, _ = oracle.predict(case, with_confidence=False)
    runs = []
    for threads in (1, 2):
        wkb_compiled.THREADS = threads
        try:
            runs.append(predict(case, with_confidence=False)[0])
        finally:
            wkb_compiled.THREADS = None
    a = runs[0]
    assert 0 < np.sum(a['forced_flag']) < len(a['forced_flag'])
    assert np.array_equal(a['forced_flag'], b['forced_flag'])
    for key in ('yaw_forced_rad', 'yaw_upper_rad', 'yaw_lower_rad', 'beta_rad', 'alpha_rad',
                'nutation_amp_rad', 'precession_amp_rad', 'yaw_upper_free_rad'):
        scale = np.max(np.abs(b[key]))
        assert scale > 0, key
        assert np.max(np.abs(a[key] - b[key])) <= 1e-9 * scale, key
        assert np.array_equal(runs[1][key], a[key]), key


def test_forecast_carries_the_forced_bounds_as_the_batch(make_flight):
    """The forecast from 5 s continues arms + forced response like predict()."""
    case = _case()
    flight = make_flight(case.path, 100.0, 5.0)
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                            initial_yaw_rate=case.xi_rate0, gravity_damping=True)
    for i in range(len(flight)):
        sp.update(*flight.sample(i))
    cols, _ = predict(case)
    fc = F.forecast(case.vehicle, case.atmosphere, sp.state(), sp.arms(), sp.rho_max,
                    gravity_damping=True, until_altitude=40000.0)
    assert fc.forced is not None and np.max(fc.forced) > 0
    ref = np.interp(fc.path.time, cols['time_s'], cols['yaw_upper_rad'])
    inside = fc.path.altitude < 39000.0
    assert np.max(np.abs(fc.upper - ref)[inside] / ref[inside]) < 1e-2


def test_replay_with_path_curvature_is_predict_on_the_flown_path():
    """
    Replay (analysis/flown_path.py's path, no yaw_measured) = predict() with the forcing.

    Both from the case's initial yaw at the first sample; the replay rebuilds the path
    from the simulated topics (linear interpolation), predict() from the coast itself.
    """
    from yaw_predictor.analysis.replay.offline import predict_flight
    from yaw_predictor.flight.simulation import simulate
    case = _case()
    series = {k: v for k, v in simulate(case).series.items() if k != 'yaw_measured'}
    cols, summary = predict(case)
    on = predict_flight(series, case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                        initial_yaw_rate=case.xi_rate0, bound_confidence=None,
                        path_curvature=True)
    off = predict_flight(series, case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                         initial_yaw_rate=case.xi_rate0, bound_confidence=None,
                         path_curvature=False)
    assert on.fit['path_curvature']['peak_forced_rad'] == pytest.approx(
        summary['peak_forced_rad'], rel=0.02)
    late = on.time > 20.0
    ref = np.interp(on.time, cols['time_s'], cols['yaw_upper_rad'])
    assert np.max(np.abs(on.upper - ref)[late] / ref[late]) < 0.01
    free = np.interp(off.time, cols['time_s'], cols['yaw_upper_free_rad'])
    assert np.max(np.abs(off.upper - free)[late] / free[late]) < 0.01
    assert np.max(on.upper[late] / off.upper[late]) > 1.05   # the forcing shows by 40 km
