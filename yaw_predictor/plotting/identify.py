# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""identify's figure: the measured yaw against the prior and the identified motion."""

import math

import numpy as np

from yaw_predictor.plotting import pyplot


def plot_identify(result, path):
    """
    Write a PNG: measured yaw against the fitted and the prior WKB motion, residual.

    result: an analysis.identify.IdentifyResult (read through its attributes and
    summary(), so this layer imports nothing of analysis).
    """
    plt = pyplot()

    t = result.time
    fig, ax = plt.subplots(3, 1, figsize=(7.5, 7.5), dpi=80, sharex=True)
    for k, (part, lab) in enumerate(((np.real, 'beta'), (np.imag, 'alpha'))):
        ax[k].plot(t, np.degrees(part(result.measured)), '.', ms=1.5, color='0.4',
                   label='measured')
        ax[k].plot(t, np.degrees(part(result.prior_fitted)), color='tab:orange', lw=0.8,
                   label='prior vehicle (amplitudes fitted)')
        ax[k].plot(t, np.degrees(part(result.fitted)), color='tab:blue', lw=0.8,
                   label='identified')
        ax[k].set_ylabel(f'{lab} (deg)')
    ax[0].legend(fontsize=7, loc='upper right')
    units = result.summary()['units']
    txt = ', '.join(f'{n} = {result.values[n]:.4g} +- {result.sigma[n]:.2g} {units[n]}'
                    for n in result.names)
    ax[0].set_title(f'identify at Mach {result.reference_mach:.2f}: {txt}', fontsize=8)
    ax[2].plot(t, np.degrees(np.abs(result.measured - result.fitted)), lw=0.6,
               label='|measured - identified|')
    ax[2].axhline(math.degrees(result.noise_rms * math.sqrt(2)), color='k', ls=':',
                  label='noise rms (complex)')
    ax[2].set_ylabel('residual (deg)')
    ax[2].set_xlabel('time (s)')
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
