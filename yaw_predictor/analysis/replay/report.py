# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The replay report: DIR/metrics.json, DIR/report.md and its PNG plots."""

import json
import math
from pathlib import Path

import numpy as np

from yaw_predictor.plotting.prediction import _pyplot

DEG = 180.0 / math.pi


def _decimate(x, y, bins=2000):
    """Min/max per bin: keeps a fast oscillation's envelope with 2 * bins points."""
    n = len(x)
    if x is None or n <= 2 * bins:
        return x, y
    m = n // bins
    xs = np.asarray(x)[:m * bins].reshape(bins, m)
    ys = np.asarray(y)[:m * bins].reshape(bins, m)
    lo, hi = ys.argmin(axis=1), ys.argmax(axis=1)
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    rows = np.arange(bins)
    xo = np.stack([xs[rows, first], xs[rows, second]], axis=1).ravel()
    yo = np.stack([ys[rows, first], ys[rows, second]], axis=1).ravel()
    return xo, yo


def _measured(series):
    ym = series.get('yaw_measured')
    if ym is None or len(ym.time) == 0:
        return None, None
    v = np.asarray(ym.values, float)
    return np.asarray(ym.time, float), np.hypot(v[:, 0], v[:, 1])


def plot_bounds(series, pred, path):
    """Measured |xi| with the predicted bounds, over time and over altitude."""
    plt = _pyplot()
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
        a.set_yscale('log')
        a.set_xlabel(label)
        a.set_ylabel('total yaw (deg)')
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle('Measured total yaw against the predicted bounds')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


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
    plt = _pyplot()
    c = pred.coefficients
    h = c.altitude / 1000.0
    fig, ax = plt.subplots(figsize=(6.5, 5))
    ax.plot(h, pred.nutation_rate / (2 * math.pi), 'C2', label='nutation (Eq. 42, +)')
    ax.plot(h, pred.precession_rate / (2 * math.pi), 'C4', label='precession (Eq. 42, -)')
    ax.plot(h, c.roll_rate / (2 * math.pi), 'k:', label='roll rate')
    _finish_altitude_plot(plt, fig, ax, 'frequency (Hz)', path)


def plot_density(pred, path):
    """Air density along the flight beside the critical density (Eq. 41)."""
    plt = _pyplot()
    c = pred.coefficients
    h = c.altitude / 1000.0
    fig, ax = plt.subplots(figsize=(6.5, 5))
    ax.semilogy(h, c.density, 'C0', label='density')
    ok = np.isfinite(pred.critical_density)
    if ok.any():
        ax.semilogy(h[ok], pred.critical_density[ok], 'C3', label='critical density')
    if pred.critical_altitude_m is not None:
        ax.axvline(pred.critical_altitude_m / 1000.0, color='k', ls='--', lw=0.8)
    _finish_altitude_plot(plt, fig, ax, 'kg/m^3', path)


def plot_delta(pred, path):
    """Plot the WKB error (Eq. 28) and its running maximum over altitude."""
    plt = _pyplot()
    c = pred.coefficients
    h = c.altitude / 1000.0
    fig, ax = plt.subplots(figsize=(6.5, 5))
    ax.semilogy(*_decimate(h, np.maximum(np.abs(pred.result.delta), 1e-12)), color='0.6',
                lw=0.6, label='|delta|')
    ax.semilogy(h, np.maximum(pred.result.delta_max, 1e-12), 'C1', label='running max')
    ax.axhline(0.1, color='C3', ls=':', label='0.1 (paper)')
    _finish_altitude_plot(plt, fig, ax, 'WKB error', path)


def _fmt(v, fmt='{:.3f}'):
    return 'n/a' if v is None else fmt.format(v)


def write_report(out_dir, series, pred, metrics, source='', notes=()):
    """Write metrics.json, report.md and the plots into out_dir; return report.md's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / 'metrics.json', 'w', encoding='utf-8') as f:
        json.dump(metrics, f, indent=2, default=float)
    plot_bounds(series, pred, out / 'bounds.png')
    plot_frequencies(pred, out / 'frequencies.png')
    plot_density(pred, out / 'density.png')
    plot_delta(pred, out / 'wkb_delta.png')
    crit = metrics.get('critical_altitude_m')
    damping = ('rho D + gravity share (--gravity-damping)' if metrics.get('gravity_damping')
               else 'rho D (as printed)')
    lines = [
        f'# Replay report: {source}', '',
        *(f'> {n}' for n in notes), '' if notes else '',
        '| metric | value |', '|---|---|',
        f'| samples compared | {metrics.get("samples")} |',
        f'| coverage (measured inside bounds) | {_fmt(metrics.get("coverage"))} |',
        f'| coverage where wkb_delta_max <= {metrics.get("trusted_delta_max", 0.1)} | '
        f'{_fmt(metrics.get("coverage_trusted"))} |',
        f'| upper bound / measured local peak, median | '
        f'{_fmt(metrics.get("upper_bound_ratio_median"))} |',
        f'| critical altitude (predicted) | '
        f'{"none" if crit is None else f"{crit / 1000:.2f} km"} |',
        f'| fit window | {metrics.get("fit_window_s")} s '
        f'({metrics.get("fit", {}).get("method", "")}) |',
        f'| rejected input samples | {metrics.get("rejected_samples")} |',
        f'| damping term of Eq. 3 | {damping} |',
        '',
        '## Input samples', '',
        'Expected: the span of the stamps over the period they show; a gap is the '
        'longest interval between two samples.', '',
        '| topic | received | expected | largest gap |', '|---|---|---|---|',
        *(f'| {k} | {st["received"]} | {st["expected"]} | '
          f'{_fmt(st["largest_gap_s"])} s |'
          for k, st in metrics.get('topics', {}).items()),
        *(['', f'> Fit: {metrics["fit"]["note"]}']
          if metrics.get('fit', {}).get('note') else []),
        '',
        '## Measured total yaw and the predicted bounds', '', '![bounds](bounds.png)', '',
        '## Modal frequencies', '', '![frequencies](frequencies.png)', '',
        '## Density and critical density', '', '![density](density.png)', '',
        '## WKB error', '',
        'Where the running maximum exceeds about 0.1 the approximation is not trusted.', '',
        '![wkb delta](wkb_delta.png)', '',
    ]
    if metrics.get('note'):
        lines.insert(2, f'> {metrics["note"]}')
    (out / 'report.md').write_text('\n'.join(lines), encoding='utf-8')
    return out / 'report.md'
