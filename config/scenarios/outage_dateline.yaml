# outage_dateline — southern hemisphere across the date line: GNSS with 0.3 s receiver latency,
# a 15-min outage with a turn and S-turns inside it, GNSS back for 5 min (DISS off).
seed: 1007
description: "35° S across the date line, GNSS latency 0.3 s, 15-min outage with manoeuvres"
start: { lat_deg: -35.0, lon_deg: 179.6, alt_m: 10000.0, heading_deg: 80.0, speed_mps: 230.0 }
segments:
  - { kind: straight, duration_s: 1200.0 }
  - { kind: turn, duration_s: 90.0, bank_deg: 25.0, direction: right }
  - { kind: straight, duration_s: 300.0 }
  - { kind: s_turns, duration_s: 360.0, bank_deg: 20.0, half_period_s: 60.0 }
  - { kind: straight, duration_s: 750.0 }
ins_errors:
  drift_constant_rps: [-1.2e-7, 1.5e-7, 0.9e-7]
  accel_bias_mps2: [-8.0e-5, 6.0e-5]
  initial_angles_rad: [-1.5e-4, 0.8e-4, 1.5e-3]
sensors:
  diss: { enabled: false }
  gnss_velocity:
    rate_hz: 5.0
    latency_s: 0.3
    outages: [{ start_s: 1200.0, end_s: 2100.0 }]
