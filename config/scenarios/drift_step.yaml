# drift_step — an abrupt gyro drift change (drift_steps) at 1500 s in GNSS-aided flight, to measure the
# recovery: 40 min with GNSS (step at 25 min), a final 10-min outage (GNSS velocity and fix off; DISS off).
seed: 1012
description: "drift step at 1500 s under GNSS, 10-min GNSS outage (2400-3000 s)"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 8000.0, heading_deg: 45.0, speed_mps: 210.0 }
segments:
  - { kind: straight, duration_s: 900.0 }
  - { kind: turn, duration_s: 60.0, bank_deg: 20.0, direction: left }
  - { kind: straight, duration_s: 2040.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 1.2e-7]
  drift_markov_std_rps: [1.6667e-7, 1.6667e-7, 1.6667e-7]
  # from 1500 s on the drift jumps by about the constant drift's size
  drift_steps: [{ at_s: 1500.0, delta_rps: [2.0e-7, -2.0e-7, 1.0e-7] }]
  accel_bias_mps2: [1.0e-4, -5.0e-5]
  initial_angles_rad: [1.0e-4, -1.0e-4, 1.0e-3]
sensors:
  diss: { enabled: false }
  gnss_velocity:
    rate_hz: 5.0
    outages: [{ start_s: 2400.0, end_s: 3000.0 }]
  gnss_fix:
    enabled: true
    outages: [{ start_s: 2400.0, end_s: 3000.0 }]
