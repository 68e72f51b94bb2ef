# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Validation against an independent 6-DOF simulator (RocketPy, an optional extra).

- frames: attitude quaternions to the complex yaw in a non-rolling frame (pure numpy).
- rocketpy_io: a RocketPy Rocket to a vehicle mapping, a RocketPy Flight to a
  SimulatedFlight with the node's input topics (takes RocketPy objects, imports none).
- cases: RocketPy coast cases from YAML (imports RocketPy inside its functions).
- compare: Stone's WKB theory fitted to and scored against any flown yaw history.
- from_vehicle: a RocketPy coast of a case built from its vehicle file (the truth of
  `yaw-predictor simulate --truth rocketpy`; imports RocketPy inside its functions).

Importing this package never imports RocketPy.
"""
