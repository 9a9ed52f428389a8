# nav_correction_node parameters (ROS 2 parameter-file shape). Every key is shown with its default
# and unit; unknown keys are refused at start with the key named, as are out-of-range values.
# Use: nav_correction_node --ros-args --params-file config/nav_correction_node.yaml [-p key:=value]
# Offline, read by the same code: navc replay --log L --params config/nav_correction_node.yaml [-p key:=value] --out O
# Keys also accept a namespaced node section (/ns/nav_correction_node:) or the wildcard /**.
nav_correction_node:
  ros__parameters:
    use_sim_time: false          # follow /clock (rosgraph_msgs/Clock) instead of the system clock
    qos_depth: 1000              # keep-last depth of every endpoint, samples (1..10000); RustDDS keeps max(64, depth) unread samples
                                 # per reader, so this is how long the node may stall without losing input (0.5 s at 2 kHz)
    # qos_overrides:             # per-topic QoS, the ROS 2 way (none by default; read-only while running), by the topic's final name:
    #   /ins/solution:           #   qos_overrides.<topic>.<subscription|publisher>.<policy>, also as -p qos_overrides./ins/solution.subscription.depth:=100
    #     subscription:          # defaults: a sensor input has a reliable reader + a best-effort companion for sensor-data publishers
    #       reliability: reliable  # (setting reliability removes the companion); /clock best_effort; the rest reliable; all volatile,
    #                            # keep_last qos_depth. reliability: reliable | best_effort | system_default
    #       durability: volatile # volatile | transient_local | system_default
    #       history: keep_last   # keep_last | keep_all | system_default
    #       depth: 1000          # keep-last depth, samples (1..10000)
    #   /nav/corrected:
    #     publisher: {durability: transient_local}   # e.g. for a late-joining transient-local subscriber
    frame_id: map                # header frame of /nav/corrected, /nav/odometry, /nav/error_estimate (REP-105 ENU about the first fix)
    child_frame_id: base_link    # /nav/odometry's child (its twist) and /nav/fix's header frame (body)
    publish_tf: true             # publish the pose on /tf (tf2_msgs/TFMessage; reliable, volatile, keep_last 100 as tf2_ros); read-only while running
    tf_rate_hz: 0.0              # most transforms per second on /tf, Hz of stamps; 0 = every corrected INS sample (>= 0)
    map_frame: map               # /tf's world-fixed frame (REP-105 map): the same ENU frame as /nav/odometry's pose
    odom_frame: ''               # '' = /tf carries map_frame -> base_link_frame (= /nav/odometry's pose); set (e.g. odom):
                                 # map_frame -> odom_frame (the corrections) + odom_frame -> base_link_frame (corrected velocity integrated: no jumps)
    base_link_frame: base_link   # /tf's body frame; keep frame_id = map_frame and child_frame_id = base_link_frame (the defaults) so /tf and /nav/odometry agree
    diagnostics_period_s: 1.0    # /diagnostics period, s (wall clock)
    sensor_timeout_s: 2.0        # an input silent this long is reported stale, s (node clock)
    publisher_timeout_s: 0.5     # two publishers on one input topic: follow the first, ignore the others (counted, WARN);
                                 # follow another only after the followed one is silent this long, s (wall clock)
    autostart: true              # managed lifecycle (REP-2006): configure → activate at start; false = start unconfigured, driven by
                                 # ~/change_state (lifecycle_msgs); read-only while running (docs/ros.md, "Lifecycle")
    filter:                      # the estimation pipeline, shared with `navc replay` (src/fusion/config.rs)
      estimator: kalman          # kalman | adaptive | jazwinski | bank  (switchable at run time, see docs/ros.md); parameters below
      kalman:
        q_scale: 1.0             # multiplies the configured Q (accel/drift noise below)
      adaptive:                  # the seed's adaptive filter (3.1.30)-(3.1.32)
        memory: sliding          # growing (the seed's 1/k mean) | sliding (the last `window` innovations)
        gain_rule: known_r       # known_r (3.1.32) | literal (3.1.31 as printed; latches) | per_component (DIGEST T24)
        injection: null          # what (3.1.30) injects: excess (the configured Q + the innovations' excess over prior, Q and R; needs known_r)
                                 # | whole (K Ĉ Kᵀ as printed; P keeps its prior); null = excess with known_r, whole otherwise (docs/estimation.md)
        window: 50               # sliding window, samples (>= 1)
        overload_window: null    # or {n_min: 3, n_max: 50, shape: {kind: switch, on_excess: 0.5, off_excess: 0.3}, hold_s: 120, filter_tau_s: 2, gravity_mps2: 9.81}
      jazwinski:                 # (3.1.38)-(3.1.41): q̂ × the configured Q shape
        window: 50               # innovation window, samples (>= 1; 1 = the single-step 3.1.40)
        overload_window: null    # as for adaptive
        scale:                   # how the window's samples make q̂ (docs/estimation.md, issue 21)
          rule: thresholded      # thresholded (the configured scale, moved only by a significant innovation excess) | literal (the printed mean)
          prior: 1.0             # the scale q̂ starts from and returns to, dimensionless (× the configured Q)
          threshold_sigma: 4.0   # σ of its own the window's innovation excess must exceed to move q̂ (>= 0)
          manoeuvre_threshold_sigma: 0.0  # the same while the overload window is shortened (a manoeuvre seen in GNSS), >= 0
      bank:                      # moving-bank multiple-model filter (learns Q, and R if bank.learn_r)
        bank: {points: 5, ratio: 1.5, learn_r: true, recentre_cells: 0.5, injection_fraction: 0.02}
        window: null             # likelihood memory, steps (null = infinite)
        overload_window: null
      discretisation: taylor4    # first_order | taylor4 | exact  (Φ = e^(A·dt))
      max_latency_s: 1.0         # fusion horizon: the estimator runs this far behind the newest INS stamp; an aid arriving up to this
                                 # late (after its stamp) is fused at its stamp; older ones are dropped, counted, warned about once, s
      max_lead_s: 0.5            # an aid or precession sample stamped (less its delay_s) more than this ahead of the newest INS stamp on
                                 # arrival is held out as an offset clock (counted as clock_ahead, WARN, one log line), its stamp never
                                 # remembered, so its honest samples that follow are fused; also bounds an INS silence the aids outlast, s
      max_gap_s: 300.0           # longest INS gap bridged by prediction; a stamp further ahead is a new time base (confirmed, then restart), s
      time_jump_s: 10.0          # an INS stamp this far behind the newest is off the time base (within it: late), s (> max_latency_s)
      time_jump_confirm_samples: 5  # consecutive off-base INS samples that confirm a new time base (fewer: dropped as outliers)
      aid_timeout_s: 2.0         # an aid not fused for this long (by stamp) no longer sets the mode, s
      gnss_velocity:             # /gnss/velocity: z = V_INS − V_GNSS (east, north)
        enabled: true            # fuse it; settable while running (the mode follows, nothing is rebuilt)
        gate:                    # innovation gate and lock-out recovery of this source
          probability: 0.9999    # chi-square gate probability on the NIS (dof 2) (NIS > 18.4 rejected); null = no gate
          recovery_s: 30.0       # after this long of rejecting every sample, the measured states get their prior σ back (lock-out), s; 0 = never
        min_std_mps: 0.01        # floor of the stated per-axis 1σ, m/s (an overconfident receiver is taken at this)
        delay_s: 0.0             # the receiver's known fixed latency: measured this long before its stamp; fused at stamp − delay_s, s (0..max_latency_s)
      diss:                      # /doppler/velocity: ground speed + drift angle rotated by the INS heading (sees ψ); scale factor k estimated
        enabled: true            # fuse it; settable while running (the mode follows, nothing is rebuilt)
        gate:                    # innovation gate and lock-out recovery of this source
          probability: 0.9999    # chi-square gate probability on the NIS (dof 2) (NIS > 18.4 rejected); null = no gate
          recovery_s: 30.0       # after this long of rejecting every sample, the measured states get their prior σ back (lock-out), s; 0 = never
        scale_factor_std: 1.0e-3 # prior 1σ of the ground-speed scale-factor error k (a state), dimensionless
        scale_factor_min_degree: 0.5  # k is estimated while its live observability degree is >= this; below it k is a consider state
        min_speed_std_mps: 0.01  # floor of the stated ground-speed 1σ, m/s
        min_drift_angle_std_rad: 1.0e-4  # floor of the stated drift-angle 1σ, rad
        delay_s: 0.0             # the receiver's known fixed latency: measured this long before its stamp; fused at stamp − delay_s, s (0..max_latency_s)
      gnss_fix:                  # /gnss/fix (sensor_msgs/NavSatFix): subscribed and fused only when enabled; corrects dlat/dlon
        enabled: false           # read-only while running: it decides the /gnss/fix subscription
        gate:                    # innovation gate and lock-out recovery of this source
          probability: 0.9999    # chi-square gate probability on the NIS (dof 2) (NIS > 18.4 rejected); null = no gate
          recovery_s: 30.0       # after this long of rejecting every sample, the measured states get their prior σ back (lock-out), s; 0 = never
        min_horizontal_std_m: 0.5  # floor of the stated horizontal 1σ, m
        delay_s: 0.0             # the receiver's known fixed latency: measured this long before its stamp; fused at stamp − delay_s, s (0..max_latency_s)
      autonomous:                # no external velocity → correct from the precession angles (/gyro/precession_angles)
        enabled: true            # settable while running (the mode follows)
        after_s: 2.0             # no GNSS velocity or DISS fused for this long (by stamp) → autonomous, s
        stale_s: 0.5             # precession angles with no usable sample for this long are stale, s
        estimator: kalman        # kalman | adaptive | jazwinski | bank (parameters from the keys above); kalman: see docs/autonomous.md
        fuse_period_s: 1.0       # one reconstructed sample fused per this period, s
        approximation: second    # first (2.2.3) | second (2.2.4)
        method: filter           # filter (the estimator on z = Θ − c) | velocity_integral (the cheap variant (2.2.5))
        angle_std_rad: 1.0e-6    # stated 1σ of a reconstructed platform angle, rad
        gate:                    # innovation gate and lock-out recovery of this source
          probability: 0.9999    # chi-square gate probability on the NIS (dof 3); null = no gate
          recovery_s: 30.0       # a gated run this long re-seats the pick-off reference, s; 0 = never
        max_velocity_error_mps: 5.0  # updates moving δV by more than this from prediction alone since the hand-over are refused (pick-offs seeing non-INS motion), m/s
        max_velocity_error_sigma: 5.0  # ... or by more than this many σ of the movement prediction alone allows, whichever is larger (issue 21)
        delay_s: 0.0             # the pick-offs' known fixed latency: precession angles measured this long before their stamp (formation,
                                 # compensation and this mode take them at stamp − delay_s), s (0..max_latency_s)
        formation:               # platform angles from the precession angles, online
          gyro:                  # the gyros' constants (hardware data)
            inertia_kgm2: 0.001  # J, inertia about the precession axis, kg·m²
            angular_momentum: 1.0  # H, kg·m²/s
            damping: 0.1         # h, viscous damping, N·m·s
          axes:                  # gyro channel → platform axis (DIGEST T16: from the hardware)
            gyro_of_axis: [0, 1, 2]   # channel (0 δ, 1 λ, 2 ϑ) of α (east), β (north), ψ (azimuth)
            sign_of_axis: [1.0, 1.0, 1.0]  # ±1 per axis
          bandwidth_hz: 5.0      # differentiator bandwidth, Hz; the pick-offs must come at ≥ 2× this
          stuck_samples: 50      # this many bit-identical samples in a row = a stuck pick-off
          max_gap_s: 1.0         # a longer gap restarts the formation (and re-seats the reference), s
          max_abs_angle_rad: 0.5 # a precession angle beyond ±this (the gyros' stops) is refused, rad
      compensation:              # the systematic drift from nonlinear gyroscopic moments (§3.2), from the precession angles
        enabled: true
        lowpass_s: 10.0          # low-pass of the instantaneous drifts β̇δ, α̇λ, s
        apply: output            # output (correct the INS by the model's response) | filter_input (known drift input to the estimator)
        max_instant_drift_rps: 1.0e-4  # an instantaneous drift beyond this (a pick-off spike) is left out, rad/s
      outage_bridging: gmdh      # no external velocity and no autonomous mode: gmdh (prediction + the GMDH forecast of what the model misses) | predict (prediction alone)
      bridging:                  # the outage forecaster (src/forecast, docs/bridging.md)
        history_s: 3600.0        # aided history kept, s
        min_history_s: 3000.0    # aided history needed before the first model, s
        sample_period_s: 1.0     # history sampling period, s
        refresh_s: 60.0          # a new model is requested this often in aided flight, s
        build_delay_s: 10.0      # a model requested at stamp t is used from t + this (node and replay alike), s
        test_s: 1200.0           # the held-out pseudo-outage at the history's end (GMDH's test part), s
        accept_regularity: 0.5   # a component's model is used only if its held-out Δ²(B) is below this (1 = no better than prediction)
        validation_origins: 2    # pseudo-outages a model must pass (each test_s earlier than the one before)
        foucault_bands: false    # offer the Foucault side bands ω₀ ± u·sin φ in the basis (collinear with the Schuler pair over 1 h)
        max_correction_sigma: 2.0  # the correction is clipped to this many of the prediction's own 1σ (propagated covariance)
        max_forecast_s: 1200.0   # the forecast runs at most this long into an outage (≤ test_s, its validated horizon), s; then the correction is held
        max_history_gap_s: 10.0  # a gap longer than this in the aided history starts it afresh, s
        arguments: [time]        # the argument families GMDH selects among: time | specific_force | drift_ramp | ground_speed (the model's responses to inputs the INS measures, integrated through the outage; docs/bridging.md, issue 21); [time] alone = issue 11's extrapolation
        window_step_s: 120.0     # with a measured argument: a pseudo-outage window of test_s starts this often in the history, s
        gmdh:                    # the multi-row GMDH (§4.5, V7)
          max_rows: 20           # selection rows at most
          selection_intensity: 0.15  # K = l/N (4.5.5): the share of a row's candidates that survive
          min_survivors: 4       # survivors per row at least
          max_survivors: 12      # survivors per row at most
          criterion: combined    # regularity (held-out error) | unbiasedness (n_bs) | combined (regularity + unbiasedness_weight·n_bs)
          unbiasedness_weight: 0.5   # weight of n_bs in combined
          observability_weight: 0.01 # w in criterion × (1 + w·(1 − det)), det of the normalised Gram (det S² of (4.6.1) for the coefficients)
          min_observability: 1.0e-10 # candidates whose normalised Gram det is below this are dropped
          improvement_tol: 0.01  # stop when the best criterion improves by less than this (relative)
          min_differential: 1.0e-3   # stop when the selection differential D_Σ (4.5.4, relative) is below this
          reservation: true      # trend reservation: keep trends of other basis families and re-inject them later
          reserve: 4             # reserve trends per row
          reinject_after_rows: 2 # reserves come back this many rows later
          products: false        # offer u_i·u_j in the partial descriptions
          basis_every_row: false # offer the basis functions again at every row beside the survivors
          min_train: 60          # training samples at least
          min_test: 20           # held-out samples at least
      observability_window_s: 10.0   # fading time constant of the live observability degree in ErrorEstimate, s (0 = off)
      freeze_below_degree: 0.0   # leave states with a live degree below this out of the update (0..1; 0 = off)
      predict_period_s: 1.0      # INS-only: propagate the estimate this often, s
      accel_noise_std_mps2: 0.002    # process noise: accelerometer white noise, m/s^2
      drift_std_rps: 1.7e-7          # process noise: gyro Markov drift, rad/s
      drift_markov_per_s: 1.6666666666666666e-4  # gyro drift Markov rate (1/correlation time = 100 min), 1/s
      initial_velocity_std_mps: 1.0  # prior 1σ of the velocity errors, m/s
      initial_tilt_std_rad: 3.0e-4   # prior 1σ of the tilts α, β, rad
      initial_azimuth_std_rad: 2.0e-3  # prior 1σ of the azimuth error ψ, rad
      initial_drift_std_rps: 3.0e-7  # prior 1σ of the gyro drifts, rad/s
      initial_position_std_rad: 1.0e-6 # prior 1σ of the latitude/longitude errors, rad
