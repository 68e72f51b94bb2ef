# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The WKB prediction kept up to date sample by sample along the flown path.

`StreamingPredictor.update(t, altitude, vx, vy, vz, roll_rate)` advances the path by
one fused sample and returns an `Estimate` (bounds, modal rates, WKB error, regime,
critical density, pitch frequency); it is the incremental form of `wkb.evaluate`
and reproduces it on the same flight (test/test_streaming.py). No rclpy here: the
node (yaw_predictor.node) and replay tools feed it.

Per sample, with V = |v| and gamma = asin(v_up / V):

- S by the trapezoid rule on V over t; rho, d ln rho/dh and the speed of sound at
  the altitude; k = -(d ln rho/dh) sin(gamma); Mach = V / a; D, M, T (Eq. 4) at the
  Mach number, G = (p / V)(Ix / I).
- u^2 = F from `wkb.normal_form_u2` (the corrected k D / 2), with dD/dS and dG/dS
  from `Knots` (below); u on the branch sign(Re u) = sign(G) of the first sample
  (fixed for the flight so that the nutation and precession labels never swap).
- The running integrals Int rho D dS, Int G dS, Int u dS by the trapezoid rule.
- The two unit modes xi_n, xi_p (wkb module docstring) from those integrals; the
  bounds | |K0 xi_n| -+ |K1 xi_p| |.
- dF/dS, for the regime and the mode log-derivatives, by the chain rule through
  rho (rho' = -k rho) and the coefficients (their S-derivatives from `Knots`): no
  differencing of the newest, noisiest samples.

Knots. Differences of raw samples at 1 kHz would be dominated by sensor noise, so
dD/dS, dM/dS, dT/dS, dG/dS are taken between block means of the samples over at
least `derivative_spacing` metres of path: first order between two knots, then second
order (uneven steps) over the last three. The WKB error of Eq. 28 is its local form
(wkb.local_delta, as the offline replay uses): rho' and rho'' from k and dk/dS of the
atmosphere model and the coast's gravity turn, so no sample is differenced; its
running maximum is reported (physics.md: the error is carried forward).

Mode amplitudes. K0, K1 come from the configured initial disturbance at the first
sample (as `wkb.evaluate` with fit_index 0), either as a yaw angle and yaw rate or
as a yaw angle split into nutation and precession arms in phase; or they are fitted
by least squares to measured yaw (`measure`) over a short window: with two samples
that is the value-and-rate fit, with more it averages the sensor noise.

Regimes and limits, all finite (nothing here returns NaN):
- descent (gamma < 0): k < 0, the density grows along S; the formulas hold as they
  are (the k D / 2 term changes sign), the damping grows and a critical density is
  normally absent (its physical root is negative);
- near-horizontal flight (k -> 0): the k D / 2 term vanishes, nothing is singular;
- vacuum (rho -> 0): u^2 -> G^2/4 (+ i G'/2), the nutation rate tends to G and the
  precession rate to 0 (Eq. 42), the amplitudes freeze;
- non-oscillatory (Re u^2 <= 0, e.g. a statically unstable body, or a non-spinning
  body in vacuum where u -> 0): flagged, `oscillatory` False and regime
  'non-oscillatory'; |F| is floored so that the numbers stay finite, but the bounds
  then mean nothing and the node says so.
"""

from array import array
import bisect
import cmath
from collections import Counter, deque
import math
from typing import NamedTuple, Optional
import weakref

import numpy as np

from . import critical, wkb
from .atmosphere import ExponentialAtmosphere
from .trajectory import EARTH_RADIUS, G0, MIN_SPEED

REGIME_NAMES = wkb.REGIME_NAMES
HISTORY_SPACING_M = 100.0     # path kept for re-building the state with a new vehicle
MAX_MEASURE_OFFSET_S = 0.1    # a measured yaw this far from the newest sample is refused
_TINY = 1e-300


class ScalarAtmosphere:
    """
    Scalar lookups (density, d ln rho/dh, speed of sound) of an atmosphere.

    The vectorised models cost microseconds per scalar call; this samples any model
    once on a 10 m grid from -5 km to 1000 km and interpolates linearly (the US76
    model's own table has 10 m / 100 m steps, so it is reproduced exactly); the
    exponential model is evaluated in closed form.
    """

    STEP = 10.0
    FLOOR = -5000.0
    TOP = 1.0e6

    def __init__(self, atmosphere):
        self.atmosphere = atmosphere
        if isinstance(atmosphere, ExponentialAtmosphere):
            self._exp = (atmosphere.rho0, atmosphere.scale_height, atmosphere.sound_speed)
            return
        self._exp = None
        h = np.arange(self.FLOOR, self.TOP + 0.5 * self.STEP, self.STEP)
        self._n = len(h)
        self._ln = array('d', np.log(np.maximum(atmosphere.density(h), _TINY)))
        self._slope = array('d', atmosphere.log_density_slope(h))
        self._a = array('d', atmosphere.speed_of_sound(h))
        curv = getattr(atmosphere, 'log_density_curvature', None)
        self._curv = array('d', curv(h) if curv is not None
                           else np.gradient(np.asarray(self._slope), h))

    def _cell(self, h):
        """Return (i, f): h lies a fraction f from grid point i towards i + 1 (clamped)."""
        x = (h - self.FLOOR) / self.STEP
        if x <= 0.0:
            return 0, 0.0
        if x >= self._n - 1:
            return self._n - 2, 1.0
        i = int(x)
        return i, x - i

    def at(self, h):
        """Return (density kg/m^3, d ln rho/dh 1/m, speed of sound m/s) at h (m)."""
        if self._exp is not None:
            rho0, scale, a = self._exp
            return rho0 * math.exp(-h / scale), -1.0 / scale, a
        i, f = self._cell(h)
        ln, sl, a = self._ln, self._slope, self._a
        return (math.exp(ln[i] + f * (ln[i + 1] - ln[i])), sl[i] + f * (sl[i + 1] - sl[i]),
                a[i] + f * (a[i + 1] - a[i]))

    def curvature(self, h):
        """Return d^2(ln rho)/dh^2 (1/m^2) at h (m)."""
        if self._exp is not None:
            return 0.0
        i, f = self._cell(h)
        c = self._curv
        return c[i] + f * (c[i + 1] - c[i])

    def density_sound(self, h):
        """Return (density kg/m^3, speed of sound m/s) at h (m)."""
        if self._exp is not None:
            rho0, scale, a = self._exp
            return rho0 * math.exp(-h / scale), a
        i, f = self._cell(h)
        ln, a = self._ln, self._a
        return math.exp(ln[i] + f * (ln[i + 1] - ln[i])), a[i] + f * (a[i + 1] - a[i])


_ATM_CACHE = weakref.WeakKeyDictionary()


def scalar_atmosphere(atmosphere):
    """Return the (cached) ScalarAtmosphere of an atmosphere object."""
    try:
        return _ATM_CACHE[atmosphere]
    except KeyError:
        pass
    except TypeError:  # not weak-referenceable: no caching
        return ScalarAtmosphere(atmosphere)
    out = _ATM_CACHE[atmosphere] = ScalarAtmosphere(atmosphere)
    return out


class ScalarVehicle:
    """
    Scalar D, M, T of Eq. 4 over Mach, and the factor Ix / I of G = (p / V) Ix / I.

    Every aero coefficient is linear between its own Mach knots and constant outside
    them, and D, M, T are linear combinations of coefficients: so they are linear
    between the knots of all the tables together. They are tabulated there once
    from `Vehicle.parameters` itself (no second copy of Eq. 4), and interpolated.
    """

    def __init__(self, vehicle):
        self.vehicle = vehicle
        knots = sorted({float(m) for c in vehicle.aero.values() if not c.is_constant
                        for m in c.mach})
        if not knots:
            knots = [1.0]
        par = vehicle.parameters(np.asarray(knots), 1.0, 1.0)
        shape = (len(knots),)
        self._mach = knots
        self._D = [float(x) for x in np.broadcast_to(par.D, shape)]
        self._M = [float(x) for x in np.broadcast_to(par.M, shape)]
        self._T = [float(x) for x in np.broadcast_to(par.T, shape)]
        self.g_factor = float(vehicle.parameters(1.0, 1.0, 1.0).G)
        self._last = (None, None)

    def at(self, mach):
        """Return (D, M, T) at a Mach number (m^2/kg, m/kg, m^2/kg)."""
        if mach == self._last[0]:
            return self._last[1]
        ms = self._mach
        i = bisect.bisect_right(ms, mach)
        if i == 0:
            out = self._D[0], self._M[0], self._T[0]
        elif i == len(ms):
            out = self._D[-1], self._M[-1], self._T[-1]
        else:
            f = (mach - ms[i - 1]) / (ms[i] - ms[i - 1])
            D, M, T = self._D, self._M, self._T
            out = (D[i - 1] + f * (D[i] - D[i - 1]), M[i - 1] + f * (M[i] - M[i - 1]),
                   T[i - 1] + f * (T[i] - T[i - 1]))
        self._last = (mach, out)
        return out


def physical_root_scalar(k, D, M, G=0.0, T=0.0, rho_max=math.inf, printed=False, pg=0.0):
    """
    Return `critical.physical_root` for scalars (kg/m^3, NaN for none), ~50x cheaper.

    Same quadratic (`critical.quadratic_coefficients`), same cancellation-free roots,
    the same Newton polish when pg != 0 and the same choice of the physical root;
    test/test_streaming.py and test_gravity_damping.py check the two.
    """
    a2, a1, a0 = critical.quadratic_coefficients(k, D, M, G, printed, pg)
    cands = []
    if a2 == 0.0:
        if a1 != 0.0:
            cands.append(-a0 / a1)
    else:
        disc = a1 * a1 - 4.0 * a2 * a0
        if disc >= 0.0:
            q = -0.5 * (a1 + math.copysign(math.sqrt(disc), a1 if a1 != 0.0 else 1.0))
            cands.append(q / a2)
            if q != 0.0:
                cands.append(a0 / q)
    if pg and cands:
        b0 = -0.5 * pg * G * G
        cands = [float(critical._polish(r, a2, a1, a0, b0)) if math.isfinite(r) else r
                 for r in cands]
    best = math.nan
    for r in cands:
        if math.isfinite(r) and 0.0 < r <= rho_max:
            re, _ = wkb.normal_form_u2(r, k, D, M, T, G, printed=printed, pg=pg)
            if re > 0.0 and not best >= r:
                best = r
    return best


def _local_delta(rho, k, dk, D, M, T, G, printed=False):
    """Scalar wkb.local_delta (complex Eq. 28 from the local state), in pure Python."""
    F, F1, F2 = wkb.local_delta_terms(rho, k, dk, D, M, T, G, printed)
    if abs(F) < 1e-60:
        F = 1e-60
    try:
        return 5.0 * F1 * F1 / (16.0 * F ** 3) - F2 / (4.0 * F * F)
    except OverflowError:
        return complex(1e300)


class Knots:
    """
    Block means of the samples over >= `spacing` m of path, and derivatives from them.

    Keeps the last three knots (S, F, D, M, T, G, pg). dD/dS, dM/dS, dT/dS, dG/dS, dpg/dS:
    first
    order from two knots, second-order backward differences (uneven steps) at the
    newest knot from three; F', F'' and Eq. 28's delta at the middle knot of three.
    """

    def __init__(self, spacing):
        self.spacing = float(spacing)
        self.knots = deque(maxlen=3)
        self.dD = self.dM = self.dT = self.dG = self.dPg = 0.0
        self.delta = None   # complex Eq. 28 at the middle knot, None until 3 knots
        self._reset_block()

    def _reset_block(self):
        self._n = 0
        self._s0 = None
        self._sum = [0.0, 0j, 0.0, 0.0, 0.0, 0.0, 0.0]

    def add(self, s, F, D, M, T, G, pg=0.0):
        """Add a sample; return True when it closed a knot."""
        if self._s0 is None:
            self._s0 = s
        acc = self._sum
        acc[0] += s
        acc[1] += F
        acc[2] += D
        acc[3] += M
        acc[4] += T
        acc[5] += G
        acc[6] += pg
        self._n += 1
        if s - self._s0 < self.spacing:
            return False
        n = self._n
        self.knots.append(tuple(x / n for x in acc))
        self._reset_block()
        self._derive()
        return True

    def _derive(self):
        kn = self.knots
        if len(kn) < 2:
            return
        if len(kn) == 2:
            (s0, _, *c0), (s1, _, *c1) = kn
            h = s1 - s0
            self.dD, self.dM, self.dT, self.dG, self.dPg = ((b - a) / h
                                                            for a, b in zip(c0, c1))
            return
        (s0, f0, *c0), (s1, f1, *c1), (s2, f2, *c2) = kn
        h0, h1 = s1 - s0, s2 - s1
        w0 = h1 / (h0 * (h0 + h1))
        w1 = -(h0 + h1) / (h0 * h1)
        w2 = (h0 + 2.0 * h1) / (h1 * (h0 + h1))
        self.dD, self.dM, self.dT, self.dG, self.dPg = (w0 * a + w1 * b + w2 * c
                                                        for a, b, c in zip(c0, c1, c2))
        d1 = (h0 * h0 * f2 + (h1 * h1 - h0 * h0) * f1 - h1 * h1 * f0) / (h0 * h1 * (h0 + h1))
        d2 = 2.0 * ((f2 - f1) / h1 - (f1 - f0) / h0) / (h0 + h1)
        f1 = f1 if abs(f1) >= 1e-60 else 1e-60
        try:
            self.delta = 5.0 * d1 * d1 / (16.0 * f1 ** 3) - d2 / (4.0 * f1 * f1)
        except OverflowError:
            self.delta = complex(1e300)


class Estimate(NamedTuple):
    """The prediction at one sample (SI units, rad, rad/s); None where undefined."""

    t: float
    s: float                  # distance flown since the first sample, m
    altitude: float
    speed: float
    gamma: float              # flight-path angle, rad
    roll_rate: float
    density: float
    k: float                  # -d ln rho / dS, 1/m
    mach: float
    lower: float              # | |K0 xi_n| - |K1 xi_p| |, rad
    upper: float              # |K0 xi_n| + |K1 xi_p|, rad
    nutation_amp: float
    precession_amp: float
    nutation_rate: float      # rad/s
    precession_rate: float    # rad/s
    delta: float              # |Eq. 28| at the newest knot
    delta_max: float          # its running maximum
    regime: str               # REGIME_NAMES
    oscillatory: bool
    growth: float             # d ln(upper) / dS, 1/m
    critical_density: Optional[float]   # kg/m^3, None: none
    pitch_frequency: Optional[float]    # sqrt(-rho M) V, rad/s; None if M >= 0
    damping_ratio: Optional[float]      # rho D / (2 sqrt(-rho M))
    resonance_margin: Optional[float]   # |p| / pitch_frequency
    fit_source: str           # 'initial' or 'measured'

    @property
    def finite(self):
        """Tell whether every number in it is finite; None counts as finite."""
        for v in self:
            if v.__class__ is float and not math.isfinite(v):
                return False
        return True


class StreamingPredictor:
    """
    The WKB prediction along the flown path, one fused sample at a time.

    vehicle, atmosphere: as for the batch library. The initial disturbance applies at
    the first sample (see `set_initial_disturbance`). derivative_spacing (m): the knot
    spacing of `Knots`. min_speed (m/s): slower samples are refused (S is no longer a
    useful variable there). printed: the paper's k D instead of k D / 2.
    gravity_damping: add gravity's share of the damping, pg = -g sin(gamma)/V^2, to
    rho D (wkb.py; theory.gravity_damping), its derivative from the knots like dD/dS.
    """

    def __init__(self, vehicle, atmosphere, initial_yaw=complex(0.0, math.radians(2.0)),
                 initial_yaw_rate=0j, nutation_fraction=None, derivative_spacing=50.0,
                 min_speed=MIN_SPEED, printed=False, gravity_damping=False):
        if not derivative_spacing > 0:
            raise ValueError('derivative_spacing must be positive')
        self.vehicle, self.atmosphere = vehicle, atmosphere
        self._atm = scalar_atmosphere(atmosphere)
        self._veh = ScalarVehicle(vehicle)
        self._gf = self._veh.g_factor
        self.derivative_spacing = float(derivative_spacing)
        self.min_speed, self.printed = float(min_speed), bool(printed)
        self.gravity_damping = bool(gravity_damping)
        self._knots = Knots(derivative_spacing)
        self.samples = 0
        self.rejected = Counter()
        self.last_rejection = None
        self.history = []          # raw accepted samples every HISTORY_SPACING_M of path
        self._last_raw = None
        self._measured = deque()
        self.fit_source = 'initial'
        self.K0 = self.K1 = 0j
        self._mode0 = None
        self.estimate = None
        self._delta = self._delta_max = 0.0
        self.set_initial_disturbance(initial_yaw, initial_yaw_rate, nutation_fraction)

    # -- configuration -------------------------------------------------------------

    def set_initial_disturbance(self, yaw, yaw_rate=0j, nutation_fraction=None):
        """
        Set the disturbance at the first sample: xi = yaw (rad, beta + i alpha).

        nutation_fraction None: together with the yaw rate (rad/s, d xi/dt), as the
        case file's initial_yaw. A number f in [0, 1]: the yaw rate is ignored and the
        yaw is split into a nutation arm f * yaw and a precession arm (1 - f) * yaw, in
        phase, so the total is |yaw| at the first sample. Re-fits K0, K1 at once when
        the first sample has been seen (unless measured yaw has taken over).
        """
        if nutation_fraction is not None and not 0.0 <= nutation_fraction <= 1.0:
            raise ValueError('nutation_fraction must be within [0, 1] or None')
        self.initial_yaw = complex(yaw)
        self.initial_yaw_rate = complex(yaw_rate)
        self.nutation_fraction = nutation_fraction
        if self._mode0 is not None and self.fit_source == 'initial':
            self._fit_initial()

    def _fit_initial(self):
        mode_n, mode_p, r_n, r_p, speed = self._mode0
        xi0 = self.initial_yaw
        try:
            if self.nutation_fraction is None:
                self.K0, self.K1 = wkb.fit_amplitudes(xi0, self.initial_yaw_rate / speed,
                                                      mode_n, mode_p, r_n, r_p)
            else:
                f = self.nutation_fraction
                self.K0, self.K1 = f * xi0 / mode_n, (1.0 - f) * xi0 / mode_p
        except (ValueError, ZeroDivisionError):
            self.K0 = self.K1 = 0j
            self.fit_source = 'none (modes coincide at the first sample)'
            return
        self.fit_source = 'initial'

    def rebuilt(self, vehicle=None, atmosphere=None, derivative_spacing=None,
                gravity_damping=None):
        """
        Return a new predictor with another vehicle/atmosphere, replayed over the path.

        The path so far (kept every HISTORY_SPACING_M metres, and the newest sample) is
        fed again, so the integrals and the initial fit are those of the new vehicle.
        Amplitudes fitted to measured yaw are dropped (they belong to the old modes):
        the initial disturbance holds until new measurements arrive.
        """
        new = StreamingPredictor(
            vehicle or self.vehicle, atmosphere or self.atmosphere, self.initial_yaw,
            self.initial_yaw_rate, self.nutation_fraction,
            derivative_spacing or self.derivative_spacing, self.min_speed, self.printed,
            self.gravity_damping if gravity_damping is None else gravity_damping)
        raws = list(self.history)
        if self._last_raw is not None and (not raws or raws[-1] is not self._last_raw):
            raws.append(self._last_raw)
        for raw in raws:
            new.update(*raw)
        new.rejected = self.rejected.copy()
        new.last_rejection = self.last_rejection
        return new

    # -- the hot path ----------------------------------------------------------------

    def _reject(self, reason, key):
        self.rejected[key] += 1
        self.last_rejection = reason
        return None

    def update(self, t, altitude, vx, vy, vz, roll_rate):
        """
        Advance by one fused sample; return its Estimate, or None if it is refused.

        t (s), altitude (m), vx, vy, vz the ENU velocity (m/s), roll_rate (rad/s).
        Refused (counted in `rejected`, reason in `last_rejection`, state unchanged):
        non-finite values, speed below min_speed, a stamp not after the previous one.
        """
        if not (math.isfinite(t) and math.isfinite(altitude) and math.isfinite(vx)
                and math.isfinite(vy) and math.isfinite(vz) and math.isfinite(roll_rate)):
            return self._reject('non-finite input', 'non-finite')
        V = math.sqrt(vx * vx + vy * vy + vz * vz)
        if not V >= self.min_speed:
            return self._reject(f'speed {V:.3g} m/s below min_speed {self.min_speed:g} m/s',
                                'speed')
        first = self.samples == 0
        if not first and not t > self._t:
            return self._reject(f'out-of-order stamp {t:.9f} s (previous {self._t:.9f} s)',
                                'out-of-order')
        sg = vz / V
        sg = 1.0 if sg > 1.0 else (-1.0 if sg < -1.0 else sg)
        rho, slope, a = self._atm.at(altitude)
        k = -slope * sg
        mach = V / a
        D, M, T = self._veh.at(mach)
        G = roll_rate / V * self._gf
        r = EARTH_RADIUS + altitude
        g = G0 * (EARTH_RADIUS / r) ** 2
        # coefficients.gravity_damping, in scalar arithmetic on the hot path.
        pg = -g * sg / (V * V) if self.gravity_damping else 0.0
        kn = self._knots
        re, im = wkb.normal_form_u2(rho, k, D, M, T, G, kn.dD, kn.dG, self.printed, pg,
                                    kn.dPg)
        F = complex(re, im)
        mod_f = abs(F)
        if mod_f < _TINY:
            mod_f = _TINY
        up = cmath.sqrt(F)
        if first:
            self._sign = 1.0 if G >= 0.0 else -1.0
            self._s = self._int_rd = self._int_g = 0.0
            self._int_u = 0j
            self._rho_max = rho
        u = self._sign * up
        rho_d = rho * D + pg   # Re P
        if not first:
            ds = 0.5 * (self._v + V) * (t - self._t)
            self._s += ds
            self._int_rd += 0.5 * ds * (self._rho_d + rho_d)
            self._int_g += 0.5 * ds * (self._g + G)
            self._int_u += 0.5 * ds * (self._u + u)
            if rho > self._rho_max:
                self._rho_max = rho
        s = self._s
        self._t, self._v, self._rho_d, self._g, self._u = t, V, rho_d, G, u

        # dF/dS by the chain rule (module docstring); k' and second derivatives dropped.
        c = 1.0 if self.printed else 0.5
        dD, dM, dT, dG, dpg = kn.dD, kn.dM, kn.dT, kn.dG, kn.dPg
        half_d_t = 0.5 * D - T
        dF = (complex(c * k * D - M - 0.5 * rho_d * D - 0.5 * dD, G * half_d_t) * (-k * rho)
              + complex(rho * c * k - 0.5 * rho * rho_d, 0.5 * rho * G) * dD
              - rho * dM - 1j * rho * G * dT
              + complex(0.5 * G, rho * half_d_t + 0.5 * pg) * dG
              + complex(-0.5 * rho_d, 0.5 * G) * dpg)

        # Unit modes: log-amplitudes and (for fits) log-derivatives.
        log_base = -0.5 * self._int_rd - 0.25 * math.log(mod_f)
        int_w = self._int_u.imag
        self._log_n = log_base - int_w
        self._log_p = log_base + int_w
        self._r = wkb.mode_log_derivatives(rho, D, G, F if mod_f > _TINY else _TINY, dF, u,
                                           pg)
        self._up = up
        if first:
            self._mode0 = (*self._modes(), *self._r, V)
            self._fit_initial()
        self.samples += 1
        self._record_raw((t, altitude, vx, vy, vz, roll_rate), s, first)

        kn.add(s, F, D, M, T, G, pg)
        # Eq. 28 in its local form (wkb.local_delta): rho', rho'' from k and dk/dS of the
        # atmosphere model and the coast's gravity turn, the same as the offline replay;
        # differences of measured samples would turn their noise into delta spikes.
        cg = math.sqrt(max(0.0, 1.0 - sg * sg))
        dk = (-self._atm.curvature(altitude) * sg * sg
              + slope * cg * cg * (g / (V * V) - 1.0 / r))
        d = abs(_local_delta(rho, k, dk, D, M, T, G, self.printed))
        self._delta = d = d if d < 1e300 else 1e300
        if d > self._delta_max:
            self._delta_max = d

        amp_n = _scaled_exp(self.K0, self._log_n)
        amp_p = _scaled_exp(self.K1, self._log_p)
        upper = amp_n + amp_p
        w = u.imag
        common = -0.5 * rho_d - (dF / (F if mod_f > _TINY else _TINY)).real / 4.0
        growth = (amp_n * (common - w) + amp_p * (common + w)) / max(upper, _TINY)
        oscillatory = re > 0.0
        regime = (REGIME_NAMES[2] if not oscillatory else
                  REGIME_NAMES[1] if growth > 0.0 else REGIME_NAMES[0])
        rho_cr = physical_root_scalar(k, D, M, G, T, self._rho_max, self.printed, pg)
        if M < 0.0 and rho > 0.0:
            wp = math.sqrt(-rho * M)
            pitch, zeta = wp * V, rho * D / (2.0 * wp)
            margin = abs(roll_rate) / pitch
        else:
            pitch = zeta = margin = None
        v = u.real
        est = Estimate(
            t=t, s=s, altitude=altitude, speed=V, gamma=math.asin(sg), roll_rate=roll_rate,
            density=rho, k=k, mach=mach, lower=abs(amp_n - amp_p), upper=upper,
            nutation_amp=amp_n, precession_amp=amp_p,
            nutation_rate=(0.5 * G + v) * V, precession_rate=(0.5 * G - v) * V,
            delta=self._delta, delta_max=self._delta_max, regime=regime,
            oscillatory=oscillatory, growth=growth,
            critical_density=rho_cr if rho_cr == rho_cr else None,
            pitch_frequency=pitch, damping_ratio=zeta, resonance_margin=margin,
            fit_source=self.fit_source)
        self.estimate = est
        return est

    def _record_raw(self, raw, s, first):
        self._last_raw = raw
        if first or s - self._hist_s >= HISTORY_SPACING_M:
            self.history.append(raw)
            self._hist_s = s

    def _modes(self):
        """Return the unit modes (xi_n, xi_p) at the newest sample (complex)."""
        sq = cmath.sqrt(self._up)
        norm = abs(sq)
        half = sq.conjugate() / norm if norm > 0.0 else 1.0
        g_half = 0.5 * self._int_g
        iv = self._int_u.real
        return (cmath.exp(complex(self._log_n, g_half + iv)) * half,
                cmath.exp(complex(self._log_p, g_half - iv)) * half)

    # -- the current modes, for forecasts and fits --------------------------------------

    def arms(self):
        """
        Return ((m_n, dm_n/dS), (m_p, dm_p/dS)): the two mode arms now (rad, rad/m).

        xi = m_n + m_p and dxi/dS = m_n r_n + m_p r_p continue the current motion;
        `wkb.evaluate` from them on a forecast path recovers the same arms.
        """
        if self.samples == 0:
            raise ValueError('no sample yet')
        xn, xp = self._modes()
        r_n, r_p = self._r
        m_n, m_p = self.K0 * xn, self.K1 * xp
        return (m_n, m_n * r_n), (m_p, m_p * r_p)

    def state(self):
        """Return (t, s, altitude, speed, gamma, roll_rate) of the newest sample."""
        e = self.estimate
        if e is None:
            raise ValueError('no sample yet')
        return e.t, e.s, e.altitude, e.speed, e.gamma, e.roll_rate

    @property
    def branch_sign(self):
        """Return the sign of Re u labelling the nutation arm (that of the first G)."""
        return self._sign if self.samples else 1.0

    @property
    def rho_max(self):
        """Return the densest air met so far (kg/m^3)."""
        return self._rho_max if self.samples else 0.0

    def measure(self, t, beta, alpha, window=0.5, refit=True):
        """
        Add a measured yaw (rad, non-rolling frame) at time t; re-fit K0, K1 over it.

        The fit is the least-squares K0, K1 of K0 xi_n + K1 xi_p to the measurements
        of the last `window` seconds (at least two, far enough apart for the modes
        to be distinguishable). The unit modes at t come from the newest sample,
        continued by their log-derivatives (|t - t_newest| <= MAX_MEASURE_OFFSET_S).
        Returns None when the fit was made, else the reason why not.
        """
        if not (math.isfinite(t) and math.isfinite(beta) and math.isfinite(alpha)):
            self._reject('non-finite yaw_measured', 'yaw_measured')
            return 'non-finite yaw_measured'
        if self.samples == 0:
            return 'no path sample yet'
        dt = t - self._t
        if abs(dt) > MAX_MEASURE_OFFSET_S:
            return (f'yaw_measured stamp {dt:+.3f} s from the newest path sample '
                    f'(more than {MAX_MEASURE_OFFSET_S} s)')
        m = self._measured
        if m and t <= m[-1][0]:
            self._reject('out-of-order yaw_measured stamp', 'yaw_measured')
            return 'out-of-order yaw_measured stamp'
        xn, xp = self._modes()
        r_n, r_p = self._r
        step = self._v * dt
        m.append((t, xn * cmath.exp(r_n * step), xp * cmath.exp(r_p * step),
                  complex(beta, alpha)))
        while m and m[0][0] < t - window:
            m.popleft()
        if not refit:
            return 'refit disabled'
        if len(m) < 2:
            return 'waiting for a second yaw_measured sample'
        aa = bb = 0.0
        ab = ya = yb = 0j
        for _, a, b, y in m:
            ac, bc = a.conjugate(), b.conjugate()
            aa += (a * ac).real
            bb += (b * bc).real
            ab += ac * b
            ya += ac * y
            yb += bc * y
        det = aa * bb - (ab * ab.conjugate()).real
        if not det > 1e-9 * aa * bb:
            return 'yaw_measured window too short to separate the two modes'
        self.K0 = (bb * ya - ab * yb) / det
        self.K1 = (aa * yb - ab.conjugate() * ya) / det
        self.fit_source = 'measured'
        return None

    def clear_measured(self):
        """Forget the measurements and return to the initial disturbance."""
        self._measured.clear()
        self.fit_source = 'initial'
        if self._mode0 is not None:
            self._fit_initial()


def _scaled_exp(K, log_amp):
    """Return |K| exp(log_amp), without overflow (capped at 1e300)."""
    ak = abs(K)
    if ak == 0.0:
        return 0.0
    x = math.log(ak) + log_amp
    return math.exp(x) if x < 690.0 else 1e300
