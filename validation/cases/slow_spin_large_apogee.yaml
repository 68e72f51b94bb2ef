# Case (d): a large fin-stabilised stage (0.45 m, 7 m, 900 kg after burnout) spinning
# slowly (about 0.5 Hz), coasting from 15 km at 75 deg over its apogee near 55 km,
# where the speed falls to ~250 m/s: slow spin, so gravity's damping term outgrows the
# gyroscopic one high up and the motion stops being oscillatory (Re u^2 < 0, the
# flagged regime of docs/curvature.md). Representative numbers, not a real vehicle; no
# motor (the burnt-out mass is the rocket's dry mass).
name: slow_spin_large_apogee
description: >-
  Large finned stage, 0.45 m x 7 m, 900 kg after burnout, Ix/I = 0.006, 4 fins canted
  0.05 deg (about 0.5 Hz), pitch-rate disturbance 0.3 rad/s at burnout, Mach 3.4 at
  15 km, 75 deg, coasting over apogee.
environment:
  gravity: 9.80665
  max_expected_height: 80000.0
rocket:
  radius: 0.225
  mass: 900.0
  inertia: [3700.0, 3700.0, 23.0]
  center_of_mass_without_motor: 3.2
  power_off_drag: [[0.1, 0.40], [0.3, 0.38], [0.8, 0.40], [1.0, 0.55], [1.2, 0.58],
                   [1.5, 0.52], [2.0, 0.46], [3.0, 0.37], [4.0, 0.33]]
  power_on_drag: 0.35
  coordinate_system_orientation: tail_to_nose
nose:
  length: 1.2
  kind: vonKarman
  position: 7.0
fins:
  n: 4
  root_chord: 0.9
  tip_chord: 0.4
  span: 0.5
  position: 0.95
  cant_angle: 0.05
burnout:
  altitude: 15000.0
  speed: 1000.0
  gamma_deg: 75.0
  heading_deg: 0.0
  roll_rate: 3.0
  pitch_rate: 0.3
  yaw_rate: 0.0
flight:
  duration_s: 110.0
  max_time_step: 0.01
  rtol: 1.0e-8
