# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""`yaw-predictor simulate` and `replay` end to end, as a user runs them."""

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

from yaw_predictor.flight.case import default_case_path

EXE = Path(sys.executable).parent / 'yaw-predictor'

CASE = f"""
vehicle: {default_case_path().parent / 'sounding_rocket_9in.yaml'}
atmosphere: {{model: us76}}
trajectory: {{model: ballistic, altitude0: 8000.0, speed0: 1500.0, gamma0_deg: 82.0,
             roll_rate0: 18.85, spin: constant_p_over_v}}
initial_yaw: {{alpha_deg: 2.0}}
output: {{until_altitude: 45000.0, points: 500}}
simulation:
  rates_hz: {{altitude: 20, velocity: 100, roll_rate: 200, yaw_measured: 100}}
  noise: {{yaw_measured: 1.0e-6}}
  seed: 3
"""


def run(*args, check=True):
    p = subprocess.run([str(EXE), *map(str, args)], capture_output=True, text=True,
                       timeout=300, env=dict(os.environ, MPLBACKEND='Agg'))
    if check and p.returncode != 0:
        raise AssertionError(f'exit {p.returncode}: {p.stderr}')
    return p


@pytest.fixture(scope='module')
def flight(tmp_path_factory):
    d = tmp_path_factory.mktemp('flight')
    (d / 'case.yaml').write_text(CASE)
    run('simulate', d / 'case.yaml', '-o', d / 'flight.mcap', '-q')
    return d / 'flight.mcap'


def test_replay_report(flight, tmp_path):
    """The report's metrics show the bounds containing the simulated truth."""
    p = run('replay', flight, '--report', tmp_path / 'rep')
    assert 'coverage' in p.stdout
    m = json.loads((tmp_path / 'rep' / 'metrics.json').read_text())
    for key in ('samples', 'coverage', 'upper_bound_ratio_median', 'critical_altitude_m',
                'fit_window_s'):
        assert key in m
    assert m['fit_window_s'] == 2.0
    assert m['samples'] > 2000
    # Below 45 km wkb_delta_max stays under 1e-2 on this case: nearly everything is
    # inside, with only the noise (1e-6 rad) poking out at the lower bound.
    assert m['coverage'] >= 0.97
    assert 1.0 <= m['upper_bound_ratio_median'] <= 1.02
    assert 20e3 < m['critical_altitude_m'] < 35e3
    for name in ('report.md', 'bounds.png', 'frequencies.png', 'density.png',
                 'wkb_delta.png', 'predictions.mcap'):
        assert (tmp_path / 'rep' / name).stat().st_size > 0
    # predictions.mcap holds the node's outputs, readable by an independent reader.
    from rosbags.highlevel import AnyReader
    with AnyReader([tmp_path / 'rep' / 'predictions.mcap']) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
    assert topics['/yaw_predictor_node/yaw_bounds'] > 2000
    assert topics['/diagnostics'] >= 10


def test_truncated_recording_is_replayed_up_to_the_damage(flight, tmp_path):
    data = flight.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) * 2 // 3])
    p = run('replay', cut, '--report', tmp_path / 'rep')
    assert 'truncated' in p.stdout
    text = (tmp_path / 'rep' / 'report.md').read_text()
    assert 'Recording incomplete' in text and 'truncated' in text
    m = json.loads((tmp_path / 'rep' / 'metrics.json').read_text())
    assert m['recording']['complete'] is False and m['samples'] > 500


@pytest.mark.parametrize('args, word', [
    (['replay', '/nonexistent/flight.mcap', '--report', 'x'], 'nonexistent'),
    (['replay', 'FLIGHT', '--report', 'x', '--fit-window', '0'], '--fit-window'),
    (['replay', 'FLIGHT', '--report', 'x', '--remap', '/velocity:=/v2'], 'velocity'),
    (['replay', 'FLIGHT', '--report', 'x', '--vehicle', '/nonexistent.yaml'], 'nonexistent'),
])
def test_bad_replay_input_exits_2_with_one_line(flight, tmp_path, args, word):
    args = [str(flight) if a == 'FLIGHT' else a for a in args]
    args = [str(tmp_path / a) if a == 'x' else a for a in args]
    p = run(*args, check=False)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if not ln.startswith('reading')]
    assert len(lines) == 1 and word in lines[0] and 'Traceback' not in p.stderr


def test_identify_cli(flight, tmp_path):
    """The identify command recovers the M of the simulator and writes a vehicle file."""
    from yaw_predictor.flight.vehicle import load_vehicle
    p = run('identify', flight, '-o', tmp_path, '--fit', 'D,M', '--window', '0:20')
    m = json.loads((tmp_path / 'identify.json').read_text())
    assert m['fitted'] == ['D', 'M'] and 'residual rms' in p.stdout
    assert abs(m['values']['M'] - m['prior']['M']) <= 5 * m['sigma']['M'] + 1e-3 * abs(
        m['prior']['M'])
    load_vehicle(tmp_path / 'vehicle_identified.yaml')   # a valid vehicle file
    assert (tmp_path / 'identify.png').stat().st_size > 0
    bad = run('identify', flight, '-o', tmp_path, '--fit', 'D,X', check=False)
    assert bad.returncode == 2 and 'D,M,T' in bad.stderr
