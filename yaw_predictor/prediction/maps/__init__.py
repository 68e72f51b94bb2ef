# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Parameter maps: grids of cases evaluated by the kernel (numpy and compiled engines)."""
