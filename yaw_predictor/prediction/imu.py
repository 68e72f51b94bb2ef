# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The mode amplitudes fitted to an IMU: transverse body rates and specific forces.

The kinematics are derived in docs/theory.md ("The motion from an IMU"). Per sample,
in the non-rolling frame (body transverse readings turned by exp(i Phi), Phi the roll
angle integrated from the Imu's own roll rate):

    omega_nr = -i V [K0' (r_n + rho L) y_n + K1' (r_p + rho L) y_p
                     + c (xi_f' + rho L xi_f - i Omega)] + b_g exp(i Phi)
    f_nr     = -kappa [K0' y_n + K1' y_p + c xi_f] + b_a exp(i Phi)

linear in (K0', K1', c, b_g, b_a): `design` writes the rows, whitened by each
sensor's noise per sample (sigma = density sqrt(f_s)) with a prior row per bias;
`solve` is the complex least squares with the covariance from the whitened residual
(confidence.least_squares_covariance), as the yaw_measured fit has it; `model_frame`
turns the amplitudes into the model's frame, K = K' conj(c) / |c|.

`ImuFit` keeps the rows of a sliding window one sample at a time (no Python loop over
the window per sample: numpy arrays, solved at most every `refit_interval` s), with
the gates: non-finite values, stamps not after the previous one, readings at or
beyond the sensor's range (saturated), transverse readings repeated exactly over
STUCK_COUNT samples (a stuck sensor, or an Imu that carries only the roll rate), and
a gap in the stamps longer than `max_gap` (the roll angle's integration is broken:
the window restarts). The StreamingPredictor supplies the model terms at each
sample (`StreamingPredictor.measure_imu`); replay builds the same rows from its
arrays (analysis/replay/offline.py).
"""

import cmath
from dataclasses import dataclass
import math

import numpy as np


SOURCES = ('rates', 'accelerations', 'both')
STUCK_COUNT = 20          # identical transverse readings in a row: the sensor is stuck
# Columns of the design: K0', K1', c, b_g, b_a.
_COLUMNS = {'rates': (0, 1, 2, 3), 'accelerations': (0, 1, 2, 4), 'both': (0, 1, 2, 3, 4)}


@dataclass(frozen=True)
class ImuNoise:
    """
    The IMU's noise, bias priors and ranges (SI units).

    Defaults: a tactical-grade MEMS IMU. Gyro white noise 1e-4 rad/s/sqrt(Hz)
    (an angle random walk of 0.34 deg/sqrt(h)), accelerometer 1e-3 m/s^2/sqrt(Hz)
    (a velocity random walk of 0.06 m/s/sqrt(h)); residual biases after the pad's
    calibration held to 1e-3 rad/s (0.06 deg/s) and 0.05 m/s^2 (5 mg) 1-sigma; ranges
    200 rad/s (11,500 deg/s: a 15 Hz spin is 94 rad/s) and 400 m/s^2 (40 g).
    """

    gyro_density: float = 1.0e-4
    accel_density: float = 1.0e-3
    gyro_bias: float = 1.0e-3
    accel_bias: float = 0.05
    gyro_range: float = 200.0
    accel_range: float = 400.0

    def check(self):
        """Return self, or raise ValueError naming a field that is not positive."""
        for name in self.__dataclass_fields__:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f'imu {name}: expected a positive number, got {v!r}')
        return self


def check_source(source):
    """Return the source if it is one of SOURCES, else raise ValueError naming them."""
    if source not in SOURCES:
        raise ValueError(f'imu fit source {source!r}: expected one of {", ".join(SOURCES)}')
    return source


def columns(v, rho_l, kappa, omega, y_n, y_p, r_n, r_p, xf, dxf):
    """
    Return the model's columns of K0', K1', c per sample (scalars or arrays, complex).

    (g_n, g_p, g_c) of the gyros' omega_nr and (a_n, a_p, a_c) of the accelerometers'
    f_nr (module docstring); the biases' column is exp(i Phi) in both. v (m/s), rho_l
    (1/m), kappa (m/s^2 per rad), omega (1/m); the unit modes y_n, y_p, their
    log-derivatives r_n, r_p (1/m) and the forced response xi_f, xi_f' (rad, rad/m).
    """
    s = -1j * v
    return (s * (r_n + rho_l) * y_n, s * (r_p + rho_l) * y_p,
            s * (dxf + rho_l * xf - 1j * omega), -kappa * y_n, -kappa * y_p, -kappa * xf)


def design(terms, gyro, accel, rot, gyro_ok, accel_ok):
    """
    Return the unwhitened rows (A_g, y_g, A_a, y_a) over arrays of samples (n x 5 each).

    terms: (V, rho L, kappa, Omega, y_n, y_p, r_n, r_p, xi_f, xi_f') arrays; gyro,
    accel: the transverse readings in the non-rolling frame (complex); rot = exp(i Phi);
    gyro_ok, accel_ok: boolean masks of the usable readings (the others: zero rows).
    """
    g_n, g_p, g_c, a_n, a_p, a_c = columns(*terms)
    n = len(rot)
    ag = np.zeros((n, 5), complex)
    aa = np.zeros((n, 5), complex)
    ag[:, 0], ag[:, 1], ag[:, 2], ag[:, 3] = g_n, g_p, g_c, rot
    aa[:, 0], aa[:, 1], aa[:, 2], aa[:, 4] = a_n, a_p, a_c, rot
    ag[~gyro_ok] = 0.0
    aa[~accel_ok] = 0.0
    return ag, np.where(gyro_ok, gyro, 0.0), aa, np.where(accel_ok, accel, 0.0)


class ImuSolution:
    """
    A fit: the amplitudes in the model's frame, the nuisances, the covariance of K0, K1.

    K0, K1 (complex, rad); c the frame's rotation as fitted (|c| ~ 1 when the model
    holds) and c_sigma its 1-sigma; gyro_bias (rad/s) and accel_bias (m/s^2) as body
    y + i z (0 when not fitted); rows: the readings used; residual: the rms whitened
    residual per axis (1: the sensors' noise); covariance: of K0, K1 (complex 2x2),
    s^2 (A^H W A)^-1 with s^2 the whitened residual's E|e|^2 over N - 2, the estimator
    of confidence.least_squares_covariance, from the normal matrix.
    """

    def __init__(self, full, cov, rows, residual):
        """Keep a solve's unknowns (K0', K1', c, b_g, b_a), covariance (5x5) and figures."""
        k0p, k1p, c = full[0], full[1], full[2]
        u = c.conjugate() / abs(c)
        self.K0, self.K1, self.c = complex(k0p * u), complex(k1p * u), complex(c)
        self.gyro_bias, self.accel_bias = complex(full[3]), complex(full[4])
        self.covariance = cov[:2, :2]     # a common rotation of K0, K1 keeps it
        self.c_sigma = float(math.sqrt(max(cov[2, 2].real, 0.0)))
        self.rows, self.residual = int(rows), float(residual)


def solve(ag, yg, aa, ya, sigma_g, sigma_a, noise, source):
    """
    Return the ImuSolution of the rows (design), or None if singular or not finite.

    Rows whitened by the sensors' 1-sigma per axis and sample, a prior row per bias
    (its 1-sigma from `noise`), the columns of `source`; the normal equations with the
    columns scaled to a unit diagonal (the unknowns differ by orders of magnitude),
    solved by Cholesky: a few numpy calls for the 5 unknowns.
    """
    cols = list(_COLUMNS[source])
    n_mat = np.zeros((5, 5), complex)
    b = np.zeros(5, complex)
    yy = 0.0
    rows = 0
    parts = []
    if source != 'accelerations':
        parts.append((ag, yg, 1.0 / sigma_g ** 2, 3, noise.gyro_bias))
    if source != 'rates':
        parts.append((aa, ya, 1.0 / sigma_a ** 2, 4, noise.accel_bias))
    for a, y, w, k, sb in parts:
        ah = a.conj().T
        n_mat += w * (ah @ a)
        b += w * (ah @ y)
        yy += w * float(np.vdot(y, y).real)
        rows += int(np.count_nonzero(a[:, k]))
        n_mat[k, k] += 1.0 / sb ** 2
    if rows <= len(cols) + 2:
        return None
    n_mat, b = n_mat[np.ix_(cols, cols)], b[cols]
    d = np.sqrt(n_mat.diagonal().real)
    if not (np.all(d > 0) and np.all(np.isfinite(d)) and np.all(np.isfinite(b))):
        return None
    try:
        low = np.linalg.cholesky(n_mat / np.outer(d, d))
    except np.linalg.LinAlgError:
        return None
    # Nearly singular (the modes not yet separable): the scaled pivots tell.
    if np.min(low.diagonal().real) ** 2 < 1e-12:
        return None
    inv_low = np.linalg.inv(low)
    inv_scaled = inv_low.conj().T @ inv_low
    theta = (inv_scaled @ (b / d)) / d
    if not np.all(np.isfinite(theta)):
        return None
    # sum |r|^2 = y^H y - 2 Re(theta^H b) + theta^H N theta (whitened, priors included)
    r2 = max(yy - 2.0 * float(np.vdot(theta, b).real)
             + float(np.vdot(theta, n_mat @ theta).real), 0.0)
    cov = (r2 / max(rows - 2, 1)) * inv_scaled / np.outer(d, d)
    full = np.zeros(5, complex)
    full[cols] = theta
    full_cov = np.zeros((5, 5), complex)
    full_cov[np.ix_(cols, cols)] = cov
    if not abs(full[2]) > 0.0:
        return None
    return ImuSolution(full, full_cov, rows, math.sqrt(r2 / (2.0 * rows)))


class ImuFit:
    """
    The IMU rows of a sliding window and their fit (module docstring).

    source: 'rates', 'accelerations' or 'both'; noise: ImuNoise; window (s) the rows
    kept; refit_interval (s) the least time between two solves; max_gap (s) the longest
    interval between IMU stamps over which the roll angle is integrated; precision the
    relative 1-sigma of the upper bound below which a new solve replaces the one held
    (`held`, the predictor's choice: StreamingPredictor.measure_imu).
    """

    def __init__(self, source='both', noise=None, window=2.0, refit_interval=0.1,
                 max_gap=0.2, precision=0.02):
        self.source = check_source(source)
        self.noise = (noise or ImuNoise()).check()
        if not window > 0 or not refit_interval >= 0 or not max_gap > 0:
            raise ValueError('imu fit: window and max_gap must be positive, '
                             'refit_interval not negative')
        self.window, self.refit_interval, self.max_gap = window, refit_interval, max_gap  # s
        self.precision = float(precision)
        self.held = None             # the solution in force
        self._cap = 256
        self._t = np.zeros(self._cap)
        self._ag = np.zeros((self._cap, 5), complex)   # the rows of `design`, one a sample
        self._aa = np.zeros((self._cap, 5), complex)
        self._y = np.zeros((self._cap, 2), complex)    # y_g, y_a
        self._lo = self._n = 0
        self.phi = 0.0
        self._last = None            # (t, roll rate) of the previous accepted sample
        self._repeat = [None, 0, None, 0]   # last transverse reading and its run, per source
        self._periods = []
        self.period = None
        self.solution = None
        self.solved_t = -math.inf
        self.status = 'waiting for IMU samples'
        self.refused = {}
        self.samples = 0

    def reset(self):
        """Forget the rows and the roll angle (a new flight, or a gap in the stamps)."""
        self._lo = self._n = 0
        self._last = None
        self._repeat = [None, 0, None, 0]
        self.phi = 0.0

    def _refuse(self, key, why):
        self.refused[key] = self.refused.get(key, 0) + 1
        self.status = why
        return why

    def _stuck(self, k, value):
        """Count a run of identical readings of source k (0 gyro, 1 accel); tell if stuck."""
        rep = self._repeat
        if value == rep[2 * k]:
            rep[2 * k + 1] += 1
        else:
            rep[2 * k], rep[2 * k + 1] = value, 1
        return rep[2 * k + 1] >= STUCK_COUNT

    def gate(self, t, gyro, accel):
        """
        Check one Imu sample; return (roll rate, gyro_ok, accel_ok) or a refusal string.

        gyro (p, omega.y, omega.z) rad/s, accel (f.x, f.y, f.z) m/s^2 in body axes; a
        transverse part of NaN means not provided (the Imu's covariance[0] = -1). A
        source that is non-finite, saturated or stuck is left out of the row (counted
        in `refused`, said in `status`); the sample is refused when neither is usable
        for one of the first two reasons, or its stamp or roll rate is bad.
        """
        p = gyro[0]
        if not (math.isfinite(t) and math.isfinite(p)):
            return self._refuse('non-finite', 'imu: non-finite stamp or roll rate')
        if self._last is not None and not t > self._last[0]:
            return self._refuse('out-of-order', f'imu: out-of-order stamp {t:.9f} s '
                                f'(previous {self._last[0]:.9f} s)')
        nz = self.noise
        if abs(p) >= nz.gyro_range:
            return self._refuse('saturated', f'imu: roll gyro saturated (at or beyond '
                                f'{nz.gyro_range:g} rad/s)')
        g_ok = a_ok = False
        why = None
        if self.source != 'accelerations':
            g_ok, why = self._usable(0, gyro, nz.gyro_range, 'transverse rates', 'rad/s')
        if self.source != 'rates':
            a_ok, why_a = self._usable(1, accel, nz.accel_range, 'transverse specific force',
                                       'm/s^2')
            why = why or why_a
        if not (g_ok or a_ok) and why is not None:
            return why
        return p, g_ok, a_ok

    def _usable(self, k, xyz, limit, what, unit):
        """
        Return (usable, refusal or None) of the transverse part of a reading.

        Not provided (NaN) or stuck: not usable, no refusal (the status says a stuck one).
        """
        y, z = xyz[1], xyz[2]
        if math.isnan(y) and math.isnan(z):
            return False, None
        if not (math.isfinite(y) and math.isfinite(z)):
            return False, self._refuse('non-finite', f'imu: non-finite {what}')
        x = xyz[0] if math.isfinite(xyz[0]) else 0.0
        if max(abs(x), abs(y), abs(z)) >= limit:
            return False, self._refuse('saturated', f'imu: {what} saturated (at or beyond '
                                       f'{limit:g} {unit})')
        if self._stuck(k, (y, z)):
            self.refused['stuck'] = self.refused.get('stuck', 0) + 1
            if y == 0.0 and z == 0.0:
                self.status = f'imu: no {what} (zero: an Imu with the roll rate only?)'
            else:
                self.status = (f'imu: {what} stuck at ({y:g}, {z:g}) {unit} for '
                               f'{STUCK_COUNT}+ samples')
            return False, None
        return True, None

    def advance_roll(self, t, p):
        """Integrate the roll angle to t (trapezoid); restart the window after a long gap."""
        last = self._last
        if last is not None:
            dt = t - last[0]
            if dt > self.max_gap:
                self.reset()
                self.status = f'imu: gap of {dt:.3g} s in the stamps: fit window restarted'
            else:
                self.phi = math.fmod(self.phi + 0.5 * dt * (p + last[1]), 2.0 * math.pi)
                if len(self._periods) < 64:
                    self._periods.append(dt)
                    self.period = float(np.median(self._periods))
        self._last = (t, p)
        return complex(math.cos(self.phi), math.sin(self.phi))

    def add(self, t, gyro_nr, accel_nr, rot, g_ok, a_ok, terms):
        """
        Append one sample's rows, as `design` writes them.

        gyro_nr, accel_nr: the readings in the non-rolling frame; rot = exp(i Phi);
        g_ok, a_ok: which are usable; terms: (V, rho L, kappa, Omega, y_n, y_p, r_n,
        r_p, xi_f, xi_f') of the model at t.
        """
        if self._n == self._cap:
            self._compact()
        i = self._n
        g_n, g_p, g_c, a_n, a_p, a_c = columns(*terms)
        self._t[i] = t
        # Element by element: a numpy row from a tuple of complex costs several times more.
        ag, aa, y = self._ag, self._aa, self._y
        if g_ok:
            ag[i, 0], ag[i, 1], ag[i, 2], ag[i, 3] = g_n, g_p, g_c, rot
            y[i, 0] = gyro_nr
        else:
            ag[i, 0] = ag[i, 1] = ag[i, 2] = ag[i, 3] = y[i, 0] = 0.0
        if a_ok:
            aa[i, 0], aa[i, 1], aa[i, 2], aa[i, 4] = a_n, a_p, a_c, rot
            y[i, 1] = accel_nr
        else:
            aa[i, 0] = aa[i, 1] = aa[i, 2] = aa[i, 4] = y[i, 1] = 0.0
        self._n += 1
        self.samples += 1
        t_lo = t - self.window
        if self._t[self._lo] < t_lo:
            lo = self._lo + 1
            while self._t[lo] < t_lo:
                lo += 1
            self._lo = lo

    def _compact(self):
        lo, n = self._lo, self._n
        keep = n - lo
        names = ('_t', '_ag', '_aa', '_y')
        if keep > self._cap // 2:   # grow
            self._cap *= 2
        for name in names:
            old = getattr(self, name)
            new = np.zeros((self._cap,) + old.shape[1:], old.dtype)
            new[:keep] = old[lo:n]
            setattr(self, name, new)
        self._lo, self._n = 0, keep

    def rows(self):
        """Return the window's rows and stamps (views): A_g, y_g, A_a, y_a, t."""
        sl = slice(self._lo, self._n)
        return self._ag[sl], self._y[sl, 0], self._aa[sl], self._y[sl, 1], self._t[sl]

    def sigmas(self):
        """Return the gyro's and accelerometer's 1-sigma per axis and sample."""
        fs = 1.0 / self.period if self.period else 1.0
        return self.noise.gyro_density * math.sqrt(fs), self.noise.accel_density * math.sqrt(fs)

    def due(self, t):
        """Tell whether a solve is due at t (refit_interval since the last)."""
        return t - self.solved_t >= self.refit_interval

    def fit(self, t):
        """Solve over the window now; return the ImuSolution or None (status says why)."""
        self.solved_t = t
        ag, yg, aa, ya, _ = self.rows()
        if self._n - self._lo < 8:
            self.status = f'imu: waiting for samples ({self._n - self._lo} in the window)'
            return None
        sg, sa = self.sigmas()
        with np.errstate(all='ignore'):
            sol = solve(ag, yg, aa, ya, sg, sa, self.noise, self.source)
        if sol is None or not (cmath.isfinite(sol.K0) and cmath.isfinite(sol.K1)):
            self.status = 'imu: fit singular or not finite (window too short to separate ' \
                          'the modes, or no usable readings)'
            return None
        self.solution = sol
        self.status = None
        return sol
