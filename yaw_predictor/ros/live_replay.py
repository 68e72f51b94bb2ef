# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
`yaw-predictor replay FLIGHT --live [--rate R]`: play recorded inputs with /clock.

FLIGHT is any recording io/recordings.py reads: a bare .mcap or .db3 file, or a rosbag2
bag directory (split, MCAP or sqlite3, compressed or not).

Like `ros2 bag play --clock`: the recorded input topics (after --remap) are published
as they were recorded (the CDR bytes unchanged) at their recorded pace divided by R,
with rosgraph_msgs/Clock on /clock, for a node running with use_sim_time:=true.

Every publisher is created before the first message (Player), and playing starts once
each topic has a matched subscription (Player.wait_for_subscribers), so that nothing
is sent before anyone listens. /clock goes out at most every CLOCK_PERIOD_S of wall
time, with the time of the message about to be published (or, while waiting for the
next message, the time the pace has reached), so it never runs ahead of a message not
yet sent and costs a subscriber at most 100 messages a wall second at any rate. Only
the node's input topics are played: its outputs in a recording of the node itself
would otherwise be published twice.
"""

import importlib
import sys
import time

INPUT_TOPICS = ('/altitude', '/velocity', '/roll_rate', '/yaw_measured')
CLOCK_PERIOD_S = 0.01


def message_class(type_name):
    """Return the rclpy message class of 'pkg/msg/Type'."""
    pkg, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


class MatchTimeout(RuntimeError):
    """Raised when subscribers did not match within the time given."""


class Player:
    """The /clock publisher and one publisher per topic ({topic: type name}), up front."""

    def __init__(self, node, types, qos=None):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        self.node = node
        self._clock_msg = Clock
        qos = qos or QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.clock_pub = node.create_publisher(Clock, '/clock', 10)
        self.types = dict(types)
        self.pubs = {topic: node.create_publisher(message_class(t), topic, qos)
                     for topic, t in self.types.items()}

    def unmatched(self, with_clock=True):
        """Return the topics whose publisher has no matched subscription yet."""
        out = [t for t, p in self.pubs.items() if p.get_subscription_count() == 0]
        if with_clock and self.clock_pub.get_subscription_count() == 0:
            out.append('/clock')
        return out

    def wait_for_subscribers(self, timeout=30.0, with_clock=True, ready=None, poll=0.02):
        """
        Wait until every topic (and /clock) has a matched subscription, and ready().

        ready() -> bool is any further condition (spin the node in it if it needs to).
        timeout <= 0 waits for ever; MatchTimeout names what is still missing.
        """
        end = None if timeout <= 0 else time.monotonic() + timeout
        while True:
            missing = self.unmatched(with_clock)
            if not missing and (ready is None or ready()):
                return
            if end is not None and time.monotonic() > end:
                what = (f'no subscriber matched on {", ".join(missing)}' if missing
                        else 'the subscriber was not ready')
                raise MatchTimeout(f'{what} within {timeout:g} s')
            time.sleep(poll)

    def publish_clock(self, t_ns):
        """Publish t_ns (int, ns) on /clock."""
        c = self._clock_msg()
        c.clock.sec, c.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        self.clock_pub.publish(c)

    def play(self, messages, rate=1.0, stop=None, on_publish=None):
        """
        Publish (topic, cdr, log_time_ns) tuples with /clock; returns the count.

        Messages of topics without a publisher are skipped. rate <= 0 publishes as
        fast as possible. stop() -> True ends early.
        """
        first = last_clock = None
        wall0 = next_clock = time.monotonic()
        count = 0
        pubs = self.pubs
        for topic, data, t in messages:
            pub = pubs.get(topic)
            if pub is None:
                continue
            if stop is not None and stop():
                break
            if first is None:
                first = t
                wall0 = time.monotonic()
                self.publish_clock(t)
                last_clock, next_clock = t, wall0 + CLOCK_PERIOD_S
            if rate > 0:
                target = wall0 + (t - first) * 1e-9 / rate
                now = time.monotonic()
                while now < target:
                    if now >= next_clock:
                        # The pace's time, never past this message's.
                        paced = min(first + int((now - wall0) * rate * 1e9), t)
                        if paced > last_clock:
                            self.publish_clock(paced)
                            last_clock = paced
                        next_clock = now + CLOCK_PERIOD_S
                    time.sleep(min(target, next_clock) - now)
                    now = time.monotonic()
            else:
                now = time.monotonic()
            if now >= next_clock and t > last_clock:
                self.publish_clock(t)
                last_clock, next_clock = t, now + CLOCK_PERIOD_S
            pub.publish(data)   # serialized CDR, published as is
            count += 1
            if on_publish is not None:
                on_publish(count, t)
        if last_clock is not None and count and t > last_clock:
            self.publish_clock(t)   # the clock ends at the last message
        return count


def recorded_types(reader, topics=INPUT_TOPICS):
    """Return {topic: type name} of a FlightReader's channels among `topics`."""
    return {ch.topic: ch.type_name for ch in reader.channels.values()
            if topics is None or ch.topic in topics}


def run_live(args):
    """CLI entry: play args.flight at args.rate until done or interrupted."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from yaw_predictor.io.recordings import locate, playback

    # Any form of recording (a bare .mcap or .db3, a bag directory): refused before ROS
    # starts when it cannot be one.
    flight = locate(args.flight)
    rclpy.init()
    node = rclpy.create_node('yaw_predictor_player')
    n = 0
    try:
        with playback(flight, remap=args.remap, topics=INPUT_TOPICS) as source:
            types = source.types
            if not types:
                print('yaw-predictor: error: no input topics in the recording (expected '
                      f'{", ".join(INPUT_TOPICS)})', file=sys.stderr)
                return 2
            player = Player(node, types)
            try:
                player.wait_for_subscribers(timeout=5.0)
            except MatchTimeout as e:
                print(f'waiting: {e} (a node with use_sim_time:=true subscribes to /clock)',
                      file=sys.stderr)
                player.wait_for_subscribers(timeout=0)
            n = player.play(source.messages(), rate=args.rate)
            if not args.quiet:
                print(f'published {n} messages; {source.report.message}')
    except (KeyboardInterrupt, ExternalShutdownException):
        print(f'interrupted after {n} messages', file=sys.stderr)
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
