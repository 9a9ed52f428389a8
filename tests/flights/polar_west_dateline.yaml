# held-out flight (issue 21): 68° N westbound across the date line, DISS on, GNSS 2 Hz with 0.4 s latency, a hard 2 g turn, a 5-min GNSS outage
seed: 4242
description: "68 N westbound across the date line, DISS + laggy GNSS, 2 g turn, 5-min GNSS outage"
start: { lat_deg: 68.0, lon_deg: -179.7, alt_m: 8000.0, heading_deg: 265.0, speed_mps: 210.0 }
segments:
  - { kind: straight, duration_s: 400.0 }
  - { kind: turn, duration_s: 60.0, bank_deg: 60.0, direction: left }
  - { kind: straight, duration_s: 300.0 }
  - { kind: s_turns, duration_s: 240.0, bank_deg: 30.0, half_period_s: 40.0 }
ins_errors:
  drift_constant_rps: [1.0e-7, -1.4e-7, 1.1e-7]
  accel_bias_mps2: [5.0e-5, -7.0e-5]
  initial_angles_rad: [1.0e-4, -1.2e-4, 2.0e-3]
sensors:
  gnss_velocity:
    rate_hz: 2.0
    latency_s: 0.4
    outages: [{ start_s: 500.0, end_s: 800.0 }]
