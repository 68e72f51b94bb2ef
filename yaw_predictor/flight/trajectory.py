# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Flight paths parameterised by S, the distance flown along the path (m).

- `StraightPath`: the paper's Eq. 2 and 6, h = h0 + S sin(gamma), constant speed and p/V.
- `BallisticCoast`: a point-mass coast with drag (the vehicle's CD over Mach) and
  inverse-square gravity over a spherical non-rotating earth, integrated with S as the
  independent variable so that every quantity is a smooth function of S:

      dt/dS = 1/V,  dh/dS = sin(gamma),
      dV/dS = -rho V A CD / (2 m) - g sin(gamma) / V,
      dgamma/dS = -(g / V^2 - 1 / (R + h)) cos(gamma),   g = g0 (R / (R + h))^2

  (kernels.coast_rhs and kernels.gravity; the spin models are kernels.roll_rate).

  The coast ends at apogee (gamma = 0), at `until_altitude`, at the ground when
  descending, or where the speed falls below `MIN_SPEED` (a vertical shot).
Both give `state(s)`, vectorised over s.
"""

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from yaw_predictor.errors import InputError
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory.jit import AVAILABLE, njit
from yaw_predictor.theory.kernels import EARTH_RADIUS, G0, MIN_SPEED  # noqa: F401

# Spin models: canted fins hold p/V (Eq. 2); constant p; or p decaying exponentially in
# time with roll_decay_time (s), as roll damping does once the fins stop driving it.
SPIN_MODELS = K.SPIN_MODELS


@dataclass
class PathState:
    """Samples along a path; each field an array (or scalar) over s (m)."""

    s: np.ndarray
    time: np.ndarray       # s
    altitude: np.ndarray   # m
    speed: np.ndarray      # m/s
    gamma: np.ndarray      # rad, flight-path angle above the local horizontal
    roll_rate: np.ndarray  # rad/s


def _check_positive(value, key):
    if not np.isfinite(value) or value <= 0:
        raise InputError(f'{key}: must be positive and finite, got {value!r}')


class StraightPath:
    """Straight line at constant speed and roll rate (so p/V is constant), Eq. 2 and 6."""

    has_gravity = False   # the speed is prescribed: no gravity share in the damping

    def __init__(self, altitude0, speed, gamma, roll_rate, until_altitude):
        _check_positive(speed, 'trajectory.speed')
        if not np.isfinite(gamma) or not 0 < gamma <= np.pi / 2:
            raise InputError('trajectory.gamma_deg: a straight path must climb '
                             f'(0 < gamma <= 90 deg), got {np.degrees(gamma)!r}')
        if not until_altitude > altitude0:
            raise InputError(f'output.until_altitude: {until_altitude!r} m is not above '
                             f'the start altitude {altitude0!r} m')
        self.altitude0, self.speed0, self.gamma0 = altitude0, speed, gamma
        self.roll_rate0 = roll_rate
        self.s_end = (until_altitude - altitude0) / np.sin(gamma)
        self.end_reason = K.COAST_END_REASONS[K.COAST_UNTIL_ALTITUDE]

    def dgamma_ds(self, state):
        """Return dgamma/dS along the path (1/m): zero, the path is straight."""
        return np.zeros_like(state.s)

    def state(self, s):
        s = np.asarray(s, dtype=float)
        one = np.ones_like(s)
        return PathState(s=s, time=s / self.speed0,
                         altitude=self.altitude0 + s * np.sin(self.gamma0),
                         speed=self.speed0 * one, gamma=self.gamma0 * one,
                         roll_rate=self.roll_rate0 * one)


class DenseSolution:
    """
    solve_ivp's DOP853 dense output evaluated for many points at once (same values).

    scipy's OdeSolution loops in Python over the steps the points fall in; this gathers
    every step's polynomial coefficients once and evaluates them in one compiled loop
    (or as arrays without numba), with OdeSolution's choice of step (side 'left') and
    the Horner scheme of its Dop853DenseOutput.
    """

    def __init__(self, solution):
        self._scipy = solution   # single points: its own scalar path is the cheaper one
        steps = solution.interpolants
        self.ts = np.ascontiguousarray(solution.ts, dtype=float)
        self.t_old = np.array([d.t_old for d in steps])
        self.h = np.array([d.h for d in steps])
        self.y_old = np.array([d.y_old for d in steps])          # (steps, states)
        self.F = np.array([d.F for d in steps])                  # (steps, order, states)

    def __call__(self, s):
        s = np.asarray(s, dtype=float)
        if s.ndim == 0:
            return self._scipy(s)
        flat = np.ascontiguousarray(s.ravel())
        if AVAILABLE:
            # One array per state (not one block): under glibc's mmap threshold for
            # ordinary sizes, so no fresh pages to fault in on each call.
            out = tuple(np.empty(len(flat)) for _ in range(self.y_old.shape[1]))
            _dense_eval(flat, self.ts, self.t_old, self.h, self.y_old, self.F, out)
            return tuple(y.reshape(s.shape) for y in out)
        seg = np.clip(np.searchsorted(self.ts, flat, side='left') - 1, 0, len(self.h) - 1)
        # The same Horner scheme over arrays.
        x = ((flat - self.t_old[seg]) / self.h[seg])[:, None]
        F = self.F[seg]
        y = np.zeros(self.y_old[seg].shape)
        for k in range(F.shape[1]):
            y += F[:, F.shape[1] - 1 - k]
            y *= x if k % 2 == 0 else 1.0 - x
        out = (y + self.y_old[seg]).T
        return out.reshape((out.shape[0],) + s.shape)


@K.jitable
def _step_of(v, ts, j):
    """
    Return OdeSolution's step for v: searchsorted(ts, v, 'left') - 1, clipped.

    Tried first in step j (the previous point's: samples along a path are mostly in
    order), else by np.searchsorted; the same step either way.
    """
    last = ts.shape[0] - 2
    if 0 <= j <= last and ts[j] < v and not ts[j + 1] < v:
        return j
    return min(max(np.searchsorted(ts, v) - 1, 0), last)


@K.jitable
def _dense_into(s, ts, t_old, h, y_old, F, out):
    """
    Dop853DenseOutput at every s[i] into out[state][i], in OdeSolution's step.

    Horner in the order of scipy's (y += F[k]; y *= x or 1 - x, last term first); with
    four states (the coast's) the four chains run side by side, the same operations.
    """
    order, states = F.shape[1], F.shape[2]
    j = 0
    for i in range(s.shape[0]):
        j = _step_of(s[i], ts, j)
        x = (s[i] - t_old[j]) / h[j]
        if states == 4:
            y0 = y1 = y2 = y3 = 0.0
            for k in range(order):
                r = order - 1 - k
                m = x if k % 2 == 0 else 1.0 - x
                y0 = (y0 + F[j, r, 0]) * m
                y1 = (y1 + F[j, r, 1]) * m
                y2 = (y2 + F[j, r, 2]) * m
                y3 = (y3 + F[j, r, 3]) * m
            out[0][i] = y0 + y_old[j, 0]
            out[1][i] = y1 + y_old[j, 1]
            out[2][i] = y2 + y_old[j, 2]
            out[3][i] = y3 + y_old[j, 3]
            continue
        for c in range(states):
            y = 0.0
            for k in range(order):
                y += F[j, order - 1 - k, c]
                y *= x if k % 2 == 0 else 1.0 - x
            out[c][i] = y + y_old[j, c]


@njit(_nrt=False)
def _dense_eval(s, ts, t_old, h, y_old, F, out):
    """Dop853DenseOutput at every s[i] (into out[state]): `_dense_into`."""
    _dense_into(s, ts, t_old, h, y_old, F, out)


@njit(_nrt=False)
def _coast_states(s, s_end, ts, t_old, h, y_old, F, spin, p0, speed0, decay_time, out):
    """
    BallisticCoast.state at every s[i], clipped to [0, s_end]: out (t, h, V, gamma, p).

    One compiled call instead of numpy's clip, searchsorted, the dense output and the
    spin model's array expression (kernels.roll_rate), with the same values.
    """
    clipped = out[4]   # the roll rate's row holds the clipped distances until then
    for i in range(s.shape[0]):
        clipped[i] = np.minimum(np.maximum(s[i], 0.0), s_end)
    _dense_into(clipped, ts, t_old, h, y_old, F, out)
    for i in range(s.shape[0]):
        out[4][i] = K.roll_rate(spin, p0, out[2][i], speed0, out[0][i], decay_time)


class BallisticCoast:
    """
    Point-mass coast with gravity and drag (see the module docstring).

    Integrated by scipy's DOP853 (adaptive, rtol 1e-10, dense output), not by
    theory/coast.py's fixed-step RK4 that the maps and the forecast step: this is the
    independent solution those engines are tested against, and it holds its tolerance
    on any coast without a step count to choose (benchmarks/bench_coast.py compares them).
    """

    has_gravity = True

    def __init__(self, vehicle, atmosphere, altitude0, speed0, gamma0, roll_rate0,
                 spin='constant_p_over_v', until_altitude=np.inf, max_s=3.0e6,
                 roll_decay_time=30.0):
        _check_positive(speed0, 'trajectory.speed0')
        if not np.isfinite(gamma0) or abs(gamma0) > np.pi / 2:
            raise InputError('trajectory.gamma0_deg: must be within [-90, 90] deg')
        if spin not in SPIN_MODELS:
            raise InputError(f'trajectory.spin: {spin!r} is not one of '
                             f'{", ".join(SPIN_MODELS)}')
        _check_positive(roll_decay_time, 'trajectory.roll_decay_time_s')
        self.roll_decay_time = float(roll_decay_time)
        self.vehicle, self.atmosphere = vehicle, atmosphere
        self.altitude0, self.speed0, self.gamma0 = altitude0, speed0, gamma0
        self.roll_rate0, self.spin = roll_rate0, spin
        drag = vehicle.reference_area / (2.0 * vehicle.mass)

        cd = vehicle.aero['CD']

        def rhs(s, y):
            _, h, v, gam = y
            mach = v / atmosphere.speed_of_sound(h)
            return K.coast_rhs(h, v, gam, atmosphere.density(h), cd(mach), drag)

        def apogee(s, y):
            return y[3]
        apogee.terminal, apogee.direction = True, -1

        def top(s, y):
            return y[1] - until_altitude
        top.terminal, top.direction = True, 1

        def ground(s, y):
            return y[1]
        ground.terminal, ground.direction = True, -1

        def slow(s, y):
            return y[2] - MIN_SPEED
        slow.terminal, slow.direction = True, -1

        # One event per end reason, in the order of their codes (K.COAST_END_REASONS).
        by_code = {K.COAST_APOGEE: apogee, K.COAST_UNTIL_ALTITUDE: top,
                   K.COAST_GROUND: ground, K.COAST_MIN_SPEED: slow}
        events = [by_code[code] for code in range(len(K.COAST_END_REASONS))]
        sol = solve_ivp(rhs, (0.0, max_s), [0.0, altitude0, speed0, gamma0],
                        method='DOP853', rtol=1e-10, atol=[1e-9, 1e-6, 1e-8, 1e-12],
                        dense_output=True, events=events)
        if sol.status < 0:
            raise InputError(f'trajectory: the coast could not be integrated ({sol.message})')
        self._sol = DenseSolution(sol.sol)
        self.s_end = float(sol.t[-1])
        hit = [K.COAST_END_REASONS[i] for i, e in enumerate(sol.t_events) if len(e)]
        self.end_reason = hit[0] if hit else 'max_s'
        if self.s_end <= 0:
            raise InputError('trajectory: the coast ends where it starts (check gamma0_deg '
                             'and until_altitude)')

    def state(self, s):
        s = np.asarray(s, dtype=float)
        if AVAILABLE and s.ndim:
            sol = self._sol
            flat = np.ascontiguousarray(s.ravel())
            out = tuple(np.empty(len(flat)) for _ in range(5))
            _coast_states(flat, float(self.s_end), sol.ts, sol.t_old, sol.h, sol.y_old, sol.F,
                          SPIN_MODELS.index(self.spin), float(self.roll_rate0),
                          float(self.speed0), self.roll_decay_time, out)
            t, h, v, gam, p = (y.reshape(s.shape) for y in out)
            return PathState(s=s, time=t, altitude=h, speed=v, gamma=gam, roll_rate=p)
        t, h, v, gam = self._sol(np.clip(s, 0.0, self.s_end))
        p = K.roll_rate(SPIN_MODELS.index(self.spin), self.roll_rate0, v, self.speed0, t,
                        self.roll_decay_time)
        return PathState(s=s, time=t, altitude=h, speed=v, gamma=gam,
                         roll_rate=p * np.ones_like(v))
