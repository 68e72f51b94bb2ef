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
(kernels.critical_roots); test_gravity_damping checks the result against the minimum
of the WKB envelope with the term. The formulas live in theory/kernels.py
(`critical_coefficients`, `critical_roots`, `physical_critical_density`); this module
holds the array-facing API, Table 1 and the crossing along a path.
"""

import numpy as np

from yaw_predictor.theory import kernels as K

RHO_MAX_AIR = 2.0   # kg/m^3: above US76's -5 km density (1.93); no flight sees more


def eq22(k, D):
    """Eq. 22, non-rolling Kummer result: rho_cr = k / (2 D) (kg/m^3)."""
    return K.eq22(k, D)


def quadratic_coefficients(k, D, M, G=0.0, printed=False, pg=0.0):
    """
    (a2, a1, a0) of the critical-density quadratic (Eq. 36 for G = 0, Eq. 41).

    pg: gravity's share of the damping (1/m); nonzero gives the quadratic part of the
    cubic of the module docstring (its constant term, -pg G^2/2, is left out here).
    """
    a2, a1, a0, _ = K.critical_coefficients(k, D, M, G, K.kd_factor(printed), pg)
    return a2, a1, a0


def roots(k, D, M, G=0.0, printed=False, pg=0.0):
    """Solve Eq. 36/41 for both of its roots, NaN where complex; vectorised (kernel)."""
    args = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (k, D, M, G, pg)))
    with np.errstate(divide='ignore', invalid='ignore'):
        return K.critical_roots(*args[:4], K.kd_factor(printed), args[4])


def physical_root(k, D, M, G=0.0, T=0.0, rho_max=RHO_MAX_AIR, printed=False, pg=0.0):
    """
    Choose the physical critical density (kg/m^3), NaN where none (module doc).

    rho_max: the densest air the flight sees (default RHO_MAX_AIR); the other root,
    of order -4M/D^2, is hundreds of kg/m^3 and must not pass as physical.
    pg: gravity's share of the damping (1/m, wkb.py), 0 for Eq. 36/41 as printed.
    """
    scalar = all(np.ndim(x) == 0 for x in (k, D, M, G, T, rho_max, pg))
    args = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                 for x in (k, D, M, T, G, rho_max, pg)))
    with np.errstate(divide='ignore', invalid='ignore'):
        best = K.physical_critical_density(*args[:6], K.kd_factor(printed), args[6])
    return float(best) if scalar else best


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
