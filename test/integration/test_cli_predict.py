# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
`yaw-predictor predict` as a real subprocess: the CLI contract on case files.

A bad file exits 2 with exactly one line on stderr and no traceback, and writes no CSV;
the default case exits 0 and writes the spec's columns, `points` rows, no NaN in the
numeric columns; `--method exact` (the numerical solution of Eq. 3) agrees with the
WKB beta/alpha where delta_max < 1e-2 to 2 % of the exact yaw bound (measured 0.95 %;
8.5e-3 where delta_max < 1e-3, 2.5e-4 below 1e-4). The in-process checks of the same
files: unit/test_vehicle_case.py.
"""

import csv
import math
from pathlib import Path
import shutil
import subprocess
import sys

from case_files import case_data, mutated
import numpy as np
import pytest
import yaml

from yaw_predictor.flight.case import default_case_path, load_case

SPEC_COLUMNS = ('s_m', 'time_s', 'altitude_m', 'density_kg_m3', 'speed_m_s',
                'roll_rate_rad_s', 'nutation_rate_rad_s', 'precession_rate_rad_s',
                'nutation_amp_rad', 'precession_amp_rad', 'yaw_lower_rad', 'yaw_upper_rad',
                'beta_rad', 'alpha_rad', 'wkb_delta', 'wkb_delta_max', 'regime')


def _cli():
    exe = Path(sys.executable).with_name('yaw-predictor')
    if exe.exists():
        return [str(exe)]
    found = shutil.which('yaw-predictor')
    return [found] if found else [sys.executable, '-m', 'yaw_predictor.apps.cli']


def _start(args, cwd):
    return subprocess.Popen(_cli() + args, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _read_csv(path):
    with open(path, newline='', encoding='utf-8') as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_cli_bad_files_exit_2_with_one_line(tmp_path):
    """Subprocesses: exit 2, one stderr line naming the problem, no traceback, no CSV."""
    bad = {
        'unknown_key.yaml': (mutated(case_data(), ('vehicle', 'colour'), 'red'), 'colour'),
        'negative_mass.yaml': (mutated(case_data(), ('vehicle', 'mass'), -1.0), 'mass'),
    }
    for name, (data, _) in bad.items():
        (tmp_path / name).write_text(yaml.safe_dump(data), encoding='utf-8')
    (tmp_path / 'syntax.yaml').write_text('vehicle: {mass: [1,\n', encoding='utf-8')
    expect = {name: key for name, (_, key) in bad.items()}
    expect['syntax.yaml'] = 'not valid YAML'
    procs = {name: _start(['predict', name, '-o', f'{name}.csv'], tmp_path)
             for name in expect}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        lines = err.strip('\n').split('\n')
        assert proc.returncode == 2, (name, out, err)
        assert len(lines) == 1 and 'Traceback' not in err, (name, err)
        assert expect[name] in lines[0] and lines[0].startswith('yaw-predictor: error:')
        assert not (tmp_path / f'{name}.csv').exists()


def test_cli_default_case_wkb_and_exact(tmp_path):
    """Exit 0, spec columns, `points` rows, no NaN; exact agrees with WKB (module doc)."""
    procs = {m: _start(['predict', '-o', f'{m}.csv', '--method', m, '-q'], tmp_path)
             for m in ('wkb', 'exact')}
    cols = {}
    for method, proc in procs.items():
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        assert 'Traceback' not in err
        header, rows = _read_csv(tmp_path / f'{method}.csv')
        assert all(c in header for c in SPEC_COLUMNS), header
        assert len(rows) == load_case(default_case_path()).points
        assert all(len(r) == len(header) for r in rows)
        table = {name: [r[header.index(name)] for r in rows] for name in SPEC_COLUMNS}
        for name in SPEC_COLUMNS[:-1]:
            values = np.array([float(x) for x in table[name]])   # '' would raise here
            assert np.all(np.isfinite(values)), name
            cols[method, name] = values
        assert set(table['regime']) <= {'convergent', 'divergent', 'non-oscillatory'}
    wkb_xi = cols['wkb', 'beta_rad'] + 1j * cols['wkb', 'alpha_rad']
    exact_xi = cols['exact', 'beta_rad'] + 1j * cols['exact', 'alpha_rad']
    assert not np.allclose(wkb_xi, exact_xi, rtol=0, atol=1e-12)   # really two methods
    err = np.abs(wkb_xi - exact_xi) / cols['exact', 'yaw_upper_rad']
    dm = cols['wkb', 'wkb_delta_max']
    assert np.count_nonzero(dm < 1e-2) > 100
    assert np.max(err[dm < 1e-2]) < 0.02
    # The initial condition is the case's: alpha = 2 deg, beta = 0.
    assert exact_xi[0] == pytest.approx(1j * math.radians(2.0), abs=1e-9)
    assert np.all(cols['exact', 'yaw_lower_rad'] <= np.abs(exact_xi) * (1 + 1e-9))
    assert np.all(np.abs(exact_xi) <= cols['exact', 'yaw_upper_rad'] * (1 + 1e-9))
