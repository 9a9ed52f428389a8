# nav_correction_node parameters (ROS 2 parameter-file shape). Every key is shown with its default
# and unit; unknown keys are refused at start with the key named, as are out-of-range values.
# Use: nav_correction_node --ros-args --params-file config/nav_correction_node.yaml [-p key:=value]
# Keys also accept a namespaced node section (/ns/nav_correction_node:) or the wildcard /**.
nav_correction_node:
  ros__parameters:
    use_sim_time: false          # follow /clock (rosgraph_msgs/Clock) instead of the system clock
    qos_depth: 10                # keep-last depth of every endpoint; all reliable + volatile (1..10000)
    frame_id: map                # header frame of /nav/corrected and /nav/odometry (REP-105 ENU)
    child_frame_id: base_link    # /nav/odometry twist frame (body)
    diagnostics_period_s: 1.0    # /diagnostics period, s (wall clock)
    sensor_timeout_s: 2.0        # an input silent this long is reported stale, s (node clock)
    use_gnss_fix: false          # subscribe /gnss/fix and fuse it (position fixes correct dlat/dlon); sets filter.use_gnss_fix
    time_jump_reset_s: 10.0      # INS stamp this far behind the estimator's time = source restarted: start over, s (0 = never)
    filter:                      # the estimation pipeline, shared with `navc replay`
      estimator: kalman          # kalman | jazwinski | bank   (switchable at run time, see docs/ros.md)
      window: 50                 # Jazwinski innovation window, samples (>= 1; Jazwinski uses max(window, 50) for q̂ memory)
      overload_window: null      # or {n_min: 3, n_max: 50, shape: {kind: switch, on_excess: 0.5, off_excess: 0.3}, hold_s: 120, filter_tau_s: 2, gravity_mps2: 9.81}
      discretisation: taylor4    # first_order | taylor4 | exact  (Φ = e^(A·dt))
      lateness_s: 0.2            # re-ordering window by header stamp, s; older inputs are counted late and dropped
      aid_timeout_s: 2.0         # an aid older than this (by stamp) no longer sets the mode, s
      use_gnss: true             # use /gnss/velocity updates
      use_diss: true             # use /doppler/velocity updates
      use_gnss_fix: false        # set by the node's use_gnss_fix (setting it alone is refused)
      observability_window_s: 10.0   # fading time constant of the live observability degree in ErrorEstimate, s (0 = off)
      freeze_below_degree: 0.0   # leave states with a live degree below this out of the update (0..1; 0 = off)
      diss_scale_factor_std: 1.0e-3  # DISS ground-speed scale-factor 1σ (not a state: added to the along-track noise as (σ·V)^2)
      predict_period_s: 1.0      # INS-only: propagate the estimate this often, s
      accel_noise_std_mps2: 0.002    # process noise: accelerometer white noise, m/s^2
      drift_std_rps: 1.7e-7          # process noise: gyro Markov drift, rad/s
      drift_markov_per_s: 1.6667e-4  # gyro drift Markov rate (1/correlation time), 1/s
      initial_velocity_std_mps: 1.0  # prior 1σ of the velocity errors, m/s
      initial_tilt_std_rad: 3.0e-4   # prior 1σ of the tilts α, β, rad
      initial_azimuth_std_rad: 2.0e-3  # prior 1σ of the azimuth error ψ, rad
      initial_drift_std_rps: 3.0e-7  # prior 1σ of the gyro drifts, rad/s
      initial_position_std_rad: 1.0e-6 # prior 1σ of the latitude/longitude errors, rad
