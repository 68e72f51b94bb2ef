# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The files of a stability map: map.csv, map.json and the exact spot checks (docs/maps.md)."""

import csv
import json
import math

import numpy as np

from yaw_predictor.theory.kernels import REGIME_NAMES

RESULT_COLUMNS = ('critical_altitude_m', 'peak_amplification', 'final_amplification',
                  'regime_start', 'regime_end', 'regime_overall',
                  'non_oscillatory_fraction', 'non_oscillatory',
                  'non_oscillatory_altitude_m', 'wkb_delta_max', 'trusted',
                  'end_altitude_m', 'peak_yaw_rad', 'peak_yaw_all_rad',
                  'peak_forced_rad', 'beyond_theory', 'beyond_theory_altitude_m')


def _cell(x):
    if isinstance(x, (bool, np.bool_)):
        return '1' if x else '0'
    if isinstance(x, (str, np.str_)):
        return str(x)
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    return '' if math.isnan(x) else f'{x:.10g}'


def table_columns(result):
    """Return (header, columns) of map.csv: indices, swept values, RESULT_COLUMNS."""
    grid, cols = result.grid, result.columns
    idx = np.unravel_index(np.arange(grid.size), grid.shape)
    names = ('i', 'j')[:len(grid.shape)]
    header = list(names) + [sw.name for sw in grid.sweeps] + list(RESULT_COLUMNS)
    data = list(idx) + [grid.values[sw.name] for sw in grid.sweeps]
    names = np.asarray(REGIME_NAMES)
    data += [names[cols[k]] if k in ('regime_start', 'regime_end') else cols[k]
             for k in RESULT_COLUMNS]
    return header, data


def write_map_csv(path, result):
    """Write map.csv: one row per grid point (see docs/maps.md for the columns)."""
    header, data = table_columns(result)
    with open(path, 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in zip(*data):
            w.writerow([_cell(x) for x in row])


def map_summary(result, points):
    """
    Return map.json's dict: what the map is of and the model that made it.

    The case, the sweeps (name, first and last value, count), the points along each
    path, the Model that applied (Model.record: gravity's share, the forcing, ...) and
    the counts the command's summary line prints.
    """
    grid, cols = result.grid, result.columns
    return {
        'case': result.case_name,
        'sweeps': [{'name': sw.name, 'start': float(sw.values[0]),
                    'stop': float(sw.values[-1]), 'count': int(len(sw.values))}
                   for sw in grid.sweeps],
        'cases': int(grid.size), 'points': int(points), 'model': result.model,
        'trusted': int(np.sum(cols['trusted'])),
        'critical_altitude_found': int(np.isfinite(cols['critical_altitude_m']).sum()),
        'non_oscillatory': int(np.sum(cols['non_oscillatory'])),
        'beyond_theory': int(np.sum(cols['beyond_theory'])),
        'seconds': float(result.seconds),
    }


def write_map_summary(path, result, points):
    """Write map.json (`map_summary`), beside map.csv."""
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(map_summary(result, points), f, indent=2)
        f.write('\n')


EXACT_COLUMNS = ('wkb_peak_amplification', 'exact_peak_amplification', 'peak_rel_diff',
                 'wkb_final_amplification', 'exact_final_amplification', 'final_rel_diff',
                 'wkb_delta_max', 'trusted', 'exact_seconds')


def write_rows_csv(path, rows):
    """Write a list of row dicts (same keys) as CSV."""
    if not rows:
        return
    with open(path, 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(list(rows[0]))
        for r in rows:
            w.writerow([_cell(v) for v in r.values()])
