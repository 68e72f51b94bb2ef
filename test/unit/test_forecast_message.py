# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The ~/forecast layout: the rows of a library Forecast, the dims, and reading them back.

The message class is std_msgs' own (a message package, not rclpy): what the node fills
in and what its readers get.
"""

import dataclasses

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from yaw_predictor.io import forecast_message as FM
from yaw_predictor.prediction.forecast import forecast


@pytest.fixture(scope='module')
def fc(default_case):
    return forecast(default_case.vehicle, default_case.atmosphere,
                    (3.0, 4000.0, 12000.0, 1400.0, 1.3, 15.0),
                    ((1e-3 + 0j, 0j), (2e-3 + 0j, 0j)), until_altitude=30000.0)


def message(rows, stamp_ns):
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride)
                      for label, size, stride in FM.dims(rows.shape, stamp_ns)]
    msg.data = rows.ravel().tolist()
    return msg


def test_the_rows_and_labels_of_a_forecast(fc):
    rows = FM.rows(fc)
    n = len(fc.upper)
    assert rows.shape == (4, n) and n > 10
    np.testing.assert_array_equal(rows, fc.rows())   # the library's own order
    assert FM.dims(rows.shape, 12 * 10**9 + 5) == [
        ('altitude_m,time_to_go_s,yaw_lower_rad,yaw_upper_rad', 4, 4 * n),
        ('points t0=12.000000005', n, n)]
    with_conf = dataclasses.replace(fc, lower_conf=0.5 * fc.lower, upper_conf=2.0 * fc.upper)
    rows6 = FM.rows(with_conf)
    assert rows6.shape == (6, n)
    np.testing.assert_array_equal(rows6[5], 2.0 * fc.upper)
    assert FM.dims(rows6.shape, 0)[0][0] == ('altitude_m,time_to_go_s,yaw_lower_rad,'
                                             'yaw_upper_rad,yaw_lower_conf_rad,'
                                             'yaw_upper_conf_rad')
    with pytest.raises(ValueError, match='4 or 6 rows, not 5'):
        FM.dims((5, n), 0)


def test_a_message_reads_back_as_written(fc):
    with_conf = dataclasses.replace(fc, lower_conf=0.5 * fc.lower, upper_conf=2.0 * fc.upper)
    for f, labels in ((fc, FM.ROWS), (with_conf, FM.ROWS_CONF)):
        rows = FM.rows(f)
        got = FM.parse(message(rows, 1_700_000_123_456_789_012))
        assert got.t0_ns == 1_700_000_123_456_789_012
        assert got.t0 == pytest.approx(1_700_000_123.456789012, abs=1e-6)
        assert tuple(got.rows) == labels
        for label, row in zip(labels, rows):
            np.testing.assert_array_equal(got.rows[label], row)
    np.testing.assert_array_equal(got.rows['time_to_go_s'], fc.path.time - fc.t0)


def test_what_is_not_a_forecast_is_refused(fc):
    msg = message(FM.rows(fc), 10**9)
    msg.data = msg.data[:-1]
    with pytest.raises(ValueError, match='values, not 4 x'):
        FM.parse(msg)
    msg = message(FM.rows(fc), 10**9)
    msg.layout.dim[0].label = 'altitude_m,yaw_upper_rad,time_to_go_s,yaw_lower_rad'
    with pytest.raises(ValueError, match='expected'):
        FM.parse(msg)
    msg.layout.dim = msg.layout.dim[:1]
    with pytest.raises(ValueError, match='not a ~/forecast layout'):
        FM.parse(msg)
