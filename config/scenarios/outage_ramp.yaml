# outage_ramp — gyro drifts that grow linearly over the flight (drift_ramp_rps_per_s): 1 h with GNSS,
# 20 min without (GNSS velocity and fix off; DISS off throughout), 5 min back.
seed: 1010
description: "drift ramp 5e-11 rad/s per s, 20-min GNSS outage (3600-4800 s)"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 8000.0, heading_deg: 45.0, speed_mps: 210.0 }
segments:
  - { kind: straight, duration_s: 1800.0 }
  - { kind: turn, duration_s: 60.0, bank_deg: 20.0, direction: left }
  - { kind: straight, duration_s: 3240.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]
  drift_markov_std_rps: [1.6667e-7, 1.6667e-7, 1.6667e-7]
  # ε_i += ramp_i·t: +1.8e-7 / −1.8e-7 rad/s after 1 h on the horizontal axes (about the constant drift),
  # 2.4e-7 by the end of the outage
  drift_ramp_rps_per_s: [5.0e-11, -5.0e-11, 1.0e-11]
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
