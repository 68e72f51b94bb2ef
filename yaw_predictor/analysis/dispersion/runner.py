# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Running a Job: its chunks in this process or on a Dask cluster, into per-sample columns.

A chunk's results are placed by sample number, so the columns (and the summary) are
the same whatever ran them. run_dispersion is the whole: a Job, its run, its summary.
"""

from dataclasses import dataclass
import time
import uuid

import numpy as np

from yaw_predictor.analysis.dispersion.draws import draws
from yaw_predictor.analysis.dispersion.job import Job, make_job
from yaw_predictor.analysis.dispersion.samples import sample_values
from yaw_predictor.analysis.dispersion.statistics import summarise
from yaw_predictor.errors import InputError
from yaw_predictor.prediction.maps import compiled as C
from yaw_predictor.prediction.maps.coasts import integrate_coasts
from yaw_predictor.theory import kernels as K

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


def run_chunk(job, k):
    """
    Evaluate chunk k of a Job; return {'first', 'count', output columns, 'upper_at'}.

    Also 'seconds': wall seconds of its draws, coasts and grid kernel (benchmarks).
    """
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
    cols['trusted'] = cols['peak_wkb_delta_max'] <= K.TRUST_LIMIT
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
