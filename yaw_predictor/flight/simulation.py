# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Reference flight simulator: a case flown as sensor samples, with the true yaw.

The coast is the case's trajectory (a ballistic point-mass coast over the case's
atmosphere, CD over Mach, spin held at constant p/V, constant or decaying). The truth
`yaw_measured` is the linear yaw equation integrated numerically along that path
(reference.solve_numerical, DOP853, coefficients evaluated at every step), not the WKB
theory under test: by default (`truth: forced`) Eq. 3 with gravity's damping, forced
by the path's curvature on a coast (curvature.forcing_function, docs/curvature.md), the
whole linear physics of a real coast; `truth: free` is Eq. 3 alone, with the case's
theory.gravity_damping. Each topic is sampled at its own rate, with optional Gaussian
noise, a constant bias and random dropouts, deterministically for a given seed.

Topics and units (the node's inputs): altitude (m MSL), velocity (ENU m/s: x east,
y north, z up; the path's plane is at `heading_deg` from north towards east),
roll_rate (rad/s), yaw_measured (beta, alpha in rad, non-rolling frame; optional:
rates_hz.yaw_measured 0 leaves it out, the truth is kept). With `imu:` (flight/imu_sensor.py)
the topic `imu` holds sensor_msgs/Imu readings of the true motion (body rates and
specific forces, REP 103 body axes), and roll_rate is its x rate at its stamps.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from yaw_predictor.errors import InputError
from yaw_predictor.flight.case import bounded_number, check_keys
from yaw_predictor.flight.imu_sensor import imu_config_from_mapping, imu_readings
from yaw_predictor.io.series import TopicSeries
from yaw_predictor.theory.coefficients import coefficient_function, path_has_gravity
from yaw_predictor.theory.curvature import forcing_function
from yaw_predictor.theory.reference import solve_numerical

TOPICS = ('altitude', 'velocity', 'roll_rate', 'yaw_measured')
SIM_KEYS = ('rates_hz', 'noise', 'bias', 'dropout', 'seed', 'heading_deg', 'start_stamp_s',
            'truth', 'imu')
TRUTHS = ('forced', 'free', 'rocketpy')
DEFAULT_RATES_HZ = {'altitude': 20.0, 'velocity': 100.0, 'roll_rate': 1000.0,
                    'yaw_measured': 100.0}


@dataclass
class SimulationConfig:
    """Sampling and sensor-error settings; per-topic dicts keyed by TOPICS."""

    rates_hz: dict = field(default_factory=lambda: dict(DEFAULT_RATES_HZ))
    noise: dict = field(default_factory=dict)      # 1-sigma, topic units
    bias: dict = field(default_factory=dict)       # constant offset, topic units
    dropout: dict = field(default_factory=dict)    # probability that a sample is lost
    seed: int = 0
    heading_deg: float = 0.0
    start_stamp_s: float = 1000.0   # stamp of t = 0: sim time well clear of 0
    truth: str = 'forced'           # TRUTHS: the equation the true yaw is integrated from
    imu: object = None              # imu_sensor.ImuSensorConfig, None: no Imu


def _per_topic(section, data, lo, hi):
    if not isinstance(data, dict):
        raise InputError(f'simulation.{section}: expected a mapping of topic: value')
    out = {}
    for k, v in data.items():
        if k not in TOPICS:
            raise InputError(f'simulation.{section}: unknown topic {k!r} (expected '
                             f'{", ".join(TOPICS)})')
        out[k] = bounded_number(f'simulation.{section}.{k}', v, lo, hi)
    return out


def simulation_config_from_mapping(data):
    """Validate the optional `simulation:` section of a case file."""
    if data is None:
        return SimulationConfig()
    check_keys('simulation', data, SIM_KEYS)
    cfg = SimulationConfig()
    if 'rates_hz' in data:
        cfg.rates_hz.update(_per_topic('rates_hz', data['rates_hz'], 0.0, 10000.0))
    cfg.noise = _per_topic('noise', data.get('noise', {}), 0.0, 1e6)
    cfg.bias = _per_topic('bias', data.get('bias', {}), -1e6, 1e6)
    cfg.dropout = _per_topic('dropout', data.get('dropout', {}), 0.0, 0.99)
    seed = data.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f'simulation.seed: expected a non-negative integer, got {seed!r}')
    cfg.seed = seed
    for key in ('heading_deg', 'start_stamp_s'):
        if key in data:
            v = data[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f'simulation.{key}: expected a finite number, got {v!r}')
            setattr(cfg, key, float(v))
    if cfg.start_stamp_s < 0:
        raise InputError('simulation.start_stamp_s: must be >= 0')
    cfg.imu = imu_config_from_mapping(data.get('imu'))
    cfg.truth = data.get('truth', cfg.truth)
    if cfg.truth not in TRUTHS:
        raise InputError(f'simulation.truth: expected one of {", ".join(TRUTHS)}, got '
                         f'{cfg.truth!r}')
    return cfg


@dataclass
class SimulatedFlight:
    """
    Everything a simulated flight produced; `series` holds the sensor topics.

    series: {topic: io.series.TopicSeries}, times in s since burnout.
    """

    series: dict
    config: SimulationConfig
    duration_s: float
    truth_time: np.ndarray   # s, the yaw truth before noise and dropouts
    truth_xi: np.ndarray     # complex beta + i alpha, rad


def true_yaw(case, s, truth='forced', with_rate=False):
    """
    Return the true yaw xi (complex, rad) at distances s along the case's path.

    truth 'forced': Eq. 3 with gravity's damping and, on a path with gravity, the
    forcing of its curvature; 'free': Eq. 3 with the case's gravity_damping, unforced.
    From the case's initial yaw and yaw rate at s = 0. with_rate: (xi, dxi/dS).
    """
    path = case.path
    forced = truth == 'forced' and path_has_gravity(path)
    gravity = forced or case.gravity_damping
    at = coefficient_function(path, case.vehicle, case.atmosphere, with_gravity=gravity)
    fa = forcing_function(path, case.vehicle, case.atmosphere) if forced else None
    scale = None
    if forced:   # atol floored at 0.01 deg: the forced response grows from 0 to degrees
        scale = max(abs(case.xi0), abs(case.dxi0_ds) * 100.0, math.radians(0.01))
    xi, dxi = solve_numerical(s, at, case.xi0, case.dxi0_ds, forcing_at=fa, scale=scale)
    return (xi, dxi) if with_rate else xi


def simulate(case, config=None, progress=None):
    """
    Fly `case` and sample its topics (see the module docstring).

    progress(fraction, text) is called on long steps when given.
    """
    cfg = config or SimulationConfig()
    if cfg.truth == 'rocketpy':
        raise InputError('simulation.truth: rocketpy is a 6-DOF flight, not this simulator: '
                         'yaw-predictor simulate --truth rocketpy (analysis.sixdof.from_vehicle)')
    path = case.path
    # Fine map between time and S, to sample topics at their own times.
    s_fine = np.linspace(0.0, path.s_end, max(4000, case.points))
    st = path.state(s_fine)
    duration = float(st.time[-1])
    rng = np.random.default_rng(cfg.seed)
    series = {}
    heading = math.radians(cfg.heading_deg)
    truth_t = truth_xi = None
    imu = cfg.imu if cfg.imu is not None and cfg.imu.rate_hz > 0 else None
    for topic in TOPICS:
        rate = cfg.rates_hz.get(topic, 0.0)
        if rate <= 0 and topic == 'yaw_measured' and imu is not None:
            # No yaw_measured: the truth still, at its default rate, for the scores.
            t = np.arange(0.0, duration, 1.0 / DEFAULT_RATES_HZ[topic])
            truth_t, truth_xi = t, true_yaw(case, np.interp(t, st.time, s_fine), cfg.truth)
        if rate <= 0:
            continue
        t = np.arange(0.0, duration, 1.0 / rate)
        s = np.interp(t, st.time, s_fine)
        p = path.state(s)
        if topic == 'altitude':
            vals = p.altitude[:, None]
        elif topic == 'velocity':
            horiz = p.speed * np.cos(p.gamma)
            vals = np.stack([horiz * math.sin(heading), horiz * math.cos(heading),
                             p.speed * np.sin(p.gamma)], axis=1)
        elif topic == 'roll_rate':
            vals = p.roll_rate[:, None]
        else:
            if progress:
                progress(0.0, f'integrating Eq. 3 ({cfg.truth}) over {duration:.0f} s '
                         'of flight')
            xi = true_yaw(case, s, cfg.truth)
            truth_t, truth_xi = t, xi
            vals = np.stack([xi.real, xi.imag], axis=1)
        vals = vals + cfg.bias.get(topic, 0.0)
        sigma = cfg.noise.get(topic, 0.0)
        noise = rng.standard_normal(vals.shape)  # drawn always: same stream per seed
        if sigma > 0:
            vals = vals + sigma * noise
        keep = rng.random(len(t)) >= cfg.dropout.get(topic, 0.0)
        series[topic] = TopicSeries(time=t[keep], values=vals[keep])
    if imu is not None:
        t = np.arange(0.0, duration, 1.0 / imu.rate_hz)
        s = np.interp(t, st.time, s_fine)
        xi, dxi = true_yaw(case, s, cfg.truth, with_rate=True)
        vals, _ = imu_readings(case, t, s, xi, dxi, imu, np.random.default_rng(cfg.seed + 1))
        series['imu'] = TopicSeries(time=t, values=vals)
        series['roll_rate'] = TopicSeries(time=t, values=vals[:, :1].copy())
    if progress:
        progress(1.0, 'flight simulated')
    return SimulatedFlight(series=series, config=cfg, duration_s=duration,
                           truth_time=truth_t, truth_xi=truth_xi)
