# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Record to and read from rosbag2-style MCAP files (no rclpy node needed).

- :class:`McapRecorder` (``writer``): recording with mcap's
  Writer, a bounded crash loss, never overwriting a file.
- :class:`ProcessRecorder` (``writer_process``): the same files written by a child
  process (the node's recorder: no file writing in the node's interpreter).
- :class:`FlightReader` / :func:`read_messages` / :func:`bag_info` (``reader``):
  log-time-ordered reading that survives truncated and damaged files.
- ``schemas`` (full ros2msg definitions, type hashes) and ``qos``
  (``offered_qos_profiles`` YAML).
"""

from yaw_predictor.io.mcap.reader import (
    bag_info, BagInfo, ChannelInfo, FlightReader, format_bag_info, MessageDecoder, parse_remap,
    read_messages, ReadReport, RecordedMessage, RecordingOpenError, TopicInfo)
from yaw_predictor.io.mcap.writer import McapRecorder, RecorderStatus
from yaw_predictor.io.mcap.writer_process import ProcessRecorder
from yaw_predictor.io.rosbag2.qos import DEFAULT_QOS, offered_qos_yaml, OfferedQos, SENSOR_DATA_QOS
from yaw_predictor.io.rosbag2.schemas import (
    DefinitionNotFoundError, message_definition, type_hash, type_name_of)

__all__ = [
    'BagInfo', 'ChannelInfo', 'DEFAULT_QOS', 'DefinitionNotFoundError', 'FlightReader',
    'McapRecorder', 'MessageDecoder', 'OfferedQos', 'ProcessRecorder', 'ReadReport',
    'RecordedMessage', 'RecorderStatus', 'RecordingOpenError', 'SENSOR_DATA_QOS',
    'TopicInfo', 'bag_info',
    'format_bag_info', 'message_definition', 'offered_qos_yaml', 'parse_remap',
    'read_messages', 'type_hash', 'type_name_of',
]
