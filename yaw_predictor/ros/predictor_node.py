# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
yaw_predictor_node: the streaming yaw predictor on ROS 2 (a thin rclpy layer).

Inputs (sensor-data QoS): altitude, velocity (ENU), roll_rate, and optionally
yaw_measured, their message types chosen per `<name>_msg_type` through the one table
of adapters.py. Every sample is validated (plausibility gates: params.py, Gates in
physics/fusion.py) and fused (physics.fusion.InputFusion): the latest of each input by
stamp; an unstamped message (std_msgs/Float64) is stamped with its receive time on the
node clock, so with use_sim_time the samples received before the first /clock (time 0)
are not used. The inputs are taken in batches every `input_period` (_make_inputs,
_drain_inputs), in stamp order: each sample that advances the newest stamp triggers one
StreamingPredictor update (or a timer does, at `update_rate`), and the outputs of the
batch's newest update are published after it (every update's with input_period 0).

Outputs (reliable QoS), each stamped with the newest input stamp used:
  ~/yaw_bounds         geometry_msgs/Vector3Stamped: x lower, y upper bound of the
                       total yaw (rad), z peak upper bound forecast over the rest of
                       the coast (rad; the current upper bound before a forecast)
  ~/modal_frequencies  geometry_msgs/Vector3Stamped: x nutation, y precession (rad/s),
                       z running max of the WKB error |delta|
  ~/forecast           std_msgs/Float64MultiArray, 4 x n row-major: dim[0] labelled
                       'altitude_m,time_to_go_s,yaw_lower_rad,yaw_upper_rad', dim[1]
                       'points t0=<sec>.<nanosec>' (the message has no header: the
                       stamp of its start is carried in that label)
  /diagnostics         diagnostic_msgs/DiagnosticArray, status 'yaw_predictor: stability'

Nothing is published from stale data (an input older than stale_timeout relative to
the newest one) and nothing non-finite is published. Every subscription, timer and
parameter callback is wrapped once (create_subscription, create_timer, _guarded): an
exception is logged, counted and an ERROR on /diagnostics, and the node goes on.

The forecast and /diagnostics timers run on the steady clock: the forecast's CPU does
not grow with a replay's speed, and /diagnostics goes on (STALE) when /clock stops.

The forecast (physics.forecast, ~3 ms) runs at `forecast_rate` (wall clock) from a
timer that only snapshots the state; `forecast_worker` says where the work is done:
'thread' (the
default: a worker thread that sleeps briefly every ~0.1 ms of work to hand the GIL
over), 'process' (a child process, forecast_worker.py, sharing no GIL: better where a
core is free, but on the 2-core test machine, with publisher and receiver running too,
its bursts competed for the cores and the tail was worse) or 'inline' (in the timer
callback, holding up the inputs behind it: p99.9 of a callback 3.9 ms against 0.8).
Measured with benchmarks/bench_node_latency.py, which decided the default.

Parameters (params.py; all in config/params.yaml) are validated in the set-parameters
callback, a refused value keeps the old one, and accepted ones apply at once: a new
vehicle file or atmosphere re-builds the prediction over the flown path, a new
`*_msg_type` re-creates that subscription, new rates re-create their timers.

Recording hook: when record_path is non-empty the node calls the module attribute
RECORDER_FACTORY(node, path) -> tap (by default the MCAP tap of
yaw_predictor.ros.recording_tap) and adds the tap; any other object can be added
with `add_tap(tap)`. A tap has on_message(direction, topic, type_name, msg, time_ns)
-- direction 'in' for every received input (before validation, time_ns its receive
time on the node clock; msg is the message's CDR bytes, as the raw subscription took
them) and 'out' for every published output (time_ns the output stamp; msg the CDR
bytes published for ~/yaw_bounds and ~/modal_frequencies, the message object for
~/forecast) -- and close(). Taps are called in the executor thread, except for
~/forecast, which is published (and tapped) from the thread that finished the forecast.

The two per-update outputs are published as CDR bytes packed by one struct
(recording/cdr.py vector3_stamped_packer, 0.3 us): rclpy's publish of a message object
spent ~7 us a message more on its Python -> C conversion, twice per update.
"""

from functools import partial
import gc
import math
import os
import struct
import sys
import threading
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, qos_profile_sensor_data, QoSProfile
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from yaw_predictor.analysis.replay.offline import TopicCounter
from yaw_predictor.io import messages as adapters
from yaw_predictor.io.mcap import cdr
from yaw_predictor.predict.forecast import forecast, warm_up as forecast_warm_up
from yaw_predictor.predict.fusion import InputFusion
from yaw_predictor.predict.streaming import StreamingPredictor
from yaw_predictor.ros import params
from yaw_predictor.ros.forecast_worker import ForecastProcess

NODE_NAME = 'yaw_predictor_node'
STATUS_NAME = 'yaw_predictor: stability'
INPUTS = ('altitude', 'velocity', 'roll_rate')
OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN,
                          DiagnosticStatus.ERROR, DiagnosticStatus.STALE)
FORECAST_ROWS = 'altitude_m,time_to_go_s,yaw_lower_rad,yaw_upper_rad'
# An input stamped this much before the newest one starts a new flight (a looping
# bag, a restarted replay) instead of being refused as out of order for ever.
TIME_JUMP_BACK_NS = 1_000_000_000
IMMEDIATE_DIAGNOSTIC_GAP_NS = 50_000_000   # at most 20 immediate /diagnostics per second
# The forecast worker thread sleeps this long every ~0.1 ms of its work, so that the
# executor thread gets the GIL at once when a message arrives (the interpreter would
# otherwise make it wait for the switch interval, 5 ms); the interval itself is left
# alone, so that a callback is never interrupted by the worker.
WORKER_PAUSE_S = 50e-6


def _recorder_factory(node, path):
    from yaw_predictor.ros.recording_tap import make_tap  # imported only when recording
    return make_tap(node, path)


RECORDER_FACTORY = _recorder_factory


def _stamp_order(item):
    return item[0], item[1]


def _worker_pause():
    time.sleep(WORKER_PAUSE_S)


def _no_pub_events():
    return PublisherEventCallbacks(use_default_callbacks=False)


def _fmt(x, spec='.6g'):
    return 'none' if x is None or (isinstance(x, float) and not math.isfinite(x)) \
        else format(x, spec)


class _ForecastWorker(threading.Thread):
    """A worker thread that runs the newest submitted job (older ones are skipped)."""

    def __init__(self, run, logger):
        super().__init__(name='yaw_predictor_forecast', daemon=True)
        self._run, self._logger = run, logger
        self._cv = threading.Condition()
        self._job = None
        self._stopping = False
        self.busy = False

    def submit(self, job):
        with self._cv:
            self._job = job
            self._cv.notify()

    def stop(self):
        with self._cv:
            self._stopping = True
            self._cv.notify()
        self.join(timeout=5.0)

    def run(self):
        while True:
            with self._cv:
                while self._job is None and not self._stopping:
                    self._cv.wait()
                if self._stopping:
                    return
                job, self._job = self._job, None
                self.busy = True
            try:
                self._run(job)
            except Exception as e:  # a failed forecast must not kill the node
                self._logger.error(f'forecast failed: {e!r}', throttle_duration_sec=5.0)
            finally:
                self.busy = False


class PredictorNode(Node):
    """The ROS 2 node around StreamingPredictor (see the module docstring)."""

    def __init__(self, **kwargs):
        # Set before Node.__init__, which creates the first (guarded) callbacks.
        self._ready = False
        self.callback_errors = 0
        self.last_callback_error = None
        self._errors_seen = 0
        self._error_hold_ns = 0
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        super().__init__(NODE_NAME, **kwargs)
        self._loaded = {}
        self.config = dict(params.DEFAULTS)
        self.add_on_set_parameters_callback(self._guarded(
            self._on_set_parameters, lambda e: SetParametersResult(
                successful=False, reason=f'internal error: {e!r}')))
        self.add_post_set_parameters_callback(self._guarded(self._post_set_parameters))
        params.declare(self)
        reason = params.check_cross(self.config)
        if reason:
            name = reason.split()[0]
            raise rclpy.exceptions.InvalidParameterValueException(name, self.config[name],
                                                                  reason)
        self._taps = []
        self.recorder = None

        self.vehicle = self._loaded.pop('vehicle')
        self.atmosphere = self._loaded.pop('atmosphere')
        self.fusion = InputFusion(self.config['min_speed'], params.gates(self.config))
        self.predictor = self._new_predictor()   # compiles the streaming step if needed
        if self.config['forecast_rate'] > 0:
            # Compiled before the node answers anyone: the first forecast of a flight
            # must not wait for a compile (seconds on a machine's first run).
            forecast_warm_up(self.vehicle, self.atmosphere)
        self.last_estimate = None
        self.forecast_result = None
        self.forecast_stamp_ns = 0
        self.forecasts_failed = 0
        self.suppressed_nonfinite = 0
        self.published = 0
        self.inputs_merged = 0
        self.waiting_for_clock = 0
        self.measure_status = None
        self._epoch_ns = None
        self.flight_restarts = 0
        self._stamp_ns = dict.fromkeys(INPUTS + ('yaw_measured',))
        self.received = dict.fromkeys(INPUTS + ('yaw_measured',), 0)   # messages taken
        # Per topic, from the stamps: received against expected, the largest gap.
        self.streams = {k: TopicCounter() for k in INPUTS + ('yaw_measured',)}
        self.batches = self.largest_batch = 0
        self._batch = False        # inside _drain_inputs
        self._unpublished = None   # (estimate, stamp ns) of the batch's newest update
        self._stale_inputs = []
        self.rejections = 0
        self.last_rejection = None
        self._rejected_seen = 0
        self._rejection_hold_ns = 0
        self.record_error = None
        self.last_stamp_ns = None
        self._complete_since_ns = None   # newest input stamp when all inputs first came
        self._input_wall_ns = None       # monotonic time of the last accepted input
        self._last_level = None
        self._last_immediate_ns = 0

        # pack(sec, nanosec, x, y, z) -> the CDR of a Vector3Stamped in frame_id
        self._pack_vector3 = cdr.vector3_stamped_packer(self.config['frame_id'])
        # No default QoS-event handlers (incompatible-QoS warnings): rclpy's executor
        # polls every handler in every wait, which at 1 kHz input is measurable.
        self.pub_bounds = self.create_publisher(Vector3Stamped, '~/yaw_bounds', 10,
                                                event_callbacks=_no_pub_events())
        self.pub_modal = self.create_publisher(Vector3Stamped, '~/modal_frequencies', 10,
                                               event_callbacks=_no_pub_events())
        self.pub_forecast = self.create_publisher(Float64MultiArray, '~/forecast', 10,
                                                  event_callbacks=_no_pub_events())
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10,
                                              event_callbacks=_no_pub_events())

        # Resolved names for the taps (topic_name is a call into rcl, ~2 us, per message).
        self._out_names = {k: p.topic_name for k, p in (
            ('bounds', self.pub_bounds), ('modal', self.pub_modal),
            ('forecast', self.pub_forecast))}
        self._in_names = {}
        self._subs = {}
        self._input_cbs = {}
        self._inputs_node = None
        self._drain_timer = None
        self._update_timer = self._forecast_timer = self._diag_timer = None
        self._make_inputs()
        self._worker = None
        self._worker_mode = 'inline'
        self._make_update_timer()
        self._make_forecast_timer()
        self._make_diag_timer()
        # Immediate diagnostics held back by the rate limit go out from a one-shot
        # timer (steady clock: also while a replay's /clock is paused), created only
        # then: every timer is one more entity in each executor wait.
        self._pending_timer = None
        self._open_recorder(self.config['record_path'])
        self._ready = True
        self.get_logger().info(
            f'vehicle {self.vehicle.name!r}, atmosphere {self.atmosphere.name}; inputs '
            + ', '.join(f'{t} ({self._msg_type(t)})' for t in INPUTS))

    # -- every callback guarded -----------------------------------------------------

    def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
        """Create a subscription whose callback can never end the node (see _guarded)."""
        return super().create_subscription(msg_type, topic, self._guarded(callback), *args,
                                           **kwargs)

    def create_timer(self, timer_period_sec, callback, *args, **kwargs):
        """Create a timer whose callback can never end the node (see _guarded)."""
        return super().create_timer(timer_period_sec, self._guarded(callback), *args,
                                    **kwargs)

    def _guarded(self, callback, on_error=None):
        """
        Return callback wrapped: an exception is logged, counted, an ERROR on /diagnostics.

        on_error(exception) gives the value returned instead (None without it).
        """
        name = getattr(callback, '__name__', None) or getattr(
            getattr(callback, 'func', None), '__name__', repr(callback))

        def guarded(*args):
            try:
                return callback(*args)
            except Exception as e:  # noqa: B902 - no callback may end the node
                self._callback_failed(name, e)
                return None if on_error is None else on_error(e)
        return guarded

    def _hold_until(self):
        """Return the monotonic time until which a fault just seen stays on /diagnostics."""
        period = getattr(self, 'config', params.DEFAULTS)['diagnostic_period']
        return time.monotonic_ns() + int(period * 1e9)

    def _callback_failed(self, name, exc):
        self.callback_errors += 1
        self.last_callback_error = f'{name}: {type(exc).__name__}: {exc}'
        self._error_hold_ns = self._hold_until()
        self.get_logger().error(
            f'callback {name} failed (the node goes on): '
            + ''.join(traceback.format_exception(exc)).rstrip(), throttle_duration_sec=1.0)
        if self._ready:
            try:
                self._maybe_publish_now()
            except Exception as e:  # noqa: B902 - e.g. the failure was in the diagnostics
                self.get_logger().error(f'diagnostics failed too: {e!r}',
                                        throttle_duration_sec=1.0)

    # -- parameters -----------------------------------------------------------------

    def _on_set_parameters(self, parameters):
        changes = {p.name: p.value for p in parameters if p.name in params.SPEC}
        if not changes:
            return SetParametersResult(successful=True)
        reason, loaded = params.validate(changes, self.config, startup=not self._ready)
        if reason is None and self._ready:
            reason = self._swap_subscriptions(changes)
        if reason is not None:
            if self._ready:
                self.get_logger().warn(f'parameter refused: {reason}')
            return SetParametersResult(successful=False, reason=reason)
        self._loaded.update(loaded)
        return SetParametersResult(successful=True)

    def _swap_subscriptions(self, changes):
        """
        Re-create the subscriptions of changed *_msg_type; return why not, or None.

        Done while validating, so that a type the middleware refuses (one participant
        cannot have a topic with two types: another endpoint in this process still
        uses the old one) refuses the parameter; the old subscriptions are restored.
        """
        done = []
        for topic in INPUTS:
            new = changes.get(f'{topic}_msg_type')
            if new is None or new == self._msg_type(topic):
                continue
            try:
                self._subscribe(topic, new)
                done.append(topic)
            except RuntimeError as e:   # rclpy's RCLError
                for t in done + [topic]:
                    self._subscribe(t, self._msg_type(t))
                return (f'{topic}_msg_type: cannot subscribe to {topic} as {new} '
                        f'({str(e).split(", at ")[0]})')
        return None

    def _post_set_parameters(self, parameters):
        changes = {p.name: p.value for p in parameters if p.name in params.SPEC}
        self.config.update(changes)
        if self._ready and changes:
            self._apply(changes)

    def _new_predictor(self):
        c = self.config
        yaw = complex(0.0, math.radians(c['initial_yaw_deg']))
        f = c['initial_nutation_fraction']
        return StreamingPredictor(self.vehicle, self.atmosphere, initial_yaw=yaw,
                                  nutation_fraction=None if f < 0 else f,
                                  derivative_spacing=c['derivative_spacing'],
                                  min_speed=c['min_speed'],
                                  gravity_damping=c['gravity_damping'])

    def _apply(self, changes):
        """Apply accepted parameter values live."""
        c = self.config
        log = self.get_logger()
        if 'vehicle' in self._loaded:
            self.vehicle = self._loaded.pop('vehicle')
        if 'atmosphere' in self._loaded:
            self.atmosphere = self._loaded.pop('atmosphere')
        if set(changes) & set(params.GATE_KEYS):
            self.fusion.gates = params.gates(c)
        if set(changes) & set(params.REBUILD_KEYS):
            self.fusion.min_speed = c['min_speed']
            old = self.predictor
            old.min_speed = c['min_speed']
            # Built aside and swapped in one assignment.
            self.predictor = old.rebuilt(self.vehicle, self.atmosphere,
                                         c['derivative_spacing'], c['gravity_damping'])
            self.forecast_result = None
            log.info(f'prediction re-built over {old.samples} samples with vehicle '
                     f'{self.vehicle.name!r}, atmosphere {self.atmosphere.name}')
        if {'initial_yaw_deg', 'initial_nutation_fraction'} & set(changes):
            f = c['initial_nutation_fraction']
            self.predictor.set_initial_disturbance(
                complex(0.0, math.radians(c['initial_yaw_deg'])), 0j,
                None if f < 0 else f)
        for topic in INPUTS:
            if f'{topic}_msg_type' in changes:
                log.info(f'{topic}: now {c[topic + "_msg_type"]}')
        if {'input_period', 'input_queue_depth'} & set(changes):
            self._make_inputs()
        if 'update_rate' in changes:
            self._make_update_timer()
        if {'forecast_rate', 'forecast_worker'} & set(changes):
            self._make_forecast_timer()
        if 'diagnostic_period' in changes:
            self._make_diag_timer()
        if 'frame_id' in changes:
            self._pack_vector3 = cdr.vector3_stamped_packer(c['frame_id'])
        if 'record_path' in changes:
            self._open_recorder(c['record_path'])

    # -- subscriptions and timers ----------------------------------------------------

    def _msg_type(self, topic):
        return self.config.get(f'{topic}_msg_type', adapters.DEFAULT_TYPES[topic])

    def _make_inputs(self):
        """
        (Re)create the input subscriptions and, with input_period > 0, the drain timer.

        input_period > 0: the subscriptions belong to a second node of this context
        that no executor waits on, and a steady timer takes every queued message of
        every input each period (Subscription handle take_message), in stamp order: the
        executor's dispatch, which costs far more than a take, runs once a period
        instead of once a message. input_period 0: one executor callback a message.
        """
        for topic in list(self._subs):
            self._drop_subscription(topic)
        if self._drain_timer is not None:
            self.destroy_timer(self._drain_timer)
            self._drain_timer = None
        period = self.config['input_period']
        if period > 0 and self._inputs_node is None:
            self._inputs_node = Node(params.inputs_node_name(self.get_name()),
                                     namespace=self.get_namespace(), context=self.context,
                                     use_global_arguments=False,
                                     start_parameter_services=False, enable_rosout=False)
        for topic in INPUTS + ('yaw_measured',):
            self._subscribe(topic)
        if period > 0:
            self._drain_timer = self.create_timer(period, self._drain_inputs,
                                                  clock=self._steady)
        elif self._inputs_node is not None:
            self._inputs_node.destroy_node()
            self._inputs_node = None

    def _drop_subscription(self, topic):
        old = self._subs.pop(topic, None)
        if old is None:
            return
        if self._inputs_node is not None and old in self._inputs_node.subscriptions:
            self._inputs_node.destroy_subscription(old)
        else:
            self.destroy_subscription(old)

    def _subscribe(self, topic, type_name=None):
        type_name = type_name or self._msg_type(topic)
        ad = adapters.adapter(topic, type_name)
        self._drop_subscription(topic)
        cb = (partial(self._on_measured, ad, type_name) if topic == 'yaw_measured'
              else partial(self._on_input, topic, ad, type_name))
        # Keep-last deep enough for the longest stall of the node at the input's rate
        # (input_queue_depth); best effort, like sensor-data QoS.
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                         depth=self.config['input_queue_depth'],
                         reliability=qos_profile_sensor_data.reliability,
                         durability=qos_profile_sensor_data.durability)
        events = SubscriptionEventCallbacks(use_default_callbacks=False)
        # Raw: the adapter reads the few fields used from the CDR bytes (adapters.py).
        if self.config['input_period'] > 0:
            # The name resolved (remapped) by this node, taken as is by the other.
            self._subs[topic] = self._inputs_node.create_subscription(
                ad.msg_class, self.resolve_topic_name(topic), cb, qos, raw=True,
                event_callbacks=events)
        else:
            self._subs[topic] = self.create_subscription(
                ad.msg_class, topic, cb, qos, raw=True, event_callbacks=events)
        self._input_cbs[topic] = (cb, ad)
        self._in_names[topic] = self._subs[topic].topic_name

    def _take_clock(self):
        """
        Apply a /clock that arrived with the inputs before taking them (use_sim_time).

        The executor runs timers before subscriptions, so in the wake-up that brings a
        /clock and inputs together the drain would come first and see the older time
        (as receive time of unstamped inputs and the recorder's log time). The
        subscription is rclpy's TimeSource's (private name, looked up defensively).
        """
        sub = getattr(getattr(self, '_time_source', None), '_clock_sub', None)
        if sub is None:
            return
        with sub.handle:
            got = last = sub.handle.take_message(sub.msg_type, sub.raw)
            while got is not None:
                last = got
                got = sub.handle.take_message(sub.msg_type, sub.raw)
        if last is not None:
            sub.callback(last[0])

    def _drain_inputs(self):
        """Take every queued input message and process them in the order of their stamps."""
        self._take_clock()
        batch = []
        now = None
        for topic, sub in self._subs.items():
            cb, ad = self._input_cbs[topic]
            handle = sub.handle
            take, cls = handle.take_message, sub.msg_type
            with handle:
                while True:
                    got = take(cls, True)
                    if got is None:
                        break
                    data = got[0]
                    try:
                        key = ad.decode(data)[0]
                    except ValueError:
                        key = 0   # refused by its callback; its place does not matter
                    if not key:   # stamped on receipt: now, after every stamped one
                        if now is None:
                            now = self._now_ns()
                        key = now
                    batch.append((key, len(batch), cb, data))
        if not batch:
            return
        if len(batch) > 1:
            batch.sort(key=_stamp_order)
        # Every sample updates the prediction as it would one at a time (the same state,
        # the offline replay's); the outputs of the batch's newest update go out after it.
        self._batch = True
        try:
            for _, _, cb, data in batch:
                try:
                    cb(data)
                except Exception as e:  # noqa: B902 - one bad message must not drop the rest
                    self._callback_failed(cb.func.__name__, e)
        finally:
            self._batch = False
            pending, self._unpublished = self._unpublished, None
        if pending is not None:
            self._publish(*pending)
        self.batches += 1
        if len(batch) > self.largest_batch:
            self.largest_batch = len(batch)

    def _make_update_timer(self):
        if self._update_timer is not None:
            self.destroy_timer(self._update_timer)
            self._update_timer = None
        rate = self.config['update_rate']
        if rate > 0:
            self._update_timer = self.create_timer(1.0 / rate, self._step)

    def _make_forecast_timer(self):
        if self._forecast_timer is not None:
            self.destroy_timer(self._forecast_timer)
            self._forecast_timer = None
        rate = self.config['forecast_rate']
        mode = self.config['forecast_worker'] if rate > 0 else 'inline'
        if self._worker is not None and self._worker_mode != mode:
            self._stop_worker()
        if self._worker is None and mode == 'thread':
            self._worker = _ForecastWorker(self._run_forecast, self.get_logger())
            self._worker.start()
        elif self._worker is None and mode == 'process':
            self._worker = ForecastProcess(self._forecast_ready, self._forecast_error)
        self._worker_mode = mode if self._worker is not None else 'inline'
        if rate > 0:
            # Wall clock: under a fast replay a sim-time timer fired once per sim period,
            # i.e. rate times the replay speed, each forecast a few ms of CPU.
            self._forecast_timer = self.create_timer(1.0 / rate, self._on_forecast_timer,
                                                     clock=self._steady)

    def _stop_worker(self):
        if self._worker is not None:
            (self._worker.close if self._worker_mode == 'process' else self._worker.stop)()
            self._worker = None
            self._worker_mode = 'inline'

    def _make_diag_timer(self):
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
        # Wall clock: /diagnostics keeps coming (and says STALE) when /clock stops.
        self._diag_timer = self.create_timer(self.config['diagnostic_period'],
                                             self.publish_diagnostics, clock=self._steady)

    # -- taps (recorder hook) -----------------------------------------------------------

    def add_tap(self, tap):
        """Add an object with on_message(direction, topic, type_name, msg, time_ns)."""
        self._taps = self._taps + [tap]

    def remove_tap(self, tap):
        self._taps = [t for t in self._taps if t is not tap]

    def _now_ns(self):
        """
        Return the node clock's time in ns, for the taps' log times.

        Without sim time the node clock (RCL_ROS_TIME) reads the system clock, which
        time.time_ns() reads in 0.1 us; rclpy's Clock.now() builds Time objects, 6-18
        us, a third of what recording cost per input after the writer process.
        """
        clock = self.get_clock()
        if clock.handle.get_ros_time_override_is_enabled():
            return clock.now().nanoseconds
        return time.time_ns()

    def _tap(self, direction, topic, type_name, msg, time_ns):
        for tap in self._taps:
            try:
                tap.on_message(direction, topic, type_name, msg, time_ns)
            except Exception as e:
                self.get_logger().error(f'recorder tap failed: {e!r}',
                                        throttle_duration_sec=5.0)

    def _open_recorder(self, path):
        if self.recorder is not None:
            self.remove_tap(self.recorder)
            self.recorder.close()
            self.recorder = None
        self.record_error = None
        if not path:
            return
        if RECORDER_FACTORY is None:
            self.get_logger().warn(f'record_path {path!r} set, but no recorder is '
                                   'installed in this node: not recording')
            return
        # Refused when set at run time; at start-up an unusable path is an ERROR on
        # /diagnostics and the node predicts on without recording.
        reason = params.check_record_path(path)
        if reason is None:
            try:
                self.recorder = RECORDER_FACTORY(self, path)
            except Exception as e:  # noqa: B902 - whatever the recorder raises: not fatal
                reason = f'record_path {path!r}: {type(e).__name__}: {e}'
        if reason is not None:
            self.record_error = reason
            self.get_logger().error(f'not recording: {reason}; still predicting')
            return
        self.add_tap(self.recorder)

    # -- inputs ----------------------------------------------------------------------

    def _decode(self, topic, ad, type_name, data):
        """
        Return (stamp ns, value, stamped) of a raw input, or None after refusing it.

        The stamp is the header's, else (no header, or a zero stamp: `stamped` False)
        the node clock's; 0 while that clock has no time yet.
        """
        try:
            ns, value = ad.decode(data)
        except ValueError as e:
            self._bad_input(f'{topic}: malformed {type_name}: {e}')
            return None
        if ns:
            return ns, value, True
        return self._now_ns(), value, False

    def _rel(self, ns):
        if self._epoch_ns is None:
            self._epoch_ns = ns - ns % 1_000_000_000
        return (ns - self._epoch_ns) * 1e-9

    def _on_input(self, topic, ad, type_name, msg):
        self.received[topic] += 1
        sample = None
        try:
            sample = self._decode(topic, ad, type_name, msg)
            if sample is not None:
                self._take_input(topic, *sample)
        finally:
            # Recorded (the bytes as they came) after the update it triggered was
            # published: off the input-to-output path. An unstamped input's receive
            # time was read already: the clock is read once.
            if self._taps:
                received = sample[0] if sample is not None and not sample[2] else 0
                self._tap('in', self._in_names[topic], type_name, msg,
                          received or self._now_ns())

    def _take_input(self, topic, ns, value, stamped):
        if ns == 0:
            self.waiting_for_clock += 1
            return
        newest = max((v for v in self._stamp_ns.values() if v is not None), default=None)
        if newest is not None and ns < newest - TIME_JUMP_BACK_NS:
            self._restart_flight(f'{topic} stamp {(newest - ns) * 1e-9:.3f} s behind the '
                                 'newest input: time jumped back (a new flight or a '
                                 'restarted replay), prediction restarted')
        t_rel = self._rel(ns)
        self.streams[topic].add(t_rel)
        reason = self.fusion.offer(topic, t_rel, value, same_stamp_ok=not stamped)
        if reason is not None:
            self._bad_input(reason)
            return
        self._stamp_ns[topic] = ns
        self._input_wall_ns = time.monotonic_ns()
        if self._update_timer is None:
            self._step()

    def _restart_flight(self, why):
        """Forget the flown path (a bag looped, a replay restarted): predict anew."""
        self.get_logger().warn(why)
        old = self.fusion
        self.fusion = InputFusion(self.config['min_speed'], params.gates(self.config))
        # Counters stay those since start-up (as /diagnostics reports them).
        self.fusion.accepted, self.fusion.rejected = old.accepted, old.rejected
        self.fusion.reanchored = old.reanchored
        self.predictor = self._new_predictor()
        self.last_estimate = None
        self.forecast_result = None
        self._epoch_ns = None
        self.streams = {k: TopicCounter() for k in self.streams}   # stamps of the new run
        self._stamp_ns = dict.fromkeys(self._stamp_ns)
        self._stale_inputs = []
        self._unpublished = None
        self.last_stamp_ns = self._complete_since_ns = None
        self.flight_restarts += 1

    def _on_measured(self, ad, type_name, msg):
        self.received['yaw_measured'] += 1
        if self._taps:
            self._tap('in', self._in_names['yaw_measured'], type_name, msg, self._now_ns())
        sample = self._decode('yaw_measured', ad, type_name, msg)
        if sample is None:
            return
        ns, (beta, alpha), _stamped = sample
        if ns == 0:
            self.waiting_for_clock += 1
            return
        self._stamp_ns['yaw_measured'] = ns
        self.streams['yaw_measured'].add(self._rel(ns))
        before = sum(self.predictor.rejected.values())
        self.measure_status = self.predictor.measure(self._rel(ns), beta, alpha,
                                                     window=self.config['yaw_fit_window'])
        if sum(self.predictor.rejected.values()) != before:
            self._bad_input(f'yaw_measured: {self.measure_status}')
        elif self.measure_status is not None and self.measure_status.startswith(
                'yaw_measured stamp'):
            self._bad_input(self.measure_status)

    def _bad_input(self, reason):
        self.rejections += 1
        self.last_rejection = reason
        self._rejection_hold_ns = self._hold_until()
        self.get_logger().warn(f'input refused: {reason}', throttle_duration_sec=1.0)
        self._maybe_publish_now()

    # -- the update --------------------------------------------------------------------

    def _newest_ns(self):
        return max(self._stamp_ns[t] for t in INPUTS)

    def _step(self):
        f = self.fusion
        if not f.advanced():
            self.inputs_merged += 1   # taken, used by the next update
            return
        if self._complete_since_ns is None:
            self._complete_since_ns = self._newest_ns()
        stale = f.stale(f.newest(), self.config['stale_timeout'])
        if stale:
            if stale != self._stale_inputs:
                self._stale_inputs = stale
                self._maybe_publish_now()
            return
        self._stale_inputs = []
        est = self.predictor.update(*f.sample())
        if est is None:
            self._bad_input(self.predictor.last_rejection)
            return
        if not est.finite:
            self.suppressed_nonfinite += 1
            return
        ns = self._newest_ns()
        if self._batch and self.last_estimate is not None:
            self._unpublished = (est, ns)   # published after the batch
            return
        self._publish(est, ns)

    def _publish(self, est, ns):
        """Publish the outputs of an estimate stamped ns (and tap them)."""
        peak = est.upper
        fc = self.forecast_result
        if fc is not None:
            peak = max(peak, fc.peak_after(est.t))
        sec, nanosec = divmod(ns, 1_000_000_000)
        pack = self._pack_vector3
        try:
            b = pack(sec, nanosec, est.lower, est.upper, peak)
            m = pack(sec, nanosec, est.nutation_rate, est.precession_rate, est.delta_max)
        except struct.error:   # a stamp beyond int32 seconds: not a ROS time
            self._bad_input(f'stamp {ns} ns is outside the ROS time range: not published')
            return
        self.pub_bounds.publish(b)
        self.pub_modal.publish(m)
        self.published += 1
        self.last_estimate = est
        self.last_stamp_ns = ns
        if self._taps:
            self._tap('out', self._out_names['bounds'], 'geometry_msgs/msg/Vector3Stamped',
                      b, ns)
            self._tap('out', self._out_names['modal'], 'geometry_msgs/msg/Vector3Stamped',
                      m, ns)
        if self._level_key(est) != self._last_level:
            self._maybe_publish_now()

    # -- the forecast -------------------------------------------------------------------

    def _on_forecast_timer(self):
        p = self.predictor
        if self.last_estimate is None or p.estimate is None or self._stale_inputs:
            return
        c = self.config
        if self._worker_mode == 'process' and not self._worker.alive():
            # E.g. a script on stdin cannot be re-imported by multiprocessing's spawn.
            self.get_logger().error('the forecast process has died: forecasting on a '
                                    'worker thread instead')
            self._stop_worker()
            self._worker = _ForecastWorker(self._run_forecast, self.get_logger())
            self._worker.start()
            self._worker_mode = 'thread'
        if self._worker_mode == 'process':
            self._worker.submit(self.vehicle, params.atmosphere_mapping(c),
                                self.last_stamp_ns, p.state(), p.arms(), p.rho_max,
                                p.branch_sign, c['forecast_spin'],
                                c['forecast_until_altitude'], c['forecast_step'],
                                p.gravity_damping, c['forecast_roll_decay_time'])
            return
        job = (self.vehicle, self.atmosphere, p.state(), p.arms(), p.rho_max, p.branch_sign,
               c['forecast_spin'], c['forecast_until_altitude'], c['forecast_step'],
               self.last_stamp_ns, p.gravity_damping, c['forecast_roll_decay_time'])
        if self._worker_mode == 'thread':
            self._worker.submit(job)
        else:
            self._run_forecast(job)

    def _run_forecast(self, job):
        (vehicle, atmosphere, state, arms, rho_max, sign, spin, until, dh, ns, gravity,
         decay) = job
        pause = _worker_pause if threading.current_thread() is self._worker else None
        try:
            fc = forecast(vehicle, atmosphere, state, arms, rho_max, spin, until, dh,
                          pause=pause, branch_sign=sign, gravity_damping=gravity,
                          roll_decay_time=decay)
        except (ValueError, ArithmeticError) as e:
            self._forecast_error(ns, str(e))
            return
        self._forecast_ready(ns, fc)

    def _forecast_error(self, ns, text):
        self.forecasts_failed += 1
        self.get_logger().warn(f'forecast failed: {text}', throttle_duration_sec=5.0)

    def _forecast_ready(self, ns, fc):
        """Take a finished forecast (executor, worker or reader thread) and publish it."""
        if not self.context.ok():   # shutting down (SIGINT) while it was computed
            return
        newest = max((v for v in self._stamp_ns.values() if v is not None), default=0)
        if ns > newest + TIME_JUMP_BACK_NS:   # computed for a flight since restarted
            return
        rows = fc.rows()
        if not bool(rows.size) or not math.isfinite(float(rows.sum())):
            self.forecasts_failed += 1
            return
        self.forecast_result = fc
        self.forecast_stamp_ns = ns
        msg = Float64MultiArray()
        n = rows.shape[1]
        sec, nsec = divmod(ns, 1_000_000_000)
        msg.layout.dim = [MultiArrayDimension(label=FORECAST_ROWS, size=4, stride=4 * n),
                          MultiArrayDimension(label=f'points t0={sec}.{nsec:09d}', size=n,
                                              stride=n)]
        msg.data = rows.ravel().tolist()
        self.pub_forecast.publish(msg)
        if self._taps:
            self._tap('out', self._out_names['forecast'], 'std_msgs/msg/Float64MultiArray',
                      msg, ns)

    # -- diagnostics ------------------------------------------------------------------

    def _level_key(self, est):
        return (est.regime, self.forecast_result is not None
                and self.forecast_result.crossing is not None,
                est.delta_max > self.config['delta_warn'])

    def _maybe_publish_now(self):
        """Publish /diagnostics now, or within IMMEDIATE_DIAGNOSTIC_GAP_NS (rate limit)."""
        now = self._steady.now().nanoseconds
        if now - self._last_immediate_ns >= IMMEDIATE_DIAGNOSTIC_GAP_NS:
            self._last_immediate_ns = now
            self.publish_diagnostics()
        elif self._pending_timer is None:
            self._pending_timer = self.create_timer(IMMEDIATE_DIAGNOSTIC_GAP_NS * 1e-9,
                                                    self._on_pending_timer,
                                                    clock=self._steady)

    def _on_pending_timer(self):
        self.destroy_timer(self._pending_timer)
        self._pending_timer = None
        self._last_immediate_ns = self._steady.now().nanoseconds
        self.publish_diagnostics()

    def _diagnose_output(self, levels, msgs):
        """ERROR when the inputs are fresh but the outputs have stopped."""
        c = self.config
        since = self.last_stamp_ns if self.last_stamp_ns is not None else \
            self._complete_since_ns
        if since is None:
            return
        allowed = c['stale_timeout']
        if c['update_rate'] > 0:
            allowed = max(allowed, 2.0 / c['update_rate'])
        gap = (self._newest_ns() - since) * 1e-9
        if gap > allowed:
            why = []
            if self.suppressed_nonfinite:
                why.append(f'{self.suppressed_nonfinite} non-finite estimate(s) suppressed')
            if self.predictor.last_rejection:
                why.append(f'last update refused: {self.predictor.last_rejection}')
            if self.last_callback_error:
                why.append(f'last exception: {self.last_callback_error}')
            levels.append(ERROR)
            msgs.append(f'output stopped: nothing published for the last {gap:.3g} s of '
                        'fresh input' + (f' ({"; ".join(why)})' if why else ''))

    @staticmethod
    def _peak_ahead(est, fc, t_now):
        """Return (peak upper bound ahead, its altitude, time to it): None, None for now."""
        if fc is None:
            return est.upper, None, None
        times = fc.path.time
        i0 = int(np.searchsorted(times, est.t))
        if i0 >= len(times):
            return est.upper, None, None
        j = i0 + int(np.argmax(fc.upper[i0:]))
        if fc.upper[j] <= est.upper:
            return est.upper, None, None
        return float(fc.upper[j]), float(fc.path.altitude[j]), float(times[j]) - t_now

    def diagnose(self):
        """Return the DiagnosticStatus of the node now."""
        c = self.config
        now_ns = self.get_clock().now().nanoseconds
        levels, msgs = [OK], []
        missing = [t for t in INPUTS if self._stamp_ns[t] is None]
        ages = {t: (None if self._stamp_ns[t] is None else (now_ns - self._stamp_ns[t]) * 1e-9)
                for t in self._stamp_ns}
        if now_ns == 0:
            levels.append(STALE)
            msgs.append('waiting for /clock (use_sim_time)')
        elif missing:
            levels.append(STALE)
            msgs.append('waiting for input: ' + ', '.join(missing))
        else:
            old = [t for t in INPUTS if ages[t] > c['stale_timeout']]
            old += [t for t in self._stale_inputs if t not in old]
            wall_gap = max(c['stale_timeout'], 2.0 * c['diagnostic_period'])
            silent = (None if self._input_wall_ns is None else
                      (time.monotonic_ns() - self._input_wall_ns) * 1e-9)
            if old:
                levels.append(STALE)
                msgs.append('stale input: ' + ', '.join(
                    f'{t} ({ages[t]:.3g} s)' for t in old)
                    + f' older than stale_timeout {c["stale_timeout"]:g} s: no output')
            elif silent is not None and silent > wall_gap:
                # The node clock stands still (/clock stopped), so the ages do not grow.
                levels.append(STALE)
                msgs.append(f'no input accepted for {silent:.3g} s of wall-clock time: no '
                            'output')
            else:
                self._diagnose_output(levels, msgs)
        mono = time.monotonic_ns()
        if self.rejections > self._rejected_seen or mono < self._rejection_hold_ns:
            levels.append(ERROR)
            msgs.append(f'invalid input: {self.rejections - self._rejected_seen} sample(s) '
                        f'refused since the last report ({self.rejections} in all), last: '
                        f'{self.last_rejection}')
            self._rejected_seen = self.rejections
        if self.callback_errors > self._errors_seen or mono < self._error_hold_ns:
            levels.append(ERROR)
            msgs.append(f'internal error: {self.callback_errors} exception(s) caught in '
                        f'callbacks, last: {self.last_callback_error}; still running')
            self._errors_seen = self.callback_errors
        est = self.last_estimate
        fc = self.forecast_result
        crossing = fc.crossing if fc is not None else None
        ttg = None
        peak = (None, None, None)
        if est is not None:
            # From now on the node clock (the newest input if the clock is not usable).
            t_now = est.t if now_ns == 0 or self._epoch_ns is None else \
                (now_ns - self._epoch_ns) * 1e-9
            if crossing is not None:
                ttg = crossing.time - t_now
                if ttg > 0:
                    levels.append(WARN)
                    msgs.append(fc.warning(now=t_now))
            peak = self._peak_ahead(est, fc, t_now)
            where = (f'{math.degrees(peak[0]):.3g} deg '
                     + ('now' if peak[1] is None else
                        f'at {peak[1] / 1e3:.1f} km in {max(peak[2], 0.0):.1f} s'))
            if est.regime == 'non-oscillatory':
                levels.append(ERROR)
                msgs.append('non-oscillatory motion (Re u^2 <= 0): the WKB bounds do not '
                            'apply')
            elif est.regime == 'divergent':
                levels.append(WARN)
                msgs.append('divergent regime: the yaw envelope is growing; predicted peak '
                            + where)
            limit = math.radians(c['yaw_limit_deg'])
            if limit > 0.0 and peak[0] > limit:
                levels.append(ERROR)
                msgs.append(f'yaw limit: predicted peak upper bound {where}, above '
                            f'yaw_limit_deg {c["yaw_limit_deg"]:g}')
            if est.delta_max > c['delta_warn']:
                levels.append(WARN)
                msgs.append(f'WKB accuracy degrading: max |delta| {est.delta_max:.3g} > '
                            f'{c["delta_warn"]:g}')
            m = est.resonance_margin
            if m is not None and abs(m - 1.0) < c['resonance_band']:
                levels.append(WARN)
                msgs.append(f'roll rate near the pitch frequency (margin {m:.3f})')
        if self.record_error is not None:
            levels.append(ERROR)
            msgs.append(f'recording failed ({self.record_error}); still predicting')
        elif self.recorder is not None:
            rs = self.recorder.status()
            if not rs.ok:
                levels.append(ERROR)
                msgs.append(f'recording failed ({rs.error}); still predicting')
            elif rs.dropped:
                levels.append(WARN)
                msgs.append(f'recording dropped {rs.dropped} message(s)')
        level = max(levels)
        st = DiagnosticStatus(level=bytes([level]) if isinstance(level, int) else level,
                              name=STATUS_NAME, hardware_id=self.vehicle.name)
        # The most severe first (every msgs entry has its level in levels[1:]).
        order = sorted(range(len(msgs)), key=lambda i: -levels[i + 1][0])
        st.message = '; '.join(msgs[i] for i in order) if msgs else 'ok'
        e = est

        def g(name):
            return None if e is None else getattr(e, name)

        values = [
            ('node', self.get_name()),
            ('regime', g('regime') or 'none'),
            ('density [kg/m^3]', _fmt(g('density'))),
            ('critical density [kg/m^3]', _fmt(g('critical_density'))),
            ('critical altitude [m]', _fmt(crossing.altitude if crossing else None, '.1f')),
            ('time to critical [s]', _fmt(ttg if ttg is not None and ttg > 0 else None,
                                          '.3f')),
            ('wkb delta', _fmt(g('delta'))),
            ('wkb delta max', _fmt(g('delta_max'))),
            ('pitch natural frequency [rad/s]', _fmt(g('pitch_frequency'))),
            ('pitch damping ratio', _fmt(g('damping_ratio'))),
            ('roll-resonance margin', _fmt(g('resonance_margin'))),
            ('yaw lower [rad]', _fmt(g('lower'))),
            ('yaw upper [rad]', _fmt(g('upper'))),
            ('forecast peak upper [rad]', _fmt(fc.peak_upper if fc else None)),
            ('predicted peak ahead [rad]', _fmt(peak[0])),
            ('predicted peak altitude [m]', _fmt(peak[1], '.1f')),
            ('time to predicted peak [s]', _fmt(peak[2], '.3f')),
            ('yaw limit [rad]', _fmt(math.radians(c['yaw_limit_deg'])
                                     if c['yaw_limit_deg'] > 0 else None)),
            ('callback exceptions', str(self.callback_errors)),
            ('altitude [m]', _fmt(g('altitude'), '.1f')),
            ('speed [m/s]', _fmt(g('speed'), '.2f')),
            ('mach', _fmt(g('mach'), '.4g')),
            ('fit source', g('fit_source') or 'none'),
            ('yaw_measured fit', self.measure_status or 'ok'),
            ('samples', str(self.predictor.samples)),
            ('outputs published', str(self.published)),
            ('inputs accepted', str(sum(self.fusion.accepted.values()))),
            ('inputs merged', str(self.inputs_merged)),
            ('input batches', str(self.batches)),
            ('largest input batch', str(self.largest_batch)),
            ('suppressed non-finite outputs', str(self.suppressed_nonfinite)),
            ('samples before /clock', str(self.waiting_for_clock)),
            ('forecasts failed', str(self.forecasts_failed)),
            ('flight restarts (time jumped back)', str(self.flight_restarts)),
            ('recording', str(self.recorder.path) if self.recorder else
             'failed' if self.record_error else 'off'),
        ]
        values += [(f'age {t} [s]', _fmt(ages[t], '.4f')) for t in ages]
        values += [(f'received {t}', str(n)) for t, n in self.received.items()]
        for t, counter in self.streams.items():
            sm = counter.summary()
            values += [(f'expected {t} (from the stamps)', str(sm['expected'])),
                       (f'largest gap {t} [s]', _fmt(sm['largest_gap_s'], '.4f'))]
        values += [(f'rejected {t} {k}', str(n)) for (t, k), n in
                   sorted(self.fusion.rejected.items())]
        values += [(f'rejected {k}', str(n)) for k, n in sorted(self.predictor.rejected.items())]
        values += [(f're-anchored {t} (a step, not an outlier)', str(n))
                   for t, n in sorted(self.fusion.reanchored.items())]
        st.values = [KeyValue(key=k, value=v) for k, v in values]
        return st

    def publish_diagnostics(self):
        """Publish /diagnostics now."""
        st = self.diagnose()
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)
        if self._taps:
            self._tap('out', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', arr,
                      self._now_ns())
        if self.last_estimate is not None:
            self._last_level = self._level_key(self.last_estimate)
        return st

    def close(self):
        """Stop the forecast worker and the recorder (before destroy_node)."""
        self._stop_worker()
        if self._inputs_node is not None:
            self._subs.clear()
            self._inputs_node.destroy_node()
            self._inputs_node = None
        if self.recorder is not None:
            self.remove_tap(self.recorder)
            self.recorder.close()
            self.recorder = None


def main(args=None):
    """Run the node until SIGINT or SIGTERM; exit status 0 (2 for a bad parameter)."""
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = PredictorNode()
        if os.environ.get('YAW_PREDICTOR_NO_GC_FREEZE') is None:
            # Everything allocated so far (modules, tables) lives as long as the node:
            # keep it out of the collector's full passes, which otherwise walk it all
            # (milliseconds) now and then on the input path.
            gc.collect()
            gc.freeze()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except rclpy.exceptions.InvalidParameterValueException as e:
        print(f'yaw_predictor_node: {e}', file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
