# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The grid of a stability map: which case parameters are swept, over which values.

Sweepable parameters (`PARAMETERS`): `roll_rate` (rad/s at the start of the path:
the trajectory's roll_rate or roll_rate0), `gamma_deg` (flight-path angle at the
start), `altitude0` (m), `speed0` (m/s, the speed of a straight path), and the
vehicle's `CM_alpha` (static margin), `CMq_plus_CMalphadot` (damping) and
`CMp_alpha` (Magnus). A swept aero coefficient replaces the case's constant or Mach
table by a constant per grid point (as `Vehicle.with_aero`).
"""

from dataclasses import dataclass, replace
import math

import numpy as np

from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import check_start_state
from yaw_predictor.flight.trajectory import BallisticCoast, StraightPath

PARAMETERS = {
    'roll_rate': 'roll rate at the start of the path, rad/s',
    'gamma_deg': 'flight-path angle at the start of the path, deg',
    'altitude0': 'altitude at the start of the path, m',
    'speed0': 'speed at the start of the path (straight: the speed), m/s',
    'CM_alpha': 'static moment slope (static margin), 1/rad',
    'CMq_plus_CMalphadot': 'pitch damping, per (q l / V)',
    'CMp_alpha': 'Magnus moment, per (p l / V) per rad',
}
PATH_PARAMETERS = ('gamma_deg', 'altitude0', 'speed0')
AERO_PARAMETERS = ('CM_alpha', 'CMq_plus_CMalphadot', 'CMp_alpha')
MAX_CASES = 10**6         # cases in one grid (build_grid refuses more)
BYTES_PER_CASE = 1000     # peak memory a case, rounded up (with coasts: RESULTS.md)


@dataclass(frozen=True)
class Sweep:
    """One swept parameter: its name and the values (linspace of START:STOP:N)."""

    name: str
    values: np.ndarray


def _valid_names():
    return ', '.join(PARAMETERS)


def parse_sweep(text):
    """Parse NAME=START:STOP:N into a Sweep; InputError naming the problem."""
    name, sep, rng = str(text).partition('=')
    name = name.strip()
    if not sep:
        raise InputError(f'--sweep {text!r}: expected NAME=START:STOP:N '
                         f'(NAME one of {_valid_names()})')
    if name not in PARAMETERS:
        raise InputError(f'--sweep: unknown parameter {name!r} (valid: {_valid_names()})')
    parts = rng.split(':')
    if len(parts) != 3:
        raise InputError(f'--sweep {name}: expected START:STOP:N, got {rng!r}')
    try:
        start, stop = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f'--sweep {name}: START and STOP must be numbers, '
                         f'got {rng!r}') from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise InputError(f'--sweep {name}: START and STOP must be finite, got {rng!r}')
    try:
        n = int(parts[2])
    except ValueError:
        raise InputError(f'--sweep {name}: N must be an integer, got {parts[2]!r}') from None
    if n < 1:
        raise InputError(f'--sweep {name}: empty range (N = {n}; need N >= 1)')
    _check_cases(f'--sweep {name}: N = {n}', n)
    if n > 1 and start == stop:
        raise InputError(f'--sweep {name}: empty range (START = STOP = {start:g} with '
                         f'N = {n})')
    with np.errstate(over='ignore', invalid='ignore'):   # refused just below
        values = np.linspace(start, stop, n)
    if not np.all(np.isfinite(values)):
        raise InputError(f'--sweep {name}: the range {start:g} to {stop:g} overflows '
                         '(its values are not all finite)')
    return Sweep(name, values)


def _check_cases(what, cases):
    """Refuse a grid of more than MAX_CASES cases, saying the memory it would need."""
    if cases > MAX_CASES:
        raise InputError(f'{what}: {cases:.4g} cases would need about '
                         f'{cases * BYTES_PER_CASE / 1e9:.3g} GB; at most {MAX_CASES} cases '
                         f'(about {MAX_CASES * BYTES_PER_CASE / 1e9:.1f} GB)')


@dataclass
class Grid:
    """The swept parameters over the grid; `values[name]` is flat over the cases."""

    sweeps: tuple
    shape: tuple
    values: dict

    @property
    def size(self):
        return int(np.prod(self.shape))

    def index(self, flat):
        """Grid indices (i,) or (i, j) of flat case number `flat`."""
        return tuple(int(x) for x in np.unravel_index(flat, self.shape))

    def flat(self, index):
        """Flat case number of grid indices (i,) or (i, j); InputError if outside."""
        index = tuple(index)
        if len(index) != len(self.shape):
            raise InputError(f'--exact: expected {len(self.shape)} index(es) for a '
                             f'{len(self.shape)}-D grid, got {index}')
        for i, n in zip(index, self.shape):
            if not 0 <= i < n:
                raise InputError(f'--exact: index {index} outside the grid {self.shape}')
        return int(np.ravel_multi_index(index, self.shape))


def path_model(case, section='map'):
    """Return 'straight' or 'ballistic', the case's kind of path; InputError naming section."""
    if isinstance(case.path, StraightPath):
        return 'straight'
    if isinstance(case.path, BallisticCoast):
        return 'ballistic'
    raise InputError(f'{section}: unsupported path {type(case.path).__name__}')


def build_grid(case, sweeps):
    """Check the sweeps against the case (names, ranges) and lay out the grid."""
    sweeps = tuple(sweeps)
    if not 1 <= len(sweeps) <= 2:
        raise InputError(f'--sweep: give one or two sweeps, got {len(sweeps)}')
    names = [sw.name for sw in sweeps]
    if len(set(names)) != len(names):
        raise InputError(f'--sweep: {names[0]} swept twice')
    model = path_model(case)
    _check_cases('--sweep ' + ' x '.join(f'{sw.name} ({len(sw.values)})' for sw in sweeps),
                 math.prod(len(sw.values) for sw in sweeps))
    # The checks of a case file's start (case.check_start_state), on every swept value.
    check_start_state(model, case.until_altitude, {k: f'--sweep {k}' for k in PATH_PARAMETERS},
                      **{sw.name: sw.values for sw in sweeps if sw.name in PATH_PARAMETERS})
    axes = np.meshgrid(*[sw.values for sw in sweeps], indexing='ij')
    return Grid(sweeps=sweeps, shape=axes[0].shape,
                values={sw.name: a.ravel() for sw, a in zip(sweeps, axes)})


@dataclass
class CaseArrays:
    """Per-case start state and aero overrides, flat over the grid."""

    altitude0: np.ndarray
    speed0: np.ndarray
    gamma0: np.ndarray
    roll_rate0: np.ndarray
    aero: dict


def case_arrays(case, grid):
    """Return the per-case start states and aero overrides of a grid, flat (CaseArrays)."""
    p = case.path
    n = grid.size
    vals = grid.values

    def get(name, default):
        return vals[name].astype(float) if name in vals else np.full(n, float(default))
    gamma = np.radians(vals['gamma_deg']) if 'gamma_deg' in vals else np.full(n, p.gamma0)
    return CaseArrays(altitude0=get('altitude0', p.altitude0), speed0=get('speed0', p.speed0),
                      gamma0=gamma, roll_rate0=get('roll_rate', p.roll_rate0),
                      aero={k: vals[k] for k in AERO_PARAMETERS if k in vals})


def case_at(case, grid, flat):
    """Return the scalar Case of grid point `flat` (for the exact method and checks)."""
    arr = case_arrays(case, grid)
    h0, v0 = float(arr.altitude0[flat]), float(arr.speed0[flat])
    gam, p0 = float(arr.gamma0[flat]), float(arr.roll_rate0[flat])
    if path_model(case) == 'straight':
        path = StraightPath(h0, v0, gam, p0, case.until_altitude)
    else:
        path = BallisticCoast(case.vehicle, case.atmosphere, h0, v0, gam, p0,
                              spin=case.path.spin, until_altitude=case.until_altitude,
                              roll_decay_time=case.path.roll_decay_time)
    vehicle = case.vehicle
    if arr.aero:
        vehicle = vehicle.with_aero(**{k: float(v[flat]) for k, v in arr.aero.items()})
    label = ', '.join(f'{k}={grid.values[k][flat]:g}' for k in grid.values)
    return replace(case, name=f'{case.name} [{label}]', path=path, vehicle=vehicle)
