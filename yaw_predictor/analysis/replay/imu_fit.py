# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Replay's fit of the mode amplitudes to the IMU (prediction/imu.py), over its fit window.

Where a flight has no yaw_measured, replay fits K0, K1 to the `imu` series (the
sensor_msgs/Imu of roll_rate: body rates and specific forces) over the first
`fit_window` seconds, then freezes them as it does a yaw fit: the rest is a true
prediction. The gates and the roll angle are the node's (ImuFit.gate, advance_roll,
sample by sample over the window); the rows are `imu.design` on the path's arrays at
the IMU's own instants (the modes oscillate: evaluated there, never interpolated), and
the solve is `imu.solve`, the node's.
"""

from dataclasses import dataclass

import numpy as np

from yaw_predictor.prediction import imu as imu_fit
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory import wkb
from yaw_predictor.theory.quadrature import gradient


@dataclass
class ImuWindow:
    """The IMU readings of the fit window, gated, in the non-rolling frame."""

    time: np.ndarray
    gyro: np.ndarray      # complex omega_nr, 0 where not usable
    accel: np.ndarray     # complex f_nr
    rot: np.ndarray       # exp(i Phi)
    gyro_ok: np.ndarray
    accel_ok: np.ndarray
    fit: object           # the ImuFit that gated them (its period, refusals, status)


def imu_window(series, start, fit_window, source='both', noise=None):
    """Return the ImuWindow of [start, start + fit_window] s, or None without usable readings."""
    imu = series.get('imu')
    if imu is None or len(imu.time) == 0:
        return None
    fit = imu_fit.ImuFit(source, noise, window=fit_window)
    t_all, v_all = np.asarray(imu.time, float), np.asarray(imu.values, float)
    sel = np.flatnonzero((t_all >= start) & (t_all <= start + fit_window))
    rows = []
    for i in sel.tolist():
        t, v = float(t_all[i]), v_all[i].tolist()
        gated = fit.gate(t, v[:3], v[3:6])
        if isinstance(gated, str):
            continue
        _, g_ok, a_ok = gated
        rot = fit.advance_roll(t, v[0])
        rows.append((t, complex(v[1], v[2]) * rot if g_ok else 0j,
                     complex(v[4], v[5]) * rot if a_ok else 0j, rot, g_ok, a_ok))
    if not rows or not any(r[4] or r[5] for r in rows):
        return None
    t, g, a, rot, g_ok, a_ok = (np.array(col) for col in zip(*rows))
    return ImuWindow(time=t, gyro=g, accel=a, rot=rot, gyro_ok=g_ok.astype(bool),
                     accel_ok=a_ok.astype(bool), fit=fit)


def path_terms(c, r, fr, vehicle, modes, index):
    """
    Return the model terms at the path points `index`.

    (V, rho L, kappa, Omega, y_n, y_p, r_n, r_p, xi_f, xi_f') of PathCoefficients c, its
    WKBResult r, its unit modes (y_n, y_p; wkb.unit_modes) and ForcedResponse fr
    (None: no forced response).
    """
    y_n, y_p = modes
    pg, dpg = wkb.gravity_terms(c)
    re, im = wkb.normal_form_u2(c.density, c.k, c.D, c.M, c.T, c.G, c.dD_ds, c.dG_ds,
                                pg=pg, dpg_ds=dpg)
    f = re + 1j * im
    df = gradient(f, c.s)
    r_n, r_p = K.mode_log_derivatives(c.density * c.D + pg, c.G, f, df, r.u)
    mass_props, aero = vehicle.pack()
    cna, cd, _, _, _ = K.aero_at(c.mach, aero)
    v = c.speed
    rho_l = c.density * K.eq4_lift(cna, cd, mass_props)
    kappa = K.normal_force_slope(c.density, v, cna, mass_props)
    cg = np.cos(c.gamma)
    omega = K.path_turn_rate(K.gravity_turn(c.altitude, v, cg), c.altitude, cg)
    if fr is None:
        xf = dxf = np.zeros(len(c.s), complex)
    else:
        xf = fr.xi
        dxf = np.where(fr.flag, gradient(fr.xi, c.s), fr.a_n * r_n + fr.a_p * r_p)
    return tuple(np.asarray(x)[index] for x in (v, rho_l, kappa, omega, y_n, y_p, r_n, r_p,
                                                xf, dxf))


def fit_window(win, terms, noise=None, source='both'):
    """Return the ImuSolution of a window on its path terms, or None (singular)."""
    ag, yg, aa, ya = imu_fit.design(terms, win.gyro, win.accel, win.rot, win.gyro_ok,
                                    win.accel_ok)
    sg, sa = win.fit.sigmas()
    with np.errstate(all='ignore'):
        return imu_fit.solve(ag, yg, aa, ya, sg, sa, win.fit.noise, source)
