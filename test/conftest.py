# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Shared test set-up: DDS kept on this machine, one ROS domain per test session.

ROS_DOMAIN_ID comes from ros_domain.allocate(): an id (1..101) locked for the whole
session, so that test runs in parallel (CI jobs, several developers on one machine)
never see each other's topics; subprocesses started by tests inherit it.
Also fixtures for flights sampled in time, as a sensor would deliver them.
"""

import math
import os

import numpy as np
import pytest
from ros_domain import allocate

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# Held until this process exits: no other session on the machine takes the same id.
ROS_DOMAIN = allocate()
os.environ['ROS_DOMAIN_ID'] = str(ROS_DOMAIN.id)

HEADING_DEG = 30.0   # direction of the horizontal velocity (from east towards north)


class Flight:
    """A path sampled at fixed time steps: arrays t, altitude, vx, vy, vz, roll_rate."""

    def __init__(self, path, rate_hz, t_end=None):
        s = np.linspace(0.0, path.s_end, 400001)
        st = path.state(s)
        t_last = float(st.time[-1]) if t_end is None else min(t_end, float(st.time[-1]))
        self.t = np.arange(0.0, t_last, 1.0 / rate_hz)
        ss = path.state(np.interp(self.t, st.time, s))
        horizontal = ss.speed * np.cos(ss.gamma)
        self.s = ss.s
        self.altitude = ss.altitude
        self.vx = horizontal * math.cos(math.radians(HEADING_DEG))
        self.vy = horizontal * math.sin(math.radians(HEADING_DEG))
        self.vz = ss.speed * np.sin(ss.gamma)
        self.roll_rate = ss.roll_rate
        self.speed, self.gamma = ss.speed, ss.gamma

    def __len__(self):
        return len(self.t)

    def sample(self, i):
        """Return (t, altitude, vx, vy, vz, roll_rate) of sample i as floats."""
        return (float(self.t[i]), float(self.altitude[i]), float(self.vx[i]),
                float(self.vy[i]), float(self.vz[i]), float(self.roll_rate[i]))


@pytest.fixture(scope='session')
def default_case():
    """Return the embedded default case with the paper's Eq. 3 (gravity_damping false)."""
    from yaw_predictor.flight.case import default_case_path, load_case
    case = load_case(default_case_path())
    case.gravity_damping = False   # the engines' reference tests are of the paper's Eq. 3
    return case


@pytest.fixture(scope='session')
def default_batch(default_case):
    """Return predict() of the embedded default case: (columns, summary)."""
    from yaw_predictor.prediction.batch import predict
    return predict(default_case)


@pytest.fixture(scope='session')
def default_flight(default_case):
    """Return the default coast sampled at 100 Hz."""
    return Flight(default_case.path, 100.0)


@pytest.fixture(scope='session')
def make_flight():
    """Return the Flight class; arguments: path, rate_hz, t_end=None."""
    return Flight
