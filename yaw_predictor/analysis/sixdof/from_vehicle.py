# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
A RocketPy 6-DOF coast of a case, built from its vehicle file: an independent truth.

The reverse of rocketpy_io.vehicle_mapping_from_rocket: the case's vehicle becomes a
RocketPy Rocket with an EmptyMotor and ONE LinearGenericSurface at the centre of mass,
the case's atmosphere a RocketPy custom atmosphere, its burnout state RocketPy's
`initial_solution`. RocketPy is imported only inside the functions that build or fly.

Conventions (rocketpy 1.13; A = reference_area, l = reference_length, q = rho V^2 / 2):

- RocketPy's surface (GenericSurface.compute_forces_and_moments) takes the body-frame
  velocity relative to the air, vb (Flight.u_dot_generalized passes comp_wind_vb -
  comp_vb, the surface negates it), and alpha = atan2(vb2, vb3), beta = atan2(vb1, vb3):
  the project's xi = beta + i alpha in body axes (frames.py). The forces are
  R = Rx(alpha) Ry(beta) (side, -lift, -drag); the moments (pitch, yaw, roll) are about
  e1, e2, e3, plus cp x R (zero here: the surface sits at the centre of mass).
- LinearGenericSurface._compute_from_coefficients: force = q A (c_0 + c_alpha alpha +
  c_beta beta) + q A (L/2V) (c_p p + c_q w1 + c_r w2) and moment = q A L (...) + q A L
  (L/2V) (...), L the surface's reference_length (set to l): slopes per rad, rate
  derivatives per (w L / 2V), V the local air speed. The project's are per (w l / V).
- Complex moment equation (frames.py, docs/curvature.md): with mu = w1 + i w2, Eq. 3
  needs the moment -i q A l CM_alpha xi + q A l CMq (l/V) mu + q A l CMp_alpha (p l/V) xi.
  Hence, term by term:

      cL_alpha = CN_alpha, cQ_beta = -CN_alpha     (R2 = -q A CN alpha, R1 = -q A CN beta)
      cm_alpha = CM_alpha, cn_beta = -CM_alpha     (restoring: M1 < 0 for alpha > 0)
      cm_q = cn_r = 2 CMq_plus_CMalphadot          (all of it on the body rate)
      cm_p = 2 CMp_alpha beta, cn_p = 2 CMp_alpha alpha   (Magnus: callables of alpha, beta)

  No lift or drag from the surface itself: RocketPy's power_off_drag (the vehicle's CD)
  acts along -e3 (R3 = -q A CD in u_dot_generalized), so the lift is (CN_alpha - CD)
  alpha, the L of Eq. 4's T. No CNq, no alpha-dot lag (Eq. 3 keeps only the sum).
- Mass: Rocket(mass, inertia=(I, I, Ix)) about its origin, the EmptyMotor massless, so
  the centre of mass stays at the surface's position for the whole coast.
- Spin: RocketPy keeps w3 constant without a roll moment (Euler's equation about e3 of
  an axisymmetric body), which is the case's spin model `constant_p`. The other two
  need a roll torque that aerodynamic coefficients cannot give (p/V held in vacuum;
  an exponential decay in time): `SpinDrive`, a GenericSurface whose only output is
  the roll moment Ix dp/dt of the model (feed-forward, plus a 0.05 s feedback on p).
  It acts on e3 alone, so the transverse dynamics are untouched.
- Gravity: inverse-square, g0 (R / (R + z))^2 with the project's g0 and R, along -z of
  RocketPy's flat ENU frame (the project's coast is over a spherical earth: the local
  horizontal turns by cos(gamma)/(R + h) per metre, 1.6 % of the path's turning rate
  at 1 km/s; 170 m less altitude at the default coast's apogee, 98.5 km). No earth
  rotation, no wind.
- Atmosphere: RocketPy's custom atmosphere from the case's own density and speed of
  sound (T = a^2 / (1.4 R), p = rho R T with RocketPy's R, so that its rho = p / (R T)
  and a = sqrt(1.4 R T) give them back), tabulated every 10 m up to
  max_expected_height, which is set above the coast's apogee.
"""

from dataclasses import dataclass
import math

import numpy as np
from scipy.spatial.transform import Rotation

from yaw_predictor.analysis.sixdof.frames import (
    attitude_along, body_to_inertial, quaternion_from_matrix)
from yaw_predictor.theory.kernels import (COAST_APOGEE, COAST_END_REASONS,
                                          COAST_UNTIL_ALTITUDE, EARTH_RADIUS, G0, SPIN_MODELS)
from yaw_predictor.theory.quadrature import gradient

ATMOSPHERE_STEP_M = 10.0
SPIN_FEEDBACK_S = 0.05
# Tight absolute tolerances: the yaw rates are small numbers (RocketPy default 1e-3).
ATOL = 3 * [1e-3] + 3 * [1e-4] + 4 * [1e-10] + 3 * [1e-8]


@dataclass
class RocketPyCoast:
    """A flown RocketPy coast of a case and where it ends."""

    flight: object       # rocketpy.Flight
    rocket: object       # rocketpy.Rocket
    env: object          # rocketpy.Environment
    case: object         # the flown Case
    t0: float            # RocketPy time of the case's s = 0 (the EmptyMotor's burnout)
    t_end: float         # RocketPy time where the case's path ends (apogee or altitude)
    end_reason: str      # 'apogee' or 'until_altitude'


def _mach_callable(coefficient):
    """Return a 7-argument RocketPy coefficient of Mach only from a vehicle Coefficient."""
    def c(alpha, beta, mach, reynolds, pitch_rate, yaw_rate, roll_rate):
        return float(coefficient(mach))
    return c


def _scaled(coefficient, factor):
    """Return `factor` times a vehicle Coefficient as a 7-argument RocketPy coefficient."""
    def c(alpha, beta, mach, reynolds, pitch_rate, yaw_rate, roll_rate):
        return factor * float(coefficient(mach))
    return c


def linear_surface(vehicle):
    """
    Return the LinearGenericSurface of a vehicle (module docstring for the conversion).

    Magnus (CMp_alpha) is expressed through cm_p and cn_p as callables of beta and alpha.
    """
    from rocketpy import LinearGenericSurface

    aero = vehicle.aero
    cn, cm, cmq, cmp = (aero[k] for k in ('CN_alpha', 'CM_alpha', 'CMq_plus_CMalphadot',
                                          'CMp_alpha'))

    def magnus_pitch(alpha, beta, mach, reynolds, pitch_rate, yaw_rate, roll_rate):
        return 2.0 * float(cmp(mach)) * beta

    def magnus_yaw(alpha, beta, mach, reynolds, pitch_rate, yaw_rate, roll_rate):
        return 2.0 * float(cmp(mach)) * alpha

    coefficients = {
        'cL_alpha': _mach_callable(cn), 'cQ_beta': _scaled(cn, -1.0),
        'cm_alpha': _mach_callable(cm), 'cn_beta': _scaled(cm, -1.0),
        'cm_q': _scaled(cmq, 2.0), 'cn_r': _scaled(cmq, 2.0),
    }
    if np.any(cmp.value != 0):
        coefficients.update(cm_p=magnus_pitch, cn_p=magnus_yaw)
    return LinearGenericSurface(reference_area=vehicle.reference_area,
                                reference_length=vehicle.reference_length,
                                coefficients=coefficients, name='vehicle aero')


def spin_drive(case):
    """
    Return a roll-torque surface imposing the case's spin model, or None for constant_p.

    constant_p_over_v: p -> p0 V / V0 with V RocketPy's own air speed, the torque
    Ix [(p0/V0) dV/dt - (p - p0 V/V0) / tau], dV/dt taken from the case's coast at the
    same speed (feed-forward) and tau = SPIN_FEEDBACK_S; decaying: Ix dp/dt = -Ix p / tau_d.
    """
    from rocketpy.rocket.aero_surface.generic_surface import GenericSurface

    path, vehicle = case.path, case.vehicle
    spin = getattr(path, 'spin', 'constant_p')
    if spin == 'constant_p':
        return None
    if spin not in SPIN_MODELS:
        raise ValueError(f'spin model {spin!r}: not one of {", ".join(SPIN_MODELS)}')
    ix = vehicle.axial_inertia
    if spin == 'decaying':
        rate = -1.0 / path.roll_decay_time

        def torque(p, speed):
            return ix * rate * p
    else:
        ratio = path.roll_rate0 / path.speed0
        s = np.linspace(0.0, path.s_end, 4001)
        st = path.state(s)
        dv_dt = gradient(st.speed, st.time)
        order = np.argsort(st.speed)
        v_k, a_k = st.speed[order], dv_dt[order]

        def torque(p, speed):
            ff = ratio * float(np.interp(speed, v_k, a_k))
            return ix * (ff - (p - ratio * speed) / SPIN_FEEDBACK_S)

    class SpinDrive(GenericSurface):
        """The case's spin model as a roll moment about e3 (no force, no other moment)."""

        def compute_forces_and_moments(self, stream_velocity, stream_speed, stream_mach,
                                       rho, cp, omega, reynolds):
            return 0.0, 0.0, 0.0, 0.0, 0.0, torque(omega[2], stream_speed)

    return SpinDrive(vehicle.reference_area, vehicle.reference_length, {},
                     name=f'spin model {spin}')


def build_rocket(case, spin=True):
    """
    Return (rocket, surface): the case's vehicle after burnout as a RocketPy Rocket.

    EmptyMotor, power_off_drag (and power_on_drag) the vehicle's CD over Mach, the
    LinearGenericSurface at the centre of mass; spin: add the case's spin model
    (spin_drive) when it is not constant_p.
    """
    from rocketpy import EmptyMotor, Rocket

    v = case.vehicle
    cd = v.aero['CD']

    def drag(mach):
        return float(cd(mach))

    rocket = Rocket(radius=math.sqrt(v.reference_area / math.pi), mass=v.mass,
                    inertia=(v.transverse_inertia, v.transverse_inertia, v.axial_inertia),
                    power_off_drag=drag, power_on_drag=drag,
                    center_of_mass_without_motor=0.0,
                    coordinate_system_orientation='tail_to_nose')
    rocket.add_motor(EmptyMotor(), position=0.0)
    surface = linear_surface(v)
    rocket.add_surfaces(surface, 0.0)
    drive = spin_drive(case) if spin else None
    if drive is not None:
        rocket.add_surfaces(drive, 0.0)
    return rocket, surface


def coast_top(case):
    """Return the highest altitude of the case's path (m): apogee or until_altitude."""
    path = case.path
    s = np.linspace(0.0, path.s_end, 2001)
    return float(np.max(path.state(s).altitude))


def build_environment(case, max_expected_height=None):
    """
    Return the RocketPy Environment of a case: its atmosphere, no wind, g(h) inverse-square.

    max_expected_height (m) defaults to 5 % (at least 2 km) above the coast's top
    (coast_top); RocketPy discretises gravity and the atmosphere up to it and holds the
    atmosphere constant above.
    """
    from rocketpy import Environment

    top = max_expected_height
    if top is None:
        top = coast_top(case)
        top += max(2000.0, 0.05 * top)

    def gravity(h):
        return G0 * (EARTH_RADIUS / (EARTH_RADIUS + h)) ** 2

    env = Environment(gravity=gravity, latitude=0.0, longitude=0.0, elevation=0.0,
                      max_expected_height=top)
    atm = case.atmosphere
    h = np.arange(0.0, top + ATMOSPHERE_STEP_M, ATMOSPHERE_STEP_M)
    rho = np.asarray(atm.density(h), dtype=float)
    a = np.asarray(atm.speed_of_sound(h), dtype=float)
    gas = env.air_gas_constant
    temperature = a ** 2 / (1.4 * gas)
    env.set_atmospheric_model(type='custom_atmosphere',
                              pressure=np.column_stack([h, rho * gas * temperature]),
                              temperature=np.column_stack([h, temperature]),
                              wind_u=0.0, wind_v=0.0)
    env.max_expected_height = top
    env.earth_rotation_vector = [0.0, 0.0, 0.0]
    return env


def initial_solution(case, rocket, env, t0):
    """
    Return RocketPy's initial_solution at the case's burnout state, at RocketPy time t0.

    Velocity (speed0, gamma0, heading north) at altitude0; the body axis turned from the
    velocity so that the non-rolling yaw (frames.nonrolling_yaw, roll angle 0 at t0) is
    the case's xi0 exactly: e1 horizontal and e2 on the downward side of the vertical
    plane before the tilt, so alpha = Im xi0 > 0 is nose up and beta = Re xi0. Roll rate
    roll_rate0; transverse rates such that d xi/dt at t0 is the case's xi_rate0 (with
    the lift and gravity turning the velocity: w1 + i w2 = -i (xi_rate0 - a_lat/V +
    xi0 V'/V) V / vb3, from RocketPy's own forces at that state).
    """
    from rocketpy.mathutils.vector_matrix import Vector

    st = case.path.state(0.0)
    h0, speed, gamma = float(st.altitude), float(st.speed), float(st.gamma)
    p0 = float(st.roll_rate)
    v = speed * np.array([0.0, math.cos(gamma), math.sin(gamma)])
    delta, phi = abs(case.xi0), float(np.angle(case.xi0))
    r0 = body_to_inertial(attitude_along(v))
    tilt = Rotation.from_rotvec(delta * np.array([-math.sin(phi), math.cos(phi), 0.0]))
    body = r0 @ tilt.as_matrix().T
    q = quaternion_from_matrix(body)
    vb = body.T @ v

    # Accelerations at the initial state from RocketPy's own surface and drag.
    rho = float(env.density.get_value_opt(h0))
    mach = speed / float(env.speed_of_sound.get_value_opt(h0))
    force = np.zeros(3)
    for surface, _ in rocket.aerodynamic_surfaces:
        out = surface.compute_forces_and_moments(
            Vector(list(-vb)), speed, mach, rho, Vector([0.0, 0.0, 0.0]),
            Vector([0.0, 0.0, p0]), 1e6)
        force += np.array([float(x) for x in out[:3]])
    force[2] -= 0.5 * rho * speed ** 2 * rocket.area * float(
        rocket.power_off_drag_by_mach.get_value_opt(mach))
    mass = float(rocket.total_mass.get_value_opt(t0))
    acc = force / mass + body.T @ np.array([0.0, 0.0, -float(env.gravity.get_value_opt(h0))])
    lateral = complex(acc[0], acc[1]) / speed
    v_dot = float(acc @ vb) / speed
    mu = -1j * (case.xi_rate0 - lateral + case.xi0 * v_dot / speed) * speed / vb[2]
    return [float(t0), 0.0, 0.0, h0, *map(float, v), *map(float, q),
            float(mu.real), float(mu.imag), p0]


def rocketpy_coast(case, max_time_step=0.01, rtol=1e-8, atol=None, spin=True,
                   max_expected_height=None):
    """
    Fly the case's coast in RocketPy 6-DOF; return a RocketPyCoast.

    From the case's burnout state (initial_solution) with RocketPy's generalized
    equations of motion (equations_of_motion='standard' selects u_dot_generalized in
    6 DOF; 'solid_propulsion' would select u_dot), to apogee (terminate_on_apogee) or to
    the time where RocketPy's altitude crosses output.until_altitude (t_end; RocketPy
    flies a little past it). spin=False leaves the roll rate free (constant_p) whatever
    the case's spin model.
    """
    from rocketpy import Flight

    path = case.path
    if not getattr(path, 'has_gravity', False):
        raise ValueError('rocketpy_coast: the case must be a ballistic coast '
                         '(trajectory.model: ballistic)')
    env = build_environment(case, max_expected_height)
    rocket, _ = build_rocket(case, spin=spin)
    t0 = float(rocket.motor.burn_out_time)
    init = initial_solution(case, rocket, env, t0)
    duration = float(path.state(path.s_end).time)
    flight = Flight(rocket=rocket, environment=env, rail_length=1.0,
                    inclination=math.degrees(path.gamma0), heading=0.0,
                    initial_solution=init, max_time=t0 + 1.01 * duration + 0.5,
                    max_time_step=max_time_step, rtol=rtol,
                    atol=ATOL if atol is None else atol, terminate_on_apogee=True,
                    equations_of_motion='standard', verbose=False)
    sol = np.asarray(flight.solution, dtype=float)
    until = COAST_END_REASONS[COAST_UNTIL_ALTITUDE]
    if path.end_reason == until:
        above = np.flatnonzero(sol[:, 3] >= case.until_altitude)
        if not len(above):
            raise ValueError(f'RocketPy coast did not reach output.until_altitude '
                             f'({case.until_altitude:g} m; top {np.max(sol[:, 3]):.0f} m)')
        j = int(above[0])
        (ta, za), (tb, zb) = sol[j - 1, [0, 3]], sol[j, [0, 3]]
        t_end = ta + (case.until_altitude - za) / (zb - za) * (tb - ta)
        reason = until
    else:
        t_end, reason = float(sol[-1, 0]), COAST_END_REASONS[COAST_APOGEE]
    return RocketPyCoast(flight=flight, rocket=rocket, env=env, case=case, t0=t0,
                         t_end=float(t_end), end_reason=reason)


def coast_history(coast):
    """
    Return the coast at RocketPy's nodes up to t_end, as a dict of arrays.

    t (s from the case's s = 0), s (distance flown, m), altitude (m), speed (m/s,
    air-relative), roll_rate (rad/s), xi (complex non-rolling yaw, rad).
    """
    from yaw_predictor.analysis.sixdof.rocketpy_io import flight_states, yaw_at_nodes
    from yaw_predictor.theory.quadrature import cumulative_integral

    st = flight_states(coast.flight)
    keep = st['t'] <= coast.t_end
    st = {k: v[keep] for k, v in st.items()}
    xi, _ = yaw_at_nodes(st)
    speed = np.linalg.norm(st['velocity'] - st['wind'], axis=1)
    t = st['t'] - coast.t0
    return {'t': t, 's': cumulative_integral(speed, t), 'altitude': st['position'][:, 2],
            'speed': speed, 'roll_rate': st['omega'][:, 2], 'xi': xi}


def coast_flight(coast, config=None):
    """Return the coast as the project's SimulatedFlight (rocketpy_io.flight_from_rocketpy)."""
    from yaw_predictor.analysis.sixdof.rocketpy_io import flight_from_rocketpy

    return flight_from_rocketpy(coast.flight, config, t_start=coast.t0, t_end=coast.t_end)
