# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Validate the installed yaw_predictor_node against RocketPy 6-DOF coasts played live.

For each case in validation/cases/: fly it in RocketPy from its disturbed burnout state
(yaw_predictor.analysis.sixdof.cases), convert the rocket to a vehicle file and the
flight to the node's input topics in stamped types (geometry_msgs/PointStamped altitude,
sensor_msgs/Imu roll rate, Vector3Stamped velocity and yaw_measured; rocketpy_io and
io.flight_io.STAMPED_TYPE_OF), and write both into --out. Then start the installed node
(yaw_predictor_node next to this interpreter) with use_sim_time, that vehicle file, the
stamped input types and its recording on, and play the flight into it with
`yaw-predictor replay FLIGHT --live --rate R` once the node is up: its ~/yaw_bounds
publisher and its subscriptions to every input and /clock are in this script's view of
the ROS graph (a node still starting, or compiling its kernels on a machine's first
run, is waited for, not slept for; the player then waits for its own matches). Started
together instead, the player's first publications can go out before the node's
subscriptions have matched the player and be lost. Once the player is done and the
node has answered the flight's last velocity sample (watched on ~/yaw_bounds by this
script), the node is stopped with SIGINT, which closes its MCAP recording, and the case
is scored from that recording alone.

The truth is RocketPy's noiseless total yaw xi at the yaw_measured samples (the node
is fed the same yaw, with no noise, as yaw_measured). Scoring starts STATIONARY_S after
the node's first output plus one nutation period (the node's ~/modal_frequencies then;
at most MAX_NUTATION_S), and ends at the flight's last yaw sample. Per case:

  coverage     the fraction of |xi| samples inside ~/yaw_bounds_confidence (the band
               at bound_confidence) and inside ~/yaw_bounds (the nominal band), each
               sample against the newest output stamped at or before it; and the same
               at each output's own stamp, with xi interpolated to it
  upper / peak the median, over the local peaks of |xi| (maxima within
               +-PEAK_HALF_WINDOW_S), of the upper bound (newest output at or before
               the peak) over the peak: nominal and at bound_confidence
  forecast     the fraction of (~/forecast, |xi| sample) pairs at least
               FORECAST_AHEAD_S ahead of the forecast's start inside its band at
               bound_confidence (interpolated in time to go); and the median, over the
               forecasts, of the band's peak upper bound within the flight over the
               peak |xi| after the forecast's start
  apogee       whether the RocketPy coast ended at apogee (not at the case's duration)
  messages     the inputs the node recorded as received against those the flight file
               holds (and the player said it sent)

Writes into --out, per case: <case>.mcap (the flight), <case>_vehicle.yaml,
<case>_node.mcap (the node's recording), <case>_node.log and <case>_replay.log;
prints progress lines and a Markdown table of the scores, and writes them as JSON
(--json, default <out>/scores.json). DDS stays on this machine
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), on --domain-id or else the first ROS domain
id that no test session holds (test/ros_domain.py). Exit status 0 when every case was
flown, played and scored; 1, with one line, otherwise.

Needs the RocketPy extra (pip install -r requirements-rocketpy.txt) and `make venv`.

Usage: python validation/validate_node_live.py [--cases NAME ...] [--rate 5]
       [--out DIR] [--json FILE] [--domain-id N]
"""

import argparse
import importlib.util
import json
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

from yaw_predictor.io.flight_io import STAMPED_TYPE_OF  # noqa: E402
from yaw_predictor.prediction.confidence import DEFAULT_CONFIDENCE  # noqa: E402

CASES_DIR = HERE / 'cases'
NODE_EXE, CLI_EXE = 'yaw_predictor_node', 'yaw-predictor'
NS = '/yaw_predictor_node/'
INPUTS = ('/altitude', '/velocity', '/roll_rate', '/yaw_measured')
VECTORS = ('yaw_bounds', 'yaw_bounds_confidence', 'modal_frequencies')

STATIONARY_S = 2.0        # after the first output, before the nutation period
MAX_NUTATION_S = 3.0      # the nutation period used when the node's is longer or unknown
PEAK_HALF_WINDOW_S = 0.5  # a peak is the largest |xi| within +- this
FORECAST_AHEAD_S = 2.0    # forecast points scored from this far ahead of its start
APOGEE_VZ = 5.0           # m/s: a coast ended before its duration this slowly is at apogee

START_TIMEOUT_S = 600.0   # node start (a first start compiles its kernels) and matching
DRAIN_TIMEOUT_S = 60.0    # after the player, for the node's answer to the last sample
STOP_TIMEOUT_S = 120.0    # after SIGINT, for the node to close its recording and exit


class CaseError(RuntimeError):
    """Raised when a case cannot be flown, played or scored."""


def fail(message):
    """Print one error line and return exit status 1."""
    print(f'validate_node_live: error: {message}', file=sys.stderr, flush=True)
    return 1


def case_paths(names):
    """Return the case files of `names` (case names or paths; all cases when empty)."""
    if not names:
        return sorted(CASES_DIR.glob('*.yaml'))
    out = []
    for name in names:
        path = Path(name)
        if not path.is_file():
            path = CASES_DIR / f'{path.name.removesuffix(".yaml")}.yaml'
        if not path.is_file():
            known = ', '.join(p.stem for p in sorted(CASES_DIR.glob('*.yaml')))
            raise CaseError(f'no case {name!r} (cases: {known})')
        out.append(path)
    return out


def rel(path):
    """Return `path` relative to the repository when inside it, for printing."""
    path = Path(path).resolve()
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


# --- RocketPy ---------------------------------------------------------------------

def fly(case_path, out_dir):
    """
    Fly a case in RocketPy; write <case>.mcap and <case>_vehicle.yaml into out_dir.

    Returns a dict: the case name, the files, the truth (stamps in s, complex xi), the
    flight's figures and the messages written per topic.
    """
    import yaml

    from yaw_predictor.analysis.sixdof.cases import load_sixdof_case, run_case
    from yaw_predictor.analysis.sixdof.rocketpy_io import (
        flight_from_rocketpy, vehicle_mapping_from_rocket)
    from yaw_predictor.flight.vehicle import vehicle_from_mapping
    from yaw_predictor.io.flight_io import write_flight
    from yaw_predictor.io.messages import TOPIC_NAMES

    case = load_sixdof_case(case_path)
    t0 = time.perf_counter()
    flight, rocket, _ = run_case(case)
    run_s = time.perf_counter() - t0
    mapping = vehicle_mapping_from_rocket(rocket, name=case.name)
    vehicle_from_mapping(mapping, source=case.name)   # the node would refuse a bad one
    vehicle_path = out_dir / f'{case.name}_vehicle.yaml'
    with open(vehicle_path, 'w') as f:
        yaml.safe_dump(mapping, f, sort_keys=False)
    sim = flight_from_rocketpy(flight)
    flight_path = out_dir / f'{case.name}.mcap'
    flight_path.unlink(missing_ok=True)   # the writer never overwrites: it renames
    flight_path = Path(write_flight(sim, flight_path, types=STAMPED_TYPE_OF))
    sol = np.asarray(flight.solution)
    t_first, t_last = float(sol[0, 0]), float(sol[-1, 0])
    max_time = t_first + float(case.data['flight']['duration_s'])
    start = sim.config.start_stamp_s
    return {
        'name': case.name, 'flight_path': flight_path, 'vehicle_path': vehicle_path,
        'truth_t': sim.truth_time + start, 'truth_xi': sim.truth_xi,
        'last_velocity_stamp': float(sim.series['velocity'].time[-1] + start),
        'sent': {TOPIC_NAMES[k]: int(len(s.time)) for k, s in sim.series.items()},
        'flight': {
            'rocketpy_run_s': run_s, 'coast_s': t_last - t_first,
            'altitude_range_m': [float(sol[0, 3]), float(sol[:, 3].max())],
            'vz_end': float(sol[-1, 6]),
            'reached_apogee': bool(t_last < max_time - 1e-6
                                   and abs(sol[-1, 6]) < APOGEE_VZ)}}


# --- the node, played live ------------------------------------------------------

class OutputWatch:
    """A subscription to the node's ~/yaw_bounds: the newest output stamp, spun apart."""

    def __init__(self):
        """Subscribe in a new context and start spinning it in a daemon thread."""
        from geometry_msgs.msg import Vector3Stamped
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('validate_node_live_watch', context=self.context)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.sub = self.node.create_subscription(Vector3Stamped, NS + 'yaw_bounds',
                                                 self._on_bounds, qos)
        self.latest, self.count = None, 0
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def _on_bounds(self, msg):
        self.latest = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.count += 1

    def node_up(self):
        """Return True once the node's ~/yaw_bounds and its subscriptions are in view."""
        return (self.sub.get_publisher_count() > 0
                and all(self.node.count_subscribers(t) > 0 for t in INPUTS + ('/clock',)))

    def reset(self):
        """Forget the outputs seen so far (before a new node starts)."""
        self.latest, self.count = None, 0

    def close(self):
        """Stop spinning and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def recording_path(log_path, requested):
    """Return the node's recording as its log names it (the requested path if not)."""
    text = log_path.read_text(errors='replace') if log_path.exists() else ''
    found = re.findall(r'recording to (\S+)', text)
    return Path(found[-1]) if found else requested


def log_tail(path, lines=3):
    """Return the last lines of a log file on one line, for an error message."""
    text = path.read_text(errors='replace').strip() if path.exists() else ''
    return ' | '.join(text.splitlines()[-lines:]) or '(empty)'


def stop(proc, sig=signal.SIGKILL):
    """Send `sig` to one of our own child processes if it still runs, and reap it."""
    if proc is not None and proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def play_live(fl, out_dir, rate, watch, env):
    """
    Start the node, play the flight into it live, stop it; return what happened.

    The player is started once the node is up (OutputWatch.node_up) and waits for its
    own matches (replay --live); both processes are watched, and whichever fails ends
    the case.
    """
    bin_dir = Path(sys.executable).parent
    name = fl['name']
    record = out_dir / f'{name}_node.mcap'
    record.unlink(missing_ok=True)   # the recorder never overwrites: it renames
    node_log, replay_log = out_dir / f'{name}_node.log', out_dir / f'{name}_replay.log'
    node_cmd = [str(bin_dir / NODE_EXE), '--ros-args',
                '-p', 'use_sim_time:=true',
                '-p', f'vehicle_file:={fl["vehicle_path"]}',
                '-p', f'record_path:={record}',
                '-p', f'altitude_msg_type:={STAMPED_TYPE_OF["altitude"]}',
                '-p', f'roll_rate_msg_type:={STAMPED_TYPE_OF["roll_rate"]}']
    replay_cmd = [str(bin_dir / CLI_EXE), 'replay', str(fl['flight_path']), '--live',
                  '--rate', f'{rate:g}']
    watch.reset()
    node = replay = None
    try:
        with open(node_log, 'w') as nlog, open(replay_log, 'w') as rlog:
            t0 = time.monotonic()
            node = subprocess.Popen(node_cmd, env=env, stdout=nlog, stderr=subprocess.STDOUT)
            print(f'  node started (pid {node.pid}), waiting for its subscriptions',
                  flush=True)
            while not watch.node_up():
                if node.poll() is not None:
                    raise CaseError(f'the node exited ({node.returncode}) while starting: '
                                    f'{log_tail(node_log)}')
                if time.monotonic() > t0 + START_TIMEOUT_S:
                    raise CaseError(f'the node was not up within {START_TIMEOUT_S:g} s: '
                                    f'{log_tail(node_log)}')
                time.sleep(0.02)
            up_s = time.monotonic() - t0
            replay = subprocess.Popen(replay_cmd, env=env, stdout=rlog,
                                      stderr=subprocess.STDOUT)
            print(f'  node up after {up_s:.1f} s; replay --live --rate {rate:g} started '
                  f'(pid {replay.pid})', flush=True)
            t1 = time.monotonic()
            limit = t1 + START_TIMEOUT_S + 3.0 * fl['flight']['coast_s'] / rate
            while replay.poll() is None:
                if node.poll() is not None:
                    raise CaseError(f'the node exited ({node.returncode}) during the replay: '
                                    f'{log_tail(node_log)}')
                if time.monotonic() > limit:
                    raise CaseError(f'the replay did not end within {limit - t1:.0f} s: '
                                    f'{log_tail(replay_log)}')
                time.sleep(0.1)
            play_s = time.monotonic() - t1
            if replay.returncode != 0:
                raise CaseError(f'replay exited {replay.returncode}: {log_tail(replay_log)}')
            m = re.search(r'published (\d+) messages', replay_log.read_text(errors='replace'))
            published = int(m.group(1)) if m else None
            print(f'  replay done: published {published} messages in {play_s:.1f} s',
                  flush=True)
            # The node answers once an input batch: wait for the answer to the last sample.
            end = time.monotonic() + DRAIN_TIMEOUT_S
            last = fl['last_velocity_stamp'] - 1e-6
            while not (watch.latest is not None and watch.latest >= last):
                if node.poll() is not None:
                    raise CaseError(f'the node exited ({node.returncode}) after the replay: '
                                    f'{log_tail(node_log)}')
                if time.monotonic() > end:
                    break
                time.sleep(0.05)
            answered = watch.latest is not None and watch.latest >= last
            print(f'  node {"answered" if answered else "did NOT answer"} the last velocity '
                  f'sample (newest ~/yaw_bounds stamp {watch.latest}, '
                  f'{watch.count} seen)', flush=True)
            node.send_signal(signal.SIGINT)
            try:
                rc = node.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                raise CaseError(f'the node did not exit within {STOP_TIMEOUT_S:g} s of '
                                f'SIGINT: {log_tail(node_log)}') from None
            print(f'  node stopped by SIGINT: exit status {rc}', flush=True)
            if rc != 0:
                raise CaseError(f'the node exited {rc} on SIGINT: {log_tail(node_log)}')
    finally:
        stop(replay)
        stop(node)
    path = recording_path(node_log, record)
    if not path.is_file():
        raise CaseError(f'no recording at {path}: {log_tail(node_log)}')
    warnings = [ln for ln in node_log.read_text(errors='replace').splitlines()
                if '[WARN]' in ln or '[ERROR]' in ln]
    return {'recording': path, 'published': published, 'answered_last_input': answered,
            'up_s': up_s, 'play_s': play_s, 'node_warnings': warnings}


# --- scoring --------------------------------------------------------------------

def read_recording(path):
    """
    Read the node's outputs and its received-input counts from its MCAP recording.

    Returns ({output name: rows (stamp s, x, y, z) in stamp order}, [(t0, {row label:
    values})] of ~/forecast, {input topic: messages received}, the last /diagnostics
    status as (level, message) or None).
    """
    from rosbags.highlevel import AnyReader

    from yaw_predictor.io import forecast_message

    vectors = {name: [] for name in VECTORS}
    forecasts, diag = [], None
    with AnyReader([Path(path)]) as reader:
        received = {t: 0 for t in INPUTS}
        for c in reader.connections:
            if c.topic in received:
                received[c.topic] += c.msgcount
        wanted = [c for c in reader.connections
                  if c.topic.startswith(NS) or c.topic == '/diagnostics']
        for conn, _, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, conn.msgtype)
            name = conn.topic[len(NS):]
            if name in vectors:
                st = msg.header.stamp
                vectors[name].append((st.sec + st.nanosec * 1e-9, msg.vector.x,
                                      msg.vector.y, msg.vector.z))
            elif name == 'forecast':
                fc = forecast_message.parse(msg)
                forecasts.append((fc.t0, fc.rows))
            elif conn.topic == '/diagnostics' and msg.status:
                diag = (int(msg.status[0].level), msg.status[0].message)
    out = {}
    for name, rows in vectors.items():
        a = np.array(rows, dtype=float).reshape(-1, 4)
        out[name] = a[np.argsort(a[:, 0], kind='stable')]
    forecasts.sort(key=lambda f: f[0])
    return out, forecasts, received, diag


def newest_at_or_before(stamps, t):
    """Return the index of the newest stamp <= each t (-1 where there is none)."""
    return np.searchsorted(stamps, t, side='right') - 1


def local_peaks(t, a, half=PEAK_HALF_WINDOW_S):
    """Return the indices j where a[j] is the largest of a within t[j] +- half."""
    lo = np.searchsorted(t, t - half, side='left')
    hi = np.searchsorted(t, t + half, side='right')
    return np.array([j for j in range(len(t)) if a[j] == a[lo[j]:hi[j]].max()], dtype=int)


def band_coverage(bounds, tt, xs):
    """Return the fraction of (tt, xs) inside the band of the newest output at or before."""
    i = newest_at_or_before(bounds[:, 0], tt)
    ok = i >= 0
    i = i[ok]
    return float(np.mean((xs[ok] >= bounds[i, 1]) & (xs[ok] <= bounds[i, 2])))


def coverage_at_outputs(bounds, tt, xi, t_start, t_end):
    """Return the fraction of outputs in [t_start, t_end] whose band holds xi at its stamp."""
    w = (bounds[:, 0] >= t_start) & (bounds[:, 0] <= t_end)
    b = bounds[w]
    xo = np.abs(np.interp(b[:, 0], tt, xi.real) + 1j * np.interp(b[:, 0], tt, xi.imag))
    return float(np.mean((xo >= b[:, 1]) & (xo <= b[:, 2]))), int(w.sum())


def forecast_scores(forecasts, tt, mag, t_start, t_end):
    """
    Score each ~/forecast started at or after t_start against |xi| (module docstring).

    Returns the coverage of its band at bound_confidence FORECAST_AHEAD_S or more ahead,
    the pairs scored, the misses below and above, and the median peak ratio.
    """
    hit = pairs = below = above = 0
    ratios = []
    for t0, rows in forecasts:
        if t0 < t_start:
            continue
        ttg = rows['time_to_go_s']
        o = np.argsort(ttg)
        ttg, lc, uc = ttg[o], rows['yaw_lower_conf_rad'][o], rows['yaw_upper_conf_rad'][o]
        dt = tt - t0
        m = (dt >= FORECAST_AHEAD_S) & (dt <= ttg[-1])
        if m.any():
            lo, up, x = np.interp(dt[m], ttg, lc), np.interp(dt[m], ttg, uc), mag[m]
            hit += int(np.sum((x >= lo) & (x <= up)))
            pairs += int(m.sum())
            below += int(np.sum(x < lo))
            above += int(np.sum(x > up))
        rest = tt > t0
        within = t0 + ttg <= t_end
        if rest.sum() >= 2 and within.any():
            ratios.append(float(uc[within].max() / mag[rest].max()))
    return {'fc_coverage': hit / pairs if pairs else math.nan, 'fc_pairs': pairs,
            'fc_below_lower': below, 'fc_above_upper': above,
            'fc_peak_ratio_median': float(np.median(ratios)) if ratios else math.nan,
            'fc_peak_ratio_min': float(np.min(ratios)) if ratios else math.nan,
            'fc_scored': len(ratios)}


def score(fl, recording):
    """Score the node's recording against the case's RocketPy yaw (module docstring)."""
    vec, forecasts, received, diag = read_recording(recording)
    yb, yc, mf = vec['yaw_bounds'], vec['yaw_bounds_confidence'], vec['modal_frequencies']
    if not len(yb) or not len(yc):
        raise CaseError(f'{recording}: no ~/yaw_bounds or ~/yaw_bounds_confidence recorded')
    tt, xi = fl['truth_t'], fl['truth_xi']
    mag = np.abs(xi)
    t_first = float(yb[0, 0])
    t_nut = MAX_NUTATION_S
    if len(mf):
        j = min(int(np.searchsorted(mf[:, 0], t_first + STATIONARY_S)), len(mf) - 1)
        wn = abs(mf[j, 1])
        if wn > 0 and math.isfinite(wn):
            t_nut = min(2 * math.pi / wn, MAX_NUTATION_S)
    t_start, t_end = t_first + STATIONARY_S + t_nut, float(tt[-1])
    sel = tt >= t_start
    res = {'t_first_output': t_first, 'nutation_period_s': t_nut, 'scored_from': t_start,
           'scored_to': t_end, 'samples_scored': int(sel.sum()), 'outputs': int(len(yb)),
           'forecasts': len(forecasts)}
    peaks = local_peaks(tt, mag)
    peaks = peaks[tt[peaks] >= t_start]
    res['peaks'] = int(len(peaks))
    for key, b in (('conf', yc), ('nominal', yb)):
        res[f'cov_{key}'] = band_coverage(b, tt[sel], mag[sel])
        res[f'cov_{key}_at_output'], res['outputs_scored'] = coverage_at_outputs(
            b, tt, xi, t_start, t_end)
        i = newest_at_or_before(b[:, 0], tt[peaks])
        r = b[i[i >= 0], 2] / mag[peaks][i >= 0]
        res[f'up_over_peak_{key}_median'] = float(np.median(r)) if len(r) else math.nan
        res[f'up_over_peak_{key}_min'] = float(np.min(r)) if len(r) else math.nan
    res.update(forecast_scores(forecasts, tt, mag, t_start, t_end))
    res['received'] = received
    res['diagnostics_last'] = None if diag is None else {'level': diag[0],
                                                         'message': diag[1]}
    return res


# --- one case, the table, main --------------------------------------------------

def run_one(path, out_dir, rate, watch, env):
    """Fly, play and score one case; return its JSON record (CaseError on failure)."""
    try:
        fl = fly(path, out_dir)
    except CaseError:
        raise
    except Exception as e:   # RocketPy or the conversion: the case, not the script
        raise CaseError(f'RocketPy flight failed: {type(e).__name__}: {e}') from e
    f = fl['flight']
    print(f'  RocketPy: {f["coast_s"]:.1f} s coast, altitude {f["altitude_range_m"][0]:.0f}-'
          f'{f["altitude_range_m"][1]:.0f} m, '
          f'{"apogee reached" if f["reached_apogee"] else "ended before apogee"} '
          f'({f["rocketpy_run_s"]:.1f} s)', flush=True)
    print(f'  wrote {rel(fl["flight_path"])} ({sum(fl["sent"].values())} messages), '
          f'{rel(fl["vehicle_path"])}', flush=True)
    live = play_live(fl, out_dir, rate, watch, env)
    for line in live['node_warnings']:
        print(f'  node: {line.strip()}', flush=True)
    res = score(fl, live['recording'])
    sent, got = sum(fl['sent'].values()), sum(res['received'].values())
    print(f'  scored {rel(live["recording"])}: {res["outputs"]} outputs, {res["forecasts"]} '
          f'forecasts, {got} of {sent} inputs received', flush=True)
    return {'flight': f, 'files': {k: str(fl[k]) for k in ('flight_path', 'vehicle_path')}
            | {'recording': str(live['recording'])},
            'sent': fl['sent'], 'published': live['published'],
            'answered_last_input': live['answered_last_input'], 'node_up_s': live['up_s'],
            'play_s': live['play_s'],
            'node_warnings': live['node_warnings'], **res}


def table(results):
    """Tabulate the cases' scores (Markdown; one column a case)."""
    p = f'{DEFAULT_CONFIDENCE:g}'

    def pct(key):
        return lambda r: f'{r[key]:.1%}'

    def num(key):
        return lambda r: f'{r[key]:.3f}'
    rows = [
        (f'coverage, band at {p} (newest output)', pct('cov_conf')),
        ('coverage, nominal band (newest output)', pct('cov_nominal')),
        (f'coverage, band at {p} (at output stamps)', pct('cov_conf_at_output')),
        ('coverage, nominal band (at output stamps)', pct('cov_nominal_at_output')),
        ('upper / peak, nominal, median', num('up_over_peak_nominal_median')),
        (f'upper / peak at {p}, median', num('up_over_peak_conf_median')),
        ('peaks scored', lambda r: f'{r["peaks"]}'),
        (f'forecast band at {p}, >= {FORECAST_AHEAD_S:g} s ahead: coverage',
         pct('fc_coverage')),
        ('forecast peak / measured peak, median', num('fc_peak_ratio_median')),
        ('coast reached apogee', lambda r: 'yes' if r['flight']['reached_apogee'] else 'no'),
        ('inputs received / sent', lambda r: f'{sum(r["received"].values())} / '
         f'{sum(r["sent"].values())}'),
    ]
    names = list(results)
    lines = ['| | ' + ' | '.join(names) + ' |', '|' + '---|' * (len(names) + 1)]
    for label, fmt in rows:
        lines.append(f'| {label} | ' + ' | '.join(fmt(results[n]) for n in names) + ' |')
    return '\n'.join(lines)


def ros_environment(domain_id):
    """Return (environment for the processes, domain lease or None) on a free domain."""
    lease = None
    if domain_id is None:
        sys.path.insert(0, str(ROOT / 'test'))
        from ros_domain import allocate
        lease = allocate()   # held until this process exits
        domain_id = lease.id
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return dict(os.environ), lease


def main(argv=None):
    """Run the validation (module docstring); return the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--cases', nargs='*', default=[], metavar='NAME',
                    help='case names (validation/cases/NAME.yaml) or files; default all')
    ap.add_argument('--rate', type=float, default=5.0, help='live playback rate factor')
    ap.add_argument('--out', type=Path, default=ROOT / 'out' / 'validation_live',
                    help='directory for the flights, vehicles, recordings and logs')
    ap.add_argument('--json', type=Path, default=None,
                    help='write the scores as JSON here (default: OUT/scores.json)')
    ap.add_argument('--domain-id', type=int, default=None,
                    help='ROS_DOMAIN_ID (default: the first id no test session holds)')
    args = ap.parse_args(argv)
    if importlib.util.find_spec('rocketpy') is None:
        return fail('RocketPy is not installed: install requirements-rocketpy.txt '
                    f'({Path(sys.executable).parent / "pip"} install -r '
                    'requirements-rocketpy.txt)')
    missing = [e for e in (NODE_EXE, CLI_EXE) if not (Path(sys.executable).parent / e).exists()]
    if missing:
        return fail(f'{", ".join(missing)} not next to {sys.executable} (run make venv)')
    if args.rate <= 0:
        return fail('--rate must be positive')
    try:
        paths = case_paths(args.cases)
    except CaseError as e:
        return fail(str(e))
    if not paths:
        return fail(f'no cases in {CASES_DIR}')
    args.out.mkdir(parents=True, exist_ok=True)
    json_path = args.json or args.out / 'scores.json'
    env, lease = ros_environment(args.domain_id)
    print(f'{len(paths)} case(s), live at rate {args.rate:g}, ROS_DOMAIN_ID '
          f'{env["ROS_DOMAIN_ID"]}, output in {rel(args.out)}', flush=True)
    t_all = time.monotonic()
    watch = OutputWatch()
    results, errors = {}, {}
    try:
        for k, path in enumerate(paths, 1):
            print(f'[{k}/{len(paths)}] {path.stem}', flush=True)
            t0 = time.monotonic()
            try:
                results[path.stem] = run_one(path, args.out, args.rate, watch, env)
                results[path.stem]['case_s'] = time.monotonic() - t0
            except CaseError as e:
                errors[path.stem] = str(e)
                print(f'  FAILED: {e}', flush=True)
    finally:
        watch.close()
        if lease is not None:
            lease.release()
    total_s = time.monotonic() - t_all
    if results:
        print()
        print(table(results))
        print()
    data = {'what': 'yaw_predictor_node played live against RocketPy 6-DOF coasts, scored '
                    'from its own recording (validation/validate_node_live.py)',
            'command': [Path(sys.argv[0]).name] + (sys.argv[1:] if argv is None else argv),
            'rate': args.rate, 'domain_id': int(env['ROS_DOMAIN_ID']),
            'bound_confidence': DEFAULT_CONFIDENCE, 'total_s': total_s,
            'cases': results, 'errors': errors}
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(data, indent=1, default=str) + '\n')
    print(f'wrote {rel(json_path)}; {len(results)} of {len(paths)} case(s) in '
          f'{total_s:.0f} s', flush=True)
    if errors:
        return fail('; '.join(f'{n}: {e}' for n, e in errors.items()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
