# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
yaw_predictor_node under hostile input, in process over real DDS (test_node's Rig).

Outliers of every input are refused by the plausibility gates, counted per reason and
named on /diagnostics, and the bounds after them are those of a run without them; an
exception in a callback is an ERROR and the node goes on; output that has stopped is
never a frozen WARN; an unwritable record_path at start-up is an ERROR, not an exit.
"""

import dataclasses
import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped, Vector3Stamped
import numpy as np
import pytest
from rclpy.parameter import Parameter as rclpy_parameter
from rclpy.qos import qos_profile_sensor_data, QoSProfile
from sensor_msgs.msg import Imu
from test_node import fly, ns_of, Rig, stamp, values
from yaw_predictor.prediction.batch import predict

# Comparisons need the same updates in both runs: no forecast (its timer is on the
# wall clock), one input at a time.
QUIET = (('forecast_rate', 0.0),)
TICKS = 150                 # 6 s of a 25 Hz flight
OUTLIER_TICK = 60
YAW_FROM_TICK = 40          # yaw_measured flows from here on
SUSTAINED_TICKS = 25        # 1 s of bad velocity
EPOCH_NS = 1_000_000_000    # stamps are flight time + 1 s


@pytest.fixture(scope='module')
def flight(default_case, make_flight):
    return make_flight(default_case.path, 25.0, t_end=7.0)


def _level(st):
    return st.level[0] if isinstance(st.level, bytes) else st.level


@pytest.fixture(scope='module')
def flight25_full(default_case, make_flight):
    return make_flight(default_case.path, 25.0, t_end=25.0)


@pytest.fixture(scope='module')
def measured_yaw(default_case):
    """Return yaw(t) -> (beta, alpha): the batch prediction of the flight, finely sampled."""
    cols, _ = predict(dataclasses.replace(default_case, points=40000))
    t = cols['time_s']

    def yaw(t_s):
        return (float(np.interp(t_s, t, cols['beta_rad'])),
                float(np.interp(t_s, t, cols['alpha_rad'])))
    return yaw


class Run:
    """Fly a flight through a Rig input by input, with optional injections."""

    def __init__(self, yaw, overrides=QUIET):
        self.rig = Rig(overrides)
        self.node = self.rig.node
        self.yaw = yaw

    def send(self, topic, value, t_ns):
        self.rig.send(topic, value, t_ns)

    def measured(self, t, t_ns):
        rig = self.rig
        m = Vector3Stamped()
        m.header.stamp = stamp(t_ns)
        m.vector.x, m.vector.y = self.yaw(t)
        rig.pub('yaw_measured', Vector3Stamped).publish(m)
        rig.spin_until(lambda: self.node.supervisor.stamp_ns['yaw_measured'] == t_ns)

    def tick(self, flight, i, velocity=None, skip_velocity=False):
        t, h, vx, vy, vz, p = flight.sample(i)
        t_ns = ns_of(t) + EPOCH_NS
        self.rig.clock(t_ns)
        self.send('altitude', h, t_ns - 1_000_000)
        self.send('roll_rate', p, t_ns - 1_000_000)
        if not skip_velocity:
            self.send('velocity', velocity or (vx, vy, vz), t_ns)
        if i >= YAW_FROM_TICK:
            self.measured(t, t_ns)
        return t_ns

    def outputs(self):
        """Return {stamp ns: (lower, upper, nutation rate)} of what arrived."""
        self.rig.drain()
        return {b.header.stamp.sec * 1_000_000_000 + b.header.stamp.nanosec:
                (b.vector.x, b.vector.y, m.vector.x)
                for b, m in zip(self.rig.bounds, self.rig.modal)}

    def close(self):
        self.rig.close()


def _assert_same_after(out, ref, after_ns, rtol=1e-9):
    common = [k for k in ref if k > after_ns]
    assert len(common) > 50
    assert all(k in out for k in common), 'outputs missing after the outlier'
    worst = max(abs(a - b) / abs(b) for k in common for a, b in zip(out[k], ref[k]))
    assert worst <= rtol, worst
    assert all(math.isfinite(x) for v in out.values() for x in v)


@pytest.fixture(scope='module')
def clean(flight, measured_yaw):
    run = Run(measured_yaw)
    try:
        for i in range(TICKS):
            run.tick(flight, i)
        return run.outputs()
    finally:
        run.close()


@pytest.mark.parametrize('topic, value, part', [
    ('velocity', (0.0, 0.0, 1e8), 'velocity: speed 1e+08 m/s above max_speed'),
    ('velocity', (1e200, 0.0, 1e200), 'velocity: speed 1.414e+200 m/s above max_speed'),
    ('altitude', -5000.0, 'altitude: altitude -5000 m outside [-1000, 1e+06] m'),
    ('altitude', 2.0e6, 'altitude: altitude 2e+06 m outside'),
    ('roll_rate', 1e6, 'roll_rate: roll rate 1e+06 rad/s beyond +-max_roll_rate'),
])
def test_one_outlier_is_refused_named_and_leaves_the_bounds(
        flight, clean, measured_yaw, topic, value, part):
    run = Run(measured_yaw)
    try:
        node, rig = run.node, run.rig
        for i in range(OUTLIER_TICK):
            t_ns = run.tick(flight, i)
        bad_ns = t_ns + 20_000_000   # between two ticks
        run.send(topic, value, bad_ns)
        # The diagnostics timer may fire before the node has taken the outlier: wait for
        # the refusal, then for the next status, which must name it.
        rig.spin_until(lambda: sum(node.supervisor.fusion.rejected.values()) > 0)
        nd = len(rig.diags)
        rig.spin_until(lambda: len(rig.diags) > nd)
        st = rig.status()
        assert _level(st) == DiagnosticStatus.ERROR[0], st.message
        assert 'invalid input' in st.message and part in st.message, st.message
        key = {'velocity': 'speed-range', 'altitude': 'altitude-range',
               'roll_rate': 'roll-rate-range'}[topic]
        assert dict(node.supervisor.fusion.rejected) == {(topic, key): 1}
        assert values(node.diagnose())[f'rejected {topic} {key}'] == '1'
        for i in range(OUTLIER_TICK, TICKS):
            run.tick(flight, i)
        out = run.outputs()
    finally:
        run.close()
    # The same bounds as without the outlier, at every stamp before and after it.
    _assert_same_after(out, clean, 0)
    assert len(out) == len(clean)


@pytest.mark.parametrize('speed', [1e12, 1e200])
def test_a_second_of_absurd_velocity_while_yaw_measured_flows(
        flight, clean, measured_yaw, speed):
    """The node lives, says so (never a frozen WARN) and predicts as if it were missing."""
    runs = {}
    t0_ns = ns_of(flight.t[OUTLIER_TICK]) + EPOCH_NS
    t1_ns = ns_of(flight.t[OUTLIER_TICK + SUSTAINED_TICKS - 1]) + EPOCH_NS
    for kind in ('outlier', 'gap'):
        run = Run(measured_yaw)
        try:
            node, rig = run.node, run.rig
            for i in range(TICKS):
                inside = OUTLIER_TICK <= i < OUTLIER_TICK + SUSTAINED_TICKS
                if inside and kind == 'outlier':
                    run.tick(flight, i, velocity=(0.0, 0.0, speed))
                else:
                    run.tick(flight, i, skip_velocity=inside)
            runs[kind] = run.outputs()
            # After the first refusal (the good inputs of its tick come before it).
            window = [d.status[0] for d in rig.diags if t0_ns < d.header.stamp.sec * 10**9
                      + d.header.stamp.nanosec <= t1_ns]
            if kind == 'outlier':
                refused = node.supervisor.fusion.rejected[('velocity', 'speed-range')]
                during = window
        finally:
            run.close()
    # While the velocity is refused: ERROR (invalid input), then STALE once the last
    # good one is older than stale_timeout; never OK, never a frozen WARN.
    levels = [_level(st) for st in during]
    assert during and set(levels) <= {DiagnosticStatus.ERROR[0], DiagnosticStatus.STALE[0]}, \
        [(st.level, st.message) for st in during]
    assert DiagnosticStatus.ERROR[0] in levels
    assert any(f'velocity: speed {speed:.4g} m/s above max_speed' in st.message
               for st in during)
    assert any('stale input: velocity' in st.message for st in during)
    assert refused == SUSTAINED_TICKS
    after = ns_of(flight.t[OUTLIER_TICK + SUSTAINED_TICKS]) + EPOCH_NS
    # Exactly as if those samples had not come ...
    _assert_same_after(runs['outlier'], runs['gap'], after)
    # ... and, once the yaw_fit_window (0.5 s) of measurements after the gap has
    # refitted the modes, as the clean run up to what the lost second of velocity costs
    # (the path held for 0.5 s, then one trapezoid across 0.5 s): measured 6.3e-5;
    # before the refit 3.4e-2. Nothing of the outlier itself is left (exact above).
    refit = after + 500_000_000
    common = [k for k in clean if k > refit]
    worst = max(abs(a / b - 1.0) for k in common
                for a, b in zip(runs['outlier'][k], clean[k]))
    print(f'bounds after the refit vs the clean run: max rel. diff {worst:.2e}')
    assert worst < 1e-3


def _fly(run, flight, start, stop):
    for i in range(start, stop):
        t_ns = run.tick(flight, i)
    return t_ns


def _fresh_status(rig):
    """Publish /diagnostics now; return the status as it arrived."""
    nd = len(rig.diags)
    rig.node.publish_diagnostics()
    rig.spin_until(lambda: len(rig.diags) > nd)
    return rig.status()


def test_an_exception_in_a_callback_is_an_error_and_the_node_goes_on(flight, measured_yaw):
    """The OverflowError that ended the node once (streaming's measure), made to happen."""
    run = Run(measured_yaw)
    try:
        node, rig = run.node, run.rig
        _fly(run, flight, 0, YAW_FROM_TICK + 5)
        measure = node.supervisor.predictor.measure

        def overflow(*args, **kwargs):
            raise OverflowError('complex exponentiation')
        node.supervisor.predictor.measure = overflow   # fault injection: the real callback path
        n0 = node.supervisor.published
        _fly(run, flight, YAW_FROM_TICK + 5, YAW_FROM_TICK + 10)
        assert node.faults.callback_errors == 5
        assert node.supervisor.published == n0 + 2 * 5   # the path updates go on (2 a tick)
        st = _fresh_status(rig)
        assert _level(st) == DiagnosticStatus.ERROR[0], st.message
        assert 'internal error: 5 exception(s) caught in callbacks' in st.message
        assert 'OverflowError: complex exponentiation' in st.message
        assert values(st)['callback exceptions'] == '5'
        node.supervisor.predictor.measure = measure
        # A timer's callback too: the periodic diagnostics themselves.
        diagnose = node.diagnose
        node.diagnose = overflow
        node._diag_timer.callback()   # as the executor calls it
        node.diagnose = diagnose
        assert node.faults.callback_errors == 6
        assert 'publish_diagnostics' in node.faults.last_callback_error
        _fly(run, flight, YAW_FROM_TICK + 10, YAW_FROM_TICK + 15)
        assert node.faults.callback_errors == 6 and node.supervisor.published == n0 + 2 * 10
        assert node.supervisor.predictor.fit_source == 'measured'
    finally:
        run.close()


def test_stopped_output_is_an_error_never_a_frozen_warn(flight, measured_yaw):
    """Inputs fresh and accepted, but every update fails: ERROR 'output stopped'."""
    run = Run(measured_yaw)
    try:
        node, rig = run.node, run.rig
        _fly(run, flight, 0, 50)
        update = node.supervisor.predictor.update
        node.supervisor.predictor.update = lambda *a: None   # every update refused ...
        node.supervisor.predictor.last_rejection = 'injected refusal'
        nd = len(rig.diags)
        _fly(run, flight, 50, 70)   # ... for 0.8 s of fresh input
        st = node.diagnose()
        assert _level(st) == DiagnosticStatus.ERROR[0], st.message
        assert 'output stopped: nothing published for the last 0.8 s of fresh input' \
            in st.message and 'injected refusal' in st.message
        levels = {_level(d.status[0]) for d in rig.diags[nd:]}
        assert levels <= {DiagnosticStatus.ERROR[0]}, levels
        node.supervisor.predictor.update = update
        n0 = node.supervisor.published
        _fly(run, flight, 70, 75)
        assert node.supervisor.published == n0 + 2 * 5   # altitude and velocity advance the stamp
        st = node.diagnose()
        assert 'output stopped' not in st.message
    finally:
        run.close()


@pytest.mark.parametrize('where', ['missing-dir', 'under-a-file', 'a-directory'])
def test_an_unusable_record_path_at_start_is_an_error_and_the_node_predicts(
        flight, measured_yaw, tmp_path, where):
    (tmp_path / 'file').write_text('x')
    path = {'missing-dir': tmp_path / 'no' / 'x.mcap', 'under-a-file': tmp_path / 'file' /
            'x.mcap', 'a-directory': tmp_path}[where]
    run = Run(measured_yaw, QUIET + (('record_path', str(path)),))
    try:
        node, rig = run.node, run.rig
        assert node.recorder is None and node.get_parameter('record_path').value == str(path)
        t_ns = _fly(run, flight, 0, 20)
        rig.drain()
        assert node.supervisor.published >= 20 and rig.bounds[-1].header.stamp == stamp(t_ns)
        st = _fresh_status(rig)
        assert _level(st) == DiagnosticStatus.ERROR[0], st.message
        assert st.message.startswith('recording failed (record_path: ')
        assert '); still predicting' in st.message
        assert values(st)['recording'] == 'failed'
        # A usable path set later: recording starts, the ERROR goes.
        (res,) = node.set_parameters([rclpy_parameter('record_path',
                                                      value=str(tmp_path / 'r.mcap'))])
        assert res.successful and node.recorder is not None
        assert 'recording failed' not in node.diagnose().message
    finally:
        run.close()


def test_yaw_limit_deg_makes_the_predicted_peak_an_error(flight, measured_yaw):
    """The alarm users ask for: the forecast peak above their limit (0 = off)."""
    run = Run(measured_yaw, (('forecast_worker', 'inline'),))
    try:
        node, rig = run.node, run.rig
        _fly(run, flight, 0, 100)
        rig.spin_until(lambda: node.supervisor.forecast_result is not None
                       and node.supervisor.forecast_stamp_ns == node.supervisor.last_stamp_ns)
        v = values(node.diagnose())
        upper, peak = float(v['yaw upper [rad]']), float(v['predicted peak ahead [rad]'])
        assert peak > upper and v['yaw limit [rad]'] == 'none'
        st = node.diagnose()
        assert _level(st) < DiagnosticStatus.ERROR[0] and 'yaw limit' not in st.message
        # A limit between the bound now and the peak ahead: ERROR, with where and when.
        limit = math.degrees(0.5 * (upper + peak))
        (res,) = node.set_parameters([rclpy_parameter('yaw_limit_deg', value=limit)])
        assert res.successful
        st = node.diagnose()
        assert _level(st) == DiagnosticStatus.ERROR[0], st.message
        alt_km = float(v['predicted peak altitude [m]']) / 1e3
        assert st.message.startswith(
            f'yaw limit: predicted peak upper bound {math.degrees(peak):.3g} deg at '
            f'{alt_km:.1f} km in '), st.message
        assert f'above yaw_limit_deg {limit:g}' in st.message
        limit_rad = float(values(st)['yaw limit [rad]'])   # printed with 6 digits
        assert limit_rad == pytest.approx(math.radians(limit), rel=1e-5)
        # Above the peak: no alarm; refused out of range.
        (res,) = node.set_parameters([rclpy_parameter('yaw_limit_deg',
                                                      value=math.degrees(peak) * 1.1)])
        assert res.successful and 'yaw limit' not in node.diagnose().message
        (res,) = node.set_parameters([rclpy_parameter('yaw_limit_deg', value=-1.0)])
        assert not res.successful
    finally:
        run.close()


def test_divergent_regime_is_a_warn_with_the_predicted_peak(flight25_full):
    """Past the critical density: WARN (not ERROR) naming the peak and where it comes."""
    rig = Rig((('forecast_worker', 'inline'),))
    try:
        fly(rig, flight25_full, 0, len(flight25_full))
        node = rig.node
        rig.spin_until(lambda: node.supervisor.forecast_stamp_ns == node.supervisor.last_stamp_ns)
        st = node.diagnose()
        assert values(st)['regime'] == 'divergent'
        assert _level(st) == DiagnosticStatus.WARN[0], st.message
        assert 'divergent regime: the yaw envelope is growing; predicted peak ' in st.message
    finally:
        rig.close()


def test_the_forecast_runs_at_a_wall_clock_rate(flight, measured_yaw):
    """Sim time far faster than the wall: forecast_rate forecasts a wall second."""
    run = Run(measured_yaw, (('forecast_worker', 'inline'), ('forecast_rate', 10.0)))
    try:
        rig = run.rig
        _fly(run, flight, 0, 10)
        n0, t0 = len(rig.forecasts), rig.t_ns
        wall0 = time.monotonic()
        for i in range(10, TICKS, 5):   # 0.2 s of sim time a tick
            run.tick(flight, i)
        wall = time.monotonic() - wall0
        sim = (rig.t_ns - t0) * 1e-9
        n = len(rig.forecasts) - n0
        print(f'{n} forecasts in {wall:.2f} s wall, {sim:.2f} s sim')
        assert sim > 2.0 * wall   # a sim-time timer would have fired sim x 10 times
        assert 1 <= n <= 10.0 * wall + 2
    finally:
        run.close()


def test_a_stall_loses_no_input_and_costs_one_batch(flight, measured_yaw):
    """2 s of 1 kHz roll rate (and velocity, altitude) queued while the node is held up."""
    run = Run(measured_yaw)
    try:
        node, rig = run.node, run.rig
        t_ns = _fly(run, flight, 0, 10)
        qos = QoSProfile(depth=5000, reliability=qos_profile_sensor_data.reliability)
        pubs = {t: rig.drv.create_publisher(c, t, qos) for t, c in (
            ('altitude', PointStamped), ('velocity', Vector3Stamped), ('roll_rate', Imu))}
        rig.spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()))
        before = dict(node.supervisor.received)
        batches = node.supervisor.batches
        _, h, vx, vy, vz, p = flight.sample(10)
        n = 2000
        for k in range(1, n + 1):   # not spinning: the node is "stalled"
            ns = t_ns + k * 1_000_000
            m = Imu()
            m.header.stamp = stamp(ns)
            m.angular_velocity.x = p
            pubs['roll_rate'].publish(m)
            if k % 10 == 0:
                v = Vector3Stamped()
                v.header.stamp = stamp(ns)
                v.vector.x, v.vector.y, v.vector.z = vx, vy, vz - 0.01 * k
                pubs['velocity'].publish(v)
            if k % 50 == 0:
                a = PointStamped()
                a.header.stamp = stamp(ns)
                a.point.z = h + vz * k * 1e-3
                pubs['altitude'].publish(a)
        rig.clock(t_ns + n * 1_000_000)
        want = {'roll_rate': n, 'velocity': n // 10, 'altitude': n // 50}
        rig.spin_until(lambda: all(node.supervisor.received[t] - before[t] == want[t]
                                   for t in want))
        assert not node.supervisor.fusion.rejected
        assert node.supervisor.largest_batch >= 1000   # taken in a few batches, not 2240 callbacks
        assert node.supervisor.batches - batches < 50
        rig.drain()
        assert rig.bounds[-1].header.stamp == stamp(t_ns + n * 1_000_000)
    finally:
        run.close()
