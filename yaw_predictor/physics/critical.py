# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Critical density (Eq. 22, 36, 41), the Table 1 regime and the critical altitude.

Derivation of Eq. 36/41 with the corrected normal form. The envelope of each mode
(G (T - D/2) neglected, exponential atmosphere) is E = exp(rho D / 2k) F^(-1/4) with
F = G^2/4 + rho (k D/2 - M) - rho^2 D^2/4. With rho' = -k rho, dE/dS = 0 gives
-2 rho D F = F', i.e. after dividing by rho (rho = 0 is the singular point):

    (D^3/2) rho^2 + (2 D M - (3/2) k D^2) rho + (k^2 D/2 - k M - D G^2/2) = 0.

G = 0 is Eq. 36 and G != 0 Eq. 41. The paper's printed k D (instead of k D/2) gives
(5/2) k D^2 and k^2 D in place of (3/2) k D^2 and k^2 D/2: `printed=True`. To leading
order in the small terms both reduce to rho_cr = k/(2D) + G^2/(4M), and to Eq. 22,
k/(2D), when G = 0.

Which root is physical. The product of the roots is about -2kM/D^2 and their sum about
-4M/D^2, so for the usual |k D| << |M| one root is close to k/(2D) + G^2/(4M) and the
other close to -4M/D^2, of order 10^2 kg/m^3 for a sounding rocket: far above any real
air density, and where F itself changes sign. The physical root is the one that is
real, positive, not above the densest air on the path (`rho_max`), and where the motion
is oscillatory (F > 0); if several qualify, the densest, which an ascent meets first.
None qualifies: "none" (the paper: "may be trivial or physically impossible").

With gravity's share of the damping (wkb.py, pg = -g sin(gamma)/V^2, P = rho D + pg)
the same condition -2 P F = F' (pg's own small terms in F left out, as G (T - D/2) is)
becomes the cubic

    (D^3/2) rho^3 + (a1 + pg D^2/2) rho^2 + (a0 - 2 pg (c k D - M)) rho - pg G^2/2 = 0

(a1, a0 as above, c = 1/2 or 1 as printed). For G = 0 it is rho times a quadratic of
the same shape; for G != 0 its third root lies near pg G^2 / (2 a0), a density of
order 1e-12 kg/m^3 or less (no ascent turns there). So the modified quadratic is
solved as above and each root is polished by Newton steps on the full cubic
(`quadratic_coefficients(..., pg=...)`, `_polish`); test_gravity_damping checks the
result against the minimum of the WKB envelope with the term.
"""

import numpy as np

from .wkb import normal_form_u2


def eq22(k, D):
    """Eq. 22, non-rolling Kummer result: rho_cr = k / (2 D) (kg/m^3)."""
    return k / (2.0 * D)


def quadratic_coefficients(k, D, M, G=0.0, printed=False, pg=0.0):
    """
    (a2, a1, a0) of the critical-density quadratic (Eq. 36 for G = 0, Eq. 41).

    pg: gravity's share of the damping (1/m); nonzero gives the quadratic part of the
    cubic of the module docstring (its constant term is -pg G^2/2).
    """
    c = 1.0 if printed else 0.5
    a2 = 0.5 * D * D * D
    if printed:
        a1, a0 = 2.0 * D * M - 2.5 * k * D ** 2, k * k * D - k * M - 0.5 * D * G ** 2
    else:
        a1, a0 = 2.0 * D * M - 1.5 * k * D ** 2, 0.5 * k * k * D - k * M - 0.5 * D * G ** 2
    if np.any(pg):
        a1 = a1 + 0.5 * pg * D * D
        a0 = a0 - 2.0 * pg * (c * k * D - M)
    return a2, a1, a0


def _polish(r, a2, a1, a0, b0, steps=3):
    """Newton steps on a2 r^3 + a1 r^2 + a0 r + b0 = 0 from r (arrays or scalars)."""
    for _ in range(steps):
        f = ((a2 * r + a1) * r + a0) * r + b0
        df = (3.0 * a2 * r + 2.0 * a1) * r + a0
        with np.errstate(divide='ignore', invalid='ignore'):
            r = np.where(df != 0, r - f / np.where(df != 0, df, 1.0), r)
    return r


def roots(k, D, M, G=0.0, printed=False, pg=0.0):
    """
    Solve Eq. 36/41 for both of its roots, NaN where complex; vectorised.

    Uses the cancellation-free form q = -(a1 + sign(a1) sqrt(disc))/2, r = q/a2, a0/q.
    pg != 0: the two roots of the cubic with gravity's share (module docstring).
    """
    a2, a1, a0 = (np.asarray(x, dtype=float) for x in
                  quadratic_coefficients(k, D, M, G, printed, pg))
    disc = a1 * a1 - 4.0 * a2 * a0
    sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
    q = -0.5 * (a1 + np.where(a1 >= 0, 1.0, -1.0) * sq)
    with np.errstate(divide='ignore', invalid='ignore'):
        r1 = np.where(a2 != 0, q / a2, np.nan)
        r2 = np.where(q != 0, a0 / q, np.nan)
        # a2 = 0 (D = 0): the equation is linear or empty.
        lin = np.where(a1 != 0, -a0 / a1, np.nan)
    r1 = np.where(a2 == 0, lin, r1)
    r2 = np.where(a2 == 0, np.nan, r2)
    if np.any(pg):
        b0 = -0.5 * np.asarray(pg, float) * np.asarray(G, float) ** 2
        r1, r2 = _polish(r1, a2, a1, a0, b0), _polish(r2, a2, a1, a0, b0)
    return r1, r2


RHO_MAX_AIR = 2.0   # kg/m^3: above US76's -5 km density (1.93); no flight sees more


def physical_root(k, D, M, G=0.0, T=0.0, rho_max=RHO_MAX_AIR, printed=False, pg=0.0):
    """
    Choose the physical critical density (kg/m^3), NaN where none (module doc).

    rho_max: the densest air the flight sees (default RHO_MAX_AIR); the other root,
    of order -4M/D^2, is hundreds of kg/m^3 and must not pass as physical.
    pg: gravity's share of the damping (1/m, wkb.py), 0 for Eq. 36/41 as printed.
    """
    r1, r2 = roots(k, D, M, G, printed, pg)
    best = np.full(np.broadcast(r1, rho_max).shape, np.nan)
    for r in (r1, r2):
        re, _ = normal_form_u2(r, k, D, M, T, G, printed=printed, pg=pg)
        ok = np.isfinite(r) & (r > 0) & (r <= rho_max) & (re > 0)
        best = np.where(ok & ~(best >= r), r, best)
    return best if np.ndim(best) else float(best)


def table1_regime(M, D, rho, rho_cr):
    """
    Table 1 for a non-rolling body: 'convergent' or 'divergent' at density rho.

    M < 0, D > 0: convergent above rho_cr, divergent below. M > 0, D > 0: the reverse.
    M < 0, D < 0: divergent everywhere. M > 0, D < 0: convergent everywhere.
    (Valid for oscillatory motion only.)
    """
    above = rho > rho_cr
    if D > 0:
        conv = above if M < 0 else ~np.asarray(above)
    else:
        conv = np.zeros_like(above, dtype=bool) if M < 0 else np.ones_like(above, dtype=bool)
    return np.where(conv, 'convergent', 'divergent')


def first_crossing(s, rho, rho_cr):
    """
    Index fraction where rho - rho_cr first changes sign along s; None if never.

    Returns (s_cross, i) with linear interpolation between samples i and i+1.
    """
    d = np.asarray(rho) - np.asarray(rho_cr)
    ok = np.isfinite(d)
    sgn = np.sign(d)
    change = np.nonzero(ok[:-1] & ok[1:] & (sgn[:-1] != sgn[1:]) & (sgn[:-1] != 0))[0]
    if len(change) == 0:
        return None
    i = int(change[0])
    f = d[i] / (d[i] - d[i + 1])
    return s[i] + f * (s[i + 1] - s[i]), i
