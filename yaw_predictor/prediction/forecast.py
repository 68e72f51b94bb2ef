# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Forecast of the rest of the coast from the current state, and the bounds along it.

`propagate` flies the point-mass coast of `trajectory.BallisticCoast` (kernels.coast_rhs:
drag with the vehicle's CD over Mach, inverse-square gravity over a spherical
non-rotating earth, S as the independent variable) from a state, with theory/coast.py's
classical RK4, the maps' integrator: BallisticCoast's solve_ivp is far too slow to
refresh at 10 Hz. Steps are chosen so that the altitude changes by about `dh` per step
(S-steps dh / |sin gamma|, capped at `ds_max`), ~100-300 points to apogee; the end
(apogee, ceiling, ground, minimum speed) is located in its step by coast.locate_end and
the step re-taken to it. test/unit/test_streaming.py checks it against BallisticCoast.

`forecast` evaluates the WKB bounds along the propagated path on the batch engine
(wkb_compiled.evaluate_path), continuing the current modes without re-fitting them:
m_n, m_p now (StreamingPredictor.arms, labelled by the predictor's branch sign) times
each unit mode's growth along the path, plus the forced response from now where the
model carries it (the test compares the result with predict()). It also finds the
first crossing of the critical density ahead (in ln rho - ln rho_cr, which is nearly
linear in S, so the crossing is located much better than by interpolating rho).

Every formula is a call of theory/kernels.py. The propagation is one numba-compiled
function and the bounds the batch engine's stages (nogil: a worker thread leaves the
interpreter to the node while they run); without numba the same source runs as Python.
"""

import bisect
from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from yaw_predictor.flight.trajectory import PathState
from yaw_predictor.flight.vehicle import AERO_KEYS
from yaw_predictor.theory import coast, critical, wkb_compiled
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory.jit import njit, note_compile

_compiled = njit(nogil=True)

# Every model of the case schema; 'decaying' also needs roll_decay_time (s).
ALL_SPIN_MODELS = K.SPIN_MODELS
# The regime just past a critical crossing is decided by a growth rate that is zero
# at the crossing itself: report the one a little further on.
REGIME_BEYOND_M = 3000.0
# The coast's end reasons (their kernels codes), and the forecast's own last: out of points.
END_REASONS = K.COAST_END_REASONS + ('max_points',)
_APOGEE, _UNTIL, _GROUND, _MIN_SPEED = (K.COAST_APOGEE, K.COAST_UNTIL_ALTITUDE,
                                        K.COAST_GROUND, K.COAST_MIN_SPEED)
_MAX_POINTS = len(K.COAST_END_REASONS)
_CD = AERO_KEYS.index('CD')


@dataclass
class PropagatedPath(PathState):
    """PathState arrays over the forecast points (s, time continue the caller's values)."""

    end_reason: str = ''


# Helpers compiled as functions of their own, not inlined into their callers: each
# inlined copy of a body costs compile time.
_stage = K.register_jitable

# The forced response rises steeply before apogee (Omega = g cos(gamma) / V^2 grows as
# V falls, the restoring rate falls with rho V^2): besides `dh` of altitude, a step
# turns the velocity by at most TURN_STEP rad and changes ln V by at most LNV_STEP, the
# variables in which the forcing is smooth, so the points follow it.
TURN_STEP = 0.01
LNV_STEP = 0.02


@_stage
def _step_length(y, k, dh, ds_max):
    """Return the S-step from y = (t, h, V, gamma), rates k: dh, TURN_STEP, LNV_STEP, ds_max."""
    _, h, v, gam = y
    dv, dgam = k[2], k[3]
    ds = min(ds_max, dh / max(abs(np.sin(gam)), 0.05))
    turn = abs(K.path_turn_rate(dgam, h, np.cos(gam)))
    if turn * ds > TURN_STEP:
        ds = TURN_STEP / turn
    if abs(dv) * ds > LNV_STEP * v:
        ds = LNV_STEP * v / abs(dv)
    return ds


@_compiled
def _propagate(t0, s0, h0, v0, gam0, until, dh, ds_max, max_points, table, knots, values,
               counts, drag):
    """Return (n, end reason code, s, rows of (t, h, V, gamma)); n entries are the path."""
    s_out = np.empty(max_points + 2)
    y_out = np.empty((max_points + 2, 4))
    climbing = gam0 > 0.0
    ends = (_APOGEE, _UNTIL, _MIN_SPEED) if climbing else (_GROUND, _MIN_SPEED, _MIN_SPEED)
    tabp = coast.table_params(table)
    cd = (knots[_CD], values[_CD], counts[_CD], 1.0, 0.0)   # the vehicle's CD itself
    y, s = (t0, h0, v0, gam0), s0
    s_out[0] = s
    y_out[0, 0], y_out[0, 1], y_out[0, 2], y_out[0, 3] = y
    n = 1
    if climbing and h0 >= until:
        return n, _UNTIL, s_out, y_out
    # The rates at the start as a step of length 0 (the same floats as coast.rates): the
    # step is then the right-hand side's one inlined copy (each costs compile time).
    k = coast.rk4_step(y, (0.0, 0.0, 0.0, 0.0), 0.0, 1.0, drag, cd, table, tabp)[1]
    for _ in range(max_points):
        ds = _step_length(y, k, dh, ds_max)
        y1, k1 = coast.rk4_step(y, k, ds, 1.0, drag, cd, table, tabp)
        hit, f = coast.locate_end(ends, y, y1, k, k1, ds, until)
        if hit >= 0:
            ds *= f
            y1, _ = coast.rk4_step(y, k, ds, 1.0, drag, cd, table, tabp)
            s_out[n] = s + ds
            y_out[n, 0], y_out[n, 1], y_out[n, 2], y_out[n, 3] = y1
            return n + 1, hit, s_out, y_out
        s += ds
        y, k = y1, k1
        s_out[n] = s
        y_out[n, 0], y_out[n, 1], y_out[n, 2], y_out[n, 3] = y
        n += 1
    return n, _MAX_POINTS, s_out, y_out


def _spin_code(spin, roll_decay_time):
    """Return (kernels spin code, decay time) or raise ValueError naming the model."""
    if spin not in ALL_SPIN_MODELS:
        raise ValueError(f'spin: {spin!r} is not one of {", ".join(ALL_SPIN_MODELS)}')
    if spin != 'decaying':
        return K.SPIN_MODELS.index(spin), 1.0
    if roll_decay_time is None or not math.isfinite(roll_decay_time) \
            or not roll_decay_time > 0:
        raise ValueError("spin 'decaying': roll_decay_time must be a positive time in s, "
                         f'got {roll_decay_time!r}')
    return K.SPIN_DECAYING, float(roll_decay_time)


def _tables(vehicle, atmosphere):
    """Return (atmosphere table, mass_props, knots, values, counts, A / 2m) for kernels."""
    table = getattr(atmosphere, 'table', None)
    if table is None:
        raise ValueError(f'atmosphere: {type(atmosphere).__name__} has no kernels table '
                         '(an atmosphere of physics/atmosphere.py is needed)')
    mass_props, (knots, values, counts) = vehicle.pack()
    return (np.ascontiguousarray(table, dtype=float), mass_props, knots, values, counts,
            float(vehicle.reference_area / (2.0 * vehicle.mass)))


def propagate(vehicle, atmosphere, t0, s0, altitude0, speed0, gamma0, roll_rate0,
              spin='constant_p_over_v', until_altitude=120000.0, dh=1000.0, ds_max=5000.0,
              max_points=2000, pause=None, roll_decay_time=None):
    """
    Fly the coast from (t0, s0, altitude0, speed0, gamma0) to its end; PropagatedPath.

    End: apogee (gamma = 0, when climbing), `until_altitude` (climbing), the ground
    (h = 0, when descending), the speed MIN_SPEED, or `max_points` steps ('max_points').
    The roll rate follows `spin` (kernels.roll_rate): p/V held ('constant_p_over_v'), p
    held ('constant_p'), or p decaying as exp(-(t - t0) / roll_decay_time) ('decaying').
    pause: accepted for compatibility; the compiled propagation does not hold the GIL.
    """
    code, decay = _spin_code(spin, roll_decay_time)
    if not speed0 > 0:
        raise ValueError('speed0 must be positive')
    return _path(vehicle, atmosphere, _tables(vehicle, atmosphere), code, decay, t0, s0,
                 altitude0, speed0, gamma0, roll_rate0, until_altitude, dh, ds_max,
                 max_points)


def _path(vehicle, atmosphere, tables, code, decay, t0, s0, altitude0, speed0, gamma0,
          roll_rate0, until_altitude, dh, ds_max, max_points):
    table, _, knots, values, counts, drag = tables
    n, reason, s, y = _propagate(float(t0), float(s0), float(altitude0), float(speed0),
                                 float(gamma0), float(until_altitude), float(dh),
                                 float(ds_max), int(max_points), table, knots, values,
                                 counts, drag)
    y = y[:n]
    t, v = y[:, 0].copy(), y[:, 2].copy()
    p = K.roll_rate(code, float(roll_rate0), v, float(speed0), t - float(t0), decay)
    return PropagatedPath(s=s[:n].copy(), time=t, altitude=y[:, 1].copy(), speed=v,
                          gamma=y[:, 3].copy(), roll_rate=p * np.ones_like(v),
                          end_reason=END_REASONS[reason])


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
    forced: Optional[np.ndarray] = None   # rad, the path-curvature share of upper (or None)
    # Where the bound lies beyond the linear theory: the modes fail (forced_flag) or the
    # motion is not oscillatory.
    beyond_theory: Optional[np.ndarray] = None
    lower_conf: Optional[np.ndarray] = None   # rad, bounds at a confidence (predict.confidence)
    upper_conf: Optional[np.ndarray] = None

    def __post_init__(self):
        self._times = self.path.time.tolist()
        self._suffix_max = np.maximum.accumulate(self.upper[::-1])[::-1].tolist()

    @property
    def time_to_go(self):
        return self.path.time - self.t0

    @property
    def peak_beyond_theory(self):
        """Tell whether the forecast's peak lies beyond the linear theory."""
        return self.peak_beyond_after(-math.inf)

    def peak_beyond_after(self, t):
        """Tell whether the largest upper bound at times >= t lies beyond the theory."""
        if self.beyond_theory is None or not len(self.upper):
            return False
        i = min(bisect.bisect_left(self._times, t), len(self.upper) - 1)
        return bool(self.beyond_theory[i + int(np.argmax(self.upper[i:]))])

    def theory_stops(self):
        """Return (time, altitude) of the first forecast point beyond the theory, or None."""
        if self.beyond_theory is None or not self.beyond_theory.any():
            return None
        i = int(np.argmax(self.beyond_theory))
        return float(self.path.time[i]), float(self.path.altitude[i])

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


def _regime_beyond(regime, s, s_cross, distance=REGIME_BEYOND_M):
    """Return the regime `distance` metres of path beyond a crossing (or at the end)."""
    j = min(int(np.searchsorted(s, s_cross + distance)), len(s) - 1)
    return str(regime[j])


def forecast(vehicle, atmosphere, state, arms, rho_max=0.0, spin='constant_p_over_v',
             until_altitude=120000.0, dh=1000.0, printed=False, pause=None,
             branch_sign=None, gravity_damping=False, roll_decay_time=None,
             path_curvature=True, delta_max=0.0, forced0=None):
    """
    Forecast the rest of the coast from `state` continuing the mode `arms`.

    state: (t, s, altitude, speed, gamma, roll_rate) (StreamingPredictor.state());
    arms: ((m_n, dm_n/dS), (m_p, dm_p/dS)) (StreamingPredictor.arms()); rho_max: the
    densest air met so far (kg/m^3), for the choice of the physical critical root;
    branch_sign: the sign of Re u that labels the nutation arm (the predictor's,
    StreamingPredictor.branch_sign; default that of G at the start).
    spin, roll_decay_time: the roll rate ahead, as in `propagate`.
    pause: called between the propagation and the bounds (the compiled parts of both
    run without the GIL); kept for the callers that pass it.
    gravity_damping: gravity's share of the damping (wkb.py), as the predictor's.
    path_curvature: with gravity_damping, the path's curvature as a forcing
    (docs/curvature.md; Forecast.forced); False: the free motion alone.
    delta_max: Eq. 28's running max of the flight so far (StreamingPredictor's):
    above TRUST_LIMIT the forced response ahead is the numerical one throughout.
    forced0: the forced response now, (xi_f, xi_f') (rad, rad/m;
    StreamingPredictor.forced_state()), continued beside the free arms on the forecast
    path's own modes; None: from rest now.
    """
    pause = pause or _no_pause
    code, decay = _spin_code(spin, roll_decay_time)
    note_compile('the forecast', _propagate)
    t0, s0, h0, v0, g0, p0 = state
    if not v0 > 0:
        raise ValueError('speed0 must be positive')
    tables = _tables(vehicle, atmosphere)
    path = _path(vehicle, atmosphere, tables, code, decay, t0, s0, h0, v0, g0, p0,
                 until_altitude, dh, 5000.0, 2000)
    pause()
    (m_n, _), (m_p, _) = arms
    n = len(path.s)
    forced = None
    flag = np.zeros(n, dtype=bool)
    if n < 3:
        # At the coast's end already: the arms as they are, no crossing ahead.
        lower, upper = np.full(n, abs(abs(m_n) - abs(m_p))), np.full(n, abs(m_n) + abs(m_p))
        codes, rho, rho_cr = np.zeros(n, dtype=np.intp), np.full(n, np.nan), np.full(n, np.nan)
    else:
        # The batch engine along the path, continuing the arms (and the forced response
        # the path's curvature adds, docs/curvature.md, bounded as predict() does).
        carry = bool(gravity_damping and path_curvature)
        with np.errstate(all='ignore'):
            cols, _, _ = wkb_compiled.evaluate_path(
                path, atmosphere, vehicle, K.kd_factor(printed), bool(gravity_damping),
                complex(m_n), complex(m_p), motion=False, forced=carry,
                start=forced0 if carry else None, delta_max0=float(delta_max), arms=True,
                sign=None if branch_sign is None else float(branch_sign),
                rho_max=float(rho_max))
        lower, upper = cols['lower'], cols['upper']
        codes, rho, rho_cr = (cols['regime'].astype(np.intp), cols['density'],
                              cols['critical_density'])
        if carry:
            forced, flag = cols['forced'], cols['forced_flag'].astype(bool)
    regime = np.asarray(K.REGIME_NAMES)[codes]
    crossing = None
    found = first_crossing_log(path.s, rho, rho_cr) if len(path.s) >= 2 else None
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
                    peak_time=float(path.time[j]), peak_altitude=float(path.altitude[j]),
                    forced=forced, beyond_theory=flag | (regime == K.REGIME_NAMES[2]))


def warm_up(vehicle, atmosphere):
    """
    Compile (or load from the cache) the forecast's stages with one small forecast.

    The node calls it before it starts: on a machine's first run the compile takes
    seconds, which a flight in progress cannot wait for.
    """
    forecast(vehicle, atmosphere, (0.0, 0.0, 10000.0, 1000.0, 1.3, 10.0),
             ((1e-3 + 0j, 0j), (1e-3 + 0j, 0j)), until_altitude=20000.0,
             gravity_damping=True)   # with the path-curvature forcing's stages too


def _no_pause():
    pass
