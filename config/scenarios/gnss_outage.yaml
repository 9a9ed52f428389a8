# gnss_outage — 1 h with GNSS, 20 min without, 10 min back (DISS off: GNSS is the only aid).
seed: 1003
description: "GNSS for 1 h, outage 20 min, back for 10 min"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 8000.0, heading_deg: 45.0, speed_mps: 210.0 }
segments:
  - { kind: straight, duration_s: 1800.0 }
  - { kind: turn, duration_s: 60.0, bank_deg: 20.0, direction: left }
  - { kind: straight, duration_s: 3540.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]
  drift_markov_std_rps: [1.6667e-7, 1.6667e-7, 1.6667e-7]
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
