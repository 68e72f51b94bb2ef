# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The one exception type for bad user input (vehicle files, case files, parameters)."""


class InputError(ValueError):
    """A user-supplied value is wrong; the message names the key and the problem."""
