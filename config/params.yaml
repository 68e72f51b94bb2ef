# Parameters of yaw_predictor_node with their defaults (ROS 2 params-file format):
#   ros2 run yaw_predictor yaw_predictor_node --ros-args --params-file config/params.yaml
# Every one is declared with a description and range (ros2 param describe), validated
# when set, and applied live. test/test_node.py checks this file against the node.
yaw_predictor_node:
  ros__parameters:
    # Vehicle YAML file; '' = the embedded representative 9-inch sounding rocket.
    vehicle_file: ''
    # us76 (US Standard 1976, extended to 1000 km) or exponential (the paper's Eq. 5).
    atmosphere: us76
    rho0: 1.225                 # kg/m^3, exponential model only
    scale_height: 6700.0        # m, exponential model only
    speed_of_sound: 300.0       # m/s, exponential model only
    # Initial disturbance at the first sample: total yaw (on alpha), deg ...
    initial_yaw_deg: 2.0
    # ... split into nutation arm f and precession arm 1 - f (in phase);
    # negative: zero initial yaw rate instead (the case-file convention).
    initial_nutation_fraction: -1.0
    yaw_fit_window: 0.5         # s of yaw_measured used for each least-squares re-fit
    # Without yaw_measured: fit to the Imu of roll_rate (roll_rate_msg_type
    # sensor_msgs/msg/Imu): both | rates | accelerations | off (docs/theory.md).
    imu_fit: both
    imu_fit_window: 2.0         # s, the sliding window (a few nutation cycles)
    imu_fit_precision: 0.02     # relative 1-sigma of the upper bound a new fit must reach
    imu_gyro_noise_density: 1.0e-4    # rad/s/sqrt(Hz), tactical-grade MEMS
    imu_accel_noise_density: 1.0e-3   # m/s^2/sqrt(Hz)
    imu_gyro_bias_sigma: 1.0e-3       # rad/s, prior of the fitted transverse gyro bias
    imu_accel_bias_sigma: 0.05        # m/s^2
    imu_gyro_range: 200.0       # rad/s: readings at or beyond are saturated
    imu_accel_range: 400.0      # m/s^2
    record_path: ''             # MCAP recording; '' = none
    stale_timeout: 0.5          # s
    input_period: 0.005         # s between takes of all queued inputs; 0 = a callback each
    input_queue_depth: 2000     # messages kept per input while the node is held up
    update_rate: 0.0            # Hz; 0 = an update per sample, outputs once an input batch
    forecast_rate: 10.0         # Hz; 0 = no forecast
    forecast_spin: constant_p_over_v   # or constant_p, or decaying
    forecast_roll_decay_time: 30.0     # s, with forecast_spin decaying
    forecast_until_altitude: 120000.0  # m (or apogee)
    forecast_step: 1000.0       # m of altitude per forecast RK4 step
    forecast_worker: thread     # thread | process | inline: where the forecast runs
    derivative_spacing: 50.0    # m of path averaged before differencing
    min_speed: 10.0             # m/s
    # Plausibility gates: samples outside these are refused, counted, named on /diagnostics.
    min_altitude: -1000.0       # m
    max_altitude: 1000000.0     # m
    max_speed: 12000.0          # m/s
    max_roll_rate: 1000.0       # rad/s, |p|
    max_acceleration: 500.0     # m/s^2, |dv/dt| between velocity samples
    max_roll_acceleration: 500.0  # rad/s^2, |dp/dt| between roll-rate samples
    gate_slack: 0.5             # s added to dt in those rate limits (noise, stamp jitter)
    yaw_limit_deg: 0.0          # ERROR when the forecast peak exceeds this; 0 = off
    gravity_damping: true       # -g sin(gamma)/V^2 in Eq. 3's damping (false: the paper's)
    path_curvature: true        # the forced response to the path's curvature (false: free motion)
    bound_confidence: 0.95      # p of ~/yaw_bounds_confidence (docs/confidence.md)
    model_error: 0.005          # the model's relative 1-sigma against 6-DOF coasts
    delta_warn: 0.1             # WARN above this max WKB error |delta|
    resonance_band: 0.2         # WARN when |p / omega_pitch - 1| is below this
    diagnostic_period: 1.0      # s
    frame_id: base_link
    altitude_msg_type: std_msgs/msg/Float64            # | sensor_msgs/msg/NavSatFix | geometry_msgs/msg/PointStamped
    velocity_msg_type: geometry_msgs/msg/Vector3Stamped  # | geometry_msgs/msg/TwistStamped
    roll_rate_msg_type: std_msgs/msg/Float64           # | sensor_msgs/msg/Imu
