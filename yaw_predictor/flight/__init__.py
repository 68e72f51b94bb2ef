# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""What flies and where: vehicle, case files, the coast trajectory, simulated flights."""
