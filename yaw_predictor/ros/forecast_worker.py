# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The forecast in a child process, so that it never holds the node's GIL.

A forecast costs ~3 ms of Python and numpy. In a thread of the node it delays the
input callbacks that arrive meanwhile (the GIL), which showed in the latency tail
(benchmarks/bench_node_latency.py); in its own process it costs the node only the
pickling of a job and of the result. No rclpy here: the child imports only the
physics.

Protocol over a multiprocessing Pipe (spawn context): the parent sends
('vehicle', Vehicle), ('atmosphere', mapping for atmosphere_from_mapping) when they
change, ('job', key, state, arms, rho_max, branch_sign, spin, until_altitude, dh), or
None to stop;
the child answers each job with ('result', key, Forecast) or ('error', key, text).
"""

import multiprocessing
import signal
import threading

from yaw_predictor.environment.atmosphere import atmosphere_from_mapping
from yaw_predictor.predict.forecast import forecast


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
            _, key, state, arms, rho_max, sign, spin, until, dh, gravity, decay = msg
            try:
                out = ('result', key, forecast(vehicle, atmosphere, state, arms, rho_max,
                                               spin, until, dh, branch_sign=sign,
                                               gravity_damping=gravity,
                                               roll_decay_time=decay))
            except Exception as e:  # reported to the parent, which logs it
                out = ('error', key, f'{type(e).__name__}: {e}')
            try:
                conn.send(out)
            except (EOFError, OSError):
                return


class ForecastProcess:
    """
    The parent's side: submit the newest job; results come back on a reader thread.

    Only one job is in flight; a job submitted meanwhile replaces any waiting one
    (the forecast is refreshed, not queued). on_result(key, forecast) and
    on_error(key, text) are called from the reader thread.
    """

    def __init__(self, on_result, on_error):
        ctx = multiprocessing.get_context('spawn')
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=serve, args=(child,), daemon=True,
                                 name='yaw_predictor_forecast')
        self._proc.start()
        child.close()
        self._on_result, self._on_error = on_result, on_error
        self._lock = threading.Lock()
        self._busy = False
        self._waiting = None
        self._sent = {}
        self._closed = False
        self._reader = threading.Thread(target=self._read, daemon=True,
                                        name='yaw_predictor_forecast_reader')
        self._reader.start()

    @property
    def pid(self):
        return self._proc.pid

    def alive(self):
        return self._proc.is_alive()

    def submit(self, vehicle, atmosphere_mapping, key, state, arms, rho_max, sign, spin,
               until, dh, gravity=False, roll_decay_time=None):
        """Queue a forecast; vehicle/atmosphere are sent only when they change."""
        msgs = []
        if self._sent.get('vehicle') is not vehicle:
            msgs.append(('vehicle', vehicle))
            self._sent['vehicle'] = vehicle
        if self._sent.get('atmosphere') != atmosphere_mapping:
            msgs.append(('atmosphere', atmosphere_mapping))
            self._sent['atmosphere'] = atmosphere_mapping
        job = ('job', key, state, arms, rho_max, sign, spin, until, dh, gravity,
               roll_decay_time)
        with self._lock:
            if self._closed:
                return
            for m in msgs:
                self._conn.send(m)
            if self._busy:
                self._waiting = job
                return
            self._busy = True
            self._conn.send(job)

    def _read(self):
        while True:
            try:
                msg = self._conn.recv()
            except (EOFError, OSError):
                return
            with self._lock:
                job, self._waiting = self._waiting, None
                if job is not None and not self._closed:
                    self._conn.send(job)
                else:
                    self._busy = False
            kind, key, payload = msg
            try:
                if kind == 'result':
                    self._on_result(key, payload)
                else:
                    self._on_error(key, payload)
            except Exception as e:  # e.g. publishing while the node shuts down
                if not self._closed:
                    self._on_error(key, f'{type(e).__name__}: {e}')

    def close(self, timeout=5.0):
        """Stop the child (and the reader thread)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._conn.send(None)
            except (EOFError, OSError):
                pass
        self._proc.join(timeout)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout)
        self._reader.join(timeout)   # it ends at the end of the pipe
        self._conn.close()
