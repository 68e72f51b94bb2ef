# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The compiled batch engine's work rows by name: the one layout its stages share.

The stages of wkb_compiled.evaluate_path and curvature's forced stages pass each other
blocks of rows of n points each, and each reads rows another stage wrote:

- `out`, the columns (OUT, wkb_compiled.ROWS), one array each;
- `scratch`, float work rows (SCRATCH);
- `cscratch`, complex work rows (COMPLEX);
- `fscratch`, the forced response's complex rows (FORCED, curvature.FORCED_ROWS).

numba reads these module-level integers as compile-time constants, so a named row
costs what a bare number did. Compiled code that reads them is cached with this file's
hash (theory/jit.py), so a changed layout is never run against stale machine code.
"""

OUT = ('density', 'k', 'mach', 'nutation_rate', 'precession_rate', 'nutation_amp',
       'precession_amp', 'lower', 'upper', 'beta', 'alpha', 'delta', 'delta_max',
       'critical_density', 'regime')
(DENSITY, DENSITY_GRADIENT, MACH, NUTATION_RATE, PRECESSION_RATE, NUTATION_AMP,
 PRECESSION_AMP, LOWER, UPPER, BETA, ALPHA, DELTA, DELTA_MAX, CRITICAL_DENSITY,
 REGIME) = range(len(OUT))

# u^2 = F (re, im); u = v + i w; Re P; the modes' log-amplitudes; D', G', pg' (d/dS);
# the integrals of Re P, G, v, w; Eq. 4's D, M, T, G and gravity's pg; the lift slope,
# the path's turn rate Omega and its S-derivative (the forced response's).
SCRATCH = ('sin_gamma', 'u2_re', 'u2_im', 'v', 'w', 're_p', 'ln_n', 'ln_p', 'dD', 'dG',
           'dpg', 'int_re_p', 'int_G', 'int_v', 'int_w', 'D', 'M', 'T', 'G', 'pg', 'lift',
           'omega', 'domega')
(SIN_GAMMA, U2_RE, U2_IM, V, W, RE_P, LN_N, LN_P, DD, DG, DPG, INT_RE_P, INT_G, INT_V,
 INT_W, D, M, T, G, PG, LIFT, OMEGA, DOMEGA) = range(len(SCRATCH))

COMPLEX = ('F', 'dF', 'd2F')   # u^2 and its first two S-derivatives
F, DF, D2F = range(len(COMPLEX))

# The forcing's source f / (2 i u), the modes' log-derivatives, Eq. 3's P and Q, the
# forcing f, the free modes, the affine steps a <- e a + b of each mode, the forced
# shares a_n, a_p and xi_f = a_n + a_p, the half phase.
FORCED = ('source', 'r_n', 'r_p', 'P', 'Q', 'forcing', 'm_n', 'm_p', 'e_n', 'b_n', 'e_p',
          'b_p', 'a_n', 'a_p', 'xi_f', 'half')
(SOURCE, R_N, R_P, P, Q, FORCING, M_N, M_P, E_N, B_N, E_P, B_P, A_N, A_P, XI_F,
 HALF) = range(len(FORCED))
