# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Where the forecast runs: one interface, three implementations (parameter forecast_worker).

No rclpy here. A runner takes ForecastJobs (prediction/job.py) with `submit(job)` and
reports each outcome with the job's stamp: on_result(stamp_ns, Forecast) or
on_error(stamp_ns, text). The forecast is refreshed, not queued: a job submitted while
one is being computed replaces any job still waiting.

- InlineRunner ('inline'): in the caller (the node's forecast timer), holding up the
  inputs behind it; only ValueError and ArithmeticError are reported as on_error,
  anything else propagates to the caller.
- ThreadRunner ('thread', the default): a worker thread. It sleeps WORKER_PAUSE_S
  between the forecast's two compiled stages (which run without the GIL), so that the
  executor thread gets the GIL at once when a message arrives; the interpreter's
  switch interval (5 ms) is left alone, so a callback is never interrupted by it.
- ProcessRunner ('process'): a child process (forecast_worker.serve), sharing no GIL;
  the node pays only the pickling of a job and of its result. Better where a core is
  free; on a 2-core machine with publisher and receiver running, its bursts competed
  for the cores (benchmarks/bench_node_latency.py decided the default).

The thread and process runners call on_result and on_error from their own threads,
and report every exception of a forecast (a failed forecast must not end the node).
"""

import multiprocessing
import threading
import time

from yaw_predictor.ros import forecast_worker

WORKER_PAUSE_S = 50e-6
MODES = ('thread', 'process', 'inline')


def _describe(exc):
    if isinstance(exc, (ValueError, ArithmeticError)):
        return str(exc)
    return f'{type(exc).__name__}: {exc}'


class ForecastRunner:
    """The interface: submit(job), alive(), close(); outcomes to on_result / on_error."""

    mode = None

    def __init__(self, on_result, on_error):
        self.on_result, self.on_error = on_result, on_error

    def submit(self, job):
        """Compute job (now, or later if another one is being computed)."""
        raise NotImplementedError

    def alive(self):
        """Tell whether the runner can still compute (a child process may have died)."""
        return True

    def close(self):
        """Stop the runner (a job being computed may still report)."""


class InlineRunner(ForecastRunner):
    """Compute each job in the caller's thread."""

    mode = 'inline'

    def submit(self, job):
        try:
            fc = job.run()
        except (ValueError, ArithmeticError) as e:
            self.on_error(job.stamp_ns, str(e))
            return
        self.on_result(job.stamp_ns, fc)


class ThreadRunner(ForecastRunner):
    """Compute the newest submitted job on a worker thread (older waiting ones skipped)."""

    mode = 'thread'

    def __init__(self, on_result, on_error):
        super().__init__(on_result, on_error)
        self._cv = threading.Condition()
        self._job = None
        self._stopping = False
        self.busy = False
        self._thread = threading.Thread(target=self._serve, name='yaw_predictor_forecast',
                                        daemon=True)
        self._thread.start()

    def submit(self, job):
        with self._cv:
            self._job = job
            self._cv.notify()

    def alive(self):
        return self._thread.is_alive()

    def close(self, timeout=5.0):
        with self._cv:
            self._stopping = True
            self._cv.notify()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=timeout)

    def _serve(self):
        while True:
            with self._cv:
                while self._job is None and not self._stopping:
                    self._cv.wait()
                if self._stopping:
                    return
                job, self._job = self._job, None
                self.busy = True
            try:
                fc = job.run(pause=_worker_pause)
            except Exception as e:  # noqa: B902 - a failed forecast must not end the thread
                self._report(self.on_error, job.stamp_ns, _describe(e))
            else:
                self._report(self.on_result, job.stamp_ns, fc)
            finally:
                self.busy = False

    def _report(self, callback, stamp_ns, payload):
        try:
            callback(stamp_ns, payload)
        except Exception as e:  # noqa: B902 - e.g. publishing while the node shuts down
            if callback is self.on_result and not self._stopping:
                self.on_error(stamp_ns, _describe(e))


def _worker_pause():
    time.sleep(WORKER_PAUSE_S)


class ProcessRunner(ForecastRunner):
    """
    Compute jobs in a child process; outcomes come back on a reader thread.

    Only one job is in flight. The vehicle and the atmosphere (as its mapping: the
    us76 table pickles to megabytes) are sent only when they change.
    """

    mode = 'process'

    def __init__(self, on_result, on_error):
        super().__init__(on_result, on_error)
        ctx = multiprocessing.get_context('spawn')
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=forecast_worker.serve, args=(child,), daemon=True,
                                 name='yaw_predictor_forecast')
        self._proc.start()
        child.close()
        self._lock = threading.Lock()
        self._busy = False
        self._waiting = None
        self._sent_vehicle = self._sent_atmosphere = None
        self._closed = False
        self._reader = threading.Thread(target=self._read, daemon=True,
                                        name='yaw_predictor_forecast_reader')
        self._reader.start()

    @property
    def pid(self):
        return self._proc.pid

    def alive(self):
        return self._proc.is_alive()

    def submit(self, job):
        msgs = []
        if self._sent_vehicle is not job.vehicle:
            msgs.append(('vehicle', job.vehicle))
            self._sent_vehicle = job.vehicle
        if self._sent_atmosphere != job.atmosphere_mapping:
            msgs.append(('atmosphere', job.atmosphere_mapping))
            self._sent_atmosphere = job.atmosphere_mapping
        msg = ('job', job.without_models())
        with self._lock:
            if self._closed:
                return
            for m in msgs:
                self._conn.send(m)
            if self._busy:
                self._waiting = msg
                return
            self._busy = True
            self._conn.send(msg)

    def _read(self):
        while True:
            try:
                kind, stamp_ns, payload = self._conn.recv()
            except (EOFError, OSError):
                return
            with self._lock:
                msg, self._waiting = self._waiting, None
                if msg is not None and not self._closed:
                    self._conn.send(msg)
                else:
                    self._busy = False
            try:
                (self.on_result if kind == 'result' else self.on_error)(stamp_ns, payload)
            except Exception as e:  # noqa: B902 - e.g. publishing while the node shuts down
                if not self._closed:
                    self.on_error(stamp_ns, _describe(e))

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


RUNNERS = {r.mode: r for r in (ThreadRunner, ProcessRunner, InlineRunner)}


def make_runner(mode, on_result, on_error):
    """Return the runner of a forecast_worker value ('thread', 'process' or 'inline')."""
    if mode not in RUNNERS:
        raise ValueError(f'forecast_worker: {mode!r} is not one of {", ".join(MODES)}')
    return RUNNERS[mode](on_result, on_error)
