# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Turning flown or recorded flights into answers: replay, metrics, identify, 6-DOF."""
