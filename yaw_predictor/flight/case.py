# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Case files: one prediction problem (vehicle, atmosphere, trajectory, initial yaw)."""

from dataclasses import dataclass
import math
from pathlib import Path

import numpy as np

from yaw_predictor.environment.atmosphere import atmosphere_from_mapping
from yaw_predictor.errors import InputError
from yaw_predictor.flight.model import (DEFAULT_CONFIDENCE, Model, MODEL_ERROR,
                                        model_from_case_mapping)
from yaw_predictor.flight.trajectory import BallisticCoast, StraightPath
from yaw_predictor.flight.vehicle import load_yaml, vehicle_from_mapping

CASE_KEYS = ('vehicle', 'atmosphere', 'trajectory', 'initial_yaw', 'output', 'name',
             'simulation', 'theory', 'dispersion')
THEORY_KEYS = ('gravity_damping', 'path_curvature', 'model_error')
STRAIGHT_KEYS = ('model', 'altitude0', 'speed', 'gamma_deg', 'roll_rate')
BALLISTIC_KEYS = ('model', 'altitude0', 'speed0', 'gamma0_deg', 'roll_rate0', 'spin',
                  'roll_decay_time_s')
YAW_KEYS = ('alpha_deg', 'beta_deg', 'alpha_rate_deg_s', 'beta_rate_deg_s')
OUTPUT_KEYS = ('until_altitude', 'points', 'bound_confidence')
STRAIGHT_LABELS = {'altitude0': 'trajectory.altitude0', 'speed0': 'trajectory.speed',
                   'gamma_deg': 'trajectory.gamma_deg'}
BALLISTIC_LABELS = {'altitude0': 'trajectory.altitude0', 'speed0': 'trajectory.speed0',
                    'gamma_deg': 'trajectory.gamma0_deg'}


@dataclass
class Case:
    name: str
    vehicle: object
    atmosphere: object
    path: object
    xi0: complex          # beta + i alpha at the start, rad
    xi_rate0: complex     # d(beta + i alpha)/dt at the start, rad/s
    until_altitude: float
    points: int
    simulation: dict = None   # the raw `simulation:` section, validated by simulation.py
    # theory.gravity_damping: P = rho D + pg (wkb.py); false is the paper's Eq. 3.
    gravity_damping: bool = True
    bound_confidence: float = DEFAULT_CONFIDENCE   # output.bound_confidence
    model_error: float = MODEL_ERROR   # theory.model_error (docs/confidence.md)
    dispersion: dict = None   # the raw `dispersion:` section (analysis/dispersion/)
    # theory.path_curvature: with gravity_damping, the forced response (docs/curvature.md).
    path_curvature: bool = True

    @property
    def model(self):
        """Return the physics Model of the case (flight/model.py)."""
        return Model(gravity_damping=self.gravity_damping,
                     path_curvature=self.path_curvature,
                     atmosphere=getattr(self.atmosphere, 'name', 'us76'),
                     spin=getattr(self.path, 'spin', 'constant_p_over_v'),
                     model_error=self.model_error, bound_confidence=self.bound_confidence)

    @property
    def dxi0_ds(self):
        """Return the initial yaw rate per metre of path (rad/m)."""
        return self.xi_rate0 / float(self.path.state(0.0).speed)


def _num(section, data, key, default=None, required=True):
    if key not in data:
        if required and default is None:
            raise InputError(f'{section}: missing key {key}')
        return default
    v = data[key]
    if isinstance(v, str) and _is_number(v):
        # YAML 1.1 reads 1.0e6 (no sign in the exponent) as text, not as a number.
        raise InputError(f'{section}.{key}: expected a number, got the text {v!r} (YAML '
                         'reads an exponent without its sign as text: write 1.0e+6)')
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f'{section}.{key}: expected a finite number, got {v!r}')
    return float(v)


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def _first_bad(values, ok):
    """Return the first element of `values` (scalar or array) where `ok` fails, or None."""
    v = np.atleast_1d(np.asarray(values, dtype=float))
    bad = v[~ok(v)]
    return float(bad[0]) if bad.size else None


def check_start_state(model, until_altitude, labels, altitude0=None, speed0=None,
                      gamma_deg=None):
    """
    Refuse a start of the path the theory is not for; InputError naming labels[key].

    The one check of both `predict` (a case's trajectory) and `map` (every swept value):
    an ascent (0 < gamma <= 90 deg) at a positive speed, starting below
    output.until_altitude and, for a ballistic coast, on or above the ground. Values may
    be arrays (each element is checked); None: not checked. labels maps 'altitude0',
    'speed0', 'gamma_deg' to the name the user wrote (a case key or a --sweep).
    """
    with np.errstate(invalid='ignore'):
        if speed0 is not None:
            bad = _first_bad(speed0, lambda v: v > 0)
            if bad is not None:
                raise InputError(f'{labels["speed0"]}: must be positive, got {bad:g} m/s')
        if gamma_deg is not None:
            bad = _first_bad(gamma_deg, lambda v: (v > 0) & (v <= 90))
            if bad is not None:
                raise InputError(f'{labels["gamma_deg"]}: the theory is of ascents '
                                 f'(0 < gamma <= 90 deg), got {bad:g} deg')
        if altitude0 is not None:
            bad = _first_bad(altitude0, lambda v: v < until_altitude)
            if bad is not None:
                raise InputError(f'{labels["altitude0"]}: must stay below '
                                 f'output.until_altitude ({until_altitude:g} m), got '
                                 f'{bad:g} m')
            bad = _first_bad(altitude0, lambda v: v >= 0)
            if model == 'ballistic' and bad is not None:
                raise InputError(f'{labels["altitude0"]}: a coast starts on or above the '
                                 f'ground (>= 0 m), got {bad:g} m')


def check_keys(section, data, allowed):
    """Refuse a section that is not a mapping or has keys outside `allowed` (InputError)."""
    if not isinstance(data, dict):
        raise InputError(f'{section}: expected a mapping')
    unknown = set(data) - set(allowed)
    if unknown:
        raise InputError(f'{section}: unknown key(s) {sorted(unknown)} '
                         f'(expected {", ".join(allowed)})')


def bounded_number(key, v, lo, hi):
    """Return v as a float; InputError naming key unless a number in [lo, hi] (as given)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or not lo <= v <= hi:
        raise InputError(f'{key}: expected a number in [{lo}, {hi}], got {v!r}')
    return float(v)


def case_from_mapping(data, base_dir, name='case'):
    """Validate a case mapping; relative vehicle paths resolve against base_dir."""
    check_keys('case', data, CASE_KEYS)
    if 'vehicle' not in data:
        raise InputError('case: missing key vehicle')
    veh = data['vehicle']
    if isinstance(veh, str):
        vehicle = load_vehicle_file(Path(base_dir) / veh)
    else:
        vehicle = vehicle_from_mapping(veh, source='vehicle')
    atmosphere = atmosphere_from_mapping(data.get('atmosphere'))
    out = data.get('output', {}) or {}
    check_keys('output', out, OUTPUT_KEYS)
    until = _num('output', out, 'until_altitude', 120000.0)
    points = out.get('points', 2000)
    if isinstance(points, bool) or not isinstance(points, int) or not 3 <= points <= 10**7:
        raise InputError(f'output.points: expected an integer >= 3, got {points!r}')

    traj = data.get('trajectory')
    if not isinstance(traj, dict) or 'model' not in traj:
        raise InputError('trajectory: missing (expected a mapping with model: straight or '
                         'ballistic)')
    if traj['model'] == 'straight':
        check_keys('trajectory', traj, STRAIGHT_KEYS)
        h0 = _num('trajectory', traj, 'altitude0')
        speed, gamma = _num('trajectory', traj, 'speed'), _num('trajectory', traj, 'gamma_deg')
        check_start_state('straight', until, STRAIGHT_LABELS, h0, speed, gamma)
        path = StraightPath(h0, speed, math.radians(gamma),
                            _num('trajectory', traj, 'roll_rate', 0.0), until)
    elif traj['model'] == 'ballistic':
        check_keys('trajectory', traj, BALLISTIC_KEYS)
        h0 = _num('trajectory', traj, 'altitude0')
        speed, gamma = _num('trajectory', traj, 'speed0'), _num('trajectory', traj, 'gamma0_deg')
        check_start_state('ballistic', until, BALLISTIC_LABELS, h0, speed, gamma)
        path = BallisticCoast(vehicle, atmosphere, h0, speed, math.radians(gamma),
                              _num('trajectory', traj, 'roll_rate0', 0.0),
                              spin=traj.get('spin', 'constant_p_over_v'),
                              until_altitude=until,
                              roll_decay_time=_num('trajectory', traj, 'roll_decay_time_s',
                                                   30.0))
    else:
        raise InputError(f'trajectory.model: unknown model {traj["model"]!r} (expected '
                         'straight or ballistic)')

    theory = data.get('theory', {}) or {}
    check_keys('theory', theory, THEORY_KEYS)
    model = model_from_case_mapping(theory, out)

    yaw = data.get('initial_yaw', {}) or {}
    check_keys('initial_yaw', yaw, YAW_KEYS)
    y = {k: _num('initial_yaw', yaw, k, 0.0, required=False) for k in YAW_KEYS}
    xi0 = complex(math.radians(y['beta_deg']), math.radians(y['alpha_deg']))
    rate0 = complex(math.radians(y['beta_rate_deg_s']), math.radians(y['alpha_rate_deg_s']))
    if xi0 == 0 and rate0 == 0:
        raise InputError('initial_yaw: all zero, so the predicted motion is identically zero')
    return Case(name=str(data.get('name', name)), vehicle=vehicle, atmosphere=atmosphere,
                path=path, xi0=xi0, xi_rate0=rate0, until_altitude=until, points=points,
                simulation=data.get('simulation'), gravity_damping=model.gravity_damping,
                path_curvature=model.path_curvature,
                bound_confidence=model.bound_confidence, model_error=model.model_error,
                dispersion=_dispersion_section(data.get('dispersion')))


def _dispersion_section(section):
    """Return the `dispersion:` section as written (analysis/dispersion/spec.py checks it)."""
    if section is not None and not isinstance(section, dict):
        raise InputError('dispersion: expected a mapping of dotted keys (see '
                         'docs/dispersion.md)')
    return section


def read_yaml(path):
    """Safe-load a YAML file; InputError for I/O, syntax or text that is not UTF-8."""
    path = Path(path)
    try:
        path.read_bytes().decode('utf-8')
    except UnicodeDecodeError as e:
        raise InputError(f'{path}: not UTF-8 text (byte {e.start}: '
                         f'{e.object[e.start:e.start + 1]!r})') from None
    except OSError:
        pass   # load_yaml names the I/O problem
    return load_yaml(path)


def load_vehicle_file(path):
    """Load and validate a vehicle YAML file (read_yaml's checks)."""
    return vehicle_from_mapping(read_yaml(path), source=str(path))


def load_case(path):
    """Load and validate a case YAML file."""
    path = Path(path)
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise InputError(f'{path}: expected a mapping of case keys')
    return case_from_mapping(data, path.resolve().parent, name=path.stem)


def default_case_path():
    """Return the embedded default case (representative 9-inch sounding rocket)."""
    return Path(__file__).resolve().parent.parent / 'data' / 'default_case.yaml'


def sample_distances(case):
    """`points` distances evenly spaced in S from 0 to the end of the path (m)."""
    return np.linspace(0.0, case.path.s_end, case.points)
