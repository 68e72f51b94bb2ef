# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
yaw_predictor_node in-process over real DDS (rclpy), launch-free.

Each test has its own rclpy Context with the node under test and a driver node in one
SingleThreadedExecutor (the pattern of ros2/rclpy test_time_source.py). The driver
publishes /clock (use_sim_time: deterministic and much faster than real time) and
the inputs of a ballistic coast from the physics library, and listens to the outputs.
"""

import dataclasses
import math
from pathlib import Path
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, TwistStamped, Vector3Stamped
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import Float64, Float64MultiArray
import yaml

from yaw_predictor.flight.trajectory import BallisticCoast
from yaw_predictor.flight.vehicle import default_vehicle_path, load_yaml
from yaw_predictor.io import forecast_message
from yaw_predictor.ros import params
from yaw_predictor.ros.predictor_node import PredictorNode, STATUS_NAME

NS = '/yaw_predictor_node/'
REPO = Path(__file__).resolve().parents[2]
# The node's bounds against predict() of the same flight (inputs every 40 ms of sim
# time): measured 9e-4 of the upper bound (1.8e-4 at 100 Hz in test_streaming); the
# node integrates by the trapezoid rule over 60 m steps, the batch rows are 48 m
# apart and interpolated here.
NODE_BOUND_RTOL = 2e-3
# Predicted crossing time (diagnostics stamp + 'time to critical') against the batch
# crossing of the same flight: measured 0.0014 s (RK4 forecast at 1 km steps).
TTG_TOL_S = 0.05
# The forecast's path (RK4, ~1 km of altitude a step) against DOP853 (rtol 1e-10) from
# the same state: 0.4 mm and 2 us over the 75 km to apogee, the same at 0.5 and
# 0.25 km steps, i.e. below what the steps change.
FORECAST_PATH_TOL_M = 0.01
FORECAST_PATH_TOL_S = 1e-4
# The forecast's upper bound over predict()'s along the coast drifts from its value at
# the start (where it is the node's own bound, NODE_BOUND_RTOL) by the forecast's
# trapezoid integrals over its ~1 km points, O(step^2): 3.7e-5 at 1 km, 2.0e-5 at 0.5 km
# and at 0.25 km (the rest: predict()'s own rows, 48 m apart).
FORECAST_DRIFT_RTOL = 1e-4


def ns_of(t):
    return int(round(t * 1e9))


def stamp(t_ns):
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


class Rig:
    """The node under test, a driver node, one executor and one context."""

    def __init__(self, overrides=(), args=None, stamped=True):
        self.ctx = Context()
        rclpy.init(context=self.ctx, args=args)
        ov = {'use_sim_time': True}
        if stamped:   # stamped types for every input, so that the test sets every stamp
            ov.update(altitude_msg_type='geometry_msgs/msg/PointStamped',
                      roll_rate_msg_type='sensor_msgs/msg/Imu')
        ov.update(overrides)
        ov = [Parameter(k, value=v) for k, v in ov.items()]
        self.node = PredictorNode(context=self.ctx, parameter_overrides=ov)
        self.drv = rclpy.create_node('test_driver', context=self.ctx)
        d = self.drv
        self.pub_clock = d.create_publisher(Clock, '/clock', 10)
        self.pubs = {}
        self.bounds, self.modal, self.diags, self.forecasts = [], [], [], []
        d.create_subscription(Vector3Stamped, NS + 'yaw_bounds', self.bounds.append, 1000)
        d.create_subscription(Vector3Stamped, NS + 'modal_frequencies', self.modal.append,
                              1000)
        self.confidence = []
        d.create_subscription(Vector3Stamped, NS + 'yaw_bounds_confidence',
                              self.confidence.append, 1000)
        d.create_subscription(Float64MultiArray, NS + 'forecast', self.forecasts.append, 100)
        d.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 100)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(d)
        self.t_ns = 0

    def pub(self, topic, cls):
        key = (topic, cls)
        if key not in self.pubs:
            self.pubs[key] = self.drv.create_publisher(cls, topic, qos_profile_sensor_data)
            self.spin_until(lambda: self.pubs[key].get_subscription_count() > 0)
        return self.pubs[key]

    def spin_until(self, cond, timeout=5.0):
        end = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > end:
                raise AssertionError('timed out waiting')
            self.ex.spin_once(timeout_sec=0.01)

    def spin(self, n=5):
        for _ in range(n):
            self.ex.spin_once(timeout_sec=0.002)

    def clock(self, t_ns):
        self.t_ns = t_ns
        self.pub_clock.publish(Clock(clock=stamp(t_ns)))
        self.spin_until(lambda: self.node.get_clock().now().nanoseconds == t_ns)

    def send(self, topic, value, t_ns, cls=None, wait=True):
        """Publish one input sample stamped t_ns; wait until the node has taken it."""
        cls = cls or {'altitude': PointStamped, 'velocity': Vector3Stamped,
                      'roll_rate': Imu}[topic]
        m = cls()
        if cls is PointStamped:
            m.point.z = value
        elif cls is Vector3Stamped:
            m.vector.x, m.vector.y, m.vector.z = value
        elif cls is TwistStamped:
            m.twist.linear.x, m.twist.linear.y, m.twist.linear.z = value
        elif cls is Imu:
            m.angular_velocity.x = value
        elif cls is Float64:
            m.data = value
        if hasattr(m, 'header'):
            m.header.stamp = stamp(t_ns)
        n0 = self.received()
        self.pub(topic, cls).publish(m)
        if wait:
            self.spin_until(lambda: self.received() > n0)

    def received(self):
        f = self.node.supervisor.fusion
        return (sum(f.accepted.values()) + sum(f.rejected.values())
                + self.node.supervisor.waiting_for_clock)

    def tick(self, flight, i, t_ns=None):
        """
        Send sample i of a flight (stamp t + 1 s) with /clock; wait until it is taken.

        Velocity carries the newest stamp: whichever order the executor takes the three
        in, the update at that stamp has the fresh velocity (altitude and roll rate
        1 ms older, or those of the tick before: the difference is far below the
        tolerances).
        """
        t, h, vx, vy, vz, p = flight.sample(i)
        t_ns = ns_of(t) + 1_000_000_000 if t_ns is None else t_ns
        self.t_ns = t_ns
        n0 = self.received()
        self.pub_clock.publish(Clock(clock=stamp(t_ns)))
        self.send('altitude', h, t_ns - 1_000_000, wait=False)
        self.send('roll_rate', p, t_ns - 1_000_000, wait=False)
        self.send('velocity', (vx, vy, vz), t_ns, wait=False)
        self.spin_until(lambda: self.received() == n0 + 3
                        and self.node.get_clock().now().nanoseconds == t_ns)

    def drain(self):
        """Spin until every output the node published has arrived."""
        self.spin_until(lambda: len(self.bounds) == len(self.modal) == len(self.confidence)
                        == self.node.supervisor.published)

    def status(self):
        return self.diags[-1].status[0]

    def close(self):
        self.node.close()
        self.node.destroy_node()
        self.drv.destroy_node()
        rclpy.shutdown(context=self.ctx)


@pytest.fixture
def rig(request):
    overrides = getattr(request, 'param', ())
    r = Rig(overrides)
    yield r
    r.close()


def values(status):
    return {kv.key: kv.value for kv in status.values}


def all_finite(msgs):
    return all(math.isfinite(m.vector.x) and math.isfinite(m.vector.y)
               and math.isfinite(m.vector.z) for m in msgs)


def fly(rig, flight, start, stop, step=1, settle=True):
    for i in range(start, stop, step):
        rig.tick(flight, i)
    if settle:   # the update of the last tick is out
        rig.spin_until(lambda: rig.node.supervisor.last_estimate is not None
                       and rig.node.supervisor.last_stamp_ns == rig.t_ns)
    rig.drain()


@pytest.fixture(scope='module')
def flight25(default_case, make_flight):
    return make_flight(default_case.path, 25.0, t_end=25.0)


def forecast_of_the_newest_state(rig):
    """
    Spin until a ~/forecast of the node's newest state came; return it and its job.

    No input comes meanwhile, so the supervisor's job now holds that forecast's inputs.
    """
    sup = rig.node.supervisor
    rig.spin_until(lambda: rig.forecasts and sup.last_stamp_ns is not None and
                   forecast_message.parse(rig.forecasts[-1]).t0_ns == sup.last_stamp_ns)
    return forecast_message.parse(rig.forecasts[-1]), sup.forecast_job()


def assert_is_the_forecast_of(msg, job):
    """Assert that a ~/forecast holds the library's forecast of the job; return that."""
    fc = job.run()
    assert tuple(msg.rows) == forecast_message.ROWS_CONF
    for label, row in zip(forecast_message.ROWS_CONF, forecast_message.rows(fc)):
        # The same computation on the same inputs: equal to rounding.
        np.testing.assert_allclose(msg.rows[label], row, rtol=1e-12, atol=0.0, err_msg=label)
    return fc


@pytest.mark.parametrize('rig', [(('forecast_worker', 'inline'), ('forecast_spin', 'decaying'),
                                  ('forecast_roll_decay_time', 2.0))], indirect=True)
def test_forecast_with_decaying_spin(rig, flight25):
    """Forecast with forecast_spin decaying: the roll rate ahead falls as exp(-t / tau)."""
    fly(rig, flight25, 0, 200)
    msg, job = forecast_of_the_newest_state(rig)
    assert (job.spin, job.roll_decay_time) == ('decaying', 2.0)
    fc = assert_is_the_forecast_of(msg, job)
    t0 = fc.path.time[0]
    np.testing.assert_allclose(fc.path.roll_rate,
                               fc.path.roll_rate[0] * np.exp(-(fc.path.time - t0) / 2.0),
                               rtol=1e-9)
    # The spin reaches the bounds: with p/V held they are others.
    held = dataclasses.replace(job, spin='constant_p_over_v', confidence=None).run()
    assert np.max(np.abs(held.upper / fc.upper - 1.0)) > 1e-2


# The paper's Eq. 3, as default_batch (conftest).
@pytest.mark.parametrize('rig', [(('forecast_worker', 'inline'), ('gravity_damping', False))],
                         indirect=True)
def test_flight_bounds_match_predict_and_the_warning_comes_in_time(
        rig, flight25, default_batch):
    """(a) bounds = batch predict() of the same flight; (b) the warning is on time."""
    cols, summary = default_batch
    n = len(flight25)
    fly(rig, flight25, 0, n)
    # Outputs of the velocity-triggered update of each tick (stamp = t + 1 s epoch).
    rows = [(b.header.stamp.sec + b.header.stamp.nanosec * 1e-9 - 1.0, b.vector.x,
             b.vector.y, b.vector.z, m.vector.x, m.vector.y, m.vector.z)
            for b, m in zip(rig.bounds, rig.modal) if b.header.stamp.nanosec % 1_000_000 == 0
            and (b.header.stamp.nanosec // 1_000_000) % 40 == 0]
    assert all_finite(rig.bounds) and all_finite(rig.modal)
    assert all(b.header.stamp == m.header.stamp for b, m in zip(rig.bounds, rig.modal))
    arr = np.array(rows)
    t = arr[:, 0]
    assert len(arr) == n and t[-1] == pytest.approx(flight25.t[-1], abs=1e-6)
    for j, col in ((1, 'yaw_lower_rad'), (2, 'yaw_upper_rad')):
        ref = np.interp(t, cols['time_s'], cols[col])
        up = np.interp(t, cols['time_s'], cols['yaw_upper_rad'])
        err = np.abs(arr[:, j] - ref) / up
        print(f'{col}: max relative error {err.max():.2e}')
        assert err.max() < NODE_BOUND_RTOL, (col, err.max(), t[np.argmax(err)])
    for j, col in ((4, 'nutation_rate_rad_s'), (5, 'precession_rate_rad_s')):
        ref = np.interp(t, cols['time_s'], cols[col])
        assert np.max(np.abs(arr[:, j] - ref) / np.abs(ref)) < NODE_BOUND_RTOL
    # z of the bounds: the forecast peak ahead, never below the current upper bound.
    assert np.all(arr[:, 3] >= arr[:, 2])
    # /diagnostics counts each input against what its stamps say was sent: none lost
    # (the last report came some ticks before the end).
    last = values(rig.diags[-1].status[0])
    for topic in ('altitude', 'velocity', 'roll_rate'):
        got = int(last[f'received {topic}'])
        assert int(last[f'expected {topic} (from the stamps)']) == got > n // 2
        assert float(last[f'largest gap {topic} [s]']) == pytest.approx(1.0 / 25.0, rel=1e-3)
    # The forecast topic: the library's forecast of the node's state, the flown coast
    # ahead and predict()'s bounds along it, and the bounds at bound_confidence outside.
    msg, job = forecast_of_the_newest_state(rig)
    assert_is_the_forecast_of(msg, job)
    rows = msg.rows
    ttg = rows['time_to_go_s']
    assert len(ttg) > 50 and ttg[0] == 0.0 and np.all(np.diff(ttg) > 0)
    t0, s0, h0, v0, g0, p0 = job.state
    coast = BallisticCoast(job.vehicle, job.atmosphere, h0, v0, g0, p0,
                           until_altitude=job.until_altitude)
    s = np.linspace(0.0, coast.s_end, 200001)
    ahead = coast.state(np.interp(ttg, coast.state(s).time, s))
    print(f'forecast path: max |altitude error| '
          f'{np.max(np.abs(rows["altitude_m"] - ahead.altitude)):.2e} m, '
          f'max |time error| {np.max(np.abs(ttg - ahead.time)):.2e} s')
    np.testing.assert_allclose(rows['altitude_m'], ahead.altitude, rtol=0.0,
                               atol=FORECAST_PATH_TOL_M)
    np.testing.assert_allclose(ttg[-1], coast.state(coast.s_end).time, atol=FORECAST_PATH_TOL_S)
    t = msg.t0 - 1.0 + ttg   # flight time (stamps are t + 1 s)
    up = np.interp(t, cols['time_s'], cols['yaw_upper_rad'])
    ratio = rows['yaw_upper_rad'] / up
    drift = np.max(np.abs(ratio - ratio[0]))
    print(f'forecast upper / predict(): {ratio[0] - 1.0:.2e} at the start, drift {drift:.2e}')
    assert abs(ratio[0] - 1.0) < NODE_BOUND_RTOL and drift < FORECAST_DRIFT_RTOL
    lo = np.interp(t, cols['time_s'], cols['yaw_lower_rad'])
    assert np.max(np.abs(rows['yaw_lower_rad'] - lo) / up) < NODE_BOUND_RTOL
    assert np.all(rows['yaw_upper_conf_rad'] >= rows['yaw_upper_rad'])
    assert np.all(rows['yaw_lower_conf_rad'] <= rows['yaw_lower_rad'])
    # ~/yaw_bounds_confidence, stamped like ~/yaw_bounds, outside the nominal bounds.
    assert [c.header.stamp for c in rig.confidence] == [b.header.stamp for b in rig.bounds]
    assert all(c.vector.x <= b.vector.x and c.vector.y > b.vector.y and
               c.vector.z >= c.vector.y for c, b in zip(rig.confidence, rig.bounds))

    # (b) The warning: present before the crossing, with the right time to go.
    t_cross = float(np.interp(summary['critical_altitude_m'], cols['altitude_m'][:1000],
                              cols['time_s'][:1000]))
    warned = []
    for d in rig.diags:
        st = d.status[0]
        assert st.name == STATUS_NAME
        assert isinstance(st.level, bytes)
        t_d = d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 - 1.0
        if 'critical density in' in st.message:
            ttg = float(values(st)['time to critical [s]'])
            warned.append((t_d, ttg, st.level, st.message))
    assert warned, 'no critical-density warning'
    first = warned[0]
    assert first[0] < t_cross - 10.0
    assert first[2] in (DiagnosticStatus.WARN, DiagnosticStatus.ERROR)
    assert 'at 27.6 km: motion diverges above' in first[3]
    errors = [abs(t_d + ttg - t_cross) for t_d, ttg, _, _ in warned]
    print(f'warnings: {len(warned)}, first {t_cross - first[0]:.2f} s ahead, time-to-go '
          f'error max {max(errors):.4f} s')
    assert max(errors) < TTG_TOL_S, max(errors)
    assert all(t_d < t_cross for t_d, _, _, _ in warned)
    # After the crossing: no warning; the divergent regime is a WARN (no alarm fatigue)
    # naming the predicted peak and where it comes.
    late = [d.status[0] for d in rig.diags if d.header.stamp.sec - 1.0 > t_cross + 1.0]
    assert late and all('critical density in' not in st.message for st in late)
    divergent = [st for st in late if values(st)['regime'] == 'divergent']
    assert divergent and all(
        st.level == DiagnosticStatus.WARN and 'divergent regime' in st.message
        and 'predicted peak' in st.message for st in divergent), divergent[-1].message
    v = values(late[-1])
    for key in ('regime', 'density [kg/m^3]', 'critical density [kg/m^3]',
                'critical altitude [m]', 'time to critical [s]', 'wkb delta',
                'pitch natural frequency [rad/s]', 'pitch damping ratio',
                'roll-resonance margin', 'age altitude [s]', 'age velocity [s]',
                'age roll_rate [s]'):
        assert key in v
    assert 0.0 <= float(v['age velocity [s]']) <= 0.05


def test_bad_inputs_are_diagnosed_and_the_node_keeps_working(rig, flight25):
    """(c) NaN, inf, zero/negative speed, out-of-order stamp, a missing topic."""
    fly(rig, flight25, 0, 10)
    node = rig.node
    i = 10

    def check(reason_part, bad):
        nonlocal i
        nb, nd = node.supervisor.published, len(rig.diags)
        t_ns = ns_of(flight25.t[i]) + 1_000_000_000
        rig.clock(t_ns)
        bad(t_ns)
        # The first report naming the refusal (one already on its way when the bad
        # sample was sent may come before it).
        rig.spin_until(lambda: any(reason_part in d.status[0].message
                                   for d in rig.diags[nd:]))
        st = next(d.status[0] for d in rig.diags[nd:] if reason_part in d.status[0].message)
        assert st.level == DiagnosticStatus.ERROR, st.message
        assert 'invalid input' in st.message, st.message
        assert node.supervisor.published == nb   # nothing published from the bad sample
        # The node keeps working.
        i += 1
        rig.tick(flight25, i)
        rig.spin_until(lambda: node.supervisor.published > nb)
        i += 1

    check('altitude: non-finite value nan', lambda t: rig.send('altitude', math.nan, t))
    check('velocity: non-finite', lambda t: rig.send('velocity', (math.inf, 0.0, 1.0), t))
    check('zero speed', lambda t: rig.send('velocity', (0.0, 0.0, 0.0), t))
    f = flight25
    check('negative speed along the path', lambda t: rig.send(
        'velocity', (-float(f.vx[i]), -float(f.vy[i]), -float(f.vz[i])), t))
    check('velocity: out-of-order stamp', lambda t: rig.send(
        'velocity', (float(f.vx[i]), float(f.vy[i]), float(f.vz[i])), t - 500_000_000))
    check('roll_rate: non-finite', lambda t: rig.send('roll_rate', math.inf, t))
    # Bytes that are no Imu (the subscription is raw: the node decodes them itself).
    check('roll_rate: malformed sensor_msgs/msg/Imu', lambda t: rig.pub(
        'roll_rate', Imu).publish(b'\x00\x01\x00\x00\x07\x00\x00\x00'))
    rej = dict(node.supervisor.fusion.rejected)
    assert rej == {('altitude', 'non-finite'): 1, ('velocity', 'non-finite'): 1,
                   ('velocity', 'zero-speed'): 1, ('velocity', 'negative-speed'): 1,
                   ('velocity', 'out-of-order'): 1, ('roll_rate', 'non-finite'): 1}
    v = values(rig.status())
    assert v['rejected velocity zero-speed'] == '1'

    # A missing topic: roll_rate stops. Its age passes stale_timeout (0.5 s): STALE,
    # and nothing is published from the stale data.
    nb = node.supervisor.published
    for j in range(i, i + 25):
        t, h, vx, vy, vz, p = f.sample(j)
        t_ns = ns_of(t) + 1_000_000_000
        rig.clock(t_ns)
        rig.send('velocity', (vx, vy, vz), t_ns)
        rig.send('altitude', h, t_ns)
    published = node.supervisor.published - nb
    assert 0 < published <= 13   # 0.5 s of ticks at 25 Hz, then nothing
    rig.spin_until(lambda: any(d.status[0].level == DiagnosticStatus.STALE
                               for d in rig.diags))
    stale = [d.status[0] for d in rig.diags if d.status[0].level == DiagnosticStatus.STALE]
    assert 'stale input: roll_rate' in stale[-1].message
    assert node.diagnose().level == DiagnosticStatus.STALE
    # It comes back when roll_rate does.
    nb = node.supervisor.published
    rig.tick(f, i + 25)
    rig.spin_until(lambda: node.supervisor.published > nb)
    assert node.diagnose().level != DiagnosticStatus.STALE
    rig.drain()
    assert all_finite(rig.bounds) and all_finite(rig.modal)


def test_before_the_first_clock_nothing_is_used(rig):
    """use_sim_time: now() = 0 until /clock; unstamped inputs wait for it."""
    rig.node.set_parameters([Parameter('altitude_msg_type', value='std_msgs/msg/Float64')])
    rig.send('altitude', 9000.0, 0, cls=Float64)
    assert rig.node.supervisor.waiting_for_clock == 1
    st = rig.node.diagnose()
    assert st.level == DiagnosticStatus.STALE and '/clock' in st.message
    assert rig.node.supervisor.fusion.latest['altitude'] is None
    rig.clock(5_000_000_000)
    rig.send('altitude', 9000.0, 0, cls=Float64)   # stamped with the node clock now
    assert rig.node.supervisor.fusion.latest['altitude'][1] == 9000.0
    assert rig.node.diagnose().message.startswith('waiting for input: velocity, roll_rate')


def _param_client(rig):
    client = AsyncParameterClient(rig.drv, 'yaw_predictor_node')
    rig.spin_until(lambda: client.services_are_ready(), timeout=10.0)
    return client


def _set(rig, client, **kw):
    """Set parameters over the service, atomically; return the list of one result."""
    fut = client.set_parameters_atomically([Parameter(k, value=v) for k, v in kw.items()])
    rig.spin_until(fut.done, timeout=10.0)
    return [fut.result().result]


def test_parameters_accepted_refused_and_applied(rig, flight25, tmp_path):
    """(d) Over the parameter service: accepted, refused with a reason, applied live."""
    node = rig.node
    client = _param_client(rig)
    fly(rig, flight25, 0, 40)
    before = rig.modal[-1].vector.x

    # Refused: a bad atmosphere name, a negative stale_timeout, an unreadable vehicle.
    for kw, part in ((dict(atmosphere='mars'), "'mars' is not one of us76, exponential"),
                     (dict(stale_timeout=-1.0), 'stale_timeout out of range'),
                     (dict(vehicle_file=str(tmp_path / 'none.yaml')), 'cannot read'),
                     (dict(roll_rate_msg_type='std_msgs/msg/Float32'), 'not one of'),
                     (dict(record_path=str(tmp_path / 'no' / 'x.mcap')), 'does not exist')):
        (res,) = _set(rig, client, **kw)
        assert not res.successful and part in res.reason, res.reason
    assert node.get_parameter('atmosphere').value == 'us76'
    assert node.get_parameter('stale_timeout').value == 0.5
    assert node.config['stale_timeout'] == 0.5 and node.supervisor.atmosphere.name == 'us76'
    bad = load_yaml(default_vehicle_path())
    del bad['mass']
    (tmp_path / 'bad.yaml').write_text(yaml.safe_dump(bad))
    (res,) = _set(rig, client, vehicle_file=str(tmp_path / 'bad.yaml'))
    assert not res.successful and 'missing key mass' in res.reason

    # Accepted and applied: a new vehicle file (stiffer static moment: faster nutation).
    data = load_yaml(default_vehicle_path())
    data['name'] = 'stiffer'
    data['aero']['CM_alpha'] = -40.0
    (tmp_path / 'stiff.yaml').write_text(yaml.safe_dump(data))
    (res,) = _set(rig, client, vehicle_file=str(tmp_path / 'stiff.yaml'))
    assert res.successful, res.reason
    sup = node.supervisor
    assert sup.vehicle.name == 'stiffer' and sup.predictor.vehicle is sup.vehicle
    rig.tick(flight25, 40)
    rig.spin_until(lambda: rig.modal[-1].header.stamp.nanosec
                   == (ns_of(flight25.t[40]) + 1_000_000_000) % 1_000_000_000)
    assert rig.modal[-1].vector.x > 1.2 * before
    assert node.diagnose().hardware_id == 'stiffer'

    # Another input type: refused while this process still publishes the old type
    # on that topic (one DDS participant, one type per topic) ...
    (res,) = _set(rig, client, velocity_msg_type='geometry_msgs/msg/TwistStamped')
    assert not res.successful and 'cannot subscribe to velocity' in res.reason
    assert node.config['velocity_msg_type'] == 'geometry_msgs/msg/Vector3Stamped'
    # ... accepted once it does not, and the subscription is re-created.
    rig.drv.destroy_publisher(rig.pubs.pop(('velocity', Vector3Stamped)))
    (res,) = _set(rig, client, velocity_msg_type='geometry_msgs/msg/TwistStamped')
    assert res.successful, res.reason
    t, h, vx, vy, vz, p = flight25.sample(41)
    t_ns = ns_of(t) + 1_000_000_000
    rig.clock(t_ns)
    nb = len(rig.bounds)
    rig.send('velocity', (vx, vy, vz), t_ns, cls=TwistStamped)
    rig.spin_until(lambda: len(rig.bounds) > nb)
    assert rig.bounds[-1].header.stamp == stamp(t_ns)
    assert rig.bounds[-1].header.frame_id == rig.modal[-1].header.frame_id == 'base_link'
    # Accepted: another frame_id (5 bytes longer: the doubles move), on the next outputs.
    (res,) = _set(rig, client, frame_id='rocket_body')
    assert res.successful
    nb, nm = len(rig.bounds), len(rig.modal)
    b0, m0 = rig.bounds[-1].vector, rig.modal[-1].vector
    rig.send('velocity', (vx, vy, vz), t_ns + 500_000, cls=TwistStamped)
    rig.spin_until(lambda: len(rig.bounds) > nb and len(rig.modal) > nm)
    b, m = rig.bounds[-1], rig.modal[-1]
    assert b.header.frame_id == m.header.frame_id == 'rocket_body'
    assert b.header.stamp == stamp(t_ns + 500_000) == m.header.stamp
    # 0.5 ms later the same values nearly: the fields are where they belong.
    for new, old in ((b.vector, b0), (m.vector, m0)):
        np.testing.assert_allclose([new.x, new.y, new.z], [old.x, old.y, old.z], rtol=1e-2)

    # Accepted: the exponential atmosphere with its constants, as one change.
    (res,) = _set(rig, client, atmosphere='exponential', rho0=1.2, scale_height=7000.0)
    assert res.successful and node.supervisor.atmosphere.name == 'exponential'
    assert node.supervisor.predictor.atmosphere.scale_height == 7000.0
    # Accepted: the initial disturbance split, re-fitted at the first sample.
    (res,) = _set(rig, client, initial_nutation_fraction=1.0)
    assert res.successful
    rig.send('altitude', h, t_ns + 1_000_000)
    # No free precession arm: the precession amplitude is the forced response's share.
    assert node.supervisor.predictor.K1 == 0.0
    a_p = node.supervisor.predictor.forced_response()[1]
    assert node.supervisor.last_estimate.precession_amp == pytest.approx(abs(a_p), rel=1e-12)
    # Accepted: gravity's share of the damping, the prediction re-built with it.
    (res,) = _set(rig, client, gravity_damping='yes')
    assert not res.successful and 'BOOL' in res.reason   # rclpy's own type check
    old = node.supervisor.predictor
    (res,) = _set(rig, client, gravity_damping=True)
    assert res.successful and node.supervisor.predictor.gravity_damping
    assert sup.predictor is not old and sup.predictor.samples > 0   # path replayed
    (res,) = _set(rig, client, forecast_rate=0.0, record_path=str(tmp_path / 'r.mcap'))
    assert res.successful and node._forecast_timer is None


def test_params_yaml_matches_the_declared_parameters():
    with open(REPO / 'config' / 'params.yaml', encoding='utf-8') as f:
        data = yaml.safe_load(f)
    ros = data['yaw_predictor_node']['ros__parameters']
    assert ros == params.DEFAULTS
    rig = Rig(stamped=False)
    try:
        node = rig.node
        for spec in params.SPECS:
            (d,) = node.describe_parameters([spec.name])
            assert d.description, spec.name
            if isinstance(spec.default, float):
                assert len(d.floating_point_range) == 1, spec.name
            assert node.get_parameter(spec.name).value == spec.default
    finally:
        rig.close()


def test_params_file_is_read_at_start(tmp_path):
    data = {'yaw_predictor_node': {'ros__parameters': {'stale_timeout': 2.5,
                                                       'atmosphere': 'exponential'}}}
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump(data))
    r = Rig(args=['--ros-args', '--params-file', str(path)])
    try:
        assert r.node.config['stale_timeout'] == 2.5
        assert r.node.supervisor.atmosphere.name == 'exponential'
    finally:
        r.close()


def test_yaw_measured_refits_the_modes(rig, flight25):
    fly(rig, flight25, 0, 20)
    pub = rig.pub('yaw_measured', Vector3Stamped)
    node = rig.node
    for i in range(20, 30):
        rig.tick(flight25, i)
        m = Vector3Stamped()
        m.header.stamp = stamp(rig.t_ns)
        m.vector.x, m.vector.y = 0.001 * math.cos(i), 0.001 * math.sin(i)
        pub.publish(m)
        rig.spin_until(lambda: node.supervisor.stamp_ns['yaw_measured'] == rig.t_ns)
    assert node.supervisor.predictor.fit_source == 'measured'
    assert values(node.diagnose())['fit source'] == 'measured'
    assert node.supervisor.last_estimate.upper < 0.01   # fitted to 1 mrad, not the initial 2 deg


@pytest.mark.parametrize('rig', [(('update_rate', 5.0),)], indirect=True)
def test_update_rate_decouples_updates_from_inputs(rig, flight25):
    """update_rate > 0: a timer (node clock) updates from the latest of each input."""
    fly(rig, flight25, 0, 50, settle=False)   # 2 s of sim time at 25 Hz
    node = rig.node
    assert 8 <= node.supervisor.published <= 12   # 5 Hz, not 25 Hz
    assert node.supervisor.inputs_merged == 0
    # Each output is stamped with the newest input it used: a tick's velocity stamp.
    tick_ns = {ns_of(t) + 1_000_000_000 for t in flight25.t[:50]}
    assert all(b.header.stamp.sec * 10**9 + b.header.stamp.nanosec in tick_ns
               for b in rig.bounds)
    (res,) = node.set_parameters([Parameter('update_rate', value=0.0)])
    assert res.successful and node._update_timer is None
    n = node.supervisor.published
    fly(rig, flight25, 50, 60)
    assert node.supervisor.published >= n + 10


def test_time_jumping_back_restarts_the_prediction(rig, default_case, make_flight):
    """A looping bag or a restarted replay: the node predicts the second pass anew."""
    flight = make_flight(default_case.path, 25.0, t_end=3.0)
    for i in range(len(flight)):
        rig.tick(flight, i)
    rig.drain()
    first = [(m.header.stamp.sec, m.vector.y) for m in rig.bounds]
    n_first = len(first)
    assert n_first > 50
    for i in range(len(flight)):          # the same flight again, from the same stamps
        rig.tick(flight, i)
    rig.drain()
    second = [(m.header.stamp.sec, m.vector.y) for m in rig.bounds[n_first:]]
    assert rig.node.supervisor.flight_restarts == 1
    assert len(second) >= n_first - 2
    # The second pass predicts the same flight: the same bounds at the same stamps.
    a, b = dict(first), dict(second)
    common = [k for k in a if k in b]
    assert common and all(abs(a[k] / b[k] - 1.0) < 1e-9 for k in common)
