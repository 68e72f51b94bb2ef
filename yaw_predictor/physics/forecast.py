# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Forecast of the rest of the coast from the current state, and the bounds along it.

`propagate` flies the point-mass coast of `trajectory.BallisticCoast` (drag with the
vehicle's CD over Mach, inverse-square gravity over a spherical non-rotating earth,
S as the independent variable) from a state, with a fixed-step classical RK4 in
scalar Python: BallisticCoast's solve_ivp (DOP853, rtol 1e-10) took about 70 ms
for the default coast here, far too slow to refresh at 10 Hz. Steps are chosen
so that the altitude changes by about `dh` per step (S-steps dh / |sin gamma|,
capped at `ds_max`), ~100-300 points to apogee; the events (apogee, ceiling,
ground, minimum speed) are located by secant iterations on a re-taken last step.
test/test_streaming.py checks it against BallisticCoast.

`forecast` evaluates the WKB bounds along the propagated path continuing the
current modes: wkb.evaluate from xi = m_n + m_p, dxi/dS = m_n r_n + m_p r_p
(StreamingPredictor.arms) fits the same two arms at the start of the forecast, so
the bounds continue those of the streaming predictor. It also finds the first
crossing of the critical density ahead (in ln rho - ln rho_cr, which is nearly
linear in S, so the crossing is located much better than by interpolating rho).
"""

import bisect
from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from . import critical, wkb
from .coefficients import coefficients_from_state
from .streaming import scalar_atmosphere
from .trajectory import EARTH_RADIUS, G0, MIN_SPEED

SPIN_MODELS = ('constant_p_over_v', 'constant_p')
# The regime just past a critical crossing is decided by a growth rate that is zero
# at the crossing itself: report the one a little further on.
REGIME_BEYOND_M = 3000.0
PAUSE_EVERY = 8   # RK4 steps between calls of `pause` (~0.1 ms of work here)


class _ScalarTable:
    """A coefficient over Mach as a scalar function (linear, held outside the table)."""

    def __init__(self, coefficient):
        if coefficient.is_constant:
            self._x, self._y = [0.0], [float(coefficient.value[0])]
        else:
            self._x = [float(x) for x in coefficient.mach]
            self._y = [float(y) for y in coefficient.value]

    def __call__(self, x):
        xs, ys = self._x, self._y
        i = bisect.bisect_right(xs, x)
        if i == 0:
            return ys[0]
        if i == len(xs):
            return ys[-1]
        f = (x - xs[i - 1]) / (xs[i] - xs[i - 1])
        return ys[i - 1] + f * (ys[i] - ys[i - 1])


@dataclass
class PropagatedPath:
    """Arrays over the forecast points; s and time continue the caller's values."""

    s: np.ndarray
    time: np.ndarray
    altitude: np.ndarray
    speed: np.ndarray
    gamma: np.ndarray
    roll_rate: np.ndarray
    end_reason: str


def propagate(vehicle, atmosphere, t0, s0, altitude0, speed0, gamma0, roll_rate0,
              spin='constant_p_over_v', until_altitude=120000.0, dh=1000.0, ds_max=5000.0,
              max_points=2000, pause=None):
    """
    Fly the coast from (t0, s0, altitude0, speed0, gamma0) to its end; PropagatedPath.

    End: apogee (gamma = 0, when climbing), `until_altitude` (climbing), the ground
    (h = 0, when descending), the speed MIN_SPEED, or `max_points` steps ('max_points').
    The roll rate follows `spin`: p/V held ('constant_p_over_v') or p held.
    pause: called every PAUSE_EVERY steps (a worker thread gives the GIL away there).
    """
    if spin not in SPIN_MODELS:
        raise ValueError(f'spin: {spin!r} is not one of {", ".join(SPIN_MODELS)}')
    if not speed0 > 0:
        raise ValueError('speed0 must be positive')
    atm = scalar_atmosphere(atmosphere)
    cd = _ScalarTable(vehicle.aero['CD'])
    drag = vehicle.reference_area / (2.0 * vehicle.mass)
    at = atm.density_sound
    sin, cos = math.sin, math.cos

    def rhs(h, v, gam):
        rho, a = at(h)
        r = EARTH_RADIUS + h
        q = EARTH_RADIUS / r
        g = G0 * q * q
        sg = sin(gam)
        return (1.0 / v, sg, -rho * v * drag * cd(v / a) - g * sg / v,
                -(g / (v * v) - 1.0 / r) * cos(gam))

    def step(y, ds):
        t, h, v, gam = y
        a0, a1, a2, a3 = rhs(h, v, gam)
        hs = 0.5 * ds
        b0, b1, b2, b3 = rhs(h + hs * a1, v + hs * a2, gam + hs * a3)
        c0, c1, c2, c3 = rhs(h + hs * b1, v + hs * b2, gam + hs * b3)
        d0, d1, d2, d3 = rhs(h + ds * c1, v + ds * c2, gam + ds * c3)
        c = ds / 6.0
        return (t + c * (a0 + 2.0 * (b0 + c0) + d0), h + c * (a1 + 2.0 * (b1 + c1) + d1),
                v + c * (a2 + 2.0 * (b2 + c2) + d2), gam + c * (a3 + 2.0 * (b3 + c3) + d3))

    climbing = gamma0 > 0.0
    events = []
    if climbing:
        events.append(('apogee', lambda y: y[3]))
        events.append(('until_altitude', lambda y: until_altitude - y[1]))
    else:
        events.append(('ground', lambda y: y[1]))
    events.append(('min_speed', lambda y: y[2] - MIN_SPEED))

    y = (float(t0), float(altitude0), float(speed0), float(gamma0))
    s = float(s0)
    out_s, out_y = [s], [y]
    reason = 'max_points'
    if climbing and altitude0 >= until_altitude:
        reason = 'until_altitude'
    else:
        for n in range(max_points):
            if pause is not None and n % PAUSE_EVERY == PAUSE_EVERY - 1:
                pause()
            ds = min(ds_max, dh / max(abs(sin(y[3])), 0.05))
            y1 = step(y, ds)
            hit = [(name, f) for name, f in events if f(y1) <= 0.0]
            if hit:
                name, f = hit[0]
                # Secant on the event function over a re-taken step from y.
                lo, f_lo, hi, f_hi = 0.0, f(y), ds, f(y1)
                y_hit = y1
                for _ in range(4):
                    d = hi - (hi - lo) * f_hi / (f_hi - f_lo) if f_hi != f_lo else hi
                    d = min(max(d, lo + 1e-9 * ds), hi)
                    y_hit = step(y, d)
                    f_d = f(y_hit)
                    if abs(f_d) < 1e-9 * max(1.0, abs(f_lo)):
                        break
                    if f_d > 0.0:
                        lo, f_lo = d, f_d
                    else:
                        hi, f_hi = d, f_d
                out_s.append(s + d)
                out_y.append(y_hit)
                reason = name
                break
            s += ds
            y = y1
            out_s.append(s)
            out_y.append(y)
    arr = np.array(out_y)
    v = arr[:, 2]
    p = roll_rate0 * (v / speed0 if spin == 'constant_p_over_v' else np.ones_like(v))
    return PropagatedPath(s=np.array(out_s), time=arr[:, 0], altitude=arr[:, 1], speed=v,
                          gamma=arr[:, 3], roll_rate=p, end_reason=reason)


@dataclass
class Crossing:
    """The first critical-density crossing ahead on the forecast."""

    time: float            # s (absolute, the clock of the inputs)
    time_to_go: float      # s from the forecast start
    altitude: float        # m
    density: float         # kg/m^3, the critical density there
    regime_after: str      # regime just beyond it ('divergent', ...)
    upward: bool           # crossed while climbing


@dataclass
class Forecast:
    """The bounds over the rest of the coast (arrays over the forecast points)."""

    t0: float
    path: PropagatedPath
    lower: np.ndarray
    upper: np.ndarray
    regime: np.ndarray          # names
    critical_density: np.ndarray  # NaN: none
    delta_max: float
    crossing: Optional[Crossing]
    peak_upper: float
    peak_time: float
    peak_altitude: float

    def __post_init__(self):
        self._times = self.path.time.tolist()
        self._suffix_max = np.maximum.accumulate(self.upper[::-1])[::-1].tolist()

    @property
    def time_to_go(self):
        return self.path.time - self.t0

    def peak_after(self, t):
        """Return the largest forecast upper bound at times >= t (the last one beyond)."""
        i = bisect.bisect_left(self._times, t)
        return self._suffix_max[min(i, len(self._suffix_max) - 1)]

    def rows(self):
        """Return the 4 x n array: altitude (m), time to go (s), lower, upper (rad)."""
        return np.vstack([self.path.altitude, self.time_to_go, self.lower, self.upper])

    def warning(self, now=None):
        """Return e.g. 'critical density in 12.3 s at 26.1 km: motion diverges above'."""
        c = self.crossing
        if c is None:
            return None
        ttg = c.time - (self.t0 if now is None else now)
        verb = {'divergent': 'diverges', 'convergent': 'converges'}.get(
            c.regime_after, 'is non-oscillatory')
        return (f'critical density in {ttg:.1f} s at {c.altitude / 1e3:.1f} km: motion '
                f'{verb} {"above" if c.upward else "below"}')


def first_crossing_log(s, rho, rho_cr):
    """Return (s_cross, i, f) of the first sign change of ln rho - ln rho_cr, or None."""
    with np.errstate(invalid='ignore', divide='ignore'):
        hit = critical.first_crossing(s, np.log(rho), np.log(rho_cr))
    if hit is None:
        return None
    s_cr, i = hit
    return float(s_cr), i, float((s_cr - s[i]) / (s[i + 1] - s[i]))


def _no_pause():
    pass


def _regime_beyond(regime, s, s_cross, distance=REGIME_BEYOND_M):
    """Return the regime `distance` metres of path beyond a crossing (or at the end)."""
    j = min(int(np.searchsorted(s, s_cross + distance)), len(s) - 1)
    return str(regime[j])


def forecast(vehicle, atmosphere, state, arms, rho_max=0.0, spin='constant_p_over_v',
             until_altitude=120000.0, dh=1000.0, printed=False, pause=None):
    """
    Forecast the rest of the coast from `state` continuing the mode `arms`.

    state: (t, s, altitude, speed, gamma, roll_rate) (StreamingPredictor.state());
    arms: ((m_n, dm_n/dS), (m_p, dm_p/dS)) (StreamingPredictor.arms()); rho_max: the
    densest air met so far (kg/m^3), for the choice of the physical critical root.
    pause: called between stages and every few RK4 steps (see `propagate`).
    """
    pause = pause or _no_pause
    t0, s0, h0, v0, g0, p0 = state
    path = propagate(vehicle, atmosphere, t0, s0, h0, v0, g0, p0, spin, until_altitude, dh,
                     pause=pause)
    pause()
    c = coefficients_from_state(vehicle, atmosphere, path.s, path.time, path.altitude,
                                path.speed, path.gamma, path.roll_rate)
    pause()
    (m_n, dm_n), (m_p, dm_p) = arms
    if len(path.s) >= 2:
        r = wkb.evaluate(c, m_n + m_p, dm_n + dm_p, motion=False, printed=printed)
        lower, upper = r.lower, r.upper
        regime = np.asarray(wkb.REGIME_NAMES)[r.regime]
        delta_max = float(r.delta_max[-1])
    else:
        upper = np.array([abs(m_n) + abs(m_p)])
        lower = np.array([abs(abs(m_n) - abs(m_p))])
        regime, delta_max = np.array(['convergent']), 0.0
    pause()
    rho_top = max(float(rho_max), float(np.max(c.density)))
    rho_cr = critical.physical_root(c.k, c.D, c.M, c.G, c.T, rho_max=rho_top,
                                    printed=printed)
    rho_cr = np.broadcast_to(rho_cr, c.s.shape)
    crossing = None
    found = first_crossing_log(c.s, c.density, rho_cr) if len(c.s) >= 2 else None
    if found is not None:
        _, i, f = found
        t_cr = float((1.0 - f) * path.time[i] + f * path.time[i + 1])
        crossing = Crossing(
            time=t_cr, time_to_go=t_cr - t0,
            altitude=float((1.0 - f) * path.altitude[i] + f * path.altitude[i + 1]),
            density=float(math.exp((1.0 - f) * math.log(rho_cr[i])
                                   + f * math.log(rho_cr[i + 1]))),
            regime_after=_regime_beyond(regime, c.s, found[0]),
            upward=bool(path.altitude[i + 1] > path.altitude[i]))
    j = int(np.argmax(upper))
    return Forecast(t0=float(t0), path=path, lower=lower, upper=upper, regime=regime,
                    critical_density=np.asarray(rho_cr, dtype=float), delta_max=delta_max,
                    crossing=crossing, peak_upper=float(upper[j]),
                    peak_time=float(path.time[j]), peak_altitude=float(path.altitude[j]))
