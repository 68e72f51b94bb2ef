# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The physics kernel: each formula of the theory written once, for every engine.

Every function here is plain arithmetic on its arguments with numpy ufuncs
(np.sqrt, np.exp, ...), `select` for a choice and np.interp / np.searchsorted for
tables, so the same source

- broadcasts over numpy arrays when called from Python (the batch prediction, the
  numpy map engine, the forecast, the simulator's truth, identify), and
- compiles with numba when called from numba code (`numba.extending.register_jitable`:
  the numba map engine, the compiled batch and streaming steps), with no second copy.

Without numba the decorator is the identity and the numpy path is all there is.
Branches on the data go through `select` (np.where on arrays, a plain conditional on
compiled scalars); a Python `if` appears only on a model switch that is one scalar
for a whole call. Units: SI and radians; S is the distance flown along the path (m)
and ' = d/dS.

Equations (Stone, the seed paper; derivations in docs/theory.md, docs/curvature.md and
the docstrings):
- Eq. 4: D, M, T, G (`eq4_dmt`, `eq4_g`); Eq. 3's P = rho D + pg - i G, Q = -rho (M + i G T).
- Gravity's share of Re P, pg = -g sin(gamma)/V^2 (`gravity_damping`), g(h) inverse-square.
- Eq. 23-26, the normal form u^2 = Q - P^2/4 - P'/2 with the corrected k D/2 (`normal_form_u2`).
- Eq. 28, the WKB error from F = u^2 and its S-derivatives (`eq28_delta`), F' and F''
  from the local state (`local_f_terms`).
- Eq. 29/42, the modes: log-derivatives (`mode_log_derivatives`), rates (`modal_rates`),
  envelopes (`mode_log_amplitudes`), the regime rule (`oscillatory`, `regime`).
- Eq. 22, 36, 41 and the cubic with gravity: the critical density (`critical_*`).
- The point-mass coast with S as the variable (`coast_rhs`), the spin models (`roll_rate`).
"""

import numpy as np

from yaw_predictor.theory import jit  # noqa: F401 (keys compiled engines' caches on this file)

try:
    from numba.extending import overload, register_jitable
except ImportError:   # numba absent: the numpy broadcast is the only engine
    overload = None

    def register_jitable(*args, **kwargs):
        """Return the function itself (no compiler)."""
        if len(args) == 1 and callable(args[0]) and not kwargs:
            return args[0]
        return lambda fn: fn

HAVE_NUMBA = overload is not None
jitable = register_jitable

G0 = 9.80665              # m/s^2, standard gravity at sea level
EARTH_RADIUS = 6371000.0  # m, mean radius of a spherical earth
MIN_SPEED = 10.0          # m/s: below this S stops being a useful independent variable
TINY = 1e-300             # floor of magnitudes whose log is taken or that divide once
F_FLOOR = 1e-100          # floor of |F| (1/m^2) where F^3 divides (`safe_f`)
LOG_CAP = 690.0           # exp(690) ~ 1e300: amplitudes are capped below overflow
REGIME_CONVERGENT, REGIME_DIVERGENT, REGIME_NON_OSCILLATORY = 0, 1, 2
REGIME_NAMES = ('convergent', 'divergent', 'non-oscillatory')
TRUST_LIMIT = 0.1         # |delta| above this: the approximation is not trusted (docs/theory.md)
# Spin models (trajectory.SPIN_MODELS): p/V held, p held, p decaying in time.
SPIN_CONSTANT_P_OVER_V, SPIN_CONSTANT_P, SPIN_DECAYING = 0, 1, 2
SPIN_MODELS = ('constant_p_over_v', 'constant_p', 'decaying')
# Why a coast ends, by code: every coast integrator's (trajectory, maps, forecast, 6-DOF).
COAST_APOGEE, COAST_UNTIL_ALTITUDE, COAST_GROUND, COAST_MIN_SPEED = 0, 1, 2, 3
COAST_END_REASONS = ('apogee', 'until_altitude', 'ground', 'min_speed')
KD_CORRECTED, KD_PRINTED = 0.5, 1.0   # the factor c of c k D (docs/theory.md: Eq. 23-26)


def select(cond, a, b):
    """Return a where cond else b (np.where; a conditional in compiled scalar code)."""
    return np.where(cond, a, b)


if HAVE_NUMBA:
    @overload(select)
    def _select_compiled(cond, a, b):
        def impl(cond, a, b):
            return a if cond else b
        return impl


def any_nonzero(x):
    """Tell whether any element of x is nonzero (a plain test on compiled scalars)."""
    return bool(np.any(np.asarray(x) != 0.0))


if HAVE_NUMBA:
    @overload(any_nonzero)
    def _any_nonzero_compiled(x):
        def impl(x):
            return x != 0.0
        return impl


def modulus(z):
    """
    Return |z| of complex z (np.abs; compiled: sqrt(re^2 + im^2) where that is exact).

    Compiled, the sum of squares is used for 1e-150 < max(|re|, |im|) < 1e150, where it
    neither overflows nor underflows (within an ulp of hypot); hypot elsewhere.
    """
    return np.abs(z)


if HAVE_NUMBA:
    @overload(modulus)
    def _modulus_compiled(z):
        def impl(z):
            a, b = abs(z.real), abs(z.imag)
            m = max(a, b)
            if 1e-150 < m < 1e150:
                return np.sqrt(a * a + b * b)
            return np.hypot(a, b)
        return impl


@jitable
def reciprocal(z):
    """1 / z (complex) as conj(z) / |z|^2: for 1e-150 < |z| < 1e150 (no overflow there)."""
    a, b = z.real, z.imag
    d = 1.0 / (a * a + b * b)
    return a * d - 1j * (b * d)


def kd_factor(printed):
    """Return c of the c k D term: 1/2 (derived), or 1 as the paper prints it."""
    return KD_PRINTED if printed else KD_CORRECTED


# --- environment ----------------------------------------------------------------------

@jitable
def gravity(h):
    """Inverse-square gravity g(h) = g0 (R / (R + h))^2 (m/s^2) at altitude h (m)."""
    q = EARTH_RADIUS / (EARTH_RADIUS + h)
    return G0 * (q * q)


@jitable
def table_cell(x, xs):
    """Return (i, f): x lies a fraction f in [0, 1] from xs[i] to xs[i + 1] (held outside)."""
    n = xs.shape[0]
    i = np.minimum(np.maximum(np.searchsorted(xs, x, 'right') - 1, 0), n - 2)
    x0 = xs[i]
    f = (x - x0) / (xs[i + 1] - x0)
    return i, np.minimum(np.maximum(f, 0.0), 1.0)


@jitable
def lerp(ys, i, f):
    """Linear interpolation in table ys at cell (i, f) of `table_cell`."""
    y0 = ys[i]
    return y0 + f * (ys[i + 1] - y0)


def cell_index(x):
    """Return floor(x) as an index (x >= 0): an intp array, an int in compiled code."""
    return np.asarray(x).astype(np.intp)


if HAVE_NUMBA:
    @overload(cell_index)
    def _cell_index_compiled(x):
        def impl(x):
            return int(x)
        return impl


@jitable
def uniform_cell(x, x0, inv_step, last):
    """
    `table_cell` on nodes x0 + j / inv_step, j = 0 .. last + 1, by index arithmetic.

    Held outside the nodes; a NaN x gives cell 0 with f NaN (so NaN values).
    """
    q = np.minimum(np.maximum((x - x0) * inv_step, 0.0), last + 1.0)
    ok = q == q
    i = np.minimum(cell_index(select(ok, q, 0.0)), last)
    return i, select(ok, q - i, np.nan)


@jitable
def atmosphere_in_cell(table, i, f):
    """`atmosphere_at` at cell (i, f) of the table's altitude row (`table_cell`)."""
    return (np.exp(lerp(table[1], i, f)), lerp(table[2], i, f), lerp(table[3], i, f),
            lerp(table[4], i, f))


@jitable
def atmosphere_at(h, table):
    """
    Density (kg/m^3), d ln rho/dh (1/m), d^2 ln rho/dh^2 (1/m^2), speed of sound (m/s).

    table: rows (h, ln rho, slope, curvature, a) over evenly spaced altitude nodes (m),
    the atmosphere's own table (atmosphere.py); linear between nodes, held outside them.
    """
    h0 = table[0, 0]
    i, f = uniform_cell(h, h0, 1.0 / (table[0, 1] - h0), table.shape[1] - 2)
    return atmosphere_in_cell(table, i, f)


@jitable
def mach_table(mach, knots, values, count):
    """
    Return a coefficient over Mach: linear between its `count` knots, held outside them.

    By `table_cell` and `lerp` rather than np.interp: one search and no slice of values,
    cheaper per point in compiled code; the same values as np.interp to rounding.
    """
    if count == 1:
        return values[0] + 0.0 * mach
    i, f = table_cell(mach, knots[:count])
    return lerp(values, i, f)


# --- Eq. 4 ------------------------------------------------------------------------------

@jitable
def aero_at(mach, aero):
    """
    Return the five aero coefficients at Mach `mach` from a packed table (Vehicle.pack).

    aero: (knots, values, counts) with rows in vehicle.AERO_KEYS order
    (CN_alpha, CD, CM_alpha, CMq_plus_CMalphadot, CMp_alpha).
    """
    knots, values, counts = aero
    return (mach_table(mach, knots[0], values[0], counts[0]),
            mach_table(mach, knots[1], values[1], counts[1]),
            mach_table(mach, knots[2], values[2], counts[2]),
            mach_table(mach, knots[3], values[3], counts[3]),
            mach_table(mach, knots[4], values[4], counts[4]))


@jitable
def eq4_dmt(cna, cd, cma, cmq, cmp, mass_props):
    """
    Eq. 4: D (m^2/kg), M (m/kg), T (m^2/kg) from the coefficients.

    mass_props: (A m^2, l m, m kg, Ix kg m^2, I kg m^2). kt^2 = I/(m l^2), ka^2 = Ix/(m l^2);
    D = (A/2m)[CN_alpha - 2 CD - kt^-2 (CMq + CMalphadot)], M = A l CM_alpha / (2 I),
    T = (A/2m)[CN_alpha - CD + ka^-2 CMp_alpha].
    """
    area, length, mass, ix, iy = (mass_props[0], mass_props[1], mass_props[2],
                                  mass_props[3], mass_props[4])
    a = area / (2.0 * mass)
    ml2 = mass * length * length
    D = a * (cna - 2.0 * cd - cmq / (iy / ml2))
    M = area * length * cma / (2.0 * iy)
    T = a * (cna - cd + cmp / (ix / ml2))
    return D, M, T


@jitable
def eq4_g(roll_rate, speed, mass_props):
    """Eq. 4: G = (p / V)(Ix / I) (1/m) from the roll rate (rad/s) and speed (m/s)."""
    return roll_rate / speed * (mass_props[3] / mass_props[4])


# --- the coast ----------------------------------------------------------------------

@jitable
def gravity_damping(h, speed, sin_gamma):
    """
    Gravity's share of Re P, pg = -g sin(gamma) / V^2 (1/m).

    Turning I theta_tt into S brings theta'' + (V'/V) theta', and on a coast
    V'/V = -(rho A / 2m) CD - g sin(gamma) / V^2; Eq. 3's rho D keeps only the drag part.
    """
    return gravity_share(gravity(h), speed, sin_gamma)


@jitable
def gravity_turn(h, speed, cos_gamma):
    """dgamma/dS of a point-mass coast, -(g / V^2 - 1 / (R + h)) cos(gamma) (1/m)."""
    return -(gravity(h) / (speed * speed) - 1.0 / (EARTH_RADIUS + h)) * cos_gamma


@jitable
def coast_rhs(h, speed, gamma, rho, cd, drag):
    """
    Return the point-mass coast's derivatives in S: (dt/dS, dh/dS, dV/dS, dgamma/dS).

    dV/dS = -rho V (A/2m) CD - g sin(gamma) / V; drag = A / (2m) (m^2/kg), cd at the
    local Mach number, rho at h (the caller's lookups).
    """
    sg = np.sin(gamma)
    return (1.0 / speed, sg, -rho * speed * drag * cd - gravity(h) * sg / speed,
            gravity_turn(h, speed, np.cos(gamma)))


@jitable
def roll_rate(model, p0, speed, speed0, time, decay_time):
    """Roll rate (rad/s) of a spin model: p/V held, p held, or p0 exp(-t / decay_time)."""
    if model == SPIN_CONSTANT_P_OVER_V:
        return p0 * (speed / speed0)
    if model == SPIN_DECAYING:
        return p0 * np.exp(-time / decay_time)
    return p0 + 0.0 * speed


@jitable
def density_gradient(slope, sin_gamma):
    """Return k = -d(ln rho)/dS = -(d ln rho/dh) sin(gamma) (1/m)."""
    return -slope * sin_gamma


@jitable
def density_gradient_rate(slope, curvature, sin_gamma, cos_gamma, dgamma_ds):
    """dk/dS = -(d^2 ln rho/dh^2) sin^2(gamma) - (d ln rho/dh) cos(gamma) dgamma/dS."""
    return -curvature * sin_gamma * sin_gamma - slope * cos_gamma * dgamma_ds


# --- the normal form and the WKB modes (Eq. 23-29, 42) --------------------------------

@jitable
def damping_re_p(rho, D, pg):
    """Re P of Eq. 3 (1/m): rho D, plus gravity's share pg (0: the paper's P)."""
    return rho * D + pg


@jitable
def normal_form_u2(rho, k, D, M, T, G, dD_ds, dG_ds, c, pg, dpg_ds):
    """
    u^2 = Q - P^2/4 - P'/2 of Eq. 3 (corrected Eq. 24/26) as (real, imag), 1/m^2.

    With P = rho D + pg - i G, Q = -rho (M + i G T), rho' = -k rho:
        u^2 = G^2/4 + rho (c k D - M) - (rho D + pg)^2/4 - (rho D' + pg')/2
              + i [rho G (D/2 - T) + (G' + pg G)/2],
    c = 1/2 as derived (1 as printed, `kd_factor`); pg = 0 is the paper's Eq. 3.
    """
    p = rho * D + pg
    re = 0.25 * G * G + rho * (c * k * D - M) - 0.25 * p * p - 0.5 * (rho * dD_ds + dpg_ds)
    im = rho * G * (0.5 * D - T) + 0.5 * (dG_ds + pg * G)
    return re, im


@jitable
def normal_form_u2_rate(rho, k, D, M, T, G, dD_ds, dM_ds, dT_ds, dG_ds, c, pg, dpg_ds):
    """
    dF/dS of F = u^2 (`normal_form_u2`) by the chain rule, as (real, imag), 1/m^3.

    Through rho (rho' = -k rho) and the coefficients' S-derivatives; k' and the second
    derivatives (D'', pg'') left out, which keeps noisy measured samples undifferenced.
    With p = rho D + pg and r1 = rho' = -k rho:
        Re F' = r1 (c k D - M - p D/2 - D'/2) + (c k rho - rho p/2) D' - rho M'
                + G G'/2 - p pg'/2,
        Im F' = r1 G (D/2 - T) + rho G (D'/2 - T') + (rho (D/2 - T) + pg/2) G' + G pg'/2.
    """
    p = rho * D + pg
    r1 = -k * rho
    half_d_t = 0.5 * D - T
    re = (r1 * (c * k * D - M - 0.5 * p * D - 0.5 * dD_ds) + (rho * c * k - 0.5 * rho * p) * dD_ds
          - rho * dM_ds + 0.5 * G * dG_ds - 0.5 * p * dpg_ds)
    im = (r1 * G * half_d_t + rho * G * (0.5 * dD_ds - dT_ds)
          + (rho * half_d_t + 0.5 * pg) * dG_ds + 0.5 * G * dpg_ds)
    return re, im


@jitable
def local_f_terms(rho, k, dk_ds, D, M, T, G, c):
    """
    F = u^2, F' and F'' (complex) from the local state, for Eq. 28 on measured paths.

    F = G^2/4 + rho A - rho^2 D^2/4 with A = c k D - M + i G (D/2 - T); rho' = -k rho,
    rho'' = (k^2 - k') rho, A' = c k' D; D, M, T, G locally constant:
        F' = rho' A + rho A' - rho rho' D^2/2,
        F'' = rho'' A + 2 rho' A' - (rho'^2 + rho rho'') D^2/2.
    """
    a = (c * k * D - M) + 1j * (G * (0.5 * D - T))
    a1 = c * dk_ds * D
    r1 = -k * rho
    r2 = (k * k - dk_ds) * rho
    d2 = D * D
    F = 0.25 * G * G + rho * a - 0.25 * rho * rho * d2
    F1 = r1 * a + rho * a1 - 0.5 * rho * r1 * d2
    F2 = r2 * a + 2.0 * r1 * a1 - 0.5 * (r1 * r1 + rho * r2) * d2
    return F, F1, F2


@jitable
def safe_f(F):
    """
    F with |F| < F_FLOOR replaced by F_FLOOR (where it divides: Eq. 28 divides by F^3).

    The floor is 1e-100 (1/m^2), not TINY: TINY^3 underflows to 0 and compiled complex
    division raises on 0 where numpy returns inf.
    """
    # |F| < F_FLOOR by the squared modulus: no hypot, and F_FLOOR^2 = 1e-200 is normal.
    return select(F.real * F.real + F.imag * F.imag < F_FLOOR * F_FLOOR, F_FLOOR + 0j, F)


@jitable
def eq28_delta(F, F1, F2):
    """
    Eq. 28 in terms of F = u^2: delta = 5 F'^2 / (16 F^3) - F'' / (4 F^2) (complex).

    As (5/16) F'^2 z^3 - (1/4) F'' z^2 with z = 1/F: one complex division, not three.
    """
    z = reciprocal(safe_f(F))   # |F| >= F_FLOOR; |F| of a flight is far below 1e150
    z2 = z * z
    return (0.3125 * F1 * F1 * z - 0.25 * F2) * z2


@jitable
def log_rate(F, dF):
    """Return Re(F'/F) (1/m), the rate of ln|F| along S, in real arithmetic."""
    mod2 = F.real * F.real + F.imag * F.imag
    return (dF.real * F.real + dF.imag * F.imag) / np.maximum(mod2, F_FLOOR * F_FLOOR)


@jitable
def complex_sqrt(re, im):
    """
    Principal square root (v, w) of re + i im, v >= 0, from real functions.

    w = im / (2 v) keeps its digits where |im| << re (the usual small Magnus term); the
    other form, sqrt((mod - re) / 2), is the accurate one where re < 0 or v = 0. On the
    negative real axis (im = 0: a body with no spin and no Magnus moment) the root is
    +i sqrt(-re) whatever the sign of the zero: im + 0.0 is +0.0 for im = -0.0, which
    the arithmetic of one engine or another gives, so w keeps its sign along the path.
    """
    mod = np.sqrt(re * re + im * im)
    v = np.sqrt(np.maximum(0.5 * (mod + re), 0.0))
    other = np.copysign(np.sqrt(np.maximum(0.5 * (mod - re), 0.0)), im + 0.0)
    w = select(np.logical_and(re >= 0.0, v > 0.0), im / select(v > 0.0, 2.0 * v, 1.0), other)
    return v, w


@jitable
def modal_root(re, im, sign):
    """Return u = v + i w on the branch sign(v) = sign (+-1, that of G): Eq. 42's labelling."""
    v, w = complex_sqrt(re, im)
    return sign * v, sign * w


@jitable
def branch_sign(G):
    """
    Return the sign of Re u that labels the nutation mode: that of G (+1 for G = 0).

    Every engine takes it at the first sample of the path and keeps it (the streaming
    one cannot know more), so the nutation and precession labels never swap.
    """
    return select(G >= 0.0, 1.0, -1.0)


@jitable
def modal_rates(G, v):
    """Eq. 42: nutation and precession rates G/2 + v, G/2 - v (rad/m; times V: rad/s)."""
    return 0.5 * G + v, 0.5 * G - v


@jitable
def mode_log_derivatives(re_p, G, F, dF_ds, u):
    """
    d(ln xi_n)/dS, d(ln xi_p)/dS (complex, 1/m) of the WKB modes (Eq. 29).

    xi_(n,p) = exp(-1/2 Int Re P dS + i/2 Int G dS +- i Int u dS) / u^(1/2), Re P = rho D + pg.
    """
    common = -0.5 * re_p + 0.5j * G - 0.25 * (dF_ds * reciprocal(safe_f(F)))
    return common + 1j * u, common - 1j * u


@jitable
def fit_two_modes(xi, dxi_ds, mode_n, mode_p, r_n, r_p):
    """
    Return K0, K1 with K0 xi_n + K1 xi_p = xi and K0 xi_n r_n + K1 xi_p r_p = dxi/dS.

    mode_n, mode_p: the unit modes' values at the point; r_n, r_p their log-derivatives
    (`mode_log_derivatives`). Where the modes coincide (u = 0) or vanish, K = 0 (the
    regime there is non-oscillatory).
    """
    det = r_n - r_p
    bad = np.logical_or(np.abs(det) < TINY,
                        np.logical_or(np.abs(mode_n) < TINY, np.abs(mode_p) < TINY))
    det1 = select(bad, 1.0 + 0j, det)
    k0 = select(bad, 0j, (dxi_ds - r_p * xi) / (select(bad, 1.0 + 0j, mode_n) * det1))
    k1 = select(bad, 0j, (r_n * xi - dxi_ds) / (select(bad, 1.0 + 0j, mode_p) * det1))
    return k0, k1


@jitable
def mode_log_amplitudes(int_re_p, mod_f, int_w):
    """
    ln|xi_n|, ln|xi_p| of the unit modes: -1/2 Int Re P - 1/4 ln|F| -+ Int w.

    Magnus' w = Im u damps one mode and drives the other (Eq. 66 with 2k for 2^k).
    """
    base = -0.5 * int_re_p - 0.25 * np.log(np.maximum(mod_f, TINY))
    return base - int_w, base + int_w


@jitable
def half_phase(v, w, sign):
    """
    Return exp(-i arg(u) / 2) as (cos, sin) parts, on a branch continuous along the path.

    From the principal root u_p = sign * u (Re u_p >= 0, so its square root has no branch
    cut on the path); the constant factor of `sign` is absorbed by K0, K1. Eq. 29's
    u^(-1/2) is |F|^(-1/4) (in `mode_log_amplitudes`) times this phase.
    """
    a, b = complex_sqrt(sign * v, sign * w)
    norm = np.maximum(np.sqrt(a * a + b * b), TINY)
    return a / norm, -b / norm


@jitable
def mode_values(e_n, e_p, int_g, int_v, pc, ps):
    """
    Eq. 29's unit-amplitude modes xi_n, xi_p (complex) from their magnitudes e_n, e_p.

    xi_(n,p) = e_(n,p) exp(i (Int G dS / 2 +- Int v dS)) (pc + i ps), with (pc, ps)
    from `half_phase`; the phases by real cos/sin (four calls, not two complex exps).
    """
    gh = 0.5 * int_g
    cg, sg, cv, sv = np.cos(gh), np.sin(gh), np.cos(int_v), np.sin(int_v)
    # e^{i(g +- v)} = (cg cv -+ sg sv) + i (sg cv +- cg sv), then times (pc + i ps).
    p_, q_, r_, t_ = cg * cv, sg * sv, sg * cv, cg * sv
    rn, in_, rp, ip = p_ - q_, r_ + t_, p_ + q_, r_ - t_
    return (e_n * ((rn * pc - in_ * ps) + 1j * (rn * ps + in_ * pc)),
            e_p * ((rp * pc - ip * ps) + 1j * (rp * ps + ip * pc)))


@jitable
def unit_modes(ln_n, ln_p, int_g, int_v, pc, ps):
    """
    Eq. 29's unit-amplitude modes xi_n, xi_p (complex) from their log-amplitudes.

    `mode_values` of exp(ln_(n,p)), the log-amplitudes capped at LOG_CAP.
    """
    return mode_values(scaled_amplitude(1.0, ln_n), scaled_amplitude(1.0, ln_p), int_g,
                       int_v, pc, ps)


@jitable
def modal_motion(e_n, e_p, k0, k1, int_g, int_v, pc, ps):
    """
    Return the motion's two parts K0 xi_n, K1 xi_p (complex, rad); the motion is their sum.

    e_n, e_p: the unit modes' magnitudes (exp of their log-amplitudes, `mode_values`).
    """
    y_n, y_p = mode_values(e_n, e_p, int_g, int_v, pc, ps)
    return k0 * y_n, k1 * y_p


@jitable
def scaled_amplitude(abs_k, log_amp):
    """|K| exp(log_amp) (rad), capped at exp(LOG_CAP) instead of overflowing."""
    return abs_k * np.exp(np.minimum(log_amp, LOG_CAP))


@jitable
def growth_rate(amp_n, amp_p, re_p, dlnf_re, w):
    """
    Return d ln(upper)/dS (1/m) of the bound |K0 xi_n| + |K1 xi_p|.

    Each mode grows at -Re P/2 - Re(F'/F)/4 -+ w; dlnf_re = Re(F'/F).
    """
    common = -0.5 * re_p - 0.25 * dlnf_re
    return (amp_n * (common - w) + amp_p * (common + w)) / np.maximum(amp_n + amp_p, TINY)


@jitable
def oscillatory(re_u2, G, M):
    """
    Tell where the WKB form describes an oscillation: Re u^2 > 0, unless G = 0, M >= 0.

    A non-rolling body without a restoring moment (M >= 0) never oscillates, whatever
    the sign of u^2 (its real solutions have at most one zero; test_table1): the WKB
    u^2 > 0 there (k D/2 > M) is an artefact.
    """
    return np.logical_and(re_u2 > 0.0, np.logical_not(np.logical_and(G == 0.0, M >= 0.0)))


@jitable
def regime(is_oscillatory, growth):
    """Regime code (REGIME_NAMES): non-oscillatory, else divergent where the bound grows."""
    return select(is_oscillatory,
                  select(growth > 0.0, REGIME_DIVERGENT, REGIME_CONVERGENT),
                  REGIME_NON_OSCILLATORY)


@jitable
def pitch_frequency(rho, M, speed):
    """Return the non-rolling pitch frequency sqrt(-rho M) V (rad/s); 0 where M >= 0 or rho = 0."""
    return np.sqrt(np.maximum(-rho * M, 0.0)) * speed


@jitable
def damping_ratio(rho, D, M):
    """Return the pitch damping ratio rho D / (2 sqrt(-rho M)); 0 where M >= 0 or rho = 0."""
    wp = np.sqrt(np.maximum(-rho * M, 0.0))
    return rho * D / (2.0 * select(wp > 0.0, wp, 1.0)) * select(wp > 0.0, 1.0, 0.0)


@jitable
def eq43_amplitude_ratio(rho, k, D, M, G, c):
    """
    Eq. 43, E / E_vacuum in the exponential atmosphere (c k D as `normal_form_u2`).

    exp(rho D / 2k) / {1 + 4 rho (c k D - M) / G^2 - rho^2 D^2 / G^2}^(1/4); valid where
    the spin term G (T - D/2) is negligible and G != 0.
    """
    return np.exp(rho * D / (2.0 * k)) / (
        1.0 + 4.0 * rho * (c * k * D - M) / (G * G) - (rho * D / G) ** 2) ** 0.25


# --- the critical density (Eq. 22, 36, 41, the cubic with gravity) --------------------

@jitable
def eq22(k, D):
    """Eq. 22, the non-rolling Kummer result: rho_cr = k / (2 D) (kg/m^3)."""
    return k / (2.0 * D)


@jitable
def critical_coefficients(k, D, M, G, c, pg):
    """
    (a3, a2, a1, a0) of the critical-density cubic a3 rho^3 + a2 rho^2 + a1 rho + a0.

    The envelope E = exp(-1/2 Int Re P) F^(-1/4) (G (T - D/2) and pg's own terms in F
    left out) has dE/dS = 0 where -2 Re P F = F'. With pg = 0 and rho' = -k rho this is
    rho times the quadratic of Eq. 36 (G = 0) / Eq. 41,
        (D^3/2) rho^2 + (2 D M - (2c + 1/2) k D^2) rho + (c k^2 D - k M - D G^2/2) = 0;
    pg adds pg D^2/2 to the rho^2 term, -2 pg (c k D - M) to the rho term and the
    constant -pg G^2/2 of the cubic (returned as a0; the quadratic's terms shift up).
    """
    q2 = 0.5 * D * D * D
    q1 = 2.0 * D * M - (2.0 * c + 0.5) * k * D * D + 0.5 * pg * D * D
    q0 = c * k * k * D - k * M - 0.5 * D * G * G - 2.0 * pg * (c * k * D - M)
    return q2, q1, q0, -0.5 * pg * G * G


@jitable
def critical_roots(k, D, M, G, c, pg):
    """
    Return the two roots (kg/m^3, NaN where complex) of the critical-density condition.

    The quadratic part by the cancellation-free q = -(q1 + sign(q1) sqrt(disc)) / 2,
    r = q / q2, q0 / q; where pg != 0 each root is polished by three Newton steps on
    the full cubic (its third root, near pg G^2 / (2 q0), is of order 1e-12 kg/m^3 or
    less: no ascent turns there). q2 = 0 (D = 0): the linear root.
    """
    q2, q1, q0, b0 = critical_coefficients(k, D, M, G, c, pg)
    disc = q1 * q1 - 4.0 * q2 * q0
    sq = np.sqrt(select(disc >= 0.0, disc, np.nan))
    q = -0.5 * (q1 + select(q1 >= 0.0, 1.0, -1.0) * sq)
    r1 = select(q2 != 0.0, q / select(q2 != 0.0, q2, 1.0),
                select(q1 != 0.0, -q0 / select(q1 != 0.0, q1, 1.0), np.nan))
    r2 = select(np.logical_and(q2 != 0.0, q != 0.0), q0 / select(q != 0.0, q, 1.0), np.nan)
    if not any_nonzero(pg):
        return r1, r2
    p1, p2 = r1, r2
    for _ in range(3):
        f1 = ((q2 * p1 + q1) * p1 + q0) * p1 + b0
        d1 = (3.0 * q2 * p1 + 2.0 * q1) * p1 + q0
        p1 = select(d1 != 0.0, p1 - f1 / select(d1 != 0.0, d1, 1.0), p1)
        f2 = ((q2 * p2 + q1) * p2 + q0) * p2 + b0
        d2 = (3.0 * q2 * p2 + 2.0 * q1) * p2 + q0
        p2 = select(d2 != 0.0, p2 - f2 / select(d2 != 0.0, d2, 1.0), p2)
    return select(pg != 0.0, p1, r1), select(pg != 0.0, p2, r2)


@jitable
def physical_critical_density(k, D, M, T, G, rho_max, c, pg):
    """
    Return the physical critical density (kg/m^3), NaN where there is none.

    Physical: real, 0 < rho <= rho_max (the densest air of the flight) and oscillatory
    there (Re u^2 > 0); the other root, near -4 M / D^2, is hundreds of kg/m^3. If both
    qualify, the densest, which an ascent meets first; none: "may be trivial or
    physically impossible", as the paper says.
    """
    r1, r2 = critical_roots(k, D, M, G, c, pg)
    re1, _ = normal_form_u2(r1, k, D, M, T, G, 0.0, 0.0, c, pg, 0.0)
    re2, _ = normal_form_u2(r2, k, D, M, T, G, 0.0, 0.0, c, pg, 0.0)
    ok1 = np.logical_and(np.logical_and(r1 > 0.0, r1 <= rho_max), re1 > 0.0)
    ok2 = np.logical_and(np.logical_and(r2 > 0.0, r2 <= rho_max), re2 > 0.0)
    both = select(r1 >= r2, r1, r2)
    return select(np.logical_and(ok1, ok2), both,
                  select(ok1, r1, select(ok2, r2, np.nan)))


# --- Eq. 3 itself, Eq. 4 inverted, gravity's share for a given g ----------------------

@jitable
def eq3_pq(rho, D, M, T, G, pg):
    """
    Eq. 3's coefficients, xi'' + P xi' + Q xi = 0: (P, Q) complex (1/m, 1/m^2).

    P = rho D + pg - i G, Q = -rho (M + i G T); pg, gravity's share of the damping
    (`gravity_damping`), 0 for the paper's equation.
    """
    return damping_re_p(rho, D, pg) - 1j * G, -rho * (M + 1j * G * T)


@jitable
def gravity_share(g, speed, sin_gamma):
    """`gravity_damping` for a given gravity g (m/s^2): -g sin(gamma) / V^2 (1/m)."""
    return -g * sin_gamma / (speed * speed)


@jitable
def eq4_cmq(D, cna, cd, mass_props):
    """Eq. 4 solved for CMq + CMalphadot: kt^2 (CN_alpha - 2 CD - 2 m D / A)."""
    kt2 = mass_props[4] / (mass_props[2] * mass_props[1] * mass_props[1])
    return kt2 * (cna - 2.0 * cd - 2.0 * mass_props[2] * D / mass_props[0])


@jitable
def eq4_cmp(T, cna, cd, mass_props):
    """Eq. 4 solved for CMp_alpha: ka^2 (2 m T / A - CN_alpha + CD)."""
    ka2 = mass_props[3] / (mass_props[2] * mass_props[1] * mass_props[1])
    return ka2 * (2.0 * mass_props[2] * T / mass_props[0] - cna + cd)


# --- the path's curvature as a forcing of Eq. 3 (docs/curvature.md) -------------------

@jitable
def path_turn_rate(dgamma_ds, h, cos_gamma):
    """
    Omega (1/m): the rate in S at which the velocity turns down in inertial space.

    gamma is measured from the local horizontal, which itself turns by cos(gamma)/(R + h)
    per metre over a spherical earth: Omega = -(dgamma/dS - cos(gamma) / (R + h)). On the
    point-mass coast (`gravity_turn`) Omega = g cos(gamma) / V^2.
    """
    return -(dgamma_ds - cos_gamma / (EARTH_RADIUS + h))


@jitable
def coast_turn_rate_ds(h, speed, sin_gamma, cos_gamma, dln_v_ds):
    """
    dOmega/dS (1/m^2) of the point-mass coast's Omega = g cos(gamma) / V^2.

    Differentiated along the coast: g' = -2 g sin(gamma) / (R + h) (inverse square),
    (cos gamma)' = -sin(gamma) dgamma/dS (`gravity_turn`), V' / V = dln_v_ds (drag and
    gravity: -rho (A/2m) CD + pg). No samples are differenced, so sensor noise in V does
    not reach the forcing's i Omega' term.
    """
    g_v2 = gravity(h) / (speed * speed)
    dgam = gravity_turn(h, speed, cos_gamma)
    return g_v2 * (-2.0 * sin_gamma * cos_gamma / (EARTH_RADIUS + h) - sin_gamma * dgam
                   - 2.0 * cos_gamma * dln_v_ds)


@jitable
def half_area_per_mass(mass_props):
    """Return A / (2 m) (m^2/kg), the factor of every aerodynamic force per rho V^2 C."""
    return mass_props[0] / (2.0 * mass_props[2])


@jitable
def coast_speed_log_rate(rho, cd, drag, pg):
    """V'/V = d ln V / dS of the coast (1/m): -rho (A/2m) CD plus gravity's share pg."""
    return -rho * drag * cd + pg


@jitable
def normal_force_slope(rho, speed, cna, mass_props):
    """
    Return kappa = rho V^2 (A/2m) CN_alpha: the transverse specific force per radian of yaw.

    The accelerometers' -kappa xi (docs/theory.md, the IMU kinematics), m/s^2 per rad.
    """
    return rho * speed * speed * half_area_per_mass(mass_props) * cna


@jitable
def eq4_lift(cna, cd, mass_props):
    """Lift slope per density, (A/2m)(CN_alpha - CD) (m^2/kg): the velocity's turn by the yaw."""
    return half_area_per_mass(mass_props) * (cna - cd)


@jitable
def curvature_forcing(omega, domega_ds, re_p, rho, lift, G):
    """
    Right-hand side f (complex, 1/m) of Eq. 3 forced by the turning path.

    xi'' + P xi' + Q xi = f. The velocity turns by Gamma = i Omega (per metre; i: the
    direction of gravity across the path, alpha > 0 nose up) besides the lift's turn;
    the body, held by the moments, follows through mu = xi' + rho lift xi - Gamma, so
        f = Gamma' + (V'/V + rho h_q - i G) Gamma,  V'/V + rho h_q = Re P - rho lift,
          = i Omega' + i (Re P - rho lift) Omega + G Omega,
    with h_q = -(A/2m) kt^-2 CMq (all of CMq + CMalphadot taken as CMq) and Re P =
    rho D + pg (`damping_re_p`, gravity's share included: V'/V holds it).
    """
    return G * omega + 1j * (domega_ds + (re_p - rho * lift) * omega)


@jitable
def repose_yaw(f, rho, M, T, G):
    """
    Return the quasi-steady (repose) yaw f / Q, Q = -rho (M + i G T) (complex, rad).

    Eq. 3's particular solution where f changes slowly against the modal rates; for a
    spinning body f ~ G Omega gives the classical yaw of repose, -G Omega / (rho M).
    """
    return f / (-rho * (M + 1j * G * T))


@jitable
def eq3_acceleration(xi, dxi, P, Q, f):
    """Return xi'' of the forced Eq. 3, f - P xi' - Q xi (complex, rad/m^2); f = 0 unforced."""
    return f - P * dxi - Q * xi


@jitable
def forced_source(f, u):
    """
    Variation of parameters on the WKB modes: the sources f / (2 i u) of a_n, -a_p.

    xi_f = a_n + a_p, a_(n,p)(S) = +-Int y_(n,p)(S) / y_(n,p)(s) f(s) / (2 i u(s)) ds
    (the Wronskian of the unit modes is -2 i u y_n y_p); u on the nutation branch.
    """
    return f / (2j * select(modulus(u) > TINY, u, TINY + 0j))


PHI_SERIES_BELOW = 0.2   # |z| under which phi1, phi2 come from their Taylor series


@jitable
def phi_series(z):
    """
    Taylor series phi1 = sum z^k / (k+1)!, phi2 = sum (k+1) z^k / (k+2)! (ten terms).

    For |z| < PHI_SERIES_BELOW, where the closed forms of `phi_functions` cancel.
    """
    s1 = 0j
    s2 = 0j
    c1 = 1.0 / 3628800.0   # 1/10!, then 1/(k+1)! down to 1
    c2 = 1.0 / 39916800.0  # 1/11!, then 1/(k+2)! down to 1/2
    for k in range(9, -1, -1):
        s1 = s1 * z + c1
        s2 = s2 * z + (k + 1.0) * c2
        c1 *= k + 1.0
        c2 *= k + 2.0
    return s1, s2


@jitable
def phi_closed(z, ez):
    """Return the closed forms phi1 = (e^z - 1) / z, phi2 = (e^z (z - 1) + 1) / z^2; ez = e^z."""
    return (ez - 1.0) / z, (ez * (z - 1.0) + 1.0) / (z * z)


def phi_functions(z):
    """
    Return (e^z, phi1, phi2) of complex z, for `forced_step_terms`.

    phi1 = (e^z - 1) / z and phi2 = (e^z (z - 1) + 1) / z^2: `phi_series` where
    |z| < PHI_SERIES_BELOW, there with e^z = 1 + z phi1 (no exp), else `phi_closed`.
    Arrays: both forms, selected; compiled code evaluates only the one it needs.
    """
    small = z.real * z.real + z.imag * z.imag < PHI_SERIES_BELOW * PHI_SERIES_BELOW
    zs = select(small, 1.0 + 0j, z)
    ez = np.exp(zs)
    s1, s2 = phi_series(z)
    p1, p2 = phi_closed(zs, ez)
    return select(small, 1.0 + z * s1, ez), select(small, s1, p1), select(small, s2, p2)


if HAVE_NUMBA:
    @overload(phi_functions)
    def _phi_functions_compiled(z):
        def impl(z):
            if z.real * z.real + z.imag * z.imag < PHI_SERIES_BELOW * PHI_SERIES_BELOW:
                s1, s2 = phi_series(z)
                return 1.0 + z * s1, s1, s2
            ez = np.exp(z)
            p1, p2 = phi_closed(z, ez)
            return ez, p1, p2
        return impl


@jitable
def forced_step_terms(dlog, g0, g1, h):
    """
    (e, b) of one step of a(S) = Int_S0^S exp(L(S) - L(s)) g(s) ds: a <- e a + b.

    Over [S_j, S_j + h] (complex). L: the complex log of a unit mode, dlog = L(S_j + h)
    - L(S_j); g: its source (`forced_source`) at both ends. With L and g linear over the
    step the integral is exact: e = e^z, b = h (g1 phi1(z) - (g1 - g0) phi2(z)), z = dlog
    (`phi_functions`), so the step may span many oscillation cycles.
    """
    e, p1, p2 = phi_functions(dlog)
    return e, h * (g1 * p1 - (g1 - g0) * p2)


@jitable
def forced_step(a, dlog, g0, g1, h):
    """One step a <- e a + b of `forced_step_terms` (complex)."""
    e, b = forced_step_terms(dlog, g0, g1, h)
    return e * a + b
