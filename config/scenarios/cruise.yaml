# cruise — 2 h straight and level at 55.75° N, 200 m/s heading east, all sensors on.
# Keys and defaults: src/sim/scenario.rs (and the structs it names). SI units throughout.
seed: 1001
description: "2 h level cruise, GNSS + DISS"
truth_rate_hz: 100.0          # truth / INS / precession rate (100)
start:
  lat_deg: 55.75
  lon_deg: 37.62
  alt_m: 9000.0
  heading_deg: 90.0           # clockwise from north: 90 = east (REP-103 yaw 0)
  speed_mps: 200.0
segments:
  - { kind: straight, duration_s: 7200.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]     # ≈ 0.03 °/h
  drift_markov_std_rps: [1.6667e-7, 1.6667e-7, 1.6667e-7]
  drift_markov_per_s: 1.6667e-4                         # 0.01 /min
  accel_bias_mps2: [1.0e-4, -5.0e-5]
  accel_noise_mps2_per_rthz: [1.0e-4, 1.0e-4]
  initial_angles_rad: [1.0e-4, -1.0e-4, 1.0e-3]
  initial_velocity_error_mps: [0.1, -0.1]
sensors:
  gnss_velocity: { rate_hz: 5.0, latency_s: 0.1 }
  diss: { rate_hz: 10.0 }
