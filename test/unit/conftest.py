# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The unit tier stays honest: a test here that starts a process or imports rclpy fails.

A Python audit hook watches each unit test (its set-up, call and tear-down): a fork
(multiprocessing, process pools), a subprocess running Python or one of the project's
commands (anything in the interpreter's bin directory: yaw-predictor, the nodes,
colcon, ros2) or os.system raises TierViolation, as does the first import of rclpy.
Tools libraries run for themselves (matplotlib's fc-list on a machine without a font
cache) are left alone. Such a test belongs in test/integration (see test/README.md).
"""

import os
import sys

import pytest

_BIN = os.path.dirname(os.path.realpath(sys.executable))
_active = []   # the node id of the unit test running, if any


class TierViolation(RuntimeError):
    """A unit test started a process or imported rclpy."""


def _ours(executable):
    path = os.fsdecode(executable) if executable is not None else ''
    name = os.path.basename(path)
    return (name.startswith('python') or name in ('ros2', 'colcon')
            or os.path.dirname(os.path.realpath(path)) == _BIN
            or os.path.dirname(os.path.abspath(path)) == os.path.dirname(sys.executable))


def _audit(event, args):
    if not _active:
        return
    what = None
    if event in ('os.fork', 'os.forkpty'):
        what = 'forks a process'
    elif event == 'os.system':
        what = f'runs os.system({args[0]!r})'
    elif event == 'subprocess.Popen' and _ours(args[0]):
        what = f'starts {os.fsdecode(args[0])}'
    elif event == 'import' and (args[0] == 'rclpy' or args[0].startswith('rclpy.')):
        what = 'imports rclpy'
    if what is not None:
        raise TierViolation(f'{_active[0]} {what}: the unit tier has no processes and no '
                            'ROS; move the test to test/integration')


sys.addaudithook(_audit)   # for the life of the interpreter; idle outside unit tests


@pytest.fixture(autouse=True)
def _unit_tier_guard(request):
    _active.append(request.node.nodeid)
    try:
        yield
    finally:
        _active.clear()
