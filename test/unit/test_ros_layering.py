# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The rclpy-free parts of the ROS layer import nothing of ROS, directly or indirectly.

Read from the source (every import statement, also inside functions), following the
package's own modules: no process, and true whatever else the test run has imported.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / 'yaw_predictor'
RCLPY_FREE = ('supervisor', 'diagnostics', 'forecast_runner', 'job', 'forecast_worker')
ROS = {'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'geometry_msgs',
       'sensor_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'rosidl_runtime_py'}


def _module_file(name):
    parts = name.split('.')[1:]
    base = PACKAGE.joinpath(*parts)
    for p in (base.with_suffix('.py'), base / '__init__.py'):
        if p.is_file():
            return p
    return None


def _imports(path):
    """Return the absolute module names a file imports (with its packages' __init__)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f'{node.module}.{a.name}' for a in node.names)
    return names


def ros_imports(module):
    """Return {ROS package: the package module that imports it} over the import closure."""
    seen, todo, found = set(), [f'yaw_predictor.ros.{module}'], {}
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        path = _module_file(name)
        if path is None:
            continue
        parents = name.split('.')
        todo += ['.'.join(parents[:k]) for k in range(1, len(parents))]
        for imp in _imports(path):
            top = imp.split('.')[0]
            if top in ROS:
                found.setdefault(top, name)
            elif top == 'yaw_predictor':
                todo.append(imp)
    return found


@pytest.mark.parametrize('module', RCLPY_FREE)
def test_module_is_rclpy_free(module):
    assert ros_imports(module) == {}


def test_the_check_sees_the_node():
    found = ros_imports('predictor_node')
    assert found['rclpy'] == 'yaw_predictor.ros.predictor_node'
    assert 'rcl_interfaces' in ros_imports('params')
