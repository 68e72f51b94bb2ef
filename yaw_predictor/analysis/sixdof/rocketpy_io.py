# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
RocketPy rockets to vehicle files, RocketPy flights to SimulatedFlight topics.

RocketPy is optional (requirements-rocketpy.txt): nothing here imports it at module
level; the functions take RocketPy objects and only touch their attributes.

Vehicle (`vehicle_mapping_from_rocket`), from RocketPy's own aerodynamic model
(rocketpy 1.13, Flight.u_dot_generalized and AeroSurface.compute_forces_and_moments):
each aerodynamic surface i (nose, fins, tails) produces a normal force
q A_i cl_alpha_i(M) alpha_i at its centre of pressure, at z_i along the body axis
from the centre of mass (positive towards the nose), where alpha_i is the total angle
of attack of the LOCAL flow at the surface: the velocity of the centre of mass plus
omega x r_i. Drag is the power-off drag curve along the axis, independent of alpha.
With the rocket's reference area A and length l = 2 r (RocketPy's diameter):

    CN_alpha(M) = sum_i CN_i(M),            CN_i = cl_alpha_i(M) A_i / A
    CM_alpha(M) = sum_i CN_i(M) z_i / l     (about the burnout CG; < 0 when stable)

Pitch damping, derived (linear in the rates): a pitch rate q about the CG changes
the lateral velocity at surface i by q z_i, i.e. its angle of attack by q z_i / V,
which adds a normal force q A CN_i (q z_i / V) and a moment z_i times it about the CG,
opposing q whatever the sign of z_i:

    moment = -q A l [sum_i CN_i (z_i / l)^2] (q l / V)
    =>  CMq = -sum_i CN_i(M) (z_i / l)^2    per (q l / V), Murphy's normalisation

(-2 sum_i CN_i (z_i / l)^2 in the common per (q l / 2V) one). RocketPy has no lag of
the flow (no downwash delay at the fins, no body alpha-dot term), so CMalphadot = 0
and CMq_plus_CMalphadot = CMq. Neglected by Eq. 3 although RocketPy has it: the
normal force of the pitch rate, CNq = sum_i CN_i z_i / l per (q l / V), which moves the
centre of mass; in Eq. 3 it only scales the static term by about
1 + rho A l CNq / (2 m) (0.01 % at burnout in the validation cases).

Magnus: RocketPy has no Magnus force or moment, so CMp_alpha = 0. T of Eq. 4 is then
(A/2m)(CN_alpha - CD), the lift-turns-the-velocity part of the spin coupling, which
RocketPy does have. Roll: the spin comes from RocketPy's fin cant forcing and roll
damping and is used as flown (the roll_rate topic), not as a coefficient.

Flight (`flight_from_rocketpy`): altitude MSL (RocketPy's z), ENU velocity, body roll
rate omega3, and yaw_measured = (beta, alpha) from frames.nonrolling_yaw, computed
from the normalised attitude quaternion and the air-relative velocity at RocketPy's
integration nodes, then interpolated (cubic) to each topic's sample times.
"""

import math

import numpy as np
from scipy.interpolate import CubicSpline

from yaw_predictor.analysis.sixdof.frames import (
    body_to_inertial, nonrolling_yaw, normalise_quaternions, total_angle_of_attack)
from yaw_predictor.environment.atmosphere import smoothed_log_density, TabulatedAtmosphere
from yaw_predictor.flight.simulation import DEFAULT_RATES_HZ, SimulatedFlight, SimulationConfig
from yaw_predictor.io.series import TopicSeries

# Mach grid of the converted tables: RocketPy's fin slope has kinks at 0.8 and 1.1
# (its Prandtl-Glauert factor) and curvature above; 0.1 steps keep the linear
# interpolation within about 0.05 % of RocketPy's own values.
DEFAULT_MACH = tuple(np.round(np.concatenate([np.arange(0.1, 1.5, 0.05),
                                              np.arange(1.5, 6.001, 0.1)]), 3))


def _f(x):
    return float(f'{float(x):.6g}')


def surface_table(rocket, mach, time=None):
    """
    Per-surface normal-force slopes and lever arms about the CG at `time` (burnout).

    Returns a list of dicts: name, z (m, from the CG, + towards the nose), CN (array over
    `mach`, per rad, on the rocket's reference area).
    """
    t = rocket.motor.burn_out_time if time is None else time
    # CG relative to the centre of dry mass (0 once the propellant is gone).
    r_cm = float(rocket.com_to_cdm_function.get_value(t))
    rows = []
    for surface, _ in rocket.aerodynamic_surfaces:
        if not hasattr(surface, 'clalpha'):
            raise ValueError(f'aerodynamic surface {surface.name!r} ({type(surface).__name__}) '
                             'has no cl_alpha: generic surfaces are not converted')
        cn = np.array([surface.clalpha.get_value(m) for m in mach]) * (
            surface.reference_area / rocket.area)
        z = float(rocket.surfaces_cp_to_cdm[surface][2]) - r_cm
        rows.append({'name': surface.name, 'z': z, 'CN': cn})
    if not rows:
        raise ValueError('rocket has no aerodynamic surfaces')
    return rows


def mass_properties(rocket, time=None):
    """Mass (kg), axial and transverse inertia (kg m^2) about the CG at `time` (burnout)."""
    t = rocket.motor.burn_out_time if time is None else time
    mass = float(rocket.total_mass.get_value(t))
    r_cm = float(rocket.com_to_cdm_function.get_value(t))
    i11 = float(rocket.I_11.get_value(t)) - mass * r_cm ** 2
    i22 = float(rocket.I_22.get_value(t)) - mass * r_cm ** 2
    i33 = float(rocket.I_33.get_value(t))
    if not math.isclose(i11, i22, rel_tol=1e-6):
        raise ValueError(f'rocket not axisymmetric in inertia (I11 {i11:g}, I22 {i22:g})')
    return mass, i33, i11


def vehicle_mapping_from_rocket(rocket, mach=DEFAULT_MACH, time=None, name=None):
    """
    Vehicle mapping (vehicle_from_mapping-compatible) of a RocketPy Rocket after burnout.

    See the module docstring for the derivation. `mach` is the table's Mach grid,
    `time` the instant of the mass properties (default: the motor's burnout).
    """
    mach = np.asarray(mach, dtype=float)
    mass, ix, it = mass_properties(rocket, time)
    ref_len = 2.0 * float(rocket.radius)
    rows = surface_table(rocket, mach, time)
    cna = sum(r['CN'] for r in rows)
    cma = sum(r['CN'] * r['z'] for r in rows) / ref_len
    cmq = -sum(r['CN'] * (r['z'] / ref_len) ** 2 for r in rows)
    cd = np.array([rocket.power_off_drag_by_mach.get_value(m) for m in mach])
    grid = [_f(m) for m in mach]

    def table(values):
        return {'mach': grid, 'value': [_f(v) for v in values]}

    parts = ', '.join(f'{r["name"]} z={r["z"]:+.3f} m' for r in rows)
    return {
        'name': name or 'rocketpy-rocket',
        'notes': ('Converted from a RocketPy Rocket after burnout by '
                  'yaw_predictor.analysis.sixdof.rocketpy_io: CN_alpha, CM_alpha about the '
                  'burnout CG and CMq = -sum CN_i (z_i/l)^2 (per q l/V) from the surfaces '
                  f'({parts}); CD from the power-off drag curve; no Magnus in RocketPy.'),
        'reference_area': _f(rocket.area),
        'reference_length': _f(ref_len),
        'mass': _f(mass),
        'axial_inertia': _f(ix),
        'transverse_inertia': _f(it),
        'aero': {
            'CN_alpha': table(cna),
            'CD': table(cd),
            'CM_alpha': table(cma),
            'CMq_plus_CMalphadot': table(cmq),
            'CMp_alpha': 0.0,
        },
    }


def flight_states(flight):
    """
    Return RocketPy's solution at its integration nodes, strictly increasing in time.

    Returns a dict: t (n,), position (n, 3), velocity (n, 3) ENU, quaternion (n, 4)
    normalised, quaternion_norm (n,) before normalising, omega (n, 3) body rates,
    wind (n, 3) ENU wind at the vehicle's altitude.
    """
    sol = np.asarray(flight.solution, dtype=float)
    t = sol[:, 0]
    keep = np.concatenate([[True], np.diff(t) > 0])
    sol = sol[keep]
    t = sol[:, 0]
    env = flight.env
    z = sol[:, 3]
    wind = np.stack([np.array([env.wind_velocity_x.get_value_opt(h) for h in z]),
                     np.array([env.wind_velocity_y.get_value_opt(h) for h in z]),
                     np.zeros_like(z)], axis=1)
    q = sol[:, 7:11]
    return {'t': t, 'position': sol[:, 1:4], 'velocity': sol[:, 4:7],
            'quaternion': normalise_quaternions(q),
            'quaternion_norm': np.linalg.norm(q, axis=1), 'omega': sol[:, 11:14],
            'wind': wind}


def yaw_at_nodes(states):
    """Complex non-rolling yaw and total angle of attack (rad) at RocketPy's nodes."""
    v_air = states['velocity'] - states['wind']
    xi, _ = nonrolling_yaw(states['t'], states['quaternion'], states['omega'][:, 2], v_air)
    return xi, total_angle_of_attack(states['quaternion'], v_air)


def flight_from_rocketpy(flight, config=None, t_start=None, t_end=None):
    """
    Convert a RocketPy Flight to a SimulatedFlight: the node's inputs at their rates.

    config: SimulationConfig (rates, noise, bias, dropout, seed) as in simulation.py;
    heading_deg is ignored (RocketPy's velocity is ENU already). t_start (default the
    flight's first node, e.g. burnout) is the topics' t = 0; t_end the last instant.
    truth_xi is the noiseless yaw at the yaw_measured sample times.
    """
    cfg = config or SimulationConfig(rates_hz=dict(DEFAULT_RATES_HZ))
    st = flight_states(flight)
    t_nodes = st['t']
    t0 = t_nodes[0] if t_start is None else float(t_start)
    t1 = t_nodes[-1] if t_end is None else float(t_end)
    if not t_nodes[0] <= t0 < t1 <= t_nodes[-1]:
        raise ValueError(f'time window [{t0}, {t1}] s outside the flight '
                         f'[{t_nodes[0]}, {t_nodes[-1]}] s')
    xi_nodes, _ = yaw_at_nodes(st)
    imu = cfg.imu if cfg.imu is not None and cfg.imu.rate_hz > 0 else None
    columns = {
        'altitude': st['position'][:, 2:3],
        'velocity': st['velocity'],
        'roll_rate': st['omega'][:, 2:3],
        'yaw_measured': np.stack([xi_nodes.real, xi_nodes.imag], axis=1),
    }
    if imu is not None:
        columns['imu'] = imu_at_nodes(flight, st)
    rng = np.random.default_rng(cfg.seed)
    series = {}
    truth_t = truth_xi = None
    for topic, data in columns.items():
        rate = imu.rate_hz if topic == 'imu' else cfg.rates_hz.get(topic, 0.0)
        if rate <= 0 and topic == 'yaw_measured' and imu is not None:
            # No yaw_measured: the truth still, at its default rate, for the scores.
            truth_t = np.arange(0.0, t1 - t0, 1.0 / DEFAULT_RATES_HZ[topic])
            truth_xi = CubicSpline(t_nodes, xi_nodes)(truth_t + t0)
        if rate <= 0:
            continue
        t = np.arange(0.0, t1 - t0, 1.0 / rate)
        vals = CubicSpline(t_nodes, data, axis=0)(t + t0)
        if topic == 'yaw_measured':
            truth_t, truth_xi = t, vals[:, 0] + 1j * vals[:, 1]
        if topic == 'imu':   # densities and biases per axis (flight/imu_sensor.py)
            noise = rng.standard_normal(vals.shape) * np.sqrt(rate)
            vals = vals + np.concatenate([imu.gyro_bias, imu.accel_bias])
            vals[:, :3] += imu.gyro_noise_density * noise[:, :3]
            vals[:, 3:] += imu.accel_noise_density * noise[:, 3:]
            series['imu'] = TopicSeries(time=t, values=vals)
            series['roll_rate'] = TopicSeries(time=t, values=vals[:, :1].copy())
            continue
        vals = vals + cfg.bias.get(topic, 0.0)
        noise = rng.standard_normal(vals.shape)
        sigma = cfg.noise.get(topic, 0.0)
        if sigma > 0:
            vals = vals + sigma * noise
        keep = rng.random(len(t)) >= cfg.dropout.get(topic, 0.0)
        series[topic] = TopicSeries(time=t[keep], values=vals[keep])
    return SimulatedFlight(series=series, config=cfg, duration_s=float(t1 - t0),
                           truth_time=truth_t, truth_xi=truth_xi)


def imu_at_nodes(flight, states):
    """
    Return what an IMU at the centre of mass reads at RocketPy's nodes (n, 6).

    sensor_msgs/Imu in REP 103 body axes (x = RocketPy's e3 towards the nose, y = e1,
    z = e2, docs/theory.md): angular_velocity (w3, w1, w2), RocketPy's body rates; and
    linear_acceleration, the specific force: the inertial acceleration (the velocity
    spline's derivative at the nodes) less gravity, in body axes.
    """
    t, v = states['t'], states['velocity']
    acc = CubicSpline(t, v, axis=0)(t, 1)
    g = np.array([flight.env.gravity.get_value_opt(z) for z in states['position'][:, 2]])
    acc[:, 2] += g
    f = np.einsum('nji,nj->ni', body_to_inertial(states['quaternion']), acc)
    w = states['omega']
    return np.stack([w[:, 2], w[:, 0], w[:, 1], f[:, 2], f[:, 0], f[:, 1]], axis=1)


class EnvironmentAtmosphere(TabulatedAtmosphere):
    """
    A RocketPy Environment's density and speed of sound as a yaw_predictor atmosphere.

    Tabulated every 10 m from the ground to `top` (m; RocketPy's standard atmosphere
    goes negative above about 81 km), with ln(rho)'s slope smoothed over 200 m and
    re-integrated as in physics.atmosphere.US76Atmosphere, so that the WKB error
    (which needs d^2 rho/dS^2) does not see the kinks of the layer model.
    """

    name = 'rocketpy-environment'

    def __init__(self, env, top=80000.0, step=10.0, sigma=200.0):
        h = np.arange(0.0, top + 0.5 * step, step)
        rho = np.array([env.density.get_value_opt(x) for x in h])
        if np.any(rho <= 0):
            raise ValueError(f'environment density not positive up to {top:.0f} m')
        ln, slope = smoothed_log_density(h, rho, sigma)
        super().__init__(h, ln, slope,
                         np.array([env.speed_of_sound.get_value_opt(x) for x in h]))
