# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Offline replay and live replay (replay --live into the node) give the same bounds.

A simulated flight is written to MCAP; its inputs are played with /clock by the same
player as `yaw-predictor replay --live` into yaw_predictor_node (use_sim_time, in this
process, real DDS), and the node's ~/yaw_bounds are compared at their stamps with the
offline prediction. Both start from the node's default initial disturbance (2 deg on
alpha, zero rate): yaw_measured is not played, since the node re-fits to it
continuously while the offline replay fits once in its window.

The inputs are stamped types (PointStamped altitude, Imu roll rate), as
flight_simulator_node publishes them: std_msgs/Float64 inputs are stamped with the
node's /clock time at receipt, which the player ticks every CLOCK_PERIOD_S of wall time
(CLOCK_PERIOD_S * rate of recording time), too coarse for this comparison.
test_clock_is_throttled_and_follows_the_pace checks the /clock itself.
"""

import math
import threading
import time

from geometry_msgs.msg import Vector3Stamped
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_wait import wait_for_matched

from yaw_predictor.analysis.replay.offline import predict_flight
from yaw_predictor.environment.atmosphere import us76
from yaw_predictor.flight.case import case_from_mapping, default_case_path
from yaw_predictor.flight.simulation import simulate, simulation_config_from_mapping
from yaw_predictor.flight.vehicle import default_vehicle_path, load_vehicle
from yaw_predictor.io import flight_io
from yaw_predictor.io.flight_io import read_flight, write_flight
from yaw_predictor.io.mcap.reader import FlightReader
from yaw_predictor.io.series import TopicSeries
from yaw_predictor.ros.live_replay import CLOCK_PERIOD_S, Player, recorded_types
from yaw_predictor.ros.predictor_node import PredictorNode

# Measured (six runs, gravity's damping on both sides): median 0.067-0.068 %, 99th
# percentile 0.070 % of the upper bound. The node fuses the latest altitude and roll
# rate, the offline replay interpolates them at the velocity stamps; the node
# integrates by the trapezoid rule sample by sample.
MEDIAN_RTOL = 5e-3
P99_RTOL = 1e-2
RATE = 4.0
# The same theory on both sides (the node's default differs); the node's live bounds
# and the offline replay's carry the forced response (docs/curvature.md), both by default.
GRAVITY_DAMPING = True


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _fly(tmp_path, types):
    case = case_from_mapping({
        'vehicle': 'sounding_rocket_9in.yaml', 'atmosphere': {'model': 'us76'},
        'trajectory': {'model': 'ballistic', 'altitude0': 8000.0, 'speed0': 1500.0,
                       'gamma0_deg': 82.0, 'roll_rate0': 18.85},
        'initial_yaw': {'alpha_deg': 2.0}, 'output': {'until_altitude': 40000.0,
                                                      'points': 400}},
        default_case_path().parent)
    cfg = simulation_config_from_mapping({'rates_hz': {'altitude': 20, 'velocity': 50,
                                                       'roll_rate': 100,
                                                       'yaw_measured': 0}})
    return write_flight(simulate(case, cfg), tmp_path / 'flight.mcap', types=types)


def _play_into_node(path, types, record_path):
    """Play the flight into a PredictorNode; return its ~/yaw_bounds messages."""
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        overrides = [Parameter('use_sim_time', value=True),
                     Parameter('forecast_rate', value=0.0),
                     Parameter('stale_timeout', value=5.0),
                     Parameter('record_path', value=str(record_path)),
                     Parameter('gravity_damping', value=GRAVITY_DAMPING)]
        overrides += [Parameter(f'{k}_msg_type', value=v) for k, v in types.items()
                      if k in ('altitude', 'roll_rate')]
        node = PredictorNode(context=ctx, parameter_overrides=overrides)
        sink = rclpy.create_node('sink', context=ctx)
        got = []
        sink.create_subscription(Vector3Stamped, '/yaw_predictor_node/yaw_bounds',
                                 got.append, 10000)
        player_node = rclpy.create_node('player', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(sink)
        spinner = threading.Thread(target=ex.spin, daemon=True)
        spinner.start()
        with FlightReader(path) as reader:
            msgs = [(m.topic, m.data, m.log_time_ns) for m in reader.messages()]
            player = Player(player_node, recorded_types(reader))
        # Matched both ways before the first message: the player's publishers and the
        # node's subscriptions, and the node's ~/yaw_bounds and the sink (a first output
        # lost to discovery would move the start the offline replay is aligned to).
        played = [node._subs[t.lstrip('/')] for t in player.pubs]
        player.wait_for_subscribers(timeout=30.0, ready=lambda: all(
            s.get_publisher_count() > 0 for s in played))
        wait_for_matched(sink.subscriptions, timeout=30.0)
        assert player.play(msgs, rate=RATE) == len(msgs)
        # Until the node has answered the last velocity sample.
        last = max(t for topic, _, t in msgs if topic == '/velocity') * 1e-9
        end = time.monotonic() + 60.0
        while not (got and stamp(got[-1]) >= last - 1e-6):
            assert time.monotonic() < end, (
                f'no answer to the last velocity sample within 60 s: {len(got)} outputs, '
                f'last stamped {stamp(got[-1]) if got else None}, last input {last}')
            time.sleep(0.05)
        ex.shutdown()
        node.close()
        # Destroyed, not left to the garbage collector: a participant left alive
        # matches the next test's publishers in this process (same ROS domain).
        for n in (node, sink, player_node):
            n.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    return got


def test_live_replay_matches_offline(tmp_path):
    types = flight_io.STAMPED_TYPE_OF
    path = _fly(tmp_path, types)
    got = _play_into_node(path, types, tmp_path / 'node.mcap')
    series, _ = read_flight(path)
    # The node took every input up to the last velocity sample (its own recording of
    # what it received: later ones may still be queued when it stops), and the sink
    # every output. It answers once per batch of inputs (input_period of wall time), so
    # how many outputs there are depends on the machine's pace; each is stamped with
    # the newest input it used, in order.
    taken, _ = read_flight(tmp_path / 'node.mcap')
    for key in ('altitude', 'velocity', 'roll_rate'):
        want = series[key].time[series[key].time <= series['velocity'].time[-1]]
        np.testing.assert_array_equal(taken[key].time[:len(want)], want, err_msg=key)
    with FlightReader(tmp_path / 'node.mcap') as reader:
        outputs = sum(m.topic == '/yaw_predictor_node/yaw_bounds' for m in reader.messages())
    assert outputs == len(got) >= 100, (outputs, len(got))
    t = np.array([stamp(m) for m in got])
    assert np.all(np.diff(t) > 0)
    stamps = np.sort(np.concatenate([ser.time for ser in series.values()]))
    i = np.clip(np.searchsorted(stamps, t), 1, len(stamps) - 1)
    off = np.minimum(np.abs(stamps[i] - t), np.abs(stamps[i - 1] - t))
    assert np.max(off) < 1e-6, 'an output stamped with no input stamp'
    # The disturbance is applied at the first fused sample, which the node reaches a
    # little later than the recording starts (its first /clock): start the offline
    # replay at the node's first update, with the samples the node had then.
    start = {}
    for key, ser in series.items():
        i = np.searchsorted(ser.time, t[0], side='left' if key == 'velocity' else 'right')
        i = i if key == 'velocity' else max(i - 1, 0)
        start[key] = TopicSeries(ser.time[i:], ser.values[i:])
    offline = predict_flight(start, load_vehicle(default_vehicle_path()), us76(),
                             initial_yaw=complex(0.0, math.radians(2.0)),
                             gravity_damping=GRAVITY_DAMPING, path_curvature=True)
    assert abs(offline.time[0] - t[0]) < 1e-6
    upper = np.array([m.vector.y for m in got])
    lower = np.array([m.vector.x for m in got])
    assert np.all(np.isfinite(upper)) and np.all(lower <= upper)
    sel = t > offline.time[0] + 1.0
    ref = np.interp(t[sel], offline.time, offline.upper)
    rel = np.abs(upper[sel] / ref - 1.0)
    assert np.median(rel) < MEDIAN_RTOL, np.median(rel)
    assert np.percentile(rel, 99) < P99_RTOL, np.percentile(rel, 99)


def test_clock_is_throttled_and_follows_the_pace():
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    # 1 kHz for 0.5 s, nothing for 1 s, 1 kHz for 0.5 s (recording time), played at 2x.
    t_ns = [1_000_000_000 + k * 1_000_000 for k in range(500)]
    t_ns += [t_ns[-1] + 1_000_000_000 + k * 1_000_000 for k in range(1, 501)]
    msgs = [('/roll_rate', flight_io.encode_float64(float(k)), t) for k, t in
            enumerate(t_ns)]
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        sink = rclpy.create_node('clock_sink', context=ctx)
        clocks, data = [], []
        sink.create_subscription(Clock, '/clock', lambda m: clocks.append(
            m.clock.sec * 1_000_000_000 + m.clock.nanosec), 10000)
        sink.create_subscription(Float64, '/roll_rate', data.append, 10000)
        player_node = rclpy.create_node('player', context=ctx)
        player = Player(player_node, {'/roll_rate': 'std_msgs/msg/Float64'})
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(sink)
        spinner = threading.Thread(target=ex.spin, daemon=True)
        spinner.start()
        # Matched both ways: the first /clock and message are not lost to discovery.
        player.wait_for_subscribers(timeout=30.0)
        wait_for_matched(sink.subscriptions, timeout=30.0)
        wall0 = time.monotonic()
        assert player.play(msgs, rate=2.0) == len(msgs)
        wall = time.monotonic() - wall0
        end = time.monotonic() + 60.0
        while len(data) < len(msgs) or not clocks or clocks[-1] < t_ns[-1]:
            assert time.monotonic() < end, (
                f'{len(data)} of {len(msgs)} messages, last /clock '
                f'{clocks[-1] if clocks else None} (want {t_ns[-1]}) within 60 s')
            time.sleep(0.01)
        ex.shutdown()
        for n in (sink, player_node):
            n.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert len(data) == len(msgs)
    # 2 s of recording at 2x: never ahead of the pace. Behind it only by what a starved
    # publisher loses on a shared machine (1.18 s measured once, with the full suite).
    assert 0.95 < wall < 1.5, wall
    assert len(clocks) <= wall / CLOCK_PERIOD_S + 2, len(clocks)
    assert np.all(np.diff(clocks) > 0)
    assert clocks[0] == t_ns[0] and clocks[-1] == t_ns[-1]
    # The clock keeps to the pace through the 1 s without messages.
    gap = [c for c in clocks if t_ns[499] < c < t_ns[500]]
    assert len(gap) >= 0.5 * (0.5 / CLOCK_PERIOD_S), len(gap)
