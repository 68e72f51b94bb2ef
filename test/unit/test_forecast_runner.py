# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Forecast jobs and the inline and thread runners, without ROS.

The process runner (a child process) is tested in test/integration/test_forecast_process.py.
"""

from dataclasses import replace
import pickle
import threading

import numpy as np
import pytest
from test_supervisor import DEFAULTS, tick

from yaw_predictor.prediction.forecast import forecast
from yaw_predictor.ros import forecast_runner as R
from yaw_predictor.ros import supervisor as S


@pytest.fixture(scope='module')
def jobs(default_case, make_flight):
    """Return two jobs of the default coast, 2 s apart (different stamps and states)."""
    flight = make_flight(default_case.path, 25.0, t_end=6.0)
    sup = S.Supervisor(dict(DEFAULTS), default_case.vehicle, default_case.atmosphere)
    out = []
    for i in range(100):
        tick(sup, flight, i)
        if i in (49, 99):
            out.append(sup.forecast_job())
    return out


class Outcomes:
    """on_result and on_error recorded with the thread that called them."""

    def __init__(self):
        self.results, self.errors = [], []
        self.done = threading.Event()

    def on_result(self, ns, fc):
        self.results.append((ns, fc, threading.current_thread()))
        self.done.set()

    def on_error(self, ns, text):
        self.errors.append((ns, text, threading.current_thread()))
        self.done.set()


def test_a_job_runs_the_forecast_of_its_snapshot(jobs, default_case):
    job = jobs[0]
    fc = job.run()
    ref = forecast(default_case.vehicle, default_case.atmosphere, job.state, job.arms,
                   job.rho_max, job.spin, job.until_altitude, job.step,
                   branch_sign=job.branch_sign, gravity_damping=job.gravity_damping,
                   roll_decay_time=job.roll_decay_time, path_curvature=job.path_curvature,
                   delta_max=job.delta_max, forced0=job.forced0)
    np.testing.assert_array_equal(fc.upper, ref.upper)
    np.testing.assert_array_equal(fc.path.altitude, ref.path.altitude)
    # What a child process is sent: no models, a small pickle; the child adds its own.
    bare = job.without_models()
    assert bare.vehicle is None and bare.atmosphere is None and bare.stamp_ns == job.stamp_ns
    back = pickle.loads(pickle.dumps(bare))
    assert back == bare and len(pickle.dumps(bare)) < 10_000
    again = back.with_models(default_case.vehicle, default_case.atmosphere).run()
    np.testing.assert_array_equal(again.upper, fc.upper)


def test_inline_runs_in_the_caller_and_reports_value_errors(jobs):
    out = Outcomes()
    runner = R.make_runner('inline', out.on_result, out.on_error)
    assert isinstance(runner, R.InlineRunner) and runner.mode == 'inline' and runner.alive()
    runner.submit(jobs[0])
    (ns, fc, thread), = out.results
    assert ns == jobs[0].stamp_ns and thread is threading.current_thread()
    assert np.all(np.isfinite(fc.rows()))
    bad = replace(jobs[0], spin='decaying', roll_decay_time=-1.0)
    runner.submit(bad)
    (ns, text, _), = out.errors
    assert ns == bad.stamp_ns and 'roll_decay_time must be a positive time' in text
    runner.close()


def test_thread_runs_the_newest_job_on_its_thread(jobs):
    out = Outcomes()
    runner = R.make_runner('thread', out.on_result, out.on_error)
    try:
        assert runner.mode == 'thread' and runner.alive()
        runner.submit(jobs[0])
        assert out.done.wait(30.0)
        (ns, fc, thread), = out.results
        assert ns == jobs[0].stamp_ns and thread is not threading.current_thread()
        np.testing.assert_array_equal(fc.upper, jobs[0].run().upper)
        # Many jobs at once: the one being computed finishes, waiting ones are replaced
        # by the newest; the last submitted is always computed.
        out.done.clear()
        for k in range(20):
            runner.submit(jobs[k % 2])
        runner.submit(jobs[1])
        end = threading.Event()
        for _ in range(300):
            if out.results[-1][0] == jobs[1].stamp_ns and not runner.busy:
                break
            end.wait(0.1)
        assert out.results[-1][0] == jobs[1].stamp_ns
        assert 2 <= len(out.results) <= 1 + 21
        # Any exception of a forecast is reported, and the thread goes on.
        bad = replace(jobs[0], vehicle=None)
        out.done.clear()
        runner.submit(bad)
        assert out.done.wait(30.0)
        (ns, text, thread), = out.errors
        assert ns == bad.stamp_ns and text.startswith('AttributeError: ')
        assert runner.alive()
    finally:
        runner.close()
    assert not runner.alive()


def test_a_failing_result_callback_is_an_error(jobs):
    errors = []
    done = threading.Event()

    def on_result(ns, fc):
        raise RuntimeError('publish failed')

    def on_error(ns, text):
        errors.append(text)
        done.set()

    runner = R.ThreadRunner(on_result, on_error)
    try:
        runner.submit(jobs[0])
        assert done.wait(30.0)
        assert errors == ['RuntimeError: publish failed'] and runner.alive()
    finally:
        runner.close()


def test_modes():
    assert set(R.RUNNERS) == set(R.MODES) == {'thread', 'process', 'inline'}
    with pytest.raises(ValueError, match="forecast_worker: 'gpu' is not one of"):
        R.make_runner('gpu', None, None)
