# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Everything Eq. 3 needs, sampled along a path: density, k, Mach and D, G, M, T."""

from dataclasses import dataclass, fields

import numpy as np

from yaw_predictor.theory import kernels as K
from yaw_predictor.theory.quadrature import gradient


@dataclass
class PathCoefficients:
    """Arrays over s (m). k = -d(ln rho)/dS (1/m); dD_ds, dG_ds for the -P'/2 term."""

    s: np.ndarray
    time: np.ndarray
    altitude: np.ndarray
    speed: np.ndarray
    gamma: np.ndarray
    roll_rate: np.ndarray
    density: np.ndarray
    k: np.ndarray
    mach: np.ndarray
    D: np.ndarray
    M: np.ndarray
    T: np.ndarray
    G: np.ndarray
    dD_ds: np.ndarray
    dG_ds: np.ndarray
    dk_ds: np.ndarray = None   # 1/m^2, from the atmosphere model (see coefficients_from_state)
    P_gravity: np.ndarray = None   # 1/m, gravity's share of Re P (gravity_damping); None: 0
    dPg_ds: np.ndarray = None      # 1/m^2, its S-derivative

    def __len__(self):
        return len(self.s)

    def subset(self, index):
        """Return the same samples restricted to `index` (a slice or an index array)."""
        return PathCoefficients(**{f.name: (None if getattr(self, f.name) is None
                                            else getattr(self, f.name)[index])
                                   for f in fields(self)})


def _smooth_gradient(y, s, length=1000.0):
    """d/ds of y after a moving average over about `length` metres of path (1-D only)."""
    if y.ndim != 1 or len(s) < 5:
        return gradient(y, s)
    step = max((s[-1] - s[0]) / (len(s) - 1), 1e-9)
    n = int(min(max(3, length / step), len(s) // 2)) | 1
    pad = n // 2
    ker = np.ones(n) / n
    ys = np.convolve(np.pad(y, pad, mode='edge'), ker, mode='valid')
    return gradient(ys, s)


def gravity_damping(altitude, speed, gamma, g=None):
    """
    Gravity's share of the damping term P of Eq. 3 (1/m): kernels.gravity_damping.

    g: a constant gravity (m/s^2, kernels.gravity_share) instead of the inverse-square one.
    """
    if g is not None:
        return K.gravity_share(float(g), np.asarray(speed, float), np.sin(gamma))
    return K.gravity_damping(np.asarray(altitude, float), np.asarray(speed, float),
                             np.sin(gamma))


def coefficients_from_state(vehicle, atmosphere, s, time, altitude, speed, gamma, roll_rate,
                            dgamma_ds=None, smooth_derivatives=False, with_gravity=False,
                            g=None):
    """
    Sample the atmosphere and Eq. 4 at given path states (arrays over s).

    dk/dS = -(d^2 ln rho/dh^2) sin^2(gamma) - (d ln rho/dh) cos(gamma) dgamma/dS comes from
    the atmosphere model, not from differencing samples, so it stays smooth on measured
    data; dgamma_ds defaults to the coast's gravity turn, -(g/V^2 - 1/(R+h)) cos(gamma).
    smooth_derivatives: dD/dS and dG/dS from samples smoothed over about 1 km of path
    (for noisy measured data; sensor noise would otherwise dominate the i G'/2 term).
    with_gravity: also carry gravity's share of the damping (`gravity_damping`) and its
    derivative (differenced like dD/dS), which wkb then adds to rho D; g: a constant
    gravity for it (m/s^2; default the inverse-square kernels.gravity).
    """
    s = np.asarray(s, dtype=float)
    rho, slope, curvature, sound = atmosphere.at(altitude)
    sg, cg = np.sin(gamma), np.cos(gamma)
    k = K.density_gradient(slope, sg)
    if dgamma_ds is None:
        dgamma_ds = K.gravity_turn(np.asarray(altitude, float), np.asarray(speed, float), cg)
    dk_ds = K.density_gradient_rate(slope, curvature, sg, cg, dgamma_ds)
    mach = speed / sound
    par = vehicle.parameters(mach, roll_rate, speed)
    D = np.broadcast_to(par.D, s.shape).astype(float)
    G = np.broadcast_to(par.G, s.shape).astype(float)
    if smooth_derivatives:
        dD_ds, dG_ds = _smooth_gradient(D, s), _smooth_gradient(G, s)
    else:
        dD_ds, dG_ds = gradient(D, s), gradient(G, s)
    pg = dpg = None
    if with_gravity:
        pg = np.broadcast_to(gravity_damping(altitude, speed, gamma, g), s.shape).astype(float)
        dpg = _smooth_gradient(pg, s) if smooth_derivatives else gradient(pg, s)
    return PathCoefficients(
        P_gravity=pg, dPg_ds=dpg,
        s=s, time=np.asarray(time, float), altitude=np.asarray(altitude, float),
        speed=np.asarray(speed, float), gamma=np.asarray(gamma, float),
        roll_rate=np.asarray(roll_rate, float) * np.ones_like(s), density=rho, k=k,
        mach=mach, D=D, M=np.broadcast_to(par.M, s.shape).astype(float),
        T=np.broadcast_to(par.T, s.shape).astype(float), G=G,
        dD_ds=dD_ds, dG_ds=dG_ds, dk_ds=np.broadcast_to(dk_ds, s.shape).astype(float))


def path_has_gravity(path):
    """Return True where gravity changes the path's speed (not the paper's straight path)."""
    return bool(getattr(path, 'has_gravity', False))


def sample_path(path, vehicle, atmosphere, s, with_gravity=False):
    """
    Sample Eq. 3's coefficients at distances `s` (m) along `path`.

    with_gravity: gravity's share of the damping where the path has gravity
    (`path_has_gravity`; the straight path's constant speed has none).
    """
    st = path.state(s)
    dgamma = getattr(path, 'dgamma_ds', None)
    return coefficients_from_state(vehicle, atmosphere, st.s, st.time, st.altitude,
                                   st.speed, st.gamma, st.roll_rate,
                                   dgamma_ds=None if dgamma is None else dgamma(st),
                                   with_gravity=with_gravity and path_has_gravity(path))


def coefficient_function(path, vehicle, atmosphere, with_gravity=False):
    """
    Return a scalar function s -> (rho, D, M, T, G, pg) evaluated directly (for ODEs).

    pg: gravity's share of the damping (`gravity_damping`), 0 unless with_gravity and
    the path has gravity.
    """
    gravity = with_gravity and path_has_gravity(path)

    def at(s):
        st = path.state(s)
        rho, _, _, sound = atmosphere.at(st.altitude)
        par = vehicle.parameters(st.speed / sound, st.roll_rate, st.speed)
        pg = float(gravity_damping(st.altitude, st.speed, st.gamma)) if gravity else 0.0
        return float(rho), float(par.D), float(par.M), float(par.T), float(par.G), pg
    return at
