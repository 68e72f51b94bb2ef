# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The `dispersion:` section of a case: its dotted keys, distributions and correlations.

parse_spec checks the section against the values the case has (nominal_values) and
returns a Spec, the parameters in sorted key order; every refusal is an InputError
naming `dispersion.KEY` (docs/dispersion.md has the format).
"""

from dataclasses import dataclass
import math

import numpy as np

from yaw_predictor.errors import InputError
from yaw_predictor.flight.vehicle import AERO_KEYS, MASS_KEYS
from yaw_predictor.prediction.maps import sweep

RESERVED = ('altitudes_m', 'correlations')
YAW_KEYS = ('alpha_deg', 'beta_deg', 'alpha_rate_deg_s', 'beta_rate_deg_s')
# trajectory key -> the start-state field it sets, per path model.
TRAJECTORY_KEYS = {
    'straight': {'altitude0': 'altitude0', 'speed': 'speed0', 'gamma_deg': 'gamma_deg',
                 'roll_rate': 'roll_rate0'},
    'ballistic': {'altitude0': 'altitude0', 'speed0': 'speed0', 'gamma0_deg': 'gamma_deg',
                  'roll_rate0': 'roll_rate0'},
}


@dataclass(frozen=True)
class Parameter:
    """One dispersed case value: its dotted key, distribution and nominal value."""

    key: str
    field: str        # the start-state field, 'vehicle.<...>' or 'initial_yaw.<...>'
    kind: str         # 'normal' or 'uniform'
    a: float          # normal: sigma (absolute or relative); uniform: low
    b: float          # uniform: high (0 for a normal)
    rel: bool         # the draw is a factor of the nominal value
    nominal: float    # the case's value (NaN for a Mach table)
    table: bool       # an aero Mach table: the draw is a factor (rel) or an offset

    def values(self, z, u):
        """Map standard normals z (or their uniforms u) to this parameter's draws."""
        if self.kind == 'normal':
            if self.table:
                return 1.0 + self.a * z if self.rel else self.a * z
            sigma = self.a * abs(self.nominal) if self.rel else self.a
            return self.nominal + sigma * z
        x = self.a + (self.b - self.a) * u
        return x if self.table or not self.rel else self.nominal * x

    @property
    def column(self):
        """Return the column name of the draws in samples.csv (a table's factor, offset)."""
        if not self.table:
            return self.key
        return self.key + ('.scale' if self.rel else '.offset')


@dataclass
class Spec:
    """The parsed `dispersion:` section (parameters in sorted key order)."""

    parameters: tuple
    altitudes: np.ndarray
    chol: np.ndarray = None    # lower Cholesky factor of the correlation matrix, or None

    @property
    def keys(self):
        return tuple(p.key for p in self.parameters)


def key_error(key, text):
    """Return the InputError of a bad `dispersion.KEY` (or of the section, key None)."""
    return InputError(f'dispersion.{key}: {text}' if key else f'dispersion: {text}')


def _number(key, v, what='a number'):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise key_error(key, f'expected {what}, got {v!r}')
    return float(v)


def path_model(case):
    """Return the case's path model, 'straight' or 'ballistic' (TRAJECTORY_KEYS' keys)."""
    return sweep.path_model(case, 'dispersion')


def nominal_values(case):
    """Return {dotted key: (field, nominal value or None for a Mach table)} of a case."""
    model = path_model(case)
    p = case.path
    start = {'altitude0': p.altitude0, 'speed0': p.speed0, 'gamma_deg': math.degrees(p.gamma0),
             'roll_rate0': p.roll_rate0}
    out = {f'trajectory.{k}': (f, float(start[f])) for k, f in TRAJECTORY_KEYS[model].items()}
    yaw = {'alpha_deg': case.xi0.imag, 'beta_deg': case.xi0.real,
           'alpha_rate_deg_s': case.xi_rate0.imag, 'beta_rate_deg_s': case.xi_rate0.real}
    out.update({f'initial_yaw.{k}': (f'initial_yaw.{k}', math.degrees(yaw[k]))
                for k in YAW_KEYS})
    v = case.vehicle
    out.update({f'vehicle.{k}': (f'vehicle.{k}', float(getattr(v, k))) for k in MASS_KEYS})
    for k in AERO_KEYS:
        c = v.aero[k]
        out[f'vehicle.aero.{k}'] = (f'vehicle.aero.{k}',
                                    None if not c.is_constant else float(c.value[0]))
    return out


def _distribution(key, entry, nominal):
    """Parse one entry into (kind, a, b, rel); InputError naming the key."""
    if not isinstance(entry, dict) or len(entry) != 1:
        raise key_error(key, f'expected {{normal: SIGMA}} or {{uniform: [LOW, HIGH]}}, '
                             f'got {entry!r}')
    (kind, arg), = entry.items()
    if kind not in ('normal', 'uniform'):
        raise key_error(key, f'unknown distribution {kind!r} (expected normal or uniform)')
    rel = isinstance(arg, dict)
    if rel:
        if set(arg) != {'rel'}:
            raise key_error(key, f'{kind}: expected a number or {{rel: ...}}, got {arg!r}')
        arg = arg['rel']
        if nominal is not None and nominal == 0.0:
            raise key_error(key, f'{kind}: {{rel: ...}} of a zero value (give SIGMA in '
                                 'the units of the value)')
    if kind == 'normal':
        sigma = _number(key, arg, 'a sigma (a number)')
        if not sigma > 0:
            raise key_error(key, f'normal: sigma must be positive, got {sigma:g}')
        return 'normal', sigma, 0.0, rel
    if not isinstance(arg, (list, tuple)) or len(arg) != 2:
        raise key_error(key, f'uniform: expected [LOW, HIGH], got {arg!r}')
    lo, hi = (_number(key, x, 'LOW and HIGH numbers') for x in arg)
    if not hi > lo:
        raise key_error(key, f'uniform: expected LOW < HIGH, got [{lo:g}, {hi:g}]')
    if nominal is None and not rel:
        raise key_error(key, 'uniform [LOW, HIGH] of a Mach table: give {rel: [LO, HI]} '
                             '(factors of the table) or a normal')
    return 'uniform', lo, hi, rel


def parse_spec(case, section=None):
    """
    Validate the case's `dispersion:` section (or `section`) into a Spec.

    InputError naming the key for an unknown key, a value the case does not have, a
    distribution that is not one, a bad correlation or an empty section.
    """
    section = case.dispersion if section is None else section
    if not section:
        raise InputError('dispersion: the case has no dispersion: section (see '
                         'docs/dispersion.md)')
    if not isinstance(section, dict):
        raise InputError('dispersion: expected a mapping of dotted keys')
    nominals = nominal_values(case)
    params = []
    for key in sorted(k for k in section if k not in RESERVED):
        if not isinstance(key, str) or key not in nominals:
            hint = ('expected dotted keys like initial_yaw.alpha_deg' if key in
                    ('vehicle', 'trajectory', 'initial_yaw') else
                    f'valid for this case: {", ".join(sorted(nominals))}')
            raise key_error(key, f'not a dispersible value of this case ({hint})')
        fld, nominal = nominals[key]
        kind, a, b, rel = _distribution(key, section[key], nominal)
        params.append(Parameter(key=key, field=fld, kind=kind, a=a, b=b, rel=rel,
                                nominal=math.nan if nominal is None else nominal,
                                table=nominal is None))
    if not params:
        raise InputError('dispersion: no parameter to disperse (only '
                         f'{", ".join(k for k in RESERVED if k in section)})')
    alts = section.get('altitudes_m', [])
    if not isinstance(alts, (list, tuple)):
        raise key_error('altitudes_m', f'expected a list of altitudes in m, got {alts!r}')
    alts = np.array(sorted(_number('altitudes_m', h, 'altitudes in m') for h in alts))
    if len(alts) != len(set(alts.tolist())):
        raise key_error('altitudes_m', 'an altitude is given twice')
    return Spec(parameters=tuple(params), altitudes=alts,
                chol=_correlations(section.get('correlations'), [p.key for p in params]))


def _correlations(entries, keys):
    if entries is None:
        return None
    if not isinstance(entries, list):
        raise key_error('correlations', 'expected a list of [KEY, KEY, R]')
    c = np.eye(len(keys))
    for e in entries:
        if not (isinstance(e, (list, tuple)) and len(e) == 3):
            raise key_error('correlations', f'expected [KEY, KEY, R], got {e!r}')
        a, b, r = e
        for k in (a, b):
            if k not in keys:
                raise key_error('correlations', f'{k!r} is not a dispersed key')
        r = _number('correlations', r, 'a correlation R')
        if a == b or not -1 < r < 1:
            raise key_error('correlations', f'[{a}, {b}, {r:g}]: need two keys and -1 < R < 1')
        i, j = keys.index(a), keys.index(b)
        c[i, j] = c[j, i] = r
    try:
        return np.linalg.cholesky(c)
    except np.linalg.LinAlgError:
        raise key_error('correlations',
                        'the correlation matrix is not positive definite') from None
