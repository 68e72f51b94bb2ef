# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The map engines in processes of their own: numpy when numba cannot be imported, the CLI.

A process without numba falls back to the numpy engine (and refuses --engine numba as
an input error); `yaw-predictor map` writes the same CSV with either engine. The
engines' agreement in this process: unit/test_maps_numba.py.
"""

import os
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[2]


def test_numpy_fallback_without_numba(tmp_path):
    # A process where numba cannot be imported: the default engine is numpy, asking for
    # numba is an input error, and the map is still made.
    code = """
import sys
sys.modules['numba'] = None   # import numba raises ImportError
from yaw_predictor.prediction.maps import grid as maps
from yaw_predictor.flight.case import default_case_path, load_case
assert maps.default_engine() == 'numpy'
case = load_case(default_case_path())
case.points = 200
r = maps.evaluate_grid(case, [maps.parse_sweep('roll_rate=5:40:3')])
assert r.columns['peak_amplification'].shape == (3,)
try:
    maps.evaluate_grid(case, [maps.parse_sweep('roll_rate=5:40:3')], engine='numba')
except maps.InputError as e:
    assert 'numba' in str(e)
else:
    raise SystemExit('no error')
print('ok')
"""
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       timeout=120, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == 'ok'


def test_cli_engines_write_the_same_csv(tmp_path):
    exe = ROOT / '.venv' / 'bin' / 'yaw-predictor'
    env = dict(os.environ, MPLBACKEND='Agg')
    out = {}
    for eng in ('numba', 'numpy'):
        d = tmp_path / eng
        p = subprocess.run([str(exe), 'map', '--sweep', 'gamma_deg=70:85:3', '--sweep',
                            'speed0=1200:1500:2', '--points', '300', '--no-plots',
                            '--engine', eng, '-o', str(d)], capture_output=True, text=True,
                           env=env, timeout=300)
        assert p.returncode == 0, p.stderr
        assert '6/6 cases (100 %)' in p.stderr
        out[eng] = (d / 'map.csv').read_text()
    # 10 significant digits in the CSV: the engines write the same file.
    assert out['numba'] == out['numpy']
