# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
`yaw-predictor replay FLIGHT.mcap --live [--rate R]`: play recorded inputs with /clock.

Like `ros2 bag play --clock`: the recorded input topics (after --remap) are published
as they were recorded (the CDR bytes unchanged) at their recorded pace divided by R,
with rosgraph_msgs/Clock on /clock at the recorded times (at most every 10 ms of
recording time, and before every message that advances it), for a node running with
use_sim_time:=true. Only the node's input topics are played: its outputs in a recording
of the node itself would otherwise be published twice.
"""

import importlib
import sys
import time

INPUT_TOPICS = ('/altitude', '/velocity', '/roll_rate', '/yaw_measured')
CLOCK_PERIOD_NS = 10_000_000


def message_class(type_name):
    """Return the rclpy message class of 'pkg/msg/Type'."""
    pkg, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def play(node, messages, rate=1.0, topics=INPUT_TOPICS, stop=None, on_publish=None):
    """
    Publish (topic, type_name, cdr, log_time_ns) tuples with /clock; returns the count.

    rate <= 0 publishes as fast as possible. stop() -> True ends early.
    """
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    clock_pub = node.create_publisher(Clock, '/clock', 10)
    pubs = {}
    first = None
    wall0 = time.monotonic()
    last_clock = None
    count = 0
    for topic, type_name, data, t in messages:
        if topics is not None and topic not in topics:
            continue
        if stop is not None and stop():
            break
        if first is None:
            first = t
        if rate > 0:
            delay = (t - first) * 1e-9 / rate - (time.monotonic() - wall0)
            if delay > 0:
                time.sleep(delay)
        if last_clock is None or t - last_clock >= CLOCK_PERIOD_NS or t > last_clock:
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(t, 1_000_000_000)
            clock_pub.publish(c)
            last_clock = t
        pub = pubs.get(topic)
        if pub is None:
            pub = pubs[topic] = node.create_publisher(message_class(type_name), topic, qos)
        pub.publish(data)   # serialized CDR, published as is
        count += 1
        if on_publish is not None:
            on_publish(count, t)
    return count


def run_live(args):
    """CLI entry: play args.flight at args.rate until done or interrupted."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from ..recording.reader import FlightReader

    rclpy.init()
    node = rclpy.create_node('yaw_predictor_player')
    n = 0
    try:
        with FlightReader(args.flight, remap=args.remap) as reader:
            msgs = ((m.topic, m.type_name, m.data, m.log_time_ns) for m in reader.messages())
            # Give subscribers a moment to match before the first message.
            time.sleep(0.5)
            n = play(node, msgs, rate=args.rate)
            if not args.quiet:
                print(f'published {n} messages; {reader.report.message}')
    except (KeyboardInterrupt, ExternalShutdownException):
        print(f'interrupted after {n} messages', file=sys.stderr)
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
