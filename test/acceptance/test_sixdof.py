# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The 6-DOF validation tools: frames, the WKB fit and scoring, and the RocketPy converter.

Frames are checked against rigid-body physics integrated here (torque-free coning),
the scoring against the project's reference simulator (Eq. 3 integrated numerically),
the gravity term against conservation of angular momentum, and the RocketPy converter
against RocketPy's own equations of motion (skipped when RocketPy is not installed:
it is the optional extra of requirements-rocketpy.txt).
"""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from yaw_predictor.analysis.sixdof import compare as cmp
from yaw_predictor.analysis.sixdof.frames import (
    attitude_along, body_to_inertial, nonrolling_yaw, quaternion_from_matrix,
    total_angle_of_attack)
from yaw_predictor.environment.atmosphere import ExponentialAtmosphere
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.simulation import simulate
from yaw_predictor.flight.vehicle import load_yaml
from yaw_predictor.theory import wkb
from yaw_predictor.theory.coefficients import coefficients_from_state

CASES = Path(__file__).resolve().parents[2] / 'validation' / 'cases'


def rigid_body(t, q0, w0, inertia, torque=None):
    """Integrate q' = q (x) (0, w) / 2 and Euler's equations (body axes); (q, w) at t."""
    inertia = np.asarray(inertia, dtype=float)

    def rhs(_, y):
        q, w = y[:4], y[4:]
        e0, e1, e2, e3 = q
        w1, w2, w3 = w
        qd = 0.5 * np.array([-w1 * e1 - w2 * e2 - w3 * e3, w1 * e0 + w3 * e2 - w2 * e3,
                             w2 * e0 - w3 * e1 + w1 * e3, w3 * e0 + w2 * e1 - w1 * e2])
        m = np.zeros(3) if torque is None else torque(q, w)
        return np.concatenate([qd, (m + np.cross(inertia * w, w)) / inertia])

    sol = solve_ivp(rhs, (t[0], t[-1]), np.concatenate([q0, w0]), t_eval=t, rtol=1e-11,
                    atol=1e-12, method='DOP853')
    return sol.y[:4].T, sol.y[4:].T


def test_quaternion_matrix_round_trip_and_normalisation():
    rng = np.random.default_rng(1)
    for rot in Rotation.random(20, random_state=3):
        k = rot.as_matrix()
        q = quaternion_from_matrix(k)
        assert np.allclose(body_to_inertial(q), k, atol=1e-12)
        # A drifted (non-unit) quaternion describes the same attitude once normalised.
        assert np.allclose(body_to_inertial(q * rng.uniform(0.9, 1.1)), k, atol=1e-12)
    # RocketPy's attitude_vector uses the raw entries: with |q| = 1.01 the body axis
    # it gives is off by about 2 % in length and its angle to the velocity shifts.
    q = attitude_along([0.0, math.sin(0.03), math.cos(0.03)]) * 1.01
    e0, e1, e2, e3 = q
    raw_axis = np.array([2 * (e1 * e3 + e0 * e2), 2 * (e2 * e3 - e0 * e1),
                         1 - 2 * (e1 ** 2 + e2 ** 2)])
    v = np.array([[0.0, 0.0, 1.0]])
    raw_angle = math.acos(raw_axis[2] / np.linalg.norm(raw_axis))
    assert total_angle_of_attack(q[None], v)[0] == pytest.approx(0.03, abs=1e-12)
    assert abs(raw_angle - 0.03) > 1e-4


def test_attitude_along_points_the_body_axis():
    d = np.array([0.3, 2.0, 9.0])
    k = body_to_inertial(attitude_along(d))
    assert np.allclose(k[:, 2], d / np.linalg.norm(d), atol=1e-12)
    assert abs(k[2, 0]) < 1e-12          # e1 horizontal
    assert np.allclose(k.T @ k, np.eye(3), atol=1e-12)


def test_torque_free_coning_turns_like_the_nutation_mode_of_eq3():
    # A spinning body in vacuum: its axis cones about the angular momentum at
    # (Ix/I) p, in the sense of the spin. Seen against a velocity along the angular
    # momentum, xi must turn at +(Ix/I) p: Eq. 42's vacuum nutation rate G V.
    inertia = (10.0, 10.0, 1.0)
    p = 20.0
    t = np.linspace(0.0, 5.0, 4001)
    q, w = rigid_body(t, attitude_along([0, 0, 1.0]), [0.05, 0.0, p], inertia)
    k = body_to_inertial(q[0])
    h = k @ (np.array(inertia) * w[0])
    v = np.tile(h / np.linalg.norm(h), (len(t), 1))
    xi, phi = nonrolling_yaw(t, q, w[:, 2], v)
    rate = np.polyfit(t, np.unwrap(np.angle(xi)), 1)[0]
    speed = 1000.0
    c = coefficients_from_state(
        _constant_vehicle(inertia[2], inertia[0]), ExponentialAtmosphere(rho0=1e-30),
        np.linspace(0, 5e3, 50),
        np.linspace(0, 5, 50), np.full(50, 1e5), np.full(50, speed), np.full(50, 1.5),
        np.full(50, p))
    r = wkb.evaluate(c, 0.01, 0.0)
    assert rate == pytest.approx(r.nutation_rate[0] * speed, rel=1e-3)
    assert rate == pytest.approx(inertia[2] / inertia[0] * p, rel=1e-3)
    assert np.ptp(np.abs(xi)) < 1e-6 * np.mean(np.abs(xi))
    # Without the roll-angle transform, xi turns with the body instead.
    body = np.unwrap(np.angle(xi * np.exp(-1j * phi)))
    assert abs(np.polyfit(t, body, 1)[0] - rate) > 0.5 * p


def test_pure_spin_about_a_fixed_tilted_axis_gives_constant_xi():
    t = np.linspace(0.0, 2.0, 2001)
    q, w = rigid_body(t, attitude_along([0.0, math.sin(0.05), math.cos(0.05)]),
                      [0.0, 0.0, 60.0], (5.0, 5.0, 0.5))
    xi, _ = nonrolling_yaw(t, q, w[:, 2], np.tile([0.0, 0.0, 800.0], (len(t), 1)))
    assert np.abs(xi) == pytest.approx(0.05, abs=1e-9)
    assert np.ptp(np.angle(xi)) < 1e-6


def _constant_vehicle(axial=1.2, transverse=120.0):
    from yaw_predictor.flight.vehicle import vehicle_from_mapping
    return vehicle_from_mapping({
        'reference_area': 0.04, 'reference_length': 0.23, 'mass': 150.0,
        'axial_inertia': axial, 'transverse_inertia': transverse,
        'aero': {'CN_alpha': 10.0, 'CD': 0.4, 'CM_alpha': -20.0,
                 'CMq_plus_CMalphadot': -300.0, 'CMp_alpha': 0.0}})


def test_matrix_pencil_recovers_two_damped_modes():
    t = np.linspace(0.0, 2.0, 150)
    x = 0.02 * np.exp((-0.3 + 9.0j) * t) + 0.01j * np.exp((0.1 - 4.0j) * t)
    om, sg, amp = cmp.matrix_pencil(x, t[1] - t[0])
    i = np.argsort(om)
    assert om[i] == pytest.approx([-4.0, 9.0], abs=1e-8)
    assert sg[i] == pytest.approx([0.1, -0.3], abs=1e-8)
    assert amp[i] == pytest.approx([0.01j, 0.02], abs=1e-10)


@pytest.fixture(scope='module')
def reference_flight():
    """Fly a short case in the project's reference simulator (Eq. 3 alone, integrated)."""
    data = load_yaml(default_case_path())
    data['output'] = {'until_altitude': 25000.0, 'points': 2000}
    # The comparison's own fit is of the free Eq. 3: the truth it must find again.
    data['simulation'] = {'rates_hz': {'yaw_measured': 200.0, 'altitude': 20.0},
                          'truth': 'free'}
    data['theory'] = {'gravity_damping': False}   # Eq. 3 as compare.path_coefficients has it
    case = case_from_mapping(data, default_case_path().parent)
    from yaw_predictor.flight.simulation import simulation_config_from_mapping
    return case, simulate(case, simulation_config_from_mapping(data['simulation']))


def test_path_from_topics_matches_the_flown_path(reference_flight):
    case, flight = reference_flight
    p = cmp.path_from_flight(flight)
    s_true = np.interp(p.time, case.path.state(np.linspace(0, case.path.s_end, 20000)).time,
                       np.linspace(0, case.path.s_end, 20000))
    st = case.path.state(s_true)
    assert p.s == pytest.approx(s_true, rel=1e-6, abs=1e-3)
    assert p.altitude == pytest.approx(st.altitude, abs=0.05)
    assert p.gamma == pytest.approx(st.gamma, abs=1e-9)
    assert p.time[-1] <= min(s.time[-1] for s in flight.series.values())


def test_fit_and_scores_on_a_reference_flight(reference_flight):
    case, flight = reference_flight
    c = cmp.path_coefficients(flight, case.vehicle, case.atmosphere)
    xi = cmp.measured_yaw(flight)
    fit = cmp.fit_wkb(c, xi, c.time <= 1.5)
    # The truth started from the case's initial yaw: the fit must find it again.
    assert abs(fit.xi0 - case.xi0) < 1e-3 * abs(case.xi0)
    modal = cmp.modal_analysis(c.time, xi, 1.0)
    m = cmp.compare(c, fit, xi, after_time=1.0, modal=modal)
    assert m['coverage_tol'] > 0.99
    assert m['peak_ratio_median'] == pytest.approx(1.0, abs=0.01)
    assert m['motion_error_rel'] < 0.02
    assert m['nutation_freq_error_median'] < 0.01
    assert m['nutation_amp_ratio_median'] == pytest.approx(1.0, abs=0.02)
    # A conjugated (mirror-image) yaw history is not a solution of Eq. 3 once it spins.
    bad = cmp.fit_wkb(c, np.conj(xi), c.time <= 1.5)
    assert bad.residual_rms > 3 * fit.residual_rms


def test_gravity_term_keeps_the_vacuum_cone_angle_constant():
    # Vacuum, vertical coast decelerating at g: the body's angular momentum is
    # conserved, so the coning angle is constant in time. Eq. 3 without gravity's
    # share of V'/V shrinks it in proportion to V; the corrected damping keeps it.
    g, v0 = 9.80665, 1200.0
    t = np.linspace(0.0, 60.0, 3000)
    speed = v0 - g * t
    s = v0 * t - 0.5 * g * t ** 2
    veh = _constant_vehicle()
    state = (veh, ExponentialAtmosphere(rho0=1e-9), s, t, 2e5 + s, speed,
             np.full_like(t, math.pi / 2), np.full_like(t, 60.0))
    c = coefficients_from_state(*state)
    xi0 = 0.02
    plain = wkb.evaluate(c, xi0, 1j * c.G[0] * xi0)
    # Gravity's share of the damping, the theory's gravity_damping at a constant g.
    fixed = wkb.evaluate(coefficients_from_state(*state, with_gravity=True, g=g), xi0,
                         1j * c.G[0] * xi0)
    assert fixed.upper == pytest.approx(xi0, rel=2e-3)
    assert plain.upper[-1] == pytest.approx(xi0 * speed[-1] / v0, rel=0.05)


@pytest.fixture(scope='module')
def rocketpy_case_a():
    pytest.importorskip('rocketpy')
    from yaw_predictor.analysis.sixdof.cases import load_sixdof_case, run_case
    case = load_sixdof_case(CASES / 'fin_spin_4hz.yaml')
    case.data['flight']['duration_s'] = 0.05
    return run_case(case)


def test_vehicle_conversion_matches_rocketpy(rocketpy_case_a):
    from yaw_predictor.analysis.sixdof.rocketpy_io import vehicle_mapping_from_rocket
    from yaw_predictor.flight.vehicle import vehicle_from_mapping
    flight, rocket, env = rocketpy_case_a
    veh = vehicle_from_mapping(vehicle_mapping_from_rocket(rocket))
    assert veh.mass == pytest.approx(rocket.dry_mass)   # motor burnt out
    assert veh.transverse_inertia == pytest.approx(rocket.dry_I_11, rel=1e-5)
    for mach in (0.6, 1.3, 2.5, 4.4):
        assert veh.aero['CN_alpha'](mach) == pytest.approx(
            rocket.total_lift_coeff_der.get_value(mach), rel=2e-3)
        margin = -veh.aero['CM_alpha'](mach) / veh.aero['CN_alpha'](mach)
        assert margin == pytest.approx(rocket.stability_margin.get_value(mach, 100.0),
                                       rel=2e-3)
    # Moments from RocketPy's own equations of motion, at a 1 deg tilt and then with a
    # pitch rate added: static moment and pitch damping as the vehicle file says.
    t = rocket.motor.burn_out_time + 1.0
    z, v, a = 15000.0, 1300.0, math.radians(1.0)
    q = attitude_along([0.0, math.sin(a), math.cos(a)])
    rho, mach = env.density(z), v / env.speed_of_sound(z)
    qs = 0.5 * rho * v ** 2 * veh.reference_area * veh.reference_length / veh.transverse_inertia
    w0 = flight.u_dot_generalized(t, [0, 0, z, 0, 0, v, *q, 0.0, 0.0, 0.0])[10]
    w1 = flight.u_dot_generalized(t, [0, 0, z, 0, 0, v, *q, 0.2, 0.0, 0.0])[10]
    assert abs(w0) == pytest.approx(-qs * veh.aero['CM_alpha'](mach) * a, rel=2e-3)
    assert w1 - w0 == pytest.approx(
        qs * veh.aero['CMq_plus_CMalphadot'](mach) * 0.2 * veh.reference_length / v,
        rel=2e-3)


def test_rocketpy_flight_to_topics_and_fit():
    pytest.importorskip('rocketpy')
    from yaw_predictor.analysis.sixdof.cases import load_sixdof_case, run_case
    from yaw_predictor.analysis.sixdof.rocketpy_io import (
        EnvironmentAtmosphere, flight_from_rocketpy, vehicle_mapping_from_rocket)
    from yaw_predictor.flight.vehicle import vehicle_from_mapping
    case = load_sixdof_case(CASES / 'gyro_spin_15hz.yaml')
    case.data['flight']['duration_s'] = 2.0
    flight, rocket, env = run_case(case)
    sim = flight_from_rocketpy(flight)
    assert set(sim.series) == {'altitude', 'velocity', 'roll_rate', 'yaw_measured'}
    assert np.diff(sim.series['roll_rate'].time)[0] == pytest.approx(1e-3)
    # Total angle of attack against RocketPy's own output.
    t0 = flight.solution[0][0]
    rp = np.radians([flight.angle_of_attack(t + t0) for t in sim.truth_time[::20]])
    assert np.abs(sim.truth_xi[::20]) == pytest.approx(rp, abs=math.radians(2e-3))
    assert np.max(np.abs(sim.truth_xi)) > math.radians(1.0)
    # The WKB motion (this vehicle's G/2 is a fifth of its aerodynamic frequency) fits
    # the 6-DOF yaw closely; the mirror image does not, so the frame's sense is right.
    veh = vehicle_from_mapping(vehicle_mapping_from_rocket(rocket))
    c = cmp.path_coefficients(sim, veh, EnvironmentAtmosphere(env, top=40000.0))
    xi = cmp.measured_yaw(sim)
    fit = cmp.fit_wkb(c, xi, c.time > 0)
    bad = cmp.fit_wkb(c, np.conj(xi), c.time > 0)
    scale = np.sqrt(np.mean(np.abs(xi) ** 2))
    assert fit.residual_rms < 0.01 * scale
    assert bad.residual_rms > 0.2 * scale
