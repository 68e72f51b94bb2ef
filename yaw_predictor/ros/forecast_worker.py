# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The child process of forecast_runner.ProcessRunner: it computes forecast jobs.

No rclpy here: the child imports only the physics. Protocol over a multiprocessing
Pipe (spawn context): the parent sends ('vehicle', Vehicle) and ('atmosphere', mapping
for atmosphere_from_mapping) when they change, ('job', ForecastJob without vehicle and
atmosphere), or None to stop; the child answers each job with ('result', stamp_ns,
Forecast) or ('error', stamp_ns, text).
"""

import signal

from yaw_predictor.environment.atmosphere import atmosphere_from_mapping


def serve(conn):
    """Run in the child: answer jobs until None or the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent decides when to stop
    vehicle = atmosphere = None
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        kind = msg[0]
        if kind == 'vehicle':
            vehicle = msg[1]
        elif kind == 'atmosphere':
            atmosphere = atmosphere_from_mapping(msg[1])
        elif kind == 'job':
            job = msg[1]
            try:
                out = ('result', job.stamp_ns, job.with_models(vehicle, atmosphere).run())
            except Exception as e:  # noqa: B902 - reported to the parent, which logs it
                out = ('error', job.stamp_ns, f'{type(e).__name__}: {e}')
            try:
                conn.send(out)
            except (EOFError, OSError):
                return
