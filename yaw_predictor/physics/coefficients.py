# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Everything Eq. 3 needs, sampled along a path: density, k, Mach and D, G, M, T."""

from dataclasses import dataclass, fields

import numpy as np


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

    def __len__(self):
        return len(self.s)

    def subset(self, index):
        """Return the same samples restricted to `index` (a slice or an index array)."""
        return PathCoefficients(**{f.name: getattr(self, f.name)[index]
                                   for f in fields(self)})


def _gradient(y, s):
    if len(s) < 3:
        return np.zeros_like(y)
    return np.gradient(y, s, edge_order=2)


def coefficients_from_state(vehicle, atmosphere, s, time, altitude, speed, gamma, roll_rate):
    """Sample the atmosphere and Eq. 4 at given path states (arrays over s)."""
    s = np.asarray(s, dtype=float)
    rho = atmosphere.density(altitude)
    k = -atmosphere.log_density_slope(altitude) * np.sin(gamma)
    mach = speed / atmosphere.speed_of_sound(altitude)
    par = vehicle.parameters(mach, roll_rate, speed)
    D = np.broadcast_to(par.D, s.shape).astype(float)
    G = np.broadcast_to(par.G, s.shape).astype(float)
    return PathCoefficients(
        s=s, time=np.asarray(time, float), altitude=np.asarray(altitude, float),
        speed=np.asarray(speed, float), gamma=np.asarray(gamma, float),
        roll_rate=np.asarray(roll_rate, float) * np.ones_like(s), density=rho, k=k,
        mach=mach, D=D, M=np.broadcast_to(par.M, s.shape).astype(float),
        T=np.broadcast_to(par.T, s.shape).astype(float), G=G,
        dD_ds=_gradient(D, s), dG_ds=_gradient(G, s))


def sample_path(path, vehicle, atmosphere, s):
    """Sample Eq. 3's coefficients at distances `s` (m) along `path`."""
    st = path.state(s)
    return coefficients_from_state(vehicle, atmosphere, st.s, st.time, st.altitude,
                                   st.speed, st.gamma, st.roll_rate)


def coefficient_function(path, vehicle, atmosphere):
    """Return a scalar function s -> (rho, D, M, T, G) evaluated directly (for ODEs)."""
    def at(s):
        st = path.state(s)
        rho = atmosphere.density(st.altitude)
        mach = st.speed / atmosphere.speed_of_sound(st.altitude)
        par = vehicle.parameters(mach, st.roll_rate, st.speed)
        return float(rho), float(par.D), float(par.M), float(par.T), float(par.G)
    return at
