# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
`yaw-predictor info PATH`: what `ros2 bag info` prints, and what the predictor will see.

The summary (files, size, storage, compression, duration, start, end, messages, each
topic with its type, count and rate) is counted from the messages themselves, as
read by the same readers replay uses (recordings.scan), so that it holds for a
damaged recording too; then, per predictor input (altitude, velocity, roll_rate,
yaw_measured): the topic that feeds it and its type, the samples the predictor would
take (the node's validity rule applied), their rate and the largest gap between two
of them. The venv has no ros2 CLI; this is the first thing to run on a recording.
"""

from dataclasses import dataclass, field
import datetime
from typing import Dict, List, Optional

import numpy as np

from yaw_predictor.io import flight_io, recordings
from yaw_predictor.io.messages import TOPIC_NAMES, TOPICS
from yaw_predictor.io.series import topic_statistics

# What replay does without each input (analysis/replay/offline.py).
_WITHOUT = {'altitude': 'replay needs it', 'velocity': 'replay needs it',
            'roll_rate': 'replay needs it',
            'yaw_measured': 'replay starts from --initial-yaw-deg; identify needs it'}


@dataclass
class InputInfo:
    """One predictor input: where it comes from and what the predictor would take."""

    key: str
    topic: Optional[str] = None
    type_name: Optional[str] = None
    supported: bool = True
    definition: str = 'installed'     # or 'recorded': decoded with the bag's definition
    samples: int = 0
    expected: int = 0
    period_s: Optional[float] = None
    largest_gap_s: Optional[float] = None
    largest_gap_at_s: Optional[float] = None   # stamp of the sample before the gap


@dataclass
class RecordingInfo:
    """A recording's summary (ros2 bag info's) and its predictor inputs."""

    recording: recordings.Recording
    report: object
    topics: List[recordings.TopicStat]
    ros_distro: Optional[str]
    inputs: Dict[str, InputInfo] = field(default_factory=dict)

    @property
    def message_count(self) -> int:
        """Return the messages read on every topic."""
        return sum(t.count for t in self.topics)

    @property
    def start_ns(self) -> Optional[int]:
        """Return the earliest log time (ns), None without messages."""
        starts = [t.first_ns for t in self.topics if t.first_ns is not None]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> Optional[int]:
        """Return the latest log time (ns), None without messages."""
        ends = [t.last_ns for t in self.topics if t.last_ns is not None]
        return max(ends) if ends else None

    @property
    def duration_s(self) -> float:
        """Return end - start in seconds (0 without messages)."""
        if self.start_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9


def recording_info(path, remap=None) -> RecordingInfo:
    """Return the RecordingInfo of a recording (any form recordings.locate takes)."""
    found = recordings.scan(path, remap=remap, every_topic=True, strict=False)
    series = flight_io.series_of(found)
    info = RecordingInfo(found.recording, found.report,
                         sorted(found.topics.values(), key=lambda t: t.topic),
                         found.ros_distro)
    for key in TOPIC_NAMES:
        item = info.inputs[key] = InputInfo(key)
        if key in found.inputs:
            item.topic, item.type_name = found.inputs[key]
            item.definition = found.definitions.get(key, 'installed')
        elif key in found.unsupported:
            item.topic, item.type_name = found.unsupported[key]
            item.supported = False
            continue
        ser = series.get(key)
        if ser is None:
            continue
        st = topic_statistics(ser.time)
        item.samples, item.expected = st['received'], st['expected']
        item.period_s, item.largest_gap_s = st['period_s'], st['largest_gap_s']
        if len(ser.time) > 1:
            gaps = np.diff(ser.time)   # the series are in time order
            item.largest_gap_at_s = float(ser.time[int(np.argmax(gaps))])
    return info


def _human_size(n):
    value = float(n)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if value < 1024 or unit == 'GiB':
            return f'{int(value)} B' if unit == 'B' else f'{value:.1f} {unit}'
        value /= 1024.0
    return f'{n} B'   # pragma: no cover


def _stamp(ns):
    """Return ros2 bag info's form of a time: date (UTC here) and seconds since the epoch."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    when = datetime.datetime.fromtimestamp(sec, datetime.timezone.utc)
    return f'{when:%b %d %Y %H:%M:%S}.{nsec:09d} UTC ({sec}.{nsec:09d})'


def _rate(count, first_ns, last_ns):
    if count < 2 or last_ns <= first_ns:
        return 'n/a'
    return f'{(count - 1) / ((last_ns - first_ns) * 1e-9):.4g} Hz'


def _input_line(item):
    name = f'{item.key:<12s} '
    if item.topic is None:
        return f'{name}no topic {TOPIC_NAMES[item.key]}: {_WITHOUT[item.key]}'
    head = f'{name}{item.topic} ({item.type_name})'
    if not item.supported:
        return (f'{head}: type not supported (supported: '
                f'{", ".join(TOPICS[item.key].types)}): {_WITHOUT[item.key]}')
    if not item.samples:
        return f'{head}: no valid sample: {_WITHOUT[item.key]}'
    text = f'{head}: {item.samples} samples'
    if item.period_s:
        text += (f' of {item.expected} expected at {1.0 / item.period_s:.4g} Hz, largest '
                 f'gap {item.largest_gap_s:.4f} s after the sample at '
                 f'{item.largest_gap_at_s:.3f} s')
    if item.definition == 'recorded':
        text += "; the bag's own definition of the type, decoded by rosbags"
    return text


def format_info(info: RecordingInfo) -> str:
    """Return the info as text, laid out like ``ros2 bag info``."""
    rec = info.recording
    pad = ' ' * 19
    lines = []
    for i, f in enumerate(rec.files):
        lines.append(('Files:             ' if i == 0 else pad) + f.name)
    lines.append(f'Bag size:          {_human_size(rec.size_bytes)}')
    lines.append(f'Storage id:        {rec.storage}')
    lines.append(f'Compression:       {rec.compression}')
    if rec.version is not None:
        lines.append(f'Metadata version:  {rec.version}')
    if info.ros_distro:
        lines.append(f'ROS distro:        {info.ros_distro}')
    lines.append(f'Duration:          {info.duration_s:.9f}s')
    if info.start_ns is not None:
        lines.append(f'Start:             {_stamp(info.start_ns)}')
        lines.append(f'End:               {_stamp(info.end_ns)}')
    lines.append(f'Messages:          {info.message_count}')
    for i, t in enumerate(info.topics):
        lines.append(('Topic information: ' if i == 0 else pad)
                     + f'Topic: {t.topic} | Type: {t.type_name} | Count: {t.count} | '
                     f'Rate: {_rate(t.count, t.first_ns, t.last_ns)} | '
                     f'Serialization Format: {t.encoding}')
    for i, key in enumerate(TOPIC_NAMES):
        lines.append(('Predictor inputs:  ' if i == 0 else pad)
                     + _input_line(info.inputs[key]))
    lines.append(f'Status:            {info.report.message}')
    return '\n'.join(lines)


__all__ = ['InputInfo', 'RecordingInfo', 'format_info', 'recording_info']
