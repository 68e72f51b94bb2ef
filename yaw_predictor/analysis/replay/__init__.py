# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Offline replay of recorded flights: re-prediction, metrics, reports."""
