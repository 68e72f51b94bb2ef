# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The 6-DOF validation figure of one case (validation/validate_6dof.py)."""

import math

import numpy as np

from yaw_predictor.plotting import pyplot

# Theory variants of the validation: (key, label, colour).
STYLES = (('eq3', 'Eq. 3 (paper)', 'tab:red'),
          ('eq3_gravity', "Eq. 3 + gravity's damping", 'tab:orange'),
          ('default', 'default: + path curvature forcing', 'tab:blue'))


def plot_sixdof_case(out, path):
    """
    Write the figure of one validated case: |xi| and the bounds; rates; the forced share.

    out: validate_6dof.analyse's result (case, xi, vehicle, results per variant with
    'c', 'fit', 'modal' and, for the default variant, 'forced').
    """
    plt = pyplot()
    case, xi, res = out['case'], out['xi'], out['results']
    base = res['eq3']
    c = base['c']
    t, h_km = c.time, c.altitude / 1e3
    fig, ax = plt.subplots(3, 1, figsize=(7.2, 9.0), dpi=80)
    ax[0].plot(t, np.degrees(np.abs(xi)), color='k', lw=0.6, label='RocketPy |xi| (total AoA)')
    for key, label, colour in STYLES:
        if key not in res:
            continue
        r = res[key]['fit'].result
        ax[0].plot(t, np.degrees(r.upper), color=colour, lw=1.1, label=f'bounds, {label}')
        ax[0].plot(t, np.degrees(r.lower), color=colour, lw=0.8)
    ax[0].axvspan(t[0], t[base['fit'].window].max(), color='0.85', label='fit window')
    ax[0].set_yscale('log')
    top = max(float(np.max(np.degrees(np.abs(xi)))), 1e-3)
    ax[0].set_ylim(top * 1e-3, top * 3.0)
    ax[0].set_xlabel('time since burnout (s)')
    ax[0].set_ylabel('angle of attack (deg)')
    ax[0].set_title(f'{case.name}: 6-DOF total angle of attack and predicted bounds',
                    fontsize=10)
    ax[0].legend(fontsize=7, loc='lower left')
    sec = ax[0].secondary_xaxis('top', functions=(
        lambda x: np.interp(x, t, h_km), lambda y: np.interp(y, h_km, t)))
    step = 10 if h_km[-1] - h_km[0] > 25 else 2
    sec.set_xticks(np.arange(step * math.ceil(h_km[0] / step), h_km[-1], step))
    sec.set_xlabel('altitude (km)', fontsize=8)

    m, r = base['modal'], base['fit'].result
    every = slice(None, None, max(1, len(m.time) // 45))
    hm = np.interp(m.time, t, h_km)[every]
    ax[1].plot(h_km, r.nutation_rate * c.speed, color='tab:red', label='Eq. 42 nutation')
    ax[1].plot(h_km, r.precession_rate * c.speed, color='tab:orange',
               label='Eq. 42 precession')
    ax[1].plot(hm, m.fast[every], 'o', ms=3, color='k', mfc='none',
               label='RocketPy nutation (matrix pencil)')
    ax[1].plot(hm, m.slow[every], 's', ms=3, color='k', mfc='none',
               label='RocketPy precession (matrix pencil)')
    ax[1].set_xlabel('altitude (km)')
    ax[1].set_ylabel('modal frequency (rad/s)')
    ax[1].legend(fontsize=7)
    ax[1].grid(alpha=0.3)

    if 'default' in res and res['default'].get('forced') is not None:
        fr = res['default']['forced']
        ax[2].plot(t, np.degrees(np.abs(xi)), color='k', lw=0.6, label='RocketPy |xi|')
        ax[2].plot(t, np.degrees(fr.envelope), color='tab:blue',
                   label='forced response |a_n| + |a_p| (yaw_forced_rad)')
        rep = np.degrees(np.abs(fr.repose))
        ax[2].plot(t, rep, color='tab:green', ls='--', label='quasi-steady repose |f/Q|')
        if fr.flag.any():
            ax[2].plot(t[fr.flag], np.degrees(np.abs(fr.xi))[fr.flag], '.', ms=2,
                       color='tab:purple', label='flagged (numerical forced response)')
        ax[2].set_yscale('log')
        ax[2].set_ylim(top * 1e-4, top * 3.0)
        ax[2].set_xlabel('time since burnout (s)')
        ax[2].set_ylabel('deg')
        ax[2].legend(fontsize=7, loc='upper left')
        ax[2].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_confidence_band(outs, path, key='default'):
    """
    Write the bounds at confidence p against the 6-DOF yaw, one row per case.

    outs: validate_6dof.analyse's results; the bounds are replay's (the 'pred' of the
    variant `key`: nominal lower, upper and the band lower_conf..upper_conf). Left: |xi|
    and the bounds; right: the 6-DOF local peaks and the upper bound at p over the
    nominal upper bound, where the margin is visible.
    """
    from scipy.signal import find_peaks
    plt = pyplot()
    n = len(outs)
    fig, axes = plt.subplots(n, 2, figsize=(10.0, 2.5 * n), dpi=80, squeeze=False,
                             gridspec_kw={'width_ratios': (3, 2)})
    for row, out in zip(axes, outs):
        res = out['results'][key]
        c, pred = res['c'], res['pred']
        t, mag = c.time, np.abs(out['xi'])
        ax = row[0]
        ax.fill_between(pred.time, np.degrees(np.maximum(pred.lower_conf, 1e-12)),
                        np.degrees(pred.upper_conf), color='tab:blue', alpha=0.2, lw=0,
                        label=f'bounds at p = {pred.bound_confidence:g}')
        ax.plot(t, np.degrees(mag), color='k', lw=0.6, label='RocketPy |xi| (total AoA)')
        ax.plot(pred.time, np.degrees(pred.upper), color='tab:blue', lw=0.9,
                label='nominal bounds')
        ax.plot(pred.time, np.degrees(pred.lower), color='tab:blue', lw=0.6)
        start = pred.fit.get('window_start_s', pred.time[0])
        end = pred.fit.get('window_end_s', start)
        ax.axvspan(start, end, color='0.85', label='fit window')
        top = max(float(np.degrees(np.max(mag))), 1e-3)
        ax.set_yscale('log')
        ax.set_ylim(top * 1e-3, top * 3.0)
        m = res['metrics']
        ax.set_title(f'{out["case"].name}: at p coverage {m["conf_coverage"]:.1%}, '
                     f'median upper_p / peak {m["conf_ratio_median"]:.3f}', fontsize=9)
        ax.set_ylabel('deg')
        ax.grid(alpha=0.3)
        ax = row[1]
        up = np.interp(t, pred.time, pred.upper)
        peaks, _ = find_peaks(mag)
        peaks = peaks[t[peaks] > end]
        ax.plot(pred.time, pred.upper_conf / pred.upper, color='tab:blue', lw=1.0,
                label='upper at p / nominal upper')
        ax.plot(t[peaks], mag[peaks] / up[peaks], '.', ms=4, color='k',
                label='6-DOF local peak / nominal upper')
        ax.axhline(1.0, color='0.5', lw=0.6)
        ax.axvspan(start, end, color='0.85')
        ax.set_ylim(0.97, 1.03)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc='lower left')
    axes[0, 1].legend(fontsize=7, loc='lower right')
    for ax in axes[-1]:
        ax.set_xlabel('time since burnout (s)')
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
