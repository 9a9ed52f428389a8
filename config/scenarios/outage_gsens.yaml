# outage_gsens — g-sensitive gyro drift (K·f) with turns and S-turns before and inside a 20-min outage:
# 1 h with GNSS, 20 min without (GNSS velocity and fix off; DISS off throughout), 5 min back.
seed: 1008
description: "g-sensitive drift, manoeuvres before and during a 20-min GNSS outage (3600-4800 s)"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 8000.0, heading_deg: 45.0, speed_mps: 210.0 }
segments:
  # aided: 1 h with a turn and S-turns (the specific force varies, so does the drift)
  - { kind: straight, duration_s: 900.0 }
  - { kind: turn, duration_s: 120.0, bank_deg: 30.0, direction: right }
  - { kind: straight, duration_s: 600.0 }
  - { kind: s_turns, duration_s: 600.0, bank_deg: 30.0, half_period_s: 60.0 }
  - { kind: straight, duration_s: 1380.0 }
  # outage 3600-4800 s: a half orbit, S-turns, a quarter turn
  - { kind: turn, duration_s: 120.0, bank_deg: 30.0, direction: left }
  - { kind: straight, duration_s: 240.0 }
  - { kind: s_turns, duration_s: 360.0, bank_deg: 30.0, half_period_s: 90.0 }
  - { kind: turn, duration_s: 60.0, bank_deg: 30.0, direction: left }
  - { kind: straight, duration_s: 420.0 }
  # back: 5 min
  - { kind: straight, duration_s: 300.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]
  drift_markov_std_rps: [1.6667e-7, 1.6667e-7, 1.6667e-7]
  # ε_i += Σ_j K_ij f_j (ENU, f = specific force, 9.81 m/s² up in level flight), rad/s per m/s²:
  # a horizontal mass unbalance of 2e-7 (0.4 °/h per g) — the part a level flight cannot show
  drift_g_sensitivity: [[0.0, 2.0e-7, 1.0e-8], [-2.0e-7, 0.0, -1.0e-8], [1.0e-7, 0.0, 0.0]]
  accel_bias_mps2: [1.0e-4, -5.0e-5]
  initial_angles_rad: [1.0e-4, -1.0e-4, 1.0e-3]
sensors:
  diss: { enabled: false }
  gnss_velocity:
    rate_hz: 5.0
    outages: [{ start_s: 3600.0, end_s: 4800.0 }]
  gnss_fix:
    enabled: true
    outages: [{ start_s: 3600.0, end_s: 4800.0 }]
