# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The map engine: the kernels of theory/kernels.py compiled over a grid of cases.

Every formula of the theory is a call of yaw_predictor/theory/kernels.py or
theory/curvature.py (the forced response), compiled into these loops (the kernels are
`register_jitable`), and so is every finite difference (theory/quadrature.py's
even-step form), and the coast's RK4 steps and end location are theory/coast.py's, the
forecast's integrator; what is written here is numerical machinery: the end-corrected
quadrature and the cubic Hermite sampling of the coast nodes.

Why compiled: on arrays of (cases, points) the same solution makes some sixty passes
over temporaries. Here each case is a few passes over its own points in a per-thread
scratch block that stays in cache, with `numba.prange` over blocks of cases, and the
coast RK4 is a scalar integrator per coast. Its test oracle is the same solution on
numpy arrays (test/maps_oracle.py, compared in test/unit/test_maps_numba.py);
test/integration/test_maps.py checks the maps against predict() case by case.

Compiled code is cached next to this file (`cache=True`), so the compile happens once
per installation; `needs_compile()` tells whether the next run will compile, for the
progress message.
"""

import os
import threading

import numba
from numba import njit, prange
import numpy as np

from yaw_predictor.flight.vehicle import AERO_KEYS
from yaw_predictor.theory import coast, curvature, jit, kernels as K
# d/dS at one sample of an even grid (inlined): the short name of the many calls below.
from yaw_predictor.theory.quadrature import even_difference_at as _fd

_OPTS = dict(cache=True, error_model='numpy')
# The per-case and per-coast code runs without numba's reference counting: it only
# reads and writes arrays its caller owns, and with it every array argument passed in
# the point loops costs an atomic increment and decrement (most of the kernel's time).
_NO_RC = dict(_OPTS, _nrt=False)
# Helpers called per point are inlined in numba's IR (as calls, LLVM did not inline
# them and passed every array as seven scalars).
_INLINE = dict(_NO_RC, inline='always')

C_KD = K.kd_factor(False)
# Path modes of the grid kernel.
MODE_COAST, MODE_SHARED, MODE_STRAIGHT = 0, 1, 2
# Float and integer outputs per case (rows of `fout`, `iout`).
FLOAT_KEYS = ('critical_altitude_m', 'start_upper_rad', 'peak_upper_rad', 'final_upper_rad',
              'non_oscillatory_fraction', 'non_oscillatory_altitude_m', 'wkb_delta_max',
              'end_altitude_m', 'peak_upper_free_rad', 'peak_forced_rad',
              'peak_upper_trusted_rad', 'beyond_theory_altitude_m')
# The upper bounds (start, peak, final, at `alts`) are the full motion's where the
# forced response is on; peak_upper_free_rad is the free motion's, peak_forced_rad the
# forced share's largest value, peak_upper_trusted_rad the peak over the samples where
# the linear theory holds (the modes' flag of theory/curvature.py off), and
# beyond_theory_* where the first flagged sample is (NaN: none).
# Rows after FLOAT_KEYS (dispersions): time of the critical crossing from the start of
# the path, the altitude of the peak bound, the running max of |delta| there (is the
# peak itself where the approximation is trusted), the time beyond the theory.
EXTRA_KEYS = ('critical_time_s', 'peak_altitude_m', 'peak_wkb_delta_max',
              'beyond_theory_time_s')
_ALTS = len(FLOAT_KEYS) + len(EXTRA_KEYS)   # first fout row of the altitudes
INT_KEYS = ('regime_start', 'regime_end', 'regime_changes')
INT_DTYPES = (np.int8, np.int8, np.int32)   # of the INT_KEYS columns (`columns`)
# The coast kernel's end codes: kernels.COAST_END_REASONS' codes, NOT_ENDED if the coast
# did not end within the length it was given; the ends it checks, in order (a climb).
NOT_ENDED = len(K.COAST_END_REASONS)
COAST_REASONS = K.COAST_END_REASONS + ('',)   # by code
_COAST_EVENTS = (K.COAST_APOGEE, K.COAST_UNTIL_ALTITUDE, K.COAST_MIN_SPEED)
# The scratch rows of a case, one block of n points each (their views in _case), and
# their numbers (compile-time constants to numba, as theory/rows.py's).
CASE_ROWS = ('altitude', 'time', 'speed', 'sin_gamma', 'cos_gamma', 'density', 'k', 'D', 'M',
             'T', 'G', 'pg', 're_p', 'dD', 'dG', 'dpg', 'u2_re', 'u2_im', 'v', 'w',
             'critical_density', 'du2_re', 'du2_im', 'int_w', 'int_re_p', 'int_G', 'int_v',
             'CN_alpha', 'CD')
(ROW_ALTITUDE, ROW_TIME, ROW_SPEED, ROW_SIN_GAMMA, ROW_COS_GAMMA, ROW_DENSITY, ROW_K, ROW_D,
 ROW_M, ROW_T, ROW_G, ROW_PG, ROW_RE_P, ROW_DD, ROW_DG, ROW_DPG, ROW_U2_RE, ROW_U2_IM, ROW_V,
 ROW_W, ROW_CRITICAL_DENSITY, ROW_DU2_RE, ROW_DU2_IM, ROW_INT_W, ROW_INT_RE_P, ROW_INT_G,
 ROW_INT_V, ROW_CN_ALPHA, ROW_CD) = range(len(CASE_ROWS))
_ROWS = len(CASE_ROWS)
_LAUNCH = threading.Lock()   # numba's workqueue layer must not be entered twice at once


# --- numerical machinery (test/maps_oracle.py has the same, on arrays) -----------------

# theory/coast.py's Hermite interpolant and atmosphere lookup, inlined in numba's IR here
# (the grid kernel calls them at every point of every case).
_hermite = njit(**_INLINE)(coast.hermite)
_lookup = njit(**_INLINE)(coast.lookup)
_step = njit(**_INLINE)(coast.rk4_step)


@njit(**_INLINE)
def _coef_setup(j, pa, counts, values, aero_scale, aero_offset):
    """
    Aero coefficient j of a case as (constant, table length, scale, offset).

    The case's coefficient is scale * (the vehicle's constant or Mach table) + offset,
    from column pa of aero_scale, aero_offset (5, P); (value, 0, ...) if constant. A
    swept constant is scale 0, offset the value; the vehicle's own is scale 1, offset 0
    (both exact in floating point). Taken out of the point loop, where the dispatch would
    be paid at every point.
    """
    sc, off = aero_scale[j, pa], aero_offset[j, pa]
    if counts[j] == 1 or sc == 0.0:
        return sc * values[j, 0] + off, 0, sc, off
    return 0.0, counts[j], sc, off


@njit(**_INLINE)
def _coef(j, mach, const, nt, sc, off, knots, values):
    """Aero coefficient j at `mach`: its constant or the scaled kernels.mach_table."""
    return const if nt == 0 else sc * K.mach_table(mach, knots[j], values[j], nt) + off


@njit(**_INLINE)
def _modulus(re, im):
    """
    Return |re + i im| by sqrt.

    abs() of a complex is libm's hypot, a fifth of the kernel's time (perf), guarding
    against an overflow that u^2 and Eq. 28's delta are far from.
    """
    return np.sqrt(re * re + im * im)


@njit(**_INLINE)
def _critical_density(i, a_k, a_d, a_m, a_tt, a_g, a_pg, rho_max):
    """kernels.physical_critical_density at sample i of a case's rows."""
    return K.physical_critical_density(a_k[i], a_d[i], a_m[i], a_tt[i], a_g[i], rho_max,
                                       C_KD, a_pg[i])


# --- the grid kernel ----------------------------------------------------------------

@njit(**_NO_RC)
def _case(c, jc, mode, forced, lin, s_len, sin_g0, h0s, v0s, roll0s, sh, sh_step, ys, dys,
          clen, cend, spin, tau, gravity, tab, tabp, props_all, knots, values, counts,
          aero_scale, aero_offset, xi0s, dxi0, alts, sc, fout, iout):
    """
    Evaluate case c (coast jc in MODE_COAST) into fout[:, c], iout[:, c]; sc: scratch.

    Per-case inputs with a leading (or, for aero_scale/aero_offset, trailing) length of
    1 are shared by every case: props_all (P, 5), aero_scale (5, P), xi0s (P,). fout
    rows: FLOAT_KEYS, EXTRA_KEYS, then the upper bound at each of `alts` (ascending, m;
    NaN where the path does not reach it). forced: add the forced response to the
    path's curvature (theory/curvature.py, from rest at the first sample), stepped
    sample by sample as the streaming engine does; the bounds are then the full motion's.
    One function for the whole case, hence its length: numba inlines the passes, and
    split into calls it passed every row as seven scalars.
    """
    n = lin.shape[0]
    props = props_all[c if props_all.shape[0] > 1 else 0]
    pa = c if aero_scale.shape[1] > 1 else 0
    xi0 = xi0s[c if xi0s.shape[0] > 1 else 0]
    # Row views taken once per case (CASE_ROWS): a view per access costs reference counting.
    a_h, a_t, a_v, a_sg, a_cg = (sc[ROW_ALTITUDE], sc[ROW_TIME], sc[ROW_SPEED],
                                 sc[ROW_SIN_GAMMA], sc[ROW_COS_GAMMA])
    a_rho, a_k, a_d, a_m, a_tt, a_g, a_pg = (sc[ROW_DENSITY], sc[ROW_K], sc[ROW_D], sc[ROW_M],
                                             sc[ROW_T], sc[ROW_G], sc[ROW_PG])
    a_rp, a_dd, a_dg, a_dpg = sc[ROW_RE_P], sc[ROW_DD], sc[ROW_DG], sc[ROW_DPG]
    a_re, a_im, a_vv, a_w = sc[ROW_U2_RE], sc[ROW_U2_IM], sc[ROW_V], sc[ROW_W]
    a_rcr, a_dre, a_dim = sc[ROW_CRITICAL_DENSITY], sc[ROW_DU2_RE], sc[ROW_DU2_IM]
    a_iw, a_irp, a_ig, a_iv = sc[ROW_INT_W], sc[ROW_INT_RE_P], sc[ROW_INT_G], sc[ROW_INT_V]
    a_cna, a_cd = sc[ROW_CN_ALPHA], sc[ROW_CD]
    roll0, v0 = roll0s[c], v0s[c]
    se = kl = invk = sl = sgs = h0 = 0.0
    kk = 1
    if mode == MODE_COAST:
        se = cend[jc]
        step = se * lin[1] - se * lin[0]
        kk = ys.shape[1] - 1
        kl = kk / clen[jc]
        invk = 1.0 / kk
    elif mode == MODE_SHARED:
        step = sh_step
    else:
        sl, sgs, h0 = s_len[c], sin_g0[c], h0s[c]
        step = sl * lin[1] - sl * lin[0]
    inv = 0.5 / step
    hh12 = step * step / 12.0

    # Rows in AERO_KEYS order: CN_alpha, CD, CM_alpha, CMq + CMalphadot, CMp_alpha.
    k_cna, n_cna, s_cna, o_cna = _coef_setup(0, pa, counts, values, aero_scale, aero_offset)
    k_cd, n_cd, s_cd, o_cd = _coef_setup(1, pa, counts, values, aero_scale, aero_offset)
    k_cma, n_cma, s_cma, o_cma = _coef_setup(2, pa, counts, values, aero_scale, aero_offset)
    k_cmq, n_cmq, s_cmq, o_cmq = _coef_setup(3, pa, counts, values, aero_scale, aero_offset)
    k_cmp, n_cmp, s_cmp, o_cmp = _coef_setup(4, pa, counts, values, aero_scale, aero_offset)

    # Pass 0: the path (time, altitude, speed, sin and cos of gamma), the only part that
    # depends on the kind of path.
    for i in range(n):
        if mode == MODE_COAST:
            pos = (se * lin[i]) * kl
            j = min(int(pos), kk - 1)
            t = pos - j
            a_t[i] = _hermite(ys[jc, j, 0], ys[jc, j + 1, 0], dys[jc, j, 0], dys[jc, j + 1, 0],
                              t, invk)
            a_h[i] = _hermite(ys[jc, j, 1], ys[jc, j + 1, 1], dys[jc, j, 1], dys[jc, j + 1, 1],
                              t, invk)
            a_v[i] = _hermite(ys[jc, j, 2], ys[jc, j + 1, 2], dys[jc, j, 2], dys[jc, j + 1, 2],
                              t, invk)
            gam = _hermite(ys[jc, j, 3], ys[jc, j + 1, 3], dys[jc, j, 3], dys[jc, j + 1, 3],
                           t, invk)
            a_sg[i] = np.sin(gam)
            a_cg[i] = np.cos(gam)
        elif mode == MODE_SHARED:
            a_h[i], a_v[i], a_sg[i], a_cg[i], a_t[i] = (sh[0, i], sh[1, i], sh[2, i],
                                                        sh[3, i], sh[4, i])
        else:
            s = sl * lin[i]
            # StraightPath.state: constant speed, time s / V (no gravity: never forced).
            a_h[i], a_v[i], a_sg[i], a_cg[i], a_t[i] = h0 + s * sgs, v0, sgs, 0.0, s / v0

    # Pass 1: the atmosphere, Eq. 4, the spin model and gravity's share at each point.
    rho_max = -np.inf
    for i in range(n):
        h, v, sg = a_h[i], a_v[i], a_sg[i]
        rho, slope, _, a = _lookup(h, tab, tabp)
        mach = v / a
        cna = _coef(0, mach, k_cna, n_cna, s_cna, o_cna, knots, values)
        cd = _coef(1, mach, k_cd, n_cd, s_cd, o_cd, knots, values)
        D, M, T = K.eq4_dmt(cna, cd,
                            _coef(2, mach, k_cma, n_cma, s_cma, o_cma, knots, values),
                            _coef(3, mach, k_cmq, n_cmq, s_cmq, o_cmq, knots, values),
                            _coef(4, mach, k_cmp, n_cmp, s_cmp, o_cmp, knots, values), props)
        G = K.eq4_g(K.roll_rate(spin, roll0, v, v0, a_t[i], tau), v, props)
        pg = K.gravity_damping(h, v, sg) if gravity else 0.0
        a_rho[i], a_k[i], a_d[i], a_m[i], a_tt[i], a_g[i], a_pg[i] = (
            rho, K.density_gradient(slope, sg), D, M, T, G, pg)
        a_cna[i], a_cd[i] = cna, cd
        a_rp[i] = K.damping_re_p(rho, D, pg)
        if rho > rho_max or rho != rho:    # np.max: a NaN stays
            rho_max = rho
    for i in range(n):
        a_dd[i] = _fd(a_d, i, n, inv)
        a_dg[i] = _fd(a_g, i, n, inv)
        a_dpg[i] = _fd(a_pg, i, n, inv) if gravity else 0.0

    # Pass 2: normal form, modal root, critical density.
    sign = K.branch_sign(a_g[0])   # the rule of every engine: G at the start
    for i in range(n):
        k, D, M, T, G, pg = a_k[i], a_d[i], a_m[i], a_tt[i], a_g[i], a_pg[i]
        re, im = K.normal_form_u2(a_rho[i], k, D, M, T, G, a_dd[i], a_dg[i], C_KD, pg,
                                  a_dpg[i])
        vv, ww = K.modal_root(re, im, sign)
        a_re[i], a_im[i], a_vv[i], a_w[i] = re, im, vv, ww

    # Pass 3: F' and the end-corrected cumulative integrals of w and Re P (and of G and
    # v, the modes' phases, for the forced response): h (C_j - (f_0 + f_j)/2)
    # - h^2 (f'_j - f'_0)/12, the closed form of the end-corrected trapezoid rule.
    cw = crp = cg_ = cv = 0.0
    w0, rp0, g0_, v0_ = a_w[0], a_rp[0], a_g[0], a_vv[0]
    dw0 = _fd(a_w, 0, n, inv)
    drp0 = _fd(a_rp, 0, n, inv)
    dg0 = _fd(a_g, 0, n, inv)
    dv0 = _fd(a_vv, 0, n, inv)
    for i in range(n):
        a_dre[i] = _fd(a_re, i, n, inv)
        a_dim[i] = _fd(a_im, i, n, inv)
        w, rp = a_w[i], a_rp[i]
        cw += w
        crp += rp
        a_iw[i] = (cw - 0.5 * (w + w0)) * step - (_fd(a_w, i, n, inv) - dw0) * hh12
        a_irp[i] = ((crp - 0.5 * (rp + rp0)) * step
                    - (_fd(a_rp, i, n, inv) - drp0) * hh12)
        if forced:
            gi, vi = a_g[i], a_vv[i]
            cg_ += gi
            cv += vi
            a_ig[i] = (cg_ - 0.5 * (gi + g0_)) * step - (_fd(a_g, i, n, inv) - dg0) * hh12
            a_iv[i] = (cv - 0.5 * (vi + v0_)) * step - (_fd(a_vv, i, n, inv) - dv0) * hh12

    # Fit K0, K1 at the first sample, where the integrals vanish: both unit modes are
    # |F|^(-1/4) there times the half phase (as wkb_compiled._fit), whose common factor
    # only rotates K0, K1: the free bounds need their moduli alone, the forced ones the
    # phases as well.
    F0 = complex(a_re[0], a_im[0])
    r_n, r_p = K.mode_log_derivatives(a_rp[0], a_g[0], F0, complex(a_dre[0], a_dim[0]),
                                      complex(a_vv[0], a_w[0]))
    ln0, _ = K.mode_log_amplitudes(a_irp[0], abs(F0), a_iw[0])
    mode0 = np.exp(ln0) + 0j
    if forced:
        pc0, ps0 = K.half_phase(a_vv[0], a_w[0], sign)
        mode0 = K.mode_values(np.exp(ln0), np.exp(ln0), 0.0, 0.0, pc0, ps0)[0]
    k0, k1 = K.fit_two_modes(xi0, dxi0[c], mode0, mode0, r_n, r_p)
    k0a, k1a = abs(k0), abs(k1)

    # Pass 4: envelope, Eq. 28, growth rate and regime, the forced response, crossings
    # and reductions.
    peak = peak_free = peak_forced = peak_trusted = -np.inf
    dmax = -np.inf
    start = 0.0
    upper = 0.0
    changes = 0
    reg_prev = 0
    reg0 = 0
    non_count = 0
    first_non = np.nan
    crit = crit_t = np.nan
    beyond_h = beyond_t = np.nan
    crossed = False
    peak_h = np.nan
    peak_d = np.nan
    na = alts.shape[0]
    ka = 0
    u_prev = 0.0
    # The forced state (a_n, a_p, xi_f, xi_f') and the previous sample's terms.
    an = ap = x = dx = 0j
    p_fl = False
    p_ln = p_lp = p_ig = p_iv = 0.0
    p_half = p_g = p_rn = p_rp = p_P = p_Q = p_f = 0j
    for i in range(n):
        re, im, w = a_re[i], a_im[i], a_w[i]
        F = complex(re, im)
        dF = complex(a_dre[i], a_dim[i])
        ln, lp = K.mode_log_amplitudes(a_irp[i], _modulus(re, im), a_iw[i])
        amp_n = K.scaled_amplitude(k0a, ln)
        amp_p = K.scaled_amplitude(k1a, lp)
        free = amp_n + amp_p
        dz = K.eq28_delta(F, dF, complex(_fd(a_dre, i, n, inv), _fd(a_dim, i, n, inv)))
        d = _modulus(dz.real, dz.imag)
        if d > dmax or d != d:
            dmax = d
        osc = K.oscillatory(re, a_g[i], a_m[i])
        if forced:
            pc, ps = K.half_phase(a_vv[i], w, sign)
            mn, mp = K.modal_motion(K.scaled_amplitude(1.0, ln), K.scaled_amplitude(1.0, lp),
                                    k0, k1, a_ig[i], a_iv[i], pc, ps)
            fi, g, rn, rp, P, Q, fl = curvature.coast_forced_terms(
                a_h[i], a_v[i], a_sg[i], a_cg[i], a_rho[i], a_cna[i], a_cd[i], a_d[i],
                a_m[i], a_tt[i], a_g[i], a_pg[i], F, dF, complex(a_vv[i], w), a_rp[i], osc,
                dmax, props)
            half = complex(pc, ps)
            if i > 0:
                an, ap, x, dx = curvature.forced_advance(
                    step, an, ap, x, dx, p_fl, fl, p_ln, ln, p_lp, lp, p_ig, a_ig[i], p_iv,
                    a_iv[i], p_half, half, p_g, g, p_rn, rn, p_rp, rp, p_P, P, p_Q, Q, p_f, fi)
            xf = x if fl else an + ap
            _, _, _, upper, share = curvature.bounds_of(mn, mp, an, ap, xf, fl)
            if share > peak_forced or share != share:
                peak_forced = share
            p_fl, p_ln, p_lp, p_ig, p_iv = fl, ln, lp, a_ig[i], a_iv[i]
            p_half, p_g, p_rn, p_rp, p_P, p_Q, p_f = half, g, rn, rp, P, Q, fi
        else:
            # The flag of every engine (curvature.forced_terms_at, carried_flags).
            fl = (not osc) or dmax > K.TRUST_LIMIT
            upper = free
        if i == 0:
            start = upper
        if free > peak_free or free != free:
            peak_free = free
        if fl:
            if beyond_h != beyond_h:
                beyond_h, beyond_t = a_h[i], a_t[i]
        elif upper > peak_trusted or upper != upper:
            peak_trusted = upper
        at_peak = upper > peak or upper != upper
        if at_peak:
            peak = upper
            peak_h = a_h[i]
            peak_d = dmax
        # The bound where the path first reaches each altitude of alts (ascending).
        while ka < na and i > 0 and a_h[i - 1] <= alts[ka] <= a_h[i]:
            dh = a_h[i] - a_h[i - 1]
            fa = (alts[ka] - a_h[i - 1]) / dh if dh > 0 else 1.0
            fout[_ALTS + ka, c] = u_prev + fa * (upper - u_prev)
            ka += 1
        while ka < na and i == 0 and alts[ka] < a_h[0]:
            fout[_ALTS + ka, c] = np.nan
            ka += 1
        u_prev = upper
        growth = K.growth_rate(amp_n, amp_p, a_rp[i], K.log_rate(F, dF), w)
        reg = K.regime(osc, growth)
        if reg == K.REGIME_NON_OSCILLATORY:
            if non_count == 0:
                first_non = a_h[i]
            non_count += 1
        if i == 0:
            reg0 = reg
        elif reg != reg_prev:
            changes += 1
        reg_prev = reg
        # First sign change of rho - rho_cr (critical.first_crossing), interpolated.
        if not crossed and i < n - 1:
            # The critical density only up to the first crossing (all that is used).
            if i == 0:
                a_rcr[0] = _critical_density(0, a_k, a_d, a_m, a_tt, a_g, a_pg, rho_max)
            a_rcr[i + 1] = _critical_density(i + 1, a_k, a_d, a_m, a_tt, a_g, a_pg, rho_max)
            d0 = a_rho[i] - a_rcr[i]
            d1 = a_rho[i + 1] - a_rcr[i + 1]
            if np.isfinite(d0) and np.isfinite(d1):
                s0 = (d0 > 0) - (d0 < 0)
                s1 = (d1 > 0) - (d1 < 0)
                if s0 != s1 and s0 != 0:
                    f = d0 / (d0 - d1)
                    crit = a_h[i] + f * (a_h[i + 1] - a_h[i])
                    crit_t = a_t[i] + f * (a_t[i + 1] - a_t[i])
                    crossed = True
    if not forced:
        peak_forced = 0.0
    if peak_trusted == -np.inf:
        peak_trusted = np.nan   # flagged from the first sample: nothing trusted
    for r, value in enumerate((crit, start, peak, upper, non_count / n, first_non, dmax,
                               a_h[n - 1], peak_free, peak_forced, peak_trusted, beyond_h,
                               crit_t, peak_h, peak_d, beyond_t)):
        fout[r, c] = value
    for r in range(ka, na):
        fout[_ALTS + r, c] = np.nan
    iout[0, c] = reg0
    iout[1, c] = reg_prev
    iout[2, c] = changes


@njit(parallel=True, **_OPTS)
def grid_kernel(cases, coasts, nblocks, mode, forced, lin, s_len, sin_g0, h0s, v0s, roll0s,
                sh, sh_step, ys, dys, clen, cend, spin, tau, gravity, tab, tabp, props, knots,
                values, counts, aero_scale, aero_offset, xi0s, dxi0, alts, fout, iout):
    """Evaluate cases `cases` (coast `coasts[i]` each in MODE_COAST), blocks in parallel."""
    m = cases.shape[0]
    n = lin.shape[0]
    for b in prange(nblocks):
        sc = np.empty((_ROWS, n))    # per block: reused by its cases, stays in cache
        for i in range(b * m // nblocks, (b + 1) * m // nblocks):
            _case(cases[i], coasts[i], mode, forced, lin, s_len, sin_g0, h0s, v0s, roll0s, sh,
                  sh_step, ys, dys, clen, cend, spin, tau, gravity, tab, tabp, props, knots,
                  values, counts, aero_scale, aero_offset, xi0s, dxi0, alts, sc, fout, iout)


# --- the coast kernel ---------------------------------------------------------------

@njit(**_NO_RC)
def _coast_one(c, h0, v0, g0, until, length, drags, cd_knots, cd_values, cd_n, tab, tabp,
               ys, dys, end_sigma, reason):
    """
    Integrate coast c into ys[c], dys[c] (node, component), end_sigma[c], reason[c].

    theory/coast.py's RK4 in sigma = S / L (`steps` steps) and its end location.
    drags (3, P): A / 2m, the scale and the offset of CD per coast (P = 1: shared).
    """
    steps = ys.shape[1] - 1
    # np.int64: prange's index is unsigned, and unsigned with 0 unifies to a float.
    q = np.int64(c) if drags.shape[1] > 1 else np.int64(0)
    drag, cd = drags[0, q], (cd_knots, cd_values, cd_n, drags[1, q], drags[2, q])
    dt = 1.0 / steps
    L = length[c]
    y = (0.0, h0[c], v0[c], g0[c])
    dy = (0.0, 0.0, 0.0, 0.0)
    end_sigma[c] = np.nan
    reason[c] = NOT_ENDED
    # Step -1 is one of length 0, node 0 and its rates: one call site of the step, so
    # numba inlines the right-hand side once (each inlined copy costs compile time).
    for i in range(-1, steps):
        y1, dy1 = _step(y, dy, dt if i >= 0 else 0.0, L, drag, cd, tab, tabp)
        for p in range(4):
            ys[c, i + 1, p] = y1[p]
            dys[c, i + 1, p] = dy1[p]
        why, f = coast.locate_end(_COAST_EVENTS, y, y1, dy, dy1, dt, until) if i >= 0 \
            else (-1, 0.0)
        y, dy = y1, dy1
        if why >= 0:
            end_sigma[c] = (i + f) * dt
            reason[c] = why
            # Finished: later nodes are frozen copies (never sampled).
            for r in range(i + 2, steps + 1):
                for p in range(4):
                    ys[c, r, p] = y[p]
                    dys[c, r, p] = dy[p]
            break


@njit(parallel=True, **_OPTS)
def coast_kernel(h0, v0, g0, until, length, drags, cd_knots, cd_values, cd_n, tab, tabp,
                 ys, dys, end_sigma, reason):
    """Integrate coasts (coasts.integrate_once): one scalar RK4 per coast, its end bisected."""
    for c in prange(h0.shape[0]):
        _coast_one(c, h0, v0, g0, until, length, drags, cd_knots, cd_values, cd_n, tab,
                   tabp, ys, dys, end_sigma, reason)


@njit(**_OPTS)
def lookup_kernel(h, tab, tabp, out):
    """theory/coast.lookup compiled, into out (4, len(h)) (for the tests)."""
    for i in range(h.shape[0]):
        out[0, i], out[1, i], out[2, i], out[3, i] = _lookup(h[i], tab, tabp)


# --- Python side --------------------------------------------------------------------

_KERNELS = {'grid': grid_kernel, 'coast': coast_kernel}


def needs_compile(names=('grid', 'coast')):
    """Tell whether calling these kernels will compile them (no valid cache, not loaded)."""
    return jit.needs_compile(*(_KERNELS[name] for name in names))


def _threads(workers):
    return max(1, min(int(workers), numba.config.NUMBA_NUM_THREADS))


def default_workers(workers=None):
    """Return the threads of a kernel launch: `workers`, or min(2, CPUs) for None."""
    return min(2, os.cpu_count() or 1) if workers is None else workers


def launch(kernel, workers, *args):
    """Run a parallel kernel on `workers` threads (numba's workqueue: one launch at a time)."""
    with _LAUNCH:
        old = numba.get_num_threads()
        numba.set_num_threads(_threads(workers))
        try:
            kernel(*args)
        finally:
            numba.set_num_threads(old)


def table_arrays(table):
    """Return an atmosphere's kernel table and its (h0, 1/step, last), for the kernels."""
    table = np.ascontiguousarray(table, dtype=float)
    return table, np.array(coast.table_params(table))


def lookup(table, h):
    """kernels.atmosphere_at by the compiled kernels: (rho, slope, curvature, a)."""
    h = np.ascontiguousarray(h, dtype=float)
    out = np.empty((4, len(h)))
    lookup_kernel(h, *table_arrays(table), out)
    return tuple(out)


class GridEvaluator:
    """
    The grid kernel's fixed inputs for one evaluate_grid call; `run` fills columns.

    `GridEvaluator.for_cases` builds one over arbitrary per-case values (dispersions).
    """

    def __init__(self, case, arr, table, spin, n, dxi0, total, workers):
        props, packed = case.vehicle.pack()
        scale = np.ones((len(AERO_KEYS), 1))
        offset = np.zeros((len(AERO_KEYS), 1))
        if arr.aero:
            # A swept coefficient is a constant per case: scale 0, offset the value.
            scale = np.repeat(scale, total, axis=1)
            offset = np.repeat(offset, total, axis=1)
            for j, key in enumerate(AERO_KEYS):
                if key in arr.aero:
                    scale[j] = 0.0
                    offset[j] = arr.aero[key]
        g0 = np.asarray(arr.gamma0, float)
        # Gravity's share of the damping and the forcing: coasts only (as predict()).
        coast = bool(getattr(case.path, 'has_gravity', False))
        model = case.model
        self._setup(packed, model.gravity_damping and coast, model.forced and coast,
                    case.until_altitude, table, spin, n, workers, total, props[None], scale,
                    offset, case.xi0, dxi0, arr.altitude0, arr.speed0, g0, arr.roll_rate0, ())

    @classmethod
    def for_cases(cls, vehicle, gravity, forced, until_altitude, table, spin, n, workers,
                  props, aero_scale, aero_offset, xi0, dxi0, altitude0, speed0, gamma0,
                  roll_rate0, altitudes=()):
        """
        Build an evaluator of len(altitude0) cases of `vehicle` with per-case values.

        gravity: gravity's share in the damping (the case's theory.gravity_damping, on a
        coast); forced: the forced response to the path's curvature (Model.forced, on a
        coast: gravity must be on); props (m, 5) or (1, 5): mass properties
        (Vehicle.mass_props order); aero_scale, aero_offset (5, m) or (5, 1): each case's
        coefficient is scale times the vehicle's (constant or Mach table) plus offset; xi0,
        dxi0 (rad, rad/m) per case or scalars; start states per case; altitudes (m,
        ascending): the upper bound there goes to `outputs()`'s 'upper_at_altitude_rad'
        (cases, altitudes).
        """
        self = cls.__new__(cls)
        total = len(altitude0)
        _, packed = vehicle.pack()
        self._setup(packed, gravity, forced, until_altitude, table, spin, n, workers, total,
                    props, aero_scale, aero_offset, xi0, dxi0, altitude0, speed0, gamma0,
                    roll_rate0, altitudes)
        return self

    def _setup(self, packed, gravity, forced, until, table, spin, n, workers, total, props,
               scale, offset, xi0, dxi0, h0, v0, g0, roll0, altitudes):
        if forced and not gravity:
            raise ValueError("the forced response needs gravity's share of the damping")
        f = np.ascontiguousarray
        self.forced = bool(forced)
        self.props = f(np.atleast_2d(props), dtype=float)
        self.knots, self.values, self.counts = packed
        self.aero_scale, self.aero_offset = f(scale, dtype=float), f(offset, dtype=float)
        self.gravity = bool(gravity)
        self.spin, self.tau = int(spin.code), float(spin.decay_time)
        self.tab, self.tabp = table_arrays(table)
        self.lin = np.linspace(0.0, 1.0, n)
        self.roll0 = f(np.broadcast_to(np.asarray(roll0, float), (total,)))
        self.v0 = f(np.broadcast_to(np.asarray(v0, float), (total,)))
        self.h0 = f(np.broadcast_to(np.asarray(h0, float), (total,)))
        self.xi0 = f(np.atleast_1d(np.asarray(xi0, complex)))
        self.dxi0 = f(np.broadcast_to(np.asarray(dxi0, complex), (total,)))
        self.alts = f(np.asarray(altitudes, dtype=float).reshape(-1))
        self.fout = np.empty((_ALTS + len(self.alts), total))
        self.iout = np.empty((len(INT_KEYS), total), dtype=np.int64)
        self.threads = _threads(workers)
        self.total = total
        # Straight paths: the path length and sin(gamma) per case.
        g0 = np.broadcast_to(np.asarray(g0, float), (total,))
        self.s_len = f((until - self.h0) / np.sin(g0))
        self.sin_g0 = f(np.sin(g0))
        self._none2 = np.zeros((5, 1))
        self._none3 = np.zeros((1, 2, 4))
        self._none1 = np.zeros(1)

    def run(self, mode, cases, coasts=None, nodes=None, shared=None):
        """Evaluate flat case numbers `cases` on MODE_COAST (nodes, coasts), SHARED, STRAIGHT."""
        cases = np.ascontiguousarray(cases, dtype=np.int64)
        coasts = (np.zeros(len(cases), dtype=np.int64) if coasts is None
                  else np.ascontiguousarray(coasts, dtype=np.int64))
        ys = dys = self._none3
        clen = cend = self._none1
        sh, sh_step = self._none2, 1.0
        if mode == MODE_COAST:
            # (coast, node, component): no copy for nodes from integrate_once.
            ys = np.ascontiguousarray(nodes.y.transpose(2, 0, 1))
            dys = np.ascontiguousarray(nodes.dy.transpose(2, 0, 1))
            clen, cend = nodes.length, nodes.s_end
        elif mode == MODE_SHARED:
            sh, sh_step = shared
        nblocks = max(1, min(len(cases), 4 * self.threads))
        launch(grid_kernel, self.threads, cases, coasts, nblocks, mode, self.forced, self.lin,
               self.s_len, self.sin_g0, self.h0, self.v0, self.roll0, sh, float(sh_step), ys,
               dys, np.ascontiguousarray(clen, float), np.ascontiguousarray(cend, float),
               self.spin, self.tau, self.gravity, self.tab, self.tabp, self.props, self.knots,
               self.values, self.counts, self.aero_scale, self.aero_offset, self.xi0,
               self.dxi0, self.alts, self.fout, self.iout)

    def columns(self):
        """Return the metric columns over the whole grid (FLOAT_KEYS, INT_KEYS)."""
        cols = {k: self.fout[i].copy() for i, k in enumerate(FLOAT_KEYS)}
        cols.update((k, self.iout[i].astype(t))
                    for i, (k, t) in enumerate(zip(INT_KEYS, INT_DTYPES)))
        return cols

    def outputs(self):
        """Return every output row by name (views): FLOAT_KEYS, EXTRA_KEYS, INT_KEYS, alts."""
        out = {k: self.fout[i] for i, k in enumerate(FLOAT_KEYS + EXTRA_KEYS)}
        out.update({k: self.iout[i] for i, k in enumerate(INT_KEYS)})
        out['upper_at_altitude_rad'] = self.fout[_ALTS:].T
        return out
