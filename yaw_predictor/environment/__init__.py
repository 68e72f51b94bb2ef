# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The air the coast flies through: standard and tabulated atmospheres (pure numpy)."""
