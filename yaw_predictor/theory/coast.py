# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The coast integrator: the point-mass coast of kernels.coast_rhs, stepped by classical RK4.

One right-hand side (`rates`: the atmosphere and CD looked up at the state, then
kernels.coast_rhs), one step (`rk4_step`) and one end location (`locate_end`: bisection
of the cubic Hermite interpolant of the end's component over the step), called by the
forecast (prediction/forecast.py: steps in S sized by the path) and by the maps and
dispersions (prediction/maps/compiled.py: fixed steps in sigma = S / L). The reference
path, flight/trajectory.BallisticCoast, integrates the same kernels.coast_rhs with
scipy's DOP853 (its docstring says why).

The state is the tuple (t, h, V, gamma) and `scale` the length of the unit of the
independent variable x = S / scale (1 for S itself), so every rate is scale * d/dS.
The atmosphere is its own table of kernels.atmosphere_at's rows on evenly spaced nodes
with its (h0, 1 / step, last cell) (`table_params`); cd is
(knots, values, count, scale, offset): CD = scale * kernels.mach_table + offset, the
vehicle's own with scale 1 and offset 0 (exact in floating point).

register_jitable, as the kernels: compiled into each engine that calls them, plain
Python on floats without numba. `rates` is inlined in numba's IR (as a call, the
maps' coasts ran slower: benchmarks/RESULTS.md), once: `rk4_step` evaluates its four
stages in a loop from one call site, and gives the rates at the new state too, so a
caller needs no second copy (the rates at a start: a step of length 0, the same floats).
"""

import numpy as np

from yaw_predictor.theory import kernels as K

BISECTIONS = 48   # of the end's step: 2^-48 of a step, below rounding


@K.jitable
def table_params(table):
    """Return (h0, 1 / step, last cell) of an atmosphere table, as kernels.atmosphere_at."""
    h0 = table[0, 0]
    return h0, 1.0 / (table[0, 1] - h0), float(table.shape[1] - 2)


@K.jitable
def lookup(h, tab, tabp):
    """kernels.atmosphere_at at h with the table's (h0, 1 / step, last) precomputed."""
    i, f = K.uniform_cell(h, tabp[0], tabp[1], int(tabp[2]))
    return K.atmosphere_in_cell(tab, i, f)


@K.jitable(inline='always')
def rates(y, scale, drag, cd, tab, tabp):
    """Return d(t, h, V, gamma)/dx at y, x = S / scale (kernels.coast_rhs times scale)."""
    rho, _, _, a = lookup(y[1], tab, tabp)
    knots, values, count, cd_scale, cd_offset = cd
    c = cd_scale * K.mach_table(y[2] / a, knots, values, count) + cd_offset
    r = K.coast_rhs(y[1], y[2], y[3], rho, c, drag)
    return (scale * r[0], scale * r[1], scale * r[2], scale * r[3])


@K.jitable
def rk4_step(y, k1, dx, scale, drag, cd, tab, tabp):
    """
    Return (state, rates) one classical RK4 step dx from y; k1: the rates at y (`rates`).

    The rates at the new state are the next step's k1 (and what a Hermite interpolant
    of the nodes needs): computed here, once per node. The four stages run in a loop
    so that the right-hand side is one call site (each inlined copy costs compile time).
    """
    half = 0.5 * dx
    w = dx / 6.0
    k2 = k3 = k4 = x = k1
    for stage in range(4):
        if stage < 3:
            a, k = (half, k1) if stage == 0 else (half, k2) if stage == 1 else (dx, k3)
            x = (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3])
        else:
            x = (y[0] + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
                 y[1] + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
                 y[2] + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
                 y[3] + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]))
        k = rates(x, scale, drag, cd, tab, tabp)
        if stage == 0:
            k2 = k
        elif stage == 1:
            k3 = k
        elif stage == 2:
            k4 = k
        else:
            return x, k
    return x, k4   # not reached


@K.jitable
def hermite(y0, y1, d0, d1, t, dt):
    """Return the cubic Hermite interpolant at t in [0, 1] of a step dt."""
    t2, t3 = t * t, t * t * t
    return ((1 - 3 * t2 + 2 * t3) * y0 + (3 * t2 - 2 * t3) * y1
            + (t3 - 2 * t2 + t) * dt * d0 + (t3 - t2) * dt * d1)


@K.jitable
def locate_end(codes, y0, y1, k0, k1, dx, until):
    """
    Return (end code, fraction of the step) of the first end within a step, or (-1, inf).

    codes: the end codes checked (kernels.COAST_*; until: the ceiling's altitude); y0, y1
    and k0, k1: the states and rates at the step's ends. Of the ends y1 is past, the
    earliest, by bisection of the cubic Hermite interpolant of its component.
    """
    best, why = np.inf, -1
    for code in codes:
        if code == K.COAST_APOGEE:
            j, level, hit = 3, 0.0, y1[3] <= 0.0
        elif code == K.COAST_UNTIL_ALTITUDE:
            j, level, hit = 1, until, y1[1] >= until
        elif code == K.COAST_GROUND:
            j, level, hit = 1, 0.0, y1[1] <= 0.0
        else:
            j, level, hit = 2, K.MIN_SPEED, y1[2] <= K.MIN_SPEED
        if not hit:
            continue
        ya, yb, da, db = y0[j] - level, y1[j] - level, k0[j], k1[j]
        up = yb > ya
        a, b = 0.0, 1.0
        for _ in range(BISECTIONS):
            mid = 0.5 * (a + b)
            if (hermite(ya, yb, da, db, mid, dx) < 0) == up:
                a = mid
            else:
                b = mid
        f = 0.5 * (a + b)
        if f < best:
            best, why = f, code
    return why, best
