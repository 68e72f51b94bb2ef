# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The public API: `from yaw_predictor import load_case, predict` whatever was imported first."""

import yaw_predictor
from yaw_predictor.prediction import batch, forecast, streaming  # noqa: F401 (import first)


def test_predict_is_the_function_after_every_subpackage_is_imported(default_case):
    # A subpackage named like the function would replace it on the package once imported.
    from yaw_predictor import default_case as embedded, load_case, predict
    assert callable(predict) and callable(load_case)
    cols = predict(embedded())
    assert cols['yaw_upper_rad'].shape == cols['s_m'].shape
    assert cols.summary['peak_upper_rad'] > 0.0
    assert yaw_predictor.predict is predict
