# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Vehicle files and the parameters D, G, M, T of Stone's Eq. 4.

Normalisation (Murphy's, as Eq. 1 implies in dimensional S): slopes per radian,
pitch-rate coefficients per (q l / V), the Magnus moment per (p l / V) per radian of
yaw, l = reference length. A statically stable vehicle has CM_alpha < 0, so M < 0.
"""

from dataclasses import dataclass, replace
import math
from pathlib import Path

import numpy as np
import yaml

from yaw_predictor.errors import InputError
from yaw_predictor.theory import kernels
from yaw_predictor.theory.jit import AVAILABLE, njit


@njit
def _mach_point(mach, knots, values, count):
    """kernels.mach_table at one Mach number, compiled (the ODE references call it)."""
    return kernels.mach_table(mach, knots, values, count)


# The order of the rows of Vehicle.pack() and of kernels.aero_at / kernels.eq4_dmt.
AERO_KEYS = ('CN_alpha', 'CD', 'CM_alpha', 'CMq_plus_CMalphadot', 'CMp_alpha')
MASS_KEYS = ('reference_area', 'reference_length', 'mass', 'axial_inertia',
             'transverse_inertia')
TOP_KEYS = ('name',) + MASS_KEYS + ('aero', 'notes', 'uncertainty')
UNCERTAINTY_KEYS = AERO_KEYS + MASS_KEYS   # the optional 1-sigma block (docs/confidence.md)


@dataclass(frozen=True)
class Coefficient:
    """A coefficient, constant or tabulated over Mach (linear, held constant outside)."""

    value: np.ndarray
    mach: np.ndarray = None

    @property
    def is_constant(self):
        return self.mach is None or len(self.value) == 1

    def __call__(self, mach):
        """Coefficient at Mach number(s) `mach` (scalar or array)."""
        if self.is_constant:
            return np.full(np.shape(mach), self.value[0]) if np.ndim(mach) else \
                float(self.value[0])
        if AVAILABLE and np.ndim(mach) == 0:
            return _mach_point(float(mach), self.mach, self.value, len(self.mach))
        return kernels.mach_table(mach, self.mach, self.value, len(self.mach))


@dataclass(frozen=True)
class StoneParameters:
    """Eq. 4: D (m^2/kg), M (m/kg), T (m^2/kg), G (1/m), arrays or scalars."""

    D: np.ndarray
    M: np.ndarray
    T: np.ndarray
    G: np.ndarray


@dataclass(frozen=True)
class Vehicle:
    name: str
    reference_area: float       # A, m^2
    reference_length: float     # l, m
    mass: float                 # m, kg
    axial_inertia: float        # Ix, kg m^2
    transverse_inertia: float   # I = Iy = Iz, kg m^2
    aero: dict
    # key -> ('abs', sigma) or ('rel', r): the `uncertainty:` block, 1-sigma; None: none
    uncertainty: dict = None

    @property
    def is_constant(self):
        """Tell whether no coefficient depends on Mach."""
        return all(c.is_constant for c in self.aero.values())

    def coefficient(self, key, mach):
        return self.aero[key](mach)

    @property
    def mass_props(self):
        """Return (A m^2, l m, m kg, Ix kg m^2, I kg m^2) as kernels.eq4_dmt takes them."""
        return np.array([self.reference_area, self.reference_length, self.mass,
                         self.axial_inertia, self.transverse_inertia])

    def pack(self):
        """
        Return (mass_props, (knots, values, counts)) for compiled engines (kernels.aero_at).

        knots, values: (5, K) float rows in AERO_KEYS order, K the longest table, padded;
        counts: the number of knots of each row (1 for a constant).
        """
        rows = [self.aero[k] for k in AERO_KEYS]
        width = max(len(c.value) for c in rows)
        knots = np.zeros((len(rows), width))
        values = np.zeros((len(rows), width))
        counts = np.zeros(len(rows), dtype=np.int64)
        for j, c in enumerate(rows):
            n = 1 if c.is_constant else len(c.value)
            counts[j] = n
            values[j, :n] = c.value[:n]
            knots[j, :n] = 0.0 if c.is_constant else c.mach
        return self.mass_props, (knots, values, counts)

    def parameters(self, mach, roll_rate, speed):
        """Eq. 4 at Mach `mach`, roll rate `roll_rate` (rad/s), speed `speed` (m/s)."""
        props = self.mass_props
        D, M, T = kernels.eq4_dmt(*(self.aero[k](mach) for k in AERO_KEYS), props)
        G = kernels.eq4_g(np.asarray(roll_rate), np.asarray(speed), props)
        return StoneParameters(D=D, M=M, T=T, G=G)

    def with_aero(self, **values):
        """Copy with some aero entries replaced by constants (used by parameter sweeps)."""
        aero = dict(self.aero)
        for k, v in values.items():
            if k not in AERO_KEYS:
                raise InputError(f'aero.{k}: unknown coefficient (expected one of '
                                 f'{", ".join(AERO_KEYS)})')
            aero[k] = Coefficient(value=np.array([float(v)]))
        return Vehicle(self.name, self.reference_area, self.reference_length, self.mass,
                       self.axial_inertia, self.transverse_inertia, aero, self.uncertainty)

    def sigma(self, key):
        """Return the 1-sigma of `key` as ('abs', sigma) or ('rel', r); None if not given."""
        return (self.uncertainty or {}).get(key)

    def shifted(self, key, n_sigma):
        """
        Copy with `key` (an aero coefficient or a mass property) moved by n_sigma * 1-sigma.

        An absolute sigma shifts a Mach table as a whole, a relative one scales it.
        """
        kind, size = self.sigma(key)
        if key in AERO_KEYS:
            c = self.aero[key]
            value = c.value + n_sigma * size if kind == 'abs' else c.value * (1.0 + n_sigma * size)
            return replace(self, aero={**self.aero, key: Coefficient(value=value, mach=c.mach)})
        value = getattr(self, key)
        value = value + n_sigma * size if kind == 'abs' else value * (1.0 + n_sigma * size)
        return replace(self, **{key: float(value)})


def _number(value, key):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f'{key}: expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f'{key}: must be finite, got {value!r}')
    return value


def _coefficient(value, key):
    if isinstance(value, dict):
        unknown = set(value) - {'mach', 'value'}
        if unknown:
            raise InputError(f'{key}: unknown table key(s) {sorted(unknown)} '
                             '(expected mach, value)')
        for sub in ('mach', 'value'):
            if sub not in value:
                raise InputError(f'{key}.{sub}: missing')
            if not isinstance(value[sub], list) or not value[sub]:
                raise InputError(f'{key}.{sub}: expected a non-empty list')
        mach = np.array([_number(v, f'{key}.mach') for v in value['mach']])
        vals = np.array([_number(v, f'{key}.value') for v in value['value']])
        if len(mach) != len(vals):
            raise InputError(f'{key}: mach has {len(mach)} entries but value has '
                             f'{len(vals)}')
        if np.any(mach < 0) or np.any(np.diff(mach) <= 0):
            raise InputError(f'{key}.mach: must be non-negative and strictly increasing')
        return Coefficient(value=vals, mach=mach)
    return Coefficient(value=np.array([_number(value, key)]))


def vehicle_from_mapping(data, source='vehicle'):
    """Validate a vehicle mapping (as read from YAML) and build a Vehicle."""
    if not isinstance(data, dict):
        raise InputError(f'{source}: expected a mapping of vehicle keys')
    unknown = set(data) - set(TOP_KEYS)
    if unknown:
        raise InputError(f'{source}: unknown key(s) {sorted(unknown)}')
    values = {}
    for key in MASS_KEYS:
        if key not in data:
            raise InputError(f'{source}: missing key {key}')
        values[key] = _number(data[key], key)
        if values[key] <= 0:
            raise InputError(f'{key}: must be positive, got {values[key]!r}')
    if 'aero' not in data or not isinstance(data['aero'], dict):
        raise InputError(f'{source}: missing key aero (a mapping of coefficients)')
    unknown = set(data['aero']) - set(AERO_KEYS)
    if unknown:
        raise InputError(f'aero: unknown key(s) {sorted(unknown)} '
                         f'(expected {", ".join(AERO_KEYS)})')
    aero = {}
    for key in AERO_KEYS:
        if key not in data['aero']:
            raise InputError(f'aero: missing key {key}')
        aero[key] = _coefficient(data['aero'][key], f'aero.{key}')
    if np.any(aero['CD'].value < 0):
        raise InputError('aero.CD: must be non-negative')
    return Vehicle(name=str(data.get('name', 'unnamed')), aero=aero,
                   uncertainty=_uncertainty(data.get('uncertainty'), values), **values)


def _uncertainty(block, mass_values):
    """
    Validate the optional `uncertainty:` block: key -> ('abs', sigma) or ('rel', r).

    Each entry is a 1-sigma: a number (the key's units) or {rel: r} (a fraction of the
    value). A mass property's sigma must stay below its value (the prediction evaluates
    the vehicle at +-1 sigma).
    """
    if block is None:
        return None
    if not isinstance(block, dict):
        raise InputError('uncertainty: expected a mapping of coefficient or mass property: '
                         '1-sigma')
    unknown = set(block) - set(UNCERTAINTY_KEYS)
    if unknown:
        raise InputError(f'uncertainty: unknown key(s) {sorted(unknown)} (expected '
                         f'{", ".join(UNCERTAINTY_KEYS)})')
    out = {}
    for key, v in block.items():
        name = f'uncertainty.{key}'
        if isinstance(v, dict):
            if set(v) != {'rel'}:
                raise InputError(f'{name}: expected a number or {{rel: fraction}}, got {v!r}')
            kind, size = 'rel', _number(v['rel'], f'{name}.rel')
        else:
            kind, size = 'abs', _number(v, name)
        if size < 0:
            raise InputError(f'{name}: a 1-sigma must be non-negative, got {size!r}')
        if key in MASS_KEYS and (size >= 1.0 if kind == 'rel' else size >= mass_values[key]):
            raise InputError(f'{name}: 1-sigma must be below the value of {key} '
                             f'({mass_values[key]:g}), got {v!r}')
        if size > 0:
            out[key] = (kind, size)
    return out


def load_yaml(path):
    """Safe-load a YAML file, turning I/O and syntax problems into InputError."""
    path = Path(path)
    try:
        with open(path, encoding='utf-8') as f:
            return yaml.safe_load(f)
    except OSError as e:
        raise InputError(f'{path}: cannot read ({e.strerror})') from None
    except yaml.YAMLError as e:
        raise InputError(f'{path}: not valid YAML ({str(e).splitlines()[0]})') from None


def load_vehicle(path):
    """Load and validate a vehicle YAML file."""
    return vehicle_from_mapping(load_yaml(path), source=str(path))


def default_vehicle_path():
    """Return the path of the embedded representative 9-inch sounding rocket."""
    return Path(__file__).resolve().parent.parent / 'data' / 'sounding_rocket_9in.yaml'
