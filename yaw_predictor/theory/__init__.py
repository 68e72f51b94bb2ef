# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The theory: the physics kernel (kernels.py) and the engines' shared formulas."""
