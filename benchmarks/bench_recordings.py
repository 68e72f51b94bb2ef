# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark: reading and replaying one flight from each form of recording.

Run:  .venv/bin/python benchmarks/bench_recordings.py [--seconds 600] [--repeat 3]

One simulated flight (a straight 10 deg climb of `--seconds`, the node's input rates:
altitude 20 Hz, velocity 100 Hz, roll rate 1000 Hz, yaw_measured 100 Hz) written as a
bare MCAP (write_flight) and as rosbag2 bags with rosbags' Writer: MCAP storage, sqlite3
storage, zstd message and file compression. Each is read by recordings.scan (the
project's MCAP reader for MCAP storage, rosbags for sqlite3) and, for the MCAP bags,
by rosbags too (reader='rosbags'); reported: the median read and replay-core (read,
predict_flight, flight_metrics) times as multiples of real time, and whether the
metrics equal the bare file's.
"""

import argparse
import datetime
import os
from pathlib import Path
import sys
import tempfile

from bench_replay import simulated_flight
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import get_typestore, Stores
from timing import median_time
from yaw_predictor.analysis.replay.offline import flight_metrics, predict_flight
from yaw_predictor.environment.atmosphere import us76
from yaw_predictor.io import flight_io, recordings
from yaw_predictor.io.messages import TOPIC_NAMES


def write_bag(flight, path, plugin, mode=CompressionMode.NONE):
    """Write the flight as a rosbag2 bag directory with rosbags' Writer; return its path."""
    store = get_typestore(Stores.ROS2_JAZZY)
    writer = Writer(path, version=9, storage_plugin=plugin)
    if mode != CompressionMode.NONE:
        writer.set_compression(mode, CompressionFormat.ZSTD)
    writer.open()
    conns = {k: writer.add_connection(TOPIC_NAMES[k], flight_io.TYPE_OF[k],
                                      typestore=store) for k in flight.series}
    for ns, key, data in flight_io.flight_records(flight):
        writer.write(conns[key], ns, data)
    writer.close()
    return path


def main():
    """Write the flight in each form, time reading and replaying it, print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=600.0, help='flight duration, s')
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args()
    print(f'command: {" ".join([os.path.basename(sys.executable)] + sys.argv)}')
    print(f'date: {datetime.datetime.now().astimezone().isoformat(timespec="seconds")}')
    case, flight = simulated_flight(args.seconds)
    n = sum(len(s.time) for s in flight.series.values())
    print(f'{args.seconds:g} s flight, {n} messages')
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        forms = {
            'bare .mcap': (flight_io.write_flight(flight, d / 'flight.mcap'), None),
            'bag, mcap storage': (write_bag(flight, d / 'mcap', StoragePlugin.MCAP), None),
            'bag, sqlite3 storage': (write_bag(flight, d / 'db3', StoragePlugin.SQLITE3),
                                     None),
            'bag, mcap, zstd messages': (write_bag(flight, d / 'msg', StoragePlugin.MCAP,
                                                   CompressionMode.MESSAGE), None),
            'bag, mcap, zstd file': (write_bag(flight, d / 'file', StoragePlugin.MCAP,
                                               CompressionMode.FILE), None),
        }
        for name in ('bag, mcap storage', 'bag, mcap, zstd messages', 'bag, mcap, zstd file'):
            forms[name + ' (rosbags)'] = (forms[name][0], 'rosbags')
        ref = None
        for name, (path, reader) in forms.items():
            def read(path=path, reader=reader):
                return flight_io.series_of(recordings.scan(path, reader=reader))

            def core(read=read):
                series = read()
                return flight_metrics(series, predict_flight(series, case.vehicle, us76()))

            t_read = median_time(read, args.repeat, warmup=0)
            t_core = median_time(core, args.repeat, warmup=0)
            metrics = core()
            same = '' if ref is None else ('same metrics' if metrics == ref
                                           else 'METRICS DIFFER')
            ref = ref or metrics
            print(f'{name:34s} read {t_read:6.3f} s ({args.seconds / t_read:5.0f}x)  '
                  f'replay core {t_core:6.3f} s ({args.seconds / t_core:5.0f}x real time)  '
                  f'{same}')


if __name__ == '__main__':
    main()
