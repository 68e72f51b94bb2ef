# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Stability maps: one or two case parameters swept, the theory over the whole grid.

The paper's point is that a closed form makes parameter studies cheap; a map
evaluates a grid of cases (sweep.py) along their paths (coasts.py) by the compiled
engine (compiled.py), with no Python loop per case (only a loop over chunks of cases,
for the progress line).

Physics. Every formula of the theory comes from yaw_predictor/theory/kernels.py and
theory/curvature.py: the atmosphere lookup, Mach tables, Eq. 4, the spin models,
gravity's share of the damping, the coast's right-hand side, the normal form, the
modal root, the mode fit, Eq. 28, the growth rate, the regime rule (G = 0 and M >= 0:
non-oscillatory), the critical density and, on a coast, the forced response to the
path's curvature (on by default: the case's theory.path_curvature). Every model a case
file allows (both paths, every spin model, gravity damping, the forcing, Mach tables,
both atmospheres) is supported; anything else is an InputError naming it.

Evaluation. A map only needs reductions of the envelope (no phases but the forced
response's), reduced on the uniform S grid of each case: test/integration/test_maps.py
asserts that they are predict()'s bounds, delta and regimes, case by case. The
atmosphere is looked up in its own kernel table (`coasts.atmosphere_table`), the one
predict() and the forecast read.
"""

from dataclasses import dataclass
import time

import numpy as np

from yaw_predictor.prediction.maps import compiled as C
from yaw_predictor.prediction.maps.coasts import (atmosphere_table, COAST_BLOCK,
                                                  integrate_coasts, spin_model)
from yaw_predictor.prediction.maps.sweep import (build_grid, case_arrays, case_at,
                                                 path_model, PATH_PARAMETERS)
from yaw_predictor.theory import kernels as K

TRUST_LIMIT = K.TRUST_LIMIT   # wkb_delta_max above this: "approximation not trusted here"
CHUNK_POINTS = 1000000    # points per kernel launch: progress steps, not memory
REGIMES = K.REGIME_NAMES


@dataclass
class MapResult:
    """Columns over the flat grid (see io/map_files.RESULT_COLUMNS) and the grid itself."""

    grid: object           # sweep.Grid
    columns: dict
    case_name: str
    seconds: float
    model: dict            # the Model it used (Model.record)


def regime_overall(start, end, changes):
    """One word per case: the regime, 'A->B' after one change, or 'mixed'."""
    names = np.asarray(REGIMES, dtype=object)
    out = np.where(changes == 0, names[start], names[start] + '->' + names[end])
    return np.where(changes > 1, 'mixed', out).astype(str)


def evaluate_grid(case, sweeps, progress=None, chunk_points=None, workers=None):
    """
    Evaluate the theory over the grid of `sweeps` (Sweep objects) for `case`.

    The case's Model (theory: gravity_damping, path_curvature) decides the physics.
    progress(done, total) is called after each chunk (and progress.note(text), if it
    has one, before a first-run compile); chunk_points: points per chunk (default
    CHUNK_POINTS); workers: threads (default min(2, CPUs)). Returns a MapResult.
    """
    workers = C.default_workers(workers)
    t_start = time.perf_counter()
    grid = build_grid(case, sweeps)
    arr = case_arrays(case, grid)
    model = path_model(case)
    n = case.points
    total = grid.size
    spin = spin_model(case)
    coasts = model == 'ballistic' and any(name in grid.values for name in PATH_PARAMETERS)
    table = atmosphere_table(case.atmosphere)
    chunk = max(1, (chunk_points or CHUNK_POINTS) // n)
    done = 0

    def report(count):
        nonlocal done
        done += count
        if progress:
            progress(done, total)

    note = getattr(progress, 'note', None)
    if note and C.needs_compile(('grid', 'coast') if coasts else ('grid',)):
        note('compiling map kernels (first run only)...')
    ev = C.GridEvaluator(case, arr, table, spin, n, case.xi_rate0 / arr.speed0, total, workers)
    if coasts:
        _coasts(case, arr, table, ev, chunk, workers, report)
    else:
        mode, path = C.MODE_STRAIGHT, None
        if model == 'ballistic':
            # Aero coefficients other than CD do not change a point-mass coast, and the
            # roll rate only scales G: the case's own path is sampled once and shared.
            s = np.linspace(0.0, case.path.s_end, n)
            st = case.path.state(s)
            path = (np.ascontiguousarray(np.stack([st.altitude, st.speed, np.sin(st.gamma),
                                                   np.cos(st.gamma), st.time])),
                    float(s[1] - s[0]))
            mode = C.MODE_SHARED
        for c0 in range(0, total, chunk):
            idx = np.arange(c0, min(total, c0 + chunk))
            ev.run(mode, idx, shared=path)
            report(len(idx))
    cols = ev.columns()
    # Relative to |xi0|; for a pure rate disturbance (xi0 = 0), to the bound at S = 0.
    xi0 = case.xi0
    ref = abs(xi0) if xi0 != 0 else cols['start_upper_rad']
    cols['peak_amplification'] = cols['peak_upper_rad'] / ref
    cols['final_amplification'] = cols['final_upper_rad'] / ref
    cols['regime_overall'] = regime_overall(cols['regime_start'], cols['regime_end'],
                                            cols['regime_changes'])
    cols['trusted'] = cols['wkb_delta_max'] <= TRUST_LIMIT
    # The full motion's peaks (forced response included where the model carries it):
    # where the linear theory holds, and over the whole path.
    cols['peak_yaw_rad'] = cols['peak_upper_trusted_rad']
    cols['peak_yaw_all_rad'] = cols['peak_upper_rad']
    cols['beyond_theory'] = np.isfinite(cols['beyond_theory_altitude_m'])
    cols['non_oscillatory'] = cols['non_oscillatory_fraction'] > 0
    return MapResult(grid=grid, columns=cols, case_name=case.name,
                     seconds=time.perf_counter() - t_start,
                     model=case.model.record(applies=model == 'ballistic'))


def _coasts(case, arr, table, ev, chunk, workers, report):
    """Evaluate a grid whose start states are swept: one coast per distinct start."""
    keys = np.stack([arr.altitude0, arr.speed0, arr.gamma0], axis=1)
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(inverse, kind='stable')
    for b0 in range(0, len(uniq), COAST_BLOCK):
        b1 = min(len(uniq), b0 + COAST_BLOCK)
        nodes = integrate_coasts(case.vehicle, table, uniq[b0:b1, 0], uniq[b0:b1, 1],
                                 uniq[b0:b1, 2], case.until_altitude, workers=workers)
        lo, hi = np.searchsorted(inverse[order], [b0, b1])
        cases = order[lo:hi]
        for c0 in range(0, len(cases), chunk):
            idx = cases[c0:c0 + chunk]
            ev.run(C.MODE_COAST, idx, inverse[idx] - b0, nodes=nodes)
            report(len(idx))


def exact_spot_checks(case, result, indices):
    """
    Solve chosen grid points with the numerical reference (predict's 'exact' method).

    indices: grid index tuples. Returns a list of row dicts (grid indices, swept values,
    the grid's WKB amplifications beside the exact ones and their relative difference).
    """
    from yaw_predictor.prediction.batch import predict

    rows = []
    for index in indices:
        flat = result.grid.flat(index)
        ci = case_at(case, result.grid, flat)
        t0 = time.perf_counter()
        _, summary = predict(ci, method='exact')
        secs = time.perf_counter() - t0
        ref = abs(ci.xi0) if ci.xi0 != 0 else None
        if ref is None:
            ref = result.columns['start_upper_rad'][flat]
        row = {n: i for n, i in zip(('i', 'j'), index)}
        row.update({k: result.grid.values[k][flat] for k in result.grid.values})
        wp = result.columns['peak_amplification'][flat]
        wf = result.columns['final_amplification'][flat]
        ep, ef = summary['peak_upper_rad'] / ref, summary['final_upper_rad'] / ref
        row.update(wkb_peak_amplification=wp, exact_peak_amplification=ep,
                   peak_rel_diff=wp / ep - 1.0, wkb_final_amplification=wf,
                   exact_final_amplification=ef, final_rel_diff=wf / ef - 1.0,
                   wkb_delta_max=result.columns['wkb_delta_max'][flat],
                   trusted=bool(result.columns['trusted'][flat]), exact_seconds=secs)
        rows.append(row)
    return rows
