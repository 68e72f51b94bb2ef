# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Aerodynamic parameters from a flown yaw history or IMU: least squares on the WKB motion.

What is fitted. Along the flown path (rebuilt from the altitude, velocity and
roll_rate topics, yaw_predictor.analysis.flown_path.path_from_flight) the WKB motion
xi = K0 xi_n + K1 xi_p (wkb.evaluate) depends on Eq. 4's damping D, static M and
Magnus T parameters. The prior vehicle gives their shapes over Mach; the fit scales
them: D(S) = a_D D_prior(S), M(S) = a_M M_prior(S), T(S) = a_T T_prior(S), for the
subset chosen (`fit`, default all three), and reports each as its value at the
reference Mach (the median Mach of the fitted samples) with its 1-sigma uncertainty.
The mode amplitudes enter linearly: for each trial (a_D, a_M, a_T) the start state
(xi, dxi/dS) at the first fitted sample is solved by complex linear least squares
(variable projection), so the nonlinear search is over the scale factors only.

The forced response to the path's curvature (theory/curvature.py; `path_curvature`,
on by default with gravity's share of the damping, as every engine) is in the model:
xi = K0 xi_n + K1 xi_p + xi_f, xi_f the particular solution from rest at the first
fitted sample for the trial's coefficients. Any other start of it is a free motion, so
the fitted K0, K1 take it up. Without it a coast's measured yaw carries a part the free
modes cannot follow, and the fit biases D, M, T to follow it.

Uncertainty: the covariance s^2 (J^T J)^-1 of the scale factors from the Jacobian J
of the projected residual at the optimum, with s^2 = RSS / (N - p) (N real residuals:
2 per sample; p = fitted scales + 4 real amplitude parameters). It assumes white
measurement noise and a correct model shape; the WKB model's own error (about 1 % of
the motion where |delta| stays small, docs/theory.md) biases the fit when the noise
is far below it.

Refusals (IdentifyError, an InputError): no yaw_measured, a yaw amplitude not
clearly above the measurement noise (estimated from fourth differences of the yaw
samples), fewer than MIN_CYCLES oscillation cycles in the record by the prior's
Eq. 42 rates, a prior motion that is not oscillatory over the record, or a fit that
leaves a residual far above both the noise and a tenth of the signal. A residual
between (model error above the noise, as on noise-free 6-DOF data) is reported in
`note`: sigma then measures the misfit, not the noise.

From an IMU (`source` 'imu', 'rates', 'accelerations'; 'auto' where the flight has no
yaw_measured): the same variable projection on the Imu's transverse readings
(prediction/imu.py's kinematics, docs/theory.md): for each trial the linear unknowns
K0', K1', the frame's rotation c (the IMU's roll offset) and the transverse biases, with
a prior row per bias, by weighted linear least squares on the gyros' and/or the
accelerometers' rows, each whitened by its sensor's noise per axis and sample
(estimated from the readings as noise_rms does, or from `imu_noise`'s densities). The
roll angle is integrated from the Imu's own roll rate; the path's spin is the roll
rate's 0.1 s means (a spline through a noisy gyro fails Eq. 28's WKB error). sigma from
the whitened Jacobian as above. Refusals as for the yaw: fewer than 16 usable
readings, transverse readings within MIN_SNR of the noise about their quadratic trend
(the turn rate's slow part), the prior's cycles, a residual beyond MAX_RESIDUAL times
the noise and MAX_MISFIT of the signal. The result's `measured` is then the yaw the
accelerometers imply, -(f_nr - b_a exp(i Phi)) / kappa in the model's frame (with
rates alone, an independent check of the fit), and `imu` holds each sensor's noise,
residual and amplitude, c and the biases.

The updated vehicle (`IdentifyResult.vehicle_mapping`) realises the fitted values
through the least-known coefficient of each: CM_alpha scaled by a_M; D through
CMq_plus_CMalphadot (CN_alpha and CD, which also set the trajectory, kept); T through
CMp_alpha. Tables keep the prior's Mach grid.
"""

from dataclasses import dataclass, field, replace
import math

import numpy as np
from scipy.optimize import least_squares

from yaw_predictor.analysis.flown_path import (
    common_times, measured_yaw, path_coefficients, PATH_TOPICS)
from yaw_predictor.analysis.replay import imu_fit
from yaw_predictor.environment.atmosphere import us76
from yaw_predictor.errors import InputError
from yaw_predictor.io.series import TopicSeries
from yaw_predictor.prediction import imu
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory import wkb

PARAMETERS = ('D', 'M', 'T')
UNITS = {'D': 'm^2/kg', 'M': 'm/kg', 'T': 'm^2/kg'}
MIN_CYCLES = 2.0
MIN_SNR = 5.0        # 90th percentile of |yaw| over the noise rms
MAX_RESIDUAL = 3.0   # residual rms over noise rms ...
MAX_MISFIT = 0.1     # ... and over the signal rms, beyond both of which the fit is refused
MODEL_ERROR_NOTE = ('residual well above the noise: the model error dominates, and sigma '
                    'scales it as if it were noise (not a statistical uncertainty)')
ROLL_RATE_MEAN_S = 0.1   # s, the roll rate's smoothing for the path of an IMU fit
SOURCES = ('auto', 'yaw_measured', 'imu', 'rates', 'accelerations')
IMU_SOURCES = {'imu': 'both', 'rates': 'rates', 'accelerations': 'accelerations'}


class IdentifyError(InputError):
    """The flight cannot support the fit (no usable oscillation, or the model fails)."""


@dataclass
class IdentifyResult:
    names: tuple                 # fitted parameters, a subset of PARAMETERS in order
    values: dict                 # name -> value at reference_mach (SI, see UNITS)
    sigma: dict                  # name -> 1-sigma of values
    scale: dict                  # name -> fitted factor on the prior's profile
    scale_sigma: dict
    prior: dict                  # name -> prior value at reference_mach
    covariance: np.ndarray       # of the fitted scale factors, in `names` order
    correlation: np.ndarray
    reference_mach: float
    residual_rms: float          # rad, complex residual rms over the fitted samples
    noise_rms: float             # rad, estimated per-component measurement noise
    cycles: float                # oscillation cycles in the record (prior's Eq. 42)
    samples: int
    xi0: complex                 # fitted start state at the first fitted sample
    dxi0_ds: complex
    time: np.ndarray             # s, fitted samples
    measured: np.ndarray         # complex yaw at `time`
    fitted: np.ndarray           # complex WKB motion of the fit at `time`
    prior_fitted: np.ndarray     # complex WKB motion of the prior (amplitudes fitted)
    altitude: np.ndarray
    note: str = ''
    vehicle: object = field(repr=False, default=None)
    gravity_damping: bool = True   # the model fitted (recorded as every output does)
    path_curvature: bool = True
    source: str = 'yaw_measured'   # what was fitted (SOURCES but 'auto')
    imu: dict = None               # an IMU fit's per-sensor figures, frame rotation, biases

    def vehicle_mapping(self, name=None):
        """
        Return the prior vehicle's mapping with the fitted parameters (module docstring).

        Its `uncertainty:` block holds the fitted 1-sigmas (`uncertainty_block`) beside the
        prior's for what was not fitted, so the next prediction's confidence bounds are
        calibrated by this flight.
        """
        out = updated_vehicle_mapping(self.vehicle, self.scale, name=name)
        out['uncertainty'] = self.uncertainty_block()
        return out

    def uncertainty_block(self):
        """
        Return the vehicle file's `uncertainty:` mapping: 1-sigma per coefficient.

        Through the coefficient that realises each fitted parameter (module docstring):
        M as CM_alpha {rel: sigma of a_M}; D as CMq_plus_CMalphadot and T as CMp_alpha,
        each the change of Eq. 4 inverted (kernels.eq4_cmq, eq4_cmp) by one sigma at the
        reference Mach. The fit's correlations are not kept (the block is per key).
        The prior's entries for the other keys are kept.
        """
        block = {k: ({'rel': v} if kind == 'rel' else v)
                 for k, (kind, v) in (self.vehicle.uncertainty or {}).items()}
        mach, props = self.reference_mach, self.vehicle.mass_props
        cna = float(self.vehicle.coefficient('CN_alpha', mach))
        cd = float(self.vehicle.coefficient('CD', mach))
        if 'M' in self.names:
            block['CM_alpha'] = {'rel': float(f'{self.scale_sigma["M"]:.4g}')}
        for name, key, inverse in (('D', 'CMq_plus_CMalphadot', K.eq4_cmq),
                                   ('T', 'CMp_alpha', K.eq4_cmp)):
            if name in self.names:
                v, s = self.values[name], self.sigma[name]
                step = inverse(v + s, cna, cd, props) - inverse(v, cna, cd, props)
                block[key] = float(f'{abs(step):.4g}')
        return block

    def summary(self):
        """Return a JSON-friendly dict of the fit."""
        out = {
            'fitted': list(self.names),
            'reference_mach': self.reference_mach,
            'values': self.values, 'sigma': self.sigma, 'prior': self.prior,
            'scale': self.scale, 'scale_sigma': self.scale_sigma,
            'correlation': self.correlation.tolist(),
            'residual_rms_rad': self.residual_rms, 'noise_rms_rad': self.noise_rms,
            'cycles': self.cycles, 'samples': self.samples, 'note': self.note,
            'gravity_damping': self.gravity_damping, 'path_curvature': self.path_curvature,
            'units': {k: UNITS[k] for k in self.names}, 'source': self.source,
        }
        if self.imu is not None:
            out['imu'] = self.imu
        for k in ('residual_rms_rad', 'noise_rms_rad'):   # no accelerometer: no yaw
            if not math.isfinite(out[k]):
                out[k] = None
        return out


def noise_rms(values):
    """Per-component white-noise rms from fourth differences (robust: MAD-based)."""
    d4 = np.diff(np.asarray(values, dtype=float), n=4, axis=0)
    # Var of the fourth difference of white noise is C(8, 4) sigma^2 = 70 sigma^2; a
    # signal sampled at w dt << 1 contributes only (w dt)^4 of its amplitude.
    mad = np.median(np.abs(d4 - np.median(d4, axis=0)), axis=0)
    return float(np.mean(1.4826 * mad / math.sqrt(70.0)))


def _scaled(c, names, a):
    """Scale D, M, T of c (gravity's share of the damping, c.P_gravity, stays)."""
    kw = {}
    for name, factor in zip(names, a):
        kw[name] = getattr(c, name) * factor
        if name == 'D':
            kw['dD_ds'] = c.dD_ds * factor
    return replace(c, **kw)


def _basis(c, j, span, vehicle=None):
    r = wkb.evaluate(c, 1.0, 0.0, fit_index=j, forcing=vehicle)
    x2 = wkb.evaluate(c, 0.0, 1.0 / span, fit_index=j).xi
    return np.stack([r.xi, x2], axis=1), r


def _project(c, xi, j, span, vehicle=None):
    """
    Best amplitudes for coefficients c: (motion, start state scaled, residual).

    vehicle: also the forced response to the path's curvature (module docstring), from
    rest at the first sample, for these coefficients (its lift slope from the vehicle).
    """
    a, r = _basis(c, j, span, vehicle)
    forced = 0.0 if vehicle is None else r.forced.xi
    sol, *_ = np.linalg.lstsq(a, xi - forced, rcond=None)
    motion = a @ sol + forced
    return motion, sol, motion - xi


def _fit_names(fit):
    names = tuple(fit)
    bad = [n for n in names if n not in PARAMETERS]
    if bad or not names or len(set(names)) != len(names):
        raise InputError(f'--fit: expected a subset of {",".join(PARAMETERS)}, got '
                         f'{",".join(names) or "nothing"}')
    return tuple(n for n in PARAMETERS if n in names)


def fitted_source(flight, source='auto'):
    """
    Return the source identify fits: 'yaw_measured', 'imu', 'rates' or 'accelerations'.

    'auto': yaw_measured where the flight has it (16 samples or more), else the IMU's
    rates and accelerations ('imu'); raises IdentifyError when the source asked for (or
    any, for 'auto') is not in the flight.
    """
    if source not in SOURCES:
        raise InputError(f'identify source {source!r}: expected one of {", ".join(SOURCES)}')
    ser = flight.series
    has_yaw = 'yaw_measured' in ser and len(ser['yaw_measured'].time) >= 16
    has_imu = 'imu' in ser and len(ser['imu'].time) > 0
    if source == 'auto':
        if has_yaw:
            return 'yaw_measured'
        if has_imu:
            return 'imu'
        raise IdentifyError('identify: the flight has no (or too few) yaw_measured samples '
                            'and no IMU readings (a sensor_msgs/Imu on roll_rate)')
    if source == 'yaw_measured' and not has_yaw:
        raise IdentifyError('identify: the flight has no (or too few) yaw_measured samples')
    if source != 'yaw_measured' and not has_imu:
        raise IdentifyError(f'identify: source {source!r}: the flight has no IMU readings '
                            '(a sensor_msgs/Imu on roll_rate)')
    return source


def _oscillation(c, t, window):
    """
    Check the prior's motion over t: return (cycles, None), or (None, window) to refit.

    The window: where the motion stops holding before the record's end (a coast to
    apogee) and the user gave none, the record up to there.
    """
    prior = wkb.evaluate(_scaled(c, (), ()), 0.0, 0.0, motion=False)
    osc = np.asarray(prior.oscillatory, bool)
    usable = osc & (np.asarray(prior.delta_max) <= K.TRUST_LIMIT)
    if window is None and not usable.all() and usable[0]:
        # The top of a coast to apogee stops oscillating (Re u^2 <= 0) and the WKB error
        # grows: without a window of the user's, fit the record up to there.
        cut = int(np.argmin(usable))
        if cut >= 16:
            return None, (float(t[0]), float(t[cut - 1]))
    if np.mean(osc) < 0.9:
        raise IdentifyError(f'identify: no usable oscillation: the motion of the prior vehicle '
                            f'is not oscillatory over {100 * (1 - np.mean(osc)):.0f} % of the '
                            f'fit window (Re u^2 <= 0); choose one with --window T0:T1')
    beat = 0.5 * np.abs(prior.nutation_rate - prior.precession_rate) * c.speed
    cycles = float(np.trapezoid(beat, t) / (2 * math.pi))
    if cycles < MIN_CYCLES:
        raise IdentifyError(f'identify: no usable oscillation: only {cycles:.2g} cycles in '
                            f'the record (at least {MIN_CYCLES:g} needed)')
    return cycles, None


def _solve_scales(residual, n):
    sol = least_squares(residual, np.ones(n), method='lm', x_scale='jac', diff_step=1e-6)
    if not np.all(np.isfinite(sol.x)):
        raise IdentifyError('identify: the fit did not converge')
    return sol


def _covariance(jac, s2):
    try:
        return s2 * np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        raise IdentifyError('identify: the parameters are not identifiable from this record '
                            '(singular Jacobian)') from None


def _values(vehicle, c, names, a, cov):
    """Return the result's fields of the fitted scales a and their covariance."""
    sig = np.sqrt(np.diag(cov))
    mach_ref = float(np.median(c.mach))
    ref = vehicle.parameters(mach_ref, 0.0, 1.0)
    prior_vals = {'D': float(ref.D), 'M': float(ref.M), 'T': float(ref.T)}
    return dict(
        names=names,
        values={n: prior_vals[n] * float(a[i]) for i, n in enumerate(names)},
        sigma={n: abs(prior_vals[n]) * float(sig[i]) for i, n in enumerate(names)},
        scale={n: float(a[i]) for i, n in enumerate(names)},
        scale_sigma={n: float(sig[i]) for i, n in enumerate(names)},
        prior={n: prior_vals[n] for n in names}, covariance=cov,
        correlation=cov / np.outer(sig, sig), reference_mach=mach_ref, vehicle=vehicle)


def identify(flight, vehicle, fit=PARAMETERS, atmosphere=None, window=None,
             gravity='inverse-square', path_curvature=True, source='auto', imu_noise=None):
    """
    Fit D, M, T (a subset: `fit`) and the mode amplitudes to a flight's yaw_measured or IMU.

    flight: a SimulatedFlight-like object (series of altitude, velocity, roll_rate, and
    yaw_measured or imu); vehicle: the prior (its Mach shapes are kept); atmosphere:
    default US76; window: (t0, t1) in s to restrict the fitted samples. gravity:
    'inverse-square' (the default, as the theory's gravity_damping) or a value in m/s^2
    adds gravity's share of V'/V to the damping (flown_path.path_coefficients' gravity)
    so that the fitted D is the aerodynamic one on a real, gravity-decelerated coast;
    None fits the paper's Eq. 3. path_curvature: the forced response to the path's
    curvature in the model (module docstring; with gravity only, as every engine).
    source: 'auto' (yaw_measured if the flight has it, else the IMU), 'yaw_measured',
    'imu' (rates and accelerations), 'rates' or 'accelerations' (module docstring);
    imu_noise: a prediction.imu.ImuNoise whose densities weight the IMU's readings
    (None: the noise estimated from the readings; its bias priors, the defaults').
    Returns IdentifyResult; raises IdentifyError when the record cannot support the fit.
    """
    names = _fit_names(fit)
    source = fitted_source(flight, source)
    atmosphere = atmosphere or us76()
    if source != 'yaw_measured':
        return _identify_imu(flight, vehicle, names, atmosphere, window, gravity,
                             path_curvature, source, imu_noise)
    t = _yaw_times(flight, window)
    c = path_coefficients(flight, vehicle, atmosphere, t, gravity=gravity)
    xi = measured_yaw(flight, t)
    noise = _yaw_noise(flight, t, xi)
    cycles, cut = _oscillation(c, t, window)
    if cut is not None:
        return identify(flight, vehicle, names, atmosphere, cut, gravity, path_curvature,
                        source)
    forced = bool(path_curvature) and gravity is not None
    return _fit_yaw(vehicle, c, names, t, xi, noise, cycles, gravity is not None, forced)


def _yaw_times(flight, window):
    """Return the instants fitted: the common sample times within the window (16 at least)."""
    t_all = common_times(flight)
    keep = np.ones(len(t_all), dtype=bool)
    if window is not None:
        keep = (t_all >= window[0]) & (t_all <= window[1])
    t = t_all[keep]
    if len(t) < 16:
        raise IdentifyError('identify: fewer than 16 yaw samples in the fit window')
    return t


def _yaw_noise(flight, t, xi):
    """Return yaw_measured's noise rms over t; IdentifyError where xi is not clearly above it."""
    y = flight.series['yaw_measured']
    sel = (y.time >= t[0]) & (y.time <= t[-1])
    noise = max(noise_rms(y.values[sel]), 1e-12)
    # The 90th percentile of |xi - mean|: about 2.1 sigma for noise alone.
    amp = float(np.percentile(np.abs(xi - xi.mean()), 90))
    if amp < MIN_SNR * noise:
        raise IdentifyError(
            f'identify: no usable oscillation: yaw amplitude {math.degrees(amp):.3g} deg '
            f'(90th percentile) is below {MIN_SNR:g} x the measurement noise '
            f'({math.degrees(noise):.3g} deg rms per axis)')
    return noise


def _fit_yaw(vehicle, c, names, t, xi, noise, cycles, gravity_damping, forced):
    """Fit the scales to the measured yaw xi at t (forced: its forced response too)."""
    veh = vehicle if forced else None
    j = 0
    span = max(float(c.s[-1] - c.s[0]), 1.0)
    scale_r = 1.0 / noise

    def residual(a):
        _, _, r = _project(_scaled(c, names, a), xi, j, span, veh)
        return np.concatenate([r.real, r.imag]) * scale_r

    sol = _solve_scales(residual, len(names))
    a = sol.x
    cf = _scaled(c, names, a)
    motion, amp, r = _project(cf, xi, j, span, veh)
    n_res, p = 2 * len(t), len(names) + 4
    rss = float(np.sum(np.abs(r) ** 2))
    cov = _covariance(sol.jac / scale_r, rss / max(n_res - p, 1))
    res_rms = math.sqrt(rss / len(t))
    note = _yaw_misfit(xi, res_rms, noise)
    prior_motion, _, _ = _project(_scaled(c, (), ()), xi, j, span, veh)
    return IdentifyResult(
        **_values(vehicle, c, names, a, cov), residual_rms=res_rms, noise_rms=noise,
        cycles=cycles, samples=len(t), xi0=complex(amp[0]), dxi0_ds=complex(amp[1] / span),
        time=t, measured=xi, fitted=motion, prior_fitted=prior_motion, altitude=c.altitude,
        note=note, gravity_damping=gravity_damping, path_curvature=forced)


def _yaw_misfit(xi, res_rms, noise):
    """Return the fit's note; IdentifyError where the residual is far above noise and signal."""
    signal_rms = float(np.sqrt(np.mean(np.abs(xi) ** 2)))
    if res_rms > max(MAX_RESIDUAL * math.sqrt(2.0) * noise, MAX_MISFIT * signal_rms):
        raise IdentifyError(
            f'identify: the WKB motion does not fit this record (residual '
            f'{math.degrees(res_rms):.3g} deg rms against noise {math.degrees(noise):.3g} '
            f'deg and signal {math.degrees(signal_rms):.3g} deg): check the vehicle, the '
            'window, or the data')
    if res_rms > 2.0 * math.sqrt(2.0) * noise:
        return MODEL_ERROR_NOTE
    return ''


def _detrended_amplitude(t, x):
    """90th percentile of |x - its quadratic trend| (the turn rate's slow part taken out)."""
    u = (t - t.mean()) / max(np.ptp(t), 1e-9)
    v = np.stack([np.ones_like(u), u, u * u], axis=1)
    coef, *_ = np.linalg.lstsq(v, x, rcond=None)
    return float(np.percentile(np.abs(x - v @ coef), 90))


def _roll_rate_means(series, width=ROLL_RATE_MEAN_S):
    """
    Return the roll rate as its means over `width` s: the spin from a noisy roll gyro.

    An Imu's roll rate carries the gyro's noise at its full rate; a spline through it
    puts that noise into G and, twice differentiated, into Eq. 28's WKB error, which
    then fails the modes (and flags the forced response) where nothing fails.
    """
    t, v = np.asarray(series.time, float), np.asarray(series.values, float)
    if len(t) < 8:
        return series
    n = int(round(width / float(np.median(np.diff(t)))))
    m = len(t) // n * n if n >= 2 else 0
    if m < 4 * n:
        return series
    return TopicSeries(time=t[:m].reshape(-1, n).mean(axis=1),
                       values=v[:m].reshape(-1, n, v.shape[1]).mean(axis=1))


class _ImuRows:
    """
    The IMU's whitened rows along the fitted samples, for one trial's coefficients.

    The model terms are replay's (analysis/replay/imu_fit.path_terms on offline's unit
    modes), the rows prediction/imu.design's; the unknowns (K0', K1', c and the biases
    of the sources fitted) by weighted linear least squares with a prior row per bias,
    as prediction/imu.solve sets them up.
    """

    def __init__(self, win, vehicle, forced, use_g, use_a, sg, sa, noise):
        self.win, self.vehicle, self.forced = win, vehicle, forced
        self.use_g, self.use_a, self.sg, self.sa = use_g, use_a, sg, sa
        self.noise = noise
        self.cols = [0, 1, 2] + ([3] if use_g else []) + ([4] if use_a else [])

    def system(self, c):
        """Return (A, y, terms): whitened rows over the usable readings and bias priors."""
        w = self.win
        with np.errstate(all='ignore'):
            r = wkb.evaluate(c, 1.0, 0.0, motion=False,
                             forcing=self.vehicle if self.forced else None)
            terms = imu_fit.path_terms(c, r, r.forced, self.vehicle, wkb.unit_modes(r),
                                       slice(None))
        ag, yg, aa, ya = imu.design(terms, w.gyro, w.accel, w.rot, w.gyro_ok, w.accel_ok)
        blocks, rhs = [], []
        for use, ok, a, y, sigma, k, sb in (
                (self.use_g, w.gyro_ok, ag, yg, self.sg, 3, self.noise.gyro_bias),
                (self.use_a, w.accel_ok, aa, ya, self.sa, 4, self.noise.accel_bias)):
            if use:
                prior = np.zeros((1, 5), complex)
                prior[0, k] = 1.0 / sb
                blocks += [a[ok] / sigma, prior]
                rhs += [y[ok] / sigma, np.zeros(1, complex)]
        return np.concatenate(blocks)[:, self.cols], np.concatenate(rhs), terms

    def project(self, c):
        """Return (theta over all 5 unknowns, whitened residual, terms) for coefficients c."""
        a, y, terms = self.system(c)
        norm = np.linalg.norm(a, axis=0)
        norm[norm == 0] = 1.0
        # Columns to unit norm: the unknowns differ by orders of magnitude.
        sol, *_ = np.linalg.lstsq(a / norm, y, rcond=None)
        theta = np.zeros(5, complex)
        theta[self.cols] = sol / norm
        return theta, a @ (sol / norm) - y, terms


def _imu_motion(theta, terms):
    """Return the motion and its S-derivative in the IMU frame: K0' y_n + K1' y_p + c xi_f."""
    _, _, _, _, y_n, y_p, r_n, r_p, xf, dxf = terms
    k0, k1, cc = theta[:3]
    return (k0 * y_n + k1 * y_p + cc * xf,
            k0 * r_n * y_n + k1 * r_p * y_p + cc * dxf)


def _identify_imu(flight, vehicle, names, atmosphere, window, gravity, path_curvature,
                  source, noise):
    """identify() on the IMU's readings (module docstring, "From an IMU")."""
    kind = IMU_SOURCES[source]
    flight, lo, hi = _imu_flight(flight, window)
    ser = flight.series
    given = noise is not None
    noise = (noise or imu.ImuNoise()).check()
    win = _imu_readings(ser, lo, hi, kind, noise)
    t = win.time
    c = path_coefficients(flight, vehicle, atmosphere, t, gravity=gravity)
    # The readings in body axes at the fitted samples, for the noise from the data.
    raw = np.asarray(ser['imu'].values, float)[np.searchsorted(ser['imu'].time, t)]
    fs_sg, fs_sa = win.fit.sigmas()
    sensors = _imu_sensors(win, raw, kind, fs_sg if given else None, fs_sa if given else None)
    cycles, cut = _oscillation(c, t, window)
    if cut is not None:
        return identify(flight, vehicle, names, atmosphere, cut, gravity, path_curvature,
                        source, noise if given else None)

    forced = bool(path_curvature) and gravity is not None
    use_g, use_a = 'rates' in sensors, 'accelerations' in sensors
    sg = sensors.get('rates', {}).get('noise_rms', 1.0)
    sa = sensors.get('accelerations', {}).get('noise_rms', 1.0)
    rows = _ImuRows(win, vehicle, forced, use_g, use_a, sg, sa, noise)
    a, cov, cf, theta, r, terms = _imu_scales(c, names, rows)
    note = _imu_misfit(sensors, r, rows.system(cf)[1])
    fitted, dfitted, u = _model_frame(theta, terms)
    measured, res_rms, yaw_noise, b_a = _accelerometer_yaw(
        win, theta, terms, fitted, u, use_a, raw, fs_sa if given else None)
    theta0, _, terms0 = rows.project(_scaled(c, (), ()))
    prior_motion = _model_frame(theta0, terms0)[0]
    fit_imu = {'sensors': sensors, 'noise_from': 'given' if given else 'data',
               'frame_rotation': [float(theta[2].real), float(theta[2].imag)],
               'gyro_bias_rad_s': [float(theta[3].real), float(theta[3].imag)],
               'accel_bias_m_s2': [float(complex(b_a).real), float(complex(b_a).imag)]}
    return IdentifyResult(
        **_values(vehicle, c, names, a, cov), residual_rms=res_rms, noise_rms=yaw_noise,
        cycles=cycles, samples=len(t), xi0=complex(fitted[0]), dxi0_ds=complex(dfitted[0]),
        time=t, measured=measured, fitted=fitted, prior_fitted=prior_motion,
        altitude=c.altitude, note=note, gravity_damping=gravity is not None,
        path_curvature=forced, source=source, imu=fit_imu)


def _imu_flight(flight, window):
    """
    Return (flight, lo, hi): its roll rate as means, and the span all its topics cover.

    The span: from the latest first sample to the earliest last one of the path's
    topics and the IMU, within `window`.
    """
    ser = dict(flight.series)
    missing = [k for k in PATH_TOPICS if k not in ser or len(ser[k].time) < 4]
    if missing:
        raise IdentifyError(f'identify: topic(s) {", ".join(missing)} missing or too short')
    ser['roll_rate'] = _roll_rate_means(ser['roll_rate'])
    lo = max(ser[k].time[0] for k in PATH_TOPICS + ('imu',) if k in ser)
    hi = min(ser[k].time[-1] for k in PATH_TOPICS + ('imu',) if k in ser)
    if window is not None:
        lo, hi = max(lo, window[0]), min(hi, window[1])
    return replace(flight, series=ser), lo, hi


def _imu_readings(ser, lo, hi, kind, noise):
    """Return the IMU's window over [lo, hi], cut to the readings `kind` fits (16 at least)."""
    # Gated as 'both' whatever is fitted: the accelerometers' yaw is the figure's too.
    win = imu_fit.imu_window(ser, lo, hi - lo, 'both', noise) if hi > lo else None
    use_g, use_a = kind != 'accelerations', kind != 'rates'
    if win is not None:
        used = (win.gyro_ok & use_g) | (win.accel_ok & use_a)
    if win is None or np.count_nonzero(used) < 16:
        status = f' ({win.fit.status})' if win is not None and win.fit.status else ''
        raise IdentifyError(f'identify: fewer than 16 usable IMU samples ({kind}) in the fit '
                            f'window{status}')
    return replace(win, **{f: getattr(win, f)[used] for f in
                           ('time', 'gyro', 'accel', 'rot', 'gyro_ok', 'accel_ok')})


def _imu_sensors(win, raw, kind, gyro_sigma, accel_sigma):
    """
    Return {'rates', 'accelerations': noise_rms, amplitude, unit, samples} of the sensors fitted.

    gyro_sigma, accel_sigma: the given noise (None: from the readings raw). Raises
    IdentifyError where no sensor has 16 readings, or none an oscillation MIN_SNR times
    above its noise.
    """
    t = win.time
    use_g, use_a = kind != 'accelerations', kind != 'rates'
    sensors = {}
    for use, name, ok, x, cols, sig_given, unit in (
            (use_g, 'rates', win.gyro_ok, win.gyro, slice(1, 3), gyro_sigma, 'rad/s'),
            (use_a, 'accelerations', win.accel_ok, win.accel, slice(4, 6), accel_sigma,
             'm/s^2')):
        if not use or np.count_nonzero(ok) < 16:
            continue
        amp = _detrended_amplitude(t[ok], x[ok])
        sigma = sig_given if sig_given is not None else noise_rms(raw[ok, cols])
        # Noise-free readings (a 6-DOF record): each sensor weighted by its own scale.
        sigma = max(sigma, 1e-6 * float(np.sqrt(np.mean(np.abs(x[ok]) ** 2))), 1e-300)
        sensors[name] = {'noise_rms': sigma, 'amplitude': amp, 'unit': unit,
                         'samples': int(np.count_nonzero(ok))}
    if not sensors:
        raise IdentifyError(f'identify: fewer than 16 usable IMU samples ({kind}) in the fit '
                            'window')
    if max(s['amplitude'] / s['noise_rms'] for s in sensors.values()) < MIN_SNR:
        said = '; '.join(f'{k} {s["amplitude"]:.3g} {s["unit"]} against noise '
                         f'{s["noise_rms"]:.3g} {s["unit"]} rms per axis'
                         for k, s in sensors.items())
        raise IdentifyError('identify: no usable oscillation: the transverse readings of '
                            'the IMU (90th percentile about their trend) are below '
                            f'{MIN_SNR:g} x the measurement noise: {said}')
    return sensors


def _imu_scales(c, names, rows):
    """Fit the scales to the IMU's rows: (scales, covariance, coefficients, theta, r, terms)."""
    def residual(a):
        _, r, _ = rows.project(_scaled(c, names, a))
        return np.concatenate([r.real, r.imag])

    sol = _solve_scales(residual, len(names))
    a = sol.x
    cf = _scaled(c, names, a)
    theta, r, terms = rows.project(cf)
    n_res, p = 2 * len(r), len(names) + 2 * len(rows.cols)
    rss = float(np.sum(np.abs(r) ** 2))
    cov = _covariance(sol.jac, rss / max(n_res - p, 1))
    return a, cov, cf, theta, r, terms


def _imu_misfit(sensors, r, yw):
    """
    Add each sensor's residual to `sensors`; return the fit's note.

    r, yw: the whitened residual and readings, the sensors' rows in order, each followed
    by its bias prior's. Raises IdentifyError where the residual is far above both the
    noise and a tenth of the signal.
    """
    # Per sensor: the whitened residual per axis (1: the noise) and its signal.
    at, worst = 0, 0.0
    misfit = 0.0
    for name in ('rates', 'accelerations'):
        if name in sensors:
            n = sensors[name]['samples']
            part, sig = r[at:at + n], yw[at:at + n]
            at += n + 1                      # and its bias prior row
            whitened = math.sqrt(float(np.sum(np.abs(part) ** 2)) / (2 * n))
            sensors[name]['residual_rms'] = whitened * sensors[name]['noise_rms']
            sensors[name]['residual_over_noise'] = whitened
            worst = max(worst, whitened)
            misfit = max(misfit, math.sqrt(float(np.sum(np.abs(part) ** 2))
                                           / max(float(np.sum(np.abs(sig) ** 2)), 1e-300)))
    if worst > MAX_RESIDUAL and misfit > MAX_MISFIT:
        said = '; '.join(f'{k} {s["residual_rms"]:.3g} against noise {s["noise_rms"]:.3g} '
                         f'{s["unit"]}' for k, s in sensors.items())
        raise IdentifyError(f'identify: the WKB motion does not fit this IMU record '
                            f'(residual rms per axis: {said}): check the vehicle, the window, '
                            'or the data')
    return MODEL_ERROR_NOTE if worst > 2.0 else ''


def _model_frame(theta, terms):
    """Return the fitted motion, its S-derivative and the rotation u into the model's frame."""
    # Into the model's frame as prediction/imu.py has it: a rotation by conj(c)/|c|.
    motion, dmotion = _imu_motion(theta, terms)
    u = theta[2].conjugate() / abs(theta[2]) if abs(theta[2]) > 0 else 1.0
    return u * motion, u * dmotion, u


def _accelerometer_yaw(win, theta, terms, fitted, u, use_a, raw, accel_sigma):
    """
    Return the yaw the accelerometers imply, its rms residual, its noise and their bias.

    The yaw: -(f_nr - b_a exp(i Phi)) / kappa, beside the fit (the figure's dots); with
    rates alone (not use_a), b_a from these readings against the fit. accel_sigma: the
    given noise (None: from the readings raw). NaN where no accelerometer reading is usable.
    """
    kappa, a_ok = terms[2], win.accel_ok
    b_a = theta[4]
    if not use_a and np.any(a_ok):
        b_a = np.vdot(win.rot[a_ok], win.accel[a_ok] + kappa[a_ok] * fitted[a_ok] / u) \
            / np.count_nonzero(a_ok)
    measured = np.full(len(win.time), np.nan + 1j * np.nan)
    measured[a_ok] = -u * (win.accel[a_ok] - b_a * win.rot[a_ok]) / kappa[a_ok]
    res_yaw = measured[a_ok] - fitted[a_ok]
    res_rms = float(np.sqrt(np.mean(np.abs(res_yaw) ** 2))) if np.any(a_ok) else math.nan
    yaw_noise = math.nan
    if np.any(a_ok):
        s_a = accel_sigma if accel_sigma is not None else noise_rms(raw[a_ok, 4:6])
        yaw_noise = float(np.sqrt(np.mean((s_a / kappa[a_ok]) ** 2)))
    return measured, res_rms, yaw_noise, b_a


def _table(coef, grid):
    return coef(grid) if not coef.is_constant else np.full(len(grid), coef.value[0])


def updated_vehicle_mapping(vehicle, scale, name=None):
    """Vehicle mapping with D, M, T scaled by `scale` ({name: factor}), as in the docstring."""
    grids = [c.mach for c in vehicle.aero.values() if not c.is_constant]
    grid = np.unique(np.concatenate(grids)) if grids else np.array([1.0])
    const = not grids
    props = vehicle.mass_props
    cna = _table(vehicle.aero['CN_alpha'], grid)
    cd = _table(vehicle.aero['CD'], grid)
    cma = _table(vehicle.aero['CM_alpha'], grid)
    cmq = _table(vehicle.aero['CMq_plus_CMalphadot'], grid)
    cmp_ = _table(vehicle.aero['CMp_alpha'], grid)
    par = vehicle.parameters(grid, 0.0, 1.0)
    if 'M' in scale:
        cma = cma * scale['M']
    if 'D' in scale:
        d_new = np.asarray(par.D) * scale['D']
        cmq = K.eq4_cmq(d_new, cna, cd, props)
    if 'T' in scale:
        t_new = np.asarray(par.T) * scale['T']
        cmp_ = K.eq4_cmp(t_new, cna, cd, props)

    def out(values, key):
        values = np.broadcast_to(values, grid.shape)
        if const or vehicle.aero[key].is_constant and np.ptp(values) == 0:
            return float(f'{float(values[0]):.6g}')
        return {'mach': [float(f'{x:.6g}') for x in grid],
                'value': [float(f'{x:.6g}') for x in values]}

    fitted = ', '.join(f'{k} x {v:.4g}' for k, v in scale.items())
    return {
        'name': name or f'{vehicle.name} (identified)',
        'notes': f'yaw_predictor identify: {fitted} on the prior {vehicle.name!r}.',
        'reference_area': vehicle.reference_area,
        'reference_length': vehicle.reference_length,
        'mass': vehicle.mass, 'axial_inertia': vehicle.axial_inertia,
        'transverse_inertia': vehicle.transverse_inertia,
        'aero': {'CN_alpha': out(cna, 'CN_alpha'), 'CD': out(cd, 'CD'),
                 'CM_alpha': out(cma, 'CM_alpha'),
                 'CMq_plus_CMalphadot': out(cmq, 'CMq_plus_CMalphadot'),
                 'CMp_alpha': out(cmp_, 'CMp_alpha')},
    }
