# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The paths of a map's cases: the atmosphere table, the coasts, the spin along them.

Paths. Aero coefficients other than CD do not change a point-mass coast, and the roll
rate only scales G, so for those sweeps the case's own path is sampled once and
shared. The straight path is analytic. Sweeps of gamma_deg, altitude0 or speed0 of a
ballistic coast need one coast per distinct start state; they are integrated all at
once by `integrate_coasts`: `kernels.coast_rhs` (time, altitude, speed, gamma; the
time drives the decaying spin model) in the normalised variable sigma = S / L, L a
per-case length, with theory/coast.py's fixed-step classical Runge-Kutta (`COAST_STEPS`
steps, the same for every case), one scalar integrator per coast. The end (apogee,
until_altitude or the minimum speed) is located inside its step by bisection of the
cubic Hermite interpolant (coast.locate_end); a case whose end falls before
sigma = 0.5 (L too long, too few steps on its path) or beyond sigma = 1 is integrated
again with a better L. The case's `points` samples, evenly spaced in its own S, come from the
cubic Hermite interpolant of the RK4 nodes. test/integration/test_maps.py checks the
states and the end of the path against BallisticCoast (DOP853, rtol 1e-10).
"""

from dataclasses import dataclass

import numpy as np

from yaw_predictor.errors import InputError
from yaw_predictor.flight.trajectory import StraightPath
from yaw_predictor.flight.vehicle import AERO_KEYS
from yaw_predictor.prediction.maps import compiled as C
from yaw_predictor.theory import kernels as K

COAST_STEPS = 256         # RK4 steps per coast (see the module docstring)
COAST_BLOCK = 4096        # coasts integrated together (memory: ~50 MB of nodes)


def atmosphere_table(atmosphere):
    """
    Return the atmosphere's kernel table (`atm.table`, kernels.atmosphere_at's rows).

    The maps and dispersions look it up by theory/coast.lookup, as the forecast and
    predict() do, so every engine reads the same nodes. InputError for a model without one.
    """
    table = getattr(atmosphere, 'table', None)
    if table is None:
        raise InputError(f'map: atmosphere model '
                         f'{getattr(atmosphere, "name", type(atmosphere).__name__)!r} '
                         'has no kernel table (kernels.atmosphere_at); not supported')
    return np.ascontiguousarray(table, dtype=float)


@dataclass
class CoastNodes:
    """RK4 nodes of a set of coasts: y, dy/dsigma over sigma = S / L (shape (K+1, 4, m))."""

    length: np.ndarray     # L per coast, m
    y: np.ndarray          # time, altitude, speed, gamma at the nodes
    dy: np.ndarray         # their derivatives in sigma
    s_end: np.ndarray      # end of each coast, m
    end_reason: np.ndarray  # kernels.COAST_END_REASONS: apogee, until_altitude, min_speed


def coast_drag(vehicle):
    """Return A / 2m and (knots, values, count) of CD, for coast_rhs and mach_table."""
    mass_props, (knots, values, counts) = vehicle.pack()
    j = AERO_KEYS.index('CD')
    return (float(K.half_area_per_mass(mass_props)),
            (knots[j].copy(), values[j].copy(), int(counts[j])))


def integrate_once(vehicle, table, h0, v0, g0, until, length, steps, workers, drags=None):
    """
    Integrate coasts from (h0, v0, g0) over sigma = S / length: (ys, dys, end_sigma, reasons).

    drags: None (the vehicle's A / 2m and CD) or (3, m) per coast: A / 2m, a scale and an
    offset of the vehicle's CD (dispersions).
    """
    drag, (cd_knots, cd_values, cd_n) = coast_drag(vehicle)
    drags = (np.array([[drag], [1.0], [0.0]]) if drags is None
             else np.ascontiguousarray(drags, dtype=float))
    m = len(h0)
    # One coast's nodes contiguous (coast, node, component); returned as the numpy
    # oracle's (node, component, coast) view. Strided by coast, every node the grid
    # kernel reads would be a cache and TLB miss.
    ys = np.empty((m, steps + 1, 4))
    dys = np.empty((m, steps + 1, 4))
    end_sigma = np.empty(m)
    reason = np.empty(m, dtype=np.int64)
    tab, tabp = C.table_arrays(table)
    f = np.ascontiguousarray
    C.launch(C.coast_kernel, workers, f(h0, float), f(v0, float), f(g0, float), float(until),
             f(length, float), drags, cd_knots, cd_values, cd_n, tab, tabp, ys, dys,
             end_sigma, reason)
    names = np.asarray(C.COAST_REASONS, dtype=object)[reason]
    return ys.transpose(1, 2, 0), dys.transpose(1, 2, 0), end_sigma, names


def integrate_coasts(vehicle, table, altitude0, speed0, gamma0, until_altitude,
                     steps=COAST_STEPS, workers=None, drags=None, once=None):
    """
    Ballistic coasts of BallisticCoast's equations for arrays of start states, at once.

    Returns CoastNodes; see the module docstring for the method: one scalar RK4 per
    coast, on `workers` threads. drags: None, or (3, coasts) per coast: A / 2m, a scale
    and an offset of the vehicle's CD (`integrate_once`). once: another integrator of
    one round, `integrate_once`'s arguments without workers and drags (the numpy test
    oracle's), under the same first length and retries.
    """
    if once is None:
        def once(*a, todo=None):
            return integrate_once(*a, workers=C.default_workers(workers),
                                  drags=None if drags is None else np.asarray(drags)[:, todo])
    elif drags is not None:
        raise ValueError('integrate_coasts: drags go with the compiled integrator only')
    else:
        once = _without_todo(once)
    h0, v0, g0 = (np.asarray(x, dtype=float) for x in (altitude0, speed0, gamma0))
    # First guess of the path length: the straight climb to until_altitude or the arc
    # of the vacuum flat-earth parabola to its apogee, whichever is shorter, plus 10 %.
    vx, vy = v0 * np.cos(g0), v0 * np.sin(g0)
    with np.errstate(divide='ignore', invalid='ignore'):
        tail = np.where(vx > 1e-9 * v0, vx * vx * np.arcsinh(vy / vx), 0.0)
    arc = (vy * v0 + tail) / (2.0 * K.G0)
    length = 1.1 * np.minimum((until_altitude - h0) / np.sin(g0), arc)
    todo = np.arange(len(h0))
    m = len(h0)
    ys = dys = None
    s_end = np.full(m, np.nan)
    reason = np.full(m, '', dtype=object)
    for _ in range(8):
        y, dy, sig, why = once(vehicle, table, h0[todo], v0[todo], g0[todo],
                               until_altitude, length[todo], steps, todo=todo)
        if ys is None:
            ys, dys = y, dy     # the first round is every coast: no copy (~120 MB)
        else:
            ys[:, :, todo], dys[:, :, todo] = y, dy
        s_end[todo], reason[todo] = sig * length[todo], why
        missed = ~np.isfinite(sig)
        short = sig < 0.5
        redo = missed | short
        if not np.any(redo):
            break
        length[todo[missed]] *= 2.0
        length[todo[short]] = 1.02 * s_end[todo[short]]
        todo = todo[redo]
    else:
        raise InputError('map: a coast could not be integrated (no apogee found)')
    if np.any(s_end <= 0):
        raise InputError('map: a coast ends where it starts (check gamma_deg and '
                         'until_altitude)')
    return CoastNodes(length=length, y=ys, dy=dys, s_end=s_end, end_reason=reason)


@dataclass(frozen=True)
class SpinModel:
    """The case's spin model for kernels.roll_rate: its code and decay time (s)."""

    code: int
    decay_time: float

    def roll_rate(self, p0, speed, speed0, time):
        """Roll rate (rad/s) along the path (kernels.roll_rate)."""
        return K.roll_rate(self.code, p0, speed, speed0, time, self.decay_time)


def spin_model(case):
    """Return the case's SpinModel; InputError naming a spin model the maps lack."""
    path = case.path
    if isinstance(path, StraightPath):
        return SpinModel(K.SPIN_CONSTANT_P, 1.0)   # constant speed and roll rate
    spin = getattr(path, 'spin', None)
    if spin not in K.SPIN_MODELS:
        raise InputError(f'map: spin model {spin!r} is not supported (supported: '
                         f'{", ".join(K.SPIN_MODELS)})')
    return SpinModel(K.SPIN_MODELS.index(spin), float(getattr(path, 'roll_decay_time', 1.0)))


def _without_todo(integrate):
    """Adapt an integrator of one round that takes no `todo` (the rows it integrates)."""
    def once(*a, todo=None):
        return integrate(*a)
    return once
