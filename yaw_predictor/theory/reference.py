# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Exact references for the WKB theory: the numerical solution of Eq. 3 and Kummer's.

- `solve_numerical`: Eq. 3 (kernels.eq3_pq) integrated with solve_ivp (DOP853, complex
  state) along any path, the coefficients evaluated directly from the path, atmosphere
  and vehicle at every step (no sampled tables shared with the WKB code).
- `solve_kummer`: Eq. 18 for constant coefficients in the exponential atmosphere,
  rho = rho0 exp(-k S). With x = rho D / k, Eq. 3 becomes Kummer's equation
  x xi_xx + (c - x) xi_x - a xi = 0, c = 1 + iG/k, a = (M + iGT)/(kD), solved by
  xi = B0 M(a, c, x) + B1 x^(1-c) M(a-c+1, 2-c, x); scipy's hyp1f1 takes no complex
  parameters, so mpmath evaluates them. G = 0 makes both solutions coincide (c = 1).
- `nonrolling_invariant`: Eq. 15 generalised, E^2 dphi/dS exp(Int rho D dS), constant
  for any solution of Eq. 3 with G = 0 (it is the Wronskian of Re xi and Im xi).
"""

import numpy as np
from scipy.integrate import solve_ivp

from yaw_predictor.theory import kernels as K
from yaw_predictor.theory.quadrature import cumulative_integral


def solve_numerical(s_eval, coefficients_at, xi0, dxi0_ds, rtol=1e-10, atol=None,
                    forcing_at=None, scale=None):
    """
    Eq. 3 from s_eval[0] with xi = xi0, dxi/dS = dxi0_ds; returns (xi, dxi/dS) at s_eval.

    coefficients_at(s) -> (rho, D, M, T, G) or (rho, D, M, T, G, pg), scalars; pg is
    gravity's share of the damping (coefficients.gravity_damping), P = rho D + pg - i G.
    forcing_at(s) -> f (complex, 1/m): the forced Eq. 3, xi'' + P xi' + Q xi = f
    (curvature.forcing_function); scale: the yaw (rad) the default atol is relative to.
    """
    s_eval = np.asarray(s_eval, dtype=float)
    if scale is None:
        scale = max(abs(xi0), abs(dxi0_ds) * 100.0, 1e-30)
    if atol is None:
        atol = 1e-13 * scale

    def rhs(s, y):
        rho, D, M, T, G, *pg = coefficients_at(s)
        xi, dxi = y
        p, q = K.eq3_pq(rho, D, M, T, G, pg[0] if pg else 0.0)
        f = 0.0 if forcing_at is None else forcing_at(s)
        return [dxi, K.eq3_acceleration(xi, dxi, p, q, f)]

    sol = solve_ivp(rhs, (s_eval[0], s_eval[-1]), [complex(xi0), complex(dxi0_ds)],
                    method='DOP853', t_eval=s_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f'numerical reference failed: {sol.message}')
    return sol.y[0], sol.y[1]


def solve_kummer(s, rho0, k, D, M, T, G, xi0, dxi0_ds, dps=30):
    """Eq. 18 at distances s (m) with rho = rho0 exp(-k s); xi0, dxi0_ds at s = 0."""
    import mpmath as mp  # only the Kummer reference needs it

    if G == 0:
        raise ValueError('Kummer solution needs G != 0 (the two solutions coincide)')
    with mp.workdps(dps):
        a = mp.mpc(M, G * T) / (k * D)
        c = 1 + mp.mpc(0, G / k)

        def basis(x):
            """Return the two solutions and their x-derivatives at x."""
            m1 = mp.hyp1f1(a, c, x)
            dm1 = a / c * mp.hyp1f1(a + 1, c + 1, x)
            a2, c2 = a - c + 1, 2 - c
            p = x ** (1 - c)
            m2 = mp.hyp1f1(a2, c2, x)
            dm2 = (1 - c) * p / x * m2 + p * a2 / c2 * mp.hyp1f1(a2 + 1, c2 + 1, x)
            return m1, dm1, p * m2, dm2

        x0 = mp.mpf(rho0) * D / k
        y1, dy1, y2, dy2 = basis(x0)
        # dxi/dS = dxi/dx * dx/dS, dx/dS = -k x.
        ds = -k * x0
        mat = mp.matrix([[y1, y2], [dy1 * ds, dy2 * ds]])
        b = mp.lu_solve(mat, mp.matrix([complex(xi0), complex(dxi0_ds)]))
        out = np.empty(len(s), dtype=complex)
        for i, si in enumerate(np.asarray(s, dtype=float)):
            x = x0 * mp.exp(-k * si)
            y1, _, y2, _ = basis(x)
            out[i] = complex(b[0] * y1 + b[1] * y2)
    return out


def nonrolling_invariant(s, xi, dxi_ds, rho_D):
    """
    E^2 dphi/dS exp(Int rho D dS) along a solution; constant when G = 0 (Eq. 15).

    E^2 dphi/dS = Im(conj(xi) dxi/dS); rho_D = rho*D sampled at s.
    """
    return np.imag(np.conj(xi) * dxi_ds) * np.exp(cumulative_integral(rho_D, s))
