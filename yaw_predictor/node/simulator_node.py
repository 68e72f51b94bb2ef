# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
flight_simulator_node: the reference flight of `yaw-predictor simulate`, published live.

It flies the case (yaw_predictor.simulation: ballistic coast over the case's atmosphere,
Mach-dependent coefficients, the linear yaw equation integrated numerically for
yaw_measured), then publishes altitude, velocity, roll_rate and yaw_measured at their
own rates with /clock, `rate` times faster than real time, for a predictor running with
use_sim_time:=true. Parameters: case_file ('' = the embedded case), rate, seed
(-1 = the case's), start_delay (s of wall time to let subscribers match), exit_when_done.
"""

import sys
import time

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from ..case import default_case_path, load_case
from ..physics.errors import InputError
from ..replay import flight_io
from ..replay.live import play
from ..simulation import simulate, simulation_config_from_mapping


class FlightSimulatorNode(Node):
    """Declares the parameters and flies the flight; publishing happens in run()."""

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
        self.declare_parameter('start_delay', 1.0, ParameterDescriptor(
            description='s of wall time before the first message (subscribers match)',
            read_only=True,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=60.0)]))
        path = self.get_parameter('case_file').value or str(default_case_path())
        self.case = load_case(path)
        cfg = simulation_config_from_mapping(self.case.simulation)
        seed = self.get_parameter('seed').value
        if seed >= 0:
            cfg.seed = seed
        self.flight = simulate(self.case, cfg)
        self.get_logger().info(
            f'flying {self.case.name}: {self.flight.duration_s:.1f} s of coast at '
            f'{self.get_parameter("rate").value:g}x')

    def run(self):
        """Publish the whole flight; returns the number of messages."""
        time.sleep(self.get_parameter('start_delay').value)
        msgs = ((flight_io.TOPIC_NAMES[key], flight_io.TYPE_OF[key], data, t)
                for t, key, data in flight_io.flight_records(self.flight))
        return play(self, msgs, rate=self.get_parameter('rate').value, topics=None)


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
