# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Command-line entry points: the yaw-predictor CLI and the demo."""
