# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The node's recorder: a tap that hands every input and output to the MCAP writer process.

The node calls on_message(direction, topic, type_name, msg, time_ns) for each received
input (msg: its CDR bytes, as the node's raw subscription took them, recorded as they
are) and each published output (the CDR bytes it published for the two per-update
outputs, recorded as they are; a message object for the 10 Hz forecast and the 1 Hz
/diagnostics, serialized here at once by rclpy). Every message
is handed to a ProcessRecorder: a child process (writer_process.py) writes the MCAP
file, so neither the disk nor the pure-Python MCAP writer ever holds the node's
interpreter; the callback only appends the bytes to a batch. log_time is the
node-clock time given by the node (sim time during replay).

Inputs are recorded with the QoS the node subscribes with (sensor data), outputs with
the node's reliable default, so `ros2 bag play` offers them the same way.
"""

from rclpy.qos import qos_profile_sensor_data, QoSProfile
from rclpy.serialization import serialize_message

from yaw_predictor.io.mcap.writer_process import ProcessRecorder


class RecorderTap:
    """Record every message the node sees; status() for /diagnostics."""

    def __init__(self, node, path, **recorder_options):
        self.node = node
        self.recorder = ProcessRecorder(path, **recorder_options)
        self._senders = {}   # (topic, type) -> send(msg, time_ns), message objects
        self._raw = {}       # (topic, type) -> channel, messages given as CDR bytes
        self._put = self.recorder.put
        self._reliable = QoSProfile(depth=10)
        requested = str(path)
        if self.recorder.path is not None and str(self.recorder.path) != requested:
            node.get_logger().warn(f'{requested} exists: recording to {self.recorder.path} '
                                   'instead (never overwritten)')
        if self.recorder.ok:
            node.get_logger().info(f'recording to {self.recorder.path} (writer process '
                                   f'{self.recorder.pid})')
        else:
            node.get_logger().error(f'not recording: {self.recorder.error}')

    @property
    def path(self):
        return self.recorder.path

    def on_message(self, direction, topic, type_name, msg, time_ns):
        if type(msg) is bytes:   # nearly every message: the bytes as they came or went
            channel = self._raw.get((topic, type_name))
            if channel is not None:
                self._put(channel, msg, time_ns, time_ns)
                return
        send = self._senders.get((topic, type_name))
        if send is None:
            send = self._sender(direction, topic, type_name, type(msg))
        send(msg, time_ns)

    def _sender(self, direction, topic, type_name, cls):
        """Register a topic; return send(msg, time_ns) with its packer and channel."""
        self.recorder.register_topic(
            topic, type_name,
            qos=qos_profile_sensor_data if direction == 'in' else self._reliable)
        channel = self.recorder.channel(topic, type_name)
        put = self._put
        if cls is bytes:
            # Later messages take the short way in on_message (cheaper a message than
            # this closure).
            self._raw[(topic, type_name)] = channel

            def send(msg, time_ns):
                put(channel, msg, time_ns, time_ns)
            return send

        def send(msg, time_ns):
            put(channel, serialize_message(msg), time_ns, time_ns)

        self._senders[(topic, type_name)] = send
        return send

    def status(self):
        """Return the recorder's RecorderStatus (state, error, counters)."""
        return self.recorder.status()

    def close(self):
        status = self.recorder.close()
        if not status.ok:
            self.node.get_logger().error(f'recording failed: {status.error}')
        return status


def make_tap(node, path):
    """Return the node's recorder tap for `path` (the node's RECORDER_FACTORY)."""
    return RecorderTap(node, path)
