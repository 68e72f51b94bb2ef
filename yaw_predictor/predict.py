# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Batch prediction of a case: the table behind `yaw-predictor predict`."""

import csv

import numpy as np

from .case import sample_distances
from .physics import critical, wkb
from .physics.coefficients import coefficient_function, sample_path
from .physics.reference import solve_numerical

COLUMNS = ('s_m', 'time_s', 'altitude_m', 'density_kg_m3', 'speed_m_s', 'roll_rate_rad_s',
           'nutation_rate_rad_s', 'precession_rate_rad_s', 'nutation_amp_rad',
           'precession_amp_rad', 'yaw_lower_rad', 'yaw_upper_rad', 'beta_rad', 'alpha_rad',
           'wkb_delta', 'wkb_delta_max', 'regime',
           # Extensions beyond the spec's minimum:
           'mach', 'gamma_rad', 'k_1_m', 'critical_density_kg_m3')


def predict(case, method='wkb'):
    """
    Predict the yaw motion along the case's path; returns (columns dict, summary dict).

    method 'wkb': the closed-form theory. method 'exact': beta, alpha and the bounds from
    the numerical solution of Eq. 3 (each WKB mode's start state integrated exactly,
    so the bounds are |m0| +- |m1| of the exact modes); rates, delta and regime stay WKB.
    """
    if method not in ('wkb', 'exact'):
        raise ValueError(f'unknown method {method!r}')
    s = sample_distances(case)
    c = sample_path(case.path, case.vehicle, case.atmosphere, s,
                    with_gravity=case.gravity_damping)
    r = wkb.evaluate(c, case.xi0, case.dxi0_ds)
    lower, upper, amp_n, amp_p, xi = r.lower, r.upper, r.nutation_amp, r.precession_amp, r.xi
    if method == 'exact':
        at = coefficient_function(case.path, case.vehicle, case.atmosphere,
                                  with_gravity=case.gravity_damping)
        # Start states of the two fitted WKB modes (they add up to xi0, dxi0_ds).
        m = r.mode_start
        xn, _ = solve_numerical(s, at, m[0][0], m[0][1])
        xp, _ = solve_numerical(s, at, m[1][0], m[1][1])
        amp_n, amp_p = np.abs(xn), np.abs(xp)
        xi = xn + xp
        upper, lower = amp_n + amp_p, np.abs(amp_n - amp_p)
    rho_max = float(np.max(c.density))
    rho_cr = critical.physical_root(c.k, c.D, c.M, c.G, c.T, rho_max=rho_max,
                                    pg=wkb.gravity_terms(c)[0])
    cross = critical.first_crossing(s, c.density, rho_cr)
    cols = {
        's_m': s, 'time_s': c.time, 'altitude_m': c.altitude, 'density_kg_m3': c.density,
        'speed_m_s': c.speed, 'roll_rate_rad_s': c.roll_rate,
        'nutation_rate_rad_s': r.nutation_rate * c.speed,
        'precession_rate_rad_s': r.precession_rate * c.speed,
        'nutation_amp_rad': amp_n, 'precession_amp_rad': amp_p,
        'yaw_lower_rad': lower, 'yaw_upper_rad': upper,
        'beta_rad': xi.real, 'alpha_rad': xi.imag,
        'wkb_delta': np.abs(r.delta), 'wkb_delta_max': r.delta_max,
        'regime': r.regime_names, 'mach': c.mach, 'gamma_rad': c.gamma, 'k_1_m': c.k,
        'critical_density_kg_m3': rho_cr,
    }
    summary = {
        'method': method,
        'gravity_damping': bool(case.gravity_damping and c.P_gravity is not None),
        'end_reason': case.path.end_reason,
        'peak_upper_rad': float(np.max(upper)),
        'peak_upper_altitude_m': float(c.altitude[np.argmax(upper)]),
        'final_upper_rad': float(upper[-1]),
        'wkb_delta_max': float(r.delta_max[-1]),
        'critical_altitude_m': None,
        'critical_density_kg_m3': None,
        'non_oscillatory_rows': int(np.sum(~r.oscillatory)),
    }
    if cross is not None:
        s_cr, i = cross
        f = (s_cr - s[i]) / (s[i + 1] - s[i])
        lerp = (1.0 - f, f)
        summary['critical_altitude_m'] = float(lerp @ c.altitude[i:i + 2])
        summary['critical_density_kg_m3'] = float(lerp @ rho_cr[i:i + 2])
    return cols, summary


def write_csv(path, cols):
    """Write the columns in COLUMNS order; floats with 10 significant digits."""
    n = len(cols['s_m'])
    with open(path, 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        data = [cols[k] for k in COLUMNS]
        for i in range(n):
            w.writerow([d[i] if isinstance(d[i], str) else
                        ('' if not np.isfinite(d[i]) else f'{d[i]:.10g}') for d in data])
