# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The WKB prediction kept up to date sample by sample along the flown path.

`StreamingPredictor.update(t, altitude, vx, vy, vz, roll_rate)` advances the path by
one fused sample and returns an `Estimate` (bounds, modal rates, WKB error, regime,
critical density, pitch frequency); it is the incremental form of `wkb.evaluate`
and reproduces it on the same flight (test/unit/test_streaming.py). No rclpy here: the
node (yaw_predictor.ros.predictor_node) and replay tools feed it.

One step per sample (`_step`) calls the physics kernel (yaw_predictor.theory.kernels)
on scalars and keeps its whole state in one float64 array; with numba it is compiled
(`cache=True`, once per installation, said on stderr), without numba the same source
runs as plain Python. Per sample, with V = |v| and gamma = asin(v_up / V):

- S by the trapezoid rule on V over t; rho, d ln rho/dh, its curvature and the speed
  of sound at the altitude (`atmosphere_at`); k (`density_gradient`); Mach = V / a;
  D, M, T (Eq. 4, `aero_at`, `eq4_dmt`) at the Mach number, G (`eq4_g`); gravity's
  share of Re P (`gravity_damping`) when asked.
- u^2 = F (`normal_form_u2`, the corrected k D / 2), with dD/dS, dG/dS and dpg/dS
  from the knots (below); u on the branch sign(Re u) = sign(G) of the first sample
  (`branch_sign`, `modal_root`; fixed for the flight so that the nutation and
  precession labels never swap).
- The running integrals Int Re P dS, Int G dS, Int u dS by the trapezoid rule.
- The two unit modes xi_n, xi_p from those integrals (`mode_log_amplitudes`); the
  bounds | |K0 xi_n| -+ |K1 xi_p| | (`scaled_amplitude`), or with path_curvature those
  of the full motion | |K0 xi_n + a_n| -+ |K1 xi_p + a_p| |: the forced response a_n,
  a_p stepped each sample (`_forced_recursion`, theory/curvature.py).
- dF/dS, for the regime and the mode log-derivatives, by the chain rule through
  rho (rho' = -k rho) and the coefficients, their S-derivatives from the knots
  (`normal_form_u2_rate`): no differencing of the newest, noisiest samples.

Knots. Differences of raw samples at 1 kHz would be dominated by sensor noise, so
dD/dS, dM/dS, dT/dS, dG/dS, dpg/dS are taken between block means of the samples over
at least `derivative_spacing` metres of path: first order between two knots, then
second order (uneven steps) over the last three. The WKB error of Eq. 28 is its local
form (`local_f_terms`, `eq28_delta`, as the offline replay uses): rho' and rho'' from
k and dk/dS of the atmosphere model and the coast's gravity turn, so no sample is
differenced; its running maximum is reported (docs/theory.md: the error is carried forward).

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
- non-oscillatory (`oscillatory`: Re u^2 <= 0, e.g. a statically unstable body, or a
  non-spinning body without a restoring moment or in vacuum where u -> 0): flagged,
  `oscillatory` False and regime 'non-oscillatory'; |F| is floored and amplitudes,
  exponentials and |delta| are capped so that the numbers stay finite, but the bounds
  then mean nothing and the node says so.
"""

import cmath
from collections import Counter, deque
import math
from typing import NamedTuple, Optional

import numpy as np

from yaw_predictor.theory import curvature, jit, kernels as K
from yaw_predictor.theory import wkb
from yaw_predictor.theory.jit import njit
from yaw_predictor.theory.quadrature import end_weights

REGIME_NAMES = K.REGIME_NAMES
HISTORY_SPACING_M = 100.0     # path kept for re-building the state with a new vehicle
MAX_MEASURE_OFFSET_S = 0.1    # a measured yaw this far from the newest sample is refused
DELTA_CAP = 1e300             # |delta| reported at most this, and where u = 0
F_CUBE_FLOOR = 1e-100         # |F| below this: F^3 underflows in Eq. 28, u = 0 there

# Slots of the state array (complex values as two slots). Parameters first, then
# the previous sample, the running integrals, the newest derived values, the knots.
(_MIN_SPEED, _C, _GRAVITY, _SPACING, _N, _T, _V, _RP, _GP, _URE, _UIM, _S, _IRP, _IG,
 _IURE, _IUIM, _RHO_MAX, _SIGN, _LOG_N, _LOG_P, _RN_RE, _RN_IM, _RP_RE, _RP_IM, _UP_RE,
 _UP_IM, _DELTA, _DELTA_MAX, _AK0, _AK1, _DLNF, _W, _OSC, _BLK_N, _BLK_S0, _DD, _DM, _DT,
 _DG, _DPG, _NKNOTS) = range(41)
_KNOT_W = 6                   # a knot and a block sum: S, D, M, T, G, pg
_BLK = 41                     # block sums
_KNOTS = _BLK + _KNOT_W       # the last three knots, oldest first
# The forced response (theory/curvature.py): its switch, the complex amplitudes K0, K1,
# the previous sample's terms of the recursion (complex as two slots) and its carry.
_FORCED = _KNOTS + 3 * _KNOT_W
(_K0_RE, _K0_IM, _K1_RE, _K1_IM, _F_LN_N, _F_LN_P, _F_IG, _F_IV, _F_HALF, _F_G, _F_RN,
 _F_RP, _F_P, _F_Q, _F_F, _F_FLAG, _F_AN, _F_AP, _F_X, _F_DX) = (
    _FORCED + 1 + j for j in (0, 1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 14, 16, 18, 20, 22, 23,
                              25, 27, 29))
STATE_SIZE = _F_DX + 2
# Slots of the output array of one step.
(_O_S, _O_V, _O_GAMMA, _O_RHO, _O_K, _O_MACH, _O_LOWER, _O_UPPER, _O_AN, _O_AP, _O_NUT,
 _O_PREC, _O_DELTA, _O_DMAX, _O_REGIME, _O_OSC, _O_GROWTH, _O_RHO_CR, _O_PITCH, _O_ZETA,
 _O_MARGIN, _O_HAS_PITCH, _O_FORCED, _O_FLAG, _O_RHO_LIFT, _O_KAPPA, _O_OMEGA, _O_YN_RE,
 _O_YN_IM, _O_YP_RE, _O_YP_IM) = range(31)
OUT_SIZE = 31
_ESTIMATE_SLOTS = 24          # the outputs an Estimate holds; the rest: the IMU fit's terms
# Return codes of a step.
OK, NON_FINITE, TOO_SLOW, OUT_OF_ORDER = 0, 1, 2, 3


@K.jitable
def _cget(st, i):
    """Return the complex value kept in slots i, i + 1."""
    return complex(st[i], st[i + 1])


@K.jitable
def _cset(st, i, z):
    """Keep a complex value in slots i, i + 1."""
    st[i] = z.real
    st[i + 1] = z.imag


@K.jitable
def _half(st):
    """Return the principal root's half phase (pc + i ps), as the batch engines take it."""
    pc, ps = K.half_phase(st[_UP_RE], st[_UP_IM], 1.0)
    return complex(pc, ps)


@K.jitable
def _bounds(st, out):
    """Write the amplitudes, bounds, growth rate and regime from the state into out."""
    amp_n = K.scaled_amplitude(st[_AK0], st[_LOG_N])
    amp_p = K.scaled_amplitude(st[_AK1], st[_LOG_P])
    upper = amp_n + amp_p
    growth = K.growth_rate(amp_n, amp_p, st[_RP], st[_DLNF], st[_W])
    out[_O_LOWER] = abs(amp_n - amp_p)
    out[_O_UPPER] = upper
    out[_O_AN] = amp_n
    out[_O_AP] = amp_p
    out[_O_GROWTH] = growth
    out[_O_REGIME] = K.regime(st[_OSC] != 0.0, growth)
    out[_O_FORCED] = 0.0
    out[_O_FLAG] = 0.0
    if st[_FORCED] != 0.0:
        _forced_bounds(st, out)


@K.jitable
def _forced_bounds(st, out):
    """Write the bounds of the forced motion (m_n + a_n) + (m_p + a_p) (curvature.bounds_of)."""
    half = _half(st)
    y_n, y_p = K.unit_modes(st[_LOG_N], st[_LOG_P], st[_IG], st[_IURE], half.real,
                            half.imag)
    flag = st[_F_FLAG] != 0.0
    an, ap = _cget(st, _F_AN), _cget(st, _F_AP)
    xi = _cget(st, _F_X) if flag else an + ap
    amp_n, amp_p, lower, upper, forced = curvature.bounds_of(
        _cget(st, _K0_RE) * y_n, _cget(st, _K1_RE) * y_p, an, ap, xi, flag)
    out[_O_LOWER] = lower
    out[_O_UPPER] = upper
    out[_O_AN] = amp_n
    out[_O_AP] = amp_p
    out[_O_FORCED] = forced
    out[_O_FLAG] = 1.0 if flag else 0.0


@K.jitable
def _forced_recursion(st, first, ds, h, V, sg, cg, rho, cna, cd, D, M, T, G, pg, F, dF,
                      u, re_p, osc, delta, mass_props):
    """
    Advance the forced response (theory/curvature.py) from the previous sample to this one.

    The forcing at the sample (curvature.coast_forced_terms), then one step of a_n, a_p
    (curvature.forced_advance: exact on the modes, numerical where they fail at either
    end); zero at the first sample.
    """
    fi, g, r_n, r_p, P, Q, flag = curvature.coast_forced_terms(
        h, V, sg, cg, rho, cna, cd, D, M, T, G, pg, F, dF, u, re_p, osc, delta, mass_props)
    half = _half(st)
    an = ap = x = dx = 0j
    if not first:
        an, ap, x, dx = curvature.forced_advance(
            ds, _cget(st, _F_AN), _cget(st, _F_AP), _cget(st, _F_X), _cget(st, _F_DX),
            st[_F_FLAG] != 0.0, flag, st[_F_LN_N], st[_LOG_N], st[_F_LN_P], st[_LOG_P],
            st[_F_IG], st[_IG], st[_F_IV], st[_IURE], _cget(st, _F_HALF), half,
            _cget(st, _F_G), g, _cget(st, _F_RN), r_n, _cget(st, _F_RP), r_p,
            _cget(st, _F_P), P, _cget(st, _F_Q), Q, _cget(st, _F_F), fi)
    _cset(st, _F_AN, an)
    _cset(st, _F_AP, ap)
    _cset(st, _F_X, x)
    _cset(st, _F_DX, dx)
    st[_F_LN_N], st[_F_LN_P], st[_F_IG], st[_F_IV] = st[_LOG_N], st[_LOG_P], st[_IG], st[_IURE]
    _cset(st, _F_HALF, half)
    _cset(st, _F_G, g)
    _cset(st, _F_RN, r_n)
    _cset(st, _F_RP, r_p)
    _cset(st, _F_P, P)
    _cset(st, _F_Q, Q)
    _cset(st, _F_F, fi)
    st[_F_FLAG] = 1.0 if flag else 0.0


@K.jitable
def _add_to_knots(st, s, D, M, T, G, pg):
    """Add a sample to the block; on closing a knot, the derivatives from the knots."""
    if st[_BLK_N] == 0.0:
        st[_BLK_S0] = s
        for j in range(_KNOT_W):
            st[_BLK + j] = 0.0
    st[_BLK] += s
    st[_BLK + 1] += D
    st[_BLK + 2] += M
    st[_BLK + 3] += T
    st[_BLK + 4] += G
    st[_BLK + 5] += pg
    st[_BLK_N] += 1.0
    if s - st[_BLK_S0] < st[_SPACING]:
        return
    n = st[_BLK_N]
    st[_BLK_N] = 0.0
    nk = st[_NKNOTS]
    if nk < 3.0:
        slot = _KNOTS + int(nk) * _KNOT_W
        st[_NKNOTS] = nk + 1.0
    else:   # drop the oldest
        for j in range(2 * _KNOT_W):
            st[_KNOTS + j] = st[_KNOTS + _KNOT_W + j]
        slot = _KNOTS + 2 * _KNOT_W
    for j in range(_KNOT_W):
        st[slot + j] = st[_BLK + j] / n
    nk = st[_NKNOTS]
    a, b, c = _KNOTS, _KNOTS + _KNOT_W, _KNOTS + 2 * _KNOT_W
    if nk == 2.0:
        h = st[b] - st[a]
        for j in range(5):
            st[_DD + j] = (st[b + 1 + j] - st[a + 1 + j]) / h
    elif nk == 3.0:
        # Second-order backward difference at the newest knot, uneven steps.
        w0, w1, w2 = end_weights(st[b] - st[a], st[c] - st[b])
        for j in range(5):
            st[_DD + j] = w0 * st[a + 1 + j] + w1 * st[b + 1 + j] + w2 * st[c + 1 + j]


def _step(t, h, vx, vy, vz, p, st, out, table, mass_props, knots, values, counts):
    """
    Advance the state `st` by one sample and write its outputs into `out`.

    Returns OK, or the reason the sample is refused (state unchanged): NON_FINITE,
    TOO_SLOW (below the minimum speed), OUT_OF_ORDER (a stamp not after the previous).
    Compiled by numba when present (`_step_c`), else run as it is.
    """
    if not (math.isfinite(t) and math.isfinite(h) and math.isfinite(vx)
            and math.isfinite(vy) and math.isfinite(vz) and math.isfinite(p)):
        return NON_FINITE
    V = math.sqrt(vx * vx + vy * vy + vz * vz)
    if not V >= st[_MIN_SPEED]:
        return TOO_SLOW
    first = st[_N] == 0.0
    if not first and not t > st[_T]:
        return OUT_OF_ORDER
    c = st[_C]
    sg = min(max(vz / V, -1.0), 1.0)
    cg = math.sqrt(max(0.0, 1.0 - sg * sg))
    rho, slope, curv, a = K.atmosphere_at(h, table)
    k = K.density_gradient(slope, sg)
    mach = V / a
    cna, cd, cma, cmq, cmp = K.aero_at(mach, (knots, values, counts))
    D, M, T = K.eq4_dmt(cna, cd, cma, cmq, cmp, mass_props)
    G = K.eq4_g(p, V, mass_props)
    pg = K.gravity_damping(h, V, sg) if st[_GRAVITY] != 0.0 else 0.0
    re, im = K.normal_form_u2(rho, k, D, M, T, G, st[_DD], st[_DG], c, pg, st[_DPG])
    F = complex(re, im)
    mod_f = max(math.sqrt(re * re + im * im), K.TINY)
    if first:
        st[_SIGN] = K.branch_sign(G)
        st[_S] = st[_IRP] = st[_IG] = st[_IURE] = st[_IUIM] = 0.0
        st[_RHO_MAX] = rho
    sign = st[_SIGN]
    v, w = K.modal_root(re, im, sign)
    re_p = K.damping_re_p(rho, D, pg)
    ds = 0.0
    if not first:
        ds = 0.5 * (st[_V] + V) * (t - st[_T])
        st[_S] += ds
        st[_IRP] += 0.5 * ds * (st[_RP] + re_p)
        st[_IG] += 0.5 * ds * (st[_GP] + G)
        st[_IURE] += 0.5 * ds * (st[_URE] + v)
        st[_IUIM] += 0.5 * ds * (st[_UIM] + w)
        if rho > st[_RHO_MAX]:
            st[_RHO_MAX] = rho
    s = st[_S]
    st[_T], st[_V], st[_RP], st[_GP], st[_URE], st[_UIM] = t, V, re_p, G, v, w
    st[_UP_RE], st[_UP_IM] = sign * v, sign * w   # the principal root

    df_re, df_im = K.normal_form_u2_rate(rho, k, D, M, T, G, st[_DD], st[_DM], st[_DT],
                                         st[_DG], c, pg, st[_DPG])
    dF = complex(df_re, df_im)
    st[_LOG_N], st[_LOG_P] = K.mode_log_amplitudes(st[_IRP], mod_f, st[_IUIM])
    r_n, r_p = K.mode_log_derivatives(re_p, G, F, dF, complex(v, w))
    st[_RN_RE], st[_RN_IM], st[_RP_RE], st[_RP_IM] = r_n.real, r_n.imag, r_p.real, r_p.imag
    st[_DLNF] = K.log_rate(F, dF)
    st[_W] = w
    st[_OSC] = 1.0 if K.oscillatory(re, G, M) else 0.0
    st[_N] += 1.0

    _add_to_knots(st, s, D, M, T, G, pg)
    # Eq. 28 in its local form: rho', rho'' from k and dk/dS of the atmosphere model and
    # the coast's gravity turn, as the offline replay; differences of measured samples
    # would turn their noise into delta spikes.
    dk = K.density_gradient_rate(slope, curv, sg, cg, K.gravity_turn(h, V, cg))
    f0, f1, f2 = K.local_f_terms(rho, k, dk, D, M, T, G, c)
    if abs(f0) > F_CUBE_FLOOR:
        d = abs(K.eq28_delta(f0, f1, f2))
        d = d if d < DELTA_CAP else DELTA_CAP
    else:   # u = 0 or nearly: no WKB (and F^3 would underflow to a division by zero)
        d = DELTA_CAP
    st[_DELTA] = d
    if d > st[_DELTA_MAX]:
        st[_DELTA_MAX] = d
    if st[_FORCED] != 0.0:
        _forced_recursion(st, first, ds, h, V, sg, cg, rho, cna, cd, D, M, T, G, pg, F, dF,
                          complex(v, w), re_p, st[_OSC] != 0.0, st[_DELTA_MAX], mass_props)

    _bounds(st, out)
    out[_O_S], out[_O_V], out[_O_GAMMA], out[_O_RHO], out[_O_K] = s, V, math.asin(sg), rho, k
    out[_O_MACH] = mach
    nut, prec = K.modal_rates(G, v)
    out[_O_NUT], out[_O_PREC] = nut * V, prec * V
    out[_O_DELTA], out[_O_DMAX] = d, st[_DELTA_MAX]
    out[_O_OSC] = st[_OSC]
    out[_O_RHO_CR] = K.physical_critical_density(k, D, M, T, G, st[_RHO_MAX], c, pg)
    pitch = K.pitch_frequency(rho, M, V)
    out[_O_HAS_PITCH] = 1.0 if (M < 0.0 and rho > 0.0 and pitch > 0.0) else 0.0
    out[_O_PITCH] = pitch
    out[_O_ZETA] = K.damping_ratio(rho, D, M)
    out[_O_MARGIN] = abs(p) / pitch if pitch > 0.0 else 0.0
    # The IMU fit's terms (prediction/imu.py): rho L, kappa = rho V^2 (A/2m) CN_alpha and
    # the path's turn rate Omega, which the gyros see whatever the model carries.
    out[_O_RHO_LIFT] = rho * K.eq4_lift(cna, cd, mass_props)
    out[_O_KAPPA] = K.normal_force_slope(rho, V, cna, mass_props)
    out[_O_OMEGA] = K.path_turn_rate(K.gravity_turn(h, V, cg), h, cg)
    half = _half(st)
    y_n, y_p = K.unit_modes(st[_LOG_N], st[_LOG_P], st[_IG], st[_IURE], half.real, half.imag)
    out[_O_YN_RE], out[_O_YN_IM], out[_O_YP_RE], out[_O_YP_IM] = (y_n.real, y_n.imag,
                                                                  y_p.real, y_p.imag)
    return OK


# Compiled without reference counting: the step only reads and writes its arguments.
_step_c = njit(_step, _nrt=False)
_COMPILED = [False]


def compile_step():
    """
    Compile (or load from numba's cache) the streaming step; return the seconds taken.

    Called by the first StreamingPredictor; says so once on stderr when it compiles.
    """
    if _COMPILED[0] or not jit.AVAILABLE:
        return 0.0
    import time
    t0 = time.perf_counter()
    jit.note_compile('the streaming kernels', _step_c)
    veh = _packed_dummy()
    st, out = np.zeros(STATE_SIZE), np.zeros(OUT_SIZE)
    st[_MIN_SPEED], st[_C], st[_SPACING] = 10.0, K.KD_CORRECTED, 50.0
    _step_c(0.0, 1000.0, 0.0, 0.0, 300.0, 1.0, st, out, *veh)
    _COMPILED[0] = True
    return time.perf_counter() - t0


def _packed_dummy():
    """Return tables of the step's argument types (for the compile)."""
    h = np.array([-1e5, 5e6])
    table = np.stack([h, -h / 7000.0, np.full(2, -1.0 / 7000.0), np.zeros(2),
                      np.full(2, 300.0)])
    return (table, np.ones(5), np.zeros((5, 1)), np.ones((5, 1)),
            np.ones(5, dtype=np.int64))


def _tables(vehicle, atmosphere):
    """Return the step's table arguments: atmosphere table, mass_props, aero tables."""
    mass_props, (knots, values, counts) = vehicle.pack()
    c = np.ascontiguousarray
    return (c(atmosphere.table, dtype=float), c(mass_props, dtype=float),
            c(knots, dtype=float), c(values, dtype=float), c(counts, dtype=np.int64))


def _capped_exp(z):
    """cmath.exp(z) with Re z capped at K.LOG_CAP, 1 for a non-finite phase: no overflow."""
    x = z.real if z.real < K.LOG_CAP else K.LOG_CAP
    y = z.imag if math.isfinite(z.imag) else 0.0
    return cmath.exp(complex(x, y)) if x == x else 0j


def _relative_sigma(sol, e_n, e_p):
    """Return the 1-sigma of an IMU fit's upper bound over the bound, with modes e_n, e_p."""
    from yaw_predictor.prediction.confidence import fit_variance
    var_u, _ = fit_variance(sol.covariance, sol.K0, sol.K1, e_n, e_p)
    upper = abs(sol.K0) * e_n + abs(sol.K1) * e_p
    return math.sqrt(float(var_u)) / upper if upper > 0 else math.inf


def physical_root_scalar(k, D, M, G=0.0, T=0.0, rho_max=math.inf, printed=False, pg=0.0):
    """Return `kernels.physical_critical_density` for scalars (kg/m^3, NaN for none)."""
    with np.errstate(divide='ignore', invalid='ignore'):
        return float(K.physical_critical_density(k, D, M, T, G, rho_max,
                                                 K.kd_factor(printed), pg))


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
    lower: float              # | |K0 xi_n (+ a_n)| - |K1 xi_p (+ a_p)| |, rad
    upper: float              # |K0 xi_n (+ a_n)| + |K1 xi_p (+ a_p)|, rad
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
    forced: float = 0.0       # the path-curvature share of upper, rad (0: not carried)
    forced_flag: bool = False  # the modes fail here: the forced response is numerical

    @property
    def beyond_theory(self):
        """Tell whether the bound lies beyond the linear theory here (docs/curvature.md)."""
        return self.forced_flag or self.delta_max > K.TRUST_LIMIT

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
    spacing (module docstring). min_speed (m/s): slower samples are refused (S is no
    longer a useful variable there). printed: the paper's k D instead of k D / 2.
    gravity_damping: add gravity's share of the damping, pg = -g sin(gamma)/V^2, to
    rho D (wkb.py; theory.gravity_damping), its derivative from the knots like dD/dS;
    False is the paper's Eq. 3. path_curvature: with gravity_damping, the forced
    response to the path's curvature is carried sample by sample (theory/curvature.py),
    and the bounds are those of the full motion, as predict()'s.
    """

    def __init__(self, vehicle, atmosphere, initial_yaw=complex(0.0, math.radians(2.0)),
                 initial_yaw_rate=0j, nutation_fraction=None, derivative_spacing=50.0,
                 min_speed=K.MIN_SPEED, printed=False, gravity_damping=False,
                 path_curvature=False):
        if not derivative_spacing > 0:
            raise ValueError('derivative_spacing must be positive')
        compile_step()
        self.vehicle, self.atmosphere = vehicle, atmosphere
        self._tables = _tables(vehicle, atmosphere)
        self.derivative_spacing = float(derivative_spacing)
        self.min_speed, self.printed = float(min_speed), bool(printed)
        self.gravity_damping = bool(gravity_damping)
        self.path_curvature = bool(path_curvature)
        st = self._st = np.zeros(STATE_SIZE)
        st[_MIN_SPEED], st[_C] = self.min_speed, K.kd_factor(self.printed)
        st[_GRAVITY], st[_SPACING] = float(self.gravity_damping), self.derivative_spacing
        st[_FORCED] = float(self.forced)
        self._out = np.zeros(OUT_SIZE)
        self.samples = 0
        self.rejected = Counter()
        self.last_rejection = None
        self.history = []          # raw accepted samples every HISTORY_SPACING_M of path
        self._last_raw = None
        self._measured = deque()
        self.fit_source = 'initial'
        self._k0 = self._k1 = 0j
        self._mode0 = None
        self.estimate = None
        self.imu = None            # an ImuFit once enable_imu is called
        self._imu_terms = (0.0,) * (OUT_SIZE - _ESTIMATE_SLOTS)
        self.set_initial_disturbance(initial_yaw, initial_yaw_rate, nutation_fraction)

    # -- configuration -------------------------------------------------------------

    @property
    def forced(self):
        """Tell whether the forced response to the path's curvature is carried."""
        return self.gravity_damping and self.path_curvature

    @property
    def K0(self):
        """Return the nutation mode's amplitude (complex, rad)."""
        return self._k0

    @K0.setter
    def K0(self, value):
        self._k0 = complex(value)
        self._st[_AK0] = abs(self._k0)
        _cset(self._st, _K0_RE, self._k0)

    @property
    def K1(self):
        """Return the precession mode's amplitude (complex, rad)."""
        return self._k1

    @K1.setter
    def K1(self, value):
        self._k1 = complex(value)
        self._st[_AK1] = abs(self._k1)
        _cset(self._st, _K1_RE, self._k1)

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
        except (ZeroDivisionError, OverflowError):
            self.K0 = self.K1 = 0j
        if self.K0 == 0 and self.K1 == 0 and xi0 != 0:   # kernels.fit_two_modes: u = 0
            self.fit_source = 'none (modes coincide at the first sample)'
            return
        if not (cmath.isfinite(self.K0) and cmath.isfinite(self.K1)):
            self.K0 = self.K1 = 0j
            self.fit_source = 'none (modes not finite at the first sample)'
            return
        self.fit_source = 'initial'

    def rebuilt(self, vehicle=None, atmosphere=None, derivative_spacing=None,
                gravity_damping=None, path_curvature=None):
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
            self.gravity_damping if gravity_damping is None else gravity_damping,
            self.path_curvature if path_curvature is None else path_curvature)
        raws = list(self.history)
        if self._last_raw is not None and (not raws or raws[-1] is not self._last_raw):
            raws.append(self._last_raw)
        for raw in raws:
            new.update(*raw)
        new.rejected = self.rejected.copy()
        new.last_rejection = self.last_rejection
        if self.imu is not None:   # its rows belong to the old modes, as measured yaw
            new.enable_imu(self.imu.source, self.imu.noise, self.imu.window,
                           self.imu.refit_interval, self.imu.max_gap, self.imu.precision)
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
        t, altitude, vx, vy, vz, roll_rate = (float(t), float(altitude), float(vx),
                                              float(vy), float(vz), float(roll_rate))
        st, out = self._st, self._out
        code = _step_c(t, altitude, vx, vy, vz, roll_rate, st, out, *self._tables)
        if code:
            return self._refused(code, t, vx, vy, vz)
        raw = (t, altitude, vx, vy, vz, roll_rate)
        if self.samples == 0:
            self._mode0 = (*self._modes(), *self._r, float(st[_V]))
            self._fit_initial()
            with np.errstate(all='ignore'):   # once a flight: the plain-Python kernels
                _bounds(st, out)
        self.samples += 1
        values = out.tolist()
        (s, speed, gamma, rho, k, mach, lower, upper, amp_n, amp_p, nut, prec, delta,
         delta_max, regime, osc, growth, rho_cr, pitch, zeta, margin,
         has_pitch, forced, flag) = values[:_ESTIMATE_SLOTS]
        self._imu_terms = values[_ESTIMATE_SLOTS:]
        self._last_raw = raw
        if self.samples == 1 or s - self._hist_s >= HISTORY_SPACING_M:
            self.history.append(raw)
            self._hist_s = s
        if not has_pitch:
            pitch = zeta = margin = None
        est = self.estimate = Estimate(
            t, s, altitude, speed, gamma, roll_rate, rho, k, mach, lower, upper, amp_n,
            amp_p, nut, prec, delta, delta_max, REGIME_NAMES[int(regime)], osc != 0.0,
            growth, rho_cr if rho_cr == rho_cr else None, pitch, zeta, margin,
            self.fit_source, forced, flag != 0.0)
        return est

    def _refused(self, code, t, vx, vy, vz):
        if code == NON_FINITE:
            return self._reject('non-finite input', 'non-finite')
        if code == TOO_SLOW:
            V = math.sqrt(vx * vx + vy * vy + vz * vz)
            return self._reject(f'speed {V:.3g} m/s below min_speed {self.min_speed:g} m/s',
                                'speed')
        return self._reject(f'out-of-order stamp {t:.9f} s (previous {self._t:.9f} s)',
                            'out-of-order')

    @property
    def _t(self):
        return float(self._st[_T])

    @property
    def _r(self):
        """Return the log-derivatives (r_n, r_p) of the unit modes now (complex, 1/m)."""
        st = self._st
        return complex(st[_RN_RE], st[_RN_IM]), complex(st[_RP_RE], st[_RP_IM])

    def _modes(self):
        """Return the unit modes (xi_n, xi_p) at the newest sample (complex)."""
        st = self._st
        # The principal root's half phase (branch sign 1), as the batch engines.
        pc, ps = K.half_phase(float(st[_UP_RE]), float(st[_UP_IM]), 1.0)
        xn, xp = K.unit_modes(float(st[_LOG_N]), float(st[_LOG_P]), float(st[_IG]),
                              float(st[_IURE]), float(pc), float(ps))
        return complex(xn), complex(xp)

    # -- the current modes, for forecasts and fits --------------------------------------

    def forced_response(self):
        """
        Return (a_n, a_p, xi_f, dxi_f/dS, flag) of the forced response now (rad, rad/m).

        Zeros when it is not carried. flag: the modes fail here, xi_f is the numerical
        solution (a_n = xi_f, a_p = 0).
        """
        st = self._st
        if not self.forced or self.samples == 0:
            return 0j, 0j, 0j, 0j, False
        an, ap = _cget(st, _F_AN), _cget(st, _F_AP)
        if st[_F_FLAG] != 0.0:
            return an, ap, _cget(st, _F_X), _cget(st, _F_DX), True
        r_n, r_p = self._r
        # a_n' = r_n a_n + g, a_p' = r_p a_p - g: the sources cancel in xi_f'.
        return an, ap, an + ap, an * r_n + ap * r_p, False

    def forced_state(self):
        """Return (xi_f, dxi_f/dS) now (rad, rad/m): what a forecast continues."""
        return self.forced_response()[2:4]

    def _forced_at(self, step):
        """Return xi_f continued `step` metres of path from the newest sample (complex)."""
        an, ap, x, dx, flag = self.forced_response()
        if flag or step == 0.0:
            return x + dx * step
        r_n, r_p = self._r
        g = _cget(self._st, _F_G)   # a' = r a + g: the source over the step too
        with np.errstate(all='ignore'):   # the array form evaluates both of its branches
            xi = complex(K.forced_step(an, r_n * step, g, g, step)
                         + K.forced_step(ap, r_p * step, -g, -g, step))
        if cmath.isfinite(xi):
            return xi
        return an * _capped_exp(r_n * step) + ap * _capped_exp(r_p * step)

    def arms(self):
        """
        Return ((m_n, dm_n/dS), (m_p, dm_p/dS)): the two mode arms now (rad, rad/m).

        xi = m_n + m_p and dxi/dS = m_n r_n + m_p r_p continue the current motion;
        `wkb.evaluate` from them on a forecast path recovers the same arms. The free
        motion's: the forced response carried beside it is `forced_response`.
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
        return float(self._st[_SIGN]) if self.samples else 1.0

    @property
    def rho_max(self):
        """Return the densest air met so far (kg/m^3)."""
        return float(self._st[_RHO_MAX]) if self.samples else 0.0

    def measure(self, t, beta, alpha, window=0.5, refit=True):
        """
        Add a measured yaw (rad, non-rolling frame) at time t; re-fit K0, K1 over it.

        The fit is the least-squares K0, K1 of K0 xi_n + K1 xi_p to the measurements of
        the last `window` seconds less the forced response carried at their instants
        (at least two, far enough apart for the modes to be distinguishable). The unit
        modes at t come from the newest sample, continued by their log-derivatives
        (|t - t_newest| <= MAX_MEASURE_OFFSET_S).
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
        step = float(self._st[_V]) * dt
        # The free modes carry what the forced response does not (as replay's fit).
        y = complex(beta, alpha) - self._forced_at(step)
        m.append((t, xn * _capped_exp(r_n * step), xp * _capped_exp(r_p * step), y))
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
        k0 = (bb * ya - ab * yb) / det
        k1 = (aa * yb - ab.conjugate() * ya) / det
        if not (cmath.isfinite(k0) and cmath.isfinite(k1) and math.isfinite(aa * bb)):
            return 'yaw_measured fit not finite (modes out of range)'
        self.K0, self.K1 = k0, k1
        self.fit_source = 'measured'
        return None

    def fit_covariance(self):
        """
        Return (C, |xi_n|, |xi_p|) of the fit to measured yaw now, or None if not fitted.

        C: the covariance of K0, K1 from the fit's residual (predict.confidence); the unit
        modes' magnitudes at the newest sample, to carry it to the bounds.
        """
        from yaw_predictor.prediction.confidence import least_squares_covariance
        if self.fit_source == 'imu':
            xn, xp = self._modes()
            return self.imu.held.covariance, abs(xn), abs(xp)
        m = self._measured
        if self.fit_source != 'measured' or len(m) < 3:
            return None
        a = np.array([[x[1], x[2]] for x in m])
        y = np.array([x[3] for x in m])
        cov = least_squares_covariance(a, y - a @ np.array([self.K0, self.K1]))
        xn, xp = self._modes()
        return cov, abs(xn), abs(xp)

    def enable_imu(self, source='both', noise=None, window=2.0, refit_interval=0.1,
                   max_gap=0.2, precision=0.02):
        """
        Fit the mode amplitudes to an IMU too (`measure_imu`; prediction/imu.py).

        source 'rates', 'accelerations' or 'both'; noise an imu.ImuNoise; window (s) of
        the sliding fit, refit_interval (s) between solves, max_gap (s) of the roll
        angle's integration; precision: the relative 1-sigma of the upper bound below
        which a new fit always replaces the one in force (else only a more precise one
        does). A fit to yaw_measured, when there is one, takes precedence.
        """
        from yaw_predictor.prediction.imu import ImuFit
        self.imu = ImuFit(source, noise, window, refit_interval, max_gap, precision)
        return self.imu

    def measure_imu(self, t, gyro, accel):
        """
        Add an Imu sample at time t; re-fit K0, K1 when a solve is due.

        gyro: body rates (p, omega.y, omega.z) in rad/s, accel: specific force (x, y, z)
        in m/s^2, REP 103 body axes; NaN for a part not provided. Solves at most every
        ImuFit.refit_interval.

        Returns None when the fit was made and taken, else why not (the sample
        refused, or kept without a fit).
        """
        fit = self.imu
        if fit is None:
            raise ValueError('measure_imu: enable_imu first')
        gated = fit.gate(t, gyro, accel)
        if isinstance(gated, str):
            self._reject(gated, 'imu')
            return gated
        p, g_ok, a_ok = gated
        rot = fit.advance_roll(t, p)
        if self.samples == 0:
            return 'no path sample yet'
        dt = t - self._t
        if abs(dt) > MAX_MEASURE_OFFSET_S:
            return (f'imu stamp {dt:+.3f} s from the newest path sample '
                    f'(more than {MAX_MEASURE_OFFSET_S} s)')
        if not (g_ok or a_ok):
            return fit.status or 'imu: no usable transverse reading'
        rho_l, kappa, omega, yn_re, yn_im, yp_re, yp_im = self._imu_terms
        xn, xp = complex(yn_re, yn_im), complex(yp_re, yp_im)   # self._modes(), compiled
        st = self._st
        r_n, r_p = complex(st[_RN_RE], st[_RN_IM]), complex(st[_RP_RE], st[_RP_IM])
        V = st[_V]
        step = V * dt
        if step != 0.0:
            xn, xp = xn * _capped_exp(r_n * step), xp * _capped_exp(r_p * step)
        xf, dxf = self._forced_pair_at(step)
        gyro_nr = complex(gyro[1], gyro[2]) * rot if g_ok else 0j
        accel_nr = complex(accel[1], accel[2]) * rot if a_ok else 0j
        fit.add(t, gyro_nr, accel_nr, rot, g_ok, a_ok,
                (V, rho_l, kappa, omega, xn, xp, r_n, r_p, xf, dxf))
        if not fit.due(t):
            return 'refit not due'
        sol = fit.fit(t)
        if sol is None:
            return fit.status
        if self.fit_source == 'measured':
            return 'yaw_measured fit takes precedence'
        # Where the window says little (high up the accelerometers see nothing and
        # the gyros nothing of a precession that has stopped turning), a fit of the
        # denser air before it is the better one: a new fit replaces the one in force
        # when it is precise to imu.precision, or more precise than that one now.
        e_n, e_p = abs(xn), abs(xp)
        rel = _relative_sigma(sol, e_n, e_p)
        held = fit.held
        if held is not None and self.fit_source == 'imu' and rel > fit.precision:
            if rel >= _relative_sigma(held, e_n, e_p):
                return 'imu fit kept: the window is less precise than the fit in force'
        fit.held = sol
        self.K0, self.K1 = sol.K0, sol.K1
        self.fit_source = 'imu'
        return None

    def _forced_pair_at(self, step):
        """Return (xi_f, xi_f') continued `step` metres from the newest sample (complex)."""
        an, ap, x, dx, flag = self.forced_response()
        if flag or step == 0.0 or not self.forced:
            return x + dx * step, dx
        r_n, r_p = self._r
        g = _cget(self._st, _F_G)
        with np.errstate(all='ignore'):
            a = complex(K.forced_step(an, r_n * step, g, g, step))
            b = complex(K.forced_step(ap, r_p * step, -g, -g, step))
        if not (cmath.isfinite(a) and cmath.isfinite(b)):
            return x + dx * step, dx
        return a + b, a * r_n + b * r_p

    def path_samples(self):
        """Return the path so far as `rebuilt` feeds it again: raw update() arguments."""
        raws = list(self.history)
        if self._last_raw is not None and (not raws or raws[-1] is not self._last_raw):
            raws.append(self._last_raw)
        return raws

    def clear_measured(self):
        """Forget the measurements (yaw and IMU) and return to the initial disturbance."""
        self._measured.clear()
        if self.imu is not None:
            self.imu.reset()
            self.imu.solution = self.imu.held = None
        self.fit_source = 'initial'
        if self._mode0 is not None:
            self._fit_initial()
