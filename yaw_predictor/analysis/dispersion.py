# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Dispersion analysis: a Monte Carlo over a case's uncertainties (`yaw-predictor dispersion`).

The case's `dispersion:` section names the case values it perturbs by their dotted
paths (docs/dispersion.md): each entry is `{normal: SIGMA}` about the case's
value (SIGMA in the value's units, or `{rel: R}` of it) or `{uniform: [LOW, HIGH]}`
(or `{uniform: {rel: [LO, HI]}}`, factors of the value). An aero coefficient given as a
Mach table is perturbed as a whole: `{rel: ...}` scales it, an absolute SIGMA shifts
it. Two reserved keys: `altitudes_m` (where the yaw is reported) and `correlations`
(a list of `[KEY, KEY, R]`, a Gaussian copula: every draw is a correlated standard
normal, a uniform one through the normal CDF).

Engine. A dispersion is a set of perturbed cases, so it runs on the stability maps'
compiled engine (prediction/maps/compiled.py, the kernels of theory/kernels.py) with
per-sample values: `GridEvaluator.for_cases` for mass properties, aero scales and
offsets, start states, roll rates and initial yaw, `integrate_coasts(drags=...)` for
per-sample coasts (A / 2m and CD change the path). Coasts are only integrated when a
dispersed value changes the path; otherwise the case's own path is shared.

Chunks and streams. The samples are drawn in fixed blocks of BLOCK samples, block b
from `SeedSequence(seed, spawn_key=(b,))`, so sample i is the same whatever the
chunking, the number of workers or N itself. A chunk (a task) is CHUNK_BLOCKS blocks;
per-sample results are a few floats, so memory stays bounded by a chunk's coasts and
the N-long result columns. Without a scheduler the chunks run in this process; with
`scheduler=ADDRESS` they go to a Dask distributed cluster. The results are placed by
sample number, so the summary is the same either way.
"""

from dataclasses import dataclass, field
import json
import math
import time
import uuid

import numpy as np

from yaw_predictor.errors import InputError
from yaw_predictor.flight.trajectory import BallisticCoast, StraightPath
from yaw_predictor.flight.vehicle import AERO_KEYS, MASS_KEYS
from yaw_predictor.theory import kernels as K

BLOCK = 1024              # samples per random block: the unit of the sample streams
CHUNK_BLOCKS = 4          # blocks per chunk (one task; ~70 MB of coast nodes)
MAX_SAMPLES = 10**7       # result columns and drawn values ~250 B a sample
QUANTILES = (('p01', 0.01), ('p05', 0.05), ('p50', 0.50), ('p95', 0.95), ('p99', 0.99))
CONFIDENCE = 0.95         # of the interval on P(peak > limit)
TRUST_LIMIT = K.TRUST_LIMIT
RESERVED = ('altitudes_m', 'correlations')
YAW_KEYS = ('alpha_deg', 'beta_deg', 'alpha_rate_deg_s', 'beta_rate_deg_s')
# trajectory key -> the start-state field it sets, per path model.
TRAJECTORY_KEYS = {
    'straight': {'altitude0': 'altitude0', 'speed': 'speed0', 'gamma_deg': 'gamma_deg',
                 'roll_rate': 'roll_rate0'},
    'ballistic': {'altitude0': 'altitude0', 'speed0': 'speed0', 'gamma0_deg': 'gamma_deg',
                  'roll_rate0': 'roll_rate0'},
}
# Values that change a ballistic coast's path (the rest only change the yaw along it).
PATH_FIELDS = ('altitude0', 'speed0', 'gamma_deg', 'vehicle.mass', 'vehicle.reference_area',
               'vehicle.aero.CD')
# Per-sample outputs (the table's columns after the drawn values, in this order;
# docs/dispersion.md), each the map engine's output it is (compiled.FLOAT_KEYS,
# EXTRA_KEYS, INT_KEYS), or None where `_collect` derives it. peak_yaw_rad: the full
# motion's peak bound where the linear theory holds; peak_yaw_all_rad: over the whole
# coast, beyond the theory included; peak_beyond_theory: the latter lies beyond it.
OUTPUTS = {'peak_yaw_rad': 'peak_upper_trusted_rad', 'peak_yaw_all_rad': 'peak_upper_rad',
           'peak_free_rad': 'peak_upper_free_rad', 'peak_forced_rad': 'peak_forced_rad',
           'peak_altitude_m': 'peak_altitude_m', 'final_yaw_rad': 'final_upper_rad',
           'critical_altitude_m': 'critical_altitude_m', 'critical_time_s': 'critical_time_s',
           'wkb_delta_max': 'wkb_delta_max', 'peak_wkb_delta_max': 'peak_wkb_delta_max',
           'trusted': None, 'peak_beyond_theory': None,
           'beyond_theory_altitude_m': 'beyond_theory_altitude_m',
           'beyond_theory_time_s': 'beyond_theory_time_s', 'regime_end': 'regime_end',
           'non_oscillatory_fraction': 'non_oscillatory_fraction',
           'end_altitude_m': 'end_altitude_m'}
OUTPUT_COLUMNS = tuple(OUTPUTS)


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


def _err(key, text):
    return InputError(f'dispersion.{key}: {text}' if key else f'dispersion: {text}')


def _number(key, v, what='a number'):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(key, f'expected {what}, got {v!r}')
    return float(v)


def _model(case):
    if isinstance(case.path, StraightPath):
        return 'straight'
    if isinstance(case.path, BallisticCoast):
        return 'ballistic'
    raise InputError(f'dispersion: unsupported path {type(case.path).__name__}')


def nominal_values(case):
    """Return {dotted key: (field, nominal value or None for a Mach table)} of a case."""
    model = _model(case)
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
        raise _err(key, f'expected {{normal: SIGMA}} or {{uniform: [LOW, HIGH]}}, got '
                        f'{entry!r}')
    (kind, arg), = entry.items()
    if kind not in ('normal', 'uniform'):
        raise _err(key, f'unknown distribution {kind!r} (expected normal or uniform)')
    rel = isinstance(arg, dict)
    if rel:
        if set(arg) != {'rel'}:
            raise _err(key, f'{kind}: expected a number or {{rel: ...}}, got {arg!r}')
        arg = arg['rel']
        if nominal is not None and nominal == 0.0:
            raise _err(key, f'{kind}: {{rel: ...}} of a zero value (give SIGMA in the '
                            'units of the value)')
    if kind == 'normal':
        sigma = _number(key, arg, 'a sigma (a number)')
        if not sigma > 0:
            raise _err(key, f'normal: sigma must be positive, got {sigma:g}')
        return 'normal', sigma, 0.0, rel
    if not isinstance(arg, (list, tuple)) or len(arg) != 2:
        raise _err(key, f'uniform: expected [LOW, HIGH], got {arg!r}')
    lo, hi = (_number(key, x, 'LOW and HIGH numbers') for x in arg)
    if not hi > lo:
        raise _err(key, f'uniform: expected LOW < HIGH, got [{lo:g}, {hi:g}]')
    if nominal is None and not rel:
        raise _err(key, 'uniform [LOW, HIGH] of a Mach table: give {rel: [LO, HI]} '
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
            raise _err(key, f'not a dispersible value of this case ({hint})')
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
        raise _err('altitudes_m', f'expected a list of altitudes in m, got {alts!r}')
    alts = np.array(sorted(_number('altitudes_m', h, 'altitudes in m') for h in alts))
    if len(alts) != len(set(alts.tolist())):
        raise _err('altitudes_m', 'an altitude is given twice')
    return Spec(parameters=tuple(params), altitudes=alts,
                chol=_correlations(section.get('correlations'), [p.key for p in params]))


def _correlations(entries, keys):
    if entries is None:
        return None
    if not isinstance(entries, list):
        raise _err('correlations', 'expected a list of [KEY, KEY, R]')
    c = np.eye(len(keys))
    for e in entries:
        if not (isinstance(e, (list, tuple)) and len(e) == 3):
            raise _err('correlations', f'expected [KEY, KEY, R], got {e!r}')
        a, b, r = e
        for k in (a, b):
            if k not in keys:
                raise _err('correlations', f'{k!r} is not a dispersed key')
        r = _number('correlations', r, 'a correlation R')
        if a == b or not -1 < r < 1:
            raise _err('correlations', f'[{a}, {b}, {r:g}]: need two keys and -1 < R < 1')
        i, j = keys.index(a), keys.index(b)
        c[i, j] = c[j, i] = r
    try:
        return np.linalg.cholesky(c)
    except np.linalg.LinAlgError:
        raise _err('correlations', 'the correlation matrix is not positive definite') from None


def draw_block(spec, seed, block):
    """Return the draws (BLOCK, parameters) of sample block `block` (in key order)."""
    from scipy.special import ndtr
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(block,))))
    z = rng.standard_normal((BLOCK, len(spec.parameters)))
    if spec.chol is not None:
        z = z @ spec.chol.T
    u = ndtr(z)
    return np.stack([p.values(z[:, j], u[:, j]) for j, p in enumerate(spec.parameters)],
                    axis=1)


def draws(spec, seed, start, stop):
    """Return the draws of samples start..stop-1 (rows), block by block."""
    out = np.empty((stop - start, len(spec.parameters)))
    for b in range(start // BLOCK, (stop - 1) // BLOCK + 1):
        lo, hi = max(start, b * BLOCK), min(stop, (b + 1) * BLOCK)
        out[lo - start:hi - start] = draw_block(spec, seed, b)[lo - b * BLOCK:hi - b * BLOCK]
    return out


# --- per-sample case values ----------------------------------------------------------

@dataclass
class Job:
    """Everything a chunk needs, as plain data (sent once to every Dask worker)."""

    spec: Spec
    seed: int
    samples: int
    model: str
    vehicle: object
    table: object          # coasts.AtmosphereTable, fixed for the run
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


def sample_values(job, d):
    """
    Turn draws d (m, parameters) into the engine's per-sample arrays (a dict).

    Keys: altitude0, speed0, gamma0 (rad), roll_rate0, xi0, xi_rate0 (rad, rad/s), props
    (m, 5) or (1, 5), aero_scale, aero_offset (5, m) or (5, 1), drags (3, m) or None.
    """
    m = len(d)
    col = {p.field: d[:, j] for j, p in enumerate(job.spec.parameters)}
    pars = {p.field: p for p in job.spec.parameters}

    def start(name):
        return col.get(name, np.full(m, float(job.start[name])))
    out = {'altitude0': start('altitude0'), 'speed0': start('speed0'),
           'gamma0': np.radians(start('gamma_deg')), 'roll_rate0': start('roll_rate0')}
    yaw = {k: col.get(f'initial_yaw.{k}') for k in YAW_KEYS}
    beta = np.radians(yaw['beta_deg']) if yaw['beta_deg'] is not None else job.xi0.real
    alpha = np.radians(yaw['alpha_deg']) if yaw['alpha_deg'] is not None else job.xi0.imag
    out['xi0'] = beta + 1j * alpha
    rb, ra = yaw['beta_rate_deg_s'], yaw['alpha_rate_deg_s']
    out['xi_rate0'] = ((np.radians(rb) if rb is not None else job.xi_rate0.real)
                       + 1j * (np.radians(ra) if ra is not None else job.xi_rate0.imag))
    props = job.vehicle.mass_props[None]
    if any(f'vehicle.{k}' in col for k in MASS_KEYS):
        props = np.repeat(props, m, axis=0)
        for i, k in enumerate(MASS_KEYS):
            if f'vehicle.{k}' in col:
                props[:, i] = col[f'vehicle.{k}']
    out['props'] = props
    scale, offset = np.ones((len(AERO_KEYS), 1)), np.zeros((len(AERO_KEYS), 1))
    if any(f'vehicle.aero.{k}' in col for k in AERO_KEYS):
        scale, offset = np.repeat(scale, m, axis=1), np.repeat(offset, m, axis=1)
        for i, k in enumerate(AERO_KEYS):
            p = pars.get(f'vehicle.aero.{k}')
            if p is None:
                continue
            x = col[p.field]
            if not p.table:
                scale[i], offset[i] = 0.0, x      # a constant: the drawn value itself
            elif p.rel:
                scale[i] = x
            else:
                offset[i] = x
    out['aero_scale'], out['aero_offset'] = scale, offset
    out['drags'] = None
    if job.coasts:
        j = AERO_KEYS.index('CD')
        out['drags'] = np.stack([np.broadcast_to(props[:, 0] / (2.0 * props[:, 2]), (m,)),
                                 np.broadcast_to(scale[j], (m,)),
                                 np.broadcast_to(offset[j], (m,))])
    return out


def check_values(job, v, first):
    """Refuse draws the theory or the vehicle file would refuse; InputError naming the key."""
    from yaw_predictor.flight.case import check_start_state
    keys = {f: f'trajectory.{k}' for k, f in TRAJECTORY_KEYS[job.model].items()}
    check_start_state(job.model, job.until_altitude,
                      {f: f'dispersion.{keys[f]}: a sample' for f in
                       ('altitude0', 'speed0', 'gamma_deg')},
                      v['altitude0'], v['speed0'], np.degrees(v['gamma0']))
    for i, k in enumerate(MASS_KEYS):
        bad = np.nonzero(~(v['props'][:, i] > 0))[0]
        if len(bad):
            raise InputError(f'dispersion.vehicle.{k}: sample {first + bad[0]} drew '
                             f'{v["props"][bad[0], i]:g}, must be positive (narrow the '
                             'distribution)')
    j = AERO_KEYS.index('CD')
    cd = job.vehicle.aero['CD'].value
    low = (v['aero_scale'][j][:, None] * cd[None, :] + v['aero_offset'][j][:, None]).min(axis=1)
    bad = np.nonzero(~(low >= 0))[0]
    if len(bad):
        raise InputError(f'dispersion.vehicle.aero.CD: sample {first + bad[0]} drew a '
                         f'negative drag coefficient ({low[bad[0]]:g}); narrow the '
                         'distribution')


def run_chunk(job, k):
    """
    Evaluate chunk k of a Job; return {'first', 'count', output columns, 'upper_at'}.

    Also 'seconds': wall seconds of its draws, coasts and grid kernel (benchmarks).
    """
    from yaw_predictor.prediction.maps import compiled as C
    from yaw_predictor.prediction.maps.coasts import integrate_coasts
    first = k * job.chunk
    m = min(job.samples, first + job.chunk) - first
    t0 = time.perf_counter()
    v = sample_values(job, draws(job.spec, job.seed, first, first + m))
    workers = C.default_workers(job.workers)
    ev = C.GridEvaluator.for_cases(
        job.vehicle, job.gravity, job.forced, job.until_altitude, job.table, job.spin,
        job.points, workers, v['props'], v['aero_scale'], v['aero_offset'],
        v['xi0'], v['xi_rate0'] / v['speed0'], v['altitude0'], v['speed0'], v['gamma0'],
        v['roll_rate0'], job.spec.altitudes)
    cases = np.arange(m)
    t1 = t2 = time.perf_counter()
    if job.model == 'straight':
        ev.run(C.MODE_STRAIGHT, cases)
    elif job.coasts:
        nodes = integrate_coasts(job.vehicle, job.table, v['altitude0'], v['speed0'],
                                 v['gamma0'], job.until_altitude, workers=workers,
                                 drags=v['drags'])
        t2 = time.perf_counter()
        ev.run(C.MODE_COAST, cases, cases, nodes=nodes)
    else:
        ev.run(C.MODE_SHARED, cases, shared=job.shared)
    r = ev.outputs()
    t3 = time.perf_counter()
    out = {'first': first, 'count': m,
           'seconds': {'draws': t1 - t0, 'coasts': t2 - t1, 'grid': t3 - t2},
           'upper_at': np.ascontiguousarray(r['upper_at_altitude_rad'])}
    out.update((k, r[key]) for k, key in OUTPUTS.items() if key)
    out['regime_end'] = out['regime_end'].astype(np.int8)
    return {k2: (np.array(x) if isinstance(x, np.ndarray) else x) for k2, x in out.items()}


def make_job(case, samples, seed, workers=None):
    """Check the case's dispersion and the draws; return the Job and all draws (N, params)."""
    from yaw_predictor.prediction.maps.coasts import AtmosphereTable, spin_model
    spec = parse_spec(case)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or \
            not 1 <= samples <= MAX_SAMPLES:
        raise InputError(f'--samples: expected 1 to {MAX_SAMPLES}, got {samples!r}')
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f'--seed: expected an integer >= 0, got {seed!r}')
    model = _model(case)
    p = case.path
    coast = bool(getattr(p, 'has_gravity', False))
    fields = {q.field for q in spec.parameters}
    coasts = model == 'ballistic' and bool(fields & set(PATH_FIELDS))
    job = Job(spec=spec, seed=int(seed), samples=int(samples), model=model,
              vehicle=case.vehicle, table=None, spin=spin_model(case),
              gravity=case.model.gravity_damping and coast, forced=case.model.forced and coast,
              physics=case.model.record(applies=coast),
              until_altitude=float(case.until_altitude), points=int(case.points),
              start={'altitude0': p.altitude0, 'speed0': p.speed0,
                     'gamma_deg': math.degrees(p.gamma0), 'roll_rate0': p.roll_rate0},
              xi0=complex(case.xi0), xi_rate0=complex(case.xi_rate0), coasts=coasts,
              workers=workers)
    for a in spec.altitudes:
        if not 0 <= a <= case.until_altitude:
            raise _err('altitudes_m', f'{a:g} m is outside 0 to output.until_altitude '
                                      f'({case.until_altitude:g} m)')
    d = draws(spec, job.seed, 0, job.samples)
    h_min = 0.0
    for c0 in range(0, job.samples, job.chunk):
        v = sample_values(job, d[c0:c0 + job.chunk])
        check_values(job, v, c0)
        h_min = min(h_min, float(v['altitude0'].min()))
    # One atmosphere table for the run: its nodes (and so every lookup) must not depend
    # on a chunk's own altitude range.
    job.table = AtmosphereTable(case.atmosphere, h_min, case.until_altitude)
    if model == 'ballistic' and not coasts:
        s = np.linspace(0.0, p.s_end, case.points)
        st = p.state(s)
        job.shared = (np.ascontiguousarray(np.stack(
            [st.altitude, st.speed, np.sin(st.gamma), np.cos(st.gamma), st.time])),
            float(s[1] - s[0]))
    return job, d


# --- running: in this process or on a Dask cluster -------------------------------------

def _collect(job, results_iter, progress, timing=None):
    n = job.samples
    cols = {k: np.empty(n, dtype=np.int8 if k == 'regime_end' else float)
            for k, key in OUTPUTS.items() if key}
    cols['upper_at'] = np.empty((n, len(job.spec.altitudes)))
    done = 0
    for r in results_iter:
        sl = slice(r['first'], r['first'] + r['count'])
        for k in cols:
            cols[k][sl] = r[k]
        done += r['count']
        if timing is not None:
            for k, t in r['seconds'].items():
                timing[k] = timing.get(k, 0.0) + t
        if progress:
            progress(done, n)
    # Trusted: the peak itself lies where the approximation holds (a coast to apogee
    # always ends untrusted; what the peak quantiles need is the peak's own error).
    cols['trusted'] = cols['peak_wkb_delta_max'] <= TRUST_LIMIT
    # Equal floats where the whole coast's peak is one of the trusted samples.
    cols['peak_beyond_theory'] = ~(cols['peak_yaw_all_rad'] <= cols['peak_yaw_rad'])
    return cols


def run_local(job, progress=None, timing=None):
    """
    Run every chunk in this process (numba threads); return the result columns.

    timing: a dict to add each stage's seconds to (draws, coasts, grid), summed over chunks.
    """
    return _collect(job, (run_chunk(job, k) for k in range(job.chunks)), progress, timing)


def connect(address, timeout=10.0):
    """Return a distributed.Client of the scheduler at `address`; InputError if none."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError('--scheduler: needs the distributed package (requirements.txt)') \
            from None
    try:
        return Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise InputError(f'--scheduler {address}: cannot connect ({e})') from None


def run_dask(job, client, progress=None, timing=None):
    """Send the chunks to a Dask cluster (client: a distributed.Client); return columns."""
    from distributed import as_completed
    # The job once per worker; numba threads: one per worker thread is the cluster's.
    fjob = client.scatter(job, broadcast=True, hash=False)
    # Keys unique to this run: several runs may share one cluster.
    token = uuid.uuid4().hex
    futures = [client.submit(run_chunk, fjob, k, pure=False, key=f'dispersion-{token}-{k}')
               for k in range(job.chunks)]

    def results():
        for fut in as_completed(futures):
            yield fut.result()
            fut.release()
    try:
        # as_completed and release look the client up as the current one.
        with client.as_current():
            return _collect(job, results(), progress, timing)
    finally:
        client.cancel(futures)


def run(job, scheduler=None, progress=None, timing=None):
    """Run a Job locally or on the cluster at `scheduler`; return the result columns."""
    if scheduler is None:
        return run_local(job, progress, timing)
    client = connect(scheduler)
    try:
        return run_dask(job, client, progress, timing)
    finally:
        client.close()


# --- statistics ------------------------------------------------------------------------

def quantiles(x):
    """Return {'p01': ..., 'p99': ...} of the finite values of x (None if there are none)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not len(x):
        return {k: None for k, _ in QUANTILES}
    q = np.quantile(x, [f for _, f in QUANTILES])
    return {k: float(v) for (k, _), v in zip(QUANTILES, q)}


def wilson_interval(k, n, confidence=CONFIDENCE):
    """Return the Wilson score interval (low, high) of a binomial proportion k / n."""
    from scipy.special import ndtri
    z = float(ndtri(0.5 + 0.5 * confidence))
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # At k = 0 (k = n) the bound is 0 (1) exactly; rounding would leave ~1e-18.
    return (0.0 if k == 0 else max(0.0, mid - half)), (1.0 if k == n else min(1.0, mid + half))


def _ranks(x):
    from scipy.stats import rankdata
    return rankdata(x)


SENSITIVITY_BINS = 10      # equal-count bins of a parameter for its variance share


def sensitivity(spec, d, peak):
    """
    Rank the parameters by what drives the peak: variance shares and rank correlations.

    Returns (shares, fractions, correlations, swings), largest share first. fraction: the
    first-order variance share of the peak (the correlation ratio eta^2: the variance of
    the peak's mean over SENSITIVITY_BINS equal-count bins of the parameter, over the
    peak's variance; it sees effects that are not monotonic, e.g. of |beta|); share:
    the fractions normalised to sum 1. correlation: Spearman's rho (signed). swing: the
    median peak of the samples in a parameter's lowest and highest decile (rad), for the
    tornado chart.
    """
    ok = np.isfinite(peak)
    y = peak[ok]
    rp = _ranks(y)
    var = float(np.var(y)) if len(y) else 0.0
    rho, swing, frac = {}, {}, {}
    for j, p in enumerate(spec.parameters):
        x = d[ok, j]
        rx = _ranks(x)
        c = np.corrcoef(rx, rp)[0, 1] if len(rp) > 2 and np.ptp(rp) > 0 else 0.0
        rho[p.key] = float(c) if np.isfinite(c) else 0.0
        # Equal-count bins by rank (ties share a bin), the conditional means' variance.
        b = np.minimum((rx - 1) * SENSITIVITY_BINS // max(len(x), 1),
                       SENSITIVITY_BINS - 1).astype(np.intp)
        counts = np.bincount(b, minlength=SENSITIVITY_BINS)
        sums = np.bincount(b, weights=y, minlength=SENSITIVITY_BINS)
        used = counts > 0
        means = sums[used] / counts[used]
        between = float(np.sum(counts[used] * (means - y.mean()) ** 2) / len(y)) if len(y) \
            else 0.0
        frac[p.key] = between / var if var > 0 else 0.0
        lo, hi = np.quantile(x, [0.1, 0.9]) if len(x) else (np.nan, np.nan)
        sel_lo, sel_hi = x <= lo, x >= hi
        swing[p.key] = (float(np.median(y[sel_lo])) if sel_lo.any() else None,
                        float(np.median(y[sel_hi])) if sel_hi.any() else None)
    total = sum(frac.values())
    shares = {k: (f / total if total > 0 else 0.0) for k, f in frac.items()}
    order = sorted(shares, key=lambda k: (-shares[k], k))
    return ({k: shares[k] for k in order}, {k: frac[k] for k in order},
            {k: rho[k] for k in order}, {k: swing[k] for k in order})


def summarise(job, d, cols, limit_deg=None):
    """Return the summary.json mapping (the documented keys first; no timings: reproducible)."""
    peak = cols['peak_yaw_rad']
    n = job.samples
    has_crit = np.isfinite(cols['critical_altitude_m'])
    shares, frac, rho, swing = sensitivity(job.spec, d, peak)
    s = {
        'samples': n,
        'seed': job.seed,
        'peak_yaw_rad': quantiles(peak),
        'peak_yaw_all_rad': quantiles(cols['peak_yaw_all_rad']),
        'beyond_theory_fraction': float(np.mean(cols['peak_beyond_theory'])),
        'critical_altitude_m': quantiles(cols['critical_altitude_m']),
        'untrusted_fraction': float(np.mean(~cols['trusted'])),
        'no_trusted_fraction': float(np.mean(~np.isfinite(peak))),
        'untrusted_anywhere_fraction': float(np.mean(~(cols['wkb_delta_max'] <= TRUST_LIMIT))),
        'sensitivity': shares,
    }
    if limit_deg is not None:
        limit = math.radians(limit_deg)
        # A sample with no trusted part (flagged from burnout: e.g. not oscillatory there)
        # counts as exceeding: its motion is not bounded by the theory anywhere.
        k = int(np.count_nonzero(~(peak <= limit)))
        s['limit_deg'] = float(limit_deg)
        s['p_exceed'] = k / n
        s['p_exceed_ci'] = list(wilson_interval(k, n))
        s['p_exceed_ci_method'] = f'Wilson score, {100 * CONFIDENCE:g} %'
        # The whole coast's peak, beyond the theory included: the conservative figure.
        k_all = int(np.count_nonzero(cols['peak_yaw_all_rad'] > limit))
        s['p_exceed_all'] = k_all / n
        s['p_exceed_all_ci'] = list(wilson_interval(k_all, n))
    s.update({
        'peak_yaw_deg': {q: (None if v is None else math.degrees(v))
                         for q, v in s['peak_yaw_rad'].items()},
        'peak_altitude_m': quantiles(cols['peak_altitude_m']),
        'critical_fraction': float(np.mean(has_crit)),
        'critical_time_s': quantiles(cols['critical_time_s']),
        'yaw_at_altitude_rad': {f'{a:g}': quantiles(cols['upper_at'][:, i])
                                for i, a in enumerate(job.spec.altitudes)},
        'trust_limit': TRUST_LIMIT,
        'regime_end': {name: int(np.count_nonzero(cols['regime_end'] == i))
                       for i, name in enumerate(K.REGIME_NAMES)},
        'sensitivity_variance_fraction': frac,
        'sensitivity_rank_correlation': rho,
        'sensitivity_peak_deciles_rad': {k: list(v) for k, v in swing.items()},
        'parameters': {p.key: _describe(p) for p in job.spec.parameters},
        'points': job.points,
        'path': 'coast per sample' if job.coasts else (
            'straight per sample' if job.model == 'straight' else 'shared coast'),
        'gravity_damping': job.gravity,
        # The bounds are the full motion's: the forced response to the path's curvature
        # is in them where the model carries it (on a coast), as in predict().
        'path_curvature_forcing': job.forced,
        'path_curvature': job.forced,
        'model': job.physics,
        'peak_yaw_free_rad': quantiles(cols['peak_free_rad']),
        'peak_forced_rad': quantiles(cols['peak_forced_rad']),
        'beyond_theory_altitude_m': quantiles(cols['beyond_theory_altitude_m']),
        'block': BLOCK,
    })
    return s


def _describe(p):
    if p.kind == 'normal':
        d = {'normal': {'rel': p.a} if p.rel else p.a}
    else:
        d = {'uniform': {'rel': [p.a, p.b]} if p.rel else [p.a, p.b]}
    d['nominal'] = None if p.table else p.nominal
    d['column'] = p.column
    return d


def write_summary(path, summary):
    """Write summary.json (sorted as built, floats as repr: byte-identical for one seed)."""
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=2, allow_nan=False)
        f.write('\n')


def sample_columns(job, d, cols):
    """Return (header, columns) of samples.csv: sample, draws, outputs, yaw at altitudes."""
    header = ['sample'] + [p.column for p in job.spec.parameters] + list(OUTPUT_COLUMNS)
    data = [np.arange(job.samples)] + [d[:, j] for j in range(d.shape[1])]
    names = np.asarray(K.REGIME_NAMES)
    data += [names[cols[k]] if k == 'regime_end' else cols[k] for k in OUTPUT_COLUMNS]
    for i, a in enumerate(job.spec.altitudes):
        header.append(f'yaw_at_{a:g}_m_rad')
        data.append(cols['upper_at'][:, i])
    return header, data


def _text(col):
    """Return a column as CSV cells: floats with 10 significant digits, '' if not finite."""
    col = np.asarray(col)
    if col.dtype == bool:
        return np.where(col, '1', '0').tolist()
    if col.dtype.kind in 'iuUS':
        return col.astype(str).tolist()
    # Python's % on a list, faster than np.char.mod (RESULTS.md); v - v is 0 only if v
    # is finite.
    return ['%.10g' % v if v - v == 0 else '' for v in col.astype(float).tolist()]


def write_samples_csv(path, job, d, cols, rows=65536):
    """Write samples.csv (docs/dispersion.md), `rows` at a time."""
    header, data = sample_columns(job, d, cols)
    with open(path, 'w', encoding='utf-8', newline='') as f:
        f.write(','.join(header) + '\n')
        for r0 in range(0, job.samples, rows):
            parts = [_text(c[r0:r0 + rows]) for c in data]
            f.write('\n'.join(','.join(row) for row in zip(*parts)) + '\n')


def sample_case(case, job, d, i):
    """Return the scalar Case of sample i (draws d[i]) for predict() (brute-force checks)."""
    from dataclasses import replace

    from yaw_predictor.flight.vehicle import Coefficient, Vehicle
    v = sample_values(job, d[i:i + 1])
    veh = case.vehicle
    aero = dict(veh.aero)
    for j, k in enumerate(AERO_KEYS):
        sc, off = float(v['aero_scale'][j, 0]), float(v['aero_offset'][j, 0])
        if (sc, off) != (1.0, 0.0):
            c = aero[k]
            aero[k] = Coefficient(value=sc * c.value + off, mach=c.mach)
    props = v['props'][0]
    veh = Vehicle(veh.name, *(float(x) for x in props), aero)
    h0, v0 = float(v['altitude0'][0]), float(v['speed0'][0])
    g0, p0 = float(v['gamma0'][0]), float(v['roll_rate0'][0])
    if job.model == 'straight':
        path = StraightPath(h0, v0, g0, p0, case.until_altitude)
    else:
        path = BallisticCoast(veh, case.atmosphere, h0, v0, g0, p0, spin=case.path.spin,
                              until_altitude=case.until_altitude,
                              roll_decay_time=case.path.roll_decay_time)
    return replace(case, name=f'{case.name} [sample {i}]', vehicle=veh, path=path,
                   xi0=complex(np.ravel(v['xi0'])[0]),
                   xi_rate0=complex(np.ravel(v['xi_rate0'])[0]))


@dataclass
class Result:
    """A finished dispersion: the Job, its draws, the per-sample columns, the summary."""

    job: Job
    draws: np.ndarray
    columns: dict
    summary: dict
    seconds: float
    timing: dict = None    # seconds per stage, summed over chunks (run_local's)


def run_job(job, draws_, scheduler=None, limit_deg=None, progress=None):
    """Run a checked Job (make_job) locally or on `scheduler`; return a Result."""
    t0 = time.perf_counter()
    note = getattr(progress, 'note', None)
    if note and scheduler is None:
        from yaw_predictor.prediction.maps import compiled as C
        if C.needs_compile(('grid', 'coast') if job.coasts else ('grid',)):
            note('compiling the map kernels (first run only)...')
    timing = {}
    cols = run(job, scheduler=scheduler, progress=progress, timing=timing)
    return Result(job=job, draws=draws_, columns=cols,
                  summary=summarise(job, draws_, cols, limit_deg),
                  seconds=time.perf_counter() - t0, timing=timing)


def run_dispersion(case, samples, seed=0, scheduler=None, limit_deg=None, progress=None,
                   workers=None):
    """Run the dispersion of `case` (its dispersion: section); return a Result."""
    job, d = make_job(case, samples, seed, workers=workers)
    return run_job(job, d, scheduler=scheduler, limit_deg=limit_deg, progress=progress)


def write_outputs(res, out_dir, plots=True):
    """Write summary.json, samples.csv and (plots) peak_yaw.png, tornado.png; their paths."""
    from pathlib import Path
    out = Path(out_dir)
    written = [out / 'summary.json', out / 'samples.csv']
    write_summary(written[0], res.summary)
    write_samples_csv(written[1], res.job, res.draws, res.columns)
    if plots:
        from yaw_predictor.plotting.dispersion import plot_peak_distribution, plot_tornado
        s = res.summary
        n = res.job.samples
        written.append(plot_peak_distribution(
            res.columns['peak_yaw_rad'], out / 'peak_yaw.png', s.get('limit_deg'),
            title=f'Peak yaw over {n} dispersed coasts (seed {res.job.seed})'))
        written.append(plot_tornado(
            s['sensitivity_peak_deciles_rad'], s['peak_yaw_rad']['p50'] or 0.0,
            out / 'tornado.png', s['sensitivity_rank_correlation'], s['sensitivity']))
    return written


def report_lines(res):
    """Return a few lines for people: the peak quantiles, P(exceed), trust, what drives it."""
    s = res.summary
    n = res.job.samples
    pts = n * res.job.points
    q = s['peak_yaw_deg']
    lines = [f'yaw-predictor dispersion: {n} samples x {res.job.points} points '
             f'({s["path"]}) in {res.seconds:.2f} s ({1e9 * res.seconds / pts:.0f} ns a '
             'point)',
             'peak yaw upper bound where the theory holds, deg: ' + ', '.join(
                 f'{k} {v:.4g}' for k, v in q.items() if v is not None)]
    c = s['critical_altitude_m']
    if c['p50'] is not None:
        lines.append(f'critical altitude at {100 * s["critical_fraction"]:.1f} % of the '
                     f'samples, km: p05 {c["p05"] / 1e3:.2f}, p50 {c["p50"] / 1e3:.2f}, '
                     f'p95 {c["p95"] / 1e3:.2f}')
    if 'p_exceed' in s:
        lo, hi = s['p_exceed_ci']
        lines.append(f'P(peak > {s["limit_deg"]:g} deg) = {s["p_exceed"]:.4g} '
                     f'(95 % interval {lo:.4g} to {hi:.4g}); over the whole coast, beyond '
                     f'the theory included: {s["p_exceed_all"]:.4g}')
    b = s['beyond_theory_altitude_m']
    lines.append(f'the peak lies beyond the linear theory in '
                 f'{100 * s["beyond_theory_fraction"]:.1f} % of the samples'
                 + (f'; the theory stops from {b["p50"] / 1e3:.1f} km (median)'
                    if b['p50'] is not None else ''))
    lines.append(f'approximation not trusted (wkb_delta_max > {TRUST_LIMIT:g}) at the peak '
                 f'in {100 * s["untrusted_fraction"]:.1f} % of the samples (somewhere on the '
                 f'path in {100 * s["untrusted_anywhere_fraction"]:.1f} %)')
    top = list(s['sensitivity'].items())[:3]
    lines.append('the peak is driven by: ' + ', '.join(f'{k} ({100 * v:.1f} %)'
                                                       for k, v in top))
    return lines
