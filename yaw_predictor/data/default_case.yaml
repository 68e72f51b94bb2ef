# The embedded default case of `yaw-predictor predict`: a REPRESENTATIVE 9-inch
# sounding-rocket stage coasting from burnout out of the atmosphere (not flight data).
vehicle: sounding_rocket_9in.yaml
atmosphere:
  model: us76
trajectory:
  model: ballistic
  altitude0: 8000.0          # m, burnout
  speed0: 1500.0             # m/s at burnout (Mach ~4.9)
  gamma0_deg: 82.0           # flight-path angle above the horizontal
  roll_rate0: 18.85          # rad/s (3 Hz) at burnout, from canted fins
  spin: constant_p_over_v    # canted fins: p/V held (Eq. 2)
initial_yaw:                 # tip-off / burnout disturbance
  alpha_deg: 2.0
  beta_deg: 0.0
  alpha_rate_deg_s: 0.0
  beta_rate_deg_s: 0.0
output:
  until_altitude: 120000.0   # m, or apogee if that comes first
  points: 2000
# `yaw-predictor dispersion`: representative 1-sigma uncertainties (docs/dispersion.md),
# keyed by the dotted path of the value each one perturbs.
dispersion:
  vehicle.aero.CN_alpha: {normal: {rel: 0.10}}        # a Mach table: scaled as a whole
  vehicle.aero.CM_alpha: {normal: {rel: 0.10}}
  vehicle.aero.CMq_plus_CMalphadot: {normal: {rel: 0.20}}
  vehicle.aero.CD: {normal: {rel: 0.10}}
  vehicle.mass: {normal: 2.0}                         # kg
  vehicle.axial_inertia: {normal: {rel: 0.05}}
  vehicle.transverse_inertia: {normal: {rel: 0.05}}
  trajectory.altitude0: {normal: 200.0}               # m, burnout
  trajectory.speed0: {normal: 15.0}                   # m/s
  trajectory.gamma0_deg: {normal: 0.5}
  trajectory.roll_rate0: {uniform: [15.0, 22.0]}      # rad/s
  initial_yaw.alpha_deg: {normal: 0.5}
  initial_yaw.beta_deg: {normal: 0.5}
  altitudes_m: [20000.0, 40000.0, 60000.0]            # where the yaw is reported
