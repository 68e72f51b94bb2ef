# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The forecast in a child process (forecast_runner.ProcessRunner), without ROS.

The same jobs as the inline runner, the same forecasts; the models are sent once and
again when they change; a dead child is seen by alive().
"""

from dataclasses import replace
from pathlib import Path
import sys
import threading

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'unit'))
from test_supervisor import DEFAULTS, tick  # noqa: E402

from yaw_predictor.environment.atmosphere import atmosphere_from_mapping  # noqa: E402
from yaw_predictor.ros import forecast_runner as R  # noqa: E402
from yaw_predictor.ros import supervisor as S  # noqa: E402


@pytest.fixture(scope='module')
def job(default_case, make_flight):
    flight = make_flight(default_case.path, 25.0, t_end=3.0)
    sup = S.Supervisor(dict(DEFAULTS), default_case.vehicle, default_case.atmosphere)
    for i in range(60):
        tick(sup, flight, i)
    return sup.forecast_job()


class Outcomes:
    def __init__(self):
        self.items = []
        self.cv = threading.Condition()

    def on_result(self, ns, fc):
        with self.cv:
            self.items.append(('result', ns, fc))
            self.cv.notify_all()

    def on_error(self, ns, text):
        with self.cv:
            self.items.append(('error', ns, text))
            self.cv.notify_all()

    def wait(self, n, timeout=60.0):
        with self.cv:
            assert self.cv.wait_for(lambda: len(self.items) >= n, timeout), self.items
        return self.items[n - 1]


def test_the_process_computes_what_inline_does(job):
    out = Outcomes()
    runner = R.make_runner('process', out.on_result, out.on_error)
    try:
        assert runner.mode == 'process' and runner.alive() and runner.pid > 0
        runner.submit(job)
        kind, ns, fc = out.wait(1)
        assert kind == 'result' and ns == job.stamp_ns
        ref = job.run()
        np.testing.assert_array_equal(fc.upper, ref.upper)
        np.testing.assert_array_equal(fc.path.time, ref.path.time)
        # Another atmosphere: sent to the child with the job, used there.
        mapping = {'model': 'exponential', 'rho0': 1.225, 'scale_height': 6700.0,
                   'speed_of_sound': 300.0}
        other = replace(job, atmosphere=atmosphere_from_mapping(mapping),
                        atmosphere_mapping=mapping, stamp_ns=job.stamp_ns + 1)
        runner.submit(other)
        kind, ns, fc2 = out.wait(2)
        assert kind == 'result' and ns == other.stamp_ns
        np.testing.assert_array_equal(fc2.upper, other.run().upper)
        assert not np.array_equal(fc2.upper, fc.upper)
        # A failing job is reported with its stamp; the child goes on.
        runner.submit(replace(job, spin='decaying', roll_decay_time=-1.0, stamp_ns=7))
        kind, ns, text = out.wait(3)
        assert (kind, ns) == ('error', 7) and text.startswith('ValueError: ')
        assert runner.alive()
    finally:
        runner.close()
    assert not runner.alive()
    runner.submit(job)   # after close: ignored
