# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The engines built on the theory: batch, streaming, forecast, input fusion, maps."""
