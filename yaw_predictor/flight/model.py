# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The physics model in force: one set of options with one set of defaults.

A Model is resolved once, from a case file's `theory:` and `output:` sections
(`model_from_case_mapping`), the node's parameters (`model_from_config`) or a command's
flags, and handed to every engine, which records it (`Model.record`) in its outputs:
metrics.json, summary.json, predict's summary, /diagnostics. The defaults are the full
model of a real coast: gravity's share of the damping and the forced response to the
path's curvature (docs/curvature.md). An engine that cannot honour an option refuses
it in one line that names it (`Model.refuse`).
"""

from dataclasses import asdict, dataclass
import math

from yaw_predictor.errors import InputError

DEFAULT_CONFIDENCE = 0.95
# The model's relative 1-sigma against 6-DOF coasts: the rms of ln(peak / upper) over
# the RocketPy peaks after the fit window (docs/confidence.md), rounded up.
MODEL_ERROR = 0.005


def check_confidence(p, name='bound_confidence'):
    """Return p as a float if 0.5 <= p < 1, else raise InputError naming `name`."""
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.5 <= p < 1.0:
        raise InputError(f'{name}: expected a probability in [0.5, 1), got {p!r}')
    return float(p)


def check_model_error(m, name='model_error'):
    """Return m as a float if it is a finite relative 1-sigma >= 0, else InputError."""
    if isinstance(m, bool) or not isinstance(m, (int, float)) or not math.isfinite(m) \
            or not 0.0 <= m < 1.0:
        raise InputError(f'{name}: expected a relative 1-sigma in [0, 1), got {m!r}')
    return float(m)


def check_switch(value, name):
    """Return value if it is true or false, else raise InputError naming `name`."""
    if not isinstance(value, bool):
        raise InputError(f'{name}: expected true or false, got {value!r}')
    return value


@dataclass(frozen=True)
class Model:
    """The physics options (module docstring); SI, the atmosphere and spin by name."""

    gravity_damping: bool = True     # P = rho D + pg (wkb.py); false: the paper's Eq. 3
    path_curvature: bool = True      # with gravity_damping: the forced response
    atmosphere: str = 'us76'         # us76 | exponential
    spin: str = 'constant_p_over_v'  # the roll rate ahead (kernels.SPIN_MODELS)
    model_error: float = MODEL_ERROR
    bound_confidence: float = DEFAULT_CONFIDENCE

    @property
    def forced(self):
        """Tell whether the forced response to the path's curvature is carried."""
        return self.gravity_damping and self.path_curvature

    def record(self, applies=True):
        """
        Return the model as the keys every output records it under.

        applies: the path has gravity (a coast); on a straight path neither gravity's
        damping nor the forcing is carried, and the record says so.
        """
        out = asdict(self)
        out['gravity_damping'] = self.gravity_damping and bool(applies)
        out['path_curvature'] = self.forced and bool(applies)   # needs gravity's damping
        return out

    def refuse(self, engine, **cannot):
        """
        Raise InputError if an option differs from what `engine` can do (name: value).

        E.g. refuse('an engine', path_curvature=False) in one that carries only the free
        motion.
        """
        for name, value in cannot.items():
            if getattr(self, name) != value:
                raise InputError(f'{engine}: {name}={str(getattr(self, name)).lower()} is '
                                 f'not honoured here (only {str(value).lower()})')


def model_from_case_mapping(theory, output=None, spin='constant_p_over_v',
                            atmosphere='us76'):
    """Return the Model of a case file's `theory:` and `output:` sections."""
    theory = theory or {}
    output = output or {}
    return Model(
        gravity_damping=check_switch(theory.get('gravity_damping', True),
                                     'theory.gravity_damping'),
        path_curvature=check_switch(theory.get('path_curvature', True),
                                    'theory.path_curvature'),
        atmosphere=atmosphere, spin=spin,
        model_error=check_model_error(theory.get('model_error', MODEL_ERROR),
                                      'theory.model_error'),
        bound_confidence=check_confidence(output.get('bound_confidence', DEFAULT_CONFIDENCE),
                                          'output.bound_confidence'))


def model_from_config(config):
    """Return the Model of the node's parameters (a config mapping of params.py)."""
    return Model(gravity_damping=bool(config['gravity_damping']),
                 path_curvature=bool(config['path_curvature']),
                 atmosphere=str(config['atmosphere']), spin=str(config['forecast_spin']),
                 model_error=float(config['model_error']),
                 bound_confidence=float(config['bound_confidence']))
