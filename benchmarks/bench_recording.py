# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Benchmark the MCAP recorder and reader against plain mcap in the same run.

1. Write rate of small 1 kHz-style messages (std_msgs/Float64, 16 bytes of CDR):
   McapRecorder (mcap's Writer + rosbag2 metadata, until close() has finalised the
   file) beside a bare ``mcap.writer.Writer`` loop, same chunk size and no
   compression. Also the caller's cost per ``write()`` call, and the CPU time the
   caller's process spent per message (all its threads, to close()): for
   ProcessRecorder (the node's recorder) only the framing and the pipe, the MCAP
   writing being in its child; and that child's own CPU a message, at the node's mix
   of messages.
2. Read rate of a 600 s flight-sized file (roll rate 1 kHz as Float64, velocity
   100 Hz as TwistStamped, altitude 20 Hz as NavSatFix: 672,000 messages):
   FlightReader.messages() (a RecordedMessage each) and FlightReader.message_blocks()
   (replay's arrays a chunk) beside ``mcap.reader.make_reader(f).iter_messages()``
   (mcap's own read, log-time order) and rosbags' reader.
3. The node's recording per 1 kHz input tick (an Imu in, stamped with the node
   clock, then the two Vector3Stamped outputs), paced at 1 kHz for ``--tick-seconds``:
   the CPU of this process (all threads) above the same loop without recording, for
   the node's tap (the CDR bytes the node took and published, into a
   ProcessRecorder). That CPU is what competes with the node's callbacks for its
   interpreter.

Usage: .venv/bin/python benchmarks/bench_recording.py [--repeat 5] [--seconds 600]
Prints medians over the repeats and the ratios.
"""

import argparse
import os
from pathlib import Path
import statistics
import sys
import tempfile
import time

from geometry_msgs.msg import TwistStamped
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader as RosbagsReader
from sensor_msgs.msg import NavSatFix
from std_msgs.msg import Float64

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from yaw_predictor.io.mcap.reader import FlightReader  # noqa: E402
from yaw_predictor.io.mcap.writer import McapRecorder  # noqa: E402
from yaw_predictor.io.mcap.writer_process import ProcessRecorder  # noqa: E402
from yaw_predictor.io.rosbag2 import schemas  # noqa: E402

T0 = 1_700_000_000_000_000_000


def bench_write(n, tmp):
    data = serialize_message(Float64(data=1.0))
    name = 'std_msgs/msg/Float64'
    path = tmp / 'w.mcap'
    out = {}
    for cls, options in ((McapRecorder, {}),
                         (ProcessRecorder, {'buffer_bytes': 64 * n + (1 << 20)})):
        if path.exists():
            path.unlink()
        t0, c0 = time.perf_counter(), time.process_time()
        rec = cls(path, fsync=True, **options)
        write = rec.write
        t1 = time.perf_counter()
        for i in range(n):
            write('/roll_rate', name, data, T0 + i * 1000000)
        t2 = time.perf_counter()
        status = rec.close()
        t3, c3 = time.perf_counter(), time.process_time()
        assert status.written == n and status.dropped == 0, status
        os.unlink(rec.path)
        out[cls.__name__] = (n / (t3 - t0), (t2 - t1) / n, (c3 - c0) / n)

    bare = {}
    for label, make in (('mcap', lambda f: Writer(f, chunk_size=1 << 20,
                                                  compression=CompressionType.NONE)),):
        raw_path = tmp / 'raw.mcap'
        t0 = time.perf_counter()
        with open(raw_path, 'wb') as f:
            w = make(f)
            w.start(profile='ros2', library='bench')
            sid = w.register_schema(name, 'ros2msg',
                                    schemas.message_definition(name).encode())
            cid = w.register_channel('/roll_rate', 'cdr', sid, {})
            add = w.add_message
            for i in range(n):
                add(cid, T0 + i * 1000000, data, T0 + i * 1000000)
            w.finish()
        bare[label] = n / (time.perf_counter() - t0)
        os.unlink(raw_path)
    return out, bare


def bench_writer_process(ticks, tmp):
    """
    Return the writer process's CPU a message (s), at the node's mix and batching.

    Ticks of an Imu in and two Vector3Stamped out, as the node's tap writes them, in
    bursts of 50 ticks with a 2 ms pause (the pipe sees batches, as from the node); the
    child's CPU (user + system, start-up included) comes from its rusage once reaped.
    """
    import resource
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import Imu

    imu, vec = serialize_message(Imu()), serialize_message(Vector3Stamped())
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    rec = ProcessRecorder(tmp / 'child.mcap')
    put = rec.put
    c_in = rec.channel('/roll_rate', 'sensor_msgs/msg/Imu')
    c_a = rec.channel('/yaw_bounds', 'geometry_msgs/msg/Vector3Stamped')
    c_b = rec.channel('/modal_frequencies', 'geometry_msgs/msg/Vector3Stamped')
    t = T0
    for k in range(ticks):
        t += 1000000
        put(c_in, imu, t, t)
        put(c_a, vec, t, t)
        put(c_b, vec, t, t)
        if k % 50 == 49:
            time.sleep(0.002)
    status = rec.close()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert status.written == 3 * ticks and status.dropped == 0, status
    os.unlink(rec.path)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu / (3 * ticks)


def bench_ticks(seconds, tmp):
    """Return {variant: (extra core fraction, us of caller time a tick)} at 1 kHz."""
    import rclpy
    from sensor_msgs.msg import Imu
    from yaw_predictor.io.mcap import cdr
    from yaw_predictor.ros.recording_tap import make_tap

    rclpy.init()
    node = rclpy.create_node('bench_recording_ticks')
    imu = Imu()
    topics = ('/roll_rate', '/yaw_predictor_node/yaw_bounds',
              '/yaw_predictor_node/modal_frequencies')
    types = ('sensor_msgs/msg/Imu', 'geometry_msgs/msg/Vector3Stamped')

    def paced(tick):
        t0, c0 = time.perf_counter(), time.process_time()
        k, busy = 0, 0.0
        while time.perf_counter() - t0 < seconds:
            wait = t0 + k * 1e-3 - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            a = time.perf_counter()
            tick(k)
            busy += time.perf_counter() - a
            k += 1
        return (time.process_time() - c0) / (time.perf_counter() - t0), busy / k * 1e6

    def none(k):
        imu.angular_velocity.x = k * 1e-3

    tap = make_tap(node, tmp / 'ticks.mcap')

    imu_cdr = serialize_message(imu)   # what the node's raw subscription hands it
    pack_vector3 = cdr.vector3_stamped_packer('base_link')

    def new(k):   # as yaw_predictor_node calls its tap (_now_ns: no sim time here)
        tap.on_message('in', topics[0], types[0], imu_cdr, time.time_ns())
        ns = time.time_ns()
        sec, nanosec = divmod(ns, 10**9)
        # The node packs its outputs to publish them, recording or not (0.3 us each).
        tap.on_message('out', topics[1], types[1], pack_vector3(sec, nanosec, 0., k, 0.), ns)
        tap.on_message('out', topics[2], types[1], pack_vector3(sec, nanosec, 1., k, 0.), ns)

    base = paced(none)
    out = {}
    for name, fn in (('node tap (writer process)', new),):
        cpu, caller = paced(fn)
        out[name] = (cpu - base[0], caller)
    tap.close()
    node.destroy_node()
    rclpy.try_shutdown()
    return out


def make_flight(path, seconds):
    """Record a flight-sized file at 1 kHz / 100 Hz / 20 Hz; return the message count."""
    roll = serialize_message(Float64(data=60.0))
    vel = TwistStamped()
    vel.header.frame_id = 'base_link'
    vel.twist.linear.x = 300.0
    vel = serialize_message(vel)
    fix = NavSatFix()
    fix.header.frame_id = 'gps'
    fix.altitude = 1200.0
    fix = serialize_message(fix)
    rec = McapRecorder(path)
    n = 0
    for ms in range(seconds * 1000):
        t = T0 + ms * 1000000
        rec.write('/roll_rate', 'std_msgs/msg/Float64', roll, t)
        n += 1
        if ms % 10 == 0:
            rec.write('/velocity', 'geometry_msgs/msg/TwistStamped', vel, t + 1)
            n += 1
        if ms % 50 == 0:
            rec.write('/altitude', 'sensor_msgs/msg/NavSatFix', fix, t + 2)
            n += 1
    status = rec.close()
    assert status.written == n, status
    return rec.path, n


def read_ours(path):
    count = 0
    nbytes = 0
    with FlightReader(path) as reader:
        for m in reader.messages():
            count += 1
            nbytes += len(m.data)
        assert reader.report.complete, reader.report.message
    return count


def read_blocks(path):
    count = 0
    with FlightReader(path) as reader:
        for block in reader.message_blocks():
            count += len(block.channel)
        assert reader.report.complete, reader.report.message
    return count


def read_mcap(path):
    count = 0
    nbytes = 0
    with open(path, 'rb') as f:
        for _schema, _channel, message in make_reader(f).iter_messages():
            count += 1
            nbytes += len(message.data)
    return count


def read_rosbags(path):
    count = 0
    nbytes = 0
    with RosbagsReader(path) as reader:
        for _c, _t, raw in reader.messages():
            count += 1
            nbytes += len(raw)
    return count


def timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--seconds', type=int, default=600)
    parser.add_argument('--write-messages', type=int, default=100000)
    parser.add_argument('--tick-seconds', type=float, default=5.0)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        runs, raw = [], []
        for _ in range(args.repeat):
            a, b = bench_write(args.write_messages, tmp)
            runs.append(a)
            raw.append(b)
        mr = statistics.median(r['mcap'] for r in raw)
        print('write %d Float64 messages (median of %d):' % (args.write_messages, args.repeat))
        print('  raw mcap.writer.Writer loop:             %10.0f msg/s' % mr)
        for name, what in (('McapRecorder', "mcap's Writer, rosbag2 metadata"),
                           ('ProcessRecorder', 'batch + pipe + writer process')):
            rate, caller, cpu = (statistics.median(r[name][k] for r in runs) for k in range(3))
            print('  %s (%s, to close):' % (name, what))
            print('    rate %10.0f msg/s (%.2fx raw), headroom at 1.12 kHz %.0fx'
                  % (rate, rate / mr, rate / 1120.0))
            print('    caller cost per write() %.2f us, CPU of the calling process '
                  '%.2f us a message' % (caller * 1e6, cpu * 1e6))

        child = sorted(bench_writer_process(args.write_messages // 3, tmp)
                       for _ in range(args.repeat))
        print("the writer process, CPU a message at the node's mix (Imu, 2 Vector3Stamped):"
              " median %.2f us (%s), %.3f core at the node's ~3.4k messages/s"
              % (statistics.median(child) * 1e6, ' '.join('%.2f' % (c * 1e6) for c in child),
                 statistics.median(child) * 3400))

        ticks = [bench_ticks(args.tick_seconds, tmp) for _ in range(args.repeat)]
        print('recording in the node, per 1 kHz tick (Imu in, 2 outputs; median of %d):'
              % args.repeat)
        for name in ticks[0]:
            cpu = statistics.median(t[name][0] for t in ticks)
            caller = statistics.median(t[name][1] for t in ticks)
            print('  %-26s %6.3f core = %5.0f us of interpreter time a tick, %5.1f us '
                  'in the caller' % (name, cpu, cpu * 1e3, caller))

        t_make, (path, n) = timed(make_flight, tmp / 'flight.mcap', args.seconds)
        size = os.path.getsize(path)
        print('flight file: %d s, %d messages, %.1f MiB, recorded in %.2f s'
              % (args.seconds, n, size / 2**20, t_make))
        results = {}
        for name, fn in (('FlightReader.messages', read_ours),
                         ('FlightReader blocks', read_blocks), ('mcap iter_messages', read_mcap),
                         ('rosbags Reader', read_rosbags)):
            times = []
            for _ in range(args.repeat):
                dt, count = timed(fn, path)
                assert count == n, (name, count, n)
                times.append(dt)
            results[name] = statistics.median(times)
        floor = results['mcap iter_messages']
        for name, dt in results.items():
            print('  %-22s %7.3f s  %10.0f msg/s  %7.0fx real time  %5.2fx the mcap time'
                  % (name, dt, n / dt, args.seconds / dt, dt / floor))


if __name__ == '__main__':
    main()
