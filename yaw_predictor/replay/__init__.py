# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Replay of recorded flights: offline re-prediction, metrics, reports, live playback."""
