# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Input fusion: what counts as an out-of-order stamp."""

import numpy as np
import pytest
from yaw_predictor.prediction.fusion import InputFusion


def test_equal_receive_stamps_replace_the_value():
    """Two Float64 readings received within one /clock tick share a stamp: both valid."""
    f = InputFusion()
    assert f.offer('roll_rate', 1.0, 18.0, same_stamp_ok=True) is None
    assert f.offer('roll_rate', 1.0, 17.5, same_stamp_ok=True) is None
    assert f.latest['roll_rate'] == (1.0, 17.5)
    assert not f.rejected
    # Earlier than the previous one is still out of order.
    assert 'out-of-order' in f.offer('roll_rate', 0.99, 17.0, same_stamp_ok=True)


def test_equal_header_stamps_are_refused():
    """A stamped sensor repeating its stamp sent a duplicate: refused and counted."""
    f = InputFusion()
    assert f.offer('velocity', 1.0, (0.0, 10.0, 900.0)) is None
    reason = f.offer('velocity', 1.0, (0.0, 10.0, 901.0))
    assert 'out-of-order' in reason
    assert f.rejected[('velocity', 'out-of-order')] == 1
    assert f.latest['velocity'][1] == (0.0, 10.0, 900.0)


# -- plausibility gates -----------------------------------------------------------------

def _seeded(f, t=10.0):
    """Feed one good sample of each input at t (a coast at 30 km, 1 km/s, 18 rad/s)."""
    assert f.offer('altitude', t, 30000.0) is None
    assert f.offer('velocity', t, (100.0, 200.0, 950.0)) is None
    assert f.offer('roll_rate', t, 18.0) is None


@pytest.mark.parametrize('topic, value, key', [
    ('velocity', (0.0, 0.0, 1e8), 'speed-range'),
    ('velocity', (1e12, 0.0, 1e12), 'speed-range'),
    ('velocity', (1e200, 1e200, 1e200), 'speed-range'),   # its square overflows
    ('altitude', -5000.0, 'altitude-range'),
    ('altitude', 2.0e6, 'altitude-range'),
    ('roll_rate', 1e6, 'roll-rate-range'),
    ('roll_rate', -1e6, 'roll-rate-range'),
])
def test_out_of_range_samples_are_refused_named_and_leave_the_state(topic, value, key):
    f = InputFusion()
    _seeded(f)
    before = dict(f.latest)
    reason = f.offer(topic, 10.01, value)
    assert reason is not None and reason.startswith(topic + ': ')
    assert f.rejected == {(topic, key): 1}
    assert f.latest == before
    # The next good sample is judged against the last good one: accepted.
    good = before[topic][1]
    assert f.offer(topic, 10.02, good) is None


@pytest.mark.parametrize('topic, good, bad, key', [
    ('velocity', (100.0, 200.0, 960.0), (100.0, 200.0, 3000.0), 'acceleration'),
    ('altitude', 30010.0, 45000.0, 'altitude-rate'),
    ('roll_rate', 18.1, 400.0, 'roll-acceleration'),
])
def test_rate_of_change_gates_refuse_a_jump_and_follow_a_real_step(topic, good, bad, key):
    """A lone jump is refused; REANCHOR_COUNT consistent samples are a real step."""
    f = InputFusion()
    _seeded(f)
    reason = f.offer(topic, 10.01, bad)
    assert reason is not None and 'changed by' in reason and 'gate_slack' in reason
    assert f.rejected == {(topic, key): 1}
    assert f.offer(topic, 10.02, good) is None   # back to the good track
    # A sustained step (each sample consistent with the one before): refused until
    # REANCHOR_COUNT of them agree, then followed.
    n = InputFusion.REANCHOR_COUNT
    results = [f.offer(topic, 10.03 + 0.01 * j, bad) for j in range(n)]
    assert all(r is not None for r in results[:-1]) and results[-1] is None
    assert f.latest[topic][1] == bad and f.reanchored[topic] == 1
    assert f.rejected[(topic, key)] == n


def test_a_real_coast_with_noise_and_receive_time_jitter_passes_every_gate(default_flight):
    """The default coast, burnout to apogee, with sensor noise and late receive stamps."""
    f = InputFusion()
    rng = np.random.default_rng(7)
    fl = default_flight   # 100 Hz
    last_h = -np.inf
    for i in range(len(fl)):
        t, h, vx, vy, vz, p = fl.sample(i)
        v = np.array([vx, vy, vz]) + rng.normal(0.0, 2.0, 3)
        assert f.offer('velocity', t, tuple(v)) is None, i
        assert f.offer('roll_rate', t, p + rng.normal(0.0, 0.5)) is None, i
        if i % 5 == 0:
            # Float64 altitude at 20 Hz, stamped on receipt 0 to 250 ms late (what a
            # 5x live replay showed); a late one can be followed by a prompt one.
            th = max(t + rng.uniform(0.0, 0.25), last_h + 1e-3)
            last_h = th
            assert f.offer('altitude', th, h + rng.normal(0.0, 20.0),
                           same_stamp_ok=True) is None, i
    assert not f.rejected
    assert f.accepted['velocity'] == len(fl)
