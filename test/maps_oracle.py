# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The maps' test oracle: the map engine's solution written again on numpy arrays.

The product has one map engine, prediction/maps/compiled.py. This module is the same
solution of the free motion in array form (shape (cases, points)), with the same kernels
(theory/kernels.py) and the same differences, quadrature and coast RK4, so that
test/unit/test_maps_numba.py can hold the compiled loops to it, to rounding. It carries
the free motion only: the compiled engine's forced response is checked against
predict() (test/integration/test_maps.py) and the numerical solution.
"""

from dataclasses import dataclass

import numpy as np

from yaw_predictor.flight.vehicle import AERO_KEYS
from yaw_predictor.prediction.maps import coasts
from yaw_predictor.prediction.maps import compiled as C
from yaw_predictor.prediction.maps.coasts import (atmosphere_table, coast_drag, COAST_STEPS,
                                                  spin_model)
from yaw_predictor.prediction.maps.sweep import (build_grid, case_arrays, path_model,
                                                 PATH_PARAMETERS)
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory.quadrature import even_central, even_one_sided

C_KD = K.kd_factor(False)
# The map's columns (GridEvaluator.columns), of the free motion here.
METRIC_KEYS = C.FLOAT_KEYS + C.INT_KEYS
_DTYPES = dict(zip(C.INT_KEYS, C.INT_DTYPES))


def _uniform_derivative(y, h):
    """
    d/dS along the last axis on an even grid of step h (shape (..., 1)).

    quadrature.even_difference_at on arrays: its stencils, elementwise.
    """
    out = np.empty(np.shape(y), dtype=np.result_type(y, float))
    inv = 0.5 / h
    out[..., 1:-1] = even_central(y[..., :-2], y[..., 2:], inv)
    inv = inv[..., 0]
    out[..., 0] = even_one_sided(y[..., 0], y[..., 1], y[..., 2], inv)
    out[..., -1] = even_one_sided(y[..., -1], y[..., -2], y[..., -3], -inv)
    return out


def sample_nodes(nodes, idx, n, with_time=False):
    """
    Return (S, altitude, speed, gamma) at `n` points evenly in S of coasts `idx`.

    with_time: (S, time, altitude, speed, gamma). Cubic Hermite of the RK4 nodes.
    """
    k = nodes.y.shape[0] - 1
    m = nodes.y.shape[2]
    nc = nodes.y.shape[1]
    s = nodes.s_end[idx, None] * np.linspace(0.0, 1.0, n)
    pos = s * (k / nodes.length[idx, None])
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
        out.append(h00 * np.take(nodes.y, f0) + h01 * np.take(nodes.y, f1)
                   + h10 * np.take(nodes.dy, f0) + h11 * np.take(nodes.dy, f1))
    return tuple(out)


def _coast_rhs(y, length, drag, cd, table):
    """d(t, h, V, gamma)/dsigma of the coasts y (kernels.coast_rhs times L)."""
    _, h, v, gam = y
    rho, _, _, a = K.atmosphere_at(h, table)
    return length * np.stack(K.coast_rhs(h, v, gam, rho, K.mach_table(v / a, *cd), drag))


def _hermite(y0, y1, d0, d1, t, dt):
    t2, t3 = t * t, t * t * t
    return ((1 - 3 * t2 + 2 * t3) * y0 + (3 * t2 - 2 * t3) * y1
            + (t3 - 2 * t2 + t) * dt * d0 + (t3 - t2) * dt * d1)


def integrate_once(vehicle, table, h0, v0, g0, until, length, steps=COAST_STEPS):
    """Integrate coasts on arrays: (ys, dys, end_sigma, reason), as coasts.integrate_once."""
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
            names = K.COAST_END_REASONS
            events = ((gam <= 0.0, 3, 0.0, names[K.COAST_APOGEE]),
                      (h >= until, 1, until, names[K.COAST_UNTIL_ALTITUDE]),
                      (v <= K.MIN_SPEED, 2, K.MIN_SPEED, names[K.COAST_MIN_SPEED]))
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
    rho, slope, _, a = K.atmosphere_at(h, table)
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
    oscillatory = K.oscillatory(re, G, M)
    regime = K.regime(oscillatory, growth).astype(np.int8)
    # The modes' flag of every engine (curvature.forced_terms_at on Eq. 28's running
    # max): where the linear theory is not trusted, from the first such sample on.
    flag = ~np.broadcast_to(oscillatory, upper.shape) | (
        np.maximum.accumulate(np.abs(delta), axis=-1) > K.TRUST_LIMIT)
    trusted_peak = np.where(flag, -np.inf, upper).max(axis=-1)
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
    peak = upper.max(axis=-1)
    return {
        'critical_altitude_m': crit,
        'start_upper_rad': upper[:, 0].copy(),
        'peak_upper_rad': peak,
        'final_upper_rad': upper[:, -1].copy(),
        'peak_upper_free_rad': peak,
        'peak_forced_rad': np.zeros(m),
        'peak_upper_trusted_rad': np.where(trusted_peak == -np.inf, np.nan, trusted_peak),
        'beyond_theory_altitude_m': np.where(flag.any(axis=-1),
                                             alt[rows, np.argmax(flag, axis=-1)], np.nan),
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


def evaluate(case, sweeps, chunk=200):
    """Return the grid's METRIC_KEYS columns of the free motion (module docstring)."""
    grid = build_grid(case, sweeps)
    arr = case_arrays(case, grid)
    model = path_model(case)
    n = case.points
    total = grid.size
    spin = spin_model(case)
    path_swept = any(name in grid.values for name in PATH_PARAMETERS)
    table = atmosphere_table(case.atmosphere)
    dxi0 = case.xi_rate0 / arr.speed0
    gravity = bool(case.gravity_damping) and model == 'ballistic'
    cols = {k: np.empty(total, dtype=_DTYPES.get(k, float)) for k in METRIC_KEYS}

    def run(idx, path):
        s, step, h, v, gam, roll = path
        aero = {k: a[idx] for k, a in arr.aero.items()}
        out = grid_metrics(_coefficients(case.vehicle, table, s, step, h, v, gam, roll,
                                         gravity, aero), case.xi0, dxi0[idx])
        for key, val in out.items():
            cols[key][idx] = val

    shared = None
    if model == 'ballistic' and not path_swept:
        s = np.linspace(0.0, case.path.s_end, n)
        st = case.path.state(s)
        shared = (s[None], np.array([[s[1] - s[0]]]), st.altitude[None], st.speed[None],
                  st.gamma[None], st.time[None])
    if model == 'ballistic' and path_swept:
        keys = np.stack([arr.altitude0, arr.speed0, arr.gamma0], axis=1)
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        nodes = integrate_coasts(case.vehicle, table, uniq[:, 0], uniq[:, 1], uniq[:, 2],
                                 case.until_altitude)
        for c0 in range(0, total, chunk):
            idx = np.arange(c0, min(total, c0 + chunk))
            s, t, h, v, gam = sample_nodes(nodes, inverse[idx], n, with_time=True)
            step = (s[:, 1] - s[:, 0])[:, None]
            roll = spin.roll_rate(arr.roll_rate0[idx, None], v, arr.speed0[idx, None], t)
            run(idx, (s, step, h, v, gam, roll))
    else:
        for c0 in range(0, total, chunk):
            idx = np.arange(c0, min(total, c0 + chunk))
            run(idx, _straight_or_shared(case, arr, spin, shared, idx, n))
    return cols


def integrate_coasts(vehicle, table, altitude0, speed0, gamma0, until_altitude,
                     steps=COAST_STEPS):
    """Integrate coasts as the product does (its first length and retries), on arrays."""
    return coasts.integrate_coasts(vehicle, table, altitude0, speed0, gamma0, until_altitude,
                                   steps, once=integrate_once)
