# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
yaw_predictor_node: the streaming yaw predictor on ROS 2, a thin rclpy adapter.

The node holds the ROS side only: parameters (declared and validated by params.py),
subscriptions, timers, publishers, the recording taps and message conversion. What it
does with the samples is rclpy-free and tested without ROS: supervisor.py (fusion,
plausibility gates, the time-jump restart, the per-update outputs VECTOR_OUTPUTS),
diagnostics.py (the /diagnostics rules), forecast_runner.py with job.py (where and
how the forecast runs).

Inputs (sensor-data QoS): altitude, velocity (ENU), roll_rate, and optionally
yaw_measured, their message types chosen per `<name>_msg_type` through the one table
of io/messages.py. An unstamped message (std_msgs/Float64) is stamped with its
receive time on the node clock, so with use_sim_time the samples received before the
first /clock (time 0) are not used. The inputs are taken in batches every
`input_period` (_make_inputs, _drain_inputs), in stamp order: each sample that
advances the newest stamp triggers one update (or a timer does, at `update_rate`),
and the outputs of the batch's newest update are published after it (every update's
with input_period 0).

Outputs (reliable QoS), each stamped with the newest input stamp used:
  ~/yaw_bounds         geometry_msgs/Vector3Stamped: x lower, y upper bound of the
                       total yaw (rad), z peak upper bound forecast over the rest of
                       the coast (rad; the current upper bound before a forecast)
  ~/modal_frequencies  geometry_msgs/Vector3Stamped: x nutation, y precession (rad/s),
                       z running max of the WKB error |delta|
  ~/yaw_bounds_confidence  geometry_msgs/Vector3Stamped: x lower, y upper bound at
                       bound_confidence, z the forecast peak at it (rad; docs/confidence.md)
  ~/forecast           std_msgs/Float64MultiArray, 6 x n row-major: altitude, time
                       to go, lower, upper, and lower, upper at bound_confidence, the
                       rows named in dim[0]'s label, the stamp of the start in dim[1]'s
                       (io/forecast_message.py: the layout, for writer and readers)
  /diagnostics         diagnostic_msgs/DiagnosticArray, status 'yaw_predictor: stability'

Nothing is published from stale data (an input older than stale_timeout relative to
the newest one) and nothing non-finite is published. Every subscription, timer and
parameter callback is wrapped once (create_subscription, create_timer, _guarded): an
exception is logged, counted and an ERROR on /diagnostics, and the node goes on.

The forecast and /diagnostics timers run on the steady clock: the forecast's CPU does
not grow with a replay's speed, and /diagnostics goes on (STALE) when /clock stops.
The forecast timer only snapshots the state (Supervisor.forecast_job); the runner of
`forecast_worker` (thread, process or inline) computes it.

Parameters are validated in the set-parameters callback, a refused value keeps the
old one, and accepted ones apply at once: a new vehicle file or atmosphere re-builds
the prediction over the flown path, a new `*_msg_type` re-creates that subscription,
new rates re-create their timers.

Recording hook: when record_path is non-empty the node calls the module attribute
RECORDER_FACTORY(node, path) -> tap (by default the MCAP tap of
yaw_predictor.ros.recording_tap) and adds the tap; any other object can be added
with `add_tap(tap)`. A tap has on_message(direction, topic, type_name, msg, time_ns)
-- direction 'in' for every received input (before validation, time_ns its receive
time on the node clock; msg is the message's CDR bytes, as the raw subscription took
them) and 'out' for every published output (time_ns the output stamp; msg the CDR
bytes published for the Vector3Stamped outputs, the message object for ~/forecast
and /diagnostics) -- and close(). Taps are called in the executor thread, except for
~/forecast, which is published (and tapped) from the thread that finished the forecast.

The Vector3Stamped outputs are published as CDR bytes packed by one struct
(io/mcap/cdr.py vector3_stamped_packer): rclpy's publish of a message object spends far
more on its Python -> C conversion than the packing costs.
"""

from functools import partial
import gc
import os
import struct
import sys
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
# RCLError (main) is defined only in rclpy's C extension: no public module re-exports it.
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, qos_profile_sensor_data, QoSProfile
from rosgraph_msgs.msg import Clock as ClockMessage
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from yaw_predictor.io import forecast_message
from yaw_predictor.io import messages as adapters
from yaw_predictor.io.mcap import cdr
from yaw_predictor.prediction.forecast import warm_up as forecast_warm_up
from yaw_predictor.prediction.streaming import compile_step as compile_streaming_step
from yaw_predictor.ros import params
from yaw_predictor.ros.diagnostics import DiagnosticsBuilder, Recording, STATUS_NAME
from yaw_predictor.ros.forecast_runner import make_runner
from yaw_predictor.ros.supervisor import Faults, INPUTS, Supervisor, TOPICS, VECTOR_OUTPUTS

NODE_NAME = 'yaw_predictor_node'
IMMEDIATE_DIAGNOSTIC_GAP_NS = 50_000_000   # at most 20 immediate /diagnostics per second
VECTOR3_TYPE = 'geometry_msgs/msg/Vector3Stamped'
__all__ = ['main', 'PredictorNode', 'RECORDER_FACTORY', 'STATUS_NAME']


def _recorder_factory(node, path):
    from yaw_predictor.ros.recording_tap import make_tap  # imported only when recording
    return make_tap(node, path)


RECORDER_FACTORY = _recorder_factory


def _stamp_order(item):
    return item[0], item[1]


def _no_pub_events():
    return PublisherEventCallbacks(use_default_callbacks=False)


class PredictorNode(Node):
    """The ROS 2 node around a Supervisor (see the module docstring)."""

    def __init__(self, **kwargs):
        # Set before Node.__init__, which creates the first (guarded) callbacks.
        self._ready = False
        self.faults = Faults(params.DEFAULTS['diagnostic_period'])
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
        self.faults.hold_s = self.config['diagnostic_period']
        self._taps = []
        self.recorder = None
        self.record_error = None
        self.supervisor = Supervisor(self.config, self._loaded.pop('vehicle'),
                                     self._loaded.pop('atmosphere'), notify=self._on_event,
                                     faults=self.faults)
        # Compiled before the node subscribes or answers anyone: on a machine's first
        # run the compiles take seconds, which the first samples of a flight in
        # progress must not queue behind (the input queues would overflow).
        compile_streaming_step()
        if self.config['forecast_rate'] > 0:
            forecast_warm_up(self.supervisor.vehicle, self.supervisor.atmosphere)
        self._diagnostics = DiagnosticsBuilder()
        self._batch = False        # inside _drain_inputs
        self._unpublished = None   # (estimate, stamp ns) of the batch's newest update

        # pack(sec, nanosec, x, y, z) -> the CDR of a Vector3Stamped in frame_id
        self._pack_vector3 = cdr.vector3_stamped_packer(self.config['frame_id'])
        # No default QoS-event handlers (incompatible-QoS warnings): rclpy's executor
        # polls every handler in every wait, which at 1 kHz input is measurable.
        self._vector_pubs = [self.create_publisher(Vector3Stamped, topic, 10,
                                                   event_callbacks=_no_pub_events())
                             for topic, _ in VECTOR_OUTPUTS]
        self.pub_forecast = self.create_publisher(Float64MultiArray, '~/forecast', 10,
                                                  event_callbacks=_no_pub_events())
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10,
                                              event_callbacks=_no_pub_events())
        # Resolved names for the taps (topic_name is a call into rcl: once, not a message).
        self._vector_names = [p.topic_name for p in self._vector_pubs]
        self._forecast_name = self.pub_forecast.topic_name
        self._in_names = {}
        self._subs = {}
        self._input_cbs = {}
        self._inputs_node = None
        self._drain_timer = None
        self._update_timer = self._forecast_timer = self._diag_timer = None
        self._runner = None
        self._make_inputs()
        self._make_update_timer()
        self._make_forecast_timer()
        self._make_diag_timer()
        # Immediate diagnostics held back by the rate limit go out from a one-shot
        # timer (steady clock: also while a replay's /clock is paused), created only
        # then: every timer is one more entity in each executor wait.
        self._pending_timer = None
        self._last_immediate_ns = 0
        self._open_recorder(self.config['record_path'])
        self._ready = True
        sup = self.supervisor
        self.get_logger().info(
            f'vehicle {sup.vehicle.name!r}, atmosphere {sup.atmosphere.name}; inputs '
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

    def _callback_failed(self, name, exc):
        self.faults.exception(name, exc)
        self.get_logger().error(
            f'callback {name} failed (the node goes on): '
            + ''.join(traceback.format_exception(exc)).rstrip(), throttle_duration_sec=1.0)
        if self._ready:
            try:
                self._maybe_publish_now()
            except Exception as e:  # noqa: B902 - e.g. the failure was in the diagnostics
                self.get_logger().error(f'diagnostics failed too: {e!r}',
                                        throttle_duration_sec=1.0)

    def _on_event(self, kind, text):
        """Log what the supervisor reports; a change of status goes out at once."""
        log = self.get_logger()
        if kind == 'refused':
            log.warn(f'input refused: {text}', throttle_duration_sec=1.0)
        elif kind == 'restarted':
            self._unpublished = None   # an output of the flight before: never published
            log.warn(text)
        elif kind == 'info':
            log.info(text)
            return
        if self._ready:
            self._maybe_publish_now()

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

    def _apply(self, changes):
        """Apply accepted parameter values live: the prediction's, then the node's."""
        c = self.config
        self.supervisor.apply(changes, self._loaded)
        for topic in INPUTS:
            if f'{topic}_msg_type' in changes:
                self.get_logger().info(f'{topic}: now {c[topic + "_msg_type"]}')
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
        for topic in TOPICS:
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
        # Raw: the adapter reads the few fields used from the CDR bytes (io/messages.py).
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
        subscription is rclpy's TimeSource's, found among the node's subscriptions by
        its type: rclpy has no public accessor for it (TimeSource._clock_sub).
        """
        sub = next((s for s in self.subscriptions if s.msg_type is ClockMessage), None)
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
        self.supervisor.batch_taken(len(batch))

    def _make_update_timer(self):
        if self._update_timer is not None:
            self.destroy_timer(self._update_timer)
            self._update_timer = None
        rate = self.config['update_rate']
        if rate > 0:
            self._update_timer = self.create_timer(1.0 / rate, self._step)
        self.supervisor.update_on_input = self._update_timer is None

    def _make_forecast_timer(self):
        if self._forecast_timer is not None:
            self.destroy_timer(self._forecast_timer)
            self._forecast_timer = None
        rate = self.config['forecast_rate']
        mode = self.config['forecast_worker'] if rate > 0 else None
        if self._runner is not None and self._runner.mode != mode:
            self._stop_runner()
        if self._runner is None and mode is not None:
            self._runner = make_runner(mode, self._forecast_ready, self._forecast_error)
        if rate > 0:
            # Wall clock: under a fast replay a sim-time timer fired once per sim period,
            # i.e. rate times the replay speed, each forecast a few ms of CPU.
            self._forecast_timer = self.create_timer(1.0 / rate, self._on_forecast_timer,
                                                     clock=self._steady)

    def _stop_runner(self):
        if self._runner is not None:
            self._runner.close()
            self._runner = None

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
        time.time_ns() reads directly; rclpy's Clock.now() builds Time objects, which on
        the per-input path cost more than the rest of the recording tap.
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
            self.supervisor.refuse(f'{topic}: malformed {type_name}: {e}')
            return None
        if ns:
            return ns, value, True
        return self._now_ns(), value, False

    def _on_input(self, topic, ad, type_name, msg):
        sup = self.supervisor
        sup.received[topic] += 1
        sample = None
        try:
            sample = self._decode(topic, ad, type_name, msg)
            if sample is not None:
                accepted = sup.fusion.accepted[topic]
                out = sup.take(topic, *sample)
                # The IMU fit takes the readings of an accepted roll_rate sample only: a
                # refused one is counted and said once, as the refusal of its roll rate.
                if topic == 'roll_rate' and type_name == adapters.IMU_TYPE \
                        and sup.wants_imu() and sup.fusion.accepted[topic] != accepted:
                    self._take_imu(sample[0], msg)
                if out is not None:
                    if self._batch and sup.last_estimate is not None:
                        self._unpublished = out   # published after the batch
                    else:
                        self._publish(*out)
        finally:
            # Recorded (the bytes as they came) after the update it triggered was
            # published: off the input-to-output path. An unstamped input's receive
            # time was read already: the clock is read once.
            if self._taps:
                received = sample[0] if sample is not None and not sample[2] else 0
                self._tap('in', self._in_names[topic], type_name, msg,
                          received or self._now_ns())

    def _take_imu(self, ns, data):
        """Hand the whole Imu reading of a roll_rate sample to the IMU fit."""
        try:
            fields = adapters.IMU_READING.decode(data, adapters.IMU_WIDTH)[1]
        except ValueError as e:
            self.supervisor.refuse(f'roll_rate: malformed Imu: {e}')
            return
        self.supervisor.take_imu(ns, *adapters.imu_sample(fields))

    def _on_measured(self, ad, type_name, msg):
        self.supervisor.received['yaw_measured'] += 1
        if self._taps:
            self._tap('in', self._in_names['yaw_measured'], type_name, msg, self._now_ns())
        sample = self._decode('yaw_measured', ad, type_name, msg)
        if sample is not None:
            ns, (beta, alpha), _stamped = sample
            self.supervisor.take_measured(ns, beta, alpha)

    # -- outputs ---------------------------------------------------------------------

    def _step(self):
        out = self.supervisor.step()
        if out is not None:
            self._publish(*out)

    def _publish(self, est, ns):
        """Publish the VECTOR_OUTPUTS of an estimate stamped ns (and tap them)."""
        sup = self.supervisor
        sec, nanosec = divmod(ns, 1_000_000_000)
        pack = self._pack_vector3
        try:
            packed = [pack(sec, nanosec, *xyz) for xyz in sup.outputs(est)]
        except struct.error:   # a stamp beyond int32 seconds: not a ROS time
            sup.refuse(f'stamp {ns} ns is outside the ROS time range: not published')
            return
        for pub, data in zip(self._vector_pubs, packed):
            pub.publish(data)
        sup.mark_published(est, ns)
        if self._taps:
            for name, data in zip(self._vector_names, packed):
                self._tap('out', name, VECTOR3_TYPE, data, ns)
        if self._diagnostics.changed(est, sup.forecast_result, sup.config['delta_warn']):
            self._maybe_publish_now()

    def _on_forecast_timer(self):
        job = self.supervisor.forecast_job()
        if job is None:
            return
        if not self._runner.alive():
            # E.g. a script on stdin cannot be re-imported by multiprocessing's spawn.
            self.get_logger().error(f'the forecast {self._runner.mode} has died: '
                                    'forecasting on a worker thread instead')
            self._stop_runner()
            self._runner = make_runner('thread', self._forecast_ready, self._forecast_error)
        self._runner.submit(job)

    def _forecast_error(self, ns, text):
        self.supervisor.forecast_failed(text)
        self.get_logger().warn(f'forecast failed: {text}', throttle_duration_sec=5.0)

    def _forecast_ready(self, ns, fc):
        """Take a finished forecast (executor, worker or reader thread) and publish it."""
        if not self.context.ok():   # shutting down (SIGINT) while it was computed
            return
        rows = self.supervisor.forecast_done(ns, fc)
        if rows is None:
            return
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride)
                          for label, size, stride in forecast_message.dims(rows.shape, ns)]
        msg.data = rows.ravel().tolist()
        self.pub_forecast.publish(msg)
        if self._taps:
            self._tap('out', self._forecast_name, forecast_message.TYPE_NAME, msg, ns)

    # -- diagnostics ------------------------------------------------------------------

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

    def _recording(self):
        if self.record_error is not None:
            return Recording('failed', self.record_error)
        if self.recorder is None:
            return Recording()
        rs = self.recorder.status()
        return Recording(str(self.recorder.path), None if rs.ok else rs.error, rs.dropped)

    def diagnose(self, status=None):
        """Return the DiagnosticStatus of the node now (of the supervisor's `status`)."""
        if status is None:
            status = self.supervisor.status()
        r = self._diagnostics.build(status, self.get_clock().now().nanoseconds,
                                    self.get_name(), self._recording())
        return DiagnosticStatus(level=bytes([r.level]), name=r.name,
                                hardware_id=r.hardware_id, message=r.message,
                                values=[KeyValue(key=k, value=v) for k, v in r.values])

    def publish_diagnostics(self):
        """Publish /diagnostics now."""
        status = self.supervisor.status()
        st = self.diagnose(status)
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(arr)
        if self._taps:
            self._tap('out', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', arr,
                      self._now_ns())
        self._diagnostics.reported(status)
        return st

    def close(self):
        """Stop the forecast runner and the recorder (before destroy_node)."""
        self._stop_runner()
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
    except _rclpy.RCLError:
        # A signal shuts the context down while the executor builds its wait set: the
        # same clean exit as above; anything else is a real failure.
        if rclpy.ok():
            raise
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
