# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Batch prediction of a case: the table behind `yaw-predictor predict` and the API."""

import csv

import numpy as np

from yaw_predictor.flight.case import sample_distances
from yaw_predictor.prediction import confidence
from yaw_predictor.prediction import forced
from yaw_predictor.theory import critical, wkb, wkb_compiled
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory.coefficients import coefficient_function, path_has_gravity, sample_path
from yaw_predictor.theory.reference import solve_numerical

COLUMNS = ('s_m', 'time_s', 'altitude_m', 'density_kg_m3', 'speed_m_s', 'roll_rate_rad_s',
           'nutation_rate_rad_s', 'precession_rate_rad_s', 'nutation_amp_rad',
           'precession_amp_rad', 'yaw_lower_rad', 'yaw_upper_rad', 'beta_rad', 'alpha_rad',
           'wkb_delta', 'wkb_delta_max', 'regime', 'yaw_lower_conf_rad', 'yaw_upper_conf_rad',
           # Extensions beyond the spec's minimum:
           'mach', 'gamma_rad', 'k_1_m', 'critical_density_kg_m3') + forced.COLUMNS


_REGIME_NAMES = np.asarray(wkb.REGIME_NAMES)


def _compiled_columns(case, s):
    """
    Return (columns, gravity, the engine's columns) by the compiled engine (wkb_compiled).

    The engine's columns carry the forced response where forced.applies (gravity).
    """
    st = case.path.state(s)
    gravity = bool(case.gravity_damping and path_has_gravity(case.path))
    # case.dxi0_ds evaluates the path at 0 once more (scipy's dense output): s[0] is 0.
    dxi0 = (case.xi_rate0 / float(st.speed[0]) if len(s) and s[0] == 0.0
            else case.dxi0_ds)
    engine_out, _, _ = wkb_compiled.evaluate_path(st, case.atmosphere, case.vehicle,
                                                  K.KD_CORRECTED, gravity, case.xi0, dxi0,
                                                  forced=forced.applies(case))
    out = {**engine_out, **engine_out.get('free', {})}
    speed = np.asarray(st.speed, float)
    cols = {
        's_m': s, 'time_s': st.time, 'altitude_m': st.altitude, 'density_kg_m3': out['density'],
        'speed_m_s': speed, 'roll_rate_rad_s': st.roll_rate * np.ones_like(speed),
        'nutation_rate_rad_s': out['nutation_rate'],
        'precession_rate_rad_s': out['precession_rate'],
        'nutation_amp_rad': out['nutation_amp'], 'precession_amp_rad': out['precession_amp'],
        'yaw_lower_rad': out['lower'], 'yaw_upper_rad': out['upper'],
        'beta_rad': out['beta'], 'alpha_rad': out['alpha'],
        'wkb_delta': out['delta'], 'wkb_delta_max': out['delta_max'],
        'regime': _REGIME_NAMES.take(out['regime'].astype(np.intp)),
        'mach': out['mach'], 'gamma_rad': st.gamma, 'k_1_m': out['k'],
        'critical_density_kg_m3': out['critical_density'],
    }
    return cols, gravity, engine_out


def predict(case, method='wkb', with_confidence=True):
    """
    Predict the yaw motion along the case's path; returns (columns dict, summary dict).

    method 'wkb': the closed-form theory. method 'exact': beta, alpha and the bounds from
    the numerical solution of Eq. 3 (each WKB mode's start state integrated exactly,
    so the bounds are |m0| +- |m1| of the exact modes); rates, delta and regime stay WKB.
    The compiled batch engine (theory/wkb_compiled.py) in either case.
    """
    if method not in ('wkb', 'exact'):
        raise ValueError(f'unknown method {method!r}')
    s = sample_distances(case)
    cols, gravity, engine_out = _compiled_columns(case, s)
    if method == 'exact':
        at = coefficient_function(case.path, case.vehicle, case.atmosphere,
                                  with_gravity=case.gravity_damping)
        # Start states of the two fitted WKB modes (they add up to xi0, dxi0_ds).
        c = sample_path(case.path, case.vehicle, case.atmosphere, s,
                        with_gravity=case.gravity_damping)
        r = wkb.evaluate(c, case.xi0, case.dxi0_ds, motion=False,
                         forcing=case.vehicle if forced.applies(case) else None)
        m = r.mode_start
        xn, _ = solve_numerical(s, at, m[0][0], m[0][1])
        xp, _ = solve_numerical(s, at, m[1][0], m[1][1])
        amp_n, amp_p = np.abs(xn), np.abs(xp)
        xi = xn + xp
        cols.update({'nutation_amp_rad': amp_n, 'precession_amp_rad': amp_p,
                     'yaw_upper_rad': amp_n + amp_p, 'yaw_lower_rad': np.abs(amp_n - amp_p),
                     'beta_rad': xi.real, 'alpha_rad': xi.imag})
    # The path's curvature as a forcing of Eq. 3 (docs/curvature.md).
    forcing = forced.add_forced(case, s, cols, method, engine_out,
                                r.forced if method == 'exact' else None)
    if with_confidence:   # bounds at case.bound_confidence (predict.confidence)
        cols['yaw_lower_conf_rad'], cols['yaw_upper_conf_rad'] = confidence.case_bounds(
            case, cols, lambda c: predict(c, 'wkb', with_confidence=False)[0])
    upper, alt = cols['yaw_upper_rad'], cols['altitude_m']
    rho_cr = cols['critical_density_kg_m3']
    cross = critical.first_crossing(s, cols['density_kg_m3'], rho_cr)
    summary = {
        'method': method,
        'gravity_damping': bool(gravity),
        'path_curvature': forced.applies(case),
        'model': case.model.record(applies=path_has_gravity(case.path)),
        'end_reason': case.path.end_reason,
        'peak_upper_rad': float(np.max(upper)),
        'peak_upper_altitude_m': float(alt[np.argmax(upper)]),
        'final_upper_rad': float(upper[-1]),
        'wkb_delta_max': float(cols['wkb_delta_max'][-1]),
        'critical_altitude_m': None,
        'critical_density_kg_m3': None,
        'non_oscillatory_rows': int(np.sum(cols['regime'] == wkb.REGIME_NAMES[2])),
        **forcing,
    }
    if cross is not None:
        s_cr, i = cross
        f = (s_cr - s[i]) / (s[i + 1] - s[i])
        lerp = (1.0 - f, f)
        summary['critical_altitude_m'] = float(lerp @ alt[i:i + 2])
        summary['critical_density_kg_m3'] = float(lerp @ rho_cr[i:i + 2])
    if with_confidence:   # its peak where the WKB is trusted (beyond, the band is vast)
        trusted = cols['wkb_delta_max'] <= K.TRUST_LIMIT
        summary.update(bound_confidence=case.bound_confidence, peak_upper_conf_trusted_rad=(
            float(np.max(cols['yaw_upper_conf_rad'][trusted])) if trusted.any() else None))
    return cols, summary


class Prediction(dict):
    """The columns of a prediction (name -> numpy array, batch.COLUMNS) and its `summary`."""

    def __init__(self, cols, summary):
        super().__init__(cols)
        self.summary = summary


def predict_columns(case, method='wkb'):
    """
    Predict the yaw motion of a case: the public `yaw_predictor.predict`.

    case: a Case (load_case) or the path of a case YAML file. method: 'wkb' (the
    closed form) or 'exact' (the numerical solution of Eq. 3 for the bounds and the
    motion). Returns a Prediction: the CSV's columns as arrays, `.summary` beside them.
    """
    if not hasattr(case, 'path'):
        from yaw_predictor.flight.case import load_case
        case = load_case(case)
    cols, summary = predict(case, method=method)
    return Prediction(cols, summary)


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
