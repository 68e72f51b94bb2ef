# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""rosbag2 conventions: message definitions, type hashes, offered QoS profiles."""
