# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
End-to-end latency of yaw_predictor_node beside a trivial rclpy echo node.

    .venv/bin/python benchmarks/bench_node_latency.py [--duration 60] [--phases ...]

One run measures, one after the other and with the same publisher and receiver:
- `echo`: a minimal rclpy node (SingleThreadedExecutor) that republishes each input's
  header stamp as a Vector3Stamped;
- `predictor`: yaw_predictor_node (the venv entry point) with the forecast at 10 Hz
  (on its worker thread, the default), and any further `--phases` variants
  (`predictor_process`, `predictor_inline`: the forecast in a child process or in its
  timer callback; `predictor_noforecast`; `predictor_nofreeze`: without gc.freeze;
  `predictor_record`: recording every topic to MCAP with record_path; its p99 against
  `predictor`'s of the same run is issue #4's goal, <= 1.10; `predictor_again`: the
  default node once more, whose ratio to `predictor` shows the spread of no change).
  With --rounds, the phases alternate round by round (each round starting one phase
  further on) and each ratio is also given per round and as the median of those
  (robust to one round disturbed by another job); with predictor_again also against
  both phases of the default node together.

A publisher process flies the embedded default coast in real time: roll rate
(sensor_msgs/Imu) at 1 kHz, velocity (Vector3Stamped) at 100 Hz, altitude
(PointStamped) at 20 Hz, each stamped with the system clock just before publishing,
stamps strictly increasing, so every input is the newest and triggers one update.
This process receives ~/yaw_bounds (or the echo) and takes latency = receive time -
header stamp (the same clock), after a warm-up. Reported per phase: median, p90, p99,
p99.9, max; messages published / taken by the node / published by it / received
(the node's counters come from its /diagnostics); the node's CPU use (utime + stime
from /proc over the wall time of the measurement); the latency in the first and last
tenth of the run (a backlog shows as a rise).
"""

import argparse
from array import array
import json
import math
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

REPO = Path(__file__).resolve().parent.parent
PREDICTOR_ARGS = ['--ros-args', '-p', 'altitude_msg_type:=geometry_msgs/msg/PointStamped',
                  '-p', 'roll_rate_msg_type:=sensor_msgs/msg/Imu',
                  '-p', 'forecast_rate:=10.0', '-p', 'stale_timeout:=1.0']
PHASES = {
    'echo': None,
    'predictor': [],
    'predictor_again': [],   # the same as predictor: an A/A check of the run-to-run spread
    'predictor_process': ['-p', 'forecast_worker:=process'],
    'predictor_inline': ['-p', 'forecast_worker:=inline'],
    'predictor_noforecast': ['-p', 'forecast_rate:=0.0'],
    'predictor_nofreeze': 'env:YAW_PREDICTOR_NO_GC_FREEZE',
    'predictor_record': 'record',   # recording every topic to MCAP (record_path)
}


# -- the echo node ----------------------------------------------------------------------

def run_echo():
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import qos_profile_sensor_data
    from geometry_msgs.msg import PointStamped, Vector3Stamped
    from sensor_msgs.msg import Imu

    rclpy.init()
    node = rclpy.create_node('echo_node')
    pub = node.create_publisher(Vector3Stamped, 'echo_out', 10)
    out = Vector3Stamped()

    def echo(msg):
        out.header.stamp = msg.header.stamp
        pub.publish(out)

    for cls, topic in ((PointStamped, 'altitude'), (Vector3Stamped, 'velocity'),
                       (Imu, 'roll_rate')):
        node.create_subscription(cls, topic, echo, qos_profile_sensor_data)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


# -- the publisher ----------------------------------------------------------------------

def flight_table(duration, rate):
    """Return arrays (altitude, vx, vz, roll_rate) of the default coast at `rate` Hz."""
    import numpy as np

    from yaw_predictor.flight.case import default_case_path, load_case
    case = load_case(default_case_path())
    path = case.path
    s = np.linspace(0.0, path.s_end, 200001)
    st = path.state(s)
    t = np.arange(0.0, min(duration, float(st.time[-1]) - 1.0), 1.0 / rate)
    ss = path.state(np.interp(t, st.time, s))
    return (ss.altitude.tolist(), (ss.speed * np.cos(ss.gamma)).tolist(),
            (ss.speed * np.sin(ss.gamma)).tolist(), ss.roll_rate.tolist())


def wait_for_subscribers(pubs, expect=1, timeout=30.0):
    """Wait until every publisher has `expect` matched subscriptions; exit if they do not."""
    end = time.monotonic() + timeout
    while min(pb.get_subscription_count() for pb in pubs.values()) < expect:
        if time.monotonic() > end:
            sys.exit('publisher: the subscribers did not all match')
        time.sleep(0.02)


def publish_paced(pubs, msgs, every, fill, n, base, stamps=None):
    """
    Publish msgs[topic] every every[topic] ticks of `base` Hz, for n ticks, in real time.

    fill(topic, msg, k) sets the message's values at tick k; the header stamp is the
    system clock just before publishing, strictly increasing (appended to `stamps`
    if given). Returns (counts per topic, ticks started more than 5 ms late, wall s).
    """
    counts = dict.fromkeys(pubs, 0)
    last = late = 0
    t0 = time.perf_counter()
    for k in range(n):
        wait = t0 + k / base - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        elif wait < -0.005:
            late += 1
        for topic, pub in pubs.items():
            if k % every[topic]:
                continue
            m = msgs[topic]
            fill(topic, m, k)
            ns = time.time_ns()
            if ns <= last:
                ns = last + 1
            last = ns
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            pub.publish(m)
            if stamps is not None:
                stamps.append(ns)
            counts[topic] += 1
    return counts, late, time.perf_counter() - t0


def fill_flight(h, vx, vz, p):
    """Return fill(topic, msg, k) for publish_paced: the flight's sample k."""
    def fill(topic, m, k):
        if topic == 'altitude':
            m.point.z = h[k]
        elif topic == 'velocity':
            m.vector.x, m.vector.z = vx[k], vz[k]
        elif topic == 'roll_rate':
            m.angular_velocity.x = p[k]
        else:   # yaw_measured
            m.vector.x, m.vector.y = 1e-3 * (k % 7), 1e-3
    return fill


def run_publisher(args):
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from geometry_msgs.msg import PointStamped, Vector3Stamped
    from sensor_msgs.msg import Imu

    total = args.warmup + args.duration
    base = args.roll_rate
    h, vx, vz, p = flight_table(total + 1.0, base)
    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    classes = {'altitude': PointStamped, 'velocity': Vector3Stamped, 'roll_rate': Imu}
    pubs = {k: node.create_publisher(c, k, qos_profile_sensor_data)
            for k, c in classes.items()}
    wait_for_subscribers(pubs)
    time.sleep(1.0)
    msgs = {k: c() for k, c in classes.items()}
    every = {'altitude': round(base / args.altitude_rate),
             'velocity': round(base / args.velocity_rate), 'roll_rate': 1}
    stamps = array('q')
    n = min(int(total * base), len(h))
    counts, late, wall = publish_paced(pubs, msgs, every, fill_flight(h, vx, vz, p), n, base,
                                       stamps)
    with open(args.stamps_file, 'wb') as f:
        stamps.tofile(f)
    print(json.dumps({'counts': counts, 'wall': wall, 'late_ticks': late}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


# -- the receiver and the phases ----------------------------------------------------------

def _stat(pid):
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return int(fields[1]), (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid):
    """Return (CPU s of the process, CPU s of its child processes now running)."""
    own = _stat(pid)[1]
    kids = 0.0
    for d in os.listdir('/proc'):
        if d.isdigit() and int(d) != pid:
            try:
                ppid, cpu = _stat(int(d))
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                kids += cpu
    return own, kids


def _loadavg():
    with open('/proc/loadavg') as f:
        return float(f.read().split()[0])


def merge(rounds):
    """Combine the results of several rounds of one phase."""
    if len(rounds) == 1:
        return rounds[0]
    lat = sorted(v for r in rounds for v in r['_lat'])
    secs = [r['seconds'] for r in rounds]
    out = dict(rounds[-1])
    out.update({
        '_lat': lat, 'received': len(lat), 'sent': sum(r['sent'] for r in rounds),
        'inputs_without_output': sum(r['inputs_without_output'] for r in rounds),
        'p50_ms': percentile(lat, 50), 'p90_ms': percentile(lat, 90),
        'p99_ms': percentile(lat, 99), 'p999_ms': percentile(lat, 99.9),
        'max_ms': lat[-1] if lat else math.nan,
        'cpu_fraction': sum(r['cpu_fraction'] * t for r, t in zip(rounds, secs)) / sum(secs),
        'cpu_children_fraction': sum(r['cpu_children_fraction'] * t
                                     for r, t in zip(rounds, secs)) / sum(secs),
        'loadavg': tuple(x for r in rounds for x in r['loadavg']),
        'lost_before_node': (None if rounds[0]['lost_before_node'] is None else
                             sum(r['lost_before_node'] for r in rounds)),
        'lost_after_node': (None if rounds[0]['lost_after_node'] is None else
                            sum(r['lost_after_node'] for r in rounds)),
        'rounds': len(rounds),
    })
    return out


def percentile(sorted_vals, q):
    if not sorted_vals:
        return math.nan
    i = min(len(sorted_vals) - 1, max(0, int(math.ceil(q / 100.0 * len(sorted_vals))) - 1))
    return sorted_vals[i]


def run_phase(name, args, tmp):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Vector3Stamped

    env = dict(os.environ)
    extra = PHASES[name]
    if extra == 'record':
        extra = ['-p', f'record_path:={Path(tmp) / (name + ".mcap")}']
    elif isinstance(extra, str):   # 'env:NAME': the default node with NAME=1
        env[extra[4:]] = '1'
        extra = []
    if extra is None:
        cmd = [sys.executable, __file__, '--role', 'echo']
        out_topic = '/echo_out'
    else:
        cmd = [str(REPO / '.venv' / 'bin' / 'yaw_predictor_node')] + PREDICTOR_ARGS + \
            extra + args.node_arg
        out_topic = '/yaw_predictor_node/yaw_bounds'
    load0 = _loadavg()
    node_proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                 text=True, env=env)
    ctx = Context()
    rclpy.init(context=ctx)
    rx = rclpy.create_node('bench_receiver', context=ctx)
    recv_ns, recv_stamp = array('q'), array('q')
    diag = []

    def on_out(m):
        recv_ns.append(time.time_ns())
        recv_stamp.append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)

    rx.create_subscription(Vector3Stamped, out_topic, on_out, 1000)
    rx.create_subscription(DiagnosticArray, '/diagnostics', diag.append, 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(rx)
    end = time.monotonic() + 30.0
    while rx.count_publishers(out_topic) < 1:
        if time.monotonic() > end or node_proc.poll() is not None:
            raise SystemExit(f'{name}: the node did not come up: {node_proc.stderr.read()}')
        ex.spin_once(timeout_sec=0.05)
    stamps_file = os.path.join(tmp, f'{name}.stamps')
    pub_proc = subprocess.Popen(
        [sys.executable, __file__, '--role', 'publisher', '--stamps-file', stamps_file,
         '--duration', str(args.duration), '--warmup', str(args.warmup),
         '--roll-rate', str(args.roll_rate), '--velocity-rate', str(args.velocity_rate),
         '--altitude-rate', str(args.altitude_rate)], stdout=subprocess.PIPE, text=True)
    # Wait for the first output, then for the warm-up to pass; measure the CPU from there.
    cpu0 = wall0 = None
    while pub_proc.poll() is None:
        ex.spin_once(timeout_sec=0.1)
        if cpu0 is None and recv_ns and time.time_ns() - recv_ns[0] > args.warmup * 1e9:
            cpu0, wall0 = cpu_seconds(node_proc.pid), time.monotonic()
    cpu1, wall1 = cpu_seconds(node_proc.pid), time.monotonic()
    info = json.loads(pub_proc.stdout.read().strip().splitlines()[-1])
    # Let the last outputs and a diagnostics message (1 Hz) arrive.
    ndiag = len(diag)
    end = time.monotonic() + 2.5
    while time.monotonic() < end and len(diag) < ndiag + 2:
        ex.spin_once(timeout_sec=0.05)
    node_proc.send_signal(signal.SIGINT)
    try:
        node_proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        node_proc.kill()
    rx.destroy_node()
    rclpy.shutdown(context=ctx)

    sent = array('q')
    with open(stamps_file, 'rb') as f:
        sent.frombytes(f.read())
    t_first = recv_stamp[0] if recv_stamp else 0
    t_meas = t_first + int(args.warmup * 1e9)
    lat = sorted((r - s) * 1e-6 for r, s in zip(recv_ns, recv_stamp) if s >= t_meas)
    series = [(s, (r - s) * 1e-6) for r, s in zip(recv_ns, recv_stamp) if s >= t_meas]
    tenth = max(1, len(series) // 10)
    first10 = sorted(v for _, v in series[:tenth])
    last10 = sorted(v for _, v in series[-tenth:])
    sent_meas = [s for s in sent if s >= t_meas]
    got = set(recv_stamp)
    missing = sum(1 for s in sent_meas if s not in got)
    counters = {}
    if diag:
        counters = {kv.key: kv.value for kv in diag[-1].status[0].values}
    res = {
        'phase': name, 'received': len(lat), 'sent': len(sent_meas), '_lat': lat,
        'loadavg': (load0, _loadavg()), 'seconds': wall1 - wall0 if cpu0 else math.nan,
        'inputs_without_output': missing,
        'p50_ms': percentile(lat, 50), 'p90_ms': percentile(lat, 90),
        'p99_ms': percentile(lat, 99), 'p999_ms': percentile(lat, 99.9),
        'max_ms': lat[-1] if lat else math.nan,
        'first_tenth_p50_ms': percentile(first10, 50),
        'last_tenth_p50_ms': percentile(last10, 50),
        'cpu_fraction': ((cpu1[0] - cpu0[0]) / (wall1 - wall0) if cpu0 is not None
                         else math.nan),
        'cpu_children_fraction': ((cpu1[1] - cpu0[1]) / (wall1 - wall0) if cpu0 is not None
                                  else math.nan),
        'publisher': info, 'node_exit': node_proc.returncode,
        'node_counters': {k: counters[k] for k in (
            'samples', 'outputs published', 'inputs accepted', 'inputs merged',
            'forecasts failed') if k in counters},
    }
    # Where the inputs without an output went (over the whole run, warm-up included):
    # lost before the node (sensor-data QoS keeps 5), merged into the next update
    # (taken when not the newest: a backlog), or lost after it (node -> receiver).
    total_sent = sum(info['counts'].values())
    if 'inputs accepted' in counters:
        res['lost_before_node'] = total_sent - int(counters['inputs accepted'])
        res['lost_after_node'] = int(counters['outputs published']) - len(recv_ns)
    else:
        res['lost_before_node'] = res['lost_after_node'] = None
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--duration', type=float, default=60.0, help='measured seconds')
    ap.add_argument('--warmup', type=float, default=3.0)
    ap.add_argument('--roll-rate', type=float, default=1000.0)
    ap.add_argument('--velocity-rate', type=float, default=100.0)
    ap.add_argument('--altitude-rate', type=float, default=20.0)
    ap.add_argument('--phases', default='echo,predictor',
                    help='comma-separated, of ' + ', '.join(PHASES))
    ap.add_argument('--node-arg', action='append', default=[],
                    help='extra argument for the predictor node (repeatable)')
    ap.add_argument('--rounds', type=int, default=1,
                    help='split the duration into this many rounds of all phases')
    ap.add_argument('--json', help='also write the results here')
    ap.add_argument('--role', choices=('echo', 'publisher'), help=argparse.SUPPRESS)
    ap.add_argument('--stamps-file', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role == 'echo':
        return run_echo()
    if args.role == 'publisher':
        return run_publisher(args)
    if 'ROS_DOMAIN_ID' not in os.environ:
        os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 100)
    phases = [p.strip() for p in args.phases.split(',') if p.strip()]
    for p in phases:
        if p not in PHASES:
            ap.error(f'unknown phase {p!r}')
    per_round = argparse.Namespace(**vars(args))
    per_round.duration = args.duration / args.rounds
    raw = {p: [] for p in phases}
    with tempfile.TemporaryDirectory() as tmp:
        # Rounds alternate the phases, so that a change of the machine's load (other
        # jobs) falls on all of them alike, and each round starts one phase further on
        # (ABC, BCA, CAB...), so that no phase always comes first or after the same one.
        for k in range(args.rounds):
            shift = k % len(phases)
            for p in phases[shift:] + phases[:shift]:
                print(f'-- {p}: round {k + 1}/{args.rounds}, {per_round.duration:g} s '
                      f'measured after {args.warmup:g} s', flush=True)
                raw[p].append(run_phase(p, per_round, tmp))
        results = [merge(raw[p]) for p in phases]
        for p in phases:
            print(f'   {p}: p99 per round ' + ' '.join(f'{r["p99_ms"]:.2f}' for r in raw[p])
                  + ' ms', flush=True)
        for r in results:
            print(f'== {r["phase"]} (load average during the rounds: '
                  f'{", ".join(f"{x:.2f}" for x in r["loadavg"])})', flush=True)
            print(f'   p50 {r["p50_ms"]:.3f} ms  p90 {r["p90_ms"]:.3f}  p99 {r["p99_ms"]:.3f}  '
                  f'p99.9 {r["p999_ms"]:.3f}  max {r["max_ms"]:.2f}  received {r["received"]} '
                  f'of {r["sent"]} sent ({r["inputs_without_output"]} without an output)  '
                  f'cpu {r["cpu_fraction"]:.3f} (+{r["cpu_children_fraction"]:.3f} in '
                  f'child processes)  p50 first/last tenth '
                  f'{r["first_tenth_p50_ms"]:.3f}/{r["last_tenth_p50_ms"]:.3f}', flush=True)
            print(f'   publisher {r["publisher"]}  node {r["node_counters"]}  lost before '
                  f'the node {r["lost_before_node"]}, after it {r["lost_after_node"]}  '
                  f'exit {r["node_exit"]}', flush=True)
    echo = next((r for r in results if r['phase'] == 'echo'), None)
    if echo:
        for r in results:
            if r is echo:
                continue
            print(f'{r["phase"]}: p99 / echo p99 = {r["p99_ms"] / echo["p99_ms"]:.2f} '
                  f'(goal <= 1.5), p50 / echo p50 = {r["p50_ms"] / echo["p50_ms"]:.2f}, '
                  f'cpu {r["cpu_fraction"]:.2f} core + {r["cpu_children_fraction"]:.2f} in '
                  f'its forecast process (goal < 0.5; echo {echo["cpu_fraction"]:.2f}), '
                  f'inputs without output '
                  f'{r["inputs_without_output"]} (echo {echo["inputs_without_output"]})')
    # Issue #4's goal: recording adds at most 10 % to the p99 of the same run.
    plain = next((r for r in results if r['phase'] == 'predictor'), None)
    rec = next((r for r in results if r['phase'] == 'predictor_record'), None)
    # Paired by round (the phases of a round run back to back, under the same load):
    # the median of the per-round ratios is robust to a round disturbed by another job,
    # which the pooled p99 is not. predictor_again measures the spread of no change.
    for other in ('predictor_record', 'predictor_again'):
        if plain and other in raw:
            ratios = sorted(o['p99_ms'] / p['p99_ms'] for o, p in zip(raw[other],
                                                                      raw['predictor']))
            print(f'{other}: p99 / predictor p99 per round '
                  + ' '.join(f'{x:.2f}' for x in ratios)
                  + f', median {statistics.median(ratios):.2f}')
    if plain and rec and 'predictor_again' in raw:
        # Both phases of the default node together are the better estimate of its p99:
        # twice the samples, the same configuration.
        both = merge(raw['predictor'] + raw['predictor_again'])
        ratios = sorted(r['p99_ms'] * 2 / (p['p99_ms'] + a['p99_ms']) for r, p, a in zip(
            raw['predictor_record'], raw['predictor'], raw['predictor_again']))
        print('predictor_record: p99 / the p99 of both phases without recording = '
              f'{rec["p99_ms"] / both["p99_ms"]:.2f} over the run; per round (against '
              'their mean) ' + ' '.join(f'{x:.2f}' for x in ratios)
              + f', median {statistics.median(ratios):.2f}')
    if plain and rec:
        print(f'predictor_record: p99 / predictor p99 = {rec["p99_ms"] / plain["p99_ms"]:.2f} '
              f'(goal <= 1.10), p50 ratio {rec["p50_ms"] / plain["p50_ms"]:.2f}, cpu '
              f'{rec["cpu_fraction"]:.2f} core + {rec["cpu_children_fraction"]:.2f} in its '
              f'writer process (without recording {plain["cpu_fraction"]:.2f})')
    if args.json:
        Path(args.json).write_text(json.dumps(
            [{k: v for k, v in r.items() if k != '_lat'} for r in results], indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
