# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Cumulative integrals along a sampled path, fourth order and cheap."""

import numpy as np

from yaw_predictor.theory.kernels import register_jitable


def cumulative_integral(f, s):
    """
    Integrate f (real or complex samples) cumulatively over s along the last axis.

    f has shape (..., n) and s shape (n,) or the shape of f; the result starts at 0.

    Corrected trapezoid rule (Euler-Maclaurin, Hermite form) on each interval,
        h (f_i + f_i+1) / 2 - h^2 (f'_i+1 - f'_i) / 12,
    with f' from central differences: fourth-order accurate for smooth f on even steps
    (third on uneven ones), and a few array passes, cheaper than scipy's
    cumulative_simpson on the engines' complex arrays.
    """
    f = np.asarray(f)
    s = np.asarray(s, dtype=float)
    out = np.zeros(np.broadcast_shapes(f.shape, s.shape), dtype=np.result_type(f, float))
    n = out.shape[-1]
    if n < 2:
        return out
    h = np.diff(s, axis=-1)
    piece = 0.5 * h * (f[..., 1:] + f[..., :-1])
    if n > 2:
        df = np.empty(out.shape, dtype=out.dtype)
        df[..., 1:-1] = (f[..., 2:] - f[..., :-2]) / (s[..., 2:] - s[..., :-2])
        # Second-order one-sided end derivatives: a first-order one leaves an O(h^3)
        # error in each end interval, so the whole integral would be only third order
        # and not exact for quadratics. (Weights as Python floats when s is 1-D:
        # numpy-scalar arithmetic would be most of the cost of these few.)
        a, b = h[..., 0], h[..., 1]
        if np.ndim(a) == 0:
            a, b = float(a), float(b)
        df[..., 0] = (-(2.0 * a + b) / (a * (a + b)) * f[..., 0]
                      + (a + b) / (a * b) * f[..., 1] - a / (b * (a + b)) * f[..., 2])
        a, b = h[..., -2], h[..., -1]
        if np.ndim(a) == 0:
            a, b = float(a), float(b)
        df[..., -1] = (b / (a * (a + b)) * f[..., -3] - (a + b) / (a * b) * f[..., -2]
                       + (a + 2.0 * b) / (b * (a + b)) * f[..., -1])
        piece = piece - h * h * (df[..., 1:] - df[..., :-1]) / 12.0
    np.cumsum(piece, axis=-1, out=out[..., 1:])
    return out


@register_jitable
def cumulative_integral_1d(f, s):
    """
    `cumulative_integral` of one 1-D series (real or complex), in numba-compilable form.

    The same corrected trapezoid rule as a plain loop (numba compiles loops far faster
    than array expressions), so that compiled engines call it from nopython code;
    n < 2 gives zeros.
    """
    out = np.empty(f.shape[0], dtype=f.dtype)
    cumulative_integral_into(f, s, out)
    return out


@register_jitable
def cumulative_integral_into(f, s, out):
    """`cumulative_integral_1d` written into `out` (allocates nothing)."""
    n = f.shape[0]
    total = 0.0 * f[0]
    out[0] = total
    if n < 2:
        return
    e0 = e1 = 0.0 * f[0]
    if n > 2:
        e0, e1 = end_derivatives(f, s)
    for i in range(n - 1):
        h = s[i + 1] - s[i]
        piece = 0.5 * h * (f[i + 1] + f[i])
        if n > 2:
            # Inside: the plain central difference of `cumulative_integral`.
            d0 = e0 if i == 0 else (f[i + 1] - f[i - 1]) / (s[i + 1] - s[i - 1])
            d1 = e1 if i + 1 == n - 1 else (f[i + 2] - f[i]) / (s[i + 2] - s[i])
            piece = piece - h * h * (d1 - d0) / 12.0
        total = total + piece
        out[i + 1] = total


@register_jitable
def end_derivatives(f, s):
    """df/dS at both ends of a 1-D series (n >= 3), second-order one-sided differences."""
    n = f.shape[0]
    a0, b0 = s[1] - s[0], s[2] - s[1]
    d0 = (-(2.0 * a0 + b0) / (a0 * (a0 + b0)) * f[0] + (a0 + b0) / (a0 * b0) * f[1]
          - a0 / (b0 * (a0 + b0)) * f[2])
    a1, b1 = s[n - 2] - s[n - 3], s[n - 1] - s[n - 2]
    d1 = (b1 / (a1 * (a1 + b1)) * f[n - 3] - (a1 + b1) / (a1 * b1) * f[n - 2]
          + (a1 + 2.0 * b1) / (b1 * (a1 + b1)) * f[n - 1])
    return d0, d1


@register_jitable
def gradient_1d(f, s):
    """
    df/dS on uneven steps (n >= 3), numba-compilable: np.gradient(f, s, edge_order=2).

    Central differences of second order inside, second-order one-sided ones at the ends
    (those of `cumulative_integral`).
    """
    out = np.empty(f.shape[0], dtype=f.dtype)
    gradient_into(f, s, out)
    return out


@register_jitable
def gradient_into(f, s, out):
    """`gradient_1d` written into `out` (allocates nothing); zeros for n < 3."""
    gradient_part_into(f, s, out, 0, f.shape[0])


@register_jitable
def gradient_part_into(f, s, out, lo, hi):
    """`gradient_into` at the points lo..hi-1 only (a share of the path for one thread)."""
    n = f.shape[0]
    if n < 3:
        for i in range(lo, hi):
            out[i] = 0.0 * f[i]
        return
    for i in range(max(lo, 1), min(hi, n - 1)):
        a, b = s[i] - s[i - 1], s[i + 1] - s[i]
        out[i] = (-(b / (a * (a + b))) * f[i - 1] + ((b - a) / (a * b)) * f[i]
                  + (a / (b * (a + b))) * f[i + 1])
    if lo <= 0 or hi >= n:
        d0, d1 = end_derivatives(f, s)
        if lo <= 0:
            out[0] = d0
        if hi >= n:
            out[n - 1] = d1
