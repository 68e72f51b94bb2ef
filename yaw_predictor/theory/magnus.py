# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Magnus effects: the exact complex u = v + i w and the paper's approximations.

The predictor uses the exact square root of u^2 (kernels.normal_form_u2 and
complex_sqrt). The functions here are the paper's small-z approximations, kept by
name so that tests measure how far each is from the exact root. With u^2 = X + i Y,
X = G^2/4 - rho M + k rho D/2 - rho^2 D^2/4 and Y = -G rho (T - D/2) (Eqs. 47-48
with the k D/2 correction), the paper drops the last two terms of X (Eq. 50) and expands in
z = rho^2 G^2 (T - D/2)^2 / (G^2/4 - rho M)^2 (Eq. 53-54).
"""

import numpy as np

from yaw_predictor.theory import kernels as K


def exact_vw(rho, k, D, M, T, G, printed=False):
    """Exact (v, w), principal root, v >= 0 (Eqs. 46-48 solved without approximation)."""
    re, im = K.normal_form_u2(rho, k, D, M, T, G, 0.0, 0.0, K.kd_factor(printed), 0.0, 0.0)
    with np.errstate(divide='ignore', invalid='ignore'):   # both branches are evaluated
        return K.complex_sqrt(re, im)


def z_parameter(rho, D, M, T, G):
    """Return z of Eq. 53: rho^2 G^2 (T - D/2)^2 / (G^2/4 - rho M)^2 (= 4 w^2/v^2, Eq. 64)."""
    return (rho * G * (T - 0.5 * D)) ** 2 / (0.25 * G * G - rho * M) ** 2


def eq52_w2(rho, D, M, T, G):
    """Eq. 52, w^2 from the quadratic Eq. 50 (positive root), no expansion."""
    base = 0.25 * G * G - rho * M
    return 0.5 * base * (-1.0 + np.sqrt(1.0 + z_parameter(rho, D, M, T, G)))


def eq54_w2(rho, D, M, T, G):
    """Eq. 54 to second order in z: w^2 = rho^2 G^2 (T-D/2)^2 / (4 X0) (1 - z/4 + z^2/8)."""
    z = z_parameter(rho, D, M, T, G)
    return eq55_w2(rho, D, M, T, G) * (1.0 - z / 4.0 + z * z / 8.0)


def eq55_w2(rho, D, M, T, G):
    """Eq. 55 (z << 1): w^2 = rho^2 G^2 (T - D/2)^2 / (4 (G^2/4 - rho M))."""
    return (rho * G * (T - 0.5 * D)) ** 2 / (4.0 * (0.25 * G * G - rho * M))


def eq56_w(rho, D, M, T, G):
    """Eq. 56/62 with the sign of Eq. 48 (2 v w = -G rho (T - D/2), v > 0)."""
    return -rho * G * (T - 0.5 * D) / (2.0 * np.sqrt(0.25 * G * G - rho * M))


def eq57_v(rho, M, G):
    """Eq. 57/61/67: v = (G^2/4 - rho M)^(1/2), magnitude (v >= 0 branch)."""
    return np.sqrt(0.25 * G * G - rho * M)


def eq68_w(rho, D, M, T, G):
    """
    Eq. 68 as printed: w = +rho G (T - D/2) / (2 (G^2/4 - rho M)^(1/2)).

    The paper writes the nutation mode with -i Int u, so its w is minus the w of
    Eq. 48 for the v > 0 branch: this is -eq56_w.
    """
    return -eq56_w(rho, D, M, T, G)


def eq69_theta(v, w):
    """Eq. 69, the phase-shift angle theta = atan(-w / v) (rad)."""
    return np.arctan(-w / v)
