# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Atmospheres: density, its logarithmic slope and the speed of sound over altitude.

Two models share one small interface (`density`, `log_density_slope`,
`log_density_curvature`, `speed_of_sound`, `altitude_at_density`), all vectorised over
altitude in metres:

- `ExponentialAtmosphere`: the paper's Eq. 5, rho = rho0 exp(-h / H).
- `US76Atmosphere`: US Standard Atmosphere 1976 from the `ambiance` package (ICAO 1993,
  identical to US76 below 81.02 km, ambiance's ceiling), extended above by the US76
  tabulated densities (NOAA/NASA/USAF 1976, Table I, geometric altitude), with ln(rho)
  interpolated by a monotone cubic (PCHIP) across the 81-86 km seam and between
  table rows. Where US76 changes lapse rate, d(ln rho)/dh jumps; the slope is smoothed
  there with a Gaussian of sigma = 200 m and ln(rho) re-integrated from it (density
  changes by at most about 0.3 % next to a layer boundary, nowhere else), so that the
  WKB error of Eq. 28, which needs d^2 rho / dS^2, measures the atmosphere and not the
  sampling of a kink. Above 81.02 km the speed of sound is held at its 81.02 km value: it only
  enters through Mach tables, which are held constant beyond their last entry anyway.
  Evaluation is a lookup into a fine table built once (10 m steps to 81 km, 100 m above),
  so it is cheap enough for the streaming path.

The local density gradient parameter of the paper, k = -d(ln rho)/dS, is
`-log_density_slope(h) * sin(gamma)` along a path with flight-path angle gamma.
"""

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import gaussian_filter1d

from yaw_predictor.errors import InputError
from yaw_predictor.theory import kernels
from yaw_predictor.theory.jit import AVAILABLE, njit


@njit
def _at_point(h, table):
    """kernels.atmosphere_at for one altitude, compiled (the ODE references call it)."""
    return kernels.atmosphere_at(h, table)


def atmosphere_lookup(h, table):
    """kernels.atmosphere_at over an array, or compiled for a single altitude (m)."""
    if AVAILABLE and np.ndim(h) == 0:
        return _at_point(float(h), table)
    return kernels.atmosphere_at(np.asarray(h, dtype=float), table)


# US Standard Atmosphere 1976 densities above ambiance's ceiling: altitude (m), kg/m^3.
_US76_UPPER = np.array([
    (86e3, 6.958e-6), (90e3, 3.416e-6), (100e3, 5.604e-7), (110e3, 9.708e-8),
    (120e3, 2.222e-8), (130e3, 8.152e-9), (140e3, 3.831e-9), (150e3, 2.076e-9),
    (160e3, 1.233e-9), (170e3, 7.815e-10), (180e3, 5.194e-10), (190e3, 3.581e-10),
    (200e3, 2.541e-10), (250e3, 6.073e-11), (300e3, 1.916e-11), (350e3, 7.014e-12),
    (400e3, 2.803e-12), (450e3, 1.184e-12), (500e3, 5.215e-13), (600e3, 1.137e-13),
    (700e3, 3.070e-14), (800e3, 1.136e-14), (900e3, 5.759e-15), (1000e3, 3.561e-15),
])
AMBIANCE_CEILING_M = 81020.0
US76_FLOOR_M = -5000.0
US76_TOP_M = 1000e3
SMOOTHING_SIGMA_M = 200.0


EXPONENTIAL_RANGE_M = (-1.0e5, 5.0e6)   # nodes of the exponential model's two-row table


class _TableLookups:
    """Lookups of an atmosphere through its `table` (the rows of kernels.atmosphere_at)."""

    def at(self, h):
        """Return (rho kg/m^3, d ln rho/dh 1/m, d^2 ln rho/dh^2 1/m^2, a m/s) at h (m)."""
        return atmosphere_lookup(h, self.table)

    def density(self, h):
        """Density (kg/m^3) at altitude h (m)."""
        return self.at(h)[0]

    def log_density_slope(self, h):
        """d(ln rho)/dh (1/m); -1 / scale_height (the paper's -beta) when exponential."""
        return self.at(h)[1]

    def log_density_curvature(self, h):
        """d^2(ln rho)/dh^2 (1/m^2): zero when exponential, else from the slope table."""
        return self.at(h)[2]

    def speed_of_sound(self, h):
        """Speed of sound (m/s)."""
        return self.at(h)[3]


class ExponentialAtmosphere(_TableLookups):
    """
    The paper's Eq. 5: rho = rho0 exp(-h / scale_height); constant speed of sound.

    `table` holds it as the two-node table of kernels.atmosphere_at: ln rho is linear in
    h, so the kernel's interpolation reproduces the closed form to rounding.
    """

    name = 'exponential'

    def __init__(self, rho0=1.225, scale_height=6700.0, speed_of_sound=300.0):
        for key, v in (('rho0', rho0), ('scale_height', scale_height),
                       ('speed_of_sound', speed_of_sound)):
            if not np.isfinite(v) or v <= 0:
                raise InputError(f'atmosphere.{key}: must be positive and finite, got {v!r}')
        self.rho0 = float(rho0)
        self.scale_height = float(scale_height)
        self.sound_speed = float(speed_of_sound)
        h = np.array(EXPONENTIAL_RANGE_M)
        self.table = np.stack([h, np.log(self.rho0) - h / self.scale_height,
                               np.full(2, -1.0 / self.scale_height), np.zeros(2),
                               np.full(2, self.sound_speed)])

    def altitude_at_density(self, rho):
        """Altitude (m) where the density is `rho` (kg/m^3)."""
        return self.scale_height * np.log(self.rho0 / np.asarray(rho, dtype=float))


def smoothed_log_density(h, rho, sigma=SMOOTHING_SIGMA_M):
    """
    Return (ln rho, d ln rho/dh) on the grid h with the slope smoothed (Gaussian, sigma m).

    ln rho is re-integrated from the smoothed slope, so the two stay consistent and the
    kinks of a layered model (lapse-rate changes) are rounded over about sigma.
    """
    step = float(h[1] - h[0])
    ln = np.log(rho)
    slope = gaussian_filter1d(np.gradient(ln, h), sigma / step, mode='nearest')
    return ln[0] + cumulative_trapezoid(slope, h, initial=0.0), slope


class TabulatedAtmosphere(_TableLookups):
    """
    An atmosphere given as tables over altitude, evaluated by linear interpolation.

    h (m, increasing), ln_rho, slope = d ln rho/dh (1/m), a = speed of sound (m/s).
    Outside the table, values are held at its ends.
    """

    name = 'tabulated'

    def __init__(self, h, ln_rho, slope, a):
        self._h = np.asarray(h, float)
        self._ln_rho = np.asarray(ln_rho, float)
        self._slope = np.asarray(slope, float)
        self._a = np.asarray(a, float)
        self._curv = np.gradient(self._slope, self._h)
        # Rows of kernels.atmosphere_at, the one lookup every engine uses, on evenly
        # spaced nodes (index arithmetic instead of a search): the finest spacing of the
        # table. US76's nodes (10 m, 100 m above 81.1 km) all lie on the 10 m grid, so
        # its piecewise-linear functions are reproduced to rounding.
        step = float(np.min(np.diff(self._h)))
        count = int(round((self._h[-1] - self._h[0]) / step))
        grid = self._h[0] + step * np.arange(count + 1)
        self.table = np.stack([grid] + [np.interp(grid, self._h, y) for y in
                                        (self._ln_rho, self._slope, self._curv, self._a)])

    def altitude_at_density(self, rho):
        """Altitude (m) where the density is `rho`; NaN outside the table's range."""
        x = -np.log(np.asarray(rho, dtype=float))
        return np.interp(x, -self._ln_rho, self._h, left=np.nan, right=np.nan)


class US76Atmosphere(TabulatedAtmosphere):
    """US Standard Atmosphere 1976, -5 km to 1000 km (see the module docstring)."""

    name = 'us76'

    def __init__(self):
        import ambiance  # imported here: only this model needs it

        low = np.arange(US76_FLOOR_M, 81000.0 + 1.0, 10.0)
        amb = ambiance.Atmosphere(low)
        ln_low, slope_low = smoothed_log_density(low, amb.density)
        a_low = amb.speed_of_sound
        # Knots for the upper part: ambiance's last few kilometres join the US76 table.
        knot_h = np.concatenate([low[-1101::100], _US76_UPPER[:, 0]])
        knot_ln = np.concatenate([ln_low[-1101::100], np.log(_US76_UPPER[:, 1])])
        upper = PchipInterpolator(knot_h, knot_ln)
        high = np.arange(81100.0, US76_TOP_M + 1.0, 100.0)
        super().__init__(np.concatenate([low, high]),
                         np.concatenate([ln_low, upper(high)]),
                         np.concatenate([slope_low, upper(high, 1)]),
                         np.concatenate([a_low, np.full(high.shape, a_low[-1])]))


_US76 = None


def us76():
    """Return the shared US76 instance (the table is built once per process)."""
    global _US76
    if _US76 is None:
        _US76 = US76Atmosphere()
    return _US76


def atmosphere_from_mapping(data):
    """Build an atmosphere from a case-file mapping such as {model: us76}."""
    if data is None:
        return us76()
    if not isinstance(data, dict) or 'model' not in data:
        raise InputError('atmosphere: expected a mapping with a model key '
                         '(exponential or us76)')
    model = data['model']
    if model == 'us76':
        unknown = set(data) - {'model'}
        if unknown:
            raise InputError(f'atmosphere: unknown key(s) {sorted(unknown)} for us76')
        return us76()
    if model == 'exponential':
        unknown = set(data) - {'model', 'rho0', 'scale_height', 'speed_of_sound'}
        if unknown:
            raise InputError(f'atmosphere: unknown key(s) {sorted(unknown)}')
        kwargs = {}
        for key in ('rho0', 'scale_height', 'speed_of_sound'):
            if key in data:
                v = data[key]
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise InputError(f'atmosphere.{key}: expected a number, got {v!r}')
                kwargs[key] = float(v)
        return ExponentialAtmosphere(**kwargs)
    raise InputError(f'atmosphere.model: unknown model {model!r} (expected exponential '
                     'or us76)')
