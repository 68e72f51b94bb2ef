# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The compiled batch engine: `sample_path` + `wkb.evaluate` along one path, in one pass.

The same solution as the numpy engine (coefficients.sample_path, wkb.evaluate with
fit_index 0 and delta='numeric'), built from the same kernels (theory/kernels.py)
compiled by numba, with the compiled forms of the numpy engine's finite differences
and quadrature (quadrature.gradient_into, cumulative_integral_into): the two engines
agree to rounding (test/test_kernel_agreement.py). Why: the
numpy engine makes some forty passes over temporaries of the path and most of its time
is the temporaries, not the arithmetic.

Compiled once per machine (`cache=True`); the first run says so on stderr.
"""

import numpy as np

from .quadrature import cumulative_integral_into, gradient_into
from ..theory import kernels as K
from ..theory.jit import AVAILABLE, njit, note_compile  # noqa: F401 (AVAILABLE: for callers)
# Rows of the float output block (`evaluate_path`), in this order.
ROWS = ('density', 'k', 'mach', 'D', 'M', 'T', 'G', 'nutation_rate', 'precession_rate',
        'nutation_amp', 'precession_amp', 'lower', 'upper', 'beta', 'alpha', 'delta',
        'delta_max', 'critical_density', 'oscillatory', 'regime', 'pg')
_R = {name: i for i, name in enumerate(ROWS)}


def _evaluate_path(s, h, speed, gamma, roll, dgamma, table, mass_props, aero, c, gravity,
                   xi0, dxi0, motion, out, scratch, cscratch):
    """
    Fill `out` (len(ROWS), n) for one path; return (K0, K1).

    scratch (16, n) float and cscratch (3, n) complex: work rows, so that nothing is
    allocated here (compiled without reference counting, which cost 15x on the
    per-point lookups' array views under load, measured).

    s, h, speed, gamma, roll: the path's state at the samples (m, m, m/s, rad, rad/s);
    dgamma: dgamma/dS there (1/m); table: atmosphere rows; mass_props, aero: Vehicle.pack;
    c: kernels.kd_factor; gravity: add gravity's share of Re P; xi0 (rad), dxi0 (rad/m).
    """
    n = s.shape[0]
    sg, dk, re, im, v, w, rd, tmp, tmp2, dD, dG, dpg, int_rd, int_g, int_v, int_w = (
        scratch[0], scratch[1], scratch[2], scratch[3], scratch[4], scratch[5], scratch[6],
        scratch[7], scratch[8], scratch[9], scratch[10], scratch[11], scratch[12],
        scratch[13], scratch[14], scratch[15])
    F, dF, d2F = cscratch[0], cscratch[1], cscratch[2]
    rho, kk, D, M, T, G, pg = (out[0], out[1], out[3], out[4], out[5], out[6], out[20])
    rho_max = -np.inf
    gsum = 0.0
    for i in range(n):
        r, slope, curv, a = K.atmosphere_at(h[i], table)
        sgi = np.sin(gamma[i])
        cgi = np.cos(gamma[i])
        sg[i] = sgi
        rho[i] = r
        kk[i] = K.density_gradient(slope, sgi)
        dk[i] = K.density_gradient_rate(slope, curv, sgi, cgi, dgamma[i])
        mach = speed[i] / a
        out[2, i] = mach
        cna, cd, cma, cmq, cmp = K.aero_at(mach, aero)
        D[i], M[i], T[i] = K.eq4_dmt(cna, cd, cma, cmq, cmp, mass_props)
        G[i] = K.eq4_g(roll[i], speed[i], mass_props)
        pg[i] = K.gravity_damping(h[i], speed[i], sgi) if gravity else 0.0
        gsum += G[i]
        if r > rho_max:
            rho_max = r
    gradient_into(D, s, dD)
    gradient_into(G, s, dG)
    gradient_into(pg, s, dpg)
    sign = K.branch_sign(gsum)
    for i in range(n):
        re[i], im[i] = K.normal_form_u2(rho[i], kk[i], D[i], M[i], T[i], G[i], dD[i], dG[i],
                                        c, pg[i], dpg[i])
        v[i], w[i] = K.modal_root(re[i], im[i], sign)
        rd[i] = rho[i] * D[i] + pg[i]
    cumulative_integral_into(rd, s, int_rd)
    cumulative_integral_into(G, s, int_g)
    cumulative_integral_into(v, s, int_v)
    cumulative_integral_into(w, s, int_w)
    for i in range(n):
        F[i] = complex(re[i], im[i])
    gradient_into(F, s, dF)
    gradient_into(dF, s, d2F)
    ln_n = tmp
    ln_p = tmp2
    for i in range(n):
        ln_n[i], ln_p[i] = K.mode_log_amplitudes(int_rd[i], np.sqrt(re[i] * re[i]
                                                                    + im[i] * im[i]), int_w[i])
    # The amplitudes K0, K1 from xi0, dxi0 at the first sample.
    u0 = complex(v[0], w[0])
    r_n, r_p = K.mode_log_derivatives(rd[0], G[0], F[0], dF[0], u0)
    a0, b0 = K.complex_sqrt(sign * v[0], sign * w[0])
    norm = max(np.sqrt(a0 * a0 + b0 * b0), K.TINY)
    half = complex(a0 / norm, -b0 / norm)
    mode_n = np.exp(complex(ln_n[0], 0.5 * int_g[0] + int_v[0])) * half
    mode_p = np.exp(complex(ln_p[0], 0.5 * int_g[0] - int_v[0])) * half
    k0, k1 = K.fit_two_modes(xi0, dxi0, mode_n, mode_p, r_n, r_p)
    ak0, ak1 = abs(k0), abs(k1)
    dmax = 0.0
    for i in range(n):
        e_n = np.exp(ln_n[i])
        e_p = np.exp(ln_p[i])
        amp_n = ak0 * e_n
        amp_p = ak1 * e_p
        out[9, i] = amp_n
        out[10, i] = amp_p
        out[11, i] = abs(amp_n - amp_p)
        out[12, i] = amp_n + amp_p
        out[7, i], out[8, i] = K.modal_rates(G[i], v[i])
        if motion:
            a, b = K.complex_sqrt(sign * v[i], sign * w[i])
            nm = max(np.sqrt(a * a + b * b), K.TINY)
            pc, ps = a / nm, -b / nm
            gh = 0.5 * int_g[i]
            cg, sgh, cv, sv = np.cos(gh), np.sin(gh), np.cos(int_v[i]), np.sin(int_v[i])
            p_, q_, r_, t_ = cg * cv, sgh * sv, sgh * cv, cg * sv
            rn, in_, rp, ip = p_ - q_, r_ + t_, p_ + q_, r_ - t_
            x_re = e_n * (k0.real * rn - k0.imag * in_) + e_p * (k1.real * rp - k1.imag * ip)
            x_im = e_n * (k0.real * in_ + k0.imag * rn) + e_p * (k1.real * ip + k1.imag * rp)
            out[13, i] = x_re * pc - x_im * ps
            out[14, i] = x_re * ps + x_im * pc
        else:
            out[13, i] = np.nan
            out[14, i] = np.nan
        dl = abs(K.eq28_delta(F[i], dF[i], d2F[i]))
        out[15, i] = dl
        if dl > dmax or dl != dl:
            dmax = dl
        out[16, i] = dmax
        osc = K.oscillatory(re[i], G[i], M[i])
        growth = K.growth_rate(amp_n, amp_p, rd[i], K.log_rate(F[i], dF[i]), w[i])
        out[18, i] = 1.0 if osc else 0.0
        out[19, i] = K.regime(osc, growth)
        out[17, i] = K.physical_critical_density(kk[i], D[i], M[i], T[i], G[i], rho_max, c,
                                                 pg[i])
    return k0, k1


_evaluate_path = njit(_evaluate_path, _nrt=False)


def evaluate_path(state, dgamma, atmosphere, vehicle, c, gravity, xi0, dxi0, motion=True):
    """
    Return (columns dict of ROWS arrays, K0, K1) of the WKB motion along one path.

    state: the path's PathState at the samples; dgamma: dgamma/dS there (1/m).
    """
    note_compile('the batch engine', _evaluate_path)
    n = len(state.s)
    out = np.empty((len(ROWS), n))
    scratch = np.empty((16, n))
    cscratch = np.empty((3, n), dtype=complex)
    mass_props, aero = vehicle.pack()
    f = np.ascontiguousarray
    k0, k1 = _evaluate_path(f(state.s, dtype=float), f(state.altitude, dtype=float),
                            f(state.speed, dtype=float), f(state.gamma, dtype=float),
                            f(np.broadcast_to(state.roll_rate, (n,)), dtype=float),
                            f(np.broadcast_to(dgamma, (n,)), dtype=float),
                            atmosphere.table, mass_props, aero, float(c), bool(gravity),
                            complex(xi0), complex(dxi0), bool(motion), out, scratch,
                            cscratch)
    return {name: out[i] for i, name in enumerate(ROWS)}, complex(k0), complex(k1)
