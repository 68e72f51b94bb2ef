# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Shared helpers of the physics validation tests (not a test module).

Constant-coefficient cases in the exponential atmosphere, built two ways: as
PathCoefficients arrays for the WKB code and as a plain-math closure for the
numerical reference, so that the two sides share no sampled table.
"""

import math

import numpy as np

from yaw_predictor.flight.vehicle import vehicle_from_mapping
from yaw_predictor.theory.coefficients import PathCoefficients

# The embedded 9-inch rocket's mass properties, and a short spin-stabilised body.
ROCKET = dict(reference_area=0.04104, reference_length=0.2286, mass=200.0,
              axial_inertia=1.3, transverse_inertia=267.0)
SPINNER = dict(reference_area=0.04104, reference_length=0.2286, mass=50.0,
               axial_inertia=0.5, transverse_inertia=2.5)


def aero(CN_alpha=10.0, CD=0.5, CM_alpha=-20.0, CMq=-500.0, CMp_alpha=0.0):
    """Return an aero mapping of constant coefficients (per rad; Murphy's rates)."""
    return dict(CN_alpha=CN_alpha, CD=CD, CM_alpha=CM_alpha, CMq_plus_CMalphadot=CMq,
                CMp_alpha=CMp_alpha)


def vehicle(mass_properties, **aero_values):
    """Build a constant-coefficient Vehicle through the validated mapping loader."""
    return vehicle_from_mapping(dict(mass_properties, aero=aero(**aero_values)))


def constant_coefficients(s, rho0, k, D, M, T, G, speed=1000.0):
    """Build PathCoefficients of constant D, M, T, G with rho = rho0 exp(-k s)."""
    s = np.asarray(s, dtype=float)
    one = np.ones_like(s)
    return PathCoefficients(
        s=s, time=s / speed, altitude=s.copy(), speed=speed * one,
        gamma=0.5 * math.pi * one, roll_rate=G * speed * one,
        density=rho0 * np.exp(-k * s), k=k * one, mach=3.0 * one, D=D * one,
        M=M * one, T=T * one, G=G * one, dD_ds=0.0 * one, dG_ds=0.0 * one,
        dk_ds=0.0 * one)


def constant_closure(rho0, k, D, M, T, G):
    """Return s -> (rho, D, M, T, G) for solve_numerical, in plain math."""
    def at(s):
        return rho0 * math.exp(-k * s), D, M, T, G
    return at


def lsq_extremum(s, rho, env, rho_guess, k, half_width=0.4):
    """
    Density at the extremum of a smooth envelope, by a least-squares quartic.

    ln(env) is fitted over the samples with |ln(rho / rho_guess)| < half_width
    (S scaled by k); the fit spans many oscillation periods, so a small residual
    wiggle (the other mode, at the level of the initial-fit error) averages out.
    """
    i0 = int(np.argmin(np.abs(rho - rho_guess)))
    m = np.abs(np.log(rho / rho_guess)) < half_width
    x = (s[m] - s[i0]) * k
    p = np.polyfit(x, np.log(env[m]), 4)
    r = np.roots(np.polyder(p))
    r = r[np.abs(r.imag) < 1e-12].real
    r = r[np.argmin(np.abs(r))]
    return float(rho[i0] * math.exp(-r))
