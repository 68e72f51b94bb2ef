# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""PNG figures for people: prediction profiles (matplotlib, Agg backend, no display)."""

import math

import numpy as np

from yaw_predictor.plotting import pyplot


def plot_prediction(cols, summary, path, title='yaw prediction'):
    """Write a three-panel PNG: yaw bounds, modal frequencies and WKB error vs altitude."""
    plt = pyplot()
    h = np.asarray(cols['altitude_m']) / 1000.0
    fig, ax = plt.subplots(1, 3, figsize=(13, 5), sharey=True)
    deg = 180.0 / math.pi
    total = np.hypot(cols['beta_rad'], cols['alpha_rad']) * deg
    ax[0].plot(total, h, color='0.6', lw=0.6, label='|xi| predicted motion')
    ax[0].plot(np.asarray(cols['yaw_upper_rad']) * deg, h, 'C3', label='upper bound')
    ax[0].plot(np.asarray(cols['yaw_lower_rad']) * deg, h, 'C0', label='lower bound')
    if summary.get('critical_altitude_m') is not None:
        for a in ax:
            a.axhline(summary['critical_altitude_m'] / 1000.0, color='k', ls='--', lw=0.8)
        ax[0].text(ax[0].get_xlim()[1] * 0.98, summary['critical_altitude_m'] / 1000.0,
                   'critical density', ha='right', va='bottom', fontsize=8)
    ax[0].set_xscale('log')
    ax[0].set_xlabel('total yaw (deg)')
    ax[0].set_ylabel('altitude (km)')
    ax[0].legend(fontsize=8, loc='upper left')   # the bounds run low right
    two_pi = 2 * math.pi
    ax[1].plot(np.asarray(cols['nutation_rate_rad_s']) / two_pi, h, 'C2', label='nutation')
    ax[1].plot(np.asarray(cols['precession_rate_rad_s']) / two_pi, h, 'C4',
               label='precession')
    ax[1].plot(np.asarray(cols['roll_rate_rad_s']) / two_pi, h, 'k:', lw=0.8,
               label='roll rate')
    ax[1].set_xlabel('frequency (Hz)')
    ax[1].legend(fontsize=8)
    ax[2].plot(np.maximum(cols['wkb_delta'], 1e-12), h, color='0.5', lw=0.6,
               label='|delta| (Eq. 28)')
    ax[2].plot(np.maximum(cols['wkb_delta_max'], 1e-12), h, 'C1', label='running max')
    ax[2].axvline(0.1, color='C3', ls=':', lw=0.8)
    ax[2].text(0.1, h.min(), ' 0.1', color='C3', fontsize=8)
    ax[2].set_xscale('log')
    ax[2].set_xlabel('WKB error')
    ax[2].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
