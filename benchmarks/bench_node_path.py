# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's input path in process: CPU per input message, without DDS in the loop.

    .venv/bin/python benchmarks/bench_node_path.py [--seconds 20] [--repeat 5]

A PredictorNode (stamped input types, no forecast) takes the CDR bytes of the default
coast's inputs (roll rate Imu 1 kHz, velocity Vector3Stamped 100 Hz, altitude
PointStamped 20 Hz) through its own subscription callbacks, in batches as its drain
timer hands them over (BATCH messages, the outputs of each batch's newest update
published after it). Reported: process CPU time (DDS threads included) per message,
each run on a fresh node, and the median. Far less noisy on a shared machine than the
end-to-end benchmarks (bench_node_inputs.py, bench_node_latency.py), whose rclpy
executor and publisher process dominate.
"""

import argparse
import os
from pathlib import Path
import statistics
import sys
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_node_latency import flight_table  # noqa: E402

BATCH = 6   # messages per 5 ms input_period at these rates (1,120 a second)
EPOCH_NS = 1_000_000_000


def messages(seconds):
    """Return [(topic, CDR bytes)] of the coast in stamp order."""
    from geometry_msgs.msg import PointStamped, Vector3Stamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    h, vx, vz, p = flight_table(seconds + 1.0, 1000.0)
    out = []
    for k in range(min(int(seconds * 1000), len(h))):
        tick = []
        if k % 50 == 0:
            m = PointStamped()
            m.point.z = h[k]
            tick.append(('altitude', m))
        if k % 10 == 0:
            m = Vector3Stamped()
            m.vector.x, m.vector.z = vx[k], vz[k]
            tick.append(('velocity', m))
        m = Imu()
        m.angular_velocity.x = p[k]
        tick.append(('roll_rate', m))
        for topic, m in tick:
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(EPOCH_NS + k * 1_000_000,
                                                                1_000_000_000)
            out.append((topic, serialize_message(m)))
    return out


def run_once(node, msgs):
    """Feed msgs through the node's callbacks in batches; return CPU s per message."""
    cbs = {topic: cb for topic, (cb, _) in node._input_cbs.items()}
    t0 = time.process_time()
    for j in range(0, len(msgs), BATCH):
        node._batch = True
        for topic, data in msgs[j:j + BATCH]:
            cbs[topic](data)
        node._batch = False
        pending, node._unpublished = node._unpublished, None
        if pending is not None:
            node._publish(*pending)
    return (time.process_time() - t0) / len(msgs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--seconds', type=float, default=20.0, help='of the coast')
    ap.add_argument('--repeat', type=int, default=5)
    args = ap.parse_args()
    import rclpy
    from rclpy.parameter import Parameter

    from yaw_predictor.ros.predictor_node import PredictorNode

    msgs = messages(args.seconds)
    overrides = [Parameter(k, value=v) for k, v in (
        ('altitude_msg_type', 'geometry_msgs/msg/PointStamped'),
        ('roll_rate_msg_type', 'sensor_msgs/msg/Imu'), ('forecast_rate', 0.0),
        ('stale_timeout', 1.0))]
    rclpy.init()
    runs = []
    try:
        for _ in range(args.repeat):
            node = PredictorNode(parameter_overrides=overrides)
            try:
                runs.append(run_once(node, msgs) * 1e6)
            finally:
                node.close()
                node.destroy_node()
    finally:
        rclpy.try_shutdown()
    print(f'{len(msgs)} messages ({args.seconds:g} s of the coast), batches of {BATCH}; '
          f'load average {os.getloadavg()[0]:.2f}')
    print('process CPU us/message per run: ' + ' '.join(f'{x:.2f}' for x in runs)
          + f'; median {statistics.median(runs):.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
