# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Offline re-prediction of a recorded flight, vectorised (pure: no rclpy, no file I/O).

Input: per-topic sample series (time in s, values) as yaw_predictor.flight.simulation makes and
as the MCAP reader returns: altitude (m), velocity (ENU m/s), roll_rate (rad/s),
optional yaw_measured (beta, alpha rad).

The flown path is rebuilt at the velocity samples and at the yaw_measured instants of
the fit window by analysis/flown_path.py (the reconstruction identify and the 6-DOF
comparison use), interpolating the topics linearly (the node uses the latest sample;
both agree to the sampling error); S is the integral of speed. Along that path the WKB
integrals are exactly those of the batch theory (wkb.evaluate), so the whole flight
costs a few array passes: the same physics as the streaming node, without its
per-sample Python overhead. With gravity's damping and path_curvature the path's
curvature forces the yaw (docs/curvature.md): the forced response from the first
sample is taken off the measured yaw before the fit, and the bounds are those of the
forced motion, as predict() has them (`fit['path_curvature']` gives its peak and
flagged samples).

Mode amplitudes: fitted by linear least squares of xi_measured ~ K0 xi_n + K1 xi_p over
the first `fit_window` seconds after yaw_measured appears, then frozen, so the rest is
a true prediction; the oscillating modes are evaluated at the measured instants
themselves, so lost samples (gaps) leave the fit unbiased; gaps inside the window are
reported in `fit['gaps']` and `fit['note']`. Without yaw_measured, the configured
initial disturbance at the first sample. Invalid samples (NaN, inf, non-positive
speed, time going backwards) are dropped and counted.
"""

from dataclasses import dataclass, field, fields, replace
import math

import numpy as np

from yaw_predictor.analysis import flown_path
from yaw_predictor.analysis.replay import imu_fit
from yaw_predictor.errors import InputError
from yaw_predictor.io.series import nominal_period, topic_statistics
from yaw_predictor.prediction import confidence
from yaw_predictor.theory import critical, curvature, wkb
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory.coefficients import coefficients_from_state

REQUIRED_TOPICS = ('altitude', 'velocity', 'roll_rate')
TRUSTED_DELTA = K.TRUST_LIMIT   # the paper's |delta| <~ 0.1, on the running maximum


@dataclass
class OfflinePrediction:
    """Predicted quantities at the update instants (arrays over `time`)."""

    time: np.ndarray
    coefficients: object          # PathCoefficients of the flown path
    result: object                # wkb.WKBResult
    lower: np.ndarray             # rad
    upper: np.ndarray             # rad
    peak_ahead: np.ndarray        # rad: max of upper over the rest of the flight
    nutation_rate: np.ndarray     # rad/s
    precession_rate: np.ndarray   # rad/s
    critical_density: np.ndarray  # kg/m^3, NaN where none
    critical_altitude_m: float    # first crossing, None if none
    fit: dict                     # how the amplitudes were obtained
    rejected: dict = field(default_factory=dict)   # topic -> count of dropped samples
    vehicle: object = None        # the vehicle predicted with
    fit_variance: tuple = None    # (var upper, var lower) from the fit's covariance, rad^2
    bound_confidence: float = None   # p of the bounds below; None: not computed
    lower_conf: np.ndarray = None    # rad, bounds at confidence p (predict.confidence)
    upper_conf: np.ndarray = None
    peak_ahead_conf: np.ndarray = None


def _clean(topic, t, vals, rejected):
    """Drop NaN/inf samples and samples whose time does not increase; count them."""
    t = np.asarray(t, dtype=float)
    vals = np.asarray(vals, dtype=float).reshape(len(t), -1)
    ok = np.isfinite(t) & np.all(np.isfinite(vals), axis=1)
    if topic == 'velocity':
        ok &= np.linalg.norm(vals, axis=1) > 0.0
    t, vals = t[ok], vals[ok]
    # Keep only strictly increasing stamps (out-of-order and duplicate samples dropped).
    if len(t):
        keep = t > np.concatenate([[-np.inf], np.maximum.accumulate(t)[:-1]])
        t, vals = t[keep], vals[keep]
    rejected[topic] = int(len(ok) - len(t))
    return t, vals


GAP_FACTOR = 1.5   # an interval this many periods long has lost a sample at least


def _window_gaps(times, lo, hi):
    """Return {topic: {'count', 'largest_s', 'missing'}} of gaps inside [lo, hi]."""
    out = {}
    for key, t in times.items():
        period = nominal_period(t)
        if period is None:
            continue
        inside = t[(t >= lo) & (t <= hi)]
        # The interval into the window counts too (the window may start in a gap).
        edges = np.concatenate([t[t < lo][-1:], inside, t[t > hi][:1]])
        d = np.diff(edges)
        big = d > GAP_FACTOR * period
        if big.any():
            out[key] = {'count': int(np.count_nonzero(big)), 'largest_s': float(d.max()),
                        'missing': int(np.sum(np.round(d[big] / period) - 1))}
    return out


def _take(obj, index, n):
    """Return a copy of a dataclass, every array over the n path points taken at index."""
    values = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == n:
            v = v[index]
        values[f.name] = v
    return type(obj)(**values)


@dataclass
class _Inputs:
    """The required topics, cleaned, and the update instants."""

    altitude: tuple             # (time s, altitude m)
    roll_rate: tuple            # (time s, roll rate rad/s)
    velocity_time: np.ndarray   # s, every valid velocity stamp (the fit window's gaps)
    time: np.ndarray            # s, the update instants
    velocity: np.ndarray        # ENU m/s at `time`


def _inputs(series, rejected):
    """Clean the required topics; the update instants: velocity samples once all started."""
    missing = [t for t in REQUIRED_TOPICS if t not in series or len(series[t].time) == 0]
    if missing:
        raise InputError(f'flight: no samples on required topic(s) {", ".join(missing)}')
    th, h = _clean('altitude', series['altitude'].time, series['altitude'].values, rejected)
    tv, vel = _clean('velocity', series['velocity'].time, series['velocity'].values,
                     rejected)
    tp, p = _clean('roll_rate', series['roll_rate'].time, series['roll_rate'].values,
                   rejected)
    if min(len(th), len(tv), len(tp)) < 2:
        raise InputError('flight: fewer than two valid samples on a required topic')
    sel = tv >= max(th[0], tv[0], tp[0])
    if np.count_nonzero(sel) < 3:
        raise InputError('flight: fewer than three velocity samples after all inputs start')
    return _Inputs(altitude=(th, h), roll_rate=(tp, p), velocity_time=tv, time=tv[sel],
                   velocity=vel[sel])


@dataclass
class _Window:
    """The fit window: the instants the amplitudes are fitted at, and what is fitted there."""

    time: np.ndarray            # s, the fit's instants (empty: no fit)
    yaw_time: np.ndarray        # s, every valid yaw_measured stamp
    yaw: np.ndarray = None      # yaw_measured (beta, alpha) rad at `time`
    start: float = None         # s, where the yaw_measured window starts
    imu: object = None          # imu_fit.imu_window's window: an IMU fit
    imu_skipped: str = None     # why the IMU is not fitted


def _fit_window(series, t, fit_window, imu_source, imu_noise, rejected):
    """Return the _Window: yaw_measured's first `fit_window` s, else the IMU's, else none."""
    ym = series.get('yaw_measured')
    if ym is not None and len(ym.time) > 0:
        ty, y = _clean('yaw_measured', ym.time, ym.values, rejected)
    else:
        ty = np.empty(0)
    if len(ty) >= 4:
        start = max(ty[0], t[0])
        win = (ty >= start) & (ty <= start + fit_window) & (ty <= t[-1])
        if np.count_nonzero(win) < 4:
            raise InputError(f'replay: fewer than 4 yaw_measured samples in the '
                             f'{fit_window:g} s fit window')
        return _Window(time=ty[win], yaw_time=ty, yaw=y[win], start=start)
    if imu_source is not None:
        imu_win = imu_fit.imu_window(series, t[0], fit_window, imu_source, imu_noise)
        if imu_win is not None:
            return _Window(time=imu_win.time, yaw_time=ty, imu=imu_win)
        if 'imu' in series:
            return _Window(time=np.empty(0), yaw_time=ty, imu_skipped=(
                'no transverse readings in the fit window (an Imu of the roll rate alone?)'))
    return _Window(time=np.empty(0), yaw_time=ty)


@dataclass
class _Amplitudes:
    """The mode amplitudes at the update instants and how they were obtained."""

    fit: dict                   # OfflinePrediction.fit
    nutation: np.ndarray        # rad, |K0 xi_n|
    precession: np.ndarray      # rad, |K1 xi_p|
    variance: tuple = None      # (var upper, var lower), rad^2; None: not fitted
    modes: tuple = None         # (K0 xi_n, K1 xi_p), complex rad; None: not fitted


def _amplitudes(c, r, fr, vehicle, grid, at_update, window, inputs, fit_window, imu_source,
                imu_noise):
    """Fit the amplitudes over the window (yaw_measured or IMU), else the initial disturbance's."""
    amps = None
    fit = {'method': 'initial_disturbance', 'window_s': 0.0}
    if window.imu_skipped:
        fit['imu_not_fitted'] = window.imu_skipped
    if window.imu is not None:
        amps = _fit_imu(c, r, fr, vehicle, grid, at_update, window, fit_window, imu_source,
                        imu_noise)
        if amps is None:
            # An Imu with the roll rate alone (a recording of the older node's inputs, a
            # flight computer that sends no transverse axes), or a window too short to
            # separate the modes: the bounds stay those of the initial disturbance, and
            # the metrics say why.
            fit['imu_not_fitted'] = (f'the IMU fit over the {fit_window:g} s fit window is '
                                     'singular (too short to separate the modes, or no '
                                     'usable readings: '
                                     f'{window.imu.fit.status or "none refused"})')
    elif len(window.time):
        amps = _fit_yaw(c, r, fr, grid, at_update, window, inputs, fit_window)
    if amps is None:
        amps = _Amplitudes(fit=fit, nutation=r.nutation_amp[at_update],
                           precession=r.precession_amp[at_update])
    return amps


def _fit_imu(c, r, fr, vehicle, grid, at_update, window, fit_window, imu_source, imu_noise):
    """Return the _Amplitudes fitted to the IMU's readings, or None where it is singular."""
    at_fit = np.searchsorted(grid, window.time)
    xn, xp = wkb.unit_modes(r)
    sol = imu_fit.fit_window(
        window.imu, imu_fit.path_terms(c, r, fr, vehicle, (xn, xp), at_fit), imu_noise,
        imu_source)
    if sol is None:
        return None
    k0, k1 = sol.K0, sol.K1
    xn, xp = xn[at_update], xp[at_update]
    fit = {'method': f'least_squares_imu_{imu_source}', 'window_s': float(fit_window),
           'window_start_s': float(window.time[0]),
           'window_end_s': float(window.time[0] + fit_window),
           'samples': sol.rows, 'K0': [k0.real, k0.imag], 'K1': [k1.real, k1.imag],
           'frame_rotation': [sol.c.real, sol.c.imag], 'frame_rotation_sigma': sol.c_sigma,
           'gyro_bias_rad_s': [sol.gyro_bias.real, sol.gyro_bias.imag],
           'accel_bias_m_s2': [sol.accel_bias.real, sol.accel_bias.imag],
           'residual_rms_whitened': sol.residual,
           'imu_refused': dict(window.imu.fit.refused)}
    return _Amplitudes(
        fit=fit, nutation=abs(k0) * np.abs(xn), precession=abs(k1) * np.abs(xp),
        variance=confidence.fit_variance(sol.covariance, k0, k1, np.abs(xn), np.abs(xp)),
        modes=(k0 * xn, k1 * xp))


def _fit_yaw(c, r, fr, grid, at_update, window, inputs, fit_window):
    """Return the _Amplitudes fitted to yaw_measured by linear least squares."""
    xn, xp = wkb.unit_modes(r)
    at_fit = np.searchsorted(grid, window.time)
    xm = window.yaw[:, 0] + 1j * window.yaw[:, 1]
    if fr is not None:   # the free modes carry what the forced response does not
        xm = xm - fr.xi[at_fit]
    a = np.stack([xn[at_fit], xp[at_fit]], axis=1)
    (k0, k1), res, _, _ = np.linalg.lstsq(a, xm, rcond=None)
    cov = confidence.least_squares_covariance(a, xm - a @ [k0, k1])
    xn, xp = xn[at_update], xp[at_update]
    start = window.start
    fit = {'method': 'least_squares_yaw_measured', 'window_s': float(fit_window),
           'window_start_s': float(start), 'window_end_s': float(start + fit_window),
           'samples': int(len(window.time)), 'K0': [k0.real, k0.imag],
           'K1': [k1.real, k1.imag],
           'residual_rms_rad': float(np.sqrt(np.mean(np.abs(xm - a @ [k0, k1]) ** 2)))}
    fit['gaps'] = _window_gaps({'yaw_measured': window.yaw_time,
                                'velocity': inputs.velocity_time,
                                'altitude': inputs.altitude[0],
                                'roll_rate': inputs.roll_rate[0]}, start, start + fit_window)
    if fit['gaps']:
        fit['note'] = ('gaps in the fit window: ' + '; '.join(
            f'{k} {g["largest_s"]:.3g} s (about {g["missing"]} samples missing)'
            for k, g in fit['gaps'].items()) + '. The modes are evaluated at the '
            'measured instants, so the fit is not biased by them; it has fewer '
            'samples.')
    return _Amplitudes(
        fit=fit, nutation=abs(k0) * np.abs(xn), precession=abs(k1) * np.abs(xp),
        variance=confidence.fit_variance(cov, k0, k1, np.abs(xn), np.abs(xp)),
        modes=(k0 * xn, k1 * xp))


def _bounds(amps, c, r, fr):
    """
    Return (lower, upper) at the update instants: the free motion's, or the forced one's.

    With the forcing fr, its figures go into amps.fit['path_curvature']; c, r and fr
    are at the update instants.
    """
    if fr is None:
        return np.abs(amps.nutation - amps.precession), amps.nutation + amps.precession
    m_n, m_p = amps.modes if amps.modes is not None else wkb.free_modes(r)
    _, _, lower, upper = curvature.forced_bounds(m_n, m_p, fr)
    amps.fit['path_curvature'] = {
        'peak_forced_rad': float(np.max(np.where(fr.flag, np.abs(fr.xi), fr.envelope))),
        'flagged_samples': int(fr.flag.sum())}
    return lower, upper


def _critical(c, s, alt):
    """Return the critical density along the path and its first crossing's altitude (or None)."""
    rho_cr = critical.physical_root(c.k, c.D, c.M, c.G, c.T, rho_max=float(np.max(c.density)),
                                    pg=wkb.gravity_terms(c)[0])
    cross = critical.first_crossing(s, c.density, rho_cr)
    if cross is None:
        return rho_cr, None
    s_cr, i = cross
    return rho_cr, float(np.interp(s_cr, s[i:i + 2], alt[i:i + 2]))


def predict_flight(series, vehicle, atmosphere, initial_yaw=complex(0.0, math.radians(2.0)),
                   initial_yaw_rate=0.0, fit_window=2.0, gravity_damping=True,
                   bound_confidence=confidence.DEFAULT_CONFIDENCE,
                   model_error=confidence.MODEL_ERROR, path_curvature=True,
                   imu_source='both', imu_noise=None):
    """
    Re-predict a flight from its sample series (see the module docstring).

    imu_source: without yaw_measured, the amplitudes are fitted over the fit window to
    the `imu` series' 'rates', 'accelerations' or 'both' (analysis/replay/imu_fit.py;
    None: not at all), with the sensor's prediction.imu.ImuNoise (None: its defaults).

    bound_confidence: p of the confidence bounds (predict.confidence; None: none), with
    the model's relative 1-sigma model_error and the vehicle's `uncertainty:` block.

    gravity_damping: add gravity's share of the damping (wkb.py; theory.gravity_damping);
    False is the paper's Eq. 3. path_curvature: with it, the path's curvature as a
    forcing (docs/curvature.md), the default, as the node's live bounds; False: the
    free motion alone.
    """
    rejected = {}
    inputs = _inputs(series, rejected)
    t = inputs.time
    window = _fit_window(series, t, fit_window, imu_source, imu_noise, rejected)
    # The path at the update instants and at the measured yaw instants of the fit:
    # the modes oscillate, so they are evaluated where yaw was measured, from the
    # smooth path quantities (speed, flight-path angle, altitude, spin) interpolated
    # there, never interpolated themselves.
    grid = np.union1d(t, window.time)
    at_update = np.searchsorted(grid, t)
    st = flown_path.path_states(inputs.altitude, (t, inputs.velocity), inputs.roll_rate,
                                grid, interpolation='linear')
    c = coefficients_from_state(vehicle, atmosphere, st.s, grid, st.altitude, st.speed,
                                st.gamma, st.roll_rate, smooth_derivatives=True,
                                with_gravity=gravity_damping)
    # The path's curvature as a forcing (docs/curvature.md), zero at the first sample.
    forcing = vehicle if gravity_damping and path_curvature and len(grid) > 2 else None
    r = wkb.evaluate(c, initial_yaw, initial_yaw_rate / st.speed[0], motion=False,
                     delta='local', forcing=forcing)
    fr = r.forced
    amps = _amplitudes(c, r, fr, vehicle, grid, at_update, window, inputs, fit_window,
                       imu_source, imu_noise)
    c, r = _take(c, at_update, len(grid)), _take(r, at_update, len(grid))
    if fr is not None:   # the result's own forced response, on its instants too
        fr = _take(fr, at_update, len(grid))
        r = replace(r, forced=fr)
    lower, upper = _bounds(amps, c, r, fr)
    speed = st.speed[at_update]
    rho_cr, crit_alt = _critical(c, st.s[at_update], st.altitude[at_update])
    pred = OfflinePrediction(
        time=t, coefficients=c, result=r, lower=lower, upper=upper,
        peak_ahead=np.maximum.accumulate(upper[::-1])[::-1],
        nutation_rate=r.nutation_rate * speed, precession_rate=r.precession_rate * speed,
        critical_density=rho_cr, critical_altitude_m=crit_alt, fit=amps.fit,
        rejected=rejected, vehicle=vehicle, fit_variance=amps.variance)
    if bound_confidence is not None:
        def rerun(shifted):
            return predict_flight(series, shifted, atmosphere, initial_yaw, initial_yaw_rate,
                                  fit_window, gravity_damping, bound_confidence=None,
                                  path_curvature=path_curvature, imu_source=imu_source,
                                  imu_noise=imu_noise)
        pred.bound_confidence = confidence.check_confidence(bound_confidence)
        pred.lower_conf, pred.upper_conf, pred.peak_ahead_conf = confidence.flight_bounds(
            pred, rerun, pred.bound_confidence, model_error)
    return pred


def local_peak(t, x, period):
    """
    Max of x over [t - P/2, t + P/2] at each sample, P = period(t) in s.

    Range-maximum queries on a sparse table (max over 2^k samples from each start),
    vectorised: O(n log n) with no Python loop over the samples.
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    lo = np.searchsorted(t, t - 0.5 * period, side='left')
    hi = np.searchsorted(t, t + 0.5 * period, side='right')   # exclusive, > lo
    table = [x]
    span = 1
    while 2 * span <= n:
        prev = table[-1]
        table.append(np.maximum(prev[:n - 2 * span + 1], prev[span:span + n - 2 * span + 1]))
        span *= 2
    width = np.maximum(hi - lo, 1)
    k = np.floor(np.log2(width)).astype(int)
    out = np.empty(n)
    for level in np.unique(k):
        sel = k == level
        row = table[level]
        out[sel] = np.maximum(row[lo[sel]], row[hi[sel] - (1 << level)])
    return out


def flight_metrics(series, pred):
    """Compare predicted bounds with measured |xi| (the spec's metrics.json fields)."""
    out = {'samples': 0, 'coverage': None, 'upper_bound_ratio_median': None,
           'critical_altitude_m': pred.critical_altitude_m,
           'fit_window_s': pred.fit.get('window_s', 0.0),
           'rejected_samples': pred.rejected, 'fit': pred.fit,
           # Per topic: samples received, expected from the span of the stamps and the
           # period they show (nominal_period), and the longest interval between two.
           'topics': {k: topic_statistics(ser.time) for k, ser in series.items()}}
    ym = series.get('yaw_measured')
    if ym is None or len(ym.time) == 0:
        out['note'] = 'no yaw_measured: nothing to compare with'
        return out
    ty = np.asarray(ym.time, float)
    y = np.asarray(ym.values, float)
    ok = np.isfinite(ty) & np.all(np.isfinite(y), axis=1) & (ty >= pred.time[0]) & \
        (ty <= pred.time[-1])
    ty, y = ty[ok], y[ok]
    mag = np.hypot(y[:, 0], y[:, 1])
    lower = np.interp(ty, pred.time, pred.lower)
    upper = np.interp(ty, pred.time, pred.upper)
    nut = np.interp(ty, pred.time, pred.nutation_rate)
    prec = np.interp(ty, pred.time, pred.precession_rate)
    # One beat of the two arms: |xi| swings between lower and upper at |w_n - w_p|.
    beat = 2.0 * math.pi / np.maximum(np.abs(nut - prec), 1e-3)
    first_cycle = ty[0] + 2.0 * math.pi / max(abs(nut[0]), 1e-3)
    start = max(first_cycle, pred.fit.get('window_end_s', ty[0]))
    m = ty > start
    if np.count_nonzero(m) == 0:
        out['note'] = 'no measured samples after the fit window and first nutation cycle'
        return out
    # Local peaks: samples that are the maximum of |xi| within one beat around them;
    # the ratio compares the upper bound with the measured motion at those peaks.
    peak = local_peak(ty, mag, np.minimum(beat, 0.5 * (ty[-1] - ty[0])))
    at_peak = m & (mag >= peak) & (mag > 0)
    if np.count_nonzero(at_peak) == 0:
        at_peak = m
    inside = (mag >= lower * (1 - 1e-9)) & (mag <= upper * (1 + 1e-9))
    ratio = upper[at_peak] / np.maximum(mag[at_peak], 1e-12)
    if pred.upper_conf is not None:
        lo_c = np.interp(ty, pred.time, pred.lower_conf)
        up_c = np.interp(ty, pred.time, pred.upper_conf)
        ratio_c = up_c[at_peak] / np.maximum(mag[at_peak], 1e-12)
        out.update({
            'bound_confidence': pred.bound_confidence,
            'coverage_confidence': float(np.mean(((mag >= lo_c) & (mag <= up_c))[m])),
            'upper_bound_ratio_median_confidence': float(np.median(ratio_c)),
            # Peaks at or below the upper bound at p: the fraction p states.
            'peaks_below_upper_confidence': float(np.mean(mag[at_peak] <= up_c[at_peak])),
        })
    dmax = np.interp(ty, pred.time, pred.result.delta_max)
    trusted = m & (dmax <= TRUSTED_DELTA)
    # Where the linear theory stops: Eq. 28's running max passes the limit (the forced
    # response is the numerical one from there, curvature.carried_flags).
    beyond = np.flatnonzero(pred.result.delta_max > TRUSTED_DELTA)
    out['beyond_theory_from_time_s'] = float(pred.time[beyond[0]]) if len(beyond) else None
    out['beyond_theory_from_altitude_m'] = (
        float(pred.coefficients.altitude[beyond[0]]) if len(beyond) else None)
    out.update({
        'samples': int(np.count_nonzero(m)),
        'coverage': float(np.mean(inside[m])),
        'coverage_trusted': float(np.mean(inside[trusted])) if trusted.any() else None,
        'trusted_samples': int(np.count_nonzero(trusted)),
        'trusted_delta_max': TRUSTED_DELTA,
        'peaks': int(np.count_nonzero(at_peak)),
        'upper_bound_ratio_median': float(np.median(ratio)),
        'upper_bound_ratio_p05': float(np.percentile(ratio, 5)),
        'upper_bound_ratio_p95': float(np.percentile(ratio, 95)),
        'metrics_start_s': float(start),
        'measured_peak_rad': float(mag[m].max()),
        'predicted_peak_rad': float(upper[m].max()),
    })
    return out
