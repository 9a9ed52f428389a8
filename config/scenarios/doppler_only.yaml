# doppler_only — 1 h with DISS (Doppler ground speed and drift angle) and no GNSS; crosswind.
seed: 1004
description: "DISS only, 15 m/s crosswind"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 5000.0, heading_deg: 0.0, speed_mps: 200.0 }
segments:
  - { kind: straight, duration_s: 1200.0 }
  - { kind: turn, duration_s: 60.0, bank_deg: 25.0, direction: right }
  - { kind: straight, duration_s: 2340.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]
  accel_bias_mps2: [1.0e-4, -5.0e-5]
  initial_angles_rad: [1.0e-4, -1.0e-4, 1.0e-3]
sensors:
  wind_enu_mps: [15.0, 0.0]
  gnss_velocity: { enabled: false }
  diss:
    rate_hz: 10.0
    scale_factor_error: 2.0e-3
    dropouts: [{ start_s: 1800.0, end_s: 1830.0 }]
