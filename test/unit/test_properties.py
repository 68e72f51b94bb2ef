# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Property tests (hypothesis) where a whole family of inputs is the claim.

- cumulative_integral: exact (to rounding) for quadratics on even grids and for
  straight lines on any grid, and fourth order on smooth functions. Before the fix
  of its end derivatives it was third order (errors fell 8x per halving of h, not
  16x) and not exact for quadratics: a first-order one-sided f' at each end left an
  O(h^3) error in the end intervals.
- The second-order differences (quadrature.py): the array form and the compiled one
  give the same floats, np.gradient's with edge_order=2 to rounding, exact for
  quadratics on any grid; the even-step form in the compiled loop and on arrays (the
  maps' oracle) the same floats.
- WKB bounds: lower <= |xi| <= upper for the WKB motion itself, for any fitted case.
- The numpy oracle (test/wkb_oracle.py) over a stacked (cases, n) grid equals the
  compiled engine (wkb.evaluate) case by case.
"""

import math

from hypothesis import given, settings, strategies as st
import maps_oracle
import numba
import numpy as np
from stone_cases import constant_coefficients
import wkb_oracle as oracle

from yaw_predictor.theory import quadrature as Q, wkb
from yaw_predictor.theory.coefficients import PathCoefficients
from yaw_predictor.theory.quadrature import cumulative_integral

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(a=finite, b=finite, c=finite, n=st.integers(3, 200),
       s0=st.floats(-100.0, 100.0), length=st.floats(1e-3, 1e3))
def test_cumulative_integral_exact_for_quadratics_on_even_grids(a, b, c, n, s0, length):
    """Int (a + b s + c s^2) ds from s0, to 1e-12 of the integrand's size scale."""
    s = np.linspace(s0, s0 + length, n)
    f = a + b * s + c * s * s
    exact = (a * (s - s0) + b * (s * s - s0 * s0) / 2.0 + c * (s ** 3 - s0 ** 3) / 3.0)
    scale = (abs(a) + abs(b) * (abs(s0) + length) + abs(c) * (abs(s0) + length) ** 2
             + 1e-300) * length
    assert np.max(np.abs(cumulative_integral(f, s) - exact)) <= 1e-11 * scale


@settings(max_examples=40, deadline=None)
@given(a=finite, b=finite, steps=st.lists(st.floats(1e-3, 10.0), min_size=1, max_size=50))
def test_cumulative_integral_exact_for_lines_on_any_grid(a, b, steps):
    """Straight lines integrate exactly on uneven grids too (complex values as well)."""
    s = np.concatenate([[0.0], np.cumsum(steps)])
    f = (a + 1j * b) * s + b
    exact = (a + 1j * b) * s * s / 2.0 + b * s
    scale = (abs(a) + abs(b)) * (s[-1] ** 2 + s[-1]) + 1e-300
    assert np.max(np.abs(cumulative_integral(f, s) - exact)) <= 1e-12 * scale


def test_cumulative_integral_is_fourth_order():
    """Error ratio per halving of h on exp(s) over [0, 2]: 16 for fourth order."""
    errs = []
    for n in (21, 41, 81, 161):
        s = np.linspace(0.0, 2.0, n)
        errs.append(np.max(np.abs(cumulative_integral(np.exp(s), s) - np.expm1(s))))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(ratios > 13.0), ratios
    # Leading axes: a (2, n) stack integrates row by row.
    s = np.linspace(0.0, 1.0, 50)
    f = np.stack([np.sin(s), np.cos(s)])
    np.testing.assert_allclose(cumulative_integral(f, s)[1], cumulative_integral(f[1], s),
                               rtol=0, atol=1e-15)


@numba.njit
def _compiled_gradient(f, s):
    out = np.empty(f.shape[0], dtype=f.dtype)
    Q.gradient_into(f, s, out)
    return out


@numba.njit
def _compiled_even(y, h):
    n = y.shape[0]
    out = np.empty(n, dtype=y.dtype)
    for i in range(n):
        out[i] = Q.even_difference_at(y, i, n, 0.5 / h)
    return out


@settings(max_examples=60, deadline=None)
@given(a=finite, b=finite, c=finite, steps=st.lists(st.floats(1e-3, 10.0), min_size=2,
                                                    max_size=50))
def test_differences_agree_and_are_exact_for_quadratics(a, b, c, steps):
    """The array form (gradient) = the compiled one (gradient_into), exactly; exact slopes."""
    s = np.concatenate([[0.0], np.cumsum(steps)])
    f = (a + 1j * c) + b * s + (c + 1j * a) * s * s
    got = Q.gradient(f, s)
    np.testing.assert_array_equal(got, _compiled_gradient(f, s))
    np.testing.assert_array_equal(Q.gradient(f.real, s), _compiled_gradient(f.real, s))
    scale = (abs(a) + abs(b) + abs(c)) * (1.0 + s[-1]) ** 2 / min(steps)
    np.testing.assert_allclose(got, b + 2.0 * (c + 1j * a) * s, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(got, np.gradient(f, s, edge_order=2), rtol=0,
                               atol=1e-13 * scale)
    # Leading axes: a (2, n) stack row by row, with s of shape (n,) or of the stack.
    stack = np.stack([f, 2.0 * f])
    np.testing.assert_array_equal(Q.gradient(stack, s)[1], Q.gradient(2.0 * f, s))
    np.testing.assert_array_equal(Q.gradient(stack, np.stack([s, s]))[1],
                                  Q.gradient(2.0 * f, s))


@settings(max_examples=40, deadline=None)
@given(a=finite, b=finite, c=finite, n=st.integers(3, 60), h=st.floats(1e-3, 1e3))
def test_even_step_difference_compiled_equals_arrays(a, b, c, n, h):
    """The even-step form compiled (even_difference_at) = the oracle's on arrays."""
    s = h * np.arange(n)
    y = a + b * s + c * s * s
    got = _compiled_even(y, h)
    np.testing.assert_array_equal(got, maps_oracle._uniform_derivative(y[None], np.array(
        [[h]]))[0])
    scale = (abs(a) + abs(b) + abs(c)) * (1.0 + s[-1]) ** 2 / h
    np.testing.assert_allclose(got, b + 2.0 * c * s, rtol=0, atol=1e-12 * scale)
    # The last sample's: the start's stencil backwards with the step negated, the floats
    # of (3 y_n - 4 y_n-1 + y_n-2) / (2 h).
    assert got[-1] == (3.0 * y[-1] - 4.0 * y[-2] + y[-3]) * (0.5 / h)


# A constant-coefficient case: (log10 rho0, D, M, T, G, k) within stable-ish ranges.
case = st.tuples(st.floats(-2.0, 0.1), st.floats(-1e-3, 5e-3), st.floats(-5e-4, -1e-5),
                 st.floats(-5e-3, 5e-3), st.floats(-2e-3, 2e-3), st.floats(5e-5, 3e-4))
yaw0 = st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05),
                 st.floats(-1e-3, 1e-3), st.floats(-1e-3, 1e-3))


def _coefficients(params, n=400, length=30000.0):
    lr, D, M, T, G, k = params
    return constant_coefficients(np.linspace(0.0, length, n), 10.0 ** lr, k, D, M, T, G)


@settings(max_examples=60, deadline=None)
@given(params=case, y=yaw0)
def test_wkb_motion_within_its_own_bounds(params, y):
    """| |K0 xi_n| - |K1 xi_p| | <= |xi| <= |K0 xi_n| + |K1 xi_p| (triangle inequality)."""
    c = _coefficients(params)
    xi0, dxi0 = complex(y[0], y[1]), complex(y[2], y[3]) * 1e-2
    if xi0 == 0 and dxi0 == 0:
        return
    r = wkb.evaluate(c, xi0, dxi0)
    mag = np.abs(r.xi)
    tol = 1e-12 * np.max(r.upper) + 1e-300
    assert np.all(np.isfinite(mag))
    assert np.all(r.lower - tol <= mag) and np.all(mag <= r.upper + tol)
    # The fit reproduces the initial condition.
    assert abs(r.xi[0] - xi0) <= 1e-9 * (abs(xi0) + abs(dxi0) * 1e3)


@settings(max_examples=15, deadline=None)
@given(cases=st.lists(case, min_size=2, max_size=4), y=yaw0)
def test_stacked_evaluate_equals_per_case(cases, y):
    """The oracle on a (cases, n) grid gives each row the compiled engine's result, to 1e-12."""
    singles = [_coefficients(p) for p in cases]
    stacked = PathCoefficients(**{
        name: (singles[0].s if name == 's' else
               None if getattr(singles[0], name) is None else   # optional fields
               np.stack([getattr(c, name) for c in singles]))
        for name in singles[0].__dataclass_fields__})
    xi0, dxi0 = complex(y[0], y[1]) + 0.01j, complex(y[2], y[3]) * 1e-2
    grid = oracle.evaluate(stacked, np.full(len(cases), xi0), np.full(len(cases), dxi0))
    for i, c in enumerate(singles):
        one = wkb.evaluate(c, xi0, dxi0)
        for name in ('u', 'xi', 'upper', 'lower', 'delta', 'delta_max', 'nutation_rate'):
            a, b = getattr(grid, name)[i], getattr(one, name)
            # The lower bound | |m_n| - |m_p| | cancels: its rounding is the motion's, on
            # the upper bound's scale (as test_kernel_agreement takes it).
            scale = np.max(np.abs(one.upper if name == 'lower' else b))
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale + 1e-300,
                                       err_msg=name)
        np.testing.assert_array_equal(grid.regime[i], one.regime)
        assert math.isclose(abs(grid.K0[i] - one.K0), 0.0, abs_tol=1e-12 * abs(one.K0) + 1e-300)
