# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The README's main job in its short mode: node + simulator over real DDS, end to end.

Thresholds: on the short flight (to 50 km) the replayed bounds held 0.92-0.96 of the
simulated truth, upper bound / measured peak 0.996-1.006 (three runs). Inputs the node
did not receive at 5x real time are missing from its recording too, so the fit and
the comparison see slightly less than the simulator sent; 0.85 and [0.95, 1.1] allow
for that and still fail a wrong theory (a 5 % error in CM_alpha alone drops the
coverage to 0.85-0.94 on a perfect recording, see test_replay_offline).
"""

import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

EXE = Path(sys.executable).parent / 'yaw-predictor'


def demo_env():
    """Return the demo's environment: the session's ROS domain (conftest's allocate())."""
    assert os.environ.get('ROS_DOMAIN_ID'), 'conftest sets the session ROS domain'
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg')


@pytest.mark.slow
def test_demo_short(tmp_path):
    p = subprocess.run([str(EXE), 'demo', '--short', '--rate', '5', '-o', str(tmp_path)],
                       capture_output=True, text=True, timeout=240, env=demo_env())
    assert p.returncode == 0, p.stdout + p.stderr
    assert 'critical density in' in p.stdout      # the warning came ahead of the crossing
    assert 'report:' in p.stdout and 'recording:' in p.stdout
    m = json.loads((tmp_path / 'report' / 'metrics.json').read_text())
    assert m['coverage'] >= 0.85, m
    assert 0.95 <= m['upper_bound_ratio_median'] <= 1.1, m
    assert 20e3 < m['critical_altitude_m'] < 35e3
    rec = next(tmp_path.glob('flight-*.mcap'))
    from rosbags.highlevel import AnyReader
    with AnyReader([rec]) as reader:
        topics = {c.topic for c in reader.connections}
    assert {'/altitude', '/velocity', '/roll_rate', '/yaw_measured',
            '/yaw_predictor_node/yaw_bounds', '/diagnostics'} <= topics


@pytest.mark.slow
def test_demo_full_meets_its_thresholds(tmp_path):
    # The full flight at the default rate: every sample stamped at the source (stamped
    # types) and the flight started once the node's subscriptions matched, so the
    # report holds what the issue asks of every run.
    p = subprocess.run([str(EXE), 'demo', '-o', str(tmp_path)],
                       capture_output=True, text=True, timeout=400, env=demo_env())
    assert p.returncode == 0, p.stdout + p.stderr
    m = json.loads((tmp_path / 'report' / 'metrics.json').read_text())
    assert m['coverage_trusted'] >= 0.98, m
    assert abs(m['upper_bound_ratio_median'] - 1.0) <= 0.02, m
    assert 'replay: coverage' in p.stdout
