# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Fused numba kernels for the stability maps (`maps.evaluate_grid(engine='numba')`).

Why: the numpy engine (maps.py, the reference) makes some sixty passes over
(cases, points) temporaries, and on this machine numpy's float64 exp/sin are scalar
loops and half of the time went to the temporaries' page faults. Here each case is a
few passes over its own points in a per-thread scratch block that stays in cache, with
`numba.prange` over blocks of cases, and the coast RK4 is a scalar integrator per coast.

Same equations, same finite differences, same quadrature and the same order of the
floating-point operations as maps.py's `_coefficients`, `grid_metrics`,
`CoastNodes.sample` and `_integrate_once` (no fastmath, numpy's error model, numpy's
complex division and np.interp written out), so the two engines agree to rounding;
only exp, sin, cos and sqrt come from the C library here rather than numpy's loops.
test/test_maps_numba.py compares the engines, test/test_maps.py both with predict().

Compiled code is cached next to this file (`cache=True`), so the compile (about 20 s
here) happens once per installation; `needs_compile()` tells whether the next run will
compile, for the progress message.
"""

import math
import threading

import numba
from numba import njit, prange
import numpy as np

from .physics.trajectory import EARTH_RADIUS, G0, MIN_SPEED

_OPTS = dict(cache=True, error_model='numpy')
# The per-case and per-coast code runs without numba's reference counting: it only
# reads and writes arrays its caller owns, and with it every array argument passed in
# the point loops cost an atomic increment and decrement (3/4 of the time, measured).
_NO_RC = dict(_OPTS, _nrt=False)
# Helpers called per point are inlined in numba's IR: as calls they were not inlined by
# LLVM and passed every array as seven scalars (pass 3 cost 35 ns a point, measured).
_INLINE = dict(_NO_RC, inline='always')

# Coefficient rows of the aero tables.
AERO_ORDER = ('CN_alpha', 'CD', 'CMq_plus_CMalphadot', 'CM_alpha', 'CMp_alpha')
_CNA, _CD, _CMQ, _CMA, _CMP = range(5)
# Path modes of the grid kernel.
MODE_COAST, MODE_SHARED, MODE_STRAIGHT = 0, 1, 2
# Float and integer outputs per case (rows of `fout`, `iout`).
FLOAT_KEYS = ('critical_altitude_m', 'start_upper_rad', 'peak_upper_rad', 'final_upper_rad',
              'non_oscillatory_fraction', 'non_oscillatory_altitude_m', 'wkb_delta_max',
              'end_altitude_m')
INT_KEYS = ('regime_start', 'regime_end', 'regime_changes')
COAST_REASONS = ('', 'apogee', 'until_altitude', 'min_speed')
# Scratch rows of a case (one block of n points each; named views in _case).
_ROWS = 21
_TINY = 1e-300
_LAUNCH = threading.Lock()   # numba's workqueue layer must not be entered twice at once


# --- scalar helpers (numpy's arithmetic, written out) --------------------------------

@njit(**_INLINE)
def _fmax(x, y):
    """np.maximum(x, y) for a constant y: a NaN x stays NaN."""
    return y if x < y else x


@njit(**_INLINE)
def _interp(x, xp, fp, r, n):
    """np.interp(x, xp[r, :n], fp[r, :n]) (numpy's compiled_base.c arithmetic)."""
    if x > xp[r, n - 1]:
        return fp[r, n - 1]
    if x < xp[r, 0]:
        return fp[r, 0]
    j = 0
    while j < n - 1 and xp[r, j + 1] <= x:
        j += 1
    if j == n - 1 or xp[r, j] == x:
        return fp[r, j]
    slope = (fp[r, j + 1] - fp[r, j]) / (xp[r, j + 1] - xp[r, j])
    y = slope * (x - xp[r, j]) + fp[r, j]
    if y != y:
        y = slope * (x - xp[r, j + 1]) + fp[r, j + 1]
        if y != y and fp[r, j] == fp[r, j + 1]:
            y = fp[r, j]
    return y


@njit(**_INLINE)
def _coef_setup(j, case, aero_val, aero_n, aero_swept, aero_case):
    """
    Aero coefficient j of a case as (constant, table length): (value, 0) if constant.

    Taken out of the point loop (a per-point dispatch cost 23 ns a point, measured).
    """
    if aero_swept[j]:
        return aero_case[j, case], 0
    if aero_n[j] == 1:
        return aero_val[j, 0], 0
    return 0.0, aero_n[j]


@njit(**_INLINE)
def _coef(j, mach, const, nt, aero_mach, aero_val):
    """Aero coefficient j at `mach`: its constant or its Mach table (np.interp)."""
    return const if nt == 0 else _interp(mach, aero_mach, aero_val, j, nt)


@njit(**_INLINE)
def _lookup(h, tabp, tab_y0, tab_dy):
    """maps.AtmosphereTable.lookup at one altitude: (rho, d(ln rho)/dh, speed of sound)."""
    last = int(tabp[2])
    x = (h - tabp[0]) * tabp[1]
    if x < 0.0:
        x = 0.0
    elif x > last + 1.0:
        x = last + 1.0
    if x != x:
        return np.nan, np.nan, np.nan
    i = min(int(x), last)
    f = x - i
    return (math.exp(tab_y0[0, i] + f * tab_dy[0, i]), tab_y0[1, i] + f * tab_dy[1, i],
            tab_y0[2, i] + f * tab_dy[2, i])


@njit(**_INLINE)
def _csqrt(re, im):
    """wkb.complex_sqrt: principal root (v, w), v >= 0."""
    mod = math.sqrt(re * re + im * im)
    v = math.sqrt(_fmax(0.5 * (mod + re), 0.0))
    if v > 0.0 and re >= 0.0:
        w = im / (2.0 * v)
    else:
        w = math.copysign(math.sqrt(_fmax(0.5 * (mod - re), 0.0)), im)
    return v, w


@njit(**_INLINE)
def _cmul(ar, ai, br, bi):
    return ar * br - ai * bi, ar * bi + ai * br


@njit(**_INLINE)
def _cdiv(ar, ai, br, bi):
    """Divide complex a by b as numpy's loops do (Smith's method)."""
    abr, abi = abs(br), abs(bi)
    if abr >= abi:
        if abr == 0.0 and abi == 0.0:
            return ar / abr, ai / abr
        rat = bi / br
        scl = 1.0 / (br + bi * rat)
        return (ar + ai * rat) * scl, (ai - ar * rat) * scl
    rat = br / bi
    scl = 1.0 / (bi + br * rat)
    return (ar * rat + ai) * scl, (ai * rat - ar) * scl


@njit(**_INLINE)
def _fd(y, i, n, inv):
    """maps._uniform_derivative at sample i: central inside, second-order one-sided ends."""
    if i == 0:
        return (-3.0 * y[0] + 4.0 * y[1] - y[2]) * inv
    if i == n - 1:
        return (3.0 * y[n - 1] - 4.0 * y[n - 2] + y[n - 3]) * inv
    return (y[i + 1] - y[i - 1]) * inv


@njit(**_INLINE)
def _polish(r, a2, a1, a0, b0):
    """critical._polish: three Newton steps on the cubic with gravity's share."""
    for _ in range(3):
        f = ((a2 * r + a1) * r + a0) * r + b0
        df = (3.0 * a2 * r + 2.0 * a1) * r + a0
        if df != 0:
            r = r - f / df
    return r


@njit(**_INLINE)
def _critical(k, D, M, G, T, rho_max, pg):
    """critical.physical_root at one point (Eq. 41 re-derived with k D/2), NaN if none."""
    a2 = 0.5 * D * D * D
    a1 = 2.0 * D * M - 1.5 * k * (D * D)
    a0 = 0.5 * k * k * D - k * M - 0.5 * D * (G * G)
    if pg != 0.0:
        a1 = a1 + 0.5 * pg * D * D
        a0 = a0 - 2.0 * pg * (0.5 * k * D - M)
    disc = a1 * a1 - 4.0 * a2 * a0
    sq = math.sqrt(disc) if disc >= 0 else np.nan
    q = -0.5 * (a1 + (1.0 if a1 >= 0 else -1.0) * sq)
    if a2 == 0:
        r1 = -a0 / a1 if a1 != 0 else np.nan
        r2 = np.nan
    else:
        r1 = q / a2
        r2 = a0 / q if q != 0 else np.nan
    if pg != 0.0:
        b0 = -0.5 * pg * G ** 2
        r1, r2 = _polish(r1, a2, a1, a0, b0), _polish(r2, a2, a1, a0, b0)
    kd = 0.5 * k * D
    best = np.nan
    for r in (r1, r2):
        p = r * D + pg
        re = 0.25 * G * G + r * (kd - M) - 0.25 * p * p
        ok = math.isfinite(r) and r > 0 and r <= rho_max and re > 0
        if ok and not (best >= r):
            best = r
    return best


# --- the grid kernel ----------------------------------------------------------------

@njit(**_NO_RC)
def _case(c, jc, mode, lin, s_len, sin_g0, h0s, v0s, roll0s, sh, sh_step, ys, dys, clen,
          cend, spin_pv, tabp, tab_y0, tab_dy, veh, aero_mach, aero_val, aero_n,
          aero_swept, aero_case, xi0r, xi0i, dxr, dxi, sc, fout, iout):
    """Evaluate case c (coast jc in MODE_COAST) into fout[:, c], iout[:, c]; sc: scratch."""
    n = lin.shape[0]
    # Row views taken once per case: a view per access costs reference counting.
    (a_h, a_rho, a_k, a_d, a_m, a_t, a_g, a_dd, a_dg, a_re, a_im, a_v, a_w, a_rd, a_rcr,
     a_dre, a_dim, a_iw, a_ird, a_pg, a_dpg) = (
        sc[0], sc[1], sc[2], sc[3], sc[4], sc[5], sc[6], sc[7], sc[8], sc[9], sc[10], sc[11],
        sc[12], sc[13], sc[14], sc[15], sc[16], sc[17], sc[18], sc[19], sc[20])
    va, kt2, ka2, al, two_i, gfac = veh[0], veh[1], veh[2], veh[3], veh[4], veh[5]
    gravity = veh[6] != 0.0   # theory.gravity_damping on a coast (GridEvaluator)
    roll0 = roll0s[c]
    se = kl = invk = v0 = sl = sgs = h0 = vs = 0.0
    kk = 1
    if mode == MODE_COAST:
        se = cend[jc]
        step = se * lin[1] - se * lin[0]
        kk = ys.shape[1] - 1
        kl = kk / clen[jc]
        invk = 1.0 / kk
        v0 = v0s[c]
    elif mode == MODE_SHARED:
        step = sh_step
    else:
        sl, sgs, h0, vs = s_len[c], sin_g0[c], h0s[c], v0s[c]
        step = sl * lin[1] - sl * lin[0]
    inv = 0.5 / step
    hh12 = step * step / 12.0

    k_cna, n_cna = _coef_setup(_CNA, c, aero_val, aero_n, aero_swept, aero_case)
    k_cd, n_cd = _coef_setup(_CD, c, aero_val, aero_n, aero_swept, aero_case)
    k_cmq, n_cmq = _coef_setup(_CMQ, c, aero_val, aero_n, aero_swept, aero_case)
    k_cma, n_cma = _coef_setup(_CMA, c, aero_val, aero_n, aero_swept, aero_case)
    k_cmp, n_cmp = _coef_setup(_CMP, c, aero_val, aero_n, aero_swept, aero_case)

    # Pass 0: the path (altitude, speed, sin(gamma), roll rate), the only part that
    # depends on the kind of path, into rows that pass 2 overwrites later.
    a_spd, a_sg, a_roll = a_v, a_w, a_re
    for i in range(n):
        if mode == MODE_COAST:
            pos = (se * lin[i]) * kl
            j = min(int(pos), kk - 1)
            t = pos - j
            t2 = t * t
            t3 = t * t * t
            h00, h01 = 1.0 - 3.0 * t2 + 2.0 * t3, 3.0 * t2 - 2.0 * t3
            h10, h11 = (t3 - 2.0 * t2 + t) * invk, (t3 - t2) * invk
            a_h[i] = (h00 * ys[jc, j, 0] + h01 * ys[jc, j + 1, 0] + h10 * dys[jc, j, 0]
                      + h11 * dys[jc, j + 1, 0])
            v = (h00 * ys[jc, j, 1] + h01 * ys[jc, j + 1, 1] + h10 * dys[jc, j, 1]
                 + h11 * dys[jc, j + 1, 1])
            gam = (h00 * ys[jc, j, 2] + h01 * ys[jc, j + 1, 2] + h10 * dys[jc, j, 2]
                   + h11 * dys[jc, j + 1, 2])
            a_spd[i] = v
            a_roll[i] = roll0 * (v / v0) if spin_pv else roll0
            a_sg[i] = math.sin(gam)
        elif mode == MODE_SHARED:
            a_h[i], a_spd[i], a_sg[i] = sh[0, i], sh[1, i], sh[4, i]
            a_roll[i] = roll0 * sh[3, i]
        else:
            a_h[i], a_spd[i], a_sg[i] = h0 + (sl * lin[i]) * sgs, vs, sgs
            a_roll[i] = roll0

    # Pass 1: the atmosphere and Eq. 4 at each point (maps._coefficients).
    gsum = 0.0
    rho_max = -np.inf
    for i in range(n):
        h, v, sg, roll = a_h[i], a_spd[i], a_sg[i], a_roll[i]
        rho, slope, a = _lookup(h, tabp, tab_y0, tab_dy)
        mach = v / a
        cna = _coef(_CNA, mach, k_cna, n_cna, aero_mach, aero_val)
        cd = _coef(_CD, mach, k_cd, n_cd, aero_mach, aero_val)
        cmq = _coef(_CMQ, mach, k_cmq, n_cmq, aero_mach, aero_val)
        cma = _coef(_CMA, mach, k_cma, n_cma, aero_mach, aero_val)
        cmp = _coef(_CMP, mach, k_cmp, n_cmp, aero_mach, aero_val)
        # Eq. 4 (vehicle.parameters): the one place where D is formed; gravity's share
        # of Re P beside it (coefficients.gravity_damping).
        a_d[i] = va * (cna - 2.0 * cd - cmq / kt2)
        if gravity:
            q = EARTH_RADIUS / (EARTH_RADIUS + h)
            a_pg[i] = -(G0 * (q * q)) * sg / (v * v)
        else:
            a_pg[i] = 0.0
        a_m[i] = al * cma / two_i
        a_t[i] = va * (cna - cd + cmp / ka2)
        G = roll / v * gfac
        a_g[i] = G
        a_rho[i] = rho
        a_k[i] = -slope * sg
        gsum += G
        if rho > rho_max or rho != rho:    # np.max: a NaN stays
            rho_max = rho
    # dD/dS and dG/dS by the same finite differences (the one place where dD/dS is
    # formed); a straight path has a constant G, whose derivative the numpy engine sets
    # to exactly zero.
    for i in range(n):
        a_dd[i] = _fd(a_d, i, n, inv)
        a_dg[i] = 0.0 if mode == MODE_STRAIGHT else _fd(a_g, i, n, inv)
        a_dpg[i] = _fd(a_pg, i, n, inv) if gravity else 0.0

    # Pass 2: normal form (corrected Eq. 24), modal root, critical density.
    sign = 1.0 if gsum >= 0 else -1.0
    for i in range(n):
        rho, k, D, M, T, G = (a_rho[i], a_k[i], a_d[i], a_m[i], a_t[i],
                              a_g[i])
        kd = 0.5 * k * D
        pg = a_pg[i]
        p = rho * D + pg   # Re P
        re = (0.25 * G * G + rho * (kd - M) - 0.25 * p * p
              - 0.5 * (rho * a_dd[i] + a_dpg[i]))
        im = rho * G * (0.5 * D - T) + 0.5 * (a_dg[i] + pg * G)
        pv, pw = _csqrt(re, im)
        a_re[i], a_im[i] = re, im
        a_v[i], a_w[i] = sign * pv, sign * pw
        a_rd[i] = p
        a_rcr[i] = _critical(k, D, M, G, T, rho_max, pg)

    # Pass 3: F', and the end-corrected cumulative integrals of w and rho D
    # (maps._uniform_cumulative: h (C_j - (f_0 + f_j)/2) - h^2 (f'_j - f'_0)/12).
    cw = 0.0
    crd = 0.0
    w0, rd0 = a_w[0], a_rd[0]
    dw0 = _fd(a_w, 0, n, inv)
    drd0 = _fd(a_rd, 0, n, inv)
    for i in range(n):
        a_dre[i] = _fd(a_re, i, n, inv)
        a_dim[i] = _fd(a_im, i, n, inv)
        w, rd = a_w[i], a_rd[i]
        cw += w
        crd += rd
        a_iw[i] = (cw - 0.5 * (w + w0)) * step - (_fd(a_w, i, n, inv) - dw0) * hh12
        a_ird[i] = ((crd - 0.5 * (rd + rd0)) * step
                    - (_fd(a_rd, i, n, inv) - drd0) * hh12)

    # Fit K0, K1 at the first sample (wkb.mode_log_derivatives, inverse_sqrt_phase,
    # fit_amplitudes), in numpy's complex arithmetic.
    re0, im0 = a_re[0], a_im[0]
    base0 = (math.exp(-0.5 * a_ird[0])
             / math.sqrt(math.sqrt(math.sqrt(_fmax(re0 * re0 + im0 * im0, _TINY)))))
    qr, qi = _cdiv(a_dre[0], a_dim[0], 4.0 * re0, 4.0 * im0)
    cr = -0.5 * a_rd[0] - qr
    ci = 0.5 * a_g[0] - qi
    u0r, u0i = a_v[0], a_w[0]
    rnr, rni = cr - u0i, ci + u0r
    rpr, rpi = cr + u0i, ci - u0r
    a, b = _csqrt(sign * u0r, sign * u0i)
    norm = _fmax(math.sqrt(a * a + b * b), _TINY)
    hr, hi = (a / norm) * base0, (-b / norm) * base0
    detr, deti = rnr - rpr, rni - rpi
    if math.hypot(detr, deti) < _TINY or math.hypot(hr, hi) < _TINY:
        k0a = 0.0
        k1a = 0.0
    else:
        xr, xi = xi0r, xi0i
        er, ei = _cmul(rpr, rpi, xr, xi)
        nr, ni = _cmul(hr, hi, detr, deti)
        k0r, k0i = _cdiv(dxr[c] - er, dxi[c] - ei, nr, ni)
        er, ei = _cmul(rnr, rni, xr, xi)
        k1r, k1i = _cdiv(er - dxr[c], ei - dxi[c], nr, ni)
        k0a, k1a = math.hypot(k0r, k0i), math.hypot(k1r, k1i)

    # Pass 4: envelope, Eq. 28, growth rate and regime, crossings and reductions.
    peak = -np.inf
    dmax2 = -np.inf
    start = 0.0
    upper = 0.0
    changes = 0
    reg_prev = 0
    reg0 = 0
    non_count = 0
    first_non = np.nan
    crit = np.nan
    crossed = False
    for i in range(n):
        re, im, w = a_re[i], a_im[i], a_w[i]
        dre, dim = a_dre[i], a_dim[i]
        mod2 = re * re + im * im
        inv2 = 1.0 / _fmax(mod2, _TINY)
        base = math.exp(-0.5 * a_ird[i]) / math.sqrt(math.sqrt(math.sqrt(
            _fmax(mod2, _TINY))))
        ew = math.exp(a_iw[i])
        amp_n = (k0a * base) / ew
        amp_p = (k1a * base) * ew
        upper = amp_n + amp_p
        if i == 0:
            start = upper
        if upper > peak or upper != upper:
            peak = upper
        # Eq. 28, delta = 5 F'^2 / (16 F^3) - F'' / (4 F^2), in real arithmetic.
        d2re, d2im = _fd(a_dre, i, n, inv), _fd(a_dim, i, n, inv)
        zr, zi = re * inv2, -im * inv2
        pr, pi = dre * dre - dim * dim, 2.0 * dre * dim
        ar = 0.3125 * (pr * zr - pi * zi) - 0.25 * d2re
        ai = 0.3125 * (pr * zi + pi * zr) - 0.25 * d2im
        z2r, z2i = zr * zr - zi * zi, 2.0 * zr * zi
        dr, di = z2r * ar - z2i * ai, z2r * ai + z2i * ar
        d2 = dr * dr + di * di
        if d2 > dmax2 or d2 != d2:
            dmax2 = d2
        common = -0.5 * a_rd[i] - 0.25 * (dre * re + dim * im) * inv2
        growth = amp_n * (common - w) + amp_p * (common + w)
        if re > 0.0:
            reg = 1 if growth > 0.0 else 0
        else:
            reg = 2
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
            d0 = a_rho[i] - a_rcr[i]
            d1 = a_rho[i + 1] - a_rcr[i + 1]
            if math.isfinite(d0) and math.isfinite(d1):
                s0 = (d0 > 0) - (d0 < 0)
                s1 = (d1 > 0) - (d1 < 0)
                if s0 != s1 and s0 != 0:
                    f = d0 / (d0 - d1)
                    crit = a_h[i] + f * (a_h[i + 1] - a_h[i])
                    crossed = True
    fout[0, c] = crit
    fout[1, c] = start
    fout[2, c] = peak
    fout[3, c] = upper
    fout[4, c] = non_count / n
    fout[5, c] = first_non
    fout[6, c] = math.sqrt(dmax2)
    fout[7, c] = a_h[n - 1]
    iout[0, c] = reg0
    iout[1, c] = reg_prev
    iout[2, c] = changes


@njit(parallel=True, **_OPTS)
def grid_kernel(cases, coasts, nblocks, mode, lin, s_len, sin_g0, h0s, v0s, roll0s, sh,
                sh_step, ys, dys, clen, cend, spin_pv, tabp, tab_y0, tab_dy, veh, aero_mach,
                aero_val, aero_n, aero_swept, aero_case, xi0r, xi0i, dxr, dxi, fout, iout):
    """Evaluate cases `cases` (coast `coasts[i]` each in MODE_COAST), blocks in parallel."""
    m = cases.shape[0]
    n = lin.shape[0]
    for b in prange(nblocks):
        sc = np.empty((_ROWS, n))    # per block: reused by its cases, stays in cache
        for i in range(b * m // nblocks, (b + 1) * m // nblocks):
            _case(cases[i], coasts[i], mode, lin, s_len, sin_g0, h0s, v0s, roll0s, sh,
                  sh_step, ys, dys, clen, cend, spin_pv, tabp, tab_y0, tab_dy, veh,
                  aero_mach, aero_val, aero_n, aero_swept, aero_case, xi0r, xi0i, dxr,
                  dxi, sc, fout, iout)


# --- the coast kernel ---------------------------------------------------------------

@njit(**_INLINE)
def _coast_rhs(h, v, gam, length, drag, cd_mach, cd_val, cd_n, tabp, tab_y0, tab_dy):
    """maps._coast_rhs for one coast: d(h, V, gamma)/dsigma."""
    rho, _, a = _lookup(h, tabp, tab_y0, tab_dy)
    r = EARTH_RADIUS + h
    q = EARTH_RADIUS / r
    g = G0 * (q * q)
    sg, cg = math.sin(gam), math.cos(gam)
    cd = cd_val[0, 0] if cd_n == 1 else _interp(v / a, cd_mach, cd_val, 0, cd_n)
    return (length * sg, length * (-rho * v * drag * cd - g * sg / v),
            length * (-(g / (v * v) - 1.0 / r) * cg))


@njit(**_INLINE)
def _hermite(y0, y1, d0, d1, t, dt):
    t2, t3 = t * t, t * t * t
    return ((1 - 3 * t2 + 2 * t3) * y0 + (3 * t2 - 2 * t3) * y1
            + (t3 - 2 * t2 + t) * dt * d0 + (t3 - t2) * dt * d1)


@njit(**_NO_RC)
def _coast_one(c, h0, v0, g0, until, length, drag, cd_mach, cd_val, cd_n, tabp, tab_y0,
               tab_dy, ys, dys, end_sigma, reason):
    """Integrate coast c into ys[c], dys[c] (node, component), end_sigma[c], reason[c]."""
    steps = ys.shape[1] - 1
    dt = 1.0 / steps
    L = length[c]
    y = (h0[c], v0[c], g0[c])
    dy = (0.0, 0.0, 0.0)
    k1 = k2 = k3 = dy
    half, w = 0.5 * dt, dt / 6.0
    # The stages in a loop, so that numba inlines the right-hand side once (each inlined
    # copy cost seconds of compile): stages 0-2 give k2, k3, k4 (in dy), stage 3 is the
    # new node, whose derivative is the next step's k1; step -1 is node 0 alone.
    for i in range(-1, steps):
        for stage in range(4) if i >= 0 else range(3, 4):
            if stage == 0:
                x = (y[0] + half * k1[0], y[1] + half * k1[1], y[2] + half * k1[2])
            elif stage == 1:
                x = (y[0] + half * k2[0], y[1] + half * k2[1], y[2] + half * k2[2])
            elif stage == 2:
                x = (y[0] + dt * k3[0], y[1] + dt * k3[1], y[2] + dt * k3[2])
            elif i >= 0:
                y = (y[0] + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + dy[0]),
                     y[1] + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + dy[1]),
                     y[2] + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + dy[2]))
                x = y
            else:
                x = y
            dy = _coast_rhs(x[0], x[1], x[2], L, drag, cd_mach, cd_val, cd_n, tabp,
                            tab_y0, tab_dy)
            if stage == 0:
                k2 = dy
            elif stage == 1:
                k3 = dy
        if i < 0:
            for p in range(3):
                ys[c, 0, p] = y[p]
                dys[c, 0, p] = dy[p]
            end_sigma[c] = np.nan
            reason[c] = 0
            k1 = dy
            continue
        for p in range(3):
            ys[c, i + 1, p] = y[p]
            dys[c, i + 1, p] = dy[p]
        k1 = dy
        best = np.inf
        why = 0
        for ev in range(3):
            # apogee (gamma <= 0), until_altitude (h >= until), min_speed.
            if ev == 0:
                comp, level, hit = 2, 0.0, y[2] <= 0.0
            elif ev == 1:
                comp, level, hit = 0, until, y[0] >= until
            else:
                comp, level, hit = 1, MIN_SPEED, y[1] <= MIN_SPEED
            if not hit:
                continue
            # Bisection of the Hermite interpolant of the event's component.
            ya, yb = ys[c, i, comp] - level, ys[c, i + 1, comp] - level
            da, db = dys[c, i, comp], dys[c, i + 1, comp]
            up = yb > ya
            a, b = 0.0, 1.0
            sig = 0.0
            for _ in range(48):
                mid = 0.5 * (a + b)
                val = _hermite(ya, yb, da, db, mid, dt)
                if (val < 0) == up:
                    a = mid
                else:
                    b = mid
                sig = (i + 0.5 * (a + b)) * dt
            if sig < best:
                best = sig
                why = ev + 1
        if why > 0:
            end_sigma[c] = best
            reason[c] = why
            # Finished: later nodes are frozen copies (never sampled).
            for r in range(i + 2, steps + 1):
                for p in range(3):
                    ys[c, r, p] = y[p]
                    dys[c, r, p] = dy[p]
            break


@njit(parallel=True, **_OPTS)
def coast_kernel(h0, v0, g0, until, length, drag, cd_mach, cd_val, cd_n, tabp, tab_y0,
                 tab_dy, ys, dys, end_sigma, reason):
    """maps._integrate_once, one scalar RK4 per coast (same steps and event location)."""
    for c in prange(h0.shape[0]):
        _coast_one(c, h0, v0, g0, until, length, drag, cd_mach, cd_val, cd_n, tabp, tab_y0,
                   tab_dy, ys, dys, end_sigma, reason)


# --- Python side --------------------------------------------------------------------

_KERNELS = {'grid': grid_kernel, 'coast': coast_kernel}


def needs_compile(names=('grid', 'coast')):
    """Tell whether calling these kernels will compile them (no valid cache, not loaded)."""
    for name in names:
        disp = _KERNELS[name]
        if disp.signatures:
            continue
        try:
            if not disp._cache._cache_file._load_index():
                return True
        except Exception:   # numba internals moved: assume a compile
            return True
    return False


def _threads(workers):
    return max(1, min(int(workers), numba.config.NUMBA_NUM_THREADS))


def integrate_once(vehicle, table, h0, v0, g0, until, length, steps, workers):
    """Drop-in for maps._integrate_once: (ys, dys, end_sigma, reason names)."""
    cd = vehicle.aero['CD']
    cd_mach = np.zeros((1, 1)) if cd.is_constant else np.asarray(cd.mach, float)[None]
    cd_val = np.asarray(cd.value, float)[None]
    m = len(h0)
    # One coast's nodes contiguous (coast, node, component); returned as the numpy
    # engine's (node, component, coast) view. Strided by coast, every node read by the
    # grid kernel was a cache and TLB miss (35 ns a point, measured).
    ys = np.empty((m, steps + 1, 3))
    dys = np.empty((m, steps + 1, 3))
    end_sigma = np.empty(m)
    reason = np.empty(m, dtype=np.int64)
    tabp, y0, dy = table_arrays(table)
    drag = vehicle.reference_area / (2.0 * vehicle.mass)
    f = np.ascontiguousarray
    with _LAUNCH:
        old = numba.get_num_threads()
        numba.set_num_threads(_threads(workers))
        try:
            coast_kernel(f(h0, float), f(v0, float), f(g0, float), float(until),
                         f(length, float), drag, cd_mach, cd_val,
                         1 if cd.is_constant else cd_val.shape[1], tabp, y0, dy, ys, dys,
                         end_sigma, reason)
        finally:
            numba.set_num_threads(old)
    names = np.asarray(COAST_REASONS, dtype=object)[reason]
    return ys.transpose(1, 2, 0), dys.transpose(1, 2, 0), end_sigma, names


def table_arrays(table):
    """(h0, 1/step, last), ln rho | slope | a values and increments of an AtmosphereTable."""
    tabp = np.array([table.h0, 1.0 / table.step, float(table.last)])
    y0 = np.stack([t[0] for t in table.tables])
    dy = np.stack([t[1] for t in table.tables])
    return tabp, y0, dy


class GridEvaluator:
    """The grid kernel's fixed inputs for one evaluate_grid call; `run` fills columns."""

    def __init__(self, case, arr, table, n, dxi0, total, workers):
        veh = case.vehicle
        self.veh = np.array([veh.reference_area / (2.0 * veh.mass), veh.kt2, veh.ka2,
                             veh.reference_area * veh.reference_length,
                             2.0 * veh.transverse_inertia,
                             veh.axial_inertia / veh.transverse_inertia,
                             # gravity's share of the damping, coasts only (as predict())
                             float(bool(case.gravity_damping)
                                   and getattr(case.path, 'has_gravity', False))])
        width = max(len(veh.aero[k].value) for k in AERO_ORDER)
        self.aero_mach = np.zeros((5, width))
        self.aero_val = np.zeros((5, width))
        self.aero_n = np.ones(5, dtype=np.int64)
        self.aero_swept = np.zeros(5, dtype=np.bool_)
        self.aero_case = np.zeros((5, total))
        for j, key in enumerate(AERO_ORDER):
            co = veh.aero[key]
            if key in arr.aero:
                self.aero_swept[j] = True
                self.aero_case[j] = arr.aero[key]
            elif co.is_constant:
                self.aero_val[j, 0] = co.value[0]
            else:
                self.aero_n[j] = len(co.value)
                self.aero_mach[j, :len(co.mach)] = co.mach
                self.aero_val[j, :len(co.value)] = co.value
        self.tabp, self.tab_y0, self.tab_dy = table_arrays(table)
        self.lin = np.linspace(0.0, 1.0, n)
        self.roll0 = np.ascontiguousarray(arr.roll_rate0, float)
        self.v0 = np.ascontiguousarray(arr.speed0, float)
        self.h0 = np.ascontiguousarray(arr.altitude0, float)
        xi0 = complex(case.xi0)
        self.xi0r, self.xi0i = xi0.real, xi0.imag
        dxi0 = np.broadcast_to(np.asarray(dxi0, complex), (total,))
        self.dxr = np.ascontiguousarray(dxi0.real)
        self.dxi = np.ascontiguousarray(dxi0.imag)
        self.spin_pv = getattr(case.path, 'spin', None) == 'constant_p_over_v'
        self.fout = np.empty((len(FLOAT_KEYS), total))
        self.iout = np.empty((len(INT_KEYS), total), dtype=np.int64)
        self.threads = _threads(workers)
        self.total = total
        # Straight paths: the path length and sin(gamma) per case, as the numpy engine
        # computes them (maps._straight_or_shared).
        g0 = np.asarray(arr.gamma0, float)
        self.s_len = np.ascontiguousarray((case.until_altitude - self.h0) / np.sin(g0))
        self.sin_g0 = np.ascontiguousarray(np.sin(g0))
        self._none2 = np.zeros((5, 1))
        self._none3 = np.zeros((1, 2, 3))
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
        with _LAUNCH:
            old = numba.get_num_threads()
            numba.set_num_threads(self.threads)
            try:
                grid_kernel(cases, coasts, nblocks, mode, self.lin, self.s_len, self.sin_g0,
                            self.h0, self.v0, self.roll0, sh, float(sh_step), ys, dys,
                            np.ascontiguousarray(clen, float), np.ascontiguousarray(cend, float),
                            self.spin_pv, self.tabp, self.tab_y0, self.tab_dy, self.veh,
                            self.aero_mach, self.aero_val, self.aero_n, self.aero_swept,
                            self.aero_case, self.xi0r, self.xi0i, self.dxr, self.dxi,
                            self.fout, self.iout)
            finally:
                numba.set_num_threads(old)

    def columns(self):
        """Return the metric columns over the whole grid (dtypes as the numpy engine's)."""
        cols = {k: self.fout[i].copy() for i, k in enumerate(FLOAT_KEYS)}
        cols['regime_start'] = self.iout[0].astype(np.int8)
        cols['regime_end'] = self.iout[1].astype(np.int8)
        cols['regime_changes'] = self.iout[2].astype(np.int32)
        return cols
