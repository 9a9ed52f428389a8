# outage_gsens_south — issue 21's own outage flight (not shipped): 30° S, heading 200°, another
# g-sensitivity matrix and drifts, turns both ways before the outage, a full orbit and S-turns
# inside it: 1 h with GNSS, 20 min without (GNSS velocity and fix off; DISS off), 5 min back.
seed: 2101
description: "30° S, heading 200°, g-sensitive drift, a full orbit and S-turns in a 20-min outage (3600-4800 s)"
start: { lat_deg: -30.0, lon_deg: 150.0, alt_m: 7000.0, heading_deg: 200.0, speed_mps: 180.0 }
segments:
  - { kind: straight, duration_s: 600.0 }
  - { kind: turn, duration_s: 90.0, bank_deg: 25.0, direction: left }
  - { kind: straight, duration_s: 810.0 }
  - { kind: s_turns, duration_s: 480.0, bank_deg: 25.0, half_period_s: 80.0 }
  - { kind: straight, duration_s: 720.0 }
  - { kind: turn, duration_s: 90.0, bank_deg: 25.0, direction: right }
  - { kind: straight, duration_s: 810.0 }
  # outage 3600-4800 s
  - { kind: straight, duration_s: 120.0 }
  - { kind: turn, duration_s: 240.0, bank_deg: 25.0, direction: right }
  - { kind: straight, duration_s: 240.0 }
  - { kind: s_turns, duration_s: 320.0, bank_deg: 25.0, half_period_s: 80.0 }
  - { kind: straight, duration_s: 580.0 }
ins_errors:
  drift_constant_rps: [-1.0e-7, 1.4e-7, 0.8e-7]
  drift_markov_std_rps: [1.0e-7, 1.0e-7, 1.0e-7]
  drift_g_sensitivity: [[0.0, -1.5e-7, 0.0], [2.5e-7, 0.0, 0.0], [0.0, 0.5e-7, 0.0]]
  accel_bias_mps2: [-6.0e-5, 8.0e-5]
  initial_angles_rad: [-1.0e-4, 1.5e-4, 1.5e-3]
sensors:
  diss: { enabled: false }
  gnss_velocity:
    rate_hz: 5.0
    outages: [{ start_s: 3600.0, end_s: 4800.0 }]
  gnss_fix:
    enabled: true
    outages: [{ start_s: 3600.0, end_s: 4800.0 }]
