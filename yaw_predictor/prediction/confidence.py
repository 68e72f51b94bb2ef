# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Yaw bounds at a stated confidence p, beside the nominal ones (docs/confidence.md).

The nominal bounds are U = a_n + a_p and L = |a_n - a_p| of the two mode amplitudes.
At confidence p (one-sided each: the true upper envelope lies below U_p, the true lower
envelope above L_p, each with probability p):

    U_p = U (1 + c_w delta_max) exp(z s_U),
    s_U^2 = var_fit(U) / U^2 + sum_j s_j^2 + m^2,   s_j = (ln U(+sigma_j) - ln U(-sigma_j)) / 2
    L_p = max(0, L - c_w delta_max U - z sigma_L),
    sigma_L^2 = var_fit(L) + sum_j d_j^2 + (m U)^2,  d_j = (L(+sigma_j) - L(-sigma_j)) / 2

with z the one-sided normal quantile of p. The four sources:
(a) the fit of the mode amplitudes (`fit_variance`: the least-squares covariance of
    K0, K1 from the residual, carried to U and L);
(b) the WKB error: Eq. 28's running maximum |delta| bounds the relative amplitude error
    at c_w delta_max (WKB_ERROR_FACTOR), added as a bound, not a variance;
(c) the vehicle file's `uncertainty:` block: each 1-sigma by central differences,
    re-running the same engine on the same path with the vehicle at +-1 sigma
    (Vehicle.shifted), so no formula is written twice;
(d) the model's own error, a relative 1-sigma m (MODEL_ERROR): the rms of ln(peak / U)
    over the 6-DOF peaks after the fit window of docs/validation_6dof.md.
"""

from dataclasses import dataclass, replace
from statistics import NormalDist

import numpy as np

from yaw_predictor.flight.model import (check_confidence, check_model_error,  # noqa: F401
                                        DEFAULT_CONFIDENCE, MODEL_ERROR)

# (d) MODEL_ERROR: the model's relative 1-sigma against 6-DOF coasts (docs/confidence.md:
# the rms of ln(peak / upper) over the RocketPy peaks after the fit window, pooled over
# the four cases of docs/validation_6dof.md, 187 peaks: 0.0049, rounded up); it and the
# default confidence are the model's (flight/model.py).
# (b) Relative amplitude error per unit of Eq. 28's running max |delta| (docs/confidence.md).
WKB_ERROR_FACTOR = 2.0
# (e) The forecast's own drift: its point-mass coast departs from the flight's speed as
# it looks further ahead, and the forced response goes as 1 / V^2. Relative 1-sigma of
# the forced share per second ahead, from the RocketPy coast over apogee whose yaw is
# almost all forced (fast_spin_4in_apogee: the forecast 1-4 % low 20 s ahead).
FORECAST_DRIFT = 6e-4


def z_value(p):
    """Return the one-sided standard normal quantile of p (1.645 for 0.95)."""
    return NormalDist().inv_cdf(check_confidence(p))


def uncertain_keys(vehicle):
    """Return the vehicle's coefficients and mass properties that have a 1-sigma."""
    return tuple(sorted((vehicle.uncertainty or {}).keys()))


def fit_variance(cov, k0, k1, e_n, e_p):
    """
    Return (var U, var L) (rad^2) from the covariance of the fitted K0, K1 (complex 2x2).

    U = |K0| e_n + |K1| e_p, L = | |K0| e_n - |K1| e_p | with e_n, e_p the unit modes'
    magnitudes; for circular noise Var Re(c^H dK) = c^H C c / 2.
    """
    u0 = k0 / abs(k0) if abs(k0) > 0 else 1.0
    u1 = k1 / abs(k1) if abs(k1) > 0 else 1.0
    cross = 2.0 * e_n * e_p * (np.conj(u0) * cov[0, 1] * u1).real
    base = e_n * e_n * cov[0, 0].real + e_p * e_p * cov[1, 1].real
    return 0.5 * np.maximum(base + cross, 0.0), 0.5 * np.maximum(base - cross, 0.0)


def least_squares_covariance(a, residual):
    """
    Covariance of the complex least-squares solution of a K = y (a: N x 2).

    s^2 (a^H a)^-1 with s^2 = sum |r|^2 / (N - 2), the complex noise variance E|e|^2.
    """
    n = a.shape[0]
    s2 = float(np.sum(np.abs(residual) ** 2)) / max(n - 2, 1)
    return s2 * np.linalg.inv(a.conj().T @ a)


def combine(upper, lower, delta_max, p=DEFAULT_CONFIDENCE, var_upper=0.0, var_lower=0.0,
            shifted=(), model_error=MODEL_ERROR):
    """
    Return (lower_p, upper_p) (rad): the bounds at confidence p (module docstring).

    shifted: per uncertain parameter, (upper(+sigma), lower(+sigma), upper(-sigma),
    lower(-sigma)) on the same points.
    """
    z = z_value(p)
    upper = np.asarray(upper, float)
    lower = np.asarray(lower, float)
    tiny = np.finfo(float).tiny
    if (not shifted and np.ndim(var_upper) == 0 and np.ndim(var_lower) == 0
            and var_upper == 0.0 and var_lower == 0.0 and upper.size
            and np.min(upper) ** 2 > 0.0):
        # The model's error alone: one factor for the upper bound (the same arithmetic
        # as below, on one element), a few array passes (u^2 > 0: no 0/0 below either).
        wkb = WKB_ERROR_FACTOR * np.asarray(delta_max, float)
        grow = np.exp(np.minimum(z * np.sqrt(np.full(1, 0.0 + model_error ** 2)), 700.0))
        upper_p = upper * (1.0 + wkb) * grow[0]
        lower_p = np.maximum(lower - wkb * upper - z * np.sqrt((model_error * upper) ** 2),
                             0.0)
        return lower_p, upper_p
    u = np.maximum(upper, tiny)
    # (sigma / u)^2, not var / u^2: u^2 underflows to 0 where the bound is 0 (0/0).
    with np.errstate(over='ignore'):   # inf where u is 0: capped in exp below
        s2 = (np.sqrt(np.asarray(var_upper, float)) / u) ** 2 + model_error ** 2
    v2 = np.asarray(var_lower, float) + (model_error * upper) ** 2
    for up_p, lo_p, up_m, lo_m in shifted:
        s2 = s2 + (0.5 * (np.log(np.maximum(up_p, tiny)) - np.log(np.maximum(up_m, tiny)))) ** 2
        v2 = v2 + (0.5 * (np.asarray(lo_p) - np.asarray(lo_m))) ** 2
    wkb = WKB_ERROR_FACTOR * np.asarray(delta_max, float)
    with np.errstate(over='ignore'):
        upper_p = upper * (1.0 + wkb) * np.exp(np.minimum(z * np.sqrt(s2), 700.0))
    lower_p = np.maximum(lower - wkb * upper - z * np.sqrt(v2), 0.0)
    return lower_p, upper_p


def case_bounds(case, cols, predict_fn, p=None, model_error=None):
    """
    Return (lower_p, upper_p) of a batch prediction (cols) of `case`.

    predict_fn(case) -> cols: the same engine without confidence, run with the vehicle
    at +-1 sigma on the same path (the trajectory is not re-flown: its dispersion is
    `yaw-predictor dispersion`'s). The start state is the case's, so (a) is zero.
    """
    p = case.bound_confidence if p is None else p
    m = case.model_error if model_error is None else model_error
    shifted = []
    for key in uncertain_keys(case.vehicle):
        runs = [predict_fn(replace(case, vehicle=case.vehicle.shifted(key, n)))
                for n in (1.0, -1.0)]
        shifted.append((runs[0]['yaw_upper_rad'], runs[0]['yaw_lower_rad'],
                        runs[1]['yaw_upper_rad'], runs[1]['yaw_lower_rad']))
    return combine(cols['yaw_upper_rad'], cols['yaw_lower_rad'], cols['wkb_delta_max'], p,
                   shifted=shifted, model_error=m)


def flight_bounds(pred, rerun, p=DEFAULT_CONFIDENCE, model_error=MODEL_ERROR):
    """
    Return (lower_p, upper_p, peak_ahead_p) of an offline prediction (replay.offline).

    pred: the nominal OfflinePrediction (its fit carries the amplitude variances);
    rerun(vehicle) -> OfflinePrediction on the same flight with another vehicle (the
    amplitudes re-fitted, so the fit absorbs what it can of a coefficient error).
    """
    shifted = []
    for key in uncertain_keys(pred.vehicle):
        a, b = (rerun(pred.vehicle.shifted(key, n)) for n in (1.0, -1.0))
        shifted.append((np.interp(pred.time, a.time, a.upper),
                        np.interp(pred.time, a.time, a.lower),
                        np.interp(pred.time, b.time, b.upper),
                        np.interp(pred.time, b.time, b.lower)))
    var_u, var_l = pred.fit_variance if pred.fit_variance is not None else (0.0, 0.0)
    lower_p, upper_p = combine(pred.upper, pred.lower, pred.result.delta_max, p,
                               var_u, var_l, shifted, model_error)
    return lower_p, upper_p, np.maximum.accumulate(upper_p[::-1])[::-1]


@dataclass(frozen=True)
class StreamSpread:
    """
    What a forecast from the streaming prediction needs for its bounds at p.

    fit_variance: (var U, var L) now (rad^2), (0, 0) without a fit to measured yaw;
    upper: the nominal upper bound now; delta_max: Eq. 28's running max now; rebuild:
    for amplitudes from the initial disturbance, (path samples, StreamingPredictor
    keyword arguments) to carry each +-1 sigma vehicle along the path flown so far;
    None when measured yaw pins the amplitudes now.
    """

    p: float
    model_error: float
    delta_max: float
    upper: float
    fit_variance: tuple = (0.0, 0.0)
    rebuild: tuple = None


def streaming_spread(sp, p=DEFAULT_CONFIDENCE, model_error=MODEL_ERROR):
    """Return the StreamSpread of a StreamingPredictor now (its newest estimate)."""
    est = sp.estimate
    fit = sp.fit_covariance()
    var = (0.0, 0.0)
    rebuild = None
    if fit is not None:
        var = tuple(float(v) for v in fit_variance(fit[0], sp.K0, sp.K1, fit[1], fit[2]))
    elif uncertain_keys(sp.vehicle):
        rebuild = (sp.path_samples(), dict(
            initial_yaw=sp.initial_yaw, initial_yaw_rate=sp.initial_yaw_rate,
            nutation_fraction=sp.nutation_fraction,
            derivative_spacing=sp.derivative_spacing, min_speed=sp.min_speed,
            printed=sp.printed, gravity_damping=sp.gravity_damping,
            path_curvature=sp.path_curvature))
    return StreamSpread(p=float(p), model_error=float(model_error),
                        delta_max=float(est.delta_max), upper=float(est.upper),
                        fit_variance=var, rebuild=rebuild)


def forced_drift(fc):
    """(e) as a `combine` source: the bounds with the forced share at +-1 sigma of drift."""
    upper, lower = np.asarray(fc.upper, float), np.asarray(fc.lower, float)
    sigma = FORECAST_DRIFT * np.maximum(fc.time_to_go, 0.0) * np.asarray(fc.forced, float)
    rel = sigma / np.maximum(upper, np.finfo(float).tiny)
    return upper * np.exp(rel), lower - sigma, upper * np.exp(-rel), lower + sigma


def bounds_now(est, fc, p=DEFAULT_CONFIDENCE, model_error=MODEL_ERROR):
    """
    Return (lower_p, upper_p, peak_p) (rad) at a streaming estimate: ~/yaw_bounds_confidence.

    From the newest forecast's band, as ratios to its nominal bounds at the estimate's
    time, applied to the estimate's bounds; peak_p: the largest upper bound at p from now
    to the end of the forecast. Before a forecast: the model's error and the WKB term.
    """
    if fc is None or fc.upper_conf is None or len(fc.upper) == 0:
        lo, up = combine(est.upper, est.lower, est.delta_max, p, model_error=model_error)
        return float(lo), float(up), float(up)
    t = fc.path.time
    up_f = max(float(np.interp(est.t, t, fc.upper)), np.finfo(float).tiny)
    ratio = float(np.interp(est.t, t, fc.upper_conf)) / up_f
    width = float(np.interp(est.t, t, fc.lower - fc.lower_conf)) / up_f
    up = est.upper * ratio
    lo = max(est.lower - width * est.upper, 0.0)
    i = int(np.searchsorted(t, est.t))
    peak = max(up, float(np.max(fc.upper_conf[i:]))) if i < len(t) else up
    return lo, up, peak
