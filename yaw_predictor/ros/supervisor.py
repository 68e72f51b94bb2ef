# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The predictor node's state without ROS: fusion, time-jump restart, bookkeeping.

No rclpy here (the node, predictor_node.py, is the rclpy adapter around it). A
Supervisor takes decoded input samples (stamp in ns, value), validates and fuses them
(predict.fusion.InputFusion and its plausibility Gates), runs the StreamingPredictor
and returns what is to be published; it counts what /diagnostics reports (`status()`
takes it as one Status snapshot, from which diagnostics.py builds the report),
restarts the prediction when the stamps jump back (a looping bag, a restarted
replay), takes forecast snapshots (ForecastJob) and checks their results, and applies
parameter changes to the prediction.

It tells its owner about events through notify(kind, text): 'refused' (an input
sample or an update refused: text is the reason), 'restarted' (the flight restarted),
'stale' (the set of stale inputs changed; text None) and 'info' (a line to log).
The config mapping is shared with the owner, who updates it before `apply`.

VECTOR_OUTPUTS lists the per-update outputs: each is a geometry_msgs/Vector3Stamped
topic of the node whose x, y, z an `xyz(estimate, forecast, config)` function gives.
The node creates, publishes and records one publisher per row; a new output is one
row here (and its parameter, if any, in params.py).
"""

from dataclasses import dataclass
import math
import time
from typing import Any, Dict, Mapping, NamedTuple, Optional, Tuple

from yaw_predictor.flight.model import model_from_config
from yaw_predictor.io import forecast_message
from yaw_predictor.io.series import TopicCounter
from yaw_predictor.prediction import confidence
from yaw_predictor.prediction.fusion import Gates, InputFusion
from yaw_predictor.prediction.imu import ImuNoise
from yaw_predictor.prediction.job import ForecastJob
from yaw_predictor.prediction.streaming import StreamingPredictor

INPUTS = ('altitude', 'velocity', 'roll_rate')
TOPICS = INPUTS + ('yaw_measured',)
# An input stamped this much before the newest one starts a new flight (a looping
# bag, a restarted replay) instead of being refused as out of order for ever.
TIME_JUMP_BACK_NS = 1_000_000_000
# Changes of these parameters re-build the predictor over the flown path.
REBUILD_KEYS = ('vehicle_file', 'atmosphere', 'rho0', 'scale_height', 'speed_of_sound',
                'derivative_spacing', 'min_speed', 'gravity_damping', 'path_curvature')
GATE_KEYS = tuple(Gates._fields)


def imu_noise(config):
    """Return the IMU fit's ImuNoise of a config mapping (the imu_* parameters)."""
    return ImuNoise(config['imu_gyro_noise_density'], config['imu_accel_noise_density'],
                    config['imu_gyro_bias_sigma'], config['imu_accel_bias_sigma'],
                    config['imu_gyro_range'], config['imu_accel_range'])


def gates(config):
    """Return the fusion's Gates of a config mapping."""
    return Gates(*(float(config[k]) for k in GATE_KEYS))


def atmosphere_mapping(config):
    """Return the atmosphere of a config as an atmosphere_from_mapping mapping."""
    if config['atmosphere'] == 'us76':
        return {'model': 'us76'}
    return {'model': 'exponential', 'rho0': config['rho0'],
            'scale_height': config['scale_height'],
            'speed_of_sound': config['speed_of_sound']}


def _bounds_xyz(est, fc, config):
    """~/yaw_bounds: lower, upper, and the peak upper bound ahead (rad)."""
    peak = est.upper
    if fc is not None:
        peak = max(peak, fc.peak_after(est.t))
    return est.lower, est.upper, peak


def _confidence_xyz(est, fc, config):
    """~/yaw_bounds_confidence: lower, upper and the peak ahead at bound_confidence (rad)."""
    return confidence.bounds_now(est, fc, config['bound_confidence'], config['model_error'])


def _modal_xyz(est, fc, config):
    """~/modal_frequencies: nutation, precession (rad/s), running max of |delta|."""
    return est.nutation_rate, est.precession_rate, est.delta_max


# (topic, xyz(estimate, forecast, config)): the Vector3Stamped outputs of every update.
VECTOR_OUTPUTS = (
    ('~/yaw_bounds', _bounds_xyz),
    ('~/modal_frequencies', _modal_xyz),
    ('~/yaw_bounds_confidence', _confidence_xyz),
)


def _ignore(kind, text):
    pass


class FaultState(NamedTuple):
    """The counters of a Faults at one moment (Faults.snapshot())."""

    rejections: int
    last_rejection: Optional[str]
    rejection_hold_ns: int
    callback_errors: int
    last_callback_error: Optional[str]
    error_hold_ns: int


class Faults:
    """
    Refused inputs and exceptions caught in callbacks, for /diagnostics.

    Each is an ERROR on /diagnostics from when it happens for at least hold_s seconds
    of the monotonic clock (`*_hold_ns`).
    """

    def __init__(self, hold_s, monotonic_ns=time.monotonic_ns):
        self.hold_s = hold_s
        self._mono = monotonic_ns
        self.rejections = 0
        self.last_rejection = None
        self.rejection_hold_ns = 0
        self.callback_errors = 0
        self.last_callback_error = None
        self.error_hold_ns = 0

    def _hold(self):
        return self._mono() + int(self.hold_s * 1e9)

    def refused(self, reason):
        """Count a refused input sample."""
        self.rejections += 1
        self.last_rejection = reason
        self.rejection_hold_ns = self._hold()

    def exception(self, name, exc):
        """Count an exception caught in callback `name`; return its one-line text."""
        self.callback_errors += 1
        self.last_callback_error = f'{name}: {type(exc).__name__}: {exc}'
        self.error_hold_ns = self._hold()
        return self.last_callback_error

    def snapshot(self):
        """Return the FaultState now."""
        return FaultState(self.rejections, self.last_rejection, self.rejection_hold_ns,
                          self.callback_errors, self.last_callback_error, self.error_hold_ns)


@dataclass(frozen=True)
class Status:
    """
    What /diagnostics reports of a Supervisor at one moment (Supervisor.status()).

    Copies, so that a report is built from one consistent state whichever thread
    finishes a forecast meanwhile. Stamps are node-clock ns; input_wall_ns and the
    faults' holds are monotonic-clock ns. The counters run since start-up; the
    stamps, streams, estimate and forecast since the flight's last restart.
    """

    config: Mapping[str, Any]            # the parameters in force
    vehicle_name: str
    stamp_ns: Dict[str, Optional[int]]   # newest accepted stamp per topic (TOPICS)
    newest_ns: Optional[int]             # newest of INPUTS' stamps (None until all came)
    epoch_ns: Optional[int]              # the flight's epoch: its times are relative
    last_estimate: Any                   # the last published Estimate, or None
    last_stamp_ns: Optional[int]         # its stamp
    forecast_result: Any                 # the last usable Forecast, or None
    stale_inputs: Tuple[str, ...]
    complete_since_ns: Optional[int]     # newest input stamp when all inputs first came
    input_wall_ns: Optional[int]         # when the last input was accepted
    beyond_theory_altitude: Optional[float]   # m, where the linear theory first stopped
    measure_status: Optional[str]        # of the last yaw_measured fit
    imu_status: Optional[str]            # of the last IMU reading's fit (None: no IMU yet)
    faults: FaultState
    last_update_refusal: Optional[str]   # the predictor's last refused update
    samples: int                         # the predictor's updates
    published: int
    inputs_accepted: int
    inputs_merged: int
    batches: int
    largest_batch: int
    suppressed_nonfinite: int
    waiting_for_clock: int
    forecasts_failed: int
    flight_restarts: int
    received: Dict[str, int]             # messages taken per topic
    streams: Dict[str, Dict[str, Any]]   # TopicCounter.summary() per topic
    input_rejected: Dict[Tuple[str, str], int]   # the fusion's, per (topic, reason)
    update_rejected: Dict[str, int]              # the predictor's, per reason
    reanchored: Dict[str, int]                   # the fusion's steps, per topic


class Supervisor:
    """
    The prediction of the node from decoded samples (see the module docstring).

    update_on_input: each accepted sample that advances the newest stamp updates the
    prediction (take returns its output); False when a timer calls `step` instead
    (parameter update_rate).
    """

    def __init__(self, config, vehicle, atmosphere, notify=None, faults=None,
                 monotonic_ns=time.monotonic_ns):
        self.config = config
        self.vehicle, self.atmosphere = vehicle, atmosphere
        self.notify = _ignore if notify is None else notify
        self._mono = monotonic_ns
        self.faults = Faults(config['diagnostic_period'], monotonic_ns) if faults is None \
            else faults
        self.update_on_input = True
        self.fusion = InputFusion(config['min_speed'], gates(config))
        self.predictor = self.new_predictor()   # compiles the streaming step if needed
        self.received = dict.fromkeys(TOPICS, 0)   # messages taken, decodable or not
        self.waiting_for_clock = 0
        self.inputs_merged = 0
        self.suppressed_nonfinite = 0
        self.published = 0
        self.forecasts_failed = 0
        self.flight_restarts = 0
        self.batches = self.largest_batch = 0
        self.measure_status = None
        self.imu_status = None
        self._new_flight()

    def _new_flight(self):
        """Forget the state of the flight: stamps, estimates, the forecast."""
        self.stamp_ns = dict.fromkeys(TOPICS)    # newest accepted stamp of each topic
        self._newest_any_ns = None               # the newest of them
        # Per topic, from the stamps: received against expected, the largest gap.
        self.streams = {k: TopicCounter() for k in TOPICS}
        self.epoch_ns = None
        self.last_estimate = None
        self.last_stamp_ns = None
        self.forecast_result = None
        self.forecast_stamp_ns = 0
        self.stale_inputs = []
        self.complete_since_ns = None   # newest input stamp when all inputs first came
        self.input_wall_ns = None       # monotonic time of the last accepted input
        self.beyond_theory_altitude = None   # m, where the linear theory first stopped

    def new_predictor(self):
        """Return a StreamingPredictor of the config, vehicle and atmosphere in force."""
        c = self.config
        f = c['initial_nutation_fraction']
        model = model_from_config(c)
        sp = StreamingPredictor(self.vehicle, self.atmosphere,
                                initial_yaw=complex(0.0, math.radians(c['initial_yaw_deg'])),
                                nutation_fraction=None if f < 0 else f,
                                derivative_spacing=c['derivative_spacing'],
                                min_speed=c['min_speed'],
                                gravity_damping=model.gravity_damping,
                                path_curvature=model.path_curvature)
        if c.get('imu_fit', 'off') != 'off':   # prediction/imu.py, from an Imu roll_rate
            sp.enable_imu(c['imu_fit'], imu_noise(c), c['imu_fit_window'],
                          precision=c['imu_fit_precision'])
        return sp

    # -- inputs --------------------------------------------------------------------------

    def rel(self, ns):
        """Return a stamp (ns) in s since the flight's epoch (the first stamp, whole s)."""
        if self.epoch_ns is None:
            self.epoch_ns = ns - ns % 1_000_000_000
        return (ns - self.epoch_ns) * 1e-9

    def refuse(self, reason):
        """Count and report a refused sample (or update)."""
        self.faults.refused(reason)
        self.notify('refused', reason)

    def take(self, topic, ns, value, stamped):
        """
        Take a sample of altitude, velocity or roll_rate stamped ns.

        stamped False: ns is a receive time (no header stamp), 0 while the clock has no
        time yet. Returns (estimate, stamp ns) of the update it made, to be published,
        or None.
        """
        if ns == 0:
            self.waiting_for_clock += 1
            return None
        newest = self._newest_any_ns
        if newest is not None and ns < newest - TIME_JUMP_BACK_NS:
            self.restart(f'{topic} stamp {(newest - ns) * 1e-9:.3f} s behind the newest '
                         'input: time jumped back (a new flight or a restarted replay), '
                         'prediction restarted')
        t_rel = self.rel(ns)
        self.streams[topic].add(t_rel)
        reason = self.fusion.offer(topic, t_rel, value, same_stamp_ok=not stamped)
        if reason is not None:
            self.refuse(reason)
            return None
        self.stamp_ns[topic] = ns
        if self._newest_any_ns is None or ns > self._newest_any_ns:
            self._newest_any_ns = ns
        self.input_wall_ns = self._mono()
        if self.update_on_input:
            return self.step()
        return None

    def take_measured(self, ns, beta, alpha):
        """Take a yaw_measured sample (rad) stamped ns: re-fit the mode amplitudes."""
        if ns == 0:
            self.waiting_for_clock += 1
            return
        self.stamp_ns['yaw_measured'] = ns
        if self._newest_any_ns is None or ns > self._newest_any_ns:
            self._newest_any_ns = ns
        t_rel = self.rel(ns)
        self.streams['yaw_measured'].add(t_rel)
        p = self.predictor
        before = sum(p.rejected.values())
        self.measure_status = status = p.measure(t_rel, beta, alpha,
                                                 window=self.config['yaw_fit_window'])
        if sum(p.rejected.values()) != before:
            self.refuse(f'yaw_measured: {status}')
        elif status is not None and status.startswith('yaw_measured stamp'):
            self.refuse(status)

    def wants_imu(self):
        """Tell whether the prediction fits an IMU (parameter imu_fit not off)."""
        return self.predictor.imu is not None

    def take_imu(self, ns, gyro, accel):
        """Take the Imu reading of a roll_rate sample stamped ns: the IMU fit."""
        p = self.predictor
        if p.imu is None or ns == 0:
            return
        before = sum(p.rejected.values())
        status = p.measure_imu(self.rel(ns), gyro, accel)
        self.imu_status = status or 'ok'   # None: the fit was made and taken
        if sum(p.rejected.values()) != before:
            self.refuse(f'roll_rate {status}')

    def batch_taken(self, n):
        """Count a batch of n input messages taken at once."""
        self.batches += 1
        if n > self.largest_batch:
            self.largest_batch = n

    def restart(self, why):
        """Forget the flown path (a bag looped, a replay restarted): predict anew."""
        old = self.fusion
        self.fusion = InputFusion(self.config['min_speed'], gates(self.config))
        # Counters stay those since start-up (as /diagnostics reports them).
        self.fusion.accepted, self.fusion.rejected = old.accepted, old.rejected
        self.fusion.reanchored = old.reanchored
        self.predictor = self.new_predictor()
        self._new_flight()
        self.flight_restarts += 1
        self.notify('restarted', why)

    # -- updates -------------------------------------------------------------------------

    def newest_ns(self):
        """Return the newest stamp of altitude, velocity and roll_rate (ns)."""
        s = self.stamp_ns
        return max(s['altitude'], s['velocity'], s['roll_rate'])

    def status(self):
        """Return the Status of the supervisor now, for /diagnostics."""
        s, f, p = self.stamp_ns, self.fusion, self.predictor
        complete = all(s[t] is not None for t in INPUTS)
        return Status(
            config=dict(self.config), vehicle_name=self.vehicle.name, stamp_ns=dict(s),
            newest_ns=self.newest_ns() if complete else None, epoch_ns=self.epoch_ns,
            last_estimate=self.last_estimate, last_stamp_ns=self.last_stamp_ns,
            forecast_result=self.forecast_result, stale_inputs=tuple(self.stale_inputs),
            complete_since_ns=self.complete_since_ns, input_wall_ns=self.input_wall_ns,
            beyond_theory_altitude=self.beyond_theory_altitude,
            measure_status=self.measure_status, imu_status=self.imu_status,
            faults=self.faults.snapshot(),
            last_update_refusal=p.last_rejection, samples=p.samples,
            published=self.published, inputs_accepted=sum(f.accepted.values()),
            inputs_merged=self.inputs_merged, batches=self.batches,
            largest_batch=self.largest_batch, suppressed_nonfinite=self.suppressed_nonfinite,
            waiting_for_clock=self.waiting_for_clock, forecasts_failed=self.forecasts_failed,
            flight_restarts=self.flight_restarts, received=dict(self.received),
            streams={t: c.summary() for t, c in self.streams.items()},
            input_rejected=dict(f.rejected), update_rejected=dict(p.rejected),
            reanchored=dict(f.reanchored))

    def step(self):
        """Update the prediction from the newest of each input; (estimate, ns) or None."""
        f = self.fusion
        if not f.advanced():
            self.inputs_merged += 1   # taken, used by the next update
            return None
        if self.complete_since_ns is None:
            self.complete_since_ns = self.newest_ns()
        stale = f.stale(f.newest(), self.config['stale_timeout'])
        if stale:
            if stale != self.stale_inputs:
                self.stale_inputs = stale
                self.notify('stale', None)
            return None
        self.stale_inputs = []
        est = self.predictor.update(*f.sample())
        if est is None:
            self.refuse(self.predictor.last_rejection)
            return None
        if not est.finite:
            self.suppressed_nonfinite += 1
            return None
        return est, self.newest_ns()

    def outputs(self, est):
        """Return the x, y, z of every VECTOR_OUTPUTS row for an estimate."""
        fc, c = self.forecast_result, self.config
        return [xyz(est, fc, c) for _, xyz in VECTOR_OUTPUTS]

    def mark_published(self, est, ns):
        """Record that the outputs of est (stamped ns) went out."""
        self.published += 1
        if self.beyond_theory_altitude is None and est.beyond_theory:
            self.beyond_theory_altitude = est.altitude
        self.last_estimate = est
        self.last_stamp_ns = ns

    # -- the forecast --------------------------------------------------------------------

    def forecast_job(self):
        """Return a ForecastJob of the prediction now, or None (nothing to forecast)."""
        p = self.predictor
        if self.last_estimate is None or p.estimate is None or self.stale_inputs:
            return None
        c = self.config
        return ForecastJob(
            stamp_ns=self.last_stamp_ns, vehicle=self.vehicle, atmosphere=self.atmosphere,
            atmosphere_mapping=atmosphere_mapping(c), state=p.state(), arms=p.arms(),
            rho_max=p.rho_max, branch_sign=p.branch_sign, spin=c['forecast_spin'],
            until_altitude=c['forecast_until_altitude'], step=c['forecast_step'],
            gravity_damping=p.gravity_damping, path_curvature=p.path_curvature,
            delta_max=p.estimate.delta_max, forced0=p.forced_state(),
            roll_decay_time=c['forecast_roll_decay_time'],
            confidence=confidence.streaming_spread(p, c['bound_confidence'], c['model_error']))

    def forecast_done(self, ns, fc):
        """
        Take a finished forecast of the snapshot stamped ns; return its rows or None.

        None: computed for a flight since restarted, or not usable (empty, non-finite:
        counted as failed). Called from whichever thread finished it.
        """
        newest = self._newest_any_ns or 0
        if ns > newest + TIME_JUMP_BACK_NS:
            return None
        rows = forecast_message.rows(fc)
        if not bool(rows.size) or not math.isfinite(float(rows.sum())):
            self.forecasts_failed += 1
            return None
        self.forecast_result = fc
        self.forecast_stamp_ns = ns
        return rows

    def forecast_failed(self, text):
        """Count a forecast that raised."""
        self.forecasts_failed += 1

    # -- parameters ----------------------------------------------------------------------

    def apply(self, changes, loaded):
        """
        Apply accepted parameter changes (already in config) to the prediction.

        loaded: objects params.validate built ('vehicle', 'atmosphere'), taken from it.
        """
        c = self.config
        keys = set(changes)
        if 'vehicle' in loaded:
            self.vehicle = loaded.pop('vehicle')
        if 'atmosphere' in loaded:
            self.atmosphere = loaded.pop('atmosphere')
        if keys & set(GATE_KEYS):
            self.fusion.gates = gates(c)
        if 'diagnostic_period' in keys:
            self.faults.hold_s = c['diagnostic_period']
        if keys & set(REBUILD_KEYS):
            self.fusion.min_speed = c['min_speed']
            old = self.predictor
            old.min_speed = c['min_speed']
            # Built aside and swapped in one assignment.
            self.predictor = old.rebuilt(self.vehicle, self.atmosphere,
                                         c['derivative_spacing'], c['gravity_damping'],
                                         c['path_curvature'])
            self.forecast_result = None
            self.notify('info', f'prediction re-built over {old.samples} samples with '
                        f'vehicle {self.vehicle.name!r}, atmosphere {self.atmosphere.name}')
        if any(k.startswith('imu_') for k in keys) and not keys & set(REBUILD_KEYS):
            self.predictor.imu = None   # a new IMU fit, its rows gathered anew
            if c['imu_fit'] != 'off':
                self.predictor.enable_imu(c['imu_fit'], imu_noise(c), c['imu_fit_window'],
                                          precision=c['imu_fit_precision'])
        if {'initial_yaw_deg', 'initial_nutation_fraction'} & keys:
            f = c['initial_nutation_fraction']
            self.predictor.set_initial_disturbance(
                complex(0.0, math.radians(c['initial_yaw_deg'])), 0j, None if f < 0 else f)
