# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The flown path from the node's input topics: one reconstruction for every analysis.

Replay (analysis/replay/offline.py), identify (analysis/identify.py) and the 6-DOF
comparison (analysis/sixdof/compare.py) rebuild the path the same way, here:

- each topic (altitude m, velocity ENU m/s, roll_rate rad/s) is interpolated to the
  wanted instants, by cubic (not-a-knot) splines, or linearly (`interpolation`);
- speed |v| and flight-path angle asin(v_up / |v|) come from the interpolated velocity,
  which is the ground velocity (no wind topic: S and gamma assume still air);
- S = Int |v| dt by the corrected trapezoid rule (quadrature.cumulative_integral).

Cubic splines keep rho(S) free of kinks at the samples (the WKB error of Eq. 28
differentiates it twice); linear interpolation is replay's choice (the node holds the
latest sample; on smooth topics both agree to the sampling error). Noisy topics need
smoothing first. Topics are given as (time, values) pairs or as a series mapping /
flight (objects with `.time`, `.values`; flight.series).
"""

import numpy as np
from scipy.interpolate import CubicSpline

from yaw_predictor.flight.trajectory import PathState
from yaw_predictor.theory.coefficients import coefficients_from_state
from yaw_predictor.theory.quadrature import cumulative_integral, gradient

PATH_TOPICS = ('altitude', 'velocity', 'roll_rate')
INTERPOLATIONS = ('cubic', 'linear')


def _series(flight):
    """Return the topic -> series mapping of a flight or of a series mapping itself."""
    return getattr(flight, 'series', flight)


def interpolate(time, values, t, interpolation='cubic'):
    """Return values (n, k) sampled at `time` interpolated to t, as (len(t), k)."""
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f'interpolation: {interpolation!r} is not one of '
                         f'{", ".join(INTERPOLATIONS)}')
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float).reshape(len(time), -1)
    t = np.asarray(t, dtype=float)
    if interpolation == 'cubic':
        return CubicSpline(time, values, axis=0)(t)
    return np.stack([np.interp(t, time, values[:, j]) for j in range(values.shape[1])],
                    axis=1)


def path_states(altitude, velocity, roll_rate, t, interpolation='cubic'):
    """
    Return the flown path as a PathState at instants t (s), S from 0 at t[0].

    altitude, velocity, roll_rate: (time, values) pairs of the topics (module docstring).
    """
    t = np.asarray(t, dtype=float)
    v = interpolate(*velocity, t, interpolation)
    speed = np.linalg.norm(v, axis=1)
    if np.any(speed <= 0):
        raise ValueError('velocity topic: zero speed, the path is undefined')
    return PathState(s=cumulative_integral(speed, t), time=t,
                     altitude=interpolate(*altitude, t, interpolation)[:, 0], speed=speed,
                     gamma=np.arcsin(np.clip(v[:, 2] / speed, -1.0, 1.0)),
                     roll_rate=interpolate(*roll_rate, t, interpolation)[:, 0])


def common_times(flight, topics=PATH_TOPICS + ('yaw_measured',)):
    """Return the yaw_measured instants inside the span that every path topic covers."""
    ser = _series(flight)
    missing = [k for k in topics if k not in ser or len(ser[k].time) < 4]
    if missing:
        raise ValueError(f'flight: topic(s) {", ".join(missing)} missing or too short')
    lo = max(ser[k].time[0] for k in topics)
    hi = min(ser[k].time[-1] for k in topics)
    t = ser['yaw_measured'].time
    return t[(t >= lo) & (t <= hi)]


def path_from_flight(flight, t=None, interpolation='cubic'):
    """Return the flown path at instants t (default `common_times`) as a PathState."""
    ser = _series(flight)
    t = common_times(flight) if t is None else np.asarray(t, dtype=float)
    return path_states(*((ser[k].time, ser[k].values) for k in PATH_TOPICS), t,
                       interpolation)


def measured_yaw(flight, t=None):
    """Return the complex yaw beta + i alpha (rad) of yaw_measured at t (default its own)."""
    y = _series(flight)['yaw_measured']
    if t is None:
        t = common_times(flight)
        i = np.searchsorted(y.time, t)
        return y.values[i, 0] + 1j * y.values[i, 1]
    v = interpolate(y.time, y.values[:, :2], t)
    return v[:, 0] + 1j * v[:, 1]


def path_coefficients(flight, vehicle, atmosphere, t=None, gravity=None):
    """
    Return Eq. 3's coefficients (PathCoefficients) along the flown path.

    gravity: None for the paper's Eq. 3; 'inverse-square' or a constant g (m/s^2) for
    gravity's share of the damping (coefficients.coefficients_from_state, with_gravity).
    """
    p = path_from_flight(flight, t)
    g = None if gravity in (None, 'inverse-square') else float(gravity)
    return coefficients_from_state(vehicle, atmosphere, p.s, p.time, p.altitude, p.speed,
                                   p.gamma, p.roll_rate, with_gravity=gravity is not None,
                                   g=g)


def turn_rate(path):
    """Return dgamma/dS (1/m) of a flown path's samples (for the curvature forcing)."""
    return gradient(path.gamma, path.s)
