# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
RocketPy coast cases from YAML: a rocket, its atmosphere and a disturbed burnout state.

A case file (see validation/cases/*.yaml) has these sections; the RocketPy sections
are passed through as keyword arguments of the RocketPy call named in brackets:

    name, description
    environment: gravity (m/s^2, constant), max_expected_height (m),
                 earth_rotation (bool, default false: no Coriolis, as our own
                 trajectory model)                                  [Environment]
    rocket:      radius, mass, inertia, center_of_mass_without_motor,
                 power_off_drag [[mach, cd], ...], power_on_drag,
                 coordinate_system_orientation                      [Rocket]
    motor:       optional; position plus the GenericMotor arguments [GenericMotor]
    nose:        length, kind, position                             [Rocket.add_nose]
    fins:        n, root_chord, tip_chord, span, position, cant_angle (deg)
                                                        [Rocket.add_trapezoidal_fins]
    tail:        optional                                           [Rocket.add_tail]
    burnout:     altitude (m MSL), speed (m/s), gamma_deg, heading_deg,
                 roll_rate, pitch_rate, yaw_rate (rad/s, body axes)
    flight:      duration_s, max_time_step (s), rtol

The flight starts at the motor's burnout time from the burnout state (RocketPy's
`initial_solution`, which skips the rail and the burn): the body axis along the
velocity, and the disturbance an angular velocity (pitch_rate about the horizontal body
axis e1, yaw_rate about e2), as a tip-off at burnout or stage separation would give.
RocketPy is imported only inside the functions that build or fly.
"""

from dataclasses import dataclass
import math
from pathlib import Path

import numpy as np

from yaw_predictor.analysis.sixdof.frames import attitude_along
from yaw_predictor.flight.vehicle import load_yaml

SECTIONS = ('name', 'description', 'environment', 'rocket', 'motor', 'nose', 'fins', 'tail',
            'burnout', 'flight')
BURNOUT_KEYS = ('altitude', 'speed', 'gamma_deg', 'heading_deg', 'roll_rate', 'pitch_rate',
                'yaw_rate')
FLIGHT_KEYS = ('duration_s', 'max_time_step', 'rtol')
# RocketPy's ISA extrapolates density below zero above about 81 km (checked in 1.13).
MAX_ALTITUDE_M = 80000.0


@dataclass
class SixDofCase:
    name: str
    description: str
    data: dict
    path: Path = None


def load_sixdof_case(path):
    """Read and check the top level of a RocketPy case file (module docstring)."""
    path = Path(path)
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ValueError(f'{path}: expected a mapping')
    unknown = set(data) - set(SECTIONS)
    if unknown:
        raise ValueError(f'{path}: unknown section(s) {sorted(unknown)}')
    for key in ('rocket', 'nose', 'fins', 'burnout', 'flight'):
        if not isinstance(data.get(key), dict):
            raise ValueError(f'{path}: missing section {key}')
    for key, allowed in (('burnout', BURNOUT_KEYS), ('flight', FLIGHT_KEYS)):
        bad = set(data[key]) - set(allowed)
        if bad:
            raise ValueError(f'{path}: {key}: unknown key(s) {sorted(bad)}')
    return SixDofCase(name=str(data.get('name', path.stem)),
                      description=str(data.get('description', '')), data=data, path=path)


def build_environment(case):
    from rocketpy import Environment

    env_cfg = dict(case.data.get('environment') or {})
    rotation = env_cfg.pop('earth_rotation', False)
    env = Environment(gravity=env_cfg.pop('gravity', 9.80665),
                      max_expected_height=env_cfg.pop('max_expected_height', MAX_ALTITUDE_M))
    if env_cfg:
        raise ValueError(f'environment: unknown key(s) {sorted(env_cfg)}')
    if not rotation:
        env.earth_rotation_vector = [0.0, 0.0, 0.0]
    return env


def build_rocket(case):
    """Return the RocketPy Rocket of a case, motor and surfaces added."""
    from rocketpy import GenericMotor, Rocket

    d = case.data
    r = dict(d['rocket'])
    r['power_off_drag'] = [tuple(p) for p in r['power_off_drag']]
    rocket = Rocket(**r)
    if d.get('motor'):
        m = dict(d['motor'])
        position = m.pop('position')
        rocket.add_motor(GenericMotor(**m), position=position)
    rocket.add_nose(**d['nose'])
    rocket.add_trapezoidal_fins(**d['fins'])
    if d.get('tail'):
        rocket.add_tail(**d['tail'])
    return rocket


def burnout_state(case, rocket):
    """Return the initial_solution [t, x, y, z, vx, vy, vz, e0..e3, w1, w2, w3] at burnout."""
    b = case.data['burnout']
    gam, head = math.radians(b['gamma_deg']), math.radians(b.get('heading_deg', 0.0))
    v = b['speed'] * np.array([math.cos(gam) * math.sin(head),
                               math.cos(gam) * math.cos(head), math.sin(gam)])
    q = attitude_along(v)
    t0 = float(rocket.motor.burn_out_time)
    return [t0, 0.0, 0.0, float(b['altitude']), *map(float, v), *map(float, q),
            float(b.get('pitch_rate', 0.0)), float(b.get('yaw_rate', 0.0)),
            float(b.get('roll_rate', 0.0))]


def run_case(case):
    """Build and fly a case in RocketPy; returns (flight, rocket, environment)."""
    from rocketpy import Flight

    env = build_environment(case)
    rocket = build_rocket(case)
    init = burnout_state(case, rocket)
    f = case.data['flight']
    # Tight absolute tolerances: the yaw rates are small numbers (RocketPy default 1e-3).
    atol = 3 * [1e-3] + 3 * [1e-4] + 4 * [1e-10] + 3 * [1e-8]
    flight = Flight(rocket=rocket, environment=env, rail_length=1.0,
                    inclination=case.data['burnout']['gamma_deg'],
                    heading=case.data['burnout'].get('heading_deg', 0.0),
                    initial_solution=init, max_time=init[0] + float(f['duration_s']),
                    max_time_step=float(f.get('max_time_step', 0.005)),
                    rtol=float(f.get('rtol', 1e-8)), atol=atol, terminate_on_apogee=True,
                    verbose=False)
    top = max(row[3] for row in flight.solution)
    if top > MAX_ALTITUDE_M:
        raise ValueError(f'{case.name}: flight reached {top:.0f} m, above the '
                         f'{MAX_ALTITUDE_M:.0f} m where the standard atmosphere of RocketPy '
                         'holds; shorten flight.duration_s')
    return flight, rocket, env
