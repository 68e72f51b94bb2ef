# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The batch engine: the WKB solution (wkb.py's derivation) along one path, compiled.

Two entries: `evaluate_path`, from a path's states (the coefficients sampled by the
kernels inside: predict, the forecast), and `evaluate_coefficients`, from coefficients
the caller has (wkb.evaluate: replay and identify on measured flights, the tests).
The same kernels (theory/kernels.py) as every engine, compiled by numba, with the
compiled forms of the finite differences and quadrature (quadrature.gradient_into,
cumulative_integral_into). Its numpy broadcast is the tests' oracle
(test/wkb_oracle.py; test/unit/test_kernel_agreement.py holds the two to rounding):
array passes over temporaries of the path cost most of its time, not the arithmetic.

Four stages: the coefficients with the normal form, the integrals (sequential), then
the bounds (with the forced response's terms and steps); the forced response's
recursion (sequential) and bounds after them. On paths of PARALLEL_POINTS or more each
runs on two threads (by points, the integrals by integrand; the few samples at the
seam of the shares after both), with the same arithmetic as on one, unless the
machine's other cores are taken (`two_threads`).

Compiled once per machine (`cache=True`); the first run says so on stderr.
"""

import os
import threading

import numpy as np

from yaw_predictor.theory import curvature
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory import rows as R
from yaw_predictor.theory.jit import AVAILABLE, njit, note_compile  # noqa: F401 (for callers)
from yaw_predictor.theory.quadrature import (cumulative_integral_into, gradient_into,
                                             gradient_part_into)
# Rows of the float output block (`evaluate_path`), in this order; the work rows' layout
# is theory/rows.py's.
ROWS = R.OUT
SCRATCH_ROWS, COMPLEX_ROWS = len(R.SCRATCH), len(R.COMPLEX)
# The forced response's outputs (`evaluate_path` with forced=True), float rows.
FORCED_OUT = ('nutation_amp', 'precession_amp', 'lower', 'upper', 'beta', 'alpha', 'forced')


def _coefficients(lo, hi, h, speed, gamma, roll, table, mass_props, aero, gravity, turn,
                  out, scratch):
    """
    Stage 1, points lo..hi-1: atmosphere, Eq. 4, gravity's share (pointwise).

    turn: also the lift slope, the path's turn rate Omega and Omega' (the forced
    response), Omega' of the point-mass coast in closed form (curvature.coast_forced_terms
    takes it so too: every engine's forcing is the same, and no sample is differenced).
    """
    # Views of the share, indexed from 0: no negative-index wraparound in the loop.
    h, speed, gamma, roll = h[lo:hi], speed[lo:hi], gamma[lo:hi], roll[lo:hi]
    rho, kk, mach = out[R.DENSITY][lo:hi], out[R.DENSITY_GRADIENT][lo:hi], out[R.MACH][lo:hi]
    sg, D, M, T, G, pg = (scratch[R.SIN_GAMMA][lo:hi], scratch[R.D][lo:hi], scratch[R.M][lo:hi],
                          scratch[R.T][lo:hi], scratch[R.G][lo:hi], scratch[R.PG][lo:hi])
    lift, omega, dom = (scratch[R.LIFT][lo:hi], scratch[R.OMEGA][lo:hi],
                        scratch[R.DOMEGA][lo:hi])
    drag = K.half_area_per_mass(mass_props)
    for i in range(hi - lo):
        r, slope, _, a = K.atmosphere_at(h[i], table)
        sgi = np.sin(gamma[i])
        sg[i] = sgi
        rho[i] = r
        kk[i] = K.density_gradient(slope, sgi)
        mach[i] = speed[i] / a
        cna, cd, cma, cmq, cmp = K.aero_at(mach[i], aero)
        D[i], M[i], T[i] = K.eq4_dmt(cna, cd, cma, cmq, cmp, mass_props)
        G[i] = K.eq4_g(roll[i], speed[i], mass_props)
        pg[i] = K.gravity_damping(h[i], speed[i], sgi) if gravity else 0.0
        if turn:
            cg = np.cos(gamma[i])
            lift[i] = K.eq4_lift(cna, cd, mass_props)
            omega[i] = K.path_turn_rate(K.gravity_turn(h[i], speed[i], cg), h[i], cg)
            dom[i] = K.coast_turn_rate_ds(h[i], speed[i], sgi, cg,
                                          K.coast_speed_log_rate(r, cd, drag, pg[i]))


def _normal_form(lo, hi, s, c, sign, differentiate, out, scratch, cscratch):
    """
    Stage 2, points lo..hi-1: D', G', pg', the normal form, its root, Re P (pointwise).

    sign: the branch sign (kernels.branch_sign of G at the first sample, the rule of
    every engine). differentiate: D', G', pg' by the path's difference (from a path's
    states); false: the caller's rows (coefficients of a measured flight, smoothed).
    """
    re, im, v, w, rd, dD, dG, dpg = (scratch[R.U2_RE], scratch[R.U2_IM], scratch[R.V],
                                     scratch[R.W], scratch[R.RE_P], scratch[R.DD],
                                     scratch[R.DG], scratch[R.DPG])
    D, M, T, G, pg = scratch[R.D], scratch[R.M], scratch[R.T], scratch[R.G], scratch[R.PG]
    F = cscratch[R.F]
    rho, kk = out[R.DENSITY], out[R.DENSITY_GRADIENT]
    if differentiate:
        gradient_part_into(D, s, dD, lo, hi)
        gradient_part_into(G, s, dG, lo, hi)
        gradient_part_into(pg, s, dpg, lo, hi)
    re, im, v, w, rd, dD, dG, dpg = (re[lo:hi], im[lo:hi], v[lo:hi], w[lo:hi], rd[lo:hi],
                                     dD[lo:hi], dG[lo:hi], dpg[lo:hi])
    D, M, T, G, pg, F = D[lo:hi], M[lo:hi], T[lo:hi], G[lo:hi], pg[lo:hi], F[lo:hi]
    rho, kk = rho[lo:hi], kk[lo:hi]
    for i in range(hi - lo):
        re[i], im[i] = K.normal_form_u2(rho[i], kk[i], D[i], M[i], T[i], G[i], dD[i], dG[i],
                                        c, pg[i], dpg[i])
        v[i], w[i] = K.modal_root(re[i], im[i], sign)
        rd[i] = K.damping_re_p(rho[i], D[i], pg[i])
        F[i] = complex(re[i], im[i])


def _coefficients_and_normal_form(lo, hi, h, speed, gamma, roll, table, mass_props, aero,
                                  gravity, turn, s, c, sign, out, scratch, cscratch):
    """
    Stages 1 and 2 over a share lo..hi-1, without waiting for the other share.

    The normal form's differences read the neighbours, so a share's first and last
    points next to the other share (the seam) are left to `_normal_form` after both.
    """
    _coefficients(lo, hi, h, speed, gamma, roll, table, mass_props, aero, gravity, turn,
                  out, scratch)
    n = s.shape[0]
    _normal_form(lo + 1 if lo > 0 else lo, hi - 1 if hi < n else hi, s, c, sign, True, out,
                 scratch, cscratch)


def _integrals(part, s, out, scratch, cscratch):
    """
    Stage 3, the whole path: part 0 Int Re P, Int G, the densest air; 1 Int v, Int w, F'.

    Part 0 takes the densest air, so that the two parts' work is about the same.
    Returns the densest air of the path from part 0 (-inf from part 1).
    """
    v, w, rd, int_rd, int_g, int_v, int_w, G = (
        scratch[R.V], scratch[R.W], scratch[R.RE_P], scratch[R.INT_RE_P], scratch[R.INT_G],
        scratch[R.INT_V], scratch[R.INT_W], scratch[R.G])
    if part == 1:
        cumulative_integral_into(v, s, int_v)
        cumulative_integral_into(w, s, int_w)
        gradient_into(cscratch[R.F], s, cscratch[R.DF])
        return -np.inf
    cumulative_integral_into(rd, s, int_rd)
    cumulative_integral_into(G, s, int_g)
    rho = out[R.DENSITY]
    rho_max = -np.inf
    for i in range(s.shape[0]):
        if rho[i] > rho_max or rho[i] != rho[i]:    # np.max: a NaN stays
            rho_max = rho[i]
    return rho_max


def _fit(xi0, dxi0, j, sign, given, scratch, cscratch):
    """
    Fit the amplitudes K0, K1 to xi0, dxi0 at sample j, on the branch of `sign`.

    given: xi0, dxi0 are the two modes' values there (m_n, m_p: the arms of a flight
    under way, continued without re-fitting), not the motion and its S-derivative.
    Returns (K0, K1, sign, the unit modes and their log-derivatives there).
    """
    re, im, v, w, rd, int_rd, int_g, int_v, int_w, G = (
        scratch[R.U2_RE], scratch[R.U2_IM], scratch[R.V], scratch[R.W], scratch[R.RE_P],
        scratch[R.INT_RE_P], scratch[R.INT_G], scratch[R.INT_V], scratch[R.INT_W],
        scratch[R.G])
    F, dF = cscratch[R.F], cscratch[R.DF]
    ln_n, ln_p = K.mode_log_amplitudes(int_rd[j], np.sqrt(re[j] * re[j] + im[j] * im[j]),
                                       int_w[j])
    r_n, r_p = K.mode_log_derivatives(rd[j], G[j], F[j], dF[j], complex(v[j], w[j]))
    pc, ps = K.half_phase(v[j], w[j], sign)
    mode_n, mode_p = K.unit_modes(ln_n, ln_p, int_g[j], int_v[j], pc, ps)
    if given:
        k0, k1 = xi0 / mode_n, dxi0 / mode_p
    else:
        k0, k1 = K.fit_two_modes(xi0, dxi0, mode_n, mode_p, r_n, r_p)
    return k0, k1, sign, mode_n, mode_p, r_n, r_p


def _bounds(lo, hi, s, speed, c, rho_max, sign, k0, k1, motion, forced, given_delta, out,
            scratch, cscratch, fscratch, flag):
    """
    Stage 4, points lo..hi-1: F'', bounds, rates, motion, Eq. 28, regime, critical density.

    given_delta: |delta| is the caller's, in out's delta row already (the local form of
    a measured flight, wkb.local_delta), not Eq. 28 of the sampled F.

    forced: also the forced response's terms (curvature.forced_terms_at, the free modes
    m_n, m_p and the half phase into fscratch, the flags; Omega' from stage 1) and its
    affine steps (curvature._forced_steps), from the values this stage holds; else
    fscratch and flag are not touched.
    """
    re, im, v, w, rd, ln_n, ln_p, int_rd, int_g, int_v, int_w = (
        scratch[R.U2_RE], scratch[R.U2_IM], scratch[R.V], scratch[R.W], scratch[R.RE_P],
        scratch[R.LN_N], scratch[R.LN_P], scratch[R.INT_RE_P], scratch[R.INT_G],
        scratch[R.INT_V], scratch[R.INT_W])
    D, M, T, G, pg, lift, omega = (scratch[R.D], scratch[R.M], scratch[R.T], scratch[R.G],
                                   scratch[R.PG], scratch[R.LIFT], scratch[R.OMEGA])
    F, dF, d2F = cscratch[R.F], cscratch[R.DF], cscratch[R.D2F]
    rho, kk = out[R.DENSITY], out[R.DENSITY_GRADIENT]
    gradient_part_into(dF, s, d2F, lo, hi)
    # Views of the share, indexed from 0: no negative-index wraparound a point.
    re, im, v, w, rd, ln_n, ln_p, int_rd, int_g, int_v, int_w = (
        re[lo:hi], im[lo:hi], v[lo:hi], w[lo:hi], rd[lo:hi], ln_n[lo:hi], ln_p[lo:hi],
        int_rd[lo:hi], int_g[lo:hi], int_v[lo:hi], int_w[lo:hi])
    D, M, T, G, pg, lift, omega = (D[lo:hi], M[lo:hi], T[lo:hi], G[lo:hi], pg[lo:hi],
                                   lift[lo:hi], omega[lo:hi])
    F, dF, d2F, rho, kk, speed = (F[lo:hi], dF[lo:hi], d2F[lo:hi], rho[lo:hi], kk[lo:hi],
                                  speed[lo:hi])
    nut_r, prec_r, amp_n_r, amp_p_r, lower, upper, beta, alpha, delta, rho_cr, code = (
        out[R.NUTATION_RATE][lo:hi], out[R.PRECESSION_RATE][lo:hi],
        out[R.NUTATION_AMP][lo:hi], out[R.PRECESSION_AMP][lo:hi], out[R.LOWER][lo:hi],
        out[R.UPPER][lo:hi], out[R.BETA][lo:hi], out[R.ALPHA][lo:hi], out[R.DELTA][lo:hi],
        out[R.CRITICAL_DENSITY][lo:hi], out[R.REGIME][lo:hi])
    if forced:
        g, r_n, r_p, P, Q, f, m_n, m_p, half = (
            fscratch[R.SOURCE][lo:hi], fscratch[R.R_N][lo:hi], fscratch[R.R_P][lo:hi],
            fscratch[R.P][lo:hi], fscratch[R.Q][lo:hi], fscratch[R.FORCING][lo:hi],
            fscratch[R.M_N][lo:hi], fscratch[R.M_P][lo:hi], fscratch[R.HALF][lo:hi])
        dom_, flag_ = scratch[R.DOMEGA][lo:hi], flag[lo:hi]
    # A loop of its own: cheaper than one more call inside the long loop below.
    for i in range(hi - lo):
        ln_n[i], ln_p[i] = K.mode_log_amplitudes(int_rd[i], np.sqrt(re[i] * re[i]
                                                                    + im[i] * im[i]), int_w[i])
    ak0, ak1 = abs(k0), abs(k1)
    for i in range(hi - lo):
        e_n = K.scaled_amplitude(1.0, ln_n[i])
        e_p = K.scaled_amplitude(1.0, ln_p[i])
        amp_n = ak0 * e_n   # K.scaled_amplitude(|K0|, ln_n), from its exp
        amp_p = ak1 * e_p
        amp_n_r[i] = amp_n
        amp_p_r[i] = amp_p
        lower[i] = abs(amp_n - amp_p)
        upper[i] = amp_n + amp_p
        nut, prec = K.modal_rates(G[i], v[i])
        nut_r[i], prec_r[i] = nut * speed[i], prec * speed[i]   # rad/m -> rad/s
        if motion or forced:
            pc, ps = K.half_phase(v[i], w[i], sign)
            mn, mp = K.modal_motion(e_n, e_p, k0, k1, int_g[i], int_v[i], pc, ps)
        if motion:
            beta[i] = (mn + mp).real
            alpha[i] = (mn + mp).imag
        else:
            beta[i] = np.nan
            alpha[i] = np.nan
        if given_delta:
            di = delta[i]
        else:
            di = K.modulus(K.eq28_delta(F[i], dF[i], d2F[i]))
            delta[i] = di
        osc = K.oscillatory(re[i], G[i], M[i])
        growth = K.growth_rate(amp_n, amp_p, rd[i], K.log_rate(F[i], dF[i]), w[i])
        code[i] = K.regime(osc, growth)
        rho_cr[i] = K.physical_critical_density(kk[i], D[i], M[i], T[i], G[i], rho_max, c,
                                                pg[i])
        if forced:
            (f[i], g[i], r_n[i], r_p[i], P[i], Q[i], flag_[i]) = curvature.forced_terms_at(
                omega[i], dom_[i], rd[i], rho[i], lift[i], D[i], M[i], T[i], G[i], pg[i],
                F[i], dF[i], complex(v[i], w[i]), osc, di)
            half[i] = complex(pc, ps)
            m_n[i] = mn
            m_p[i] = mp
    if forced:
        # The affine steps between this share's samples; the one into the other share
        # (the seam) is left to curvature._forced_steps after both.
        curvature._forced_steps(lo, hi if hi >= s.shape[0] else hi - 1, s, scratch,
                                fscratch, flag)


# Every stage but the fit releases the GIL: a long path is split between two threads
# (stages 1, 2 and 4 by points, stage 3 by integrand).
_coefficients = njit(_coefficients, _nrt=False, nogil=True)
_normal_form = njit(_normal_form, _nrt=False, nogil=True)
_coefficients_and_normal_form = njit(_coefficients_and_normal_form, _nrt=False, nogil=True)
_integrals = njit(_integrals, _nrt=False, nogil=True)
_fit = njit(_fit, _nrt=False)
_bounds = njit(_bounds, _nrt=False, nogil=True)
_STAGES = (_coefficients_and_normal_form, _normal_form, _integrals, _fit, _bounds)
# The stages each entry runs (evaluate_path, evaluate_coefficients), the forced ones aside.
_PATH_STAGES = _STAGES
_COEFFICIENT_STAGES = (_normal_form, _integrals, _fit, _bounds)


PARALLEL_POINTS = 4096   # paths at least this long run on two threads
THREADS = None   # None: `two_threads` decides; 1 or 2 to impose (benchmarks)
_CPUS = os.cpu_count() or 1
_LOCAL = threading.local()
_POOL = []
_WARM = set()   # the stage sets compiled or loaded in this process


def _scratch(n):
    """
    Work rows for n points, kept per thread and reused.

    Fresh multi-megabyte blocks come from mmap and page-fault on first touch, a cost
    the size of the engine's own work (benchmarks/RESULTS.md).
    """
    held = getattr(_LOCAL, 'blocks', None)
    if held is None or held[0].size < SCRATCH_ROWS * n:
        held = _LOCAL.blocks = (np.empty(SCRATCH_ROWS * n),
                                np.empty(COMPLEX_ROWS * n, dtype=complex))
    # Contiguous (rows, n) views of the front of the flat blocks: one compiled layout.
    return (held[0][:SCRATCH_ROWS * n].reshape(SCRATCH_ROWS, n),
            held[1][:COMPLEX_ROWS * n].reshape(COMPLEX_ROWS, n))


# The bounds stage's forced-response rows where there is none (never touched).
_NO_FORCED = (np.empty((len(curvature.FORCED_ROWS), 0), dtype=complex),
              np.empty(0, dtype=np.bool_))


def _forced_scratch(n):
    """Return the forced stages' complex work rows for n points, per thread."""
    rows = len(curvature.FORCED_ROWS)
    held = getattr(_LOCAL, 'forced', None)
    if held is None or held.size < rows * n:
        held = _LOCAL.forced = np.empty(rows * n, dtype=complex)
    return held[:rows * n].reshape(rows, n)


def evaluate_path(state, atmosphere, vehicle, c, gravity, xi0, dxi0, motion=True,
                  forced=False, start=None, delta_max0=0.0, arms=False, sign=None,
                  rho_max=0.0):
    """
    Return (columns dict of ROWS arrays, K0, K1) of the WKB motion along one path.

    state: the path's PathState at the samples. The rates come in rad/s (times V).
    forced: add the path-curvature forcing's response (theory/curvature.py; a path with
    gravity, `gravity` true): the columns then hold 'free', the free motion's ROWS
    named in FORCED_OUT (a dict), and in their place the forced motion's, besides
    'forced' (|a_n| + |a_p|, or |xi_f| where flagged) and 'forced_flag' (int8, 1 where
    the modes fail). start: the forced response (xi_f, xi_f') at the first sample (rad,
    rad/m: a forecast continuing a flight's), split onto this path's modes there; None:
    from rest. delta_max0: Eq. 28's running max before the first sample: above
    TRUST_LIMIT the modes are failed from the start. arms: xi0, dxi0 are the modes'
    values m_n, m_p at the first sample (a forecast continuing a flight's), not the
    motion and its rate. sign: the branch sign that labels the modes (the flight's;
    None: kernels.branch_sign of G at the first sample). rho_max: the densest air
    before the path (kg/m^3), for the choice of the physical critical root.
    """
    if forced and not gravity:
        raise ValueError('the forced response needs a path with gravity (gravity=True)')
    n = len(state.s)
    if n < 3:
        raise ValueError(f'the batch engine needs at least 3 points along the path, got {n}')
    mass_props, aero = vehicle.pack()
    f = np.ascontiguousarray
    s = f(state.s, dtype=float)
    h, speed, gamma = (f(state.altitude, dtype=float), f(state.speed, dtype=float),
                       f(state.gamma, dtype=float))
    roll = f(np.broadcast_to(state.roll_rate, (n,)), dtype=float)
    c = float(c)
    sign = float(K.branch_sign(K.eq4_g(roll[0], speed[0], mass_props)) if sign is None
                 else sign)

    def rows(out, scratch, cscratch, helper):
        _split(_coefficients_and_normal_form, helper, n, h, speed, gamma, roll,
               atmosphere.table, mass_props, aero, bool(gravity), bool(forced), s, c, sign,
               out, scratch, cscratch)
        if helper is not None:   # the seam's differences read both shares
            _normal_form(n // 2 - 1, n // 2 + 1, s, c, sign, True, out, scratch, cscratch)

    cols, fit, _ = _evaluate(n, s, speed, c, sign, rows, xi0, dxi0, 0, motion, forced,
                             start, delta_max0, (), False, bool(arms), float(rho_max),
                             _PATH_STAGES)
    return cols, complex(fit[0]), complex(fit[1])


# The work rows `evaluate_coefficients` copies out for its caller (WKBResult's).
_KEPT = (R.U2_RE, R.U2_IM, R.V, R.W, R.INT_RE_P, R.INT_G, R.INT_V, R.INT_W)


def evaluate_coefficients(s, density, k, D, M, T, G, pg, dD, dG, dpg, c, xi0, dxi0,
                          fit_index=0, motion=True, forcing=None, start=None,
                          delta_max0=0.0, delta=None):
    """
    Return (columns, fit, kept) of the WKB motion along given coefficients (wkb.evaluate).

    The arrays over the n samples of s: Eq. 4's D, M, T, G, the density and its log
    gradient k, gravity's share pg of Re P, and the S-derivatives dD, dG, dpg as the
    caller has them (differenced or smoothed). xi0, dxi0 are fitted at fit_index.
    forcing: (lift slope, Omega, Omega') for the forced response (as evaluate_path's
    forced, with its start and delta_max0), or None. delta: |delta| along the path where
    the caller has its own (the local form), else Eq. 28 of the sampled F. The rates
    come in rad/m. fit:
    (K0, K1, sign, unit modes and their log-derivatives at fit_index); kept: copies of
    the rows in _KEPT, then F, F', F'' (complex), then, with the forcing, fscratch's
    rows (FORCED_ROWS) and the flags.
    """
    n = len(s)
    if n < 3:
        raise ValueError(f'the batch engine needs at least 3 points along the path, got {n}')
    if not 0 <= fit_index < n:
        raise ValueError(f'fit_index {fit_index} is not a sample of the {n}-point path')
    f = np.ascontiguousarray
    s = f(s, dtype=float)
    given = [f(np.broadcast_to(x, (n,)), dtype=float)
             for x in (density, k, D, M, T, G, pg, dD, dG, dpg)]
    extra = () if forcing is None else [f(np.broadcast_to(x, (n,)), dtype=float)
                                        for x in forcing]
    c = float(c)
    sign = float(K.branch_sign(given[5][0]))

    def rows(out, scratch, cscratch, helper):
        out[R.DENSITY][:], out[R.DENSITY_GRADIENT][:] = given[0], given[1]
        out[R.MACH][:] = np.nan
        for row, x in zip((R.D, R.M, R.T, R.G, R.PG, R.DD, R.DG, R.DPG), given[2:]):
            scratch[row] = x
        for row, x in zip((R.LIFT, R.OMEGA, R.DOMEGA), extra):
            scratch[row] = x
        if delta is not None:
            out[R.DELTA][:] = delta
        _split(_normal_form, helper, n, s, c, sign, False, out, scratch, cscratch)

    return _evaluate(n, s, np.ones(n), c, sign, rows, xi0, dxi0, int(fit_index), motion,
                     forcing is not None, start, delta_max0, _KEPT, delta is not None,
                     stages=_COEFFICIENT_STAGES)


def _evaluate(n, s, speed, c, sign, rows, xi0, dxi0, j, motion, forced, start, delta_max0,
              kept, given_delta=False, arms=False, rho_max=0.0, stages=()):
    """Run `rows` (stages 1-2), then the rest, on two threads where `two_threads`."""
    # Said once per process and entry: the stages this call runs (an entry's stages are
    # only cached once it has run, so the other's would always look uncompiled).
    stages = stages + (curvature.FORCED_STAGES if forced else ())
    if stages not in _WARM:
        note_compile('the batch engine', *stages)
    # One array per column: blocks under glibc's mmap threshold come back from the
    # heap without page faults, where one (rows, n) block is mapped afresh each call.
    out = tuple(np.empty(n) for _ in ROWS)
    helper = _helper() if two_threads(n) else None
    if helper is not None and not helper.claim():
        helper = None   # another thread's call has it: this one runs on one thread
    try:
        scratch, cscratch = _scratch(n)
        rows(out, scratch, cscratch, helper)
        cols, fit, fscratch, flag = _stages(n, s, speed, c, sign, xi0, dxi0, j, motion,
                                            forced, start, delta_max0, given_delta, arms,
                                            rho_max, out, scratch, cscratch, helper)
        # The per-thread rows are reused by the next call: copies of those asked for.
        keep = ()
        if kept:
            keep = tuple(scratch[r].copy() for r in kept) + tuple(cscratch.copy())
            if forced:
                keep += (fscratch.copy(), flag.copy())
    finally:
        if helper is not None:
            helper.release()
    _WARM.add(stages)
    # The running maximum of |delta| (numpy's maximum propagates NaN, as the reference).
    np.maximum.accumulate(cols['delta'], out=cols['delta_max'])
    return cols, fit, keep


def _stages(n, s, speed, c, sign, xi0, dxi0, j, motion, forced, start, delta_max0,
            given_delta, arms, rho_max, out, scratch, cscratch, helper):
    """Run stages 3 and 4 and the forced ones (`_evaluate`), shares on the helper if any."""
    two = helper is not None
    half = n // 2 if two else n
    path_max = max(_pair(_integrals, helper, s, out, scratch, cscratch))
    # The densest air of the path or before it: a NaN in the path's stays (the caller
    # sees its input was bad), a NaN given for before it is ignored.
    rho_max = rho_max if rho_max > path_max else path_max
    fit = _fit(complex(xi0), complex(dxi0), j, sign, arms, scratch, cscratch)
    k0, k1, sign = fit[:3]
    if forced:
        fscratch = _forced_scratch(n)
        flag = np.empty(n, dtype=np.bool_)
    else:
        fscratch, flag = _NO_FORCED
    _split(_bounds, helper, n, s, speed, c, rho_max, sign, k0, k1, bool(motion),
           bool(forced), given_delta, out, scratch, cscratch, fscratch, flag)
    cols = {name: out[i] for i, name in enumerate(ROWS)}
    if forced:
        # The modes fail from where Eq. 28's running max first passes the limit, not only
        # where |delta| is large (the error is carried forward: curvature.carried_flags).
        curvature.carried_flags(out[R.DELTA], flag)
        if delta_max0 > K.TRUST_LIMIT:
            flag[:] = True
        rows = tuple(np.empty(n) for _ in FORCED_OUT)
        carry = np.zeros(4, dtype=complex)
        if start is not None:
            carry[:] = curvature.split_onto_modes(complex(start[0]), complex(start[1]),
                                                  bool(flag[0]), fscratch[R.R_N][0],
                                                  fscratch[R.R_P][0])
        if two:
            curvature._forced_steps(half - 1, half, s, scratch, fscratch, flag)   # the seam
            # The first share's bounds as soon as the recursion has passed it.
            curvature._forced_recursion(0, half, s, fscratch, flag, carry)
            helper.submit(curvature._forced_bounds, 0, half, fscratch, flag, out[R.BETA],
                          out[R.ALPHA], *rows)
        rest = half if two else 0
        try:
            curvature._forced_recursion(rest, n, s, fscratch, flag, carry)
            curvature._forced_bounds(rest, n, fscratch, flag, out[R.BETA], out[R.ALPHA],
                                     *rows)
        finally:
            if two:
                helper.wait()
        cols['free'] = {name: cols[name] for name in FORCED_OUT[:-1]}
        cols.update(zip(FORCED_OUT, rows))
        cols['forced_flag'] = flag.view(np.int8)
    return cols, fit, fscratch, flag


def two_threads(n):
    """
    Tell whether a path of n points is split between two threads.

    Only if no more tasks are runnable right now than there are cores (/proc/loadavg,
    this one included): on a loaded machine the second thread waits for a core at
    every stage and the split was slower than one thread (benchmarks/RESULTS.md).
    """
    if THREADS is not None:   # still not below 16 points: each share needs its own ends
        return THREADS >= 2 and AVAILABLE and n >= 16
    if n < PARALLEL_POINTS or not AVAILABLE or _CPUS < 2:
        return False
    try:
        with open('/proc/loadavg', 'rb') as f:
            runnable = int(f.read().split()[3].split(b'/')[0])
    except (OSError, ValueError, IndexError):
        return True
    return runnable <= _CPUS


class _Helper:
    """
    The second thread of a two-thread call: one task at a time, handed over by two locks.

    Two bare locks (go, done) instead of an executor's queue and future: a hand-over
    then costs about half as much, and a path makes four of them. One caller owns the
    helper at a time (`claim`); others run on their own thread.
    """

    def __init__(self):
        self._go, self._done, self._owner = (threading.Lock(), threading.Lock(),
                                             threading.Lock())
        self._go.acquire()
        self._done.acquire()
        self._task = self._result = self._error = None
        threading.Thread(target=self._run, name='wkb-batch', daemon=True).start()

    def _run(self):
        while True:
            self._go.acquire()
            fn, args = self._task
            self._task = None   # the call's arrays are not held after it
            try:
                self._result, self._error = fn(*args), None
            except BaseException as e:   # handed to the caller in `wait`
                self._result, self._error = None, e
            self._done.release()

    def claim(self):
        """Take the helper for one call (False: another thread has it)."""
        return self._owner.acquire(blocking=False)

    def release(self):
        """Give the helper back (after `claim` returned True)."""
        self._owner.release()

    def submit(self, fn, *args):
        """Start fn(*args) on the helper thread; `wait` for it before the next."""
        self._task = (fn, args)
        self._go.release()

    def wait(self):
        """
        Return the submitted task's result (raise its exception).

        Interrupted while waiting (KeyboardInterrupt), the helper is given up: its task
        may still be running, and a later call must not take that task's hand-over for
        its own. The next call starts a new helper.
        """
        try:
            self._done.acquire()
        except BaseException:
            _POOL.clear()
            raise
        error, result, self._error, self._result = self._error, self._result, None, None
        if error is not None:
            raise error
        return result


def _helper():
    """Return this process's helper thread, started on first use (again after a fork)."""
    if not _POOL or _POOL[0][0] != os.getpid():
        _POOL[:] = [(os.getpid(), _Helper())]
    return _POOL[0][1]


def _pair(stage, helper, *args):
    """Return (stage(0, *args), stage(1, *args)), part 1 on the helper thread if any."""
    if helper is None:
        return stage(0, *args), stage(1, *args)
    helper.submit(stage, 1, *args)
    try:
        first = stage(0, *args)
    finally:
        second = helper.wait()
    return first, second


def _split(stage, helper, n, *args):
    """Run stage(lo, hi, *args) over 0..n, the second half on the helper thread if any."""
    if helper is None:
        stage(0, n, *args)
        return
    half = n // 2
    helper.submit(stage, half, n, *args)
    try:
        stage(0, half, *args)
    finally:
        helper.wait()
