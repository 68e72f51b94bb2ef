# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The rules of the node's /diagnostics status, as plain data (no rclpy here).

DiagnosticsBuilder.build(status, ...) returns a Report of a supervisor.Status (the
snapshot Supervisor.status() takes): level (OK 0, WARN 1, ERROR 2, STALE 3, the values
of diagnostic_msgs/DiagnosticStatus), name, hardware_id, message and the key/value
pairs; the node converts it to a DiagnosticArray.

The level is the most severe of the rules that apply, and the message joins their
texts, the most severe first ('ok' when none applies):
- STALE: waiting for /clock (use_sim_time) or for an input; an input older than
  stale_timeout; no input accepted for max(stale_timeout, 2 diagnostic_period) s of
  the wall clock (the node clock stands still when /clock stops).
- ERROR: output stopped (fresh inputs, nothing published for longer than
  stale_timeout, or two update periods); input refused or an exception caught since
  the last report (or within diagnostic_period of it); non-oscillatory motion; the
  predicted peak above yaw_limit_deg; the recording failed.
- WARN: the critical density ahead (the forecast's crossing); the divergent regime
  (with the predicted peak and where it comes); the WKB error's running max above
  delta_warn; the roll rate within resonance_band of the pitch frequency; messages
  dropped by the recorder.
"""

import math
import time
from typing import List, NamedTuple, Optional, Tuple

import numpy as np

from yaw_predictor.prediction import confidence
from yaw_predictor.ros.supervisor import INPUTS

OK, WARN, ERROR, STALE = 0, 1, 2, 3
STATUS_NAME = 'yaw_predictor: stability'


class Report(NamedTuple):
    """A diagnostic status as plain data."""

    level: int
    name: str
    hardware_id: str
    message: str
    values: List[Tuple[str, str]]


class Recording(NamedTuple):
    """What the recorder reports: label ('off', 'failed' or the file), error, dropped."""

    label: str = 'off'
    error: Optional[str] = None
    dropped: int = 0


def _confidence_values(est, fc, c):
    """Return the bounds at bound_confidence (~/yaw_bounds_confidence) as key-values."""
    lo = up = peak = None
    if est is not None:
        lo, up, peak = confidence.bounds_now(est, fc, c['bound_confidence'], c['model_error'])
    return [('bound confidence', fmt(c['bound_confidence'])),
            ('yaw lower at confidence [rad]', fmt(lo)),
            ('yaw upper at confidence [rad]', fmt(up)),
            ('forecast peak upper at confidence [rad]', fmt(peak))]


def fmt(x, spec='.6g'):
    """Format a number for a key/value: 'none' for None and non-finite values."""
    return 'none' if x is None or (isinstance(x, float) and not math.isfinite(x)) \
        else format(x, spec)


def peak_ahead(est, fc, t_now):
    """Return (peak upper bound ahead, its altitude, time to it): None, None for now."""
    if fc is None:
        return est.upper, None, None
    times = fc.path.time
    i0 = int(np.searchsorted(times, est.t))
    if i0 >= len(times):
        return est.upper, None, None
    j = i0 + int(np.argmax(fc.upper[i0:]))
    if fc.upper[j] <= est.upper:
        return est.upper, None, None
    return float(fc.upper[j]), float(fc.path.altitude[j]), float(times[j]) - t_now


def level_key(est, fc, delta_warn):
    """Return what decides the level from an estimate: a change is reported at once."""
    return (est.regime, fc is not None and fc.crossing is not None,
            est.delta_max > delta_warn, est.forced_flag)


class DiagnosticsBuilder:
    """
    Build the report of a supervisor.Status (see the module docstring).

    Refusals and exceptions are counted 'since the last report': build() marks them
    seen. `changed(est, fc, delta_warn)` tells whether an estimate's level_key differs
    from that of the last report (the node then publishes one at once).
    """

    def __init__(self, name=STATUS_NAME):
        self.name = name
        self._rejected_seen = 0
        self._errors_seen = 0
        self._last_key = None

    def changed(self, est, fc, delta_warn):
        """Tell whether est's level key (with forecast fc) differs from the last report's."""
        return level_key(est, fc, delta_warn) != self._last_key

    def reported(self, st):
        """Note the level key of the Status st (the one built and published) as reported."""
        if st.last_estimate is not None:
            self._last_key = level_key(st.last_estimate, st.forecast_result,
                                       st.config['delta_warn'])

    def build(self, st, now_ns, node_name, recording=Recording(), mono_ns=None):
        """
        Return the Report of the supervisor.Status st at node-clock time now_ns.

        node_name: the 'node' value; recording: a Recording; mono_ns: the monotonic
        clock now (time.monotonic_ns() by default).
        """
        c = st.config
        mono = time.monotonic_ns() if mono_ns is None else mono_ns
        levels, msgs = [], []

        def add(level, text):
            levels.append(level)
            msgs.append(text)

        ages = {t: (None if ns is None else (now_ns - ns) * 1e-9)
                for t, ns in st.stamp_ns.items()}
        self._inputs(st, now_ns, ages, mono, add)
        self._faults(st.faults, mono, add)
        est, fc = st.last_estimate, st.forecast_result
        crossing = fc.crossing if fc is not None else None
        ttg, peak = None, (None, None, None)
        if est is not None:
            # From now on the node clock (the newest input if the clock is not usable).
            t_now = est.t if now_ns == 0 or st.epoch_ns is None else \
                (now_ns - st.epoch_ns) * 1e-9
            if crossing is not None:
                ttg = crossing.time - t_now
                if ttg > 0:
                    add(WARN, fc.warning(now=t_now))
            peak = peak_ahead(est, fc, t_now)
            self._prediction(c, est, peak, add)
        if recording.error is not None:
            add(ERROR, f'recording failed ({recording.error}); still predicting')
        elif recording.dropped:
            add(WARN, f'recording dropped {recording.dropped} message(s)')
        # The most severe first (sorted is stable: otherwise in the order above).
        order = sorted(range(len(msgs)), key=lambda i: -levels[i])
        message = '; '.join(msgs[i] for i in order) if msgs else 'ok'
        values = self._values(st, node_name, est, fc, crossing, ttg, peak, ages, recording)
        return Report(level=max(levels, default=OK), name=self.name,
                      hardware_id=st.vehicle_name, message=message, values=values)

    @staticmethod
    def _inputs(st, now_ns, ages, mono, add):
        c = st.config
        missing = [t for t in INPUTS if st.stamp_ns[t] is None]
        if now_ns == 0:
            add(STALE, 'waiting for /clock (use_sim_time)')
            return
        if missing:
            add(STALE, 'waiting for input: ' + ', '.join(missing))
            return
        old = [t for t in INPUTS if ages[t] > c['stale_timeout']]
        old += [t for t in st.stale_inputs if t not in old]
        wall_gap = max(c['stale_timeout'], 2.0 * c['diagnostic_period'])
        silent = None if st.input_wall_ns is None else (mono - st.input_wall_ns) * 1e-9
        if old:
            add(STALE, 'stale input: ' + ', '.join(f'{t} ({ages[t]:.3g} s)' for t in old)
                + f' older than stale_timeout {c["stale_timeout"]:g} s: no output')
        elif silent is not None and silent > wall_gap:
            add(STALE, f'no input accepted for {silent:.3g} s of wall-clock time: no output')
        else:
            DiagnosticsBuilder._output(st, add)

    @staticmethod
    def _output(st, add):
        """ERROR when the inputs are fresh but the outputs have stopped."""
        c = st.config
        since = st.last_stamp_ns if st.last_stamp_ns is not None else \
            st.complete_since_ns
        if since is None:
            return
        allowed = c['stale_timeout']
        if c['update_rate'] > 0:
            allowed = max(allowed, 2.0 / c['update_rate'])
        gap = (st.newest_ns - since) * 1e-9
        if gap > allowed:
            why = []
            if st.suppressed_nonfinite:
                why.append(f'{st.suppressed_nonfinite} non-finite estimate(s) suppressed')
            if st.last_update_refusal:
                why.append(f'last update refused: {st.last_update_refusal}')
            if st.faults.last_callback_error:
                why.append(f'last exception: {st.faults.last_callback_error}')
            add(ERROR, f'output stopped: nothing published for the last {gap:.3g} s of '
                'fresh input' + (f' ({"; ".join(why)})' if why else ''))

    def _faults(self, f, mono, add):
        if f.rejections > self._rejected_seen or mono < f.rejection_hold_ns:
            add(ERROR, f'invalid input: {f.rejections - self._rejected_seen} sample(s) '
                f'refused since the last report ({f.rejections} in all), last: '
                f'{f.last_rejection}')
            self._rejected_seen = f.rejections
        if f.callback_errors > self._errors_seen or mono < f.error_hold_ns:
            add(ERROR, f'internal error: {f.callback_errors} exception(s) caught in '
                f'callbacks, last: {f.last_callback_error}; still running')
            self._errors_seen = f.callback_errors

    @staticmethod
    def _prediction(c, est, peak, add):
        where = (f'{math.degrees(peak[0]):.3g} deg '
                 + ('now' if peak[1] is None else
                    f'at {peak[1] / 1e3:.1f} km in {max(peak[2], 0.0):.1f} s'))
        if est.regime == 'non-oscillatory':
            add(ERROR, 'non-oscillatory motion (Re u^2 <= 0): the WKB bounds do not apply')
        elif est.regime == 'divergent':
            add(WARN, 'divergent regime: the yaw envelope is growing; predicted peak '
                + where)
        limit = math.radians(c['yaw_limit_deg'])
        if limit > 0.0 and peak[0] > limit:
            add(ERROR, f'yaw limit: predicted peak upper bound {where}, above '
                f'yaw_limit_deg {c["yaw_limit_deg"]:g}')
        if est.delta_max > c['delta_warn']:
            add(WARN, f'WKB accuracy degrading: max |delta| {est.delta_max:.3g} > '
                f'{c["delta_warn"]:g}')
        if est.forced_flag:
            add(WARN, 'beyond the linear theory: the modes fail, the forced response is '
                'the numerical one and the bounds are indicative')
        m = est.resonance_margin
        if m is not None and abs(m - 1.0) < c['resonance_band']:
            add(WARN, f'roll rate near the pitch frequency (margin {m:.3f})')

    @staticmethod
    def _values(st, node_name, est, fc, crossing, ttg, peak, ages, recording):
        c = st.config

        def g(name):
            return None if est is None else getattr(est, name)

        values = [
            ('node', node_name),
            ('gravity_damping', str(bool(c['gravity_damping'])).lower()),
            ('path_curvature', str(bool(c['path_curvature'])).lower()),
            ('regime', g('regime') or 'none'),
            ('density [kg/m^3]', fmt(g('density'))),
            ('critical density [kg/m^3]', fmt(g('critical_density'))),
            ('critical altitude [m]', fmt(crossing.altitude if crossing else None, '.1f')),
            ('time to critical [s]', fmt(ttg if ttg is not None and ttg > 0 else None,
                                         '.3f')),
            ('wkb delta', fmt(g('delta'))),
            ('wkb delta max', fmt(g('delta_max'))),
            ('pitch natural frequency [rad/s]', fmt(g('pitch_frequency'))),
            ('pitch damping ratio', fmt(g('damping_ratio'))),
            ('roll-resonance margin', fmt(g('resonance_margin'))),
            ('yaw lower [rad]', fmt(g('lower'))),
            ('yaw upper [rad]', fmt(g('upper'))),
            ('yaw forced share [rad]', fmt(g('forced'))),
            ('beyond linear theory', 'yes' if est is not None and est.beyond_theory else 'no'),
            ('beyond linear theory from [m]', fmt(st.beyond_theory_altitude, '.1f')),
            ('forecast peak upper [rad]', fmt(fc.peak_upper if fc else None)),
            *_confidence_values(est, fc, c),
            ('predicted peak ahead [rad]', fmt(peak[0])),
            ('predicted peak beyond linear theory', 'yes' if fc is not None and peak[1] is not None
             and fc.peak_beyond_after(est.t) else 'no'),
            ('linear theory stops ahead at [m]', fmt(
                fc.theory_stops()[1] if fc is not None and fc.theory_stops() else None, '.1f')),
            ('predicted peak altitude [m]', fmt(peak[1], '.1f')),
            ('time to predicted peak [s]', fmt(peak[2], '.3f')),
            ('yaw limit [rad]', fmt(math.radians(c['yaw_limit_deg'])
                                    if c['yaw_limit_deg'] > 0 else None)),
            ('callback exceptions', str(st.faults.callback_errors)),
            ('altitude [m]', fmt(g('altitude'), '.1f')),
            ('speed [m/s]', fmt(g('speed'), '.2f')),
            ('mach', fmt(g('mach'), '.4g')),
            ('fit source', g('fit_source') or 'none'),
            ('yaw_measured fit', st.measure_status or 'ok'),
            ('IMU fit', st.imu_status or ('off' if c['imu_fit'] == 'off'
                                          else 'no IMU transverse readings')),
            ('samples', str(st.samples)),
            ('outputs published', str(st.published)),
            ('inputs accepted', str(st.inputs_accepted)),
            ('inputs merged', str(st.inputs_merged)),
            ('input batches', str(st.batches)),
            ('largest input batch', str(st.largest_batch)),
            ('suppressed non-finite outputs', str(st.suppressed_nonfinite)),
            ('samples before /clock', str(st.waiting_for_clock)),
            ('forecasts failed', str(st.forecasts_failed)),
            ('flight restarts (time jumped back)', str(st.flight_restarts)),
            ('recording', recording.label),
        ]
        values += [(f'age {t} [s]', fmt(a, '.4f')) for t, a in ages.items()]
        values += [(f'received {t}', str(n)) for t, n in st.received.items()]
        for t, sm in st.streams.items():
            values += [(f'expected {t} (from the stamps)', str(sm['expected'])),
                       (f'largest gap {t} [s]', fmt(sm['largest_gap_s'], '.4f'))]
        values += [(f'rejected {t} {k}', str(n)) for (t, k), n in
                   sorted(st.input_rejected.items())]
        values += [(f'rejected {k}', str(n)) for k, n in sorted(st.update_rejected.items())]
        values += [(f're-anchored {t} (a step, not an outlier)', str(n))
                   for t, n in sorted(st.reanchored.items())]
        return values
