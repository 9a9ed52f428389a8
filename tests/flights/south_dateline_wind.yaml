# held-out flight (issue 21): 30 min in the southern hemisphere eastbound across the date line,
# wind, GNSS velocity 1 Hz with 0.2 s latency, DISS on, turns and S-turns; Markov and g-sensitive drift.
seed: 2121
description: "42 S eastbound across the date line, 12 m/s wind, GNSS 1 Hz 0.2 s late, DISS, turns"
start: { lat_deg: -42.0, lon_deg: 179.6, alt_m: 7000.0, heading_deg: 75.0, speed_mps: 190.0 }
segments:
  - { kind: straight, duration_s: 420.0 }
  - { kind: turn, duration_s: 90.0, bank_deg: 35.0, direction: right }
  - { kind: straight, duration_s: 360.0 }
  - { kind: s_turns, duration_s: 360.0, bank_deg: 25.0, half_period_s: 45.0 }
  - { kind: turn, duration_s: 60.0, load_factor: 2.0, direction: left }
  - { kind: straight, duration_s: 510.0 }
ins_errors:
  drift_constant_rps: [-1.2e-7, 0.8e-7, 1.5e-7]
  drift_markov_std_rps: [1.0e-7, 1.0e-7, 1.0e-7]
  drift_g_sensitivity: [[0.0, 1.5e-9, 0.0], [-1.5e-9, 0.0, 0.0], [0.0, 0.0, 1.0e-9]]
  accel_bias_mps2: [-6.0e-5, 8.0e-5]
  initial_angles_rad: [-1.5e-4, 1.0e-4, 1.5e-3]
sensors:
  wind_enu_mps: [-8.0, 9.0]
  gnss_velocity: { rate_hz: 1.0, latency_s: 0.2 }
