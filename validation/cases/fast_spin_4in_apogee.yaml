# Case (c): a small fin-stabilised 4-inch rocket spinning fast (about 10 Hz) from
# canted fins, coasting from 3 km and 80 deg all the way to apogee, where the speed
# falls to ~100 m/s and the path bends over: the regime where the path's curvature
# forces the yaw (docs/curvature.md). Representative numbers, not a real vehicle; no
# motor (the burnt-out mass is the rocket's dry mass).
name: fast_spin_4in_apogee
description: >-
  Slender finned 4-inch rocket, 1.8 m, 10 kg after burnout, Ix/I = 0.008, 4 fins canted
  1.5 deg (about 10 Hz), pitch-rate disturbance 0.8 rad/s at burnout, Mach 2.2 at 3 km,
  80 deg, coasting to apogee.
environment:
  gravity: 9.80665
  max_expected_height: 80000.0
rocket:
  radius: 0.051
  mass: 10.0
  inertia: [2.6, 2.6, 0.02]
  center_of_mass_without_motor: 0.95
  power_off_drag: [[0.1, 0.45], [0.3, 0.42], [0.8, 0.45], [1.0, 0.60], [1.2, 0.62],
                   [1.5, 0.56], [2.0, 0.50], [3.0, 0.40]]
  power_on_drag: 0.40
  coordinate_system_orientation: tail_to_nose
nose:
  length: 0.35
  kind: vonKarman
  position: 1.8
fins:
  n: 4
  root_chord: 0.15
  tip_chord: 0.07
  span: 0.09
  position: 0.17
  cant_angle: 1.5
burnout:
  altitude: 3000.0
  speed: 750.0
  gamma_deg: 80.0
  heading_deg: 0.0
  roll_rate: 60.0
  pitch_rate: 0.8
  yaw_rate: 0.0
flight:
  duration_s: 90.0
  max_time_step: 0.01
  rtol: 1.0e-8
