# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The batch engine's test oracle: the WKB solution and the forced response on numpy arrays.

The product has one batch engine, theory/wkb_compiled.py (wkb.evaluate, predict, the
forecast, replay and identify call it). This module is the same solution broadcast over
numpy arrays, with the same kernels (theory/kernels.py), differences and quadrature
(theory/quadrature.py), and leading axes (a stack of cases, shape (..., n)), so that
the tests can hold the compiled stages to it, to rounding
(test/unit/test_kernel_agreement.py, test_curvature.py).
"""

import numpy as np

from yaw_predictor.flight.case import sample_distances
from yaw_predictor.prediction import confidence
from yaw_predictor.prediction.forced import applies
from yaw_predictor.theory import critical
from yaw_predictor.theory import curvature as C
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory import wkb as W
from yaw_predictor.theory.coefficients import sample_path
from yaw_predictor.theory.jit import njit
from yaw_predictor.theory.quadrature import cumulative_integral, gradient


def modal_u(re, im, G):
    """
    Return u = v + i w with sign(v) = sign(G) (nutation/precession labelling).

    Returns (v, w, sign) where sign = +-1 multiplies the principal root; along a path
    (the last axis) the sign is that of G at its first sample (kernels.branch_sign),
    fixed for the path.
    """
    g = np.broadcast_to(G, np.shape(re))[..., :1] if np.ndim(re) else G
    sign = K.branch_sign(g)
    with np.errstate(divide='ignore', invalid='ignore'):
        v, w = K.modal_root(re, im, sign)
    return v, w, (sign if np.ndim(sign) else float(sign))


def wkb_delta(F, s, F1=None, F_safe=None):
    """
    Eq. 28 (kernels.eq28_delta) from samples of F = u^2 (complex) over s.

    F1 (= quadrature.gradient(F, s)) may be passed when the caller already has it; F_safe is
    accepted for compatibility (the kernel floors |F| itself).
    """
    if F1 is None:
        F1 = gradient(F, s)
    return K.eq28_delta(F, F1, gradient(F1, s))


def mode_log_derivatives(rho, D, G, F, dF_ds, u, pg=0.0):
    """d(ln xi_n)/dS and d(ln xi_p)/dS (complex, 1/m) at a point (pg: normal_form_u2)."""
    return K.mode_log_derivatives(rho * D + pg, G, F, dF_ds, u)


def evaluate(c, xi0, dxi0_ds, fit_index=0, motion=True, printed=False, delta='numeric'):
    """
    WKB motion along PathCoefficients `c` with xi = xi0, dxi/dS = dxi0_ds at fit_index.

    xi0 (rad) and dxi0_ds (rad/m) are complex: beta + i alpha and its S-derivative
    (a time rate divided by the speed). The arrays of `c` may carry leading axes
    (a grid of cases, shape (..., n)); xi0, dxi0_ds then broadcast to (...).
    motion=False skips the phase of the total motion (xi), which is most of the cost,
    when only bounds and rates are wanted. delta='numeric' differentiates the sampled
    F twice (every variation along a smooth path included); delta='local' uses
    local_delta (needs c.dk_ds), which stays meaningful on noisy measured paths.
    """
    s, rho = c.s, c.density
    pg, dpg = W.gravity_terms(c)
    re, im = W.normal_form_u2(rho, c.k, c.D, c.M, c.T, c.G, c.dD_ds, c.dG_ds, printed, pg, dpg)
    v, w, sign = modal_u(re, im, c.G)
    u = W._complex(v, w)
    F = W._complex(re, im)
    # Re P: rho D, plus gravity's share where the coefficients carry it.
    rho_d = K.damping_re_p(rho, c.D, pg)
    if np.shape(rho_d) == np.shape(c.G) == np.shape(v):
        # One pass over the four integrands (the same arithmetic, row by row).
        int_rho_D, int_G, int_v, int_w = cumulative_integral(np.stack((rho_d, c.G, v, w)), s)
    else:
        int_rho_D = cumulative_integral(rho_d, s)
        int_G = cumulative_integral(c.G, s)
        int_v = cumulative_integral(v, s)
        int_w = cumulative_integral(w, s)
    # |u|^(-1/2) = |F|^(-1/4); log-amplitudes of the unit-coefficient modes.
    log_amp_n, log_amp_p = K.mode_log_amplitudes(int_rho_D, np.sqrt(re * re + im * im), int_w)
    dF = gradient(F, s)
    if delta == 'local':
        delta = W.local_delta(rho, c.k, c.dk_ds, c.D, c.M, c.T, c.G, printed)
    else:
        delta = wkb_delta(F, s, F1=dF)

    j = fit_index

    def at(a):
        return np.broadcast_to(a, re.shape)[..., j]

    r_n, r_p = mode_log_derivatives(at(rho), at(c.D), at(c.G), F[..., j], dF[..., j],
                                    u[..., j], at(pg))
    pc, ps = K.half_phase(v[..., j], w[..., j], np.squeeze(sign, -1)
                          if np.ndim(sign) else sign)
    mode_n, mode_p = K.unit_modes(log_amp_n[..., j], log_amp_p[..., j], int_G[..., j],
                                  int_v[..., j], pc, ps)
    K0, K1 = W.fit_amplitudes(np.asarray(xi0, complex), np.asarray(dxi0_ds, complex),
                              mode_n, mode_p, r_n, r_p)
    k0 = np.asarray(K0)[..., None] if np.ndim(K0) else K0
    k1 = np.asarray(K1)[..., None] if np.ndim(K1) else K1

    amp_n = K.scaled_amplitude(np.abs(k0), log_amp_n)
    amp_p = K.scaled_amplitude(np.abs(k1), log_amp_p)
    upper = amp_n + amp_p
    lower = np.abs(amp_n - amp_p)
    xi = None
    if motion:
        # Real cos/sin instead of complex exp: complex transcendentals are slow in numpy.
        pc, ps = K.half_phase(v, w, sign)
        e_n, e_p = K.scaled_amplitude(1.0, log_amp_n), K.scaled_amplitude(1.0, log_amp_p)
        m_n, m_p = K.modal_motion(e_n, e_p, k0, k1, int_G, int_v, pc, ps)
        xi = m_n + m_p

    oscillatory = np.broadcast_to(K.oscillatory(re, c.G, c.M), re.shape)
    growth = K.growth_rate(amp_n, amp_p, rho_d, K.log_rate(F, dF), w)
    regime = K.regime(oscillatory, growth).astype(np.int8)
    dabs = np.abs(delta)
    nutation_rate, precession_rate = K.modal_rates(c.G, v)
    return W.WKBResult(
        s=s, u=u, nutation_rate=nutation_rate, precession_rate=precession_rate,
        nutation_amp=amp_n, precession_amp=amp_p, lower=lower, upper=upper, xi=xi,
        delta=delta, delta_max=np.maximum.accumulate(dabs, axis=-1), oscillatory=oscillatory,
        regime=regime, K0=K0, K1=K1, int_rho_D=int_rho_D, int_G=int_G,
        int_u=W._complex(int_v, int_w),
        mode_start=((K0 * mode_n, K0 * mode_n * r_n), (K1 * mode_p, K1 * mode_p * r_p)),
        u2=F, branch_sign=sign)


def _recurse(s, dln, dlp, g, r_n, r_p, P, Q, f, flag, a_n, a_p, xf, start):
    """
    Step a_n, a_p (start's at s[0]) along the path; fill a_n, a_p, xf = a_n + a_p.

    start: (a_n, a_p, xi_f, xi_f') at s[0], complex (zeros: from rest).

    dln, dlp: the steps of the modes' complex logs (n - 1 of them); g: the source
    f / (2 i u); r_n, r_p: the modes' log-derivatives; P, Q, f: the forced Eq. 3;
    flag: samples where the modes fail (numerical solution across their steps).
    """
    n = s.shape[0]
    an, ap, x, dx = start[0], start[1], start[2], start[3]
    a_n[0] = an
    a_p[0] = ap
    xf[0] = x if flag[0] else an + ap
    for j in range(n - 1):
        h = s[j + 1] - s[j]
        if not flag[j] and not flag[j + 1]:
            an = K.forced_step(an, dln[j], g[j], g[j + 1], h)
            ap = K.forced_step(ap, dlp[j], -g[j], -g[j + 1], h)
        else:
            an, ap, x, dx = C._numerical_step(j, h, an, ap, x, dx, r_n, r_p, P, Q, f, flag)
        a_n[j + 1] = an
        a_p[j + 1] = ap
        xf[j + 1] = x if flag[j + 1] else an + ap


_recurse = njit(_recurse, _nrt=False, nogil=True)


def _mode_log_steps(ln_n, ln_p, int_g, int_v, pc, ps):
    """Return the steps of the unit modes' complex logs along the path (`mode_log_step`)."""
    half = pc + 1j * ps
    return C.mode_log_step(ln_n[:-1], ln_n[1:], ln_p[:-1], ln_p[1:], int_g[:-1], int_g[1:],
                           int_v[:-1], int_v[1:], half[:-1], half[1:])


# --- the numpy engine ---------------------------------------------------------------

def _mode_terms(c, r, printed=False):
    """Return u^2 (re, im), the half phase (pc, ps) and the modes' log-amplitudes."""
    pg = 0.0 if c.P_gravity is None else c.P_gravity
    dpg = 0.0 if c.dPg_ds is None else c.dPg_ds
    re, im = K.normal_form_u2(c.density, c.k, c.D, c.M, c.T, c.G, c.dD_ds, c.dG_ds,
                              K.kd_factor(printed), pg, dpg)
    sign = float(K.branch_sign(np.asarray(c.G, float).reshape(-1)[0]))
    pc, ps = K.half_phase(r.u.real, r.u.imag, sign)
    ln_n, ln_p = K.mode_log_amplitudes(r.int_rho_D, np.hypot(re, im), r.int_u.imag)
    return re, im, pc, ps, ln_n, ln_p


def forcing(c, vehicle, dgamma_ds=None):
    """
    Return the forcing f (complex, 1/m) along PathCoefficients c (kernels).

    dgamma_ds: the path's dgamma/dS (1/m), its Omega' then differenced on the samples;
    default the point-mass coast's gravity turn, with Omega' in closed form
    (kernels.coast_turn_rate_ds, as every compiled engine takes it).
    """
    cg = np.cos(c.gamma)
    mass_props, aero = vehicle.pack()
    cna, cd, _, _, _ = K.aero_at(c.mach, aero)
    pg = 0.0 if c.P_gravity is None else c.P_gravity
    if dgamma_ds is None:
        omega = K.path_turn_rate(K.gravity_turn(c.altitude, c.speed, cg), c.altitude, cg)
        domega = K.coast_turn_rate_ds(c.altitude, c.speed, np.sin(c.gamma), cg,
                                      K.coast_speed_log_rate(c.density, cd,
                                                             K.half_area_per_mass(mass_props),
                                                             pg))
    else:
        omega = K.path_turn_rate(dgamma_ds, c.altitude, cg)
        domega = gradient(omega, c.s)
    lift = K.eq4_lift(cna, cd, mass_props)
    return K.curvature_forcing(omega, domega, K.damping_re_p(c.density, c.D, pg), c.density,
                               lift, c.G)


def forced(c, r, vehicle, dgamma_ds=None, f=None, printed=False, delta_max0=0.0,
           start=None):
    """
    Return the forced response along PathCoefficients c, WKBResult r (numpy engine).

    r: wkb.evaluate(c, ...) (its integrals and u); f: the forcing (default
    `forcing`); printed: the paper's k D (as wkb.evaluate); delta_max0: Eq. 28's
    running max before the path's first sample (a forecast from a flight under way):
    above TRUST_LIMIT the modes are failed from the start (`carried_flags`); start:
    (xi_f, xi_f') at the first sample (rad, rad/m: a forecast continuing the streaming
    engine's forced response), default zero, split onto this path's own modes there
    (`split_onto_modes`), so the labels of another engine's modes do not matter.
    Returns a ForcedResponse.
    """
    s = np.asarray(c.s, float)
    if f is None:
        f = forcing(c, vehicle, dgamma_ds)
    pg = 0.0 if c.P_gravity is None else c.P_gravity
    u = np.asarray(r.u)
    re, im, pc, ps, ln_n, ln_p = _mode_terms(c, r, printed)
    F = re + 1j * im
    dln, dlp = _mode_log_steps(ln_n, ln_p, r.int_G, r.int_u.real, pc, ps)
    re_p = K.damping_re_p(c.density, c.D, pg)
    dF = gradient(F, s)
    r_n, r_p = K.mode_log_derivatives(re_p, c.G, F, dF, u)
    P, Q = K.eq3_pq(c.density, c.D, c.M, c.T, c.G, pg)
    flag = C.carried_flags(np.abs(r.delta), ~np.asarray(K.oscillatory(re, c.G, c.M))
                           | (np.abs(r.delta) > K.TRUST_LIMIT) | (delta_max0 > K.TRUST_LIMIT))
    g = K.forced_source(f, u)
    n = len(s)
    out = [np.empty(n, complex) for _ in range(3)]
    b = np.broadcast_to
    with np.errstate(all='ignore'):
        state0 = np.zeros(4, complex) if start is None else np.array(C.split_onto_modes(
            complex(start[0]), complex(start[1]), bool(flag[0]),
            complex(b(r_n, (n,))[0]), complex(b(r_p, (n,))[0])), complex)
        _recurse(s, dln.astype(complex), dlp.astype(complex), b(g, (n,)).astype(complex),
                 b(r_n, (n,)).astype(complex), b(r_p, (n,)).astype(complex),
                 b(P, (n,)).astype(complex), b(Q, (n,)).astype(complex),
                 b(f, (n,)).astype(complex), np.ascontiguousarray(flag), *out, state0)
        repose = K.repose_yaw(f, c.density, c.M, c.T, c.G)
    return C.ForcedResponse(a_n=out[0], a_p=out[1], xi=out[2], flag=flag, forcing=f,
                            repose=repose)


def free_modes(c, r, printed=False):
    """Return the free modes m_n = K0 y_n, m_p = K1 y_p (complex) of a WKBResult."""
    _, _, pc, ps, ln_n, ln_p = _mode_terms(c, r, printed)
    y_n, y_p = K.unit_modes(ln_n, ln_p, r.int_G, r.int_u.real, pc, ps)
    return r.K0 * y_n, r.K1 * y_p


def predict(case, with_confidence=True):
    """
    Return (columns, summary) of batch.predict with method 'wkb', on this oracle.

    The summary holds the keys the tests compare: the peak, final and free bounds,
    the WKB error's max, the critical altitude, the non-oscillatory rows and whether
    the forcing applies.
    """
    s = sample_distances(case)
    c = sample_path(case.path, case.vehicle, case.atmosphere, s,
                    with_gravity=case.gravity_damping)
    r = evaluate(c, case.xi0, case.dxi0_ds)
    with np.errstate(divide='ignore', invalid='ignore'):
        rho_cr = critical.physical_root(c.k, c.D, c.M, c.G, c.T,
                                        rho_max=float(np.max(c.density)),
                                        pg=W.gravity_terms(c)[0])
    cols = {
        's_m': s, 'time_s': c.time, 'altitude_m': c.altitude, 'density_kg_m3': c.density,
        'speed_m_s': c.speed, 'roll_rate_rad_s': c.roll_rate,
        'nutation_rate_rad_s': r.nutation_rate * c.speed,
        'precession_rate_rad_s': r.precession_rate * c.speed,
        'nutation_amp_rad': r.nutation_amp, 'precession_amp_rad': r.precession_amp,
        'yaw_lower_rad': r.lower, 'yaw_upper_rad': r.upper,
        'beta_rad': r.xi.real, 'alpha_rad': r.xi.imag,
        'wkb_delta': np.abs(r.delta), 'wkb_delta_max': r.delta_max,
        'regime': np.asarray(W.REGIME_NAMES)[r.regime], 'mach': c.mach, 'gamma_rad': c.gamma,
        'k_1_m': c.k, 'critical_density_kg_m3': rho_cr,
        'yaw_lower_free_rad': r.lower, 'yaw_upper_free_rad': r.upper,
    }
    n = len(s)
    summary = {'peak_upper_free_rad': float(np.max(r.upper)),
               'final_upper_free_rad': float(r.upper[-1]),
               'path_curvature_forcing': applies(case)}
    if applies(case):
        cf = sample_path(case.path, case.vehicle, case.atmosphere, s, with_gravity=True)
        fr = forced(cf, r, case.vehicle)
        m_n, m_p = free_modes(cf, r)
        amp_n, amp_p, lower, upper = C.forced_bounds(m_n, m_p, fr)
        cols.update({'nutation_amp_rad': amp_n, 'precession_amp_rad': amp_p,
                     'yaw_upper_rad': upper, 'yaw_lower_rad': lower,
                     'beta_rad': cols['beta_rad'] + fr.xi.real,
                     'alpha_rad': cols['alpha_rad'] + fr.xi.imag,
                     'yaw_forced_rad': np.where(fr.flag, np.abs(fr.xi), fr.envelope),
                     'forced_flag': fr.flag.astype(np.int8)})
    else:
        cols.update(yaw_forced_rad=np.zeros(n), forced_flag=np.zeros(n, dtype=np.int8))
    if with_confidence:
        cols['yaw_lower_conf_rad'], cols['yaw_upper_conf_rad'] = confidence.case_bounds(
            case, cols, lambda other: predict(other, with_confidence=False)[0])
    upper = cols['yaw_upper_rad']
    cross = critical.first_crossing(s, c.density, rho_cr)
    crit = None
    if cross is not None:
        s_cr, i = cross
        f = (s_cr - s[i]) / (s[i + 1] - s[i])
        crit = float((1.0 - f) * c.altitude[i] + f * c.altitude[i + 1])
    summary.update(peak_upper_rad=float(np.max(upper)), final_upper_rad=float(upper[-1]),
                   wkb_delta_max=float(r.delta_max[-1]), critical_altitude_m=crit,
                   non_oscillatory_rows=int(np.sum(r.regime == K.REGIME_NON_OSCILLATORY)))
    return cols, summary
