# held-out flight (issue 21, the review pass): southbound over the equator, 3 g turn, GNSS 1 Hz 0.8 s late, DISS, wind
seed: 777
description: "southbound over the equator, 3 g turn, GNSS 1 Hz 0.8 s late, DISS, Markov + g-sensitive drift"
start: { lat_deg: 3.0, lon_deg: -60.0, alt_m: 9000.0, heading_deg: 180.0, speed_mps: 230.0 }
segments:
  - { kind: straight, duration_s: 500.0 }
  - { kind: turn, duration_s: 40.0, load_factor: 3.0, direction: right }
  - { kind: s_turns, duration_s: 400.0, bank_deg: 35.0, half_period_s: 30.0 }
  - { kind: straight, duration_s: 860.0 }
ins_errors:
  drift_constant_rps: [1.5e-7, 1.2e-7, -1.0e-7]
  drift_markov_std_rps: [1.5e-7, 1.5e-7, 1.5e-7]
  drift_g_sensitivity: [[0.0, 3.0e-9, 0.0], [-3.0e-9, 0.0, 0.0], [0.0, 0.0, 1.0e-9]]
  accel_bias_mps2: [8.0e-5, -9.0e-5]
  initial_angles_rad: [2.0e-4, -1.0e-4, 2.5e-3]
sensors:
  wind_enu_mps: [10.0, -5.0]
  gnss_velocity: { rate_hz: 1.0, latency_s: 0.8 }
