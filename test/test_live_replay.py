# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Offline replay and live replay (replay --live into the node) give the same bounds.

A simulated flight is written to MCAP; its inputs are played with /clock by the same
player as `yaw-predictor replay --live` into yaw_predictor_node (use_sim_time, in this
process, real DDS), and the node's ~/yaw_bounds are compared at their stamps with the
offline prediction of the same recording. Both start from the node's default initial
disturbance (2 deg on alpha, zero rate): yaw_measured is not played, since the node
re-fits to it continuously while the offline replay fits once in its window.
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

from yaw_predictor.case import case_from_mapping, default_case_path
from yaw_predictor.node.predictor_node import PredictorNode
from yaw_predictor.physics.atmosphere import us76
from yaw_predictor.physics.vehicle import default_vehicle_path, load_vehicle
from yaw_predictor.recording.reader import FlightReader
from yaw_predictor.replay.flight_io import read_flight, write_flight
from yaw_predictor.replay.live import play
from yaw_predictor.replay.offline import predict_flight
from yaw_predictor.simulation import simulate, simulation_config_from_mapping, TopicSeries

# Measured (two runs): median 0.12-0.21 %, 99th percentile 0.19-0.30 % of the upper
# bound. The node fuses the latest altitude and roll rate and stamps unstamped Float64
# inputs with the /clock time at receipt, the offline replay interpolates them at the
# velocity stamps; the node integrates by the trapezoid rule sample by sample.
MEDIAN_RTOL = 5e-3
P99_RTOL = 1e-2


def test_live_replay_matches_offline(tmp_path):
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
    path = write_flight(simulate(case, cfg), tmp_path / 'flight.mcap')
    series, _ = read_flight(path)

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = PredictorNode(context=ctx, parameter_overrides=[
            Parameter('use_sim_time', value=True), Parameter('forecast_rate', value=0.0),
            Parameter('stale_timeout', value=5.0)])
        sink = rclpy.create_node('sink', context=ctx)
        got = []
        sink.create_subscription(Vector3Stamped, '/yaw_predictor_node/yaw_bounds',
                                 got.append, 10000)
        player = rclpy.create_node('player', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(sink)
        spinner = threading.Thread(target=ex.spin, daemon=True)
        spinner.start()
        with FlightReader(path) as reader:
            msgs = [(m.topic, m.type_name, m.data, m.log_time_ns) for m in reader.messages()]
        time.sleep(1.0)   # discovery
        play(player, msgs, rate=4.0)
        time.sleep(1.0)
        ex.shutdown()
        node.close()
        # Destroyed, not left to the garbage collector: a participant left alive
        # matches the next test's publishers in this process (same ROS domain).
        for n in (node, sink, player):
            n.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    assert len(got) > 0.8 * len(series['velocity'].time), len(got)
    t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in got])
    # The disturbance is applied at the first fused sample, which the node reaches a
    # little later than the recording starts (its first /clock): start the offline
    # replay at the node's first update, with the samples the node had then.
    start = {}
    for key, ser in series.items():
        i = np.searchsorted(ser.time, t[0], side='left' if key == 'velocity' else 'right')
        i = i if key == 'velocity' else max(i - 1, 0)
        start[key] = TopicSeries(ser.time[i:], ser.values[i:])
    offline = predict_flight(start, load_vehicle(default_vehicle_path()), us76(),
                             initial_yaw=complex(0.0, math.radians(2.0)))
    assert abs(offline.time[0] - t[0]) < 1e-6
    upper = np.array([m.vector.y for m in got])
    lower = np.array([m.vector.x for m in got])
    assert np.all(np.isfinite(upper)) and np.all(lower <= upper)
    sel = t > offline.time[0] + 1.0
    ref = np.interp(t[sel], offline.time, offline.upper)
    rel = np.abs(upper[sel] / ref - 1.0)
    assert np.median(rel) < MEDIAN_RTOL, np.median(rel)
    assert np.percentile(rel, 99) < P99_RTOL, np.percentile(rel, 99)
