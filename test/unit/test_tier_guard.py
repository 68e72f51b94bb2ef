# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The unit tier's guard (unit/conftest.py) refuses processes and rclpy before they start."""

import multiprocessing
import os
import subprocess
import sys

import pytest


def _violation():
    # conftest.py is no importable module here (every tier has one): match by name.
    return pytest.raises(RuntimeError, match='the unit tier has no processes and no ROS')


def test_python_subprocess_is_refused():
    with _violation():
        subprocess.run([sys.executable, '-c', 'pass'], check=True)


def test_project_command_is_refused():
    with _violation():
        subprocess.run([os.path.join(os.path.dirname(sys.executable), 'yaw-predictor'),
                        '--help'], check=True)


def test_fork_is_refused():
    with _violation():
        multiprocessing.get_context('fork').Process(target=print).start()
    assert multiprocessing.active_children() == []


def test_rclpy_import_is_refused():
    if 'rclpy' in sys.modules:   # collected by another tier in this session
        pytest.skip('rclpy is already imported: only its first import is seen')
    with _violation():
        import rclpy  # noqa: F401
    assert 'rclpy' not in sys.modules
