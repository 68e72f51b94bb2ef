# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
CPU per input message: yaw_predictor_node against plain rclpy subscribers, same run.

    .venv/bin/python benchmarks/bench_node_inputs.py [--duration 15] [--speed 1]

A publisher process sends altitude (PointStamped) at 20 Hz, velocity (Vector3Stamped)
at 100 Hz, roll rate (Imu) at 1 kHz and yaw_measured (Vector3Stamped) at 100 Hz, all
times --speed, from the embedded default coast, stamped with the system clock. At the
same time these subscriber processes take them (sensor-data QoS):
- `plain`: a plain rclpy node, SingleThreadedExecutor, one subscription per topic
  whose callback counts the message (rclpy builds each message object);
- `plain_raw`: the same with raw=True (the bytes, no conversion): what rclpy's
  executor itself costs per message dispatched;
- `poll` (optional): the subscriptions on a node no executor waits on, all drained
  by a timer every --poll-period (take_message until empty): the executor once a period;
- `node`: yaw_predictor_node (the venv entry point, stamped input types, forecast at
  10 Hz on its worker thread).
Reported per subscriber: CPU (utime + stime from /proc, child processes included) over
the measurement window after the warm-up, in cores and in us per message published in
that window, and the messages taken over the whole run against those published (the
node's counts from its /diagnostics 'received <topic>').
"""

import argparse
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_node_latency import (  # noqa: E402
    cpu_seconds, fill_flight, flight_table, publish_paced, wait_for_subscribers)

REPO = Path(__file__).resolve().parent.parent
TOPICS = ('altitude', 'velocity', 'roll_rate', 'yaw_measured')
BASE_RATES = {'altitude': 20.0, 'velocity': 100.0, 'roll_rate': 1000.0,
              'yaw_measured': 100.0}
NODE_VARIANTS = {   # extra arguments of the node's variants
    'node': [],
    'node_noforecast': ['-p', 'forecast_rate:=0.0'],
    'node_percallback': ['-p', 'input_period:=0.0'],
    'node_p10ms': ['-p', 'input_period:=0.01'],
    'node_p20ms': ['-p', 'input_period:=0.02'],
}
NODE_ARGS = ['--ros-args', '-p', 'altitude_msg_type:=geometry_msgs/msg/PointStamped',
             '-p', 'roll_rate_msg_type:=sensor_msgs/msg/Imu', '-p', 'stale_timeout:=1.0']


def _classes():
    from geometry_msgs.msg import PointStamped, Vector3Stamped
    from sensor_msgs.msg import Imu
    return {'altitude': PointStamped, 'velocity': Vector3Stamped, 'roll_rate': Imu,
            'yaw_measured': Vector3Stamped}


def run_plain(raw):
    """Run a plain subscriber of the four topics; print its counts as JSON on SIGINT."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data

    rclpy.init()
    node = rclpy.create_node('plain_raw' if raw else 'plain')
    counts = dict.fromkeys(TOPICS, 0)
    for topic, cls in _classes().items():
        def cb(msg, topic=topic):
            counts[topic] += 1
        node.create_subscription(cls, topic, cb, qos_profile_sensor_data, raw=raw)
    _spin_and_report(node, counts)


def _spin_and_report(node, counts):
    """Spin `node` until interrupted, then print the counts as JSON and shut down."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        print(json.dumps(counts), flush=True)
        node.destroy_node()
        rclpy.try_shutdown()


def run_poll(period):
    """
    Run subscriptions on a node no executor waits on, drained by a timer every `period` s.

    What the executor's dispatch costs shows as the difference to `plain_raw`: here it
    runs 1/period times a second instead of once a message.
    """
    import rclpy
    from rclpy.qos import QoSProfile, qos_profile_sensor_data

    rclpy.init()
    node = rclpy.create_node('poll')
    hidden = rclpy.create_node('poll_inputs')   # never added to an executor
    counts = dict.fromkeys(TOPICS, 0)
    qos = QoSProfile(**{k: getattr(qos_profile_sensor_data, k) for k in
                        ('reliability', 'durability', 'history')}, depth=1000)
    subs = [(t, hidden.create_subscription(c, t, lambda m: None, qos, raw=True))
            for t, c in _classes().items()]

    def drain():
        for topic, sub in subs:
            take = sub.handle.take_message
            with sub.handle:
                while take(sub.msg_type, True) is not None:
                    counts[topic] += 1
    node.create_timer(period, drain)
    _spin_and_report(node, counts)


def run_publisher(args):
    """Publish the four topics at their rates; print the counts as JSON at the end."""
    import rclpy
    from rclpy.qos import qos_profile_sensor_data

    speed = args.speed
    base = BASE_RATES['roll_rate'] * speed
    total = args.warmup + args.duration
    # The flight in real time, sampled at the fastest rate (--speed multiplies rates).
    h, vx, vz, p = flight_table(total + 1.0, base)
    rclpy.init()
    node = rclpy.create_node('bench_inputs_publisher')
    cls = _classes()
    pubs = {t: node.create_publisher(cls[t], t, qos_profile_sensor_data) for t in TOPICS}
    wait_for_subscribers(pubs, args.expect, timeout=60.0)
    msgs = {t: cls[t]() for t in TOPICS}
    every = {t: round(BASE_RATES['roll_rate'] / BASE_RATES[t]) for t in TOPICS}
    if (n_short := int(total * base) - len(h)) > 0:
        print(f'publisher: the coast ends {n_short / base:.1f} s early', file=sys.stderr)
    n = min(int(total * base), len(h))
    print(json.dumps({'start': time.monotonic()}), flush=True)
    counts, _, wall = publish_paced(pubs, msgs, every, fill_flight(h, vx, vz, p), n, base)
    print(json.dumps({'counts': counts, 'wall': wall}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


class DiagnosticsListener:
    """The node's latest 'received <topic>' counters, from /diagnostics."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        rclpy.init()
        self.node = rclpy.create_node('bench_inputs_diag')
        self.latest = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._take, 10)
        self._thread = threading.Thread(target=rclpy.spin, args=(self.node,), daemon=True)
        self._thread.start()

    def _take(self, msg):
        for st in msg.status:
            if st.name == 'yaw_predictor: stability':
                node = {kv.key: kv.value for kv in st.values}.get('node', '')
                self.latest[node] = {kv.key[len('received '):]: int(kv.value)
                                     for kv in st.values if kv.key.startswith('received ')}

    def close(self):
        import rclpy
        rclpy.try_shutdown()
        self._thread.join(timeout=2.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    ap.add_argument('--duration', type=float, default=15.0, help='measured, s')
    ap.add_argument('--warmup', type=float, default=3.0, help='before the measurement, s')
    ap.add_argument('--speed', type=float, default=1.0, help='times the base rates')
    ap.add_argument('--subscribers', default='plain,plain_raw,node')
    ap.add_argument('--role', default='main', help=argparse.SUPPRESS)
    ap.add_argument('--poll-period', type=float, default=0.01,
                    help='the poll subscriber: s between drains')
    ap.add_argument('--expect', type=int, default=1, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == 'publisher':
        return run_publisher(args)
    if args.role in ('plain', 'plain_raw'):
        return run_plain(args.role == 'plain_raw')
    if args.role == 'poll':
        return run_poll(args.poll_period)

    names = [s for s in args.subscribers.split(',') if s]
    procs = {}
    pub = diag = None
    try:
        for name in names:
            if name.startswith('node'):
                cmd = [str(REPO / '.venv' / 'bin' / 'yaw_predictor_node')] + NODE_ARGS
                cmd += NODE_VARIANTS[name] + ['-r', f'__node:=yaw_predictor_{name}']
            else:
                cmd = [sys.executable, __file__, '--role', name, '--poll-period',
                       str(args.poll_period)]
            procs[name] = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True,
                                           stderr=subprocess.DEVNULL)
        diag = DiagnosticsListener() if any(n.startswith('node') for n in procs) else None
        pub = subprocess.Popen([sys.executable, __file__, '--role', 'publisher', '--speed',
                                str(args.speed), '--duration', str(args.duration),
                                '--warmup', str(args.warmup), '--expect', str(len(procs))],
                               stdout=subprocess.PIPE, text=True)
        report(args, procs, pub, diag)
    finally:
        for p in list(procs.values()) + [pub]:
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
        if diag is not None:
            diag.close()


def report(args, procs, pub, diag):
    """Measure the window, stop the subscribers, print the table and the JSON."""
    start = json.loads(pub.stdout.readline())['start']
    time.sleep(max(0.0, start + args.warmup - time.monotonic()))
    cpu0 = {k: sum(cpu_seconds(p.pid)) for k, p in procs.items()}
    w0 = time.monotonic()
    time.sleep(args.duration * 0.95)
    cpu1 = {k: sum(cpu_seconds(p.pid)) for k, p in procs.items()}
    window = time.monotonic() - w0
    published = json.loads(pub.stdout.readline())
    pub.wait()
    time.sleep(2.5)   # a /diagnostics of the node after its last input (1 s period)
    taken = {}
    for name, p in procs.items():
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=20)
        if name.startswith('node'):
            taken[name] = dict(diag.latest.get(f'yaw_predictor_{name}', {}))
        else:
            taken[name] = json.loads(out.strip().splitlines()[-1])
    rate = sum(BASE_RATES.values()) * args.speed
    sent = published['counts']
    print(f'speed {args.speed:g}x: {rate:.0f} messages/s published '
          f'({", ".join(f"{t} {BASE_RATES[t] * args.speed:g} Hz" for t in TOPICS)}); '
          f'window {window:.1f} s; load average {os.getloadavg()[0]:.2f}')
    print(f'{"subscriber":<12} {"cores":>6} {"us/sent":>8} {"us/taken":>9}  '
          'taken/published per topic')
    result = {'speed': args.speed, 'rate': rate, 'published': sent, 'subscribers': {}}
    for name in procs:
        cores = (cpu1[name] - cpu0[name]) / window
        got = taken[name]
        share = sum(got.get(t, 0) for t in TOPICS) / sum(sent.values())
        per_sent = cores / rate * 1e6
        per_taken = per_sent / share if share else float('nan')
        frac = ', '.join(f'{t} {got.get(t, 0)}/{sent[t]}' for t in TOPICS)
        print(f'{name:<12} {cores:6.3f} {per_sent:8.1f} {per_taken:9.1f}  {frac}')
        result['subscribers'][name] = {'cores': cores, 'us_per_message_sent': per_sent,
                                       'us_per_message_taken': per_taken, 'taken': got}
    if 'node' in procs and 'plain' in procs:
        print(f'node / plain CPU: {cpu_ratio(result, "node", "plain"):.2f}')
    print(json.dumps(result))


def cpu_ratio(result, a, b):
    s = result['subscribers']
    return s[a]['cores'] / s[b]['cores'] if s[b]['cores'] else float('nan')


if __name__ == '__main__':
    sys.exit(main())
