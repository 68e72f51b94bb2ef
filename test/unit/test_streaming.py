# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The streaming predictor and the forecast (pure layer) against the batch library.

The key check: a ballistic coast fed sample by sample at 100 Hz reproduces
predict() / wkb.evaluate of the same flight, and the exact modes (the numerical
solution of Eq. 3) where the WKB error is small.
"""

from functools import partial
import math

import numpy as np
import pytest

from yaw_predictor.environment.atmosphere import ExponentialAtmosphere, us76
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.trajectory import BallisticCoast
from yaw_predictor.flight.vehicle import load_yaml, vehicle_from_mapping
from yaw_predictor.prediction.batch import predict
from yaw_predictor.prediction.forecast import forecast, propagate
from yaw_predictor.prediction.fusion import InputFusion
from yaw_predictor.prediction.streaming import physical_root_scalar, StreamingPredictor
from yaw_predictor.theory import critical, wkb
from yaw_predictor.theory.coefficients import sample_path

# Streaming (trapezoid, chain-rule dF/dS, 100 Hz samples) vs batch (4th-order
# quadrature, 2000 points in S, interpolated to the sample times): measured 1.8e-4
# (upper) and 3e-4 (precession rate, near apogee where it tends to 0).
BOUND_RTOL = 1e-3
RATE_RTOL = 1e-3


def run(predictor, flight, stop=None):
    out = []
    for i in range(len(flight) if stop is None else stop):
        e = predictor.update(*flight.sample(i))
        assert e is not None
        out.append(e)
    return out


def column(estimates, name):
    return np.array([np.nan if getattr(e, name) is None else getattr(e, name)
                     for e in estimates])


@pytest.fixture(scope='module')
def streamed(default_case, default_flight):
    sp = StreamingPredictor(default_case.vehicle, default_case.atmosphere,
                            initial_yaw=default_case.xi0,
                            initial_yaw_rate=default_case.xi_rate0)
    return sp, run(sp, default_flight)


def test_streaming_reproduces_batch_predict(default_case, default_batch, streamed):
    cols, summary = default_batch
    sp, est = streamed
    t = column(est, 't')
    assert t[-1] > 130.0   # the whole coast, to apogee
    for name, col in (('upper', 'yaw_upper_rad'), ('lower', 'yaw_lower_rad'),
                      ('nutation_rate', 'nutation_rate_rad_s'),
                      ('precession_rate', 'precession_rate_rad_s')):
        ours = column(est, name)
        ref = np.interp(t, cols['time_s'], cols[col])
        scale = (np.interp(t, cols['time_s'], cols['yaw_upper_rad']) if name == 'lower'
                 else np.abs(ref))
        tol = BOUND_RTOL if name in ('upper', 'lower') else RATE_RTOL
        err = np.abs(ours - ref) / scale
        assert err.max() < tol, (name, err.max(), t[np.argmax(err)])
    # S from the trapezoid rule on speed over time.
    assert column(est, 's')[-1] == pytest.approx(cols['s_m'][-1], rel=1e-4)
    # Critical density: the same local root (batch rows interpolated linearly, which
    # is what the 2e-3 covers: 6e-4 measured where the us76 slope bends).
    rc = column(est, 'critical_density')
    rb = np.interp(t, cols['time_s'], cols['critical_density_kg_m3'])
    both = np.isfinite(rc) & np.isfinite(rb)
    assert both.mean() > 0.99
    assert np.max(np.abs(rc[both] - rb[both]) / rb[both]) < 2e-3
    # Regime: the same except within a sample or two of its changes.
    i = np.clip(np.searchsorted(cols['time_s'], t), 0, len(cols['time_s']) - 1)
    agree = np.array([e.regime for e in est]) == cols['regime'][i]
    assert agree.mean() > 0.995
    # The running max of |delta|: the node evaluates Eq. 28 in its local form (k, k'
    # from the atmosphere model, wkb.local_delta), as the offline replay does; against
    # the batch local form on the same path it agrees within 10 % (0.5 % measured) on its plateaus
    # while it is small (the steps, where |delta| rises near the us76 layer changes,
    # fall a sample or two apart).
    c = sample_path(default_case.path, default_case.vehicle, default_case.atmosphere,
                    cols['s_m'])
    local = wkb.evaluate(c, default_case.xi0, default_case.dxi0_ds, motion=False,
                         delta='local')
    dm = column(est, 'delta_max')
    ref_at = partial(np.interp, xp=cols['time_s'], fp=local.delta_max)
    dm_ref = ref_at(t)
    plateau = (ref_at(t - 0.5) == ref_at(t + 0.5)) & (dm_ref > 1e-5) & (dm_ref < 0.1)
    assert plateau.sum() > 3000
    assert np.max(np.abs(dm[plateau] - dm_ref[plateau]) / dm_ref[plateau]) < 0.1
    assert all(e.finite for e in est)


def test_streaming_against_the_numerical_solution(make_flight):
    """Where max |delta| stays small (to 40 km), the bounds are those of the exact modes."""
    data = load_yaml(default_case_path())
    data['output'] = {'until_altitude': 40000.0, 'points': 600}
    data['theory'] = {'gravity_damping': False}   # the paper's Eq. 3, the streaming default
    case = case_from_mapping(data, default_case_path().parent)
    exact, _ = predict(case, 'exact')
    assert exact['wkb_delta_max'][-1] < 2e-3
    flight = make_flight(case.path, 100.0)
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0)
    est = run(sp, flight)
    t = column(est, 't')
    up = np.interp(t, exact['time_s'], exact['yaw_upper_rad'])
    lo = np.interp(t, exact['time_s'], exact['yaw_lower_rad'])
    # physics.md: WKB within ~1 % of the numerical solution up to 40 km.
    assert np.max(np.abs(column(est, 'upper') - up) / up) < 0.01
    assert np.max(np.abs(column(est, 'lower') - lo) / up) < 0.01


def test_lookups_match_the_vectorised_models(default_case, make_flight):
    """Density, Mach and Eq. 4 (through pitch frequency and damping) per sample."""
    veh = default_case.vehicle
    for atm in (us76(), ExponentialAtmosphere(1.1, 7100.0, 310.0)):
        path = BallisticCoast(veh, atm, 2000.0, 1600.0, math.radians(70.0), 15.0)
        flight = make_flight(path, 20.0)
        est = run(StreamingPredictor(veh, atm), flight)
        h, speed = flight.altitude, column(est, 'speed')
        np.testing.assert_allclose(column(est, 'density'), atm.density(h), rtol=1e-12)
        np.testing.assert_allclose(column(est, 'k'),
                                   -atm.log_density_slope(h) * np.sin(flight.gamma),
                                   rtol=1e-9, atol=1e-15)
        mach = column(est, 'mach')
        np.testing.assert_allclose(mach, speed / atm.speed_of_sound(h), rtol=1e-12)
        par = veh.parameters(mach, flight.roll_rate, speed)
        rho = atm.density(h)
        wp = np.sqrt(-rho * par.M)
        np.testing.assert_allclose(column(est, 'pitch_frequency'), wp * speed, rtol=1e-12)
        np.testing.assert_allclose(column(est, 'damping_ratio'), rho * par.D / (2 * wp),
                                   rtol=1e-12)
        assert np.ptp(mach) > 1.0   # the Mach tables are crossed


def test_physical_root_scalar_matches_critical():
    rng = np.random.default_rng(2)
    n = 3000
    k = rng.uniform(-3e-4, 3e-4, n)
    D = rng.choice([-1.0, 1.0], n) * 10 ** rng.uniform(-4, -2, n)
    M = rng.choice([-1.0, 1.0], n) * 10 ** rng.uniform(-5, -3, n)
    G = rng.uniform(-2e-4, 2e-4, n) * (rng.uniform(size=n) > 0.2)
    T = rng.uniform(-1e-3, 1e-3, n)
    rmax = 10 ** rng.uniform(-3, 1, n)
    for printed in (False, True):
        ref = critical.physical_root(k, D, M, G, T, rho_max=rmax, printed=printed)
        got = np.array([physical_root_scalar(*a, printed=printed)
                        for a in zip(k, D, M, G, T, rmax)])
        assert np.array_equal(np.isnan(ref), np.isnan(got))
        ok = np.isfinite(ref)
        assert ok.sum() > 300
        np.testing.assert_allclose(got[ok], ref[ok], rtol=1e-12)


def _path_check(vehicle, atm, path, make_flight, rate=100.0, tol=2e-3):
    """Stream a path and compare with wkb.evaluate on the same samples."""
    flight = make_flight(path, rate)
    sp = StreamingPredictor(vehicle, atm, initial_yaw=0.03j)
    est = run(sp, flight)
    c = sample_path(path, vehicle, atm, flight.s)
    r = wkb.evaluate(c, 0.03j, 0.0)
    up = column(est, 'upper')
    assert np.all(np.isfinite(up)) and all(e.finite for e in est)
    np.testing.assert_allclose(up, r.upper, rtol=tol)
    np.testing.assert_allclose(column(est, 'nutation_rate'), r.nutation_rate * c.speed,
                               rtol=tol)
    return est, c, r


def test_descent_has_negative_k_and_matches_batch(default_case, make_flight):
    """Descending (gamma < 0): k < 0; bounds as the batch theory; no critical density."""
    veh, atm = default_case.vehicle, us76()
    path = BallisticCoast(veh, atm, 40000.0, 1200.0, math.radians(-40.0), 15.0)
    est, c, r = _path_check(veh, atm, path, make_flight)
    assert np.all(column(est, 'k') < 0)
    # Descending into denser air the envelope converges and no density is critical.
    assert {e.regime for e in est[50:]} == {'convergent'}
    assert all(e.critical_density is None for e in est)


def test_near_horizontal_flight(default_case, make_flight):
    """Fly a shallow coast to apogee: gamma -> 0, k -> 0 is not singular."""
    veh, atm = default_case.vehicle, us76()
    path = BallisticCoast(veh, atm, 20000.0, 900.0, math.radians(3.0), 15.0)
    est, c, r = _path_check(veh, atm, path, make_flight)
    assert abs(est[-1].k) < 1e-6
    assert abs(est[-1].gamma) < 1e-3


def test_vacuum_limits(default_case):
    """No air: nutation -> G V, precession -> 0, bounds frozen, no critical density."""
    veh = default_case.vehicle
    atm = ExponentialAtmosphere(1.225, 6700.0)
    sp = StreamingPredictor(veh, atm, initial_yaw=0.02j, nutation_fraction=0.5)
    p, v = 20.0, 1000.0
    G = p / v * veh.axial_inertia / veh.transverse_inertia
    est = [sp.update(i * 0.01, 400e3 + 10.0 * i, 0.0, 0.0, v, p) for i in range(200)]
    e = est[-1]
    assert e.nutation_rate == pytest.approx(G * v, rel=1e-9)
    assert abs(e.precession_rate) < 1e-9
    assert e.upper == pytest.approx(0.02, rel=1e-9)
    assert e.lower == pytest.approx(0.0, abs=1e-12)
    assert e.critical_density is None and e.oscillatory


def test_non_oscillatory_is_flagged_and_finite(default_case):
    """A statically unstable, non-spinning body: Re u^2 < 0, flagged, no NaN."""
    veh = default_case.vehicle.with_aero(CM_alpha=5.0)
    sp = StreamingPredictor(veh, us76(), initial_yaw=0.01j)
    for i in range(100):
        e = sp.update(i * 0.01, 10000.0 + 14.0 * i, 0.0, 0.0, 1400.0, 0.0)
        assert e is not None and e.finite
        assert e.regime == 'non-oscillatory' and not e.oscillatory
    # A non-spinning body in vacuum (rho = 0 exactly): u = 0, the modes coincide.
    sp = StreamingPredictor(default_case.vehicle, ExponentialAtmosphere(), initial_yaw=0.01j)
    e = sp.update(0.0, 1e7, 0.0, 0.0, 1000.0, 0.0)
    assert e.density == 0.0
    assert e.finite and not e.oscillatory and e.regime == 'non-oscillatory'
    assert sp.fit_source.startswith('none')


def test_bad_samples_are_refused_and_leave_the_state_unchanged(default_case,
                                                               default_flight):
    ref = StreamingPredictor(default_case.vehicle, default_case.atmosphere)
    sp = StreamingPredictor(default_case.vehicle, default_case.atmosphere)
    f = default_flight
    bad = {
        5: (math.nan, 9000.0, 100.0, 0.0, 1400.0, 18.0),
        10: (0.2, math.inf, 100.0, 0.0, 1400.0, 18.0),
        15: (0.3, 9000.0, 0.0, 0.0, 0.0, 18.0),
        20: (0.4, 9000.0, 1.0, 0.0, 2.0, 18.0),
        25: (0.0, 9000.0, 100.0, 0.0, 1400.0, 18.0),  # stamp before the previous one
        30: (0.5, 9000.0, 100.0, 0.0, 1400.0, math.nan),
    }
    for i in range(40):
        if i in bad:
            assert sp.update(*bad[i]) is None
            assert sp.last_rejection
        a, b = ref.update(*f.sample(i)), sp.update(*f.sample(i))
        assert a == b
    assert dict(sp.rejected) == {'non-finite': 3, 'speed': 2, 'out-of-order': 1}
    assert sp.samples == ref.samples == 40


def test_initial_disturbance_split():
    veh = vehicle_from_mapping(load_yaml(default_case_path().parent
                                         / 'sounding_rocket_9in.yaml'))
    for f in (0.0, 0.3, 1.0):
        sp = StreamingPredictor(veh, us76(), initial_yaw=0.05j, nutation_fraction=f)
        e = sp.update(0.0, 8000.0, 200.0, 0.0, 1490.0, 18.0)
        assert e.upper == pytest.approx(0.05, rel=1e-12)
        assert e.lower == pytest.approx(abs(2 * f - 1) * 0.05, rel=1e-9, abs=1e-15)
        assert e.nutation_amp == pytest.approx(f * 0.05, rel=1e-9, abs=1e-15)
        (m_n, _), (m_p, _) = sp.arms()
        assert m_n + m_p == pytest.approx(0.05j, rel=1e-12)
    # Changing it afterwards re-fits at the first sample.
    sp.update(0.01, 8014.9, 200.0, 0.0, 1490.0, 18.0)
    sp.set_initial_disturbance(0.05j, nutation_fraction=0.5)
    e = sp.update(0.02, 8029.8, 200.0, 0.0, 1490.0, 18.0)
    assert e.nutation_amp == pytest.approx(e.precession_amp, rel=0.02)


def test_measured_yaw_refit_recovers_the_motion(default_case, default_batch,
                                                default_flight):
    """Measurements of a motion with another start re-fit the modes to it."""
    case = default_case
    other_xi0, other_rate = 0.01 + 0.005j, 0.05j   # rad, rad/s
    c = sample_path(case.path, case.vehicle, case.atmosphere, default_flight.s)
    truth = wkb.evaluate(c, other_xi0, other_rate / c.speed[0])
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0)
    est = []
    for i in range(len(default_flight) // 4):
        e = sp.update(*default_flight.sample(i))
        if 100 <= i < 150:
            reason = sp.measure(e.t, truth.xi[i].real, truth.xi[i].imag, window=0.3)
            assert reason is None or i == 100
        est.append(e)
    assert sp.fit_source == 'measured'
    n = len(est)
    up = column(est, 'upper')
    np.testing.assert_allclose(up[150:], truth.upper[150:n], rtol=2e-3)
    np.testing.assert_allclose(column(est, 'lower')[150:], truth.lower[150:n],
                               atol=2e-3 * truth.upper[150:n].max())
    assert abs(up[50] - truth.upper[50]) > 0.1 * truth.upper[50]  # before the fit: not
    assert sp.measure(est[-1].t + 1.0, 0.0, 0.0) is not None      # too far from the path
    sp.clear_measured()
    assert sp.fit_source == 'initial'


def test_rebuilt_with_another_vehicle_equals_a_fresh_run(default_case, default_flight):
    case = default_case
    other = case.vehicle.with_aero(CM_alpha=-15.0, CMq_plus_CMalphadot=-300.0)
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0)
    fresh = StreamingPredictor(other, case.atmosphere, initial_yaw=case.xi0)
    n = 3000
    run(sp, default_flight, n)
    ref = run(fresh, default_flight, n)[-1]
    new = sp.rebuilt(vehicle=other)
    e = new.estimate
    assert new.vehicle is other and new.samples < n
    assert e.t == ref.t
    # Replayed on 100 m steps instead of ~15 m: the integrals agree closely.
    assert e.upper == pytest.approx(ref.upper, rel=2e-3)
    assert e.nutation_rate == pytest.approx(ref.nutation_rate, rel=1e-6)
    nxt = new.update(*default_flight.sample(n))
    assert nxt.upper == pytest.approx(fresh.update(*default_flight.sample(n)).upper,
                                      rel=2e-3)


def test_fusion_validates_and_fuses():
    f = InputFusion(min_speed=10.0)
    assert not f.advanced() and f.missing() == ['altitude', 'velocity', 'roll_rate']
    assert f.offer('altitude', 0.0, 1000.0) is None
    assert f.offer('velocity', 0.05, (3.0, 4.0, 100.0)) is None
    assert f.offer('roll_rate', 0.1, 10.0) is None
    assert f.advanced()
    t, h, vx, vy, vz, p = f.sample()
    assert (t, vx, vy, vz, p) == (0.1, 3.0, 4.0, 100.0, 10.0)
    assert h == pytest.approx(1000.0 + 100.0 * 0.1)   # carried forward with v_up
    assert not f.advanced()
    assert 'non-finite' in f.offer('altitude', 0.2, math.nan)
    assert 'non-finite' in f.offer('velocity', 0.2, (math.inf, 0.0, 1.0))
    assert 'zero speed' in f.offer('velocity', 0.2, (0.0, 0.0, 0.0))
    assert 'below min_speed' in f.offer('velocity', 0.2, (1.0, 0.0, 1.0))
    assert 'negative speed' in f.offer('velocity', 0.2, (-3.0, -4.0, -100.0))
    assert 'out-of-order' in f.offer('roll_rate', 0.1, 10.0)
    assert 'non-finite stamp' in f.offer('roll_rate', math.nan, 10.0)
    assert f.offer('velocity', 1.5, (-3.0, -4.0, -100.0)) is None   # a second later: ok
    assert sum(f.rejected.values()) == 7
    assert f.rejected[('velocity', 'negative-speed')] == 1
    assert f.stale(1.5, 0.5) == ['altitude', 'roll_rate']
    assert f.ages(2.0)['velocity'] == pytest.approx(0.5)


# -- forecast -----------------------------------------------------------------------

def test_propagate_matches_ballistic_coast(default_case):
    veh, atm = default_case.vehicle, default_case.atmosphere
    for h0, v0, g0, until, reason in ((8000.0, 1500.0, 82.0, 120e3, 'apogee'),
                                      (8000.0, 1500.0, 82.0, 50e3, 'until_altitude'),
                                      (30000.0, 900.0, -30.0, 120e3, 'ground')):
        ref = BallisticCoast(veh, atm, h0, v0, math.radians(g0), 15.0,
                             until_altitude=until)
        p = propagate(veh, atm, 0.0, 0.0, h0, v0, math.radians(g0), 15.0,
                      until_altitude=until)
        assert p.end_reason == reason == ref.end_reason
        assert 20 < len(p.s) < 400
        st = ref.state(p.s)
        # Fixed-step RK4 at ~1 km of altitude per step: ms and m over the coast.
        assert np.max(np.abs(st.time - p.time)) < 0.02
        assert np.max(np.abs(st.altitude - p.altitude)) < 5.0
        assert np.max(np.abs(st.speed - p.speed)) < 0.1
        assert p.s[-1] == pytest.approx(ref.s_end, abs=20.0)
        np.testing.assert_allclose(p.roll_rate, 15.0 * p.speed / v0)


def test_forecast_continues_the_streaming_bounds(default_case, default_batch,
                                                 default_flight):
    """From mid-flight the forecast equals the batch bounds and finds the crossing."""
    cols, summary = default_batch
    case = default_case
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0)
    est = run(sp, default_flight, 500)   # 5 s, 14 km
    fc = forecast(case.vehicle, case.atmosphere, sp.state(), sp.arms(), sp.rho_max)
    assert fc.path.end_reason == 'apogee'
    assert fc.upper[0] == pytest.approx(est[-1].upper, rel=1e-4)
    ref = np.interp(fc.path.time, cols['time_s'], cols['yaw_upper_rad'])
    assert np.max(np.abs(fc.upper - ref) / ref) < 2e-3
    assert fc.peak_upper == pytest.approx(ref.max(), rel=2e-3)
    t_cross_batch = np.interp(summary['critical_altitude_m'], cols['altitude_m'][:1000],
                              cols['time_s'][:1000])
    c = fc.crossing
    assert c is not None and c.upward and c.regime_after == 'divergent'
    assert c.altitude == pytest.approx(summary['critical_altitude_m'], abs=5.0)
    assert c.time == pytest.approx(t_cross_batch, abs=0.01)
    assert c.time_to_go == pytest.approx(t_cross_batch - est[-1].t, abs=0.01)
    w = fc.warning()
    assert w.startswith(f'critical density in {c.time_to_go:.1f} s at 27.6 km')
    assert w.endswith('motion diverges above')
    assert fc.rows().shape == (4, len(fc.upper))
    assert fc.peak_after(1e9) == fc.upper[-1]
    # After the crossing, none ahead.
    for i in range(500, 3000):
        sp.update(*default_flight.sample(i))
    fc2 = forecast(case.vehicle, case.atmosphere, sp.state(), sp.arms(), sp.rho_max)
    assert fc2.crossing is None and fc2.warning() is None
    assert fc2.upper[0] == pytest.approx(sp.estimate.upper, rel=1e-4)


def test_plain_python_step_matches_the_compiled_one(default_case, default_flight,
                                                    monkeypatch):
    """Without numba the same step runs uncompiled on the same kernels: same numbers."""
    from yaw_predictor.prediction import streaming
    case, n = default_case, 400
    compiled = run(StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                                      gravity_damping=True), default_flight, n)
    monkeypatch.setattr(streaming, '_step_c', streaming._step)
    with np.errstate(all='ignore'):
        plain = run(StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                                       gravity_damping=True), default_flight, n)
    for name in ('s', 'upper', 'lower', 'nutation_rate', 'precession_rate', 'growth',
                 'delta_max', 'critical_density', 'pitch_frequency', 'damping_ratio'):
        np.testing.assert_allclose(column(plain, name), column(compiled, name),
                                   rtol=1e-12, err_msg=name)
    assert [e.regime for e in plain] == [e.regime for e in compiled]


def test_extreme_inputs_stay_finite_and_do_not_raise(default_case):
    """A 1e12 m/s sample (a broken fusion) and a measurement after it: no overflow."""
    sp = StreamingPredictor(default_case.vehicle, default_case.atmosphere,
                            initial_yaw=0.01j)
    for i, v in enumerate((1400.0, 1e12, 1e12, 1400.0)):
        e = sp.update(0.01 * i, 10000.0 + 14.0 * i, 0.0, 0.0, v, 18.0)
        assert e is not None and e.finite
        # The fit may be refused, but must not raise, and the state stays finite.
        sp.measure(e.t - 0.05 + 0.001 * i, 1e3, -1e3)
        assert all(math.isfinite(abs(x)) for arm in sp.arms() for x in arm)
    assert sp.estimate.finite


def test_streaming_forced_bounds_are_predicts_on_the_default_coast(make_flight):
    """
    With gravity's damping and the path's curvature, the node's bounds are predict()'s.

    The embedded coast to apogee at 100 Hz against the compiled batch engine's full
    bounds (forced response included): 6e-4 of the bound measured for the upper bound
    and the forced share, 2.6e-3 for the lower (where it is small), outside a second
    about the edge where the modes start to fail (Eq. 28's running max passes 0.1 at
    62 s; the streaming engine's local form of Eq. 28 crosses it a few samples sooner).
    The forced share is most of the bound near apogee, so this could not pass with the
    free motion alone.
    """
    from yaw_predictor.flight.case import load_case
    case = load_case(default_case_path())
    assert case.gravity_damping
    cols, _ = predict(case)
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=case.xi0,
                            initial_yaw_rate=case.xi_rate0, gravity_damping=True,
                            path_curvature=True)
    est = run(sp, make_flight(case.path, 100.0))
    t = column(est, 't')
    edge = cols['time_s'][np.argmax(cols['forced_flag'])]
    away = np.abs(t - edge) > 1.0
    for name, col in (('upper', 'yaw_upper_rad'), ('lower', 'yaw_lower_rad'),
                      ('forced', 'yaw_forced_rad')):
        ref = np.interp(t, cols['time_s'], cols[col])
        scale = np.interp(t, cols['time_s'], cols['yaw_upper_rad'])
        err = np.abs(column(est, name) - ref)[away] / scale[away]
        assert err.max() < (5e-3 if name == 'lower' else 2e-3), (name, err.max())
    share = column(est, 'forced') / column(est, 'upper')
    assert share[-1] > 0.9
    flag = np.array([e.forced_flag for e in est])
    assert flag[t > edge + 1.0].all() and not flag[t < edge - 1.0].any()


def test_measured_yaw_fit_takes_the_forced_response_off(make_flight):
    """
    Fitted to a forced truth, the free modes plus the carried forced response are it.

    The truth: the forced Eq. 3 integrated numerically (simulation.true_yaw), fed as
    yaw_measured over 30-32 s (the forced share about as large as the yaw); the node's
    motion 8 s later, m_n + m_p + xi_f, is compared with the truth there: 1.5e-6 rad
    measured (0.25 % of the yaw); without taking xi_f off the measurements the free modes
    absorb it and the motion is off by 1.7e-4.
    """
    from yaw_predictor.flight.case import load_case
    from yaw_predictor.flight.simulation import true_yaw
    case = load_case(default_case_path())
    flight = make_flight(case.path, 100.0, t_end=40.0)
    st = case.path.state(np.linspace(0.0, case.path.s_end, 20000))
    sp = StreamingPredictor(case.vehicle, case.atmosphere, initial_yaw=0.5 * case.xi0,
                            gravity_damping=True, path_curvature=True)
    s_at = np.interp(flight.t, st.time, st.s)
    truth = true_yaw(case, s_at, 'forced')
    for i in range(len(flight)):
        sp.update(*flight.sample(i))
        if 30.0 <= flight.t[i] <= 32.0:
            sp.measure(flight.t[i], truth[i].real, truth[i].imag, window=2.0)
    assert sp.fit_source == 'measured'
    (m_n, _), (m_p, _) = sp.arms()
    motion = m_n + m_p + sp.forced_state()[0]
    assert abs(sp.forced_state()[0]) > 1e-4   # the forced share is there to be taken off
    assert abs(motion - truth[-1]) < 2e-5, abs(motion - truth[-1])
