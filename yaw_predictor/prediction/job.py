# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
A forecast job: a snapshot of the prediction, what every forecast runner runs.

The node's supervisor takes the snapshot (ros/supervisor.py, Supervisor.forecast_job);
a runner (ros/forecast_runner.py) runs it in the timer callback, on a worker thread or
in a child process, and hands the Forecast back with the job's stamp. With a
confidence, the job also gives the forecast's bounds at p (`forecast_bounds`): it runs
again with each vehicle coefficient at +-1 sigma and confidence.combine takes the
spread.
"""

from dataclasses import dataclass, replace
from typing import Any, Optional, Tuple

import numpy as np

from yaw_predictor.prediction.confidence import combine, forced_drift, uncertain_keys
from yaw_predictor.prediction.forecast import forecast
from yaw_predictor.prediction.streaming import StreamingPredictor


@dataclass(frozen=True)
class ForecastJob:
    """
    The inputs of one forecast (prediction.forecast.forecast), SI units.

    stamp_ns: the newest input stamp of the snapshot (the forecast's stamp);
    vehicle, atmosphere: the prediction's (None in a job sent to a child process,
    which holds its own, built from atmosphere_mapping); state, arms, rho_max,
    branch_sign: StreamingPredictor.state(), .arms(), .rho_max, .branch_sign;
    spin, roll_decay_time, until_altitude (m), step (m of altitude per RK4 step),
    gravity_damping, path_curvature: the forecast parameters in force; delta_max: Eq.
    28's running max so far (the modes stay failed ahead once it has passed 0.1).
    """

    stamp_ns: int
    vehicle: Any
    atmosphere: Any
    atmosphere_mapping: dict
    state: Tuple[float, ...]
    arms: Tuple
    rho_max: float
    branch_sign: Optional[float]
    spin: str
    until_altitude: float
    step: float
    gravity_damping: bool = False
    path_curvature: bool = False
    delta_max: float = 0.0
    forced0: Optional[Tuple] = None   # StreamingPredictor.forced_state(): xi_f, xi_f'
    roll_decay_time: Optional[float] = None
    confidence: Any = None   # confidence.StreamSpread: the bounds at p too; None: not

    def run(self, pause=None):
        """Compute the forecast; return the Forecast (raises ValueError, ArithmeticError)."""
        fc = forecast(self.vehicle, self.atmosphere, self.state, self.arms, self.rho_max,
                      self.spin, self.until_altitude, self.step, pause=pause,
                      branch_sign=self.branch_sign,
                      gravity_damping=self.gravity_damping,
                      roll_decay_time=self.roll_decay_time,
                      path_curvature=self.path_curvature, delta_max=self.delta_max,
                      forced0=self.forced0)
        if self.confidence is not None:
            fc.lower_conf, fc.upper_conf = forecast_bounds(self, fc)
        return fc

    def without_models(self):
        """Return the job without vehicle and atmosphere (what a child process is sent)."""
        return replace(self, vehicle=None, atmosphere=None)

    def with_models(self, vehicle, atmosphere):
        """Return the job with these vehicle and atmosphere."""
        return replace(self, vehicle=vehicle, atmosphere=atmosphere)


def _rebuilt_arms(vehicle, atmosphere, rebuild):
    """Return (arms, forced response) now of a prediction with another vehicle, same path."""
    samples, kwargs = rebuild
    sp = StreamingPredictor(vehicle, atmosphere, **kwargs)
    for raw in samples:
        sp.update(*raw)
    return sp.arms(), sp.forced_state()


def forecast_bounds(job, fc):
    """
    Return (lower_p, upper_p) along a forecast `fc` of a ForecastJob.

    Each +-1 sigma vehicle is forecast from the same state (its own trajectory,
    compared at the same times) continuing the same arms, or, for amplitudes from the
    initial disturbance, the arms that vehicle gives along the path flown so far. The
    fit's relative variance now is carried along in proportion to the bound, and the
    forced share's drift (e) with the time ahead.
    """
    spread = job.confidence
    shifted = []
    for key in uncertain_keys(job.vehicle):
        runs = []
        for n in (1.0, -1.0):
            v = job.vehicle.shifted(key, n)
            arms, forced0 = (job.arms, job.forced0) if spread.rebuild is None else \
                _rebuilt_arms(v, job.atmosphere, spread.rebuild)
            f = replace(job, vehicle=v, arms=arms, forced0=forced0, confidence=None).run()
            runs.append((np.interp(fc.path.time, f.path.time, f.upper),
                         np.interp(fc.path.time, f.path.time, f.lower)))
        shifted.append((runs[0][0], runs[0][1], runs[1][0], runs[1][1]))
    if fc.forced is not None:
        shifted.append(forced_drift(fc))
    scale = (np.asarray(fc.upper) / max(spread.upper, np.finfo(float).tiny)) ** 2
    var_u, var_l = spread.fit_variance
    return combine(fc.upper, fc.lower, spread.delta_max, spread.p, var_u * scale,
                   var_l * scale, shifted, spread.model_error)
