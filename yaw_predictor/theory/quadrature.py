# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Differences and cumulative integrals along a sampled path: second and fourth order, cheap.

Every engine's finite difference is here, once per form:

- uneven steps: np.gradient(f, s, edge_order=2), the three-point second-order
  difference (central inside, one-sided at the ends), its weights in
  `central_weights` and `start_weights`; `gradient` on numpy arrays (coefficients of
  measured flights, the oracles), `gradient_into` and `gradient_part_into`
  compiled (the batch engine);
- even steps: the same stencil in the cheaper form of a known step h, `even_one_sided`
  and `even_central` (elementwise: the maps' test oracle on arrays) and
  `even_difference_at` (one sample: the compiled map engine).
"""

import numpy as np

from yaw_predictor.theory.kernels import register_jitable


# --- second-order differences ---------------------------------------------------------

@register_jitable
def central_weights(a, b):
    """
    Weights of f(S - a), f(S), f(S + b) in df/dS at S: second order on uneven steps.

    Scalars or arrays of steps (np.gradient's interior).
    """
    return -(b / (a * (a + b))), (b - a) / (a * b), a / (b * (a + b))


@register_jitable
def start_weights(a, b):
    """
    Weights of f0, f1, f2 in df/dS at the first of three samples (steps a, then b).

    The second-order one-sided difference (np.gradient's edge_order=2).
    """
    return -(2.0 * a + b) / (a * (a + b)), (a + b) / (a * b), -(a / (b * (a + b)))


@register_jitable
def end_weights(a, b):
    """
    Weights of f0, f1, f2 in df/dS at the last of three samples (steps a, then b).

    `start_weights` read backwards, with the steps -b, -a (the same floats: negation
    is exact).
    """
    w2, w1, w0 = start_weights(-b, -a)
    return w0, w1, w2


@register_jitable
def end_derivatives(f, s):
    """df/dS at both ends of a 1-D series (n >= 3), second-order one-sided differences."""
    n = f.shape[0]
    w0, w1, w2 = start_weights(s[1] - s[0], s[2] - s[1])
    d0 = w0 * f[0] + w1 * f[1] + w2 * f[2]
    w0, w1, w2 = end_weights(s[n - 2] - s[n - 3], s[n - 1] - s[n - 2])
    d1 = w0 * f[n - 3] + w1 * f[n - 2] + w2 * f[n - 1]
    return d0, d1


def _series(f, s):
    """Return f and s as arrays, and zeros of their broadcast shape in the result's type."""
    f = np.asarray(f)
    s = np.asarray(s, dtype=float)
    return f, s, np.zeros(np.broadcast_shapes(f.shape, s.shape),
                          dtype=np.result_type(f, float))


def gradient(f, s):
    """
    df/dS along the last axis of numpy arrays (real or complex): `gradient_into` on arrays.

    s has shape (n,) or the shape of f; zeros for n < 3 (as gradient_into). The same
    weights and sums as the compiled forms, so the engines' differences agree exactly.
    """
    f, s, out = _series(f, s)
    n = out.shape[-1]
    if n < 3:
        return out
    h = np.diff(s, axis=-1)
    w0, w1, w2 = central_weights(h[..., :-1], h[..., 1:])
    # w0 f0 + w1 f1 + w2 f2 summed in place (the same floats): fresh complex temporaries
    # of a long path each cost their page faults.
    inner = out[..., 1:-1]
    np.multiply(w0, f[..., :-2], out=inner)
    term = w1 * f[..., 1:-1]
    inner += term
    inner += np.multiply(w2, f[..., 2:], out=term)
    w0, w1, w2 = start_weights(h[..., 0], h[..., 1])
    out[..., 0] = w0 * f[..., 0] + w1 * f[..., 1] + w2 * f[..., 2]
    w0, w1, w2 = end_weights(h[..., -2], h[..., -1])
    out[..., -1] = w0 * f[..., -3] + w1 * f[..., -2] + w2 * f[..., -1]
    return out


@register_jitable
def gradient_into(f, s, out):
    """
    df/dS on uneven steps into `out` (allocates nothing): np.gradient(f, s, edge_order=2).

    Central differences of second order inside, second-order one-sided ones at the ends
    (those of `cumulative_integral`); zeros for n < 3. Numba-compilable.
    """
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
        w0, w1, w2 = central_weights(s[i] - s[i - 1], s[i + 1] - s[i])
        out[i] = w0 * f[i - 1] + w1 * f[i] + w2 * f[i + 1]
    if lo <= 0 or hi >= n:
        d0, d1 = end_derivatives(f, s)
        if lo <= 0:
            out[0] = d0
        if hi >= n:
            out[n - 1] = d1


@register_jitable
def even_one_sided(f0, f1, f2, inv):
    """
    df/dS at f0 from f0, f1, f2 a step h apart, inv = 1 / (2 h): `start_weights` at a = b = h.

    Scalars or arrays. With the samples read backwards and inv negated (a step of -h) it
    is the last sample's, to the same floats as (3 f_n - 4 f_n-1 + f_n-2) inv.
    """
    return (-3.0 * f0 + 4.0 * f1 - f2) * inv


@register_jitable
def even_central(f_before, f_after, inv):
    """df/dS between samples 2 h apart, inv = 1 / (2 h): `central_weights` at a = b = h."""
    return (f_after - f_before) * inv


@register_jitable(inline='always')
def even_difference_at(y, i, n, inv):
    """
    d/dS at sample i of n on an even grid (inv = 1 / (2 h)): central inside, one-sided ends.

    Inlined into the compiled loops (numba IR): as a call, each array argument would be
    passed as seven scalars.
    """
    if i == 0:
        return even_one_sided(y[0], y[1], y[2], inv)
    if i == n - 1:
        return even_one_sided(y[n - 1], y[n - 2], y[n - 3], -inv)
    return even_central(y[i - 1], y[i + 1], inv)


# --- cumulative integrals -------------------------------------------------------------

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
    f, s, out = _series(f, s)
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
        w0, w1, w2 = start_weights(a, b)
        df[..., 0] = w0 * f[..., 0] + w1 * f[..., 1] + w2 * f[..., 2]
        a, b = h[..., -2], h[..., -1]
        if np.ndim(a) == 0:
            a, b = float(a), float(b)
        w0, w1, w2 = end_weights(a, b)
        df[..., -1] = w0 * f[..., -3] + w1 * f[..., -2] + w2 * f[..., -1]
        piece = piece - h * h * (df[..., 1:] - df[..., :-1]) / 12.0
    np.cumsum(piece, axis=-1, out=out[..., 1:])
    return out


@register_jitable
def cumulative_integral_into(f, s, out):
    """
    `cumulative_integral` of one 1-D series (real or complex) into `out`, compilable.

    The same corrected trapezoid rule as a plain loop (numba compiles loops far faster
    than array expressions), so that compiled engines call it from nopython code;
    n < 2 gives zeros. Allocates nothing.
    """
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
