# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The files of a dispersion: summary.json and samples.csv (docs/dispersion.md)."""

import json

import numpy as np


def write_summary(path, summary):
    """Write summary.json (sorted as built, floats as repr: byte-identical for one seed)."""
    with open(path, 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=2, allow_nan=False)
        f.write('\n')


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


def write_samples_csv(path, header, data, rows=65536):
    """
    Write samples.csv from its (header, columns), `rows` rows at a time.

    The columns are the dispersion's sample_columns (analysis/dispersion/runner.py):
    the sample number, the draws, the per-sample outputs, the yaw at each altitude.
    """
    samples = len(data[0]) if data else 0
    with open(path, 'w', encoding='utf-8', newline='') as f:
        f.write(','.join(header) + '\n')
        for r0 in range(0, samples, rows):
            parts = [_text(c[r0:r0 + rows]) for c in data]
            f.write('\n'.join(','.join(row) for row in zip(*parts)) + '\n')
