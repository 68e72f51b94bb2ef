# Case (b): a short, stubby finned vehicle with a large axial inertia ratio
# (Ix/I = 0.1) spinning about 15 Hz, so that the gyroscopic terms take over from the
# aerodynamic ones as it climbs from 22 km out of the dense atmosphere. Disturbed at
# burnout by a pitch rate. Representative numbers, not a real vehicle; no motor (the
# burnt-out mass is all in the rocket's dry mass, RocketPy's EmptyMotor).
name: gyro_spin_15hz
description: >-
  Stubby finned 9.4-inch vehicle, length 1.1 m, Ix/I = 0.10, 4 fins canted 1.4 deg,
  spinning 15 Hz at burnout (12.7 Hz at the end), static margin 0.6-1 calibre;
  pitch-rate disturbance 1.5 rad/s at burnout, Mach 4.4 at 22 km, 45 s of coast to
  about 67 km.
environment:
  gravity: 9.80665
  max_expected_height: 80000.0
rocket:
  radius: 0.12
  mass: 60.0
  inertia: [6.3, 6.3, 0.65]
  center_of_mass_without_motor: 0.62
  power_off_drag: [[0.3, 0.45], [0.8, 0.48], [1.0, 0.65], [1.2, 0.68], [1.5, 0.62],
                   [2.0, 0.55], [3.0, 0.46], [4.0, 0.40], [5.0, 0.37]]
  power_on_drag: 0.45
  coordinate_system_orientation: tail_to_nose
nose:
  length: 0.35
  kind: ogive
  position: 1.1
fins:
  n: 4
  root_chord: 0.30
  tip_chord: 0.15
  span: 0.22
  position: 0.30
  cant_angle: 1.4
burnout:
  altitude: 22000.0
  speed: 1300.0
  gamma_deg: 88.0
  heading_deg: 0.0
  roll_rate: 94.0
  pitch_rate: 1.5
  yaw_rate: 0.0
flight:
  duration_s: 45.0
  max_time_step: 0.01
  rtol: 1.0e-8
