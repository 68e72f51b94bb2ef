# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
yaw_predictor_node as its own process: colcon-built, found the way `ros2 run` finds it.

`colcon build` (colcon from PyPI, running on the venv's python) installs the package
into a temporary install base; the executable is then looked up by ros2 run's rule
(ros2/ros2cli ros2run/api: ament_index_python.get_package_prefix over
AMENT_PREFIX_PATH, then a walk of <prefix>/lib/<package> for an executable file
with exactly that basename), started with the environment a sourced install gives
(AMENT_PREFIX_PATH, PYTHONPATH; LD_LIBRARY_PATH and the ros_wheels_bootstrapper's
re-exec guard are inherited from this process), fed over DDS, and stopped by a
signal. The same for the venv's own entry point (.venv/bin and .venv/lib/<pkg>).
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from geometry_msgs.msg import Vector3Stamped
from node_process_helpers import wait_for_node_process
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from std_msgs.msg import Float64, Float64MultiArray

from yaw_predictor.io import forecast_message

REPO = Path(__file__).resolve().parents[2]
VENV = REPO / '.venv'
PACKAGE, EXECUTABLE = 'yaw_predictor', 'yaw_predictor_node'


def find_executable(package, executable, ament_prefix_path):
    """Apply `ros2 run`'s lookup rule; return the path (raise LookupError if none/many)."""
    from ament_index_python.packages import get_package_prefix, PackageNotFoundError

    old = os.environ.get('AMENT_PREFIX_PATH')
    os.environ['AMENT_PREFIX_PATH'] = ament_prefix_path
    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, ValueError) as e:
        raise LookupError(f'Package not found: {e}') from None
    finally:
        if old is None:
            del os.environ['AMENT_PREFIX_PATH']
        else:
            os.environ['AMENT_PREFIX_PATH'] = old
    base = os.path.join(prefix, 'lib', package)
    found = []
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith('.'))
        for name in sorted(filenames):
            path = os.path.join(dirpath, name)
            if name == executable and os.access(path, os.X_OK):
                found.append(path)
    if not found:
        raise LookupError('No executable found')
    if len(found) > 1:
        raise LookupError(f'Multiple executables found: {found}')
    return found[0]


@pytest.fixture(scope='module')
def colcon_install(tmp_path_factory):
    """Build the repository with colcon into a temporary install base."""
    tmp = tmp_path_factory.mktemp('colcon')
    cmd = [str(VENV / 'bin' / 'colcon'), '--log-base', str(tmp / 'log'), 'build',
           '--paths', str(REPO), '--build-base', str(tmp / 'build'),
           '--install-base', str(tmp / 'install')]
    out = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'Summary: 1 package finished' in out.stdout
    return tmp / 'install'


def _env(extra_pythonpath=None, ament_prefix=None):
    env = dict(os.environ)
    if ament_prefix:
        env['AMENT_PREFIX_PATH'] = ament_prefix
    if extra_pythonpath:
        env['PYTHONPATH'] = os.pathsep.join(
            [extra_pythonpath] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    return env


def _exercise(exe, env, sig, worker):
    """Start `exe`, feed it over DDS, check its outputs, stop it with `sig`."""
    proc = subprocess.Popen([exe, '--ros-args', '-p', 'stale_timeout:=5.0',
                             '-p', f'forecast_worker:={worker}'], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('process_test_driver', context=ctx)
    try:
        got, forecasts = [], []
        node.create_subscription(Vector3Stamped, '/yaw_predictor_node/yaw_bounds',
                                 got.append, 100)
        node.create_subscription(Float64MultiArray, '/yaw_predictor_node/forecast',
                                 forecasts.append, 10)
        pa = node.create_publisher(Float64, 'altitude', qos_profile_sensor_data)
        pv = node.create_publisher(Vector3Stamped, 'velocity', qos_profile_sensor_data)
        pr = node.create_publisher(Float64, 'roll_rate', qos_profile_sensor_data)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        wait_for_node_process(ex, node, proc, (pa, pv, pr), '/yaw_predictor_node/yaw_bounds')
        t0 = node.get_clock().now().nanoseconds
        for i in range(30):
            v = Vector3Stamped()
            v.header.stamp = node.get_clock().now().to_msg()
            v.vector.x, v.vector.z = 200.0, 1480.0 - i
            pa.publish(Float64(data=8000.0 + 30.0 * i))
            pr.publish(Float64(data=18.85))
            pv.publish(v)
            ex.spin_once(timeout_sec=0.02)
        end = time.monotonic() + 30.0   # generous: a loaded CI machine
        while (len(got) < 20 or not forecasts) and time.monotonic() < end:
            # Fresh inputs until both came (the node updates once an input_period batch).
            v.header.stamp = node.get_clock().now().to_msg()
            pa.publish(Float64(data=9000.0))
            pr.publish(Float64(data=18.85))
            pv.publish(v)
            ex.spin_once(timeout_sec=0.05)
        # The forecast comes from the node's forecast process or thread.
        assert forecasts, 'no ~/forecast received'
        # Six rows (the nominal bounds and those at bound_confidence), named by the label.
        assert tuple(forecast_message.parse(forecasts[-1]).rows) == forecast_message.ROWS_CONF
        assert len(forecasts[-1].data) > 60
        assert len(got) >= 20, f'{len(got)} ~/yaw_bounds received'
        # Stamped with the newest input: here the receive time of the Float64 inputs
        # or a velocity stamp, all on the system clock of both processes.
        ns = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
        assert t0 <= ns[0] and ns == sorted(ns) and ns[-1] <= node.get_clock().now().nanoseconds
        m = got[-1]
        assert 0.0 <= m.vector.x < m.vector.y <= m.vector.z
        assert 0.0 < m.vector.y < 0.036   # 2 deg (0.0349 rad) at the start, converging
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        proc.send_signal(sig)
        try:
            out, _ = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
            pytest.fail(f'the node did not exit on {sig!r}:\n{out}')
    assert proc.returncode == 0, out
    assert 'Traceback' not in out, out
    return out


def test_colcon_build_ros2_run_lookup_and_sigint(colcon_install):
    prefix = colcon_install / PACKAGE
    # The isolated install of colcon: the prefix of the package is install/<pkg>.
    exe = find_executable(PACKAGE, EXECUTABLE, str(prefix))
    assert Path(exe) == prefix / 'lib' / PACKAGE / EXECUTABLE
    with pytest.raises(LookupError, match='No executable found'):
        find_executable(PACKAGE, 'yaw_predictor_nod', str(prefix))
    site = prefix / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}' / \
        'site-packages'
    env = _env(str(site), str(prefix))
    # The installed copy is the one imported, config and package.xml are installed.
    where = subprocess.run([sys.executable, '-c', 'import yaw_predictor; '
                            'print(yaw_predictor.__file__)'], env=env, cwd=colcon_install,
                           capture_output=True, text=True, check=True).stdout
    assert where.startswith(str(site))
    assert (prefix / 'share' / PACKAGE / 'config' / 'params.yaml').is_file()
    assert (prefix / 'share' / PACKAGE / 'package.xml').is_file()
    _exercise(exe, env, signal.SIGINT, 'process')   # the child process from an install


def test_venv_entry_point_and_sigterm():
    exe = find_executable(PACKAGE, EXECUTABLE, str(VENV))
    assert os.path.realpath(exe) == os.path.realpath(VENV / 'bin' / EXECUTABLE)
    _exercise(str(VENV / 'bin' / EXECUTABLE), _env(), signal.SIGTERM, 'thread')
