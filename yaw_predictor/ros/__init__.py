# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS 2 layer: the predictor node, the simulator node, live replay.

Which modules import rclpy (directly, or through io/messages.py):
- rclpy adapters: predictor_node.py (the node; thin: ROS entities, conversion,
  taps), params.py (declaration with rcl_interfaces descriptors, validation),
  recording_tap.py, simulator_node.py, live_replay.py.
- rclpy-free, each tested without ROS in test/unit: supervisor.py (fusion, the
  time-jump restart, bookkeeping, the per-update outputs), diagnostics.py (the
  /diagnostics rules as plain data), forecast_runner.py (thread, process and inline
  runners of one interface; they run prediction/job.py's ForecastJob),
  forecast_worker.py (the forecast process's side). They import nothing of this list's
  first group.
"""
