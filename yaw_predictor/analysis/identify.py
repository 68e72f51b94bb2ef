# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Aerodynamic parameters from a flown yaw history: least squares on the WKB motion.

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

The updated vehicle (`IdentifyResult.vehicle_mapping`) realises the fitted values
through the least-known coefficient of each: CM_alpha scaled by a_M; D through
CMq_plus_CMalphadot (CN_alpha and CD, which also set the trajectory, kept); T through
CMp_alpha. Tables keep the prior's Mach grid.
"""

from dataclasses import dataclass, field, replace
import math

import numpy as np
from scipy.optimize import least_squares

from yaw_predictor.analysis.flown_path import common_times, measured_yaw, path_coefficients
from yaw_predictor.environment.atmosphere import us76
from yaw_predictor.errors import InputError
from yaw_predictor.theory import curvature
from yaw_predictor.theory import kernels as K
from yaw_predictor.theory import wkb

PARAMETERS = ('D', 'M', 'T')
UNITS = {'D': 'm^2/kg', 'M': 'm/kg', 'T': 'm^2/kg'}
MIN_CYCLES = 2.0
MIN_SNR = 5.0        # 90th percentile of |yaw| over the noise rms
MAX_RESIDUAL = 3.0   # residual rms over noise rms ...
MAX_MISFIT = 0.1     # ... and over the signal rms, beyond both of which the fit is refused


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
        return {
            'fitted': list(self.names),
            'reference_mach': self.reference_mach,
            'values': self.values, 'sigma': self.sigma, 'prior': self.prior,
            'scale': self.scale, 'scale_sigma': self.scale_sigma,
            'correlation': self.correlation.tolist(),
            'residual_rms_rad': self.residual_rms, 'noise_rms_rad': self.noise_rms,
            'cycles': self.cycles, 'samples': self.samples, 'note': self.note,
            'gravity_damping': self.gravity_damping, 'path_curvature': self.path_curvature,
            'units': {k: UNITS[k] for k in self.names},
        }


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


def _basis(c, j, span):
    r = wkb.evaluate(c, 1.0, 0.0, fit_index=j)
    x2 = wkb.evaluate(c, 0.0, 1.0 / span, fit_index=j).xi
    return np.stack([r.xi, x2], axis=1), r


def _project(c, xi, j, span, vehicle=None):
    """
    Best amplitudes for coefficients c: (motion, start state scaled, residual).

    vehicle: also the forced response to the path's curvature (module docstring), from
    rest at the first sample, for these coefficients (its lift slope from the vehicle).
    """
    a, r = _basis(c, j, span)
    forced = 0.0
    if vehicle is not None:
        with np.errstate(all='ignore'):
            forced = curvature.forced_numpy(c, r, vehicle).xi
    sol, *_ = np.linalg.lstsq(a, xi - forced, rcond=None)
    motion = a @ sol + forced
    return motion, sol, motion - xi


def identify(flight, vehicle, fit=PARAMETERS, atmosphere=None, window=None,
             gravity='inverse-square', path_curvature=True):
    """
    Fit D, M, T (a subset: `fit`) and the mode amplitudes to a flight's yaw_measured.

    flight: a SimulatedFlight-like object (series of altitude, velocity, roll_rate,
    yaw_measured); vehicle: the prior (its Mach shapes are kept); atmosphere: default
    US76; window: (t0, t1) in s to restrict the fitted samples. gravity: 'inverse-square'
    (the default, as the theory's gravity_damping) or a value in m/s^2 adds gravity's
    share of V'/V to the damping (flown_path.path_coefficients' gravity) so that the
    fitted D is the aerodynamic one on a real, gravity-decelerated coast; None fits the
    paper's Eq. 3. path_curvature: the forced response to the path's curvature in the
    model (module docstring; with gravity only, as every engine). Returns
    IdentifyResult; raises IdentifyError when the record cannot support the fit.
    """
    names = tuple(fit)
    bad = [n for n in names if n not in PARAMETERS]
    if bad or not names or len(set(names)) != len(names):
        raise InputError(f'--fit: expected a subset of {",".join(PARAMETERS)}, got '
                         f'{",".join(names) or "nothing"}')
    names = tuple(n for n in PARAMETERS if n in names)
    if 'yaw_measured' not in flight.series or len(flight.series['yaw_measured'].time) < 16:
        raise IdentifyError('identify: the flight has no (or too few) yaw_measured samples')
    atmosphere = atmosphere or us76()
    t_all = common_times(flight)
    keep = np.ones(len(t_all), dtype=bool)
    if window is not None:
        keep = (t_all >= window[0]) & (t_all <= window[1])
    t = t_all[keep]
    if len(t) < 16:
        raise IdentifyError('identify: fewer than 16 yaw samples in the fit window')
    c = path_coefficients(flight, vehicle, atmosphere, t, gravity=gravity)
    xi = measured_yaw(flight, t)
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
    prior = wkb.evaluate(_scaled(c, (), ()), 0.0, 0.0, motion=False)
    osc = np.asarray(prior.oscillatory, bool)
    usable = osc & (np.asarray(prior.delta_max) <= K.TRUST_LIMIT)
    if window is None and not usable.all() and usable[0]:
        # The top of a coast to apogee stops oscillating (Re u^2 <= 0) and the WKB error
        # grows: without a window of the user's, fit the record up to there.
        cut = int(np.argmin(usable))
        if cut >= 16:
            return identify(flight, vehicle, fit, atmosphere, (float(t[0]), float(t[cut - 1])),
                            gravity, path_curvature)
    if np.mean(osc) < 0.9:
        raise IdentifyError(f'identify: no usable oscillation: the motion of the prior vehicle '
                            f'is not oscillatory over {100 * (1 - np.mean(osc)):.0f} % of the '
                            f'fit window (Re u^2 <= 0); choose one with --window T0:T1')
    beat = 0.5 * np.abs(prior.nutation_rate - prior.precession_rate) * c.speed
    cycles = float(np.trapezoid(beat, t) / (2 * math.pi))
    if cycles < MIN_CYCLES:
        raise IdentifyError(f'identify: no usable oscillation: only {cycles:.2g} cycles in '
                            f'the record (at least {MIN_CYCLES:g} needed)')

    j = 0
    span = max(float(c.s[-1] - c.s[0]), 1.0)
    scale_r = 1.0 / noise
    forced = bool(path_curvature) and gravity is not None
    veh = vehicle if forced else None

    def residual(a):
        _, _, r = _project(_scaled(c, names, a), xi, j, span, veh)
        return np.concatenate([r.real, r.imag]) * scale_r

    a0 = np.ones(len(names))
    sol = least_squares(residual, a0, method='lm', x_scale='jac', diff_step=1e-6)
    a = sol.x
    if not np.all(np.isfinite(a)):
        raise IdentifyError('identify: the fit did not converge')
    cf = _scaled(c, names, a)
    motion, amp, r = _project(cf, xi, j, span, veh)
    n_res, p = 2 * len(t), len(names) + 4
    rss = float(np.sum(np.abs(r) ** 2))
    s2 = rss / max(n_res - p, 1)
    jac = sol.jac / scale_r
    try:
        cov = s2 * np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        raise IdentifyError('identify: the parameters are not identifiable from this record '
                            '(singular Jacobian)') from None
    res_rms = math.sqrt(rss / len(t))
    signal_rms = float(np.sqrt(np.mean(np.abs(xi) ** 2)))
    if res_rms > max(MAX_RESIDUAL * math.sqrt(2.0) * noise, MAX_MISFIT * signal_rms):
        raise IdentifyError(
            f'identify: the WKB motion does not fit this record (residual '
            f'{math.degrees(res_rms):.3g} deg rms against noise {math.degrees(noise):.3g} '
            f'deg and signal {math.degrees(signal_rms):.3g} deg): check the vehicle, the '
            'window, or the data')
    note = ''
    if res_rms > 2.0 * math.sqrt(2.0) * noise:
        note = ('residual well above the noise: the model error dominates, and sigma '
                'scales it as if it were noise (not a statistical uncertainty)')
    sig = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sig, sig)
    mach_ref = float(np.median(c.mach))
    ref = vehicle.parameters(mach_ref, 0.0, 1.0)
    prior_vals = {'D': float(ref.D), 'M': float(ref.M), 'T': float(ref.T)}
    prior_motion, _, _ = _project(_scaled(c, (), ()), xi, j, span, veh)
    return IdentifyResult(
        names=names,
        values={n: prior_vals[n] * float(a[i]) for i, n in enumerate(names)},
        sigma={n: abs(prior_vals[n]) * float(sig[i]) for i, n in enumerate(names)},
        scale={n: float(a[i]) for i, n in enumerate(names)},
        scale_sigma={n: float(sig[i]) for i, n in enumerate(names)},
        prior={n: prior_vals[n] for n in names}, covariance=cov, correlation=corr,
        reference_mach=mach_ref, residual_rms=res_rms, noise_rms=noise, cycles=cycles,
        samples=len(t), xi0=complex(amp[0]), dxi0_ds=complex(amp[1] / span), time=t,
        measured=xi, fitted=motion, prior_fitted=prior_motion, altitude=c.altitude,
        note=note, vehicle=vehicle, gravity_damping=gravity is not None,
        path_curvature=forced)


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
