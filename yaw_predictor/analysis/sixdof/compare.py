# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Stone's theory against a flown yaw history (any SimulatedFlight-like structure).

Pure numpy/scipy, no RocketPy: it works on the node's input topics, so it serves the
6-DOF validation now and replay later.

1. The path as flown from the altitude, velocity and roll_rate topics at the yaw
   sample times: analysis/flown_path.py (re-exported here: `path_from_flight`,
   `path_coefficients`, `measured_yaw`, `common_times`), the reconstruction replay and
   identify use too; gravity's share of the damping through its `gravity` option.
2. `fit_wkb`: the WKB motion (wkb.evaluate) along that path with its two mode amplitudes
   K0, K1 fitted by linear least squares to the measured yaw over a window (the same
   idea as replay's --fit-window): the WKB motion is linear in (xi, dxi/dS) at the fit
   point, so two basis evaluations give a complex 2-column least-squares problem.
3. `modal_analysis`: the two modal frequencies and amplitudes of the measured motion in
   sliding windows, by the matrix-pencil method (two complex exponentials), to compare
   with Eq. 42 and with the WKB mode amplitudes.
4. `compare`: coverage of the measured total angle of attack by the predicted bounds,
   peak ratios, motion error, frequency and amplitude errors.
"""

from dataclasses import dataclass, replace

import numpy as np
from scipy.signal import find_peaks

from yaw_predictor.analysis.flown_path import (  # noqa: F401 (the module's API)
    common_times, measured_yaw, path_coefficients, path_from_flight)
from yaw_predictor.theory import curvature, wkb
from yaw_predictor.theory.reference import solve_numerical


@dataclass
class WKBFit:
    result: object        # wkb.WKBResult with K0, K1 from the fit
    fit_index: int        # sample where (xi, dxi/dS) were fitted
    window: np.ndarray    # bool mask of the fitted samples
    xi0: complex          # fitted xi at fit_index (rad)
    dxi0_ds: complex      # fitted dxi/dS at fit_index (rad/m)
    residual_rms: float   # rad, over the window


def fit_wkb(c, xi, window):
    """
    WKB motion along c with amplitudes fitted to xi (complex, on c's samples) in `window`.

    window: bool mask (or index array) of the samples to fit; the fit point is its
    first sample. Returns a WKBFit.
    """
    mask = np.zeros(len(c.s), dtype=bool)
    mask[window] = True
    idx = np.flatnonzero(mask)
    if len(idx) < 4:
        raise ValueError('fit window: fewer than 4 samples')
    j = int(idx[0])
    scale = 1.0 / max(float(np.max(np.abs(c.s[idx] - c.s[j]))), 1e-9)
    x1 = wkb.evaluate(c, 1.0, 0.0, fit_index=j).xi
    x2 = wkb.evaluate(c, 0.0, scale, fit_index=j).xi
    a = np.stack([x1[idx], x2[idx]], axis=1)
    sol, *_ = np.linalg.lstsq(a, np.asarray(xi)[idx], rcond=None)
    xi0, dxi0 = complex(sol[0]), complex(sol[1] * scale)
    res = wkb.evaluate(c, xi0, dxi0, fit_index=j)
    resid = res.xi[idx] - np.asarray(xi)[idx]
    return WKBFit(result=res, fit_index=j, window=mask, xi0=xi0, dxi0_ds=dxi0,
                  residual_rms=float(np.sqrt(np.mean(np.abs(resid) ** 2))))


def fit_forced(c, xi, window, vehicle):
    """
    `fit_wkb` with the path's curvature as a forcing (docs/curvature.md).

    The forced response along c (zero at c's first sample; the coast's gravity turn
    from the measured speed and flight-path angle) is taken off the measured yaw, the
    free modes are fitted to the rest, and the result's motion, mode amplitudes and
    bounds become those of the forced motion (curvature.forced_bounds). Returns
    (WKBFit, ForcedResponse).
    """
    mask = np.zeros(len(c.s), dtype=bool)
    mask[window] = True
    fr = wkb.evaluate(c, 1.0, 0.0, fit_index=int(np.flatnonzero(mask)[0]), motion=False,
                      forcing=vehicle).forced
    fit = fit_wkb(c, np.asarray(xi) - fr.xi, mask)
    m_n, m_p = wkb.free_modes(fit.result)
    amp_n, amp_p, lower, upper = curvature.forced_bounds(m_n, m_p, fr)
    res = replace(fit.result, nutation_amp=amp_n, precession_amp=amp_p, lower=lower,
                  upper=upper, xi=fit.result.xi + fr.xi)
    resid = res.xi[mask] - np.asarray(xi)[mask]
    return replace(fit, result=res,
                   residual_rms=float(np.sqrt(np.mean(np.abs(resid) ** 2)))), fr


def exact_linear(c, fit, forcing=None):
    """
    Eq. 3 integrated numerically along c from the fitted (xi, dxi/dS): xi over c.s.

    Gravity's share of the damping where c carries it; forcing: f (complex, on c's
    samples, linear between them) for the forced Eq. 3, whose response then starts
    at the fit point (fit.xi0, fit.dxi0_ds: the free motion's start, which `fit_forced`
    fits to the yaw less the forced response).
    """
    j = fit.fit_index

    def at(s):
        i = np.interp(s, c.s, np.arange(len(c.s)))
        k = min(int(i), len(c.s) - 2)
        f = i - k

        def lerp(a):
            return float((1 - f) * a[k] + f * a[k + 1])
        return lerp(c.density), lerp(c.D), lerp(c.M), lerp(c.T), lerp(c.G), lerp(pg)

    def forcing_at(s):
        return complex(np.interp(s, c.s, forcing.real) + 1j * np.interp(s, c.s, forcing.imag))

    pg = np.zeros(len(c.s)) if c.P_gravity is None else c.P_gravity
    out = np.full(len(c.s), np.nan, dtype=complex)
    fwd, _ = solve_numerical(c.s[j:], at, fit.xi0, fit.dxi0_ds, rtol=1e-9,
                             forcing_at=None if forcing is None else forcing_at)
    out[j:] = fwd
    return out


def matrix_pencil(x, dt, order=2):
    """
    Poles and amplitudes of x[n] ~ sum_k a_k z_k^n (complex samples, step dt).

    Returns (omega, sigma, amp): omega = arg(z)/dt (rad/s), sigma = ln|z|/dt (1/s,
    growth rate), amp = a_k (complex, at the first sample). Hua and Sarkar's
    matrix-pencil method with pencil parameter N/3 and an SVD truncation to `order`.
    """
    x = np.asarray(x, dtype=complex)
    n = len(x)
    lp = max(order, n // 3)
    if n - lp < order + 1:
        raise ValueError('matrix pencil: too few samples')
    y = np.lib.stride_tricks.sliding_window_view(x, lp + 1)
    # The rows of y are sums of a_k z_k^m [1, z_k, ..., z_k^lp]: the leading right
    # singular vectors W span them, and W[:, 1:] = C diag(z) C^-1 W[:, :-1].
    _, _, vh = np.linalg.svd(y, full_matrices=False)
    w = vh[:order]
    z = np.linalg.eigvals(w[:, 1:] @ np.linalg.pinv(w[:, :-1]))
    vand = z[None, :] ** np.arange(n)[:, None]
    amp, *_ = np.linalg.lstsq(vand, x, rcond=None)
    return np.angle(z) / dt, np.log(np.abs(z)) / dt, amp


@dataclass
class ModalHistory:
    """Modal frequencies (rad/s) and amplitudes (rad) at window centres."""

    time: np.ndarray
    fast: np.ndarray       # the higher (algebraic) frequency: nutation for G > 0
    slow: np.ndarray       # the lower: precession
    fast_amp: np.ndarray
    slow_amp: np.ndarray


def modal_analysis(t, xi, window_s, step_s=None, samples=120):
    """
    Sliding-window two-mode decomposition of xi(t) (matrix pencil).

    window_s: scalar or callable t_centre -> window length (s), so that the window can
    follow the changing frequencies (about 1.5 cycles of the beat is a good choice);
    each window is resampled to `samples` uniform points. Amplitudes are at the centre.
    """
    t = np.asarray(t, dtype=float)
    xi = np.asarray(xi, dtype=complex)
    length = window_s if callable(window_s) else (lambda tc: window_s)
    out = []
    tc = t[0] + 0.5 * length(t[0])
    while True:
        w = float(length(tc))
        step = step_s or 0.25 * w
        a, b = tc - 0.5 * w, tc + 0.5 * w
        if b > t[-1]:
            break
        if a >= t[0]:
            tt = np.linspace(a, b, samples)
            x = np.interp(tt, t, xi.real) + 1j * np.interp(tt, t, xi.imag)
            dt = tt[1] - tt[0]
            om, sg, amp = matrix_pencil(x, dt)
            mid = 0.5 * (samples - 1)
            amp_c = np.abs(amp) * np.exp(sg * mid * dt)
            i, k = (0, 1) if om[0] >= om[1] else (1, 0)
            out.append((tc, om[i], om[k], amp_c[i], amp_c[k]))
        tc += step
    if not out:
        raise ValueError('modal analysis: the record is shorter than one window')
    a = np.array(out)
    return ModalHistory(time=a[:, 0], fast=a[:, 1], slow=a[:, 2], fast_amp=a[:, 3],
                        slow_amp=a[:, 4])


def compare(c, fit, xi, after_time, modal=None, modal_wkb=None, tolerance=0.05):
    """
    Error and coverage figures of the fitted WKB prediction against measured xi.

    after_time: start of the scored part (s; e.g. one nutation cycle after the
    disturbance). modal: optional ModalHistory of the measured motion, scored against
    Eq. 42 at the window centres; modal_wkb: the same analysis (same windows) of the
    WKB motion, so that the estimator's own bias (it fits pure exponentials to modes
    whose rate and amplitude change within the window) cancels.
    """
    r = fit.result
    score = c.time >= after_time
    mag = np.abs(xi)
    inside = (mag >= r.lower) & (mag <= r.upper)
    tol = tolerance * r.upper
    inside_tol = (mag >= r.lower - tol) & (mag <= r.upper + tol)
    peaks, _ = find_peaks(mag)
    peaks = peaks[score[peaks]]
    ratio = r.upper[peaks] / mag[peaks]
    err = np.abs(r.xi - xi)[score]
    out = {
        'coverage': float(np.mean(inside[score])),
        'coverage_tol': float(np.mean(inside_tol[score])),
        'tolerance': tolerance,
        'peaks': int(len(peaks)),
        'peak_ratio_median': float(np.median(ratio)) if len(peaks) else float('nan'),
        'peak_ratio_p05': float(np.percentile(ratio, 5)) if len(peaks) else float('nan'),
        'peak_ratio_p95': float(np.percentile(ratio, 95)) if len(peaks) else float('nan'),
        'motion_error_rel': float(np.sqrt(np.mean(err ** 2) / np.mean(mag[score] ** 2))),
        'fit_residual_rms': fit.residual_rms,
        'delta_max': float(r.delta_max[-1]),
    }
    if modal is not None:
        speed = np.interp(modal.time, c.time, c.speed)
        pred_fast = np.interp(modal.time, c.time, r.nutation_rate) * speed
        pred_slow = np.interp(modal.time, c.time, r.precession_rate) * speed
        amp_n = np.interp(modal.time, c.time, r.nutation_amp)
        amp_p = np.interp(modal.time, c.time, r.precession_amp)
        keep = modal.time >= after_time
        out.update({
            'nutation_freq_error_median': float(np.median(
                np.abs(modal.fast / pred_fast - 1)[keep])),
            'precession_freq_error_median': float(np.median(
                np.abs(modal.slow / pred_slow - 1)[keep])),
            'nutation_amp_ratio_median': float(np.median((modal.fast_amp / amp_n)[keep])),
            'precession_amp_ratio_median': float(np.median(
                (modal.slow_amp / amp_p)[keep])),
        })
        if modal_wkb is not None:
            if not np.array_equal(modal_wkb.time, modal.time):
                raise ValueError('modal_wkb: not on the same windows as modal')
            out.update({
                'nutation_freq_error_same_estimator': float(np.median(
                    np.abs(modal.fast / modal_wkb.fast - 1)[keep])),
                'precession_freq_error_same_estimator': float(np.median(
                    np.abs(modal.slow / modal_wkb.slow - 1)[keep])),
            })
    return out
