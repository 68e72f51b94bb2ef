# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
A forecast job: a snapshot of the prediction, what every forecast runner runs.

No rclpy here. The supervisor takes the snapshot (Supervisor.forecast_job); a runner
(forecast_runner.py) runs it in the timer callback, on a worker thread or in a child
process, and hands the Forecast back with the job's stamp.
"""

from dataclasses import dataclass, replace
from typing import Any, Optional, Tuple

from yaw_predictor.prediction.confidence import forecast_bounds
from yaw_predictor.prediction.forecast import forecast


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
    confidence: Any = None   # predict.confidence.StreamSpread: the bounds at p too; None: not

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
