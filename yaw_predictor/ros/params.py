# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's parameters: one table (name, default, description, range or choices).

`declare(node)` declares them all with ParameterDescriptors (rclpy enforces the
ranges itself); `validate(changes, config)` is the cross-field check of the node's
set-parameters callback: it returns (reason, loaded), reason None when the change is
accepted, `loaded` holding the objects built while checking (a vehicle read from a
new vehicle_file, an atmosphere), so that the node swaps them in without reading
the file twice. config/params.yaml holds the same defaults (a test checks that).
What an accepted value does to the prediction (the gates, the atmosphere, which
changes re-build the predictor) is supervisor.py's (Supervisor.apply).
"""

import math
import os
from pathlib import Path
from typing import NamedTuple, Optional, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from yaw_predictor.environment.atmosphere import atmosphere_from_mapping
from yaw_predictor.errors import InputError
from yaw_predictor.flight.vehicle import default_vehicle_path, load_vehicle
from yaw_predictor.io.messages import ADAPTERS, DEFAULT_TYPES
from yaw_predictor.prediction import confidence
from yaw_predictor.prediction.forecast import ALL_SPIN_MODELS
from yaw_predictor.ros.forecast_runner import MODES as FORECAST_WORKERS
from yaw_predictor.ros.supervisor import atmosphere_mapping
from yaw_predictor.theory import kernels as K


class Spec(NamedTuple):
    name: str
    default: object
    description: str
    range: Optional[Tuple[float, float]] = None
    choices: Optional[Tuple[str, ...]] = None


ATMOSPHERES = ('us76', 'exponential')

SPECS = (
    Spec('vehicle_file', '', 'Vehicle YAML file (docs/cli.md format); empty: the embedded '
         'representative 9-inch sounding rocket. Loaded and checked when set; applied '
         'live (the flown path is re-evaluated with it).'),
    Spec('atmosphere', 'us76', 'Atmosphere model: us76 (US Standard 1976, extended) or '
         'exponential (rho0, scale_height, speed_of_sound).', choices=ATMOSPHERES),
    Spec('rho0', 1.225, 'Exponential atmosphere: density at altitude 0, kg/m^3.',
         (1e-6, 100.0)),
    Spec('scale_height', 6700.0, 'Exponential atmosphere: scale height 1/beta, m.',
         (100.0, 1.0e6)),
    Spec('speed_of_sound', 300.0, 'Exponential atmosphere: constant speed of sound, m/s.',
         (1.0, 1.0e4)),
    Spec('initial_yaw_deg', 2.0, 'Initial disturbance at the first sample: total yaw '
         '(put on alpha), deg.', (0.0, 90.0)),
    Spec('initial_nutation_fraction', -1.0, 'Split of initial_yaw_deg into the nutation '
         'arm f and the precession arm 1 - f, in phase (so the first upper bound is the '
         'initial yaw). Negative: no split given, the yaw starts with zero yaw rate '
         '(the case-file convention), which fixes the split by the modal rates.',
         (-1.0, 1.0)),
    Spec('yaw_fit_window', 0.5, 'yaw_measured: the mode amplitudes are re-fitted by least '
         'squares to the measurements of the last this many seconds, s.', (0.001, 60.0)),
    # The IMU fit (prediction/imu.py, docs/theory.md): from a sensor_msgs/Imu roll_rate.
    Spec('imu_fit', 'both', 'Without yaw_measured, fit the mode amplitudes to the Imu of '
         'roll_rate (roll_rate_msg_type sensor_msgs/msg/Imu): its transverse rates, '
         'accelerations, both, or off.',
         choices=('both', 'rates', 'accelerations', 'off')),
    Spec('imu_fit_window', 2.0, 'IMU fit: the sliding window, s (a few nutation cycles).',
         (0.05, 60.0)),
    Spec('imu_fit_precision', 0.02, 'IMU fit: a new fit replaces the one in force when its '
         'relative 1-sigma of the upper bound is below this, or below the one in force.',
         (1e-6, 10.0)),
    Spec('imu_gyro_noise_density', 1.0e-4, 'IMU gyro white noise, rad/s/sqrt(Hz) (tactical '
         'MEMS: 1e-4 = 0.34 deg/sqrt(h)).', (1e-9, 1.0)),
    Spec('imu_accel_noise_density', 1.0e-3, 'IMU accelerometer white noise, '
         'm/s^2/sqrt(Hz) (tactical MEMS: 1e-3 = 0.06 m/s/sqrt(h)).', (1e-9, 10.0)),
    Spec('imu_gyro_bias_sigma', 1.0e-3, 'IMU fit: 1-sigma prior of the transverse gyro '
         'bias it estimates, rad/s.', (1e-9, 1.0)),
    Spec('imu_accel_bias_sigma', 0.05, 'IMU fit: 1-sigma prior of the transverse '
         'accelerometer bias, m/s^2.', (1e-9, 10.0)),
    Spec('imu_gyro_range', 200.0, 'Gyro readings at or beyond +- this are saturated and '
         'not used, rad/s.', (1e-3, 1e5)),
    Spec('imu_accel_range', 400.0, 'Accelerometer readings at or beyond +- this are '
         'saturated and not used, m/s^2.', (1e-3, 1e6)),
    Spec('record_path', '', 'MCAP recording of inputs and outputs; empty: none. The '
         'directory must exist; an existing file is never overwritten (the recorder '
         'chooses a new name).'),
    Spec('stale_timeout', 0.5, 'An input older than this (relative to the newest input, '
         'and to the node clock in the periodic diagnostics) is stale: status STALE and '
         'no output, s.', (0.001, 3600.0)),
    Spec('input_period', 0.005, 'Inputs are taken every this many seconds (wall clock), all '
         'queued messages of every input at once, in the order of their stamps: the rclpy '
         'executor then runs once a period, not once a message (it costs far more than '
         'the message). Every sample updates the prediction as one at a time would; the '
         'outputs are published once a batch, of its newest update. 0: one executor '
         'callback per message, outputs per update, s.', (0.0, 1.0)),
    Spec('input_queue_depth', 2000, 'Keep-last depth of each input subscription (best '
         'effort): messages kept while the node is held up, e.g. 2 s of a 1 kHz input.',
         (1, 1000000)),
    Spec('update_rate', 0.0, 'Prediction updates per second (node clock), from the newest '
         'of each input; 0: one per input sample that advances the newest stamp (outputs '
         'once an input_period batch), Hz.', (0.0, 10000.0)),
    Spec('forecast_rate', 10.0, 'Refresh rate of the forecast over the rest of the coast '
         '(wall clock, whatever the replay speed); 0: no forecast, Hz.', (0.0, 100.0)),
    Spec('forecast_spin', 'constant_p_over_v', 'Roll rate along the forecast: '
         'constant_p_over_v (canted fins), constant_p, or decaying (p0 exp(-t / '
         'forecast_roll_decay_time)).', choices=ALL_SPIN_MODELS),
    Spec('forecast_roll_decay_time', 30.0, 'Decay time of the roll rate along the '
         'forecast with forecast_spin decaying, s.', (0.01, 1.0e6)),
    Spec('forecast_until_altitude', 120000.0, 'The forecast ends here (or at apogee), m.',
         (1000.0, 1.0e6)),
    Spec('forecast_step', 1000.0, 'Forecast resolution: altitude change per RK4 step, m.',
         (50.0, 20000.0)),
    Spec('forecast_worker', 'thread', 'Where the forecast is computed: thread (a worker '
         'thread that hands the GIL over every ~0.1 ms of work), process (a child process: '
         'no GIL shared, for a machine with a core to spare) or inline (in the forecast '
         'timer callback, delaying the inputs behind it).',
         choices=FORECAST_WORKERS),
    Spec('derivative_spacing', 50.0, 'Path length over which samples are averaged before '
         'differencing (dD/dS, dG/dS, the WKB error of Eq. 28), m.', (1.0, 10000.0)),
    Spec('min_speed', 10.0, 'Samples slower than this are refused, m/s.', (0.1, 1000.0)),
    # Plausibility gates (prediction/fusion.py Gates): outliers are refused and counted.
    Spec('min_altitude', -1000.0, 'Altitude samples below this are refused, m.',
         (-1.0e5, 1.0e7)),
    Spec('max_altitude', 1.0e6, 'Altitude samples above this are refused, m.',
         (-1.0e5, 1.0e8)),
    Spec('max_speed', 12000.0, 'Velocity samples faster than this are refused, m/s.',
         (1.0, 1.0e5)),
    Spec('max_roll_rate', 1000.0, 'Roll-rate samples beyond +- this are refused, rad/s.',
         (0.0, 1.0e5)),
    Spec('max_acceleration', 500.0, 'Largest change of the velocity vector per second '
         'accepted between two velocity samples (also bounds the speed in the altitude '
         'change allowed: |dh| <= (V + max_acceleration w) w), m/s^2.', (1.0, 1.0e6)),
    Spec('max_roll_acceleration', 500.0, 'Largest change of the roll rate per second '
         'accepted between two roll-rate samples, rad/s^2.', (0.01, 1.0e7)),
    Spec('gate_slack', 0.5, 'Time added to the interval between two samples in the '
         'rate-of-change limits (w = dt + gate_slack), for sensor noise and the jitter of '
         'receive-time stamps, s.', (0.0, 60.0)),
    Spec('yaw_limit_deg', 0.0, 'ERROR on /diagnostics when the forecast peak upper bound '
         'exceeds this total yaw; 0: no limit, deg.', (0.0, 180.0)),
    Spec('gravity_damping', True, "Add gravity's share of V'/V, -g sin(gamma)/V^2, to the "
         'damping of Eq. 3 (the paper neglects it: false is its Eq. 3; against a 6-DOF '
         'simulator it is the largest error above ~30 km). Changing it re-builds the '
         'prediction.'),
    Spec('path_curvature', True, "With gravity_damping, the forced response to the path's "
         'curvature, Omega = g cos(gamma) / V^2 (docs/curvature.md), in ~/yaw_bounds, '
         '~/yaw_bounds_confidence and the forecast: the full motion; false: the free '
         'motion alone. Changing it re-builds the prediction.'),
    Spec('bound_confidence', confidence.DEFAULT_CONFIDENCE, 'Confidence p of '
         '~/yaw_bounds_confidence: fit covariance, WKB error, the uncertainty block of '
         'the vehicle file and the model error (docs/confidence.md).', (0.5, 0.9999)),
    Spec('model_error', confidence.MODEL_ERROR, "The model's relative 1-sigma against "
         'real coasts, for the bounds at bound_confidence (docs/confidence.md).',
         (0.0, 0.99)),
    Spec('delta_warn', K.TRUST_LIMIT, 'WARN when the running max of the WKB error |delta| exceeds '
         'this (the paper: 0.1 for engineering accuracy).', (0.0, 1.0e6)),
    Spec('resonance_band', 0.2, 'WARN when |roll rate / pitch frequency - 1| is below '
         'this (coning risk near resonance).', (0.0, 10.0)),
    Spec('diagnostic_period', 1.0, 'Period of /diagnostics (wall clock, so that it goes on '
         'when /clock stops), s; changes of level are published at once as well. A refused '
         'sample or a caught exception is an ERROR for at least this long.', (0.01, 3600.0)),
    Spec('frame_id', 'base_link', 'header.frame_id of the outputs.'),
    Spec('altitude_msg_type', DEFAULT_TYPES['altitude'], 'Message type of altitude.',
         choices=tuple(ADAPTERS['altitude'])),
    Spec('velocity_msg_type', DEFAULT_TYPES['velocity'], 'Message type of velocity (ENU).',
         choices=tuple(ADAPTERS['velocity'])),
    Spec('roll_rate_msg_type', DEFAULT_TYPES['roll_rate'], 'Message type of roll_rate.',
         choices=tuple(ADAPTERS['roll_rate'])),
)
SPEC = {s.name: s for s in SPECS}
DEFAULTS = {s.name: s.default for s in SPECS}


def descriptor(spec):
    """Return the ParameterDescriptor of a Spec."""
    text = spec.description
    if spec.choices:
        text += ' One of: ' + ', '.join(spec.choices) + '.'
    d = ParameterDescriptor(description=text)
    if spec.range is not None:
        lo, hi = spec.range
        if isinstance(spec.default, int) and not isinstance(spec.default, bool):
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                         to_value=float(hi), step=0.0)]
    return d


def declare(node):
    """Declare every parameter on `node`; return {name: value}."""
    out = {}
    for spec in SPECS:
        out[spec.name] = node.declare_parameter(spec.name, spec.default,
                                                descriptor(spec)).value
    return out


def build_atmosphere(config):
    """Build the atmosphere of a config mapping (raises InputError)."""
    return atmosphere_from_mapping(atmosphere_mapping(config))


def vehicle_path(value):
    """Return the vehicle file a vehicle_file value names (the embedded one for '')."""
    return Path(value) if value else default_vehicle_path()


def check_record_path(value):
    """Return why a record_path is unusable, or None."""
    if not value:
        return None
    p = Path(value).expanduser()
    if p.is_dir():
        return f'record_path: {value!r} is a directory (expected a file name)'
    parent = p.parent if str(p.parent) else Path('.')
    if not parent.is_dir():
        return f'record_path: directory {str(parent)!r} does not exist'
    if not os.access(parent, os.W_OK):
        return f'record_path: directory {str(parent)!r} is not writable'
    return None


def check_cross(config):
    """Return why the values of a config contradict each other, or None."""
    if config['min_altitude'] >= config['max_altitude']:
        return (f'min_altitude {config["min_altitude"]:g} m must be below max_altitude '
                f'{config["max_altitude"]:g} m')
    if config['min_speed'] >= config['max_speed']:
        return (f'min_speed {config["min_speed"]:g} m/s must be below max_speed '
                f'{config["max_speed"]:g} m/s')
    return None


def validate(changes, config, startup=False):
    """
    Check proposed parameter values against each other and the files they name.

    changes: {name: value} of the parameters being set (ours only); config: the
    values in force. Returns (reason, loaded): reason None if accepted; loaded has
    'vehicle' and/or 'atmosphere' when those were (re)built. startup: the values are
    being declared one at a time, so the checks across parameters are left to
    check_cross once all are, and record_path is not refused (an unusable one is an
    ERROR on /diagnostics while the node predicts on).
    """
    new = dict(config)
    new.update(changes)
    loaded = {}
    for name, value in changes.items():
        spec = SPEC[name]
        if isinstance(spec.default, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f'{name}: expected a number, got {value!r}', loaded
            if not math.isfinite(value):
                return f'{name}: must be finite, got {value!r}', loaded
        elif not isinstance(value, type(spec.default)):
            return (f'{name}: expected a {type(spec.default).__name__}, got '
                    f'{value!r}'), loaded
        if spec.choices and value not in spec.choices:
            return (f'{name}: {value!r} is not one of {", ".join(spec.choices)}'), loaded
        if spec.range is not None and not spec.range[0] <= value <= spec.range[1]:
            return (f'{name}: {value!r} is outside [{spec.range[0]:g}, '
                    f'{spec.range[1]:g}]'), loaded
    if not startup:
        reason = check_cross(new)
        if reason:
            return reason, loaded
    if 'vehicle_file' in changes:
        try:
            loaded['vehicle'] = load_vehicle(vehicle_path(new['vehicle_file']))
        except InputError as e:
            return f'vehicle_file: {e}', loaded
    if {'atmosphere', 'rho0', 'scale_height', 'speed_of_sound'} & set(changes):
        try:
            loaded['atmosphere'] = build_atmosphere(new)
        except InputError as e:
            return str(e), loaded
    if 'record_path' in changes and not startup:
        reason = check_record_path(new['record_path'])
        if reason:
            return reason, loaded
    return None, loaded


def inputs_node_name(name):
    """Name of the node that holds a predictor's input subscriptions (taken in batches)."""
    return f'{name}_inputs'
