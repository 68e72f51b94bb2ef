# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The WKB solution of Eq. 3 along an arbitrary path (Eqs. 23-29, 42, 43, 66).

Derivation (checked against the numerical solution of Eq. 3 in
test/acceptance/test_wkb_accuracy.py).
Eq. 3 reads xi'' + P xi' + Q xi = 0 with P = rho D - i G, Q = -rho (M + i G T).
Writing xi = U exp(-1/2 Int P dS) gives the normal form U'' + F U = 0 with

    F = u^2 = Q - P^2/4 - P'/2
      = G^2/4 + rho (k D/2 - M - i G T + i G D/2) - rho^2 D^2/4 - rho D'/2 + i G'/2,

using rho' = -k rho. The paper prints k D instead of k D/2 (Eq. 24 and everything
after it); `printed=True` reproduces the paper where a test needs it. The WKB
solutions U = u^(-1/2) exp(+-i Int u dS) give the two modes

    xi_n = exp(-1/2 Int rho D dS + i/2 Int G dS + i Int u dS) / u^(1/2)   (nutation)
    xi_p = exp(-1/2 Int rho D dS + i/2 Int G dS - i Int u dS) / u^(1/2)   (precession)

with the branch of u = v + i w chosen so that sign(v) = sign(G): the nutation rate
G/2 + v tends to G in vacuum and the precession rate G/2 - v to 0 (Eq. 42). The
Magnus part w damps one mode and drives the other (Eq. 66: K0 with -Int w, K1 with
+Int w in this sign convention). The WKB error (Eq. 28) in terms of F is
delta = 5 F'^2 / (16 F^3) - F'' / (4 F^2).

Gravity's share of the damping (an extension, off by default). Eq. 3's P = rho D is
Murphy's with the speed changed by drag alone; on a coast V'/V also holds
-g sin(gamma)/V^2, which adds pg = -g sin(gamma)/V^2 to P (coefficients.py). Then
P = rho D + pg - i G, the normal form gains -(rho D + pg)^2/4 - pg'/2 + i pg G/2 (with
-(rho D)^2/4 replaced), and the envelope exp(-1/2 Int (rho D + pg) dS). In vacuum this
keeps the coning angle constant in time (angular momentum), where Eq. 3 as printed
shrinks it in proportion to V (test_gravity_damping.py).

Every formula (normal form, modal root, Eq. 28, mode log-derivatives and amplitudes,
growth rate, regime rule) is the kernel's (theory/kernels.py). `evaluate` runs them
along a sampled path on the one batch engine (wkb_compiled.evaluate_coefficients);
this module holds the result's type, the point forms the other engines share
(`normal_form_u2`, `fit_amplitudes`, `local_delta`) and the modes of a result.
"""

from dataclasses import dataclass

import numpy as np

from yaw_predictor.theory import curvature, wkb_compiled
from yaw_predictor.theory import kernels as K

REGIME_CONVERGENT, REGIME_DIVERGENT, REGIME_NON_OSCILLATORY = (
    K.REGIME_CONVERGENT, K.REGIME_DIVERGENT, K.REGIME_NON_OSCILLATORY)
REGIME_NAMES = K.REGIME_NAMES


def normal_form_u2(rho, k, D, M, T, G, dD_ds=0.0, dG_ds=0.0, printed=False, pg=0.0,
                   dpg_ds=0.0):
    """
    u^2 of the normal form (corrected Eq. 24/26) as (real, imag) parts, 1/m^2.

    kernels.normal_form_u2 with printed=True for the paper's k D; pg, dpg_ds: gravity's
    share of the damping (1/m) and its S-derivative (0: the paper's Eq. 3).
    """
    return K.normal_form_u2(rho, k, D, M, T, G, dD_ds, dG_ds, K.kd_factor(printed), pg,
                            dpg_ds)


def complex_sqrt(re, im):
    """Principal square root (v, w) of re + i im, with v >= 0 (kernels.complex_sqrt)."""
    with np.errstate(divide='ignore', invalid='ignore'):
        v, w = K.complex_sqrt(re, im)
    return (v, w) if np.ndim(w) else (v, float(w))


def _complex(x, y):
    """Return x + i y without the complex multiply and add of `x + 1j * y` (same values)."""
    z = np.empty(np.broadcast_shapes(np.shape(x), np.shape(y)), dtype=complex)
    z.real = x
    z.imag = y
    return z


def local_delta_terms(rho, k, dk_ds, D, M, T, G, printed=False):
    """Return F = u^2, F' and F'' from the local state (kernels.local_f_terms)."""
    return K.local_f_terms(rho, k, dk_ds, D, M, T, G, K.kd_factor(printed))


def local_delta(rho, k, dk_ds, D, M, T, G, printed=False):
    """Eq. 28 from the local state alone, for measured (noisy) paths; complex delta."""
    return K.eq28_delta(*local_delta_terms(rho, k, dk_ds, D, M, T, G, printed))


@dataclass
class WKBResult:
    """The WKB motion along a path; arrays over s. Rates in rad/m, amplitudes in rad."""

    s: np.ndarray
    u: np.ndarray                 # complex, 1/m
    nutation_rate: np.ndarray     # G/2 + Re u, rad/m (Eq. 42, + sign)
    precession_rate: np.ndarray   # G/2 - Re u, rad/m (Eq. 42, - sign)
    nutation_amp: np.ndarray      # |K0 xi_n|, rad
    precession_amp: np.ndarray    # |K1 xi_p|, rad
    lower: np.ndarray             # | |K0 xi_n| - |K1 xi_p| |, rad
    upper: np.ndarray             # |K0 xi_n| + |K1 xi_p|, rad
    xi: np.ndarray                # complex total motion beta + i alpha (None if not asked)
    delta: np.ndarray             # complex Eq. 28
    delta_max: np.ndarray         # running max of |delta|
    oscillatory: np.ndarray       # bool: Re(u^2) > 0
    regime: np.ndarray            # int codes into REGIME_NAMES
    K0: complex
    K1: complex
    int_rho_D: np.ndarray         # Int Re P dS = Int (rho D + pg) dS (pg: gravity_terms)
    int_G: np.ndarray             # Int G dS
    int_u: np.ndarray             # Int u dS (complex)
    mode_start: tuple = None      # ((xi, dxi/dS) of K0 xi_n, same of K1 xi_p) at fit_index
    u2: np.ndarray = None         # complex u^2 = F of the normal form, 1/m^2
    branch_sign: float = 1.0      # the sign of u's branch (kernels.branch_sign)
    forced: object = None         # curvature.ForcedResponse (evaluate with forcing)

    @property
    def regime_names(self):
        return np.asarray(REGIME_NAMES)[self.regime]


def gravity_terms(c):
    """
    Gravity's share of Re P and its S-derivative (1/m, 1/m^2) carried by `c`, or zeros.

    PathCoefficients made with gravity_damping=True carry them (coefficients.py);
    otherwise P = rho D - i G as printed in Eq. 3.
    """
    pg = getattr(c, 'P_gravity', None)
    if pg is None:
        return 0.0, 0.0
    dpg = getattr(c, 'dPg_ds', None)
    return pg, (0.0 if dpg is None else dpg)


def fit_amplitudes(xi, dxi_ds, mode_n, mode_p, r_n, r_p):
    """
    K0, K1 such that K0 xi_n + K1 xi_p matches xi and dxi/dS at one point.

    mode_n, mode_p: the mode values there; r_n, r_p: their log-derivatives.
    """
    # Where the modes coincide (u = 0) K = 0 (kernels.fit_two_modes), in every engine;
    # the regime there is non-oscillatory.
    K0, K1 = K.fit_two_modes(xi, dxi_ds, mode_n, mode_p, r_n, r_p)
    return (complex(K0), complex(K1)) if np.ndim(K0) == 0 else (K0, K1)


def evaluate(c, xi0, dxi0_ds, fit_index=0, motion=True, printed=False, delta='numeric',
             forcing=None):
    """
    WKB motion along PathCoefficients `c` with xi = xi0, dxi/dS = dxi0_ds at fit_index.

    xi0 (rad) and dxi0_ds (rad/m) are complex: beta + i alpha and its S-derivative
    (a time rate divided by the speed); fit_index: a sample, 0..n-1 (no negative
    indices). The compiled batch engine
    (wkb_compiled.evaluate_coefficients) on one path; its numpy broadcast, for the
    tests, is test/wkb_oracle.py. motion=False skips the phase of the total motion (xi)
    when only bounds and rates are wanted. delta='numeric' differentiates the sampled
    F twice (every variation along a smooth path included); delta='local' uses
    local_delta (needs c.dk_ds), which stays meaningful on noisy measured paths.
    forcing: a Vehicle, to carry the forced response to the path's curvature too
    (WKBResult.forced, a curvature.ForcedResponse, from rest at the first sample;
    docs/curvature.md): Omega, Omega' of the point-mass coast at c's states
    (curvature.forcing_rows). The result's bounds and xi stay the free motion's.
    """
    n = np.shape(c.s)[-1] if np.ndim(c.s) else 0
    if np.ndim(c.s) != 1 or any(np.ndim(getattr(c, name)) > 1
                                for name in ('density', 'D', 'M', 'T', 'G')):
        raise ValueError('wkb.evaluate: one path at a time (arrays over the samples of s)')
    pg, dpg = gravity_terms(c)
    rows = None if forcing is None else curvature.forcing_rows(c, forcing)
    local = None
    if delta == 'local':   # the forced response's flags follow it too
        local = local_delta(c.density, c.k, c.dk_ds, c.D, c.M, c.T, c.G, printed)
    with np.errstate(all='ignore'):
        cols, fit, kept = wkb_compiled.evaluate_coefficients(
            c.s, c.density, c.k, c.D, c.M, c.T, c.G, pg, c.dD_ds, c.dG_ds, dpg,
            K.kd_factor(printed), complex(xi0), complex(dxi0_ds), fit_index, motion, rows,
            delta=None if local is None else np.abs(local))
    re, im, v, w, int_rd, int_g, int_v, int_w = kept[:8]
    F, dF, d2F = kept[8:11]
    free = cols.get('free', cols)
    delta = K.eq28_delta(F, dF, d2F) if local is None else local
    K0, K1, sign, mode_n, mode_p, r_n, r_p = fit
    K0, K1 = complex(K0), complex(K1)
    xi = _complex(free['beta'], free['alpha']) if motion else None
    forced = None
    if rows is not None:
        fs, flag = kept[11], kept[12]
        f = fs[curvature.FORCED_ROWS.index('forcing')]
        forced = curvature.ForcedResponse(
            a_n=fs[curvature.FORCED_ROWS.index('a_n')],
            a_p=fs[curvature.FORCED_ROWS.index('a_p')],
            xi=fs[curvature.FORCED_ROWS.index('xi_f')], flag=flag, forcing=f,
            repose=K.repose_yaw(f, c.density, c.M, c.T, c.G))
    return WKBResult(
        s=c.s, u=_complex(v, w), nutation_rate=cols['nutation_rate'],
        precession_rate=cols['precession_rate'], nutation_amp=free['nutation_amp'],
        precession_amp=free['precession_amp'], lower=free['lower'], upper=free['upper'],
        xi=xi, delta=delta, delta_max=np.maximum.accumulate(np.abs(delta)),
        oscillatory=np.broadcast_to(K.oscillatory(re, c.G, c.M), (n,)),
        regime=cols['regime'].astype(np.int8), K0=K0, K1=K1, int_rho_D=int_rd, int_G=int_g,
        int_u=_complex(int_v, int_w),
        mode_start=((K0 * mode_n, K0 * mode_n * r_n), (K1 * mode_p, K1 * mode_p * r_p)),
        u2=F, branch_sign=float(sign), forced=forced)


def unit_modes(r):
    """Unit-amplitude WKB modes y_n, y_p (complex) along the path of a WKBResult."""
    ln_n, ln_p = K.mode_log_amplitudes(r.int_rho_D, np.hypot(r.u2.real, r.u2.imag),
                                       r.int_u.imag)
    pc, ps = K.half_phase(r.u.real, r.u.imag, r.branch_sign)
    return K.unit_modes(ln_n, ln_p, r.int_G, r.int_u.real, pc, ps)


def free_modes(r):
    """Return the free modes m_n = K0 y_n, m_p = K1 y_p (complex) of a WKBResult."""
    y_n, y_p = unit_modes(r)
    return r.K0 * y_n, r.K1 * y_p
