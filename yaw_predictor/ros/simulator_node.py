# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
flight_simulator_node: the reference flight of `yaw-predictor simulate`, published live.

It flies the case (yaw_predictor.flight.simulation: ballistic coast over the case's atmosphere,
Mach-dependent coefficients, the linear yaw equation integrated numerically for
yaw_measured), then publishes altitude, velocity, roll_rate and yaw_measured at their
own rates with /clock, `rate` times faster than real time, for a predictor running with
use_sim_time:=true.

Every sample carries its simulated stamp: altitude is a geometry_msgs/PointStamped (z)
and roll_rate a sensor_msgs/Imu (angular_velocity.x) by default, the node's
`altitude_msg_type` / `roll_rate_msg_type` set to match; std_msgs/Float64 remains a
choice (the node then stamps those samples with their receive time).

All publishers exist before the flight starts, and it starts only when the predictor
named by `wait_for_node` has answered a parameter request (its executor is spinning,
with every subscription made) and every topic, /clock included when that node uses sim
time, has a matched subscription. Parameters: case_file ('' = the embedded case), rate,
seed (-1 = the case's), altitude_msg_type, roll_rate_msg_type, wait_for_node ('' = wait
only for a matched subscription on each topic), match_timeout, start_delay.
"""

import sys
import time

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.srv import GetParameters
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python

from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import default_case_path, load_case
from yaw_predictor.flight.simulation import simulate, simulation_config_from_mapping
from yaw_predictor.io import flight_io
from yaw_predictor.io.messages import TOPIC_NAMES
from yaw_predictor.ros.live_replay import MatchTimeout, Player
from yaw_predictor.ros.params import inputs_node_name

TYPE_CHOICES = {'altitude': ('geometry_msgs/msg/PointStamped', 'std_msgs/msg/Float64'),
                'roll_rate': ('sensor_msgs/msg/Imu', 'std_msgs/msg/Float64')}


class FlightSimulatorNode(Node):
    """Declares the parameters, flies the flight and makes the publishers; run() plays."""

    def __init__(self, **kwargs):
        super().__init__('flight_simulator_node', **kwargs)
        self.declare_parameter('case_file', '', ParameterDescriptor(
            description="case YAML; '' = the embedded representative 9-inch rocket",
            read_only=True))
        self.declare_parameter('rate', 1.0, ParameterDescriptor(
            description='playback speed: sim seconds per wall second (0 = as fast as '
                        'possible)', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1000.0)]))
        self.declare_parameter('seed', -1, ParameterDescriptor(
            description="random seed of noise and dropouts; -1 = the case's",
            read_only=True, integer_range=[IntegerRange(from_value=-1, to_value=2**31 - 1)]))
        for key, choices in TYPE_CHOICES.items():
            self.declare_parameter(f'{key}_msg_type', choices[0], ParameterDescriptor(
                description=f'message type of {key}: {" or ".join(choices)} (Float64 '
                            'carries no stamp)', read_only=True))
        self.declare_parameter('wait_for_node', '/yaw_predictor_node', ParameterDescriptor(
            description="the predictor to wait for before the flight ('' = none: wait "
                        'only for a matched subscription on every topic)', read_only=True))
        self.declare_parameter('match_timeout', 60.0, ParameterDescriptor(
            description='s of wall time to wait for the subscribers (0 = for ever); then '
                        'exit with an error', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=3600.0)]))
        self.declare_parameter('start_delay', 0.0, ParameterDescriptor(
            description='s of wall time between the subscribers matching and the first '
                        'message', read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=60.0)]))
        self.types = dict(flight_io.STAMPED_TYPE_OF)
        for key, choices in TYPE_CHOICES.items():
            value = self.get_parameter(f'{key}_msg_type').value
            if value not in choices:
                raise InputError(f'{key}_msg_type: {value!r} is not supported (expected one '
                                 f'of {", ".join(choices)})')
            self.types[key] = value
        path = self.get_parameter('case_file').value or str(default_case_path())
        self.case = load_case(path)
        cfg = simulation_config_from_mapping(self.case.simulation)
        seed = self.get_parameter('seed').value
        if seed >= 0:
            cfg.seed = seed
        self.flight = simulate(self.case, cfg)
        # Every publisher now, before anything waits for subscribers to match them.
        self.player = Player(self, {TOPIC_NAMES[k]: self.types[k]
                                    for k in self.flight.series})
        self.get_logger().info(
            f'flying {self.case.name}: {self.flight.duration_s:.1f} s of coast at '
            f'{self.get_parameter("rate").value:g}x; '
            + ', '.join(f'{k} ({self.types[k]})' for k in self.flight.series))

    def _node_parameters(self, fqn, names, timeout):
        """Return {name: value} from the node's get_parameters service (it is spinning)."""
        client = self.create_client(GetParameters, f'{fqn}/get_parameters')
        try:
            end = None if timeout <= 0 else time.monotonic() + timeout
            while not client.wait_for_service(timeout_sec=0.1):
                if end is not None and time.monotonic() > end:
                    raise MatchTimeout(f'{fqn} did not appear within {timeout:g} s')
            fut = client.call_async(GetParameters.Request(names=list(names)))
            left = None if end is None else max(end - time.monotonic(), 0.1)
            rclpy.spin_until_future_complete(self, fut, timeout_sec=left)
            if not fut.done():
                raise MatchTimeout(f'{fqn} did not answer within {timeout:g} s')
            values = [parameter_value_to_python(v)
                      for v in fut.result().values]
            return dict(zip(names, values)) if len(values) == len(names) else {}
        finally:
            self.destroy_client(client)

    def wait_for_subscribers(self):
        """Wait for the predictor and matched subscriptions (see the module docstring)."""
        fqn = self.get_parameter('wait_for_node').value.strip()
        timeout = self.get_parameter('match_timeout').value
        start = time.monotonic()
        with_clock = False
        topics = {TOPIC_NAMES[k]: k for k in self.flight.series}
        if fqn:
            if not fqn.startswith('/'):
                fqn = '/' + fqn
            # The answer also means that node has seen our publishers: its participant
            # announced them, in order, before this later client's request writer.
            names = ['use_sim_time'] + [f'{k}_msg_type' for k in TYPE_CHOICES]
            got = self._node_parameters(fqn, names, timeout)
            for k in TYPE_CHOICES:
                theirs = got.get(f'{k}_msg_type')
                if theirs and theirs != self.types[k]:
                    raise InputError(f'{fqn} subscribes to {k} as {theirs}, this simulator '
                                     f'publishes {self.types[k]}: set {k}_msg_type of one '
                                     'of them')
            with_clock = bool(got.get('use_sim_time'))
            if not with_clock:
                self.get_logger().warn(f'{fqn} does not use sim time: it will not follow '
                                       '/clock')
            ns, _, name = fqn.rpartition('/')
        left = 0.0 if timeout <= 0 else max(timeout - (time.monotonic() - start), 0.1)

        def matched():
            # Every discovered subscription (the predictor's among them) is matched.
            if fqn:
                # The predictor subscribes from itself or, taking its inputs in batches,
                # from its inputs node (predictor_node.inputs_node_name).
                theirs = set()
                for node in (name, inputs_node_name(name)):
                    try:
                        theirs |= {t for t, _ in self.get_subscriber_names_and_types_by_node(
                            node, ns or '/')}
                    except Exception:  # noqa: B902 - not in this participant's graph yet
                        pass
                if not set(topics) <= theirs:
                    return False
            return all(self.player.pubs[t].get_subscription_count()
                       >= self.count_subscribers(t) for t in topics)
        self.player.wait_for_subscribers(timeout=left, with_clock=with_clock, ready=matched)
        self.get_logger().info(f'subscribers matched after {time.monotonic() - start:.2f} s')

    def run(self):
        """Wait for the subscribers, then publish the whole flight; returns the count."""
        self.wait_for_subscribers()
        time.sleep(self.get_parameter('start_delay').value)
        msgs = ((TOPIC_NAMES[key], data, t)
                for t, key, data in flight_io.flight_records(self.flight, types=self.types))
        return self.player.play(msgs, rate=self.get_parameter('rate').value)


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = FlightSimulatorNode()
        n = node.run()
        node.get_logger().info(f'flight published: {n} messages')
    except InputError as e:
        print(f'flight_simulator_node: error: {e}', file=sys.stderr)
        return 2
    except MatchTimeout as e:
        print(f'flight_simulator_node: error: {e}', file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
