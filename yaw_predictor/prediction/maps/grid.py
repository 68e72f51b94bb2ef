# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Stability maps: one or two case parameters swept, the WKB theory over the whole grid.

The paper's point is that a closed form makes parameter studies cheap; this module
evaluates a grid of cases with numpy arrays of shape (cases, points) and no Python
loop per case (only a loop over memory-bounded chunks of cases).

Sweepable parameters (`PARAMETERS`): `roll_rate` (rad/s at the start of the path:
the trajectory's roll_rate or roll_rate0), `gamma_deg` (flight-path angle at the
start), `altitude0` (m), `speed0` (m/s, the speed of a straight path), and the
vehicle's `CM_alpha` (static margin), `CMq_plus_CMalphadot` (damping) and
`CMp_alpha` (Magnus). A swept aero coefficient replaces the case's constant or Mach
table by a constant per grid point (as `Vehicle.with_aero`).

Physics. Every formula of the theory comes from yaw_predictor/theory/kernels.py (`K`):
the atmosphere lookup, Mach tables, Eq. 4, the spin models, gravity's share of the
damping, the coast's right-hand side, the normal form, the modal root, the mode fit,
Eq. 28, the growth rate, the regime rule (G = 0 and M >= 0: non-oscillatory) and the
critical density; this module calls them on arrays, maps_numba.py compiles the same
calls. What is written here is numerical machinery: finite differences, the
end-corrected quadrature, cubic Hermite sampling, RK4 and bisection. Every model a
case file allows (both paths, every spin model, gravity damping, Mach tables, both
atmospheres) is supported; anything else is an InputError naming it.

Paths. Aero coefficients other than CD do not change a point-mass coast, and the roll
rate only scales G, so for those sweeps the case's own path is sampled once and
shared. The straight path is analytic. Sweeps of gamma_deg, altitude0 or speed0 of a
ballistic coast need one coast per distinct start state; they are integrated all at
once by `integrate_coasts`: `kernels.coast_rhs` (time, altitude, speed, gamma; the
time drives the decaying spin model) in the normalised variable sigma = S / L, L a
per-case length, with a fixed-step classical Runge-Kutta (`COAST_STEPS` steps, the
same for every case so one step is one array operation over all cases). The end
(apogee, until_altitude or the minimum speed) is located inside its step by bisection
of the cubic Hermite interpolant; a case whose end falls before sigma = 0.5 (L too
long, too few steps on its path) or beyond sigma = 1 is integrated again with a
better L. The case's `points` samples, evenly spaced in its own S, come from the
cubic Hermite interpolant of the RK4 nodes. test/integration/test_maps.py checks the states and
the end of the path against BallisticCoast (DOP853, rtol 1e-10).

Evaluation (`grid_metrics`). A map only needs reductions of the envelope, so the WKB
solution of `wkb.evaluate` is reduced on the uniform S grid of each case (no phases);
test/integration/test_maps.py asserts that both give the same bounds, delta and regimes, and that
a one-point map equals `predict`. The atmosphere's kernel table is resampled every
10 m (`AtmosphereTable`, exact for US76's 10 m / 100 m nodes and the exponential
model) so that a lookup is index arithmetic rather than a search.

Engines. `evaluate_grid(engine=...)`: 'numba' (the default when numba can be imported)
runs maps_numba.py, the kernels compiled case by case in a few passes over each
case's points, and the coast RK4 one scalar integrator per coast; 'numpy' is this
module's array code, the reference and the fallback. Both give the same columns to
rounding (test/unit/test_maps_numba.py).
"""

from concurrent.futures import ThreadPoolExecutor
import csv
from dataclasses import dataclass, replace
import math
import os
import sys
import time

import numpy as np

from yaw_predictor.errors import InputError
from yaw_predictor.flight.trajectory import BallisticCoast, StraightPath
from yaw_predictor.flight.vehicle import AERO_KEYS
from yaw_predictor.theory import kernels as K

PARAMETERS = {
    'roll_rate': 'roll rate at the start of the path, rad/s',
    'gamma_deg': 'flight-path angle at the start of the path, deg',
    'altitude0': 'altitude at the start of the path, m',
    'speed0': 'speed at the start of the path (straight: the speed), m/s',
    'CM_alpha': 'static moment slope (static margin), 1/rad',
    'CMq_plus_CMalphadot': 'pitch damping, per (q l / V)',
    'CMp_alpha': 'Magnus moment, per (p l / V) per rad',
}
PATH_PARAMETERS = ('gamma_deg', 'altitude0', 'speed0')
AERO_PARAMETERS = ('CM_alpha', 'CMq_plus_CMalphadot', 'CMp_alpha')
TRUST_LIMIT = K.TRUST_LIMIT   # wkb_delta_max above this: "approximation not trusted here"
COAST_STEPS = 256         # RK4 steps per coast (see the module docstring)
CHUNK_POINTS = 40000      # points per evaluation chunk (cases x points), cache sized
NUMBA_CHUNK_POINTS = 1000000   # per kernel launch (numba): progress steps, not memory
ENGINES = ('numba', 'numpy')
COAST_BLOCK = 4096        # coasts integrated together (memory: ~50 MB of nodes)
TABLE_STEP = 10.0         # m, atmosphere table
REGIMES = K.REGIME_NAMES
MAX_CASES = 10**6         # cases in one grid (build_grid refuses more)
BYTES_PER_CASE = 1000     # peak memory a case, rounded up (measured 470 B, 890 with coasts)
C_KD = K.kd_factor(False)   # the derived k D / 2 of the normal form (physics.md: Eq. 24)


@dataclass(frozen=True)
class Sweep:
    """One swept parameter: its name and the values (linspace of START:STOP:N)."""

    name: str
    values: np.ndarray


def _valid_names():
    return ', '.join(PARAMETERS)


def parse_sweep(text):
    """Parse NAME=START:STOP:N into a Sweep; InputError naming the problem."""
    name, sep, rng = str(text).partition('=')
    name = name.strip()
    if not sep:
        raise InputError(f'--sweep {text!r}: expected NAME=START:STOP:N '
                         f'(NAME one of {_valid_names()})')
    if name not in PARAMETERS:
        raise InputError(f'--sweep: unknown parameter {name!r} (valid: {_valid_names()})')
    parts = rng.split(':')
    if len(parts) != 3:
        raise InputError(f'--sweep {name}: expected START:STOP:N, got {rng!r}')
    try:
        start, stop = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f'--sweep {name}: START and STOP must be numbers, '
                         f'got {rng!r}') from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise InputError(f'--sweep {name}: START and STOP must be finite, got {rng!r}')
    try:
        n = int(parts[2])
    except ValueError:
        raise InputError(f'--sweep {name}: N must be an integer, got {parts[2]!r}') from None
    if n < 1:
        raise InputError(f'--sweep {name}: empty range (N = {n}; need N >= 1)')
    _check_cases(f'--sweep {name}: N = {n}', n)
    if n > 1 and start == stop:
        raise InputError(f'--sweep {name}: empty range (START = STOP = {start:g} with '
                         f'N = {n})')
    with np.errstate(over='ignore', invalid='ignore'):   # refused just below
        values = np.linspace(start, stop, n)
    if not np.all(np.isfinite(values)):
        raise InputError(f'--sweep {name}: the range {start:g} to {stop:g} overflows '
                         '(its values are not all finite)')
    return Sweep(name, values)


def _check_cases(what, cases):
    """Refuse a grid of more than MAX_CASES cases, saying the memory it would need."""
    if cases > MAX_CASES:
        raise InputError(f'{what}: {cases:.4g} cases would need about '
                         f'{cases * BYTES_PER_CASE / 1e9:.3g} GB; at most {MAX_CASES} cases '
                         f'(about {MAX_CASES * BYTES_PER_CASE / 1e9:.1f} GB)')


@dataclass
class Grid:
    """The swept parameters over the grid; `values[name]` is flat over the cases."""

    sweeps: tuple
    shape: tuple
    values: dict

    @property
    def size(self):
        return int(np.prod(self.shape))

    def index(self, flat):
        """Grid indices (i,) or (i, j) of flat case number `flat`."""
        return tuple(int(x) for x in np.unravel_index(flat, self.shape))

    def flat(self, index):
        """Flat case number of grid indices (i,) or (i, j); InputError if outside."""
        index = tuple(index)
        if len(index) != len(self.shape):
            raise InputError(f'--exact: expected {len(self.shape)} index(es) for a '
                             f'{len(self.shape)}-D grid, got {index}')
        for i, n in zip(index, self.shape):
            if not 0 <= i < n:
                raise InputError(f'--exact: index {index} outside the grid {self.shape}')
        return int(np.ravel_multi_index(index, self.shape))


def _model(case):
    if isinstance(case.path, StraightPath):
        return 'straight'
    if isinstance(case.path, BallisticCoast):
        return 'ballistic'
    raise InputError(f'map: unsupported path {type(case.path).__name__}')


def build_grid(case, sweeps):
    """Check the sweeps against the case (names, ranges) and lay out the grid."""
    sweeps = tuple(sweeps)
    if not 1 <= len(sweeps) <= 2:
        raise InputError(f'--sweep: give one or two sweeps, got {len(sweeps)}')
    names = [sw.name for sw in sweeps]
    if len(set(names)) != len(names):
        raise InputError(f'--sweep: {names[0]} swept twice')
    model = _model(case)
    _check_cases('--sweep ' + ' x '.join(f'{sw.name} ({len(sw.values)})' for sw in sweeps),
                 math.prod(len(sw.values) for sw in sweeps))
    # The checks of a case file's start (case.check_start_state), on every swept value.
    from yaw_predictor.flight.case import check_start_state
    check_start_state(model, case.until_altitude, {k: f'--sweep {k}' for k in PATH_PARAMETERS},
                      **{sw.name: sw.values for sw in sweeps if sw.name in PATH_PARAMETERS})
    axes = np.meshgrid(*[sw.values for sw in sweeps], indexing='ij')
    return Grid(sweeps=sweeps, shape=axes[0].shape,
                values={sw.name: a.ravel() for sw, a in zip(sweeps, axes)})


@dataclass
class _CaseArrays:
    """Per-case start state and aero overrides, flat over the grid."""

    altitude0: np.ndarray
    speed0: np.ndarray
    gamma0: np.ndarray
    roll_rate0: np.ndarray
    aero: dict


def _case_arrays(case, grid):
    p = case.path
    n = grid.size
    vals = grid.values

    def get(name, default):
        return vals[name].astype(float) if name in vals else np.full(n, float(default))
    gamma = np.radians(vals['gamma_deg']) if 'gamma_deg' in vals else np.full(n, p.gamma0)
    return _CaseArrays(altitude0=get('altitude0', p.altitude0), speed0=get('speed0', p.speed0),
                       gamma0=gamma, roll_rate0=get('roll_rate', p.roll_rate0),
                       aero={k: vals[k] for k in AERO_PARAMETERS if k in vals})


def case_at(case, grid, flat):
    """Return the scalar Case of grid point `flat` (for the exact method and checks)."""
    arr = _case_arrays(case, grid)
    h0, v0 = float(arr.altitude0[flat]), float(arr.speed0[flat])
    gam, p0 = float(arr.gamma0[flat]), float(arr.roll_rate0[flat])
    if _model(case) == 'straight':
        path = StraightPath(h0, v0, gam, p0, case.until_altitude)
    else:
        path = BallisticCoast(case.vehicle, case.atmosphere, h0, v0, gam, p0,
                              spin=case.path.spin, until_altitude=case.until_altitude,
                              roll_decay_time=case.path.roll_decay_time)
    vehicle = case.vehicle
    if arr.aero:
        vehicle = vehicle.with_aero(**{k: float(v[flat]) for k, v in arr.aero.items()})
    label = ', '.join(f'{k}={grid.values[k][flat]:g}' for k in grid.values)
    return replace(case, name=f'{case.name} [{label}]', path=path, vehicle=vehicle)


class AtmosphereTable:
    """
    The atmosphere's kernel table (`atm.table`) resampled on nodes every `step` m.

    Looked up by index arithmetic (`kernels.uniform_cell`, no search) and
    `kernels.atmosphere_in_cell`. The nodes are multiples of `step`, so for US76 (a
    10 m / 100 m linear table on such nodes) and the exponential model (ln rho linear in
    h) the resampled table interpolates to the atmosphere's own values, to rounding.
    """

    def __init__(self, atmosphere, h_min, h_max, step=TABLE_STEP):
        source = getattr(atmosphere, 'table', None)
        if source is None:
            raise InputError(f'map: atmosphere model '
                             f'{getattr(atmosphere, "name", type(atmosphere).__name__)!r} '
                             'has no kernel table (kernels.atmosphere_at); not supported')
        lo = math.floor(h_min / step) * step - step
        hi = math.ceil(h_max / step) * step + step
        h = lo + step * np.arange(int(round((hi - lo) / step)) + 1)
        self.h0, self.step, self.last = lo, step, len(h) - 2
        self.inv_step = 1.0 / step
        i, f = K.table_cell(h, source[0])
        self.table = np.ascontiguousarray(
            np.stack([h] + [K.lerp(source[r], i, f) for r in range(1, 5)]))

    def lookup(self, h):
        """Return (rho, d ln rho/dh, d^2 ln rho/dh^2, speed of sound) at altitudes h."""
        i, f = K.uniform_cell(np.asarray(h, dtype=float), self.h0, self.inv_step,
                              self.last)
        return K.atmosphere_in_cell(self.table, i, f)


def _uniform_derivative(y, h):
    """
    d/dS along the last axis on an even grid of step h (shape (..., 1)).

    Central differences inside, second-order one-sided ends: np.gradient's edge_order=2
    and wkb's _derivative on even steps.
    """
    out = np.empty(np.shape(y), dtype=np.result_type(y, float))
    inv = 0.5 / h
    np.subtract(y[..., 2:], y[..., :-2], out=out[..., 1:-1])
    out[..., 1:-1] *= inv
    out[..., 0] = (-3.0 * y[..., 0] + 4.0 * y[..., 1] - y[..., 2]) * inv[..., 0]
    out[..., -1] = (3.0 * y[..., -1] - 4.0 * y[..., -2] + y[..., -3]) * inv[..., 0]
    return out


@dataclass
class CoastNodes:
    """RK4 nodes of a set of coasts: y, dy/dsigma over sigma = S / L (shape (K+1, 4, m))."""

    length: np.ndarray     # L per coast, m
    y: np.ndarray          # time, altitude, speed, gamma at the nodes
    dy: np.ndarray         # their derivatives in sigma
    s_end: np.ndarray      # end of each coast, m
    end_reason: np.ndarray  # 'apogee', 'until_altitude' or 'min_speed'

    def sample(self, idx, n, with_time=False):
        """
        Return (S, altitude, speed, gamma) at `n` points evenly in S of coasts `idx`.

        with_time: (S, time, altitude, speed, gamma).
        """
        k = self.y.shape[0] - 1
        m = self.y.shape[2]
        nc = self.y.shape[1]
        s = self.s_end[idx, None] * np.linspace(0.0, 1.0, n)
        pos = s * (k / self.length[idx, None])
        j = np.minimum(pos.astype(np.intp), k - 1)
        t = pos - j
        t2, t3 = t * t, t * t * t
        h00, h01 = 1.0 - 3.0 * t2 + 2.0 * t3, 3.0 * t2 - 2.0 * t3
        h10, h11 = (t3 - 2.0 * t2 + t) * (1.0 / k), (t3 - t2) * (1.0 / k)
        flat0 = j * (nc * m) + idx[:, None]
        out = [s]
        for comp in range(0 if with_time else 1, nc):
            f0 = flat0 + comp * m
            f1 = f0 + nc * m
            out.append(h00 * np.take(self.y, f0) + h01 * np.take(self.y, f1)
                       + h10 * np.take(self.dy, f0) + h11 * np.take(self.dy, f1))
        return tuple(out)


def _coast_rhs(y, length, drag, cd, table):
    """d(t, h, V, gamma)/dsigma of the coasts y (kernels.coast_rhs times L)."""
    _, h, v, gam = y
    rho, _, _, a = table.lookup(h)
    return length * np.stack(K.coast_rhs(h, v, gam, rho, K.mach_table(v / a, *cd), drag))


def _hermite(y0, y1, d0, d1, t, dt):
    t2, t3 = t * t, t * t * t
    return ((1 - 3 * t2 + 2 * t3) * y0 + (3 * t2 - 2 * t3) * y1
            + (t3 - 2 * t2 + t) * dt * d0 + (t3 - t2) * dt * d1)


def coast_drag(vehicle):
    """Return A / 2m and (knots, values, count) of CD, for coast_rhs and mach_table."""
    mass_props, (knots, values, counts) = vehicle.pack()
    j = AERO_KEYS.index('CD')
    return (float(K.half_area_per_mass(mass_props)),
            (knots[j].copy(), values[j].copy(), int(counts[j])))


def _integrate_once(vehicle, table, h0, v0, g0, until, length, steps):
    drag, cd = coast_drag(vehicle)
    m = len(h0)
    ys = np.empty((steps + 1, 4, m))
    dys = np.empty((steps + 1, 4, m))
    y = np.stack([np.zeros(m), h0, v0, g0]).astype(float)
    dt = 1.0 / steps
    ys[0] = y
    dys[0] = _coast_rhs(y, length, drag, cd, table)
    end_sigma = np.full(m, np.nan)
    reason = np.full(m, '', dtype=object)
    done = np.zeros(m, dtype=bool)
    with np.errstate(all='ignore'):
        for i in range(steps):
            k1 = dys[i]
            k2 = _coast_rhs(y + 0.5 * dt * k1, length, drag, cd, table)
            k3 = _coast_rhs(y + 0.5 * dt * k2, length, drag, cd, table)
            k4 = _coast_rhs(y + dt * k3, length, drag, cd, table)
            y = y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            # Finished coasts are frozen (their later nodes are never sampled).
            y = np.where(done, ys[i], y)
            ys[i + 1] = y
            dys[i + 1] = _coast_rhs(y, length, drag, cd, table)
            _, h, v, gam = y
            events = ((gam <= 0.0, 3, 0.0, 'apogee'), (h >= until, 1, until, 'until_altitude'),
                      (v <= K.MIN_SPEED, 2, K.MIN_SPEED, 'min_speed'))
            new = np.zeros(m, dtype=bool)
            best = np.full(m, np.inf)
            for hit, comp, level, name in events:
                hit = hit & ~done
                if not np.any(hit):
                    continue
                # Bisection of the Hermite interpolant of the event's component.
                sel = np.nonzero(hit)[0]
                a, b = np.zeros(len(sel)), np.ones(len(sel))
                y0, y1 = ys[i, comp, sel] - level, ys[i + 1, comp, sel] - level
                d0, d1 = dys[i, comp, sel], dys[i + 1, comp, sel]
                up = y1 > y0
                for _ in range(48):
                    mid = 0.5 * (a + b)
                    val = _hermite(y0, y1, d0, d1, mid, dt)
                    below = (val < 0) == up
                    a, b = np.where(below, mid, a), np.where(below, b, mid)
                    sig = (i + 0.5 * (a + b)) * dt
                better = sig < best[sel]
                best[sel[better]] = sig[better]
                reason[sel[better]] = name
                new[sel] = True
            end_sigma[new] = best[new]
            done |= new
            if done.all():
                ys[i + 2:] = ys[i + 1]
                dys[i + 2:] = dys[i + 1]
                break
    return ys, dys, end_sigma, reason


def integrate_coasts(vehicle, table, altitude0, speed0, gamma0, until_altitude,
                     steps=COAST_STEPS, engine=None, workers=None, drags=None):
    """
    Ballistic coasts of BallisticCoast's equations for arrays of start states, at once.

    Returns CoastNodes; see the module docstring for the method. engine: as
    evaluate_grid's (numba: one scalar RK4 per coast on `workers` threads). drags
    (numba only): None, or (3, coasts) per coast: A / 2m, a scale and an offset of the
    vehicle's CD (maps_numba.integrate_once).
    """
    if _resolve_engine(engine) == 'numba':
        from yaw_predictor.prediction.maps import compiled as maps_numba

        def once(*a, todo=None):
            return maps_numba.integrate_once(
                *a, workers=_default_workers(workers),
                drags=None if drags is None else np.asarray(drags)[:, todo])
    elif drags is not None:
        raise InputError('map: per-coast drag needs the numba engine')
    else:
        def once(*a, todo=None):
            return _integrate_once(*a)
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


@dataclass
class _Chunk:
    """Coefficients of a chunk of cases, arrays of shape (m, n) (step: (m, 1))."""

    s: np.ndarray
    step: np.ndarray
    altitude: np.ndarray
    density: np.ndarray
    k: np.ndarray
    D: np.ndarray
    M: np.ndarray
    T: np.ndarray
    G: np.ndarray
    dD_ds: np.ndarray
    dG_ds: np.ndarray
    P_gravity: np.ndarray = None   # gravity's share of Re P (1/m), None: the paper's P
    dPg_ds: np.ndarray = None


def _uniform_cumulative(f, h):
    """
    quadrature.cumulative_integral on an even grid of step h, in closed form.

    The end-corrected trapezoid rule h (f_i + f_i+1)/2 - h^2 (f'_i+1 - f'_i)/12 summed
    from 0 to j telescopes to h (C_j - (f_0 + f_j)/2) - h^2 (f'_j - f'_0)/12, with
    C the running sum of f and f' the same differences (one cumsum, few passes).
    """
    df = _uniform_derivative(f, h)
    out = np.cumsum(f, axis=-1)
    out -= 0.5 * (f + f[..., :1])
    out *= h
    df -= df[..., :1]
    df *= h * h / 12.0
    out -= df
    return out


def _coefficients(vehicle, table, s, step, h, v, gam, roll, gravity=False, aero=None):
    """
    Evaluate the atmosphere, Eq. 4 and gravity's share of Re P at the samples (kernels).

    Arrays broadcast to (m, n): s, h, v, gam, roll (rad/s) per case and sample, step
    (m, 1); aero: {AERO_KEYS name: per-case constants (m,)} replacing the vehicle's.
    """
    rho, slope, _, a = table.lookup(h)
    sg = np.sin(gam)
    mass_props, packed = vehicle.pack()
    coef = list(K.aero_at(v / a, packed))
    for key, values in (aero or {}).items():
        coef[AERO_KEYS.index(key)] = np.asarray(values, dtype=float)[:, None]
    D, M, T = K.eq4_dmt(*coef, mass_props)
    G = K.eq4_g(roll, v, mass_props)
    shape = np.broadcast_shapes(*(np.shape(x) for x in (s, h, v, gam, roll, D, M, T, G)))

    def full(x):
        return np.broadcast_to(np.asarray(x, dtype=float), shape)
    D, G = full(D), full(G)
    pg = dpg = None
    if gravity:
        pg = full(K.gravity_damping(h, v, sg))
        dpg = _uniform_derivative(pg, step)
    return _Chunk(s=full(s), step=step, altitude=full(h), density=full(rho),
                  k=full(K.density_gradient(slope, sg)), D=D, M=full(M), T=full(T), G=G,
                  dD_ds=_uniform_derivative(D, step), dG_ds=_uniform_derivative(G, step),
                  P_gravity=pg, dPg_ds=dpg)


def grid_metrics(c, xi0, dxi0_ds):
    """
    Reduce the WKB motion (fitted at S = 0) of a chunk of cases to the map's columns.

    c: a _Chunk (arrays of shape (m, n), even S steps `c.step`); xi0 (rad) and
    dxi0_ds (rad/m, shape (m,)). The kernels on arrays: the solution of wkb.evaluate
    (test_maps checks it), with the numerical machinery (differences, quadrature) here.
    """
    rho, k, D, M, T, G = c.density, c.k, c.D, c.M, c.T, c.G
    zero = np.zeros(D.shape)
    pg = zero if c.P_gravity is None else c.P_gravity
    dpg = zero if c.dPg_ds is None else c.dPg_ds
    m = D.shape[0]
    re, im = K.normal_form_u2(rho, k, D, M, T, G, c.dD_ds, c.dG_ds, C_KD, pg, dpg)
    sign = K.branch_sign(G[..., :1])   # the rule of every engine: G at the start
    v, w = K.modal_root(re, im, sign)
    re_p = K.damping_re_p(rho, D, pg)
    F = re + 1j * im
    dF = _uniform_derivative(F, c.step)
    delta = K.eq28_delta(F, dF, _uniform_derivative(dF, c.step))
    log_n, log_p = K.mode_log_amplitudes(_uniform_cumulative(re_p, c.step), np.abs(F),
                                         _uniform_cumulative(w, c.step))
    # Fit K0, K1 at the first sample, where the integrals vanish: both unit modes are
    # |F|^(-1/4) there (their common phase only rotates K0, K1).
    r_n, r_p = K.mode_log_derivatives(re_p[:, 0], G[:, 0], F[:, 0], dF[:, 0],
                                      v[:, 0] + 1j * w[:, 0])
    mode0 = np.exp(log_n[:, 0]) + 0j
    K0, K1 = K.fit_two_modes(np.broadcast_to(np.asarray(xi0, complex), (m,)),
                             np.asarray(dxi0_ds, complex), mode0, mode0, r_n, r_p)
    amp_n = K.scaled_amplitude(np.abs(K0)[:, None], log_n)
    amp_p = K.scaled_amplitude(np.abs(K1)[:, None], log_p)
    upper = amp_n + amp_p
    growth = K.growth_rate(amp_n, amp_p, re_p, K.log_rate(F, dF), w)
    regime = K.regime(K.oscillatory(re, G, M), growth).astype(np.int8)
    # Critical density and where the path first crosses it.
    rho_max = np.max(rho, axis=-1, keepdims=True)
    rho_cr = K.physical_critical_density(k, D, M, T, G, rho_max, C_KD, pg)
    alt = c.altitude
    crit = _first_crossing_altitude(rho - rho_cr, alt)
    rows = np.arange(m)
    non_osc = regime == K.REGIME_NON_OSCILLATORY
    any_non = non_osc.any(axis=-1)
    first_non = np.where(any_non, alt[rows, np.argmax(non_osc, axis=-1)], np.nan)
    changes = np.count_nonzero(regime[:, 1:] != regime[:, :-1], axis=-1)
    return {
        'critical_altitude_m': crit,
        'start_upper_rad': upper[:, 0].copy(),
        'peak_upper_rad': upper.max(axis=-1),
        'final_upper_rad': upper[:, -1].copy(),
        'regime_start': regime[:, 0], 'regime_end': regime[:, -1],
        'regime_changes': changes,
        'non_oscillatory_fraction': non_osc.mean(axis=-1),
        'non_oscillatory_altitude_m': first_non,
        'wkb_delta_max': np.abs(delta).max(axis=-1),
        'end_altitude_m': alt[:, -1].copy(),
    }


def _first_crossing_altitude(d, alt):
    """Altitude where d first changes sign along the last axis (critical.first_crossing)."""
    with np.errstate(invalid='ignore'):
        sg = np.sign(d)
    ok = np.isfinite(d)
    ch = ok[:, :-1] & ok[:, 1:] & (sg[:, :-1] != sg[:, 1:]) & (sg[:, :-1] != 0)
    has = ch.any(axis=-1)
    i = np.argmax(ch, axis=-1)
    rows = np.arange(d.shape[0])
    d0, d1 = d[rows, i], d[rows, i + 1]
    with np.errstate(invalid='ignore', divide='ignore'):
        f = d0 / (d0 - d1)
    a0, a1 = alt[rows, i], alt[rows, i + 1]
    return np.where(has, a0 + f * (a1 - a0), np.nan)


@dataclass
class MapResult:
    """Columns over the flat grid (see COLUMNS) and the grid itself."""

    grid: Grid
    columns: dict
    case_name: str
    seconds: float


def regime_overall(start, end, changes):
    """One word per case: the regime, 'A->B' after one change, or 'mixed'."""
    names = np.asarray(REGIMES, dtype=object)
    out = np.where(changes == 0, names[start], names[start] + '->' + names[end])
    return np.where(changes > 1, 'mixed', out).astype(str)


_METRIC_KEYS = ('critical_altitude_m', 'start_upper_rad', 'peak_upper_rad', 'final_upper_rad',
                'regime_start', 'regime_end', 'regime_changes', 'non_oscillatory_fraction',
                'non_oscillatory_altitude_m', 'wkb_delta_max', 'end_altitude_m')


def _straight_or_shared(case, arr, spin, shared, idx, n):
    """Path arrays (s, step, h, v, gamma, roll rate) of cases idx: shared or straight."""
    p0 = arr.roll_rate0[idx, None]
    if shared is not None:
        s, step, h, v, gam, t = shared
        return s, step, h, v, gam, spin.roll_rate(p0, v, case.path.speed0, t)
    h0, v0 = arr.altitude0[idx, None], arr.speed0[idx, None]
    g0 = arr.gamma0[idx, None]
    s = ((case.until_altitude - h0) / np.sin(g0)) * np.linspace(0.0, 1.0, n)
    # StraightPath.state: time s / V at the constant speed.
    return (s, s[:, 1:2] - s[:, 0:1], h0 + s * np.sin(g0), v0, g0,
            spin.roll_rate(p0, v0, v0, s / v0))


def _run_tasks(task, chunks, workers, report):
    """Run task(idx) for each chunk of case indices, on `workers` threads."""
    if workers <= 1 or len(chunks) < 2:
        for idx in chunks:
            task(idx)
            report(len(idx))
        return
    # numpy releases the GIL inside its array loops, so chunks overlap on two cores.
    with ThreadPoolExecutor(max_workers=workers) as ex:
        futures = [(len(idx), ex.submit(task, idx)) for idx in chunks]
        for count, fut in futures:
            fut.result()
            report(count)


def numba_available():
    """Tell whether the numba engine can run here (numba importable)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def default_engine():
    """Return 'numba' when numba can be imported, else 'numpy' (the fallback)."""
    return 'numba' if numba_available() else 'numpy'


def _resolve_engine(engine):
    engine = default_engine() if engine is None else str(engine)
    if engine not in ENGINES:
        raise InputError(f'map: unknown engine {engine!r} (valid: {", ".join(ENGINES)})')
    if engine == 'numba' and not numba_available():
        raise InputError('map: engine numba needs the numba package (see requirements.txt); '
                         'use engine numpy')
    return engine


def _default_workers(workers):
    return min(2, os.cpu_count() or 1) if workers is None else workers


def evaluate_grid(case, sweeps, progress=None, chunk_points=None, workers=None, engine=None):
    """
    Evaluate the WKB theory over the grid of `sweeps` (Sweep objects) for `case`.

    progress(done, total) is called after each chunk (and progress.note(text), if it
    has one, before a first-run compile); chunk_points: points per chunk (default
    CHUNK_POINTS, NUMBA_CHUNK_POINTS for numba); workers: threads (default
    min(2, CPUs)); engine: 'numba' or 'numpy' (default: numba when importable, see
    the module docstring). Returns a MapResult.
    """
    engine = _resolve_engine(engine)
    workers = _default_workers(workers)
    t_start = time.perf_counter()
    grid = build_grid(case, sweeps)
    arr = _case_arrays(case, grid)
    model = _model(case)
    n = case.points
    total = grid.size
    spin = spin_model(case)
    path_swept = any(name in grid.values for name in PATH_PARAMETERS)
    coasts = model == 'ballistic' and path_swept
    table = AtmosphereTable(case.atmosphere, min(0.0, float(arr.altitude0.min())),
                            case.until_altitude)
    cols = {}
    xi0 = case.xi0
    dxi0 = case.xi_rate0 / arr.speed0
    if chunk_points is None:
        chunk_points = NUMBA_CHUNK_POINTS if engine == 'numba' else CHUNK_POINTS
    chunk = max(1, chunk_points // n)
    shared = None
    # Gravity's share of the damping (theory.gravity_damping): coasts only, as predict().
    gravity = bool(case.gravity_damping) and model == 'ballistic'
    if model == 'ballistic' and not path_swept:
        s = np.linspace(0.0, case.path.s_end, n)
        st = case.path.state(s)
        shared = (s[None], np.array([[s[1] - s[0]]]), st.altitude[None], st.speed[None],
                  st.gamma[None], st.time[None])

    def run(idx, path, into):
        s, step, h, v, gam, roll = path
        aero = {k: a[idx] for k, a in arr.aero.items()}
        out = grid_metrics(_coefficients(case.vehicle, table, s, step, h, v, gam, roll,
                                         gravity, aero), xi0, dxi0[idx])
        for key, val in out.items():
            into[key][idx] = val

    # Columns are allocated up front so that worker threads only fill their rows.
    for key in _METRIC_KEYS:
        cols[key] = np.empty(total, dtype=np.int8 if key in ('regime_start', 'regime_end')
                             else np.int32 if key == 'regime_changes' else float)
    done = 0

    def report(count):
        nonlocal done
        done += count
        if progress:
            progress(done, total)

    ev = None
    if engine == 'numba':
        from yaw_predictor.prediction.maps import compiled as maps_numba
        note = getattr(progress, 'note', None)
        if note and maps_numba.needs_compile(('grid', 'coast') if coasts else ('grid',)):
            note('compiling map kernels (first run only)...')
        ev = maps_numba.GridEvaluator(case, arr, table, spin, n, dxi0, total, workers)

    if coasts:
        keys = np.stack([arr.altitude0, arr.speed0, arr.gamma0], axis=1)
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        order = np.argsort(inverse, kind='stable')
        for b0 in range(0, len(uniq), COAST_BLOCK):
            b1 = min(len(uniq), b0 + COAST_BLOCK)
            nodes = integrate_coasts(case.vehicle, table, uniq[b0:b1, 0], uniq[b0:b1, 1],
                                     uniq[b0:b1, 2], case.until_altitude, engine=engine,
                                     workers=workers)
            lo, hi = np.searchsorted(inverse[order], [b0, b1])
            cases = order[lo:hi]
            chunks = [cases[c0:c0 + chunk] for c0 in range(0, len(cases), chunk)]
            if ev is not None:
                for idx in chunks:
                    ev.run(maps_numba.MODE_COAST, idx, inverse[idx] - b0, nodes=nodes)
                    report(len(idx))
                continue

            def task(idx, nodes=nodes, b0=b0):
                s, t, h, v, gam = nodes.sample(inverse[idx] - b0, n, with_time=True)
                step = (s[:, 1] - s[:, 0])[:, None]
                roll = spin.roll_rate(arr.roll_rate0[idx, None], v, arr.speed0[idx, None], t)
                run(idx, (s, step, h, v, gam, roll), cols)
            _run_tasks(task, chunks, workers, report)
    else:
        chunks = [np.arange(c0, min(total, c0 + chunk)) for c0 in range(0, total, chunk)]
        if ev is not None:
            mode, path = maps_numba.MODE_STRAIGHT, None
            if shared is not None:
                _, step, h, v, gam, t = shared
                # Rows: altitude, speed, sin(gamma) (numpy's sin), time.
                path = (np.ascontiguousarray(np.concatenate([h, v, np.sin(gam), t])),
                        float(step[0, 0]))
                mode = maps_numba.MODE_SHARED
            for idx in chunks:
                ev.run(mode, idx, shared=path)
                report(len(idx))
        else:
            def task(idx):
                run(idx, _straight_or_shared(case, arr, spin, shared, idx, n), cols)
            _run_tasks(task, chunks, workers, report)
    if ev is not None:
        cols.update(ev.columns())
    # Relative to |xi0|; for a pure rate disturbance (xi0 = 0), to the bound at S = 0.
    ref = abs(xi0) if xi0 != 0 else cols['start_upper_rad']
    cols['peak_amplification'] = cols['peak_upper_rad'] / ref
    cols['final_amplification'] = cols['final_upper_rad'] / ref
    cols['regime_overall'] = regime_overall(cols['regime_start'], cols['regime_end'],
                                            cols['regime_changes'])
    cols['trusted'] = cols['wkb_delta_max'] <= TRUST_LIMIT
    cols['non_oscillatory'] = cols['non_oscillatory_fraction'] > 0
    return MapResult(grid=grid, columns=cols, case_name=case.name,
                     seconds=time.perf_counter() - t_start)


# --- Outputs: CSV, exact spot checks, plots --------------------------------------

RESULT_COLUMNS = ('critical_altitude_m', 'peak_amplification', 'final_amplification',
                  'regime_start', 'regime_end', 'regime_overall',
                  'non_oscillatory_fraction', 'non_oscillatory',
                  'non_oscillatory_altitude_m', 'wkb_delta_max', 'trusted',
                  'end_altitude_m')


def _cell(x):
    if isinstance(x, (bool, np.bool_)):
        return '1' if x else '0'
    if isinstance(x, (str, np.str_)):
        return str(x)
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    return '' if math.isnan(x) else f'{x:.10g}'


def table_columns(result):
    """Return (header, columns) of map.csv: indices, swept values, RESULT_COLUMNS."""
    grid, cols = result.grid, result.columns
    idx = np.unravel_index(np.arange(grid.size), grid.shape)
    names = ('i', 'j')[:len(grid.shape)]
    header = list(names) + [sw.name for sw in grid.sweeps] + list(RESULT_COLUMNS)
    data = list(idx) + [grid.values[sw.name] for sw in grid.sweeps]
    names = np.asarray(REGIMES)
    data += [names[cols[k]] if k in ('regime_start', 'regime_end') else cols[k]
             for k in RESULT_COLUMNS]
    return header, data


def write_map_csv(path, result):
    """Write map.csv: one row per grid point (see docs/maps.md for the columns)."""
    header, data = table_columns(result)
    with open(path, 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in zip(*data):
            w.writerow([_cell(x) for x in row])


EXACT_COLUMNS = ('wkb_peak_amplification', 'exact_peak_amplification', 'peak_rel_diff',
                 'wkb_final_amplification', 'exact_final_amplification', 'final_rel_diff',
                 'wkb_delta_max', 'trusted', 'exact_seconds')


def exact_spot_checks(case, result, indices):
    """
    Solve chosen grid points with the numerical reference (predict's 'exact' method).

    indices: grid index tuples. Returns a list of row dicts (grid indices, swept values,
    the grid's WKB amplifications beside the exact ones and their relative difference).
    """
    from yaw_predictor.prediction.batch import predict

    rows = []
    for index in indices:
        flat = result.grid.flat(index)
        ci = case_at(case, result.grid, flat)
        t0 = time.perf_counter()
        _, summary = predict(ci, method='exact')
        secs = time.perf_counter() - t0
        ref = abs(ci.xi0) if ci.xi0 != 0 else None
        if ref is None:
            ref = result.columns['start_upper_rad'][flat]
        row = {n: i for n, i in zip(('i', 'j'), index)}
        row.update({k: result.grid.values[k][flat] for k in result.grid.values})
        wp = result.columns['peak_amplification'][flat]
        wf = result.columns['final_amplification'][flat]
        ep, ef = summary['peak_upper_rad'] / ref, summary['final_upper_rad'] / ref
        row.update(wkb_peak_amplification=wp, exact_peak_amplification=ep,
                   peak_rel_diff=wp / ep - 1.0, wkb_final_amplification=wf,
                   exact_final_amplification=ef, final_rel_diff=wf / ef - 1.0,
                   wkb_delta_max=result.columns['wkb_delta_max'][flat],
                   trusted=bool(result.columns['trusted'][flat]), exact_seconds=secs)
        rows.append(row)
    return rows


def write_rows_csv(path, rows):
    """Write a list of row dicts (same keys) as CSV."""
    if not rows:
        return
    with open(path, 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(list(rows[0]))
        for r in rows:
            w.writerow([_cell(v) for v in r.values()])


def parse_index(text, ndim):
    """Parse '--exact I,J' (or 'I' for a 1-D grid) into a tuple of ints."""
    try:
        index = tuple(int(x) for x in str(text).split(','))
    except ValueError:
        raise InputError(f'--exact {text!r}: expected grid indices like 3,4') from None
    if len(index) != ndim:
        raise InputError(f'--exact {text!r}: expected {ndim} index(es) for this grid')
    return index


def stderr_progress(prefix='yaw-predictor map', stream=None, every=0.1):
    """
    Return a progress(done, total) callback printing each `every` of the grid.

    Its `note(text)` prints one line with the same prefix (the first-run compile).
    """
    stream = stream or sys.stderr
    state = {'next': every, 't0': time.perf_counter()}

    def progress(done, total):
        frac = done / total
        if frac + 1e-12 >= state['next'] or done == total:
            el = time.perf_counter() - state['t0']
            print(f'{prefix}: {done}/{total} cases ({100 * frac:.0f} %), {el:.1f} s',
                  file=stream, flush=True)
            state['next'] = (math.floor(frac / every + 1e-9) + 1) * every

    def note(text):
        print(f'{prefix}: {text}', file=stream, flush=True)
    progress.note = note
    return progress
