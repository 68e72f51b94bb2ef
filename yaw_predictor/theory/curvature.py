# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The path's curvature as a forcing of Eq. 3, and the forced (particular) response.

Derivation and validity: docs/curvature.md. Eq. 3 is written about the velocity; on a
coast the velocity turns down at Omega = g cos(gamma) / V^2 per metre
(kernels.path_turn_rate), which forces the yaw:

    xi'' + P xi' + Q xi = f,   f = i Omega' + i (Re P - rho lift) Omega + G Omega

(kernels.curvature_forcing). The forced response with zero yaw and yaw rate at the
first sample is, by variation of parameters on the two WKB modes,

    xi_f = a_n + a_p,   a_(n,p)(S) = +-Int_S0^S y(S) / y(s) f(s) / (2 i u(s)) ds,

stepped exactly for piecewise-linear mode logs and sources (kernels.forced_step), so
the sampling need not resolve the oscillation. Where the motion is not oscillatory
(kernels.oscillatory false) or the WKB error is large (|delta| > TRUST_LIMIT) the
modes fail, and there xi_f is the numerical solution of the forced Eq. 3 (classical
RK4 with substeps, P, Q and f linear between samples), split into a_n, a_p again
where the modes hold; those samples are flagged.

The total motion is (m_n + a_n) + (m_p + a_p), m = K y the free modes, so the bounds
are |m_n + a_n| + |m_p + a_p| and their difference (flagged samples: the free bounds
widened by |xi_f|). Its engine: the compiled batch engine's stages
(`forced_terms_at` inside its bounds stage, `_forced_steps`, `_forced_recursion`,
`_forced_bounds`: wkb_compiled, from a path's states or from coefficients with
`forcing_rows`), on the rows that engine holds; the engines that step sample by sample
(streaming, maps) call `coast_forced_terms` and `forced_advance`. The numpy broadcast,
for the tests, is test/wkb_oracle.py. The
forcing is applied with gravity's share of the damping (theory.gravity_damping), whose
V'/V it needs, and only on paths with gravity.
"""

from dataclasses import dataclass

import numpy as np

from yaw_predictor.theory import kernels as K
from yaw_predictor.theory import rows as R
from yaw_predictor.theory.jit import njit

RK4_STEP = 0.25        # substep so that |P| h and sqrt|Q| h stay below this
RK4_MAX_SUBSTEPS = 20000


@dataclass
class ForcedResponse:
    """The forced response along a path (arrays over s): rad, complex where marked."""

    a_n: np.ndarray        # complex: the forced share carried by the nutation mode
    a_p: np.ndarray        # complex: ... by the precession mode
    xi: np.ndarray         # complex: a_n + a_p, the forced response itself
    flag: np.ndarray       # bool: modes invalid here, xi_f numerical (a_p = 0, a_n = xi)
    forcing: np.ndarray    # complex f (1/m)
    repose: np.ndarray     # complex f / Q, the quasi-steady yaw of repose

    @property
    def envelope(self):
        """Return |a_n| + |a_p| (rad): a bound on |xi_f| (`yaw_forced_rad`)."""
        return np.abs(self.a_n) + np.abs(self.a_p)


# --- the recursion, shared by every engine --------------------------------------------

@K.jitable
def numerical_step(h, an, ap, x, dx, flag0, flag1, rn0, rn1, rp0, rp1, P0, P1, Q0, Q1, f0,
                   f1):
    """
    One step of length h where the modes fail at either end: (a_n, a_p, xi_f, xi_f') after it.

    From the modes' a_n, a_p at the start if they hold there (flag0 false), else from
    x, dx; RK4 substeps of the forced Eq. 3 with P, Q, f linear over the step; back onto
    the modes at the end if they hold there (flag1 false: r_n, r_p their log-derivatives),
    else a_n = xi_f, a_p = 0. Every engine's numerical step (batch and streaming).
    """
    if not flag0:
        x = an + ap
        dx = an * rn0 + ap * rp0
    rate = max(K.modulus(P0), K.modulus(P1), np.sqrt(K.modulus(Q0)), np.sqrt(K.modulus(Q1)))
    m = int(min(max(np.ceil(abs(h) * rate / RK4_STEP), 1.0), RK4_MAX_SUBSTEPS))
    d = h / m
    for i in range(m):
        t0 = i / m
        th = (i + 0.5) / m
        t1 = (i + 1.0) / m
        p0, q0, g0 = P0 + t0 * (P1 - P0), Q0 + t0 * (Q1 - Q0), f0 + t0 * (f1 - f0)
        ph, qh, gh = P0 + th * (P1 - P0), Q0 + th * (Q1 - Q0), f0 + th * (f1 - f0)
        p1, q1, g1 = P0 + t1 * (P1 - P0), Q0 + t1 * (Q1 - Q0), f0 + t1 * (f1 - f0)
        k1x, k1v = dx, K.eq3_acceleration(x, dx, p0, q0, g0)
        k2x = dx + 0.5 * d * k1v
        k2v = K.eq3_acceleration(x + 0.5 * d * k1x, k2x, ph, qh, gh)
        k3x = dx + 0.5 * d * k2v
        k3v = K.eq3_acceleration(x + 0.5 * d * k2x, k3x, ph, qh, gh)
        k4x = dx + d * k3v
        k4v = K.eq3_acceleration(x + d * k3x, k4x, p1, q1, g1)
        x = x + d / 6.0 * (k1x + 2.0 * (k2x + k3x) + k4x)
        dx = dx + d / 6.0 * (k1v + 2.0 * (k2v + k3v) + k4v)
    return split_onto_modes(x, dx, flag1, rn1, rp1)


@K.jitable
def split_onto_modes(x, dx, flag, r_n, r_p):
    """
    Return (a_n, a_p, xi_f, xi_f') of a forced state xi_f, xi_f' on the modes at a sample.

    a_n + a_p = xi_f, a_n r_n + a_p r_p = xi_f' (r: the modes' log-derivatives there);
    where the modes fail (flag) the state stays numerical: a_n = xi_f, a_p = 0.
    """
    if flag:
        return x, 0j, x, dx
    an = (dx - r_p * x) / (r_n - r_p)
    return an, x - an, x, dx


@K.jitable
def _numerical_step(j, h, an, ap, x, dx, r_n, r_p, P, Q, f, flag):
    """`numerical_step` from sample j to j + 1 of the path's arrays."""
    return numerical_step(h, an, ap, x, dx, flag[j], flag[j + 1], r_n[j], r_n[j + 1],
                          r_p[j], r_p[j + 1], P[j], P[j + 1], Q[j], Q[j + 1], f[j],
                          f[j + 1])


@K.jitable
def mode_log_step(ln_n0, ln_n1, ln_p0, ln_p1, int_g0, int_g1, int_v0, int_v1, half0, half1):
    """
    Return (dln, dlp): the steps of the unit modes' complex logs from one sample to the next.

    kernels.unit_modes: log y = ln + i (Int G / 2 +- Int v) + i arg(half), half the half
    phase (pc + i ps); its turn is taken as the angle of half1 conj(half0), unwrapped.
    """
    z = half1 * np.conj(half0)
    common = 0.5 * (int_g1 - int_g0) + np.arctan2(z.imag, z.real)
    dv = int_v1 - int_v0
    return (ln_n1 - ln_n0) + 1j * (common + dv), (ln_p1 - ln_p0) + 1j * (common - dv)


# --- the forcing's rows from coefficients (wkb.evaluate with forcing) ----------------

def forcing_rows(c, vehicle):
    """
    Return (lift slope, Omega, Omega') along PathCoefficients c, from c's states.

    The point-mass coast's gravity turn, with Omega' in closed form
    (kernels.coast_turn_rate_ds, as every engine takes it: no sample is differenced).
    """
    cg = np.cos(c.gamma)
    mass_props, aero = vehicle.pack()
    cna, cd, _, _, _ = K.aero_at(c.mach, aero)
    pg = 0.0 if c.P_gravity is None else c.P_gravity
    omega = K.path_turn_rate(K.gravity_turn(c.altitude, c.speed, cg), c.altitude, cg)
    domega = K.coast_turn_rate_ds(c.altitude, c.speed, np.sin(c.gamma), cg,
                                  K.coast_speed_log_rate(c.density, cd,
                                                         K.half_area_per_mass(mass_props), pg))
    return K.eq4_lift(cna, cd, mass_props), omega, domega


# --- bounds --------------------------------------------------------------------------

@K.jitable
def bounds_of(m_n, m_p, a_n, a_p, xi, flag):
    """
    (amp_n, amp_p, lower, upper, forced) of the forced motion (m_n + a_n) + (m_p + a_p).

    Arrays (numpy) or one sample (compiled). Flagged samples (the modes fail): the free
    bounds widened by |xi_f|; forced: |a_n| + |a_p|, or |xi_f| where flagged.
    """
    # One modulus each: where flagged they are the free modes' |m_n|, |m_p|.
    xf = K.modulus(xi)
    mod_n = K.modulus(K.select(flag, m_n, m_n + a_n))
    amp_p = K.modulus(K.select(flag, m_p, m_p + a_p))
    amp_n = mod_n + K.select(flag, xf, 0.0)
    lower = K.select(flag, np.maximum(np.abs(mod_n - amp_p) - xf, 0.0),
                     np.abs(amp_n - amp_p))
    forced = K.select(flag, xf, K.modulus(a_n) + K.modulus(a_p))
    return amp_n, amp_p, lower, amp_n + amp_p, forced


def forced_bounds(m_n, m_p, fr):
    """
    (amp_n, amp_p, lower, upper) of the forced motion (m_n + a_n) + (m_p + a_p) (rad).

    Flagged samples (the modes fail): the free bounds widened by |xi_f|.
    """
    return bounds_of(m_n, m_p, fr.a_n, fr.a_p, fr.xi, fr.flag)[:4]


# --- the compiled engine's stages (wkb_compiled.evaluate_path with forced=True) --------
# They read the engine's rows by the names of theory/rows.py; their own are fscratch's
# complex rows (FORCED_ROWS) and flag.
FORCED_ROWS = R.FORCED


@K.jitable
def forced_terms_at(omega, domega_ds, re_p, rho, lift, D, M, T, G, pg, F, dF, u,
                    is_oscillatory, delta):
    """
    One sample's forced terms: (f, g, r_n, r_p, P, Q, flag) (complex but the flag).

    The forcing f, its source g = f / (2 i u), the modes' log-derivatives, Eq. 3's P, Q
    and the flag (the modes fail: not oscillatory, or |delta| > TRUST_LIMIT; delta may be
    Eq. 28's running max, as the streaming engine passes, see `carried_flags`). Stage 1 of
    the compiled engine's forced response, inside its bounds stage
    (wkb_compiled._bounds), which holds the free modes and delta already.
    """
    fi = K.curvature_forcing(omega, domega_ds, re_p, rho, lift, G)
    r_n, r_p = K.mode_log_derivatives(re_p, G, F, dF, u)
    P, Q = K.eq3_pq(rho, D, M, T, G, pg)
    flag = (not is_oscillatory) or delta > K.TRUST_LIMIT
    return fi, K.forced_source(fi, u), r_n, r_p, P, Q, flag


@K.jitable
def coast_forced_terms(h, speed, sin_gamma, cos_gamma, rho, cna, cd, D, M, T, G, pg, F, dF,
                       u, re_p, is_oscillatory, delta, mass_props):
    """
    `forced_terms_at` on a point-mass coast, from its state: (f, g, r_n, r_p, P, Q, flag).

    Omega and Omega' of the coast in closed form (kernels.path_turn_rate,
    kernels.coast_turn_rate_ds: no samples differenced, so noise in V does not reach
    the i Omega' term); cna, cd at the sample's Mach number. The streaming engine and
    the maps, which step sample by sample.
    """
    omega = K.path_turn_rate(K.gravity_turn(h, speed, cos_gamma), h, cos_gamma)
    drag = K.half_area_per_mass(mass_props)
    domega = K.coast_turn_rate_ds(h, speed, sin_gamma, cos_gamma,
                                  K.coast_speed_log_rate(rho, cd, drag, pg))
    lift = K.eq4_lift(cna, cd, mass_props)
    return forced_terms_at(omega, domega, re_p, rho, lift, D, M, T, G, pg, F, dF, u,
                           is_oscillatory, delta)


@K.jitable
def forced_advance(h, an, ap, x, dx, flag0, flag1, ln_n0, ln_n1, ln_p0, ln_p1, int_g0,
                   int_g1, int_v0, int_v1, half0, half1, g0, g1, rn0, rn1, rp0, rp1, P0, P1,
                   Q0, Q1, f0, f1):
    """
    One step of length h of the forced state (a_n, a_p, xi_f, xi_f') to the next sample.

    Exact on the modes where they hold at both ends (`mode_log_step`,
    kernels.forced_step); else `numerical_step`. Values at the step's two ends: 0, 1.
    """
    if not flag0 and not flag1:
        dln, dlp = mode_log_step(ln_n0, ln_n1, ln_p0, ln_p1, int_g0, int_g1, int_v0,
                                 int_v1, half0, half1)
        return K.forced_step(an, dln, g0, g1, h), K.forced_step(ap, dlp, -g0, -g1, h), x, dx
    return numerical_step(h, an, ap, x, dx, flag0, flag1, rn0, rn1, rp0, rp1, P0, P1, Q0, Q1,
                          f0, f1)


def carried_flags(delta, flag):
    """
    Flag, in place, every sample from the first where |delta| passes TRUST_LIMIT on.

    The WKB error is carried forward (docs/theory.md: once |delta| has been large the modes
    stay off), so the forced response is the numerical one from there on, in every
    engine (the streaming one flags on its running max). delta: |Eq. 28| along the path.
    """
    above = np.flatnonzero(np.asarray(delta) > K.TRUST_LIMIT)
    if len(above):
        flag[above[0]:] = True
    return flag


def _forced_steps(lo, hi, s, scratch, fscratch, flag):
    """
    Stage 2, steps lo..hi-1 (j -> j + 1) where the modes hold at both ends: a <- e a + b.

    The steps of the modes' complex logs (`mode_log_step`) z and (e, b) =
    kernels.forced_step_terms(z, ...), the step being affine in a: so the sequential
    recursion (`_forced_recursion`) is one complex multiply-add a step, as exact.
    """
    n = s.shape[0]
    ln_n, ln_p, int_g, int_v = (scratch[R.LN_N], scratch[R.LN_P], scratch[R.INT_G],
                                scratch[R.INT_V])
    g, half = fscratch[R.SOURCE], fscratch[R.HALF]
    e_n, b_n, e_p, b_p = fscratch[R.E_N], fscratch[R.B_N], fscratch[R.E_P], fscratch[R.B_P]
    top = min(hi + 1, n)   # steps lo..top-2 read the samples lo..top-1
    s, ln_n, ln_p, int_g, int_v, g, half, flag = (
        s[lo:top], ln_n[lo:top], ln_p[lo:top], int_g[lo:top], int_v[lo:top], g[lo:top],
        half[lo:top], flag[lo:top])
    e_n, b_n, e_p, b_p = e_n[lo:top], b_n[lo:top], e_p[lo:top], b_p[lo:top]
    for j in range(top - 1 - lo):
        if flag[j] or flag[j + 1]:
            continue
        h = s[j + 1] - s[j]
        dln, dlp = mode_log_step(ln_n[j], ln_n[j + 1], ln_p[j], ln_p[j + 1], int_g[j],
                                 int_g[j + 1], int_v[j], int_v[j + 1], half[j], half[j + 1])
        e_n[j], b_n[j] = K.forced_step_terms(dln, g[j], g[j + 1], h)
        e_p[j], b_p[j] = K.forced_step_terms(dlp, -g[j], -g[j + 1], h)


def _forced_recursion(lo, hi, s, fscratch, flag, carry):
    """
    Stage 3, samples lo..hi-1 of a_n, a_p, xi_f on the affine steps (`_forced_steps`).

    carry: (a_n, a_p, xi_f, xi_f') at sample lo - 1 (zeros for lo = 0: the response
    starts from rest at the first sample), left at sample hi - 1, so the path may be
    taken in pieces, with the same arithmetic as in one.
    """
    r_n, r_p, P, Q, f = (fscratch[R.R_N], fscratch[R.R_P], fscratch[R.P], fscratch[R.Q],
                         fscratch[R.FORCING])
    e_n, b_n, e_p, b_p = fscratch[R.E_N], fscratch[R.B_N], fscratch[R.E_P], fscratch[R.B_P]
    a_n, a_p, xf = fscratch[R.A_N], fscratch[R.A_P], fscratch[R.XI_F]
    an, ap, x, dx = carry[0], carry[1], carry[2], carry[3]
    if lo == 0:
        a_n[0] = an
        a_p[0] = ap
        xf[0] = x
    for j in range(max(lo, 1) - 1, hi - 1):
        if not flag[j] and not flag[j + 1]:
            an = e_n[j] * an + b_n[j]
            ap = e_p[j] * ap + b_p[j]
        else:
            an, ap, x, dx = _numerical_step(j, s[j + 1] - s[j], an, ap, x, dx, r_n, r_p, P,
                                            Q, f, flag)
        a_n[j + 1] = an
        a_p[j + 1] = ap
        xf[j + 1] = x if flag[j + 1] else an + ap
    carry[0], carry[1], carry[2], carry[3] = an, ap, x, dx


def _forced_bounds(lo, hi, fscratch, flag, beta, alpha, amp_n, amp_p, lower, upper,
                   beta_f, alpha_f, forced):
    """Stage 4, points lo..hi-1: the forced motion's bounds, its beta, alpha (+ xi_f)."""
    m_n, m_p, a_n, a_p, xi = (fscratch[R.M_N][lo:hi], fscratch[R.M_P][lo:hi],
                              fscratch[R.A_N][lo:hi], fscratch[R.A_P][lo:hi],
                              fscratch[R.XI_F][lo:hi])
    flag, beta, alpha, amp_n, amp_p, lower, upper, beta_f, alpha_f, forced = (
        flag[lo:hi], beta[lo:hi], alpha[lo:hi], amp_n[lo:hi], amp_p[lo:hi], lower[lo:hi],
        upper[lo:hi], beta_f[lo:hi], alpha_f[lo:hi], forced[lo:hi])
    for i in range(hi - lo):
        amp_n[i], amp_p[i], lower[i], upper[i], forced[i] = bounds_of(
            m_n[i], m_p[i], a_n[i], a_p[i], xi[i], flag[i])
        beta_f[i] = beta[i] + xi[i].real
        alpha_f[i] = alpha[i] + xi[i].imag


_forced_steps = njit(_forced_steps, _nrt=False, nogil=True)
_forced_recursion = njit(_forced_recursion, _nrt=False, nogil=True)
_forced_bounds = njit(_forced_bounds, _nrt=False, nogil=True)
FORCED_STAGES = (_forced_steps, _forced_recursion, _forced_bounds)


# --- the reference -------------------------------------------------------------------

def forcing_function(path, vehicle, atmosphere, step=1.0):
    """
    Return s -> f (complex, 1/m), the forcing evaluated directly from the path (for ODEs).

    For reference.solve_numerical(..., forcing_at=...): the coefficients at s from the
    path, atmosphere and vehicle (gravity's share of the damping included), Omega' by a
    central difference of `step` metres of the path's own Omega.
    """
    mass_props, aero = vehicle.pack()

    def omega_at(s):
        st = path.state(s)
        cg = np.cos(st.gamma)
        return float(K.path_turn_rate(K.gravity_turn(st.altitude, st.speed, cg),
                                      st.altitude, cg))

    def at(s):
        st = path.state(s)
        rho, _, _, sound = atmosphere.at(st.altitude)
        mach = st.speed / sound
        par = vehicle.parameters(mach, st.roll_rate, st.speed)
        cna, cd, _, _, _ = K.aero_at(mach, aero)
        lift = K.eq4_lift(cna, cd, mass_props)
        pg = K.gravity_damping(st.altitude, st.speed, np.sin(st.gamma))
        lo, hi = max(s - step, 0.0), min(s + step, path.s_end)
        domega = (omega_at(hi) - omega_at(lo)) / (hi - lo)
        return complex(K.curvature_forcing(omega_at(s), domega,
                                           K.damping_re_p(rho, par.D, pg), rho, lift, par.G))
    return at
