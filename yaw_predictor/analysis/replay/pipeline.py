# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""`yaw-predictor replay FLIGHT.mcap --report DIR`: read, re-predict, compare, report."""

from dataclasses import dataclass
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

from yaw_predictor.analysis.replay.offline import flight_metrics, predict_flight, TRUSTED_DELTA
from yaw_predictor.analysis.replay.report import write_report
from yaw_predictor.flight.model import Model
from yaw_predictor.io import flight_io
from yaw_predictor.prediction import confidence

NODE_NS = '/yaw_predictor_node'
DIAGNOSTICS_PERIOD_S = 1.0


class Progress:
    """A one-line progress bar on stderr (a line per quarter when not a terminal)."""

    def __init__(self, label, stream=None, quiet=False):
        self.label, self.stream, self.quiet = label, stream or sys.stderr, quiet
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self._last = -1

    def __call__(self, done, total):
        if self.quiet or not total:
            return
        pct = int(100 * min(done / total, 1.0))
        if self.tty:
            bar = '#' * (pct // 4)
            self.stream.write(f'\r{self.label} [{bar:<25}] {pct:3d}%')
            self.stream.flush()
        elif pct // 25 > self._last // 25:
            self.stream.write(f'{self.label}: {pct}%\n')
        self._last = pct

    def done(self, text=''):
        if not self.quiet:
            self.stream.write(('\r' if self.tty else '') + f'{self.label}: done {text}\n')


@dataclass
class ReplayResult:
    report_path: Path
    predictions_path: Path
    metrics: dict
    read_message: str
    complete: bool


def _diagnostics_message(pred, i, stamp_ns):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    c = pred.coefficients
    r = pred.result
    rho_cr = pred.critical_density[i]
    oscill = bool(r.oscillatory[i])
    level = DiagnosticStatus.OK
    text = 'prediction valid'
    if not oscill:
        level, text = DiagnosticStatus.ERROR, 'non-oscillatory: WKB form invalid'
    elif r.delta_max[i] > TRUSTED_DELTA:
        level, text = DiagnosticStatus.WARN, (f'WKB accuracy degrading (delta_max > '
                                              f'{TRUSTED_DELTA:g})')
    elif r.regime[i] == 1:
        level, text = DiagnosticStatus.WARN, 'divergent: motion grows with altitude'
    omega = math.sqrt(max(-c.density[i] * c.M[i], 0.0)) * c.speed[i]
    values = {
        'regime': str(r.regime_names[i]), 'density': f'{c.density[i]:.6g}',
        'critical density': 'none' if not np.isfinite(rho_cr) else f'{rho_cr:.6g}',
        'critical altitude': ('none' if pred.critical_altitude_m is None
                              else f'{pred.critical_altitude_m:.1f}'),
        'wkb delta': f'{abs(r.delta[i]):.3g}', 'wkb delta max': f'{r.delta_max[i]:.3g}',
        'pitch natural frequency': f'{omega:.6g}',
        'roll-resonance margin': (f'{c.roll_rate[i] / omega:.4g}' if omega > 0 else 'inf'),
        'source': 'offline replay',
    }
    if pred.upper_conf is not None:
        values.update({'bound confidence': f'{pred.bound_confidence:g}',
                       'lower bound at confidence': f'{pred.lower_conf[i]:.6g}',
                       'upper bound at confidence': f'{pred.upper_conf[i]:.6g}',
                       'forecast peak at confidence': f'{pred.peak_ahead_conf[i]:.6g}'})
    arr = DiagnosticArray()
    arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    st = DiagnosticStatus(level=level, name='yaw_predictor: stability', message=text,
                          hardware_id='yaw_predictor')
    st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    arr.status = [st]
    return arr


def write_predictions(pred, path):
    """Write the node's output topics at the update instants, with the recorded stamps."""
    from rclpy.serialization import serialize_message

    from yaw_predictor.io.mcap.writer import McapRecorder

    n = len(pred.time)
    rec = McapRecorder(path)
    vt = 'geometry_msgs/msg/Vector3Stamped'
    bounds_t, freq_t = f'{NODE_NS}/yaw_bounds', f'{NODE_NS}/modal_frequencies'
    rec.register_topic(bounds_t, vt)
    rec.register_topic(freq_t, vt)
    conf_t = f'{NODE_NS}/yaw_bounds_confidence'
    if pred.upper_conf is not None:
        rec.register_topic(conf_t, vt)
        conf = list(zip(pred.lower_conf.tolist(), pred.upper_conf.tolist(),
                        pred.peak_ahead_conf.tolist()))
    rec.register_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
    stamps = np.round(pred.time * 1e9).astype(np.int64).tolist()
    lo, up, pk = pred.lower.tolist(), pred.upper.tolist(), pred.peak_ahead.tolist()
    nu, pr = pred.nutation_rate.tolist(), pred.precession_rate.tolist()
    dm = pred.result.delta_max.tolist()
    next_diag = -math.inf
    for i in range(n):
        t = stamps[i]
        rec.write(bounds_t, vt, flight_io.encode_vector3_stamped(t, 'base_link', lo[i], up[i],
                                                                 pk[i]), t, t)
        rec.write(freq_t, vt, flight_io.encode_vector3_stamped(t, 'base_link', nu[i], pr[i],
                                                               dm[i]), t, t)
        if pred.upper_conf is not None:
            rec.write(conf_t, vt, flight_io.encode_vector3_stamped(t, 'base_link', *conf[i]),
                      t, t)
        if pred.time[i] >= next_diag:
            rec.write('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray',
                      serialize_message(_diagnostics_message(pred, i, t)), t, t)
            next_diag = pred.time[i] + DIAGNOSTICS_PERIOD_S
    status = rec.close()
    return rec.path, status


def replay(flight_path, report_dir, vehicle, atmosphere, remap=None, fit_window=2.0,
           initial_yaw=complex(0.0, math.radians(2.0)), quiet=False, gravity_damping=True,
           bound_confidence=confidence.DEFAULT_CONFIDENCE, model_error=confidence.MODEL_ERROR,
           path_curvature=True):
    """
    Run the whole offline replay; returns a ReplayResult (gravity_damping: wkb.py).

    bound_confidence, model_error: the bounds at a confidence (predict.confidence);
    path_curvature: the path's curvature as a forcing (docs/curvature.md).
    """
    t0 = time.perf_counter()
    prog = Progress('reading', quiet=quiet)
    series, report = flight_io.read_flight(flight_path, remap=remap, progress=prog)
    prog.done(report.message)
    pred = predict_flight(series, vehicle, atmosphere, initial_yaw=initial_yaw,
                          fit_window=fit_window, gravity_damping=gravity_damping,
                          bound_confidence=bound_confidence, model_error=model_error,
                          path_curvature=path_curvature)
    metrics = flight_metrics(series, pred)
    model = Model(gravity_damping=bool(gravity_damping), path_curvature=bool(path_curvature),
                  atmosphere=getattr(atmosphere, 'name', str(atmosphere)),
                  model_error=model_error, bound_confidence=bound_confidence)
    metrics['gravity_damping'] = model.gravity_damping
    metrics['path_curvature'] = model.forced
    metrics['model_error'] = model_error
    metrics['model'] = model.record()
    metrics['recording'] = {'path': str(flight_path), 'complete': report.complete,
                            'read': report.message}
    out = Path(report_dir)
    out.mkdir(parents=True, exist_ok=True)
    pred_path, status = write_predictions(pred, out / 'predictions.mcap')
    duration = float(pred.time[-1] - pred.time[0])
    metrics['replay'] = {'wall_time_s': time.perf_counter() - t0,
                         'flight_duration_s': duration,
                         'predictions_written': status.written}
    notes = []
    if not report.complete:
        notes.append(f'Recording incomplete: {report.message}. Everything up to the damage '
                     'was used.')
    path = write_report(out, series, pred, metrics, source=str(flight_path), notes=notes)
    metrics['replay']['wall_time_s'] = time.perf_counter() - t0
    with open(out / 'metrics.json', 'w', encoding='utf-8') as f:
        json.dump(metrics, f, indent=2, default=float)
    return ReplayResult(report_path=path, predictions_path=pred_path, metrics=metrics,
                        read_message=report.message, complete=report.complete)
