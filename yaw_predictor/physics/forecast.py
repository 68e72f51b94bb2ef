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
current modes: |m_n|, |m_p| now (StreamingPredictor.arms) times the growth of each
unit mode along the path -- what wkb.evaluate from xi = m_n + m_p,
dxi/dS = m_n r_n + m_p r_p gives, without re-fitting the arms, and in short pieces
between which a worker thread can hand the GIL over (wkb.evaluate is one ~0.7 ms
block; the test compares the result with predict()). It also finds the first
crossing of the critical density ahead (in ln rho - ln rho_cr, which is nearly
linear in S, so the crossing is located much better than by interpolating rho).
"""

import bisect
from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from . import critical, wkb
from .coefficients import gravity_damping
from .quadrature import cumulative_integral
from .streaming import physical_root_scalar, scalar_atmosphere, ScalarVehicle
from .trajectory import EARTH_RADIUS, G0, MIN_SPEED

SPIN_MODELS = ('constant_p_over_v', 'constant_p')
# The regime just past a critical crossing is decided by a growth rate that is zero
# at the crossing itself: report the one a little further on.
REGIME_BEYOND_M = 3000.0
PAUSE_EVERY = 8   # RK4 steps between calls of `pause` (~0.1 ms of work here)
_TINY = 1e-300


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


def _coefficients(vehicle, atmosphere, path, rho_max, printed, pause, gravity=False):
    """
    Return Eq. 3's coefficients and the critical density along a propagated path.

    Scalar lookups (streaming.ScalarAtmosphere / ScalarVehicle, checked against the
    vectorised models in test_streaming) in a loop that can pause: no long numpy block.
    """
    atm, veh = scalar_atmosphere(atmosphere), _scalar_vehicle(vehicle)
    n = len(path.s)
    rho, k, mach, D, M, T, G = ([0.0] * n for _ in range(7))
    h, v, gam, p = (x.tolist() for x in
                    (path.altitude, path.speed, path.gamma, path.roll_rate))
    gf = veh.g_factor
    for j in range(n):
        if j % PAUSE_EVERY == PAUSE_EVERY - 1:
            pause()
        r, slope, a = atm.at(h[j])
        rho[j], k[j], mach[j] = r, -slope * math.sin(gam[j]), v[j] / a
        D[j], M[j], T[j] = veh.at(mach[j])
        G[j] = p[j] / v[j] * gf
    # One vectorised call (~100 points: microseconds, no pause needed).
    pg = (gravity_damping(path.altitude, path.speed, path.gamma).tolist() if gravity
          else [0.0] * n)
    rho_top = max(rho_max, max(rho))
    rho_cr = [0.0] * n
    for j in range(n):
        if j % (2 * PAUSE_EVERY) == 2 * PAUSE_EVERY - 1:
            pause()
        rho_cr[j] = physical_root_scalar(k[j], D[j], M[j], G[j], T[j], rho_top, printed,
                                         pg[j])
    out = {name: np.array(x) for name, x in (('rho', rho), ('k', k), ('mach', mach),
                                             ('D', D), ('M', M), ('T', T), ('G', G),
                                             ('rho_cr', rho_cr), ('pg', pg))}
    return out


_LAST_VEHICLE = [None, None]


def _scalar_vehicle(vehicle):
    """Return the ScalarVehicle of the vehicle of the last call, or a new one."""
    if _LAST_VEHICLE[0] is not vehicle:
        _LAST_VEHICLE[:] = [vehicle, ScalarVehicle(vehicle)]
    return _LAST_VEHICLE[1]


def _bounds(c, s, arms, branch_sign, printed, pause=_no_pause):
    """
    Continue the two mode arms along the forecast path: (lower, upper, regime).

    |m_n|, |m_p| now, times the growth of each unit mode (wkb module docstring):
    exp(-1/2 Int (rho D + pg) dS) |F|^(-1/4) exp(-+ Int w dS), relative to the first
    point (pg: gravity's share of the damping, 0 unless asked for); the
    regime from d ln(upper)/dS as in wkb.evaluate.
    """
    (m_n, _), (m_p, _) = arms
    if len(s) < 3:
        up = np.full(len(s), abs(m_n) + abs(m_p))
        return (np.full(len(s), abs(abs(m_n) - abs(m_p))), up,
                np.full(len(s), wkb.REGIME_NAMES[0]))
    rho, D, G = c['rho'], c['D'], c['G']
    pg = c['pg']
    dD, dG = np.gradient(D, s, edge_order=2), np.gradient(G, s, edge_order=2)
    dpg = np.gradient(pg, s, edge_order=2)
    re, im = wkb.normal_form_u2(rho, c['k'], D, c['M'], c['T'], G, dD, dG, printed, pg, dpg)
    v, w = wkb.complex_sqrt(re, im)
    sign = branch_sign if branch_sign is not None else (1.0 if G[0] >= 0 else -1.0)
    w = sign * w
    pause()
    rho_d = rho * D + pg   # Re P
    log_f = 0.5 * np.log(np.maximum(re * re + im * im, _TINY * _TINY))
    base = -0.5 * cumulative_integral(rho_d, s) - 0.25 * log_f
    base -= base[0]
    int_w = cumulative_integral(w, s)
    amp_n = abs(m_n) * np.exp(np.minimum(base - int_w, 690.0))
    amp_p = abs(m_p) * np.exp(np.minimum(base + int_w, 690.0))
    upper = amp_n + amp_p
    pause()
    F = re + 1j * im
    F_safe = np.where(np.abs(F) < _TINY, _TINY, F)
    dF = np.gradient(F, s, edge_order=2)
    common = -0.5 * rho_d - np.real(dF / F_safe) / 4.0
    growth = (amp_n * (common - w) + amp_p * (common + w)) / np.maximum(upper, _TINY)
    names = np.asarray(wkb.REGIME_NAMES)
    regime = np.where(re > 0.0, np.where(growth > 0.0, names[1], names[0]), names[2])
    return np.abs(amp_n - amp_p), upper, regime


def forecast(vehicle, atmosphere, state, arms, rho_max=0.0, spin='constant_p_over_v',
             until_altitude=120000.0, dh=1000.0, printed=False, pause=None,
             branch_sign=None, gravity_damping=False):
    """
    Forecast the rest of the coast from `state` continuing the mode `arms`.

    state: (t, s, altitude, speed, gamma, roll_rate) (StreamingPredictor.state());
    arms: ((m_n, dm_n/dS), (m_p, dm_p/dS)) (StreamingPredictor.arms()); rho_max: the
    densest air met so far (kg/m^3), for the choice of the physical critical root;
    branch_sign: the sign of Re u that labels the nutation arm (the predictor's,
    StreamingPredictor.branch_sign; default that of G at the start).
    pause: called between stages and every few steps (a worker thread yields there);
    no single stage holds the interpreter for more than ~0.2 ms.
    gravity_damping: gravity's share of the damping (wkb.py), as the predictor's.
    """
    pause = pause or _no_pause
    t0, s0, h0, v0, g0, p0 = state
    path = propagate(vehicle, atmosphere, t0, s0, h0, v0, g0, p0, spin, until_altitude, dh,
                     pause=pause)
    pause()
    c = _coefficients(vehicle, atmosphere, path, float(rho_max), printed, pause,
                      gravity_damping)
    pause()
    lower, upper, regime = _bounds(c, path.s, arms, branch_sign, printed, pause)
    pause()
    rho_cr = c['rho_cr']
    crossing = None
    found = first_crossing_log(path.s, c['rho'], rho_cr) if len(path.s) >= 2 else None
    if found is not None:
        _, i, f = found
        t_cr = float((1.0 - f) * path.time[i] + f * path.time[i + 1])
        crossing = Crossing(
            time=t_cr, time_to_go=t_cr - t0,
            altitude=float((1.0 - f) * path.altitude[i] + f * path.altitude[i + 1]),
            density=float(math.exp((1.0 - f) * math.log(rho_cr[i])
                                   + f * math.log(rho_cr[i + 1]))),
            regime_after=_regime_beyond(regime, path.s, found[0]),
            upward=bool(path.altitude[i + 1] > path.altitude[i]))
    j = int(np.argmax(upper))
    return Forecast(t0=float(t0), path=path, lower=lower, upper=upper, regime=regime,
                    critical_density=rho_cr,
                    crossing=crossing, peak_upper=float(upper[j]),
                    peak_time=float(path.time[j]), peak_altitude=float(path.altitude[j]))
