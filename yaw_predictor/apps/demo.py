# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
`yaw-predictor demo`: the embedded default end to end, over real DDS.

1. yaw_predictor_node starts as its own process (use_sim_time, recording to MCAP);
2. flight_simulator_node flies the embedded case and, once the node answers and its
   subscriptions have matched, publishes it with /clock, `rate` times faster than real
   time, altitude and roll rate as stamped types (PointStamped, Imu; the node's
   `*_msg_type` set to match);
3. this process shows a live view of the node's outputs and warnings;
4. the node is stopped (SIGINT: the recording is finalised), the recording is
   replayed offline, and the report is written.
DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on a domain id
of its own unless ROS_DOMAIN_ID is set.
"""

import math
import os
from pathlib import Path
import random
import re
import signal
import subprocess
import sys
import tempfile
import time

import yaml

from yaw_predictor.flight.case import default_case_path

DEG = 180.0 / math.pi
STAMPED_INPUTS = {'altitude': 'geometry_msgs/msg/PointStamped',
                  'roll_rate': 'sensor_msgs/msg/Imu'}
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}


def _short_case(path):
    """Write the embedded case cut at 50 km with lighter rates (for --short)."""
    base = yaml.safe_load(default_case_path().read_text())
    base['vehicle'] = str(default_case_path().parent / base['vehicle'])
    base['output']['until_altitude'] = 50000.0
    base['simulation'] = {'rates_hz': {'altitude': 20, 'velocity': 100, 'roll_rate': 200,
                                       'yaw_measured': 100}}
    Path(path).write_text(yaml.safe_dump(base))
    return path


class LiveView:
    """An rclpy node that keeps the newest outputs and prints a status line."""

    def __init__(self, out=sys.stdout):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped, Vector3Stamped
        from rclpy.qos import qos_profile_sensor_data

        self.rclpy = rclpy
        rclpy.init()
        self.node = rclpy.create_node('yaw_predictor_demo_view')
        self.out = out
        self.bounds = self.modal = self.altitude = None
        self.diag = None
        self.count = 0
        self.warnings = []
        self._seen = set()
        self.node.create_subscription(Vector3Stamped, '/yaw_predictor_node/yaw_bounds',
                                      self._on_bounds, 10)
        self.node.create_subscription(Vector3Stamped, '/yaw_predictor_node/modal_frequencies',
                                      self._on_modal, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)
        self.node.create_subscription(PointStamped, '/altitude', self._on_alt,
                                      qos_profile_sensor_data)

    def _on_bounds(self, m):
        self.bounds = m
        self.count += 1

    def _on_modal(self, m):
        self.modal = m

    def _on_alt(self, m):
        self.altitude = m.point.z

    def _on_diag(self, m):
        for st in m.status:
            if st.name.endswith('yaw_predictor: stability'):
                self.diag = st
                level = LEVELS.get(st.level[0] if isinstance(st.level, bytes) else st.level)
                if level not in ('WARN', 'ERROR'):
                    continue
                # Print each kind of condition once when it first appears (the counts
                # and numbers inside a message change with every report).
                for clause in st.message.split('; '):
                    kind = re.split(r'[\d:(]', clause)[0].strip()
                    if kind not in self._seen:
                        self._seen.add(kind)
                        self.warnings.append(clause)
                        self.out.write(f'  {level}: {clause}\n')

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)

    def line(self, wall):
        if self.bounds is None:
            return (f'{wall:5.1f} s  waiting for the predictor (on a first run it compiles its '
                    'engines first: see nodes.log)...')
        b = self.bounds.vector
        t = self.bounds.header.stamp.sec + self.bounds.header.stamp.nanosec * 1e-9
        alt = '' if self.altitude is None else f'alt {self.altitude / 1000:6.2f} km  '
        freq = ''
        if self.modal is not None:
            v = self.modal.vector
            freq = (f'nut {v.x / (2 * math.pi):6.3f} Hz  prec {v.y / (2 * math.pi):7.3f} Hz  '
                    f'dmax {v.z:8.2e}')
        diag = ''
        if self.diag is not None:
            lv = self.diag.level
            diag = '  ' + LEVELS.get(lv[0] if isinstance(lv, bytes) else lv, '?')
            crit = [c for c in self.diag.message.split('; ') if c.startswith('critical')]
            if crit:
                diag += f' ({crit[0]})'
            kv = {v.key: v.value for v in self.diag.values}
            if kv.get('beyond linear theory') == 'yes':
                diag += ' beyond the linear theory'
            elif kv.get('predicted peak beyond linear theory') == 'yes':
                stop = kv.get('linear theory stops ahead at [m]', 'none')
                diag += (' peak beyond the linear theory' + (
                    f' (from {float(stop) / 1000:.1f} km)' if stop != 'none' else ''))
        return (f'{wall:5.1f} s  sim {t:8.2f} s  {alt}yaw [{b.x * DEG:7.4f}, '
                f'{b.y * DEG:7.4f}] deg  peak ahead {b.z * DEG:7.4f} deg  {freq}{diag}')

    def close(self):
        self.node.destroy_node()
        if self.rclpy.ok():
            self.rclpy.shutdown()


def run_demo(out_dir='out/demo', rate=5.0, short=False, quiet=False):
    """Run the demo; returns (exit status, report path, recording path)."""
    from yaw_predictor.analysis.replay.pipeline import replay
    from yaw_predictor.environment.atmosphere import us76
    from yaw_predictor.flight.vehicle import default_vehicle_path, load_vehicle

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    bindir = Path(sys.executable).parent
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(120, 200)))
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
    stamp = time.strftime('%Y%m%d-%H%M%S')
    recording = out / f'flight-{stamp}.mcap'
    tmp = tempfile.TemporaryDirectory()
    case_file = _short_case(Path(tmp.name) / 'short.yaml') if short else default_case_path()
    say = (lambda *a: None) if quiet else print
    say(f'yaw-predictor demo: {"short " if short else ""}flight of the embedded '
        f'representative 9-inch rocket at {rate:g}x real time (ROS_DOMAIN_ID '
        f'{env["ROS_DOMAIN_ID"]})')
    log = open(out / 'nodes.log', 'w', encoding='utf-8')
    # Stamped inputs (the simulator's default types): every sample keeps its own stamp.
    types = [f'{k}_msg_type:={v}' for k, v in STAMPED_INPUTS.items()]
    node = subprocess.Popen(
        [str(bindir / 'yaw_predictor_node'), '--ros-args', '-p', 'use_sim_time:=true',
         '-p', f'record_path:={recording}'] + [a for t in types for a in ('-p', t)],
        env=env, stdout=log, stderr=subprocess.STDOUT)
    view = LiveView(out=sys.stdout if not quiet else open(os.devnull, 'w'))
    sim = None
    status = 0
    t0 = time.monotonic()
    try:
        # The simulator starts the flight once the node answers and its subscriptions
        # have matched (flight_simulator_node's wait_for_node).
        sim = subprocess.Popen(
            [str(bindir / 'flight_simulator_node'), '--ros-args', '-p',
             f'case_file:={case_file}', '-p', f'rate:={rate}']
            + [a for t in types for a in ('-p', t)],
            env=env, stdout=log, stderr=subprocess.STDOUT)
        next_line = 0.0
        while sim.poll() is None:
            view.spin_for(0.1)
            wall = time.monotonic() - t0
            if wall >= next_line and not quiet:
                print(view.line(wall))
                next_line = wall + 1.0
            if wall > 600:
                raise RuntimeError('the simulator did not finish within 10 minutes')
        view.spin_for(0.5)
        if sim.returncode != 0:
            status = 1
            say(f'flight_simulator_node exited with {sim.returncode} (see {out}/nodes.log)')
    except KeyboardInterrupt:
        status = 130
    finally:
        for p in (sim, node):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in (sim, node):
            if p is not None:
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
        view.close()
        log.close()
        tmp.cleanup()
    if status:
        return status, None, recording
    if view.count == 0:
        say(f'no predictions received over DDS (see {out}/nodes.log)')
        return 1, None, recording
    if not recording.exists():
        say(f'no recording at {recording} (see {out}/nodes.log)')
        return 1, None, recording
    say(f'live: {view.count} yaw_bounds messages received; {len(view.warnings)} warnings')
    res = replay(recording, out / 'report', load_vehicle(default_vehicle_path()), us76(),
                 quiet=quiet)
    m = res.metrics

    def fmt(v):
        return 'n/a' if v is None else f'{v:.3f}'
    crit = m.get('critical_altitude_m')
    say(f'replay: coverage {fmt(m.get("coverage"))} (where trusted '
        f'{fmt(m.get("coverage_trusted"))}), upper/peak median '
        f'{fmt(m.get("upper_bound_ratio_median"))}, critical altitude '
        f'{"none" if crit is None else f"{crit / 1000:.1f} km"}')
    beyond = m.get('beyond_theory_from_altitude_m')
    say(f'at confidence {m.get("bound_confidence", 0.95):g}: coverage '
        f'{fmt(m.get("coverage_confidence"))}, upper/peak median '
        f'{fmt(m.get("upper_bound_ratio_median_confidence"))}; model: gravity_damping '
        f'{m.get("gravity_damping")}, path_curvature {m.get("path_curvature")}; beyond '
        'the linear theory from '
        + ('nowhere' if beyond is None else f'{beyond / 1000:.1f} km '
           f'({m["beyond_theory_from_time_s"]:.1f} s)'))
    say('inputs the node received: ' + ', '.join(
        f'{k} {st["received"]}/{st["expected"]} (gap {st["largest_gap_s"] or 0:.3f} s)'
        for k, st in m.get('topics', {}).items()))
    say(f'total {time.monotonic() - t0:.1f} s wall')
    say(f'recording: {recording}\nreport:    {res.report_path}')
    return 0, res.report_path, recording
