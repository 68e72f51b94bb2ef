# Case (a): a fin-stabilised 6-inch sounding-rocket stage spinning 4-5 Hz from canted
# fins, disturbed at burnout by a pitch rate (tip-off), coasting from 12 km to 61 km.
# Representative numbers chosen for this validation, not a real vehicle. A burnt-out
# GenericMotor is attached so that the converter's "motor after burnout" path is used.
name: fin_spin_4hz
description: >-
  Fin-stabilised 6-inch rocket, 3 m, 90 kg after burnout, 4 fins canted 0.5 deg
  (4-5 Hz), static margin 3.3-5 calibres, Ix/I = 0.004; pitch-rate disturbance
  1.2 rad/s at burnout, Mach 4.7 at 12 km, 45 s of coast to about 61 km.
environment:
  gravity: 9.80665
  max_expected_height: 80000.0
rocket:
  radius: 0.078
  mass: 70.0
  inertia: [55.0, 55.0, 0.22]
  center_of_mass_without_motor: 1.7
  power_off_drag: [[0.3, 0.42], [0.8, 0.45], [1.0, 0.60], [1.2, 0.62], [1.5, 0.56],
                   [2.0, 0.50], [3.0, 0.40], [4.0, 0.35], [5.0, 0.32]]
  power_on_drag: 0.40
  coordinate_system_orientation: tail_to_nose
motor:
  position: 0.0
  thrust_source: 4000.0
  burn_time: 5.0
  chamber_radius: 0.07
  chamber_height: 1.2
  chamber_position: 0.8
  propellant_initial_mass: 25.0
  nozzle_radius: 0.04
  dry_mass: 20.0
  center_of_dry_mass_position: 0.8
  dry_inertia: [4.0, 4.0, 0.06]
  nozzle_position: 0.0
nose:
  length: 0.6
  kind: vonKarman
  position: 3.0
fins:
  n: 4
  root_chord: 0.30
  tip_chord: 0.12
  span: 0.16
  position: 0.32
  cant_angle: 0.5
burnout:
  altitude: 12000.0
  speed: 1400.0
  gamma_deg: 87.0
  heading_deg: 0.0
  roll_rate: 25.0
  pitch_rate: 1.2
  yaw_rate: 0.0
flight:
  duration_s: 45.0
  max_time_step: 0.01
  rtol: 1.0e-8
