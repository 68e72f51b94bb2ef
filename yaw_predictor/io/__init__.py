# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Data in and out: the message-type table, flight decoding, MCAP and rosbag2 files."""
