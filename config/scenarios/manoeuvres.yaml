# manoeuvres — 1 h with coordinated turns, a climb, S-turns and a 6 g evasive manoeuvre.
seed: 1002
description: "turns, climb, S-turns and a 6 g evasive manoeuvre"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 6000.0, heading_deg: 0.0, speed_mps: 220.0 }
segments:
  - { kind: straight, duration_s: 600.0 }
  - { kind: turn, duration_s: 120.0, bank_deg: 30.0, direction: right }
  - { kind: straight, duration_s: 300.0 }
  - { kind: climb, duration_s: 120.0, path_angle_deg: 5.0 }
  - { kind: climb, duration_s: 60.0, path_angle_deg: 0.0 }
  - { kind: turn, duration_s: 90.0, load_factor: 2.0, direction: left }
  - { kind: straight, duration_s: 300.0 }
  - { kind: s_turns, duration_s: 600.0, bank_deg: 25.0, half_period_s: 60.0 }
  - { kind: straight, duration_s: 300.0 }
  - { kind: evasive, duration_s: 30.0, load_factor: 6.0, reversal_s: 10.0 }
  - { kind: straight, duration_s: 480.0 }
  - { kind: speed_change, duration_s: 100.0, accel_mps2: -0.5 }
  - { kind: straight, duration_s: 500.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]
  drift_markov_std_rps: [1.6667e-7, 1.6667e-7, 1.6667e-7]
  drift_g_sensitivity: [[0.0, 2.0e-9, 0.0], [-2.0e-9, 0.0, 0.0], [0.0, 0.0, 1.0e-9]]   # rad/s per m/s²
  accel_bias_mps2: [1.0e-4, -5.0e-5]
  accel_noise_mps2_per_rthz: [1.0e-4, 1.0e-4]
  initial_angles_rad: [1.0e-4, -1.0e-4, 1.0e-3]
sensors:
  gnss_velocity: { rate_hz: 10.0, latency_s: 0.05 }
  gnss_fix: { enabled: true, rate_hz: 1.0 }
