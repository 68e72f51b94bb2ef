# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The ROS 2 layer: yaw_predictor_node (rclpy); the physics lives in yaw_predictor.physics."""
