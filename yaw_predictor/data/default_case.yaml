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
