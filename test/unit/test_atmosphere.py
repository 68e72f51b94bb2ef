# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Atmospheres against independent references.

US76 below 81 km against the `ambiance` package itself (the model smooths the slope
of ln rho over 200 m at US76's layer boundaries: measured at most 0.24 % off in
density, asserted 0.3 % as its docstring states; speed of sound 1e-5 relative,
measured 9e-6 from the 10 m table). Above, the US76 Table I values (NOAA/NASA/USAF
1976), e.g. 5.604e-7 kg/m^3 at 100 km, typed here from the standard, not from the
module. log_density_slope against a central difference of ln(density()): within 1 %
(measured 0.7 % on the 81.0-81.1 km seam, 0.36 % near 120 km, 0.23 % below 81 km:
density() interpolates ln rho linearly between table rows while the slope table is
the smoothed/PCHIP derivative, so a chord and a tangent differ by that much), and
against ambiance's own unsmoothed slope to 1e-3 more than 1 km from any layer
boundary (measured 1e-4).
"""

import math

import ambiance
import numpy as np
import pytest

from yaw_predictor.environment.atmosphere import (
    atmosphere_from_mapping, ExponentialAtmosphere, us76)
from yaw_predictor.errors import InputError

# US Standard Atmosphere 1976, Table I, geometric altitude (m) -> density (kg/m^3).
US76_TABLE = {86e3: 6.958e-6, 90e3: 3.416e-6, 100e3: 5.604e-7, 110e3: 9.708e-8,
              120e3: 2.222e-8, 150e3: 2.076e-9, 200e3: 2.541e-10, 500e3: 5.215e-13}
# Layer boundaries of US76 (geopotential 11, 20, 32, 47, 51, 71 km) in geometric m.
BOUNDARIES = np.array([11019.0, 20063.0, 32162.0, 47350.0, 51413.0, 71802.0])


@pytest.fixture(scope='module')
def atm():
    return us76()


def test_us76_matches_ambiance_below_81_km(atm):
    """Density within 0.3 % (the smoothing), speed of sound within 1e-5."""
    h = np.arange(-5000.0, 81000.0, 7.0)
    ref = ambiance.Atmosphere(h)
    assert np.max(np.abs(atm.density(h) / ref.density - 1.0)) < 3e-3
    assert np.max(np.abs(atm.speed_of_sound(h) / ref.speed_of_sound - 1.0)) < 1e-5
    # Away from the layer boundaries the smoothing does nothing visible.
    far = np.min(np.abs(h[:, None] - BOUNDARIES[None, :]), axis=1) > 1500.0
    assert np.max(np.abs(atm.density(h[far]) / ref.density[far] - 1.0)) < 5e-4


def test_slope_is_the_derivative_of_ln_density(atm):
    """log_density_slope vs a central difference of ln(density) from -5 to 999 km."""
    h = np.arange(-4900.0, 999000.0, 3.0)
    d = 5.0
    num = (np.log(atm.density(h + d)) - np.log(atm.density(h - d))) / (2.0 * d)
    slope = atm.log_density_slope(h)
    assert np.all(slope < 0)
    assert np.max(np.abs(num / slope - 1.0)) < 0.01


def test_slope_matches_ambiance_away_from_layer_boundaries(atm):
    """The smoothed slope is ambiance's own d ln rho / dh more than 1 km from a kink."""
    h = np.arange(0.0, 80500.0, 10.0)
    raw = np.gradient(np.log(ambiance.Atmosphere(h).density), h)
    far = np.min(np.abs(h[:, None] - BOUNDARIES[None, :]), axis=1) > 1000.0
    assert np.max(np.abs(atm.log_density_slope(h[far]) / raw[far] - 1.0)) < 1e-3
    # Curvature is the slope's derivative (used by the local Eq. 28).
    c = atm.log_density_curvature(h[far])
    num = np.gradient(atm.log_density_slope(h), h)[far]
    assert np.max(np.abs(c - num)) < 0.02 * np.max(np.abs(num)) + 1e-12


def test_altitude_at_density_inverts_density(atm):
    """altitude_at_density(density(h)) = h across the whole table; NaN outside."""
    h = np.arange(-4900.0, 999000.0, 13.0)
    assert np.max(np.abs(atm.altitude_at_density(atm.density(h)) - h)) < 1e-3
    assert math.isnan(float(atm.altitude_at_density(10.0)))
    assert math.isnan(float(atm.altitude_at_density(1e-30)))


def test_extension_is_continuous_and_matches_us76_table(atm):
    """81-86 km seam continuous in rho and slope; Table I values at 86-500 km."""
    h = np.arange(80000.0, 87000.0, 1.0)
    ln_rho = np.log(atm.density(h))
    slope = atm.log_density_slope(h)
    # A 1 m step changes ln rho by |slope| * 1 m (1.8e-4), never by a jump.
    assert np.max(np.abs(np.diff(ln_rho))) < 1.05 * np.max(np.abs(slope))
    assert np.max(np.abs(np.diff(slope))) < 1e-3 * np.max(np.abs(slope))
    for alt, rho in US76_TABLE.items():
        assert float(atm.density(alt)) == pytest.approx(rho, rel=1e-3), alt
    # Monotone all the way up.
    hh = np.arange(-5000.0, 1000000.0, 50.0)
    assert np.all(np.diff(atm.density(hh)) < 0)


def test_exponential_model_is_analytic():
    """Eq. 5: rho0 exp(-h/H), slope -1/H, curvature 0, exact inverse, constant a."""
    atm = ExponentialAtmosphere(1.2, 7000.0, 310.0)
    h = np.linspace(-1000.0, 200000.0, 101)
    np.testing.assert_allclose(atm.density(h), 1.2 * np.exp(-h / 7000.0), rtol=1e-14)
    np.testing.assert_allclose(atm.log_density_slope(h), -1.0 / 7000.0, rtol=1e-15)
    np.testing.assert_allclose(atm.altitude_at_density(atm.density(h)), h, atol=1e-8)
    np.testing.assert_array_equal(atm.speed_of_sound(h), 310.0)
    assert atm.log_density_slope(5.0) == -1.0 / 7000.0
    np.testing.assert_array_equal(atm.log_density_curvature(h), 0.0)
    for bad in (dict(rho0=-1.0), dict(scale_height=0.0), dict(speed_of_sound=float('nan'))):
        with pytest.raises(InputError, match=next(iter(bad))):
            ExponentialAtmosphere(**bad)


def test_atmosphere_mapping_validation():
    """Case-file atmosphere sections: models, and errors that name the key."""
    assert atmosphere_from_mapping({'model': 'us76'}) is us76()
    atm = atmosphere_from_mapping({'model': 'exponential', 'rho0': 1.0, 'scale_height': 8e3})
    assert atm.density(8e3) == pytest.approx(math.exp(-1.0))
    for data, key in (({'model': 'us76', 'rho0': 1.0}, 'rho0'),
                      ({'model': 'exponential', 'scale_hight': 7e3}, 'scale_hight'),
                      ({'model': 'exponential', 'rho0': 'dense'}, 'rho0'),
                      ({'model': 'msis'}, 'model'), ({'rho0': 1.0}, 'model')):
        with pytest.raises(InputError, match=key):
            atmosphere_from_mapping(data)
