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
