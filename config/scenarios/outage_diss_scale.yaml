# outage_diss_scale — DISS the only aid, its scale factor drifting (scale_factor_ramp_per_s), heading
# changes: 1 h with DISS, 20 min without (DISS dropout; no GNSS at all), 5 min back.
seed: 1011
description: "DISS only, scale factor 2e-3 drifting 2e-6 /s, 20-min DISS outage (3600-4800 s)"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 5000.0, heading_deg: 0.0, speed_mps: 200.0 }
segments:
  - { kind: straight, duration_s: 1200.0 }
  - { kind: turn, duration_s: 60.0, bank_deg: 25.0, direction: right }
  - { kind: straight, duration_s: 1140.0 }
  - { kind: turn, duration_s: 90.0, bank_deg: 25.0, direction: left }
  - { kind: straight, duration_s: 1110.0 }
  # outage 3600-4800 s
  - { kind: turn, duration_s: 60.0, bank_deg: 25.0, direction: right }
  - { kind: straight, duration_s: 1440.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]
  drift_markov_std_rps: [1.6667e-7, 1.6667e-7, 1.6667e-7]
  accel_bias_mps2: [1.0e-4, -5.0e-5]
  initial_angles_rad: [1.0e-4, -1.0e-4, 1.0e-3]
sensors:
  wind_enu_mps: [15.0, 0.0]
  gnss_velocity: { enabled: false }
  diss:
    rate_hz: 10.0
    scale_factor_error: 2.0e-3
    scale_factor_ramp_per_s: 2.0e-6      # k = 2e-3 + 2e-6·t: 9.2e-3 at the outage, 1.22e-2 at the end (0.72 %/h)
    dropouts: [{ start_s: 3600.0, end_s: 4800.0 }]
