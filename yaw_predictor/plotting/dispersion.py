# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The dispersion's figures: the peak yaw's histogram and CDF with the limit, a tornado."""

import math

import numpy as np

from yaw_predictor.plotting import pyplot


def plot_peak_distribution(peak_rad, path, limit_deg=None, title='', dpi=100):
    """Histogram and empirical CDF of the peak yaw bound (deg), the limit drawn on both."""
    plt = pyplot()
    peak = np.degrees(np.asarray(peak_rad, float))
    peak = peak[np.isfinite(peak)]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.4), layout='constrained')
    bins = min(100, max(10, int(math.sqrt(len(peak))))) if len(peak) else 10
    ax.hist(peak, bins=bins, color='tab:blue', alpha=0.8)
    ax.set_xlabel('peak upper bound of the yaw over the coast, deg')
    ax.set_ylabel('samples')
    xs = np.sort(peak)
    bx.plot(xs, np.arange(1, len(xs) + 1) / max(1, len(xs)), color='tab:blue')
    bx.set_xlabel('peak upper bound of the yaw over the coast, deg')
    bx.set_ylabel('P(peak <= x)')
    bx.set_ylim(0, 1)
    bx.grid(alpha=0.3)
    if limit_deg is not None:
        p = float(np.mean(peak > limit_deg)) if len(peak) else math.nan
        for a in (ax, bx):
            a.axvline(limit_deg, color='tab:red', linewidth=1.2,
                      label=f'limit {limit_deg:g} deg: P(peak > limit) = {p:.3g}')
        ax.legend(fontsize=8, loc='upper right')
    fig.suptitle(title or 'Peak yaw over the dispersion', fontsize=11)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _label(k, shares, correlations):
    parts = ([f'share {100 * shares[k]:.1f} %'] if shares else []) + (
        [f'rho {correlations[k]:+.2f}'] if correlations else [])
    return f'{k} ({", ".join(parts)})' if parts else k


def plot_tornado(swings, nominal_rad, path, correlations=None, shares=None, top=15, title='',
                 dpi=100):
    """
    Tornado chart: per parameter, the median peak (deg) of its lowest and highest decile.

    swings: {key: (low-decile median, high-decile median) in rad}, sorted most
    important first; nominal_rad: the median peak, the chart's axis;
    correlations: {key: Spearman rho}, shares: {key: variance share}, for the labels.
    """
    plt = pyplot()
    keys = list(swings)[:top][::-1]
    fig, ax = plt.subplots(figsize=(9, 0.45 * len(keys) + 1.6), layout='constrained')
    mid = math.degrees(nominal_rad)
    for i, k in enumerate(keys):
        lo, hi = (math.degrees(x) if x is not None else mid for x in swings[k])
        ax.barh(i, lo - mid, left=mid, color='tab:blue', alpha=0.8,
                label='lowest 10 % of the parameter' if i == 0 else None)
        ax.barh(i, hi - mid, left=mid, color='tab:orange', alpha=0.8,
                label='highest 10 % of the parameter' if i == 0 else None)
    labels = [_label(k, shares, correlations) for k in keys]
    ax.set_yticks(range(len(keys)), labels, fontsize=8)
    ax.axvline(mid, color='k', linewidth=0.8)
    ax.set_xlabel('median peak upper bound, deg (axis: the median over all samples)')
    ax.legend(fontsize=8, loc='lower right')
    ax.set_title(title or 'What drives the peak yaw (first-order variance share)', fontsize=10)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
