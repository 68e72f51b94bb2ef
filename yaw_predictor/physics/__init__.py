# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Stone's linear theory of the yaw of an ascending vehicle, as a pure numpy/scipy library.

Nothing in this package imports rclpy: it is usable from plain Python and notebooks.
Units are SI and radians throughout.
"""
