# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The path-curvature forcing in the batch prediction (theory/curvature.py, docs/curvature.md).

`add_forced` updates predict()'s columns in place: the forced response is added to the
motion (beta, alpha), the mode amplitudes and bounds become those of the forced motion
(m_n + a_n) + (m_p + a_p), and two columns say how much of the bound the forcing is
(`yaw_forced_rad`, |a_n| + |a_p|, or |xi_f| where flagged) and where the WKB modes fail
so that the forced response is the numerical one (`forced_flag`, 1 there); the free
motion's bounds stay beside them (`yaw_lower_free_rad`, `yaw_upper_free_rad`: linear in
the initial yaw, what the maps' amplifications and the streaming node give). It applies
with gravity's share of the damping on a path with gravity (the coast), else the
columns are 0.
"""

import numpy as np

from yaw_predictor.theory import curvature
from yaw_predictor.theory.coefficients import coefficient_function, path_has_gravity
from yaw_predictor.theory.reference import solve_numerical

COLUMNS = ('yaw_forced_rad', 'forced_flag', 'yaw_lower_free_rad', 'yaw_upper_free_rad')


def applies(case):
    """Tell whether the case's prediction carries the path-curvature forcing."""
    return bool(case.gravity_damping and case.path_curvature and path_has_gravity(case.path))


def _numerical(case, s, scale):
    """Return the forced response of Eq. 3 integrated numerically (zero start state)."""
    at = coefficient_function(case.path, case.vehicle, case.atmosphere, with_gravity=True)
    fa = curvature.forcing_function(case.path, case.vehicle, case.atmosphere)
    xf, _ = solve_numerical(s, at, 0j, 0j, forcing_at=fa, scale=scale, rtol=1e-9)
    return xf


def add_forced(case, s, cols, method='wkb', compiled=None, fr=None):
    """
    Add the forced response to predict()'s columns (module docstring); return a summary.

    compiled: the compiled engine's columns from wkb_compiled.evaluate_path(...,
    forced=True), which carry the forced response already (method 'wkb'). method
    'exact': the forced response from the numerical solution, added to the exact
    modes' bounds; fr, the WKB one (wkb.evaluate with the forcing, on the path
    sampled with gravity's share), gives its flags and the solver's scale.
    """
    n = len(s)
    # The free motion's bounds, linear in the initial yaw (the maps' amplifications).
    free = {'peak_upper_free_rad': float(np.max(cols['yaw_upper_rad'])),
            'final_upper_free_rad': float(cols['yaw_upper_rad'][-1])}
    cols['yaw_lower_free_rad'] = cols['yaw_lower_rad']
    cols['yaw_upper_free_rad'] = cols['yaw_upper_rad']
    if not applies(case):
        cols['yaw_forced_rad'] = np.zeros(n)
        cols['forced_flag'] = np.zeros(n, dtype=np.int8)
        return {'path_curvature_forcing': False, **free}
    if method == 'wkb':
        flag, forced = compiled['forced_flag'], compiled['forced']
        cols.update({'nutation_amp_rad': compiled['nutation_amp'],
                     'precession_amp_rad': compiled['precession_amp'],
                     'yaw_upper_rad': compiled['upper'], 'yaw_lower_rad': compiled['lower'],
                     'beta_rad': compiled['beta'], 'alpha_rad': compiled['alpha'],
                     'yaw_forced_rad': forced, 'forced_flag': flag})
        return _summary(cols, free, forced, flag)
    scale = max(float(np.max(np.abs(fr.xi))), abs(case.xi0), 1e-12)
    xf = _numerical(case, s, scale)
    amp_n, amp_p = cols['nutation_amp_rad'], cols['precession_amp_rad']
    forced = np.abs(xf)
    flag = fr.flag
    cols.update({'yaw_upper_rad': amp_n + amp_p + forced,
                 'yaw_lower_rad': np.maximum(np.abs(amp_n - amp_p) - forced, 0.0),
                 'beta_rad': cols['beta_rad'] + xf.real,
                 'alpha_rad': cols['alpha_rad'] + xf.imag,
                 'yaw_forced_rad': forced, 'forced_flag': flag.astype(np.int8)})
    return _summary(cols, free, forced, flag)


def _summary(cols, free, forced, flag):
    """Return add_forced's summary of the forced columns."""
    first = np.flatnonzero(flag)
    return {'path_curvature_forcing': True, **free,
            'peak_forced_rad': float(np.max(forced)),
            'forced_flagged_rows': int(flag.sum()),
            'forced_flag_from_altitude_m': (float(cols['altitude_m'][first[0]])
                                            if len(first) else None)}
