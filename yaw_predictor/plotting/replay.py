# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The replay report's figures: measured yaw against the bounds, frequencies, density, error."""

import math

import numpy as np

from yaw_predictor.plotting import pyplot
from yaw_predictor.theory.kernels import TRUST_LIMIT

DEG = 180.0 / math.pi


def _decimate(x, y, bins=2000):
    """Min/max per bin: keeps a fast oscillation's envelope with about 2 * bins points."""
    if x is None or len(x) <= 2 * bins:
        return x, y
    x, y = np.asarray(x), np.asarray(y)
    m = len(x) // bins
    xs = x[:m * bins].reshape(bins, m)
    ys = y[:m * bins].reshape(bins, m)
    lo, hi = ys.argmin(axis=1), ys.argmax(axis=1)
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    rows = np.arange(bins)
    xo = np.stack([xs[rows, first], xs[rows, second]], axis=1).ravel()
    yo = np.stack([ys[rows, first], ys[rows, second]], axis=1).ravel()
    # The last len(x) % bins points (fewer than one bin) as they are: the line ends
    # where the data ends.
    return np.concatenate([xo, x[m * bins:]]), np.concatenate([yo, y[m * bins:]])


def _measured(series):
    ym = series.get('yaw_measured')
    if ym is None or len(ym.time) == 0:
        return None, None
    v = np.asarray(ym.values, float)
    return np.asarray(ym.time, float), np.hypot(v[:, 0], v[:, 1])


def plot_bounds(series, pred, path):
    """Measured |xi| with the predicted bounds, over time and over altitude."""
    plt = pyplot()
    c = pred.coefficients
    ty, mag = _measured(series)
    fig, ax = plt.subplots(1, 2, figsize=(13, 5))
    t0 = pred.time[0]
    for a, x_pred, x_meas, label in (
            (ax[0], pred.time - t0, None if ty is None else ty - t0,
             'time since the first update (s)'),
            (ax[1], c.altitude / 1000.0,
             None if ty is None else np.interp(ty, pred.time, c.altitude) / 1000.0,
             'altitude (km)')):
        if getattr(pred, 'upper_conf', None) is not None:
            # A lower bound of 0 (none) drawn at the log axis' floor.
            a.fill_between(x_pred, np.maximum(pred.lower_conf * DEG, 1e-6),
                           pred.upper_conf * DEG, color='C1',
                           alpha=0.18, lw=0,
                           label=f'bounds at confidence {pred.bound_confidence:g}')
        if ty is not None:
            a.plot(*_decimate(x_meas, mag * DEG), color='0.55', lw=0.5, label='measured |xi|')
        a.plot(*_decimate(x_pred, pred.upper * DEG, 1000), 'C3', lw=1.2,
               label='predicted upper')
        a.plot(*_decimate(x_pred, pred.lower * DEG, 1000), 'C0', lw=1.2,
               label='predicted lower')
        if pred.fit.get('window_end_s'):
            if a is ax[0]:
                a.axvspan(pred.fit['window_start_s'] - t0, pred.fit['window_end_s'] - t0,
                          color='C2', alpha=0.15, label='fit window')
        if pred.critical_altitude_m is not None and a is ax[1]:
            a.axvline(pred.critical_altitude_m / 1000.0, color='k', ls='--', lw=0.8,
                      label='critical altitude')
        beyond = np.flatnonzero(pred.result.delta_max > TRUST_LIMIT)
        if len(beyond):   # Eq. 28's running max past the limit: the bounds are indicative
            a.axvspan(x_pred[beyond[0]], x_pred[-1], color='0.5', alpha=0.08, lw=0,
                      label='beyond the linear theory')
        a.set_yscale('log')
        a.set_xlabel(label)
        a.set_ylabel('total yaw (deg)')
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle('Measured total yaw against the predicted bounds')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _altitude_figure(pred):
    """Start a one-panel plot over altitude: (plt, fig, ax, coefficients, altitude km)."""
    plt = pyplot()
    c = pred.coefficients
    fig, ax = plt.subplots(figsize=(6.5, 5))
    return plt, fig, ax, c, c.altitude / 1000.0


def _finish_altitude_plot(plt, fig, ax, ylabel, path):
    """Label a one-panel plot over altitude, write it to `path` and close it."""
    ax.set_xlabel('altitude (km)')
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_frequencies(pred, path):
    """Predicted nutation and precession frequencies (Hz) and roll rate over altitude."""
    plt, fig, ax, c, h = _altitude_figure(pred)
    ax.plot(h, pred.nutation_rate / (2 * math.pi), 'C2', label='nutation (Eq. 42, +)')
    ax.plot(h, pred.precession_rate / (2 * math.pi), 'C4', label='precession (Eq. 42, -)')
    ax.plot(h, c.roll_rate / (2 * math.pi), 'k:', label='roll rate')
    _finish_altitude_plot(plt, fig, ax, 'frequency (Hz)', path)


def plot_density(pred, path):
    """Air density along the flight beside the critical density (Eq. 41)."""
    plt, fig, ax, c, h = _altitude_figure(pred)
    ax.semilogy(h, c.density, 'C0', label='density')
    ok = np.isfinite(pred.critical_density)
    if ok.any():
        ax.semilogy(h[ok], pred.critical_density[ok], 'C3', label='critical density')
    if pred.critical_altitude_m is not None:
        ax.axvline(pred.critical_altitude_m / 1000.0, color='k', ls='--', lw=0.8)
    _finish_altitude_plot(plt, fig, ax, 'kg/m^3', path)


def plot_delta(pred, path):
    """Plot the WKB error (Eq. 28) and its running maximum over altitude."""
    plt, fig, ax, c, h = _altitude_figure(pred)
    ax.semilogy(*_decimate(h, np.maximum(np.abs(pred.result.delta), 1e-12)), color='0.6',
                lw=0.6, label='|delta|')
    ax.semilogy(h, np.maximum(pred.result.delta_max, 1e-12), 'C1', label='running max')
    ax.axhline(0.1, color='C3', ls=':', label='0.1 (paper)')
    _finish_altitude_plot(plt, fig, ax, 'WKB error', path)
