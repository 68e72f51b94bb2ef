# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Figures for people (matplotlib, imported lazily)."""
