# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The ROS 2 layer (rclpy): the predictor node, the simulator node, live replay."""
