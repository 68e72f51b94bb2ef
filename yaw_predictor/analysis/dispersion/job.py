# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The Job: everything a chunk of samples needs, as plain data (pickled to Dask workers).

make_job parses the case's section, draws every sample once to check it, and fixes
what all chunks share: the atmosphere's kernel table, and the case's own path where no
dispersed value changes it.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from yaw_predictor.analysis.dispersion.draws import BLOCK, draws
from yaw_predictor.analysis.dispersion.samples import check_values, sample_values
from yaw_predictor.analysis.dispersion.spec import key_error, parse_spec, path_model, Spec
from yaw_predictor.errors import InputError
from yaw_predictor.prediction.maps.coasts import atmosphere_table, spin_model

CHUNK_BLOCKS = 4          # blocks per chunk (one task; ~70 MB of coast nodes)
MAX_SAMPLES = 10**7       # result columns and drawn values ~250 B a sample
# Values that change a ballistic coast's path (the rest only change the yaw along it).
PATH_FIELDS = ('altitude0', 'speed0', 'gamma_deg', 'vehicle.mass', 'vehicle.reference_area',
               'vehicle.aero.CD')


@dataclass
class Job:
    """Everything a chunk needs, as plain data (sent once to every Dask worker)."""

    spec: Spec
    seed: int
    samples: int
    model: str
    vehicle: object
    table: np.ndarray      # the atmosphere's kernel table (coasts.atmosphere_table)
    spin: object           # coasts.SpinModel
    gravity: bool          # gravity's share of the damping (a coast, the model's option)
    forced: bool           # the forced response to the path's curvature (Model.forced)
    physics: dict          # the Model it runs (Model.record)
    until_altitude: float
    points: int
    start: dict            # nominal altitude0, speed0, gamma_deg, roll_rate0
    xi0: complex
    xi_rate0: complex
    coasts: bool           # a coast per sample (else the case's path is shared)
    shared: tuple = None   # (rows h, V, sin gamma, cos gamma, t; step) of the shared path
    workers: int = None    # numba threads per chunk (None: the maps' default)
    chunk: int = field(default=BLOCK * CHUNK_BLOCKS)

    @property
    def chunks(self):
        return -(-self.samples // self.chunk)


def make_job(case, samples, seed, workers=None):
    """Check the case's dispersion and the draws; return the Job and all draws (N, params)."""
    spec = parse_spec(case)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or \
            not 1 <= samples <= MAX_SAMPLES:
        raise InputError(f'--samples: expected 1 to {MAX_SAMPLES}, got {samples!r}')
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f'--seed: expected an integer >= 0, got {seed!r}')
    model = path_model(case)
    p = case.path
    coast = bool(getattr(p, 'has_gravity', False))
    fields = {q.field for q in spec.parameters}
    coasts = model == 'ballistic' and bool(fields & set(PATH_FIELDS))
    job = Job(spec=spec, seed=int(seed), samples=int(samples), model=model,
              vehicle=case.vehicle, table=atmosphere_table(case.atmosphere),
              spin=spin_model(case),
              gravity=case.model.gravity_damping and coast, forced=case.model.forced and coast,
              physics=case.model.record(applies=coast),
              until_altitude=float(case.until_altitude), points=int(case.points),
              start={'altitude0': p.altitude0, 'speed0': p.speed0,
                     'gamma_deg': math.degrees(p.gamma0), 'roll_rate0': p.roll_rate0},
              xi0=complex(case.xi0), xi_rate0=complex(case.xi_rate0), coasts=coasts,
              workers=workers)
    for a in spec.altitudes:
        if not 0 <= a <= case.until_altitude:
            raise key_error('altitudes_m', f'{a:g} m is outside 0 to '
                            f'output.until_altitude ({case.until_altitude:g} m)')
    d = draws(spec, job.seed, 0, job.samples)
    for c0 in range(0, job.samples, job.chunk):
        check_values(job, sample_values(job, d[c0:c0 + job.chunk]), c0)
    if model == 'ballistic' and not coasts:
        s = np.linspace(0.0, p.s_end, case.points)
        st = p.state(s)
        job.shared = (np.ascontiguousarray(np.stack(
            [st.altitude, st.speed, np.sin(st.gamma), np.cos(st.gamma), st.time])),
            float(s[1] - s[0]))
    return job, d
