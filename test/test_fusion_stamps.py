# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Input fusion: what counts as an out-of-order stamp."""

from yaw_predictor.physics.fusion import InputFusion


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
